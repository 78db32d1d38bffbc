// The nonlinear-equation drivers of core, over small problem concepts (each documented at
// its driver). Dense Eigen linear algebra; the problems own the scaling, the counters and
// the messages.
//
//  * levenberg_marquardt: Levenberg-Marquardt with Nielsen's damping update (or plain
//    Newton), projection onto bounds, stall test. Used by the VC IK (tip-to-base and
//    damped least squares) and the CC IK.
//  * broyden_iterate: quasi-Newton steps with good Broyden updates of a given Jacobian,
//    scalar residuals only, ending at the first step without decrease. Used by the warm
//    starts of the FK and of the tip-to-base IK.
//  * damped_newton: Newton with a backtracking (Armijo) line search on a merit function.
//    Used by the lumped rod.
//
// Not (yet) ported, because their arithmetic or control flow differs from these drivers
// and outputs must stay bit-identical: the FK's own Levenberg-Marquardt (core/solvers/fk.cpp:
// absolute initial damping 1e-9, floor 1e-12 on diag(J^T J), acceptance at rho > 0, a
// fresh Jacobian or a Broyden update after each accepted step), the disk model's
// Deuflhard-damped Newton (core/reference/disk_model.cpp) and the CC two-arc Newton
// (core/solvers/cc_ik.cpp: central-difference Jacobian, step cap, start abandonment).
#pragma once

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

