// Internal to core/ik.cpp and core/cc_ik.cpp: a small dense Levenberg-Marquardt driver
// shared by the VC (tip-to-base and damped least squares) and CC inverse kinematics,
// and SO(3) helpers.
#pragma once

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "core/robot.hpp"
#include "core/so3.hpp"
#include "core/vcm.hpp"

namespace vcmap::detail {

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

}  // namespace vcmap::detail
