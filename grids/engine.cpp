#include "grids/engine.hpp"

#include <omp.h>
#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/partitioner.h>
#include <tbb/task_arena.h>

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>
#include <limits>
#include <mutex>
#include <thread>

#include "core/solvers/cc.hpp"
#include "core/solvers/cc_ik.hpp"
#include "core/model/conditions.hpp"
#include "core/numerics/newton.hpp"
#include "core/solvers/ik.hpp"
#include "core/reference/lumped_rod.hpp"
#include "core/solvers/dexterity.hpp"
#include "core/solvers/rod_loads.hpp"
#include "core/solvers/stiffness.hpp"
#include "grids/engine_internal.hpp"
#include "grids/output_catalogue.hpp"
#include "grids/row_queue.hpp"

namespace vcmap::grid {

namespace {

constexpr std::size_t kNone = std::numeric_limits<std::size_t>::max();

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// Manipulability, inverse condition and principal stiffnesses of point j from its
/// converged FK solution `sol` (FK studies: the point's; IK studies: at its IK actuation).
/// `sws` is the worker's stiffness workspace, rebuilt when the design changes.
void store_dexterity(const OutputSlots& C, const std::vector<std::size_t>& vpp, const Robot& robot, Workspace& ws,
                     std::optional<StiffnessWorkspace>& sws, std::size_t& sws_design, std::size_t design,
                     const FkSolution& sol, const FkOptions& opt, RowResult* out, std::size_t j) {
  if (C.manipulability < 0) return;
  const Dexterity d = dexterity(robot, ws, sol, opt);
  if (d.ok) {
    out->columns[C.manipulability].f64[j] = d.manipulability;
    out->columns[C.inverse_condition].f64[j] = d.inverse_condition;
  }
  if (sws_design != design || !sws) {
    sws.emplace(robot);
    sws_design = design;
  }
  Compliance cm;
  if (!vcm_compliance(robot, *sws, sol, opt, StiffnessOptions{}, &cm)) return;
  const Eigen::Vector3d k = principal_stiffness(cm.C);
  double* p = out->columns[C.principal_stiffness].f64.data() + j * vpp[C.principal_stiffness];
  p[0] = k.x(), p[1] = k.y(), p[2] = k.z();
}

/// A point without a solution is infeasible, nothing binds (margin stays NaN).
void mark_infeasible(const OutputSlots& C, RowResult* out, std::size_t j) {
  if (C.feasible < 0) return;
  out->columns[C.feasible].u8[j] = 0;
  out->columns[C.binding].u8[j] = static_cast<std::uint8_t>(LimitKind::none);
}

/// The rod loads [rod] and the limit verdict of point j. `sol` is the converged FK
/// solution of the point (FK studies) or of its IK actuation (IK studies), or null when
/// there is none: the point is then infeasible, margin NaN, binding none.
void store_rod_loads(const OutputSlots& C, const std::vector<std::size_t>& vpp, const Robot& robot,
                     const FkSolution* sol, const FkOptions& opt, RowResult* out, std::size_t j) {
  const bool want_loads = C.rod_force >= 0, want_limits = C.feasible >= 0;
  if (!want_loads && !want_limits) return;
  const RodLoads loads = sol ? rod_loads(robot, *sol, opt) : RodLoads{};
  if (want_loads && loads.ok) {
    double* f = out->columns[C.rod_force].f64.data() + j * vpp[C.rod_force];
    double* e = out->columns[C.rod_strain].f64.data() + j * vpp[C.rod_strain];
    double* a = out->columns[C.rod_strain_arc].f64.data() + j * vpp[C.rod_strain_arc];
    double* p = out->columns[C.rod_stress].f64.data() + j * vpp[C.rod_stress];
    for (const auto& seg : loads.segments)
      for (const RodLoad& r : seg) *f++ = r.force, *e++ = r.max_strain, *a++ = r.max_strain_arc, *p++ = r.max_stress;
  }
  if (!want_limits) return;
  const Feasibility fz = sol ? evaluate_limits(robot, robot.spec().limits, loads, sol->alpha, sol->conditions.feed)
                             : Feasibility{false, kNaN, LimitKind::none};
  out->columns[C.feasible].u8[j] = fz.feasible ? 1 : 0;
  out->columns[C.margin].f64[j] = fz.margin;
  out->columns[C.binding].u8[j] = static_cast<std::uint8_t>(fz.binding);
}

/// The conditions ramped by lambda in [0, 1] from the straight, unloaded state.
ResolvedConditions ramped(const ResolvedConditions& rc, double lambda) {
  ResolvedConditions r = rc;
  for (auto& a : r.alpha) a *= lambda;
  for (auto& f : r.ring_force) f *= lambda;
  for (auto& m : r.ring_moment) m *= lambda;
  r.tip_force *= lambda;
  r.tip_moment *= lambda;
  r.f_e *= lambda;
  r.l_e *= lambda;
  return r;
}

using detail::unravel;

/// Recycles row buffers so that a run allocates at most queue + threads + 1 of them.
class RowPool {
 public:
  std::unique_ptr<RowResult> take() {
    std::lock_guard<std::mutex> lock(mutex_);
    if (free_.empty()) return std::make_unique<RowResult>();
    std::unique_ptr<RowResult> r = std::move(free_.back());
    free_.pop_back();
    return r;
  }
  void give(std::unique_ptr<RowResult> r) {
    std::lock_guard<std::mutex> lock(mutex_);
    free_.push_back(std::move(r));
  }

