// Per-solve analysis attributes of FkResult and IkResult (README "Python"): the rod loads
// and the limit verdict (core/solvers/rod_loads.hpp), and the dexterity figures
// (core/solvers/dexterity.hpp), computed from a converged FK solution when first read, with
// the same calls as vcmap fk / vcmap ik (analyzer/rod_loads_output.cpp) and the studies.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "common.hpp"
#include "core/solvers/fk.hpp"

namespace vcmap::py_bind {

/// rod_forces, rod_max_strain, rod_max_strain_arc, rod_max_stress (lists per segment),
/// feasible, limit_margin, binding_limit: one rod_loads() call.
const std::vector<std::string>& rod_load_names();
/// manipulability, inverse_condition, actuation_jacobian, principal_stiffness: one
/// dexterity() and one compliance evaluation.
const std::vector<std::string>& dexterity_names();

/// The attributes of the group `name` belongs to (empty when it is in neither), from `sol`
/// (null or not converged: NaN figures, infeasible) solved with `opt`.
py::dict analysis_group(const Robot& robot, const FkSolution* sol, const FkOptions& opt, const std::string& name);

/// The attribute `name` of a result whose analysable solve is `sol`: an analysis group is
/// built whole and cached as attributes; any other name comes from `other` (cached too).
py::object analysed_attr(const py::object& self, const Robot& robot, const FkSolution* sol, const FkOptions& opt,
                         const std::string& name, const std::function<py::object()>& other);
/// dir() of a result: its attributes, the lazy names `own` and the analysis names.
py::object lazy_dir(const py::object& self, const std::vector<std::string>& own);
/// to_dict() of a result: every lazy attribute built, then a copy of __dict__.
py::dict lazy_dict(const py::object& self, const std::vector<std::string>& own);

/// Name of a binding limit ("none", "rod_strain", ...), from kLimitKindMeanings.
std::string limit_kind_name(int kind);

}  // namespace vcmap::py_bind
