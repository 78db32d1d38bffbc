// Inverse kinematics of the VCM (docs/model.md §7). The paper's path-following test is in
// core/paper/paper_path.hpp.
//
// Two solvers share one interface:
//
//  * tip_to_base (the paper's formulation; n = 2, full pose target, feed and base
//    rotation free): integrate from the target back to the base with the same templated
//    rhs()/step() as the FK. Unknowns z = [mu_1, mu_2, l] (5), residuals at the base
//    [p(0); w_xy] (5), where w_xy is the tilt of the base frame (below). Then
//    phi = angle of R(0) about z and alpha_i = U(lambda_i) - L_all,i mu_i, with U
//    shifted so that U(0) = 0. The Jacobian is forward-mode AD (Dual<5>) through the
//    integrator, including the stem whose length l is itself an unknown (the stem is
//    integrated with a dual step length h = -l / steps).
//
//  * damped_least_squares (any n; position-only or full pose; fixed or free feed and
//    base rotation; redundant robots): unknowns q = [alpha_1..n, (l), (phi)], residual
//    e = target-frame pose from the FK minus the target. Every iterate is a converged
//    FK solve (so the closest pose of an unreachable target is a true FK pose). The
//    Jacobian de/dq comes from the implicit function theorem on the converged shooting
//    problem r(x, q) = 0:  d pose/dq = P_q - P_x J_x^{-1} r_q, with J_x, r_q, P_x, P_q
//    from one forward-mode AD integration (dual feed and base rotation included).
//
// The base residual of tip_to_base: the MODEL writes [log R(0)]_xy = 0. We use the
// equivalent w_xy = (-R(0)_12, R(0)_02), the xy components of the world-frame small
// rotation that tilts z_w onto R(0) e3; it vanishes exactly when R(0) = Rz(phi) and,
// unlike the log, is smooth for every phi (the log is singular at |phi| = pi).
// To first order both agree when R(0) is near the identity.
//
// Discrete models: the backward RK4 (or Euler) map with step -h is not the exact
// inverse of the forward map with step h (neither scheme is time-symmetric), so with
// the same steps_per_region FK(IK(pose)) differs from the pose by the discretisation
// error, O(h^4) for RK4 (about 1e-7 m at 16 steps on the paper robot, well below the
// model's own error). IkOptions::refine = true polishes the tip-to-base solution with a
// few damped least squares iterations on the forward (FK) model, after which
// FK(IK(pose)) = pose to the IK tolerances at any step count.
//
// Usage:
//   const Robot robot(paper_robot_spec());
//   IkWorkspace ws(robot);                   // one per thread
//   IkConditions c;  c.target.p = {0, 0, 0.09};  c.loads.tip_force = {0, 0.196, 0};
//   IkSolution s = solve_ik(robot, ws, c, /*guess=*/nullptr, IkOptions{});
//   IkGuess g = s.as_guess();                // warm start for the next target of a path
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/model/conditions.hpp"
#include "core/numerics/dual.hpp"
#include "core/solvers/fk.hpp"
#include "core/solvers/ik_types.hpp"
#include "core/model/robot.hpp"
#include "core/model/vcm.hpp"

namespace vcmap {

/// What happened in an IK solve.
struct IkSummary {
  IkStatus status = IkStatus::invalid_input;
  IkMethod method = IkMethod::automatic;  ///< the method that produced the result
  int iterations = 0;            ///< Newton/LM/Broyden steps (all stages)
  int integrations = 0;          ///< ODE integrations, scalar and dual alike (FK solves included)
  int jacobian_evaluations = 0;  ///< AD passes or finite-difference sweeps
  int fk_solves = 0;             ///< FK solves (damped_least_squares, refine)
  bool warm = false;             ///< started from a guess
  bool continuation = false;     ///< a continuation stage was needed
  double initial_residual = -1;  ///< scaled residual (inf norm) at the start, -1 before a solve
  double residual = -1;          ///< final scaled residual (inf norm)
  std::string message;           ///< e.g. "converged: |p(0)| = 3.1e-12 m, |w| = 2e-13 rad after 3 iterations"
  bool ok() const { return status == IkStatus::converged; }
};

/// Warm start for a solve: the previous solution of a path. All fields are optional
/// except those of the method used (an empty IkGuess is a cold start).
struct IkGuess {
  IkMethod method = IkMethod::automatic;  ///< the method that produced the guess
  std::vector<Eigen::Vector2d> alpha;     ///< actuation [rad]
  double feed = 0;                        ///< [m]
  double base_rotation = 0;               ///< [rad]
  std::vector<Eigen::Vector2d> mu;        ///< rod strain parameters [1/m] (tip_to_base)
  /// Scaled Jacobian of the method's residual at the guess (tip_to_base: 5 x 5 in the
  /// unknowns [L_all,i mu_i, l / L] and residuals [p(0) / L, w_xy]); empty = none.
  Eigen::MatrixXd jacobian;
  /// tip_to_base: the scaled base residual at the guess and what it was solved for.
  /// A new target that differs only in position shifts p(0) by the same amount (the
  /// equations do not depend on p itself), which saves an integration.
  Eigen::VectorXd residual;
  Eigen::Vector3d solved_p = Eigen::Vector3d::Zero();   ///< ring-n position solved for [m]
  Eigen::Matrix3d solved_R = Eigen::Matrix3d::Identity();  ///< ring-n orientation solved for
  std::optional<ResolvedConditions> solved_loads;  ///< loads the residual belongs to
  Integrator solved_integrator = Integrator::rk4;
  int solved_steps = 0;
  FkGuess fk;  ///< FK unknowns at the guess (damped_least_squares, refine, FK checks)
  /// tip_to_base: when the guess's shifted residual (scaled, inf norm; known residuals
  /// only) exceeds this, start from the new target's cold guess plus the guess's offset
  /// from the cold guess of the target it solved (two cold guesses and one integration)
  /// instead of from the guess's unknowns. For targets far apart (a grid row), where
  /// the cold guess's error varies more slowly than the solution; inf = never.
  double cold_offset_above = std::numeric_limits<double>::infinity();
};

/// Result of solve_ik. The actuation is that of the closest pose found when not ok().
struct IkSolution {
  IkSummary summary;
  std::vector<Eigen::Vector2d> alpha;       ///< alpha_i of docs/model.md §4 [rad]
  std::vector<double> theta, delta;         ///< the same as (theta_i, delta_i) [rad]
  std::vector<Eigen::VectorXd> rod_displacements;  ///< q_a,i = Q_i alpha_i per rod [m], < 0 pulled
  double feed = 0;                          ///< stem feed l [m]
  double base_rotation = 0;                 ///< phi in (-pi, pi] [rad]
  std::vector<Eigen::Vector2d> mu;          ///< rod strain parameters [1/m]
  /// Pose of the target frame reached in the solver's model: the FK pose
  /// (damped_least_squares, refine) or, for tip_to_base, the target moved by the rigid
  /// motion that takes the integrated base frame (p(0), R(0)) onto (0, Rz(phi)).
  Pose reached;
  double position_error = std::numeric_limits<double>::infinity();  ///< |p_reached - p_g| [m]
  double rotation_error = std::numeric_limits<double>::infinity();  ///< angle(R_reached, R_g) [rad]
  IkGuess guess;  ///< warm start for the next solve of a path (as_guess())

