// Stiffness benchmarks (issue 4): vcmap-bench --benchmark_filter=BM_stiffness
//
// At one solved point of the paper robot (40 mm stem, 20 g tip weight, the FK benchmark's
// configuration): the compliance by the implicit function theorem (one dual integration
// and one LU solve) against central finite differences of full FK solves, and against
// the FK solve itself, cold and warm. Aim: the IFT compliance costs at most 2x a solve.
#include <benchmark/benchmark.h>

#include <numbers>

#include "core/solvers/fk.hpp"
#include "core/reference/lumped_rod.hpp"
#include "core/paper/fig7.hpp"
#include "core/model/robot.hpp"
#include "core/solvers/stiffness.hpp"

namespace vcmap {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

Conditions stiffness_conditions(double theta1_deg) {
  Conditions c;
  c.actuation = Actuation::configuration({theta1_deg * kDeg, 60 * kDeg}, {30 * kDeg, 150 * kDeg});
  c.feed = 40e-3;
  c.loads.tip_force = {0, 0.02 * 9.80665, 0};
  return c;
}

struct Fixture {
  Robot robot{paper_robot_spec()};
  Workspace ws{robot};
  StiffnessWorkspace sws{robot};
  FkOptions opt;
  FkSolution sol = solve_fk(robot, ws, stiffness_conditions(50), nullptr, opt);
};

/// The reference cost: a cold FK solve (straight initial guess).
void BM_stiffness_fk_cold(benchmark::State& st) {
  Fixture f;
  const Conditions c = stiffness_conditions(50);
  for (auto _ : st) {
    FkSolution s = solve_fk(f.robot, f.ws, c, nullptr, f.opt);
    benchmark::DoNotOptimize(s.tip.p.data());
  }
}

/// A warm FK solve from the neighbouring grid point (theta_1 - 1 deg), as in a grid row.
void BM_stiffness_fk_warm(benchmark::State& st) {
  Fixture f;
  const FkGuess g = solve_fk(f.robot, f.ws, stiffness_conditions(49), nullptr, f.opt).as_guess();
  const Conditions c = stiffness_conditions(50);
  for (auto _ : st) {
    FkSolution s = solve_fk(f.robot, f.ws, c, &g, f.opt);
    benchmark::DoNotOptimize(s.tip.p.data());
  }
}

/// Compliance by the implicit function theorem at the solved point.
void BM_stiffness_ift(benchmark::State& st) {
  Fixture f;
  Compliance c;
  const StiffnessOptions so;
  vcm_compliance(f.robot, f.sws, f.sol, f.opt, so, &c);  // reference sign computed once
  for (auto _ : st) {
    vcm_compliance(f.robot, f.sws, f.sol, f.opt, so, &c);
    benchmark::DoNotOptimize(c.C.data());
  }
  st.counters["ok"] = c.ok ? 1 : 0;
  st.counters["k_y_N_per_m"] = c.directional.y();
}

/// The same with the transfer compliance of both rings.
void BM_stiffness_ift_rings(benchmark::State& st) {
  Fixture f;
  Compliance c;
  StiffnessOptions so;
  so.rings = {1, 2};
  vcm_compliance(f.robot, f.sws, f.sol, f.opt, so, &c);
  for (auto _ : st) {
    vcm_compliance(f.robot, f.sws, f.sol, f.opt, so, &c);
    benchmark::DoNotOptimize(c.C.data());
  }
}

/// Compliance by central differences of 12 FK solves warm-started from the solution.
void BM_stiffness_fd(benchmark::State& st) {
  Fixture f;
  Matrix6d C;
  bool ok = true;
  for (auto _ : st) {
    ok = vcm_compliance_fd(f.robot, f.ws, f.sol, f.opt, 1e-4, &C) && ok;
    benchmark::DoNotOptimize(C.data());
  }
  Compliance ift;
  vcm_compliance(f.robot, f.sws, f.sol, f.opt, StiffnessOptions{}, &ift);
  st.counters["ok"] = ok ? 1 : 0;
  st.counters["rel_diff_to_ift"] = (C - ift.C).norm() / ift.C.norm();
}

/// One Fig. 7 point of the lumped rod: couple matching plus its compliance.
void BM_stiffness_lumped_point(benchmark::State& st) {
  const Fig7Study study;
  const Robot robot(fig7_segment_spec(study, 40e-3));
  Workspace ws(robot);
  Conditions c;
  c.actuation = Actuation::configuration({60 * kDeg}, {0});
  const FkSolution vc = solve_fk(robot, ws, c, nullptr, FkOptions{});
  for (auto _ : st) {
    LumpedComparison lc = compare_with_lumped_rod(robot, vc, LumpedRodOptions{}, StiffnessOptions{});
    benchmark::DoNotOptimize(lc.compliance.C.data());
  }
}

BENCHMARK(BM_stiffness_fk_cold)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_stiffness_fk_warm)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_stiffness_ift)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_stiffness_ift_rings)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_stiffness_fd)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_stiffness_lumped_point)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace vcmap
