// Assumption map of the VCM against the discrete-disk model (issue 8): the discrepancy
// versus bend angle, disk count (spacing) and a tip-load magnitude, computed in parallel
// and written as a CF/netCDF-4-compatible HDF5 file (docs/hdf5-layout.md §10).
//
// The map config (YAML) is documented in configs/disks/assumption_map.yaml; errors name
// FILE:LINE, the key, the value and what was expected (core/model/config.hpp reader).
//
// Grid: dimensions (tip_load, disks, theta), theta fastest. A row is one (load, disks)
// combination; rows run in parallel (oneTBB), the points of a row in theta order, each
// disk solve warm-started from the previous converged point of its row. The result
// depends only on the config, never on the thread count or scheduling (only the wall
// clock times, stored in the *_solve_time variables, differ between runs).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "core/reference/disk_model.hpp"
#include "core/solvers/fk.hpp"
#include "core/model/robot.hpp"
#include "outputs/h5.hpp"

namespace vcmap::out {

/// A parsed and validated map config (SI units).
struct DiskMapConfig {
  std::string source;          ///< file name (for messages and provenance)
  std::string text;            ///< the config text as read
  std::string title;
  RobotSpec robot;
  std::string robot_source;    ///< "fig8 (built in)", a path, or "inline"
  std::vector<double> delta;   ///< per segment [rad]
  Eigen::Vector3d tip_force = Eigen::Vector3d::Zero();   ///< fixed part [N]
  Eigen::Vector3d tip_moment = Eigen::Vector3d::Zero();  ///< fixed [N m]
  /// Fixed backbone load f_e [N/m] (shared by the rods; single-segment robots only)
  Eigen::Vector3d distributed_force = Eigen::Vector3d::Zero();
  std::vector<double> theta;   ///< axis: bend angle of every segment [rad]
  std::vector<int> disks;      ///< axis: disks per segment (every segment the same)
  std::vector<double> load;    ///< axis: tip-force magnitude along load_direction [N]
  Eigen::Vector3d load_direction = Eigen::Vector3d::UnitY();  ///< unit vector, world
  int samples = 41;            ///< shape samples for the shape discrepancy
  bool warm_start = true;      ///< seed each disk solve from the previous point of its row
  DiskOptions disk_options;
  FkOptions fk_options;        ///< steps_per_region 200 unless configured
  std::size_t points() const { return load.size() * disks.size() * theta.size(); }
  std::size_t rows() const { return load.size() * disks.size(); }
};

/// Parses map YAML text; `source_name` names it in messages, relative robot paths are
/// resolved against its directory. Throws InputError "FILE:LINE: key K: ...".
DiskMapConfig parse_disk_map(const std::string& text, const std::string& source_name);

/// Reads and parses a map file.
DiskMapConfig load_disk_map(const std::string& path);

/// Outputs of one map point. Discrepancies are NaN unless both models converged, disk
/// outputs NaN unless the disk model converged.
struct DiskMapPoint {
  std::uint8_t vcm_status = 3, disk_status = 3;  ///< SolveStatus codes
  std::uint8_t disk_start = 0;                   ///< DiskSolution::Start code
  double tip_discrepancy = NAN;          ///< [m]
  double tip_discrepancy_percent = NAN;  ///< [% of the length]
  double shape_discrepancy_max = NAN, shape_discrepancy_mean = NAN;  ///< [m]
  double tip_angle_discrepancy = NAN, tip_twist_discrepancy = NAN;   ///< [rad]
  double disk_max_twist = NAN;    ///< [rad]
  double disk_max_torsion = NAN;  ///< [rad/m]
  std::int32_t disk_iterations = 0, disk_continuation_steps = 0, disk_unknowns = 0;
  std::int32_t vcm_iterations = 0;
  double disk_residual = NAN;
  double disk_solve_time = 0, vcm_solve_time = 0;  ///< [s], wall clock
  Eigen::Vector3d vcm_tip = Eigen::Vector3d::Constant(NAN), disk_tip = Eigen::Vector3d::Constant(NAN);
};

struct DiskMapResult {
  std::vector<DiskMapPoint> points;  ///< C order over (load, disks, theta)
  double seconds = 0;                ///< wall clock of the whole map
  int threads = 1;
  const DiskMapPoint& at(const DiskMapConfig& c, std::size_t il, std::size_t id, std::size_t it) const {
    return points[(il * c.disks.size() + id) * c.theta.size() + it];
  }
};

/// The conditions of grid point (il, it) (the disk count is the layout).
Conditions disk_map_conditions(const DiskMapConfig& c, std::size_t il, std::size_t it);

/// Computes the map with `threads` workers (0: all cores). `progress` (may be empty) is
/// called after each finished row with the number of finished rows (from any thread,
/// serialised). Throws InputError if the config is rejected by the disk model.
DiskMapResult run_disk_map(const DiskMapConfig& config, int threads,
                           const std::function<void(std::size_t)>& progress = {});

/// Writes the map to `path` via `path.partial` (renamed at the end). Refuses to replace
/// an existing file unless `force`. `extra` goes to the global attributes.
void write_disk_map(const DiskMapConfig& config, const DiskMapResult& result,
                    const std::string& path, bool force, const Attributes& extra = {});

}  // namespace vcmap::out
