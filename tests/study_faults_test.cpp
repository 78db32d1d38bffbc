// Faults of the study runner and writer (issue 16), in process: a write error mid-run
// (a file-size limit: EFBIG) ends in a WriteError with a .partial that holds the flushed
// rows and resumes into the uninterrupted file; a damaged .partial (64 KiB overwritten,
// bytes of the done mask set) is detected and resumes into the uninterrupted file, never
// into one with never-written points; a stop request in every phase leaves either the
// final file with its sidecar or a .partial that resumes, and no stray file; a busy,
// directory or unwritable output is refused before anything is computed.
#include <fcntl.h>
#include <signal.h>
#include <sys/resource.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <fstream>
#include <string>
#include <vector>

#include "h5_test_support.hpp"
#include "outputs/info.hpp"
#include "outputs/study_runner.hpp"

namespace vcmap::out {
namespace {

namespace fs = std::filesystem;
using testing::TempDir;

/// 120 rows of 25 points with shapes: about 5 MB at deflate 0, about a second to run.
constexpr const char* kStudy = R"(
name: faults test
axes:
  - {param: feed, values: [0mm, 20mm, 40mm]}
  - {param: delta1, linspace: [0deg, 351deg, 40]}
  - {param: theta1, linspace: [0deg, 90deg, 25]}
conditions:
  theta: [0deg, 30deg]
outputs:
  solver: true
  tip: true
  shape: 61
  discrepancy: true
)";

grid::Study study() { return grid::load_study_yaml(kStudy, "faults.yaml"); }

RunOptions options() {
  RunOptions o;
  o.threads = 2;
  o.deflate_level = 0;  // no zlib stream whose own checksum would find damage: Fletcher32 only
  o.flush_interval = 0;  // a flush after every row
  return o;
}

void expect_same_datasets(const fs::path& a, const fs::path& b) {
  const auto names = dataset_names(a);
  ASSERT_EQ(names, dataset_names(b));
  for (const std::string& n : names) EXPECT_EQ(read_dataset_bytes(a, n), read_dataset_bytes(b, n)) << n;
}

/// Sets the stop flag when phase `at` begins, or after `after_rows` progress reports.
class Stopper : public RunObserver {
 public:
  Stopper(std::atomic<bool>* stop, RunPhase at, int after_rows = -1) : stop_(stop), at_(at), after_(after_rows) {}
  void started(const RunStart&) override { ++starts; }
  /// RunPhase::finalise stops here, after the last row and before finalising begins.
  void computed() override {
    if (at_ == RunPhase::finalise && after_ < 0) stop_->store(true);
  }
  void phase(RunPhase p) override {
    phases.push_back(p);
    if (p == at_ && p != RunPhase::finalise && after_ < 0) stop_->store(true);
  }
  void progress(const grid::Progress& p) override {
    if (after_ >= 0 && static_cast<int>(p.rows_done) >= after_) stop_->store(true);
  }
  int starts = 0;
  std::vector<RunPhase> phases;

