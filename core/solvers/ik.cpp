#include "core/solvers/ik.hpp"

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <numbers>
#include <optional>

#include "core/solvers/cc.hpp"
#include "core/solvers/cc_ik.hpp"
#include "core/solvers/shooting.hpp"
#include "core/numerics/newton.hpp"
#include "core/numerics/so3.hpp"

namespace vcmap {

Eigen::Vector2d base_tilt(const Eigen::Matrix3d& R0) { return {-R0(1, 2), R0(0, 2)}; }

double base_angle(const Eigen::Matrix3d& R0) {
  return std::atan2(R0(1, 0) - R0(0, 1), R0(0, 0) + R0(1, 1));
}

Conditions IkSolution::fk_conditions(const Loads& loads) const {
  Conditions c;
  c.actuation = Actuation::configuration(theta, delta);
  c.feed = feed;
  c.base_rotation = base_rotation;
  c.loads = loads;
  return c;
}

namespace {

// ---- Tip-to-base shooting (docs/model.md §7.2) -----------------------------------------

template <class T>
struct BackScratch {
  std::vector<RegionParams<T>> params;
  std::vector<Vec2<T>> mu;
  StepScratch<T> sc;
  std::vector<Vec2<T>> U_ring;  ///< U integrated from the tip, at ring i (index i - 1)
  State<T> y;                   ///< after the integration: the state at s = 0
};

/// Integrates from ring n (pose p_n, R_n, proximal side) to the base for the unknowns
/// mu (2n) and feed l, and writes the 5 base residuals [p(0); w_xy].
template <class T>
bool shoot_backward(const Robot& robot, const ResolvedConditions& rc, Integrator method, int steps,
                    const Eigen::Vector3d& p_n, const Eigen::Matrix3d& R_n, const T* mu_flat,
                    const T& feed, T* res, BackScratch<T>& b) {
  const int n = robot.num_segments();
  b.mu.resize(n);
  for (int k = 0; k < n; ++k) b.mu[k] = Vec2<T>(mu_flat[2 * k], mu_flat[2 * k + 1]);
  b.params.resize(n + 1);
  for (int i = 0; i <= n; ++i) b.params[i] = region_params<T>(robot, rc, i, b.mu);
  b.U_ring.resize(n);
  State<T>& y = b.y;
  y.p = p_n.cast<T>();
  y.set_rotation(R_n.cast<T>());
  y.U.setZero();
  // The distal side of ring n is empty (docs/model.md §6): n-(lambda_n) = F_n and
  // m-(lambda_n) = M_n - R sum_j r_nj x f_nj, with the end-effector load moved to ring n.
  const Eigen::Vector3d lever = R_n.col(2) * robot.end_effector_length();
  y.n = (rc.ring_force[n - 1] + rc.tip_force).template cast<T>();
  const Eigen::Vector3d M_n = rc.ring_moment[n - 1] + lever.cross(rc.tip_force) + rc.tip_moment;
  Vec3<T> v, u;
  strains(b.params[n], y, &v, &u);  // proximal-side shear from n-
  y.mb = y.R.transpose() * M_n.template cast<T>() - segment_rod_moment_body<T>(robot, n - 1, b.mu[n - 1], v);
  for (int i = n; i >= 1; --i) {
    b.U_ring[i - 1] = y.U;
    const double h = -robot.region(i).length / steps;
    for (int k = 0; k < steps; ++k) {
      step(method, b.params[i], h, &y, &b.sc.k1, &b.sc.k2, &b.sc.k3, &b.sc.k4, &b.sc.tmp);
    }
    if (i > 1) {
      // Proximally past ring i-1, inverting eq. 27-28: n- = n+ + F, then
      // m- = m+ + M - R sum_j r x f with the proximal-side shear, which needs n- (known).
      const int seg = i - 2;
      y.n += rc.ring_force[seg].template cast<T>();
      strains(b.params[i - 1], y, &v, &u);
      y.mb += y.R.transpose() * rc.ring_moment[seg].template cast<T>() -
              segment_rod_moment_body<T>(robot, seg, b.mu[seg], v);
    }
  }
  // The stem: its length l is an unknown, so is the step h = -l / steps.
  const T hs = feed * (-1.0 / steps);
  for (int k = 0; k < steps; ++k) {
    step(method, b.params[0], hs, &y, &b.sc.k1, &b.sc.k2, &b.sc.k3, &b.sc.k4, &b.sc.tmp);
  }
  res[0] = y.p.x();
  res[1] = y.p.y();
  res[2] = y.p.z();
  res[3] = -y.R(1, 2);  // w_xy: the base frame's tilt (see ik.hpp)
  res[4] = y.R(0, 2);
  for (int k = 0; k < 5; ++k) {
    if (!std::isfinite(value_of(res[k]))) return false;
  }
  return true;
}

// ---- Forward shooting with dual feed and base rotation (IFT Jacobian of the DLS) ------

template <class T>
struct FwdScratch {
  std::vector<RegionParams<T>> params;
  StepScratch<T> sc;
};

/// detail::shoot() (core/solvers/shooting.hpp) with feed and phi of scalar type T: the same
/// shooting (detail::shoot_from), another stem. The stem is always integrated, in steps of
/// the dual length l / steps (zero-length steps when l = 0 leave the state's value as is,
/// not its derivative in l).
template <class T>
bool shoot_forward(const Robot& robot, const ResolvedConditions& rc, Integrator method, int steps,
                   const T* x, const T& feed, const T& phi, T* res, State<T>* ring_n,
                   FwdScratch<T>& f) {
  const T h0 = feed * (1.0 / steps);
  const auto stem = [&](State<T>* y, const RegionParams<T>& P0) {
    for (int k = 0; k < steps; ++k) {
      step(method, P0, h0, y, &f.sc.k1, &f.sc.k2, &f.sc.k3, &f.sc.k4, &f.sc.tmp);
    }
  };
  return detail::shoot_from<T>(robot, rc, method, steps, x, rot_z(phi), stem, res, ring_n, nullptr,
                               f.params, f.sc, detail::NoObserver{});
}

/// Columns [first, first + K) of the derivatives with respect to w = [x (N), l, phi] of
/// the FK residual (N rows) and of the target-frame pose [dp; dtheta] (6 rows).
template <int K>
bool forward_chunk(const Robot& robot, const ResolvedConditions& rc, Integrator method, int steps,
                   const Eigen::VectorXd& x, IkFrame frame, int first, Eigen::MatrixXd* Jr,
                   Eigen::MatrixXd* Jp) {
  using D = Dual<K>;
  const int N = static_cast<int>(x.size());
  auto seeded = [&](double v, int col) {
    D d(v);
    if (col >= first && col < first + K) d.d[col - first] = 1.0;
    return d;
  };
  std::vector<D> xd(N), rd(N);
  for (int c = 0; c < N; ++c) xd[c] = seeded(x[c], c);
  const D feed = seeded(rc.feed, N), phi = seeded(rc.base_rotation, N + 1);
  FwdScratch<D> f;
  State<D> yn;
  if (!shoot_forward<D>(robot, rc, method, steps, xd.data(), feed, phi, rd.data(), &yn, f)) return false;
  const double Lee = frame == IkFrame::tip ? robot.end_effector_length() : 0.0;
  Eigen::Matrix3d R;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) R(a, b) = yn.R(a, b).v;
  const int cols = std::min(K, N + 2 - first);
  for (int c = 0; c < cols; ++c) {
    for (int k = 0; k < N; ++k) (*Jr)(k, first + c) = rd[k].d[c];
    Eigen::Matrix3d dR;
    Eigen::Vector3d dp;
    for (int a = 0; a < 3; ++a) {
      dp[a] = yn.p[a].d[c];
      for (int b = 0; b < 3; ++b) dR(a, b) = yn.R(a, b).d[c];
    }
    dp += dR.col(2) * Lee;
    const Eigen::Matrix3d W = dR * R.transpose();  // hat(dtheta), world frame
    Jp->block<3, 1>(0, first + c) = dp;
    Jp->block<3, 1>(3, first + c) =
        Eigen::Vector3d(0.5 * (W(2, 1) - W(1, 2)), 0.5 * (W(0, 2) - W(2, 0)), 0.5 * (W(1, 0) - W(0, 1)));
  }
  return true;
}

/// d pose / d [x, l, phi] by AD; returns the number of dual integrations, 0 on failure.
int forward_derivatives(const Robot& robot, const ResolvedConditions& rc, Integrator method,
                        int steps, const Eigen::VectorXd& x, IkFrame frame, Eigen::MatrixXd* Jr,
                        Eigen::MatrixXd* Jp) {
  const int N = static_cast<int>(x.size());
  Jr->resize(N, N + 2);
  Jp->resize(6, N + 2);
  switch (N + 2) {
    case 10: return forward_chunk<10>(robot, rc, method, steps, x, frame, 0, Jr, Jp) ? 1 : 0;
    case 12: return forward_chunk<12>(robot, rc, method, steps, x, frame, 0, Jr, Jp) ? 1 : 0;
    case 14: return forward_chunk<14>(robot, rc, method, steps, x, frame, 0, Jr, Jp) ? 1 : 0;
    case 16: return forward_chunk<16>(robot, rc, method, steps, x, frame, 0, Jr, Jp) ? 1 : 0;
    default: {
      int passes = 0;
      for (int first = 0; first < N + 2; first += 16) {
        if (!forward_chunk<16>(robot, rc, method, steps, x, frame, first, Jr, Jp)) return 0;
        ++passes;
      }
      return passes;
    }
  }
}

/// d pose / d [alpha (2n), l, phi] (SI) at the converged FK unknowns x for conditions rc.
/// Optionally also the unknowns' sensitivity dx/dq = -J_x^-1 r_q (N x (2n + 2)) and the
/// exact shooting Jacobian J_x = dr/dx (SI), both by-products of the same pass.
int ift_pose_jacobian(const Robot& robot, const ResolvedConditions& rc, Integrator method, int steps,
                      const Eigen::VectorXd& x, IkFrame frame, Eigen::MatrixXd* dpose,
                      Eigen::MatrixXd* dx_dq = nullptr, Eigen::MatrixXd* J_x = nullptr) {
  Eigen::MatrixXd Jr, Jp;
  const int passes = forward_derivatives(robot, rc, method, steps, x, frame, &Jr, &Jp);
  if (passes == 0) return 0;
  const int n = robot.num_segments(), N = static_cast<int>(x.size()), nq = 2 * n + 2;
  Eigen::MatrixXd rq = Eigen::MatrixXd::Zero(N, nq), Pq = Eigen::MatrixXd::Zero(6, nq);
  for (int i = 0; i < n; ++i) rq.block<2, 2>(6 + 2 * i, 2 * i) = -Eigen::Matrix2d::Identity();  // r_q,i
  rq.rightCols(2) = Jr.rightCols(2);
  Pq.rightCols(2) = Jp.rightCols(2);
  const Eigen::MatrixXd S = -Jr.leftCols(N).partialPivLu().solve(rq);  // dx/dq
  *dpose = Pq + Jp.leftCols(N) * S;
  if (!dpose->allFinite()) return 0;
  if (dx_dq) *dx_dq = S;
  if (J_x) *J_x = Jr.leftCols(N);
  return passes;
}

double inf_norm(const Eigen::VectorXd& v) { return v.size() ? v.cwiseAbs().maxCoeff() : 0.0; }

std::string fmt(const char* f, double a, double b, int c, int d = 0) {
  char buf[256];
  std::snprintf(buf, sizeof buf, f, a, b, c, d);
  return buf;
}

ResolvedConditions scaled_loads(const ResolvedConditions& rc, double t) {
  ResolvedConditions s = rc;
  for (auto& v : s.ring_force) v *= t;
  for (auto& v : s.ring_moment) v *= t;
  s.tip_force *= t;
  s.tip_moment *= t;
  s.f_e *= t;
  s.l_e *= t;
  return s;
}

bool has_loads(const ResolvedConditions& rc) {
  bool any = rc.tip_force.squaredNorm() + rc.tip_moment.squaredNorm() + rc.f_e.squaredNorm() +
                 rc.l_e.squaredNorm() > 0;
  for (const auto& v : rc.ring_force) any = any || v.squaredNorm() > 0;
  for (const auto& v : rc.ring_moment) any = any || v.squaredNorm() > 0;
  return any;
}

bool same_loads(const ResolvedConditions& a, const ResolvedConditions& b) {
  return a.tip_force == b.tip_force && a.tip_moment == b.tip_moment && a.f_e == b.f_e &&
         a.l_e == b.l_e && a.ring_force == b.ring_force && a.ring_moment == b.ring_moment;
}

}  // namespace

