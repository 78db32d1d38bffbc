// Small SO(3) helpers shared by the solvers (double precision; the templated ODE code in
// core/vcm.hpp has its own cross products on Vec3<T>).
#pragma once

#include <Eigen/Core>

namespace vcmap {

/// The skew-symmetric matrix of w: hat(w) v = w x v.
inline Eigen::Matrix3d hat(const Eigen::Vector3d& w) {
  Eigen::Matrix3d W;
  W << 0, -w.z(), w.y(), w.z(), 0, -w.x(), -w.y(), w.x(), 0;
  return W;
}

}  // namespace vcmap
