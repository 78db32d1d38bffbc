// The paper's Fig. 7 study: VCM vs lumped Cosserat rod over segment length x bend angle.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <numbers>
#include <vector>

#include "core/solvers/fk.hpp"
#include "core/reference/lumped_rod.hpp"
#include "core/model/robot.hpp"
#include "core/solvers/stiffness.hpp"

namespace vcmap {

/// The paper's Fig. 7 study: one m-rod segment (rods evenly spaced at the pitch radius,
/// paper rod parameters, no stem, no end effector) swept over segment length x tip bend
/// angle, VCM vs lumped rod.
struct Fig7Study {
  std::vector<double> lengths = {20e-3, 30e-3, 40e-3, 50e-3, 60e-3};  ///< L [m]
  /// Tip bend angle of the VCM segment (its actual, loaded-free angle) [rad]; the
  /// actuation is theta_cmd = theta (1 + cL) / (cL) (docs/model.md §10, §13).
  std::vector<double> bend_angles = {0.0,
                                     1 * std::numbers::pi / 12,
                                     2 * std::numbers::pi / 12,
                                     3 * std::numbers::pi / 12,
                                     4 * std::numbers::pi / 12,
                                     5 * std::numbers::pi / 12,
                                     6 * std::numbers::pi / 12};  ///< 0..90 deg by 15
  double bend_direction = 0;   ///< delta [rad]; 0 bends towards +x_w
  RodMaterial material;        ///< paper: d = 0.37 mm, E = 50 GPa, nu = 0.33
  double pitch_radius = 0.85e-3;  ///< rho [m]
  int rods = 4;                ///< m
  /// L_all - L: rod length from the actuator to the base ring [m]; the paper robot has
  /// 543 mm - 43 mm = 500 mm.
  double routing_length = 0.5;
  FkOptions fk;                ///< VCM solver options
  LumpedRodOptions lumped;
  StiffnessOptions stiffness;
};

/// One point of the Fig. 7 study.
struct Fig7Point {
  double length = 0;            ///< L [m]
  double bend_angle = 0;        ///< requested tip bend angle [rad]
  double commanded_angle = 0;   ///< theta_cmd given to the VCM [rad]
  double achieved_angle = NAN;  ///< angle of the VCM tip rotation [rad]
  SolveStatus vc_status = SolveStatus::invalid_input;
  Compliance vc;                ///< VCM compliance
  LumpedComparison lumped;      ///< lumped rod at the same tip orientation (study.lumped options)
  /// k_x, k_y, k_z of the lumped rod with the couple as a follower couple instead [N/m].
  Eigen::Vector3d lumped_follower_directional = Eigen::Vector3d::Constant(NAN);
};

/// The segment of the study at length L.
RobotSpec fig7_segment_spec(const Fig7Study& study, double length);

/// Runs the whole grid (lengths outer, angles inner, each row warm-started). Throws
/// InputError for an invalid study; a non-converged point is a status.
std::vector<Fig7Point> run_fig7_study(const Fig7Study& study);

}  // namespace vcmap
