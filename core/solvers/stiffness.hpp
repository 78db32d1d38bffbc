// Tip compliance, stiffness and elastic stability of a converged VCM equilibrium
// (docs/model.md §9; the paper's Fig. 7).
//
// With the actuation, feed and base rotation held fixed, the FK residual r(x, w) = 0
// (docs/model.md §6-§7) defines the unknowns x = [n(0), m(0), mu_1..mu_n] as a function of the
// end-effector tip load w = [F; M] (world frame). By the implicit function theorem
//
//     dx/dw = -J_x^{-1} J_w,      C = d[p_tip; theta_tip]/dw = (d tip/dx) dx/dw,
//
// where J_x = dr/dx is the EXACT Jacobian of the discrete shooting map (forward-mode AD
// at the solve's own step count, not the solver's coarse or Broyden one), d tip/dx comes
// from the same dual integration, and J_w is analytic: the tip load enters only the tip
// residuals, r_n = n- - F_n, r_m = m- - M_n + R sum r x f with F_n += F, M_n += lever x F + M,
// lever = R_n e3 L_ee (docs/model.md §6). At fixed x the lever is fixed, so
//
//     dr_n/dF = -I,  dr_m/dF = -hat(lever),  dr_m/dM = -I,  dr_q/dw = 0.
//
// One dual integration and one N x N LU solve with 6 right-hand sides: no extra BVP solve.
// `dtheta` is the world-frame small rotation (dR = hat(dtheta) R), so C is in SI:
// [m/N, m/(N m); rad/N, rad/(N m)].
//
// Stability (README "Elastic stability"): for a conservative preload the equilibrium is a
// critical point of the potential energy V (bending, shear and rod-stretch energy minus
// the work of dead forces). It is stable iff the second variation H of V is positive
// definite. Splitting variations into those that keep the tip fixed (H_DD) and the tip
// pose itself, Haynsworth's inertia additivity gives In(H) = In(H_DD) + In(K_r), where
// K_r = C_r^{-1} is the tip stiffness restricted to the directions the tip can move in
// (the range of C; e.g. a straight VCM segment cannot move along its axis). We report
//  * the smallest eigenvalue of the dimensionless restricted tip stiffness (sign-exact by
//    Sylvester's law of inertia): it crosses zero where the equilibrium stops being a
//    minimum in a tip-observable mode, and counts symmetric (double) buckling modes too;
//  * the sign of det J_x relative to its sign at the unloaded robot (always stable): a
//    sign flip means an odd number of negative eigenvalues of H (J_x and H are singular
//    together: both mean a non-trivial solution of the linearised BVP), the shooting-
//    Jacobian test of Till and Rucker (IEEE T-RO 33(3), 2017) along a chain.
// stable = (smallest eigenvalue > 0) && (det sign agrees). Along a continuous path from a
// stable state this is exact up to non-generic coincidences; see the README for the
// derivation and its limits. A preloaded tip or ring couple, or a distributed moment, is
// not conservative (a world-fixed moment does no path-independent work): C is then not
// symmetric, the energy argument does not apply, and the flag is a static test only.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include "core/model/conditions.hpp"
#include "core/solvers/fk.hpp"
#include "core/model/robot.hpp"
#include "core/numerics/so3.hpp"  // rotation_log

namespace vcmap {

using Matrix6d = Eigen::Matrix<double, 6, 6>;
using Vector6d = Eigen::Matrix<double, 6, 1>;

/// Options of the compliance evaluation. IsValid names a bad field and its value.
struct StiffnessOptions {
  /// Rings (1..n, base to tip) whose transfer compliance d[p_i; theta_i]/d[F_tip; M_tip]
  /// is wanted (how ring i moves per unit end-effector load). Empty = none (cheapest).
  std::vector<int> rings;
  /// Relative threshold: an eigenvalue of the dimensionless sym(C) with
  /// |lambda| <= rigid_tolerance * max |lambda| is a rigid direction (infinite stiffness),
  /// and a diagonal C_aa with |C_aa| <= rigid_tolerance * max |lambda| gives k_a = inf.
  double rigid_tolerance = 1e-10;

