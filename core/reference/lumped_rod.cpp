#include "core/reference/lumped_rod.hpp"

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <optional>

#include "core/solvers/cc.hpp"
#include "core/model/conditions.hpp"
#include "core/numerics/dual.hpp"
#include "core/numerics/newton.hpp"
#include "core/numerics/rk4.hpp"
#include "core/numerics/so3.hpp"
#include "core/model/vcm.hpp"

namespace vcmap {

namespace {

/// State of the Cosserat rod (paper eq. 1-2), world frame.
/// The frame is integrated as the unit quaternion q (core/numerics/so3.hpp), R = R(q):
/// the step advances (p, q, n, m) by RK4, then normalises q and refreshes R.
template <class T>
struct RodState {
  Vec3<T> p;
  Vec4<T> q;
  Mat3<T> R;
  Vec3<T> n, m;
  RodState& axpy(double a, const RodState& d) {
    p += d.p * a; q += d.q * a; n += d.n * a; m += d.m * a;
    return *this;
  }
};

/// dy/ds of paper eq. 1-3 with u* = 0, v* = e3.
template <class T>
void rod_rhs(const LumpedRod& rod, const Eigen::Vector3d& f_e, const Eigen::Vector3d& l_e,
             const RodState<T>& y, RodState<T>* dy) {
  const Vec3<T> nb = y.R.transpose() * y.n;
  const Vec3<T> mb = y.R.transpose() * y.m;
  const Vec3<T> v(nb.x() / rod.K_E.x(), nb.y() / rod.K_E.y(), 1.0 + nb.z() / rod.K_E.z());  // eq. 3
  const Vec3<T> u(mb.x() / rod.K_B.x(), mb.y() / rod.K_B.y(), mb.z() / rod.K_B.z());        // eq. 3
  dy->p = y.R * v;                                        // p' = R v         (eq. 1)
  dy->q = quat_rate(y.q, u);                              // R' = R hat(u)     (eq. 1)
  dy->n = -f_e.template cast<T>();                        // n' = -f_e        (eq. 2)
  dy->m = -dy->p.cross(y.n) - l_e.template cast<T>();     // m' = -p' x n - l_e (eq. 2)
}

/// Integrates the clamped rod for base wrench x and writes the 6 tip residuals.
template <class T>
bool rod_shoot(const LumpedRod& rod, const Eigen::Matrix3d& R0, const LumpedRodLoads& L,
               int steps, const T* x, T* res, RodState<T>* end) {
  RodState<T> y, k1, k2, k3, k4, tmp;
  y.p.setZero();
  y.R = R0.template cast<T>();
  y.q = quat_from_rotation(y.R);
  y.n = Vec3<T>(x[0], x[1], x[2]);
  y.m = Vec3<T>(x[3], x[4], x[5]);
  const double h = rod.length / steps;
  const Eigen::Vector3d& fe = L.distributed_force;
  const Eigen::Vector3d& le = L.distributed_moment;
  const auto f = [&](const RodState<T>& s, RodState<T>* ds) { rod_rhs(rod, fe, le, s, ds); };
  const auto add = [](RodState<T>* s, double a, const RodState<T>& d) { s->axpy(a, d); };
  const auto stage = [](RodState<T>* t, const RodState<T>& s, double a, const RodState<T>& d) {
    *t = s;
    t->axpy(a, d);
    t->R = quat_to_rotation(t->q);
  };
  for (int k = 0; k < steps; ++k) {
    numerics::rk4_step(h, &y, &k1, &k2, &k3, &k4, &tmp, f, add, stage);
    quat_normalize(&y.q);
    y.R = quat_to_rotation(y.q);
  }
  // Rod end: the end load plus the end-effector tip load carried by the rigid lever.
  const Vec3<T> lever = y.R.col(2) * rod.end_effector_length;
  const Vec3<T> F = (L.end_force + L.tip_force).template cast<T>();
  const Vec3<T> M = (L.end_moment + L.tip_moment).template cast<T>() +
                    lever.cross(L.tip_force.template cast<T>()) +
                    y.R * L.tip_moment_body.template cast<T>();
  for (int a = 0; a < 3; ++a) {
    res[a] = y.n[a] - F[a];
    res[3 + a] = y.m[a] - M[a];
  }
  *end = y;
  for (int a = 0; a < 6; ++a) {
    if (!std::isfinite(value_of(res[a]))) return false;
  }
  return true;
}

/// Residual, Jacobian and d tip/dx at x by one Dual<6> pass.
bool rod_derivatives(const LumpedRod& rod, const Eigen::Matrix3d& R0, const LumpedRodLoads& L,
                     int steps, const Vector6d& x, Vector6d* r, Matrix6d* J, Matrix6d* dtip,
                     Pose* tip, Pose* end) {
  using D = Dual<6>;
  D xd[6], rd[6];
  for (int c = 0; c < 6; ++c) xd[c] = D::variable(x[c], c);
  RodState<D> e;
  const bool ok = rod_shoot<D>(rod, R0, L, steps, xd, rd, &e);
  for (int k = 0; k < 6; ++k) {
    (*r)[k] = rd[k].v;
    for (int c = 0; c < 6; ++c) (*J)(k, c) = rd[k].d[c];
  }
  Eigen::Matrix3d Rv;
  Eigen::Vector3d pv;
  for (int a = 0; a < 3; ++a) {
    pv[a] = e.p[a].v;
    for (int b = 0; b < 3; ++b) Rv(a, b) = e.R(a, b).v;
  }
  end->p = pv;
  end->R = Rv;
  tip->R = Rv;
  tip->p = pv + Rv.col(2) * rod.end_effector_length;
  for (int c = 0; c < 6; ++c) {
    Eigen::Matrix3d dR;
    Eigen::Vector3d dp;
    for (int a = 0; a < 3; ++a) {
      dp[a] = e.p[a].d[c];
      for (int b = 0; b < 3; ++b) dR(a, b) = e.R(a, b).d[c];
    }
    const Eigen::Matrix3d W = dR * Rv.transpose();
    dtip->block<3, 1>(0, c) = dp + dR.col(2) * rod.end_effector_length;
    dtip->block<3, 1>(3, c) = Eigen::Vector3d(0.5 * (W(2, 1) - W(1, 2)), 0.5 * (W(0, 2) - W(2, 0)),
                                              0.5 * (W(1, 0) - W(0, 1)));
  }
  return ok && J->allFinite();
}

bool rod_residual(const LumpedRod& rod, const Eigen::Matrix3d& R0, const LumpedRodLoads& L,
                  int steps, const Vector6d& x, Vector6d* r) {
  RodState<double> e;
  return rod_shoot<double>(rod, R0, L, steps, x.data(), r->data(), &e);
}

std::string fmt(const char* f, double a, double b, int c) {
  char buf[200];
  std::snprintf(buf, sizeof buf, f, a, b, c);
  return buf;
}

bool guess_finite(const Vector6d* g) { return !g || g->allFinite(); }

}  // namespace

LumpedRod lumped_rod_of_segment(const Robot& robot, int segment) {
  const SegmentConstants& c = robot.segment(segment);
  const RodMaterial& mat = robot.spec().segments[segment].material;
  const double m = c.rods;
  LumpedRod rod;
  rod.length = robot.spec().segments[segment].length;
  rod.K_B = m * Eigen::Vector3d(c.EI, c.EI, 2.0 * mat.G() * mat.inertia());
  rod.K_E = m * Eigen::Vector3d(c.GA, c.GA, c.EA);
  rod.end_effector_length = robot.end_effector_length();
  return rod;
}

bool LumpedRodOptions::IsValid(std::string* error) const {
  auto bad = [&](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (steps < 1 || steps > 10'000'000) {
    return bad("steps = " + std::to_string(steps) + " is invalid: expected an integer in [1, 10000000]");
  }
  if (!(tolerance > 0) || !std::isfinite(tolerance)) {
    return bad("tolerance = " + std::to_string(tolerance) + " is invalid: expected a number > 0");
  }
  if (max_iterations < 1) {
    return bad("max_iterations = " + std::to_string(max_iterations) + " is invalid: expected >= 1");
  }
  if (!(orientation_tolerance > 0)) {
    return bad("orientation_tolerance = " + std::to_string(orientation_tolerance) +
               " is invalid: expected a number > 0 [rad]");
  }
  if (max_couple_iterations < 1) {
    return bad("max_couple_iterations = " + std::to_string(max_couple_iterations) +
               " is invalid: expected >= 1");
  }
  return true;
}

namespace {

/// The clamped rod's shooting problem for numerics::damped_newton: exact AD Jacobian (kept
/// in sol->jacobian with d tip / dx, tip and end pose of the last linearization), merit
/// |r / scale|^2, convergence on max |r| / scale.
struct LumpedNewtonProblem {
  using Vector = Vector6d;
  const LumpedRod& rod;
  const Eigen::Matrix3d& R0;
  const LumpedRodLoads& loads;
  const LumpedRodOptions& opt;
  const Vector6d& scale;
  LumpedRodSolution* sol;
  double res = 0;  ///< max |r| / scale at the last linearization

  bool linearize(const Vector6d& x, Vector6d* r) {
    if (!rod_derivatives(rod, R0, loads, opt.steps, x, r, &sol->jacobian, &sol->dtip_dx,
                         &sol->tip, &sol->end)) {
      return false;
    }
    ++sol->summary.integrations;
    ++sol->summary.jacobian_evaluations;
    return true;
  }
  bool done(const Vector6d& r) {
    res = r.cwiseQuotient(scale).cwiseAbs().maxCoeff();
    if (sol->summary.initial_residual < 0) sol->summary.initial_residual = res;
    sol->summary.residual = res;
    return res <= opt.tolerance;
  }
  bool step(const Vector6d& r, Vector6d* dx) const {
    *dx = -sol->jacobian.partialPivLu().solve(r);
    return dx->allFinite();
  }
  bool residual(const Vector6d& x, Vector6d* r) {
    ++sol->summary.integrations;
    return rod_residual(rod, R0, loads, opt.steps, x, r);
  }
  double merit(const Vector6d& r) const { return r.cwiseQuotient(scale).squaredNorm(); }
};

/// Damped Newton (exact AD Jacobian, backtracking on the scaled residual) from `sol->x`,
/// by the shared driver of core/numerics/newton.hpp. Accumulates counts in sol->summary
/// and sets its status and message.
void lumped_newton(const LumpedRod& rod, const Eigen::Matrix3d& R0, const LumpedRodLoads& loads,
                   const LumpedRodOptions& opt, const Vector6d& scale, LumpedRodSolution* sol) {
  SolveSummary& sum = sol->summary;
  LumpedNewtonProblem prob{rod, R0, loads, opt, scale, sol};
  numerics::NewtonSettings ns;
  ns.max_iterations = opt.max_iterations;
  ns.max_backtracks = 40;
  ns.armijo = 1e-4;
  numerics::NewtonStats st;
  const numerics::NewtonEnd end = numerics::damped_newton(prob, ns, &sol->x, &st);
  sum.iterations += st.iterations;
  const double res = prob.res;
  switch (end) {
    case numerics::NewtonEnd::failed_evaluation:
      sum.status = SolveStatus::diverged;
      sum.message = "diverged: the integration gave non-finite values";
      return;
    case numerics::NewtonEnd::converged:
      sum.status = SolveStatus::converged;
      sum.message = fmt("converged: max |r|/scale = %.3g <= %.3g after %d iterations", res,
                        opt.tolerance, sum.iterations);
      return;
    case numerics::NewtonEnd::max_iterations:
      sum.status = SolveStatus::max_iterations;
      sum.message = fmt("no convergence: max |r|/scale = %.3g > %.3g after %d iterations", res,
                        opt.tolerance, sum.iterations);
      return;
    case numerics::NewtonEnd::singular:
      sum.status = SolveStatus::diverged;
      sum.message = "diverged: singular shooting Jacobian";
      return;
    case numerics::NewtonEnd::no_decrease:
      sum.status = SolveStatus::diverged;
      sum.message = fmt("diverged: no step reduces the residual (max |r|/scale = %.3g, "
                        "tolerance %.3g) after %d iterations", res, opt.tolerance, sum.iterations);
      return;
  }
}

LumpedRodLoads scaled(const LumpedRodLoads& L, double a) {
  LumpedRodLoads s;
  s.tip_force = a * L.tip_force;
  s.tip_moment = a * L.tip_moment;
  s.end_force = a * L.end_force;
  s.end_moment = a * L.end_moment;
  s.distributed_force = a * L.distributed_force;
  s.distributed_moment = a * L.distributed_moment;
  s.tip_moment_body = a * L.tip_moment_body;
  return s;
}

}  // namespace

LumpedRodSolution solve_lumped_rod(const LumpedRod& rod, const Eigen::Matrix3d& R0,
                                   const LumpedRodLoads& loads, const LumpedRodOptions& opt,
                                   const Vector6d* guess) {
  LumpedRodSolution sol;
  sol.base_rotation = R0;
  sol.loads = loads;
  SolveSummary& sum = sol.summary;
  std::string err;
  if (!opt.IsValid(&err)) {
    sum.status = SolveStatus::invalid_input;
    sum.message = "invalid options: " + err;
    return sol;
  }
  if (!(rod.length > 0) || !(rod.K_B.minCoeff() > 0) || !(rod.K_E.minCoeff() > 0) ||
      !(rod.end_effector_length >= 0) || !guess_finite(guess)) {
    sum.status = SolveStatus::invalid_input;
    sum.message = "invalid input: the rod needs L > 0, K_B > 0, K_E > 0, L_ee >= 0 (and a finite guess)";
    return sol;
  }
  // Scales: forces by B/L^2, moments by B/L (as the VCM's, fk.hpp).
  const double B = rod.K_B.x(), L = rod.length;
  Vector6d scale;
  scale << B / (L * L), B / (L * L), B / (L * L), B / L, B / L, B / L;
  if (guess) {
    sol.x = *guess;
  } else {
    // The rigid straight rod's base wrench: every load moved to the base.
    const Eigen::Vector3d e3 = R0.col(2);
    const double Lt = L + rod.end_effector_length;
    const Eigen::Vector3d F = loads.tip_force + loads.end_force + loads.distributed_force * L;
    const Eigen::Vector3d M = loads.tip_moment + loads.end_moment + loads.distributed_moment * L +
                              (e3 * Lt).cross(loads.tip_force) + (e3 * L).cross(loads.end_force) +
                              (e3 * (0.5 * L * L)).cross(loads.distributed_force);
    sol.x << F, M;
  }
  lumped_newton(rod, R0, loads, opt, scale, &sol);
  if (sum.ok()) return sol;
  // Load continuation from the unloaded straight rod (x = 0 solves it exactly), in S
  // equal steps, each warm-started from the last.
  for (int S : {4, 16, 64}) {
    sol.x.setZero();
    bool ok = true;
    for (int k = 1; k <= S && ok; ++k) {
      sum.status = SolveStatus::invalid_input;
      lumped_newton(rod, R0, scaled(loads, double(k) / S), opt, scale, &sol);
      ok = sum.ok();
    }
    if (ok) {
      sum.message += " (load continuation in " + std::to_string(S) + " steps)";
      return sol;
    }
  }
  return sol;
}

bool lumped_rod_compliance(const LumpedRod& rod, const LumpedRodSolution& sol,
                           const StiffnessOptions& so, Compliance* out) {
  out->ok = false;
  out->C.setConstant(NAN);
  out->K.setConstant(NAN);
  out->directional.setConstant(NAN);
  out->ring_compliance.clear();
  std::string err;
  if (!so.IsValid(&err)) {
    out->message = "invalid options: " + err;
    return false;
  }
  if (!sol.summary.ok()) {
    out->message = std::string("no compliance: the lumped-rod solve did not converge (") +
                   to_string(sol.summary.status) + ")";
    return false;
  }
  const double B = rod.K_B.x(), L = rod.length;
  Vector6d scale;
  scale << B / (L * L), B / (L * L), B / (L * L), B / L, B / L, B / L;
  // Scaled J_s = diag(1/scale) J diag(scale) (the unknowns are wrenches too).
  const Matrix6d Js = scale.cwiseInverse().asDiagonal() * sol.jacobian * scale.asDiagonal();
  const Eigen::PartialPivLU<Matrix6d> lu(Js);
  const double det = lu.determinant();
  const int det_sign = det > 0 ? 1 : (det < 0 ? -1 : 0);
  const Eigen::Vector3d lever = sol.tip.R.col(2) * rod.end_effector_length;
  Matrix6d Jw = Matrix6d::Zero();  // dr/d[F_tip; M_tip] at fixed x
  Jw.block<3, 3>(0, 0) = -Eigen::Matrix3d::Identity();
  Jw.block<3, 3>(3, 0) = -hat(lever);
  Jw.block<3, 3>(3, 3) = -Eigen::Matrix3d::Identity();
  const Matrix6d dxdw =
      -(scale.asDiagonal() * lu.solve(scale.cwiseInverse().asDiagonal() * Jw)).eval();
  if (det_sign == 0 || !dxdw.allFinite()) {
    out->message = "singular shooting Jacobian: the equilibrium is critical";
    return false;
  }
  out->C = sol.dtip_dx * dxdw;
  const LumpedRodLoads& ld = sol.loads;
  const bool conservative = ld.tip_moment.squaredNorm() == 0 && ld.end_moment.squaredNorm() == 0 &&
                            ld.distributed_moment.squaredNorm() == 0 &&
                            ld.tip_moment_body.squaredNorm() == 0;
  analyze_compliance(B, L + rod.end_effector_length, conservative, det_sign, +1, so, out);
  out->ok = out->C.allFinite();
  out->message = out->ok ? "ok" : "non-finite compliance";
  return out->ok;
}

CoupleMatch match_tip_orientation(const LumpedRod& rod, const Eigen::Matrix3d& R0,
                                  const Eigen::Matrix3d& R_target, const LumpedRodLoads& preload,
                                  const LumpedRodOptions& opt) {
  CoupleMatch cm;
  // Closed form for a pure bend: a constant couple along a body axis keeps R^T M
  // constant, so u = K_B^{-1} R0^T M is constant and the rod is a circular arc turning
  // by log(R_target R0^T) over L.
  const Eigen::Vector3d omega = rotation_log(R_target * R0.transpose());
  cm.couple = R0 * rod.K_B.asDiagonal() * (R0.transpose() * omega) / rod.length;
  LumpedRodLoads loads = preload;
  StiffnessOptions so;
  Compliance c;
  const Vector6d* guess = nullptr;
  Vector6d x;
  for (;;) {
    loads.tip_moment = preload.tip_moment + cm.couple;
    cm.solution = solve_lumped_rod(rod, R0, loads, opt, guess);
    if (!cm.solution.summary.ok()) {
      cm.message = "the lumped-rod solve failed: " + cm.solution.summary.message;
      return cm;
    }
    const Eigen::Vector3d e = rotation_log(cm.solution.tip.R * R_target.transpose());
    cm.orientation_error = e.norm();
    if (cm.orientation_error <= opt.orientation_tolerance) break;
    if (cm.iterations >= opt.max_couple_iterations) {
      cm.message = fmt("the tip couple did not converge: orientation error %.3g rad > %.3g after "
                       "%d iterations", cm.orientation_error, opt.orientation_tolerance,
                       cm.iterations);
      return cm;
    }
    if (!lumped_rod_compliance(rod, cm.solution, so, &c)) {
      cm.message = "couple matching: " + c.message;
      return cm;
    }
    // d theta_tip = C_thetaM dM; e is the rotation from the target to the tip.
    const Eigen::Matrix3d CthM = c.C.block<3, 3>(3, 3);
    const Eigen::Vector3d dM = -CthM.partialPivLu().solve(e);
    if (!dM.allFinite()) {
      cm.message = "couple matching: singular rotation compliance";
      return cm;
    }
    cm.couple += dM;
    x = cm.solution.x;
    x.tail<3>() += dM;  // the base moment changes by the couple to first order
    guess = &x;
    ++cm.iterations;
  }
  cm.ok = true;
  cm.message = "matched: orientation error " + std::to_string(cm.orientation_error) + " rad after " +
               std::to_string(cm.iterations) + " couple iteration(s)";
  return cm;
}

LumpedComparison compare_with_lumped_rod(const Robot& robot, const FkSolution& vc,
                                         const LumpedRodOptions& opt, const StiffnessOptions& so) {
  LumpedComparison out;
  if (robot.num_segments() != 1) {
    out.message = "the lumped-rod comparison needs a one-segment robot (this one has " +
                  std::to_string(robot.num_segments()) + " segments)";
    return out;
  }
  if (!vc.summary.ok()) {
    out.message = "the VCM solve did not converge";
    return out;
  }
  const ResolvedConditions& rc = vc.conditions;
  if (rc.feed != 0) {
    out.message = "the lumped rod is clamped at the base ring: the feed must be 0 (it is " +
                  std::to_string(rc.feed) + " m)";
    return out;
  }
  out.rod = lumped_rod_of_segment(robot, 0);
  const Eigen::Matrix3d R0 = rot_z_angle_axis(rc.base_rotation);
  LumpedRodLoads pre;
  pre.tip_force = rc.tip_force;
  pre.tip_moment = rc.tip_moment;
  if (!rc.ring_force.empty()) pre.end_force = rc.ring_force[0];
  if (!rc.ring_moment.empty()) pre.end_moment = rc.ring_moment[0];
  pre.distributed_force = rc.f_e;
  pre.distributed_moment = rc.l_e;
  out.match = match_tip_orientation(out.rod, R0, vc.tip.R, pre, opt);
  if (!out.match.ok) {
    out.message = out.match.message;
    return out;
  }
  if (opt.follower_couple) {
    // The same equilibrium with the couple carried by the tip frame: R(L) M_b = M_a.
    LumpedRodLoads f = out.match.solution.loads;
    f.tip_moment -= out.match.couple;
    f.tip_moment_body = out.match.solution.tip.R.transpose() * out.match.couple;
    out.match.solution = solve_lumped_rod(out.rod, R0, f, opt, &out.match.solution.x);
    if (!out.match.solution.summary.ok()) {
      out.message = "follower couple: " + out.match.solution.summary.message;
      return out;
    }
  }
  if (!lumped_rod_compliance(out.rod, out.match.solution, so, &out.compliance)) {
    out.message = out.compliance.message;
    return out;
  }
  out.ok = true;
  out.message = "ok";
  return out;
}

}  // namespace vcmap
