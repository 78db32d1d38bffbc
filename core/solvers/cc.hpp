// The constant-curvature (CC) model of the same robot (docs/model.md §8): each segment a
// circular arc (theta_i, delta_i, L_i), stem straight, same base rotation, feed and end
// effector; no loads, no elasticity.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "core/model/conditions.hpp"
#include "core/solvers/fk.hpp"
#include "core/model/robot.hpp"

namespace vcmap {

/// CC forward kinematics result.
struct CcSolution {
  Pose tip;                            ///< end-effector tip
  std::vector<Pose> rings;             ///< end ring of each segment
  std::vector<Eigen::Vector3d> shape;  ///< positions at the requested normalised arc lengths [m]
  std::vector<double> theta, delta;    ///< per-segment bend angle and direction used [rad]
};

/// Pose of a circular arc of length L bending by theta towards direction delta, in the
/// frame at its start (delta = 0 bends towards +x). Exact at theta = 0.
Pose cc_arc(double theta, double delta, double L, double s_over_L = 1.0);

/// CC FK for resolved conditions (loads are ignored by the CC model).
/// `shape_samples`: normalised arc lengths sigma in [0, 1] over l + sum L_i + L_ee.
CcSolution solve_cc(const Robot& robot, const ResolvedConditions& rc,
                    const std::vector<double>& shape_samples = {});

/// Same from unresolved conditions; returns false and sets `error` on invalid input.
bool solve_cc(const Robot& robot, const Conditions& c, CcSolution* out, std::string* error,
              const std::vector<double>& shape_samples = {});

/// Angle of the rotation R_a^T R_b [rad], robust near 0 and pi.
double rotation_angle_between(const Eigen::Matrix3d& Ra, const Eigen::Matrix3d& Rb);

/// The CC-vs-VC discrepancy for the same actuation and conditions (docs/model.md §8).
struct Discrepancy {
  double position = 0;  ///< |p_tip,VC - p_tip,CC| [m]
  double angle = 0;     ///< angle between the tip orientations [rad]
  double shape = 0;     ///< max over the shape samples of |p_VC(sigma) - p_CC(sigma)| [m]
};
Discrepancy discrepancy(const FkSolution& vc, const CcSolution& cc);

}  // namespace vcmap
