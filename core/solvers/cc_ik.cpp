#include "core/solvers/cc_ik.hpp"

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <type_traits>

#include "core/numerics/dual.hpp"
#include "core/numerics/newton.hpp"
#include "core/numerics/so3.hpp"
#include "core/model/vcm.hpp"

namespace vcmap {
namespace detail {

namespace {

/// sin(t)/t and (1 - cos t)/t^2 as functions of t^2 (smooth at t = 0 for dual numbers).
template <class T>
void arc_coefficients(const T& t2, T* sinc, T* cosc) {
  if (value_of(t2) < 1e-8) {
    *sinc = 1.0 - t2 / 6.0 + t2 * t2 / 120.0;
    *cosc = 0.5 - t2 / 24.0 + t2 * t2 / 720.0;
  } else {
    using std::cos;
    using std::sin;
    using std::sqrt;
    const T t = sqrt(t2);
    *sinc = sin(t) / t;
    *cosc = (1.0 - cos(t)) / t2;
  }
}

/// The same for Dual<3> (the two-arc chord equations' Jacobian, below): value and
/// derivative with respect to t^2 in double and one chain rule each, with one sin and cos
/// of t instead of a dual sqrt, sin, cos and two divisions. Below t^2 = 1e-2 the series to
/// t^8, whose truncation is below 1e-15 (the closed-form derivatives lose 1e-16 / t^2 there
/// to cancellation). (The CC FK's Dual<8> keeps the generic version above.)
inline void arc_coefficients(const Dual<3>& t2, Dual<3>* sinc, Dual<3>* cosc) {
  const double x = t2.v;
  double s, c, ds, dc;  // sin(t)/t, (1 - cos t)/t^2 and their derivatives d/d(t^2)
  if (x < 1e-2) {
    s = 1.0 + x * (-1.0 / 6 + x * (1.0 / 120 + x * (-1.0 / 5040 + x * (1.0 / 362880))));
    ds = -1.0 / 6 + x * (2.0 / 120 + x * (-3.0 / 5040 + x * (4.0 / 362880 + x * (-5.0 / 39916800))));
    c = 0.5 + x * (-1.0 / 24 + x * (1.0 / 720 + x * (-1.0 / 40320 + x * (1.0 / 3628800))));
    dc = -1.0 / 24 + x * (2.0 / 720 + x * (-3.0 / 40320 + x * (4.0 / 3628800 + x * (-5.0 / 479001600))));
  } else {
    const double t = std::sqrt(x), sn = std::sin(t), cs = std::cos(t);
    s = sn / t;
    c = (1.0 - cs) / x;
    ds = (cs - s) / (2 * x);
    dc = (0.5 * s - c) / x;
  }
  *sinc = chain(t2, s, ds);
  *cosc = chain(t2, c, dc);
}

/// A circular arc of length L whose end frame is exp(hat([bx, by, 0])) in its start frame
/// (the bend vector b = theta [-sin delta, cos delta], docs/model.md §4): chord P and rotation.
template <class T>
void arc(const T& bx, const T& by, double L, Vec3<T>* P, Mat3<T>* R) {
  const T t2 = bx * bx + by * by;
  T sinc, cosc;
  arc_coefficients(t2, &sinc, &cosc);
  // exp(hat w) = I + sinc hat(w) + cosc hat(w)^2,  hat(w)^2 = w w^T - t^2 I  (w_z = 0)
  (*R)(0, 0) = 1.0 + cosc * (bx * bx - t2);
  (*R)(0, 1) = cosc * bx * by;
  (*R)(0, 2) = sinc * by;
  (*R)(1, 0) = cosc * bx * by;
  (*R)(1, 1) = 1.0 + cosc * (by * by - t2);
  (*R)(1, 2) = -sinc * bx;
  (*R)(2, 0) = -sinc * by;
  (*R)(2, 1) = sinc * bx;
  (*R)(2, 2) = 1.0 - cosc * t2;
  // P = L V(w) e3 = L [cosc by, -cosc bx, sinc]  (V the left Jacobian of SO(3))
  *P = Vec3<T>(cosc * by * L, -cosc * bx * L, sinc * L);
}

/// CC FK in alpha coordinates: pose of the target frame.
template <class T>
void cc_pose_t(const Robot& robot, const T* alpha, const T& feed, const T& phi, IkFrame frame,
               Vec3<T>* p, Mat3<T>* R) {
  const int n = robot.num_segments();
  *R = rot_z(phi);
  *p = R->col(2) * feed;
  T px(0.0), py(0.0);
  for (int i = 0; i < n; ++i) {
    const T bx = alpha[2 * i] - px, by = alpha[2 * i + 1] - py;  // bend of segment i
    px = alpha[2 * i];
    py = alpha[2 * i + 1];
    Vec3<T> P;
    Mat3<T> A;
    arc(bx, by, robot.region(i + 1).length, &P, &A);
    *p += *R * P;
    *R = *R * A;
  }
  if (frame == IkFrame::tip) *p += R->col(2) * robot.end_effector_length();
}

}  // namespace

// ---- Two segments, full pose: the chord reduction ------------------------------------

namespace {

/// Ring-2 pose (phi = 0; *R2 only if R2 is not null) of the arcs for unknowns
/// y = [w1x, w1y, l] and the known tip tangent; returns false if segment 2 would have to bend by pi or more. T = double is the
/// residual of the chord equations; T = Dual<3> seeded with y gives its exact Jacobian in
/// the same pass. Two places differ for the dual instance, where only the derivatives are
/// used: the stem arc is evaluated at l = 0 too (there it is the identity and P0 = 0, but
/// its l-derivative carries the stem's curvature), and below |zl_xy| = 1e-12 the log map's
/// factor theta / |zl_xy| is its series 1 + |zl_xy|^2 / 6 (hypot's derivative is 0/0 at 0).
template <class T>
bool two_arc_chain(const Robot& robot, const Vec3<T>& y, const Eigen::Vector3d& z2, double c,
                   Vec3<T>* p2, Mat3<T>* R2, Vec2<T>* w2) {
  constexpr bool kDual = !std::is_same_v<T, double>;
  const double L1 = robot.region(1).length, L2 = robot.region(2).length;
  const T l = y.z();
  Vec3<T> P0 = Vec3<T>(T(0.0), T(0.0), l), P1, P2;
  Mat3<T> F0 = Mat3<T>::Identity(), A1, A2;
  const bool stem = c > 0 && (kDual || value_of(l) != 0);
  if (stem) {
    // Unloaded VC stem: curvature B_1 / B_0 times segment 1's, in the same plane.
    const T s = c * l / L1;
    if constexpr (kDual) {
      arc<T>(s * y.x(), s * y.y(), 1.0, &P0, &F0);  // an arc of unit length, scaled by l
      P0 *= l;
    } else {
      arc<T>(s * y.x(), s * y.y(), l, &P0, &F0);
    }
  }
  arc<T>(y.x(), y.y(), L1, &P1, &A1);
  Mat3<T> F1;
  Vec3<T> p1;
  if (kDual && !stem) {  // F0 = I: the dual products with it would only cost
    F1 = A1;
    p1 = P0 + P1;
  } else {  // (for double as before, bit for bit)
    F1 = F0 * A1;
    p1 = P0 + F0 * P1;
  }
  const Vec3<T> zl = F1.transpose() * z2;  // tip tangent in the ring-1 frame
  const double sn = std::hypot(value_of(zl.x()), value_of(zl.y()));
  const double th = std::atan2(sn, value_of(zl.z()));
  if (th > std::numbers::pi - 1e-6) return false;
  // Minimal rotation e3 -> zl: w = theta (e3 x zl) / |e3 x zl|.
  T f;
  if constexpr (kDual) {
    const T s2 = zl.x() * zl.x() + zl.y() * zl.y();
    if (sn > 1e-12) {
      const T snd = sqrt(s2);
      f = atan2(snd, zl.z()) / snd;
    } else {
      f = 1.0 + s2 / 6.0;
    }
  } else {
    f = sn > 1e-12 ? th / sn : 1.0 + th * th / 6.0;
  }
  *w2 = Vec2<T>(-zl.y() * f, zl.x() * f);
  arc<T>(w2->x(), w2->y(), L2, &P2, &A2);
  *p2 = p1 + F1 * P2;
  if (R2) *R2 = F1 * A2;
  if constexpr (kDual) {
    for (int i = 0; i < 3; ++i) {
      if (!std::isfinite((*p2)[i].v)) return false;
      for (int k = 0; k < 3; ++k)
        if (!std::isfinite((*p2)[i].d[k])) return false;
    }
    return true;
  } else {
    return p2->allFinite();
  }
}

}  // namespace

bool two_arc_residual(const Robot& robot, const Eigen::Vector3d& y, const Eigen::Vector3d& p2,
                      const Eigen::Vector3d& z2, double stem_coupling, Eigen::Vector3d* r,
                      Eigen::Matrix3d* J) {
  Eigen::Vector3d q;
  Eigen::Matrix3d R;
  Eigen::Vector2d w2;
  if (r) {
    if (!two_arc_chain<double>(robot, y, z2, stem_coupling, &q, &R, &w2)) return false;
    *r = q - p2;
  }
  if (J) {
    using D = Dual<3>;
    const Vec3<D> yd(D::variable(y.x(), 0), D::variable(y.y(), 1), D::variable(y.z(), 2));
    Vec3<D> qd;
    Vec2<D> w2d;
    if (!two_arc_chain<D>(robot, yd, z2, stem_coupling, &qd, nullptr, &w2d)) return false;
    for (int i = 0; i < 3; ++i)
      for (int k = 0; k < 3; ++k) (*J)(i, k) = qd[i].d[k];
  }
  return true;
}

namespace {

/// The chord reduction's equations for numerics::damped_newton: the ring-2 position of the
/// arcs at y = [w1x, w1y, l] minus the target p2. Exact (forward-mode AD) Jacobian, one
/// dual pass of the chain (it replaced central differences, six chains; the residual, which
/// defines the solution, is the same), steps capped at 0.5 rad (and 0.5 L of feed), merit
/// |r|. `tests` counts the convergence tests, one per iteration begun
/// (TwoArcSolution::iterations). The ring-2 rotation and segment-2 bend of the last
/// residual() are kept, and those of the current point by accept(), so that a converged
/// solve needs no further chain evaluation.
struct TwoArcNewton {
  using Vector = Eigen::Vector3d;
  const Robot& robot;
  const Eigen::Vector3d& p2;
  const Eigen::Vector3d& z2;
  double stem_coupling;
  double L;  ///< L1 + L2
  Eigen::Matrix3d J;
  int tests = 0;
  Eigen::Matrix3d R_trial, R_current;   ///< ring-2 rotation (phi = 0)
  Eigen::Vector2d w2_trial, w2_current;  ///< segment-2 bend

