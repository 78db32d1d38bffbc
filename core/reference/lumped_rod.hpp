// The lumped-rod comparison model of the paper's Fig. 7(a.2) and section IV: one
// classical Cosserat rod (paper eq. 1-3: shear, extension, bending and torsion) with the
// lumped stiffnesses of the segment's m rods, K_B = m diag(EI, EI, 2GI),
// K_E = m diag(GA, GA, EA), clamped at the base and bent by a pure tip couple chosen so
// that its tip orientation equals the VCM segment's. Its compliance is computed the same
// way as the VCM's (implicit function theorem on its own shooting problem, exact AD
// Jacobian, stiffness.hpp); the Fig. 7 study (core/paper/fig7.hpp) sweeps segment length
// x bend angle.
//
//   p' = R v,  R' = R hat(u)                                   (eq. 1)
//   n' = -f_e,  m' = -p' x n - l_e                              (eq. 2)
//   m = R K_B u,  n = R K_E (v - e3)                             (eq. 3, u* = 0, v* = e3)
//
// Shooting: unknowns x = [n(0), m(0)] (world), residuals at s = L
//   r = [n(L) - F_end - F_tip;  m(L) - M_end - M_tip - (R(L) e3 L_ee) x F_tip].
#pragma once

#include <Eigen/Core>
#include <numbers>
#include <string>
#include <vector>

#include "core/solvers/fk.hpp"
#include "core/model/robot.hpp"
#include "core/solvers/stiffness.hpp"

namespace vcmap {

/// A uniform, initially straight Cosserat rod with diagonal stiffnesses.
struct LumpedRod {
  double length = 0;                            ///< L [m]
  Eigen::Vector3d K_B = Eigen::Vector3d::Zero();  ///< bending x, y and torsion [N m^2]
  Eigen::Vector3d K_E = Eigen::Vector3d::Zero();  ///< shear x, y and axial [N]
  double end_effector_length = 0;               ///< rigid L_ee beyond s = L [m]
};

/// The lumped rod of segment `segment` (0-based) of `robot`: length L_i, m_i K_B, m_i K_E,
/// and the robot's end effector.
LumpedRod lumped_rod_of_segment(const Robot& robot, int segment);

/// Loads on the lumped rod (world frame).
struct LumpedRodLoads {
  Eigen::Vector3d tip_force = Eigen::Vector3d::Zero();   ///< at the end-effector tip [N]
  Eigen::Vector3d tip_moment = Eigen::Vector3d::Zero();  ///< at the end-effector tip [N m]
  Eigen::Vector3d end_force = Eigen::Vector3d::Zero();   ///< at the rod end s = L [N]
  Eigen::Vector3d end_moment = Eigen::Vector3d::Zero();  ///< at the rod end s = L [N m]
  Eigen::Vector3d distributed_force = Eigen::Vector3d::Zero();   ///< f_e [N/m]
  Eigen::Vector3d distributed_moment = Eigen::Vector3d::Zero();  ///< l_e [N m/m]
  /// A follower couple at the end-effector tip, fixed in the tip frame: it acts as
  /// R(L) tip_moment_body in the world [N m].
  Eigen::Vector3d tip_moment_body = Eigen::Vector3d::Zero();
};

/// Solver options of the lumped rod. IsValid names a bad field and its value.
struct LumpedRodOptions {
  int steps = 32;             ///< fixed RK4 steps over the rod
  /// Stop when max |r_k| / scale_k <= tolerance; scales B/L^2 (force), B/L (moment), B = K_B,x.
  double tolerance = 1e-11;
  int max_iterations = 50;    ///< damped Newton iterations per solve (per continuation stage)
  double orientation_tolerance = 1e-12;  ///< couple matching: |log(R_tip R_target^T)| [rad]
  int max_couple_iterations = 30;
  /// compare_with_lumped_rod: apply the actuation couple as a follower couple (turning with
  /// the tip, tip_moment_body) instead of a world-fixed one. Same equilibrium; the
  /// compliance differs out of the bending plane (in the plane a couple is conservative).
  bool follower_couple = false;

  bool IsValid(std::string* error) const;
};

/// A solved lumped rod; physical fields are valid only when summary.ok().
struct LumpedRodSolution {
  SolveSummary summary;
  Vector6d x = Vector6d::Zero();            ///< [n(0) (N), m(0) (N m)], world
  Pose tip;                                 ///< end-effector tip (rod end if L_ee = 0)
  Pose end;                                 ///< rod end s = L
  Matrix6d jacobian = Matrix6d::Zero();     ///< exact dr/dx at x (SI)
  Matrix6d dtip_dx = Matrix6d::Zero();      ///< d[p_tip; theta_tip]/dx
  Eigen::Matrix3d base_rotation = Eigen::Matrix3d::Identity();  ///< R(0)
  LumpedRodLoads loads;                     ///< the loads solved for
};

/// Solves the clamped rod (base at the origin with orientation R0) under `loads`: damped
/// Newton with the exact Jacobian from `guess` (null: the rigid straight rod's base wrench)
/// and, if that fails, load continuation from the unloaded rod in 4, 16 and 64 steps.
/// Never throws; a failure is a status.
LumpedRodSolution solve_lumped_rod(const LumpedRod& rod, const Eigen::Matrix3d& R0,
                                   const LumpedRodLoads& loads, const LumpedRodOptions& opt,
                                   const Vector6d* guess = nullptr);

/// Tip compliance of a converged lumped rod by the implicit function theorem, with the
/// same outputs and stability analysis as vcm_compliance (reference det sign +1: at the
/// unloaded straight rod dr/dx = [I 0; -L hat(e3) I]). so.rings is ignored.
bool lumped_rod_compliance(const LumpedRod& rod, const LumpedRodSolution& sol,
                           const StiffnessOptions& so, Compliance* out);

/// Result of matching the tip orientation with a pure tip couple.
struct CoupleMatch {
  bool ok = false;
  std::string message;
  Eigen::Vector3d couple = Eigen::Vector3d::Zero();  ///< actuation couple M_a at the tip [N m], world
  LumpedRodSolution solution;     ///< the rod under preload + M_a
  double orientation_error = NAN; ///< |log(R_tip R_target^T)| [rad]
  int iterations = 0;             ///< Newton steps on M_a
};

/// Finds the tip couple M_a (added to `preload`'s tip moment) that gives the tip
/// orientation R_target. Newton on M_a with the exact d theta_tip / d M_tip block of the
/// rod's compliance, from the closed form M_a = R0 K_B R0^T log(R_target R0^T) / L (exact
/// for a pure bend without other loads: a circular arc).
CoupleMatch match_tip_orientation(const LumpedRod& rod, const Eigen::Matrix3d& R0,
                                  const Eigen::Matrix3d& R_target, const LumpedRodLoads& preload,
                                  const LumpedRodOptions& opt);

/// The lumped-rod comparison of a one-segment VCM equilibrium.
struct LumpedComparison {
  bool ok = false;
  std::string message;
  LumpedRod rod;
  CoupleMatch match;        ///< couple, solution, orientation error
  Compliance compliance;    ///< of the lumped rod under preload + couple
};

/// The lumped rod of the robot's only segment, under the same preload (tip, ring-1 and
/// distributed loads) plus the couple that matches the VCM tip orientation, and its
/// compliance. Needs a one-segment robot, a converged `vc` and feed 0 (no stem).
LumpedComparison compare_with_lumped_rod(const Robot& robot, const FkSolution& vc,
                                         const LumpedRodOptions& opt, const StiffnessOptions& so);

}  // namespace vcmap
