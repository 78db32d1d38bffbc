// Dexterity of a converged VCM solve (docs/model.md §9.1): the actuation Jacobian (tip
// twist per unit actuation alpha, by the implicit function theorem on the shooting
// residual, as the DLS IK does), Yoshikawa's manipulability of its translational part
// and its inverse condition number; and the principal translational stiffnesses of the
// tip from its compliance (core/solvers/stiffness.hpp).
#pragma once

#include <Eigen/Core>

#include "core/solvers/fk.hpp"

namespace vcmap {

struct Dexterity {
  bool ok = false;
  /// d[p_tip; theta_tip] / d[alpha_1..alpha_n] (6 x 2n, world frame; m/rad, rad/rad).
  Eigen::MatrixXd jacobian;
  /// Product of the singular values of the translational part J_p (3 x 2n):
  /// sqrt(det(J_p J_p^T)) for 2n >= 3, sqrt(det(J_p^T J_p)) for one segment [m^k/rad^k].
  double manipulability = 0;
  /// sigma_min / sigma_max of J_p (0..1; 1 = isotropic).
  double inverse_condition = 0;
};

/// The dexterity of `sol` (a converged FK solution of `robot`), with one forward-mode AD
/// integration at the step count of `opt`. Not ok for a non-converged solve or a
/// singular shooting Jacobian.
Dexterity dexterity(const Robot& robot, Workspace& ws, const FkSolution& sol, const FkOptions& opt);

/// Principal translational stiffnesses [N/m], ascending: the inverses of the eigenvalues
/// of the symmetric part of the translational compliance block C_pp (3 x 3, the top-left
/// block of a 6 x 6 tip compliance); +inf along a rigid direction (eigenvalue <= 1e-12
/// of the largest), NaN when C is not finite.
Eigen::Vector3d principal_stiffness(const Eigen::Matrix<double, 6, 6>& C);

}  // namespace vcmap