  bool residual(const Eigen::Vector3d& y, Eigen::Vector3d* f) {
    Eigen::Vector3d q;
    if (!two_arc_chain<double>(robot, y, z2, stem_coupling, &q, &R_trial, &w2_trial)) return false;
    *f = q - p2;
    return true;
  }
  void accept() {
    R_current = R_trial;
    w2_current = w2_trial;
  }
  bool done(const Eigen::Vector3d& f) {
    ++tests;
    return f.norm() <= 1e-14 * L;
  }
  double merit(const Eigen::Vector3d& f) const { return f.norm(); }
  bool jacobian(const Eigen::Vector3d& y, const Eigen::Vector3d& /*f*/) {
    return two_arc_residual(robot, y, p2, z2, stem_coupling, nullptr, &J) && J.allFinite();
  }
  bool step(const Eigen::Vector3d& f, Eigen::Vector3d* dy) const {
    *dy = -J.fullPivLu().solve(f);
    if (!dy->allFinite()) return false;
    const double cap = 0.5;  // rad (and 0.5 L of feed) per step
    const double big = std::max(std::abs(dy->x()), std::max(std::abs(dy->y()), std::abs(dy->z()) / L));
    if (big > cap) *dy *= cap / big;
    return true;
  }
};

/// Starts of the chord reduction: the given solution (if any), the single-arc split of the
/// total bend e3 -> z2 and an S-shape towards the target (the primary ones, *primary of
/// them), then a grid of bends.
std::vector<Eigen::Vector3d> two_arc_starts(const Robot& robot, const Eigen::Vector3d& p2,
                                            const Eigen::Vector3d& z2, const TwoArcSolution* start,
                                            std::size_t* primary) {
  const double L1 = robot.region(1).length, L2 = robot.region(2).length;
  const double L = L1 + L2;
  std::vector<Eigen::Vector3d> starts;
  if (start && start->ok) {
    // Continue from a given solution (its world-frame bend of segment 1 and its feed).
    const Eigen::Rotation2Dd Rp(start->base_rotation);
    const Eigen::Vector2d w1 = Rp * start->beta1;
    starts.emplace_back(w1.x(), w1.y(), start->feed);
  }
  const double sn = std::hypot(z2.x(), z2.y());
  const double th = std::atan2(sn, z2.z());
  const double f = sn > 1e-12 ? th / sn : 1.0;
  const Eigen::Vector2d wtot(-z2.y() * f, z2.x() * f);
  const double feed0 = std::max(0.0, p2.z() - L);
  starts.emplace_back(wtot.x() * L1 / L, wtot.y() * L1 / L, feed0);
  const double r = std::hypot(p2.x(), p2.y());
  if (r > 1e-9) {
    // Equal and opposite bends: lateral offset L (1 - cos t) / t = r.
    double lo = 0, hi = 2.3;
    for (int k = 0; k < 60; ++k) {
      const double mid = 0.5 * (lo + hi);
      (L * (1 - std::cos(mid)) / mid < r ? lo : hi) = mid;
    }
    const double t = 0.5 * (lo + hi), psi = std::atan2(p2.y(), p2.x());
    const double l0 = std::max(0.0, p2.z() - L * std::sin(t) / t);
    starts.emplace_back(-t * std::sin(psi) + wtot.x() * L1 / L, t * std::cos(psi) + wtot.y() * L1 / L, l0);
  }
  *primary = starts.size();
  for (double t : {0.6, 1.6}) {
    for (int k = 0; k < 8; ++k) {
      const double d = k * std::numbers::pi / 4;
      starts.emplace_back(-t * std::sin(d), t * std::cos(d), feed0);
    }
  }
  return starts;
}

}  // namespace

TwoArcSolution solve_two_arcs(const Robot& robot, const Eigen::Vector3d& p2,
                              const Eigen::Matrix3d& R2, double stem_coupling,
                              const TwoArcSolution* start, bool any_feed) {
  TwoArcSolution out;
  const Eigen::Vector3d z2 = R2.col(2);
  if (stem_coupling == 0 && z2.x() == 0 && z2.y() == 0 && z2.z() > 0) {
    // Tip axis along e3 (e.g. every target of a reachability map at zero tilt): then
    // theta_2 = theta_1 = theta and p2_xy = L (1 - cos theta) / theta [cos psi, sin psi],
    // whose reach is at most kChordReach L. Beyond it there is no solution, and Newton
    // from all the starts would only prove it slowly (about 25 times a solvable target).
    const double L = robot.region(1).length + robot.region(2).length;
    if (std::hypot(p2.x(), p2.y()) > kChordReach * L * (1 + 1e-12)) return out;
  }
  // Newton with backtracking (any decrease of |r|, 12 halvings) from each start; a start
  // that has not gained a factor 10 after 8 iterations is abandoned (another branch or
  // none). 30 convergence tests: 29 steps (the loop this replaced took a 30th step whose
  // result it never tested).
  numerics::NewtonSettings ns;
  ns.max_iterations = 29;
  ns.max_backtracks = 12;
  ns.armijo = 0;
  ns.give_up_after = 8;
  ns.give_up_ratio = 0.1;
  std::size_t primary = 0;
  const std::vector<Eigen::Vector3d> starts = two_arc_starts(robot, p2, z2, start, &primary);
  double best = std::numeric_limits<double>::infinity();
  int its = 0;
  for (std::size_t s = 0; s < starts.size(); ++s) {
    // The first starts are the physically expected branches; the grid only if none of
    // them gives a solution with a non-negative feed.
    if (s == primary && best < 1e6) break;
    TwoArcNewton prob{robot, p2, z2, stem_coupling, robot.region(1).length + robot.region(2).length, {}, 0,
                      {}, {}, {}, {}};
    Eigen::Vector3d y = starts[s];
    numerics::NewtonStats st;
    const numerics::NewtonEnd end = numerics::damped_newton(prob, ns, &y, &st);
    its += prob.tests;
    if (end != numerics::NewtonEnd::converged) continue;
    const Eigen::Matrix3d& R = prob.R_current;  // of y (the last accepted point)
    const Eigen::Vector2d& w2 = prob.w2_current;
    // Prefer a non-negative feed, then the least total bend.
    const double cost = (y.z() < -1e-12 && !any_feed ? 1e6 : 0.0) + y.head<2>().squaredNorm() + w2.squaredNorm();
    if (cost < best) {
      best = cost;
      const Eigen::Matrix3d M = R.transpose() * R2;  // = Rz(phi)
      const double phi = std::atan2(M(1, 0) - M(0, 1), M(0, 0) + M(1, 1));
      const Eigen::Rotation2Dd Rm(-phi);
      out.ok = true;
      out.feed = y.z();
      out.base_rotation = phi;
      out.beta1 = Rm * Eigen::Vector2d(y.x(), y.y());
      out.beta2 = Rm * w2;
    }
  }
  out.iterations = its;
  return out;
}

void two_arc_frames(const Robot& robot, const TwoArcSolution& t, double stem_coupling,
                    int per_region, std::vector<double>* s, std::vector<Eigen::Vector3d>* p,
                    std::vector<Eigen::Matrix3d>* R, std::vector<int>* region) {
  const double L1 = robot.region(1).length;
  const Eigen::Vector2d beta[3] = {stem_coupling * (t.feed / L1) * t.beta1, t.beta1, t.beta2};
  const double len[3] = {t.feed, L1, robot.region(2).length};
  Eigen::Matrix3d Rs = rot_z(t.base_rotation);
  Eigen::Vector3d ps = Eigen::Vector3d::Zero();
  double s0 = 0;
  s->clear();
  p->clear();
  R->clear();
  region->clear();
  for (int r = 0; r < 3; ++r) {
    for (int q = 0; q <= per_region; ++q) {
      const double f = double(q) / per_region;
      Eigen::Vector3d P;
      Eigen::Matrix3d A;
      arc<double>(f * beta[r].x(), f * beta[r].y(), f * len[r], &P, &A);
      s->push_back(s0 + f * len[r]);
      p->push_back(ps + Rs * P);
      R->push_back(Rs * A);
      region->push_back(r);
    }
    ps = p->back();
    Rs = R->back();
    s0 += len[r];
  }
}

// ---- Any robot: damped least squares on the CC FK ------------------------------------

namespace {

class CcProblem {
 public:
  CcProblem(const Robot& robot, const IkConditions& c, const IkOptions& o)
      : robot_(robot), c_(c), o_(o), n_(robot.num_segments()) {
    Lw_ = o.orientation_weight > 0 ? o.orientation_weight : robot.flexible_length();
    nq_ = 2 * n_ + (c.feed ? 0 : 1) + (c.base_rotation ? 0 : 1);
    nr_ = c.target.orientation ? 6 : 3;
  }
  int unknowns() const { return nq_; }
  int residuals() const { return nr_; }

