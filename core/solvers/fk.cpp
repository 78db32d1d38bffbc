#include "core/solvers/fk.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <cstdio>
#include <limits>

#include "core/model/limits.hpp"
#include "core/numerics/newton.hpp"
#include "core/solvers/shooting.hpp"

namespace vcmap {

const char* to_string(SolveStatus s) {
  switch (s) {
    case SolveStatus::converged: return "converged";
    case SolveStatus::max_iterations: return "max_iterations";
    case SolveStatus::diverged: return "diverged";
    case SolveStatus::invalid_input: return "invalid_input";
  }
  return "unknown";
}

bool FkOptions::IsValid(std::string* error) const {
  auto bad = [&](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (steps_per_region < 1 || steps_per_region > limits::kMaxStepsPerRegion) {
    return bad("steps_per_region = " + std::to_string(steps_per_region) +
               " is invalid: expected an integer from 1 to " + std::to_string(limits::kMaxStepsPerRegion));
  }
  if (!(tolerance > 0) || !std::isfinite(tolerance)) {
    return bad("tolerance = " + std::to_string(tolerance) + " is invalid: expected a number > 0");
  }
  if (max_iterations < 1) {
    return bad("max_iterations = " + std::to_string(max_iterations) + " is invalid: expected >= 1");
  }
  if (jacobian_steps_per_region < 0) {
    return bad("jacobian_steps_per_region = " + std::to_string(jacobian_steps_per_region) +
               " is invalid: expected >= 0 (0 = steps_per_region)");
  }
  if (max_broyden_iterations < 0) {
    return bad("max_broyden_iterations = " + std::to_string(max_broyden_iterations) +
               " is invalid: expected >= 0");
  }
  if (!(fd_step > 0) || !(fd_step < 1)) {
    return bad("fd_step = " + std::to_string(fd_step) + " is invalid: expected 0 < fd_step < 1");
  }
  return true;
}

double total_length(const Robot& robot, double feed) {
  return feed + robot.flexible_length() + robot.end_effector_length();
}

void shooting_scales(const Robot& robot, Eigen::VectorXd* xscale, Eigen::VectorXd* rscale) {
  const int n = robot.num_segments();
  const double B = robot.total_bending();
  const double L = robot.flexible_length();
  xscale->resize(6 + 2 * n);
  rscale->resize(6 + 2 * n);
  for (int a = 0; a < 3; ++a) {
    (*xscale)[a] = (*rscale)[a] = B / (L * L);      // force scale [N]
    (*xscale)[3 + a] = (*rscale)[3 + a] = B / L;    // moment scale [N m]
  }
  for (int k = 0; k < n; ++k) {
    const double Lall = robot.spec().segments[k].rod_total_length;
    (*xscale)[6 + 2 * k] = (*xscale)[7 + 2 * k] = 1.0 / Lall;  // mu [1/m] -> L_all mu [rad]
    (*rscale)[6 + 2 * k] = (*rscale)[7 + 2 * k] = 1.0;         // rod length residual [rad]
  }
}

Workspace::Workspace(const Robot& robot) {
  shooting_scales(robot, &xscale, &rscale);
  params.resize(robot.num_segments() + 1);
  rings.resize(robot.num_segments());
}

namespace {

Pose tip_pose_of(const Robot& robot, const State<double>& y) {
  Pose t;
  t.R = y.R;
  t.p = y.p + y.R.col(2) * robot.end_effector_length();
  return t;
}

template <int K>
bool jacobian_chunk(const Robot& robot, const ResolvedConditions& rc, const FkOptions& opt,
                    const Eigen::VectorXd& x, int first, Eigen::VectorXd* r, Eigen::MatrixXd* J,
                    Pose* tip, Eigen::MatrixXd* dtip) {
  using D = Dual<K>;
  const int N = static_cast<int>(x.size());
  std::vector<D> xd(N), rd(N);
  for (int c = 0; c < N; ++c) {
    xd[c] = D(x[c]);
    if (c >= first && c < first + K) xd[c].d[c - first] = 1.0;
  }
  std::vector<RegionParams<D>> params;
  StepScratch<D> sc;
  State<D> tip_state;
  const bool ok = detail::shoot<D>(robot, rc, opt.integrator, opt.steps_per_region, xd.data(),
                                   rd.data(), &tip_state, nullptr, params, sc, detail::NoObserver{});
  const int cols = std::min(K, N - first);
  for (int k = 0; k < N; ++k) {
    (*r)[k] = rd[k].v;
    for (int c = 0; c < cols; ++c) (*J)(k, first + c) = rd[k].d[c];
  }
  if (tip || dtip) {
    State<double> yv;
    for (int a = 0; a < 3; ++a) {
      yv.p[a] = tip_state.p[a].v;
      for (int b = 0; b < 3; ++b) yv.R(a, b) = tip_state.R(a, b).v;
    }
    yv.n.setZero(); yv.mb.setZero(); yv.U.setZero();
    if (tip) *tip = tip_pose_of(robot, yv);
    if (dtip) {
      const double Lee = robot.end_effector_length();
      for (int c = 0; c < cols; ++c) {
        Eigen::Matrix3d dR;
        Eigen::Vector3d dp;
        for (int a = 0; a < 3; ++a) {
          dp[a] = tip_state.p[a].d[c];
          for (int b = 0; b < 3; ++b) dR(a, b) = tip_state.R(a, b).d[c];
        }
        dp += dR.col(2) * Lee;
        const Eigen::Matrix3d W = dR * yv.R.transpose();  // hat(dtheta), world frame
        dtip->block<3, 1>(0, first + c) = dp;
        dtip->block<3, 1>(3, first + c) =
            Eigen::Vector3d(0.5 * (W(2, 1) - W(1, 2)), 0.5 * (W(0, 2) - W(2, 0)),
                            0.5 * (W(1, 0) - W(0, 1)));
      }
    }
  }
  return ok;
}

}  // namespace

bool shooting_residual(const Robot& robot, Workspace& ws, const ResolvedConditions& rc,
                       const FkOptions& opt, const Eigen::VectorXd& x, Eigen::VectorXd* r,
                       Pose* tip, std::vector<Pose>* rings) {
  r->resize(x.size());
  State<double> tip_state;
  const bool ok = detail::shoot<double>(robot, rc, opt.integrator, opt.steps_per_region,
                                        x.data(), r->data(), &tip_state, rings, ws.params,
                                        ws.scratch, detail::NoObserver{});
  if (tip) *tip = tip_pose_of(robot, tip_state);
  return ok;
}

bool shooting_jacobian_ad(const Robot& robot, Workspace& /*ws*/, const ResolvedConditions& rc,
                          const FkOptions& opt, const Eigen::VectorXd& x, Eigen::VectorXd* r,
                          Eigen::MatrixXd* J, Pose* tip, Eigen::MatrixXd* dtip_dx) {
  const int N = static_cast<int>(x.size());
  r->resize(N);
  J->resize(N, N);
  if (dtip_dx) dtip_dx->resize(6, N);
  switch (N) {
    case 8: return jacobian_chunk<8>(robot, rc, opt, x, 0, r, J, tip, dtip_dx);
    case 10: return jacobian_chunk<10>(robot, rc, opt, x, 0, r, J, tip, dtip_dx);
    case 12: return jacobian_chunk<12>(robot, rc, opt, x, 0, r, J, tip, dtip_dx);
    case 14: return jacobian_chunk<14>(robot, rc, opt, x, 0, r, J, tip, dtip_dx);
    default: {
      bool ok = true;
      for (int first = 0; first < N; first += 14) {
        ok = jacobian_chunk<14>(robot, rc, opt, x, first, r, J, first == 0 ? tip : nullptr,
                                dtip_dx) && ok;
      }
      return ok;
    }
  }
}

FkOptions newton_jacobian_options(const FkOptions& opt) {
  FkOptions j = opt;
  if (opt.jacobian_steps_per_region > 0 && opt.jacobian_steps_per_region < opt.steps_per_region) {
    j.steps_per_region = opt.jacobian_steps_per_region;
  }
  return j;
}

bool exact_jacobian(const Robot& robot, Workspace& ws, const ResolvedConditions& rc,
                    const FkOptions& opt, const Eigen::VectorXd& x, Eigen::MatrixXd* J) {
  Eigen::VectorXd r;
  return shooting_jacobian_ad(robot, ws, rc, opt, x, &r, J, nullptr, nullptr) && J->allFinite();
}

FkGuess FkSolution::as_guess() const {
  FkGuess g;
  g.x = x;
  g.jacobian = jacobian;
  if (summary.ok()) {
    g.residual = residual;
    g.solved_for = conditions;
    g.tip_rotation = tip.R;
    g.residual_integrator = integrator;
    g.residual_steps = steps_per_region;
  }
  return g;
}

namespace {

/// The solver's view of the problem in scaled variables z = x ./ xscale, r_s = r ./ rscale.
/// Integration observer that records every node (position, frame, p' and curvature).
struct NodeObserver {
  std::vector<NodeRecord>* nodes;
  void operator()(double s, int region, const State<double>& y, const RegionParams<double>& P) const {
    (void)P;  // dp and u: complete_nodes(), for the integration whose nodes are used
    NodeRecord& rec = nodes->emplace_back();
    rec.s = s;
    rec.region = region;
    rec.p = y.p;
    rec.R = y.R;
    rec.n = y.n;
    rec.mb = y.mb;
  }
};

/// Keeps the tip and ring poses of the last accepted point (set by accept()).
class ScaledProblem {
 public:
  ScaledProblem(const Robot& robot, Workspace& ws, const ResolvedConditions& rc,
                const FkOptions& opt, SolveSummary* sum)
      : robot_(robot), ws_(ws), rc_(rc), opt_(opt), jopt_(newton_jacobian_options(opt)), sum_(sum) {
    swap_buffers();  // the workspace's buffers, with their capacity
    trial_nodes_.clear();
    trial_rings_.resize(robot.num_segments());
    // 1 ./ scales once per solve, not per entry of every (un)scaled Jacobian (a lazy
    // cwiseInverse() in a diagonal product divides N^2 times; the same quotients).
    xscale_inv_ = ws.xscale.cwiseInverse();
    rscale_inv_ = ws.rscale.cwiseInverse();
  }
  ~ScaledProblem() { swap_buffers(); }
  ScaledProblem(const ScaledProblem&) = delete;
  ScaledProblem& operator=(const ScaledProblem&) = delete;

  Eigen::VectorXd to_x(const Eigen::VectorXd& z) const { return z.cwiseProduct(ws_.xscale); }
  Eigen::VectorXd to_z(const Eigen::VectorXd& x) const { return x.cwiseQuotient(ws_.xscale); }

  /// Fine residual at z (one scalar integration); remembers the poses as the trial.
  /// With record_nodes(), the integration also records its nodes (for shapes and
  /// assumption 3), so that the converged point needs no extra integration.
  bool residual(const Eigen::VectorXd& z, Eigen::VectorXd* rs) {
    ++sum_->integrations;
    xbuf_ = z.cwiseProduct(ws_.xscale);
    bool ok;
    if (record_) {
      trial_nodes_.clear();
      rbuf_.resize(xbuf_.size());
      State<double> tip_state;
      ok = detail::shoot<double>(robot_, rc_, opt_.integrator, opt_.steps_per_region, xbuf_.data(), rbuf_.data(),
                                 &tip_state, &trial_rings_, ws_.params, ws_.scratch, NodeObserver{&trial_nodes_});
      trial_tip_ = tip_pose_of(robot_, tip_state);
      trial_x_ = xbuf_;
    } else {
      ok = shooting_residual(robot_, ws_, rc_, opt_, xbuf_, &rbuf_, &trial_tip_, &trial_rings_);
    }
    *rs = rbuf_.cwiseQuotient(ws_.rscale);
    return ok && rs->allFinite();
  }
  /// The last residual() point becomes the current point.
  void accept() {
    ws_.rings = trial_rings_;
    tip_ = trial_tip_;
    have_pose_ = true;
    if (record_) {
      ws_.nodes.swap(trial_nodes_);
      nodes_x_ = trial_x_;
    }
  }
  /// Record the nodes of every residual integration (see residual()).
  void record_nodes() { record_ = true; }
  /// True if ws.nodes are those of the integration at exactly x (the current point).
  bool nodes_at(const Eigen::VectorXd& x) const {
    return record_ && have_pose_ && x.size() > 0 && nodes_x_.size() == x.size() &&
           std::memcmp(nodes_x_.data(), x.data(), sizeof(double) * x.size()) == 0;
  }
  bool have_pose() const { return have_pose_; }
  const Pose& tip() const { return tip_; }

  /// Scaled Jacobian J_s = diag(1/rscale) J diag(xscale) at z, where rs is the fine
  /// residual at z (used by finite differences).
  bool jacobian(const Eigen::VectorXd& z, const Eigen::VectorXd& rs, Eigen::MatrixXd* Js) {
    ++sum_->jacobian_evaluations;
    const int N = static_cast<int>(z.size());
    if (opt_.jacobian == JacobianMethod::automatic) {
      sum_->integrations += std::max(1, (N + 13) / 14);
      Eigen::VectorXd r;
      Eigen::MatrixXd J;
      const bool ok = shooting_jacobian_ad(robot_, ws_, rc_, jopt_, to_x(z), &r, &J, nullptr, nullptr);
      *Js = scale_jacobian(J);
      return ok && Js->allFinite();
    }
    Js->resize(N, N);
    Eigen::VectorXd rp, rm;
    for (int c = 0; c < N; ++c) {
      const double h = opt_.fd_step * std::max(1.0, std::abs(z[c]));
      Eigen::VectorXd zp = z;
      zp[c] += h;
      if (!residual(zp, &rp)) return false;
      if (opt_.jacobian == JacobianMethod::central_difference) {
        Eigen::VectorXd zm = z;
        zm[c] -= h;
        if (!residual(zm, &rm)) return false;
        Js->col(c) = (rp - rm) / (2 * h);
      } else {
        Js->col(c) = (rp - rs) / h;
      }
    }
    return Js->allFinite();
  }
  /// True if jacobian() is exact for the fine scheme.
  bool jacobian_is_exact() const {
    return opt_.jacobian == JacobianMethod::automatic &&
           jopt_.steps_per_region == opt_.steps_per_region;
  }

  Eigen::MatrixXd unscale_jacobian(const Eigen::MatrixXd& Js) const {
    return ws_.rscale.asDiagonal() * Js * xscale_inv_.asDiagonal();
  }
  Eigen::MatrixXd scale_jacobian(const Eigen::MatrixXd& J) const {
    return rscale_inv_.asDiagonal() * J * ws_.xscale.asDiagonal();
  }
  Eigen::VectorXd scale_residual(const Eigen::VectorXd& r) const { return r.cwiseQuotient(ws_.rscale); }
  Eigen::VectorXd unscale_residual(const Eigen::VectorXd& rs) const { return rs.cwiseProduct(ws_.rscale); }

 private:
  const Robot& robot_;
  Workspace& ws_;
  const ResolvedConditions& rc_;
  const FkOptions& opt_;
  FkOptions jopt_;  ///< options of the Jacobian integration (possibly coarser)
  SolveSummary* sum_;
  Pose trial_tip_, tip_;
  std::vector<Pose> trial_rings_;
  bool record_ = false;
  std::vector<NodeRecord> trial_nodes_;
  Eigen::VectorXd trial_x_, nodes_x_;
  bool have_pose_ = false;
  Eigen::VectorXd xbuf_, rbuf_;  ///< reused buffers of residual()
  Eigen::VectorXd xscale_inv_, rscale_inv_;  ///< 1 ./ ws_.xscale, 1 ./ ws_.rscale

  /// Exchanges the buffers above with ws_.solver_buffers (lent for the solve).
  void swap_buffers() {
    Workspace::SolverBuffers& b = ws_.solver_buffers;
    trial_nodes_.swap(b.trial_nodes);
    trial_rings_.swap(b.trial_rings);
    xbuf_.swap(b.xbuf);
    rbuf_.swap(b.rbuf);
    trial_x_.swap(b.trial_x);
    nodes_x_.swap(b.nodes_x);
    xscale_inv_.swap(b.xscale_inv);
    rscale_inv_.swap(b.rscale_inv);
  }
};

double inf_norm(const Eigen::VectorXd& v) { return v.cwiseAbs().maxCoeff(); }

/// snprintf(f, a, b, c) for formats whose conversions are "%.3g", "%.3g", "%d" in this order
/// (every message below), by std::to_chars, which the standard defines as printf's
/// conversion in the C locale (0 of 5.2 million doubles, specials and ties included,
/// differed from glibc's; about 3x faster: one message per solve was 1.5 % of a grid point).
/// Any other format goes to snprintf.
std::string fmt_msg(const char* f, double a, double b, int c) {
  std::string out;
  out.reserve(96);
  const double g[2] = {a, b};
  int used = 0;  // conversions written
  char num[32];
  for (const char* p = f; *p; ++p) {
    if (*p != '%') {
      out.push_back(*p);
      continue;
    }
    std::to_chars_result r{};
    if (used < 2 && std::strncmp(p, "%.3g", 4) == 0) {
      r = std::to_chars(num, num + sizeof num, g[used], std::chars_format::general, 3);
      p += 3;
    } else if (used == 2 && p[1] == 'd') {
      r = std::to_chars(num, num + sizeof num, c);
      p += 1;
    } else {
      char buf[200];
      std::snprintf(buf, sizeof buf, f, a, b, c);
      return buf;
    }
    ++used;
    out.append(num, r.ptr);
  }
  if (out.size() >= 200) out.resize(199);  // (snprintf's buffer)
  return out;
}

/// The FK for numerics::levenberg_marquardt: ScaledProblem with its convergence test, which
/// (as every test at the start of an iteration) records the residual in the summary.
struct FkLm {
  ScaledProblem& prob;
  const FkOptions& opt;
  SolveSummary* sum;
  bool exact = false;  ///< the last evaluated Jacobian is exact for the fine scheme

  bool done(const Eigen::VectorXd& r) {
    const double res = inf_norm(r);
    sum->residual = res;
    return res <= opt.tolerance;
  }
  bool needs_jacobian(const Eigen::VectorXd& r) const { return inf_norm(r) > opt.tolerance; }
  bool residual(const Eigen::VectorXd& z, Eigen::VectorXd* r) { return prob.residual(z, r); }
  /// At the current point, whose fine residual is *r (finite differences use it).
  bool jacobian(const Eigen::VectorXd& z, Eigen::VectorXd* r, Eigen::MatrixXd* J) {
    if (!prob.jacobian(z, *r, J)) return false;
    exact = prob.jacobian_is_exact();
    return true;
  }
  void accept() { prob.accept(); }
};

/// Levenberg-Marquardt with Nielsen's damping update (or plain Newton) by the shared driver
/// (core/numerics/newton.hpp): damping absolute from 1e-9 on diag(J^T J) floored at 1e-12,
/// every decrease accepted (rho > 0), a fresh Jacobian after each accepted step that does
/// not converge, else a Broyden update (the next solve of a chain starts from it). Starts
/// from z with its fine residual rs (when have_rs); on return z, rs, Js hold the last
/// accepted point. Sets the summary's status and message.
void levenberg_marquardt(ScaledProblem& prob, const FkOptions& opt, SolveSummary* sum,
                         Eigen::VectorXd* z, Eigen::VectorXd* rs, Eigen::MatrixXd* Js,
                         bool have_rs, bool* js_exact) {
  *js_exact = false;
  if (!have_rs) {
    if (!prob.residual(*z, rs)) {
      sum->status = SolveStatus::diverged;
      sum->message = "diverged: the integration from the initial guess gave non-finite values";
      return;
    }
    prob.accept();
  }
  if (sum->initial_residual < 0) sum->initial_residual = inf_norm(*rs);
  numerics::LmSettings ls;
  ls.max_iterations = opt.max_iterations - sum->iterations;  // Broyden's steps count too
  ls.plain_newton = opt.plain_newton;
  ls.relative_damping = false;
  ls.initial_damping = 1e-9;
  ls.diagonal_floor = 1e-12;
  ls.acceptance = 0;
  ls.refresh = numerics::LmSettings::Refresh::eager_broyden;
  ls.stall_window = 0;
  ls.min_step = 0;
  FkLm lm{prob, opt, sum};
  numerics::LmStats st;
  numerics::levenberg_marquardt(lm, ls, z, rs, Js, true, false, &st);
  sum->iterations += st.iterations;
  *js_exact = lm.exact && !st.secant;
  const double res = sum->residual;
  switch (st.stop) {
    case numerics::LmStop::converged:
      sum->status = SolveStatus::converged;
      sum->message = fmt_msg("converged: max |r|/scale = %.3g <= %.3g after %d iterations", res,
                             opt.tolerance, sum->iterations);
      return;
    case numerics::LmStop::budget:
      sum->status = SolveStatus::max_iterations;
      sum->message = fmt_msg("no convergence: max |r|/scale = %.3g > %.3g after %d iterations",
                             res, opt.tolerance, sum->iterations);
      return;
    case numerics::LmStop::damping:
      sum->status = SolveStatus::diverged;
      sum->message = fmt_msg("diverged: no step reduces the residual (max |r|/scale = %.3g, "
                             "tolerance %.3g) after %d iterations", res, opt.tolerance,
                             sum->iterations);
      return;
    default:
      break;
  }
  sum->status = SolveStatus::diverged;
  switch (st.stop) {
    case numerics::LmStop::start_jacobian:
      sum->message = "diverged: the Jacobian at the initial guess is not finite";
      return;
    case numerics::LmStop::trial:
      sum->message = "diverged: a plain Newton step gave non-finite values";
      return;
    case numerics::LmStop::jacobian:
      sum->message = "diverged: non-finite Jacobian";
      return;
    default:  // singular (the stall and vanished-step tests are off)
      sum->message = "diverged: singular shooting Jacobian";
  }
}

/// True if the residual at the guess can be shifted from the guess's own residual:
/// everything that the integration depends on is unchanged (docs/model.md §6).
bool residual_shift_applies(const Robot& robot, const ResolvedConditions& a,
                            const ResolvedConditions& b) {
  const int n = robot.num_segments();
  if (a.feed != b.feed || a.base_rotation != b.base_rotation || a.f_e != b.f_e || a.l_e != b.l_e) {
    return false;
  }
  if (static_cast<int>(a.ring_force.size()) != n || static_cast<int>(b.ring_force.size()) != n) return false;
  for (int i = 0; i + 1 < n; ++i) {
    if (a.ring_force[i] != b.ring_force[i] || a.ring_moment[i] != b.ring_moment[i]) return false;
  }
  return static_cast<int>(a.alpha.size()) == n && static_cast<int>(b.alpha.size()) == n;
}

/// r(x; new) = r(x; old) + (terms of the tip and rod-length residuals that depend on
/// the actuation and the ring-n/tip loads only).
Eigen::VectorXd shifted_residual(const Robot& robot, const FkGuess& g, const ResolvedConditions& to) {
  const ResolvedConditions& from = *g.solved_for;
  const int n = robot.num_segments();
  const Eigen::Vector3d lever = g.tip_rotation.col(2) * robot.end_effector_length();
  auto F = [&](const ResolvedConditions& c) { return Eigen::Vector3d(c.ring_force[n - 1] + c.tip_force); };
  auto M = [&](const ResolvedConditions& c) {
    return Eigen::Vector3d(c.ring_moment[n - 1] + lever.cross(c.tip_force) + c.tip_moment);
  };
  Eigen::VectorXd r = g.residual;
  r.head<3>() -= F(to) - F(from);
  r.segment<3>(3) -= M(to) - M(from);
  for (int i = 0; i < n; ++i) r.segment<2>(6 + 2 * i) -= to.alpha[i] - from.alpha[i];
  return r;
}

/// Quasi-Newton from a warm guess with a Jacobian: scalar integrations only.
/// Returns true if converged; otherwise z/rs hold the best accepted point so far.
bool broyden(ScaledProblem& prob, const FkOptions& opt, SolveSummary* sum, Eigen::VectorXd* z,
             Eigen::VectorXd* rs, Eigen::MatrixXd* Bs, bool rs_known) {
  if (!rs_known) {
    if (!prob.residual(*z, rs)) return false;
    prob.accept();
  }
  sum->initial_residual = inf_norm(*rs);
  // The shared quasi-Newton driver (core/numerics/newton.hpp); no decrease: leave it to LM.
  struct Steps {
    ScaledProblem& prob;
    const FkOptions& opt;
    SolveSummary* sum;
    bool done(const Eigen::VectorXd& r) {
      const double res = inf_norm(r);
      sum->residual = res;
      if (res > opt.tolerance) return false;
      sum->status = SolveStatus::converged;
      sum->message = fmt_msg("converged (warm, Broyden): max |r|/scale = %.3g <= %.3g after %d "
                             "iterations", res, opt.tolerance, sum->iterations);
      return true;
    }
    bool residual(const Eigen::VectorXd& z, Eigen::VectorXd* r) { return prob.residual(z, r); }
    void accept() { prob.accept(); }
  } steps{prob, opt, sum};
  return numerics::broyden_iterate(steps, opt.max_broyden_iterations, opt.max_iterations,
                                   &sum->iterations, z, rs, Bs) == numerics::BroydenEnd::converged;
}

/// Shape samples and the assumption-3 error of `sol` from the nodes of its integration.
void outputs_from_nodes(const Robot& robot, const ResolvedConditions& rc, const FkOutputs& outputs,
                        std::vector<NodeRecord>& nodes, FkSolution* sol);

/// Integrates at sol->x recording the nodes, then the outputs (one extra integration).
void record_outputs(const Robot& robot, Workspace& ws, const ResolvedConditions& rc,
                    const FkOptions& opt, const FkOutputs& outputs, FkSolution* sol) {
  Eigen::VectorXd r;
  ws.nodes.clear();
  r.resize(sol->x.size());
  State<double> tip_state;
  detail::shoot<double>(robot, rc, opt.integrator, opt.steps_per_region, sol->x.data(), r.data(),
                        &tip_state, &sol->rings, ws.params, ws.scratch, NodeObserver{&ws.nodes});
  outputs_from_nodes(robot, rc, outputs, ws.nodes, sol);
  sol->tip = tip_pose_of(robot, tip_state);
}

void outputs_from_nodes(const Robot& robot, const ResolvedConditions& rc, const FkOutputs& outputs,
                        std::vector<NodeRecord>& nodes, FkSolution* sol) {
  complete_nodes(robot, &nodes);
  const int n = robot.num_segments();
  if (outputs.assumption3) {
    double worst = 0;
    for (const NodeRecord& nd : nodes) {
      const int first_seg = std::max(nd.region, 1) - 1;
      double sum = 0;
      int count = 0;
      for (int k = first_seg; k < n; ++k) {
        for (int j = 0; j < robot.segment(k).rods; ++j) {
          const Eigen::Vector2d w = robot.segment(k).Q.row(j).transpose();  // e3.(u x r) = w.u
          sum += 1.0 / (1.0 + w.dot(nd.u));
          ++count;
        }
      }
      worst = std::max(worst, std::abs(sum - count) / count);
    }
    sol->assumption3_error = worst;
  }
  if (!outputs.shape_samples.empty()) {
    const double Ltot = total_length(robot, rc.feed);
    const double s_end = Ltot - robot.end_effector_length();
    sol->shape.resize(outputs.shape_samples.size());
    std::size_t k = 0;
    for (std::size_t q = 0; q < outputs.shape_samples.size(); ++q) {
      const double s = std::clamp(outputs.shape_samples[q], 0.0, 1.0) * Ltot;
      if (s >= s_end) {
        const NodeRecord& last = nodes.back();
        sol->shape[q] = last.p + last.R.col(2) * (s - s_end);
        continue;
      }
      // Nodes are sorted by s (ring nodes appear twice with equal s); find the interval.
      if (k > 0 && nodes[k].s > s) k = 0;
      while (k + 1 < nodes.size() && nodes[k + 1].s <= s) ++k;
      const NodeRecord& a = nodes[k];
      const NodeRecord& b = nodes[std::min(k + 1, nodes.size() - 1)];
      const double h = b.s - a.s;
      if (h <= 0) {
        sol->shape[q] = a.p;
        continue;
      }
      // Cubic Hermite interpolation: O(h^4), consistent with RK4.
      const double t = (s - a.s) / h, t2 = t * t, t3 = t2 * t;
      sol->shape[q] = (2 * t3 - 3 * t2 + 1) * a.p + (t3 - 2 * t2 + t) * h * a.dp +
                      (-2 * t3 + 3 * t2) * b.p + (t3 - t2) * h * b.dp;
    }
  }
}

}  // namespace

FkSolution solve_fk(const Robot& robot, Workspace& ws, const Conditions& conditions,
                    const FkGuess* guess, const FkOptions& options, const FkOutputs& outputs) {
  ResolvedConditions rc;
  std::string err;
  if (!resolve_conditions(robot, conditions, &rc, &err)) {
    FkSolution sol;
    sol.summary.status = SolveStatus::invalid_input;
    sol.summary.message = "invalid input: " + err;
    return sol;
  }
  return solve_fk_resolved(robot, ws, rc, guess, options, outputs);
}

FkSolution solve_fk_resolved(const Robot& robot, Workspace& ws, const ResolvedConditions& rc,
                             const FkGuess* guess, const FkOptions& opt,
                             const FkOutputs& outputs) {
  FkSolution sol;
  SolveSummary& sum = sol.summary;
  const int n = robot.num_segments();
  const int N = robot.num_unknowns();
  std::string err;
  if (!opt.IsValid(&err)) {
    sum.status = SolveStatus::invalid_input;
    sum.message = "invalid options: " + err;
    return sol;
  }
  if (ws.num_unknowns() != N) {
    sum.status = SolveStatus::invalid_input;
    sum.message = "invalid input: the workspace was built for another robot";
    return sol;
  }
  if (guess && guess->x.size() != 0 && (guess->x.size() != N || !guess->x.allFinite())) {
    sum.status = SolveStatus::invalid_input;
    sum.message = "invalid input: the guess must have " + std::to_string(N) + " finite unknowns";
    return sol;
  }
  ScaledProblem prob(robot, ws, rc, opt, &sum);
  if (!outputs.shape_samples.empty() || outputs.assumption3) prob.record_nodes();
  const bool warm = guess && guess->x.size() == N;
  Eigen::VectorXd z = warm ? prob.to_z(guess->x) : Eigen::VectorXd::Zero(N).eval();
  Eigen::VectorXd rs;
  Eigen::MatrixXd Js;
  bool done = false, js_exact = false, have_rs = false;
  if (warm && opt.broyden && !opt.plain_newton && guess->jacobian.rows() == N &&
      guess->jacobian.cols() == N && guess->jacobian.allFinite()) {
    bool known = false;
    if (guess->solved_for && guess->residual.size() == N && guess->residual_steps == opt.steps_per_region &&
        guess->residual_integrator == opt.integrator && residual_shift_applies(robot, *guess->solved_for, rc)) {
      rs = shifted_residual(robot, *guess, rc);
      rs = rs.cwiseQuotient(ws.rscale);  // prob.scale_residual(), in place
      known = rs.allFinite();
    }
    Js = prob.scale_jacobian(guess->jacobian);
    done = broyden(prob, opt, &sum, &z, &rs, &Js, known);
    have_rs = rs.allFinite() && prob.have_pose();
    if (!done && !rs.allFinite()) z = prob.to_z(guess->x);  // the chain broke: LM from the guess
  }
  if (!done) {
    levenberg_marquardt(prob, opt, &sum, &z, &rs, &Js, have_rs, &js_exact);
  }
  sol.x = prob.to_x(z);
  sol.jacobian = Js.size() ? prob.unscale_jacobian(Js) : Eigen::MatrixXd();
  sol.jacobian_exact = js_exact;
  sol.residual = rs.size() == N ? prob.unscale_residual(rs) : Eigen::VectorXd();
  sol.conditions = rc;
  sol.integrator = opt.integrator;
  sol.steps_per_region = opt.steps_per_region;
  sol.alpha = rc.alpha;
  sol.n0 = sol.x.head<3>();
  sol.m0 = sol.x.segment<3>(3);
  sol.mu.resize(n);
  for (int k = 0; k < n; ++k) sol.mu[k] = sol.x.segment<2>(6 + 2 * k);
  sol.rings.assign(n, Pose{});
  if (!sol.x.allFinite()) return sol;
  const bool need_nodes = !outputs.shape_samples.empty() || outputs.assumption3;
  if (need_nodes && prob.nodes_at(sol.x)) {
    // The converged point's own integration recorded the nodes: no extra integration.
    outputs_from_nodes(robot, rc, outputs, ws.nodes, &sol);
    sol.tip = prob.tip();
    sol.rings = ws.rings;
  } else if (need_nodes || !prob.have_pose()) {
    record_outputs(robot, ws, rc, opt, outputs, &sol);
    ++sum.integrations;
  } else {
    sol.tip = prob.tip();
    sol.rings = ws.rings;
  }
  return sol;
}

}  // namespace vcmap
