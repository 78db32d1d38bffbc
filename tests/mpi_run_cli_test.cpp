// MPI build only (label mpi): `mpirun -n N vcmap run` against a single-process run of the
// same study: every dataset equal to the bit (h5py, as tests/run_cli_test.cpp compares),
// for 2 ranks (dynamic distribution) and 3 oversubscribed ranks (static blocks); and a
// run killed with SIGKILL on the whole mpirun process group, then resumed with another
// rank count (and once without mpirun), equal again.
//
// The write path's own failure modes (rank 0 writes, the others send it their rows,
// outputs/mpi_writer.hpp): one rank killed mid-run (a sender, or the writer) leaves a
// .partial whose flushed rows survive and that resumes with another rank count into the
// uninterrupted file; SIGTERM to one rank stops every rank with a resumable .partial; a
// write error (a file-size limit) stops every rank, exit code 3, the .partial resumes; a
// row whose chunk fails its Fletcher32 checksum is recomputed by an MPI resume; a study
// too large for the disk is refused before anything is laid out.
//
// Open MPI's run-as-root and oversubscription settings are set here, in the environment
// of the mpirun child only.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "cli_test_support.hpp"
#include "outputs/study_writer.hpp"

namespace vcmap {
namespace {

namespace fs = std::filesystem;

const char* kExe = VCMAP_EXE;
const char* kMpiexec = VCMAP_MPIEXEC;
using namespace cli_testing;  // Child, Result, slurp, compare_h5, kStudies, kTestStudies

/// Starts `vcmap args...`, under `mpiexec -n ranks` when ranks > 0, in a new process group.
Child spawn(int ranks, const std::vector<std::string>& args, const fs::path& dir) {
  std::vector<std::string> argv;
  if (ranks > 0) {
    argv = {kMpiexec, "-n", std::to_string(ranks)};
    if (ranks > 2) argv.push_back("--oversubscribe");
  }
  argv.push_back(kExe);
  argv.insert(argv.end(), args.begin(), args.end());
  // The test harness's own settings for Open MPI (root in CI containers, 3 ranks on 2 cores).
  return cli_testing::spawn_process(argv, dir, /*new_group=*/true,
                                    {{"OMPI_ALLOW_RUN_AS_ROOT", "1"},
                                     {"OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1"},
                                     {"OMPI_MCA_rmaps_base_oversubscribe", "1"}});
}


Result run(int ranks, const std::vector<std::string>& args, const fs::path& dir) {
  return cli_testing::finish(spawn(ranks, args, dir));
}

bool wait_progress(const Child& c, double percent) {
  return cli_testing::wait_progress(c, percent, std::chrono::seconds(120));
}

/// The children of `pid` (Open MPI starts each rank in a process group of its own).
std::vector<pid_t> children(pid_t pid) {
  std::vector<pid_t> out;
  for (const auto& task : fs::directory_iterator("/proc/" + std::to_string(pid) + "/task")) {
    std::istringstream in(slurp(task.path() / "children"));
    for (pid_t p; in >> p;) out.push_back(p);
  }
  return out;
}

/// True once none of `pids` is alive (not even as a zombie: they are mpirun's children,
/// reaped by init once mpirun is gone). Kills the survivors after the timeout.
bool all_gone(const std::vector<pid_t>& pids, std::chrono::seconds timeout = std::chrono::seconds(20)) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  auto alive = [&] {
    for (pid_t p : pids) {
      const std::string stat = slurp("/proc/" + std::to_string(p) + "/stat");
      if (!stat.empty() && stat.find(") Z") == std::string::npos) return true;
    }
    return false;
  };
  while (std::chrono::steady_clock::now() < deadline) {
    if (!alive()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  for (pid_t p : pids) kill(p, SIGKILL);
  return false;
}


/// The rank (OMPI_COMM_WORLD_RANK) of process `pid`, -1 if unknown.
int rank_of(pid_t pid) {
  const std::string env = slurp("/proc/" + std::to_string(pid) + "/environ");
  const std::string key = std::string("OMPI_COMM_WORLD_RANK=");
  for (std::size_t at = 0; at < env.size();) {
    const std::size_t end = env.find('\0', at);
    const std::string var = env.substr(at, end == std::string::npos ? std::string::npos : end - at);
    if (var.rfind(key, 0) == 0) return std::stoi(var.substr(key.size()));
    if (end == std::string::npos) break;
    at = end + 1;
  }
  return -1;
}

/// The pid of rank `rank` among `pids`, or -1.
pid_t pid_of_rank(const std::vector<pid_t>& pids, int rank) {
  for (pid_t p : pids)
    if (rank_of(p) == rank) return p;
  return -1;
}

class MpiRunCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("vcmap_mpi_cli_" + std::to_string(getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    if (!HasFailure()) fs::remove_all(dir_);
  }
  /// Runs `study` on `ranks` ranks into `name` (plus `extra` flags) and checks the file
  /// equals the single-process `ref.h5` (run first if missing). Returns the MPI run.
  Result ranks_equal_single_process(const std::string& study, int ranks, const std::string& name,
                                    const std::vector<std::string>& extra = {}) {
    if (!fs::exists(dir_ / "ref.h5")) {
      const Result ref = run(0, {"run", study, "-o", "ref.h5", "-q"}, dir_);
      EXPECT_EQ(ref.code, 0) << ref.err;
    }
    std::vector<std::string> args = {"run", study, "-o", name, "--threads", "1"};
    args.insert(args.end(), extra.begin(), extra.end());
    const Result r = run(ranks, args, dir_);
    EXPECT_EQ(r.code, 0) << r.err;
    const std::string cmp = compare_h5(dir_ / "ref.h5", dir_ / name, dir_);
    EXPECT_EQ(cmp.rfind("equal", 0), 0u) << cmp;
    return r;
  }
  /// Reference, then `ranks` ranks of cli_long_mpi.yaml (plus `extra` flags) until `percent`
  /// progress; the job and the pids of its ranks.
  std::pair<Child, std::vector<pid_t>> start_long(int ranks, double percent, const std::vector<std::string>& extra = {}) {
    std::vector<std::string> ref = {"run", study_, "-o", "ref.h5", "-q"};
    ref.insert(ref.end(), extra.begin(), extra.end());
    EXPECT_EQ(run(0, ref, dir_).code, 0);
    std::vector<std::string> args = {"run", study_, "-o", "out.h5", "--threads", "1", "--flush-interval", "0.05",
                                     "--progress-interval", "0.02"};
    args.insert(args.end(), extra.begin(), extra.end());
    const Child c = spawn(ranks, args, dir_);
    EXPECT_TRUE(wait_progress(c, percent)) << slurp(c.err);
    std::vector<pid_t> pids = children(c.pid);
    EXPECT_EQ(pids.size(), static_cast<std::size_t>(ranks));
    return {c, pids};
  }
  /// Resumes out.h5 on `ranks` ranks (0: without mpirun) and checks it equals ref.h5.
  Result resume_equal(int ranks, const std::vector<std::string>& extra = {}) {
    std::vector<std::string> args = {"run", study_, "-o", "out.h5", "--resume", "--threads", "1"};
    args.insert(args.end(), extra.begin(), extra.end());
    const Result r = run(ranks, args, dir_);
    EXPECT_EQ(r.code, 0) << r.err;
    EXPECT_FALSE(fs::exists(dir_ / "out.h5.partial"));
    const std::string cmp = compare_h5(dir_ / "ref.h5", dir_ / "out.h5", dir_);
    EXPECT_EQ(cmp.rfind("equal", 0), 0u) << cmp;
    return r;
  }
  /// Kills rank `victim` of a 3-rank run mid-run with SIGKILL: the job ends, no rank
  /// outlives it, the flushed rows survive, and a resume on 2 ranks computes exactly the
  /// rows that are missing and gives the uninterrupted file.
  void kill_one_rank(int victim) {
    auto [c, pids] = start_long(3, 20.0);
    const pid_t p = pid_of_rank(pids, victim);
    ASSERT_GT(p, 0) << "no rank " << victim << " among the children of mpirun";
    ASSERT_EQ(kill(p, SIGKILL), 0);
    EXPECT_NE(wait_for(c), 0);  // mpirun reports the dead rank and ends the job
    ASSERT_TRUE(all_gone(pids)) << "ranks outlived the job";
    ASSERT_FALSE(fs::exists(dir_ / "out.h5"));
    const out::StudyState st = out::read_state(dir_ / "out.h5");
    EXPECT_GT(st.rows_done, 0u) << "the rows flushed before the kill are kept";
    EXPECT_LT(st.rows_done, st.done.size());
    const Result r = resume_equal(2);
    EXPECT_NE(r.err.find("resuming: " + std::to_string(st.done.size() - st.rows_done) + " rows left"),
              std::string::npos)
        << r.err;
  }
  fs::path dir_;
  const std::string study_ = kTestStudies + "cli_long_mpi.yaml";
};

TEST_F(MpiRunCli, TwoAndThreeRanksEqualASingleProcessRun) {
  const std::string study = kStudies + "small_discrepancy.yaml";
  const Result two = ranks_equal_single_process(study, 2, "n2.h5");
  EXPECT_NE(two.err.find("mpi: 2 rank(s) x 1 thread(s)"), std::string::npos) << two.err;
  EXPECT_NE(two.err.find("dynamic distribution"), std::string::npos) << two.err;
  EXPECT_NE(two.out.find("wrote n2.h5"), std::string::npos) << two.out;
  EXPECT_FALSE(fs::exists(dir_ / "n2.h5.partial"));
  const Result three = ranks_equal_single_process(study, 3, "n3.h5", {"--distribution", "static"});
  EXPECT_NE(three.err.find("static distribution"), std::string::npos) << three.err;

  // The finished file is what the serial program reads and refuses to overwrite.
  const out::StudyState st = out::read_state(dir_ / "n3.h5");
  EXPECT_EQ(st.rows_done, st.done.size());
  const Result again = run(2, {"run", study, "-o", "n3.h5"}, dir_);
  EXPECT_NE(again.code, 0);
  EXPECT_NE(again.err.find("--force"), std::string::npos) << again.err;
}

TEST_F(MpiRunCli, IkStudyOnTwoRanksEqualsASingleProcessRun) {
  const Result two = ranks_equal_single_process(kStudies + "small_ik.yaml", 2, "n2.h5");
  EXPECT_NE(two.err.find("unreachable"), std::string::npos) << two.err;  // IK status names
}

TEST_F(MpiRunCli, KilledRunIsResumedWithAnotherRankCount) {
  const std::string study = kTestStudies + "cli_long_mpi.yaml";
  ASSERT_EQ(run(0, {"run", study, "-o", "ref.h5", "-q"}, dir_).code, 0);

  const Child c = spawn(2, {"run", study, "-o", "out.h5", "--threads", "1", "--flush-interval", "0.05",
                            "--progress-interval", "0.02"},
                        dir_);
  ASSERT_TRUE(wait_progress(c, 15.0)) << slurp(c.err);
  std::this_thread::sleep_for(std::chrono::milliseconds(150));
  const std::vector<pid_t> ranks = children(c.pid);
  EXPECT_EQ(ranks.size(), 2u);
  ASSERT_EQ(kill(-c.pid, SIGKILL), 0);  // mpirun's process group, as a job's wall time would
  EXPECT_EQ(wait_for(c), 128 + SIGKILL);
  ASSERT_TRUE(all_gone(ranks)) << "ranks outlived mpirun";  // PR_SET_PDEATHSIG in each rank
  ASSERT_TRUE(fs::exists(dir_ / "out.h5.partial"));
  EXPECT_FALSE(fs::exists(dir_ / "out.h5"));
  const out::StudyState st = out::read_state(dir_ / "out.h5");
  EXPECT_GT(st.rows_done, 0u);
  EXPECT_LT(st.rows_done, st.done.size());

  const Result resumed = run(3, {"run", study, "-o", "out.h5", "--resume", "--threads", "1"}, dir_);
  ASSERT_EQ(resumed.code, 0) << resumed.err;
  EXPECT_NE(resumed.err.find("resuming: "), std::string::npos) << resumed.err;
  EXPECT_FALSE(fs::exists(dir_ / "out.h5.partial"));
  const std::string cmp = compare_h5(dir_ / "ref.h5", dir_ / "out.h5", dir_);
  EXPECT_EQ(cmp.rfind("equal", 0), 0u) << cmp;
}

TEST_F(MpiRunCli, KilledMpiRunIsResumedBySingleProcess) {
  const std::string study = kTestStudies + "cli_long_mpi.yaml";
  ASSERT_EQ(run(0, {"run", study, "-o", "ref.h5", "-q"}, dir_).code, 0);
  const Child c = spawn(3, {"run", study, "-o", "out.h5", "--threads", "1", "--flush-interval", "0.05",
                            "--progress-interval", "0.02", "--distribution", "static"},
                        dir_);
  ASSERT_TRUE(wait_progress(c, 20.0)) << slurp(c.err);
  const std::vector<pid_t> ranks = children(c.pid);
  EXPECT_EQ(ranks.size(), 3u);
  ASSERT_EQ(kill(-c.pid, SIGKILL), 0);
  wait_for(c);
  ASSERT_TRUE(all_gone(ranks)) << "ranks outlived mpirun";
  const out::StudyState st = out::read_state(dir_ / "out.h5");
  EXPECT_GT(st.rows_done, 0u);
  EXPECT_LT(st.rows_done, st.done.size());
  const Result resumed = run(0, {"run", study, "-o", "out.h5", "--resume", "-q"}, dir_);
  ASSERT_EQ(resumed.code, 0) << resumed.err;
  const std::string cmp = compare_h5(dir_ / "ref.h5", dir_ / "out.h5", dir_);
  EXPECT_EQ(cmp.rfind("equal", 0), 0u) << cmp;
}

TEST_F(MpiRunCli, ASenderKilledMidRunLeavesItsFlushedRowsAndResumes) { kill_one_rank(1); }

TEST_F(MpiRunCli, TheWriterKilledMidRunLeavesItsFlushedRowsAndResumes) { kill_one_rank(0); }

TEST_F(MpiRunCli, SigtermOnOneRankStopsEveryRankWithAResumablePartial) {
  auto [c, pids] = start_long(3, 15.0);
  const pid_t p = pid_of_rank(pids, 2);
  ASSERT_GT(p, 0);
  ASSERT_EQ(kill(p, SIGTERM), 0);  // that rank only: it asks rank 0, rank 0 tells the others
  const Result r = cli_testing::finish(c);
  EXPECT_NE(r.code, 0);
  EXPECT_TRUE(all_gone(pids));
  EXPECT_NE(r.err.find("partial results kept in out.h5.partial"), std::string::npos) << r.err;
  const out::StudyState st = out::read_state(dir_ / "out.h5");
  EXPECT_GT(st.rows_done, 0u);
  EXPECT_LT(st.rows_done, st.done.size());
  resume_equal(2);
}

TEST_F(MpiRunCli, AWriteErrorStopsEveryRankAndThePartialResumes) {
  ASSERT_EQ(run(0, {"run", study_, "-o", "ref.h5", "-q", "--deflate", "0"}, dir_).code, 0);
  const auto limit = fs::file_size(dir_ / "ref.h5") * 3 / 4;
  // A file-size limit with SIGXFSZ ignored (EFBIG, as under `ulimit -f`) in each rank
  // (mpirun resets the signal for its children); only rank 0 writes the file.
  const std::string wrap = "trap '' XFSZ; exec prlimit --fsize=" + std::to_string(limit) + " \"$@\"";
  std::vector<std::string> argv = {kMpiexec, "-n", "2", "/bin/sh", "-c", wrap, "sh", kExe, "run", study_,
                                   "-o", "out.h5", "--threads", "1", "--deflate", "0", "--flush-interval", "0.05"};
  const Result r = cli_testing::finish(cli_testing::spawn_process(
      argv, dir_, true,
      {{"OMPI_ALLOW_RUN_AS_ROOT", "1"}, {"OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1"}, {"OMPI_MCA_rmaps_base_oversubscribe", "1"}}));
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find("File too large (errno 27)"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("once there is room, resume with: vcmap run"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "out.h5"));
  const out::StudyState st = out::read_state(dir_ / "out.h5");
  EXPECT_LT(st.rows_done, st.done.size());
  resume_equal(3, {"--deflate", "0"});
}

TEST_F(MpiRunCli, AnMpiResumeRecomputesARowThatFailsItsChecksum) {
  auto [c, pids] = start_long(2, 40.0, {"--deflate", "0"});
  ASSERT_EQ(kill(-c.pid, SIGKILL), 0);
  wait_for(c);
  ASSERT_TRUE(all_gone(pids));
  const out::StudyState st = out::read_state(dir_ / "out.h5");
  ASSERT_GT(st.rows_done, 1u);
  std::size_t row = 0;
  while (!st.done[row]) ++row;
  // Flip a byte in the middle of that row's chunk of tip_position (h5py locates it).
  const fs::path script = dir_ / "damage.py";
  std::ofstream(script) << "import sys, h5py\n"
                           "f = h5py.File(sys.argv[1], 'r')\n"
                           "ds = f['tip_position']\n"
                           "lead = f['done'].shape\n"
                           "import numpy as np\n"
                           "idx = np.unravel_index(int(sys.argv[2]), lead) if lead else ()\n"
                           "info = ds.id.get_chunk_info_by_coord(tuple(int(i) for i in idx) + (0,) * (ds.ndim - len(idx)))\n"
                           "print(info.byte_offset + info.size // 2)\n";
  const Result off = run_combined("/usr/bin/python3", script.string() + " " + (dir_ / "out.h5.partial").string() +
                                                          " " + std::to_string(row));
  ASSERT_EQ(off.code, 0) << off.out;
  {
    std::fstream io(dir_ / "out.h5.partial", std::ios::in | std::ios::out | std::ios::binary);
    io.seekg(std::stoll(off.out));
    char b = 0;
    io.read(&b, 1);
    b = static_cast<char>(b ^ 0x5a);
    io.seekp(std::stoll(off.out));
    io.write(&b, 1);
  }
  const Result r = resume_equal(3, {"--deflate", "0"});
  EXPECT_NE(r.err.find("resume: 1 of the " + std::to_string(st.rows_done) +
                       " finished rows of the .partial are missing or fail their checksum"),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("resuming: " + std::to_string(st.done.size() - st.rows_done + 1) + " rows left"),
            std::string::npos)
      << r.err;
}

TEST_F(MpiRunCli, AStudyTooLargeForTheDiskIsRefusedBeforeTheLayout) {
  std::string big = slurp(study_);
  for (const auto& [from, to] : {std::pair<std::string, std::string>{"351deg, 40]", "351deg, 100000]"},
                                 {"351deg, 40]", "351deg, 100000]"},
                                 {"120deg, 50]", "120deg, 100000]"}})
    big.replace(big.find(from), from.size(), to);
  std::ofstream(dir_ / "big.yaml") << big;  // 1e6 rows x 1e5 points: petabytes
  const Result r = run(2, {"run", "big.yaml", "-o", "big.h5", "--threads", "1"}, dir_);
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find("not enough free space for 'big.h5'"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "big.h5.partial"));
}

}  // namespace
}  // namespace vcmap
