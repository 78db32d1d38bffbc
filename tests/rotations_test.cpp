// Rotations exact to round-off (issue 18, item 1): every integrator advances the frame as a
// unit quaternion normalised after each step (core/numerics/so3.hpp, docs/model.md §5.3),
// so every rotation a user reads (FK tip and rings, IK, CC, disk model, lumped rod) is
// orthonormal to 1e-12 at any step count, the scheme keeps 4th order, and the dual-number
// Jacobians stay the derivative of the discrete map.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <numbers>
#include <random>

#include "core/numerics/so3.hpp"
#include "core/paper/fig8.hpp"
#include "core/reference/disk_model.hpp"
#include "core/reference/lumped_rod.hpp"
#include "core/solvers/cc.hpp"
#include "core/solvers/fk.hpp"
#include "core/solvers/ik.hpp"

namespace vcmap {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;
constexpr double kGram = 9.80665e-3;  // [N]

/// max |R^T R - I| and |det R - 1|: 0 for a rotation.
double off_so3(const Eigen::Matrix3d& R) {
  const double orth = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  return std::max(orth, std::abs(R.determinant() - 1.0));
}

Conditions bend(std::vector<double> theta, std::vector<double> delta, double feed) {
  Conditions c;
  c.actuation = Actuation::configuration(std::move(theta), std::move(delta));
  c.feed = feed;
  return c;
}

/// The issue's case: max|R^T R - I| was 9.5e-7 with RK4 on R.
Conditions issue_case() {
  Conditions c = bend({120 * kDeg, 150 * kDeg}, {30 * kDeg, 200 * kDeg}, 80e-3);
  c.loads.tip_force = {0, 40 * kGram, 0};
  return c;
}

FkSolution fk(const Robot& robot, const Conditions& c, int steps,
              Integrator method = Integrator::rk4) {
  Workspace ws(robot);
  FkOptions o;
  o.steps_per_region = steps;
  o.integrator = method;
  o.tolerance = 1e-12;
  return solve_fk(robot, ws, c, nullptr, o);
}

TEST(Quaternion, RotationRoundTripAtAnyAngle) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int k = 0; k < 200; ++k) {
    const Eigen::Vector3d axis = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
    // Angles over [0, pi], with extra cases at 0 and near pi (Shepperd's other branches).
    const double angle = k < 10 ? 0.0 : k < 20 ? std::numbers::pi - 1e-9 * k : std::abs(u(rng)) * std::numbers::pi;
    const Eigen::Matrix3d R = Eigen::AngleAxisd(angle, axis).toRotationMatrix();
    const Vec4<double> q = quat_from_rotation(R);
    // A few ulps of 1 (2.2e-16 each): how the products round depends on the compiler's
    // contraction into FMAs (clang -O1 gave 1.1e-15 near pi, gcc -O2 below 1e-15).
    EXPECT_NEAR(q.norm(), 1.0, 4e-15);
    EXPECT_LT((quat_to_rotation(q) - R).cwiseAbs().maxCoeff(), 4e-15) << "angle " << angle;
  }
}