struct IkWorkspace::Buffers {
  BackScratch<double> bd;
  BackScratch<Dual<5>> b5;
};

IkWorkspace::IkWorkspace(const Robot& robot) : fk(robot), buf_(std::make_unique<Buffers>()) {}
IkWorkspace::~IkWorkspace() = default;
IkWorkspace::IkWorkspace(IkWorkspace&&) noexcept = default;
IkWorkspace& IkWorkspace::operator=(IkWorkspace&&) noexcept = default;

namespace {

// ---- The tip-to-base problem in scaled variables --------------------------------------
//
// z = [L_all,1 mu_1, L_all,2 mu_2, l / L] (rad, rad, -), r = [p(0) / L, w_xy] (-, rad),
// L = sum of the segment lengths.
class TipToBase {
 public:
  TipToBase(const Robot& robot, IkWorkspace::Buffers& b, const IkOptions& o, IkSummary* sum)
      : robot_(robot), b_(b), o_(o), sum_(sum), n_(robot.num_segments()), L_(robot.flexible_length()) {
    jsteps_ = (o.jacobian_steps_per_region > 0 && o.jacobian_steps_per_region < o.steps_per_region)
                  ? o.jacobian_steps_per_region : o.steps_per_region;
  }
  void set(const ResolvedConditions& rc, const Eigen::Vector3d& p_n, const Eigen::Matrix3d& R_n) {
    rc_ = rc;
    p_n_ = p_n;
    R_n_ = R_n;
    p_frame_ = p_n + R_n.col(2) * frame_offset_;
    cur_valid_ = false;
  }
  /// Distance from ring n to the target frame along the tip axis (L_ee or 0) [m].
  void set_frame_offset(double d) { frame_offset_ = d; }
  const ResolvedConditions& conditions() const { return rc_; }
  const Eigen::Vector3d& p_n() const { return p_n_; }
  const Eigen::Matrix3d& R_n() const { return R_n_; }
  double length_scale() const { return L_; }

  Eigen::VectorXd to_z(const std::vector<Eigen::Vector2d>& mu, double feed) const {
    Eigen::VectorXd z(2 * n_ + 1);
    for (int k = 0; k < n_; ++k) z.segment<2>(2 * k) = mu[k] * lall(k);
    z[2 * n_] = feed / L_;
    return z;
  }
  std::vector<Eigen::Vector2d> mu_of(const Eigen::VectorXd& z) const {
    std::vector<Eigen::Vector2d> mu(n_);
    for (int k = 0; k < n_; ++k) mu[k] = z.segment<2>(2 * k) / lall(k);
    return mu;
  }
  double feed_of(const Eigen::VectorXd& z) const { return z[2 * n_] * L_; }

  bool residual(const Eigen::VectorXd& z, Eigen::VectorXd* r) {
    ++sum_->integrations;
    double mu[8], res[5];
    for (int k = 0; k < 2 * n_; ++k) mu[k] = z[k] / lall(k / 2);
    const bool ok = shoot_backward<double>(robot_, rc_, o_.integrator, o_.steps_per_region, p_n_, R_n_,
                                           mu, feed_of(z), res, b_.bd);
    r->resize(5);
    for (int k = 0; k < 5; ++k) (*r)[k] = res[k] / rscale(k);
    store_trial(b_.bd, z);
    last_z_ = z;
    last_r_ = *r;
    return ok;
  }

