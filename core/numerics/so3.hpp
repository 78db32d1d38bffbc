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

#include "core/numerics/dual.hpp"

namespace vcmap {

template <class T> using Vec2 = Eigen::Matrix<T, 2, 1>;
template <class T> using Vec3 = Eigen::Matrix<T, 3, 1>;
template <class T> using Mat3 = Eigen::Matrix<T, 3, 3>;
template <class T> using Vec4 = Eigen::Matrix<T, 4, 1>;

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

// ---- Unit quaternions: the integrated rotation state of every rod ODE -------------------
// q = (w, x, y, z) with R(q) the rotation of the body frame in the world. R' = R hat(u)
// (u the body-frame curvature) is q' = 1/2 q (0, u). The integrators advance q by RK4 and
// project it back onto |q| = 1 after every step, so every rotation they return is R(q) of a unit
// q: orthonormal to round-off however many steps (RK4 on R itself drifts off SO(3) by the
// local error, ~1e-6 over an integration). Stage points keep the unnormalised q: R(q) of
// the form 1 - 2(y^2 + z^2), ... is a smooth extension off the unit sphere, so the scheme
// stays a 4th-order RK4 of a smooth ODE whose exact solution keeps |q| = 1, and the
// normalisation (an O(h^5) correction) keeps the order (Hairer, Lubich and Wanner,
// Geometric Numerical Integration, IV.4, projection methods). Everything is + - * / and
// sqrt, so Dual<N> gives the exact derivative of the discrete scheme. The VCM kernel
// ends its steps with quat_finish_step (R of q / |q| by one division, no square root);
// the reference models (disk model, lumped rod) with quat_normalize.

/// R(q) for a quaternion (w, x, y, z), with the products scaled by k: I + k (w hat(v) +
/// hat(v)^2) for v = (x, y, z). k = 2 gives the rotation of a unit q (and a smooth
/// extension off the unit sphere: the stage points); k = 2 / |q|^2 gives the rotation of
/// q / |q| for any q != 0.
template <class T, class K>
[[gnu::always_inline]] inline Mat3<T> quat_to_rotation_scaled(const Vec4<T>& q, const K& k) {
  const T w = q[0], x = q[1], y = q[2], z = q[3];
  const T xx = x * x, yy = y * y, zz = z * z;
  const T xy = x * y, xz = x * z, yz = y * z;
  const T wx = w * x, wy = w * y, wz = w * z;
  Mat3<T> R;
  R(0, 0) = 1.0 - k * (yy + zz); R(0, 1) = k * (xy - wz);       R(0, 2) = k * (xz + wy);
  R(1, 0) = k * (xy + wz);       R(1, 1) = 1.0 - k * (xx + zz); R(1, 2) = k * (yz - wx);
  R(2, 0) = k * (xz - wy);       R(2, 1) = k * (yz + wx);       R(2, 2) = 1.0 - k * (xx + yy);
  return R;
}

/// R(q) = I + 2 (w hat(v) + hat(v)^2); a rotation when |q| = 1.
template <class T>
[[gnu::always_inline]] inline Mat3<T> quat_to_rotation(const Vec4<T>& q) {
  return quat_to_rotation_scaled(q, 2.0);
}

/// A unit quaternion of the rotation R (Shepperd's method: the largest of |w|, |x|, |y|,
/// |z| from the diagonal, the others from off-diagonal sums, so it is accurate at any
/// angle). The branch is chosen on values; a dual R gives the derivative of that branch.
template <class T>
inline Vec4<T> quat_from_rotation(const Mat3<T>& R) {
  using std::sqrt;
  const double d0 = value_of(R(0, 0)), d1 = value_of(R(1, 1)), d2 = value_of(R(2, 2));
  const double tr = d0 + d1 + d2;
  Vec4<T> q;
  if (tr >= d0 && tr >= d1 && tr >= d2) {
    const T s = sqrt(R(0, 0) + R(1, 1) + R(2, 2) + 1.0) * 2.0;  // 4 w
    q << s * 0.25, (R(2, 1) - R(1, 2)) / s, (R(0, 2) - R(2, 0)) / s, (R(1, 0) - R(0, 1)) / s;
  } else if (d0 >= d1 && d0 >= d2) {
    const T s = sqrt(R(0, 0) - R(1, 1) - R(2, 2) + 1.0) * 2.0;  // 4 x
    q << (R(2, 1) - R(1, 2)) / s, s * 0.25, (R(0, 1) + R(1, 0)) / s, (R(0, 2) + R(2, 0)) / s;
  } else if (d1 >= d2) {
    const T s = sqrt(R(1, 1) - R(0, 0) - R(2, 2) + 1.0) * 2.0;  // 4 y
    q << (R(0, 2) - R(2, 0)) / s, (R(0, 1) + R(1, 0)) / s, s * 0.25, (R(1, 2) + R(2, 1)) / s;
  } else {
    const T s = sqrt(R(2, 2) - R(0, 0) - R(1, 1) + 1.0) * 2.0;  // 4 z
    q << (R(1, 0) - R(0, 1)) / s, (R(0, 2) + R(2, 0)) / s, (R(1, 2) + R(2, 1)) / s, s * 0.25;
  }
  return q;
}

/// q' = 1/2 q (0, u): the quaternion form of R' = R hat(u), u in the body frame.
template <class T>
[[gnu::always_inline]] inline Vec4<T> quat_rate(const Vec4<T>& q, const Vec3<T>& u) {
  const T a = u.x() * 0.5, b = u.y() * 0.5, c = u.z() * 0.5;
  return Vec4<T>(-(q[1] * a + q[2] * b + q[3] * c), q[0] * a + (q[2] * c - q[3] * b),
                 q[0] * b + (q[3] * a - q[1] * c), q[0] * c + (q[1] * b - q[2] * a));
}

/// q / |q|.
template <class T>
[[gnu::always_inline]] inline void quat_normalize(Vec4<T>* q) {
  using std::sqrt;
  const Vec4<T>& v = *q;
  const T inv = T(1.0) / sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2] + v[3] * v[3]);
  *q *= inv;
}

/// The end of an integration step: returns R(q / |q|), a rotation to round-off for any q,
/// by the scaled form with k = 2 / |q|^2 (one division, no square root: the step's
/// critical path), and rescales q by one Newton step of 1 / sqrt(|q|^2), (3 - |q|^2) / 2,
/// which leaves |q|^2 - 1 at O((|q|^2 - 1)^2) (the step moved it by the O(h^5) local error
/// only). The rotation does not depend on the scale of q (R, q' = 1/2 q (0, u) and u are
/// all homogeneous in q), so this is the projected RK4 step of the file comment.
template <class T>
[[gnu::always_inline]] inline Mat3<T> quat_finish_step(Vec4<T>* q) {
  const Vec4<T>& v = *q;
  const T n2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2] + v[3] * v[3];
  const T k = T(2.0) / n2;
  const Mat3<T> R = quat_to_rotation_scaled(v, k);
  *q *= T(1.5 - n2 * 0.5);
  return R;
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