 private:
  std::mutex mutex_;
  std::vector<std::unique_ptr<RowResult>> free_;
};

}  // namespace

const char* to_string(Backend b) { return b == Backend::tbb ? "tbb" : "openmp"; }

std::optional<Backend> parse_backend(std::string_view text) {
  if (text == "tbb") return Backend::tbb;
  if (text == "openmp" || text == "omp") return Backend::openmp;
  return std::nullopt;
}

std::string describe_failures(StudyKind kind, const std::array<std::size_t, 4>& counts) {
  std::string s;
  for (int k = 1; k < 4; ++k) {
    if (counts[k] == 0) continue;
    s += (s.empty() ? "" : ", ") + std::to_string(counts[k]) + " " + status_name(kind, k);
  }
  return s.empty() ? std::string("none") : s;
}

// output_layout(): grids/output_catalogue.cpp.

void RowResult::reset(const StudySchema& layout) {
  assign(layout);
  status_counts.fill(0);
}

// ---- Engine internals ----------------------------------------------------------------


/// A load set by magnitude and/or direction angles.
struct Engine::LoadPlan {
  LoadKind kind = LoadKind::tip_force;
  int ring = -1;
  int mag_axis = -1, mag_param = -1;
  int polar_axis = -1, polar_param = -1;
  int az_axis = -1, az_param = -1;
  double mag0 = 0;            ///< magnitude when not swept [SI]
  Eigen::Vector3d dir0 = Eigen::Vector3d::UnitY();  ///< direction when no angle is swept
  double polar0 = 0, az0 = 0; ///< angles of dir0 [rad]
};

/// Per-thread state: the FK workspace and, for designs built on the fly, the robot.
struct Engine::Worker {
  explicit Worker(const Robot& base, bool base_scales) : ws(base), ws_design(base_scales ? 0 : kNone) {}
  Workspace ws;
  std::size_t ws_design;  ///< design whose residual/unknown scales ws holds
  std::optional<Robot> lazy;
  std::size_t lazy_design = kNone;
  std::string lazy_error;
  std::vector<std::size_t> idx;
  /// Compliance buffers, rebuilt when the design changes (they hold the design's scales
  /// and its unloaded reference determinant sign).
  std::optional<StiffnessWorkspace> sws;
  std::size_t sws_design = kNone;
  Compliance compliance;
  /// IK buffers of the current design (IK studies).
  std::optional<IkWorkspace> iws;
  std::size_t iws_design = kNone;
  /// The run's shared chains of row starts, FK or IK studies' (nullptr: compute_row, no
  /// cache).
  detail::RowStarts* starts = nullptr;
  detail::IkRowStarts* ik_starts = nullptr;
};

namespace {

/// The loads an axis sets by magnitude and/or direction angles (Plan: Engine::LoadPlan),
/// one plan per load, starting from the fixed load of the study's conditions.
template <typename Plan>
std::vector<Plan> plan_loads(const Study& study, int segments) {
  std::vector<Plan> plans;
  for (std::size_t a = 0; a < study.axes.size(); ++a) {
    const GridAxis& ax = study.axes[a];
    for (std::size_t m = 0; m < ax.params.size(); ++m) {
      const Parameter& p = ax.params[m];
      const LoadPart part = parameter_family(p.target).load_part;
      if (part == LoadPart::none || part == LoadPart::component) continue;
      auto it = std::find_if(plans.begin(), plans.end(), [&](const Plan& l) {
        return l.kind == p.load && l.ring == p.segment;
      });
      if (it == plans.end()) {
        Plan l;
        l.kind = p.load;
        l.ring = p.segment;
        Loads fixed = study.conditions.loads;
        size_ring_loads(fixed, l.kind, segments);
        const Eigen::Vector3d v = load_vector(fixed, l.kind, l.ring);
        l.mag0 = v.norm();
        l.dir0 = l.mag0 > 0 ? Eigen::Vector3d(v / l.mag0) : Eigen::Vector3d::UnitY();
        plans.push_back(l);
        it = std::prev(plans.end());
      }
      const int ai = static_cast<int>(a), mi = static_cast<int>(m);
      if (part == LoadPart::magnitude) {
        it->mag_axis = ai, it->mag_param = mi;
        it->dir0 = p.direction;
      } else if (part == LoadPart::polar) {
        it->polar_axis = ai, it->polar_param = mi;
      } else {
        it->az_axis = ai, it->az_param = mi;
      }
    }
  }
  for (Plan& l : plans) {
    l.polar0 = std::acos(std::clamp(l.dir0.z(), -1.0, 1.0));
    l.az0 = std::atan2(l.dir0.y(), l.dir0.x());
  }
  return plans;
}

}  // namespace

Engine::Engine(Study study)
    : study_(std::move(study)), layout_(output_layout(study_)), base_robot_(study_.robot, study_.robot_source),
      cols_(std::make_unique<Columns>()) {
  if (study_.axes.empty()) throw InputError(study_.source + ": a study needs at least one axis");
  Columns& c = *cols_;
  bind_output_slots(layout_, &c);
  for (const Variable& v : layout_.variables) c.vpp.push_back(layout_.values_per_point(v));
  for (std::size_t a = 0; a < study_.axes.size(); ++a) {
    const GridAxis& ax = study_.axes[a];
    for (std::size_t m = 1; m < ax.params.size(); ++m) {
      c.zips.push_back({layout_.index(ax.params[m].name), static_cast<int>(a), static_cast<int>(m)});
    }
  }

  const int K = study_.outputs.recorded_samples();
  for (int k = 0; k < K; ++k) samples_.push_back(static_cast<double>(k) / (K - 1));
  fk_outputs_.shape_samples = samples_;
  fk_outputs_.assumption3 = study_.outputs.assumption3;

  load_plans_ = plan_loads<LoadPlan>(study_, base_robot_.num_segments());

  // Design combinations: mixed radix over the axes with a design parameter.
  for (std::size_t a = 0; a < study_.axes.size(); ++a) {
    const GridAxis& ax = study_.axes[a];
    if (std::any_of(ax.params.begin(), ax.params.end(), [](const Parameter& p) { return is_design(p.target); })) {
      design_axes_.push_back(static_cast<int>(a));
      design_count_ *= ax.size();
    }
  }
  if (!design_axes_.empty() && design_count_ <= kMaxCachedDesigns) {
    designs_.resize(design_count_);
    design_errors_.resize(design_count_);
    std::vector<std::size_t> idx(study_.axes.size(), 0);
    for (std::size_t d = 0; d < design_count_; ++d) {
      std::size_t rest = d;
      for (std::size_t k = design_axes_.size(); k-- > 0;) {
        const std::size_t n = study_.axes[design_axes_[k]].size();
        idx[design_axes_[k]] = rest % n;
        rest /= n;
      }
      try {
        designs_[d].emplace(design_spec(idx), "design");
      } catch (const InputError& e) {
        design_errors_[d] = e.what();
        if (invalid_designs_++ == 0) first_design_error_ = e.what();
      }
    }
  }
}

Engine::~Engine() = default;

std::size_t Engine::design_index(const std::vector<std::size_t>& idx) const {
  std::size_t d = 0;
  for (int a : design_axes_) d = d * study_.axes[a].size() + idx[a];
  return d;
}

RobotSpec Engine::design_spec(const std::vector<std::size_t>& idx) const {
  RobotSpec spec = study_.robot;
  // Each design parameter through its registry family; those that depend on other design
  // values (stem_stiffness_rel_rod) afterwards.
  for (const bool late : {false, true}) {
    for (int a : design_axes_) {
      const GridAxis& ax = study_.axes[a];
      for (std::size_t m = 0; m < ax.params.size(); ++m) {
        const Parameter& p = ax.params[m];
        const ParameterFamily& f = parameter_family(p.target);
        if (f.set_design && f.after_other_designs == late) f.set_design(p, ax.values[m][idx[a]], study_.robot, &spec);
      }
    }
  }
  return spec;
}

void Engine::apply_conditions(const Robot& robot, const std::vector<std::size_t>& idx,
                              Conditions* c) const {
  // Actuation, operating conditions and load components through their registry families.
  for (std::size_t a = 0; a < study_.axes.size(); ++a) {
    const GridAxis& ax = study_.axes[a];
    for (std::size_t m = 0; m < ax.params.size(); ++m) {
      const Parameter& p = ax.params[m];
      const ParameterFamily& f = parameter_family(p.target);
      if (f.set_condition) f.set_condition(robot, p, ax.values[m][idx[a]], c);
    }
  }
  // Loads by magnitude and direction angles.
  Loads& L = c->loads;
  for (const LoadPlan& l : load_plans_) {
    size_ring_loads(L, l.kind, robot.num_segments());
    auto value = [&](int axis, int param, double fallback) {
      return axis < 0 ? fallback : study_.axes[axis].values[param][idx[axis]];
    };
    const double mag = value(l.mag_axis, l.mag_param, l.mag0);
    Eigen::Vector3d dir = l.dir0;
    if (l.polar_axis >= 0 || l.az_axis >= 0) {
      const double th = value(l.polar_axis, l.polar_param, l.polar0);
      const double ph = value(l.az_axis, l.az_param, l.az0);
      dir = Eigen::Vector3d(std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph), std::cos(th));
    }
    load_vector(L, l.kind, l.ring) = mag * dir;
  }
}

