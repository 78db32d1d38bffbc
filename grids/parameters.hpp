// The parameter registry: every parameter an axis of a study can sweep, declared once.
//
// Each family (grids/parameters.cpp, kFamilies) gives its name pattern, role, dimension,
// long_name, domain and how the engine applies a value. Everything else reads the table:
//
//   * resolve_parameter()  name -> Parameter (aliases, indices, range errors, long_name),
//   * parameter_names()    the inverse: every name a robot accepts, in a fixed order,
//   * role_misuse()        which study kinds take the family,
//   * ParameterFamily::domain   the values `check_domain` (grids/study.cpp) accepts,
//   * set_design / set_condition / set_pose / load_part: the engine's dispatch
//     (grids/engine.cpp design_spec, apply_conditions, ik_conditions, the load plans).
//
// Name patterns are literal text with placeholders:
//   {segment}   a segment number 1..n            e.g. theta{segment} -> theta2
//   {segment?}  the same, or none (every segment) e.g. rod_diameter{segment?} -> rod_diameter
//   {rod}       a rod number of that segment     q{segment}_{rod} -> q1_3
//   {ring}      a ring number 1..n               (load families: ring{ring}_force)
//   {axis}      x, y or z                        {load}_{axis} -> tip_force_y
//   {load}      a load family (kLoadFamilies)     {load}_polar -> ring2_moment_polar
// A number is written without leading zeros. Adding a parameter is one kFamilies entry
// (plus its Target and, for a new kind of effect, its apply function).
#pragma once

#include <Eigen/Core>
#include <limits>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "core/model/conditions.hpp"
#include "core/model/robot.hpp"
#include "core/model/units.hpp"

