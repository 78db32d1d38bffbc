#include "grids/output_catalogue.hpp"

#include <sstream>

namespace vcmap::grid {

namespace {

using S = OutputSlots;
using Ctx = OutputContext;
constexpr StudyKind FK = StudyKind::fk, IK = StudyKind::ik, DK = StudyKind::disks;
constexpr ValueType F64 = ValueType::f64, U8 = ValueType::u8, I32 = ValueType::i32;

// When an output is stored (nullptr: always).
bool solver(const Ctx& c) { return c.selection.solver; }
bool tip(const Ctx& c) { return c.selection.tip; }
bool tip_rotation(const Ctx& c) { return c.selection.tip_rotation; }
bool rings(const Ctx& c) { return c.selection.rings; }
bool shape(const Ctx& c) { return c.selection.shape_samples > 0; }
bool rods(const Ctx& c) { return c.selection.rod_displacements; }
bool cc(const Ctx& c) { return c.selection.cc; }
bool cc_tip_rotation(const Ctx& c) { return c.selection.cc && c.selection.tip_rotation; }
bool cc_shape(const Ctx& c) { return c.selection.cc && c.selection.shape_samples > 0; }
bool discrepancy(const Ctx& c) { return c.selection.discrepancy; }
bool assumption3(const Ctx& c) { return c.selection.assumption3; }
bool stiffness(const Ctx& c) { return c.selection.stiffness; }
bool lumped(const Ctx& c) { return c.selection.lumped; }
bool orientation(const Ctx& c) { return c.orientation; }
bool actuation(const Ctx& c) { return c.selection.actuation; }
bool free_feed(const Ctx& c) { return c.selection.actuation && c.feed_free; }
bool free_phi(const Ctx& c) { return c.selection.actuation && c.phi_free; }
bool cc_orientation(const Ctx& c) { return c.selection.cc && c.orientation; }
bool cc_actuation(const Ctx& c) { return c.selection.cc && c.selection.actuation; }
bool cc_free_feed(const Ctx& c) { return cc_actuation(c) && c.feed_free; }
bool cc_free_phi(const Ctx& c) { return cc_actuation(c) && c.phi_free; }
bool cc_rods(const Ctx& c) { return c.selection.cc && c.selection.rod_displacements; }
bool cc_command(const Ctx& c) { return c.selection.cc_command; }
bool cc_command_orientation(const Ctx& c) { return c.selection.cc_command && c.orientation; }
bool timings(const Ctx& c) { return c.timings; }
bool rod_loads(const Ctx& c) { return c.selection.rod_loads; }
bool limits(const Ctx& c) { return c.limits; }
bool dexterity(const Ctx& c) { return c.selection.dexterity; }

constexpr const char* kCompliance =
    "VC tip compliance C = d[p; theta]/d[F; M] at fixed actuation, world frame "
    "(blocks in m/N, m/(N m), rad/N, rad/(N m))";
constexpr const char* kFeasible = "VC solve within every limit of the robot config (0 when not converged)";
constexpr const char* kMargin =
    "smallest relative limit margin (limit - value)/limit; feed: 1 - |l - centre|/half-width; < 0 violated";
constexpr const char* kBinding = "the limit with the smallest margin";

constexpr const char* kManip =
    "Yoshikawa manipulability of the translational actuation Jacobian d p_tip / d alpha (product of its singular "
    "values)";
constexpr const char* kInvCond = "inverse condition number of the translational actuation Jacobian (0..1)";
constexpr const char* kPrincipal =
    "principal translational tip stiffnesses, ascending (inverse eigenvalues of the symmetric C_pp; inf = rigid)";

constexpr const char* kMinEigenvalue =
    "smallest eigenvalue of the dimensionless restricted tip stiffness (> 0: stable)";

/// Every output, by study kind in storage order.
const OutputEntry kOutputs[] = {
    // ---- IK studies ----
    {IK, "status", U8, "", "", "status of the VC inverse kinematics (reachability)", nullptr, &S::status,
     OutputFlags::status},
    {IK, "iterations", I32, "", "1", "VC IK iterations (all attempts at the point)", solver, &S::iterations},
    {IK, "integrations", I32, "", "1", "ODE integrations of the VC IK (all attempts at the point)", solver,
     &S::integrations},
    {IK, "residual", F64, "", "1", "final scaled residual of the VC IK, max norm", solver, &S::residual},
    {IK, "position_error", F64, "", "m",
     "VC IK: distance of the reached {frame} from the target (closest pose when unreachable)", nullptr, &S::pos_err},
    {IK, "rotation_error", F64, "", "rad", "VC IK: angle between the reached and the target orientation",
     orientation, &S::rot_err},
    {IK, "theta", F64, "segment", "rad", "VC IK: bending angle theta_i", actuation, &S::theta},
    {IK, "delta", F64, "segment", "rad", "VC IK: bending direction delta_i", actuation, &S::delta},
    {IK, "feed", F64, "", "m", "VC IK: stem feed l", free_feed, &S::feed, OutputFlags::none, false},
    {IK, "base_rotation", F64, "", "rad", "VC IK: base rotation phi", free_phi, &S::phi, OutputFlags::none, false},
    {IK, "rod_displacement", F64, "rod", "m", "VC IK: rod displacement q = Q alpha (negative = pulled)", rods,
     &S::rods},
    {IK, "reached_position", F64, "xyz", "m", "VC IK: reached {frame} position, world frame", tip, &S::reached},
    {IK, "reached_rotation", F64, "xyz body_axis", "1", "VC IK: reached {frame} rotation matrix", tip_rotation,
     &S::reached_rot},
    {IK, "cc_status", U8, "", "", "status of the CC inverse kinematics", cc, &S::cc_status, OutputFlags::status},
    {IK, "cc_position_error", F64, "", "m", "CC IK: distance of the CC {frame} from the target", cc,
     &S::cc_pos_err},
    {IK, "cc_rotation_error", F64, "", "rad", "CC IK: orientation error of the CC pose", cc_orientation,
     &S::cc_rot_err},
    {IK, "cc_theta", F64, "segment", "rad", "CC IK: bending angle theta_i", cc_actuation, &S::cc_theta},
    {IK, "cc_delta", F64, "segment", "rad", "CC IK: bending direction delta_i", cc_actuation, &S::cc_delta},
    {IK, "cc_feed", F64, "", "m", "CC IK: stem feed l", cc_free_feed, &S::cc_feed},
    {IK, "cc_base_rotation", F64, "", "rad", "CC IK: base rotation phi", cc_free_phi, &S::cc_phi},
    {IK, "cc_rod_displacement", F64, "rod", "m", "CC IK: rod displacement q = Q alpha", cc_rods, &S::cc_rods},
    {IK, "compliance", F64, "twist wrench", "SI",
     "VC tip compliance at the IK actuation, world frame (blocks in m/N, m/(N m), rad/N, rad/(N m))", stiffness,
     &S::compliance},
    {IK, "directional_stiffness", F64, "xyz", "N/m", "VC directional stiffness k_a = 1/C_aa at the IK actuation",
     stiffness, &S::k_dir},
    {IK, "stable", U8, "", "", "VC elastic stability verdict at the IK actuation", stiffness, &S::stable,
     OutputFlags::stability},
    {IK, "min_stiffness_eigenvalue", F64, "", "1", kMinEigenvalue, stiffness, &S::min_eig},
    {IK, "cc_command_position_error", F64, "", "m",
     "VC robot commanded with the CC IK actuation: distance of its {frame} from the target", cc_command,
     &S::cmd_pos_err},
    {IK, "cc_command_rotation_error", F64, "", "rad", "VC robot commanded with the CC IK actuation: orientation error",
     cc_command_orientation, &S::cmd_rot_err},
    {IK, "rod_force", F64, "rod", "N", "VC axial rod force EA eps at the IK actuation (tension > 0)", rod_loads,
     &S::rod_force},
    {IK, "rod_max_strain", F64, "rod", "1",
     "VC largest rod surface strain |eps| + d/2 |u| along the rod at the IK actuation", rod_loads, &S::rod_strain},
    {IK, "rod_max_strain_arc", F64, "rod", "m", "arc length s where the largest rod surface strain occurs",
     rod_loads, &S::rod_strain_arc},
    {IK, "rod_max_stress", F64, "rod", "Pa", "E times the largest rod surface strain", rod_loads, &S::rod_stress},
    {IK, "feasible", U8, "", "", kFeasible, limits, &S::feasible, OutputFlags::feasible},
    {IK, "limit_margin", F64, "", "1", kMargin, limits, &S::margin},
    {IK, "binding_limit", U8, "", "", kBinding, limits, &S::binding, OutputFlags::limit},
    {IK, "manipulability", F64, "", "SI", kManip, dexterity, &S::manipulability},
    {IK, "inverse_condition", F64, "", "1", kInvCond, dexterity, &S::inverse_condition},
    {IK, "principal_stiffness", F64, "xyz", "N/m", kPrincipal, dexterity, &S::principal_stiffness},
    // ---- FK studies ----
    {FK, "status", U8, "", "", "solver status of the VC forward kinematics", nullptr, &S::status, OutputFlags::status},
    {FK, "iterations", I32, "", "1", "solver iterations (all attempts at the point)", solver, &S::iterations},
    {FK, "integrations", I32, "", "1", "ODE integrations (all attempts at the point)", solver, &S::integrations},
    {FK, "residual", F64, "", "1", "final scaled residual, max norm", solver, &S::residual},
    {FK, "tip_position", F64, "xyz", "m", "VC tip position (end-effector tip), world frame", tip, &S::tip},
    {FK, "tip_rotation", F64, "xyz body_axis", "1", "VC tip rotation matrix R_WT", tip_rotation, &S::tip_rot},
    {FK, "ring_position", F64, "ring xyz", "m", "VC end-ring positions, world frame", rings, &S::ring_pos},
    {FK, "ring_rotation", F64, "ring xyz body_axis", "1", "VC end-ring rotation matrices", rings, &S::ring_rot},
    {FK, "shape", F64, "sample xyz", "m", "VC backbone shape at normalised arc lengths", shape, &S::shape},
    {FK, "rod_displacement", F64, "rod", "m", "rod displacement q = Q alpha (negative = pulled)", rods, &S::rods},
    {FK, "cc_tip_position", F64, "xyz", "m", "CC tip position, world frame", cc, &S::cc_tip},
    {FK, "cc_tip_rotation", F64, "xyz body_axis", "1", "CC tip rotation matrix", cc_tip_rotation, &S::cc_rot},
    {FK, "cc_shape", F64, "sample xyz", "m", "CC backbone shape at normalised arc lengths", cc_shape, &S::cc_shape},
    {FK, "tip_discrepancy", F64, "", "m", "CC-vs-VC tip position distance", discrepancy, &S::d_pos},
    {FK, "tip_angle_discrepancy", F64, "", "rad", "CC-vs-VC tip orientation angle", discrepancy, &S::d_ang},
    {FK, "shape_discrepancy", F64, "", "m", "CC-vs-VC max shape distance over normalised arc length", discrepancy,
     &S::d_shape},
    {FK, "assumption3_error", F64, "", "1", "assumption-3 error, max over arc length", assumption3, &S::a3},
    {FK, "compliance", F64, "twist wrench", "SI", kCompliance, stiffness, &S::compliance},
    {FK, "directional_stiffness", F64, "xyz", "N/m",
     "VC directional stiffness k_a = 1/C_aa (inf along a rigid direction)", stiffness, &S::k_dir},
    {FK, "stable", U8, "", "", "VC elastic stability verdict", stiffness, &S::stable, OutputFlags::stability},
    {FK, "min_stiffness_eigenvalue", F64, "", "1", kMinEigenvalue, stiffness, &S::min_eig},
    {FK, "lumped_directional_stiffness", F64, "xyz", "N/m",
     "lumped-rod directional stiffness k_a = 1/C_aa (rod of m K_B, m K_E at the VC tip orientation)", lumped,
     &S::lumped_k},
    {FK, "lumped_couple_error", F64, "", "rad", "lumped rod: tip orientation error of the matched actuation couple",
     lumped, &S::lumped_err},
    {FK, "rod_force", F64, "rod", "N", "VC axial rod force EA eps (tension > 0)", rod_loads, &S::rod_force},
    {FK, "rod_max_strain", F64, "rod", "1", "VC largest rod surface strain |eps| + d/2 |u| along the rod", rod_loads,
     &S::rod_strain},
    {FK, "rod_max_strain_arc", F64, "rod", "m", "arc length s where the largest rod surface strain occurs",
     rod_loads, &S::rod_strain_arc},
    {FK, "rod_max_stress", F64, "rod", "Pa", "E times the largest rod surface strain", rod_loads, &S::rod_stress},
    {FK, "feasible", U8, "", "", kFeasible, limits, &S::feasible, OutputFlags::feasible},
    {FK, "limit_margin", F64, "", "1", kMargin, limits, &S::margin},
    {FK, "binding_limit", U8, "", "", kBinding, limits, &S::binding, OutputFlags::limit},
    {FK, "manipulability", F64, "", "SI", kManip, dexterity, &S::manipulability},
    {FK, "inverse_condition", F64, "", "1", kInvCond, dexterity, &S::inverse_condition},
    {FK, "principal_stiffness", F64, "xyz", "N/m", kPrincipal, dexterity, &S::principal_stiffness},
    // ---- Disk studies: the VCM against the discrete-disk model (grids/disk_rows.cpp). A
    // discrepancy is NaN unless both models converged, a disk output unless the disk model did.
    {DK, "status", U8, "", "",
     "status of the comparison: converged when both models converged, else the disk model's status if it "
     "failed, else the VCM's", nullptr, &S::status, OutputFlags::status},
    {DK, "vcm_status", U8, "", "", "VCM solve status", nullptr, &S::vcm_status, OutputFlags::status},
    {DK, "disk_status", U8, "", "", "disk-model solve status", nullptr, &S::disk_status, OutputFlags::status},
    {DK, "disk_start", U8, "", "", "how the disk solve converged", nullptr, &S::disk_start, OutputFlags::disk_start},
    {DK, "tip_discrepancy", F64, "", "m", "tip position discrepancy |p_disk - p_VCM|", nullptr, &S::d_pos},
    {DK, "tip_discrepancy_percent", F64, "", "%",
     "tip position discrepancy in percent of the length (segments + end effector)", nullptr, &S::tip_percent},
    {DK, "shape_discrepancy_max", F64, "", "m", "max over the arc length of the shape discrepancy", nullptr,
     &S::shape_max},
    {DK, "shape_discrepancy_mean", F64, "", "m", "mean over the arc length of the shape discrepancy", nullptr,
     &S::shape_mean},
    {DK, "tip_angle_discrepancy", F64, "", "rad", "angle between the VCM and disk-model tip frames", nullptr,
     &S::d_ang},
    {DK, "tip_twist_discrepancy", F64, "", "rad", "z component of log(R_VCM^T R_disk) at the tip", nullptr,
     &S::tip_twist},
    {DK, "disk_max_twist", F64, "", "rad", "disk model: max over rods and arc length of the accumulated twist |int u_z|",
     nullptr, &S::disk_twist},
    {DK, "disk_max_torsion", F64, "", "rad/m", "disk model: max over rods and nodes of the twist rate |u_z|", nullptr,
     &S::disk_torsion},
    {DK, "disk_residual", F64, "", "1", "disk model: final scaled residual (max norm)", nullptr, &S::disk_residual},
    {DK, "disk_iterations", I32, "", "1", "disk model: Newton iterations", nullptr, &S::disk_iterations},
    {DK, "disk_continuation_steps", I32, "", "1", "disk model: accepted continuation steps", nullptr, &S::disk_steps},
    {DK, "disk_unknowns", I32, "", "1", "disk model: unknowns", nullptr, &S::disk_unknowns},
    {DK, "vcm_iterations", I32, "", "1", "VCM: solver iterations", nullptr, &S::vcm_iterations},
    {DK, "disk_solve_time", F64, "", "s", "disk model: wall-clock solve time (not reproducible)", timings,
     &S::disk_time},
    {DK, "vcm_solve_time", F64, "", "s", "VCM: wall-clock solve time (not reproducible)", timings, &S::vcm_time},
    {DK, "vcm_tip_position", F64, "xyz", "m", "VCM tip position", nullptr, &S::vcm_tip},
    {DK, "disk_tip_position", F64, "xyz", "m", "disk-model tip position", nullptr, &S::disk_tip},
    {DK, "disk_spacing", F64, "", "m", "disk spacing L/K of segment 1", nullptr, &S::disk_spacing},
};

constexpr TrailingEntry kTrailing[] = {
    {"xyz", "world frame component"},
    {"body_axis", "body frame axis (column of the rotation matrix)"},
    {"ring", "ring number (end ring of segment i)"},
    {"sample", "normalised arc length s / (l + sum L_i + L_ee)"},
    {"rod", "backbone rod (segment, rod)"},
    {"segment", "segment number"},
    {"twist", "tip displacement and small rotation, world frame (rows of C)"},
    {"wrench", "tip force and moment, world frame (columns of C)"},
};

/// The coordinates of trailing dimension `name` for study `s`.
TrailingDim trailing_dimension(const TrailingEntry& e, const Study& s) {
  const int n = static_cast<int>(s.robot.segments.size());
  const std::string name = e.name;
  TrailingDim d;
  d.name = name;
  d.long_name = e.long_name;
  auto numbers = [&d](int count) {
    for (int i = 1; i <= count; ++i) d.coords.push_back(i);
    d.units = "1";
  };
  if (name == "xyz") {
    d.labels = {"x", "y", "z"};
  } else if (name == "body_axis") {
    d.labels = {"x_b", "y_b", "z_b"};
  } else if (name == "ring" || name == "segment") {
    numbers(n);
  } else if (name == "sample") {
    const int K = s.outputs.shape_samples;
    for (int k = 0; k < K; ++k) d.coords.push_back(static_cast<double>(k) / (K - 1));
    d.units = "1";
  } else if (name == "rod") {
    for (int i = 0; i < n; ++i)
      for (std::size_t j = 0; j < s.robot.segments[i].rods.size(); ++j)
        d.labels.push_back("seg" + std::to_string(i + 1) + "_rod" + std::to_string(j + 1));
  } else if (name == "twist") {
    d.labels = {"dp_x", "dp_y", "dp_z", "dtheta_x", "dtheta_y", "dtheta_z"};
  } else if (name == "wrench") {
    d.labels = {"F_x", "F_y", "F_z", "M_x", "M_y", "M_z"};
  }
  d.size = d.labels.empty() ? d.coords.size() : d.labels.size();
  return d;
}

std::vector<std::string> split(const char* words) {
  std::vector<std::string> out;
  std::istringstream in(words);
  for (std::string w; in >> w;) out.push_back(w);
  return out;
}

std::string flag_meanings(StudyKind kind) {
  std::string m;
  for (int k = 0; k < 4; ++k) m += std::string(k ? " " : "") + status_name(kind, k);
  return m;
}

/// The context that decides which outputs `s` stores.
OutputContext context(const Study& s) {
  // Which of feed and base rotation the IK solves for (free: no fixed value, no axis).
  bool feed_free = !s.ik.feed, phi_free = !s.ik.base_rotation;
  for (const GridAxis& a : s.axes)
    for (const Parameter& p : a.params) {
      if (p.target == Target::feed) feed_free = false;
      if (p.target == Target::base_rotation) phi_free = false;
    }
  return {s.outputs, s.disk.timings, s.ik.orientation, feed_free, phi_free, s.robot.limits.any()};
}

/// Appends the trailing dimensions in `names` that the layout does not have yet (first
/// use order).
void need_trailing(const std::vector<std::string>& names, const Study& s, StudySchema* L) {
  for (const std::string& t : names) {
    bool have = false;
    for (const TrailingDim& d : L->trailing) have = have || d.name == t;
    if (have) continue;
    for (const TrailingEntry& e : kTrailing) {
      if (e.name == t) L->trailing.push_back(trailing_dimension(e, s));
    }
  }
}

}  // namespace

std::span<const OutputEntry> output_catalogue() { return kOutputs; }
std::span<const TrailingEntry> trailing_catalogue() { return kTrailing; }

const std::set<std::string>& reserved_output_names() {
  static const std::set<std::string> names = [] {
    // The writer's row mask, and cc_iterations (refused as an axis name since the first
    // IK studies, kept so that no study that failed before loads now).
    std::set<std::string> out = {"done", "cc_iterations"};
    for (const OutputEntry& e : kOutputs)
      if (e.reserved && e.kind != DK) out.insert(e.name);
    for (const TrailingEntry& t : kTrailing) out.insert(t.name);
    return out;
  }();
  return names;
}

const std::set<std::string>& reserved_output_names(StudyKind kind) {
  static const std::set<std::string> disk_names = [] {
    std::set<std::string> out = {"done"};
    for (const OutputEntry& e : kOutputs)
      if (e.kind == DK) out.insert(e.name);
    for (const TrailingEntry& t : kTrailing) out.insert(t.name);
    return out;
  }();
  return kind == DK ? disk_names : reserved_output_names();
}

/// The grid axes of `s`: the first parameter of each axis names it; the others are
/// listed in its long_name.
std::vector<Axis> schema_axes(const Study& s) {
  std::vector<Axis> axes;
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
    axes.push_back(std::move(ax));
  }
  return axes;
}

