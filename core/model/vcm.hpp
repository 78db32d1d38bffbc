// The VCM kernel: state, right-hand side, ring conditions and fixed-step integration
// (docs/model.md §5-§6). Templated on the scalar so that the same code runs with
// double and with Dual<N> (dual.hpp) for exact sensitivities of the discrete scheme.
#pragma once

#include <Eigen/Core>
#include <type_traits>
#include <vector>

#include "core/model/conditions.hpp"
#include "core/numerics/dual.hpp"
#include "core/numerics/rk4.hpp"
#include "core/model/robot.hpp"
#include "core/numerics/so3.hpp"

namespace vcmap {

/// Integration scheme for the fixed-step ODE solve.
enum class Integrator { rk4, euler };

/// State along the arc length s (docs/model.md §5.1): p, R and the internal force n in
/// world; the internal moment in the body frame, mb = R^T m (m excludes the rod forces'
/// moment about the axis); U accumulated body curvature (drives the rod length
/// condition). The rotation is integrated as the unit quaternion q (core/numerics/so3.hpp);
/// R = R(q) is kept alongside for the right-hand side and the readers. Set the rotation
/// with set_rotation(), never R alone; set or read the world moment with set_world_load()
/// and m_world() (they need R, so after set_rotation()).
///
/// Why these frames. n' = -f_e is constant per region, so RK4 integrates the world force
/// exactly and the base force balances the external loads to round-off (a body-frame
/// force, nb' = -u x nb, would balance them only to the discretization error: 1e-7 at 16
/// steps). The moment in the body frame gives the curvature without R (u_xy = mb_xy / EI),
/// so the quaternion's rate no longer waits for R = R(q) and R^T m at every stage, and the
/// world cross product p' x n and R (u x b) become one body-frame sum. One scalar
/// integration 4.35 -> 3.9 us (README, Performance).
template <class T>
struct State {
  Vec3<T> p;  ///< position of the central axis [m]
  Vec4<T> q;  ///< unit quaternion (w, x, y, z) of R: the integrated rotation
  Mat3<T> R;  ///< orientation of the cross-section frame, R(q) (in a derivative k: unused)
  Vec3<T> n;   ///< internal force, world [N]
  Vec3<T> mb;  ///< internal moment without rod forces' moment, body frame, R^T m [N m]
  Vec2<T> U;  ///< integral of [u_x, u_y] over s [rad]

  /// Starts the integration at rotation R0 (a rotation matrix): R = R0, q its quaternion.
  void set_rotation(const Mat3<T>& R0) {
    R = R0;
    q = quat_from_rotation(R0);
  }

  /// Sets the internal force and moment from their world values (R must be set).
  void set_world_load(const Vec3<T>& n_w, const Vec3<T>& m_w) {
    n = n_w;
    mb = R.transpose() * m_w;
  }
  /// The internal moment (without the rod forces' moment) in world, R mb.
  Vec3<T> m_world() const { return R * mb; }

  /// this += d a, for a step length a of scalar type H (double, or dual for the IK's stem).
  /// `a` by value: a reference could alias the state, and the compiler would then reload
  /// it after every store (measured: the RK4 step 70 % more instructions). R is not
  /// touched: the step refreshes it from q (finish_step).
  template <class H>
  [[gnu::always_inline]] State& axpy(H a, const State& d) {
    p += d.p * a; q += d.q * a; n += d.n * a; mb += d.mb * a; U += d.U * a;
    return *this;
  }

  /// The RK4 stage point for the right-hand side: q, n and mb of y + d a, element by
  /// element the same rounding as `*this = y; axpy(a, d)`, in one pass (a copy then an
  /// out-of-line axpy cost 8 % more instructions per FK integration), and R = R(q) of the
  /// unnormalised stage quaternion. p and U, which rhs() does not read, are not formed
  /// (left as they were: 10 of a step's ~725 flops, bit-identical results).
  template <class H>
  [[gnu::always_inline]] void assign_stage(const State& y, H a, const State& d) {
    q = y.q + d.q * a; n = y.n + d.n * a; mb = y.mb + d.mb * a;
    R = quat_to_rotation(q);
  }

