// Physics checks of the rod loads (docs/model.md §5.6): closed-form bend, equilibrium of
// the rod forces with the tip load and across the rings (eq. 27-28), linearity in a
// small tip force.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "core/solvers/fk.hpp"
#include "solve_test_support.hpp"
#include "core/solvers/rod_loads.hpp"
#include "core/solvers/shooting.hpp"

namespace vcmap {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

RobotSpec single_segment(int rods, double L = 43e-3, double Lall = 543e-3, double rho = 0.85e-3) {
  RobotSpec s;
  SegmentSpec seg;
  seg.length = L;
  seg.rod_total_length = Lall;
  for (int j = 0; j < rods; ++j) seg.rods.push_back({2 * std::numbers::pi * j / rods, rho});
  s.segments.push_back(seg);
  return s;
}

FkOptions fine(int steps = 200) { return testing::tight_fk(steps); }

using testing::bend;

// Body-frame moment [sum_j F_j w_j; 0] of the axial rod forces of segment k about the axis.
Eigen::Vector3d axial_moment(const Robot& robot, const RodLoads& L, int k) {
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (int j = 0; j < robot.segment(k).rods; ++j)
    b.head<2>() += L.segments[k][j].force * robot.segment(k).Q.row(j).transpose();
  return b;
}

TEST(RodLoads, CircularBendHasTheClosedFormBendingStrainAndForces) {
  // One segment, no load: a circular arc of angle theta_VC = theta cL/(1+cL); every rod
  // bends with curvature theta_VC / L, so (d/2) theta_VC / L; the rod forces balance the
  // bending moment, F_j = 2 EI kappa cos(d_j - delta) / rho for m evenly spaced rods.
  for (int rods : {4, 6}) {
    const Robot robot(single_segment(rods));
    Workspace ws(robot);
    const double theta = 70 * kDeg, delta = 20 * kDeg;
    const FkOptions opt = fine();
    const FkSolution sol = solve_fk(robot, ws, bend({theta}, {delta}), nullptr, opt);
    ASSERT_TRUE(sol.summary.ok()) << sol.summary.message;
    const SegmentConstants& c = robot.segment(0);
    const double L = 43e-3, Lall = 543e-3, rho = 0.85e-3, d = 0.37e-3;
    const double cL = c.EA * rho * rho / (2 * c.EI * Lall) * L;
    const double kappa = theta * cL / (1 + cL) / L;
    const RodLoads loads = rod_loads(robot, sol, opt);
    ASSERT_TRUE(loads.ok);
    ASSERT_EQ(loads.segments.size(), 1u);
    ASSERT_EQ(static_cast<int>(loads.segments[0].size()), rods);
    for (int j = 0; j < rods; ++j) {
      const RodLoad& r = loads.segments[0][j];
      const double angle = 2 * std::numbers::pi * j / rods;
      EXPECT_NEAR(r.bending_strain, d / 2 * kappa, 1e-9 * d / 2 * kappa) << rods << " rods, rod " << j;
      const double F = 2 * c.EI * kappa * std::cos(angle - delta) / rho;
      EXPECT_NEAR(r.force, F, 1e-8 * std::abs(2 * c.EI * kappa / rho)) << rods << " rods, rod " << j;
      EXPECT_NEAR(r.axial_strain, r.force / c.EA, 1e-15);
      EXPECT_DOUBLE_EQ(r.max_strain, std::abs(r.axial_strain) + r.bending_strain);
      EXPECT_DOUBLE_EQ(r.max_stress, 50e9 * r.max_strain);
      EXPECT_GE(r.max_strain_arc, 0.0);
      EXPECT_LE(r.max_strain_arc, L);
    }
    // The rod on the inside of the bend (towards delta) is pulled, so in tension.
    EXPECT_GT(loads.segments[0][0].force, 0.0);
  }
}

TEST(RodLoads, RodForcesBalanceTheTipLoadAtTheBase) {
  // m(0) + R0 sum_kj r_kj x f_kj = p_tip x F + M (no ring or distributed loads); the
  // shear parts cancel for evenly spaced rods, so only the axial forces remain.
  const Robot robot(paper_robot_spec());
  Workspace ws(robot);
  Conditions c = bend({60 * kDeg, 30 * kDeg}, {90 * kDeg, -45 * kDeg});
  c.base_rotation = 30 * kDeg;
  c.loads.tip_force = {0.1, -0.2, 0.05};
  c.loads.tip_moment = {0.002, 0.0, -0.001};
  const FkOptions opt = fine();
  const FkSolution sol = solve_fk(robot, ws, c, nullptr, opt);
  ASSERT_TRUE(sol.summary.ok()) << sol.summary.message;
  const RodLoads L = rod_loads(robot, sol, opt);
  ASSERT_TRUE(L.ok);
  const Eigen::Matrix3d R0 = Eigen::AngleAxisd(30 * kDeg, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Vector3d total = sol.m0 + R0 * (axial_moment(robot, L, 0) + axial_moment(robot, L, 1));
  const Eigen::Vector3d expect = sol.tip.p.cross(c.loads.tip_force) + c.loads.tip_moment;
  EXPECT_LT((total - expect).norm(), 1e-10 * expect.norm());
}

TEST(RodLoads, RingTransmitsTheMomentOfItsRodForcesAndTheDistalPartBalances) {
  // Eq. 28 at ring 1: m+ - m- = R sum_j r_1j x f_1j (no ring load); and the free body
  // distal of ring 1 balances: m+ + R sum_j r_2j x f_2j = (p_tip - p_1) x F + M.
  const Robot robot(paper_robot_spec());
  Workspace ws(robot);
  Conditions c = bend({50 * kDeg, 80 * kDeg}, {0.0, 120 * kDeg});
  c.feed = 15e-3;
  c.loads.tip_force = {-0.05, 0.15, 0.02};
  c.loads.tip_moment = {0.0, 0.001, 0.0005};
  const FkOptions opt = fine();
  const FkSolution sol = solve_fk(robot, ws, c, nullptr, opt);
  ASSERT_TRUE(sol.summary.ok()) << sol.summary.message;
  const RodLoads L = rod_loads(robot, sol, opt);
  ASSERT_TRUE(L.ok);
  // The states on both sides of ring 1: last node of region 1, first node of region 2.
  State<double> minus, plus;
  bool have_plus = false;
  auto observe = [&](double, int region, const State<double>& y, const RegionParams<double>&) {
    if (region == 1) minus = y;
    if (region == 2 && !have_plus) plus = y, have_plus = true;
  };
  std::vector<RegionParams<double>> params;
  StepScratch<double> sc;
  Eigen::VectorXd r(sol.x.size());
  State<double> tip;
  ASSERT_TRUE(detail::shoot<double>(robot, sol.conditions, opt.integrator, opt.steps_per_region, sol.x.data(),
                                    r.data(), &tip, nullptr, params, sc, observe));
  ASSERT_TRUE(have_plus);
  const Eigen::Vector3d jump = minus.R.transpose() * (plus.m_world() - minus.m_world());
  const Eigen::Vector3d ring = axial_moment(robot, L, 0);
  EXPECT_LT((jump - ring).norm(), 1e-10 * ring.norm());
  const Eigen::Vector3d distal = plus.m_world() + plus.R * axial_moment(robot, L, 1);
  const Eigen::Vector3d expect = (sol.tip.p - plus.p).cross(c.loads.tip_force) + c.loads.tip_moment;
  EXPECT_LT((distal - expect).norm(), 1e-9 * expect.norm());
}

TEST(RodLoads, WithoutTipForceTheRodForcesOfASegmentSumToZero) {
  // No axial load: the rods of each segment pull and push in balance (sum_j F_kj = 0).
  const Robot robot(paper_robot_spec());
  Workspace ws(robot);
  Conditions c = bend({40 * kDeg, 90 * kDeg}, {30 * kDeg, 200 * kDeg});
  c.loads.tip_moment = {0.001, -0.002, 0.0};
  const FkOptions opt = fine();
  const FkSolution sol = solve_fk(robot, ws, c, nullptr, opt);
  ASSERT_TRUE(sol.summary.ok()) << sol.summary.message;
  const RodLoads L = rod_loads(robot, sol, opt);
  ASSERT_TRUE(L.ok);
  for (int k = 0; k < 2; ++k) {
    double sum = 0, scale = 0;
    for (const RodLoad& r : L.segments[k]) sum += r.force, scale = std::max(scale, std::abs(r.force));
    ASSERT_GT(scale, 0.0);
    EXPECT_LT(std::abs(sum), 1e-12 * scale) << "segment " << k + 1;
  }
}

TEST(RodLoads, RodForcesScaleLinearlyWithASmallTipForce) {
  // Straight robot: no rod force without load; under a small lateral tip force F the
  // forces are linear in F: F(2 dF) = 2 F(dF) up to O(dF^2).
  const Robot robot(paper_robot_spec());
  Workspace ws(robot);
  const FkOptions opt = fine(64);
  auto forces = [&](double f) {
    Conditions c = bend({0.0, 0.0}, {0.0, 0.0});
    c.loads.tip_force = {f, 0.5 * f, 0};
    const FkSolution sol = solve_fk(robot, ws, c, nullptr, opt);
    EXPECT_TRUE(sol.summary.ok()) << sol.summary.message;
    const RodLoads L = rod_loads(robot, sol, opt);
    EXPECT_TRUE(L.ok);
    std::vector<double> out;
    for (const auto& seg : L.segments)
      for (const RodLoad& r : seg) out.push_back(r.force);
    return out;
  };
  const std::vector<double> f0 = forces(0.0), f1 = forces(1e-4), f2 = forces(2e-4);
  double scale = 0;
  for (double v : f1) scale = std::max(scale, std::abs(v));
  ASSERT_GT(scale, 0.0);
  for (std::size_t i = 0; i < f1.size(); ++i) {
    EXPECT_EQ(f0[i], 0.0);
    EXPECT_LT(std::abs(f2[i] - 2 * f1[i]), 1e-3 * scale) << "rod " << i;
  }
}

TEST(RodLoads, NotConvergedGivesNoLoads) {
  const Robot robot(paper_robot_spec());
  FkSolution sol;  // invalid_input
  EXPECT_FALSE(rod_loads(robot, sol, FkOptions{}).ok);
}

}  // namespace
}  // namespace vcmap
