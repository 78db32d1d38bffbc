// The interface types of the inverse kinematics (target, conditions, method, status,
// options), shared by the VC IK (core/solvers/ik.hpp) and the CC IK (core/solvers/cc_ik.hpp).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <vector>
#include <optional>
#include <string>

#include "core/model/conditions.hpp"
#include "core/model/robot_limits.hpp"
#include "core/solvers/fk.hpp"
#include "core/model/vcm.hpp"

namespace vcmap {

/// Which frame the target refers to.
enum class IkFrame {
  tip,     ///< the end-effector tip (ring n when L_ee = 0)
  ring_n,  ///< end ring n of the last segment
};
const char* to_string(IkFrame f);

/// The pose to reach, world frame.
struct IkTarget {
  Eigen::Vector3d p = Eigen::Vector3d::Zero();      ///< target position p_g [m]
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  ///< target orientation R_g
  bool orientation = true;   ///< false: position-only target (R is ignored)
  IkFrame frame = IkFrame::tip;
};

/// What one IK solve is given. Unlike Conditions, an absent feed or base rotation is an
/// unknown of the IK (free), not the robot's default.
struct IkConditions {
  IkTarget target;
  std::optional<double> feed;           ///< fixed stem feed l [m]; nullopt = free (l >= 0)
  std::optional<double> base_rotation;  ///< fixed base rotation phi [rad]; nullopt = free
  Loads loads;                          ///< known external loads (world frame)
};

/// How the IK is solved.
enum class IkMethod {
  automatic,             ///< tip_to_base when it applies, else damped_least_squares
  tip_to_base,           ///< the paper's formulation (n = 2, full pose, feed and phi free)
  damped_least_squares,  ///< any n and any target type, on the forward model
};
const char* to_string(IkMethod m);

/// Why an IK solve ended. Values are stable (stored per path row).
enum class IkStatus : std::uint8_t {
  converged = 0,       ///< within position_tolerance and rotation_tolerance
  unreachable = 1,     ///< the tip error has a non-zero stationary point (closest pose reported)
  max_iterations = 2,  ///< the iteration budget ran out while the error was still falling
  invalid_input = 3,   ///< target, loads or options rejected before solving
};
const char* to_string(IkStatus s);

/// IK options. Every field has a default; IsValid names a bad field, its value and the rule.
struct IkOptions {
  IkMethod method = IkMethod::automatic;
  Integrator integrator = Integrator::rk4;  ///< RK4 by default; Euler is the paper's method
  /// Fixed steps in each region (stem, segment 1, ..., segment n); as FkOptions.
  int steps_per_region = 16;
  /// Steps per region of the AD integration that gives the tip-to-base Newton Jacobian
  /// (0 = steps_per_region). Only the convergence rate depends on it: the residual that
  /// decides convergence is always the one at steps_per_region.
  int jacobian_steps_per_region = 4;
  /// automatic: forward-mode AD. forward_difference: one-sided differences on the scaled
  /// unknowns (the paper's method; tip_to_base only). central_difference: for checks.
  JacobianMethod jacobian = JacobianMethod::automatic;
  /// Converged when the target-frame position error is <= this [m] ...
  double position_tolerance = 1e-9;
  /// ... and (full pose targets) the orientation error is <= this [rad]; 1e-8 rad over
  /// the robot's 0.1 m moves a point by 1 nm, matching position_tolerance. For
  /// tip_to_base the errors are those implied by the base residual (p(0), w_xy): the
  /// rigid motion that corrects the base moves the target frame by -(p(0) + w x p_g) and
  /// turns it by |w_xy| (first order).
  double rotation_tolerance = 1e-8;
  /// If > 0: the paper's stopping rule instead, |[p(0) [m]; w_xy [rad]]|_2 <= this
  /// (tip_to_base only; the paper uses 1e-4).
  double paper_residual_norm = 0;
  int max_iterations = 50;   ///< Newton/LM iterations of one solve (continuation stages included)
  /// Warm start with a Jacobian: quasi-Newton (Broyden) iterations with scalar
  /// integrations only, before falling back to Levenberg-Marquardt.
  bool broyden = true;
  int max_broyden_iterations = 6;
  /// Plain Newton with the chosen Jacobian, no step control and no continuation (the
  /// paper's baseline); otherwise Levenberg-Marquardt with Nielsen's damping update.
  bool plain_newton = false;
  /// Cold starts: when LM from the CC-derived guess fails, continue from the unloaded
  /// solution in the loads, and from the straight robot in the target pose.
  bool continuation = true;
  /// A tip_to_base warm start (a guess) that does not converge falls back to the cold start
  /// and its continuation within the same solve; false: the solve then ends at once, not
  /// converged (for a caller that tries its other starts itself: the grid engine's
  /// predicted starts).
  bool cold_fallback = true;
  /// Polish a tip_to_base solution on the forward (FK) model (see the file comment).
  bool refine = false;
  /// Upper bound on a free feed [m]. The model has none (docs/model.md §3), and with an
  /// unbounded stem many far targets are reachable by bending a long stem; the paper's
  /// robot fed 0 to 80 mm. A feed at the bound with the target missed is unreachable.
  double max_feed = std::numeric_limits<double>::infinity();
  /// Lower bound on a free feed [m] (default 0, the model's own bound).
  double min_feed = 0;
  /// Box constraints of the damped least squares (README "Limits", ik.respect_limits):
  /// the largest |rod displacement| of segment i's rods, one entry per segment (inf =
  /// none); empty = no bound. With bounds the IK uses damped_least_squares, each step
  /// projected into the box (segment i's alpha_i scaled down until max_j |q_ij| fits).
  std::vector<double> max_rod_displacement;
  bool has_bounds() const { return !max_rod_displacement.empty() || min_feed > 0; }
  /// Unreachable full-pose targets: the least-squares weight of orientation, as the
  /// length [m] whose position error counts like 1 rad; 0 = the robot's flexible length.
  double orientation_weight = 0;
  /// Relative finite-difference step on the scaled unknowns (forward/central differences).
  double fd_step = 1e-7;
  /// Scaled residual tolerance of the FK solves inside damped_least_squares and refine
  /// (FkOptions::tolerance; 1e-11 adds < 1e-11 m of tip error on the paper robot).
  double fk_tolerance = 1e-11;

  /// True if all fields are in range; otherwise `error` names the field, value and rule.
  bool IsValid(std::string* error) const;
};

/// Makes the limits the IK can take as bounds (README "Limits", respect_limits) bounds of
/// `o`: each segment's rod_displacement limit becomes max_rod_displacement, the feed
/// limit [min, max] bounds a free feed (max_feed keeps the smaller of the two). The other
/// limits (rod strain and force, bend angle) are not bounds of the IK; they are reported
/// per point. Returns false, leaving `o` unchanged, when `limits` has neither bound.
bool apply_limit_bounds(const RobotLimits& limits, int segments, IkOptions* o);

}  // namespace vcmap
