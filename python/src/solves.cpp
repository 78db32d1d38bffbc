// Single solves: vcmap.fk, vcmap.stiffness, vcmap.ik, vcmap.disks. Each mirrors the
// library calls of its CLI command (analyzer/cmd_fk.cpp, cmd_stiffness.cpp, cmd_ik.cpp,
// cmd_disks.cpp) and returns the values of its --json output as attributes.
#include <chrono>
#include <cmath>
#include <numbers>

#include "common.hpp"
#include "core/model/limits.hpp"
#include "core/solvers/cc.hpp"
#include "core/solvers/cc_ik.hpp"
#include "core/reference/disk_model.hpp"
#include "core/solvers/ik.hpp"
#include "core/reference/lumped_rod.hpp"
#include "core/solvers/stiffness.hpp"
#include "results.hpp"
#include "analysis.hpp"

namespace vcmap::py_bind {

py::object namespace_of(const py::dict& d) {
  return py::module_::import("types").attr("SimpleNamespace")(**d);
}

namespace {

constexpr int kShapeSamples = 101;  // as vcmap fk

std::vector<double> linspace_samples(int k) {
  std::vector<double> s;
  for (int i = 0; i < k; ++i) s.push_back(k == 1 ? 0.0 : i / double(k - 1));
  return s;
}

/// samples=K (K >= 2 evenly spaced sigma in [0, 1]) or a sequence of sigma values.
std::vector<double> samples_of(const py::handle& h) {
  if (py::isinstance<py::int_>(h)) {
    const int k = h.cast<int>();
    if (k < 2 || k > 10000000) throw InputError("samples: " + std::to_string(k) + ": expected at least 2");
    return linspace_samples(k);
  }
  std::vector<double> s = quantity_list(h, Dimension::dimensionless, "samples");
  for (double v : s) {
    if (!(v >= 0 && v <= 1)) {
      throw InputError("samples: " + format_exact(v) + " is not a normalised arc length in [0, 1]");
    }
  }
  return s;
}

py::array_t<double> rotations_array(const std::vector<Pose>& poses) {
  py::array_t<double> a({static_cast<py::ssize_t>(poses.size()), py::ssize_t{3}, py::ssize_t{3}});
  for (std::size_t k = 0; k < poses.size(); ++k)
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) a.mutable_at(k, r, c) = poses[k].R(r, c);
  return a;
}
py::array_t<double> positions_array(const std::vector<Pose>& poses) {
  std::vector<Eigen::Vector3d> p;
  for (const Pose& q : poses) p.push_back(q.p);
  return points_array(p);
}
py::object rod_list(const std::vector<Eigen::VectorXd>& q) {
  py::list l;
  for (const auto& v : q) l.append(to_array(Eigen::VectorXd(v)));
  return l;
}
py::array_t<double> mat6(const Matrix6d& M) { return to_array(Eigen::MatrixXd(M)); }

py::dict stability_dict(const Stability& s) {
  py::dict d;
  d["stable"] = s.stable;
  d["conservative"] = s.conservative;
  d["min_stiffness_eigenvalue"] = s.min_stiffness_eigenvalue;
  d["rigid_directions"] = s.rigid_directions;
  d["jacobian_det_sign"] = s.jacobian_det_sign;
  d["reference_det_sign"] = s.reference_det_sign;
  d["message"] = s.message;
  return d;
}

/// The attributes of a Compliance (as compliance_json of vcmap stiffness --json).
void compliance_attrs(const Compliance& c, py::dict* d) {
  (*d)["ok"] = c.ok;
  (*d)["message"] = c.message;
  (*d)["compliance"] = mat6(c.C);
  (*d)["stiffness"] = c.stiffness_exists ? py::object(mat6(c.K)) : py::object(py::none());
  (*d)["directional_stiffness"] = to_array(c.directional);
  (*d)["asymmetry"] = c.asymmetry;
  (*d)["stability"] = stability_dict(c.stability);
}

#define VCMAP_ACTUATION_ARGS                                                            \
  py::arg("theta") = py::none(), py::arg("delta") = py::none(), py::arg("rods") = py::none()
#define VCMAP_LOAD_ARGS                                                                  \
  py::arg("feed") = py::none(), py::arg("base_rotation") = py::none(),                   \
      py::arg("tip_force") = py::none(), py::arg("tip_moment") = py::none(),             \
      py::arg("distributed_force") = py::none(), py::arg("distributed_moment") = py::none(), \
      py::arg("ring_force") = py::none(), py::arg("ring_moment") = py::none()
#define VCMAP_SOLVER_ARGS                                                                \
  py::arg("steps") = py::none(), py::arg("integrator") = "rk4", py::arg("jacobian") = "ad", \
      py::arg("tolerance") = py::none()

constexpr const char* kConditionsDoc = R"doc(
Conditions (keyword-only; numbers are SI, strings may carry the CLI's unit suffixes,
e.g. "30deg", "5mm", "20g" = the weight of 20 g):
  theta, delta       per-segment bend angle and direction [rad] (sequence or "30deg,45deg";
                     default 0), the CC-equivalent actuation of docs/model.md §4
  rods               instead of theta/delta: rod displacements [m], one sequence per
                     segment (or "q11,q12,...;q21,..."), < 0 pulled
  feed               stem feed l [m] (default: the robot's)
  base_rotation      base rotation phi [rad] (default: the robot's)
  tip_force          force at the end-effector tip, world frame, (3,) [N]
  tip_moment         moment at the tip, world frame, (3,) [N m]
  distributed_force  force per unit length on the flexible length, world, (3,) [N/m]
  distributed_moment moment per unit length, world, (3,) [N m/m]
  ring_force, ring_moment  one (3,) load per ring, base to tip [N], [N m]
Solver: steps (per region, default 16), integrator "rk4"|"euler", jacobian "ad"|"fd"|"cd",
  tolerance (scaled residual, default 1e-8).
robot: a vcmap.Robot, a robot YAML path, a dict in the YAML schema, or None (the paper robot).
Bad input raises ValueError (vcmap.InputError) with the CLI's message; a solve that does
not converge is a status, not an exception.)doc";

// ---- fk ------------------------------------------------------------------------------

py::object fk(const py::object& robot_arg, const SolveArgs& a, const py::object& samples_arg) {
  auto r = std::make_shared<FkResult>();
  r->robot = robot_of(robot_arg);
  const Robot& robot = *r->robot;
  const Conditions c = conditions_from_args(robot, a);
  r->options = options_from_args(a);
  r->samples = given(samples_arg) ? samples_of(samples_arg) : linspace_samples(kShapeSamples);
  FkOutputs outs;
  outs.shape_samples = r->samples;
  outs.assumption3 = true;
  const auto t0 = std::chrono::steady_clock::now();
  Workspace ws(robot);
  FkSolution vc;
  {
    py::gil_scoped_release nogil;
    vc = solve_fk(robot, ws, c, nullptr, r->options, outs);
  }
  if (vc.summary.status == SolveStatus::invalid_input) throw InputError(vc.summary.message);
  CcSolution cc;
  std::string err;
  if (!solve_cc(robot, c, &cc, &err, outs.shape_samples)) throw InputError(err);
  const bool ok = vc.summary.ok();
  const Discrepancy d = ok ? discrepancy(vc, cc) : Discrepancy{NAN, NAN, NAN};
  // The C++ work of the call (solve, CC, discrepancy), for the overhead benchmark.
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  py::dict at;
  at["status"] = to_string(vc.summary.status);
  at["converged"] = ok;
  at["feed"] = vc.conditions.feed;
  at["base_rotation"] = vc.conditions.base_rotation;
  at["assumption3_error"] = vc.assumption3_error;
  at["discrepancy_position"] = d.position;
  at["discrepancy_angle"] = d.angle;
  at["discrepancy_shape"] = d.shape;
  at["seconds"] = seconds;
  r->solution = std::move(vc);
  r->cc = std::move(cc);
  return make_result(r, at);
}

}  // namespace

const std::vector<std::string>& FkResult::lazy_names() {
  static const std::vector<std::string> names = {
      "tip_position", "tip_rotation", "n0", "m0", "mu", "alpha", "ring_positions", "ring_rotations",
      "rings", "cc_tip_position", "cc_tip_rotation", "cc_ring_positions", "cc_theta", "cc_delta",
      "sigma", "solver"};
  return names;
}

py::object FkResult::lazy(const std::string& name) const {
  const FkSolution& vc = solution;
  const bool ok = vc.summary.ok();
  const py::ssize_t n = robot->num_segments();
  if (name == "tip_position") return ok ? to_array(vc.tip.p) : nan_array({3});
  if (name == "tip_rotation") return ok ? to_array(vc.tip.R) : nan_array({3, 3});
  if (name == "n0") return to_array(vc.n0);
  if (name == "m0") return to_array(vc.m0);
  if (name == "mu") return pairs_array(vc.mu);
  if (name == "alpha") return pairs_array(vc.conditions.alpha);
  if (name == "ring_positions") return ok ? positions_array(vc.rings) : nan_array({n, 3});
  if (name == "ring_rotations") return ok ? rotations_array(vc.rings) : nan_array({n, 3, 3});
  if (name == "rings") {
    py::list rings;
    for (const Pose& p : vc.rings) {
      py::dict rd;
      rd["position"] = to_array(p.p);
      rd["rotation"] = to_array(p.R);
      rings.append(rd);
    }
    return rings;
  }
  if (name == "cc_tip_position") return to_array(cc.tip.p);
  if (name == "cc_tip_rotation") return to_array(cc.tip.R);
  if (name == "cc_ring_positions") return positions_array(cc.rings);
  if (name == "cc_theta") return to_array(cc.theta);
  if (name == "cc_delta") return to_array(cc.delta);
  if (name == "sigma") return to_array(samples);
  if (name == "solver") return summary_dict(vc.summary);
  throw py::attribute_error("'FkResult' object has no attribute '" + name + "'");
}

namespace {

py::array_t<double> fk_shape(const FkResult& r, const py::object& samples_arg) {
  const std::vector<double> s = given(samples_arg) ? samples_of(samples_arg) : r.samples;
  if (!r.solution.summary.ok()) return nan_array({static_cast<py::ssize_t>(s.size()), 3});
  if (s == r.samples) return points_array(r.solution.shape);
  // Re-solve from the converged point itself (no Newton step; one recording integration).
  const FkGuess g = r.solution.as_guess();
  FkOutputs outs;
  outs.shape_samples = s;
  Workspace ws(*r.robot);
  FkSolution again;
  {
    py::gil_scoped_release nogil;
    again = solve_fk_resolved(*r.robot, ws, r.solution.conditions, &g, r.options, outs);
  }
  if (!again.summary.ok()) return nan_array({static_cast<py::ssize_t>(s.size()), 3});
  return points_array(again.shape);
}

py::array_t<double> fk_cc_shape(const FkResult& r, const py::object& samples_arg) {
  const std::vector<double> s = given(samples_arg) ? samples_of(samples_arg) : r.samples;
  if (s == r.samples) return points_array(r.cc.shape);
  return points_array(solve_cc(*r.robot, r.solution.conditions, s).shape);
}

// ---- stiffness -------------------------------------------------------------------------

py::object stiffness(const py::object& robot_arg, const SolveArgs& a, const py::object& rings_arg,
                     bool lumped, bool follower) {
  const std::shared_ptr<const Robot> rp = robot_of(robot_arg);
  const Robot& robot = *rp;
  const Conditions c = conditions_from_args(robot, a);
  const FkOptions opt = options_from_args(a);
  StiffnessOptions so;
  if (given(rings_arg)) {
    if (py::isinstance<py::int_>(rings_arg)) so.rings = {rings_arg.cast<int>()};
    else so.rings = rings_arg.cast<std::vector<int>>();
  }
  for (int i : so.rings) {
    if (i < 1 || i > robot.num_segments()) {
      throw InputError("rings " + std::to_string(i) + ": the robot has rings 1.." +
                       std::to_string(robot.num_segments()));
    }
  }
  if (lumped && robot.num_segments() != 1) {
    throw InputError("lumped compares one segment with one rod: the robot has " +
                     std::to_string(robot.num_segments()) +
                     " segments (use a one-segment robot, e.g. configs/examples/single_segment.yaml)");
  }
  if (follower && !lumped) throw InputError("follower_couple needs lumped=True");
  Workspace ws(robot);
  FkSolution vc;
  {
    py::gil_scoped_release nogil;
    vc = solve_fk(robot, ws, c, nullptr, opt);
  }
  if (vc.summary.status == SolveStatus::invalid_input) throw InputError(vc.summary.message);
  if (lumped && vc.conditions.feed != 0) {
    throw InputError("lumped: the lumped rod is clamped at the base ring, so the feed must be 0 (it is " +
                     std::to_string(vc.conditions.feed) + " m)");
  }
  StiffnessWorkspace sws(robot);
  Compliance cv;
  LumpedComparison lc;
  LumpedRodOptions lo;
  lo.follower_couple = follower;
  bool ok = false;
  {
    py::gil_scoped_release nogil;
    ok = vc.summary.ok() && vcm_compliance(robot, sws, vc, opt, so, &cv);
    if (lumped && vc.summary.ok()) lc = compare_with_lumped_rod(robot, vc, lo, so);
  }
  py::dict at;
  at["status"] = to_string(vc.summary.status);
  at["converged"] = vc.summary.ok();
  compliance_attrs(cv, &at);
  if (!vc.summary.ok()) at["message"] = vc.summary.message;
  at["tip_position"] = vc.summary.ok() ? to_array(vc.tip.p) : nan_array({3});
  at["tip_rotation"] = vc.summary.ok() ? to_array(vc.tip.R) : nan_array({3, 3});
  py::dict ring_c;
  for (std::size_t k = 0; k < cv.ring_compliance.size(); ++k) ring_c[py::int_(so.rings[k])] = mat6(cv.ring_compliance[k]);
  at["ring_compliance"] = ring_c;
  if (lumped) {
    py::dict l;
    compliance_attrs(lc.compliance, &l);
    l["ok"] = lc.ok;
    l["message"] = lc.message;
    l["couple"] = to_array(lc.match.couple);
    l["couple_model"] = follower ? "follower" : "world-fixed";
    l["orientation_error"] = lc.match.orientation_error;
    l["tip_position"] = lc.ok ? to_array(lc.match.solution.tip.p) : nan_array({3});
    l["K_B"] = to_array(lc.rod.K_B);
    l["K_E"] = to_array(lc.rod.K_E);
    at["lumped"] = namespace_of(l);
  } else {
    at["lumped"] = py::none();
  }
  at["solver"] = summary_dict(vc.summary);
  (void)ok;
  return make_result(std::make_shared<StiffnessResult>(), at);
}

// ---- ik --------------------------------------------------------------------------------

py::dict ik_summary_dict(const IkSummary& s) {
  py::dict d;
  d["status"] = to_string(s.status);
  d["method"] = to_string(s.method);
  d["iterations"] = s.iterations;
  d["integrations"] = s.integrations;
  d["jacobian_evaluations"] = s.jacobian_evaluations;
  d["fk_solves"] = s.fk_solves;
  d["warm"] = s.warm;
  d["continuation"] = s.continuation;
  d["initial_residual"] = s.initial_residual;
  d["residual"] = s.residual;
  d["message"] = s.message;
  return d;
}

}  // namespace

IkConditions ik_conditions_from_args(const Robot& robot, const SolveArgs& a, const IkArgs& k,
                                     bool with_target) {
  const Conditions c = conditions_from_args(robot, a, /*with_actuation=*/false);
  IkConditions ic;
  ic.feed = c.feed;
  ic.base_rotation = c.base_rotation;
  ic.loads = c.loads;
  const std::string frame = given(k.target_frame) ? py::str(k.target_frame).cast<std::string>() : "tip";
  if (frame != "tip" && frame != "ring") {
    throw InputError("target_frame \"" + frame + "\": expected tip or ring (ring n)");
  }
  ic.target.frame = frame == "ring" ? IkFrame::ring_n : IkFrame::tip;
  ic.target.orientation = !(given(k.position_only) && k.position_only.cast<bool>());
  if (with_target) {
    if (!given(k.target_position)) throw InputError("target_position is required (x, y, z) [m]");
    ic.target.p = vec3(k.target_position, Dimension::length, "target_position");
    if (given(k.target_rotation)) ic.target.R = rotation(k.target_rotation, "target_rotation");
  }
  return ic;
}

IkOptions ik_options_from_args(const SolveArgs& a, const IkArgs& k) {
  const FkOptions fo = options_from_args(a);
  IkOptions o;
  o.integrator = fo.integrator;
  o.steps_per_region = fo.steps_per_region;
  o.jacobian = fo.jacobian;
  if (given(a.tolerance)) o.fk_tolerance = fo.tolerance;
  const std::string m = given(k.method) ? py::str(k.method).cast<std::string>() : "auto";
  if (m == "tip-to-base" || m == "tip_to_base") o.method = IkMethod::tip_to_base;
  else if (m == "dls") o.method = IkMethod::damped_least_squares;
  else if (m != "auto") throw InputError("method \"" + m + "\": expected auto, tip-to-base or dls");
  if (given(k.position_tolerance)) {
    o.position_tolerance =
        quantity_in(k.position_tolerance, Dimension::length, "position_tolerance", limits::kMinTolerance, 1.0);
  }
  if (given(k.rotation_tolerance)) {
    o.rotation_tolerance = quantity_in(k.rotation_tolerance, Dimension::angle, "rotation_tolerance",
                                       limits::kMinTolerance, std::numbers::pi);
  }
  if (given(k.max_feed)) o.max_feed = quantity_in(k.max_feed, Dimension::length, "max_feed", 0.0, INFINITY);
  if (given(k.max_iterations)) o.max_iterations = integer_in(k.max_iterations, "max_iterations", 1, limits::kMaxIterations);
  o.refine = !given(k.refine) || k.refine.cast<bool>();
  std::string err;
  if (!o.IsValid(&err)) throw InputError("IK options: " + err);
  return o;
}

namespace {

py::object ik(const py::object& robot_arg, const SolveArgs& a, const IkArgs& k) {
  const std::shared_ptr<const Robot> rp = robot_of(robot_arg);
  const Robot& robot = *rp;
  const IkConditions c = ik_conditions_from_args(robot, a, k, true);
  const IkOptions o = ik_options_from_args(a, k);
  IkWorkspace ws(robot);
  IkSolution s;
  CcIkSolution cc;
  FkSolution chk;
  const FkOptions fo = [&] {
    FkOptions f;
    f.integrator = o.integrator;
    f.steps_per_region = o.steps_per_region;
    f.tolerance = 1e-12;
    return f;
  }();
  {
    py::gil_scoped_release nogil;
    s = solve_ik(robot, ws, c, nullptr, o);
    if (s.summary.status != IkStatus::invalid_input) {
      cc = solve_cc_ik(robot, c, o);
      // The FK check of vcmap ik: the commanded actuation, feed and base rotation.
      if (!s.alpha.empty()) chk = solve_fk(robot, ws.fk, s.fk_conditions(c.loads), &s.guess.fk, fo);
    }
  }
  if (s.summary.status == IkStatus::invalid_input) throw InputError(s.summary.message);
  const bool have = !s.alpha.empty();
  const bool chk_ok = have && chk.summary.ok();
  const Pose cf = chk_ok ? (c.target.frame == IkFrame::tip ? chk.tip : chk.rings.back()) : Pose{};
  const double chk_pe = chk_ok ? (cf.p - c.target.p).norm() : NAN;
  const double chk_re = chk_ok ? (c.target.orientation ? rotation_angle_between(cf.R, c.target.R) : 0.0) : NAN;
  py::dict at;
  at["status"] = to_string(s.summary.status);
  at["converged"] = s.summary.ok();
  at["method"] = to_string(s.summary.method);
  at["target_frame"] = to_string(c.target.frame);
  at["target_position"] = to_array(c.target.p);
  at["target_rotation"] = c.target.orientation ? py::object(to_array(c.target.R)) : py::object(py::none());
  at["theta"] = to_array(s.theta);
  at["delta"] = to_array(s.delta);
  at["alpha"] = pairs_array(s.alpha);
  at["rod_displacements"] = rod_list(s.rod_displacements);
  at["feed"] = have ? s.feed : NAN;
  at["base_rotation"] = have ? s.base_rotation : NAN;
  at["mu"] = pairs_array(s.mu);
  at["reached_position"] = to_array(s.reached.p);
  at["reached_rotation"] = to_array(s.reached.R);
  at["position_error"] = s.position_error;
  at["rotation_error"] = s.rotation_error;
  at["check_status"] = have ? to_string(chk.summary.status) : "not_run";
  at["check_tip_position"] = chk_ok ? to_array(chk.tip.p) : nan_array({3});
  at["check_tip_rotation"] = chk_ok ? to_array(chk.tip.R) : nan_array({3, 3});
  at["check_ring_position"] = chk_ok ? to_array(chk.rings.back().p) : nan_array({3});
  at["check_ring_rotation"] = chk_ok ? to_array(chk.rings.back().R) : nan_array({3, 3});
  at["check_position_error"] = chk_pe;
  at["check_rotation_error"] = chk_re;
  py::dict ccd;
  ccd["status"] = to_string(cc.status);
  ccd["converged"] = cc.ok();
  ccd["message"] = cc.message;
  ccd["theta"] = to_array(cc.theta);
  ccd["delta"] = to_array(cc.delta);
  ccd["alpha"] = pairs_array(cc.alpha);
  ccd["rod_displacements"] = rod_list(cc.rod_displacements);
  ccd["feed"] = cc.feed;
  ccd["base_rotation"] = cc.base_rotation;
  ccd["reached_position"] = to_array(cc.reached.p);
  ccd["reached_rotation"] = to_array(cc.reached.R);
  ccd["position_error"] = cc.position_error;
  ccd["rotation_error"] = cc.rotation_error;
  at["cc"] = namespace_of(ccd);
  at["solver"] = ik_summary_dict(s.summary);
  auto res = std::make_shared<IkResult>();
  res->robot = rp;
  res->check_options = fo;
  if (have) res->check = std::move(chk);
  return make_result(res, at);
}

// ---- disks -----------------------------------------------------------------------------

std::vector<int> disks_of(const py::handle& h, int n) {
  std::vector<int> v;
  if (py::isinstance<py::int_>(h)) v = {h.cast<int>()};
  else if (py::isinstance<py::str>(h)) {
    for (double x : parse_quantity_list(h.cast<std::string>(), Dimension::dimensionless, "disks")) {
      v.push_back(static_cast<int>(x));
      if (v.back() != x) throw InputError("disks: " + format_exact(x) + " is not a positive integer");
    }
  } else v = h.cast<std::vector<int>>();
  for (int k : v) {
    if (k < 1) throw InputError("disks: \"" + std::to_string(k) + "\" is not a positive integer");
  }
  if (v.size() == 1 && n > 1) v.assign(n, v[0]);
  if (static_cast<int>(v.size()) != n) {
    throw InputError("disks: " + std::to_string(v.size()) + " values for " + std::to_string(n) + " segments");
  }
  return v;
}

py::object disks(const py::object& robot_arg, const SolveArgs& a, const py::object& disks_arg,
                 int samples, const py::object& disk_tolerance, const py::object& max_step) {
  const std::shared_ptr<const Robot> rp = robot_of(robot_arg);
  const Robot& robot = *rp;
  const Conditions c = conditions_from_args(robot, a);
  const std::vector<int> layout = disks_of(disks_arg, robot.num_segments());
  FkOptions fo = options_from_args(a);
  if (!given(a.steps)) fo.steps_per_region = 200;  // reference accuracy, as vcmap disks
  DiskOptions dopt;
  if (given(disk_tolerance)) {
    dopt.tolerance = quantity(disk_tolerance, Dimension::dimensionless, "disk_tolerance");
    if (!(dopt.tolerance > 0)) throw InputError("disk_tolerance: must be > 0");
  }
  if (given(max_step)) {
    dopt.max_step = quantity(max_step, Dimension::length, "max_step");
    if (!(dopt.max_step > 0)) throw InputError("max_step: " + text_of(max_step) + " must be > 0");
  }
  if (samples < 2) throw InputError("samples: " + std::to_string(samples) + ": expected at least 2");
  DiskComparison cmp;
  std::string err;
  bool valid = false;
  double secs = 0;
  {
    py::gil_scoped_release nogil;
    const auto t0 = std::chrono::steady_clock::now();
    valid = compare_disks_vcm(robot, c, DiskLayout{layout}, fo, dopt, samples, &cmp, &err);
    secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  if (!valid) throw InputError("configuration: " + err);
  const bool ok = cmp.ok();
  const bool dok = cmp.disks.summary.ok();
  py::dict at;
  at["status"] = ok ? "converged" : "not_converged";
  at["converged"] = ok;
  at["disks_per_segment"] = layout;
  at["length"] = cmp.length;
  at["samples"] = to_array(cmp.samples);
  py::dict v;
  v["status"] = to_string(cmp.vcm.summary.status);
  v["tip_position"] = to_array(cmp.vcm.tip.p);
  v["tip_rotation"] = to_array(cmp.vcm.tip.R);
  v["shape"] = points_array(cmp.vcm.shape);
  v["solver"] = summary_dict(cmp.vcm.summary);
  at["vcm"] = namespace_of(v);
  py::dict d;
  d["status"] = to_string(cmp.disks.summary.status);
  d["unknowns"] = cmp.disks.unknowns;
  d["tip_position"] = dok ? to_array(cmp.disks.tip.p) : nan_array({3});
  d["tip_rotation"] = dok ? to_array(cmp.disks.tip.R) : nan_array({3, 3});
  d["shape"] = dok ? points_array(cmp.disks.shape) : nan_array({static_cast<py::ssize_t>(cmp.samples.size()), 3});
  d["disk_positions"] = dok ? py::object(positions_array(cmp.disks.disks)) : py::object(py::none());
  d["disk_rotations"] = dok ? py::object(rotations_array(cmp.disks.disks)) : py::object(py::none());
  py::list rods;
  if (dok) {
    for (std::size_t k = 0; k < cmp.disks.rod_points.size(); ++k) {
      py::dict rd;
      rd["base_force"] = to_array(cmp.disks.base_force[k]);
      rd["base_moment"] = to_array(cmp.disks.base_moment[k]);
      rd["length"] = cmp.disks.rod_length[k];
      rd["points"] = points_array(cmp.disks.rod_points[k]);
      rods.append(rd);
    }
  }
  d["rods"] = rods;
  d["max_torsion"] = cmp.disks.max_torsion;
  d["solver"] = summary_dict(cmp.disks.summary);
  at["disk_model"] = namespace_of(d);
  at["tip_distance"] = ok ? cmp.tip_distance : NAN;
  at["tip_percent"] = ok ? cmp.tip_percent : NAN;
  at["tip_angle"] = ok ? cmp.tip_angle : NAN;
  at["tip_twist"] = ok ? cmp.tip_twist : NAN;
  at["shape_max"] = ok ? cmp.shape_max : NAN;
  at["shape_mean"] = ok ? cmp.shape_mean : NAN;
  at["shape_error"] = to_array(cmp.shape_error);
  at["seconds"] = secs;
  return make_result(std::make_shared<DisksResult>(), at);
}

std::string result_repr(const py::object& self) {
  std::string s = "<vcmap.";
  s.append(py::str(py::type::handle_of(self).attr("__name__")).cast<std::string>());
  for (const char* key : {"status", "method", "tip_position", "theta", "feed", "directional_stiffness",
                          "discrepancy_position", "position_error", "tip_distance"}) {
    if (!py::hasattr(self, key)) continue;
    s.append(" ").append(key).append("=").append(py::repr(self.attr(key)).cast<std::string>());
  }
  s.append(">");
  return s;
}

}  // namespace

void bind_solves(py::module_& m) {
  py::class_<Result, std::shared_ptr<Result>>(m, "Result", py::dynamic_attr(),
                                              "Base of the result objects: attributes, to_dict(), repr.")
      .def("to_dict", [](const py::object& self) { return py::dict(self.attr("__dict__")); },
           "The attributes as a dict (a copy).")
      .def("__repr__", &result_repr);
  py::class_<FkResult, Result, std::shared_ptr<FkResult>>(m, "FkResult", py::dynamic_attr(), R"doc(Result of vcmap.fk.

status ("converged", "max_iterations", "diverged"), converged; VC model: tip_position (3,)
[m], tip_rotation (3, 3), ring_positions (n, 3) [m], ring_rotations (n, 3, 3), rings (list of
{position, rotation}), n0 (3,) [N] and m0 (3,) [N m] at s = 0 (world), mu (n, 2) [1/m],
alpha (n, 2) [rad], feed [m], base_rotation [rad], assumption3_error [-]; CC model:
cc_tip_position, cc_tip_rotation, cc_ring_positions, cc_theta, cc_delta; discrepancy_position
[m], discrepancy_angle [rad], discrepancy_shape [m] (max over `sigma`, 101 samples);
solver (dict: status, iterations, integrations, jacobian_evaluations, initial_residual,
residual, message); seconds: wall-clock time of the C++ work (solve, CC, discrepancy).
Built when first read (one recording integration; as vcmap fk --json and the studies):
rod_forces [N] (tension > 0, the actuator's force), rod_max_strain [1] (largest surface
strain |eps| + d/2 |u|), rod_max_strain_arc [m] (where), rod_max_stress [Pa]: lists per
segment, one (m_i,) array each, rods in config order; the verdict against the robot's
`limits:`: feasible (bool), limit_margin (smallest relative margin, < 0 violated, inf
without limits), binding_limit ("none", "rod_strain", "rod_force", "rod_displacement",
"feed", "bend_angle"). Dexterity (one AD integration and the tip compliance):
manipulability (Yoshikawa, of d p_tip / d alpha), inverse_condition (0..1),
actuation_jacobian (6, 2n) d[p; theta]/d alpha, principal_stiffness (3,) [N/m] ascending.
Physical outputs are NaN (and feasible False) when the solve did not converge.)doc")
      .def("__getattr__",
           [](const py::object& self, const std::string& name) {
             const FkResult& r = self.cast<const FkResult&>();
             return analysed_attr(self, *r.robot, &r.solution, r.options, name,
                                  [&] { return r.lazy(name); });
           })
      .def("__dir__", [](const py::object& self) { return lazy_dir(self, FkResult::lazy_names()); })
      .def("to_dict", [](const py::object& self) { return lazy_dict(self, FkResult::lazy_names()); },
           "The attributes as a dict (a copy; builds every attribute, incl. rod loads and dexterity).")
      .def("shape", &fk_shape, py::arg("samples") = py::none(),
           "VC backbone positions (K, 3) [m] at normalised arc lengths sigma in [0, 1] over stem, "
           "segments and end effector: samples=K evenly spaced, or a sequence of sigma "
           "(default: the 101 samples of `sigma`).")
      .def("cc_shape", &fk_cc_shape, py::arg("samples") = py::none(),
           "The CC model's backbone positions (K, 3) [m] at the same samples as shape().");
  py::class_<StiffnessResult, Result, std::shared_ptr<StiffnessResult>>(m, "StiffnessResult", py::dynamic_attr(),
      R"doc(Result of vcmap.stiffness.

status, converged (the FK solve), ok (compliance evaluated), message, tip_position,
tip_rotation; compliance (6, 6) C = d[p; theta]/d[F; M] (world, SI: m/N, m/(N m), rad/N,
rad/(N m)); stiffness (6, 6) = C^-1 or None when C is singular (rigid directions);
directional_stiffness (3,) k_a = 1/C_aa [N/m], inf for rigid directions; asymmetry;
stability (dict: stable, conservative, min_stiffness_eigenvalue, rigid_directions,
jacobian_det_sign, reference_det_sign, message); ring_compliance {ring: (6, 6)};
lumped (None, or the lumped-rod figures with lumped=True: compliance, stiffness,
directional_stiffness, stability, couple [N m], couple_model, orientation_error,
tip_position, K_B [N m^2], K_E [N], ok, message); solver.)doc");
  py::class_<IkResult, Result, std::shared_ptr<IkResult>>(m, "IkResult", py::dynamic_attr(),
      R"doc(Result of vcmap.ik.

status ("converged", "unreachable", "max_iterations"), converged, method; the VC
actuation (of the closest pose found when not converged): theta, delta (n,) [rad], alpha
(n, 2) [rad], rod_displacements (list per segment, [m], < 0 pulled), feed [m],
base_rotation [rad], mu (n, 2) [1/m]; reached_position / reached_rotation of the target
frame in the solver's model, position_error [m], rotation_error [rad]; the FK check of
the answer (as vcmap ik): check_status, check_tip_position, check_tip_rotation,
check_ring_position, check_ring_rotation, check_position_error [m],
check_rotation_error [rad]; cc: the CC model's IK answer (status, theta, delta, alpha,
rod_displacements, feed, base_rotation, reached_position, reached_rotation,
position_error, rotation_error, message); solver (dict).
At the FK check's solve, built when first read (NaN / infeasible without a converged
check): rod_forces, rod_max_strain, rod_max_strain_arc, rod_max_stress, feasible,
limit_margin, binding_limit; manipulability, inverse_condition, actuation_jacobian,
principal_stiffness (as FkResult).)doc")
      .def("__getattr__",
           [](const py::object& self, const std::string& name) {
             const IkResult& r = self.cast<const IkResult&>();
             return analysed_attr(self, *r.robot, &r.check, r.check_options, name, [&]() -> py::object {
               throw py::attribute_error("'IkResult' object has no attribute '" + name + "'");
             });
           })
      .def("__dir__", [](const py::object& self) { return lazy_dir(self, {}); })
      .def("to_dict", [](const py::object& self) { return lazy_dict(self, {}); },
           "The attributes as a dict (a copy; builds every attribute, incl. rod loads and dexterity).");
  py::class_<DisksResult, Result, std::shared_ptr<DisksResult>>(m, "DisksResult", py::dynamic_attr(),
      R"doc(Result of vcmap.disks (VCM vs the discrete-disk reference model).

status ("converged" when both converged, else "not_converged"), converged,
disks_per_segment, length [m], samples (K,) normalised arc lengths; vcm (status,
tip_position, tip_rotation, shape (K, 3), solver); disk_model (status, unknowns,
tip_position, tip_rotation, shape (K, 3), disk_positions (D, 3), disk_rotations (D, 3, 3),
rods (list of {base_force, base_moment, length, points}), max_torsion [rad/m], solver);
tip_distance [m], tip_percent [%], tip_angle [rad], tip_twist [rad], shape_max [m],
shape_mean [m], shape_error (K,) [m]; seconds (wall clock).)doc");

