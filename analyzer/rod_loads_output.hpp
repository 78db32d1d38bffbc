// Printing the rod loads and the limit verdict of one solve (vcmap fk, vcmap ik).
#pragma once

#include <nlohmann/json.hpp>
#include <ostream>

#include "core/model/robot.hpp"
#include "core/solvers/rod_loads.hpp"

namespace vcmap::cli {

/// Sets rod_forces [N], rod_max_strain [1], rod_max_strain_arc [m] and rod_max_stress
/// [Pa] in `j`, one list per segment with the rods in config order (null when `loads`
/// is not valid).
void put_rod_loads_json(const RodLoads& loads, nlohmann::json* j);

/// The limit verdict as {"feasible", "limit_margin", "binding_limit"}; null when the robot
/// has no limits.
nlohmann::json limits_json(const Robot& robot, const Feasibility& f);

/// One line per segment: force, largest surface strain, where, and stress of each rod;
/// then the limit verdict when the robot has limits.
void print_rod_loads(std::ostream& os, const Robot& robot, const RodLoads& loads, const Feasibility& f);

/// Name of a LimitKind ("none", "rod_strain", ...).
const char* limit_name(LimitKind k);

}  // namespace vcmap::cli
