// The paper's Fig. 8 disk-model scenarios: its single segment and four load cases.
#pragma once

#include <string>
#include <vector>

#include "core/model/conditions.hpp"
#include "core/model/robot.hpp"

namespace vcmap {

/// The 38 mm single segment of the paper's Fig. 8: 4 rods d = 0.37 mm, E = 50 GPa,
/// rho = 0.85 mm, L_all = 538 mm (the paper robot's 500 mm proximal length).
RobotSpec fig8_robot_spec();

/// One Fig. 8 scenario.
struct DiskScenario {
  std::string name;         ///< e.g. "a_dense_no_load"
  std::string description;
  std::string paper;        ///< the paper's reported tip discrepancy, e.g. "3.07 %"
  int disks = 0;            ///< disks in the segment (incl. the end disk)
  Conditions conditions;
};

/// The four scenarios of Fig. 8: (a) no-load bend with dense disks (10, every 3.8 mm),
/// (b) planar tip force, (c) sparse disks, (d) out-of-plane tip force (torsion).
std::vector<DiskScenario> fig8_scenarios();

}  // namespace vcmap
