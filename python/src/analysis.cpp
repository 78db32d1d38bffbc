#include "analysis.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "core/solvers/dexterity.hpp"
#include "core/solvers/rod_loads.hpp"
#include "core/solvers/stiffness.hpp"

namespace vcmap::py_bind {

const std::vector<std::string>& rod_load_names() {
  static const std::vector<std::string> names = {"rod_forces",     "rod_max_strain", "rod_max_strain_arc",
                                                 "rod_max_stress", "feasible",       "limit_margin",
                                                 "binding_limit"};
  return names;
}

const std::vector<std::string>& dexterity_names() {
  static const std::vector<std::string> names = {"manipulability", "inverse_condition", "actuation_jacobian",
                                                 "principal_stiffness"};
  return names;
}

std::string limit_kind_name(int kind) {
  std::istringstream in(kLimitKindMeanings);
  std::string w;
  for (int k = 0; in >> w; ++k)
    if (k == kind) return w;
  return "none";
}

namespace {

bool in(const std::vector<std::string>& names, const std::string& name) {
  return std::find(names.begin(), names.end(), name) != names.end();
}

/// One list per segment (rods in config order) of `field` of each rod; NaN-filled when
/// the loads are not valid, as the CLI's nulls.
py::list per_segment(const Robot& robot, const RodLoads& loads, double RodLoad::*field) {
  py::list l;
  for (int k = 0; k < robot.num_segments(); ++k) {
    std::vector<double> v(robot.segment(k).rods, NAN);
    if (loads.ok)
      for (std::size_t j = 0; j < v.size(); ++j) v[j] = loads.segments[k][j].*field;
    l.append(to_array(v));
  }
  return l;
}

py::dict rod_load_group(const Robot& robot, const FkSolution* sol, const FkOptions& opt) {
  const bool ok = sol != nullptr && sol->summary.ok();
  RodLoads loads;
  Feasibility f{false, NAN, LimitKind::none};
  {
    py::gil_scoped_release nogil;
    if (ok) loads = rod_loads(robot, *sol, opt);
    if (ok) f = evaluate_limits(robot, robot.spec().limits, loads, sol->alpha, sol->conditions.feed);
  }
  py::dict d;
  d["rod_forces"] = per_segment(robot, loads, &RodLoad::force);
  d["rod_max_strain"] = per_segment(robot, loads, &RodLoad::max_strain);
  d["rod_max_strain_arc"] = per_segment(robot, loads, &RodLoad::max_strain_arc);
  d["rod_max_stress"] = per_segment(robot, loads, &RodLoad::max_stress);
  d["feasible"] = f.feasible;
  d["limit_margin"] = f.margin;
  d["binding_limit"] = limit_kind_name(static_cast<int>(f.binding));
  return d;
}

py::dict dexterity_group(const Robot& robot, const FkSolution* sol, const FkOptions& opt) {
  const bool ok = sol != nullptr && sol->summary.ok();
  Dexterity dx;
  Eigen::Vector3d k = Eigen::Vector3d::Constant(NAN);
  {
    py::gil_scoped_release nogil;
    if (ok) {
      Workspace ws(robot);
      dx = dexterity(robot, ws, *sol, opt);
      StiffnessWorkspace sws(robot);
      Compliance cm;
      if (vcm_compliance(robot, sws, *sol, opt, StiffnessOptions{}, &cm)) k = principal_stiffness(cm.C);
    }
  }
  py::dict d;
  d["manipulability"] = dx.ok ? dx.manipulability : NAN;
  d["inverse_condition"] = dx.ok ? dx.inverse_condition : NAN;
  d["actuation_jacobian"] =
      dx.ok ? to_array(dx.jacobian) : nan_array({6, static_cast<py::ssize_t>(2 * robot.num_segments())});
  d["principal_stiffness"] = to_array(k);
  return d;
}

}  // namespace

py::dict analysis_group(const Robot& robot, const FkSolution* sol, const FkOptions& opt, const std::string& name) {
  if (in(rod_load_names(), name)) return rod_load_group(robot, sol, opt);
  if (in(dexterity_names(), name)) return dexterity_group(robot, sol, opt);
  return py::dict();
}

/// The attribute `name` of a result with an analysable solve `sol`: an analysis group
/// (rod loads and limits, or dexterity) is built whole and cached as attributes; any other
/// name comes from `other` (cached too).
py::object analysed_attr(const py::object& self, const Robot& robot, const FkSolution* sol, const FkOptions& opt,
                         const std::string& name, const std::function<py::object()>& other) {
  const py::dict group = analysis_group(robot, sol, opt, name);
  if (!group.empty()) {
    self.attr("__dict__").attr("update")(group);
    return group[name.c_str()];
  }
  py::object v = other();
  py::setattr(self, name.c_str(), v);  // cached: built once
  return v;
}

namespace {

py::list all_lazy_names(const std::vector<std::string>& own) {
  py::list l;
  for (const std::string& k : own) l.append(k);
  for (const std::string& k : rod_load_names()) l.append(k);
  for (const std::string& k : dexterity_names()) l.append(k);
  return l;
}

}  // namespace

py::object lazy_dir(const py::object& self, const std::vector<std::string>& own) {
  py::list names = py::module_::import("builtins").attr("object").attr("__dir__")(self);
  for (const py::handle k : all_lazy_names(own)) names.append(k);
  return py::module_::import("builtins").attr("sorted")(py::set(names));
}

py::dict lazy_dict(const py::object& self, const std::vector<std::string>& own) {
  for (const py::handle k : all_lazy_names(own)) py::object v = self.attr(k);
  return py::dict(self.attr("__dict__"));
}

namespace {

py::array_t<double> nan_filled(std::vector<py::ssize_t> shape, double** data) {
  py::array_t<double> a(shape);
  *data = a.mutable_data();
  std::fill(*data, *data + a.size(), NAN);
  return a;
}

}  // namespace

BatchAnalysis::BatchAnalysis(const Robot& robot, py::ssize_t points, bool rod_loads, bool dexterity)
    : robot_(robot), rod_loads_(rod_loads), dexterity_(dexterity) {
  rods_ = robot.total_rods();
  cols_ = 2 * robot.num_segments();
  if (rod_loads_) {
    force_ = nan_filled({points, rods_}, &force_p_);
    strain_ = nan_filled({points, rods_}, &strain_p_);
    arc_ = nan_filled({points, rods_}, &arc_p_);
    stress_ = nan_filled({points, rods_}, &stress_p_);
    margin_ = nan_filled({points}, &margin_p_);
    feasible_ = py::array_t<bool>(std::vector<py::ssize_t>{points});
    feasible_p_ = feasible_.mutable_data();
    std::fill(feasible_p_, feasible_p_ + points, false);
    binding_ = py::array_t<std::uint8_t>(std::vector<py::ssize_t>{points});
    binding_p_ = binding_.mutable_data();
    std::fill(binding_p_, binding_p_ + points, std::uint8_t{0});
  }
  if (dexterity_) {
    manip_ = nan_filled({points}, &manip_p_);
    invcond_ = nan_filled({points}, &invcond_p_);
    jac_ = nan_filled({points, 6, cols_}, &jac_p_);
    principal_ = nan_filled({points, 3}, &principal_p_);
  }
}

void BatchAnalysis::store(std::size_t i, const FkSolution* sol, const FkOptions& opt, Workspace& ws,
                          std::optional<StiffnessWorkspace>* sws) {
  if (sol != nullptr && !sol->summary.ok()) sol = nullptr;
  if (rod_loads_ && sol != nullptr) {
    const RodLoads loads = rod_loads(robot_, *sol, opt);
    std::size_t q = i * static_cast<std::size_t>(rods_);
    if (loads.ok) {
      for (const auto& seg : loads.segments)
        for (const RodLoad& r : seg) {
          force_p_[q] = r.force, strain_p_[q] = r.max_strain, arc_p_[q] = r.max_strain_arc;
          stress_p_[q++] = r.max_stress;
        }
    }
    const Feasibility f = evaluate_limits(robot_, robot_.spec().limits, loads, sol->alpha, sol->conditions.feed);
    feasible_p_[i] = f.feasible;
    margin_p_[i] = f.margin;
    binding_p_[i] = static_cast<std::uint8_t>(f.binding);
  }
  if (dexterity_ && sol != nullptr) {
    const Dexterity d = vcmap::dexterity(robot_, ws, *sol, opt);
    if (d.ok) {
      manip_p_[i] = d.manipulability;
      invcond_p_[i] = d.inverse_condition;
      for (int r = 0; r < 6; ++r)
        for (py::ssize_t c = 0; c < cols_; ++c) jac_p_[(i * 6 + r) * cols_ + c] = d.jacobian(r, c);
    }
    if (!*sws) sws->emplace(robot_);
    Compliance cm;
    if (vcm_compliance(robot_, **sws, *sol, opt, StiffnessOptions{}, &cm)) {
      const Eigen::Vector3d k = principal_stiffness(cm.C);
      for (int a = 0; a < 3; ++a) principal_p_[3 * i + a] = k[a];
    }
  }
}

void BatchAnalysis::put(py::dict* r) const {
  if (rod_loads_) {
    (*r)["rod_forces"] = force_;
    (*r)["rod_max_strain"] = strain_;
    (*r)["rod_max_strain_arc"] = arc_;
    (*r)["rod_max_stress"] = stress_;
    (*r)["feasible"] = feasible_;
    (*r)["limit_margin"] = margin_;
    std::vector<std::string> names;
    for (int k = 0; k <= static_cast<int>(LimitKind::bend_angle); ++k) names.push_back(limit_kind_name(k));
    (*r)["binding_limit"] = py::module_::import("numpy").attr("array")(names).attr("__getitem__")(binding_);
  }
  if (dexterity_) {
    (*r)["manipulability"] = manip_;
    (*r)["inverse_condition"] = invcond_;
    (*r)["actuation_jacobian"] = jac_;
    (*r)["principal_stiffness"] = principal_;
  }
}

}  // namespace vcmap::py_bind
