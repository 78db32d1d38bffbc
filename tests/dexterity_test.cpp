// Dexterity (docs/model.md §9.1): the actuation Jacobian against the closed form of a
// straight segment and against central differences of full FK solves; Yoshikawa's
// manipulability and the inverse condition number; principal tip stiffnesses.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "core/solvers/dexterity.hpp"
#include "core/solvers/fk.hpp"
#include "solve_test_support.hpp"
#include "core/solvers/stiffness.hpp"
#include "grid_test_support.hpp"
#include "grids/engine.hpp"
#include "grids/study.hpp"

namespace vcmap {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

RobotSpec segment(double Lee) {
  RobotSpec s;
  SegmentSpec seg;
  seg.length = 43e-3;
  seg.rod_total_length = 543e-3;
  for (int j = 0; j < 4; ++j) seg.rods.push_back({2 * std::numbers::pi * j / 4, 0.85e-3});
  s.segments.push_back(seg);
  s.end_effector_length = Lee;
  return s;
}

FkOptions tight() { return testing::tight_fk(64); }

using testing::bend;

TEST(Dexterity, StraightSegmentHasTheClosedFormJacobianAndManipulability) {
  // Unloaded, theta_VC = theta cL/(1+cL) for every theta (docs/model.md §13): at the
  // straight robot dp_x/dalpha_y = -dp_y/dalpha_x = (L/2 + L_ee) cL/(1+cL), so both
  // singular values equal that, manipulability its square, inverse condition 1.
  for (double Lee : {0.0, 10e-3}) {
    const Robot robot(segment(Lee));
    Workspace ws(robot);
    const FkOptions o = tight();
    const FkSolution sol = solve_fk(robot, ws, bend({0}, {0}), nullptr, o);
    ASSERT_TRUE(sol.summary.ok());
    const Dexterity d = dexterity(robot, ws, sol, o);
    ASSERT_TRUE(d.ok);
    const SegmentConstants& c = robot.segment(0);
    const double L = 43e-3, cL = c.EA * 0.85e-3 * 0.85e-3 / (2 * c.EI * 543e-3) * L;
    const double k = (L / 2 + Lee) * cL / (1 + cL);
    EXPECT_NEAR(d.jacobian(0, 1), k, 1e-9 * k);
    EXPECT_NEAR(d.jacobian(1, 0), -k, 1e-9 * k);
    EXPECT_NEAR(d.jacobian(0, 0), 0.0, 1e-9 * k);
    EXPECT_NEAR(d.jacobian(2, 0), 0.0, 1e-9 * k);
    EXPECT_NEAR(d.jacobian(2, 1), 0.0, 1e-9 * k);
    // The tip turns by theta_VC about y_w (bending towards +x).
    EXPECT_NEAR(d.jacobian(4, 1), cL / (1 + cL), 1e-9);
    EXPECT_NEAR(d.manipulability, k * k, 1e-8 * k * k);
    EXPECT_NEAR(d.inverse_condition, 1.0, 1e-8);
  }
}

TEST(Dexterity, ActuationJacobianEqualsCentralDifferencesOfFullSolves) {
  const Robot robot(paper_robot_spec());
  Workspace ws(robot);
  const FkOptions o = tight();
  Conditions c = bend({50 * kDeg, 70 * kDeg}, {20 * kDeg, 160 * kDeg});
  c.feed = 20e-3;
  c.loads.tip_force = {0, 0.1, 0};
  const FkSolution sol = solve_fk(robot, ws, c, nullptr, o);
  ASSERT_TRUE(sol.summary.ok());
  const Dexterity d = dexterity(robot, ws, sol, o);
  ASSERT_TRUE(d.ok);
  ASSERT_EQ(d.jacobian.rows(), 6);
  ASSERT_EQ(d.jacobian.cols(), 4);
  const double h = 1e-6;
  for (int col = 0; col < 4; ++col) {
    ResolvedConditions plus = sol.conditions, minus = sol.conditions;
    plus.alpha[col / 2][col % 2] += h;
    minus.alpha[col / 2][col % 2] -= h;
    FkGuess g = sol.as_guess();
    const FkSolution a = solve_fk_resolved(robot, ws, plus, &g, o);
    const FkSolution b = solve_fk_resolved(robot, ws, minus, &g, o);
    ASSERT_TRUE(a.summary.ok() && b.summary.ok());
    const Eigen::Vector3d dp = (a.tip.p - b.tip.p) / (2 * h);
    for (int r = 0; r < 3; ++r) EXPECT_NEAR(d.jacobian(r, col), dp[r], 1e-6 * d.jacobian.topRows(3).norm());
  }
  EXPECT_GT(d.manipulability, 0.0);
  EXPECT_GT(d.inverse_condition, 0.0);
  EXPECT_LE(d.inverse_condition, 1.0);
}

TEST(Dexterity, PrincipalStiffnessOfAStraightSegmentIsTheClosedForm) {
  // Straight 4-rod segment, no end effector: C_pp = diag(C_xx, C_xx, 0) with
  // C_xx = L^3/(4EI) (1/3 - cL/(4(1+cL))) + L/(4GA) (tests/stiffness_test.cpp):
  // principal stiffnesses 1/C_xx twice, and the rigid axial direction.
  const Robot robot(segment(0));
  Workspace ws(robot);
  const FkOptions o = tight();
  const FkSolution sol = solve_fk(robot, ws, bend({0}, {0}), nullptr, o);
  StiffnessWorkspace sws(robot);
  Compliance cm;
  ASSERT_TRUE(vcm_compliance(robot, sws, sol, o, StiffnessOptions{}, &cm));
  const SegmentConstants& k = robot.segment(0);
  const double L = 43e-3, cL = k.EA * 0.85e-3 * 0.85e-3 / (2 * k.EI * 543e-3) * L;
  const double Cxx = L * L * L / (4 * k.EI) * (1.0 / 3.0 - cL / (4 * (1 + cL))) + L / (4 * k.GA);
  const Eigen::Vector3d ps = principal_stiffness(cm.C);
  EXPECT_NEAR(ps[0], 1 / Cxx, 1e-8 / Cxx);
  EXPECT_NEAR(ps[1], 1 / Cxx, 1e-8 / Cxx);
  EXPECT_TRUE(std::isinf(ps[2]));
  // Ascending, and bounded by the directional stiffnesses' reciprocal compliances.
  Eigen::Matrix<double, 6, 6> C = Eigen::Matrix<double, 6, 6>::Zero();
  C.topLeftCorner<3, 3>() << 4, 1, 0, 1, 3, 0, 0, 0, 1;
  const Eigen::Vector3d q = principal_stiffness(C);
  EXPECT_LT(q[0], q[1]);
  EXPECT_LT(q[1], q[2]);
  EXPECT_NEAR(q[2], 1.0, 1e-14);
  EXPECT_NEAR(1 / q[0] + 1 / q[1], 7.0, 1e-12);  // trace of the 2x2 block
}

TEST(Dexterity, StudyOutputsEqualTheDirectEvaluation) {
  // A one-segment FK study over theta: the stored manipulability, inverse condition and
  // principal stiffnesses are those of dexterity() / principal_stiffness() on a direct
  // solve, and the straight point has the closed form.
  const grid::Engine e(grid::load_study_yaml(R"(
robot:
  rod: {diameter: 0.37mm, E: 50GPa}
  segments: [{length: 43mm, rod_total_length: 543mm, rods: {pitch_radius: 0.85mm, count: 4}}]
conditions: {theta: [0deg], delta: [30deg]}
outputs: {dexterity: true}
axes: [{param: theta1, linspace: [0deg, 90deg, 4]}]
)", "dex.yaml"));
  const auto rows = grid::testing::run_rows(e, grid::Backend::tbb, 1);
  const grid::RowResult& r = rows.at(0);
  const int m = e.layout().index("manipulability"), ic = e.layout().index("inverse_condition"),
            ps = e.layout().index("principal_stiffness");
  ASSERT_GE(m, 0);
  ASSERT_GE(ic, 0);
  ASSERT_GE(ps, 0);
  const Robot robot(e.study().robot, "design");
  Workspace ws(robot);
  StiffnessWorkspace sws(robot);
  for (std::size_t j = 0; j < 4; ++j) {
    const FkSolution s = solve_fk(robot, ws, bend({30 * kDeg * j}, {30 * kDeg}), nullptr, e.study().solver);
    ASSERT_TRUE(s.summary.ok());
    const Dexterity d = dexterity(robot, ws, s, e.study().solver);
    ASSERT_TRUE(d.ok);
    // The row is chained, the direct solve cold: equal within the solver tolerance.
    EXPECT_NEAR(r.columns[m].f64[j], d.manipulability, 1e-6 * d.manipulability) << j;
    EXPECT_NEAR(r.columns[ic].f64[j], d.inverse_condition, 1e-6) << j;
    Compliance cm;
    ASSERT_TRUE(vcm_compliance(robot, sws, s, e.study().solver, StiffnessOptions{}, &cm));
    const Eigen::Vector3d k = principal_stiffness(cm.C);
    for (int a = 0; a < 2; ++a) EXPECT_NEAR(r.columns[ps].f64[3 * j + a], k[a], 1e-6 * k[a]) << j;
  }
  const SegmentConstants& c = robot.segment(0);
  const double L = 43e-3, cL = c.EA * 0.85e-3 * 0.85e-3 / (2 * c.EI * 543e-3) * L;
  const double k = L / 2 * cL / (1 + cL);
  EXPECT_NEAR(r.columns[m].f64[0], k * k, 1e-6 * k * k);
  EXPECT_NEAR(r.columns[ic].f64[0], 1.0, 1e-6);
  EXPECT_TRUE(std::isinf(r.columns[ps].f64[2]));
}

TEST(Dexterity, NotConvergedGivesNothing) {
  const Robot robot(paper_robot_spec());
  Workspace ws(robot);
  EXPECT_FALSE(dexterity(robot, ws, FkSolution{}, FkOptions{}).ok);
}

}  // namespace
}  // namespace vcmap
