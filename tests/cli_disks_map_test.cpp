// End-to-end checks of disk studies through the program: `vcmap disks --map` as an alias
// of `vcmap run` (exit codes, the output file and its refusal to overwrite), the map
// schema of earlier versions refused with how to convert it, config errors that name the
// file, line and key, `vcmap validate` / `vcmap info`, and a run killed with SIGKILL then
// resumed to a file whose every dataset equals an uninterrupted run's (h5py comparison).
#include <gtest/gtest.h>
#include <hdf5.h>
#include <hdf5_hl.h>
#include <signal.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "cli_test_support.hpp"
#include "h5_test_support.hpp"
#include "outputs/study_writer.hpp"

namespace {

namespace fs = std::filesystem;
using vcmap::cli_testing::Child;
using vcmap::cli_testing::Result;

/// vcmap with `args`; Result::out holds stdout and stderr together.
Result run(const std::string& args) { return vcmap::cli_testing::run_combined(VCMAP_EXE, args); }

const std::string kSmall = std::string(VCMAP_SOURCE_DIR) + "/configs/disks/small_map.yaml";

TEST(CliDisksMap, SmallMapWritesLabelledFileAndRefusesOverwrite) {
  vcmap::out::testing::TempDir dir;
  const std::string out = (dir.path() / "map.h5").string();
  Result r = run("disks --map " + kSmall + " -o " + out + " --threads 2");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("done: 18 points"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("failures: none"), std::string::npos) << r.out;
  ASSERT_TRUE(fs::exists(out));
  EXPECT_FALSE(fs::exists(out + ".partial"));
  hid_t h = H5Fopen(out.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  ASSERT_GE(h, 0);
  hid_t d = H5Dopen2(h, "theta", H5P_DEFAULT);
  EXPECT_GT(H5DSis_scale(d), 0);
  H5Dclose(d);
  EXPECT_GT(H5Aexists(h, "history"), 0);
  H5Fclose(h);
  r = run("disks --map " + kSmall + " -o " + out + " --quiet");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("--force"), std::string::npos) << r.out;
  r = run("disks --map " + kSmall + " -o " + out + " --quiet --force --threads 1");
  EXPECT_EQ(r.code, 0) << r.out;
  r = run("disks --map " + kSmall);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("-o"), std::string::npos) << r.out;
}

TEST(CliDisksMap, OldMapSchemaAndBadConfigNameLineAndKey) {
  vcmap::out::testing::TempDir dir;
  const std::string cfg = (dir.path() / "old.yaml").string();
  std::ofstream(cfg) << "robot: fig8\naxes:\n  theta: {values: [10deg]}\n";
  Result r = run("disks --map " + cfg + " -o " + (dir.path() / "x.h5").string());
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("old.yaml:2: key axes"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("add `kind: disks`"), std::string::npos) << r.out;
  const std::string bad = (dir.path() / "bad.yaml").string();
  std::ofstream(bad) << "kind: disks\naxes:\n  - param: tip_force\n    values: [5 mN]\n    direction: [0, 1]\n"
                        "  - {param: theta, values: [10deg]}\n";
  r = run("disks --map " + bad + " -o " + (dir.path() / "x.h5").string());
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("bad.yaml:5: key axes[0].direction"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("expected 3 components"), std::string::npos) << r.out;
  r = run("validate " + bad);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_FALSE(fs::exists(dir.path() / "x.h5"));
}

TEST(CliDisksMap, MissingOutputFolderIsRefusedBeforeSolving) {
  vcmap::out::testing::TempDir dir;
  const std::string out = (dir.path() / "no_such_folder" / "x.h5").string();
  const Result r = run("disks --map " + kSmall + " -o " + out);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("no_such_folder' does not exist"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("progress"), std::string::npos) << "nothing was solved: " << r.out;
}

// A disk study of 8 rows: kill -9 after the first rows, `vcmap disks --map --resume`, and
// every dataset equals an uninterrupted run with another thread count.
TEST(CliDisksMap, KillMinus9ThenResumeGivesIdenticalDatasets) {
  vcmap::out::testing::TempDir dir;
  const fs::path study = dir.path() / "tiny.yaml";
  std::ofstream(study) << "kind: disks\nname: tiny disk study\ndisk_model: {max_step: 1mm}\naxes:\n"
                          "  - {param: tip_force, values: [0, 4mN, 8mN, 12mN], direction: [0, 1, 0]}\n"
                          "  - {param: disks, values: [1, 2]}\n"
                          "  - {param: theta, values: [10deg, 20deg, 30deg]}\n";
  Result v = run("validate " + study.string());
  ASSERT_EQ(v.code, 0) << v.out;
  EXPECT_NE(v.out.find("kind: disks"), std::string::npos) << v.out;
  EXPECT_NE(v.out.find("\n24 points\n"), std::string::npos) << v.out;
  ASSERT_EQ(run("run " + study.string() + " -o " + (dir.path() / "ref.h5").string() + " -q --threads 2").code, 0);

  const Child c = vcmap::cli_testing::spawn_process(
      {VCMAP_EXE, "run", study.string(), "-o", "out.h5", "--threads", "1", "--flush-interval", "0",
       "--progress-interval", "0.01"},
      dir.path());
  ASSERT_TRUE(vcmap::cli_testing::wait_progress(c, 12.0, std::chrono::seconds(60)))
      << vcmap::cli_testing::slurp(c.err);
  ASSERT_EQ(kill(c.pid, SIGKILL), 0);
  EXPECT_EQ(vcmap::cli_testing::wait_for(c), 128 + SIGKILL);
  ASSERT_TRUE(fs::exists(dir.path() / "out.h5.partial"));
  const vcmap::out::StudyState st = vcmap::out::read_state(dir.path() / "out.h5");
  EXPECT_GT(st.rows_done, 0u);
  EXPECT_LT(st.rows_done, st.done.size());

  const std::string out = (dir.path() / "out.h5").string();
  const Result resumed = run("disks --map " + study.string() + " -o " + out + " --resume");
  ASSERT_EQ(resumed.code, 0) << resumed.out;
  EXPECT_NE(resumed.out.find("resuming: " + std::to_string(st.done.size() - st.rows_done) + " rows left"),
            std::string::npos)
      << resumed.out;
  const std::string cmp = vcmap::cli_testing::compare_h5(dir.path() / "ref.h5", out, dir.path());
  EXPECT_EQ(cmp.rfind("equal", 0), 0u) << cmp;
  const Result info = run("info " + out);
  EXPECT_EQ(info.code, 0) << info.out;
  EXPECT_NE(info.out.find("converged"), std::string::npos) << info.out;
}

}  // namespace