  bool IsValid(std::string* error) const;
};

/// Elastic-stability verdict at one equilibrium (see the header comment).
struct Stability {
  bool stable = false;
  /// True if the preload is a pure force field (tip, ring and distributed forces only):
  /// then C is symmetric and the energy criterion applies.
  bool conservative = true;
  /// Smallest eigenvalue of the dimensionless tip stiffness restricted to the compliant
  /// directions, (B/l) S C S with S = diag(1/l, 1/l, 1/l, 1, 1, 1), B = N_1 EI, l the
  /// total length; eigenvalues of sym(C~)^-1 [-]. > 0 for a stable equilibrium.
  double min_stiffness_eigenvalue = 0;
  int rigid_directions = 0;      ///< directions excluded as rigid (C~ eigenvalue ~ 0)
  int jacobian_det_sign = 0;     ///< sign of det(dr/dx) at the equilibrium
  int reference_det_sign = 0;    ///< sign of det(dr/dx) at the unloaded straight robot
  std::string message;           ///< e.g. "stable: min eigenvalue of K~ = 1.2e-2 > 0, ..."
};

/// Compliance and stiffness at one equilibrium (VCM or lumped rod).
struct Compliance {
  bool ok = false;            ///< false: not evaluated (see message); fields are NaN
  std::string message;
  /// C = d[p_tip; theta_tip] / d[F_tip; M_tip], world frame, SI (6x6).
  Matrix6d C = Matrix6d::Constant(NAN);
  /// K = C^{-1} if C is invertible (no rigid direction); else all NaN.
  Matrix6d K = Matrix6d::Constant(NAN);
  bool stiffness_exists = false;
  /// k_a = 1 / C_aa, a = x, y, z [N/m]; +inf where C_aa = 0 (a rigid direction).
  Eigen::Vector3d directional = Eigen::Vector3d::Constant(NAN);
  /// ||C~ - C~^T||_F / ||C~||_F of the dimensionless C~: O(h^4) for a conservative
  /// preload (RK4 is not a variational integrator), O(|M|) with a preloaded couple.
  double asymmetry = NAN;
  Stability stability;
  /// Per StiffnessOptions::rings entry: d[p_i; theta_i] / d[F_tip; M_tip] (6x6, SI).
  std::vector<Matrix6d> ring_compliance;
};

/// Per-thread buffers for compliance evaluations (dual states, Jacobians, LU), built
/// once from the robot; reuse it for every grid point of a worker.
class StiffnessWorkspace {
 public:
  explicit StiffnessWorkspace(const Robot& robot);
  ~StiffnessWorkspace();
  StiffnessWorkspace(StiffnessWorkspace&&) noexcept;
  StiffnessWorkspace& operator=(StiffnessWorkspace&&) noexcept;
  int num_unknowns() const { return static_cast<int>(xscale.size()); }

  Eigen::VectorXd xscale, rscale;  ///< shooting scales (fk.hpp shooting_scales)
  Eigen::MatrixXd J;               ///< dr/dx (SI) at the last evaluation, N x N
  Eigen::MatrixXd dtip_dx;         ///< d[p_tip; theta_tip]/dx, 6 x N
  std::vector<Eigen::MatrixXd> dring_dx;  ///< d[p_i; theta_i]/dx per ring, 6 x N
  Eigen::VectorXd residual;        ///< r(x) (SI) at the last evaluation
  Pose tip;                        ///< tip pose at the last evaluation
  std::vector<Pose> rings;         ///< ring poses at the last evaluation
  /// Sign of det(dr/dx) at the unloaded straight robot, per integrator and step count
  /// (computed on first use; 0 = not yet).
  int reference_det_sign = 0;
  Integrator reference_integrator = Integrator::rk4;
  int reference_steps = 0;

  struct Impl;                     ///< dual-number buffers (stiffness.cpp)
  std::unique_ptr<Impl> impl;
};

/// One dual integration at x: fills ws.residual, ws.J (exact dr/dx for the scheme of
/// `opt`), ws.dtip_dx, ws.tip and, if `with_rings`, ws.dring_dx / ws.rings (ring poses
/// read from the dual state). Returns false on non-finite values.
bool shooting_derivatives(const Robot& robot, StiffnessWorkspace& ws, const ResolvedConditions& rc,
                          const FkOptions& opt, const Eigen::VectorXd& x, bool with_rings);

/// Tip compliance at the equilibrium x of `rc` (x must solve the FK BVP for `opt`'s
/// integrator and step count, e.g. FkSolution::x of a converged solve with the same
/// options). Writes `out` (reusing its storage); returns out->ok.
bool vcm_compliance(const Robot& robot, StiffnessWorkspace& ws, const ResolvedConditions& rc,
                    const Eigen::VectorXd& x, const FkOptions& opt, const StiffnessOptions& so,
                    Compliance* out);

/// Same from a solution of solve_fk; not ok if the solve did not converge.
bool vcm_compliance(const Robot& robot, StiffnessWorkspace& ws, const FkSolution& sol,
                    const FkOptions& opt, const StiffnessOptions& so, Compliance* out);

/// True if every preload of `rc` is a force (no tip, ring or distributed moment).
bool conservative_preload(const ResolvedConditions& rc);

/// Fills everything in `out` that follows from the compliance `out->C`: K, k_a,
/// asymmetry and the stability verdict. `bending` [N m^2] and `length` [m] make C
/// dimensionless; `det_sign`/`reference_det_sign` are the shooting-Jacobian signs.
/// Shared by the VCM and the lumped rod.
void analyze_compliance(double bending, double length, bool conservative, int det_sign,
                        int reference_det_sign, const StiffnessOptions& so, Compliance* out);

/// Compliance by central finite differences of full FK solves (2 x 6 solves, warm-started
/// from `sol`), for checks and the benchmark. `rel_step` scales the load steps by
/// B/l^2 (force) and B/l (moment). Returns false if a solve fails.
bool vcm_compliance_fd(const Robot& robot, Workspace& ws, const FkSolution& sol,
                       const FkOptions& opt, double rel_step, Matrix6d* C);

}  // namespace vcmap
