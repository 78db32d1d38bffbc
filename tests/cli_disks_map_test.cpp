// End-to-end checks of `vcmap disks --map`: exit codes, the output file and its refusal
// to overwrite, and config errors that name the file, line and key.
#include <gtest/gtest.h>
#include <hdf5.h>
#include <hdf5_hl.h>
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "cli_test_support.hpp"
#include "h5_test_support.hpp"

namespace {

using vcmap::cli_testing::Result;

/// vcmap with `args`; Result::out holds stdout and stderr together.
Result run(const std::string& args) { return vcmap::cli_testing::run_combined(VCMAP_EXE, args); }

const std::string kSmall = std::string(VCMAP_SOURCE_DIR) + "/configs/disks/small_map.yaml";

TEST(CliDisksMap, SmallMapWritesLabelledFileAndRefusesOverwrite) {
  vcmap::out::testing::TempDir dir;
  const std::string out = (dir.path() / "map.h5").string();
  Result r = run("disks --map " + kSmall + " -o " + out + " --threads 2");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("18 points, 18 converged"), std::string::npos) << r.out;
  ASSERT_TRUE(std::filesystem::exists(out));
  EXPECT_FALSE(std::filesystem::exists(out + ".partial"));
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

TEST(CliDisksMap, BadConfigNamesLineAndKey) {
  vcmap::out::testing::TempDir dir;
  const std::string cfg = (dir.path() / "bad.yaml").string();
  std::ofstream(cfg) << "robot: fig8\naxes:\n  theta: {values: [10deg]}\n  load:\n    values: [5 mN]\n"
                        "    direction: [0, 1]\n";
  const Result r = run("disks --map " + cfg + " -o " + (dir.path() / "x.h5").string());
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("bad.yaml:6: key axes.load.direction"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("expected 3 components"), std::string::npos) << r.out;
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "x.h5"));
}

TEST(CliDisksMap, MissingOutputFolderIsRefusedBeforeSolving) {
  vcmap::out::testing::TempDir dir;
  const std::string out = (dir.path() / "no_such_folder" / "x.h5").string();
  const Result r = run("disks --map " VCMAP_SOURCE_DIR "/configs/disks/small_map.yaml -o " + out);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("no_such_folder' does not exist"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("row 1/"), std::string::npos) << "nothing was solved: " << r.out;
}

}  // namespace