bool Engine::point_conditions(std::size_t flat, RobotSpec* robot, Conditions* conditions,
                              std::string* error) const {
  std::vector<std::size_t> idx(study_.axes.size());
  unravel(flat, study_.axes, study_.axes.size(), &idx);
  *robot = design_axes_.empty() ? study_.robot : design_spec(idx);
  try {
    const Robot r(*robot, "design");
    *conditions = study_.conditions;
    apply_conditions(r, idx, conditions);
  } catch (const InputError& e) {
    if (error) *error = e.what();
    return false;
  }
  return true;
}

const Robot* Engine::point_robot(Worker& w, std::size_t* design) const {
  *design = 0;
  if (design_axes_.empty()) return &base_robot_;
  *design = design_index(w.idx);
  if (!designs_.empty()) return designs_[*design] ? &*designs_[*design] : nullptr;
  if (w.lazy_design != *design) {
    w.lazy_design = *design;
    try {
      w.lazy.emplace(design_spec(w.idx), "design");
    } catch (const InputError&) {
      w.lazy.reset();
    }
  }
  return w.lazy ? &*w.lazy : nullptr;
}

IkConditions Engine::ik_conditions(const Robot& robot, const std::vector<std::size_t>& idx) const {
  Conditions c = study_.conditions;
  c.feed = study_.ik.feed;
  c.base_rotation = study_.ik.base_rotation;
  apply_conditions(robot, idx, &c);  // loads, and feed / base rotation axes
  const IkStudy& k = study_.ik;
  TargetPose pose{k.position, k.tilt, k.tilt_azimuth, k.roll};
  for (std::size_t a = 0; a < study_.axes.size(); ++a) {
    const GridAxis& ax = study_.axes[a];
    for (std::size_t m = 0; m < ax.params.size(); ++m) {
      const ParameterFamily& f = parameter_family(ax.params[m].target);
      if (f.set_pose) f.set_pose(ax.values[m][idx[a]], &pose);
    }
  }
  IkConditions ic;
  ic.target.p = pose.position;
  ic.target.R = target_orientation(pose.tilt, pose.azimuth, pose.roll);
  ic.target.orientation = k.orientation;
  ic.target.frame = k.frame;
  ic.feed = c.feed;
  ic.base_rotation = c.base_rotation;
  ic.loads = c.loads;
  return ic;
}

bool Engine::point_ik_conditions(std::size_t flat, RobotSpec* robot, IkConditions* conditions,
                                 std::string* error) const {
  std::vector<std::size_t> idx(study_.axes.size());
  unravel(flat, study_.axes, study_.axes.size(), &idx);
  *robot = design_axes_.empty() ? study_.robot : design_spec(idx);
  try {
    const Robot r(*robot, "design");
    *conditions = ik_conditions(r, idx);
  } catch (const InputError& e) {
    if (error) *error = e.what();
    return false;
  }
  return true;
}

void Engine::store_compliance(Worker& w, const Robot& robot, std::size_t design, const FkSolution& sol,
                              RowResult* out, std::size_t j) const {
  const Columns& C = *cols_;
  if (C.compliance < 0) return;
  if (w.sws_design != design || !w.sws) {
    w.sws.emplace(robot);
    w.sws_design = design;
  }
  // NaN outputs when the compliance cannot be evaluated (non-finite derivatives).
  if (!vcm_compliance(robot, *w.sws, sol, study_.solver, StiffnessOptions{}, &w.compliance)) return;
  const Compliance& cm = w.compliance;
  double* d = out->columns[C.compliance].f64.data() + j * C.vpp[C.compliance];
  for (int r = 0; r < 6; ++r)
    for (int c = 0; c < 6; ++c) d[6 * r + c] = cm.C(r, c);  // [twist, wrench]
  double* k = out->columns[C.k_dir].f64.data() + 3 * j;
  k[0] = cm.directional.x(), k[1] = cm.directional.y(), k[2] = cm.directional.z();
  out->columns[C.stable].u8[j] = cm.stability.stable ? 1 : 0;
  out->columns[C.min_eig].f64[j] = cm.stability.min_stiffness_eigenvalue;
}

namespace {
/// The scaled shifted residual (|p(0)| / L, inf norm) above which an IK row's warm start
/// begins at the cold guess plus the previous point's offset from its own cold guess
/// (IkGuess::cold_offset_above). Measured on small_ik.yaml (15 mm between targets,
/// shifted residual about 0.2): converged points from 11.5 to 8.3 integrations; the IK
/// benchmark's grid (2 mm, about 0.03) keeps the shifted start (the offset one took 5.51
/// integrations there against 5.16, and the cold guesses cost time).
constexpr double kIkColdOffsetAbove = 0.1;
/// The iteration budget of an IK row's predicted start: its successes take 1-3 (measured
/// on configs/studies/ik_*.yaml), and one that fails beyond the reachable set should not
/// cost a whole solve before the unpredicted starts.
constexpr int kIkPredictedIterations = 8;
/// An IK row's predicted starts begin once the chain holds this many points (degree 3)
/// and its last unpredicted point took more than kIkPredictAbove integrations: where the
/// shifted residual's step does well (an unloaded row, 1-4 integrations a point) or the
/// row is coarse (15 mm steps), a low-degree extrapolation was worse than that step
/// (measured: 8.3 -> 11.3 integrations per converged point on 9-point rows with the
/// predictor from 2 points on), and on fine loaded rows (2 mm) it is better from 4
/// points on (4.9 -> 2.9).
constexpr int kIkPredictAfterPoints = 4;
constexpr int kIkPredictAbove = 4;
}  // namespace

detail::IkRowStart Engine::ik_row_start_guess(std::size_t row, Worker& w) const {
  detail::IkRowStart start;
  const std::optional<std::size_t> parent = row_start_parent(row);
  if (!parent) return start;
  if (w.ik_starts && w.ik_starts->find(*parent, &start)) return start;
  RowResult scratch;
  solve_ik_row(*parent, w, &scratch, &start);  // caches it too
  return start;
}

