// Disk model (core/reference/disk_model.hpp) vs the VCM: time per solve for the same configuration,
// and growth with the number of disks. Fig. 8 segment (38 mm, 4 rods), 30 deg bend and a
// 20 mN out-of-plane tip force, so that torsion and every constraint force are active.
//
//   ./build/bench/vcmap-bench --benchmark_filter=BM_disks
#include <benchmark/benchmark.h>

#include <numbers>

#include "core/reference/disk_model.hpp"
#include "core/solvers/fk.hpp"
#include "core/paper/fig8.hpp"

namespace {

using namespace vcmap;

Conditions bench_conditions() {
  Conditions c;
  c.actuation = Actuation::configuration({30 * std::numbers::pi / 180}, {0.0});
  c.loads.tip_force = Eigen::Vector3d(0, 0.02, 0);
  return c;
}

FkSolution vcm_reference(const Robot& robot, const Conditions& c) {
  Workspace ws(robot);
  FkOutputs outs;
  for (int k = 0; k <= 400; ++k) outs.shape_samples.push_back(k / 400.0);
  return solve_fk(robot, ws, c, nullptr, FkOptions{}, outs);
}

// The VCM solve of the same configuration (default options, cold start).
void BM_disks_vcm_reference(benchmark::State& state) {
  const Robot robot(fig8_robot_spec());
  const Conditions c = bench_conditions();
  Workspace ws(robot);
  for (auto _ : state) {
    FkSolution s = solve_fk(robot, ws, c, nullptr, FkOptions{});
    benchmark::DoNotOptimize(s.tip.p);
    if (!s.summary.ok()) state.SkipWithError("VCM not converged");
  }
}
BENCHMARK(BM_disks_vcm_reference)->Unit(benchmark::kMillisecond);

// One disk-model solve with default options, seeded by the VCM solution (as
// compare_disks_vcm does; the solver falls back to continuation from the straight state).
// Argument: disks in the segment, including the end disk.
void BM_disks_solve(benchmark::State& state) {
  const Robot robot(fig8_robot_spec());
  const Conditions c = bench_conditions();
  const FkSolution vcm = vcm_reference(robot, c);
  DiskProblem P;
  std::string err;
  if (!make_disk_problem(robot, c, DiskLayout{{static_cast<int>(state.range(0))}}, &P, &err)) {
    state.SkipWithError(err.c_str());
    return;
  }
  DiskSolution s;
  for (auto _ : state) {
    s = solve_disk_problem(P, DiskOptions{}, &vcm);
    benchmark::DoNotOptimize(s.tip.p);
    if (!s.summary.ok()) state.SkipWithError("disk model not converged");
  }
  state.counters["unknowns"] = s.unknowns;
  state.counters["newton_iterations"] = s.summary.iterations;
  state.counters["jacobians"] = s.summary.jacobian_evaluations;
}
BENCHMARK(BM_disks_solve)->Arg(1)->Arg(2)->Arg(4)->Arg(8)->Unit(benchmark::kMillisecond);

}  // namespace

namespace {

using namespace vcmap;

// Large bend (Fig. 8 scenario (d) style): theta 90 deg, 20 mN out of plane. Cold: as
// `vcmap disks` (VCM guess, then continuation from straight). Warm: seeded by the
// solution at 90 - range(1) deg, as the assumption map does along its theta axis.
// Arguments: disks, theta step of the warm start in deg (0 = cold).
void BM_disks_large_bend(benchmark::State& state) {
  const Robot robot(fig8_robot_spec());
  auto cond = [](double deg) {
    Conditions c;
    c.actuation = Actuation::configuration({deg * std::numbers::pi / 180}, {0.0});
    c.loads.tip_force = Eigen::Vector3d(0, 0.02, 0);
    return c;
  };
  const int disks = static_cast<int>(state.range(0));
  const double step = static_cast<double>(state.range(1));
  const Conditions c = cond(90);
  const FkSolution vcm = vcm_reference(robot, c);
  DiskProblem P, P0;
  std::string err;
  if (!make_disk_problem(robot, c, DiskLayout{{disks}}, &P, &err) ||
      !make_disk_problem(robot, cond(90 - step), DiskLayout{{disks}}, &P0, &err)) {
    state.SkipWithError(err.c_str());
    return;
  }
  DiskSolution s0;
  if (step > 0) {
    const FkSolution vcm0 = vcm_reference(robot, cond(90 - step));
    s0 = solve_disk_problem(P0, DiskOptions{}, &vcm0);
    if (!s0.summary.ok()) {
      state.SkipWithError("warm-start solution not converged");
      return;
    }
  }
  const DiskWarmStart warm{&P0, &s0};
  DiskSolution s;
  for (auto _ : state) {
    s = solve_disk_problem(P, DiskOptions{}, &vcm, {}, step > 0 ? &warm : nullptr);
    benchmark::DoNotOptimize(s.tip.p);
    if (!s.summary.ok()) state.SkipWithError("disk model not converged");
  }
  state.counters["newton_iterations"] = s.summary.iterations;
  state.counters["continuation_steps"] = s.continuation_steps;
  state.counters["start"] = static_cast<int>(s.start);
}
BENCHMARK(BM_disks_large_bend)
    ->Args({10, 0})->Args({10, 10})->Args({10, 5})->Args({4, 0})->Args({4, 10})
    ->Unit(benchmark::kMillisecond)->Iterations(1);

}  // namespace