  /// End of a step: R = R(q / |q|), a rotation to round-off, and q rescaled to unit length
  /// (quat_finish_step, core/numerics/so3.hpp).
  [[gnu::always_inline]] void finish_step() { R = quat_finish_step(&q); }
};

/// Per-region constants of the right-hand side, for one value of the unknowns mu.
template <class T>
struct RegionParams {
  double bending = 0;        ///< N_i EI (+ K_C,xy in the stem) [N m^2]
  double shear = 0;          ///< N_i GA [N]
  // Reciprocals, so that the strains are products: a division on the critical path of
  // every stage cost more than the whole rotation update (README, Performance).
  double inv_bending = 0;    ///< 1 / bending
  double half_inv_bending = 0;  ///< 0.5 / bending (the quaternion rate q' = 1/2 q (0, u))
  double inv_shear = 0;      ///< 1 / shear
  Vec2<T> b_xy;              ///< sum_{k>=i} EA_k W_k mu_k: body xy of sum r x f [N m]
  Eigen::Vector2d g_rsum;    ///< sum_{k>=i} GA_k sum_j r_kj (xy) [N m]
  Eigen::Vector3d f_e;       ///< distributed force [N/m], world
  Eigen::Vector3d l_e;       ///< distributed moment [N], world
  bool has_l_e = false;      ///< l_e nonzero (else the right-hand side skips R^T l_e)
};

/// Body-frame shear strain and curvature of the central axis (eq. 21-22, 31).
template <class T>
[[gnu::always_inline]] inline void strains(const RegionParams<T>& P, const State<T>& y, Vec3<T>* v,
                                           Vec3<T>* u) {
  const T nbx = y.R(0, 0) * y.n[0] + y.R(1, 0) * y.n[1] + y.R(2, 0) * y.n[2];
  const T nby = y.R(0, 1) * y.n[0] + y.R(1, 1) * y.n[1] + y.R(2, 1) * y.n[2];
  *v = Vec3<T>(nbx * P.inv_shear, nby * P.inv_shear, T(1.0));
  *u = Vec3<T>(y.mb.x() * P.inv_bending, y.mb.y() * P.inv_bending, T(0.0));
}

/// Body-frame sum over the present rods of r_kj x f_kj (eq. 20 with f = K_E vt).
template <class T>
[[gnu::always_inline]] inline Vec3<T> rod_moment_body(const RegionParams<T>& P, const Vec3<T>& v) {
  return Vec3<T>(P.b_xy.x(), P.b_xy.y(), P.g_rsum.x() * v.y() - P.g_rsum.y() * v.x());
}

/// dy/ds of docs/model.md §5 in region P, with the moment in the body frame:
///   p' = R v, q' = 1/2 q (0, u), n' = -f_e, U' = u_xy,
///   mb' = -u x mb - v x nb - u x b - R^T l_e,   nb = R^T n,
/// the world equation m' = -p' x n - l_e - R (u x b) (eq. 20) with m = R mb, R' = R hat(u)
/// and p' x n = R (v x nb). v = [nb_xy / GA, 1] and u = [mb_xy / EI, 0] (eq. 21-22, 31);
/// b = sum r x f in the body frame (rod_moment_body). (v x nb)_z = vx nby - vy nbx is zero
/// (v_xy is nb_xy scaled) and is not formed.
template <class T>
inline void rhs(const RegionParams<T>& P, const State<T>& y, State<T>* dy) {
  const Mat3<T>& R = y.R;
  const T nbx = R(0, 0) * y.n[0] + R(1, 0) * y.n[1] + R(2, 0) * y.n[2];  // nb = R^T n
  const T nby = R(0, 1) * y.n[0] + R(1, 1) * y.n[1] + R(2, 1) * y.n[2];
  const T nbz = R(0, 2) * y.n[0] + R(1, 2) * y.n[1] + R(2, 2) * y.n[2];
  const T mbx = y.mb[0], mby = y.mb[1], mbz = y.mb[2];
  const T vx = nbx * P.inv_shear, vy = nby * P.inv_shear;
  const T ux = mbx * P.inv_bending, uy = mby * P.inv_bending;
  dy->p = R.col(2) + R.col(0) * vx + R.col(1) * vy;  // p' = R v, v = [vx, vy, 1]  (eq. 4)
  // R' = R hat(u) with u_z = 0 (eq. 5), as q' = 1/2 q (0, u) (quat_rate with u_z = 0)
  const T a = mbx * P.half_inv_bending, c = mby * P.half_inv_bending;
  dy->q = Vec4<T>(-(y.q[1] * a + y.q[2] * c), y.q[0] * a - y.q[3] * c,
                  y.q[0] * c + y.q[3] * a, y.q[1] * c - y.q[2] * a);
  // u x b with u_z = 0 (b_z from rod_moment_body)
  const T bz = P.g_rsum.x() * vy - P.g_rsum.y() * vx;
  const T uxb_z = ux * P.b_xy.y() - uy * P.b_xy.x();
  dy->n = -P.f_e.template cast<T>();                 // n' = -f_e         (eq. 17)
  // mb' = -(u x mb) - (v x nb) - (u x b), v x nb = (vy nbz - nby, nbx - vx nbz, 0)
  dy->mb = Vec3<T>(-(uy * mbz + (vy * nbz - nby) + uy * bz),
                   ux * mbz - (nbx - vx * nbz) + ux * bz,
                   uy * mbx - ux * mby - uxb_z);
  if (P.has_l_e) dy->mb -= R.transpose() * P.l_e.template cast<T>();
  dy->U = Vec2<T>(ux, uy);                           // U' = u_xy
}

namespace detail {

/// The body of step() below.
/// (Not always_inline: GCC then inlines it before flattening step_flat, and the lambdas
/// stay out of line again.)
template <class T, class H>
inline void step_body(Integrator method, const RegionParams<T>& P, const H& h, State<T>* y,
                      State<T>* k1, State<T>* k2, State<T>* k3, State<T>* k4, State<T>* tmp) {
  const RegionParams<T> Pl = P;  // a local copy: the stages' stores cannot alias it
  const H hl = h;
  const auto f = [&Pl](const State<T>& s, State<T>* ds) { rhs(Pl, s, ds); };
  const auto add = [](State<T>* s, const H& a, const State<T>& d) { s->axpy(a, d); };
  const auto stage = [](State<T>* t, const State<T>& s, const H& a, const State<T>& d) {
    t->assign_stage(s, a, d);
  };
  if (method == Integrator::euler) {
    numerics::euler_step(hl, y, k1, f, add);
  } else {
    numerics::rk4_step(hl, y, k1, k2, k3, k4, tmp, f, add, stage);
  }
  y->finish_step();
}

/// The scalar step, flattened (see step()), one function per method.
template <Integrator kMethod>
[[gnu::flatten]] inline void step_flat(const RegionParams<double>& P, double h,
                                       State<double>* y, State<double>* k1, State<double>* k2,
                                       State<double>* k3, State<double>* k4, State<double>* tmp) {
  step_body(kMethod, P, h, y, k1, k2, k3, k4, tmp);
}

}  // namespace detail

/// One fixed step of length h (negative h integrates towards the base) by the shared
/// steppers of core/numerics/rk4.hpp (sequential-axpy RK4, or Euler) on (p, q, n, m, U),
/// then q normalised and R = R(q) (docs/model.md §5.3). h is a double, or a dual number
/// when the step length is an unknown (the IK's stem, core/solvers/ik.cpp).
///
/// The scalar step (T = H = double, the hot path) is `flatten`ed: the stepper, its lambdas
/// and the right-hand side inlined into one body, the region's parameters and h copied to
/// locals. Without it GCC keeps the right-hand side's lambda out of line, every stage point
/// goes through memory and is reloaded in wider loads than it was stored with (store-
/// forwarding stalls: perf showed the hottest instructions to be those loads), and the
/// stores through the state pointers may alias the parameters, which are then reloaded.
/// The same operations in the same order: bit-identical results. One scalar integration
/// 4.96 -> 4.45 us (README, Performance). The dual steps are not flattened: their code grew
/// and BM_fk_cold was 30 % slower.
template <class T, class H>
inline void step(Integrator method, const RegionParams<T>& P, const H& h, State<T>* y,
                 State<T>* k1, State<T>* k2, State<T>* k3, State<T>* k4, State<T>* tmp) {
  if constexpr (std::is_same_v<T, double> && std::is_same_v<H, double>) {
    if (method == Integrator::rk4) {
      detail::step_flat<Integrator::rk4>(P, h, y, k1, k2, k3, k4, tmp);
    } else {
      detail::step_flat<Integrator::euler>(P, h, y, k1, k2, k3, k4, tmp);
    }
  } else {
    detail::step_body(method, P, h, y, k1, k2, k3, k4, tmp);
  }
}

/// Body-frame r x f summed over the rods of segment `seg` only (0-based), used at its
/// end ring (eq. 27-28); `v` is the proximal-side shear.
template <class T>
inline Vec3<T> segment_rod_moment_body(const Robot& robot, int seg, const Vec2<T>& mu,
                                       const Vec3<T>& v) {
  const SegmentConstants& c = robot.segment(seg);
  const Vec2<T> bxy = (c.W * c.EA).template cast<T>() * mu;
  return Vec3<T>(bxy.x(), bxy.y(), c.GA * (c.r_sum.x() * v.y() - c.r_sum.y() * v.x()));
}

/// Fills the region parameters for region i (0 = stem) given mu of every segment.
template <class T>
inline RegionParams<T> region_params(const Robot& robot, const ResolvedConditions& rc, int i,
                                     const std::vector<Vec2<T>>& mu) {
  RegionParams<T> P;
  const RegionConstants& r = robot.region(i);
  P.bending = r.bending;
  P.shear = r.shear;
  P.inv_bending = 1.0 / r.bending;
  P.half_inv_bending = 0.5 / r.bending;
  P.inv_shear = 1.0 / r.shear;
  P.b_xy = Vec2<T>(T(0.0), T(0.0));
  P.g_rsum.setZero();
  for (int k = std::max(i, 1) - 1; k < robot.num_segments(); ++k) {
    const SegmentConstants& c = robot.segment(k);
    P.b_xy += (c.W * c.EA).template cast<T>() * mu[k];
    P.g_rsum += c.GA * c.r_sum;
  }
  P.f_e = rc.f_e;
  P.l_e = rc.l_e;
  P.has_l_e = !rc.l_e.isZero(0.0);
  return P;
}

/// Scratch for one integration with scalar T (no allocation in the step loop).
template <class T>
struct StepScratch {
  State<T> k1, k2, k3, k4, tmp;
  std::vector<Vec2<T>> mu;  ///< mu of every segment for the current integration
};

/// Receives every node of a forward integration (for shapes and diagnostics).
/// `region` 0 is the stem; nodes include both ends of each region. An integration records
/// s, region, p, R, n and mb only; dp, u and m are derived by complete_nodes() for the one
/// integration whose nodes are used (every integration of a solve records, since which one
/// converges is known only afterwards).
struct NodeRecord {
  double s = 0;                 ///< arc length [m]
  int region = 0;
  Eigen::Vector3d p, dp;        ///< position and p' = R v (dp: after complete_nodes)
  Eigen::Matrix3d R;
  Eigen::Vector3d n, mb;        ///< internal force (world) and moment (body frame), as in State
  Eigen::Vector3d m;            ///< internal moment, world, R mb (after complete_nodes)
  Eigen::Vector2d u;            ///< body curvature [1/m] (after complete_nodes)
};

/// Fills dp = R v, u and m = R mb of every node from its R, n and mb (strains(),
/// the right-hand side's own formulas, so the values are those the integration had).
/// strains()'s expressions on the node's own members: a copy into a State first cost a
/// store-forwarding stall per node (perf: a third of outputs_from_nodes), for the same bits.
inline void complete_nodes(const Robot& robot, std::vector<NodeRecord>* nodes) {
  double inv_bending = 0, inv_shear = 0;
  int region = -1;
  for (NodeRecord& nd : *nodes) {
    if (nd.region != region) {
      region = nd.region;
      inv_bending = 1.0 / robot.region(region).bending;
      inv_shear = 1.0 / robot.region(region).shear;
    }
    const Vec3<double> nb = nd.R.transpose() * nd.n;
    const Vec3<double> v(nb.x() * inv_shear, nb.y() * inv_shear, 1.0);
    nd.dp = nd.R * v;
    nd.u = Eigen::Vector2d(nd.mb.x() * inv_bending, nd.mb.y() * inv_bending);
    nd.m = nd.R * nd.mb;
  }
}

}  // namespace vcmap
