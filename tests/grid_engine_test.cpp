// Grid engine (grids/engine.hpp): thread-count and backend invariance to the bit, chained
// rows against cold solves, failures that do not stop a run, zipped and design axes,
// load parameterisations, interruption, sink errors and the bounded queue.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <map>
#include <numbers>
#include <stdexcept>
#include <thread>

#include "core/solvers/cc.hpp"
#include "core/solvers/fk.hpp"
#include "core/reference/lumped_rod.hpp"
#include "core/solvers/stiffness.hpp"
#include "grids/engine.hpp"
#include "grids/row_queue.hpp"
#include "grids/study.hpp"
#include "grid_test_support.hpp"

namespace vcmap::grid {
namespace {

using testing::bitwise_equal;
using testing::run_rows;

constexpr double kDeg = std::numbers::pi / 180.0;

Study load(const std::string& text) { return load_study_yaml(text, "test.yaml"); }

/// A small but complete study: the paper robot under load, several outputs.
const char* kMixedStudy = R"(
conditions:
  theta: [0deg, 40deg]
  delta: [0deg, 120deg]
  feed: 20mm
  distributed_force: [0, 1g/m, 0]
outputs: {tip_rotation: true, rings: true, shape: 7, cc: true, discrepancy: true,
          assumption3: true, rod_displacements: true}
axes:
  - {param: tip_force, values: [0g, 30g]}
  - {param: delta1, linspace: [0deg, 300deg, 3]}
  - {param: theta1, linspace: [0deg, 100deg, 8]}
)";

TEST(GridEngine, BitIdenticalForAnyThreadCountAndBackend) {
  const Engine e(load(kMixedStudy));
  RunSummary s1;
  const auto ref = run_rows(e, Backend::tbb, 1, &s1);
  ASSERT_EQ(ref.size(), 6u);
  EXPECT_EQ(s1.points_done, 48u);
  EXPECT_EQ(s1.status_counts[0], 48u);
  EXPECT_FALSE(s1.interrupted);
  for (const auto& [backend, threads] : {std::pair{Backend::tbb, 2}, std::pair{Backend::openmp, 1},
                                         std::pair{Backend::openmp, 2}}) {
    SCOPED_TRACE(std::string(to_string(backend)) + " x" + std::to_string(threads));
    const auto other = run_rows(e, backend, threads);
    ASSERT_EQ(other.size(), ref.size());
    for (const auto& [row, r] : ref) EXPECT_TRUE(bitwise_equal(r, other.at(row))) << "row " << row;
  }
  RowResult single;
  e.compute_row(3, &single);
  EXPECT_TRUE(bitwise_equal(single, ref.at(3)));
}

TEST(GridEngine, ChainedRowsEqualColdSolvesAndAreCheaper) {
  const std::string warm_text = kMixedStudy;
  const Engine warm(load(warm_text));
  const Engine cold(load(warm_text + "solver: {warm_start: false}\n"));
  const auto a = run_rows(warm, Backend::tbb, 2);
  const auto b = run_rows(cold, Backend::tbb, 2);
  const int tip = warm.layout().index("tip_position");
  const int shape = warm.layout().index("shape");
  const int integ = warm.layout().index("integrations");
  long warm_integ = 0, cold_integ = 0;
  for (const auto& [row, r] : a) {
    const RowResult& c = b.at(row);
    for (std::size_t k = 0; k < r.columns[tip].f64.size(); ++k) {
      EXPECT_NEAR(r.columns[tip].f64[k], c.columns[tip].f64[k], 1e-9) << "row " << row;
    }
    for (std::size_t k = 0; k < r.columns[shape].f64.size(); ++k) {
      EXPECT_NEAR(r.columns[shape].f64[k], c.columns[shape].f64[k], 1e-9);
    }
    for (std::size_t k = 0; k < r.columns[integ].i32.size(); ++k) {
      warm_integ += r.columns[integ].i32[k];
      cold_integ += c.columns[integ].i32[k];
    }
  }
  // Cold solves also evaluate AD Jacobians; the time ratio is in bench/bench_grid.cpp.
  EXPECT_LT(warm_integ, cold_integ) << "warm " << warm_integ << " cold " << cold_integ;
}

/// Outer axes of 2 x 10 values: chains of row starts along delta1 (heads at 0 and 8,
/// RowStarts::kLength), the heads chained along tip_force.
const char* kChainStudy = R"(
conditions:
  delta: [0deg, 30deg]
  feed: 20mm
outputs: {tip_rotation: true, shape: 5, cc: true, discrepancy: true}
axes:
  - {param: tip_force, values: [10g, 30g], direction: [0, 1, 0]}
  - {param: theta2, linspace: [10deg, 100deg, 10]}
  - {param: theta1, linspace: [0deg, 90deg, 6]}
)";

