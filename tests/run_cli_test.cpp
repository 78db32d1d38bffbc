// End-to-end tests of `vcmap run`, `vcmap validate` and `vcmap info` through the program
// itself: output, overwrite refusal, backend invariance of the files, kill -9 and SIGINT
// of a child run followed by --resume (datasets compared with /usr/bin/python3 + h5py),
// and refusal to resume a changed study.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "cli_test_support.hpp"
#include "grids/engine.hpp"
#include "grids/study.hpp"
#include "outputs/study_writer.hpp"

namespace vcmap {
namespace {

namespace fs = std::filesystem;

#ifdef VCMAP_EXE
const char* kExe = VCMAP_EXE;
#else
const char* kExe = VCMAP_BINARY_DIR "/analyzer/vcmap";
#endif
using namespace cli_testing;  // Child, Result, slurp, compare_h5, kStudies, kTestStudies

/// vcmap with `args`, its output in files under `dir`.
Child spawn(const std::vector<std::string>& args, const fs::path& dir) {
  std::vector<std::string> argv = {kExe};
  argv.insert(argv.end(), args.begin(), args.end());
  return cli_testing::spawn_process(argv, dir);
}


Result run(const std::vector<std::string>& args, const fs::path& dir) { return cli_testing::finish(spawn(args, dir)); }

bool wait_progress(const Child& c, double percent) {
  return cli_testing::wait_progress(c, percent, std::chrono::seconds(60));
}

class RunCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("vcmap_run_cli_" + std::to_string(getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    if (!HasFailure()) fs::remove_all(dir_);
  }
  fs::path dir_;
};

TEST_F(RunCli, ValidatePrintsPointsAndExpectedBytes) {
  const std::string study = kStudies + "small_discrepancy.yaml";
  const Result r = run({"validate", study}, dir_);
  EXPECT_EQ(r.code, 0) << r.err;
  const grid::Study s = grid::load_study_file(study);
  const std::size_t bytes = grid::expected_output_bytes(s, grid::output_layout(s));
  EXPECT_NE(r.out.find("\n60 points\n"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("expected output: " + std::to_string(bytes) + " bytes"), std::string::npos) << r.out;
  const Result d = run({"validate", kStudies + "small_design.yaml"}, dir_);
  EXPECT_EQ(d.code, 0);
  EXPECT_NE(d.out.find("18 distinct robot(s), 2 invalid"), std::string::npos) << d.out;
  const Result bad = run({"validate", kTestStudies + "bad_axis.yaml"}, dir_);
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.err.find("bad_axis.yaml:5: key axes[1].param: unknown parameter 'delt2'"), std::string::npos)
      << bad.err;
  EXPECT_NE(bad.err.find("did you mean 'delta2'"), std::string::npos) << bad.err;
}

TEST_F(RunCli, RunWritesFileSidecarAndRefusesToOverwrite) {
  const std::string study = kStudies + "small_workspace.yaml";
  const Result r = run({"run", study, "-o", "ws.h5"}, dir_);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("wrote ws.h5"), std::string::npos) << r.out;
  EXPECT_TRUE(fs::exists(dir_ / "ws.h5"));
  EXPECT_TRUE(fs::exists(dir_ / "ws.xmf"));
  EXPECT_FALSE(fs::exists(dir_ / "ws.h5.partial"));
  EXPECT_NE(r.err.find("done: 48 points, failures: none"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("points/s"), std::string::npos);

  const Result info = run({"info", "ws.h5"}, dir_);
  EXPECT_EQ(info.code, 0) << info.err;
  EXPECT_NE(info.out.find("paper robot workspace (small)"), std::string::npos) << info.out;
  EXPECT_NE(info.out.find("theta1"), std::string::npos);

  const Result again = run({"run", study, "-o", "ws.h5"}, dir_);
  EXPECT_EQ(again.code, 2);
  EXPECT_NE(again.err.find("--force"), std::string::npos) << again.err;
  const Result forced = run({"run", study, "-o", "ws.h5", "--force", "--quiet"}, dir_);
  EXPECT_EQ(forced.code, 0) << forced.err;
  EXPECT_EQ(forced.err, "");
  const Result nothing = run({"run", study, "-o", "other.h5", "--resume"}, dir_);
  EXPECT_EQ(nothing.code, 2);
  EXPECT_NE(nothing.err.find("nothing to resume"), std::string::npos) << nothing.err;
}

TEST_F(RunCli, DefaultStudyRunsWithoutArguments) {
  const Result r = run({"run", "--quiet"}, dir_);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("wrote vcmap_default.h5"), std::string::npos) << r.out;
  EXPECT_TRUE(fs::exists(dir_ / "vcmap_default.h5"));
  EXPECT_TRUE(fs::exists(dir_ / "vcmap_default.xmf"));
  const out::StudyState st = out::read_state(dir_ / "vcmap_default.h5");
  EXPECT_EQ(st.rows_done, st.done.size());
  EXPECT_EQ(std::get<std::string>(*out::find_attribute(st.schema.attributes, "config_yaml")),
            grid::default_study_yaml());
}

TEST_F(RunCli, FilesAreIdenticalAcrossBackendsAndThreads) {
  const std::string study = kStudies + "small_discrepancy.yaml";
  ASSERT_EQ(run({"run", study, "-o", "tbb1.h5", "--threads", "1", "-q"}, dir_).code, 0);
  ASSERT_EQ(run({"run", study, "-o", "omp2.h5", "--threads", "2", "--backend", "openmp", "-q"}, dir_).code, 0);
  const std::string cmp = compare_h5(dir_ / "tbb1.h5", dir_ / "omp2.h5", dir_);
  EXPECT_EQ(cmp.rfind("equal", 0), 0u) << cmp;
}

TEST_F(RunCli, IkStudyValidatesRunsAndIsIdenticalAcrossBackends) {
  const std::string study = kStudies + "small_ik.yaml";
  const Result v = run({"validate", study}, dir_);
  ASSERT_EQ(v.code, 0) << v.err;
  EXPECT_NE(v.out.find("kind: ik"), std::string::npos) << v.out;
  EXPECT_NE(v.out.find("\n162 points\n"), std::string::npos) << v.out;
  const Result r = run({"run", study, "-o", "ik1.h5", "--threads", "1"}, dir_);
  ASSERT_EQ(r.code, 0) << r.err;
  // The summary names IK statuses, never the FK ones.
  EXPECT_NE(r.err.find("unreachable"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("diverged"), std::string::npos) << r.err;
  ASSERT_EQ(run({"run", study, "-o", "ik2.h5", "--threads", "2", "--backend", "openmp", "-q"}, dir_).code, 0);
  const std::string cmp = compare_h5(dir_ / "ik1.h5", dir_ / "ik2.h5", dir_);
  EXPECT_EQ(cmp.rfind("equal", 0), 0u) << cmp;
  const Result info = run({"info", "ik1.h5"}, dir_);
  EXPECT_EQ(info.code, 0) << info.err;
  EXPECT_NE(info.out.find("unreachable"), std::string::npos) << info.out;
  const Result bad = run({"validate", kTestStudies + "bad_ik.yaml"}, dir_);
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.err.find("bad_ik.yaml:8: key axes[0].param: 'theta1' is an actuation parameter"), std::string::npos)
      << bad.err;
}

TEST_F(RunCli, KillMinus9ThenResumeGivesIdenticalDatasets) {
  const std::string study = kTestStudies + "cli_long.yaml";
  ASSERT_EQ(run({"run", study, "-o", "ref.h5", "-q"}, dir_).code, 0);

  const Child c = spawn({"run", study, "-o", "out.h5", "--threads", "1", "--flush-interval", "0.05",
                         "--progress-interval", "0.02"},
                        dir_);
  ASSERT_TRUE(wait_progress(c, 15.0)) << slurp(c.err);
  std::this_thread::sleep_for(std::chrono::milliseconds(150));  // a few flushes later
  ASSERT_EQ(kill(c.pid, SIGKILL), 0);  // the child's own PID
  EXPECT_EQ(wait_for(c), 128 + SIGKILL);
  ASSERT_TRUE(fs::exists(dir_ / "out.h5.partial"));
  EXPECT_FALSE(fs::exists(dir_ / "out.h5"));
  const out::StudyState st = out::read_state(dir_ / "out.h5");
  EXPECT_GT(st.rows_done, 0u);
  EXPECT_LT(st.rows_done, st.done.size());

  const Result info = run({"info", "out.h5"}, dir_);
  EXPECT_EQ(info.code, 0) << info.err;

  const Result refused = run({"run", study, "-o", "out.h5"}, dir_);
  EXPECT_EQ(refused.code, 2);
  EXPECT_NE(refused.err.find("--resume"), std::string::npos) << refused.err;

  const Result resumed = run({"run", study, "-o", "out.h5", "--resume"}, dir_);
  ASSERT_EQ(resumed.code, 0) << resumed.err;
  EXPECT_NE(resumed.err.find("resuming: " + std::to_string(st.done.size() - st.rows_done) + " rows left"),
            std::string::npos)
      << resumed.err;
  EXPECT_FALSE(fs::exists(dir_ / "out.h5.partial"));
  const std::string cmp = compare_h5(dir_ / "ref.h5", dir_ / "out.h5", dir_);
  EXPECT_EQ(cmp.rfind("equal", 0), 0u) << cmp;
}

TEST_F(RunCli, SigintStopsCleanlyAndAChangedStudyIsNotResumed) {
  // The study is copied so that it can be changed between the runs.
  const fs::path study = dir_ / "study.yaml";
  const std::string text = slurp(kTestStudies + "cli_long.yaml");
  std::ofstream(study) << text;
  ASSERT_EQ(run({"run", "study.yaml", "-o", "ref.h5", "-q"}, dir_).code, 0);

  const Child c = spawn({"run", "study.yaml", "-o", "out.h5", "--threads", "1", "--progress-interval", "0.02"},
                        dir_);
  ASSERT_TRUE(wait_progress(c, 15.0)) << slurp(c.err);
  ASSERT_EQ(kill(c.pid, SIGINT), 0);
  EXPECT_EQ(wait_for(c), 128 + SIGINT);
  const std::string err = slurp(c.err);
  EXPECT_NE(err.find("interrupted by SIGINT"), std::string::npos) << err;
  EXPECT_NE(err.find("resume with: vcmap run study.yaml -o out.h5 --resume"), std::string::npos) << err;
  ASSERT_TRUE(fs::exists(dir_ / "out.h5.partial"));
  const out::StudyState st = out::read_state(dir_ / "out.h5");
  EXPECT_GT(st.rows_done, 0u);
  EXPECT_LT(st.rows_done, st.done.size());

  std::string changed = text;
  changed.replace(changed.find("10g"), 3, "11g");
  std::ofstream(study) << changed;
  const Result refused = run({"run", "study.yaml", "-o", "out.h5", "--resume"}, dir_);
  EXPECT_EQ(refused.code, 2);
  EXPECT_NE(refused.err.find("the study changed"), std::string::npos) << refused.err;
  EXPECT_TRUE(fs::exists(dir_ / "out.h5.partial"));

  std::ofstream(study) << text;
  const Result resumed = run({"run", "study.yaml", "-o", "out.h5", "--resume", "--backend", "openmp"}, dir_);
  ASSERT_EQ(resumed.code, 0) << resumed.err;
  const std::string cmp = compare_h5(dir_ / "ref.h5", dir_ / "out.h5", dir_);
  EXPECT_EQ(cmp.rfind("equal", 0), 0u) << cmp;
}

}  // namespace
/// The shipped studies' small variants run, and the plot script renders each one's
/// figure (a map, the workspace cloud, shapes, the Fig. 7 stiffness plot) as a non-empty
/// PNG: the file as vcmap writes it is what the plotting side reads.
TEST_F(RunCli, PlotsRenderForTheShippedSmallStudies) {
  struct Case {
    std::string study, plot;
  };
  const std::vector<Case> cases = {
      {"small_discrepancy", "map F tip_discrepancy --x delta1 --y theta1 --sel tip_force=0.196"},
      {"small_workspace", "workspace F --color feed"},
      {"small_workspace", "shapes F --sel feed=0.04 --max 8 --color theta1"},
      {"small_design", "map F tip_discrepancy --x pitch_radius --y rod_diameter --sel theta1=1.57 --sel rod_total_length=0.7"},
      {"fig7_stiffness", "stiffness F --x theta1 --sel length1=0.04 --logy"},
      {"small_ik", "reach F --x target_x --y target_y --sel tip_force=0.196"},
      {"small_ik", "map F cc_command_position_error --x target_x --y target_y --sel tip_force=0"},
  };
  int k = 0;
  for (const Case& c : cases) {
    const std::string h5 = c.study + ".h5";
    if (!fs::exists(dir_ / h5)) {
      const Result r = run({"run", kStudies + c.study + ".yaml", "-o", h5, "-q", "--force"}, dir_);
      ASSERT_EQ(r.code, 0) << c.study << ": " << r.err;
    }
    const fs::path png = dir_ / ("plot" + std::to_string(k++) + ".png");
    std::string args = c.plot;
    args.replace(args.find(" F "), 3, " " + (dir_ / h5).string() + " ");
    const std::string cmd = std::string(VCMAP_SOURCE_DIR) + "/scripts/vcmap-plot " + args + " --dpi 72 -o " +
                            png.string() + " > " + (dir_ / "plot.txt").string() + " 2>&1";
    ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd << "\n" << slurp(dir_ / "plot.txt");
    ASSERT_TRUE(fs::exists(png)) << cmd;
    EXPECT_GT(fs::file_size(png), 5'000u) << cmd;
    std::ifstream in(png, std::ios::binary);
    char sig[4] = {};
    in.read(sig, 4);
    EXPECT_EQ(std::string(sig + 1, 3), "PNG") << cmd;
    EXPECT_EQ(slurp(dir_ / "plot.txt").find("failed"), std::string::npos) << slurp(dir_ / "plot.txt");
  }
}

}  // namespace vcmap