StudySchema output_layout(const Study& s) {
  StudySchema L;
  L.axes = schema_axes(s);
  const OutputContext ctx = context(s);
  const std::string frame = s.ik.frame == IkFrame::tip ? "tip" : "end ring n";
  auto add = [&](std::string name, ValueType type, std::vector<std::string> trailing, std::string units,
                 std::string long_name) -> Variable& {
    Variable v;
    v.name = std::move(name);
    v.type = type;
    need_trailing(trailing, s, &L);
    v.trailing = std::move(trailing);
    v.units = std::move(units);
    v.long_name = std::move(long_name);
    L.variables.push_back(std::move(v));
    return L.variables.back();
  };
  for (const OutputEntry& e : kOutputs) {
    if (e.kind != s.kind || (e.enabled && !e.enabled(ctx))) continue;
    std::string long_name = e.long_name;
    if (const std::size_t at = long_name.find("{frame}"); at != std::string::npos) long_name.replace(at, 7, frame);
    Variable& v = add(e.name, e.type, split(e.trailing), e.units, long_name);
    if (e.flags == OutputFlags::status) {
      v.extra_attrs.emplace_back("flag_values", std::vector<std::uint8_t>{0, 1, 2, 3});
      v.extra_attrs.emplace_back("flag_meanings", flag_meanings(s.kind));
    } else if (e.flags == OutputFlags::stability) {
      v.extra_attrs.emplace_back("flag_values", std::vector<std::uint8_t>{0, 1});
      v.extra_attrs.emplace_back("flag_meanings", std::string("unstable stable"));
    } else if (e.flags == OutputFlags::disk_start) {
      v.extra_attrs.emplace_back("flag_values", std::vector<std::uint8_t>{0, 1, 2, 3, 4});
      v.extra_attrs.emplace_back("flag_meanings",
                                 std::string("none vcm_guess warm_start warm_continuation straight_continuation"));
    } else if (e.flags == OutputFlags::feasible) {
      v.extra_attrs.emplace_back("flag_values", std::vector<std::uint8_t>{0, 1});
      v.extra_attrs.emplace_back("flag_meanings", std::string("infeasible feasible"));
    } else if (e.flags == OutputFlags::limit) {
      v.extra_attrs.emplace_back("flag_values", std::vector<std::uint8_t>{0, 1, 2, 3, 4, 5});
      v.extra_attrs.emplace_back("flag_meanings", std::string(kLimitKindMeanings));
    }
  }
  // One variable per zipped parameter after the first of its axis.
  for (const GridAxis& a : s.axes) {
    for (std::size_t m = 1; m < a.params.size(); ++m) {
      const Parameter& p = a.params[m];
      add(p.name, ValueType::f64, {}, p.units, p.long_name + " (zipped with " + a.name + ")");
    }
  }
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

void bind_output_slots(const StudySchema& layout, OutputSlots* slots) {
  // By name over both kinds (a name has one slot): a slot is -1 unless the layout has it.
  for (const OutputEntry& e : kOutputs) slots->*e.slot = layout.index(e.name);
}

}  // namespace vcmap::grid