TEST(GridEngine, RowStartsChainAndStayBitIdenticalInAnyOrder) {
  const Engine e(load(kChainStudy));
  ASSERT_EQ(e.study().row_count(), 20u);
  const auto ref = run_rows(e, Backend::tbb, 1);
  ASSERT_EQ(ref.size(), 20u);
  // Every row alone (no cache: its chain is computed again), in reverse order, and runs
  // of a few rows (a resumed run) on both backends: the same bits.
  testing::expect_rows_independent_of_order(e, ref, {19, 13, 9, 8, 7, 1, 0}, {17, 3, 12});
  // The chained starts equal cold solves and cost less than the cold one of their chain.
  const Engine cold(load(std::string(kChainStudy) + "solver: {warm_start: false}\n"));
  const auto c = run_rows(cold, Backend::tbb, 1);
  const int tip = e.layout().index("tip_position");
  const int integ = e.layout().index("integrations");
  long chained = 0, heads = 0;
  for (const auto& [row, r] : ref) {
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(r.columns[tip].f64[k], c.at(row).columns[tip].f64[k], 1e-9);
    (row == 0 ? heads : chained) += r.columns[integ].i32[0];
  }
  EXPECT_LT(static_cast<double>(chained) / 19, 0.75 * heads) << "chained " << chained << " head " << heads;
}

TEST(GridEngine, PointsMatchDirectSolves) {
  const Engine e(load(kMixedStudy));
  const auto rows = run_rows(e, Backend::tbb, 2);
  const int tip = e.layout().index("tip_position");
  const int cc_tip = e.layout().index("cc_tip_position");
  const int dpos = e.layout().index("tip_discrepancy");
  const int rods = e.layout().index("rod_displacement");
  const std::size_t L = e.study().row_length();
  for (std::size_t flat : {std::size_t{0}, std::size_t{13}, std::size_t{47}}) {
    RobotSpec spec;
    Conditions c;
    std::string err;
    ASSERT_TRUE(e.point_conditions(flat, &spec, &c, &err)) << err;
    const Robot robot(spec);
    Workspace ws(robot);
    FkOutputs outs;
    for (int k = 0; k < 7; ++k) outs.shape_samples.push_back(k / 6.0);
    const FkSolution s = solve_fk(robot, ws, c, nullptr, e.study().solver, outs);
    ASSERT_TRUE(s.summary.ok());
    CcSolution cc;
    ASSERT_TRUE(solve_cc(robot, c, &cc, &err, outs.shape_samples));
    const RowResult& r = rows.at(flat / L);
    const std::size_t j = flat % L;
    for (int a = 0; a < 3; ++a) {
      EXPECT_NEAR(r.columns[tip].f64[3 * j + a], s.tip.p[a], 1e-9);
      EXPECT_EQ(r.columns[cc_tip].f64[3 * j + a], cc.tip.p[a]);
    }
    EXPECT_NEAR(r.columns[dpos].f64[j], discrepancy(s, cc).position, 1e-9);
    // The tip weight of row 1 points along +y_w.
    if (flat / L >= 3) {
      EXPECT_NEAR(c.loads.tip_force.y(), 0.03 * 9.80665, 1e-15);
    }
    const auto q = rod_displacements_from_alpha(robot, s.alpha);
    EXPECT_EQ(r.columns[rods].f64[8 * j + 5], q[1][1]);
  }
  EXPECT_EQ(rows.at(0).columns[e.layout().index("status")].u8[0], 0);
}

