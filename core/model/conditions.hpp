// What a single solve is given: actuation, feed, base rotation and loads.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "core/model/robot.hpp"

namespace vcmap {

/// Actuation of every segment, either in configuration space (theta_i, delta_i), the
/// CC-equivalent bend angle and direction, or as rod displacements q_a (docs/model.md §4).
struct Actuation {
  enum class Kind { configuration, rod_displacements };
  Kind kind = Kind::configuration;
  std::vector<double> theta;              ///< per segment bending angle [rad]
  std::vector<double> delta;              ///< per segment bending direction [rad]
  std::vector<Eigen::VectorXd> q;         ///< per segment, one displacement per rod [m], < 0 pulled

  static Actuation configuration(std::vector<double> theta, std::vector<double> delta);
  static Actuation rods(std::vector<Eigen::VectorXd> q);
};

/// External loads (world frame).
struct Loads {
  Eigen::Vector3d tip_force = Eigen::Vector3d::Zero();   ///< F_ee at the end-effector tip [N]
  Eigen::Vector3d tip_moment = Eigen::Vector3d::Zero();  ///< M_ee at the end-effector tip [N m]
  std::vector<Eigen::Vector3d> ring_force;   ///< F_i on ring i (index 0 = ring 1); empty = none [N]
  std::vector<Eigen::Vector3d> ring_moment;  ///< M_i on ring i; empty = none [N m]
  /// f_e: distributed force per unit length on 0 <= s <= lambda_n (e.g. weight) [N/m]
  Eigen::Vector3d distributed_force = Eigen::Vector3d::Zero();
  /// l_e: distributed moment per unit length [N m / m]
  Eigen::Vector3d distributed_moment = Eigen::Vector3d::Zero();
};

/// The conditions of one solve.
struct Conditions {
  Actuation actuation;
  std::optional<double> feed;           ///< stem length l [m]; default: the robot's
  std::optional<double> base_rotation;  ///< phi [rad]; default: the robot's
  Loads loads;
};

/// Conditions resolved against a robot: everything the ODE needs, in SI.
struct ResolvedConditions {
  std::vector<Eigen::Vector2d> alpha;   ///< alpha_i of docs/model.md §4 [rad]
  double feed = 0;                      ///< l [m]
  double base_rotation = 0;             ///< phi [rad]
  std::vector<Eigen::Vector3d> ring_force, ring_moment;  ///< per ring, size n, world
  Eigen::Vector3d tip_force = Eigen::Vector3d::Zero();
  Eigen::Vector3d tip_moment = Eigen::Vector3d::Zero();
  Eigen::Vector3d f_e = Eigen::Vector3d::Zero(), l_e = Eigen::Vector3d::Zero();
};

/// Checks `c` against `robot` and resolves it. Returns false and sets `error` (naming
/// the field, its value and the rule) if the input is invalid, e.g. wrong number of
/// segments, non-finite values, negative feed, or rod displacements that are not of the
/// differential form q = Q alpha (antagonistic commands are not modelled).
bool resolve_conditions(const Robot& robot, const Conditions& c, ResolvedConditions* out,
                        std::string* error);

/// alpha_i = sum_{k<=i} theta_k [-sin delta_k, cos delta_k] (docs/model.md §4).
std::vector<Eigen::Vector2d> alpha_from_configuration(const std::vector<double>& theta,
                                                      const std::vector<double>& delta);
/// Inverse of alpha_from_configuration: theta_i >= 0, delta_i in (-pi, pi].
void configuration_from_alpha(const std::vector<Eigen::Vector2d>& alpha,
                              std::vector<double>* theta, std::vector<double>* delta);
/// Rod displacements of segment i: q_i = Q_i alpha_i [m].
std::vector<Eigen::VectorXd> rod_displacements_from_alpha(const Robot& robot,
                                                          const std::vector<Eigen::Vector2d>& alpha);

}  // namespace vcmap
