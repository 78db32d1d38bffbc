// Faults through the program (issue 16): `vcmap run` under a file-size limit exits 3 with
// the cause and the resume command, its .partial is readable by `vcmap info` and resumes
// into the uninterrupted file; a SIGINT ignored at start (a background job) stays
// ignored; a second run of a study being written is told so, with or without --force; a
// directory as output is refused before anything is computed.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/resource.h>
#include <unistd.h>

#include <filesystem>
#include <string>
#include <vector>

#include "cli_test_support.hpp"

namespace vcmap {
namespace {

namespace fs = std::filesystem;
using namespace cli_testing;

#ifdef VCMAP_EXE
const char* kExe = VCMAP_EXE;
#else
const char* kExe = VCMAP_BINARY_DIR "/analyzer/vcmap";
#endif

/// vcmap `args` in `dir`, with (for the child only) a file-size limit of `fsize` bytes
/// (0: none) and SIGXFSZ ignored, and SIGINT ignored when `ignore_sigint`.
Child spawn_with(const std::vector<std::string>& args, const fs::path& dir, rlim_t fsize, bool ignore_sigint) {
  static int counter = 0;
  Child c;
  const std::string tag = std::to_string(getpid()) + "_f" + std::to_string(++counter);
  c.out = dir / ("stdout_" + tag + ".txt");
  c.err = dir / ("stderr_" + tag + ".txt");
  c.pid = fork();
  if (c.pid == 0) {
    if (chdir(dir.c_str()) != 0) _exit(127);
    if (!freopen(c.out.c_str(), "w", stdout) || !freopen(c.err.c_str(), "w", stderr)) _exit(127);
    if (fsize) {
      signal(SIGXFSZ, SIG_IGN);  // EFBIG, as under `ulimit -f` with the signal ignored
      struct rlimit l {fsize, fsize};
      setrlimit(RLIMIT_FSIZE, &l);
    }
    if (ignore_sigint) signal(SIGINT, SIG_IGN);
    std::vector<std::string> a = {kExe};
    a.insert(a.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (auto& s : a) argv.push_back(s.data());
    argv.push_back(nullptr);
    execv(kExe, argv.data());
    _exit(127);
  }
  return c;
}

Result run(const std::vector<std::string>& args, const fs::path& dir) { return finish(spawn_with(args, dir, 0, false)); }

class FaultsCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("vcmap_faults_cli_" + std::to_string(getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    if (!HasFailure()) fs::remove_all(dir_);
  }
  fs::path dir_;
  const std::string study_ = kTestStudies + "cli_long.yaml";
};

TEST_F(FaultsCli, WriteErrorExitsThreeAndThePartialResumes) {
  ASSERT_EQ(run({"run", study_, "-o", "ref.h5", "-q", "--deflate", "0"}, dir_).code, 0);
  const auto full = fs::file_size(dir_ / "ref.h5");
  const Result r = finish(spawn_with({"run", study_, "-o", "out.h5", "-q", "--deflate", "0", "--flush-interval",
                                      "0.05"},
                                     dir_, static_cast<rlim_t>(full * 3 / 4), false));
  EXPECT_EQ(r.code, 3) << r.err;
  EXPECT_NE(r.err.find("File too large (errno 27)"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("rows need up to"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("once there is room, resume with: vcmap run"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("H5"), std::string::npos) << "no HDF5 stack: " << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "out.h5"));
  const Result info = run({"info", "out.h5"}, dir_);
  EXPECT_EQ(info.code, 0) << info.err;
  EXPECT_NE(info.out.find("completion: "), std::string::npos) << info.out;
  const Result resumed = run({"run", study_, "-o", "out.h5", "--resume", "-q", "--deflate", "0"}, dir_);
  ASSERT_EQ(resumed.code, 0) << resumed.err;
  const std::string cmp = compare_h5(dir_ / "ref.h5", dir_ / "out.h5", dir_);
  EXPECT_EQ(cmp.rfind("equal", 0), 0u) << cmp;
}

TEST_F(FaultsCli, SigintIgnoredAtStartStaysIgnored) {
  const Child c = spawn_with({"run", study_, "-o", "bg.h5", "--threads", "1", "--progress-interval", "0.02"}, dir_,
                             0, true);
  ASSERT_TRUE(wait_progress(c, 10.0, std::chrono::seconds(60))) << slurp(c.err);
  ASSERT_EQ(kill(c.pid, SIGINT), 0);
  const Result r = finish(c);
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(fs::exists(dir_ / "bg.h5"));
  EXPECT_TRUE(fs::exists(dir_ / "bg.xmf"));
}

TEST_F(FaultsCli, ASecondRunOfAStudyBeingWrittenIsToldItIsBusy) {
  const Child c = spawn_with({"run", study_, "-o", "out.h5", "--threads", "1", "--progress-interval", "0.02"},
                             dir_, 0, false);
  ASSERT_TRUE(wait_progress(c, 5.0, std::chrono::seconds(60))) << slurp(c.err);
  // Paused, so that it is still writing (and holds its lock) however fast the machine
  // finishes the study; SIGCONT below lets it go on.
  ASSERT_EQ(kill(c.pid, SIGSTOP), 0);
  for (const std::vector<std::string>& extra : {std::vector<std::string>{}, {"--force"}, {"--resume"}}) {
    std::vector<std::string> args = {"run", study_, "-o", "out.h5"};
    args.insert(args.end(), extra.begin(), extra.end());
    const Result second = run(args, dir_);
    EXPECT_EQ(second.code, 2);
    EXPECT_NE(second.err.find("is being written by another process"), std::string::npos) << second.err;
    EXPECT_EQ(second.err.find("resume it"), std::string::npos) << second.err;
    EXPECT_EQ(second.err.find("to continue the interrupted run"), std::string::npos) << second.err;
  }
  ASSERT_EQ(kill(c.pid, SIGINT), 0);  // pending until it runs again
  ASSERT_EQ(kill(c.pid, SIGCONT), 0);
  EXPECT_EQ(wait_for(c), 128 + SIGINT);
}

TEST_F(FaultsCli, ADirectoryAsOutputIsRefusedBeforeComputing) {
  fs::create_directories(dir_ / "some_dir.h5");
  const Result r = run({"run", study_, "-o", "some_dir.h5", "--force"}, dir_);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("is a directory"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("progress"), std::string::npos) << "nothing computed: " << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "some_dir.h5.partial"));
}

}  // namespace
}  // namespace vcmap