  void unpack(const Eigen::VectorXd& z, std::vector<double>* alpha, double* feed, double* phi) const {
    alpha->assign(z.data(), z.data() + 2 * n_);
    int k = 2 * n_;
    *feed = c_.feed ? *c_.feed : z[k++] * Lw_;
    *phi = c_.base_rotation ? *c_.base_rotation : z[k];
  }
  Eigen::VectorXd pack(const std::vector<Eigen::Vector2d>& alpha, double feed, double phi) const {
    Eigen::VectorXd z(nq_);
    for (int i = 0; i < n_; ++i) z.segment<2>(2 * i) = alpha[i];
    int k = 2 * n_;
    if (!c_.feed) z[k++] = feed / Lw_;
    if (!c_.base_rotation) z[k] = phi;
    return z;
  }

  bool residual(const Eigen::VectorXd& z, Eigen::VectorXd* r) {
    std::vector<double> a;
    double feed, phi;
    unpack(z, &a, &feed, &phi);
    Vec3<double> p;
    Mat3<double> R;
    cc_pose_t<double>(robot_, a.data(), feed, phi, c_.target.frame, &p, &R);
    fill(p, R, r);
    return r->allFinite();
  }
  bool jacobian(const Eigen::VectorXd& z, Eigen::VectorXd* r, Eigen::MatrixXd* J) {
    using D = Dual<8>;
    if (!residual(z, r)) return false;
    J->resize(nr_, nq_);
    std::vector<double> a;
    double feed, phi;
    unpack(z, &a, &feed, &phi);
    const Eigen::Vector3d erot = r->size() == 6 ? Eigen::Vector3d(r->tail<3>()) : Eigen::Vector3d::Zero();
    const Eigen::Matrix3d Jli = so3_left_jacobian_inverse(erot);
    for (int first = 0; first < nq_; first += 8) {
      std::vector<D> ad(2 * n_);
      for (int k = 0; k < 2 * n_; ++k) {
        ad[k] = D(a[k]);
        if (k >= first && k < first + 8) ad[k].d[k - first] = 1.0;
      }
      D fd(feed), pd(phi);
      int k = 2 * n_;
      if (!c_.feed) {
        if (k >= first && k < first + 8) fd.d[k - first] = Lw_;
        ++k;
      }
      if (!c_.base_rotation && k >= first && k < first + 8) pd.d[k - first] = 1.0;
      Vec3<D> p;
      Mat3<D> R;
      cc_pose_t<D>(robot_, ad.data(), fd, pd, c_.target.frame, &p, &R);
      Eigen::Matrix3d Rv;
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) Rv(i, j) = R(i, j).v;
      for (int col = first; col < std::min(nq_, first + 8); ++col) {
        const int d = col - first;
        for (int i = 0; i < 3; ++i) (*J)(i, col) = p[i].d[d] / Lw_;
        if (nr_ == 6) {
          Eigen::Matrix3d dR;
          for (int i = 0; i < 3; ++i)
            for (int j = 0; j < 3; ++j) dR(i, j) = R(i, j).d[d];
          const Eigen::Matrix3d W = dR * Rv.transpose();
          const Eigen::Vector3d dth(0.5 * (W(2, 1) - W(1, 2)), 0.5 * (W(0, 2) - W(2, 0)),
                                    0.5 * (W(1, 0) - W(0, 1)));
          J->block<3, 1>(3, col) = Jli * dth;
        }
      }
    }
    return J->allFinite();
  }
  bool done(const Eigen::VectorXd& r) const {
    if (r.head<3>().norm() * Lw_ > o_.position_tolerance) return false;
    return nr_ == 3 || r.tail<3>().norm() <= o_.rotation_tolerance;
  }
  void project(Eigen::VectorXd* z) const {
    if (!c_.feed) (*z)[2 * n_] = std::clamp((*z)[2 * n_], 0.0, o_.max_feed / Lw_);
  }
  void accept() {}

