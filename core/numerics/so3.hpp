// Every SO(3) helper of the solvers, in one place. Templated on the scalar where the
// forward-mode AD of core/numerics/dual.hpp needs it (Vec3<Dual<N>> etc.).
//
// Two rotations about z and two rotation logs exist on purpose: they are arithmetically
// different (other formulas, so other rounding), and each caller keeps the one it has
// always used, so that every output stays bit-identical:
//  * rot_z(phi): [c -s 0; s c 0; 0 0 1] from cos and sin of phi (phi double or dual);
//    rot_z_angle_axis(phi): Eigen's AngleAxis conversion, whose diagonal is
//    (1 - c) a_i a_i + c (so R(2, 2) = (1 - c) + c, not always exactly 1).
//  * so3_log(R): atan2-based, accurate near 0 and near pi (IK residuals);
//    rotation_log(R): Eigen's AngleAxis conversion, angle * axis (diagnostics, FD checks).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace vcmap {

template <class T> using Vec2 = Eigen::Matrix<T, 2, 1>;
template <class T> using Vec3 = Eigen::Matrix<T, 3, 1>;
template <class T> using Mat3 = Eigen::Matrix<T, 3, 3>;

/// The skew-symmetric matrix of w: hat(w) v = w x v.
inline Eigen::Matrix3d hat(const Eigen::Vector3d& w) {
  Eigen::Matrix3d W;
  W << 0, -w.z(), w.y(), w.z(), 0, -w.x(), -w.y(), w.x(), 0;
  return W;
}

/// hat() for any scalar (double or dual).
template <class T>
Mat3<T> hat(const Vec3<T>& w) {
  Mat3<T> H;
  H << T(0), -w.z(), w.y(), w.z(), T(0), -w.x(), -w.y(), w.x(), T(0);
  return H;
}

/// Rz(phi) for a double or dual angle, from cos(phi) and sin(phi). A constant rotation
/// in dual arithmetic is rot_z(phi).template cast<T>().
template <class T>
Mat3<T> rot_z(const T& phi) {
  using std::cos;
  using std::sin;
  Mat3<T> R = Mat3<T>::Identity();
  const T c = cos(phi), s = sin(phi);
  R(0, 0) = c; R(0, 1) = -s;
  R(1, 0) = s; R(1, 1) = c;
  return R;
}

/// Rz(phi) by Eigen's AngleAxis (the disk model's and the CC model's; see the file comment).
inline Eigen::Matrix3d rot_z_angle_axis(double phi) {
  return Eigen::AngleAxisd(phi, Eigen::Vector3d::UnitZ()).toRotationMatrix();
}

/// exp(hat(w)) by Eigen's AngleAxis; first order below |w| = 1e-12.
inline Eigen::Matrix3d so3_exp(const Eigen::Vector3d& w) {
  const double th = w.norm();
  if (th < 1e-12) return Eigen::Matrix3d::Identity() + hat(w);
  return Eigen::AngleAxisd(th, w / th).toRotationMatrix();
}

/// Rotation vector of R (log map) by Eigen's AngleAxis conversion: angle * axis.
inline Eigen::Vector3d rotation_log(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.angle() * aa.axis();
}

/// Rotation vector of R (log map), accurate near 0 and pi.
inline Eigen::Vector3d so3_log(const Eigen::Matrix3d& R) {
  const Eigen::Vector3d v(R(2, 1) - R(1, 2), R(0, 2) - R(2, 0), R(1, 0) - R(0, 1));
  const double s = 0.5 * v.norm();             // sin(angle)
  const double c = 0.5 * (R.trace() - 1.0);    // cos(angle)
  const double a = std::atan2(s, c);
  if (s < 1e-7 && c > 0) return 0.5 * (1.0 + a * a / 6.0) * v;  // a / (2 sin a) -> 1/2 + a^2/12
  if (c < -0.9) {
    // Near pi the antisymmetric part is small: take the axis from the symmetric part.
    const Eigen::Matrix3d B = 0.5 * (R + R.transpose()) - c * Eigen::Matrix3d::Identity();
    int k = 0;
    B.diagonal().maxCoeff(&k);
    Eigen::Vector3d axis = B.col(k) / std::sqrt(std::max(B(k, k), 1e-300));
    if (axis.dot(v) < 0) axis = -axis;
    return a * axis.normalized();
  }
  return (a / (2.0 * s)) * v;
}

/// Inverse of the left Jacobian of SO(3) at rotation vector w: d log(exp(dw) exp(w)) / d dw.
inline Eigen::Matrix3d so3_left_jacobian_inverse(const Eigen::Vector3d& w) {
  const double t = w.norm();
  const Eigen::Matrix3d W = hat(w);
  double c;  // (1/t^2 - (1 + cos t) / (2 t sin t))
  if (t < 1e-4) {
    c = 1.0 / 12.0 + t * t / 720.0;
  } else {
    c = 1.0 / (t * t) - (1.0 + std::cos(t)) / (2.0 * t * std::sin(t));
  }
  return Eigen::Matrix3d::Identity() - 0.5 * W + c * W * W;
}

}  // namespace vcmap
