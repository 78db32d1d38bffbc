// IK path-following benchmarks (issue 3): vcmap-bench --benchmark_filter=BM_ik
//
// The paper's test (section III.D): 900 targets at 0.2 mm on the 60 x 30 mm rectangle at
// z = 90 mm, identity orientation (paper_path_targets(), core/solvers/ik.hpp), solved in order,
// each warm-started from the previous solution, unloaded and with a 20 g tip weight
// (+y_w). Per-target solve times (wall clock, and thread CPU time, which a loaded
// machine disturbs less) give mean, p99 and max; the first target is a cold start and
// is included. Accuracy: the actuation each solve commands is run through a fine FK
// (RK4, 256 steps, error < 1e-11 m) and compared with the target.
//
//   BM_ik_path, BM_ik_path_loaded   ours: tip-to-base, RK4 at the fewest steps per region
//                                   (<= 16) with a max path error <= 0.5 um, AD Jacobian,
//                                   Broyden warm starts, tolerance 1 nm / 1e-8 rad
//   BM_ik_path_paper_100            the paper's method: forward Euler, forward-difference
//                                   Jacobian, plain Newton, stop at |[p(0); w]| <= 1e-4
//                                   (m, rad), 100 Euler steps per region
//   BM_ik_path_paper_10um           the same at the Euler step count whose discretisation
//                                   error on the path is 10 um
// The paper cases report speedup counters: their mean time over ours (unloaded path,
// measured in the same run).
//
//   BM_cc_ik                        the CC IK alone (solve_cc_ik, chord reduction) on 17
//                                   full-pose tip targets: 8 CC FK poses of bent
//                                   configurations and every 100th path target
//   BM_cc_two_arcs_stem             the VC IK's cold guess of the same targets: the two-arc
//                                   chord problem with the unloaded stem coupling B_1 / B_0
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <string>
#include <vector>

#include "core/solvers/cc.hpp"
#include "core/solvers/cc_ik.hpp"
#include "core/solvers/fk.hpp"
#include "core/solvers/ik.hpp"
#include "core/paper/paper_path.hpp"
#include "core/model/robot.hpp"