void Engine::solve_ik_row(std::size_t row, Worker& w, RowResult* out, detail::IkRowStart* first) const {
  const std::vector<GridAxis>& axes = study_.axes;
  const std::size_t A = axes.size();
  const std::size_t Lrow = first ? std::min<std::size_t>(study_.row_length(), 1) : study_.row_length();
  const Columns& C = *cols_;
  const IkOptions& opt = study_.ik.options;
  // The first point starts where the previous row's first point converged (IK, CC
  // command and stiffness chains: detail::IkRowStart), computed before w.idx is set (it
  // may solve that point on this worker).
  detail::IkRowStart start = ik_row_start_guess(row, w);
  out->reset(layout_);
  out->row = row;
  w.idx.assign(A, 0);
  unravel(row, axes, A - 1, &w.idx);

  auto f64 = [&](int var, std::size_t j) { return out->columns[var].f64.data() + j * C.vpp[var]; };
  auto put1 = [&](int var, std::size_t j, double v) {
    if (var >= 0) *f64(var, j) = v;
  };
  auto put_segments = [&](int var, std::size_t j, const std::vector<double>& v) {
    if (var < 0) return;
    double* d = f64(var, j);
    for (double x : v) *d++ = x;
  };
  auto put_rods = [&](int var, std::size_t j, const std::vector<Eigen::VectorXd>& rods) {
    if (var < 0) return;
    double* d = f64(var, j);
    for (const Eigen::VectorXd& q : rods)
      for (Eigen::Index k = 0; k < q.size(); ++k) *d++ = q[k];
  };
  auto frame_pose = [&](const FkSolution& f) -> const Pose& {
    return study_.ik.frame == IkFrame::tip || f.rings.empty() ? f.tip : f.rings.back();
  };

  IkGuess guess;
  bool have_guess = false;
  if (start.ik) {
    guess = std::move(*start.ik);
    have_guess = true;
  }
  // The IK chain's predictor (detail::RowPredictor) on the tip-to-base unknowns
  // (mu_1, mu_2, feed), in the row parameter.
  detail::RowPredictor ik_pred;
  bool ik_predict = true;  // false after a predicted start failed in this row
  int last_plain = 0;      // integrations of the row's last point solved unpredicted
  auto ik_unknowns = [](const IkGuess& g, Eigen::VectorXd* z) {
    if (g.method != IkMethod::tip_to_base || g.mu.size() != 2) return false;
    z->resize(5);
    *z << g.mu[0], g.mu[1], g.feed;
    return true;
  };
  // Chains of the VC FK solves at the CC actuation (cc_command) and at the IK actuation
  // (stiffness), each with the FK rows' predictor and carried Jacobian in the row
  // parameter.
  detail::FkChain cmd_chain, stiff_chain;
  for (auto [chain, g] : {std::pair{&cmd_chain, &start.cmd}, std::pair{&stiff_chain, &start.stiff}}) {
    if (!*g) continue;
    chain->guess = std::move(**g);
    chain->have = true;
  }
  // What this row's first point leaves for the next row's (cached, and in *first).
  detail::IkRowStart next_start;
  auto put_start = [&](std::size_t j) {
    if (j != 0) return;
    if (w.ik_starts) w.ik_starts->put(row, first_of_last_outer(row), next_start);
    if (first) *first = next_start;
  };
  const std::vector<double>& row_values = axes[A - 1].values[0];
  auto row_value = [&](std::size_t j) { return j < row_values.size() ? row_values[j] : kNaN; };
  // FK of `c` at point j on the point's robot along `chain` (solve_chained_fk; at j = 0
  // chained from the previous row, with a fresh Jacobian as FK rows do); at j = 0 its
  // converged solution goes to *start0.
  auto fk_at = [&](std::size_t j, const Robot& robot, const Conditions& c, detail::FkChain* chain,
                   std::optional<FkGuess>* start0) {
    ResolvedConditions rc;
    std::string err;
    if (!resolve_conditions(robot, c, &rc, &err)) {
      chain->reset();
      return FkSolution{};
    }
    int iterations = 0, integrations = 0;
    FkSolution f = solve_chained_fk(robot, w.iws->fk, rc, FkOutputs{}, row_value(j), row_value(j + 1),
                                    j == 0, chain, &iterations, &integrations);
    if (j == 0 && f.summary.ok()) *start0 = f.as_guess();
    return f;
  };
  for (std::size_t j = 0; j < Lrow; ++j) {
    w.idx[A - 1] = j;
    for (const Columns::Zip& z : C.zips) put1(z.var, j, axes[z.axis].values[z.param][w.idx[z.axis]]);
    std::size_t design = 0;
    const Robot* robot = point_robot(w, &design);
    if (robot == nullptr) {
      out->columns[C.status].u8[j] = static_cast<std::uint8_t>(IkStatus::invalid_input);
      if (C.cc_status >= 0) out->columns[C.cc_status].u8[j] = static_cast<std::uint8_t>(IkStatus::invalid_input);
      if (C.iterations >= 0) out->columns[C.iterations].i32[j] = 0;
      if (C.integrations >= 0) out->columns[C.integrations].i32[j] = 0;
      ++out->status_counts[static_cast<int>(IkStatus::invalid_input)];
      have_guess = false;
      ik_pred.reset();
      cmd_chain.reset();
      stiff_chain.reset();
      mark_infeasible(C, out, j);
      put_start(j);  // empty
      continue;
    }
    if (w.iws_design != design || !w.iws) {
      w.iws.emplace(*robot);
      w.iws_design = design;
      if (j > 0) {  // guesses of another robot (a row start is of this point's robot)
        have_guess = false;
        ik_pred.reset();
        cmd_chain.reset();
        stiff_chain.reset();
      }
    }
    const IkConditions ic = ik_conditions(*robot, w.idx);

    // Warm start from the previous point; a cold start (CC guess, continuation) otherwise
    // or when the warm solve does not converge.
    int iterations = 0, integrations = 0;
    IkSolution sol;
    bool ok = false;
    bool predicted_now = false;
    if (have_guess && ik_predict && ik_pred.size() >= kIkPredictAfterPoints &&
        last_plain > kIkPredictAbove) {
      // A predicted start (its residual unknown), without the solve's own cold fallback:
      // if it fails, the starts below as without the predictor (past the reachable set a
      // prediction extrapolates out of it, and its closest pose was up to 0.43 mm worse).
      Eigen::VectorXd z;
      if (ik_unknowns(guess, &z) && ik_pred.predict(row_value(j), &z)) {
        IkGuess predicted = guess;
        predicted.mu[0] = z.segment<2>(0);
        predicted.mu[1] = z.segment<2>(2);
        predicted.feed = std::clamp(z[4], 0.0, opt.max_feed);
        predicted.residual.resize(0);
        IkOptions po = opt;
        po.cold_fallback = false;
        po.max_iterations = std::min(opt.max_iterations, kIkPredictedIterations);
        sol = solve_ik(*robot, *w.iws, ic, &predicted, po);
        iterations += sol.summary.iterations, integrations += sol.summary.integrations;
        ok = sol.summary.ok();
        // Rows too coarse for the extrapolation: no more predictions in this row.
        ik_predict = ok;
        predicted_now = true;
      }
    }
    if (have_guess && !ok) {
      // Without the solve's own cold fallback: the cold start below is the same pipeline
      // (it ran twice for a failed warm start: small_ik 98.8 -> 82.5 integrations per
      // point, every other output bit-identical).
      IkOptions wo = opt;
      wo.cold_fallback = false;
      sol = solve_ik(*robot, *w.iws, ic, &guess, wo);
      iterations += sol.summary.iterations, integrations += sol.summary.integrations;
      ok = sol.summary.ok();
    }
    if (!ok) {
      IkSolution cold = solve_ik(*robot, *w.iws, ic, nullptr, opt);
      iterations += cold.summary.iterations, integrations += cold.summary.integrations;
      // Keep the warm result when the cold one is no better (e.g. both unreachable).
      if (!have_guess || cold.summary.ok() || !(sol.position_error <= cold.position_error)) sol = std::move(cold);
      ok = sol.summary.ok();
    }
    const IkStatus status = sol.summary.status;
    out->columns[C.status].u8[j] = static_cast<std::uint8_t>(status);
    ++out->status_counts[static_cast<int>(status)];
    if (C.iterations >= 0) out->columns[C.iterations].i32[j] = iterations;
    if (C.integrations >= 0) out->columns[C.integrations].i32[j] = integrations;
    if (status != IkStatus::invalid_input) {
      put1(C.residual, j, sol.summary.residual >= 0 ? sol.summary.residual : kNaN);
      // Converged or not, the actuation is that of the pose reached (the closest one).
      put1(C.pos_err, j, sol.position_error);
      put1(C.rot_err, j, sol.rotation_error);
      put_segments(C.theta, j, sol.theta);
      put_segments(C.delta, j, sol.delta);
      put1(C.feed, j, sol.feed);
      put1(C.phi, j, sol.base_rotation);
      put_rods(C.rods, j, sol.rod_displacements);
      if (C.reached >= 0) {
        double* d = f64(C.reached, j);
        d[0] = sol.reached.p.x(), d[1] = sol.reached.p.y(), d[2] = sol.reached.p.z();
      }
      if (C.reached_rot >= 0) {
        double* d = f64(C.reached_rot, j);
        for (int r = 0; r < 3; ++r)
          for (int c = 0; c < 3; ++c) d[3 * r + c] = sol.reached.R(r, c);  // [xyz, body_axis]
      }
    }
    have_guess = ok && study_.cold.warm_start;
    if (have_guess) {
      guess = sol.as_guess();
      // The row's warm start (issue 18): for a far next target, from its cold guess plus
      // this point's offset from its own cold guess.
      guess.cold_offset_above = kIkColdOffsetAbove;
      if (j == 0) next_start.ik = guess;
      Eigen::VectorXd z;
      if (!predicted_now) last_plain = integrations;
      if (ik_unknowns(guess, &z)) {
        ik_pred.push(row_value(j), z, integrations);
      } else {
        ik_pred.reset();
      }
    } else {
      ik_pred.reset();
    }

    const bool need_loads = C.rod_force >= 0 || C.feasible >= 0 || C.manipulability >= 0;
    if ((C.compliance >= 0 || need_loads) && ok) {
      // The tip compliance and rod loads at the IK solution: the FK at the IK actuation
      // (chained along the row), then the implicit-function compliance as in FK studies.
      const FkSolution f = fk_at(j, *robot, sol.fk_conditions(ic.loads), &stiff_chain, &next_start.stiff);
      if (f.summary.ok()) store_compliance(w, *robot, design, f, out, j);
      store_rod_loads(C, C.vpp, *robot, f.summary.ok() ? &f : nullptr, study_.solver, out, j);
      if (f.summary.ok()) {
        store_dexterity(C, C.vpp, *robot, w.iws->fk, w.sws, w.sws_design, design, f, study_.solver, out, j);
      }
    } else if (need_loads) {
      store_rod_loads(C, C.vpp, *robot, nullptr, study_.solver, out, j);
    }

    if (C.cc_status >= 0) {
      const CcIkSolution cc = solve_cc_ik(*robot, ic, opt);
      out->columns[C.cc_status].u8[j] = static_cast<std::uint8_t>(cc.status);
      if (cc.status != IkStatus::invalid_input) {
        put1(C.cc_pos_err, j, cc.position_error);
        put1(C.cc_rot_err, j, cc.rotation_error);
        put_segments(C.cc_theta, j, cc.theta);
        put_segments(C.cc_delta, j, cc.delta);
        put1(C.cc_feed, j, cc.feed);
        put1(C.cc_phi, j, cc.base_rotation);
        put_rods(C.cc_rods, j, cc.rod_displacements);
      }
      if (C.cmd_pos_err >= 0 && cc.ok()) {
        // The VC robot commanded with the CC actuation, under the same loads.
        Conditions fc;
        fc.actuation = Actuation::configuration(cc.theta, cc.delta);
        fc.feed = cc.feed;
        fc.base_rotation = cc.base_rotation;
        fc.loads = ic.loads;
        const FkSolution f = fk_at(j, *robot, fc, &cmd_chain, &next_start.cmd);
        if (f.summary.ok()) {
          const Pose& reached = frame_pose(f);
          put1(C.cmd_pos_err, j, (reached.p - ic.target.p).norm());
          if (C.cmd_rot_err >= 0) {
            put1(C.cmd_rot_err, j, Eigen::AngleAxisd(ic.target.R.transpose() * reached.R).angle());
          }
        }
      }
    }
    put_start(j);
  }
}