namespace vcmap::grid {

/// A vector load a parameter can address (world frame).
enum class LoadKind {
  tip_force,           ///< F_ee at the end-effector tip [N]
  tip_moment,          ///< M_ee at the end-effector tip [N m]
  ring_force,          ///< F_i on ring i [N]
  ring_moment,         ///< M_i on ring i [N m]
  distributed_force,   ///< f_e per unit length (weight: "2 g/m" along +y_w) [N/m]
  distributed_moment,  ///< l_e per unit length [N m/m]
};

/// What a swept parameter sets at each grid point: one registry family each.
enum class Target {
  // Actuation and operating conditions (same robot).
  theta,             ///< bend angle of `segment` [rad]
  delta,             ///< bend direction of `segment` [rad]
  rod_displacement,  ///< rod `rod` of `segment` [m]; see Parameter::rod
  feed,              ///< stem feed l [m]
  base_rotation,     ///< phi [rad]
  load_component,    ///< component `component` (0..2 = x, y, z) of load `load`
  load_magnitude,    ///< |load| along Parameter::direction (or the polar/azimuth axes)
  load_polar,        ///< angle of the load from +z_w [rad]
  load_azimuth,      ///< angle of the load about z_w from +x_w towards +y_w [rad]
  // Design parameters: a different Robot per value.
  segment_length,          ///< L_i [m]
  rod_total_length,        ///< L_all,i [m]; all segments: L_all,1 = value, offsets kept
  rod_diameter,            ///< d [m]
  pitch_radius,            ///< rho of every rod of the segment(s) [m]
  youngs_modulus,          ///< E [Pa]
  poisson_ratio,           ///< nu [-]
  stem_stiffness,          ///< K_C [N m^2]
  stem_stiffness_rel_rod,  ///< K_C as a multiple of EI of a segment-1 rod at that point [-]
  end_effector_length,     ///< L_ee [m]
  // Target pose of an IK study (kind: ik).
  target_x,             ///< target position, x_w component [m]
  target_y,             ///< target position, y_w component [m]
  target_z,             ///< target position, z_w component [m]
  target_tilt,          ///< angle of the target's z axis from z_w [rad]
  target_tilt_azimuth,  ///< direction of that tilt about z_w, from +x_w towards +y_w [rad]
  target_roll,          ///< rotation of the target about its own z axis [rad]
  // Disk layout of a disk study (kind: disks).
  disks_per_segment,    ///< disks per segment incl. its end disk, evenly spaced [-]
};

/// What a study solves at each grid point.
enum class StudyKind {
  fk,  ///< forward kinematics: the actuation is given, the shape is solved for (default)
  ik,  ///< inverse kinematics: the target pose is given, the actuation is solved for
  /// the VCM against the discrete-disk model (core/reference/disk_model.hpp): the
  /// actuation is given, both models are solved and compared (grids/disk_rows.cpp)
  disks,
};

/// One swept parameter, resolved against the robot.
struct Parameter {
  std::string name;       ///< canonical name, e.g. "theta1", "tip_force_y", "rod_diameter"
  Target target = Target::feed;
  int segment = -1;       ///< 0-based segment (or ring); -1 = every segment (design targets)
  int rod = -1;           ///< 0-based rod of `segment` (rod_displacement)
  LoadKind load = LoadKind::tip_force;  ///< load targets
  int component = 0;      ///< load_component: 0, 1, 2
  /// load_magnitude: unit direction the magnitude acts along (world) when no polar or
  /// azimuth axis is given; default the direction of the fixed load, else +y_w (gravity).
  Eigen::Vector3d direction = Eigen::Vector3d::UnitY();
  Dimension dim = Dimension::dimensionless;
  std::string units;      ///< UDUNITS string of the SI values, e.g. "rad", "N", "N m"
  std::string long_name;  ///< e.g. "bending angle of segment 1"
  int line = 0;           ///< line of the `param` key in the study file
};

/// What a family sets, which also decides the study kinds that take it.
enum class Role {
  actuation,  ///< theta, delta, rod displacements: FK studies only (IK solves for them)
  operating,  ///< feed, base rotation: both kinds
  load,       ///< external loads: both kinds
  design,     ///< robot design: a different Robot per value; both kinds
  ik_target,  ///< the target pose: IK studies only
  disk_layout,  ///< the disks of the disk model: disk studies only
};

/// The values a family accepts (SI): finite, and lo <= v <= hi (< when open).
struct Domain {
  double lo = -std::numeric_limits<double>::infinity();
  double hi = std::numeric_limits<double>::infinity();
  bool lo_open = false, hi_open = false;
  const char* expected = "a finite value";  ///< "expected ..." of the error message
  bool integer = false;  ///< whole numbers only (a count)
  bool contains(double v) const;
};

/// How a load family's value enters its load vector.
enum class LoadPart {
  none,       ///< not a load
  component,  ///< one world component, set directly
  magnitude,  ///< |load|: through the engine's load plan with the direction
  polar,      ///< direction angle from +z_w: through the load plan
  azimuth,    ///< direction angle about z_w: through the load plan
};

/// The target pose components of an IK point that axes set.
struct TargetPose {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  double tilt = 0, azimuth = 0, roll = 0;
};

/// One parameter family.
struct ParameterFamily {
  Target target;
  const char* pattern;  ///< name pattern (see the file comment)
  Role role;
  /// Dimension of the SI values; nullopt: the dimension of the load (LoadFamily::dim).
  std::optional<Dimension> dim;
  /// Template with the pattern's placeholders ({load}: the load's noun, {note}: its
  /// magnitude note), e.g. "bending angle of segment {segment}".
  const char* long_name;
  const char* long_name_all = nullptr;  ///< {segment?} given no number (every segment)
  Domain domain = {};
  LoadPart load_part = LoadPart::none;
  /// Design: changes the robot spec (base: the study's robot). Applied in axis order;
  /// `after_other_designs` ones afterwards (they depend on other design values).
  void (*set_design)(const Parameter&, double v, const RobotSpec& base, RobotSpec* spec) = nullptr;
  bool after_other_designs = false;
  /// Actuation, operating conditions and load components: changes the point's conditions.
  void (*set_condition)(const Robot&, const Parameter&, double v, Conditions*) = nullptr;
  /// IK target pose component.
  void (*set_pose)(double v, TargetPose*) = nullptr;
  /// Disk layout (disk studies): changes the disks per segment of the point.
  void (*set_layout)(const Parameter&, double v, std::vector<int>* disks_per_segment) = nullptr;
  /// Names that start like the pattern (its first literal, then its second) but do not
  /// match it get this message instead of "unknown parameter".
  const char* malformed = nullptr;
};

/// A load a load family addresses; the {load} of the load patterns.
struct LoadFamily {
  LoadKind kind;
  const char* pattern;  ///< "tip_force", "ring{ring}_force", ...
  Dimension dim;
  const char* noun;     ///< "tip force", "force on ring {ring}", ...
  const char* magnitude_note = "";  ///< appended to the magnitude's long_name
};

/// Another name of a family (the paper's symbols); resolves to the canonical name.
struct ParameterAlias {
  const char* pattern;    ///< e.g. "K_C", "L{segment}"
  const char* canonical;  ///< e.g. "stem_stiffness", "length{segment}"
  bool listed;            ///< in parameter_names (after its family's role block)
};

std::span<const ParameterFamily> parameter_families();
std::span<const LoadFamily> load_families();
std::span<const ParameterAlias> parameter_aliases();
/// The family of a target.
const ParameterFamily& parameter_family(Target t);

/// True for the design targets (they change the Robot).
bool is_design(Target t);
/// True for the IK target pose parameters (target_x .. target_roll).
bool is_ik_target(Target t);

/// Outcome of resolve_parameter: the parameter, or why not (`unknown`: no family
/// matches; otherwise `error` says which segment, ring or rod does not exist, or how the
/// name is malformed).
struct Resolved {
  std::optional<Parameter> parameter;
  bool unknown = false;
  std::string error;
};

/// Resolves a parameter name (or alias) for `robot`: canonical name, target, indices,
/// load, dimension and long_name (not units or line).
Resolved resolve_parameter(const std::string& given, const RobotSpec& robot);

/// The message when a study of `kind` cannot take `p` (given as `given`); empty if it can.
std::string role_misuse(const Parameter& p, StudyKind kind, const std::string& given);

/// Every parameter name an axis accepts for a robot of `segments` segments, e.g. for
/// help texts: "theta", "theta1", "delta1", "q1_1", ..., "tip_force_x", ... (for kind ik
/// the target pose parameters target_x .. target_roll replace the actuation; for kind
/// disks the disk layout replaces the design). Order: the role blocks (actuation or IK
/// target, operating, load, design or disk layout), each family expanded
/// over its indices and followed by the block's listed aliases; the load block goes load
/// by load (the fixed loads, then ring by ring), each with every load family.
std::vector<std::string> parameter_names(const RobotSpec& robot, StudyKind kind = StudyKind::fk);

/// The vector of load `kind` (ring: 0-based; the ring lists must be sized).
Eigen::Vector3d& load_vector(Loads& L, LoadKind kind, int ring);
/// Sizes the ring load list of `kind` to `segments` zero vectors if it is empty.
void size_ring_loads(Loads& L, LoadKind kind, int segments);

}  // namespace vcmap::grid
