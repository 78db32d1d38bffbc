// Forward kinematics: the shooting BVP of docs/model.md §7.
//
// Unknowns x = [n(0), m(0), mu_1..mu_n] (6 + 2n), residuals
// r = [r_n, r_m, r_q,1..r_q,n] (docs/model.md §6), integrated base to tip.
//
// Usage (Pinocchio-style model/data split):
//   const Robot robot(spec);            // immutable, shared by all threads
//   Workspace ws(robot);                // one per thread
//   FkSolution sol = solve_fk(robot, ws, conditions, /*guess=*/nullptr, FkOptions{});
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/model/conditions.hpp"
#include "core/model/pose.hpp"
#include "core/model/robot.hpp"
#include "core/model/vcm.hpp"

namespace vcmap {

/// How the shooting Jacobian dr/dx is obtained.
enum class JacobianMethod {
  automatic,            ///< forward-mode AD (Dual<N>) through the integrator: exact for the scheme
  forward_difference,   ///< one-sided finite differences (the paper's method; N+1 integrations)
  central_difference,   ///< central finite differences (2N integrations), for cross-checks
};

/// Solver options. Every field has a default; IsValid names a bad field and its value.
struct FkOptions {
  Integrator integrator = Integrator::rk4;  ///< RK4 by default; Euler is the paper's method
  /// Fixed steps in each region (stem, segment 1, ..., segment n). 16 RK4 steps give a tip
  /// error below 1 um on the paper robot (README, "Convergence study").
  int steps_per_region = 16;
  JacobianMethod jacobian = JacobianMethod::automatic;
  /// Steps per region of the AD integration that gives the Newton Jacobian (0 = the same
  /// as steps_per_region). The Jacobian of a coarser grid is accurate to O(h^4) and makes
  /// each iteration several times cheaper; convergence is decided on the fine residual
  /// only, so the solution does not depend on it. FkSolution::jacobian is then marked
  /// inexact; exact_jacobian() gives the exact one (stiffness uses it).
  int jacobian_steps_per_region = 4;
  /// Stop when max_k |r_k| / scale_k <= tolerance; scales: forces by B/L^2, moments by
  /// B/L (B = N_1 EI, L = sum of segment lengths), rod-length residuals in rad.
  double tolerance = 1e-8;
  int max_iterations = 60;        ///< Levenberg-Marquardt trials (each one integration)
  /// With a warm guess that carries a Jacobian: quasi-Newton (Broyden) iterations with
  /// scalar integrations only, before falling back to Levenberg-Marquardt.
  bool broyden = true;
  int max_broyden_iterations = 8;
  /// Plain Newton with the chosen Jacobian, no step control (the paper's baseline);
  /// when false, Levenberg-Marquardt with Nielsen's damping update.
  bool plain_newton = false;
  /// Relative finite-difference step on the scaled unknowns.
  double fd_step = 1e-7;

  /// True if all fields are in range; otherwise `error` names the field, value and rule.
  bool IsValid(std::string* error) const;
};

/// Why a solve ended. Stored per grid point (uint8), so values are stable.
enum class SolveStatus : std::uint8_t {
  converged = 0,       ///< scaled residual <= tolerance
  max_iterations = 1,  ///< iteration budget spent before convergence
  diverged = 2,        ///< no step reduced the residual (damping exhausted or non-finite)
  invalid_input = 3,   ///< conditions or options rejected before solving
};
const char* to_string(SolveStatus s);

/// What happened in a solve (Ceres-style summary).
struct SolveSummary {
  SolveStatus status = SolveStatus::invalid_input;
  int iterations = 0;            ///< Newton/LM/Broyden steps tried
  int integrations = 0;          ///< ODE integrations, scalar and dual alike
  int jacobian_evaluations = 0;  ///< integrations that also gave dr/dx (AD) or FD sweeps
  double initial_residual = -1;  ///< scaled residual norm (inf) at the guess
  double residual = -1;          ///< final scaled residual norm (inf)
  std::string message;           ///< e.g. "converged: |r|/scale = 3.1e-12 <= 1e-10 after 5 iterations"
  bool ok() const { return status == SolveStatus::converged; }
};

/// Optional outputs, computed once after convergence by one recording integration.
struct FkOutputs {
  /// Shape samples at these normalised arc lengths sigma in [0, 1] of the whole robot
  /// (stem, segments and end effector: s = sigma (l + sum L_i + L_ee)).
  std::vector<double> shape_samples;
  bool assumption3 = false;  ///< evaluate the assumption-3 error (docs/model.md §5.5)
};

/// Starting point for a solve: unknowns and optionally their Jacobian (warm start).
struct FkGuess {
  Eigen::VectorXd x;         ///< [n0 (N), m0 (N m), mu (1/m)], size 6 + 2n
  Eigen::MatrixXd jacobian;  ///< dr/dx in SI at (a neighbour of) x; empty = none
  /// Optional: the residual at x (SI) for the conditions `solved_for`, and the tip
  /// rotation there. When the new conditions differ from those only in actuation and in
  /// tip or ring-n loads, the residual at x is then known without integrating (the state
  /// along s does not depend on them, docs/model.md §6), which saves one integration.
  /// The residual is that of one discretisation (`residual_integrator`, `residual_steps`
  /// steps per region): a solve with another one integrates instead (a 4096-step residual
  /// reused at 16 steps had made the solve stop at once, at the 4096-step unknowns).
  Eigen::VectorXd residual;
  std::optional<ResolvedConditions> solved_for;
  Eigen::Matrix3d tip_rotation = Eigen::Matrix3d::Identity();
  Integrator residual_integrator = Integrator::rk4;
  int residual_steps = 0;  ///< 0: unknown, never reused
};

/// Result of solve_fk. Physical outputs are valid only when summary.ok().
struct FkSolution {
  SolveSummary summary;
  Eigen::VectorXd x;                ///< unknowns at the end of the solve (SI)
  Eigen::MatrixXd jacobian;         ///< dr/dx (SI) at x; exact if jacobian_exact
  bool jacobian_exact = false;      ///< false if it is a Broyden approximation
  Eigen::Vector3d n0 = Eigen::Vector3d::Zero();  ///< n(0) [N], world
  Eigen::Vector3d m0 = Eigen::Vector3d::Zero();  ///< m(0) [N m], world
  std::vector<Eigen::Vector2d> mu;  ///< rod strain parameters per segment [1/m]
  std::vector<Eigen::Vector2d> alpha;  ///< actuation alpha_i used [rad]
  Pose tip;                          ///< end-effector tip (ring n if L_ee = 0)
  std::vector<Pose> rings;           ///< end ring of each segment, base to tip
  std::vector<Eigen::Vector3d> shape;  ///< positions at FkOutputs::shape_samples [m]
  double assumption3_error = 0;        ///< max_s |sum 1/(1 + e3.(u x r)) - N_i| / N_i
  Eigen::VectorXd residual;          ///< r(x) in SI for `conditions`
  ResolvedConditions conditions;     ///< the resolved conditions that were solved
  Integrator integrator = Integrator::rk4;  ///< the discretisation x and residual belong to
  int steps_per_region = 0;
  /// Guess for the next solve of a chain (x, Jacobian, residual and conditions).
  FkGuess as_guess() const;
};

/// Per-thread buffers (Pinocchio's Data). Build one per worker from the robot it solves.
class Workspace {
 public:
  explicit Workspace(const Robot& robot);
  int num_unknowns() const { return static_cast<int>(xscale.size()); }