FkSolution Engine::solve_fk_point(const Robot& robot, Workspace& ws, const ResolvedConditions& rc,
                                  const FkOutputs& outputs, const FkGuess* guess, int* iterations,
                                  int* integrations) const {
  static const FkOutputs kNoOutputs{};
  auto attempt = [&](const ResolvedConditions& r, const FkGuess* g, const FkOutputs& o) {
    FkSolution s = solve_fk_resolved(robot, ws, r, g, study_.solver, o);
    *iterations += s.summary.iterations;
    *integrations += s.summary.integrations;
    return s;
  };
  FkSolution sol;
  bool ok = false;
  if (guess) {
    sol = attempt(rc, guess, outputs);
    ok = sol.summary.ok();
  }
  if (!ok) {
    sol = attempt(rc, nullptr, outputs);
    ok = sol.summary.ok();
  }
  for (std::size_t c = 0; !ok && c < study_.cold.continuation.size(); ++c) {
    const int stages = study_.cold.continuation[c];
    FkGuess g;
    bool have = false;
    for (int k = 1; k <= stages; ++k) {
      const bool last = k == stages;
      sol = attempt(last ? rc : ramped(rc, static_cast<double>(k) / stages), have ? &g : nullptr,
                    last ? outputs : kNoOutputs);
      if (!sol.summary.ok()) break;
      if (!last) {
        g = sol.as_guess();
        have = true;
      }
    }
    ok = sol.summary.ok();
  }
  return sol;
}

