// The library study runner (outputs/study_runner.hpp): a run gives a complete file with
// its provenance; the same study gives bit-identical datasets whatever the thread count
// and backend; a stopped run resumes into a file equal to an uninterrupted one; a changed
// study, an existing output and a .partial in the way are refused with typed errors.
#include "outputs/study_runner.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <string>

#include "h5_test_support.hpp"

namespace vcmap::out {
namespace {

using testing::TempDir;

constexpr const char* kStudy = R"(
name: runner test
axes:
  - {param: delta1, values: [0deg, 90deg, 180deg]}
  - {param: theta1, linspace: [0deg, 90deg, 5]}
conditions:
  theta: [0deg, 30deg]
outputs:
  solver: true
  tip: true
  shape: 5
  cc: true
  discrepancy: true
)";

/// 24 rows: enough that a run stopped after its first row has rows left whatever the
/// engine's queue holds (at most 2 x threads + 2 rows beyond the one delivered).
constexpr const char* kLongStudy = R"(
name: runner test, many rows
axes:
  - {param: feed, values: [0mm, 20mm, 40mm]}
  - {param: delta1, linspace: [0deg, 315deg, 8]}
  - {param: theta1, linspace: [0deg, 90deg, 5]}
conditions:
  theta: [0deg, 30deg]
outputs:
  solver: true
  tip: true
)";

grid::Study study(const std::string& text = kStudy) { return grid::load_study_yaml(text, "runner.yaml"); }

/// Every dataset of `a` and `b` equal to the byte.
void expect_same_datasets(const std::filesystem::path& a, const std::filesystem::path& b) {
  const auto names = dataset_names(a);
  ASSERT_EQ(names, dataset_names(b));
  for (const std::string& n : names) EXPECT_EQ(read_dataset_bytes(a, n), read_dataset_bytes(b, n)) << n;
}

/// Records what the runner reports and stops the run after `stop_after` progress calls.
class Recorder : public RunObserver {
 public:
  explicit Recorder(std::atomic<bool>* stop = nullptr, int stop_after = -1) : stop_(stop), stop_after_(stop_after) {}
  void started(const RunStart& s) override {
    ++starts;
    rows = s.rows;
  }
  void progress(const grid::Progress& p) override {
    ++progress_calls;
    if (stop_ && progress_calls == stop_after_) stop_->store(true);
    last_points = p.points_done;
  }
  void computed() override { ++computed_calls; }
  int starts = 0, progress_calls = 0, computed_calls = 0;
  std::size_t rows = 0, last_points = 0;

 private:
  std::atomic<bool>* stop_;
  int stop_after_;
};

TEST(StudyRunner, CompletesWithProvenanceAndSidecar) {
  TempDir dir;
  RunOptions o;
  o.threads = 2;
  o.command_line = "runner test";
  Recorder rec;
  const grid::Study s = study();
  const RunReport r = run_study(s, dir / "a.h5", o, &rec);
  EXPECT_EQ(r.outcome, RunReport::Outcome::completed);
  EXPECT_EQ(r.rows_done, s.row_count());
  EXPECT_EQ(r.rows_this_run, s.row_count());
  EXPECT_EQ(r.points_this_run, s.point_count());
  EXPECT_EQ(rec.starts, 1);
  EXPECT_EQ(rec.rows, s.row_count());
  EXPECT_EQ(rec.computed_calls, 1);
  EXPECT_EQ(rec.last_points, s.point_count());
  EXPECT_TRUE(std::filesystem::exists(dir / "a.h5"));
  EXPECT_FALSE(std::filesystem::exists(partial_path_for(dir / "a.h5")));
  EXPECT_FALSE(r.xmf.empty()) << "shapes are stored: a ParaView sidecar";
  EXPECT_TRUE(std::filesystem::exists(r.xmf));
  const StudyState st = read_state(dir / "a.h5");
  EXPECT_EQ(st.rows_done, s.row_count());
  const Attributes& a = st.schema.attributes;
  ASSERT_NE(find_attribute(a, "config_yaml"), nullptr);
  EXPECT_EQ(std::get<std::string>(*find_attribute(a, "config_yaml")), s.config_text);
  ASSERT_NE(find_attribute(a, "solver_options"), nullptr);
  EXPECT_EQ(std::get<std::string>(*find_attribute(a, "solver_options")), solver_options_yaml(s));
  EXPECT_NE(std::get<std::string>(*find_attribute(a, "history")).find("runner test"), std::string::npos);
  EXPECT_EQ(std::get<std::int64_t>(*find_attribute(a, "threads")), 2);
}

