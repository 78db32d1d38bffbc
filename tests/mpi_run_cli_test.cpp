// MPI build only (label mpi): `mpirun -n N vcmap run` against a single-process run of the
// same study: every dataset equal to the bit (h5py, as tests/run_cli_test.cpp compares),
// for 2 ranks (dynamic distribution) and 3 oversubscribed ranks (static blocks); and a
// run killed with SIGKILL on the whole mpirun process group, then resumed with another
// rank count (and once without mpirun), equal again.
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
  fs::path dir_;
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
  const std::string study = kTestStudies + "cli_long.yaml";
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
  const std::string study = kTestStudies + "cli_long.yaml";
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

}  // namespace
}  // namespace vcmap