  bool jacobian(const Eigen::VectorXd& z, Eigen::VectorXd* r, Eigen::MatrixXd* J) {
    ++sum_->jacobian_evaluations;
    if (o_.jacobian != JacobianMethod::automatic) return fd_jacobian(z, r, J);
    using D = Dual<5>;
    if (jsteps_ != o_.steps_per_region && !residual(z, r)) return false;
    ++sum_->integrations;
    D mu[4], res[5];
    for (int k = 0; k < 4; ++k) {
      mu[k] = D(z[k] / lall(k / 2));
      mu[k].d[k] = 1.0 / lall(k / 2);
    }
    D feed(feed_of(z));
    feed.d[4] = L_;
    const bool ok = shoot_backward<D>(robot_, rc_, o_.integrator, jsteps_, p_n_, R_n_, mu, feed,
                                      res, b_.b5);
    J->resize(5, 5);
    for (int i = 0; i < 5; ++i)
      for (int k = 0; k < 5; ++k) (*J)(i, k) = res[i].d[k] / rscale(i);
    if (jsteps_ == o_.steps_per_region) {
      r->resize(5);
      for (int i = 0; i < 5; ++i) (*r)[i] = res[i].v / rscale(i);
      store_trial(b_.b5, z);
      last_z_ = z;
      last_r_ = *r;
    }
    return ok;
  }

  /// Converged when the tip error implied by the base residual is within the tolerances:
  /// the rigid motion that corrects the base by (p(0), w) moves the target frame by
  /// -(p(0) + w x p_g) and turns it by |w| (to first order), or by the paper's rule.
  /// The AD Jacobian alone (at jacobian_steps_per_region), e.g. to refresh a warm start.
  bool jacobian_only(const Eigen::VectorXd& z, Eigen::MatrixXd* J) {
    using D = Dual<5>;
    ++sum_->jacobian_evaluations;
    ++sum_->integrations;
    D mu[4], res[5];
    for (int k = 0; k < 4; ++k) {
      mu[k] = D(z[k] / lall(k / 2));
      mu[k].d[k] = 1.0 / lall(k / 2);
    }
    D feed(feed_of(z));
    feed.d[4] = L_;
    const bool ok = shoot_backward<D>(robot_, rc_, o_.integrator, jsteps_, p_n_, R_n_, mu, feed, res, b_.b5);
    J->resize(5, 5);
    for (int i = 0; i < 5; ++i)
      for (int k = 0; k < 5; ++k) (*J)(i, k) = res[i].d[k] / rscale(i);
    return ok && J->allFinite();
  }

  bool done(const Eigen::VectorXd& r) const {
    const Eigen::Vector3d p0 = r.head<3>() * L_, w(r[3], r[4], 0.0);
    if (o_.paper_residual_norm > 0) return std::hypot(p0.norm(), w.norm()) <= o_.paper_residual_norm;
    return (p0 + w.cross(p_frame_)).norm() <= o_.position_tolerance && w.norm() <= o_.rotation_tolerance;
  }
  /// Position of the target frame (for the error estimate of done()).
  void project(Eigen::VectorXd* z) const {
    (*z)[2 * n_] = std::clamp((*z)[2 * n_], 0.0, o_.max_feed / L_);
  }
  /// The feed of z lies on one of its bounds (0 or max_feed).
  bool feed_on_bound(const Eigen::VectorXd& z) const {
    return z.size() == 2 * n_ + 1 && (z[2 * n_] <= 0.0 || z[2 * n_] >= o_.max_feed / L_);
  }
  void accept() {
    cur_ = trial_;
    cur_valid_ = true;
  }

  /// Outputs at an accepted point.
  struct Point {
    Eigen::VectorXd z;
    Eigen::Vector3d p0, n0, m0;
    Eigen::Matrix3d R0;
    Eigen::Vector2d U0;
    std::vector<Eigen::Vector2d> U_ring;
  };
  bool current_valid_at(const Eigen::VectorXd& z) const { return cur_valid_ && cur_.z == z; }
  const Point& current() const { return cur_; }

 private:
  double lall(int k) const { return robot_.spec().segments[k].rod_total_length; }
  double rscale(int i) const { return i < 3 ? L_ : 1.0; }

  template <class T>
  void store_trial(const BackScratch<T>& b, const Eigen::VectorXd& z) {
    trial_.z = z;
    const Vec3<T>& n_base = b.y.n;
    const Vec3<T> m_base = b.y.m_world();  // the base's world m0
    for (int a = 0; a < 3; ++a) {
      trial_.p0[a] = value_of(b.y.p[a]);
      trial_.n0[a] = value_of(n_base[a]);
      trial_.m0[a] = value_of(m_base[a]);
      for (int c = 0; c < 3; ++c) trial_.R0(a, c) = value_of(b.y.R(a, c));
    }
    trial_.U0 = Eigen::Vector2d(value_of(b.y.U[0]), value_of(b.y.U[1]));
    trial_.U_ring.resize(n_);
    for (int i = 0; i < n_; ++i) {
      trial_.U_ring[i] = Eigen::Vector2d(value_of(b.U_ring[i][0]), value_of(b.U_ring[i][1]));
    }
  }

  /// One-sided (the paper's) or central differences on the scaled unknowns.
  bool fd_jacobian(const Eigen::VectorXd& z, Eigen::VectorXd* r, Eigen::MatrixXd* J) {
    if (!(last_z_.size() == z.size() && last_z_ == z)) {
      if (!residual(z, r)) return false;
    }
    *r = last_r_;
    const Point base = trial_;
    J->resize(5, 5);
    Eigen::VectorXd rp, rm;
    for (int c = 0; c < 5; ++c) {
      const double h = o_.fd_step * std::max(1.0, std::abs(z[c]));
      Eigen::VectorXd zp = z;
      zp[c] += h;
      if (!residual(zp, &rp)) return false;
      if (o_.jacobian == JacobianMethod::central_difference) {
        Eigen::VectorXd zm = z;
        zm[c] -= h;
        if (!residual(zm, &rm)) return false;
        J->col(c) = (rp - rm) / (2 * h);
      } else {
        J->col(c) = (rp - *r) / h;
      }
    }
    trial_ = base;
    last_z_ = z;
    last_r_ = *r;
    return true;
  }

  const Robot& robot_;
  IkWorkspace::Buffers& b_;
  const IkOptions& o_;
  IkSummary* sum_;
  int n_;
  double L_;
  int jsteps_;
  ResolvedConditions rc_;
  Eigen::Vector3d p_n_, p_frame_ = Eigen::Vector3d::Zero();
  double frame_offset_ = 0;
  Eigen::Matrix3d R_n_;
  Point trial_, cur_;
  bool cur_valid_ = false;
  Eigen::VectorXd last_z_, last_r_;
};

// ---- Damped least squares on the forward model ----------------------------------------
//
// z = [alpha_1..n (rad), (l / Lw), (phi)], e = [(p - p_g) / Lw, (log(R R_g^T))], with Lw
// the orientation weight (a length). Every evaluation is a converged FK solve.
class Dls {
 public:
  Dls(const Robot& robot, IkWorkspace& ws, const IkConditions& c, const ResolvedConditions& loads,
      const IkOptions& o, IkSummary* sum)
      : robot_(robot), ws_(ws), c_(c), base_(loads), o_(o), sum_(sum), n_(robot.num_segments()) {
    Lw_ = o.orientation_weight > 0 ? o.orientation_weight : robot.flexible_length();
    nq_ = 2 * n_ + (c.feed ? 0 : 1) + (c.base_rotation ? 0 : 1);
    nr_ = c.target.orientation ? 6 : 3;
    fo_.integrator = o.integrator;
    fo_.steps_per_region = o.steps_per_region;
    fo_.tolerance = o.fk_tolerance;
    fo_.jacobian = JacobianMethod::automatic;
  }
  void seed(const FkGuess& g) { seed_ = g; }

  Eigen::VectorXd pack(const std::vector<Eigen::Vector2d>& alpha, double feed, double phi) const {
    Eigen::VectorXd z(nq_);
    for (int i = 0; i < n_; ++i) z.segment<2>(2 * i) = alpha[i];
    int k = 2 * n_;
    if (!c_.feed) z[k++] = feed / Lw_;
    if (!c_.base_rotation) z[k] = phi;
    return z;
  }
  ResolvedConditions conditions_at(const Eigen::VectorXd& z) const {
    ResolvedConditions rc = base_;
    rc.alpha.resize(n_);
    for (int i = 0; i < n_; ++i) rc.alpha[i] = z.segment<2>(2 * i);
    int k = 2 * n_;
    rc.feed = c_.feed ? *c_.feed : z[k++] * Lw_;
    rc.base_rotation = c_.base_rotation ? *c_.base_rotation : z[k];
    return rc;
  }