FkSolution Engine::solve_chained_fk(const Robot& robot, Workspace& ws, const ResolvedConditions& rc,
                                    const FkOutputs& outputs, double p, double p_next, bool first,
                                    detail::FkChain* chain, int* iterations, int* integrations) const {
  const bool chained = chain->have;
  // The row's predictor (engine_internal.hpp): an extrapolated start, whose residual is
  // then unknown, in place of the previous point's.
  if (chained && chain->pred.wanted() && chain->pred.predict(p, &chain->guess.x)) {
    chain->guess.solved_for.reset();
    chain->guess.residual.resize(0);
  }
  const int before = *integrations;
  FkSolution sol = solve_fk_point(robot, ws, rc, outputs, chained ? &chain->guess : nullptr,
                                  iterations, integrations);
  const bool ok = sol.summary.ok();

  // The carried Jacobian (engine_internal.hpp, JacobianDrift): the chain's first point
  // gives the first clean one (the LM's after a cold solve, a fresh coarse AD Jacobian
  // at a row start chained from the previous row); a chained point that needed
  // kRefreshAfter or more integrations a fresh one too (one dual integration, counted).
  constexpr int kRefreshAfter = 4;
  if (ok && study_.cold.warm_start) {
    if (!chain->drift.have_clean()) {
      if (first && chained) refresh_jacobian(robot, ws, rc, &sol, integrations);
      if (sol.jacobian.rows() == sol.x.size()) chain->drift.clean(p, sol.jacobian);
    } else if (chained && *integrations - before >= kRefreshAfter) {
      if (refresh_jacobian(robot, ws, rc, &sol, integrations)) chain->drift.clean(p, sol.jacobian);
    }
  }

  // The chain: the next point starts from this one, or cold after a failure.
  chain->have = ok && study_.cold.warm_start;
  if (!chain->have) {
    chain->reset();
    return sol;
  }
  chain->guess = sol.as_guess();
  chain->drift.carry(p, p_next, &chain->guess.jacobian);
  // The predictor gets x denoised by one quasi-Newton step from its own residual,
  // x - J^-1 r (no integration): the extrapolation amplifies the residual's noise.
  Eigen::VectorXd xs = sol.x;
  if (sol.jacobian.rows() == xs.size() && sol.jacobian.cols() == xs.size() &&
      sol.residual.size() == xs.size()) {
    const Eigen::VectorXd dx = numerics::lu_solve(sol.jacobian, sol.residual);  // (no heap LU)
    if (dx.allFinite()) xs -= dx;
  }
  chain->pred.push(p, xs, *integrations - before);
  return sol;
}

bool Engine::refresh_jacobian(const Robot& robot, Workspace& ws, const ResolvedConditions& rc,
                              FkSolution* sol, int* integrations) const {
  const FkOptions jopt = newton_jacobian_options(study_.solver);
  Eigen::MatrixXd J;
  ++*integrations;
  if (!exact_jacobian(robot, ws, rc, jopt, sol->x, &J)) return false;
  sol->jacobian = std::move(J);
  sol->jacobian_exact = jopt.steps_per_region == study_.solver.steps_per_region;
  return true;
}

bool Engine::chains_along(std::size_t axis) const {
  const std::size_t A = study_.axes.size();
  if (study_.kind != StudyKind::fk && study_.kind != StudyKind::ik) return false;
  if (!study_.cold.warm_start || axis + 1 >= A || study_.axes[axis].size() < 2) return false;
  if (std::find(design_axes_.begin(), design_axes_.end(), static_cast<int>(axis)) != design_axes_.end()) return false;
  // IK rows chain along target positions only: from another orientation or other loads
  // the previous row's solution is a worse start than the cold guess (measured on the
  // paper robot: 14 integrations against 5 after a 15 deg tilt, 17-22 against 13 from
  // 10 g to 30 g at the tip, 6-7 against 10 from 6 mm away).
  if (study_.kind == StudyKind::ik) {
    for (const Parameter& p : study_.axes[axis].params) {
      if (p.target != Target::target_x && p.target != Target::target_y && p.target != Target::target_z) return false;
    }
  }
  return true;
}

bool Engine::first_of_last_outer(std::size_t row) const {
  const std::size_t A = study_.axes.size();
  return A < 2 || row % study_.axes[A - 2].size() == 0;
}

std::optional<std::size_t> Engine::row_start_parent(std::size_t row) const {
  // Rows are C-ordered over the outer axes: row - 1 is the previous index of the last
  // outer axis, row - n that of the one before it (n = the last outer axis's size).
  const std::size_t A = study_.axes.size();
  constexpr std::size_t K = detail::RowStarts::kLength;
  if (A < 2 || !chains_along(A - 2)) return std::nullopt;
  const std::size_t n = study_.axes[A - 2].size();
  if ((row % n) % K != 0) return row - 1;
  if (A >= 3 && chains_along(A - 3) && ((row / n) % study_.axes[A - 3].size()) % K != 0) return row - n;
  return std::nullopt;
}

std::optional<FkGuess> Engine::row_start_guess(std::size_t row, Worker& w) const {
  const std::optional<std::size_t> parent = row_start_parent(row);
  if (!parent) return std::nullopt;
  std::optional<FkGuess> g;
  if (w.starts && w.starts->find(*parent, &g)) return g;
  g = row_start(*parent, w);
  if (w.starts) w.starts->put(*parent, first_of_last_outer(*parent), g);
  return g;
}

const Robot* Engine::fk_point_problem(Worker& w, std::size_t* design, ResolvedConditions* rc) const {
  const Robot* robot = point_robot(w, design);
  if (robot == nullptr) return nullptr;
  if (w.ws_design != *design) {
    shooting_scales(*robot, &w.ws.xscale, &w.ws.rscale);
    w.ws_design = *design;
  }
  Conditions cond = study_.conditions;
  apply_conditions(*robot, w.idx, &cond);
  std::string err;
  if (!resolve_conditions(*robot, cond, rc, &err)) return nullptr;
  return robot;
}

std::optional<FkGuess> Engine::row_start(std::size_t row, Worker& w) const {
  const std::optional<FkGuess> g = row_start_guess(row, w);
  const std::size_t A = study_.axes.size();
  w.idx.assign(A, 0);
  unravel(row, study_.axes, A - 1, &w.idx);
  std::size_t design = 0;
  ResolvedConditions rc;
  const Robot* robot = fk_point_problem(w, &design, &rc);
  if (robot == nullptr) return std::nullopt;
  int iterations = 0, integrations = 0;
  FkSolution sol = solve_fk_point(*robot, w.ws, rc, fk_outputs_, g ? &*g : nullptr, &iterations, &integrations);
  if (!sol.summary.ok()) return std::nullopt;
  // As the row does at its first point: a chained start gets a fresh Jacobian.
  if (g && study_.cold.warm_start) refresh_jacobian(*robot, w.ws, rc, &sol, &integrations);
  return sol.as_guess();
}