 private:
  void fill(const Vec3<double>& p, const Mat3<double>& R, Eigen::VectorXd* r) const {
    r->resize(nr_);
    r->head<3>() = (p - c_.target.p) / Lw_;
    if (nr_ == 6) r->tail<3>() = so3_log(R * c_.target.R.transpose());
  }
  const Robot& robot_;
  const IkConditions& c_;
  const IkOptions& o_;
  int n_, nq_, nr_;
  double Lw_;
};

void finish(const Robot& robot, const IkConditions& c, const std::vector<Eigen::Vector2d>& alpha,
            double feed, double phi, CcIkSolution* s) {
  s->alpha = alpha;
  s->feed = feed;
  s->base_rotation = std::remainder(phi, 2 * std::numbers::pi);
  configuration_from_alpha(alpha, &s->theta, &s->delta);
  s->rod_displacements = rod_displacements_from_alpha(robot, alpha);
  s->reached = cc_frame_pose(robot, alpha, feed, phi, c.target.frame);
  s->position_error = (s->reached.p - c.target.p).norm();
  s->rotation_error = c.target.orientation ? rotation_angle_between(s->reached.R, c.target.R) : 0.0;
}

std::string errors_text(const CcIkSolution& s) {
  char buf[160];
  std::snprintf(buf, sizeof buf, "position error %.3g m, orientation error %.3g rad", s.position_error,
                s.rotation_error);
  return buf;
}

}  // namespace
}  // namespace detail

