// Rod loads of a converged VCM solve (docs/model.md §5.6): the axial force of every
// backbone rod, its largest surface strain along its length, where that occurs, and the
// matching stress. A pure function of the solution: one recording integration at the
// solution's unknowns, no solve.
#pragma once

#include <vector>

#include "core/model/robot.hpp"
#include "core/model/robot_limits.hpp"
#include "core/solvers/fk.hpp"

namespace vcmap {

/// Loads of one backbone rod.
struct RodLoad {
  double force = 0;           ///< axial force EA eps_kj [N], tension positive (the actuator's force)
  double axial_strain = 0;    ///< eps_kj = w_kj . mu_k, uniform over the rod (assumption 4) [1]
  double bending_strain = 0;  ///< (d/2) |u| at max_strain_arc [1]
  double max_strain = 0;      ///< max over the arc of |eps_kj| + (d/2) |u(s)| [1]
  double max_strain_arc = 0;  ///< arc length s of the central axis where it occurs [m]
  double max_stress = 0;      ///< E * max_strain [Pa]
};

/// Loads of every rod: segments base to tip, rods in config order.
struct RodLoads {
  std::vector<std::vector<RodLoad>> segments;
  bool ok = false;  ///< false when the solution is not converged or non-finite
};

/// The rod loads of `sol` (a converged FK solution of `robot`), integrating at sol.x with
/// the integrator and step count of `opt` (those of the solve, so the curvature is the
/// one the solve converged on). The curvature is evaluated at the integration nodes.
RodLoads rod_loads(const Robot& robot, const FkSolution& sol, const FkOptions& opt);

/// The same from the largest curvature of each region (0 = stem, i = segment i) and its
/// arc position, for callers that already integrated: kappa_max[i] = max |u| in region i.
RodLoads rod_loads_from_curvature(const Robot& robot, const std::vector<Eigen::Vector2d>& mu,
                                  const std::vector<double>& kappa_max, const std::vector<double>& kappa_arc);

/// How a solve stands against the robot's limits (README "Limits").
struct Feasibility {
  bool feasible = false;
  /// Smallest relative margin over all limits: (limit - value) / limit for the upper
  /// limits, 1 - |l - centre| / half-width for the feed range; negative when violated,
  /// +inf without limits, NaN when it cannot be evaluated.
  double margin = 0;
  LimitKind binding = LimitKind::none;  ///< the limit with the smallest margin (first on ties)
};

/// Evaluates `limits` for a solve of `robot` with actuation `alpha` (rod displacements
/// q = Q alpha; bend angles theta_i from configuration_from_alpha) and feed `feed`, and
/// the rod loads `loads` of that solve (needed only for rod_strain and rod_force limits:
/// without valid loads the point is infeasible with margin NaN).
Feasibility evaluate_limits(const Robot& robot, const RobotLimits& limits, const RodLoads& loads,
                            const std::vector<Eigen::Vector2d>& alpha, double feed);

}  // namespace vcmap
