// The nonlinear-equation drivers of core: one per algorithm, each over a small problem
// concept documented at the driver. Dense Eigen linear algebra; the problems own the
// residual, the Jacobian, the scaling, the counters and the messages; the drivers own the
// iteration. The FK, both VC IK methods, the CC IK, the lumped rod and the disk model
// iterate through these three:
//
//  * levenberg_marquardt: Levenberg-Marquardt with Nielsen's damping update (or plain
//    Newton). Policies (LmSettings): damping relative to max diag(J^T J) or absolute,
//    Marquardt's diagonal floor, acceptance threshold on the gain ratio, step cap, bounds
//    (projection), stall test, vanished-step test, and when the Jacobian is renewed: lazily
//    at the next iteration, or eagerly after each accepted step with a Broyden update as
//    fallback (so that the last accepted point carries a Jacobian for the next solve of a
//    chain). Used by the FK (absolute damping 1e-9, floor 1e-12, acceptance rho > 0, eager),
//    the VC IK (tip-to-base and damped least squares) and the CC IK.
//  * damped_newton: Newton with a line search, either Armijo backtracking on a merit function
//    or Deuflhard's natural monotonicity test (affine covariant, the damping factor
//    predicted from the last one); the Jacobian either with every residual (linearize) or
//    on its own after the convergence test (jacobian), which keeps the accepted trial's
//    residual; optionally abandons a start whose merit falls too slowly. Used by the lumped
//    rod (Armijo, linearize), the CC two-arc chord reduction (Armijo on |r|, a forward-mode
//    AD Jacobian, abandonment) and the disk model (Deuflhard).
//  * broyden_iterate: quasi-Newton steps with good Broyden updates of a given Jacobian,
//    scalar residuals only, ending at the first step without decrease. Used by the warm
//    starts of the FK and of the tip-to-base IK.
//
// The ports of the FK, the disk model and the CC two-arc Newton onto these drivers kept
// every floating-point operation in its order: the outputs are bit-identical to their
// former private loops (tests/newton_test.cpp tests the drivers themselves). Not on a
// driver: the lumped rod's outer iteration on the tip couple (core/reference/lumped_rod.cpp,
// plain Newton steps from the compliance, each one a full inner solve).
#pragma once

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