  Eigen::VectorXd xscale;          ///< unknown scales (x = xscale .* z)
  Eigen::VectorXd rscale;          ///< residual scales (r_s = r ./ rscale)
  std::vector<RegionParams<double>> params;
  StepScratch<double> scratch;
  std::vector<Pose> rings;
  std::vector<NodeRecord> nodes;   ///< recording pass only
  /// The solver's own buffers (trial nodes and poses, unknowns and residuals), lent to each
  /// solve and returned with their capacity: no allocation per solve once they have grown.
  struct SolverBuffers {
    std::vector<NodeRecord> trial_nodes;
    std::vector<Pose> trial_rings;
    Eigen::VectorXd xbuf, rbuf, trial_x, nodes_x, xscale_inv, rscale_inv;
  } solver_buffers;
};

/// Residual scales used by the solver (see FkOptions::tolerance) and unknown scales.
void shooting_scales(const Robot& robot, Eigen::VectorXd* xscale, Eigen::VectorXd* rscale);

/// One evaluation of the shooting residual with scalar doubles. Returns false if the
/// integration produced non-finite values. `tip` and `rings` (size n) may be null.
bool shooting_residual(const Robot& robot, Workspace& ws, const ResolvedConditions& rc,
                       const FkOptions& opt, const Eigen::VectorXd& x, Eigen::VectorXd* r,
                       Pose* tip, std::vector<Pose>* rings);

/// Residual and Jacobian dr/dx by forward-mode AD. Optionally also d(tip)/dx, a 6 x N
/// matrix with rows [dp_tip; dtheta_tip] (dtheta the world-frame small rotation, so that
/// dR_tip = hat(dtheta) R_tip). Returns false on non-finite values.
bool shooting_jacobian_ad(const Robot& robot, Workspace& ws, const ResolvedConditions& rc,
                          const FkOptions& opt, const Eigen::VectorXd& x, Eigen::VectorXd* r,
                          Eigen::MatrixXd* J, Pose* tip, Eigen::MatrixXd* dtip_dx);

/// The options of the solver's Newton Jacobian: `opt` with steps_per_region set to
/// jacobian_steps_per_region where that grid is coarser. exact_jacobian() with them gives
/// the Jacobian the LM uses (inexact by O(h^4) when coarser).
FkOptions newton_jacobian_options(const FkOptions& opt);

/// Exact dr/dx (SI) at `x` by AD at the full step count (for stiffness and checks).
bool exact_jacobian(const Robot& robot, Workspace& ws, const ResolvedConditions& rc,
                    const FkOptions& opt, const Eigen::VectorXd& x, Eigen::MatrixXd* J);

/// Solves the FK BVP. Never throws on hard cases: a non-converged solve is a status.
/// `guess` may be null (cold start from the straight robot: x = 0).
FkSolution solve_fk(const Robot& robot, Workspace& ws, const Conditions& conditions,
                    const FkGuess* guess, const FkOptions& options,
                    const FkOutputs& outputs = {});

/// Same with already resolved conditions (used by chained grid rows and IK).
FkSolution solve_fk_resolved(const Robot& robot, Workspace& ws, const ResolvedConditions& rc,
                             const FkGuess* guess, const FkOptions& options,
                             const FkOutputs& outputs = {});

/// Total arc length including stem and end effector: l + sum L_i + L_ee [m].
double total_length(const Robot& robot, double feed);

}  // namespace vcmap