/// Stiffness outputs of a design study (segment length x bend, the Fig. 7 setting): each
/// point's compliance, directional stiffness, stability and lumped-rod stiffness equal
/// those of a direct solve, thread counts give the same bits, and the VCM is stiffer than
/// the lumped rod (the paper's Fig. 7 finding).
TEST(GridEngine, StiffnessOutputsMatchDirectEvaluation) {
  const Engine e(load(R"(
robot:
  name: one segment
  rod: {diameter: 0.37mm, E: 50GPa, nu: 0.33}
  segments:
    - {length: 40mm, rod_total_length: 540mm, rods: {count: 4, pitch_radius: 0.85mm}}
  end_effector_length: 0mm
conditions: {theta: [0deg], delta: [30deg], feed: 0mm, tip_force: [0, 5g, 0]}
outputs: {tip_rotation: true, stiffness: true, lumped: true}
axes:
  - zip:
      - {param: length1, values: [30mm, 50mm]}
      - {param: rod_total_length1, values: [530mm, 550mm]}
  - {param: theta1, linspace: [0deg, 100deg, 5]}
)"));
  const auto rows = run_rows(e, Backend::tbb, 2);
  const auto rows1 = run_rows(e, Backend::openmp, 1);
  const StudySchema& L = e.layout();
  const int comp = L.index("compliance"), kd = L.index("directional_stiffness");
  const int stable = L.index("stable"), lk = L.index("lumped_directional_stiffness");
  ASSERT_GE(comp, 0);
  ASSERT_GE(lk, 0);
  ASSERT_GE(L.index("min_stiffness_eigenvalue"), 0);
  for (const auto& [r, res] : rows) EXPECT_TRUE(bitwise_equal(res, rows1.at(r))) << "row " << r;
  const std::size_t n = e.study().row_length();
  for (std::size_t flat = 0; flat < e.study().point_count(); ++flat) {
    RobotSpec spec;
    Conditions c;
    std::string err;
    ASSERT_TRUE(e.point_conditions(flat, &spec, &c, &err)) << err;
    const Robot robot(spec);
    Workspace ws(robot);
    const FkSolution s = solve_fk(robot, ws, c, nullptr, e.study().solver);
    ASSERT_TRUE(s.summary.ok());
    StiffnessWorkspace sws(robot);
    Compliance direct;
    ASSERT_TRUE(vcm_compliance(robot, sws, s, e.study().solver, StiffnessOptions{}, &direct));
    const RowResult& row = rows.at(flat / n);
    const std::size_t j = flat % n;
    const double scale = direct.C.cwiseAbs().maxCoeff();
    for (int a = 0; a < 36; ++a) {
      // Chained and cold solves agree to the solver tolerance, and so do their compliances.
      EXPECT_NEAR(row.columns[comp].f64[36 * j + a], direct.C(a / 6, a % 6), 1e-6 * scale) << flat;
    }
    EXPECT_EQ(row.columns[stable].u8[j], direct.stability.stable ? 1 : 0);
    const LumpedComparison lc = compare_with_lumped_rod(robot, s, LumpedRodOptions{}, StiffnessOptions{});
    ASSERT_TRUE(lc.ok) << lc.message;
    for (int a = 0; a < 3; ++a) {
      const double k = row.columns[kd].f64[3 * j + a], kl = row.columns[lk].f64[3 * j + a];
      if (std::isinf(direct.directional[a])) {
        EXPECT_TRUE(std::isinf(k));
      } else {
        EXPECT_NEAR(k, direct.directional[a], 1e-6 * std::abs(direct.directional[a]));
      }
      EXPECT_NEAR(kl, lc.compliance.directional[a], 1e-6 * std::abs(lc.compliance.directional[a]));
      EXPECT_GT(k, kl) << "point " << flat << " axis " << a;
    }
  }
}

TEST(GridEngine, OnePointGridEqualsSolveFk) {
  const Engine e(load(R"(
conditions: {theta: [30deg, 20deg], delta: [10deg, 100deg], feed: 30mm, tip_force: [0, 0.1N, 0]}
outputs: {solver: true}
axes: [{param: base_rotation, values: [20deg]}]
)"));
  const auto rows = run_rows(e, Backend::openmp, 2);
  ASSERT_EQ(rows.size(), 1u);
  const Robot robot(paper_robot_spec());
  Workspace ws(robot);
  Conditions c;
  c.actuation = Actuation::configuration({30 * kDeg, 20 * kDeg}, {10 * kDeg, 100 * kDeg});
  c.feed = 30e-3;
  c.base_rotation = 20 * kDeg;
  c.loads.tip_force = {0, 0.1, 0};
  const FkSolution s = solve_fk(robot, ws, c, nullptr, e.study().solver);
  const RowResult& r = rows.at(0);
  EXPECT_EQ(r.columns[e.layout().index("status")].u8[0], 0);
  for (int a = 0; a < 3; ++a) EXPECT_EQ(r.columns[e.layout().index("tip_position")].f64[a], s.tip.p[a]);
  EXPECT_EQ(r.columns[e.layout().index("iterations")].i32[0], s.summary.iterations);
  EXPECT_EQ(r.columns[e.layout().index("integrations")].i32[0], s.summary.integrations);
}

TEST(GridEngine, ZippedAxisSetsBothParameters) {
  const Engine e(load(R"(
axes:
  - zip:
      - {param: theta1, linspace: [0deg, 60deg, 4]}
      - {param: theta2, values: [0deg, 10deg, 20deg, 30deg]}
  - {param: delta1, values: [0deg, 90deg]}
)"));
  const auto rows = run_rows(e, Backend::tbb, 2);
  ASSERT_EQ(rows.size(), 4u);
  const int th2 = e.layout().index("theta2");
  ASSERT_GE(th2, 0);
  for (std::size_t r = 0; r < 4; ++r) {
    for (std::size_t j = 0; j < 2; ++j) {
      EXPECT_EQ(rows.at(r).columns[th2].f64[j], e.study().axes[0].values[1][r]);
      RobotSpec spec;
      Conditions c;
      std::string err;
      ASSERT_TRUE(e.point_conditions(2 * r + j, &spec, &c, &err));
      EXPECT_EQ(c.actuation.theta[0], e.study().axes[0].values[0][r]);
      EXPECT_EQ(c.actuation.theta[1], e.study().axes[0].values[1][r]);
      EXPECT_EQ(c.actuation.delta[0], e.study().axes[1].values[0][j]);
    }
  }
}

TEST(GridEngine, FailuresAreRecordedAndTheRunGoesOn) {
  // Along each row: a pitch radius of 0.2 mm makes the rods overlap (an invalid design),
  // and a 50 g tip weight cannot be solved in a budget of 3 iterations, while the unloaded
  // points converge in one (no load: the FK residual is linear in the unknowns).
  const Engine e(load(R"(
solver: {max_iterations: 3, continuation: false}
conditions: {feed: 20mm}
outputs: {discrepancy: true, cc: true}
axes:
  - {param: delta1, values: [0deg, 90deg]}
  - zip:
      - {param: theta1, values: [5deg, 10deg, 15deg, 20deg, 25deg, 30deg]}
      - {param: pitch_radius, values: [0.85mm, 0.85mm, 0.2mm, 0.85mm, 0.85mm, 0.85mm]}
      - {param: tip_force, values: [0g, 0g, 0g, 50g, 0g, 0g]}
)"));
  EXPECT_EQ(e.design_count(), 6u);
  EXPECT_EQ(e.invalid_designs(), 1u);
  EXPECT_NE(e.first_design_error().find("overlap"), std::string::npos) << e.first_design_error();
  RunSummary s;
  const auto rows = run_rows(e, Backend::tbb, 2, &s);
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(s.points_done, 12u);
  const int st = e.layout().index("status");
  const int tip = e.layout().index("tip_position");
  const int cc = e.layout().index("cc_tip_position");
  const int disc = e.layout().index("tip_discrepancy");
  for (const auto& [row, r] : rows) {
    SCOPED_TRACE(row);
    const auto& status = r.columns[st].u8;
    EXPECT_EQ(status[0], 0);
    EXPECT_EQ(status[1], 0);
    EXPECT_EQ(status[2], static_cast<std::uint8_t>(SolveStatus::invalid_input));
    EXPECT_TRUE(std::isnan(r.columns[tip].f64[6]));
    EXPECT_TRUE(std::isnan(r.columns[cc].f64[6]));  // no conditions for an invalid design
    EXPECT_EQ(status[3], static_cast<std::uint8_t>(SolveStatus::max_iterations));
    EXPECT_TRUE(std::isnan(r.columns[tip].f64[9]));
    EXPECT_TRUE(std::isnan(r.columns[disc].f64[3]));
    EXPECT_FALSE(std::isnan(r.columns[cc].f64[9]));  // the CC model needs no solve
    EXPECT_EQ(status[4], 0);  // the chain recovers with a cold start
    EXPECT_EQ(status[5], 0);
    EXPECT_FALSE(std::isnan(r.columns[tip].f64[15]));
  }
  EXPECT_EQ(s.status_counts[0], 8u);
  EXPECT_EQ(s.status_counts[1], 2u);
  EXPECT_EQ(s.status_counts[3], 2u);
}

TEST(GridEngine, ContinuationRescuesHardColdStarts) {
  // A 175-178 deg bend under a 50 g tip weight: Levenberg-Marquardt from the straight state
  // does not converge in 60 iterations, ramping actuation and load does.
  const std::string base = R"(
conditions: {tip_force: [0, 50g, 0], feed: 40mm}
outputs: {solver: true}
axes: [{param: theta1, values: [175deg, 178deg]}]
)";
  const Engine direct(load(base + "solver: {continuation: false, warm_start: false}\n"));
  const Engine ramped(load(base + "solver: {continuation: [4, 16], warm_start: false}\n"));
  const auto a = run_rows(direct, Backend::tbb, 1);
  const auto b = run_rows(ramped, Backend::tbb, 1);
  const int st = direct.layout().index("status");
  const int it = direct.layout().index("iterations");
  for (int j = 0; j < 2; ++j) {
    EXPECT_NE(a.at(0).columns[st].u8[j], 0) << a.at(0).columns[it].i32[j];
    EXPECT_EQ(b.at(0).columns[st].u8[j], 0) << b.at(0).columns[it].i32[j];
    // The ramp's iterations are counted too.
    EXPECT_GT(b.at(0).columns[it].i32[j], a.at(0).columns[it].i32[j]);
  }
}

TEST(GridEngine, LoadByMagnitudeEqualsComponentsAndAnglesRotateIt) {
  const std::string rest = R"(
  - {param: theta1, values: [20deg, 40deg]}
conditions: {theta: [0, 30deg], delta: [0, 90deg]}
)";
  const Engine mag(load("axes:\n  - {param: tip_force, values: [0N, 0.1N, 0.2N]}" + rest));
  const Engine comp(load("axes:\n  - {param: tip_force_y, values: [0N, 0.1N, 0.2N]}" + rest));
  const Engine ang(load("conditions: {tip_force: [0.1N, 0, 0]}\naxes:\n  - {param: tip_force_azimuth, values: [0deg, 90deg]}\n  - {param: theta1, values: [20deg]}\n"));
  const auto a = run_rows(mag, Backend::tbb, 1);
  const auto b = run_rows(comp, Backend::tbb, 1);
  for (const auto& [row, r] : a) EXPECT_TRUE(bitwise_equal(r, b.at(row)));
  RobotSpec spec;
  Conditions c;
  std::string err;
  ASSERT_TRUE(ang.point_conditions(1, &spec, &c, &err));
  EXPECT_NEAR(c.loads.tip_force.x(), 0.0, 1e-15);
  EXPECT_NEAR(c.loads.tip_force.y(), 0.1, 1e-15);
  EXPECT_NEAR(c.loads.tip_force.z(), 0.0, 1e-15);
}

TEST(GridEngine, RodDisplacementAxisMovesTheAntagonistAndKeepsThePerpendicularPair) {
  const Engine e(load(R"(
conditions: {rods: [[0, 0.2mm, 0, -0.2mm], [0, 0, 0, 0]]}
outputs: {rod_displacements: true}
axes: [{param: q1_1, values: [-0.5mm, 0.5mm]}]
)"));
  RobotSpec spec;
  Conditions c;
  std::string err;
  ASSERT_TRUE(e.point_conditions(0, &spec, &c, &err));
  const Eigen::VectorXd& q = c.actuation.q[0];
  EXPECT_NEAR(q[0], -0.5e-3, 1e-15);
  EXPECT_NEAR(q[2], 0.5e-3, 1e-15);
  EXPECT_NEAR(q[1], 0.2e-3, 1e-15);
  EXPECT_NEAR(q[3], -0.2e-3, 1e-15);
  const auto rows = run_rows(e, Backend::tbb, 1);
  const auto& out = rows.at(0).columns[e.layout().index("rod_displacement")].f64;
  EXPECT_NEAR(out[8 + 0], 0.5e-3, 1e-15);
  EXPECT_NEAR(out[8 + 2], -0.5e-3, 1e-15);
  EXPECT_EQ(rows.at(0).columns[0].u8[1], 0);
}

TEST(GridEngine, DesignAxesBuildOneRobotPerCombination) {
  const Engine e(load(R"(
axes:
  - {param: rod_diameter, values: [0.3mm, 0.37mm, 1.5mm]}
  - {param: L_all, values: [543mm, 700mm]}
  - {param: theta1, values: [30deg, 60deg]}
conditions: {theta: [0, 20deg]}
)"));
  EXPECT_EQ(e.design_count(), 6u);
  EXPECT_EQ(e.invalid_designs(), 2u);  // 1.5 mm rods overlap at 0.85 mm pitch radius
  RobotSpec spec;
  Conditions c;
  std::string err;
  ASSERT_TRUE(e.point_conditions(2 * 2 + 1 * 2 + 1, &spec, &c, &err));  // d = 0.37, L_all = 700
  EXPECT_EQ(spec.segments[0].material.diameter, 0.37e-3);
  EXPECT_EQ(spec.segments[1].material.diameter, 0.37e-3);
  EXPECT_EQ(spec.segments[0].rod_total_length, 0.7);
  EXPECT_NEAR(spec.segments[1].rod_total_length, 0.725, 1e-15);  // offset kept
  EXPECT_FALSE(e.point_conditions(4 * 2, &spec, &c, &err));
  const auto rows = run_rows(e, Backend::openmp, 2);
  const auto& st = rows.at(4).columns[0].u8;
  EXPECT_EQ(st[0], 3);
  EXPECT_EQ(rows.at(3).columns[0].u8[1], 0);
  // Longer rods relax the bend (docs/model.md §13, theta_VC = theta_CC cL/(1 + cL)): tips differ.
  const int tip = e.layout().index("tip_position");
  EXPECT_GT(std::abs(rows.at(2).columns[tip].f64[3] - rows.at(3).columns[tip].f64[3]), 1e-4);
}

TEST(GridEngine, StopFlagFinishesRowsInFlight) {
  const Engine e(load("axes:\n  - {param: delta1, linspace: [0deg, 350deg, 60]}\n"
                      "  - {param: theta1, values: [10deg, 20deg]}\n"));
  std::atomic<bool> stop{false};
  std::size_t delivered = 0;
  EngineOptions o;
  o.threads = 2;
  const RunSummary s = e.run_all(o, [&](const RowResult&) {
    ++delivered;
    stop = true;
  }, {}, &stop);
  EXPECT_TRUE(s.interrupted);
  EXPECT_EQ(s.rows_done, delivered);
  EXPECT_GE(delivered, 1u);
  EXPECT_LT(delivered, 60u);
  std::atomic<bool> already{true};
  const RunSummary none = e.run_all(o, [&](const RowResult&) {}, {}, &already);
  EXPECT_EQ(none.rows_done, 0u);
  EXPECT_TRUE(none.interrupted);
}

TEST(GridEngine, SinkErrorsPropagateWithoutDeadlock) {
  const Engine e(load(kMixedStudy));
  EngineOptions o;
  o.threads = 2;
  o.queue_rows = 1;
  int calls = 0;
  EXPECT_THROW(e.run_all(o, [&](const RowResult&) {
    if (++calls == 2) throw std::runtime_error("disk full");
  }), std::runtime_error);
  EXPECT_EQ(calls, 2);
}

TEST(GridEngine, QueueBoundsRowsInFlight) {
  const Engine e(load(kMixedStudy));
  EngineOptions o;
  o.threads = 2;
  o.queue_rows = 1;
  std::size_t n = 0;
  Progress last;
  const RunSummary s = e.run_all(o, [&](const RowResult&) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    ++n;
  }, [&](const Progress& p) { last = p; });
  EXPECT_EQ(n, 6u);
  EXPECT_LE(s.queue_high_water, 1u);
  EXPECT_EQ(last.rows_done, 6u);
  EXPECT_EQ(last.points_done, 48u);
  EXPECT_EQ(last.points_total, 48u);
}

TEST(GridEngine, RunsOnlyTheRowsAsked) {
  const Engine e(load(kMixedStudy));
  std::vector<std::size_t> got;
  const RunSummary s = e.run({5, 1}, EngineOptions{}, [&](const RowResult& r) { got.push_back(r.row); });
  std::sort(got.begin(), got.end());
  EXPECT_EQ(got, (std::vector<std::size_t>{1, 5}));
  EXPECT_EQ(s.points_done, 16u);
  EXPECT_THROW(e.run({6}, EngineOptions{}, [](const RowResult&) {}), std::out_of_range);
}

TEST(BoundedQueue, BlocksWhenFullAndDrainsAfterClose) {
  BoundedQueue<int> q(2);
  EXPECT_TRUE(q.push(1));
  EXPECT_TRUE(q.push(2));
  std::atomic<bool> pushed{false};
  std::thread producer([&] {
    q.push(3);  // blocks until the consumer pops
    pushed = true;
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(30));
  EXPECT_FALSE(pushed);
  int v = 0;
  EXPECT_EQ(q.pop_for(&v, std::chrono::milliseconds(100)), BoundedQueue<int>::Pop::item);
  EXPECT_EQ(v, 1);
  producer.join();
  EXPECT_TRUE(pushed);
  q.close();
  EXPECT_FALSE(q.push(4));
  EXPECT_EQ(q.pop_for(&v, std::chrono::milliseconds(10)), BoundedQueue<int>::Pop::item);
  EXPECT_EQ(v, 2);
  EXPECT_EQ(q.pop_for(&v, std::chrono::milliseconds(10)), BoundedQueue<int>::Pop::item);
  EXPECT_EQ(v, 3);
  EXPECT_EQ(q.pop_for(&v, std::chrono::milliseconds(10)), BoundedQueue<int>::Pop::closed);
  EXPECT_EQ(q.high_water(), 2u);
}

TEST(GridEngine, PullsRowsFromASourceWithBothBackends) {
  const Engine e(load(kMixedStudy));
  std::vector<RowResult> reference(6);
  for (std::size_t r = 0; r < 6; ++r) e.compute_row(r, &reference[r]);
  for (Backend b : {Backend::tbb, Backend::openmp}) {
    std::vector<std::size_t> order = {4, 0, 5, 2};
    std::size_t next = 0;
    std::vector<std::size_t> got;
    EngineOptions o;
    o.backend = b;
    o.threads = 2;
    const RunSummary s = e.run(
        RowSource([&]() -> std::optional<std::size_t> {
          if (next == order.size()) return std::nullopt;
          return order[next++];
        }),
        order.size(), o,
        [&](const RowResult& r) {
          got.push_back(r.row);
          for (std::size_t c = 0; c < r.columns.size(); ++c) {
            const Column &x = r.columns[c], &y = reference[r.row].columns[c];
            EXPECT_EQ(x.u8, y.u8);
            EXPECT_EQ(x.i32, y.i32);
            ASSERT_EQ(x.f64.size(), y.f64.size());
            if (!x.f64.empty()) {  // memcmp of an empty vector's null data() is undefined
              EXPECT_EQ(std::memcmp(x.f64.data(), y.f64.data(), 8 * x.f64.size()), 0) << "column " << c;
            }
          }
        });
    std::sort(got.begin(), got.end());
    EXPECT_EQ(got, (std::vector<std::size_t>{0, 2, 4, 5})) << to_string(b);
    EXPECT_FALSE(s.interrupted);
    EXPECT_EQ(s.points_done, 4 * e.study().row_length());
  }
  std::size_t calls = 0;
  EXPECT_THROW(e.run(RowSource([&]() -> std::optional<std::size_t> {
                       if (calls++ == 0) return 6;
                       return std::nullopt;
                     }),
                     1, EngineOptions{}, [](const RowResult&) {}),
               std::out_of_range);
}

}  // namespace
}  // namespace vcmap::grid