  bool residual(const Eigen::VectorXd& z, Eigen::VectorXd* r) {
    const ResolvedConditions rc = conditions_at(z);
    FkGuess g;
    const FkGuess* gp = nullptr;
    if (have_cur_) {
      g = cur_.as_guess();
      if (sens_z_.size() == z.size() && sens_z_ == cur_z_) {
        // The predictor-corrector step of the FK inside the IK: start from the tangent
        // x(q) ~ x + dx/dq dq at the current point (the implicit function theorem, from
        // the pose Jacobian's pass) with its exact shooting Jacobian, not from x itself
        // with the solve's last (quasi-Newton) one: small steps then converge in 2-4
        // integrations instead of 6-11 (docs/model.md §7.3).
        const Eigen::VectorXd xp = cur_.x + dx_dz_ * (z - cur_z_);
        if (xp.allFinite()) {
          g.x = xp;
          g.jacobian = J_x_;
          g.residual.resize(0);
          g.solved_for.reset();
        }
      }
      gp = &g;
    } else if (seed_.x.size()) {
      gp = &seed_;
    }
    trial_ = solve_fk_resolved(robot_, ws_.fk, rc, gp, fo_);
    ++sum_->fk_solves;
    sum_->integrations += trial_.summary.integrations;
    trial_z_ = z;
    if (!trial_.summary.ok()) return false;
    error(trial_, r);
    return r->allFinite();
  }

  bool jacobian(const Eigen::VectorXd& z, Eigen::VectorXd* r, Eigen::MatrixXd* J) {
    const FkSolution* at = &cur_;
    if (!(have_cur_ && cur_z_ == z)) {
      if (!residual(z, r)) return false;
      at = &trial_;
    }
    error(*at, r);
    ++sum_->jacobian_evaluations;
    const ResolvedConditions rc = conditions_at(z);
    Eigen::MatrixXd D, S;
    const int passes = ift_pose_jacobian(robot_, rc, o_.integrator, o_.steps_per_region, at->x,
                                         c_.target.frame, &D, &S, &J_x_);
    sum_->integrations += passes;
    sens_z_.resize(0);
    if (passes == 0) return false;
    // Columns of the free unknowns, in scaled units (of the pose and of the FK unknowns).
    Eigen::MatrixXd dpose(6, nq_);
    dx_dz_.resize(S.rows(), nq_);
    dpose.leftCols(2 * n_) = D.leftCols(2 * n_);
    dx_dz_.leftCols(2 * n_) = S.leftCols(2 * n_);
    int k = 2 * n_;
    if (!c_.feed) {
      dx_dz_.col(k) = S.col(2 * n_) * Lw_;
      dpose.col(k++) = D.col(2 * n_) * Lw_;
    }
    if (!c_.base_rotation) {
      dx_dz_.col(k) = S.col(2 * n_ + 1);
      dpose.col(k) = D.col(2 * n_ + 1);
    }
    sens_z_ = z;  // used once z is the current point (now, or after accept())
    J->resize(nr_, nq_);
    J->topRows(3) = dpose.topRows(3) / Lw_;
    if (nr_ == 6) {
      J->bottomRows(3) = so3_left_jacobian_inverse(r->tail<3>()) * dpose.bottomRows(3);
    }
    return J->allFinite();
  }

  bool done(const Eigen::VectorXd& r) const {
    if (r.head<3>().norm() * Lw_ > o_.position_tolerance) return false;
    return nr_ == 3 || r.tail<3>().norm() <= o_.rotation_tolerance;
  }
  void project(Eigen::VectorXd* z) const {
    if (!c_.feed) (*z)[2 * n_] = std::clamp((*z)[2 * n_], o_.min_feed / Lw_, o_.max_feed / Lw_);
    // Rod displacement box (respect_limits): q_i = Q_i alpha_i is linear, so scaling alpha_i
    // by q_max / max_j |q_ij| puts the largest rod on the bound and keeps the direction.
    for (int i = 0; i < n_ && static_cast<std::size_t>(i) < o_.max_rod_displacement.size(); ++i) {
      const double qmax = o_.max_rod_displacement[i];
      const double q = (robot_.segment(i).Q * z->segment<2>(2 * i)).cwiseAbs().maxCoeff();
      if (q > qmax) z->segment<2>(2 * i) *= qmax / q;
    }
  }
  void accept() {
    cur_ = trial_;
    cur_z_ = trial_z_;
    have_cur_ = true;
  }
  bool have_current() const { return have_cur_; }
  const FkSolution& current() const { return cur_; }
  const Eigen::VectorXd& current_z() const { return cur_z_; }
  Pose frame_pose(const FkSolution& s) const {
    return c_.target.frame == IkFrame::tip ? s.tip : s.rings[n_ - 1];
  }

 private:
  void error(const FkSolution& s, Eigen::VectorXd* r) const {
    const Pose P = frame_pose(s);
    r->resize(nr_);
    r->head<3>() = (P.p - c_.target.p) / Lw_;
    if (nr_ == 6) r->tail<3>() = so3_log(P.R * c_.target.R.transpose());
  }

