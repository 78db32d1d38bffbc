// A rigid pose (position and orientation) in the world frame, shared by the solvers.
#pragma once

#include <Eigen/Core>

namespace vcmap {

/// A rigid pose in the world frame.
struct Pose {
  Eigen::Vector3d p = Eigen::Vector3d::Zero();      ///< position [m]
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  ///< orientation
};

}  // namespace vcmap
