// Grid engine benchmarks (issue 5): vcmap-bench --benchmark_filter=BM_grid
//
//   BM_grid_throughput/B/T    points/s of the engine alone (no writer) on the paper robot
//                             with a 40 mm stem and a 20 g tip weight, tip pose plus the
//                             CC-vs-VC discrepancy (21 shape samples); B = 0 TBB, 1 OpenMP;
//                             T threads
//   BM_grid_efficiency/B      parallel efficiency t(1 thread) / (2 t(2 threads))
//   BM_grid_row_warm / _cold  one 50-point row chained from point to point vs every point
//                             solved cold; BM_grid_warm_speedup reports the ratio
//   BM_grid_cli/N/K           `vcmap run` as a child process on an N-point study (K = 0:
//                             tip only, K = 1: tip plus discrepancy), 2 threads, writing
//                             HDF5: wall time, points/s and the child's peak resident
//                             memory (it must not grow with N)
//   BM_grid_ik/W/T            an IK study (kind: ik): 31 x 31 identity-orientation tip
//                             targets over +-30 mm at z = 90 mm, 20 g tip weight, VC and CC
//                             IK plus the CC command's VC error; W = 1 warm chains, 0 cold;
//                             T threads. BM_grid_ik_warm_speedup: cold / warm on 1 thread
#include <benchmark/benchmark.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <string>

#include "grids/engine.hpp"
#include "grids/study.hpp"

