// Scenario files of `vcmap disks --scenarios` (core/paper/disk_scenarios.hpp): the shipped
// Fig. 8 file is the built-in --fig8 set, value for value; every malformed file is refused
// with an InputError naming FILE:LINE and the key (and, from the CLI, exit code 2), never
// a yaml-cpp exception or a crash.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "cli_test_support.hpp"
#include "core/model/config.hpp"
#include "core/paper/disk_scenarios.hpp"
#include "core/paper/fig8.hpp"

namespace {

using namespace vcmap;

const std::string kSource = VCMAP_SOURCE_DIR;

/// The message of the InputError `text` raises ("" if it parses).
std::string refusal(const std::string& text) {
  try {
    parse_disk_scenarios_yaml(text, kSource + "/configs/disks/t.yaml");
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(DiskScenarios, ShippedFig8FileIsTheBuiltInSet) {
  const DiskScenarioFile f = load_disk_scenarios(kSource + "/configs/disks/fig8.yaml");
  const std::vector<DiskScenario> built_in = fig8_scenarios();
  ASSERT_EQ(f.cases.size(), built_in.size());
  EXPECT_EQ(emit_robot_yaml(f.robot), emit_robot_yaml(fig8_robot_spec()));
  for (std::size_t i = 0; i < built_in.size(); ++i) {
    const DiskCase& c = f.cases[i];
    const DiskScenario& b = built_in[i];
    EXPECT_EQ(c.name, b.name);
    EXPECT_EQ(c.disks, std::vector<int>{b.disks});
    EXPECT_EQ(c.conditions.actuation.theta, b.conditions.actuation.theta) << c.name;
    EXPECT_EQ(c.conditions.actuation.delta, b.conditions.actuation.delta) << c.name;
    EXPECT_EQ(c.conditions.loads.tip_force, b.conditions.loads.tip_force) << c.name;
    EXPECT_EQ(c.conditions.loads.tip_moment, b.conditions.loads.tip_moment) << c.name;
  }
}

TEST(DiskScenarios, DiskCountsAsNumberListOrString) {
  const std::string robot = "robot: ../paper_robot.yaml\n";  // two segments
  for (const std::string disks : {"10", "[10, 10]", "\"10\"", "\"10, 10\""}) {
    const DiskScenarioFile f =
        parse_disk_scenarios_yaml(robot + "scenarios:\n  - {disks: " + disks + "}\n", kSource + "/configs/disks/t.yaml");
    ASSERT_EQ(f.cases.size(), 1u);
    EXPECT_EQ(f.cases[0].disks, (std::vector<int>{10, 10})) << disks;
    EXPECT_EQ(f.cases[0].name, "scenario1");
  }
  EXPECT_EQ(parse_disk_counts(" 4 , 7", 2, "--disks"), (std::vector<int>{4, 7}));
}

TEST(DiskScenarios, BadFilesNameLineKeyAndValue) {
  struct Case {
    std::string text;
    std::vector<std::string> parts;
  };
  const std::string f = kSource + "/configs/disks/t.yaml";
  const std::vector<Case> cases = {
      {"scenarios:\n  - {disks: 10, thetaa: 1deg}\n", {f + ":2", "thetaa", "did you mean 'theta'"}},
      {"scenarios:\n  - {name: x}\n", {f + ":2", "disks"}},
      {"scenarios:\n  - {disks: 0}\n", {f + ":2", "disks", "\"0\"", "from 1 to 1000"}},
      {"scenarios:\n  - {disks: [3, 4]}\n", {f + ":2", "2 disk counts for 1 segments"}},
      {"scenarios:\n  - {disks: 10,\n     theta: [1deg, 2deg]}\n", {f + ":3", "theta", "one per segment (1)"}},
      {"scenarios:\n  - disks: 10\n    tip_force: 1mN,2mN\n", {f + ":3", "tip_force", "expected three"}},
      {"scenarios:\n  - disks: 10\n    theta: nan\n", {f + ":3", "theta", "nan"}},
      {"scenarios:\n  - disks: 10\n    theta: {a: 1}\n", {f + ":3", "theta"}},
      {"scenarios: []\n", {f + ":1", "at least one scenario"}},
      {"scenarios: 3\n", {f + ":1", "scenarios", "list"}},
      {"robots: x.yaml\nscenarios: []\n", {f + ":1", "robots"}},
      {"robot: no_such_robot.yaml\nscenarios:\n  - {disks: 1}\n", {"no_such_robot.yaml", "no such file"}},
      {"scenarios:\n  - [1, 2]\n", {f + ":2", "map"}},
      {"scenarios:\n  - {disks: 10\n", {f, "YAML syntax error"}},
  };
  for (const Case& c : cases) {
    const std::string m = refusal(c.text);
    ASSERT_FALSE(m.empty()) << "accepted:\n" << c.text;
    for (const std::string& part : c.parts) EXPECT_NE(m.find(part), std::string::npos) << part << " not in: " << m;
  }
}

TEST(DiskScenarios, CliRefusesABadFileWithExitTwo) {
  const vcmap::cli_testing::Result r =
      vcmap::cli_testing::run_combined(VCMAP_EXE, "disks --scenarios " + kSource + "/configs/disks/small_map.yaml");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("small_map.yaml:"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("terminate"), std::string::npos) << r.out;
}

}  // namespace
