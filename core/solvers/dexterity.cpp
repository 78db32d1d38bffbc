#include "core/solvers/dexterity.hpp"

#include <Eigen/Dense>
#include <cmath>
#include <limits>

namespace vcmap {

Dexterity dexterity(const Robot& robot, Workspace& ws, const FkSolution& sol, const FkOptions& opt) {
  Dexterity d;
  const int n = robot.num_segments(), N = robot.num_unknowns();
  if (!sol.summary.ok() || sol.x.size() != N || !sol.x.allFinite()) return d;
  Eigen::VectorXd r;
  Eigen::MatrixXd J, dtip;
  Pose tip;
  if (!shooting_jacobian_ad(robot, ws, sol.conditions, opt, sol.x, &r, &J, &tip, &dtip)) return d;
  // r(x, alpha) = 0 with dr_q,i/dalpha_i = -I (docs/model.md §6), so dx/dalpha = J^-1 E
  // with E the identity on the rod-length rows.
  Eigen::MatrixXd E = Eigen::MatrixXd::Zero(N, 2 * n);
  E.bottomRows(2 * n).setIdentity();
  const Eigen::PartialPivLU<Eigen::MatrixXd> lu(J);
  if (!(std::abs(lu.determinant()) > 0)) return d;
  d.jacobian = dtip * lu.solve(E);
  if (!d.jacobian.allFinite()) return d;
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(d.jacobian.topRows(3));
  const Eigen::VectorXd s = svd.singularValues();  // min(3, 2n) values, descending
  d.manipulability = s.prod();
  d.inverse_condition = s[0] > 0 ? s[s.size() - 1] / s[0] : 0.0;
  d.ok = true;
  return d;
}

Eigen::Vector3d principal_stiffness(const Eigen::Matrix<double, 6, 6>& C) {
  const Eigen::Matrix3d Cp = C.topLeftCorner<3, 3>();
  if (!Cp.allFinite()) return Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(0.5 * (Cp + Cp.transpose()));
  const Eigen::Vector3d c = es.eigenvalues();  // ascending compliance
  const double big = c.cwiseAbs().maxCoeff();
  Eigen::Vector3d k;
  // Ascending stiffness = descending compliance.
  for (int i = 0; i < 3; ++i) {
    const double ci = c[2 - i];
    k[i] = ci > 1e-12 * big ? 1.0 / ci : std::numeric_limits<double>::infinity();
  }
  return k;
}

}  // namespace vcmap