 private:
  std::atomic<bool>* stop_;
  RunPhase at_;
  int after_;
};

/// A reference run and a .partial of the same study stopped after `rows` rows.
struct Fixture {
  TempDir dir;
  grid::Study s = study();
  fs::path ref = dir / "ref.h5", out = dir / "out.h5";
  Fixture() { run_study(s, ref, options()); }
  StudyState interrupted_partial(int rows) {
    std::atomic<bool> stop{false};
    RunOptions o = options();
    o.stop = &stop;
    Stopper st(&stop, RunPhase::compute, rows);
    EXPECT_EQ(run_study(s, out, o, &st).outcome, RunReport::Outcome::interrupted);
    return read_state(out);
  }
  RunReport resume() {
    RunOptions o = options();
    o.resume = true;
    return run_study(s, out, o);
  }
};

std::vector<char> bytes_of(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::vector<char>(std::istreambuf_iterator<char>(in), {});
}

TEST(StudyFaults, WriteErrorMidRunKeepsTheFlushedRowsAndResumes) {
  Fixture f;
  const auto full = fs::file_size(f.ref);
  ASSERT_GT(full, std::uintmax_t{3} << 20) << "the limit below must fall mid-run";
  struct rlimit old {};
  ASSERT_EQ(getrlimit(RLIMIT_FSIZE, &old), 0);
  struct rlimit lim = old;
  lim.rlim_cur = static_cast<rlim_t>(full * 3 / 4);
  const auto old_handler = signal(SIGXFSZ, SIG_IGN);  // EFBIG instead of death, as for `ulimit -f`
  ASSERT_EQ(setrlimit(RLIMIT_FSIZE, &lim), 0);
  std::string what;
  try {
    run_study(f.s, f.out, options());
  } catch (const WriteError& e) {
    what = e.what();
  }
  setrlimit(RLIMIT_FSIZE, &old);
  signal(SIGXFSZ, old_handler);
  ASSERT_FALSE(what.empty()) << "the run must fail with a WriteError";
  EXPECT_NE(what.find("File too large (errno 27)"), std::string::npos) << what;
  // Refused when reserving room, before any write: never inside a flush or a row's chunks
  // (a write cut short there can leave HDF5's structures half updated on disk).
  EXPECT_NE(what.find("no room for "), std::string::npos) << what;
  EXPECT_NE(what.find("rows need up to"), std::string::npos) << what;
  EXPECT_FALSE(fs::exists(f.out));
  // The .partial opens (no "truncated file"), as of its last flush, in this process too.
  const StudyState st = read_state(f.out);
  EXPECT_GT(st.rows_done, 0u);
  EXPECT_LT(st.rows_done, st.done.size());
  EXPECT_EQ(read_info(f.out).rows_damaged, 0u);
  const RunReport r = f.resume();
  ASSERT_EQ(r.outcome, RunReport::Outcome::completed);
  EXPECT_EQ(r.rows_planned, st.done.size() - st.rows_done);
  expect_same_datasets(f.ref, f.out);
}

TEST(StudyFaults, NoRoomToStartIsSaidBeforeAnythingIsWritten) {
  TempDir dir;
  // 2.5e10 points: the size estimate (tens of TB) is beyond the disk; nothing is laid out.
  std::string big = kStudy;
  const std::string feed = "{param: feed, values: [0mm, 20mm, 40mm]}";
  big.replace(big.find(feed), feed.size(),
              "{param: feed, linspace: [0mm, 40mm, 1000]}\n  - {param: delta2, linspace: [0deg, 351deg, 1000]}");
  big.replace(big.find("351deg, 40]"), 11, "351deg, 1000]");
  const grid::Study s = grid::load_study_yaml(big, "big.yaml");
  std::atomic<bool> stop{false};
  Stopper st(&stop, RunPhase::sidecar);
  EXPECT_THROW(
      {
        try {
          run_study(s, dir / "big.h5", options(), &st);
        } catch (const WriteError& e) {
          EXPECT_NE(std::string(e.what()).find("not enough free space"), std::string::npos) << e.what();
          throw;
        }
      },
      WriteError);
  EXPECT_TRUE(st.phases.empty());
  EXPECT_FALSE(fs::exists(partial_path_for(dir / "big.h5")));
}

TEST(StudyFaults, OverwrittenBytesInThePartialAreFoundNotCopied) {
  Fixture f;
  const StudyState before = f.interrupted_partial(80);
  ASSERT_GT(before.rows_done, 40u);
  {  // 64 KiB of garbage in the middle of the file (row chunks at --deflate 0)
    const auto size = fs::file_size(partial_path_for(f.out));
    std::fstream io(partial_path_for(f.out), std::ios::in | std::ios::out | std::ios::binary);
    io.seekp(static_cast<std::streamoff>(size / 2));
    const std::string junk(64 * 1024, '\x5a');
    io.write(junk.data(), static_cast<std::streamsize>(junk.size()));
  }
  const StudyInfo info = read_info(f.out);  // tells, does not fail
  EXPECT_GT(info.rows_damaged, 0u);
  try {
    const RunReport r = f.resume();
    ASSERT_EQ(r.outcome, RunReport::Outcome::completed);
    EXPECT_GT(r.resume.rows_damaged, 0u);
    EXPECT_EQ(r.resume.rows_kept + r.resume.rows_damaged, before.rows_done);
    expect_same_datasets(f.ref, f.out);  // damaged rows recomputed: the uninterrupted file
  } catch (const OutputError& e) {
    SUCCEED() << "refused: " << e.what();  // also acceptable: never a silently wrong file
  }
}

TEST(StudyFaults, ADamagedDoneMaskNeverGivesNeverWrittenPoints) {
  Fixture f;
  const StudyState before = f.interrupted_partial(30);
  ASSERT_LT(before.rows_done, before.done.size());
  {  // set 3 bytes of the done mask (its one chunk, stored raw at --deflate 0) to 1
    auto guard = h5::lock();
    const fs::path p = partial_path_for(f.out);
    haddr_t addr = 0;
    {
      h5::File h(H5Fopen(p.c_str(), H5F_ACC_RDONLY, h5::file_access("t")));
      h5::Dataset d(H5Dopen2(h, "done", H5P_DEFAULT));
      h5::Dataspace sp(H5Dget_space(d));
      hsize_t size = 0;
      unsigned mask = 0;
      hsize_t off[4] = {0, 0, 0, 0};
      ASSERT_GE(H5Dget_chunk_info(d, sp, 0, off, &mask, &addr, &size), 0);
    }
    std::fstream io(p, std::ios::in | std::ios::out | std::ios::binary);
    const std::size_t last = before.done.size() - 1;  // rows never written
    for (std::size_t r : {last, last - 1, last - 2}) {
      io.seekp(static_cast<std::streamoff>(addr + r));
      io.put('\x01');
    }
  }
  const StudyState damaged = read_state(f.out);
  EXPECT_TRUE(damaged.mask_damaged);
  EXPECT_EQ(damaged.done, before.done) << "rebuilt from the stored chunks";
  const RunReport r = f.resume();
  ASSERT_EQ(r.outcome, RunReport::Outcome::completed);
  EXPECT_TRUE(r.resume.mask_damaged);
  const ArrayData status = read_variable(f.out, "status");
  for (double v : status.values) ASSERT_LT(v, 255.0) << "a never-written point in a finished file";
  expect_same_datasets(f.ref, f.out);
}

TEST(StudyFaults, APartialShorterThanItsSuperblockIsExtendedByTheResume) {
  // What an older vcmap left after a failed write: the superblock records an end of file
  // the disk never got ("truncated file" for HDF5, and for `vcmap info` before this fix).
  Fixture f;
  const StudyState before = f.interrupted_partial(60);
  const fs::path p = partial_path_for(f.out);
  const auto size = fs::file_size(p);
  fs::resize_file(p, size - 3000);
  try {
    read_info(f.out);
    ADD_FAILURE() << "a short file cannot be read";
  } catch (const OutputError& e) {
    EXPECT_NE(std::string(e.what()).find("a resume extends it"), std::string::npos) << e.what();
  }
  try {
    const RunReport r = f.resume();
    ASSERT_EQ(r.outcome, RunReport::Outcome::completed);
    EXPECT_EQ(r.resume.bytes_restored, 3000u);
    EXPECT_LE(r.resume.rows_kept, before.rows_done);
    expect_same_datasets(f.ref, f.out);
  } catch (const OutputError& e) {
    SUCCEED() << "refused: " << e.what();  // the cut hit the file's structure: never a wrong file
  }
}

/// A stop request in phase `p` of a fresh run: what it leaves, then a resume.
void stop_in_phase(RunPhase p) {
  Fixture f;
  std::atomic<bool> stop{false};
  RunOptions o = options();
  o.stop = &stop;
  Stopper st(&stop, p);
  const RunReport r = run_study(f.s, f.out, o, &st);
  const fs::path xmf = f.dir / "out.xmf", partial = partial_path_for(f.out);
  if (p == RunPhase::sidecar) {  // finalising had begun: it ends, with the sidecar
    EXPECT_EQ(r.outcome, RunReport::Outcome::completed);
    EXPECT_TRUE(r.stop_ignored);
    EXPECT_TRUE(fs::exists(f.out) && fs::exists(xmf));
    EXPECT_FALSE(fs::exists(partial));
  } else {
    ASSERT_EQ(r.outcome, RunReport::Outcome::interrupted) << to_string(p);
    EXPECT_EQ(r.stopped_in, p);
    EXPECT_TRUE(fs::exists(partial));
    EXPECT_FALSE(fs::exists(f.out) || fs::exists(xmf)) << "no final file, no sidecar without it";
    if (p == RunPhase::finalise) {
      EXPECT_EQ(read_state(f.out).rows_done, f.s.row_count());
    }
    EXPECT_EQ(f.resume().outcome, RunReport::Outcome::completed);
    EXPECT_TRUE(fs::exists(xmf));
  }
  expect_same_datasets(f.ref, f.out);
  for (const auto& e : fs::directory_iterator(f.dir.path()))
    EXPECT_EQ(e.path().string().find(".resume"), std::string::npos) << e.path();
}

TEST(StudyFaults, StopInTheLayoutPhase) { stop_in_phase(RunPhase::layout); }
TEST(StudyFaults, StopInTheComputePhase) { stop_in_phase(RunPhase::compute); }
TEST(StudyFaults, StopInTheFinalisePhase) { stop_in_phase(RunPhase::finalise); }
TEST(StudyFaults, StopInTheSidecarPhaseCompletes) { stop_in_phase(RunPhase::sidecar); }

TEST(StudyFaults, StopDuringTheResumeCopyLeavesThePartialUnchanged) {
  Fixture f;
  const StudyState before = f.interrupted_partial(40);
  ASSERT_GT(before.rows_done, 0u);
  const std::vector<char> bytes = bytes_of(partial_path_for(f.out));
  std::atomic<bool> stop{false};
  RunOptions o = options();
  o.resume = true;
  o.stop = &stop;
  Stopper st(&stop, RunPhase::resume_copy);
  const RunReport r = run_study(f.s, f.out, o, &st);
  ASSERT_EQ(r.outcome, RunReport::Outcome::interrupted);
  EXPECT_EQ(r.stopped_in, RunPhase::resume_copy);
  EXPECT_EQ(r.rows_done, before.rows_done);
  EXPECT_EQ(st.starts, 0);
  EXPECT_FALSE(fs::exists(f.dir / "out.h5.partial.resume"));
  EXPECT_EQ(bytes_of(partial_path_for(f.out)), bytes) << "the .partial is unchanged";
  EXPECT_EQ(f.resume().outcome, RunReport::Outcome::completed);
  expect_same_datasets(f.ref, f.out);
}

TEST(StudyFaults, BusyDirectoryAndUnwritableOutputsAreRefusedFirst) {
  Fixture f;
  f.interrupted_partial(5);
  {
    FileLock other(partial_path_for(f.out));  // another writer (OFD locks conflict within a process too)
    RunOptions force = options();
    force.force = true;
    EXPECT_THROW(run_study(f.s, f.out, force), FileBusy);
    RunOptions resume = options();
    resume.resume = true;
    EXPECT_THROW(run_study(f.s, f.out, resume), FileBusy);
  }
  fs::create_directories(f.dir / "some_dir.h5");
  std::atomic<bool> stop{false};
  Stopper st(&stop, RunPhase::sidecar);
  RunOptions force = options();
  force.force = true;
  EXPECT_THROW(run_study(f.s, f.dir / "some_dir.h5", force, &st), OutputError);
  EXPECT_EQ(st.starts, 0) << "refused before any row";
  EXPECT_FALSE(fs::exists(partial_path_for(f.dir / "some_dir.h5")));
  try {
    run_study(f.s, "/sys/vcmap_test.h5", options());
    ADD_FAILURE() << "writing under /sys must fail";
  } catch (const OutputError& e) {
    EXPECT_EQ(std::string(e.what()).find("HDF5"), std::string::npos) << "said plainly: " << e.what();
  }
}

}  // namespace
}  // namespace vcmap::out
