// Base-to-tip integration of the FK shooting problem, templated on the scalar.
// Internal to core (fk.cpp, stiffness, rod loads, the IK's pose Jacobian in ik.cpp); kept in
// a header so other solvers can reuse it.
#pragma once

#include <Eigen/Geometry>
#include <cmath>
#include <type_traits>
#include <utility>
#include <vector>

#include "core/model/pose.hpp"
#include "core/numerics/so3.hpp"
#include "core/model/vcm.hpp"

namespace vcmap::detail {

/// Observer that ignores every node (the hot path).
struct NoObserver {
  template <class T>
  void operator()(double, int, const State<T>&, const RegionParams<T>&) {}
};

/// The stem of shoot_from(): of length rc.feed, integrated and observed as the segments are
/// (the FK's). The IK's pose Jacobian passes a callable instead (core/solvers/ik.cpp).
struct FeedStem {};

/// The forward shooting, base to tip, for unknowns x (size 6 + 2n, scalar T): from the base
/// state (rotation R0, base load x[0..5] in world) through the stem and segments 1..n with
/// the ring conditions; writes the 6 + 2n residuals. The stem is FeedStem{}, or a callable
/// stem(State<T>* y, const RegionParams<T>& P0) that integrates it (not observed) when its
/// length is an unknown. `tip_state` receives the state at ring n (proximal side),
/// `ring_poses` (may be null) value poses of rings 1..n. Returns false on non-finite values.
/// One loop for the stem and the segments: the scalar step has one call site and GCC
/// inlines it (with two, it stayed out of line: 1.4 % more instructions per FK
/// integration, callgrind on BM_fk_integration).
template <class T, class Stem, class Observer>
bool shoot_from(const Robot& robot, const ResolvedConditions& rc, Integrator method, int steps,
                const T* x, const Mat3<T>& R0, const Stem& stem, T* res, State<T>* tip_state,
                std::vector<Pose>* ring_poses, std::vector<RegionParams<T>>& params,
                StepScratch<T>& sc, Observer&& observe) {
  const int n = robot.num_segments();
  std::vector<Vec2<T>>& mu = sc.mu;
  mu.resize(n);
  for (int k = 0; k < n; ++k) mu[k] = Vec2<T>(x[6 + 2 * k], x[7 + 2 * k]);
  params.resize(n + 1);
  for (int i = 0; i <= n; ++i) params[i] = region_params<T>(robot, rc, i, mu);

  State<T> y;
  y.p.setZero();
  y.set_rotation(R0);
  y.set_world_load(Vec3<T>(x[0], x[1], x[2]), Vec3<T>(x[3], x[4], x[5]));
  y.U.setZero();
  int first = 1;
  if constexpr (std::is_same_v<Stem, FeedStem>) {
    if (rc.feed > 0) first = 0;
  } else {
    stem(&y, params[0]);
  }
  double s = 0;
  for (int i = first; i <= n; ++i) {
    const RegionParams<T>& P = params[i];
    const double len = (i == 0) ? rc.feed : robot.region(i).length;
    const double h = len / steps;
    observe(s, i, y, P);
    for (int k = 0; k < steps; ++k) {
      step(method, P, h, &y, &sc.k1, &sc.k2, &sc.k3, &sc.k4, &sc.tmp);
      s = (k + 1 == steps) ? s + (len - h * k) : s + h;  // land exactly on the ring
      observe(s, i, y, P);
    }
    if (i == 0) continue;  // stem joins segment 1 without a ring
    const int seg = i - 1;
    // Rod-length condition r_q,i = U(lambda_i) - alpha_i - L_all,i mu_i  (docs/model.md §6)
    const double Lall = robot.spec().segments[seg].rod_total_length;
    const Vec2<T> rq = y.U - rc.alpha[seg].template cast<T>() - mu[seg] * Lall;
    res[6 + 2 * seg] = rq.x();
    res[7 + 2 * seg] = rq.y();
    if (ring_poses) {
      Pose& pose = (*ring_poses)[seg];
      for (int a = 0; a < 3; ++a) {
        pose.p[a] = value_of(y.p[a]);
        for (int b = 0; b < 3; ++b) pose.R(a, b) = value_of(y.R(a, b));
      }
    }
    Vec3<T> v, u;
    strains(P, y, &v, &u);  // proximal-side shear for the ending rods
    const Vec3<T> b = segment_rod_moment_body<T>(robot, seg, mu[seg], v);
    Vec3<T> F = rc.ring_force[seg].template cast<T>();
    Vec3<T> M = rc.ring_moment[seg].template cast<T>();
    if (i == n) {
      // End-effector tip load acts on ring n (docs/model.md §6). The residuals in world.
      const Vec3<T> lever = y.R.col(2) * robot.end_effector_length();
      F += rc.tip_force.template cast<T>();
      M += lever.cross(rc.tip_force.template cast<T>()) + rc.tip_moment.template cast<T>();
      const Vec3<T> rn = y.n - F;
      const Vec3<T> rm = y.R * (y.mb + b) - M;
      for (int a = 0; a < 3; ++a) {
        res[a] = rn[a];
        res[3 + a] = rm[a];
      }
      *tip_state = y;
    } else {
      y.n -= F;  // n+ = n- - F_i   (eq. 27); in the body frame mb+ = mb- - R^T M_i + sum r x f (eq. 28)
      y.mb += b - y.R.transpose() * M;
    }
  }
  for (int k = 0; k < 6 + 2 * n; ++k) {
    if (!std::isfinite(value_of(res[k]))) return false;
  }
  return true;
}

/// Integrates base to tip for unknowns x (size 6 + 2n, scalar T) and writes the 6 + 2n
/// residuals: shoot_from() with the base rotation and the feed of rc. `tip_state` receives
/// the state at ring n (proximal side). `ring_poses` (may be null) receives value poses of
/// rings 1..n. Returns false on non-finite values.
template <class T, class Observer>
bool shoot(const Robot& robot, const ResolvedConditions& rc, Integrator method, int steps,
           const T* x, T* res, State<T>* tip_state, std::vector<Pose>* ring_poses,
           std::vector<RegionParams<T>>& params, StepScratch<T>& sc, Observer&& observe) {
  return shoot_from<T>(robot, rc, method, steps, x, rot_z(rc.base_rotation).template cast<T>(),
                       FeedStem{}, res, tip_state, ring_poses, params, sc,
                       std::forward<Observer>(observe));
}

}  // namespace vcmap::detail