namespace vcmap::numerics {

/// Good Broyden update of a Jacobian B after the step dz changed the residual by y.
inline void broyden_update(Eigen::MatrixXd* B, const Eigen::VectorXd& dz, const Eigen::VectorXd& y) {
  const double dd = dz.squaredNorm();
  if (dd > 0) *B += (y - *B * dz) * dz.transpose() / dd;
}

/// How broyden_iterate() ended.
enum class BroydenEnd {
  converged,    ///< done(r) at the current point
  budget,       ///< max_iterations steps taken, or *total reached max_total
  failed,       ///< a non-finite step or a failed residual evaluation
  no_decrease,  ///< |r(z + dz)|_2 >= |r(z)|_2: leave it to a damped method
};

/// Quasi-Newton steps z += dz, dz = -B^{-1} r (partial-pivot LU), each accepted only if it
/// decreases |r|_2, with a good Broyden update of B after each, on a problem P with
///   bool done(const VectorXd& r);                      // convergence test
///   bool residual(const VectorXd& z, VectorXd* r);     // trial point
///   void accept();                                     // the last trial is current
///   void project(VectorXd* z);                         // optional: bounds; then dz = z_t - z
///   void on_decrease(int it, const VectorXd& r, const VectorXd& rt);  // optional, before the update
/// r belongs to z on entry. *total counts the steps (also those of other stages) and is
/// compared with max_total before each step.
template <class P>
BroydenEnd broyden_iterate(P& prob, int max_iterations, int max_total, int* total,
                           Eigen::VectorXd* z, Eigen::VectorXd* r, Eigen::MatrixXd* B) {
  Eigen::VectorXd rt;
  for (int it = 0;; ++it) {
    if (prob.done(*r)) return BroydenEnd::converged;
    if (it >= max_iterations || *total >= max_total) return BroydenEnd::budget;
    ++*total;
    Eigen::VectorXd dz = -B->partialPivLu().solve(*r);
    if (!dz.allFinite()) return BroydenEnd::failed;
    Eigen::VectorXd zt = *z + dz;
    if constexpr (requires { prob.project(&zt); }) {
      prob.project(&zt);
      dz = zt - *z;
    }
    if (!prob.residual(zt, &rt)) return BroydenEnd::failed;
    if (rt.norm() >= r->norm()) return BroydenEnd::no_decrease;
    if constexpr (requires { prob.on_decrease(it, *r, rt); }) prob.on_decrease(it, *r, rt);
    broyden_update(B, dz, rt - *r);
    *z = zt;
    *r = rt;
    prob.accept();
  }
}

/// Settings of damped_newton().
struct NewtonSettings {
  int max_iterations = 50;  ///< Newton steps
  int max_backtracks = 40;  ///< trial step lengths 1, 1/2, ..., 2^-(max_backtracks - 1)
  double armijo = 1e-4;     ///< accept t when merit(r(x + t dx)) < (1 - armijo t) merit(r(x))
};

/// How damped_newton() ended.
enum class NewtonEnd { converged, max_iterations, failed_evaluation, singular, no_decrease };

struct NewtonStats {
  int iterations = 0;   ///< Newton steps
  int linearizations = 0;  ///< successful residual + Jacobian evaluations
  int trials = 0;       ///< line-search residual evaluations (successful or not)
};

/// Damped Newton with a backtracking line search, on a problem P with
///   using Vector = ...;                                  // Eigen vector type of x and r
///   bool linearize(const Vector& x, Vector* r);          // residual and Jacobian at x (P keeps J)
///   bool done(const Vector& r);                          // convergence test at a linearization
///   bool step(const Vector& r, Vector* dx);              // Newton step from the kept J; false if not finite
///   bool residual(const Vector& x, Vector* r);           // trial point
///   double merit(const Vector& r);                       // line-search merit, e.g. |r / scale|^2
/// Every iteration linearizes at x (so an accepted trial's residual is evaluated again,
/// with the Jacobian). On return x is the last accepted point.
template <class P>
NewtonEnd damped_newton(P& prob, const NewtonSettings& s, typename P::Vector* x, NewtonStats* st) {
  using Vector = typename P::Vector;
  Vector r, rt, dx;
  for (;;) {
    if (!prob.linearize(*x, &r)) return NewtonEnd::failed_evaluation;
    ++st->linearizations;
    if (prob.done(r)) return NewtonEnd::converged;
    if (st->iterations >= s.max_iterations) return NewtonEnd::max_iterations;
    ++st->iterations;
    if (!prob.step(r, &dx)) return NewtonEnd::singular;
    const double f0 = prob.merit(r);
    double t = 1.0;
    bool accepted = false;
    for (int k = 0; k < s.max_backtracks; ++k, t *= 0.5) {
      const Vector xt = *x + t * dx;
      ++st->trials;
      if (prob.residual(xt, &rt) && prob.merit(rt) < (1.0 - s.armijo * t) * f0) {
        *x = xt;
        accepted = true;
        break;
      }
    }
    if (!accepted) return NewtonEnd::no_decrease;
  }
}

/// Settings of levenberg_marquardt().
struct LmSettings {
  int max_iterations = 50;        ///< steps tried (accepted or not)
  double initial_damping = 1e-6;  ///< lambda_0 relative to max diag(J^T J)
  /// true: D = diag(J^T J) (Marquardt, scale invariant); false: D = I (Levenberg, the
  /// damped least squares step of minimum norm in the scaled unknowns).
  bool marquardt = true;
  double max_step = std::numeric_limits<double>::infinity();  ///< cap on |dz|_inf (scaled)
  bool plain_newton = false;       ///< z -= J^+ r, no damping, no acceptance test
  /// Evaluate trial points with residual and Jacobian at once (AD: an accepted step then
  /// needs no separate Jacobian pass).
  bool trial_with_jacobian = false;
  /// Stall test: if |r| fell by less than the fraction stall_decrease * stall_window
  /// over the last stall_window iterations, the iteration ends as stationary (a non-zero
  /// minimum approached slowly, e.g. an unreachable target that bends the robot ever
  /// further: at that rate the tolerance would take thousands of iterations).
  double stall_decrease = 1e-3;
  int stall_window = 10;
};

enum class LmEnd { converged, stationary, max_iterations, failed };

struct LmStats {
  int iterations = 0;
  int residuals = 0;   ///< residual-only evaluations
  int jacobians = 0;   ///< residual + Jacobian evaluations
};

/// Levenberg-Marquardt with Nielsen's damping update on a problem P with
///   bool residual(const VectorXd& z, VectorXd* r);               // trial point
///   bool jacobian(const VectorXd& z, VectorXd* r, MatrixXd* J);  // residual and Jacobian
///   bool done(const VectorXd& r);                                // convergence test
///   void project(VectorXd* z);                                   // bounds
///   void accept();                                               // last evaluation is current
/// jacobian() is called either at a new point (then accept() follows) or at the current
/// point. On entry with have_r, r belongs to z (and P's current point is z); with have_j
/// also J. On return z, r, J hold the last accepted point (J possibly stale).
/// `stationary`: no step reduces |r| any more (a local minimum of |r| when r != 0);
/// `failed`: the start point or a plain Newton step is not finite.
template <class P>
LmEnd levenberg_marquardt(P& prob, const LmSettings& s, Eigen::VectorXd* z, Eigen::VectorXd* r,
                          Eigen::MatrixXd* J, bool have_r, bool have_j, LmStats* st) {
  if (!have_r) {
    bool ok;
    if (s.trial_with_jacobian) {
      ++st->jacobians;
      ok = prob.jacobian(*z, r, J) && J->allFinite();
      have_j = true;
    } else {
      ++st->residuals;
      ok = prob.residual(*z, r);
      have_j = false;
    }
    if (!ok || !r->allFinite()) return LmEnd::failed;
    prob.accept();
  }
  const int N = static_cast<int>(z->size());
  double lambda = -1, nu = 2;
  std::vector<double> history;  // |r| at the start of every iteration
  Eigen::VectorXd rt, zt, dz;
  Eigen::MatrixXd Jt;
  while (true) {
    if (prob.done(*r)) return LmEnd::converged;
    if (st->iterations >= s.max_iterations) return LmEnd::max_iterations;
    if (!have_j) {
      ++st->jacobians;
      if (!prob.jacobian(*z, r, J) || !J->allFinite()) return LmEnd::failed;
      have_j = true;
    }
    history.push_back(r->norm());
    const std::size_t W = static_cast<std::size_t>(std::max(s.stall_window, 1));
    if (!s.plain_newton && history.size() > W &&
        history.back() > (1.0 - s.stall_decrease * W) * history[history.size() - 1 - W]) {
      return LmEnd::stationary;
    }
    ++st->iterations;
    const Eigen::MatrixXd JtJ = J->transpose() * *J;
    const double dmax = std::max(JtJ.diagonal().maxCoeff(), 1e-300);
    if (s.plain_newton) {
      dz = (J->rows() == J->cols()) ? Eigen::VectorXd(-J->partialPivLu().solve(*r))
                                    : Eigen::VectorXd(-J->completeOrthogonalDecomposition().solve(*r));
      if (!dz.allFinite()) return LmEnd::failed;
    } else {
      if (lambda < 0) lambda = s.initial_damping * dmax;
      Eigen::MatrixXd A = JtJ;
      for (int k = 0; k < N; ++k) {
        A(k, k) += lambda * (s.marquardt ? std::max(JtJ(k, k), 1e-9 * dmax) : 1.0);
      }
      dz = -A.ldlt().solve(J->transpose() * *r);
      if (!dz.allFinite()) return LmEnd::stationary;
    }
    const double dinf = dz.cwiseAbs().maxCoeff();
    if (dinf > s.max_step) dz *= s.max_step / dinf;
    zt = *z + dz;
    prob.project(&zt);
    dz = zt - *z;
    if (dz.cwiseAbs().maxCoeff() <= 1e-15 * (1.0 + z->cwiseAbs().maxCoeff())) {
      return LmEnd::stationary;  // the (projected) step vanished
    }
    bool ok;
    if (s.trial_with_jacobian) {
      ++st->jacobians;
      ok = prob.jacobian(zt, &rt, &Jt) && rt.allFinite() && Jt.allFinite();
    } else {
      ++st->residuals;
      ok = prob.residual(zt, &rt) && rt.allFinite();
    }
    if (s.plain_newton) {
      if (!ok) return LmEnd::failed;
      prob.accept();
      *z = zt;
      *r = rt;
      if (s.trial_with_jacobian) *J = Jt;
      have_j = s.trial_with_jacobian;
      continue;
    }
    const double f0 = r->squaredNorm();
    const double pred = f0 - (*r + *J * dz).squaredNorm();
    const double ft = ok ? rt.squaredNorm() : std::numeric_limits<double>::infinity();
    const double rho = (f0 - ft) / std::max(pred, 1e-300);
    if (ok && ft < f0 && rho > 1e-4) {
      prob.accept();
      *z = zt;
      *r = rt;
      if (s.trial_with_jacobian) *J = Jt;
      have_j = s.trial_with_jacobian;
      lambda *= std::max(1.0 / 3.0, 1.0 - std::pow(2.0 * rho - 1.0, 3));
      nu = 2;
    } else {
      lambda *= nu;
      nu *= 2;
      if (lambda > 1e12 * dmax) return LmEnd::stationary;
    }
  }
}

}  // namespace vcmap::numerics