  m.def(
      "fk",
      [](const py::object& robot, py::object theta, py::object delta, py::object rods, py::object feed,
         py::object base_rotation, py::object tip_force, py::object tip_moment,
         py::object distributed_force, py::object distributed_moment, py::object ring_force,
         py::object ring_moment, py::object steps, py::object integrator, py::object jacobian,
         py::object tolerance, py::object samples) {
        SolveArgs a{theta, delta, rods, feed, base_rotation, tip_force, tip_moment, distributed_force,
                    distributed_moment, ring_force, ring_moment, steps, integrator, jacobian, tolerance};
        return fk(robot, a, samples);
      },
      py::arg("robot") = py::none(), py::kw_only(), VCMAP_ACTUATION_ARGS, VCMAP_LOAD_ARGS,
      VCMAP_SOLVER_ARGS, py::arg("samples") = py::none(),
      (std::string(R"doc(Forward kinematics of one configuration (vcmap fk): the VC tip pose, the CC
tip pose and their discrepancy. Returns a vcmap.FkResult (see its help).

  vcmap.fk(theta=["60deg", "30deg"], delta=[0, "90deg"], feed="40mm", tip_force=[0, "20g", 0])

samples: the shape samples of discrepancy_shape and FkResult.shape() (default 101
evenly spaced over the whole robot, as the CLI).)doc") + kConditionsDoc).c_str());

  m.def(
      "stiffness",
      [](const py::object& robot, py::object theta, py::object delta, py::object rods, py::object feed,
         py::object base_rotation, py::object tip_force, py::object tip_moment,
         py::object distributed_force, py::object distributed_moment, py::object ring_force,
         py::object ring_moment, py::object steps, py::object integrator, py::object jacobian,
         py::object tolerance, py::object rings, bool lumped, bool follower_couple) {
        SolveArgs a{theta, delta, rods, feed, base_rotation, tip_force, tip_moment, distributed_force,
                    distributed_moment, ring_force, ring_moment, steps, integrator, jacobian, tolerance};
        return stiffness(robot, a, rings, lumped, follower_couple);
      },
      py::arg("robot") = py::none(), py::kw_only(), VCMAP_ACTUATION_ARGS, VCMAP_LOAD_ARGS,
      VCMAP_SOLVER_ARGS, py::arg("rings") = py::none(), py::arg("lumped") = false,
      py::arg("follower_couple") = false,
      (std::string(R"doc(Tip compliance, stiffness and elastic stability of one configuration
(vcmap stiffness), by the implicit function theorem on the exact shooting Jacobian.
Returns a vcmap.StiffnessResult (see its help).

rings: ring indices 1..n whose transfer compliance d[p_i; theta_i]/d[F_tip; M_tip] is wanted.
lumped=True: also the lumped Cosserat rod (one-segment robots, feed 0); follower_couple:
its actuation couple turns with the tip.)doc") + kConditionsDoc).c_str());

  m.def(
      "ik",
      [](const py::object& robot, py::object target_position, py::object target_rotation,
         py::object target_frame, py::object position_only, py::object method, py::object feed,
         py::object base_rotation, py::object tip_force, py::object tip_moment,
         py::object distributed_force, py::object distributed_moment, py::object ring_force,
         py::object ring_moment, py::object steps, py::object integrator, py::object jacobian,
         py::object tolerance, py::object position_tolerance, py::object rotation_tolerance,
         py::object max_feed, py::object max_iterations, py::object refine) {
        SolveArgs a{py::none(), py::none(), py::none(), feed, base_rotation, tip_force, tip_moment,
                    distributed_force, distributed_moment, ring_force, ring_moment, steps, integrator,
                    jacobian, tolerance};
        IkArgs k{target_position, target_rotation, target_frame, position_only, method,
                 position_tolerance, rotation_tolerance, max_feed, max_iterations, refine};
        return ik(robot, a, k);
      },
      py::arg("robot") = py::none(), py::kw_only(), py::arg("target_position") = py::none(),
      py::arg("target_rotation") = py::none(), py::arg("target_frame") = "tip",
      py::arg("position_only") = false, py::arg("method") = "auto", VCMAP_LOAD_ARGS, VCMAP_SOLVER_ARGS,
      py::arg("position_tolerance") = py::none(), py::arg("rotation_tolerance") = py::none(),
      py::arg("max_feed") = py::none(), py::arg("max_iterations") = py::none(), py::arg("refine") = true,
      R"doc(Inverse kinematics of one target (vcmap ik): the VC actuation, feed and base
rotation, the CC model's answer for the same target, and the FK check of the result.
Returns a vcmap.IkResult (see its help).

  vcmap.ik(target_position=["20mm", "-10mm", "90mm"], tip_force=[0, "20g", 0])

target_position (3,) [m] (required); target_rotation (3, 3) (default identity);
target_frame "tip" | "ring" (ring n); position_only; method "auto" | "tip-to-base" | "dls";
feed, base_rotation: fixed values [m], [rad], or None = free (solved for);
tip_force, tip_moment, distributed_force, distributed_moment, ring_force, ring_moment:
loads as in vcmap.fk; position_tolerance [m] (default 1 nm), rotation_tolerance [rad]
(default 1e-8), max_feed [m], max_iterations (default 50), refine (polish a tip-to-base
answer on the FK model, default True); steps, integrator, jacobian, tolerance (of the FK
solves inside, default 1e-11). Numbers SI, strings with unit suffixes. An unreachable
target is a status ("unreachable", the closest pose found), not an exception.)doc");

  m.def(
      "disks",
      [](const py::object& robot, py::object theta, py::object delta, py::object rods, py::object feed,
         py::object base_rotation, py::object tip_force, py::object tip_moment,
         py::object distributed_force, py::object distributed_moment, py::object ring_force,
         py::object ring_moment, py::object steps, py::object integrator, py::object jacobian,
         py::object tolerance, py::object disks_arg, int samples, py::object disk_tolerance,
         py::object max_step) {
        SolveArgs a{theta, delta, rods, feed, base_rotation, tip_force, tip_moment, distributed_force,
                    distributed_moment, ring_force, ring_moment, steps, integrator, jacobian, tolerance};
        return disks(robot, a, disks_arg, samples, disk_tolerance, max_step);
      },
      py::arg("robot") = py::none(), py::kw_only(), VCMAP_ACTUATION_ARGS, VCMAP_LOAD_ARGS,
      VCMAP_SOLVER_ARGS, py::arg("disks") = 10, py::arg("samples") = 41,
      py::arg("disk_tolerance") = py::none(), py::arg("max_step") = py::none(),
      (std::string(R"doc(The VCM against the discrete-disk multi-rod Cosserat reference model (vcmap
disks, the paper's Fig. 8) for one configuration. Returns a vcmap.DisksResult.

disks: disks per segment incl. its end disk (int or one per segment, default 10);
samples: shape samples (default 41); disk_tolerance (default 1e-6); max_step: largest RK4
step along a rod [m] (default length/96). The VCM uses 200 steps per region unless
`steps` is given. The disk model needs feed 0 and no distributed moment.)doc") + kConditionsDoc).c_str());
}

}  // namespace vcmap::py_bind
