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
// what was expected (the located YAML reader of core/model/config.hpp).
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "core/model/conditions.hpp"
#include "core/reference/disk_model.hpp"
#include "core/solvers/fk.hpp"
#include "core/solvers/ik.hpp"
#include "core/model/robot.hpp"
#include "core/model/units.hpp"
#include "grids/parameters.hpp"

namespace vcmap::grid {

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

/// The fixed part of a disk study (kind: disks; section `disk_model:`): the VCM and the
/// discrete-disk model (core/reference/disk_model.hpp) are solved at every point and
/// compared (grids/disk_rows.cpp).
struct DiskStudy {
  std::vector<int> disks;  ///< disks per segment incl. its end disk (axes disks, disks<i> override)
  DiskOptions options;     ///< the disk model's solver
  bool timings = false;    ///< outputs.timings: store the wall-clock solve times (not reproducible)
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
  /// (core/solvers/stiffness.hpp: implicit function theorem on the exact shooting Jacobian);
  /// in IK studies at the FK solution of the IK actuation of each reachable target
  bool stiffness = false;
  /// lumped_directional_stiffness [xyz], lumped_couple_error: the lumped Cosserat rod bent
  /// to the same tip orientation (core/reference/lumped_rod.hpp; one-segment robots at feed 0)
  bool lumped = false;
  /// rod_force, rod_max_strain, rod_max_strain_arc, rod_max_stress [rod]
  /// (core/solvers/rod_loads.hpp; in IK studies at the FK solution of the IK actuation)
  bool rod_loads = false;
  /// manipulability, inverse_condition, principal_stiffness [xyz] (core/solvers/dexterity.hpp)
  bool dexterity = false;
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
  DiskStudy disk;           ///< kind == disks: disk layout, disk solver, timings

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

// parameter_names(), resolve_parameter() and the families: grids/parameters.hpp.

/// Names of the status values of a study kind, in value order (the CF flag_meanings):
/// fk: converged max_iterations diverged invalid_input; ik: converged unreachable
/// max_iterations invalid_input.
const char* status_name(StudyKind kind, int value);

/// UDUNITS string of the SI unit of `dim` ("m", "rad", "N m", "1", ...).
std::string udunits(Dimension dim);

}  // namespace vcmap::grid