namespace vcmap {
namespace {

const Eigen::Vector3d kWeight20g(0, 0.02 * 9.80665, 0);  // [N]

const Robot& robot() {
  static const Robot r(paper_robot_spec());
  return r;
}

const std::vector<Pose>& targets() {
  static const std::vector<Pose> t = paper_path_targets(PaperPathOptions{});
  return t;
}

double thread_cpu_us() {
  timespec t;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return t.tv_sec * 1e6 + t.tv_nsec * 1e-3;
}

/// The paper's method (docs/model.md §7.4): Euler, forward differences, plain Newton, 1e-4 stop.
IkOptions paper_options(int steps) {
  IkOptions o;
  o.integrator = Integrator::euler;
  o.steps_per_region = steps;
  o.jacobian = JacobianMethod::forward_difference;
  o.plain_newton = true;
  o.broyden = false;
  o.continuation = false;
  o.paper_residual_norm = 1e-4;
  return o;
}

IkOptions our_options(int steps) {
  IkOptions o;
  o.steps_per_region = steps;
  return o;
}

/// One pass over the path: the solutions (not timed beyond the solves themselves).
struct Pass {
  std::vector<IkSolution> sol;
  std::vector<double> wall_us, cpu_us;
};

Pass solve_path(const IkOptions& o, bool loaded, const std::vector<std::size_t>* subset = nullptr) {
  IkWorkspace ws(robot());
  Pass p;
  IkGuess g;
  bool have = false;
  const std::size_t m = subset ? subset->size() : targets().size();
  p.sol.reserve(m);
  for (std::size_t q = 0; q < m; ++q) {
    const std::size_t k = subset ? (*subset)[q] : q;
    IkConditions c;
    c.target.p = targets()[k].p;
    c.target.R = targets()[k].R;
    if (loaded) c.loads.tip_force = kWeight20g;
    const double c0 = thread_cpu_us();
    const auto t0 = std::chrono::steady_clock::now();
    IkSolution s = solve_ik(robot(), ws, c, have ? &g : nullptr, o);
    const auto t1 = std::chrono::steady_clock::now();
    const double c1 = thread_cpu_us();
    p.wall_us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    p.cpu_us.push_back(c1 - c0);
    g = s.as_guess();
    have = true;
    p.sol.push_back(std::move(s));
  }
  return p;
}

/// Max and mean tip error of the commanded actuations against a fine FK.
struct Accuracy {
  double max = 0, mean = 0;
  int converged = 0;
};
Accuracy accuracy(const Pass& p, bool loaded, const std::vector<std::size_t>* subset = nullptr) {
  Workspace ws(robot());
  FkOptions fo;
  fo.steps_per_region = 256;
  fo.tolerance = 1e-12;
  Accuracy a;
  FkGuess g;
  bool have = false;
  for (std::size_t q = 0; q < p.sol.size(); ++q) {
    const IkSolution& s = p.sol[q];
    if (s.summary.ok()) ++a.converged;
    if (s.alpha.empty()) {
      a.max = INFINITY;
      continue;
    }
    Loads L;
    if (loaded) L.tip_force = kWeight20g;
    const FkSolution f = solve_fk(robot(), ws, s.fk_conditions(L), have ? &g : &s.guess.fk, fo);
    const std::size_t k = subset ? (*subset)[q] : q;
    const double e = f.summary.ok() ? (f.tip.p - targets()[k].p).norm() : INFINITY;
    a.max = std::max(a.max, e);
    a.mean += e / p.sol.size();
    if (f.summary.ok()) {
      g = f.as_guess();
      have = true;
    }
  }
  return a;
}

/// Smallest RK4 step count (<= 16) whose max path error is <= 0.5 um, loaded and
/// unloaded: half of the 1 um budget, the rest is margin.
int our_steps() {
  static const int steps = [] {
    for (int n : {6, 8, 10, 12, 14}) {
      const IkOptions o = our_options(n);
      if (accuracy(solve_path(o, false), false).max <= 0.5e-6 &&
          accuracy(solve_path(o, true), true).max <= 0.5e-6) {
        return n;
      }
    }
    return 16;
  }();
  return steps;
}

/// Euler step count whose discretisation error on the path is 10 um: from the first-order
/// law at 100 steps, then checked on every 30th target (stop rule 1e-10 to isolate the
/// discretisation), increased by 10 % until it holds.
int paper_steps_for_10um() {
  static const int steps = [] {
    std::vector<std::size_t> sub;
    for (std::size_t k = 0; k < targets().size(); k += 30) sub.push_back(k);
    auto err = [&](int n) {
      IkOptions o = paper_options(n);
      o.paper_residual_norm = 1e-10;
      return std::max(accuracy(solve_path(o, false, &sub), false, &sub).max,
                      accuracy(solve_path(o, true, &sub), true, &sub).max);
    };
    int n = static_cast<int>(std::ceil(100 * err(100) / 9.5e-6));
    while (err(n) > 10e-6) n = n * 11 / 10;
    return n;
  }();
  return steps;
}

struct Stats {
  double mean = 0, p99 = 0, max = 0, first = 0, max_warm = 0, cpu_mean = 0, cpu_max = 0;
};
Stats stats(const std::vector<double>& wall, const std::vector<double>& cpu, std::size_t per_pass) {
  Stats s;
  std::vector<double> w = wall;
  for (double t : w) s.mean += t / w.size();
  for (double t : cpu) s.cpu_mean += t / cpu.size();
  s.cpu_max = *std::max_element(cpu.begin(), cpu.end());
  s.max = *std::max_element(w.begin(), w.end());
  for (std::size_t k = 0; k < w.size(); ++k) {
    if (k % per_pass == 0) {
      s.first = std::max(s.first, w[k]);
    } else {
      s.max_warm = std::max(s.max_warm, w[k]);
    }
  }
  std::sort(w.begin(), w.end());
  s.p99 = w[std::min(w.size() - 1, static_cast<std::size_t>(std::ceil(0.99 * w.size())) - 1)];
  return s;
}

/// Runs the path once per benchmark iteration; reports the per-target statistics.
Stats run(benchmark::State& st, const IkOptions& o, bool loaded) {
  std::vector<double> wall, cpu;
  Pass last;
  long integrations = 0, iterations = 0;
  for (auto _ : st) {
    last = solve_path(o, loaded);
    wall.insert(wall.end(), last.wall_us.begin(), last.wall_us.end());
    cpu.insert(cpu.end(), last.cpu_us.begin(), last.cpu_us.end());
    for (const IkSolution& s : last.sol) {
      integrations += s.summary.integrations;
      iterations += s.summary.iterations;
    }
  }
  const Stats s = stats(wall, cpu, targets().size());
  const Accuracy a = accuracy(last, loaded);
  const double solves = double(wall.size());
  st.counters["mean_us"] = s.mean;
  st.counters["p99_us"] = s.p99;
  st.counters["max_us"] = s.max;
  st.counters["first_us"] = s.first;
  st.counters["max_warm_us"] = s.max_warm;
  st.counters["cpu_mean_us"] = s.cpu_mean;
  st.counters["cpu_max_us"] = s.cpu_max;
  st.counters["tip_error_max_um"] = a.max * 1e6;
  st.counters["tip_error_mean_um"] = a.mean * 1e6;
  st.counters["converged"] = a.converged;
  st.counters["integrations_per_target"] = integrations / solves;
  st.counters["iterations_per_target"] = iterations / solves;
  st.counters["steps"] = o.steps_per_region;
  return s;
}

/// Our unloaded mean, for the speedup counters (measured once per run).
double our_mean_us() {
  static const double m = [] {
    const IkOptions o = our_options(our_steps());
    solve_path(o, false);  // warm the caches
    std::vector<double> wall;
    for (int rep = 0; rep < 5; ++rep) {
      const Pass p = solve_path(o, false);
      wall.insert(wall.end(), p.wall_us.begin(), p.wall_us.end());
    }
    double mean = 0;
    for (double t : wall) mean += t / wall.size();
    return mean;
  }();
  return m;
}

void BM_ik_path(benchmark::State& st) { run(st, our_options(our_steps()), false); }
void BM_ik_path_loaded(benchmark::State& st) { run(st, our_options(our_steps()), true); }

void BM_ik_path_paper_100(benchmark::State& st) {
  const Stats s = run(st, paper_options(100), false);
  st.counters["speedup_ours"] = s.mean / our_mean_us();
}

void BM_ik_path_paper_10um(benchmark::State& st) {
  const Stats s = run(st, paper_options(paper_steps_for_10um()), false);
  // Ours runs at <= 0.5 um, the paper's at 10 um: a conservative ratio at equal accuracy.
  st.counters["speedup_ours"] = s.mean / our_mean_us();
}

/// Full-pose tip targets of the CC IK benchmarks (see the file comment).
const std::vector<Pose>& cc_targets() {
  static const std::vector<Pose> t = [] {
    constexpr double kDeg = 3.14159265358979323846 / 180.0;
    const double cfg[8][6] = {  // theta1, theta2, delta1, delta2 [deg], feed [mm], phi [deg]
        {40, 60, 30, 150, 30, 20},   {70, 30, -100, 10, 50, -60}, {20, 90, 0, 90, 5, 120},
        {100, 80, 45, -135, 70, 0},  {10, 10, 0, 180, 0, 0},      {60, 5, 90, 90, 20, 45},
        {30, 120, -45, 60, 40, -150}, {85, 85, 170, -10, 10, 90}};
    std::vector<Pose> out;
    for (const auto& k : cfg) {
      Conditions c;
      c.actuation = Actuation::configuration({k[0] * kDeg, k[1] * kDeg}, {k[2] * kDeg, k[3] * kDeg});
      c.feed = k[4] * 1e-3;
      c.base_rotation = k[5] * kDeg;
      CcSolution f;
      std::string err;
      if (solve_cc(robot(), c, &f, &err)) out.push_back(f.tip);
    }
    for (std::size_t k = 0; k < targets().size(); k += 100) out.push_back(targets()[k]);
    return out;
  }();
  return t;
}

void BM_cc_ik(benchmark::State& st) {
  const std::vector<Pose>& t = cc_targets();
  long iterations = 0, converged = 0;
  for (auto _ : st) {
    for (const Pose& p : t) {
      IkConditions c;
      c.target.p = p.p;
      c.target.R = p.R;
      const CcIkSolution s = solve_cc_ik(robot(), c);
      iterations += s.iterations;
      converged += s.ok();
      benchmark::DoNotOptimize(s.feed);
    }
  }
  const double solves = double(st.iterations()) * double(t.size());
  st.counters["us_per_target"] = benchmark::Counter(solves * 1e-6, benchmark::Counter::kIsRate |
                                                                      benchmark::Counter::kInvert);
  st.counters["iterations_per_target"] = iterations / solves;
  st.counters["converged_per_target"] = converged / solves;
}

void BM_cc_two_arcs_stem(benchmark::State& st) {
  const std::vector<Pose>& t = cc_targets();
  const double c = robot().region(1).bending / robot().region(0).bending;
  long iterations = 0;
  for (auto _ : st) {
    for (const Pose& p : t) {
      const Eigen::Vector3d p2 = p.p - p.R.col(2) * robot().end_effector_length();
      const detail::TwoArcSolution s = detail::solve_two_arcs(robot(), p2, p.R, c, nullptr, true);
      iterations += s.iterations;
      benchmark::DoNotOptimize(s.feed);
    }
  }
  const double solves = double(st.iterations()) * double(t.size());
  st.counters["us_per_target"] = benchmark::Counter(solves * 1e-6, benchmark::Counter::kIsRate |
                                                                      benchmark::Counter::kInvert);
  st.counters["iterations_per_target"] = iterations / solves;
}

BENCHMARK(BM_ik_path)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(BM_ik_path_loaded)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(BM_ik_path_paper_100)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_ik_path_paper_10um)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(BM_cc_ik)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_cc_two_arcs_stem)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace vcmap
