// Operating limits (README "Limits"): the robot config's limits map (units, per-segment
// overrides, located errors, provenance round trip), and the per-point verdict of FK and
// IK studies (feasible, limit_margin, binding_limit): a limit that binds marks exactly
// the points past it.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <string>

#include "core/model/config.hpp"
#include "core/solvers/fk.hpp"
#include "core/solvers/ik.hpp"
#include "core/solvers/rod_loads.hpp"
#include "grids/engine.hpp"
#include "grids/study.hpp"
#include "grid_test_support.hpp"

namespace vcmap {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

const std::string kRobot = R"(
rod: {diameter: 0.37mm, E: 50GPa}
segments:
  - length: 43mm
    rod_total_length: 543mm
    rods: {pitch_radius: 0.85mm, angles: [0deg, 90deg, 180deg, 270deg]}
  - length: 25mm
    rod_total_length: 568mm
    rods: {pitch_radius: 0.85mm, angles: [45deg, 135deg, 225deg, 315deg]}
    limits: {rod_force: 20N, bend_angle: 90deg}
end_effector_length: 10mm
limits: {rod_strain: 4%, rod_force: 30N, rod_displacement: 12mm, feed: [0mm, 80mm], bend_angle: 180deg}
)";

std::string error_of_robot(const std::string& text) {
  try {
    parse_robot_yaml(text, "robot.yaml");
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(LimitsConfig, ParsesUnitsAndPerSegmentOverrides) {
  const RobotSpec s = parse_robot_yaml(kRobot, "robot.yaml");
  const RobotLimits& l = s.limits;
  ASSERT_TRUE(l.any());
  EXPECT_DOUBLE_EQ(*l.all.rod_strain, 0.04);
  EXPECT_DOUBLE_EQ(*l.all.rod_force, 30.0);
  EXPECT_DOUBLE_EQ(*l.all.rod_displacement, 12e-3);
  EXPECT_DOUBLE_EQ(*l.all.bend_angle, std::numbers::pi);
  ASSERT_TRUE(l.feed);
  EXPECT_EQ((*l.feed)[0], 0.0);
  EXPECT_DOUBLE_EQ((*l.feed)[1], 80e-3);
  // Segment 1 takes the robot-wide values, segment 2 its overrides and the rest.
  EXPECT_DOUBLE_EQ(*l.of(0).rod_force, 30.0);
  EXPECT_DOUBLE_EQ(*l.of(1).rod_force, 20.0);
  EXPECT_DOUBLE_EQ(*l.of(1).bend_angle, 90 * kDeg);
  EXPECT_DOUBLE_EQ(*l.of(1).rod_strain, 0.04);
  EXPECT_FALSE(parse_robot_yaml(emit_robot_yaml(paper_robot_spec()), "x").limits.any());
}

TEST(LimitsConfig, EmitRoundTripsExactly) {
  const RobotSpec s = parse_robot_yaml(kRobot, "robot.yaml");
  const RobotSpec t = parse_robot_yaml(emit_robot_yaml(s), "emitted");
  EXPECT_EQ(*t.limits.all.rod_strain, *s.limits.all.rod_strain);
  EXPECT_EQ(*t.limits.all.rod_force, *s.limits.all.rod_force);
  EXPECT_EQ(*t.limits.all.rod_displacement, *s.limits.all.rod_displacement);
  EXPECT_EQ(*t.limits.all.bend_angle, *s.limits.all.bend_angle);
  EXPECT_EQ(*t.limits.feed, *s.limits.feed);
  ASSERT_EQ(t.limits.segments.size(), 2u);
  EXPECT_FALSE(t.limits.segments[0].any());
  EXPECT_EQ(*t.limits.segments[1].rod_force, 20.0);
  EXPECT_EQ(*t.limits.segments[1].bend_angle, *s.limits.segments[1].bend_angle);
}

TEST(LimitsConfig, BadLimitsNameFileLineKeyAndValue) {
  auto with = [](const std::string& from, const std::string& to) {
    std::string t = kRobot;
    t.replace(t.find(from), from.size(), to);
    return t;
  };
  const std::string top = "limits: {rod_strain: 4%, rod_force: 30N, rod_displacement: 12mm, feed: [0mm, 80mm], "
                          "bend_angle: 180deg}";
  struct Case {
    std::string text, expect;
  } cases[] = {
      {with(top, "limits: {rod_strain: -1%}"), "robot.yaml:12: key limits.rod_strain: expected a positive"},
      {with(top, "limits: {rod_force: 30mm}"), "robot.yaml:12: key limits.rod_force"},
      {with(top, "limits: {rod_forse: 30N}"), "did you mean 'rod_force'"},
      {with(top, "limits: {feed: [80mm, 0mm]}"), "robot.yaml:12: key limits.feed: expected the allowed feed"},
      {with(top, "limits: {feed: [0mm]}"), "got 1 value(s)"},
      {with("limits: {rod_force: 20N, bend_angle: 90deg}", "limits: {feed: [0mm, 1mm]}"),
       "robot.yaml:10: key segments[1].limits.feed: the feed range is a robot-wide limit"},
      {with(top, "limits: 5%"), "key limits: expected a map"},
  };
  for (const Case& c : cases) {
    const std::string e = error_of_robot(c.text);
    EXPECT_NE(e.find(c.expect), std::string::npos) << "got: " << e << "\nexpected: " << c.expect;
  }
}

TEST(Limits, MarginAndBindingOfOneSolve) {
  // A pure bend: rod displacement rho theta; its margin 1 - rho theta / limit, and the
  // bend angle margin 1 - theta / limit; the smaller binds.
  const Robot robot(paper_robot_spec());
  Workspace ws(robot);
  Conditions c;
  c.actuation = Actuation::configuration({40 * kDeg, 0.0}, {0.0, 0.0});
  FkOptions opt;
  const FkSolution sol = solve_fk(robot, ws, c, nullptr, opt);
  ASSERT_TRUE(sol.summary.ok());
  const RodLoads loads = rod_loads(robot, sol, opt);
  RobotLimits lim;
  lim.all.rod_displacement = 1e-3;
  lim.all.bend_angle = 100 * kDeg;
  const Feasibility f = evaluate_limits(robot, lim, loads, sol.alpha, sol.conditions.feed);
  EXPECT_TRUE(f.feasible);
  EXPECT_EQ(f.binding, LimitKind::rod_displacement);
  EXPECT_NEAR(f.margin, 1 - 0.85e-3 * 40 * kDeg / 1e-3, 1e-12);
  lim.all.bend_angle = 30 * kDeg;
  const Feasibility g = evaluate_limits(robot, lim, loads, sol.alpha, sol.conditions.feed);
  EXPECT_FALSE(g.feasible);
  EXPECT_EQ(g.binding, LimitKind::bend_angle);
  EXPECT_NEAR(g.margin, 1 - 40.0 / 30.0, 1e-12);
  // Feed range [10 mm, 30 mm]: the feed 0 lies one half-width below the range.
  RobotLimits feed;
  feed.feed = std::array<double, 2>{10e-3, 30e-3};
  const Feasibility h = evaluate_limits(robot, feed, loads, sol.alpha, 0.0);
  EXPECT_FALSE(h.feasible);
  EXPECT_EQ(h.binding, LimitKind::feed);
  EXPECT_NEAR(h.margin, -1.0, 1e-12);
  // No limits: feasible, margin +inf, nothing binds.
  const Feasibility none = evaluate_limits(robot, RobotLimits{}, loads, sol.alpha, 0.0);
  EXPECT_TRUE(none.feasible);
  EXPECT_TRUE(std::isinf(none.margin));
  EXPECT_EQ(none.binding, LimitKind::none);
}

std::string study_with_limits(const std::string& limits, const std::string& rest) {
  return "robot:\n  rod: {diameter: 0.37mm, E: 50GPa}\n  segments:\n"
         "    - {length: 43mm, rod_total_length: 543mm, rods: {pitch_radius: 0.85mm, count: 4}}\n"
         "    - {length: 25mm, rod_total_length: 568mm, rods: {pitch_radius: 0.85mm, count: 4, start_angle: 45deg}}\n"
         "  end_effector_length: 10mm\n  limits: " + limits + "\n" + rest;
}

TEST(LimitsStudy, ABindingRodDisplacementLimitMarksExactlyThePointsPastIt) {
  // Segment 1 bent towards +x: its rods move by rho theta_1 at most (segment 2's by
  // rho theta_1 cos 45deg), so a 0.5 mm limit binds past theta_1 = 0.5 / 0.85 rad.
  using grid::Engine;
  const Engine e(grid::load_study_yaml(
      study_with_limits("{rod_displacement: 0.5mm}",
                        "conditions: {theta: [0deg, 0deg], delta: [0deg, 0deg]}\n"
                        "outputs: {rod_loads: true}\n"
                        "axes: [{param: theta1, linspace: [3deg, 63deg, 21]}]\n"),
      "limits.yaml"));
  const auto rows = grid::testing::run_rows(e, grid::Backend::tbb, 1);
  ASSERT_EQ(rows.size(), 1u);
  const grid::RowResult& r = rows.at(0);
  const int feas = e.layout().index("feasible"), margin = e.layout().index("limit_margin"),
            bind = e.layout().index("binding_limit");
  ASSERT_GE(feas, 0);
  ASSERT_GE(margin, 0);
  ASSERT_GE(bind, 0);
  ASSERT_GE(e.layout().index("rod_force"), 0);
  int infeasible = 0;
  for (std::size_t j = 0; j < 21; ++j) {
    const double theta = (3 + 3.0 * j) * kDeg;
    const bool past = 0.85e-3 * theta > 0.5e-3;
    EXPECT_EQ(r.columns[feas].u8[j], past ? 0 : 1) << "theta1 = " << theta / kDeg << " deg";
    EXPECT_EQ(r.columns[bind].u8[j], static_cast<int>(LimitKind::rod_displacement));
    EXPECT_NEAR(r.columns[margin].f64[j], 1 - 0.85e-3 * theta / 0.5e-3, 1e-12);
    infeasible += past;
  }
  EXPECT_GT(infeasible, 0);
  EXPECT_LT(infeasible, 21);
}

TEST(LimitsStudy, ABindingRodStrainLimitMarksExactlyThePointsOverIt) {
  // The verdict agrees with the stored largest rod strain point by point, and the stored
  // strains equal those of a direct solve.
  using grid::Engine;
  const Engine e(grid::load_study_yaml(
      study_with_limits("{rod_strain: 0.3%}",
                        "conditions: {theta: [0deg, 0deg], delta: [0deg, 90deg]}\n"
                        "outputs: {rod_loads: true}\n"
                        "axes: [{param: theta1, linspace: [0deg, 120deg, 13]}]\n"),
      "limits.yaml"));
  const auto rows = grid::testing::run_rows(e, grid::Backend::tbb, 1);
  const grid::RowResult& r = rows.at(0);
  const int feas = e.layout().index("feasible"), strain = e.layout().index("rod_max_strain");
  const int bind = e.layout().index("binding_limit");
  const std::size_t rods = e.layout().values_per_point(strain);
  ASSERT_EQ(rods, 8u);
  int over = 0;
  const Robot robot(e.study().robot, "design");
  Workspace ws(robot);
  for (std::size_t j = 0; j < 13; ++j) {
    ASSERT_EQ(r.columns[e.layout().index("status")].u8[j], 0);
    double worst = 0;
    for (std::size_t k = 0; k < rods; ++k) worst = std::max(worst, r.columns[strain].f64[j * rods + k]);
    EXPECT_EQ(r.columns[feas].u8[j], worst > 0.003 ? 0 : 1) << j;
    EXPECT_EQ(r.columns[bind].u8[j], static_cast<int>(LimitKind::rod_strain));
    over += worst > 0.003;
    Conditions c;
    c.actuation = Actuation::configuration({10 * kDeg * j, 0.0}, {0.0, 90 * kDeg});
    const FkSolution s = solve_fk(robot, ws, c, nullptr, e.study().solver);
    ASSERT_TRUE(s.summary.ok());
    const RodLoads L = rod_loads(robot, s, e.study().solver);
    // The row is chained (warm starts), the direct solve cold: equal within the tolerance.
    EXPECT_NEAR(L.segments[0][0].max_strain, r.columns[strain].f64[j * rods], 1e-6 * worst + 1e-15);
  }
  EXPECT_GT(over, 0);
  EXPECT_LT(over, 13);
}

TEST(LimitsStudy, IkStudyStoresTheVerdictAndUnreachablePointsAreInfeasible) {
  using grid::Engine;
  const Engine e(grid::load_study_yaml(
      study_with_limits("{bend_angle: 60deg, feed: [0mm, 80mm]}",
                        "kind: ik\nik: {target: {position: [0mm, 0mm, 70mm]}, orientation: free, feed: 0mm, base_rotation: 0deg}\n"
                        "outputs: {rod_loads: true}\n"
                        "axes: [{param: target_x, linspace: [0mm, 90mm, 7]}]\n"),
      "limits.yaml"));
  const auto rows = grid::testing::run_rows(e, grid::Backend::tbb, 1);
  const grid::RowResult& r = rows.at(0);
  const int feas = e.layout().index("feasible"), st = e.layout().index("status");
  const int th = e.layout().index("theta");
  ASSERT_GE(feas, 0);
  ASSERT_GE(th, 0);
  int reachable = 0, feasible = 0;
  for (std::size_t j = 0; j < 7; ++j) {
    const bool ok = r.columns[st].u8[j] == 0;
    if (!ok) {
      EXPECT_EQ(r.columns[feas].u8[j], 0) << j;
      continue;
    }
    ++reachable;
    const double t1 = r.columns[th].f64[2 * j], t2 = r.columns[th].f64[2 * j + 1];
    EXPECT_EQ(r.columns[feas].u8[j], (t1 <= 60 * kDeg && t2 <= 60 * kDeg) ? 1 : 0) << j;
    feasible += r.columns[feas].u8[j];
  }
  // Some targets are out of reach (90 mm from the axis of a 78 mm robot), some reachable
  // ones need more than 60 deg of bend.
  EXPECT_GT(reachable, 0);
  EXPECT_LT(reachable, 7);
  EXPECT_GT(feasible, 0);
  EXPECT_LT(feasible, reachable);
}

}  // namespace
}  // namespace vcmap

