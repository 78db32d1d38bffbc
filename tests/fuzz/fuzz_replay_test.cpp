// Replays through every fuzz target (fuzz_targets.hpp) its seed corpus (the shipped
// configs and tests/data, as scripts/fuzz.sh seeds the fuzzers) and every input a fuzzer
// has found (tests/fuzz/regressions/TARGET/*): each must be accepted with the target's
// invariants intact or rejected with an InputError that names its source. Built in every
// build (no clang needed), so a fixed finding stays fixed under gcc and in CI.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "tests/fuzz/fuzz_targets.hpp"

namespace fs = std::filesystem;
using vcmap::fuzz::Target;

namespace {

std::string read_all(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

/// Files under `dir` (recursively) whose name ends with `ext` ("" = every file).
std::vector<fs::path> files(const fs::path& dir, const std::string& ext) {
  std::vector<fs::path> out;
  if (!fs::exists(dir)) return out;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (e.is_regular_file() && (ext.empty() || e.path().extension() == ext)) out.push_back(e.path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

/// Runs every file through `t`; returns the number of files run.
std::size_t replay(Target t, const std::vector<fs::path>& inputs) {
  for (const fs::path& p : inputs) {
    try {
      vcmap::fuzz::run_one(t, read_all(p));
    } catch (const std::exception& e) {
      ADD_FAILURE() << vcmap::fuzz::target_name(t) << " on " << p << ": " << e.what();
    }
  }
  return inputs.size();
}

const fs::path kSource = VCMAP_SOURCE_DIR;

}  // namespace

TEST(FuzzReplay, ShippedConfigsAndTestDataPassEveryYamlTarget) {
  std::vector<fs::path> yaml = files(kSource / "configs", ".yaml");
  const auto data = files(kSource / "tests" / "data", ".yaml");
  yaml.insert(yaml.end(), data.begin(), data.end());
  ASSERT_GE(yaml.size(), 20u) << "the seed corpus is missing";
  for (const Target t : {Target::robot_yaml, Target::study_yaml, Target::disk_map, Target::disk_scenarios})
    replay(t, yaml);
}

TEST(FuzzReplay, TargetsCsvSeeds) {
  EXPECT_GE(replay(Target::targets_csv, files(kSource / "tests" / "data" / "targets", ".csv")), 2u);
}

TEST(FuzzReplay, EveryRecordedFindingIsRejectedCleanlyOrAccepted) {
  std::size_t n = 0;
  for (const Target t : vcmap::fuzz::all_targets()) {
    n += replay(t, files(kSource / "tests" / "fuzz" / "regressions" / vcmap::fuzz::target_name(t), ""));
  }
  if (n == 0) GTEST_SKIP() << "no finding recorded in tests/fuzz/regressions yet";
}
