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

#include "core/cc.hpp"
#include "core/cc_ik.hpp"
#include "core/conditions.hpp"
#include "core/ik.hpp"
#include "core/lumped_rod.hpp"
#include "core/stiffness.hpp"
#include "grids/row_queue.hpp"

namespace vcmap::grid {

namespace {

constexpr std::size_t kNone = std::numeric_limits<std::size_t>::max();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// CF flag_values / flag_meanings of a status-like variable.
void set_flags(Variable* v, std::vector<std::uint8_t> values, std::string meanings) {
  v->extra_attrs.emplace_back("flag_values", std::move(values));
  v->extra_attrs.emplace_back("flag_meanings", std::move(meanings));
}

Eigen::Vector3d& load_ref(Loads& L, LoadKind kind, int ring) {
  switch (kind) {
    case LoadKind::tip_force: return L.tip_force;
    case LoadKind::tip_moment: return L.tip_moment;
    case LoadKind::ring_force: return L.ring_force[ring];
    case LoadKind::ring_moment: return L.ring_moment[ring];
    case LoadKind::distributed_force: return L.distributed_force;
    case LoadKind::distributed_moment: return L.distributed_moment;
  }
  return L.tip_force;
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

/// C-order indices of flat index `flat` over `sizes`.
void unravel(std::size_t flat, const std::vector<GridAxis>& axes, std::size_t count,
             std::vector<std::size_t>* idx) {
  for (std::size_t a = count; a-- > 0;) {
    const std::size_t n = axes[a].size();
    (*idx)[a] = flat % n;
    flat /= n;
  }
}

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

StudySchema output_layout(const Study& s) {
  StudySchema L;
  for (const GridAxis& a : s.axes) {
    Axis ax;
    ax.name = a.name;
    ax.values = a.values.front();
    ax.units = a.params.front().units;
    ax.long_name = a.params.front().long_name;
    if (a.zipped()) {
      ax.long_name += " (zipped with";
      for (std::size_t m = 1; m < a.params.size(); ++m) ax.long_name += " " + a.params[m].name;
      ax.long_name += ")";
    }
    L.axes.push_back(std::move(ax));
  }
  const OutputSelection& o = s.outputs;
  const int n = static_cast<int>(s.robot.segments.size());
  auto dim = [&](const std::string& name) -> const TrailingDim* {
    for (const TrailingDim& d : L.trailing)
      if (d.name == name) return &d;
    return nullptr;
  };
  auto need = [&](const std::string& name) {
    if (dim(name)) return;
    TrailingDim d;
    d.name = name;
    if (name == "xyz") {
      d.labels = {"x", "y", "z"};
      d.long_name = "world frame component";
    } else if (name == "body_axis") {
      d.labels = {"x_b", "y_b", "z_b"};
      d.long_name = "body frame axis (column of the rotation matrix)";
    } else if (name == "ring") {
      for (int i = 1; i <= n; ++i) d.coords.push_back(i);
      d.units = "1";
      d.long_name = "ring number (end ring of segment i)";
    } else if (name == "sample") {
      const int K = o.shape_samples;
      for (int k = 0; k < K; ++k) d.coords.push_back(static_cast<double>(k) / (K - 1));
      d.units = "1";
      d.long_name = "normalised arc length s / (l + sum L_i + L_ee)";
    } else if (name == "rod") {
      for (int i = 0; i < n; ++i)
        for (std::size_t j = 0; j < s.robot.segments[i].rods.size(); ++j)
          d.labels.push_back("seg" + std::to_string(i + 1) + "_rod" + std::to_string(j + 1));
      d.long_name = "backbone rod (segment, rod)";
    } else if (name == "segment") {
      for (int i = 1; i <= n; ++i) d.coords.push_back(i);
      d.units = "1";
      d.long_name = "segment number";
    } else if (name == "twist") {
      d.labels = {"dp_x", "dp_y", "dp_z", "dtheta_x", "dtheta_y", "dtheta_z"};
      d.long_name = "tip displacement and small rotation, world frame (rows of C)";
    } else if (name == "wrench") {
      d.labels = {"F_x", "F_y", "F_z", "M_x", "M_y", "M_z"};
      d.long_name = "tip force and moment, world frame (columns of C)";
    }
    d.size = d.labels.empty() ? d.coords.size() : d.labels.size();
    L.trailing.push_back(std::move(d));
  };
  auto var = [&](std::string name, ValueType type, std::vector<std::string> trailing,
                 std::string units, std::string long_name) {
    Variable v;
    v.name = std::move(name);
    v.type = type;
    for (const std::string& t : trailing) need(t);
    v.trailing = std::move(trailing);
    v.units = std::move(units);
    v.long_name = std::move(long_name);
    L.variables.push_back(std::move(v));
    return &L.variables.back();
  };
  auto zipped = [&] {
    for (const GridAxis& a : s.axes) {
      for (std::size_t m = 1; m < a.params.size(); ++m) {
        const Parameter& p = a.params[m];
        var(p.name, ValueType::f64, {}, p.units, p.long_name + " (zipped with " + a.name + ")");
      }
    }
  };
  auto flags = [](StudyKind kind) {
    std::string m;
    for (int k = 0; k < 4; ++k) m += std::string(k ? " " : "") + status_name(kind, k);
    return m;
  };
  if (s.kind == StudyKind::ik) {
    // Which of feed and base rotation the IK solves for (free: no fixed value, no axis).
    bool feed_free = !s.ik.feed, phi_free = !s.ik.base_rotation;
    for (const GridAxis& a : s.axes)
      for (const Parameter& p : a.params) {
        if (p.target == Target::feed) feed_free = false;
        if (p.target == Target::base_rotation) phi_free = false;
      }
    const bool orient = s.ik.orientation;
    const std::string frame = s.ik.frame == IkFrame::tip ? "tip" : "end ring n";
    Variable* st = var("status", ValueType::u8, {}, "", "status of the VC inverse kinematics (reachability)");
    set_flags(st, {0, 1, 2, 3}, flags(StudyKind::ik));
    if (o.solver) {
      var("iterations", ValueType::i32, {}, "1", "VC IK iterations (all attempts at the point)");
      var("integrations", ValueType::i32, {}, "1", "ODE integrations of the VC IK (all attempts at the point)");
      var("residual", ValueType::f64, {}, "1", "final scaled residual of the VC IK, max norm");
    }
    var("position_error", ValueType::f64, {}, "m",
        "VC IK: distance of the reached " + frame + " from the target (closest pose when unreachable)");
    if (orient) {
      var("rotation_error", ValueType::f64, {}, "rad", "VC IK: angle between the reached and the target orientation");
    }
    if (o.actuation) {
      var("theta", ValueType::f64, {"segment"}, "rad", "VC IK: bending angle theta_i");
      var("delta", ValueType::f64, {"segment"}, "rad", "VC IK: bending direction delta_i");
      if (feed_free) var("feed", ValueType::f64, {}, "m", "VC IK: stem feed l");
      if (phi_free) var("base_rotation", ValueType::f64, {}, "rad", "VC IK: base rotation phi");
    }
    if (o.rod_displacements) {
      var("rod_displacement", ValueType::f64, {"rod"}, "m", "VC IK: rod displacement q = Q alpha (negative = pulled)");
    }
    if (o.tip) var("reached_position", ValueType::f64, {"xyz"}, "m", "VC IK: reached " + frame + " position, world frame");
    if (o.tip_rotation) {
      var("reached_rotation", ValueType::f64, {"xyz", "body_axis"}, "1", "VC IK: reached " + frame + " rotation matrix");
    }
    if (o.cc) {
      Variable* cs = var("cc_status", ValueType::u8, {}, "", "status of the CC inverse kinematics");
      set_flags(cs, {0, 1, 2, 3}, flags(StudyKind::ik));
      var("cc_position_error", ValueType::f64, {}, "m", "CC IK: distance of the CC " + frame + " from the target");
      if (orient) var("cc_rotation_error", ValueType::f64, {}, "rad", "CC IK: orientation error of the CC pose");
      if (o.actuation) {
        var("cc_theta", ValueType::f64, {"segment"}, "rad", "CC IK: bending angle theta_i");
        var("cc_delta", ValueType::f64, {"segment"}, "rad", "CC IK: bending direction delta_i");
        if (feed_free) var("cc_feed", ValueType::f64, {}, "m", "CC IK: stem feed l");
        if (phi_free) var("cc_base_rotation", ValueType::f64, {}, "rad", "CC IK: base rotation phi");
      }
      if (o.rod_displacements) {
        var("cc_rod_displacement", ValueType::f64, {"rod"}, "m", "CC IK: rod displacement q = Q alpha");
      }
    }
    if (o.stiffness) {
      var("compliance", ValueType::f64, {"twist", "wrench"}, "SI",
          "VC tip compliance at the IK actuation, world frame (blocks in m/N, m/(N m), rad/N, rad/(N m))");
      var("directional_stiffness", ValueType::f64, {"xyz"}, "N/m",
          "VC directional stiffness k_a = 1/C_aa at the IK actuation");
      Variable* sv = var("stable", ValueType::u8, {}, "", "VC elastic stability verdict at the IK actuation");
      set_flags(sv, {0, 1}, "unstable stable");
      var("min_stiffness_eigenvalue", ValueType::f64, {}, "1",
          "smallest eigenvalue of the dimensionless restricted tip stiffness (> 0: stable)");
    }
    if (o.cc_command) {
      var("cc_command_position_error", ValueType::f64, {}, "m",
          "VC robot commanded with the CC IK actuation: distance of its " + frame + " from the target");
      if (orient) {
        var("cc_command_rotation_error", ValueType::f64, {}, "rad",
            "VC robot commanded with the CC IK actuation: orientation error");
      }
    }
    zipped();
    return L;
  }
  Variable* st = var("status", ValueType::u8, {}, "", "solver status of the VC forward kinematics");
  set_flags(st, {0, 1, 2, 3}, flags(StudyKind::fk));
  if (o.solver) {
    var("iterations", ValueType::i32, {}, "1", "solver iterations (all attempts at the point)");
    var("integrations", ValueType::i32, {}, "1", "ODE integrations (all attempts at the point)");
    var("residual", ValueType::f64, {}, "1", "final scaled residual, max norm");
  }
  if (o.tip) var("tip_position", ValueType::f64, {"xyz"}, "m", "VC tip position (end-effector tip), world frame");
  if (o.tip_rotation) {
    var("tip_rotation", ValueType::f64, {"xyz", "body_axis"}, "1", "VC tip rotation matrix R_WT");
  }
  if (o.rings) {
    var("ring_position", ValueType::f64, {"ring", "xyz"}, "m", "VC end-ring positions, world frame");
    var("ring_rotation", ValueType::f64, {"ring", "xyz", "body_axis"}, "1", "VC end-ring rotation matrices");
  }
  if (o.shape_samples > 0) {
    var("shape", ValueType::f64, {"sample", "xyz"}, "m", "VC backbone shape at normalised arc lengths");
  }
  if (o.rod_displacements) {
    var("rod_displacement", ValueType::f64, {"rod"}, "m", "rod displacement q = Q alpha (negative = pulled)");
  }
  if (o.cc) {
    var("cc_tip_position", ValueType::f64, {"xyz"}, "m", "CC tip position, world frame");
    if (o.tip_rotation) var("cc_tip_rotation", ValueType::f64, {"xyz", "body_axis"}, "1", "CC tip rotation matrix");
    if (o.shape_samples > 0) {
      var("cc_shape", ValueType::f64, {"sample", "xyz"}, "m", "CC backbone shape at normalised arc lengths");
    }
  }
  if (o.discrepancy) {
    var("tip_discrepancy", ValueType::f64, {}, "m", "CC-vs-VC tip position distance");
    var("tip_angle_discrepancy", ValueType::f64, {}, "rad", "CC-vs-VC tip orientation angle");
    var("shape_discrepancy", ValueType::f64, {}, "m",
        "CC-vs-VC max shape distance over normalised arc length");
  }
  if (o.assumption3) {
    var("assumption3_error", ValueType::f64, {}, "1", "assumption-3 error, max over arc length");
  }
  if (o.stiffness) {
    var("compliance", ValueType::f64, {"twist", "wrench"}, "SI",
        "VC tip compliance C = d[p; theta]/d[F; M] at fixed actuation, world frame "
        "(blocks in m/N, m/(N m), rad/N, rad/(N m))");
    var("directional_stiffness", ValueType::f64, {"xyz"}, "N/m",
        "VC directional stiffness k_a = 1/C_aa (inf along a rigid direction)");
    Variable* sv = var("stable", ValueType::u8, {}, "", "VC elastic stability verdict");
    set_flags(sv, {0, 1}, "unstable stable");
    var("min_stiffness_eigenvalue", ValueType::f64, {}, "1",
        "smallest eigenvalue of the dimensionless restricted tip stiffness (> 0: stable)");
  }
  if (o.lumped) {
    var("lumped_directional_stiffness", ValueType::f64, {"xyz"}, "N/m",
        "lumped-rod directional stiffness k_a = 1/C_aa (rod of m K_B, m K_E at the VC tip orientation)");
    var("lumped_couple_error", ValueType::f64, {}, "rad",
        "lumped rod: tip orientation error of the matched actuation couple");
  }
  zipped();
  return L;
}

std::size_t expected_output_bytes(const Study& study, const StudySchema& layout) {
  std::size_t b = study.point_count() * layout.bytes_per_point();
  for (const GridAxis& a : study.axes) b += 8 * a.size();
  for (const TrailingDim& d : layout.trailing) {
    b += 8 * d.coords.size();
    for (const std::string& l : d.labels) b += l.size() + 1;
  }
  return b + study.row_count();  // done mask
}

void RowResult::reset(const StudySchema& layout) {
  assign(layout);
  status_counts.fill(0);
}

// ---- Engine internals ----------------------------------------------------------------

struct Engine::Columns {
  int status = -1, iterations = -1, integrations = -1, residual = -1;
  int tip = -1, tip_rot = -1, ring_pos = -1, ring_rot = -1, shape = -1, rods = -1;
  int cc_tip = -1, cc_rot = -1, cc_shape = -1;
  int d_pos = -1, d_ang = -1, d_shape = -1, a3 = -1;
  int compliance = -1, k_dir = -1, stable = -1, min_eig = -1, lumped_k = -1, lumped_err = -1;
  // IK studies
  int pos_err = -1, rot_err = -1, theta = -1, delta = -1, feed = -1, phi = -1, reached = -1, reached_rot = -1;
  int cc_status = -1, cc_pos_err = -1, cc_rot_err = -1, cc_theta = -1, cc_delta = -1, cc_feed = -1, cc_phi = -1,
      cc_rods = -1, cmd_pos_err = -1, cmd_rot_err = -1;
  struct Zip {
    int var, axis, param;
  };
  std::vector<Zip> zips;
  std::vector<std::size_t> vpp;  ///< values per point of each variable
};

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
};

Engine::Engine(Study study)
    : study_(std::move(study)), layout_(output_layout(study_)), base_robot_(study_.robot, study_.robot_source),
      cols_(std::make_unique<Columns>()) {
  if (study_.axes.empty()) throw InputError(study_.source + ": a study needs at least one axis");
  Columns& c = *cols_;
  c.status = layout_.index("status");
  c.iterations = layout_.index("iterations");
  c.integrations = layout_.index("integrations");
  c.residual = layout_.index("residual");
  c.tip = layout_.index("tip_position");
  c.tip_rot = layout_.index("tip_rotation");
  c.ring_pos = layout_.index("ring_position");
  c.ring_rot = layout_.index("ring_rotation");
  c.shape = layout_.index("shape");
  c.rods = layout_.index("rod_displacement");
  c.cc_tip = layout_.index("cc_tip_position");
  c.cc_rot = layout_.index("cc_tip_rotation");
  c.cc_shape = layout_.index("cc_shape");
  c.d_pos = layout_.index("tip_discrepancy");
  c.d_ang = layout_.index("tip_angle_discrepancy");
  c.d_shape = layout_.index("shape_discrepancy");
  c.a3 = layout_.index("assumption3_error");
  c.compliance = layout_.index("compliance");
  c.k_dir = layout_.index("directional_stiffness");
  c.stable = layout_.index("stable");
  c.min_eig = layout_.index("min_stiffness_eigenvalue");
  c.lumped_k = layout_.index("lumped_directional_stiffness");
  c.lumped_err = layout_.index("lumped_couple_error");
  c.pos_err = layout_.index("position_error");
  c.rot_err = layout_.index("rotation_error");
  c.theta = layout_.index("theta");
  c.delta = layout_.index("delta");
  c.feed = layout_.index("feed");
  c.phi = layout_.index("base_rotation");
  c.reached = layout_.index("reached_position");
  c.reached_rot = layout_.index("reached_rotation");
  c.cc_status = layout_.index("cc_status");
  c.cc_pos_err = layout_.index("cc_position_error");
  c.cc_rot_err = layout_.index("cc_rotation_error");
  c.cc_theta = layout_.index("cc_theta");
  c.cc_delta = layout_.index("cc_delta");
  c.cc_feed = layout_.index("cc_feed");
  c.cc_phi = layout_.index("cc_base_rotation");
  c.cc_rods = layout_.index("cc_rod_displacement");
  c.cmd_pos_err = layout_.index("cc_command_position_error");
  c.cmd_rot_err = layout_.index("cc_command_rotation_error");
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

  // Loads given by magnitude and direction angles.
  for (std::size_t a = 0; a < study_.axes.size(); ++a) {
    const GridAxis& ax = study_.axes[a];
    for (std::size_t m = 0; m < ax.params.size(); ++m) {
      const Parameter& p = ax.params[m];
      if (p.target != Target::load_magnitude && p.target != Target::load_polar &&
          p.target != Target::load_azimuth) {
        continue;
      }
      auto it = std::find_if(load_plans_.begin(), load_plans_.end(), [&](const LoadPlan& l) {
        return l.kind == p.load && l.ring == p.segment;
      });
      if (it == load_plans_.end()) {
        LoadPlan l;
        l.kind = p.load;
        l.ring = p.segment;
        Loads fixed = study_.conditions.loads;
        const int n = base_robot_.num_segments();
        if (fixed.ring_force.empty()) fixed.ring_force.assign(n, Eigen::Vector3d::Zero());
        if (fixed.ring_moment.empty()) fixed.ring_moment.assign(n, Eigen::Vector3d::Zero());
        const Eigen::Vector3d v = load_ref(fixed, l.kind, l.ring);
        l.mag0 = v.norm();
        l.dir0 = l.mag0 > 0 ? Eigen::Vector3d(v / l.mag0) : Eigen::Vector3d::UnitY();
        load_plans_.push_back(l);
        it = std::prev(load_plans_.end());
      }
      const int ai = static_cast<int>(a), mi = static_cast<int>(m);
      if (p.target == Target::load_magnitude) {
        it->mag_axis = ai, it->mag_param = mi;
        it->dir0 = p.direction;
      } else if (p.target == Target::load_polar) {
        it->polar_axis = ai, it->polar_param = mi;
      } else {
        it->az_axis = ai, it->az_param = mi;
      }
    }
  }
  for (LoadPlan& l : load_plans_) {
    l.polar0 = std::acos(std::clamp(l.dir0.z(), -1.0, 1.0));
    l.az0 = std::atan2(l.dir0.y(), l.dir0.x());
  }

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
  const int n = static_cast<int>(spec.segments.size());
  std::optional<double> rel_rod;
  for (int a : design_axes_) {
    const GridAxis& ax = study_.axes[a];
    for (std::size_t m = 0; m < ax.params.size(); ++m) {
      const Parameter& p = ax.params[m];
      const double v = ax.values[m][idx[a]];
      const int first = p.segment >= 0 ? p.segment : 0;
      const int last = p.segment >= 0 ? p.segment : n - 1;
      switch (p.target) {
        case Target::segment_length:
          spec.segments[p.segment].length = v;
          break;
        case Target::rod_total_length:
          if (p.segment >= 0) {
            spec.segments[p.segment].rod_total_length = v;
          } else {
            const double shift = v - study_.robot.segments[0].rod_total_length;
            for (int i = 0; i < n; ++i) {
              spec.segments[i].rod_total_length = study_.robot.segments[i].rod_total_length + shift;
            }
          }
          break;
        case Target::rod_diameter:
          for (int i = first; i <= last; ++i) spec.segments[i].material.diameter = v;
          break;
        case Target::pitch_radius:
          for (int i = first; i <= last; ++i)
            for (RodSpec& r : spec.segments[i].rods) r.pitch_radius = v;
          break;
        case Target::youngs_modulus:
          for (int i = first; i <= last; ++i) spec.segments[i].material.E = v;
          break;
        case Target::poisson_ratio:
          for (int i = first; i <= last; ++i) spec.segments[i].material.nu = v;
          break;
        case Target::stem_stiffness:
          spec.stem.bending_stiffness = v;
          break;
        case Target::stem_stiffness_rel_rod:
          rel_rod = v;
          break;
        case Target::end_effector_length:
          spec.end_effector_length = v;
          break;
        default:
          break;
      }
    }
  }
  if (rel_rod) {
    // K_C relative to EI of one rod of segment 1 at this point's diameter and E.
    spec.stem.bending_stiffness = *rel_rod * spec.segments[0].material.E * spec.segments[0].material.inertia();
  }
  return spec;
}

void Engine::apply_conditions(const Robot& robot, const std::vector<std::size_t>& idx,
                              Conditions* c) const {
  const int n = robot.num_segments();
  Loads& L = c->loads;
  std::vector<std::pair<const Parameter*, double>> rod_axes;
  for (std::size_t a = 0; a < study_.axes.size(); ++a) {
    const GridAxis& ax = study_.axes[a];
    for (std::size_t m = 0; m < ax.params.size(); ++m) {
      const Parameter& p = ax.params[m];
      const double v = ax.values[m][idx[a]];
      switch (p.target) {
        case Target::theta: c->actuation.theta[p.segment] = v; break;
        case Target::delta: c->actuation.delta[p.segment] = v; break;
        case Target::rod_displacement: rod_axes.emplace_back(&p, v); break;
        case Target::feed: c->feed = v; break;
        case Target::base_rotation: c->base_rotation = v; break;
        case Target::load_component:
          if (p.load == LoadKind::ring_force && L.ring_force.empty()) L.ring_force.assign(n, Eigen::Vector3d::Zero());
          if (p.load == LoadKind::ring_moment && L.ring_moment.empty()) L.ring_moment.assign(n, Eigen::Vector3d::Zero());
          load_ref(L, p.load, p.segment)[p.component] = v;
          break;
        default: break;  // design parameters and loads by magnitude/direction
      }
    }
  }
  for (const LoadPlan& l : load_plans_) {
    if (l.kind == LoadKind::ring_force && L.ring_force.empty()) L.ring_force.assign(n, Eigen::Vector3d::Zero());
    if (l.kind == LoadKind::ring_moment && L.ring_moment.empty()) L.ring_moment.assign(n, Eigen::Vector3d::Zero());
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
    load_ref(L, l.kind, l.ring) = mag * dir;
  }
  if (!rod_axes.empty()) {
    // Set rod j of segment i to the axis value; the rods follow the differential form
    // q_i = Q_i alpha_i, and the bend component perpendicular to the rod keeps its value.
    for (const auto& [p, v] : rod_axes) {
      const SegmentConstants& s = robot.segment(p->segment);
      Eigen::VectorXd& q = c->actuation.q[p->segment];
      Eigen::Vector2d alpha = s.W.ldlt().solve(s.Q.transpose() * q);
      const Eigen::Vector2d w = s.Q.row(p->rod).transpose();
      alpha += w * (v - w.dot(alpha)) / w.squaredNorm();
      q = s.Q * alpha;
    }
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
  Eigen::Vector3d p = k.position;
  double tilt = k.tilt, azimuth = k.tilt_azimuth, roll = k.roll;
  for (std::size_t a = 0; a < study_.axes.size(); ++a) {
    const GridAxis& ax = study_.axes[a];
    for (std::size_t m = 0; m < ax.params.size(); ++m) {
      const double v = ax.values[m][idx[a]];
      switch (ax.params[m].target) {
        case Target::target_x: p.x() = v; break;
        case Target::target_y: p.y() = v; break;
        case Target::target_z: p.z() = v; break;
        case Target::target_tilt: tilt = v; break;
        case Target::target_tilt_azimuth: azimuth = v; break;
        case Target::target_roll: roll = v; break;
        default: break;
      }
    }
  }
  IkConditions ic;
  ic.target.p = p;
  ic.target.R = target_orientation(tilt, azimuth, roll);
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

void Engine::solve_ik_row(std::size_t row, Worker& w, RowResult* out) const {
  const std::vector<GridAxis>& axes = study_.axes;
  const std::size_t A = axes.size();
  const std::size_t Lrow = study_.row_length();
  const Columns& C = *cols_;
  const IkOptions& opt = study_.ik.options;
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
  // Chains of the VC FK solves at the CC actuation (cc_command) and at the IK actuation
  // (stiffness).
  FkGuess cmd_guess, stiff_guess;
  bool have_cmd_guess = false, have_stiff_guess = false;
  // FK of `c` on the point's robot: warm from *g when *have, else cold, then continuation;
  // updates the chain.
  auto fk_at = [&](const Robot& robot, const Conditions& c, FkGuess* g, bool* have) {
    FkSolution f;
    ResolvedConditions rc;
    std::string err;
    if (!resolve_conditions(robot, c, &rc, &err)) {
      *have = false;
      return f;
    }
    Workspace& ws = w.iws->fk;
    if (*have) f = solve_fk_resolved(robot, ws, rc, g, study_.solver, FkOutputs{});
    if (!f.summary.ok()) f = solve_fk_resolved(robot, ws, rc, nullptr, study_.solver, FkOutputs{});
    for (std::size_t k = 0; !f.summary.ok() && k < study_.cold.continuation.size(); ++k) {
      const int stages = study_.cold.continuation[k];
      FkGuess gs;
      bool started = false;
      for (int st = 1; st <= stages; ++st) {
        f = solve_fk_resolved(robot, ws, st == stages ? rc : ramped(rc, static_cast<double>(st) / stages),
                              started ? &gs : nullptr, study_.solver, FkOutputs{});
        if (!f.summary.ok()) break;
        gs = f.as_guess();
        started = true;
      }
    }
    *have = f.summary.ok() && study_.cold.warm_start;
    if (*have) *g = f.as_guess();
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
      have_guess = have_cmd_guess = have_stiff_guess = false;
      continue;
    }
    if (w.iws_design != design || !w.iws) {
      w.iws.emplace(*robot);
      w.iws_design = design;
      have_guess = have_cmd_guess = have_stiff_guess = false;  // a guess of another robot
    }
    const IkConditions ic = ik_conditions(*robot, w.idx);

    // Warm start from the previous point; a cold start (CC guess, continuation) otherwise
    // or when the warm solve does not converge.
    int iterations = 0, integrations = 0;
    IkSolution sol;
    bool ok = false;
    if (have_guess) {
      sol = solve_ik(*robot, *w.iws, ic, &guess, opt);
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
    if (have_guess) guess = sol.as_guess();

    if (C.compliance >= 0 && ok) {
      // The tip compliance at the IK solution: the FK at the IK actuation (chained along
      // the row), then the implicit-function compliance as in FK studies.
      const FkSolution f = fk_at(*robot, sol.fk_conditions(ic.loads), &stiff_guess, &have_stiff_guess);
      if (f.summary.ok()) store_compliance(w, *robot, design, f, out, j);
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
        const FkSolution f = fk_at(*robot, fc, &cmd_guess, &have_cmd_guess);
        if (f.summary.ok()) {
          const Pose& reached = frame_pose(f);
          put1(C.cmd_pos_err, j, (reached.p - ic.target.p).norm());
          if (C.cmd_rot_err >= 0) {
            put1(C.cmd_rot_err, j, Eigen::AngleAxisd(ic.target.R.transpose() * reached.R).angle());
          }
        }
      }
    }
  }
}

void Engine::solve_row(std::size_t row, Worker& w, RowResult* out) const {
  if (study_.kind == StudyKind::ik) {
    solve_ik_row(row, w, out);
    return;
  }
  const std::vector<GridAxis>& axes = study_.axes;
  const std::size_t A = axes.size();
  const std::size_t Lrow = study_.row_length();
  const Columns& C = *cols_;
  const FkOptions& opt = study_.solver;
  out->reset(layout_);
  out->row = row;
  w.idx.assign(A, 0);
  unravel(row, axes, A - 1, &w.idx);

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
  static const FkOutputs kNoOutputs{};

  FkGuess guess;
  bool have_guess = false;
  std::size_t prev_design = kNone;
  for (std::size_t j = 0; j < Lrow; ++j) {
    w.idx[A - 1] = j;
    for (const Columns::Zip& z : C.zips) put1(z.var, j, axes[z.axis].values[z.param][w.idx[z.axis]]);
    auto invalid = [&]() {
      out->columns[C.status].u8[j] = static_cast<std::uint8_t>(SolveStatus::invalid_input);
      if (C.iterations >= 0) out->columns[C.iterations].i32[j] = 0;
      if (C.integrations >= 0) out->columns[C.integrations].i32[j] = 0;
      ++out->status_counts[static_cast<int>(SolveStatus::invalid_input)];
      have_guess = false;
    };

    // The robot of this point (a design combination) and its scales in the workspace.
    std::size_t design = 0;
    const Robot* robot = point_robot(w, &design);
    if (robot == nullptr) {
      invalid();
      continue;
    }
    if (w.ws_design != design) {
      shooting_scales(*robot, &w.ws.xscale, &w.ws.rscale);
      w.ws_design = design;
    }
    if (design != prev_design && have_guess) {
      // The guess's residual belongs to another robot: keep only x and the Jacobian.
      guess.solved_for.reset();
      guess.residual.resize(0);
    }
    prev_design = design;

    Conditions cond = study_.conditions;
    apply_conditions(*robot, w.idx, &cond);
    ResolvedConditions rc;
    std::string err;
    if (!resolve_conditions(*robot, cond, &rc, &err)) {
      invalid();
      continue;
    }

    // Warm start from the previous point; else cold, then continuation.
    int iterations = 0, integrations = 0;
    auto attempt = [&](const ResolvedConditions& r, const FkGuess* g, const FkOutputs& o) {
      FkSolution s = solve_fk_resolved(*robot, w.ws, r, g, opt, o);
      iterations += s.summary.iterations;
      integrations += s.summary.integrations;
      return s;
    };
    FkSolution sol;
    bool ok = false;
    if (have_guess) {
      sol = attempt(rc, &guess, fk_outputs_);
      ok = sol.summary.ok();
    }
    if (!ok) {
      sol = attempt(rc, nullptr, fk_outputs_);
      ok = sol.summary.ok();
    }
    for (std::size_t c = 0; !ok && c < study_.cold.continuation.size(); ++c) {
      const int stages = study_.cold.continuation[c];
      FkGuess g;
      bool have = false;
      for (int k = 1; k <= stages; ++k) {
        const bool last = k == stages;
        sol = attempt(last ? rc : ramped(rc, static_cast<double>(k) / stages), have ? &g : nullptr,
                      last ? fk_outputs_ : kNoOutputs);
        if (!sol.summary.ok()) break;
        if (!last) {
          g = sol.as_guess();
          have = true;
        }
      }
      ok = sol.summary.ok();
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
      if (C.lumped_k >= 0) {
        const LumpedComparison lc =
            compare_with_lumped_rod(*robot, sol, LumpedRodOptions{}, StiffnessOptions{});
        if (lc.ok) {
          put3(C.lumped_k, j, lc.compliance.directional);
          put1(C.lumped_err, j, lc.match.orientation_error);
        }
      }
    }
    // The chain: the next point starts from this one, or cold after a failure.
    have_guess = ok && study_.cold.warm_start;
    if (have_guess) guess = sol.as_guess();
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
  auto do_row = [&](std::size_t r, Worker& w) {
    if (stopping()) return;
    try {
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