  const Robot& robot_;
  IkWorkspace& ws_;
  const IkConditions& c_;
  ResolvedConditions base_;
  const IkOptions& o_;
  IkSummary* sum_;
  int n_, nq_, nr_;
  double Lw_;
  FkOptions fo_;
  FkGuess seed_;
  FkSolution trial_, cur_;
  Eigen::VectorXd trial_z_, cur_z_;
  bool have_cur_ = false;
  // The tangent at the point sens_z_ (empty: none): dx/dz of the FK unknowns and the
  // exact shooting Jacobian there.
  Eigen::VectorXd sens_z_;
  Eigen::MatrixXd dx_dz_, J_x_;
};

numerics::LmSettings dls_settings(const IkOptions& o) {
  numerics::LmSettings ls;
  ls.max_iterations = o.max_iterations;
  ls.marquardt = false;  // Levenberg: minimum-norm steps for redundant robots
  ls.initial_damping = 1e-4;
  ls.max_step = 0.5;     // rad of actuation (or 0.5 Lw of feed) per step
  return ls;
}

std::string errors_msg(double pe, double re) {
  char buf[160];
  std::snprintf(buf, sizeof buf, "position error %.3g m, orientation error %.3g rad", pe, re);
  return buf;
}

/// Runs the DLS from q0 (and FK seed); fills `sol` from the final accepted point.
/// Returns false if no FK solve succeeded at all.
bool run_dls(const Robot& robot, IkWorkspace& ws, const IkConditions& c, const ResolvedConditions& loads,
             const IkOptions& o, const std::vector<Eigen::Vector2d>& alpha0, double feed0, double phi0,
             const FkGuess* seed, IkSolution* sol) {
  IkSummary& sum = sol->summary;
  const int n = robot.num_segments();
  std::optional<Dls> prob;
  prob.emplace(robot, ws, c, loads, o, &sum);
  if (seed) prob->seed(*seed);
  numerics::LmSettings ls = dls_settings(o);
  Eigen::VectorXd z = prob->pack(alpha0, feed0, phi0), r;
  prob->project(&z);  // a guess outside the bounds (e.g. the CC answer) starts on them
  Eigen::MatrixXd J;
  numerics::LmStats st;
  numerics::LmEnd end = numerics::levenberg_marquardt(*prob, ls, &z, &r, &J, false, false, &st);
  if (end == numerics::LmEnd::failed && !prob->have_current()) {
    // No FK solution at the start (e.g. a far guess under a heavy load): restart from the
    // straight robot, whose FK under the loads is the easiest.
    prob.emplace(robot, ws, c, loads, o, &sum);
    const std::vector<Eigen::Vector2d> a0(n, Eigen::Vector2d::Zero());
    z = prob->pack(a0, c.feed.value_or(feed0), c.base_rotation.value_or(phi0));
    end = numerics::levenberg_marquardt(*prob, ls, &z, &r, &J, false, false, &st);
    if (!prob->have_current()) {
      sum.iterations += st.iterations;
      sum.method = IkMethod::damped_least_squares;
      sum.status = IkStatus::max_iterations;
      sum.message = "no FK solution at the initial guess or at the straight robot under these loads";
      return false;
    }
  }
  sum.iterations += st.iterations;
  sum.method = IkMethod::damped_least_squares;
  if (sum.initial_residual < 0) sum.initial_residual = inf_norm(r);
  sum.residual = inf_norm(r);
  const FkSolution& s = prob->current();
  const ResolvedConditions rc = prob->conditions_at(prob->current_z());
  sol->alpha = rc.alpha;
  sol->feed = rc.feed;
  sol->base_rotation = rc.base_rotation;
  sol->mu = s.mu;
  sol->reached = prob->frame_pose(s);
  sol->position_error = (sol->reached.p - c.target.p).norm();
  sol->rotation_error = c.target.orientation ? rotation_angle_between(sol->reached.R, c.target.R) : 0.0;
  sol->guess = IkGuess{};
  sol->guess.method = IkMethod::damped_least_squares;
  sol->guess.fk = s.as_guess();
  const std::string errs = errors_msg(sol->position_error, sol->rotation_error);
  switch (end) {
    case numerics::LmEnd::converged:
      sum.status = IkStatus::converged;
      sum.message = "converged (damped least squares): " + errs;
      break;
    case numerics::LmEnd::max_iterations:
      sum.status = IkStatus::max_iterations;
      sum.message = "no convergence after " + std::to_string(st.iterations) +
                    " iterations (max_iterations); closest pose: " + errs;
      break;
    default:
      sum.status = IkStatus::unreachable;
      sum.message = "unreachable: no actuation" + std::string(o.has_bounds() ? " inside the bounds" : "") +
                    std::string(c.feed                      ? ""
                                : std::isfinite(o.max_feed) ? " with min_feed <= feed <= max_feed"
                                                            : " with feed >= min_feed") +
                    " reduces the weighted error by 1 % over 10 iterations; closest pose: " + errs;
  }
  return true;
}

/// Initial guess of the tip-to-base unknowns. The unloaded VCM of evenly spaced rods is
/// piecewise circular (stem curvature B_1 / B_0 times segment 1's), so its IK is the
/// chord problem of cc_ik.hpp, and mu follows from the curvatures u_i: in region i the
/// rods' moment balances the bending moment, b_i = sum_{k>=i} EA_k W_k mu_k = -B_i u_i
/// (docs/model.md §5.3). Known loads are compensated to first order: the rods' moment in region
/// i also takes the mean (over the region, on the arcs) of the loads' moment about the
/// axis, [R^T M_load(s)]_xy, so that the arcs stay arcs on average.
bool cold_guess(const Robot& robot, const ResolvedConditions& rc, const Eigen::Vector3d& p_n,
                const Eigen::Matrix3d& R_n, std::vector<Eigen::Vector2d>* mu, double* feed,
                bool* exact = nullptr) {
  const double c = robot.region(1).bending / robot.region(0).bending;
  const detail::TwoArcSolution vc = detail::solve_two_arcs(robot, p_n, R_n, c, nullptr, true);
  const bool use_vc = vc.ok;
  // The guess is the solution itself without loads on balanced rods (docs/model.md §5.3)
  // when it comes from the arcs with the stem's coupling.
  if (exact) *exact = use_vc && !has_loads(rc) && robot.rods_balanced();
  const detail::TwoArcSolution t = use_vc ? vc : detail::solve_two_arcs(robot, p_n, R_n, 0.0, nullptr, true);
  if (!t.ok) return false;
  Eigen::Vector2d b[2] = {-robot.region(1).bending / robot.region(1).length * t.beta1,
                          -robot.region(2).bending / robot.region(2).length * t.beta2};
  if (has_loads(rc)) {
    std::vector<double> s;
    std::vector<Eigen::Vector3d> p;
    std::vector<Eigen::Matrix3d> R;
    std::vector<int> reg;
    constexpr int kPer = 8;
    detail::two_arc_frames(robot, t, use_vc ? c : 0.0, kPer, &s, &p, &R, &reg);
    const int K = static_cast<int>(s.size());
    const Eigen::Vector3d p_tip = p.back() + R.back().col(2) * robot.end_effector_length();
    const double s_end = s.back();
    const Eigen::Vector3d ring[2] = {p[2 * kPer + 1], p.back()};
    // Moment about p(s_k) of the loads distal to s_k (samples of region i: rings >= i).
    Eigen::Vector3d dist = Eigen::Vector3d::Zero();  // int_{s_k}^{end} (p - p_k) x f_e, by parts
    std::vector<Eigen::Vector3d> ML(K);
    Eigen::Vector3d Ipf = Eigen::Vector3d::Zero();  // int_{s_k}^{end} p ds (trapezoid)
    for (int k = K - 1; k >= 0; --k) {
      if (k + 1 < K) Ipf += 0.5 * (p[k] + p[k + 1]) * (s[k + 1] - s[k]);
      const double rest = s_end - s[k];
      dist = (Ipf - rest * p[k]).cross(rc.f_e) + rest * rc.l_e;
      Eigen::Vector3d M = (p_tip - p[k]).cross(rc.tip_force) + rc.tip_moment + dist;
      for (int j = std::max(reg[k], 1) - 1; j < 2; ++j) {
        M += (ring[j] - p[k]).cross(rc.ring_force[j]) + rc.ring_moment[j];
      }
      ML[k] = M;
    }
    for (int i = 1; i <= 2; ++i) {
      Eigen::Vector2d mean = Eigen::Vector2d::Zero();
      double w = 0;
      for (int k = 0; k < K; ++k) {
        if (reg[k] != i) continue;
        const double wk = (k % (kPer + 1) == 0 || k % (kPer + 1) == kPer) ? 0.5 : 1.0;
        mean += wk * (R[k].transpose() * ML[k]).head<2>();
        w += wk;
      }
      b[i - 1] += mean / w;
    }
  }
  mu->resize(2);
  auto solve_seg = [&](int k, const Eigen::Vector2d& rhs) {
    const SegmentConstants& sg = robot.segment(k);
    return Eigen::Vector2d((sg.EA * sg.W).ldlt().solve(rhs));
  };
  (*mu)[1] = solve_seg(1, b[1]);
  (*mu)[0] = solve_seg(0, b[0] - b[1]);
  *feed = t.feed;
  return true;
}

struct TipToBaseRun {
  bool converged = false;
  bool have_point = false;
  bool refresh = false;  ///< the Jacobian should be refreshed for the next warm start
  Eigen::VectorXd z, r;
  Eigen::MatrixXd J;  ///< Jacobian (or Broyden estimate) at or near z
};

constexpr double kRefreshRatio = 0.03;

/// Quasi-Newton from a warm guess with a Jacobian: scalar integrations only.
bool broyden(TipToBase& prob, const IkOptions& o, IkSummary* sum, TipToBaseRun* run, bool r_known) {
  if (!r_known) {
    if (!prob.residual(run->z, &run->r)) return false;
    prob.accept();
    run->have_point = true;
  }
  sum->initial_residual = inf_norm(run->r);
  // The shared quasi-Newton driver (core/numerics/newton.hpp); no decrease: leave it to LM.
  struct Steps {
    TipToBase& prob;
    TipToBaseRun* run;
    bool done(const Eigen::VectorXd& r) const { return prob.done(r); }
    bool residual(const Eigen::VectorXd& z, Eigen::VectorXd* r) { return prob.residual(z, r); }
    void project(Eigen::VectorXd* z) const { prob.project(z); }
    void accept() {
      prob.accept();
      run->have_point = true;
    }
    // Good Broyden updates keep B exact only along the steps taken; along a path the
    // other directions go stale. A first step that gains less than 1 / kRefreshRatio
    // calls for a fresh Jacobian at the solution (one dual integration) for the next
    // target (on the paper path: about one target in ten, 3 integrations per target).
    void on_decrease(int it, const Eigen::VectorXd& r, const Eigen::VectorXd& rt) {
      if (it == 0 && rt.norm() > kRefreshRatio * r.norm()) run->refresh = true;
    }
  } steps{prob, run};
  return numerics::broyden_iterate(steps, o.max_broyden_iterations,
                                   std::numeric_limits<int>::max(), &sum->iterations, &run->z,
                                   &run->r, &run->J) == numerics::BroydenEnd::converged;
}

numerics::LmSettings t2b_settings(const IkOptions& o, int budget) {
  numerics::LmSettings ls;
  ls.max_iterations = budget;
  ls.marquardt = true;
  ls.initial_damping = 1e-6;
  ls.max_step = 1.0;  // 1 rad of L_all mu or L of feed per step
  ls.plain_newton = o.plain_newton;
  ls.trial_with_jacobian = o.jacobian == JacobianMethod::automatic && !o.plain_newton &&
                           (o.jacobian_steps_per_region == 0 ||
                            o.jacobian_steps_per_region >= o.steps_per_region);
  return ls;
}

/// LM on the current problem from run->z; updates run. `have_r`: run->r belongs to z.
numerics::LmEnd t2b_lm(TipToBase& prob, const IkOptions& o, int budget, IkSummary* sum,
                     TipToBaseRun* run, bool have_r) {
  numerics::LmStats st;
  const numerics::LmSettings ls = t2b_settings(o, budget);
  const numerics::LmEnd end = numerics::levenberg_marquardt(prob, ls, &run->z, &run->r, &run->J, have_r,
                                                        false, &st);
  sum->iterations += st.iterations;
  if (sum->initial_residual < 0 && run->r.size()) sum->initial_residual = inf_norm(run->r);
  run->have_point = run->have_point || st.residuals + st.jacobians > 0;
  run->converged = end == numerics::LmEnd::converged;
  return end;
}

/// Failed stages to t = 1 after which a continuation gives up (continue_in).
constexpr int kMaxFinalTries = 3;

/// Adaptive continuation in t in [0, 1] of `set(t)` from a solution at t = 0 in run->z.
bool continue_in(TipToBase& prob, const IkOptions& o, IkSummary* sum, TipToBaseRun* run,
                 const std::function<void(double)>& set, int* budget) {
  double t = 0, dt = 1.0;
  int to_end_failed = 0;  // failed stages to t = 1
  while (t < 1) {
    if (*budget <= 0) return false;
    const double tt = std::min(1.0, t + dt);
    set(tt);
    TipToBaseRun trial = *run;
    const int before = sum->iterations;
    t2b_lm(prob, o, std::min(*budget, 15), sum, &trial, false);
    *budget -= sum->iterations - before;
    // A failed stage that ends with the feed on its bound: the solution path leaves the
    // feasible box before tt (its feed would have to pass the bound), and shorter stages
    // only creep up to where it leaves. Continuing could succeed only if the path came
    // back into the box before t = 1 and a later, longer stage jumped there.
    if (!trial.converged && prob.feed_on_bound(trial.z)) return false;
    // The last stage failed from kMaxFinalTries points ever closer to t = 1 (each a half
    // of the way nearer): the path does not reach t = 1 within the stage budget, and the
    // creeping would spend the rest of the budget approaching where it stops.
    if (!trial.converged && tt == 1.0 && ++to_end_failed >= kMaxFinalTries) return false;
    if (trial.converged) {
      *run = trial;
      t = tt;
      dt = std::min(2 * dt, 1.0);
    } else {
      // Halve the stage; a stage that failed to t = 1 would fail the same way again from
      // the same point (the solve is deterministic), so halve until it ends before 1.
      do {
        dt *= 0.5;
        if (dt < 1.0 / 512) return false;
      } while (tt == 1.0 && t + dt >= 1.0);
    }
  }
  return true;
}

/// The tip-to-base solve with warm start, cold start and continuation. Returns true if
/// converged; `run` then holds the solution (prob's current point is at run->z).
bool tip_to_base(const Robot& robot, TipToBase& prob, const ResolvedConditions& rc,
                 const Eigen::Vector3d& p_n, const Eigen::Matrix3d& R_n, const IkGuess* guess,
                 const IkOptions& o, IkSummary* sum, TipToBaseRun* run) {
  prob.set(rc, p_n, R_n);
  const double L = prob.length_scale();
  // The cold guess (analytic, no integration, but not free under loads): the start of
  // step 2, and of a far warm start (with the guess's offset from its own cold guess).
  auto cold_z = [&](const ResolvedConditions& r, const Eigen::Vector3d& p, const Eigen::Matrix3d& R) {
    std::vector<Eigen::Vector2d> mu;
    double feed = 0;
    if (!cold_guess(robot, r, p, R, &mu, &feed)) {
      mu.assign(2, Eigen::Vector2d::Zero());
      feed = std::max(0.0, p.z() - robot.flexible_length());
    }
    return prob.to_z(mu, std::clamp(feed, 0.0, o.max_feed));
  };
  // This target's cold guess, computed once (by the first stage that needs it), and
  // whether it is the solution itself (cold_guess's `exact`: no loads, balanced rods, the
  // arcs with the stem's coupling), its feed inside the bounds and no other constraint
  // moving it (returned).
  Eigen::VectorXd z_cold;
  bool cold_exact = false;
  auto this_cold_z = [&]() {
    if (z_cold.size() == 5) return cold_exact;
    std::vector<Eigen::Vector2d> mu;
    double feed = 0;
    bool exact = false;
    if (!cold_guess(robot, rc, p_n, R_n, &mu, &feed, &exact)) {
      mu.assign(2, Eigen::Vector2d::Zero());
      feed = std::max(0.0, p_n.z() - robot.flexible_length());
      exact = false;
    }
    exact = exact && feed >= 0 && feed <= o.max_feed;
    z_cold = prob.to_z(mu, std::clamp(feed, 0.0, o.max_feed));
    if (exact) {
      Eigen::VectorXd projected = z_cold;
      prob.project(&projected);
      exact = z_cold.allFinite() && projected == z_cold;
    }
    cold_exact = exact;
    return cold_exact;
  };
  // 1. Warm start.
  if (guess && guess->method == IkMethod::tip_to_base && static_cast<int>(guess->mu.size()) == 2) {
    sum->warm = true;
    run->z = prob.to_z(guess->mu, guess->feed);
    bool have_r = false;
    if (!o.plain_newton && o.broyden && guess->jacobian.rows() == 5 && guess->jacobian.cols() == 5 &&
        guess->jacobian.allFinite()) {
      run->J = guess->jacobian;
      // Same orientation, loads and scheme: p(0) moves with the target (docs/model.md §5.1: the
      // equations do not depend on p), so the residual is known without integrating.
      bool known = guess->residual.size() == 5 && guess->solved_loads &&
                   guess->solved_R == R_n && same_loads(*guess->solved_loads, rc) &&
                   guess->solved_integrator == o.integrator &&
                   guess->solved_steps == o.steps_per_region;
      if (known) {
        run->r = guess->residual;
        run->r.head<3>() += (p_n - guess->solved_p) / L;
      }
      if (!has_loads(rc) && this_cold_z()) {
        // Unloaded: from the cold guess, the solution itself, with the guess's Jacobian
        // (one integration, against 3-10 from a neighbour's solution on the shipped
        // unloaded IK grids: README, Performance).
        run->z = z_cold;
        known = false;
      } else if (known && inf_norm(run->r) > guess->cold_offset_above) {
        // A far target (the shifted residual above cold_offset_above): from the new
        // target's cold guess plus the guess's offset from the cold guess of the target
        // it solved.
        const Eigen::VectorXd offset =
            prob.to_z(guess->mu, guess->feed) - cold_z(*guess->solved_loads, guess->solved_p, guess->solved_R);
        this_cold_z();
        if (offset.allFinite() && z_cold.allFinite()) {
          run->z = z_cold + offset;
          prob.project(&run->z);
          known = false;
        }
      }
      const Eigen::VectorXd z0 = run->z;
      run->converged = broyden(prob, o, sum, run, known);
      have_r = run->r.allFinite() && run->r.size() == 5;
      if (!run->converged && !have_r) run->z = z0;
    }
    if (run->converged) return true;
    const numerics::LmEnd end = t2b_lm(prob, o, o.max_iterations, sum, run, have_r);
    if (end == numerics::LmEnd::converged) return true;
    if (o.plain_newton || !o.cold_fallback) return false;
  }
  // 2. Cold start from the unloaded arcs.
  this_cold_z();
  TipToBaseRun cold;
  cold.z = z_cold;
  if (t2b_lm(prob, o, o.max_iterations, sum, &cold, false) == numerics::LmEnd::converged) {
    *run = cold;
    return true;
  }
  if (o.plain_newton || !o.continuation) {
    if (!run->have_point) *run = cold;
    return false;
  }
  // 3. Continuation: the unloaded target (from the arcs, else from the straight robot
  //    along the geodesic to the target pose), then the loads from 0 to 1.
  sum->continuation = true;
  int budget = 3 * o.max_iterations;
  const ResolvedConditions unloaded = scaled_loads(rc, 0.0);
  const bool loaded = has_loads(rc);
  TipToBaseRun c0;
  c0.z = z_cold;
  bool ok = false;
  if (loaded) {
    prob.set(unloaded, p_n, R_n);
    ok = t2b_lm(prob, o, o.max_iterations, sum, &c0, false) == numerics::LmEnd::converged;
  }
  if (!ok) {
    const double l_s = std::clamp(p_n.z() - robot.flexible_length(), 0.0, o.max_feed);
    const Eigen::Vector3d p_s(0, 0, l_s + robot.flexible_length());
    const Eigen::Vector3d w = so3_log(R_n);
    c0.z = prob.to_z(std::vector<Eigen::Vector2d>(2, Eigen::Vector2d::Zero()), l_s);
    prob.set(unloaded, p_s, Eigen::Matrix3d::Identity());
    c0.r.resize(0);
    auto set = [&](double t) {
      const Eigen::Matrix3d Rt = Eigen::AngleAxisd(t * w.norm(), w.norm() > 0 ? Eigen::Vector3d(w.normalized())
                                                                               : Eigen::Vector3d::UnitZ())
                                     .toRotationMatrix();
      prob.set(unloaded, (1 - t) * p_s + t * p_n, Rt);
    };
    ok = continue_in(prob, o, sum, &c0, set, &budget);
  }
  if (ok && loaded) {
    auto set = [&](double t) { prob.set(scaled_loads(rc, t), p_n, R_n); };
    ok = continue_in(prob, o, sum, &c0, set, &budget);
  }
  prob.set(rc, p_n, R_n);
  if (ok) {
    // Re-evaluate at the final conditions so that the current point is this solve's.
    c0.converged = false;
    ok = t2b_lm(prob, o, o.max_iterations, sum, &c0, false) == numerics::LmEnd::converged;
  }
  if (ok || !run->have_point) *run = ok ? c0 : cold;
  return ok;
}

}  // namespace

