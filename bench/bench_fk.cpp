// FK benchmarks (issue 2): vcmap-bench --benchmark_filter=BM_fk
#include <benchmark/benchmark.h>

#include <cmath>
#include <numbers>

#include "core/solvers/fk.hpp"
#include "core/solvers/dexterity.hpp"
#include "core/solvers/rod_loads.hpp"
#include "core/model/robot.hpp"

namespace vcmap {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

/// The benchmark configuration: paper robot, 40 mm stem, 20 g tip weight.
Conditions bench_conditions(double theta1_deg) {
  Conditions c;
  c.actuation = Actuation::configuration({theta1_deg * kDeg, 60 * kDeg}, {30 * kDeg, 150 * kDeg});
  c.feed = 40e-3;
  c.loads.tip_force = {0, 0.02 * 9.80665, 0};
  return c;
}

/// The paper's method: forward Euler, forward-difference Jacobian, plain Newton,
/// stop at scaled residual 1e-4 (docs/model.md §7.4).
FkOptions paper_options(int steps) {
  FkOptions o;
  o.integrator = Integrator::euler;
  o.steps_per_region = steps;
  o.jacobian = JacobianMethod::forward_difference;
  o.plain_newton = true;
  o.broyden = false;
  o.tolerance = 1e-4;
  return o;
}

/// Tip position of the benchmark configuration from a fine RK4 solve (error < 1e-12 m).
const Eigen::Vector3d& reference_tip() {
  static const Eigen::Vector3d tip = [] {
    const Robot robot(paper_robot_spec());
    Workspace ws(robot);
    FkOptions o;
    o.steps_per_region = 1024;
    o.tolerance = 1e-12;
    return solve_fk(robot, ws, bench_conditions(50), nullptr, o).tip.p;
  }();
  return tip;
}

void report(benchmark::State& st, const FkSolution& s, long solves, long integrations) {
  st.counters["integrations_per_solve"] = double(integrations) / double(solves);
  st.counters["converged"] = s.summary.ok() ? 1 : 0;
  st.counters["tip_error_um"] = (s.tip.p - reference_tip()).norm() * 1e6;
}

/// Smallest Euler step count at which the paper's method is within 10 um of the
/// reference, from its first-order error law, checked by a solve.
int paper_steps_for_10um() {
  static const int steps = [] {
    const Robot robot(paper_robot_spec());
    Workspace ws(robot);
    FkOptions o = paper_options(100);
    o.tolerance = 1e-10;  // isolate the discretisation error
    const double e100 = (solve_fk(robot, ws, bench_conditions(50), nullptr, o).tip.p -
                         reference_tip()).norm();
    int n = static_cast<int>(std::ceil(100 * e100 / 9.5e-6));
    for (;; n = n * 11 / 10) {
      o.steps_per_region = n;
      if ((solve_fk(robot, ws, bench_conditions(50), nullptr, o).tip.p - reference_tip()).norm() <
          1e-5) return n;
    }
  }();
  return steps;
}

void run_cold(benchmark::State& st, const FkOptions& o) {
  const Robot robot(paper_robot_spec());
  Workspace ws(robot);
  const Conditions c = bench_conditions(50);
  long solves = 0, integ = 0;
  FkSolution s;
  for (auto _ : st) {
    s = solve_fk(robot, ws, c, nullptr, o);
    benchmark::DoNotOptimize(s.tip.p.data());
    ++solves;
    integ += s.summary.integrations;
  }
  report(st, s, solves, integ);
}

void BM_fk_cold(benchmark::State& st) { run_cold(st, FkOptions{}); }

/// Smallest RK4 step count with a tip error <= 10 um on the benchmark configuration.
int rk4_steps_for_10um() {
  static const int steps = [] {
    const Robot robot(paper_robot_spec());
    Workspace ws(robot);
    for (int n = 1;; ++n) {
      FkOptions o;
      o.steps_per_region = n;
      if ((solve_fk(robot, ws, bench_conditions(50), nullptr, o).tip.p - reference_tip()).norm() <
          1e-5) return n;
    }
  }();
  return steps;
}

FkOptions options_10um() {
  FkOptions o;
  o.steps_per_region = rk4_steps_for_10um();
  o.jacobian_steps_per_region = 0;
  return o;
}

/// Ours at the paper's 10 um accuracy (RK4 at the fewest steps that reach it).
void BM_fk_cold_10um(benchmark::State& st) {
  run_cold(st, options_10um());
  st.counters["rk4_steps"] = rk4_steps_for_10um();
}

/// Warm solve from a neighbouring grid point (theta_1 changed by 1 deg), with its Jacobian.
void run_warm(benchmark::State& st, const FkOptions& o) {
  const Robot robot(paper_robot_spec());
  Workspace ws(robot);
  const FkSolution prev = solve_fk(robot, ws, bench_conditions(49), nullptr, o);
  const FkGuess g = prev.as_guess();
  const Conditions c = bench_conditions(50);
  long solves = 0, integ = 0;
  FkSolution s;
  for (auto _ : st) {
    s = solve_fk(robot, ws, c, &g, o);
    benchmark::DoNotOptimize(s.tip.p.data());
    ++solves;
    integ += s.summary.integrations;
  }
  report(st, s, solves, integ);
}

void BM_fk_warm(benchmark::State& st) { run_warm(st, FkOptions{}); }
void BM_fk_warm_10um(benchmark::State& st) {
  run_warm(st, options_10um());
  st.counters["rk4_steps"] = rk4_steps_for_10um();
}

/// Times one scalar integration (the residual at the converged unknowns) under `o`.
void run_integration(benchmark::State& st, const Robot& robot, const FkOptions& o) {
  Workspace ws(robot);
  const FkSolution sol = solve_fk(robot, ws, bench_conditions(50), nullptr, o);
  ResolvedConditions rc;
  std::string err;
  resolve_conditions(robot, bench_conditions(50), &rc, &err);
  Eigen::VectorXd r;
  for (auto _ : st) {
    shooting_residual(robot, ws, rc, o, sol.x, &r, nullptr, nullptr);
    benchmark::DoNotOptimize(r.data());
  }
}

/// One scalar integration: the unit of work ("integrations' worth").
void BM_fk_integration(benchmark::State& st) { run_integration(st, Robot(paper_robot_spec()), FkOptions{}); }

/// Rod loads and the limit verdict of a converged solve (core/solvers/rod_loads.hpp: one
/// recording integration plus O(rods) work), the extra cost per point of outputs.rod_loads;
/// README "Performance" gives it as a fraction of BM_fk_warm, measured in the same run.
void BM_rod_loads(benchmark::State& st) {
  const Robot robot(paper_robot_spec());
  Workspace ws(robot);
  const FkOptions o;
  const FkSolution sol = solve_fk(robot, ws, bench_conditions(50), nullptr, o);
  RobotLimits lim;
  lim.all.rod_strain = 0.04;
  lim.all.rod_displacement = 12e-3;
  for (auto _ : st) {
    const RodLoads L = rod_loads(robot, sol, o);
    const Feasibility f = evaluate_limits(robot, lim, L, sol.alpha, sol.conditions.feed);
    benchmark::DoNotOptimize(L.segments.data());
    benchmark::DoNotOptimize(f.margin);
  }
}

/// Actuation Jacobian, manipulability and inverse condition of a converged solve
/// (core/solvers/dexterity.hpp: one AD integration with 2n + 6 lanes and an LU).
void BM_dexterity(benchmark::State& st) {
  const Robot robot(paper_robot_spec());
  Workspace ws(robot);
  const FkOptions o;
  const FkSolution sol = solve_fk(robot, ws, bench_conditions(50), nullptr, o);
  for (auto _ : st) {
    const Dexterity d = dexterity(robot, ws, sol, o);
    benchmark::DoNotOptimize(d.manipulability);
  }
}

/// One scalar integration at st.range(0) RK4 steps per region (the convergence table of
/// the README: tip accuracy per microsecond). Counter ns_per_step: time per RK4 step.
void BM_fk_integration_steps(benchmark::State& st) {
  const Robot robot(paper_robot_spec());
  FkOptions o;
  o.steps_per_region = static_cast<int>(st.range(0));
  run_integration(st, robot, o);
  const double steps = double(o.steps_per_region) * (robot.num_segments() + 1);  // stem too
  st.counters["ns_per_step"] =
      benchmark::Counter(steps * 1e-9, benchmark::Counter::kIsIterationInvariantRate |
                                          benchmark::Counter::kInvert);
}

void BM_fk_paper_100(benchmark::State& st) { run_cold(st, paper_options(100)); }
/// The step count at which the paper's method reaches 10 um on this configuration
/// (README, "Convergence study").
void BM_fk_paper_10um(benchmark::State& st) {
  const int steps = paper_steps_for_10um();
  run_cold(st, paper_options(steps));
  st.counters["euler_steps"] = steps;
}

BENCHMARK(BM_fk_cold)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_fk_warm)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_fk_cold_10um)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_fk_warm_10um)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_fk_integration)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_rod_loads)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_dexterity)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_fk_integration_steps)->Arg(4)->Arg(8)->Arg(16)->Arg(32)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_fk_paper_100)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_fk_paper_10um)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace vcmap