  const IkGuess& as_guess() const { return guess; }
  /// FK conditions that command this solution under `loads`.
  Conditions fk_conditions(const Loads& loads) const;
};

/// Per-thread buffers of the IK (Pinocchio's Data). Build one per worker.
class IkWorkspace {
 public:
  explicit IkWorkspace(const Robot& robot);
  Workspace fk;  ///< buffers of the FK solves
  struct Buffers;
  Buffers& buffers() { return *buf_; }
  ~IkWorkspace();
  IkWorkspace(IkWorkspace&&) noexcept;
  IkWorkspace& operator=(IkWorkspace&&) noexcept;

 private:
  std::unique_ptr<Buffers> buf_;  ///< dual-number scratch of the tip-to-base integration
};

/// Solves the IK. Never throws: invalid input, unreachable targets and non-convergence
/// are statuses; an unreachable target returns the closest pose found and its error.
/// `guess` may be null (cold start from the CC inverse kinematics).
IkSolution solve_ik(const Robot& robot, IkWorkspace& ws, const IkConditions& conditions,
                    const IkGuess* guess, const IkOptions& options);

/// The tip-to-base residual in SI, r = [p(0) [m]; w_xy [rad]], and its forward-mode AD
/// Jacobian with respect to [mu_1 [1/m] (2), mu_2 [1/m] (2), l [m]] (5 x 5), for the
/// target, frame and loads of `c` (n = 2, full pose). Also the actuation and base
/// rotation that the integration implies. J may be null. Returns false on invalid input
/// or non-finite values. For checks and analysis; solve_ik does not need it.
bool tip_to_base_residual(const Robot& robot, const IkConditions& c,
                          const std::vector<Eigen::Vector2d>& mu, double feed,
                          const IkOptions& options, Eigen::VectorXd* r, Eigen::MatrixXd* J,
                          std::vector<Eigen::Vector2d>* alpha = nullptr,
                          double* base_rotation = nullptr);

/// Sensitivity of the target-frame pose to the actuation at a converged FK solution, by
/// the implicit function theorem on the shooting residual r(x, q) = 0:
/// d pose / dq = P_q - P_x J_x^{-1} r_q, all terms from one forward-mode AD integration.
/// Rows [dp [m]; dtheta [rad]] (dtheta the world-frame small rotation), columns
/// q = [alpha_1..n [rad] (2n), feed l [m], base rotation phi [rad]]. Uses the integrator
/// and steps of `options`. Returns false if fk is not converged or values are not finite.
/// `dx_dq` (optional): the FK unknowns' sensitivity -J_x^-1 r_q (SI, (6 + 2n) x (2n + 2)),
/// the tangent from which the damped least squares starts each trial's FK solve.
bool pose_jacobian(const Robot& robot, const FkSolution& fk, IkFrame frame, const FkOptions& options,
                   Eigen::MatrixXd* dpose_dq, Eigen::MatrixXd* dx_dq = nullptr);

/// Angle of the base-frame tilt residual and of the z rotation of a base frame R0:
/// w_xy = (-R0_12, R0_02) and phi = atan2(R0_10 - R0_01, R0_00 + R0_11).
Eigen::Vector2d base_tilt(const Eigen::Matrix3d& R0);
double base_angle(const Eigen::Matrix3d& R0);

}  // namespace vcmap
