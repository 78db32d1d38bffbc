// Study configs: a robot, fixed conditions, solver options, grid axes and the outputs
// wanted, read from YAML (configs/studies/*.yaml document the schema in their headers;
// the README has the full table). Everything is SI after loading.
//
//   const Study study = load_study_file("configs/studies/workspace.yaml");
//   study.point_count();   // product of the axis sizes
//
// The last axis is the row: the engine (grids/engine.hpp) solves the points of a row in
// order, each warm-started from the previous one, and runs rows in parallel.
//
// Every error is an InputError "FILE:LINE: key PATH: ..." naming the offending value and
// what was expected (the located YAML reader of core/config.hpp).
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "core/conditions.hpp"
#include "core/fk.hpp"
#include "core/ik.hpp"
#include "core/robot.hpp"
#include "core/units.hpp"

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

/// What a swept parameter sets at each grid point.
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
};

/// True for the design targets (they change the Robot).
bool is_design(Target t);
/// True for the IK target pose parameters (target_x .. target_roll).
bool is_ik_target(Target t);

/// What a study solves at each grid point.
enum class StudyKind {
  fk,  ///< forward kinematics: the actuation is given, the shape is solved for (default)
  ik,  ///< inverse kinematics: the target pose is given, the actuation is solved for
};

/// Orientation of an IK target from its tilt, tilt azimuth and roll:
///   R_g = Rot(k, tilt) Rz(roll),  k = (-sin azimuth, cos azimuth, 0),
/// so that the target's z axis points at polar angle `tilt` from z_w and azimuth
/// `azimuth` about z_w (from +x_w towards +y_w), and `roll` turns the target about that
/// axis. tilt = roll = 0 is the identity (the straight robot's tip orientation).
Eigen::Matrix3d target_orientation(double tilt, double azimuth, double roll);

/// The fixed part of an IK study (section `ik:`); axes override the target components.
struct IkStudy {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  ///< target position p_g [m]
  double tilt = 0, tilt_azimuth = 0, roll = 0;         ///< target orientation [rad]
  bool orientation = true;  ///< false: position-only targets (no orientation axes allowed)
  IkFrame frame = IkFrame::tip;
  /// Fixed feed / base rotation; nullopt = an unknown of the IK (free). A feed or
  /// base_rotation axis fixes them per point.
  std::optional<double> feed, base_rotation;
  IkOptions options;  ///< method, tolerances, iteration budget, max_feed, steps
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

/// One grid dimension: one parameter, or several zipped ones that vary together.
struct GridAxis {
  std::string name;                         ///< dimension name (first parameter's, or `name:`)
  std::vector<Parameter> params;            ///< >= 1; params[0] gives the coordinate values
  std::vector<std::vector<double>> values;  ///< per parameter, all of size(), SI
  int line = 0;                             ///< line of the axis in the study file
  std::size_t size() const { return values.empty() ? 0 : values.front().size(); }
  bool zipped() const { return params.size() > 1; }
};

/// The outputs a study stores per grid point (status is always stored).
struct OutputSelection {
  bool solver = true;             ///< iterations, integrations, residual
  bool tip = true;                ///< tip_position [xyz]
  bool tip_rotation = false;      ///< tip_rotation [xyz, body_axis]
  bool rings = false;             ///< ring_position [ring, xyz], ring_rotation
  int shape_samples = 0;          ///< K shape samples [sample, xyz] (0 = none); sigma = k/(K-1)
  bool rod_displacements = false; ///< rod_displacement [rod] (the actuation, q = Q alpha)
  bool cc = false;                ///< cc_tip_position (and cc_shape / cc_tip_rotation)
  bool discrepancy = false;       ///< tip_discrepancy, tip_angle_discrepancy, shape_discrepancy
  int discrepancy_samples = 21;   ///< samples of the shape distance when shape_samples = 0
  bool assumption3 = false;       ///< assumption3_error
  /// compliance [twist, wrench], directional_stiffness [xyz], stable, min_stiffness_eigenvalue
  /// (core/stiffness.hpp: implicit function theorem on the exact shooting Jacobian);
  /// in IK studies at the FK solution of the IK actuation of each reachable target
  bool stiffness = false;
  /// lumped_directional_stiffness [xyz], lumped_couple_error: the lumped Cosserat rod bent
  /// to the same tip orientation (core/lumped_rod.hpp; one-segment robots at feed 0)
  bool lumped = false;
  // IK studies only.
  bool actuation = true;    ///< theta, delta [segment] and (when free) feed, base_rotation
  /// cc_command_position_error, cc_command_rotation_error: how far the VC robot's target
  /// frame lands from the target when commanded with the CC IK's actuation (one VC FK
  /// solve per point; needs cc).
  bool cc_command = false;
  /// Samples the VC solve must record: shape_samples, or discrepancy_samples when only
  /// the discrepancy needs them; 0 when none.
  int recorded_samples() const;
};

/// How a point without a usable warm start is solved.
struct ColdStartOptions {
  /// Continuation when a direct cold solve fails: for each entry S, ramp actuation and
  /// loads from the straight state in S equal steps, each warm-started from the last;
  /// the next entry is tried when a stage fails. Empty = no continuation.
  std::vector<int> continuation = {4, 16};
  /// Chain the points of a row (warm starts). false: every point is solved cold (for
  /// benchmarks and checks).
  bool warm_start = true;
};

/// A loaded, validated study.
struct Study {
  StudyKind kind = StudyKind::fk;
  std::string name;         ///< title
  std::string description;  ///< free text
  std::string source;       ///< file path, or the name of an embedded study
  std::string config_text;  ///< the YAML as given (provenance, resume check)
  RobotSpec robot;          ///< the base robot (design axes modify copies)
  std::string robot_source; ///< where the robot came from (file, "inline", embedded)
  Conditions conditions;    ///< fixed conditions (axes override them per point)
  FkOptions solver;
  ColdStartOptions cold;
  std::vector<GridAxis> axes;  ///< outermost first; the last is the row
  OutputSelection outputs;
  IkStudy ik;               ///< kind == ik: target, fixed feed/base rotation, IK options