TEST(StudyRunner, SameBytesForAnyThreadCountAndBackend) {
  TempDir dir;
  RunOptions one;
  one.threads = 1;
  RunOptions two;
  two.threads = 2;
  two.backend = grid::Backend::openmp;
  const grid::Study s = study();
  run_study(s, dir / "one.h5", one);
  run_study(s, dir / "two.h5", two);
  expect_same_datasets(dir / "one.h5", dir / "two.h5");
}

TEST(StudyRunner, StoppedRunResumesIntoTheUninterruptedFile) {
  TempDir dir;
  const grid::Study s = study(kLongStudy);
  RunOptions o;
  o.threads = 1;
  run_study(s, dir / "full.h5", o);

  std::atomic<bool> stop{false};
  RunOptions stopping = o;
  stopping.stop = &stop;
  Recorder rec(&stop, 1);
  const RunReport r = run_study(s, dir / "cut.h5", stopping, &rec);
  ASSERT_EQ(r.outcome, RunReport::Outcome::interrupted);
  EXPECT_LT(r.rows_done, s.row_count());
  EXPECT_TRUE(std::filesystem::exists(r.partial));
  EXPECT_FALSE(std::filesystem::exists(dir / "cut.h5"));

  RunOptions resume = o;
  resume.resume = true;
  Recorder rec2;
  const RunReport r2 = run_study(s, dir / "cut.h5", resume, &rec2);
  ASSERT_EQ(r2.outcome, RunReport::Outcome::completed);
  EXPECT_TRUE(r2.resumed);
  EXPECT_EQ(r2.rows_planned, s.row_count() - r.rows_done);
  EXPECT_EQ(rec2.rows, s.row_count() - r.rows_done);
  expect_same_datasets(dir / "full.h5", dir / "cut.h5");
}

TEST(StudyRunner, RefusesAChangedStudyAnExistingFileAndAPartialInTheWay) {
  TempDir dir;
  std::atomic<bool> stop{true};  // stopped before the first row: leaves an empty .partial
  RunOptions o;
  o.threads = 1;
  o.stop = &stop;
  const RunReport r = run_study(study(), dir / "s.h5", o);
  ASSERT_EQ(r.outcome, RunReport::Outcome::interrupted);
  o.stop = nullptr;
  EXPECT_THROW(run_study(study(), dir / "s.h5", o), OutputError) << "a .partial is in the way";

  std::string changed = kStudy;
  changed.replace(changed.find("30deg"), 5, "31deg");
  RunOptions resume = o;
  resume.resume = true;
  EXPECT_THROW(run_study(study(changed), dir / "s.h5", resume), ResumeMismatch);

  const RunReport done = run_study(study(), dir / "s.h5", resume);
  EXPECT_EQ(done.outcome, RunReport::Outcome::completed);
  EXPECT_THROW(run_study(study(), dir / "s.h5", o), OutputError) << "the output exists";
  RunOptions force = o;
  force.force = true;
  EXPECT_EQ(run_study(study(), dir / "s.h5", force).outcome, RunReport::Outcome::completed);
  RunOptions both = force;
  both.resume = true;
  EXPECT_THROW(run_study(study(), dir / "s.h5", both), OutputError);
  RunOptions bad = o;
  bad.deflate_level = 10;
  EXPECT_THROW(run_study(study(), dir / "t.h5", bad), OutputError);
}

}  // namespace
}  // namespace vcmap::out