IkSolution solve_ik(const Robot& robot, IkWorkspace& ws, const IkConditions& c, const IkGuess* guess,
                    const IkOptions& o) {
  IkSolution sol;
  IkSummary& sum = sol.summary;
  auto invalid = [&](const std::string& m) {
    sum.status = IkStatus::invalid_input;
    sum.message = "invalid input: " + m;
    return sol;
  };
  std::string err;
  if (!o.IsValid(&err)) {
    sum.message = "invalid options: " + err;
    return sol;
  }
  const int n = robot.num_segments();
  if (ws.fk.num_unknowns() != robot.num_unknowns()) return invalid("the workspace was built for another robot");
  if (!c.target.p.allFinite()) return invalid("the target position must be finite");
  IkConditions cc = c;  // with the target orientation projected onto SO(3)
  if (c.target.orientation) {
    const Eigen::Matrix3d& R = c.target.R;
    // 1e-4: an FK tip rotation is orthonormal only to the integrator's error (RK4 does
    // not stay on SO(3); about 1e-6 at 16 steps for large bends). The projection onto
    // SO(3) (the nearest rotation) is the target.
    if (!R.allFinite() || (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-4 ||
        R.determinant() < 0) {
      return invalid("the target rotation is not a rotation matrix (R^T R = I and det R = 1 to 1e-4)");
    }
    Eigen::JacobiSVD<Eigen::Matrix3d> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
    cc.target.R = svd.matrixU() * svd.matrixV().transpose();
  }
  Conditions fc;
  fc.actuation = Actuation::configuration(std::vector<double>(n, 0.0), std::vector<double>(n, 0.0));
  fc.feed = c.feed.value_or(0.0);
  fc.base_rotation = c.base_rotation.value_or(0.0);
  fc.loads = c.loads;
  ResolvedConditions rc;
  if (!resolve_conditions(robot, fc, &rc, &err)) return invalid(err);
  const bool t2b_applies = n == 2 && c.target.orientation && !c.feed && !c.base_rotation;
  IkMethod method = o.method;
  if (method == IkMethod::automatic) {
    // Bounds on the actuation are box constraints of the damped least squares; the
    // tip-to-base shooting has the actuation as an output and cannot honour them.
    method = t2b_applies && !o.has_bounds() ? IkMethod::tip_to_base : IkMethod::damped_least_squares;
  }
  if (method == IkMethod::tip_to_base && o.has_bounds()) {
    return invalid("method tip_to_base cannot bound the rod displacements or the feed from below "
                   "(use damped_least_squares or auto)");
  }
  if (method == IkMethod::tip_to_base && !t2b_applies) {
    return invalid("method tip_to_base needs 2 segments, a full pose target and free feed and base "
                   "rotation (use damped_least_squares)");
  }
  if (method == IkMethod::damped_least_squares) {
    if (o.jacobian != JacobianMethod::automatic) {
      return invalid("finite-difference Jacobians apply to tip_to_base only (damped_least_squares "
                     "uses the implicit-function-theorem AD Jacobian)");
    }
    if (o.paper_residual_norm > 0) return invalid("paper_residual_norm applies to tip_to_base only");
  }
  sum.method = method;
  const double Lee_n = cc.target.frame == IkFrame::tip ? robot.end_effector_length() : 0.0;

  if (method == IkMethod::tip_to_base) {
    const Eigen::Matrix3d R_n = cc.target.R;
    const Eigen::Vector3d p_n = cc.target.p - R_n.col(2) * Lee_n;
    TipToBase prob(robot, ws.buffers(), o, &sum);
    prob.set_frame_offset(Lee_n);
    TipToBaseRun run;
    const bool ok = tip_to_base(robot, prob, rc, p_n, R_n, guess, o, &sum, &run);
    if (run.have_point && run.r.size() == 5 && !prob.current_valid_at(run.z)) {
      prob.residual(run.z, &run.r);  // outputs of the final point
      prob.accept();
    }
    if (run.have_point && prob.current_valid_at(run.z)) {
      const TipToBase::Point& P = prob.current();
      sol.mu = prob.mu_of(run.z);
      sol.feed = prob.feed_of(run.z);
      sol.base_rotation = base_angle(P.R0);
      sol.alpha.resize(n);
      for (int i = 0; i < n; ++i) {
        // alpha_i = U(lambda_i) - L_all,i mu_i with U shifted so that U(0) = 0.
        sol.alpha[i] = (P.U_ring[i] - P.U0) - robot.spec().segments[i].rod_total_length * sol.mu[i];
      }
      // The rigid motion taking the integrated base frame onto (0, Rz(phi)).
      const Eigen::Matrix3d Rc = rot_z(sol.base_rotation) * P.R0.transpose();
      sol.reached.R = Rc * cc.target.R;
      sol.reached.p = Rc * (cc.target.p - P.p0);
      sol.position_error = (sol.reached.p - cc.target.p).norm();
      sol.rotation_error = rotation_angle_between(sol.reached.R, cc.target.R);
      sol.guess.method = IkMethod::tip_to_base;
      sol.guess.mu = sol.mu;
      sol.guess.feed = sol.feed;
      sol.guess.base_rotation = sol.base_rotation;
      sol.guess.alpha = sol.alpha;
      sol.guess.jacobian = run.J.rows() == 5 ? run.J : Eigen::MatrixXd();
      if (ok && run.refresh) {
        // The quasi-Newton Jacobian has drifted (see broyden()): a fresh one for the next solve.
        Eigen::MatrixXd Jf;
        if (prob.jacobian_only(run.z, &Jf)) sol.guess.jacobian = Jf;
      }
      sol.guess.residual = run.r;
      sol.guess.solved_p = p_n;
      sol.guess.solved_R = R_n;
      sol.guess.solved_loads = rc;
      sol.guess.solved_integrator = o.integrator;
      sol.guess.solved_steps = o.steps_per_region;
      sol.guess.fk.x.resize(robot.num_unknowns());
      sol.guess.fk.x << Rc * P.n0, Rc * P.m0, sol.mu[0], sol.mu[1];
      sum.residual = inf_norm(run.r);
    }
    if (ok) {
      const double p0 = run.r.head<3>().norm() * prob.length_scale(), w0 = run.r.tail<2>().norm();
      sum.status = IkStatus::converged;
      sum.message = fmt("converged (tip to base): |p(0)| = %.3g m, |w_xy| = %.3g rad after %d "
                        "iterations, %d integrations", p0, w0, sum.iterations, sum.integrations);
      if (o.refine) {
        IkSolution ref;
        ref.summary = sum;
        IkConditions free = cc;
        if (run_dls(robot, ws, free, rc, o, sol.alpha, sol.feed, sol.base_rotation, &sol.guess.fk, &ref) &&
            ref.summary.ok()) {
          const IkGuess keep = sol.guess;
          ref.summary.method = IkMethod::tip_to_base;
          ref.summary.message = "converged (tip to base, refined on the FK model): " +
                                errors_msg(ref.position_error, ref.rotation_error);
          sol = ref;
          sol.guess.method = IkMethod::tip_to_base;  // warm starts stay with tip_to_base
          sol.guess.mu = sol.mu;
          sol.guess.feed = sol.feed;
          sol.guess.base_rotation = sol.base_rotation;
          sol.guess.alpha = sol.alpha;
          sol.guess.jacobian = keep.jacobian;
          sol.guess.solved_loads.reset();  // the residual belongs to the unrefined point
          sol.guess.residual.resize(0);
        } else {
          sum.status = ref.summary.status;
          sum.message = "tip to base converged, but refining on the FK model did not: " + ref.summary.message;
          sum.iterations = ref.summary.iterations;
          sum.integrations = ref.summary.integrations;
          sum.fk_solves = ref.summary.fk_solves;
        }
      }
    } else if (o.plain_newton) {
      sum.status = IkStatus::max_iterations;
      char buf[160];
      std::snprintf(buf, sizeof buf, "no convergence (plain Newton, tip to base) after %d iterations; "
                    "scaled residual %.3g", sum.iterations, sum.residual);
      sum.message = buf;
      if (!run.have_point) sum.message = "no convergence: the integration from the guess failed";
    } else {
      // Not solvable from the tip: the closest pose on the forward model, feed >= 0.
      std::vector<Eigen::Vector2d> a0(n, Eigen::Vector2d::Zero());
      double f0 = 0, phi0 = 0;
      const FkGuess* seed = nullptr;
      if (!sol.alpha.empty() && sol.alpha[0].allFinite()) {
        a0 = sol.alpha;
        f0 = sol.feed;
        phi0 = sol.base_rotation;
        seed = &sol.guess.fk;
      } else {
        const CcIkSolution ccs = solve_cc_ik(robot, cc, o);
        a0 = ccs.alpha.empty() ? a0 : ccs.alpha;
        f0 = ccs.feed;
        phi0 = ccs.base_rotation;
      }
      const FkGuess seed_copy = seed ? *seed : FkGuess{};
      IkSolution fb;
      fb.summary = sum;
      run_dls(robot, ws, cc, rc, o, a0, f0, phi0, seed ? &seed_copy : nullptr, &fb);
      sol = fb;
    }
  } else {
    // damped_least_squares: warm from the guess, cold from the CC IK.
    std::vector<Eigen::Vector2d> a0(n, Eigen::Vector2d::Zero());
    double f0 = c.feed.value_or(0.0), phi0 = c.base_rotation.value_or(0.0);
    const FkGuess* seed = nullptr;
    if (guess && static_cast<int>(guess->alpha.size()) == n) {
      sum.warm = true;
      a0 = guess->alpha;
      f0 = c.feed.value_or(guess->feed);
      phi0 = c.base_rotation.value_or(guess->base_rotation);
      if (guess->fk.x.size() == robot.num_unknowns()) seed = &guess->fk;
    } else {
      const CcIkSolution ccs = solve_cc_ik(robot, cc, o);
      if (!ccs.alpha.empty()) {
        a0 = ccs.alpha;
        f0 = c.feed.value_or(ccs.feed);
        phi0 = c.base_rotation.value_or(ccs.base_rotation);
      }
    }
    run_dls(robot, ws, cc, rc, o, a0, f0, phi0, seed, &sol);
  }
  if (!sol.alpha.empty()) {
    sol.base_rotation = std::remainder(sol.base_rotation, 2 * std::numbers::pi);
    configuration_from_alpha(sol.alpha, &sol.theta, &sol.delta);
    sol.rod_displacements = rod_displacements_from_alpha(robot, sol.alpha);
    if (sol.guess.alpha.empty()) {
      sol.guess.alpha = sol.alpha;
      sol.guess.feed = sol.feed;
      sol.guess.base_rotation = sol.base_rotation;
    }
  }
  return sol;
}

bool tip_to_base_residual(const Robot& robot, const IkConditions& c,
                          const std::vector<Eigen::Vector2d>& mu, double feed, const IkOptions& o,
                          Eigen::VectorXd* r, Eigen::MatrixXd* J, std::vector<Eigen::Vector2d>* alpha,
                          double* base_rotation) {
  if (robot.num_segments() != 2 || mu.size() != 2 || !c.target.orientation || !(feed >= 0)) return false;
  Conditions fc;
  fc.actuation = Actuation::configuration({0.0, 0.0}, {0.0, 0.0});
  fc.loads = c.loads;
  ResolvedConditions rc;
  std::string err;
  if (!resolve_conditions(robot, fc, &rc, &err)) return false;
  const double Lee = c.target.frame == IkFrame::tip ? robot.end_effector_length() : 0.0;
  const Eigen::Vector3d p_n = c.target.p - c.target.R.col(2) * Lee;
  using D = Dual<5>;
  D m[4], res[5];
  for (int k = 0; k < 4; ++k) m[k] = D::variable(mu[k / 2][k % 2], k);
  const D l = D::variable(feed, 4);
  BackScratch<D> b;
  if (!shoot_backward<D>(robot, rc, o.integrator, o.steps_per_region, p_n, c.target.R, m, l, res, b)) return false;
  r->resize(5);
  if (J) J->resize(5, 5);
  for (int i = 0; i < 5; ++i) {
    (*r)[i] = res[i].v;
    if (J)
      for (int k = 0; k < 5; ++k) (*J)(i, k) = res[i].d[k];
  }
  Eigen::Matrix3d R0;
  for (int a = 0; a < 3; ++a)
    for (int q = 0; q < 3; ++q) R0(a, q) = b.y.R(a, q).v;
  if (base_rotation) *base_rotation = base_angle(R0);
  if (alpha) {
    alpha->resize(2);
    const Eigen::Vector2d U0(b.y.U[0].v, b.y.U[1].v);
    for (int i = 0; i < 2; ++i) {
      (*alpha)[i] = Eigen::Vector2d(b.U_ring[i][0].v, b.U_ring[i][1].v) - U0 -
                    robot.spec().segments[i].rod_total_length * mu[i];
    }
  }
  return r->allFinite();
}

bool pose_jacobian(const Robot& robot, const FkSolution& fk, IkFrame frame, const FkOptions& o,
                   Eigen::MatrixXd* dpose_dq, Eigen::MatrixXd* dx_dq) {
  if (!fk.summary.ok() || fk.x.size() != robot.num_unknowns()) return false;
  return ift_pose_jacobian(robot, fk.conditions, o.integrator, o.steps_per_region, fk.x, frame, dpose_dq,
                           dx_dq) > 0;
}

}  // namespace vcmap