  std::size_t row_length() const;   ///< size of the last axis
  std::size_t row_count() const;    ///< product of the other axis sizes (1 if one axis)
  std::size_t point_count() const;  ///< row_count() * row_length()
  /// True if any axis changes the robot (a Robot per distinct design combination).
  bool has_design_axes() const;
  /// True if actuation is given as rod displacements (fixed `rods:` or q axes).
  bool rod_actuation() const;
};

/// Loads a study file. A relative `robot:` path is taken relative to the study file.
Study load_study_file(const std::string& path);

/// Loads a study from YAML text; `source_name` names it in messages; relative robot
/// paths are resolved against `base_dir`.
Study load_study_yaml(const std::string& text, const std::string& source_name,
                      const std::filesystem::path& base_dir = {});

/// The embedded default study (configs/studies/default.yaml compiled in): the paper
/// robot's workspace and CC-vs-VC discrepancy map.
Study default_study();
/// Its YAML text, and the source name used for it.
const char* default_study_yaml();
inline constexpr const char* kDefaultStudySource = "configs/studies/default.yaml (embedded)";

/// Every parameter name an axis accepts for a robot of `segments` segments, e.g. for
/// help texts: "theta1", "delta1", "q1_1", ..., "tip_force_x", ... (for kind ik the
/// target pose parameters target_x .. target_roll replace the actuation).
std::vector<std::string> parameter_names(const RobotSpec& robot, StudyKind kind = StudyKind::fk);

/// Names of the status values of a study kind, in value order (the CF flag_meanings):
/// fk: converged max_iterations diverged invalid_input; ik: converged unreachable
/// max_iterations invalid_input.
const char* status_name(StudyKind kind, int value);

/// UDUNITS string of the SI unit of `dim` ("m", "rad", "N m", "1", ...).
std::string udunits(Dimension dim);

}  // namespace vcmap::grid
