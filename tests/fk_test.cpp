// Physics checks of the VCM forward kinematics (docs/model.md §13).
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <numbers>
#include <random>

#include "core/model/vcm.hpp"
#include "core/solvers/cc.hpp"
#include "core/solvers/fk.hpp"
#include "core/model/robot.hpp"

namespace vcmap {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

RobotSpec single_segment(int rods, double L = 43e-3, double Lall = 543e-3, double rho = 0.85e-3,
                         double d = 0.37e-3) {
  RobotSpec s;
  SegmentSpec seg;
  seg.length = L;
  seg.rod_total_length = Lall;
  seg.material.diameter = d;
  for (int j = 0; j < rods; ++j) seg.rods.push_back({2 * std::numbers::pi * j / rods, rho});
  s.segments.push_back(seg);
  return s;
}

/// A robot of n segments with `rods` evenly spaced rods each, rods of segment i rotated
/// by i * 360/(n rods) deg so that no two coincide.
RobotSpec multi_segment(int n, int rods, double d) {
  RobotSpec s;
  for (int i = 0; i < n; ++i) {
    SegmentSpec seg;
    seg.length = (40.0 - 10.0 * i) * 1e-3;
    seg.rod_total_length = 0.5 + 0.03 * i;
    seg.material.diameter = d;
    for (int j = 0; j < rods; ++j) {
      seg.rods.push_back({2 * std::numbers::pi * (j + double(i) / n) / rods, 1.2e-3});
    }
    s.segments.push_back(seg);
  }
  s.end_effector_length = 5e-3;
  return s;
}

FkOptions fine_options(int steps = 400) {
  FkOptions o;
  o.steps_per_region = steps;
  o.tolerance = 1e-12;
  return o;
}

Conditions bend(std::vector<double> theta, std::vector<double> delta) {
  Conditions c;
  c.actuation = Actuation::configuration(std::move(theta), std::move(delta));
  return c;
}

TEST(FkStraight, ZeroActuationGivesStraightRobot) {
  const Robot robot(paper_robot_spec());
  Workspace ws(robot);
  Conditions c = bend({0, 0}, {0, 0});
  c.feed = 40e-3;
  const FkSolution sol = solve_fk(robot, ws, c, nullptr, FkOptions{});
  ASSERT_TRUE(sol.summary.ok()) << sol.summary.message;
  const double Ltot = 40e-3 + 43e-3 + 25e-3 + 10e-3;
  EXPECT_NEAR((sol.tip.p - Eigen::Vector3d(0, 0, Ltot)).norm(), 0.0, 1e-15);
  EXPECT_NEAR((sol.tip.R - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-15);
  EXPECT_LT(sol.n0.norm() + sol.m0.norm(), 1e-15);
}

/// docs/model.md §13: theta_VC = theta_CC cL / (1 + cL), c = EA rho^2 / (2 EI L_all).
class ClosedForm : public ::testing::TestWithParam<int> {};

TEST_P(ClosedForm, SingleSegmentArcMatchesClosedForm) {
  const int rods = GetParam();
  RobotSpec spec = single_segment(rods);
  spec.end_effector_length = 10e-3;
  const Robot robot(spec);
  Workspace ws(robot);
  const SegmentConstants& k = robot.segment(0);
  const double rho = 0.85e-3, L = 43e-3, Lall = 543e-3;
  const double c = k.EA * rho * rho / (2 * k.EI * Lall);
  for (double theta_deg : {5.0, 30.0, 60.0, 90.0, 120.0}) {
    for (double delta_deg : {0.0, 37.0, -150.0}) {
      const double theta = theta_deg * kDeg, delta = delta_deg * kDeg;
      const double theta_vc = theta * c * L / (1 + c * L);
      Pose expect = cc_arc(theta_vc, delta, L);
      expect.p += expect.R.col(2) * 10e-3;
      const Conditions cond = bend({theta}, {delta});
      const FkSolution fine = solve_fk(robot, ws, cond, nullptr, fine_options());
      ASSERT_TRUE(fine.summary.ok()) << fine.summary.message;
      EXPECT_LT((fine.tip.p - expect.p).norm(), 1e-9 * (L + 10e-3))
          << "theta " << theta_deg << " delta " << delta_deg;
      EXPECT_LT(rotation_angle_between(fine.tip.R, expect.R), 1e-9 * theta_vc + 1e-14);
      const FkSolution coarse = solve_fk(robot, ws, cond, nullptr, FkOptions{});
      ASSERT_TRUE(coarse.summary.ok()) << coarse.summary.message;
      EXPECT_LT((coarse.tip.p - expect.p).norm(), 1e-6) << "default step, theta " << theta_deg;
    }
  }
}
INSTANTIATE_TEST_SUITE_P(Rods, ClosedForm, ::testing::Values(4, 6));

/// Rigid-rod limit: with no load the VCM depends on EA and EI only through
/// c = EA rho^2 / (2 EI L_all) = 8 rho^2 / (d^2 L_all); thinner rods (same rho) take
/// c -> inf exactly as EA -> inf would, and the VCM must approach CC like 1/c ~ d^2.
class RigidLimit : public ::testing::TestWithParam<int> {};

TEST_P(RigidLimit, VcmTendsToCcAsRodsBecomeRigid) {
  const int n = GetParam();
  std::vector<double> theta, delta;
  for (int i = 0; i < n; ++i) {
    theta.push_back((50.0 - 15.0 * i) * kDeg);
    delta.push_back((20.0 + 100.0 * i) * kDeg);
  }
  const Conditions cond = bend(theta, delta);
  double prev = -1;
  for (double d : {0.4e-3, 0.1e-3, 0.025e-3, 0.00625e-3, 0.0015625e-3}) {
    const Robot robot(multi_segment(n, 4, d));
    Workspace ws(robot);
    const FkSolution vc = solve_fk(robot, ws, cond, nullptr, fine_options(200));
    ASSERT_TRUE(vc.summary.ok()) << vc.summary.message;
    CcSolution cc;
    std::string err;
    ASSERT_TRUE(solve_cc(robot, cond, &cc, &err)) << err;
    const double e = (vc.tip.p - cc.tip.p).norm();
    if (prev > 0 && d < 0.1e-3) {
      EXPECT_NEAR(prev / e, 16.0, 1.0) << "d = " << d;  // 1/c scales like d^2
    }
    std::printf("d = %g m: |p_VC - p_CC| = %g m\n", d, e);
    prev = e;
  }
  EXPECT_LT(prev, 3e-7);  // c L ~ 1e5 at the thinnest rods: CC within 0.3 um
}
INSTANTIATE_TEST_SUITE_P(Segments, RigidLimit, ::testing::Values(2, 3));

TEST(FkEquilibrium, BaseForceAndMomentBalanceAllExternalLoads) {
  // n' = -f_e is integrated in the world frame, where RK4 is exact for it: the base force
  // balances the loads to round-off at any step count, not only at fine steps.
  const Robot robot(paper_robot_spec());
  Workspace ws(robot);
  Conditions c = bend({40 * kDeg, 70 * kDeg}, {10 * kDeg, 200 * kDeg});
  c.feed = 40e-3;
  c.base_rotation = 25 * kDeg;
  c.loads.tip_force = {0.05, 0.2, -0.1};
  c.loads.tip_moment = {0.001, -0.002, 0.0005};
  c.loads.ring_force = {Eigen::Vector3d(0.1, 0, 0.02), Eigen::Vector3d(0, -0.05, 0.03)};
  c.loads.ring_moment = {Eigen::Vector3d(0, 0.001, 0), Eigen::Vector3d(0.0005, 0, 0)};
  c.loads.distributed_force = {0, 0.3, 0};  // [N/m]
  const double flex = 40e-3 + 68e-3;
  const Eigen::Vector3d total = c.loads.tip_force + c.loads.ring_force[0] + c.loads.ring_force[1] +
                                c.loads.distributed_force * flex;
  for (const int steps : {4, 16, 200}) {
    const FkSolution sol = solve_fk(robot, ws, c, nullptr, fine_options(steps));
    ASSERT_TRUE(sol.summary.ok()) << steps << " steps: " << sol.summary.message;
    EXPECT_LT((sol.n0 - total).norm(), 1e-12 * total.norm()) << steps << " steps";
  }
}

TEST(VcmRhs, BodyFrameMomentRateIsTheWorldBalanceLaw) {
  // rhs() integrates mb = R^T m. Its rate must be the world law (eq. 20)
  // m' = -p' x n - l_e - R (u x sum r x f) seen through m' = (R mb)' = R (u x mb + mb').
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    RegionParams<double> P;
    P.bending = 0.02 * (1.5 + U(rng));
    P.shear = 300.0 * (1.5 + U(rng));
    P.inv_bending = 1.0 / P.bending;
    P.half_inv_bending = 0.5 / P.bending;
    P.inv_shear = 1.0 / P.shear;
    P.b_xy = Eigen::Vector2d(U(rng), U(rng)) * 0.01;
    P.g_rsum = Eigen::Vector2d(U(rng), U(rng)) * 0.2;
    P.f_e = Eigen::Vector3d(U(rng), U(rng), U(rng));
    P.l_e = trial % 2 ? Eigen::Vector3d(Eigen::Vector3d(U(rng), U(rng), U(rng)) * 0.01) : Eigen::Vector3d::Zero();
    P.has_l_e = !P.l_e.isZero(0.0);
    State<double> y;
    y.p = Eigen::Vector3d(U(rng), U(rng), U(rng));
    const Eigen::Quaterniond q = Eigen::Quaterniond(U(rng), U(rng), U(rng), U(rng)).normalized();
    y.set_rotation(q.toRotationMatrix());
    const Eigen::Vector3d n_w(U(rng), U(rng), U(rng)), m_w = Eigen::Vector3d(U(rng), U(rng), U(rng)) * 0.01;
    y.set_world_load(n_w, m_w);
    y.U.setZero();
    State<double> dy;
    rhs(P, y, &dy);
    const Eigen::Matrix3d& R = y.R;
    const Eigen::Vector3d nb = R.transpose() * n_w, mb = R.transpose() * m_w;
    const Eigen::Vector3d v(nb.x() / P.shear, nb.y() / P.shear, 1.0);
    const Eigen::Vector3d u(mb.x() / P.bending, mb.y() / P.bending, 0.0);
    const Eigen::Vector3d dp = R * v;
    const Eigen::Vector3d b = rod_moment_body(P, v);
    const Eigen::Vector3d dm_world = -dp.cross(n_w) - P.l_e - R * u.cross(b);
    EXPECT_LT((R * (u.cross(y.mb) + dy.mb) - dm_world).norm(), 1e-13 * (1.0 + dm_world.norm())) << trial;
    EXPECT_LT((dy.p - dp).norm(), 1e-14) << trial;
    EXPECT_EQ(dy.n, Eigen::Vector3d(-P.f_e)) << trial;
    EXPECT_LT((dy.U - u.head<2>()).norm(), 1e-12 * u.norm()) << trial;
    EXPECT_LT((y.m_world() - m_w).norm(), 1e-15) << trial;
  }
}

TEST(FkEquilibrium, TotalBaseMomentEqualsMomentOfTipLoad) {
  // No distributed or ring loads: m(0) + R0 sum r x f = p_tip x F + M.
  const Robot robot(paper_robot_spec());
  Workspace ws(robot);
  Conditions c = bend({60 * kDeg, 30 * kDeg}, {90 * kDeg, -45 * kDeg});
  c.feed = 20e-3;
  c.loads.tip_force = {0.1, -0.2, 0.05};
  c.loads.tip_moment = {0.002, 0.0, -0.001};
  const FkSolution sol = solve_fk(robot, ws, c, nullptr, fine_options(200));
  ASSERT_TRUE(sol.summary.ok()) << sol.summary.message;
  Eigen::Vector3d b = Eigen::Vector3d::Zero();  // body-frame sum over all rods at s = 0
  for (int k = 0; k < 2; ++k) {
    const SegmentConstants& s = robot.segment(k);
    b.head<2>() += s.EA * s.W * sol.mu[k];
  }
  const Eigen::Vector3d total = sol.m0 + b;  // R0 = I
  const Eigen::Vector3d expect = sol.tip.p.cross(c.loads.tip_force) + c.loads.tip_moment;
  EXPECT_LT((total - expect).norm(), 1e-10 * expect.norm());
}

TEST(FkEquilibrium, TotalBaseMomentBalancesADistributedMoment) {
  // The distributed moment enters the body-frame moment rate as -R^T l_e (docs/model.md
  // §5.3): over the whole flexible length it adds l_e (feed + sum L_i) to the base moment,
  // m(0) + R0 sum r x f = p_tip x F + M + l_e (feed + sum L_i).
  const Robot robot(paper_robot_spec());
  Workspace ws(robot);
  Conditions c = bend({50 * kDeg, 70 * kDeg}, {20 * kDeg, 160 * kDeg});
  c.feed = 20e-3;
  c.loads.tip_force = {0.05, 0.1, -0.05};
  c.loads.distributed_moment = {0.02, -0.03, 0.01};  // [N m/m]
  const FkSolution sol = solve_fk(robot, ws, c, nullptr, fine_options(200));
  ASSERT_TRUE(sol.summary.ok()) << sol.summary.message;
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (int k = 0; k < 2; ++k) {
    const SegmentConstants& s = robot.segment(k);
    b.head<2>() += s.EA * s.W * sol.mu[k];
  }
  const double flex = 20e-3 + 68e-3;
  const Eigen::Vector3d total = sol.m0 + b;  // R0 = I
  const Eigen::Vector3d expect = sol.tip.p.cross(c.loads.tip_force) + c.loads.distributed_moment * flex;
  EXPECT_LT((total - expect).norm(), 1e-9 * expect.norm());
  // And the moment changes the shape: without it the tip moves by more than 1 mm.
  Conditions c0 = c;
  c0.loads.distributed_moment.setZero();
  const FkSolution sol0 = solve_fk(robot, ws, c0, nullptr, fine_options(200));
  ASSERT_TRUE(sol0.summary.ok());
  EXPECT_GT((sol.tip.p - sol0.tip.p).norm(), 1e-3);
}

double tip_error(const Robot& robot, const Conditions& c, Integrator method, int steps,
                 const Eigen::Vector3d& ref) {
  Workspace ws(robot);
  FkOptions o = fine_options(steps);
  o.integrator = method;
  const FkSolution sol = solve_fk(robot, ws, c, nullptr, o);
  EXPECT_TRUE(sol.summary.ok()) << sol.summary.message;
  return (sol.tip.p - ref).norm();
}

TEST(FkConvergence, Rk4IsFourthOrderAndEulerFirstOrder) {
  const Robot robot(paper_robot_spec());
  Conditions c = bend({70 * kDeg, 50 * kDeg}, {30 * kDeg, 160 * kDeg});
  c.feed = 40e-3;
  c.loads.tip_force = {0, 0.196, 0};  // 20 g along +y_w
  Workspace ws(robot);
  const FkSolution ref = solve_fk(robot, ws, c, nullptr, fine_options(2000));
  ASSERT_TRUE(ref.summary.ok());
  const double e1 = tip_error(robot, c, Integrator::rk4, 8, ref.tip.p);
  const double e2 = tip_error(robot, c, Integrator::rk4, 16, ref.tip.p);
  const double order_rk4 = std::log2(e1 / e2);
  EXPECT_NEAR(order_rk4, 4.0, 0.3);
  const double f1 = tip_error(robot, c, Integrator::euler, 400, ref.tip.p);
  const double f2 = tip_error(robot, c, Integrator::euler, 800, ref.tip.p);
  EXPECT_NEAR(std::log2(f1 / f2), 1.0, 0.1);
}

TEST(FkJacobian, AutomaticDifferentiationMatchesCentralDifferences) {
  const Robot robot(paper_robot_spec());
  Workspace ws(robot);
  Conditions c = bend({50 * kDeg, 80 * kDeg}, {-20 * kDeg, 120 * kDeg});
  c.feed = 40e-3;
  c.loads.tip_force = {0.1, 0.05, -0.02};
  ResolvedConditions rc;
  std::string err;
  ASSERT_TRUE(resolve_conditions(robot, c, &rc, &err));
  FkOptions o;
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> u(-1, 1);
  Eigen::VectorXd z(10);
  for (int k = 0; k < 10; ++k) z[k] = 0.5 * u(rng);
  const Eigen::VectorXd x = z.cwiseProduct(ws.xscale);
  Eigen::VectorXd r;
  Eigen::MatrixXd J;
  ASSERT_TRUE(shooting_jacobian_ad(robot, ws, rc, o, x, &r, &J, nullptr, nullptr));
  Eigen::VectorXd r0;
  ASSERT_TRUE(shooting_residual(robot, ws, rc, o, x, &r0, nullptr, nullptr));
  EXPECT_LT((r - r0).cwiseQuotient(ws.rscale).cwiseAbs().maxCoeff(), 1e-14);
  for (int col = 0; col < 10; ++col) {
    const double h = 1e-5 * ws.xscale[col];
    Eigen::VectorXd xp = x, xm = x, rp, rm;
    xp[col] += h;
    xm[col] -= h;
    shooting_residual(robot, ws, rc, o, xp, &rp, nullptr, nullptr);
    shooting_residual(robot, ws, rc, o, xm, &rm, nullptr, nullptr);
    const Eigen::VectorXd fd = (rp - rm) / (2 * h);
    const Eigen::VectorXd ad = J.col(col);
    const Eigen::VectorXd diff = (fd - ad).cwiseQuotient(ws.rscale) * ws.xscale[col];
    const Eigen::VectorXd mag = ad.cwiseQuotient(ws.rscale) * ws.xscale[col];
    EXPECT_LT(diff.cwiseAbs().maxCoeff(), 1e-7 * std::max(1.0, mag.cwiseAbs().maxCoeff()))
        << "column " << col;
  }
}

TEST(FkWarmStart, WarmAndColdSolvesAgree) {
  const Robot robot(paper_robot_spec());
  Workspace ws(robot);
  Conditions c = bend({60 * kDeg, 40 * kDeg}, {0, 90 * kDeg});
  c.feed = 40e-3;
  c.loads.tip_force = {0, 0.196, 0};
  FkSolution prev = solve_fk(robot, ws, c, nullptr, FkOptions{});
  ASSERT_TRUE(prev.summary.ok());
  for (int k = 1; k <= 10; ++k) {
    c.actuation.theta[0] = (60.0 + k) * kDeg;
    const FkGuess g = prev.as_guess();
    const FkSolution warm = solve_fk(robot, ws, c, &g, FkOptions{});
    const FkSolution cold = solve_fk(robot, ws, c, nullptr, FkOptions{});
    ASSERT_TRUE(warm.summary.ok()) << warm.summary.message;
    ASSERT_TRUE(cold.summary.ok()) << cold.summary.message;
    // Both stop at a scaled residual <= tolerance; the tip then agrees to about
    // tolerance x length (a rad-scale residual moves the tip by at most that much).
    EXPECT_LT((warm.tip.p - cold.tip.p).norm(), 10 * FkOptions{}.tolerance * total_length(robot, 40e-3));
    EXPECT_LT(warm.summary.jacobian_evaluations, cold.summary.jacobian_evaluations);
    prev = warm;
  }
}

TEST(FkWarmStart, AGuessFromAnotherStepCountIsSolvedAgain) {
  // A guess carries its residual, which belongs to its own discretisation. Warm-started
  // from a 4096-step solution, a 16-step (or Euler) solve must still solve its own
  // equations: the tip of the cold solve, not the 4096-step tip (vcmap convergence).
  const Robot robot(paper_robot_spec());
  Workspace ws(robot);
  Conditions c = bend({120 * kDeg, 150 * kDeg}, {30 * kDeg, 200 * kDeg});
  c.feed = 80e-3;
  c.loads.tip_force = {0, 0.392, 0};
  FkOptions fine;
  fine.steps_per_region = 4096;
  fine.tolerance = 1e-12;
  const FkSolution ref = solve_fk(robot, ws, c, nullptr, fine);
  ASSERT_TRUE(ref.summary.ok()) << ref.summary.message;
  EXPECT_EQ(ref.steps_per_region, 4096);
  for (const Integrator method : {Integrator::rk4, Integrator::euler}) {
    FkOptions o = fine;
    o.integrator = method;
    o.steps_per_region = method == Integrator::rk4 ? 16 : 640;
    o.tolerance = 1e-10;  // Euler's round-off floor is above 1e-12
    const FkGuess g = ref.as_guess();
    const FkSolution warm = solve_fk(robot, ws, c, &g, o);
    const FkSolution cold = solve_fk(robot, ws, c, nullptr, o);
    ASSERT_TRUE(warm.summary.ok()) << warm.summary.message;
    ASSERT_TRUE(cold.summary.ok()) << cold.summary.message;
    EXPECT_LT((warm.tip.p - cold.tip.p).norm(), 1e-9) << o.steps_per_region << " steps";
    // The discretisation error (2.6e-8 m at 16 RK4 steps) is above that: the solve did
    // not stop at the guess.
    EXPECT_GT((warm.tip.p - ref.tip.p).norm(), 1e-8) << o.steps_per_region << " steps";
    EXPECT_GT(warm.summary.iterations, 0);
  }
}

TEST(FkActuation, RodDisplacementsAndConfigurationGiveTheSameSolve) {
  const Robot robot(paper_robot_spec());
  Workspace ws(robot);
  const Conditions a = bend({45 * kDeg, 60 * kDeg}, {30 * kDeg, -100 * kDeg});
  ResolvedConditions rc;
  std::string err;
  ASSERT_TRUE(resolve_conditions(robot, a, &rc, &err));
  Conditions b = a;
  b.actuation = Actuation::rods(rod_displacements_from_alpha(robot, rc.alpha));
  const FkSolution sa = solve_fk(robot, ws, a, nullptr, FkOptions{});
  const FkSolution sb = solve_fk(robot, ws, b, nullptr, FkOptions{});
  ASSERT_TRUE(sa.summary.ok() && sb.summary.ok());
  EXPECT_LT((sa.tip.p - sb.tip.p).norm(), 1e-12);
  // Rods on the inside of the bend get shorter: segment 1 bends towards delta = 30 deg.
  const Eigen::VectorXd q1 = rod_displacements_from_alpha(robot, rc.alpha)[0];
  EXPECT_LT(q1[0], 0);  // rod at 0 deg is inside a bend towards 30 deg
  std::vector<double> th, de;
  configuration_from_alpha(rc.alpha, &th, &de);
  EXPECT_NEAR(th[0], 45 * kDeg, 1e-14);
  EXPECT_NEAR(de[1], -100 * kDeg, 1e-14);
}

TEST(FkInvalid, BadInputsAreStatusesNotExceptions) {
  const Robot robot(paper_robot_spec());
  Workspace ws(robot);
  Conditions c = bend({0.1}, {0.0});  // one value for two segments
  FkSolution s = solve_fk(robot, ws, c, nullptr, FkOptions{});
  EXPECT_EQ(s.summary.status, SolveStatus::invalid_input);
  EXPECT_NE(s.summary.message.find("one value per segment"), std::string::npos);

  Conditions q;  // all rods pulled by 1 mm: not differential
  q.actuation = Actuation::rods({Eigen::VectorXd::Constant(4, -1e-3), Eigen::VectorXd::Zero(4)});
  s = solve_fk(robot, ws, q, nullptr, FkOptions{});
  EXPECT_EQ(s.summary.status, SolveStatus::invalid_input);
  EXPECT_NE(s.summary.message.find("antagonistic"), std::string::npos);

  Conditions f = bend({0.1, 0.2}, {0, 0});
  f.feed = -1e-3;
  EXPECT_EQ(solve_fk(robot, ws, f, nullptr, FkOptions{}).summary.status, SolveStatus::invalid_input);
  f.feed = 0;
  f.loads.tip_force = {std::nan(""), 0, 0};
  EXPECT_EQ(solve_fk(robot, ws, f, nullptr, FkOptions{}).summary.status, SolveStatus::invalid_input);

  FkOptions o;
  o.steps_per_region = 0;
  s = solve_fk(robot, ws, bend({0.1, 0.2}, {0, 0}), nullptr, o);
  EXPECT_EQ(s.summary.status, SolveStatus::invalid_input);
  EXPECT_NE(s.summary.message.find("steps_per_region"), std::string::npos);
}

TEST(FkRobustness, AbsurdInputEndsBoundedWithVerifiedResultOrStatus) {
  const Robot robot(paper_robot_spec());
  Workspace ws(robot);
  Conditions c = bend({400 * kDeg, 400 * kDeg}, {0, 180 * kDeg});
  c.feed = 80e-3;
  c.loads.tip_force = {50, 0, -50};
  FkOptions o;
  const FkSolution s = solve_fk(robot, ws, c, nullptr, o);
  // Bounded work: the iteration budget holds (ctest's timeout guards against a hang).
  EXPECT_LE(s.summary.iterations, o.max_iterations);
  EXPECT_LE(s.summary.integrations, 2 * o.max_iterations + 2);
  if (s.summary.ok()) {
    // A claimed solution must verify: re-evaluate its residual independently.
    ResolvedConditions rc;
    std::string err;
    ASSERT_TRUE(resolve_conditions(robot, c, &rc, &err));
    Eigen::VectorXd r;
    ASSERT_TRUE(shooting_residual(robot, ws, rc, o, s.x, &r, nullptr, nullptr));
    EXPECT_LE(r.cwiseQuotient(ws.rscale).cwiseAbs().maxCoeff(), o.tolerance);
    EXPECT_TRUE(s.tip.p.allFinite());
  } else {
    EXPECT_NE(s.summary.status, SolveStatus::invalid_input);
    EXPECT_FALSE(s.summary.message.empty());
  }
}

TEST(FkOutputs, ShapeSamplesEndAtTipAndAssumptionThreeIsSmall) {
  const Robot robot(paper_robot_spec());
  Workspace ws(robot);
  Conditions c = bend({60 * kDeg, 90 * kDeg}, {0, 180 * kDeg});
  c.feed = 40e-3;
  FkOutputs out;
  for (int k = 0; k <= 50; ++k) out.shape_samples.push_back(k / 50.0);
  out.assumption3 = true;
  const FkSolution s = solve_fk(robot, ws, c, nullptr, FkOptions{}, out);
  ASSERT_TRUE(s.summary.ok());
  EXPECT_LT(s.shape.front().norm(), 1e-15);
  EXPECT_LT((s.shape.back() - s.tip.p).norm(), 1e-12);
  // Consecutive samples are at most the arc length apart (the axis is inextensible).
  const double ds = total_length(robot, 40e-3) / 50;
  for (int k = 1; k <= 50; ++k) EXPECT_LE((s.shape[k] - s.shape[k - 1]).norm(), ds * (1 + 1e-6));
  // Evenly spaced rods: first-order terms cancel, the error is O((|u| rho)^2) (docs/model.md §5.5).
  EXPECT_GT(s.assumption3_error, 0);
  EXPECT_LT(s.assumption3_error, 1e-3);
  // Rings coincide with the shape at their arc lengths.
  const FkOutputs ring_out{{(40e-3 + 43e-3) / total_length(robot, 40e-3)}, false};
  const FkSolution s2 = solve_fk(robot, ws, c, nullptr, FkOptions{}, ring_out);
  EXPECT_LT((s2.shape[0] - s2.rings[0].p).norm(), 1e-9);
}

TEST(Cc, ArcIsExactAndStraightLimitIsSmooth) {
  const Pose a = cc_arc(std::numbers::pi / 2, 0, 1.0);
  EXPECT_NEAR(a.p.x(), 2 / std::numbers::pi, 1e-15);
  EXPECT_NEAR(a.p.z(), 2 / std::numbers::pi, 1e-15);
  const Pose b = cc_arc(1e-9, 0.3, 1.0);
  EXPECT_NEAR(b.p.z(), 1.0, 1e-15);
  EXPECT_NEAR(b.p.x(), 0.5e-9 * std::cos(0.3), 1e-20);
}

TEST(Cc, ShapeSamplesAreTheArcPositionsOfTheirSegments) {
  // solve_cc's shape samples: the base axis, then p_i + R_i cc_arc(theta_i, delta_i, L_i,
  // s / L_i).p from the start frame of their segment, then the rigid end effector, bit for
  // bit (the samples skip the arc's rotation and take cos/sin(delta_i) once per segment).
  const Robot robot(multi_segment(3, 4, 0.4e-3));
  std::mt19937 gen(7);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<double> sigma;
  for (int k = 0; k <= 60; ++k) sigma.push_back(k / 60.0);
  for (int k = 0; k < 40; ++k) sigma.push_back(u(gen));
  sigma.push_back(-0.1);
  sigma.push_back(1.2);
  for (int rep = 0; rep < 20; ++rep) {
    std::vector<double> theta, delta;
    for (int i = 0; i < robot.num_segments(); ++i) {
      theta.push_back(rep == 0 ? 1e-6 * u(gen) : 2 * u(gen));  // rep 0: the series branch
      delta.push_back(7 * u(gen) - 3.5);
    }
    Conditions c = bend(theta, delta);
    const double feed = 0.05 * u(gen), phi = 6 * u(gen) - 3;
    c.feed = feed;
    c.base_rotation = phi;
    CcSolution cc;
    std::string err;
    ASSERT_TRUE(solve_cc(robot, c, &cc, &err, sigma)) << err;
    ASSERT_EQ(cc.shape.size(), sigma.size());
    const Eigen::Matrix3d R0 = Eigen::AngleAxisd(phi, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    const double Ltot = total_length(robot, feed);
    for (std::size_t q = 0; q < sigma.size(); ++q) {
      double s = std::clamp(sigma[q], 0.0, 1.0) * Ltot;
      Eigen::Vector3d expect;
      if (s <= feed) {
        expect = R0.col(2) * s;
      } else {
        s -= feed;
        int i = 0;
        for (; i < robot.num_segments() && s > robot.region(i + 1).length; ++i) s -= robot.region(i + 1).length;
        if (i == robot.num_segments()) {
          const Pose& last = cc.rings.back();
          expect = last.p + last.R.col(2) * std::min(s, robot.end_effector_length());
        } else {
          Pose start;
          start.R = R0;
          start.p = R0.col(2) * feed;
          if (i > 0) start = cc.rings[i - 1];
          const double L = robot.region(i + 1).length;
          expect = start.p + start.R * cc_arc(cc.theta[i], cc.delta[i], L, s / L).p;
        }
      }
      ASSERT_EQ(std::memcmp(cc.shape[q].data(), expect.data(), sizeof expect), 0)
          << "rep " << rep << " sigma " << sigma[q];
    }
  }
}

TEST(FkMessages, AreThoseOfPrintf) {
  // fmt_msg formats by std::to_chars; the messages are printf's "%.3g" and "%d".
  const Robot robot(paper_robot_spec());
  Workspace ws(robot);
  auto printf_msg = [](const char* f, double a, double b, int c) {
    char buf[200];
    std::snprintf(buf, sizeof buf, f, a, b, c);
    return std::string(buf);
  };
  FkOptions opt;
  FkSolution prev;
  for (int k = 0; k < 12; ++k) {
    Conditions c = bend({0.1 * k, 0.05 * k}, {0.3, 1.0 + 0.2 * k});
    c.feed = 40e-3;
    opt.tolerance = k % 2 ? 1e-10 : 3.7e-9;
    const FkGuess g = prev.as_guess();
    const FkSolution s = solve_fk(robot, ws, c, k ? &g : nullptr, opt);
    ASSERT_TRUE(s.summary.ok()) << s.summary.message;
    const SolveSummary& m = s.summary;
    const std::string cold = printf_msg("converged: max |r|/scale = %.3g <= %.3g after %d iterations",
                                        m.residual, opt.tolerance, m.iterations);
    const std::string warm = printf_msg("converged (warm, Broyden): max |r|/scale = %.3g <= %.3g "
                                        "after %d iterations", m.residual, opt.tolerance, m.iterations);
    EXPECT_TRUE(m.message == cold || m.message == warm) << m.message;
    prev = s;
  }
  opt.max_iterations = 1;  // no convergence
  opt.broyden = false;
  const FkSolution s = solve_fk(robot, ws, bend({1.2, 0.9}, {0.3, 2.0}), nullptr, opt);
  ASSERT_EQ(s.summary.status, SolveStatus::max_iterations);
  EXPECT_EQ(s.summary.message, printf_msg("no convergence: max |r|/scale = %.3g > %.3g after %d iterations",
                                          s.summary.residual, opt.tolerance, s.summary.iterations));
}

}  // namespace
}  // namespace vcmap