Pose cc_frame_pose(const Robot& robot, const std::vector<Eigen::Vector2d>& alpha, double feed,
                   double base_rotation, IkFrame frame) {
  std::vector<double> a;
  for (const auto& v : alpha) {
    a.push_back(v.x());
    a.push_back(v.y());
  }
  Vec3<double> p;
  Mat3<double> R;
  detail::cc_pose_t<double>(robot, a.data(), feed, base_rotation, frame, &p, &R);
  Pose out;
  out.p = p;
  out.R = R;
  return out;
}

CcIkSolution solve_cc_ik(const Robot& robot, const IkConditions& c, const IkOptions& o) {
  CcIkSolution s;
  std::string err;
  if (!o.IsValid(&err)) {
    s.message = "invalid options: " + err;
    return s;
  }
  if (!c.target.p.allFinite() || !c.target.R.allFinite()) {
    s.message = "invalid input: the target must be finite";
    return s;
  }
  const int n = robot.num_segments();
  const bool full = c.target.orientation;
  const double Lee = c.target.frame == IkFrame::tip ? robot.end_effector_length() : 0.0;
  // The chord reduction: two segments, full pose, feed and base rotation free.
  if (n == 2 && full && !c.feed && !c.base_rotation) {
    const Eigen::Vector3d p2 = c.target.p - c.target.R.col(2) * Lee;
    const detail::TwoArcSolution t = detail::solve_two_arcs(robot, p2, c.target.R, 0.0, nullptr);
    s.iterations = t.iterations;
    if (t.ok && t.feed >= -1e-12 && t.feed <= o.max_feed) {
      detail::finish(robot, c, {t.beta1, t.beta1 + t.beta2}, std::max(t.feed, 0.0), t.base_rotation, &s);
      if (s.position_error <= o.position_tolerance && s.rotation_error <= o.rotation_tolerance) {
        s.status = IkStatus::converged;
        s.message = "converged (chord reduction): " + detail::errors_text(s);
        return s;
      }
    }
  }
  // Damped least squares on the CC FK, from the straight robot.
  detail::CcProblem prob(robot, c, o);
  std::vector<Eigen::Vector2d> a0(n, Eigen::Vector2d::Zero());
  const double feed0 = std::clamp(c.target.p.z() - robot.flexible_length() - Lee, 0.0, o.max_feed);
  Eigen::VectorXd best_z;
  double best_cost = std::numeric_limits<double>::infinity();
  numerics::LmEnd best_end = numerics::LmEnd::failed;
  numerics::LmSettings ls;
  ls.max_iterations = o.max_iterations;
  ls.marquardt = false;  // minimum-norm steps for redundant robots
  ls.initial_damping = 1e-3;
  ls.max_step = 0.5;
  int its = 0;
  // Starts: straight, then bent towards the target (a small set, deterministic).
  const double psi = std::atan2(c.target.p.y(), c.target.p.x());
  for (int start = 0; start < 3; ++start) {
    std::vector<Eigen::Vector2d> a = a0;
    if (start > 0) {
      const double t = start == 1 ? 0.6 : 1.5;
      for (int i = 0; i < n; ++i) a[i] = (i + 1) * t / n * Eigen::Vector2d(-std::sin(psi), std::cos(psi));
    }
    Eigen::VectorXd z = prob.pack(a, c.feed.value_or(feed0), c.base_rotation.value_or(0.0)), r;
    Eigen::MatrixXd J;
    numerics::LmStats st;
    const numerics::LmEnd end = numerics::levenberg_marquardt(prob, ls, &z, &r, &J, false, false, &st);
    its += st.iterations;
    if (end == numerics::LmEnd::failed) continue;
    const double cost = r.squaredNorm();
    if (cost < best_cost) {
      best_cost = cost;
      best_z = z;
      best_end = end;
    }
    if (end == numerics::LmEnd::converged) break;
  }
  s.iterations += its;
  if (best_z.size() == 0) {
    s.status = IkStatus::unreachable;
    s.message = "unreachable: the CC model gave no finite pose";
    return s;
  }
  std::vector<double> a;
  double feed, phi;
  prob.unpack(best_z, &a, &feed, &phi);
  std::vector<Eigen::Vector2d> alpha(n);
  for (int i = 0; i < n; ++i) alpha[i] = Eigen::Vector2d(a[2 * i], a[2 * i + 1]);
  detail::finish(robot, c, alpha, feed, phi, &s);
  switch (best_end) {
    case numerics::LmEnd::converged:
      s.status = IkStatus::converged;
      s.message = "converged (damped least squares): " + detail::errors_text(s);
      break;
    case numerics::LmEnd::max_iterations:
      s.status = IkStatus::max_iterations;
      s.message = "no convergence within the iteration budget: " + detail::errors_text(s);
      break;
    default:
      s.status = IkStatus::unreachable;
      s.message = "unreachable for the CC model, closest pose: " + detail::errors_text(s);
  }
  return s;
}

}  // namespace vcmap
