// A rigid pose (position and orientation) in the world frame, shared by the solvers.
#pragma once

#include <Eigen/Core>
#include <Eigen/LU>

namespace vcmap {

/// A rigid pose in the world frame.
struct Pose {
  Eigen::Vector3d p = Eigen::Vector3d::Zero();      ///< position [m]
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  ///< orientation
};

/// |R^T R - I|_max into `deviation`, and whether R is a rotation to 1e-4 (finite,
/// det > 0): the tolerance solve_ik accepts, since it projects the target onto SO(3).
inline bool is_rotation(const Eigen::Matrix3d& R, double* deviation) {
  *deviation = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  return R.allFinite() && *deviation <= 1e-4 && R.determinant() > 0;
}

}  // namespace vcmap
