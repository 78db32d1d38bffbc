// MPI build only (label mpi): `mpirun -n N vcmap run` against a single-process run of the
// same study: every dataset equal to the bit (h5py, as tests/run_cli_test.cpp compares),
// for 2 ranks (dynamic distribution) and 3 oversubscribed ranks (static blocks); and a
// run killed with SIGKILL on the whole mpirun process group, then resumed with another
// rank count (and once without mpirun), equal again.
//
// Open MPI's run-as-root and oversubscription settings are set here, in the environment
// of the mpirun child only.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "outputs/study_writer.hpp"

namespace vcmap {
namespace {

namespace fs = std::filesystem;

const char* kExe = VCMAP_EXE;
const char* kMpiexec = VCMAP_MPIEXEC;
const std::string kStudies = VCMAP_SOURCE_DIR "/configs/studies/";
const std::string kTestStudies = VCMAP_SOURCE_DIR "/tests/data/studies/";

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

struct Child {
  pid_t pid = -1;  ///< also the process group of the child and everything it starts
  fs::path out, err;
};

/// Starts `vcmap args...`, under `mpiexec -n ranks` when ranks > 0, in a new process group.
Child spawn(int ranks, const std::vector<std::string>& args, const fs::path& dir) {
  static int counter = 0;
  Child c;
  const std::string tag = std::to_string(getpid()) + "_" + std::to_string(++counter);
  c.out = dir / ("stdout_" + tag + ".txt");
  c.err = dir / ("stderr_" + tag + ".txt");
  std::vector<std::string> argv_s;
  if (ranks > 0) {
    argv_s = {kMpiexec, "-n", std::to_string(ranks)};
    if (ranks > 2) argv_s.push_back("--oversubscribe");
  }
  argv_s.push_back(kExe);
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  c.pid = fork();
  if (c.pid == 0) {
    setpgid(0, 0);
    if (chdir(dir.c_str()) != 0) _exit(127);
    const int o = open(c.out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int e = open(c.err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    dup2(o, 1);
    dup2(e, 2);
    // The test harness's own settings for Open MPI (root in CI containers, 3 ranks on 2 cores).
    setenv("OMPI_ALLOW_RUN_AS_ROOT", "1", 1);
    setenv("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1", 1);
    setenv("OMPI_MCA_rmaps_base_oversubscribe", "1", 1);
    std::vector<char*> argv;
    for (std::string& a : argv_s) argv.push_back(a.data());
    argv.push_back(nullptr);
    execv(argv[0], argv.data());
    _exit(127);
  }
  setpgid(c.pid, c.pid);
  return c;
}

int wait_for(const Child& c) {
  int status = 0;
  waitpid(c.pid, &status, 0);
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  if (WIFSIGNALED(status)) return 128 + WTERMSIG(status);
  return -1;
}

struct Result {
  int code = -1;
  std::string out, err;
};

Result run(int ranks, const std::vector<std::string>& args, const fs::path& dir) {
  const Child c = spawn(ranks, args, dir);
  Result r;
  r.code = wait_for(c);
  r.out = slurp(c.out);
  r.err = slurp(c.err);
  return r;
}

bool wait_progress(const Child& c, double percent) {
  const std::regex re(R"(progress: ([0-9.]+)%)");
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (std::chrono::steady_clock::now() < deadline) {
    const std::string err = slurp(c.err);
    double best = -1;
    for (auto it = std::sregex_iterator(err.begin(), err.end(), re); it != std::sregex_iterator(); ++it)
      best = std::max(best, std::stod((*it)[1].str()));
    if (best >= percent) return true;
    int status = 0;
    if (waitpid(c.pid, &status, WNOHANG) == c.pid) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return false;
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

/// Every dataset of `a` and `b` equal: names, shapes, dtypes and bytes (h5py).
std::string compare_h5(const fs::path& a, const fs::path& b, const fs::path& dir) {
  const fs::path script = dir / "compare.py";
  std::ofstream(script) << R"(import sys, h5py, numpy as np
a, b = h5py.File(sys.argv[1], "r"), h5py.File(sys.argv[2], "r")
na = [n for n in a if isinstance(a[n], h5py.Dataset)]
nb = [n for n in b if isinstance(b[n], h5py.Dataset)]
if na != nb:
    print("names differ", na, nb); sys.exit(1)
for n in na:
    x, y = a[n][()], b[n][()]
    if a[n].dtype != b[n].dtype or np.shape(x) != np.shape(y):
        print("dtype/shape differ", n); sys.exit(1)
    same = list(x) == list(y) if x.dtype.kind == "O" else x.tobytes() == y.tobytes()
    if not same:
        print("values differ", n); sys.exit(1)
print("equal", len(na))
)";
  const std::string cmd = "/usr/bin/python3 " + script.string() + " " + a.string() + " " + b.string() + " > " +
                          (dir / "compare.txt").string() + " 2>&1";
  const int rc = std::system(cmd.c_str());
  return slurp(dir / "compare.txt") + (rc == 0 ? "" : " (exit " + std::to_string(rc) + ")");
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
  fs::path dir_;
};

TEST_F(MpiRunCli, TwoAndThreeRanksEqualASingleProcessRun) {
  const std::string study = kStudies + "small_discrepancy.yaml";
  const Result ref = run(0, {"run", study, "-o", "ref.h5", "-q"}, dir_);
  ASSERT_EQ(ref.code, 0) << ref.err;
  const Result two = run(2, {"run", study, "-o", "n2.h5", "--threads", "1"}, dir_);
  ASSERT_EQ(two.code, 0) << two.err;
  EXPECT_NE(two.err.find("mpi: 2 rank(s) x 1 thread(s)"), std::string::npos) << two.err;
  EXPECT_NE(two.err.find("dynamic distribution"), std::string::npos) << two.err;
  EXPECT_NE(two.out.find("wrote n2.h5"), std::string::npos) << two.out;
  EXPECT_FALSE(fs::exists(dir_ / "n2.h5.partial"));
  std::string cmp = compare_h5(dir_ / "ref.h5", dir_ / "n2.h5", dir_);
  EXPECT_EQ(cmp.rfind("equal", 0), 0u) << cmp;

  const Result three = run(3, {"run", study, "-o", "n3.h5", "--threads", "1", "--distribution", "static"}, dir_);
  ASSERT_EQ(three.code, 0) << three.err;
  EXPECT_NE(three.err.find("static distribution"), std::string::npos) << three.err;
  cmp = compare_h5(dir_ / "ref.h5", dir_ / "n3.h5", dir_);
  EXPECT_EQ(cmp.rfind("equal", 0), 0u) << cmp;

  // The finished file is what the serial program reads and refuses to overwrite.
  const out::StudyState st = out::read_state(dir_ / "n3.h5");
  EXPECT_EQ(st.rows_done, st.done.size());
  const Result again = run(2, {"run", study, "-o", "n3.h5"}, dir_);
  EXPECT_NE(again.code, 0);
  EXPECT_NE(again.err.find("--force"), std::string::npos) << again.err;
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
