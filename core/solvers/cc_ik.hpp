// Inverse kinematics of the constant-curvature (CC) model (docs/model.md §8), so that the
// actuation commanded by the CC and the VC models can be compared for one target, and
// as the initial guess of the VC IK.
//
// Paper robot case (n = 2, full pose, feed and base rotation free): a CC arc's chord
// bisects its end tangents, so with z_0 = e3 (base), z_1 (ring 1, unknown) and
// z_2 = R_g e3 (known), ring 2 sits at
//     p_2 = l e3 + L_1 k(theta_1) (e3 + z_1) + L_2 k(theta_2) (z_1 + z_2),
//     k(theta) = tan(theta/2) / theta,  theta_1 = angle(e3, z_1), theta_2 = angle(z_1, z_2).
// Its xy part is 2 equations in the 2 unknowns of z_1 (solved by Newton, a scalar
// equation when z_2 = e3); l then follows from the z part, the bend of segment 2 from
// z_2 seen in the ring-1 frame, and phi from the roll about z_2, in closed form. There is
// no closed form for z_1 itself in general.
//
// Any other case (n != 2, position only, fixed feed or base rotation, redundant robots):
// damped least squares on the CC forward kinematics with an exact (AD) Jacobian, in the
// smooth coordinates alpha (the bend of segment i is the rotation vector
// [alpha_i - alpha_{i-1}, 0], so that theta = 0 is not singular).
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "core/solvers/cc.hpp"
#include "core/solvers/ik_types.hpp"
#include "core/model/pose.hpp"
#include "core/model/robot.hpp"

namespace vcmap {

/// Result of the CC IK; the actuation is that of the closest pose when not ok().
struct CcIkSolution {
  IkStatus status = IkStatus::invalid_input;
  std::string message;
  int iterations = 0;
  std::vector<Eigen::Vector2d> alpha;       ///< [rad]
  std::vector<double> theta, delta;         ///< per segment bend angle and direction [rad]
  std::vector<Eigen::VectorXd> rod_displacements;  ///< q = Q alpha [m] (CC: no elongation)
  double feed = 0;                          ///< [m]
  double base_rotation = 0;                 ///< [rad]
  Pose reached;                             ///< CC pose of the target frame
  double position_error = 0;                ///< [m]
  double rotation_error = 0;                ///< [rad]
  bool ok() const { return status == IkStatus::converged; }
};

/// CC IK for `c` (loads are ignored by the CC model). Uses the tolerances, iteration
/// budget and orientation weight of `options`. Never throws.
CcIkSolution solve_cc_ik(const Robot& robot, const IkConditions& c, const IkOptions& options = {});

/// CC pose of the target frame for actuation alpha, feed and base rotation (the CC FK
/// in alpha coordinates; equal to solve_cc()).
Pose cc_frame_pose(const Robot& robot, const std::vector<Eigen::Vector2d>& alpha, double feed,
                   double base_rotation, IkFrame frame);

namespace detail {

/// Two circular arcs (segments 1 and 2) and a stem arc whose curvature is
/// `stem_coupling` times segment 1's (0: straight stem, the CC model; B_1 / B_0: the
/// unloaded VCM with evenly spaced rods, whose regions are arcs, docs/model.md §5.3) that put
/// ring 2 at (p2, R2). Body-frame bend vectors beta_i = theta_i [-sin delta_i, cos delta_i];
/// the stem's is stem_coupling (feed / L_1) beta1.
struct TwoArcSolution {
  bool ok = false;
  Eigen::Vector2d beta1 = Eigen::Vector2d::Zero(), beta2 = Eigen::Vector2d::Zero();  ///< [rad]
  double feed = 0;           ///< [m]; may be negative (then the pose is not reachable)
  double base_rotation = 0;  ///< [rad]
  int iterations = 0;
};
/// max over theta in (0, pi) of (1 - cos theta) / theta, at theta = 2.33112237...: the
/// lateral reach of two CC arcs of total length L with the tip axis along the base's is
/// kChordReach L (their ends' tangents equal, the two bends are equal and in one plane).
inline constexpr double kChordReach = 0.7246113537767085;

/// Newton on the chord equations (core/solvers/cc_ik.hpp) from a few deterministic starts (and
/// from `start` first, if given); the least-bent solution wins, among those with a
/// non-negative feed unless `any_feed` (an initial guess whose feed is then clamped: a
/// loaded pose may lie below the unloaded arcs' reach on the natural branch).
TwoArcSolution solve_two_arcs(const Robot& robot, const Eigen::Vector3d& p2,
                              const Eigen::Matrix3d& R2, double stem_coupling,
                              const TwoArcSolution* start, bool any_feed = false);

/// The chord equations that solve_two_arcs() solves, at unknowns y = [w1x, w1y, l] (the
/// world-frame bend of segment 1 at phi = 0 and the feed) for the ring-2 position p2 and
/// tip tangent z2: *r (if not null) = ring-2 position of the arcs minus p2, and *J (if not
/// null) its exact Jacobian d r / d y (forward-mode AD). False if segment 2 would have to
/// bend by pi or more, or the result is not finite.
bool two_arc_residual(const Robot& robot, const Eigen::Vector3d& y, const Eigen::Vector3d& p2,
                      const Eigen::Vector3d& z2, double stem_coupling, Eigen::Vector3d* r,
                      Eigen::Matrix3d* J);

/// Central-axis frames of a TwoArcSolution at `per_region` + 1 evenly spaced stations in
/// each region (stem, segment 1, segment 2; a station at a region's end is repeated as
/// the next one's start). region[k] is 0 (stem), 1 or 2; s[k] the arc length [m].
void two_arc_frames(const Robot& robot, const TwoArcSolution& t, double stem_coupling,
                    int per_region, std::vector<double>* s, std::vector<Eigen::Vector3d>* p,
                    std::vector<Eigen::Matrix3d>* R, std::vector<int>* region);

}  // namespace detail

}  // namespace vcmap
