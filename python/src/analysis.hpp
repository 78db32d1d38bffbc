// Per-solve analysis attributes of FkResult and IkResult (README "Python"): the rod loads
// and the limit verdict (core/solvers/rod_loads.hpp), and the dexterity figures
// (core/solvers/dexterity.hpp), computed from a converged FK solution when first read, with
// the same calls as vcmap fk / vcmap ik (analyzer/rod_loads_output.cpp) and the studies.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include <optional>

#include "common.hpp"
#include "core/solvers/fk.hpp"
#include "core/solvers/stiffness.hpp"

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

/// The per-point analysis arrays of a batch (fk_batch, ik_batch with rod_loads=True or
/// dexterity=True): allocated with the GIL held, filled by the workers without it (each
/// point writes only its own rows), handed to the result dict with the GIL held again.
class BatchAnalysis {
 public:
  BatchAnalysis(const Robot& robot, py::ssize_t points, bool rod_loads, bool dexterity);
  bool dexterity() const { return dexterity_; }
  /// Point i from its solve `sol` (null or not converged: NaN, infeasible, binding none).
  /// `ws`, `sws`: the worker's workspaces (sws built on first use).
  void store(std::size_t i, const FkSolution* sol, const FkOptions& opt, Workspace& ws,
             std::optional<StiffnessWorkspace>* sws);
  /// Adds the arrays to `r` (rod_forces (N, total rods), ..., feasible, limit_margin,
  /// binding_limit; manipulability, inverse_condition, actuation_jacobian, principal_stiffness).
  void put(py::dict* r) const;

 private:
  const Robot& robot_;
  bool rod_loads_, dexterity_;
  py::ssize_t rods_ = 0, cols_ = 0;
  py::array_t<double> force_, strain_, arc_, stress_, margin_, manip_, invcond_, jac_, principal_;
  py::array_t<bool> feasible_;
  py::array_t<std::uint8_t> binding_;
  double *force_p_ = nullptr, *strain_p_ = nullptr, *arc_p_ = nullptr, *stress_p_ = nullptr, *margin_p_ = nullptr;
  double *manip_p_ = nullptr, *invcond_p_ = nullptr, *jac_p_ = nullptr, *principal_p_ = nullptr;
  bool* feasible_p_ = nullptr;
  std::uint8_t* binding_p_ = nullptr;
};

/// Name of a binding limit ("none", "rod_strain", ...), from kLimitKindMeanings.
std::string limit_kind_name(int kind);

}  // namespace vcmap::py_bind
