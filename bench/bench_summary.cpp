// `vcmap summarize` cost per million points (issue 15):
//   vcmap-bench --benchmark_filter=BM_summarize
//
// One synthetic FK study of about a million points (2 designs x 21 feeds x 101 bend
// angles x 241 bend directions, constant-curvature tips, every point converged) is
// written once. BM_summarize_read_tips is the baseline: reading the status and
// tip_position rows, which any summary must do; BM_summarize is the whole
// summarize_study (read, voxel volumes, statistics). Counter `points` per second; the
// ratio of the two times is the summary's cost over plain reading.
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <numbers>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/model/config.hpp"
#include "outputs/summary.hpp"

namespace vcmap::out {
namespace {

namespace fs = std::filesystem;
constexpr std::size_t kDesigns = 2, kFeeds = 21, kThetas = 101, kDeltas = 241;

std::vector<double> linspace(double a, double b, std::size_t n) {
  std::vector<double> v(n);
  for (std::size_t i = 0; i < n; ++i) v[i] = a + (b - a) * static_cast<double>(i) / static_cast<double>(n - 1);
  return v;
}

/// The study file, written on first use and removed at exit.
class BenchStudy {
 public:
  BenchStudy() {
    std::string tmpl = (fs::temp_directory_path() / "vcmap-bench-summary-XXXXXX").string();
    if (!mkdtemp(tmpl.data())) throw std::runtime_error("mkdtemp failed");
    dir_ = tmpl;
    file_ = dir_ / "study.h5";
    write();
  }
  ~BenchStudy() {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  const fs::path& file() const { return file_; }
  std::size_t points() const { return kDesigns * kFeeds * kThetas * kDeltas; }

 private:
  void write() {
    StudySchema s;
    s.attributes = {{"title", std::string("summary benchmark")}, {"robot_yaml", emit_robot_yaml(paper_robot_spec())}};
    s.axes = {{"rod_total_length", {0.5, 0.6}, "m", "rod total length"},
              {"feed", linspace(0.0, 0.02, kFeeds), "m", "feed"},
              {"theta1", linspace(0.0, std::numbers::pi / 2, kThetas), "rad", "bending angle"},
              {"delta1", linspace(0.0, 2 * std::numbers::pi, kDeltas), "rad", "bending direction"}};
    s.trailing = {{"xyz", 0, {"x", "y", "z"}, {}, "", ""}};
    using T = Variable::Type;
    s.variables = {
        {"status", T::u8, {}, "", "", {{"flag_values", std::vector<std::uint8_t>{0, 1, 2, 3}},
                                       {"flag_meanings", std::string("converged max_iterations diverged invalid_input")}}},
        {"tip_position", T::f64, {"xyz"}, "m", "", {}}};
    StudyWriter w = StudyWriter::create(file_, s);
    std::vector<std::uint8_t> status(kDeltas, 0);
    std::vector<double> tip(3 * kDeltas);
    const double L = 0.068;
    for (std::size_t row = 0; row < s.row_count(); ++row) {
      const double l = s.axes[1].values[(row / kThetas) % kFeeds];
      const double th = std::max(s.axes[2].values[row % kThetas], 1e-12) * (row / (kThetas * kFeeds) ? 0.8 : 1.0);
      const double r = L * (1 - std::cos(th)) / th, z = l + L * std::sin(th) / th;
      for (std::size_t j = 0; j < kDeltas; ++j) {
        const double d = s.axes[3].values[j];
        tip[3 * j] = r * std::cos(d);
        tip[3 * j + 1] = r * std::sin(d);
        tip[3 * j + 2] = z;
      }
      const ConstBuffer b[2] = {ConstBuffer(std::span<const std::uint8_t>(status)),
                                ConstBuffer(std::span<const double>(tip))};
      w.write_row(row, std::span<const ConstBuffer>(b, 2));
    }
    w.finalize();
  }
  fs::path dir_, file_;
};

BenchStudy& study() {
  static BenchStudy s;
  return s;
}

void BM_summarize_read_tips(benchmark::State& state) {
  const BenchStudy& s = study();
  double sum = 0;
  for (auto _ : state) {
    RowReader status(s.file(), "status"), tip(s.file(), "tip_position");
    for (std::size_t r = 0; r < status.row_count(); ++r) {
      sum += status.row(r).values[0];
      sum += tip.row(r).values[0];
    }
    benchmark::DoNotOptimize(sum);
  }
  state.counters["points"] = benchmark::Counter(static_cast<double>(s.points()), benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_summarize_read_tips)->Unit(benchmark::kMillisecond);

void BM_summarize(benchmark::State& state) {
  const BenchStudy& s = study();
  for (auto _ : state) {
    const StudySummary sum = summarize_study(s.file());
    benchmark::DoNotOptimize(sum.variables.front().values.data());
  }
  state.counters["points"] = benchmark::Counter(static_cast<double>(s.points()), benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_summarize)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace vcmap::out
