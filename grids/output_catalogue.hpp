// The output catalogue: every output variable of a study, declared once.
//
// Each entry (grids/output_catalogue.cpp, kOutputs) gives the study kind, name, value
// type, trailing dimensions, units, long_name, when the study stores it and the engine
// column slot the point code fills. Derived from it:
//
//   * output_layout()          the variables of a study, in catalogue order (declared in
//                              engine.hpp, defined here),
//   * bind_output_slots()      the engine's column indices (Engine::Columns),
//   * reserved_output_names()  the names an axis must not take (grids/reserved_names.hpp).
//
// Adding an output is one kOutputs entry (and, for a new slot, one OutputSlots field)
// plus the code that fills it in the engine.
#pragma once

#include <set>
#include <span>
#include <string>
#include <vector>

#include "grids/reserved_names.hpp"
#include "grids/schema.hpp"
#include "grids/study.hpp"

namespace vcmap::grid {

/// The engine's column of each output: its index in the layout, -1 when not stored.
struct OutputSlots {
  int status = -1, iterations = -1, integrations = -1, residual = -1;
  int tip = -1, tip_rot = -1, ring_pos = -1, ring_rot = -1, shape = -1, rods = -1;
  int cc_tip = -1, cc_rot = -1, cc_shape = -1;
  int d_pos = -1, d_ang = -1, d_shape = -1, a3 = -1;
  int compliance = -1, k_dir = -1, stable = -1, min_eig = -1, lumped_k = -1, lumped_err = -1;
  // Rod loads and limits (FK and IK studies)
  int rod_force = -1, rod_strain = -1, rod_strain_arc = -1, rod_stress = -1, feasible = -1, margin = -1,
      binding = -1, manipulability = -1, inverse_condition = -1, principal_stiffness = -1;
  // IK studies
  int pos_err = -1, rot_err = -1, theta = -1, delta = -1, feed = -1, phi = -1, reached = -1, reached_rot = -1;
  int cc_status = -1, cc_pos_err = -1, cc_rot_err = -1, cc_theta = -1, cc_delta = -1, cc_feed = -1, cc_phi = -1,
      cc_rods = -1, cmd_pos_err = -1, cmd_rot_err = -1;
  // Disk studies (tip_discrepancy and tip_angle_discrepancy fill d_pos and d_ang)
  int vcm_status = -1, disk_status = -1, disk_start = -1, tip_percent = -1, shape_max = -1, shape_mean = -1,
      tip_twist = -1, disk_twist = -1, disk_torsion = -1, disk_residual = -1, disk_iterations = -1,
      disk_steps = -1, disk_unknowns = -1, vcm_iterations = -1, disk_time = -1, vcm_time = -1, vcm_tip = -1,
      disk_tip = -1, disk_spacing = -1;
};

/// What decides whether a study stores an output.
struct OutputContext {
  const OutputSelection& selection;
  bool timings;      ///< disks: the wall-clock solve times are stored
  bool orientation;  ///< IK: full-pose targets
  bool feed_free;    ///< IK: the feed is an unknown (no fixed value, no axis)
  bool phi_free;     ///< IK: the base rotation is an unknown
  bool limits;       ///< the study's robot has limits (feasible, limit_margin, binding_limit)
};

/// CF flag attributes of an output.
enum class OutputFlags {
  none,
  status,     ///< flag_values 0..3, flag_meanings the status names of the study kind
  stability,  ///< flag_values 0, 1: "unstable stable"
  disk_start, ///< flag_values 0..4: how the disk solve converged (DiskSolution::Start)
  feasible,   ///< flag_values 0, 1: "infeasible feasible"
  limit,      ///< flag_values 0..5: the binding limit (LimitKind, core/model/robot_limits.hpp)
};

/// One output variable.
struct OutputEntry {
  StudyKind kind;
  const char* name;
  ValueType type;
  const char* trailing;   ///< trailing dimension names, space-separated ("" = scalar)
  const char* units;      ///< UDUNITS ("1" dimensionless, "" for flags)
  const char* long_name;  ///< "{frame}": the IK frame ("tip" or "end ring n")
  bool (*enabled)(const OutputContext&);  ///< nullptr: always stored
  int OutputSlots::*slot;                 ///< the engine column it fills
  OutputFlags flags = OutputFlags::none;
  /// Also an axis name clash when not stored (false: the IK's free feed / base rotation,
  /// which check_ik refuses as axis names only when they are outputs).
  bool reserved = true;
};

/// A trailing dimension: its name; the layout builds its coordinates for the study.
struct TrailingEntry {
  const char* name;
  const char* long_name;
};

/// The output of `study`: its axes (zipped parameters after the first are named in the
/// axis long_name), trailing dimensions and the outputs of the catalogue
/// (grids/output_catalogue.hpp) the study stores, in catalogue order, then one variable
/// per zipped parameter after the first; no global attributes.
StudySchema output_layout(const Study& study);

/// Uncompressed size of a study's output: every variable over every point, the axis and
/// trailing coordinates and the done mask [bytes].
std::size_t expected_output_bytes(const Study& study, const StudySchema& layout);

std::span<const OutputEntry> output_catalogue();
std::span<const TrailingEntry> trailing_catalogue();

/// Sets every slot to the index of its output in `layout` (-1 if not stored).
void bind_output_slots(const StudySchema& layout, OutputSlots* slots);


}  // namespace vcmap::grid