void Engine::solve_row(std::size_t row, Worker& w, RowResult* out) const {
  if (study_.kind == StudyKind::ik) {
    solve_ik_row(row, w, out);
    return;
  }
  if (study_.kind == StudyKind::disks) {
    solve_disk_row(row, &w.idx, out);
    return;
  }
  const std::vector<GridAxis>& axes = study_.axes;
  const std::size_t A = axes.size();
  const std::size_t Lrow = study_.row_length();
  const Columns& C = *cols_;
  const FkOptions& opt = study_.solver;
  out->reset(layout_);
  out->row = row;

  auto f64 = [&](int var, std::size_t j) { return out->columns[var].f64.data() + j * C.vpp[var]; };
  auto put3 = [&](int var, std::size_t j, const Eigen::Vector3d& v) {
    if (var < 0) return;
    double* d = f64(var, j);
    d[0] = v.x(), d[1] = v.y(), d[2] = v.z();
  };
  auto put33 = [&](double* d, const Eigen::Matrix3d& R) {
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) d[3 * r + c] = R(r, c);  // [xyz, body_axis]
  };
  auto put1 = [&](int var, std::size_t j, double v) {
    if (var >= 0) *f64(var, j) = v;
  };
  // The first point starts from the previous row's first point (detail::RowStarts).
  detail::FkChain chain;
  if (std::optional<FkGuess> start = row_start_guess(row, w)) {
    chain.guess = std::move(*start);
    chain.have = true;
  }
  std::size_t prev_design = kNone;
  const std::vector<double>& row_values = axes[A - 1].values[0];
  auto row_value = [&](std::size_t j) { return j < row_values.size() ? row_values[j] : kNaN; };
  w.idx.assign(A, 0);
  unravel(row, axes, A - 1, &w.idx);
  for (std::size_t j = 0; j < Lrow; ++j) {
    w.idx[A - 1] = j;
    for (const Columns::Zip& z : C.zips) put1(z.var, j, axes[z.axis].values[z.param][w.idx[z.axis]]);
    auto invalid = [&]() {
      out->columns[C.status].u8[j] = static_cast<std::uint8_t>(SolveStatus::invalid_input);
      if (C.iterations >= 0) out->columns[C.iterations].i32[j] = 0;
      if (C.integrations >= 0) out->columns[C.integrations].i32[j] = 0;
      ++out->status_counts[static_cast<int>(SolveStatus::invalid_input)];
      chain.reset();
      mark_infeasible(C, out, j);
      if (j == 0 && w.starts) w.starts->put(row, first_of_last_outer(row), std::nullopt);
    };

    // The robot of this point (a design combination), its scales in the workspace and its
    // conditions: the same setup as a row start's (row_start()), so that the two agree.
    std::size_t design = 0;
    ResolvedConditions rc;
    const Robot* robot = fk_point_problem(w, &design, &rc);
    if (robot == nullptr) {
      invalid();  // resets the chain, predictor included
      continue;
    }
    if (design != prev_design && chain.have && j > 0) {
      // The guess's residual belongs to another robot: keep only x and the Jacobian.
      chain.guess.solved_for.reset();
      chain.guess.residual.resize(0);
    }
    if (design != prev_design) {
      chain.pred.reset();
      chain.drift.reset();
    }
    prev_design = design;

    // Warm start from the previous point (at j = 0: the previous row's first point); else
    // cold, then continuation; the chain moves on to the next point.
    int iterations = 0, integrations = 0;
    const FkSolution sol = solve_chained_fk(*robot, w.ws, rc, fk_outputs_, row_value(j),
                                            j + 1 < Lrow ? row_value(j + 1) : kNaN, j == 0, &chain,
                                            &iterations, &integrations);
    const bool ok = sol.summary.ok();
    if (j == 0 && w.starts) {
      w.starts->put(row, first_of_last_outer(row), ok ? std::optional<FkGuess>(sol.as_guess()) : std::nullopt);
    }

    const SolveStatus status = sol.summary.status;
    out->columns[C.status].u8[j] = static_cast<std::uint8_t>(status);
    ++out->status_counts[static_cast<int>(status)];
    if (C.iterations >= 0) out->columns[C.iterations].i32[j] = iterations;
    if (C.integrations >= 0) out->columns[C.integrations].i32[j] = integrations;
    put1(C.residual, j, sol.summary.residual >= 0 ? sol.summary.residual : kNaN);

    // Inputs and the CC model are valid whatever the VC solve did.
    if (C.rods >= 0) {
      double* d = f64(C.rods, j);
      for (const Eigen::VectorXd& q : rod_displacements_from_alpha(*robot, rc.alpha)) {
        for (Eigen::Index k = 0; k < q.size(); ++k) *d++ = q[k];
      }
    }
    CcSolution cc;
    const bool need_cc = C.cc_tip >= 0 || C.d_pos >= 0;
    if (need_cc) {
      cc = solve_cc(*robot, rc, samples_);
      put3(C.cc_tip, j, cc.tip.p);
      if (C.cc_rot >= 0) put33(f64(C.cc_rot, j), cc.tip.R);
      if (C.cc_shape >= 0) {
        double* d = f64(C.cc_shape, j);
        for (const Eigen::Vector3d& p : cc.shape) *d++ = p.x(), *d++ = p.y(), *d++ = p.z();
      }
    }
    if (ok) {
      put3(C.tip, j, sol.tip.p);
      if (C.tip_rot >= 0) put33(f64(C.tip_rot, j), sol.tip.R);
      if (C.ring_pos >= 0) {
        double* d = f64(C.ring_pos, j);
        for (const Pose& r : sol.rings) *d++ = r.p.x(), *d++ = r.p.y(), *d++ = r.p.z();
      }
      if (C.ring_rot >= 0) {
        double* d = f64(C.ring_rot, j);
        for (const Pose& r : sol.rings) put33(d, r.R), d += 9;
      }
      if (C.shape >= 0) {
        double* d = f64(C.shape, j);
        for (const Eigen::Vector3d& p : sol.shape) *d++ = p.x(), *d++ = p.y(), *d++ = p.z();
      }
      if (C.d_pos >= 0) {
        const Discrepancy dd = discrepancy(sol, cc);
        put1(C.d_pos, j, dd.position);
        put1(C.d_ang, j, dd.angle);
        put1(C.d_shape, j, dd.shape);
      }
      put1(C.a3, j, sol.assumption3_error);
      store_compliance(w, *robot, design, sol, out, j);
      store_rod_loads(C, C.vpp, *robot, &sol, opt, out, j);
      store_dexterity(C, C.vpp, *robot, w.ws, w.sws, w.sws_design, design, sol, opt, out, j);
      if (C.lumped_k >= 0) {
        const LumpedComparison lc =
            compare_with_lumped_rod(*robot, sol, LumpedRodOptions{}, StiffnessOptions{});
        if (lc.ok) {
          put3(C.lumped_k, j, lc.compliance.directional);
          put1(C.lumped_err, j, lc.match.orientation_error);
        }
      }
    } else {
      store_rod_loads(C, C.vpp, *robot, nullptr, opt, out, j);
    }
  }
}

void Engine::compute_row(std::size_t row, RowResult* out) const {
  Worker w(base_robot_, design_axes_.empty());
  solve_row(row, w, out);
}

RunSummary Engine::run_all(const EngineOptions& options, const RowSink& sink,
                           const ProgressFn& progress, const std::atomic<bool>* stop) const {
  std::vector<std::size_t> rows(study_.row_count());
  for (std::size_t r = 0; r < rows.size(); ++r) rows[r] = r;
  return run(rows, options, sink, progress, stop);
}