namespace vcmap {
namespace {

TEST(LimitsIk, RespectLimitsNeverReturnsAnActuationOutsideTheBox) {
  // Bounds of 0.3 mm on every rod and a feed range of [5 mm, 20 mm]: for targets near and
  // far, converged or not, the returned actuation stays inside; without the bounds some of
  // the same targets need more.
  const Robot robot(paper_robot_spec());
  IkWorkspace ws(robot);
  IkOptions bounded;
  bounded.max_rod_displacement = {0.3e-3, 0.3e-3};
  bounded.min_feed = 5e-3;
  bounded.max_feed = 20e-3;
  int outside_unbounded = 0, converged = 0;
  for (double x : {0.0, 5e-3, 15e-3, 30e-3, 50e-3}) {
    for (double z : {75e-3, 85e-3, 95e-3}) {
      IkConditions c;
      c.target.p = {x, 0.3 * x, z};
      c.target.orientation = false;
      const IkSolution s = solve_ik(robot, ws, c, nullptr, bounded);
      ASSERT_NE(s.summary.status, IkStatus::invalid_input) << s.summary.message;
      ASSERT_EQ(s.alpha.size(), 2u);
      EXPECT_EQ(s.summary.method, IkMethod::damped_least_squares);
      for (const Eigen::VectorXd& q : rod_displacements_from_alpha(robot, s.alpha))
        EXPECT_LE(q.cwiseAbs().maxCoeff(), 0.3e-3 * (1 + 1e-12)) << x << ", " << z;
      EXPECT_GE(s.feed, 5e-3 * (1 - 1e-12));
      EXPECT_LE(s.feed, 20e-3 * (1 + 1e-12));
      converged += s.summary.ok();
      const IkSolution u = solve_ik(robot, ws, c, nullptr, IkOptions{});
      if (!u.summary.ok()) continue;
      double qmax = 0;
      for (const Eigen::VectorXd& q : rod_displacements_from_alpha(robot, u.alpha))
        qmax = std::max(qmax, q.cwiseAbs().maxCoeff());
      outside_unbounded += qmax > 0.3e-3 || u.feed < 5e-3 || u.feed > 20e-3;
    }
  }
  EXPECT_GT(converged, 0);          // the box leaves a workspace
  EXPECT_GT(outside_unbounded, 0);  // and the bounds are active for some targets
}

TEST(LimitsIk, TipToBaseRefusesBoundsAndStudiesNeedALimitToRespect) {
  const Robot robot(paper_robot_spec());
  IkWorkspace ws(robot);
  IkOptions o;
  o.method = IkMethod::tip_to_base;
  o.max_rod_displacement = {1e-3, 1e-3};
  IkConditions c;
  c.target.p = {0, 0, 90e-3};
  EXPECT_EQ(solve_ik(robot, ws, c, nullptr, o).summary.status, IkStatus::invalid_input);
  const std::string text = study_with_limits("{rod_strain: 4%}",
                                             "kind: ik\nik: {respect_limits: true}\n"
                                             "axes: [{param: target_x, values: [0mm]}]\n");
  try {
    grid::load_study_yaml(text, "ik.yaml");
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("ik.yaml:9: key ik.respect_limits: respect_limits: true needs"),
              std::string::npos)
        << e.what();
  }
}

TEST(LimitsIk, StudyWithRespectLimitsStoresOnlyActuationsInsideTheBox) {
  using grid::Engine;
  const Engine e(grid::load_study_yaml(
      study_with_limits("{rod_displacement: 0.4mm, feed: [0mm, 30mm]}",
                        "kind: ik\nik: {target: {position: [0mm, 0mm, 85mm]}, orientation: free, respect_limits: true}\n"
                        "outputs: {rod_displacements: true}\n"
                        "axes: [{param: target_x, linspace: [0mm, 60mm, 7]}]\n"),
      "limits.yaml"));
  const auto rows = grid::testing::run_rows(e, grid::Backend::tbb, 1);
  const grid::RowResult& r = rows.at(0);
  const int q = e.layout().index("rod_displacement"), feed = e.layout().index("feed");
  const int feas = e.layout().index("feasible"), st = e.layout().index("status");
  ASSERT_GE(q, 0);
  ASSERT_GE(feed, 0);
  int converged = 0;
  for (std::size_t j = 0; j < 7; ++j) {
    for (std::size_t k = 0; k < 8; ++k) EXPECT_LE(std::abs(r.columns[q].f64[8 * j + k]), 0.4e-3 * (1 + 1e-12));
    EXPECT_LE(r.columns[feed].f64[j], 30e-3 * (1 + 1e-12));
    EXPECT_GE(r.columns[feed].f64[j], 0.0);
    if (r.columns[st].u8[j] == 0) {
      ++converged;
      EXPECT_EQ(r.columns[feas].u8[j], 1) << j;  // inside the box by construction
    }
  }
  EXPECT_GT(converged, 0);
  EXPECT_LT(converged, 7);
}

}  // namespace
}  // namespace vcmap