namespace vcmap::numerics {

/// Sizes up to which the helpers below keep their temporaries on the stack.
inline constexpr int kSmallSize = 16;
/// A vector of at most kSmallSize entries on the stack. Its dynamic size makes Eigen run the
/// same kernels as on a VectorXd (the same matrix-vector product instance), so the results
/// are the same bit for bit.
using SmallVector = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kSmallSize, 1>;

/// *x = A.partialPivLu().solve(b), bit for bit, without a heap allocation when A has at most
/// kSmallSize rows: the LU of a copy of fixed maximum size, whose dynamic sizes make Eigen run
/// the same template instances as for a MatrixXd (partial_lu_impl<double, 0, int, Dynamic>,
/// unblocked up to 16 columns, and triangular_solve_vector), the solve written into *x (which
/// must not be b).
inline void lu_solve(const Eigen::MatrixXd& A, const Eigen::VectorXd& b, Eigen::VectorXd* x) {
  if (A.rows() <= kSmallSize && A.cols() <= kSmallSize) {
    using SmallMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kSmallSize, kSmallSize>;
    const Eigen::PartialPivLU<SmallMatrix> lu(A);
    *x = lu.solve(b);
  } else {
    *x = A.partialPivLu().solve(b);
  }
}

/// A.partialPivLu().solve(b) by lu_solve(): the LU without heap allocations.
inline Eigen::VectorXd lu_solve(const Eigen::MatrixXd& A, const Eigen::VectorXd& b) {
  Eigen::VectorXd x;
  lu_solve(A, b, &x);
  return x;
}

/// Good Broyden update of a Jacobian B after the step dz changed the residual by y:
/// B += (y - B dz) dz^T / dd. Up to kSmallSize unknowns without heap temporaries: c = B dz by
/// the same matrix-vector product, c = y - c, and each entry B_ij + (dz_j c_i) / dd, as
/// Eigen's outer product computes it.
inline void broyden_update(Eigen::MatrixXd* B, const Eigen::VectorXd& dz, const Eigen::VectorXd& y) {
  const double dd = dz.squaredNorm();
  if (!(dd > 0)) return;
  if (B->rows() > kSmallSize) {
    *B += (y - *B * dz) * dz.transpose() / dd;
    return;
  }
  SmallVector c(B->rows());
  c.noalias() = *B * dz;
  c = y - c;
  for (Eigen::Index j = 0; j < B->cols(); ++j) {
    for (Eigen::Index i = 0; i < B->rows(); ++i) (*B)(i, j) += (dz[j] * c[i]) / dd;
  }
}

/// broyden_update(B, dz, rt - r), without the heap temporary of rt - r (up to kSmallSize).
inline void broyden_update(Eigen::MatrixXd* B, const Eigen::VectorXd& dz, const Eigen::VectorXd& rt,
                           const Eigen::VectorXd& r) {
  if (B->rows() > kSmallSize) {
    broyden_update(B, dz, rt - r);
    return;
  }
  const double dd = dz.squaredNorm();
  if (!(dd > 0)) return;
  SmallVector c(B->rows());
  c.noalias() = *B * dz;
  for (Eigen::Index i = 0; i < c.size(); ++i) c[i] = (rt[i] - r[i]) - c[i];
  for (Eigen::Index j = 0; j < B->cols(); ++j) {
    for (Eigen::Index i = 0; i < B->rows(); ++i) (*B)(i, j) += (dz[j] * c[i]) / dd;
  }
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
  Eigen::VectorXd rt, dz, zt;  // (reused by every step)
  for (int it = 0;; ++it) {
    if (prob.done(*r)) return BroydenEnd::converged;
    if (it >= max_iterations || *total >= max_total) return BroydenEnd::budget;
    ++*total;
    lu_solve(*B, *r, &dz);  // dz = -B^-1 r
    dz = -dz;
    if (!dz.allFinite()) return BroydenEnd::failed;
    zt = *z + dz;
    if constexpr (requires { prob.project(&zt); }) {
      prob.project(&zt);
      dz = zt - *z;
    }
    if (!prob.residual(zt, &rt)) return BroydenEnd::failed;
    if (rt.norm() >= r->norm()) return BroydenEnd::no_decrease;
    if constexpr (requires { prob.on_decrease(it, *r, rt); }) prob.on_decrease(it, *r, rt);
    broyden_update(B, dz, rt, *r);
    z->swap(zt);
    r->swap(rt);
    prob.accept();
  }
}


// ---- Damped Newton with a line search -------------------------------------------------

/// Settings of damped_newton().
struct NewtonSettings {
  int max_iterations = 50;  ///< Newton steps
  /// How a step length t in (0, 1] of the Newton step dx is chosen.
  enum class Damping {
    /// Backtracking t = 1, 1/2, ..., 2^-(max_backtracks - 1) until
    /// merit(r(x + t dx)) < (1 - armijo t) merit(r(x)).
    armijo,
    /// Deuflhard's natural monotonicity test (affine covariant): t starts at min(1, 2 t_last)
    /// and halves down to min_damping until done(r(x + t dx)) or the simplified Newton
    /// correction has |J^-1 r(x + t dx)| <= (1 - t/4) |J^-1 r(x)| (P::monotonicity). For
    /// problems whose residual norm is no merit function (badly scaled equations: a good
    /// Newton step may raise it).
    deuflhard,
  };
  Damping damping = Damping::armijo;
  int max_backtracks = 40;          ///< armijo: trial step lengths
  double armijo = 1e-4;             ///< armijo: sufficient-decrease constant (0: any decrease)
  double min_damping = 1.0 / 1024;  ///< deuflhard: smallest step length tried
  /// If >= 0: after give_up_after steps, end (no_decrease) as soon as merit(r) is above
  /// give_up_ratio times the merit at the start (a start on the way to another branch or
  /// to none; the caller tries the next one).
  int give_up_after = -1;
  double give_up_ratio = 0.1;
};

/// How damped_newton() ended. no_decrease: no step length passed the line search, or the
/// give-up test fired.
enum class NewtonEnd { converged, max_iterations, failed_evaluation, singular, no_decrease };

struct NewtonStats {
  int iterations = 0;      ///< Newton steps
  int linearizations = 0;  ///< successful Jacobian evaluations (linearize() or jacobian())
  int trials = 0;          ///< line-search residual evaluations (successful or not)
};

namespace detail {

template <class P>
void accept_point(P& prob) {
  if constexpr (requires { prob.accept(); }) prob.accept();
}

/// Armijo backtracking from x along dx; on success *xt, *rt are the accepted trial.
template <class P, class V>
bool armijo_search(P& prob, const NewtonSettings& s, const V& x, const V& r, const V& dx, V* xt,
                   V* rt, NewtonStats* st) {
  const double f0 = prob.merit(r);
  double t = 1.0;
  for (int k = 0; k < s.max_backtracks; ++k, t *= 0.5) {
    *xt = x + t * dx;
    ++st->trials;
    if (prob.residual(*xt, rt) && prob.merit(*rt) < (1.0 - s.armijo * t) * f0) return true;
  }
  return false;
}

/// Deuflhard's damping from x along dx; *a is the step length, kept from the last step.
template <class P, class V>
bool deuflhard_search(P& prob, const NewtonSettings& s, const V& x, const V& dx, double* a, V* xt,
                      V* rt, NewtonStats* st) {
  *a = std::min(1.0, 2 * *a);
  for (; *a >= s.min_damping; *a *= 0.5) {
    *xt = x + *a * dx;
    ++st->trials;
    if (!prob.residual(*xt, rt)) continue;  // not finite: shorter
    if (prob.done(*rt) || prob.monotonicity(*rt) <= 1 - *a / 4) return true;
  }
  return false;
}

}  // namespace detail

/// Damped Newton with a line search (NewtonSettings::damping), on a problem P with
///   using Vector = ...;                                  // Eigen vector type of x and r
///   bool done(const Vector& r);                          // convergence test (also of trials
///                                                        // with deuflhard)
///   bool step(const Vector& r, Vector* dx);              // Newton step from P's Jacobian;
///                                                        // false if not finite
///   bool residual(const Vector& x, Vector* r);           // trial point; false if not finite
/// and one of
///   bool linearize(const Vector& x, Vector* r);          // residual and Jacobian at x (P
///                                                        // keeps J), every iteration: an
///                                                        // accepted trial is evaluated again
///   bool jacobian(const Vector& x, const Vector& r);     // Jacobian at the current point x,
///                                                        // whose residual r is known (the
///                                                        // start's or the accepted trial's),
///                                                        // after the convergence test
/// and, as the settings need them,
///   double merit(const Vector& r);                       // armijo, give-up: e.g. |r / scale|^2
///   double monotonicity(const Vector& rt);               // deuflhard: |J^-1 rt| / |J^-1 r|
///                                                        // with the J of the last step()
///                                                        // (a damping whose hook is missing
///                                                        // accepts no step)
///   void accept();                                       // optional: the last residual()
///                                                        // point is current
/// On return x is the last accepted point.
template <class P>
NewtonEnd damped_newton(P& prob, const NewtonSettings& s, typename P::Vector* x, NewtonStats* st) {
  using Vector = typename P::Vector;
  constexpr bool kOwnJacobian = requires(const Vector& v) { prob.jacobian(v, v); };
  constexpr bool kMerit = requires(const Vector& v) { prob.merit(v); };
  constexpr bool kMonotonicity = requires(const Vector& v) { prob.monotonicity(v); };
  Vector r, rt, dx, xt;
  if constexpr (kOwnJacobian) {
    if (!prob.residual(*x, &r)) return NewtonEnd::failed_evaluation;
    detail::accept_point(prob);
  }
  double m0 = 0;   // merit at the start (give-up test)
  double a = 1.0;  // deuflhard: the last step length
  for (int k = 0;; ++k) {  // k: steps taken in this call
    if constexpr (!kOwnJacobian) {
      if (!prob.linearize(*x, &r)) return NewtonEnd::failed_evaluation;
      ++st->linearizations;
    }
    if (prob.done(r)) return NewtonEnd::converged;
    if (st->iterations >= s.max_iterations) return NewtonEnd::max_iterations;
    if constexpr (kMerit) {
      if (s.give_up_after >= 0) {
        const double m = prob.merit(r);
        if (k == 0) m0 = m;
        if (k >= s.give_up_after && m > s.give_up_ratio * m0) return NewtonEnd::no_decrease;
      }
    }
    if constexpr (kOwnJacobian) {
      if (!prob.jacobian(*x, r)) return NewtonEnd::failed_evaluation;
      ++st->linearizations;
    }
    ++st->iterations;
    if (!prob.step(r, &dx)) return NewtonEnd::singular;
    bool accepted = false;  // (a damping whose hook P lacks accepts nothing)
    if (s.damping == NewtonSettings::Damping::armijo) {
      if constexpr (kMerit) accepted = detail::armijo_search(prob, s, *x, r, dx, &xt, &rt, st);
    } else {
      if constexpr (kMonotonicity) accepted = detail::deuflhard_search(prob, s, *x, dx, &a, &xt, &rt, st);
    }
    if (!accepted) return NewtonEnd::no_decrease;
    x->swap(xt);
    if constexpr (kOwnJacobian) r.swap(rt);
    detail::accept_point(prob);
  }
}

// ---- Levenberg-Marquardt ----------------------------------------------------------------

/// Settings of levenberg_marquardt().
struct LmSettings {
  int max_iterations = 50;  ///< steps tried (accepted or not)
  /// true: initial_damping, diagonal_floor and max_damping are multiples of max diag(J^T J)
  /// (with Levenberg's D = I this makes the damping invariant under a scaling of the
  /// residuals; Marquardt's D = diag(J^T J) scales by itself); false: absolute numbers.
  bool relative_damping = true;
  double initial_damping = 1e-6;  ///< lambda_0
  double diagonal_floor = 1e-9;   ///< Marquardt: D_kk = max((J^T J)_kk, diagonal_floor)
  double max_damping = 1e12;      ///< a rejected step that raises lambda above it: stationary
  /// A trial is accepted when it decreases |r| and its gain ratio rho (actual over
  /// predicted decrease of |r|^2) exceeds this.
  double acceptance = 1e-4;
  /// true: D = diag(J^T J) (Marquardt, scale invariant); false: D = I (Levenberg, the
  /// damped least squares step of minimum norm in the scaled unknowns).
  bool marquardt = true;
  double max_step = std::numeric_limits<double>::infinity();  ///< cap on |dz|_inf (scaled)
  bool plain_newton = false;       ///< z -= J^+ r, no damping, no acceptance test
  /// Evaluate trial points with residual and Jacobian at once (AD: an accepted step then
  /// needs no separate Jacobian pass).
  bool trial_with_jacobian = false;
  /// When the Jacobian of a new point is evaluated (without trial_with_jacobian).
  enum class Refresh {
    lazy,   ///< at the start of the next iteration (none if that one ends the solve)
    /// at the start and after each accepted step, if P::needs_jacobian(r) (default
    /// !done(r)). When it is not needed, or fails after a damped step, a good Broyden update
    /// along the step replaces it: the final point carries a Jacobian for the next solve of a
    /// chain (a failure after a plain Newton step ends the solve).
    eager_broyden,
  };
  Refresh refresh = Refresh::lazy;
  /// Stall test: if |r| fell by less than the fraction stall_decrease * stall_window
  /// over the last stall_window iterations, the iteration ends as stationary (a non-zero
  /// minimum approached slowly, e.g. an unreachable target that bends the robot ever
  /// further: at that rate the tolerance would take thousands of iterations). 0: no test.
  double stall_decrease = 1e-3;
  int stall_window = 10;
  /// A step with |dz|_inf <= min_step (1 + |z|_inf) (after projection) ends as stationary.
  /// 0: no test.
  double min_step = 1e-15;
};

enum class LmEnd { converged, stationary, max_iterations, failed };

/// Why levenberg_marquardt() ended, finer than LmEnd (for messages).
enum class LmStop {
  converged,
  budget,          ///< max_iterations (LmEnd::max_iterations)
  start,           ///< the start residual failed (failed)
  start_jacobian,  ///< eager_broyden: the Jacobian at the start failed (failed)
  jacobian,        ///< a Jacobian at an accepted point failed (failed)
  singular,        ///< the step is not finite (plain: failed; damped: stationary)
  trial,           ///< plain Newton: the trial point failed (failed)
  stall,           ///< the stall test (stationary)
  vanished,        ///< the (projected) step vanished (stationary)
  damping,         ///< lambda exceeded max_damping: no step reduces |r| (stationary)
};

struct LmStats {
  int iterations = 0;
  int residuals = 0;   ///< residual-only evaluations
  int jacobians = 0;   ///< residual + Jacobian evaluations
  LmStop stop = LmStop::converged;
  bool secant = false;  ///< J is a Broyden update of the last evaluated Jacobian
};

namespace detail {

/// The LM step (or plain Newton step) dz for J dz ~ -r; false if it is not finite.
/// *lambda < 0 on the first damped step; *scale receives the damping scale.
inline bool lm_step(const LmSettings& s, const Eigen::MatrixXd& J, const Eigen::VectorXd& r,
                    double* lambda, double* scale, Eigen::VectorXd* dz) {
  if (s.plain_newton) {
    *dz = (J.rows() == J.cols()) ? Eigen::VectorXd(-J.partialPivLu().solve(r))
                                 : Eigen::VectorXd(-J.completeOrthogonalDecomposition().solve(r));
    return dz->allFinite();
  }
  const Eigen::MatrixXd JtJ = J.transpose() * J;
  *scale = s.relative_damping ? std::max(JtJ.diagonal().maxCoeff(), 1e-300) : 1.0;
  if (*lambda < 0) *lambda = s.initial_damping * *scale;
  const double dfloor = s.diagonal_floor * *scale;
  Eigen::MatrixXd A = JtJ;
  for (int k = 0; k < A.rows(); ++k) {
    A(k, k) += *lambda * (s.marquardt ? std::max(JtJ(k, k), dfloor) : 1.0);
  }
  *dz = -A.ldlt().solve(J.transpose() * r);
  return dz->allFinite();
}

template <class P>
bool lm_needs_jacobian(P& prob, const Eigen::VectorXd& r) {
  if constexpr (requires { prob.needs_jacobian(r); }) {
    return prob.needs_jacobian(r);
  } else {
    return !prob.done(r);
  }
}

template <class P>
bool lm_jacobian(P& prob, const Eigen::VectorXd& z, Eigen::VectorXd* r, Eigen::MatrixXd* J,
                 LmStats* st) {
  ++st->jacobians;
  if (!prob.jacobian(z, r, J) || !J->allFinite()) return false;
  st->secant = false;
  return true;
}

/// Makes the trial (zt, rt, Jt) the current point; eager_broyden: renews J (dz the step,
/// y the residual change). False if the renewal failed after a plain Newton step.
template <class P>
bool lm_accept(P& prob, const LmSettings& s, const Eigen::VectorXd& zt, const Eigen::VectorXd& rt,
               const Eigen::MatrixXd& Jt, const Eigen::VectorXd& dz, Eigen::VectorXd* z,
               Eigen::VectorXd* r, Eigen::MatrixXd* J, bool* have_j, LmStats* st) {
  const bool eager = s.refresh == LmSettings::Refresh::eager_broyden && !s.trial_with_jacobian;
  Eigen::VectorXd y;
  if (eager && !s.plain_newton) y = rt - *r;
  prob.accept();
  *z = zt;
  *r = rt;
  if (s.trial_with_jacobian) *J = Jt;
  *have_j = s.trial_with_jacobian;
  if (!eager) return true;
  *have_j = true;
  const bool need = lm_needs_jacobian(prob, *r);
  if (need && lm_jacobian(prob, *z, r, J, st)) return true;
  if (s.plain_newton) return !need;  // (J stays that of the last point)
  broyden_update(J, dz, y);
  st->secant = true;
  return true;
}

inline bool lm_stalled(const LmSettings& s, const Eigen::VectorXd& r, std::vector<double>* history) {
  if (s.stall_window <= 0) return false;
  history->push_back(r.norm());
  const std::size_t W = static_cast<std::size_t>(s.stall_window);
  return !s.plain_newton && history->size() > W &&
         history->back() > (1.0 - s.stall_decrease * W) * (*history)[history->size() - 1 - W];
}

inline LmEnd lm_end(LmStats* st, LmStop why, LmEnd end) {
  st->stop = why;
  return end;
}

}  // namespace detail

/// Levenberg-Marquardt with Nielsen's damping update on a problem P with
///   bool residual(const VectorXd& z, VectorXd* r);               // trial point
///   bool jacobian(const VectorXd& z, VectorXd* r, MatrixXd* J);  // residual and Jacobian
///                                                                // (at the current point
///                                                                // r is that point's)
///   bool done(const VectorXd& r);                                // convergence test
///   void accept();                                               // last evaluation is current
///   void project(VectorXd* z);                                   // optional: bounds
///   bool needs_jacobian(const VectorXd& r);                      // optional, eager_broyden
/// jacobian() is called either at a new point (then accept() follows) or at the current
/// point. On entry with have_r, r belongs to z (and P's current point is z); with have_j
/// also J. On return z, r, J hold the last accepted point (J possibly stale, or a secant
/// update: st->secant). `stationary`: no step reduces |r| any more (a local minimum of |r|
/// when r != 0); `failed`: an evaluation or a plain Newton step is not finite. st->stop
/// tells which test ended it.
template <class P>
LmEnd levenberg_marquardt(P& prob, const LmSettings& s, Eigen::VectorXd* z, Eigen::VectorXd* r,
                          Eigen::MatrixXd* J, bool have_r, bool have_j, LmStats* st) {
  using detail::lm_end;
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
    if (!ok || !r->allFinite()) return lm_end(st, LmStop::start, LmEnd::failed);
    prob.accept();
  }
  if (s.refresh == LmSettings::Refresh::eager_broyden && !have_j && detail::lm_needs_jacobian(prob, *r)) {
    if (!detail::lm_jacobian(prob, *z, r, J, st)) return lm_end(st, LmStop::start_jacobian, LmEnd::failed);
    have_j = true;
  }
  double lambda = -1, nu = 2, scale = 1;
  std::vector<double> history;  // |r| at the start of every iteration
  Eigen::VectorXd rt, zt, dz;
  Eigen::MatrixXd Jt;
  while (true) {
    if (prob.done(*r)) return lm_end(st, LmStop::converged, LmEnd::converged);
    if (st->iterations >= s.max_iterations) return lm_end(st, LmStop::budget, LmEnd::max_iterations);
    if (!have_j) {
      if (!detail::lm_jacobian(prob, *z, r, J, st)) return lm_end(st, LmStop::jacobian, LmEnd::failed);
      have_j = true;
    }
    if (detail::lm_stalled(s, *r, &history)) return lm_end(st, LmStop::stall, LmEnd::stationary);
    ++st->iterations;
    if (!detail::lm_step(s, *J, *r, &lambda, &scale, &dz)) {
      return lm_end(st, LmStop::singular, s.plain_newton ? LmEnd::failed : LmEnd::stationary);
    }
    if (std::isfinite(s.max_step)) {
      const double dinf = dz.cwiseAbs().maxCoeff();
      if (dinf > s.max_step) dz *= s.max_step / dinf;
    }
    zt = *z + dz;
    if constexpr (requires { prob.project(&zt); }) {
      prob.project(&zt);
      dz = zt - *z;  // the step taken
    }
    if (s.min_step > 0 && dz.cwiseAbs().maxCoeff() <= s.min_step * (1.0 + z->cwiseAbs().maxCoeff())) {
      return lm_end(st, LmStop::vanished, LmEnd::stationary);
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
      if (!ok) return lm_end(st, LmStop::trial, LmEnd::failed);
      if (!detail::lm_accept(prob, s, zt, rt, Jt, dz, z, r, J, &have_j, st)) {
        return lm_end(st, LmStop::jacobian, LmEnd::failed);
      }
      continue;
    }
    const double f0 = r->squaredNorm();
    const double pred = f0 - (*r + *J * dz).squaredNorm();
    const double ft = ok ? rt.squaredNorm() : std::numeric_limits<double>::infinity();
    const double rho = (f0 - ft) / std::max(pred, 1e-300);
    if (ok && ft < f0 && rho > s.acceptance) {
      detail::lm_accept(prob, s, zt, rt, Jt, dz, z, r, J, &have_j, st);
      lambda *= std::max(1.0 / 3.0, 1.0 - std::pow(2.0 * rho - 1.0, 3));
      nu = 2;
    } else {
      lambda *= nu;
      nu *= 2;
      if (lambda > s.max_damping * scale) return lm_end(st, LmStop::damping, LmEnd::stationary);
    }
  }
}

}  // namespace vcmap::numerics
