// The paper's path-following test (section III.D): the rectangle of targets and the
// height fallback that makes every target reachable.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "core/solvers/fk.hpp"
#include "core/solvers/ik.hpp"
#include "core/model/robot.hpp"

namespace vcmap {

// ---- The paper's path-following test (section III.D) --------------------------------

/// Geometry of the test path: a width x depth rectangle in the plane z_w = height,
/// perpendicular to the feed axis, with the long side along x_w and the short side
/// along -y_w (against gravity, y_w being the gravity direction). It starts at
/// [0, 0, height] (the midpoint of the edge y = 0) and runs +x, -y, -x, +y, +x back
/// towards the start: corners [30, 0], [30, -30], [-30, -30], [-30, 0] mm. `count`
/// targets at `spacing` along the perimeter (900 x 0.2 mm = the 180 mm perimeter).
/// Orientation identity.
struct PaperPathOptions {
  double height = 90e-3;    ///< z_w of the rectangle's plane [m]
  double width = 60e-3;     ///< side along x_w [m]
  double depth = 30e-3;     ///< side along -y_w [m]
  double spacing = 0.2e-3;  ///< arc length between consecutive targets [m]
  int count = 900;          ///< number of targets
  /// Height fallback: if a target is unreachable, try height +- k * height_step for
  /// k = 1, 2, ... up to max_height_change and take the nearest height at which every
  /// target is reachable (with and without the tip load below).
  double height_step = 0.5e-3;      ///< [m]
  double max_height_change = 40e-3; ///< [m]
  /// Reachability is checked unloaded and with this tip force (20 g along +y_w) [N].
  Eigen::Vector3d tip_force = Eigen::Vector3d(0, 0.02 * 9.80665, 0);
};

/// The path's targets at the given height (geometry only, no reachability check).
std::vector<Pose> paper_path_targets(const PaperPathOptions& options);

/// Result of make_paper_path.
struct PaperPath {
  std::vector<Pose> targets;
  double height = 0;        ///< height used [m]
  bool reachable = false;   ///< every target converged, unloaded and loaded
  bool fell_back = false;   ///< the requested height was not reachable
  std::string message;      ///< what was checked and chosen
};

/// The path at the requested height or, if some target is unreachable there, at the
/// nearest reachable height (checked with warm-started tip-to-base IK along the path).
PaperPath make_paper_path(const Robot& robot, IkWorkspace& ws, const PaperPathOptions& options,
                          const IkOptions& ik_options = {});

}  // namespace vcmap