TEST(Quaternion, RateIsTheQuaternionFormOfRHatU) {
  // d/ds R(q(s)) = R(q) hat(u) when q' = quat_rate(q, u): central differences of R(q + e q').
  const Eigen::Matrix3d R = Eigen::AngleAxisd(1.1, Eigen::Vector3d(1, -2, 0.5).normalized()).toRotationMatrix();
  const Vec4<double> q = quat_from_rotation(R);
  const Eigen::Vector3d u(0.7, -1.3, 2.1);
  const Vec4<double> dq = quat_rate(q, u);
  EXPECT_NEAR(q.dot(dq), 0.0, 1e-15);  // tangent to the unit sphere
  const double e = 1e-6;
  const Eigen::Matrix3d dR = (quat_to_rotation<double>(q + e * dq) - quat_to_rotation<double>(q - e * dq)) / (2 * e);
  EXPECT_LT((dR - R * hat(u)).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(ExactRotations, FkTipAndRingsAreRotationsAtEveryStepCount) {
  const Robot robot(paper_robot_spec());
  for (int steps : {4, 16, 64, 400}) {
    for (Integrator m : {Integrator::rk4, Integrator::euler}) {
      const FkSolution s = fk(robot, issue_case(), steps, m);
      ASSERT_TRUE(s.summary.ok()) << s.summary.message;
      EXPECT_LT(off_so3(s.tip.R), 1e-12) << steps << " steps";
      for (const Pose& r : s.rings) EXPECT_LT(off_so3(r.R), 1e-12) << steps << " steps";
    }
  }
}

/// Tip position error and tip rotation error against a fine reference.
struct TipError {
  double p, angle;
};
TipError tip_error(const Robot& robot, const Conditions& c, int steps, const FkSolution& ref) {
  const FkSolution s = fk(robot, c, steps);
  EXPECT_TRUE(s.summary.ok()) << s.summary.message;
  return {(s.tip.p - ref.tip.p).norm(), rotation_angle_between(s.tip.R, ref.tip.R)};
}

TEST(ExactRotations, SchemeIsFourthOrderInPositionAndRotation) {
  const Robot robot(paper_robot_spec());
  const Conditions c = issue_case();
  const FkSolution ref = fk(robot, c, 1024);
  ASSERT_TRUE(ref.summary.ok());
  const TipError e8 = tip_error(robot, c, 8, ref), e16 = tip_error(robot, c, 16, ref),
                 e32 = tip_error(robot, c, 32, ref);
  EXPECT_NEAR(std::log2(e8.p / e16.p), 4.0, 0.3);
  EXPECT_NEAR(std::log2(e16.p / e32.p), 4.0, 0.3);
  EXPECT_NEAR(std::log2(e8.angle / e16.angle), 4.0, 0.3);
  EXPECT_NEAR(std::log2(e16.angle / e32.angle), 4.0, 0.3);
}

TEST(ExactRotations, DualJacobianIsTheDerivativeOfTheCoarseDiscreteMap) {
  // At 3 steps per region the discrete map is far from the continuum; the AD Jacobian must
  // still match central differences of that map (normalisation included).
  const Robot robot(paper_robot_spec());
  Workspace ws(robot);
  ResolvedConditions rc;
  std::string err;
  ASSERT_TRUE(resolve_conditions(robot, issue_case(), &rc, &err)) << err;
  FkOptions o;
  o.steps_per_region = 3;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  Eigen::VectorXd z(10);
  for (int k = 0; k < 10; ++k) z[k] = 0.5 * u(rng);
  const Eigen::VectorXd x = z.cwiseProduct(ws.xscale);
  Eigen::VectorXd r;
  Eigen::MatrixXd J;
  ASSERT_TRUE(shooting_jacobian_ad(robot, ws, rc, o, x, &r, &J, nullptr, nullptr));
  for (int col = 0; col < 10; ++col) {
    const double h = 1e-5 * ws.xscale[col];
    Eigen::VectorXd xp = x, xm = x, rp, rm;
    xp[col] += h;
    xm[col] -= h;
    ASSERT_TRUE(shooting_residual(robot, ws, rc, o, xp, &rp, nullptr, nullptr));
    ASSERT_TRUE(shooting_residual(robot, ws, rc, o, xm, &rm, nullptr, nullptr));
    const Eigen::VectorXd diff = ((rp - rm) / (2 * h) - J.col(col)).cwiseQuotient(ws.rscale) * ws.xscale[col];
    const Eigen::VectorXd mag = J.col(col).cwiseQuotient(ws.rscale) * ws.xscale[col];
    EXPECT_LT(diff.cwiseAbs().maxCoeff(), 1e-7 * std::max(1.0, mag.cwiseAbs().maxCoeff())) << "column " << col;
  }
}

TEST(ExactRotations, IkReachedPoseIsARotation) {
  const Robot robot(paper_robot_spec());
  const FkSolution ref = fk(robot, issue_case(), 16);
  ASSERT_TRUE(ref.summary.ok());
  IkWorkspace ws(robot);
  IkConditions c;
  c.target.p = ref.tip.p;
  c.target.R = ref.tip.R;
  c.loads = issue_case().loads;
  for (bool refine : {false, true}) {
    IkOptions o;
    o.refine = refine;
    const IkSolution s = solve_ik(robot, ws, c, nullptr, o);
    ASSERT_TRUE(s.summary.ok()) << s.summary.message;
    EXPECT_LT(off_so3(s.reached.R), 1e-12);
    EXPECT_LT(rotation_angle_between(s.reached.R, c.target.R), 1e-6);
  }
}

TEST(ExactRotations, CcTipAndRingsAreRotations) {
  const Robot robot(paper_robot_spec());
  CcSolution cc;
  std::string err;
  ASSERT_TRUE(solve_cc(robot, issue_case(), &cc, &err)) << err;
  EXPECT_LT(off_so3(cc.tip.R), 1e-12);
  for (const Pose& r : cc.rings) EXPECT_LT(off_so3(r.R), 1e-12);
}

TEST(ExactRotations, DiskModelAndLumpedRodFramesAreRotations) {
  const Robot robot(fig8_robot_spec());
  Conditions c;
  c.actuation = Actuation::configuration({90 * kDeg}, {0});
  c.loads.tip_force = Eigen::Vector3d(0, 0.02, 0);
  FkOptions fo;
  DiskOptions dopt;
  dopt.max_step = 0.8e-3;
  DiskComparison cmp;
  std::string err;
  ASSERT_TRUE(compare_disks_vcm(robot, c, DiskLayout{{3}}, fo, dopt, 5, &cmp, &err)) << err;
  ASSERT_TRUE(cmp.ok()) << cmp.disks.summary.message;
  EXPECT_LT(off_so3(cmp.disks.tip.R), 1e-12);
  for (const Pose& d : cmp.disks.disks) EXPECT_LT(off_so3(d.R), 1e-12);

  const LumpedRod rod = lumped_rod_of_segment(robot, 0);
  LumpedRodLoads ld;
  ld.tip_force = Eigen::Vector3d(0.01, 0.02, 0);
  ld.tip_moment = Eigen::Vector3d(0, 0, 1e-3);  // twist: u_z != 0 in the lumped rod
  const Eigen::Matrix3d R0 = Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const LumpedRodSolution s = solve_lumped_rod(rod, R0, ld, LumpedRodOptions{});
  ASSERT_TRUE(s.summary.ok()) << s.summary.message;
  EXPECT_LT(off_so3(s.tip.R), 1e-12);
}

}  // namespace
}  // namespace vcmap