RunSummary Engine::run(const std::vector<std::size_t>& rows, const EngineOptions& options,
                       const RowSink& sink, const ProgressFn& progress,
                       const std::atomic<bool>* stop) const {
  for (std::size_t r : rows) {
    if (r >= study_.row_count()) {
      throw std::out_of_range("Engine::run: row " + std::to_string(r) + " >= row count " +
                              std::to_string(study_.row_count()));
    }
  }
  return run_impl(&rows, nullptr, rows.size(), options, sink, progress, stop);
}

RunSummary Engine::run(const RowSource& next, std::size_t rows_hint, const EngineOptions& options,
                       const RowSink& sink, const ProgressFn& progress,
                       const std::atomic<bool>* stop) const {
  return run_impl(nullptr, &next, rows_hint, options, sink, progress, stop);
}

RunSummary Engine::run_impl(const std::vector<std::size_t>* rows_in, const RowSource* next,
                            std::size_t rows_total, const EngineOptions& options, const RowSink& sink,
                            const ProgressFn& progress, const std::atomic<bool>* stop) const {
  using clock = std::chrono::steady_clock;
  const auto t0 = clock::now();
  const int threads = options.threads > 0
                          ? options.threads
                          : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  const std::size_t capacity = options.queue_rows > 0 ? options.queue_rows : 2 * threads + 2;
  static const std::vector<std::size_t> kNoRows;
  const std::vector<std::size_t>& rows = rows_in ? *rows_in : kNoRows;
  // Pull-based runs: the next row under a lock (the source need not be thread-safe).
  std::mutex source_mutex;
  bool source_done = false;
  auto pull = [&]() -> std::optional<std::size_t> {
    std::lock_guard<std::mutex> lock(source_mutex);
    if (source_done) return std::nullopt;
    std::optional<std::size_t> r = (*next)();
    if (!r) {
      source_done = true;
    } else if (*r >= study_.row_count()) {
      source_done = true;
      throw std::out_of_range("Engine::run: row " + std::to_string(*r) + " >= row count " +
                              std::to_string(study_.row_count()));
    }
    return r;
  };

  BoundedQueue<std::unique_ptr<RowResult>> queue(capacity);
  RowPool pool;
  std::atomic<bool> halt{false};
  std::mutex error_mutex;
  std::exception_ptr worker_error;
  const bool base_scales = design_axes_.empty();

  auto stopping = [&] {
    return halt.load(std::memory_order_relaxed) || (stop && stop->load(std::memory_order_relaxed));
  };
  // The chain of row starts (detail::RowStarts), shared by the workers.
  detail::RowStarts starts(4 * static_cast<std::size_t>(threads) + 16);
  detail::IkRowStarts ik_starts(4 * static_cast<std::size_t>(threads) + 16);
  auto do_row = [&](std::size_t r, Worker& w) {
    if (stopping()) return;
    try {
      w.starts = &starts;
      w.ik_starts = &ik_starts;
      std::unique_ptr<RowResult> res = pool.take();
      solve_row(r, w, res.get());
      if (options.encode) options.encode(*res);
      queue.push(std::move(res));  // false only after a sink error: the row is dropped
    } catch (...) {
      std::lock_guard<std::mutex> lock(error_mutex);
      if (!worker_error) worker_error = std::current_exception();
      halt = true;
    }
  };

  // Pull-based runs: a worker takes rows from the source until it ends (or the run stops).
  auto drain = [&](Worker& w) {
    while (!stopping()) {
      std::optional<std::size_t> r;
      try {
        r = pull();
      } catch (...) {
        std::lock_guard<std::mutex> lock(error_mutex);
        if (!worker_error) worker_error = std::current_exception();
        halt = true;
      }
      if (!r) break;
      do_row(*r, w);
    }
  };

  std::thread producer([&] {
    try {
      if (options.backend == Backend::tbb) {
        tbb::task_arena arena(threads);
        tbb::enumerable_thread_specific<Worker> workers(
            [&] { return Worker(base_robot_, base_scales); });
        arena.execute([&] {
          if (next) {
            // One long-lived task per thread, each pulling rows until the source ends.
            tbb::parallel_for(
                0, threads,
                [&](int) { drain(workers.local()); },
                tbb::simple_partitioner());
            return;
          }
          tbb::parallel_for(
              tbb::blocked_range<std::size_t>(0, rows.size(), 1),
              [&](const tbb::blocked_range<std::size_t>& range) {
                Worker& w = workers.local();
                for (std::size_t i = range.begin(); i != range.end(); ++i) do_row(rows[i], w);
              },
              tbb::simple_partitioner());
        });
      } else {
        // One workspace per OpenMP thread, indexed by its thread number.
        std::vector<Worker> workers;
        workers.reserve(threads);
        for (int t = 0; t < threads; ++t) workers.emplace_back(base_robot_, base_scales);
        const long count = static_cast<long>(rows.size());
#pragma omp parallel num_threads(threads)
        {
          Worker& w = workers[omp_get_thread_num()];
          if (next) {
            drain(w);
          } else {
#pragma omp for schedule(dynamic, 1)
            for (long i = 0; i < count; ++i) do_row(rows[i], w);
          }
        }
      }
    } catch (...) {
      std::lock_guard<std::mutex> lock(error_mutex);
      if (!worker_error) worker_error = std::current_exception();
      halt = true;
    }
    queue.close();
  });

  RunSummary sum;
  sum.threads = threads;
  sum.backend = options.backend;
  Progress pr;
  pr.rows_total = rows_total;
  pr.points_total = rows_total * study_.row_length();
  std::exception_ptr sink_error;
  while (true) {
    std::unique_ptr<RowResult> item;
    const auto got = queue.pop_for(&item, std::chrono::milliseconds(200));
    if (got == BoundedQueue<std::unique_ptr<RowResult>>::Pop::closed) break;
    if (sink_error) {
      if (item) pool.give(std::move(item));
      continue;
    }
    try {
      if (got == BoundedQueue<std::unique_ptr<RowResult>>::Pop::item) {
        sink(*item);
        ++pr.rows_done;
        pr.points_done += study_.row_length();
        for (int s = 0; s < 4; ++s) pr.status_counts[s] += item->status_counts[s];
        pool.give(std::move(item));
      }
      if (progress) {
        pr.elapsed = std::chrono::duration<double>(clock::now() - t0).count();
        progress(pr);
      }
    } catch (...) {
      sink_error = std::current_exception();
      halt = true;
      queue.close();
    }
  }
  producer.join();
  if (sink_error) std::rethrow_exception(sink_error);
  if (worker_error) std::rethrow_exception(worker_error);
  sum.rows_done = pr.rows_done;
  sum.points_done = pr.points_done;
  sum.status_counts = pr.status_counts;
  sum.wall_seconds = std::chrono::duration<double>(clock::now() - t0).count();
  sum.interrupted = next ? !source_done : pr.rows_done < rows.size();
  sum.queue_high_water = queue.high_water();
  return sum;
}

}  // namespace vcmap::grid