namespace vcmap::grid {
namespace {

namespace fs = std::filesystem;

/// The throughput study: rows x row_length points, tip plus discrepancy.
std::string throughput_yaml(int rows_delta, int rows_theta2, int row_length, bool discrepancy,
                            bool warm = true) {
  std::string y = "conditions: {feed: 40mm, tip_force: [0, 20g, 0]}\n";
  if (!warm) y += "solver: {warm_start: false}\n";
  y += "axes:\n"
       "  - zip:\n"
       "      - {param: delta1, linspace: [0deg, 350deg, " + std::to_string(rows_delta) + "]}\n"
       "      - {param: delta2, linspace: [0deg, 350deg, " + std::to_string(rows_delta) + "]}\n"
       "  - {param: theta2, linspace: [0deg, 90deg, " + std::to_string(rows_theta2) + "]}\n"
       "  - {param: theta1, linspace: [0deg, 120deg, " + std::to_string(row_length) + "]}\n";
  y += discrepancy ? "outputs: {solver: false, tip: true, tip_rotation: true, cc: true, discrepancy: true}\n"
                   : "outputs: {solver: false, tip: true}\n";
  return y;
}

const Engine& throughput_engine() {
  static const Engine e(load_study_yaml(throughput_yaml(12, 5, 50, true), "bench"));  // 3000 points
  return e;
}

double run_seconds(const Engine& e, Backend b, int threads) {
  EngineOptions o;
  o.backend = b;
  o.threads = threads;
  return e.run_all(o, [](const RowResult& r) { benchmark::DoNotOptimize(r.row); }).wall_seconds;
}

void BM_grid_throughput(benchmark::State& st) {
  const Engine& e = throughput_engine();
  const Backend b = st.range(0) == 0 ? Backend::tbb : Backend::openmp;
  const int threads = static_cast<int>(st.range(1));
  double points = 0, seconds = 0;
  for (auto _ : st) {
    seconds += run_seconds(e, b, threads);
    points += static_cast<double>(e.study().point_count());
  }
  st.counters["points_per_s"] = points / seconds;
  st.counters["us_per_point"] = 1e6 * seconds / points;
}
BENCHMARK(BM_grid_throughput)->ArgsProduct({{0, 1}, {1, 2}})->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(3);

void BM_grid_efficiency(benchmark::State& st) {
  const Engine& e = throughput_engine();
  const Backend b = st.range(0) == 0 ? Backend::tbb : Backend::openmp;
  double t1 = 0, t2 = 0;
  for (auto _ : st) {
    t1 += run_seconds(e, b, 1);
    t2 += run_seconds(e, b, 2);
  }
  st.counters["efficiency"] = t1 / (2 * t2);
  st.counters["speedup"] = t1 / t2;
}
BENCHMARK(BM_grid_efficiency)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(3);

const Engine& row_engine(bool warm) {
  static const Engine w(load_study_yaml(throughput_yaml(1, 1, 50, true, true), "bench"));
  static const Engine c(load_study_yaml(throughput_yaml(1, 1, 50, true, false), "bench"));
  return warm ? w : c;
}

double row_seconds(bool warm, int repeats) {
  RowResult r;
  const auto t0 = std::chrono::steady_clock::now();
  for (int k = 0; k < repeats; ++k) row_engine(warm).compute_row(0, &r);
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void row_bench(benchmark::State& st, bool warm) {
  RowResult r;
  for (auto _ : st) {
    row_engine(warm).compute_row(0, &r);
    benchmark::DoNotOptimize(r.columns.data());
  }
  st.SetItemsProcessed(st.iterations() * 50);  // items_per_second = points/s
}
void BM_grid_row_warm(benchmark::State& st) { row_bench(st, true); }
void BM_grid_row_cold(benchmark::State& st) { row_bench(st, false); }
BENCHMARK(BM_grid_row_warm)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_grid_row_cold)->Unit(benchmark::kMillisecond);

void BM_grid_warm_speedup(benchmark::State& st) {
  double warm = 0, cold = 0;
  for (auto _ : st) {
    warm += row_seconds(true, 5);
    cold += row_seconds(false, 5);
  }
  st.counters["cold_over_warm"] = cold / warm;
  st.counters["warm_us_per_point"] = 1e6 * warm / (5.0 * 50 * st.iterations());
  st.counters["cold_us_per_point"] = 1e6 * cold / (5.0 * 50 * st.iterations());
}
BENCHMARK(BM_grid_warm_speedup)->Unit(benchmark::kMillisecond)->Iterations(3);

std::string ik_yaml(bool warm, bool cc) {
  std::string y =
      "kind: ik\n"
      "ik: {target: {position: [0mm, 0mm, 90mm]}, max_feed: 80mm}\n"
      "conditions: {tip_force: [0, 20g, 0]}\n";
  if (!warm) y += "solver: {warm_start: false}\n";
  y += "axes:\n"
       "  - {param: target_y, linspace: [-30mm, 30mm, 31]}\n"
       "  - {param: target_x, linspace: [-30mm, 30mm, 31]}\n";
  y += cc ? "outputs: {cc: true, cc_command: true}\n" : "outputs: {cc: false}\n";
  return y;
}

const Engine& ik_engine(bool warm, bool cc = true) {
  static const Engine w(load_study_yaml(ik_yaml(true, true), "bench"));
  static const Engine c(load_study_yaml(ik_yaml(false, true), "bench"));
  static const Engine wv(load_study_yaml(ik_yaml(true, false), "bench"));
  static const Engine cv(load_study_yaml(ik_yaml(false, false), "bench"));
  return cc ? (warm ? w : c) : (warm ? wv : cv);
}

void BM_grid_ik(benchmark::State& st) {
  const Engine& e = ik_engine(st.range(0) == 1);
  const int threads = static_cast<int>(st.range(1));
  double points = 0, seconds = 0;
  for (auto _ : st) {
    seconds += run_seconds(e, Backend::tbb, threads);
    points += static_cast<double>(e.study().point_count());
  }
  st.counters["points_per_s"] = points / seconds;
  st.counters["us_per_point"] = 1e6 * seconds / points;
}
BENCHMARK(BM_grid_ik)->ArgsProduct({{1, 0}, {1, 2}})->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(3);

/// Cold over warm for the VC IK alone (cc: false) and with the CC IK and CC command.
void BM_grid_ik_warm_speedup(benchmark::State& st) {
  const bool cc = st.range(0) == 1;
  double warm = 0, cold = 0;
  for (auto _ : st) {
    warm += run_seconds(ik_engine(true, cc), Backend::tbb, 1);
    cold += run_seconds(ik_engine(false, cc), Backend::tbb, 1);
  }
  const double n = static_cast<double>(ik_engine(true, cc).study().point_count()) * st.iterations();
  st.counters["cold_over_warm"] = cold / warm;
  st.counters["warm_us_per_point"] = 1e6 * warm / n;
  st.counters["cold_us_per_point"] = 1e6 * cold / n;
}
BENCHMARK(BM_grid_ik_warm_speedup)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(3);

/// vcmap next to this benchmark: <build>/bench/vcmap-bench -> <build>/analyzer/vcmap.
fs::path vcmap_exe() {
  return fs::read_symlink("/proc/self/exe").parent_path().parent_path() / "analyzer" / "vcmap";
}

void BM_grid_cli(benchmark::State& st) {
  const long points = st.range(0);
  const bool disc = st.range(1) != 0;
  // Rows of 500 points (1000 for the 1,000,000-point grid); rows over delta x theta2.
  const int row = points >= 1'000'000 ? 1000 : 500;
  const long rows = points / row;
  int nd = 1, nt = static_cast<int>(rows);
  for (int d = 2; d * d <= rows; ++d)
    if (rows % d == 0) nd = d, nt = static_cast<int>(rows / d);
  const fs::path dir = fs::temp_directory_path() / ("vcmap_bench_grid_" + std::to_string(getpid()));
  fs::create_directories(dir);
  const fs::path yaml = dir / "study.yaml", h5 = dir / "out.h5";
  std::ofstream(yaml) << throughput_yaml(nd, nt, row, disc);
  const std::string exe = vcmap_exe().string();
  double wall = 0, rss_mb = 0;
  bool failed = false;
  for (auto _ : st) {
    const auto t0 = std::chrono::steady_clock::now();
    const pid_t pid = fork();
    if (pid == 0) {
      execl(exe.c_str(), exe.c_str(), "run", yaml.c_str(), "-o", h5.c_str(), "--force", "--quiet",
            "--threads", "2", static_cast<char*>(nullptr));
      _exit(127);
    }
    int status = 0;
    struct rusage ru {};
    wait4(pid, &status, 0, &ru);
    wall += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    rss_mb = std::max(rss_mb, ru.ru_maxrss / 1024.0);  // ru_maxrss is in KiB on Linux
    failed |= !(WIFEXITED(status) && WEXITSTATUS(status) == 0);
  }
  std::error_code ec;
  const double file_mb = fs::file_size(h5, ec) / 1048576.0;
  fs::remove_all(dir);
  if (failed) st.SkipWithError(("vcmap run failed (" + exe + ")").c_str());
  st.counters["points"] = static_cast<double>(points);
  st.counters["points_per_s"] = points * static_cast<double>(st.iterations()) / wall;
  st.counters["peak_rss_MB"] = rss_mb;
  st.counters["file_MB"] = file_mb;
}
BENCHMARK(BM_grid_cli)
    ->Args({10'000, 0})
    ->Args({100'000, 0})
    ->Args({1'000'000, 0})
    ->Args({100'000, 1})
    ->Unit(benchmark::kSecond)
    ->UseRealTime()
    ->Iterations(1);

}  // namespace
}  // namespace vcmap::grid
