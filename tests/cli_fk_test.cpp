// End-to-end checks of `vcmap fk` (and `ik --respect-limits`): JSON names scripts rely on, exit codes, and error
// messages that name the flag, the value and what was expected.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>
#include <sys/wait.h>

#include "cli_test_support.hpp"

namespace {

using vcmap::cli_testing::Result;

/// vcmap with `args`; Result::out holds stdout and stderr together.
Result run(const std::string& args) { return vcmap::cli_testing::run_combined(VCMAP_EXE, args); }

TEST(CliFk, JsonHasDocumentedKeysAndStraightTip) {
  const Result r = run("fk --theta 0,0 --delta 0,0 --feed 40mm --json");
  ASSERT_EQ(r.code, 0) << r.out;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["status"], "converged");
  for (const char* k : {"tip_position", "tip_rotation", "n0", "m0", "mu"}) {
    EXPECT_TRUE(j["vc"].contains(k)) << k;
  }
  EXPECT_TRUE(j["cc"].contains("tip_position"));
  EXPECT_TRUE(j["discrepancy"].contains("position"));
  for (const char* k : {"iterations", "integrations", "residual"}) EXPECT_TRUE(j["solver"].contains(k)) << k;
  // Straight robot: tip at l + L1 + L2 + L_ee = 40 + 43 + 25 + 10 mm.
  EXPECT_NEAR(j["vc"]["tip_position"][2].get<double>(), 0.118, 1e-12);
  EXPECT_NEAR(j["discrepancy"]["position"].get<double>(), 0.0, 1e-12);
  EXPECT_EQ(j["vc"]["tip_rotation"].size(), 3u);
}

TEST(CliFk, UnitSuffixesEqualSiValues) {
  const Result a = run("fk --theta 60deg,30deg --delta 0,90deg --tip-force 0,20g,0 --json");
  const Result b = run("fk --theta 1.0471975511965976,0.5235987755982988 --delta 0,1.5707963267948966 "
                       "--tip-force 0,0.196133,0 --json");
  ASSERT_EQ(a.code, 0) << a.out;
  ASSERT_EQ(b.code, 0) << b.out;
  const auto ja = nlohmann::json::parse(a.out), jb = nlohmann::json::parse(b.out);
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(ja["vc"]["tip_position"][k].get<double>(), jb["vc"]["tip_position"][k].get<double>(), 1e-12);
  }
  // A 20 g weight along +y: the base force balances it exactly.
  EXPECT_NEAR(ja["vc"]["n0"][1].get<double>(), 0.02 * 9.80665, 1e-12);
}

TEST(CliFk, BadInputsNameTheFlagAndExitNonZero) {
  Result r = run("fk --theta 60deg --delta 0");  // one value for two segments
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("--theta"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("one per segment"), std::string::npos) << r.out;
  r = run("fk --theta 60N,0 --delta 0,0");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("60N"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("angle"), std::string::npos) << r.out;
  r = run("fk --tip-force 1,2");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("--tip-force"), std::string::npos) << r.out;
  r = run("fk --feed -3mm");
  EXPECT_EQ(r.code, 2);
  r = run("fk --robot /nonexistent/robot.yaml");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("robot.yaml"), std::string::npos) << r.out;
  r = run("fk --rods '-1mm,-1mm,-1mm,-1mm;0,0,0,0'");  // antagonistic: not differential
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("antagonistic"), std::string::npos) << r.out;
  r = run("fk --no-such-flag");
  EXPECT_NE(r.code, 0);
}

TEST(CliFk, RobotFileIsUsed) {
  const Result r = run(std::string("fk --robot ") + VCMAP_SOURCE_DIR +
                       "/configs/examples/single_segment.yaml --theta 0 --delta 0 --json");
  ASSERT_EQ(r.code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["vc"]["mu"].size(), 1u);
}

}  // namespace

namespace {

/// The paper robot's file with `limits` appended, written under the test's temp dir.
std::string robot_with_limits(const std::string& name, const std::string& limits) {
  const std::string path = ::testing::TempDir() + name;
  std::string text = vcmap::cli_testing::slurp(VCMAP_SOURCE_DIR "/configs/paper_robot.yaml");
  text += "\nlimits: " + limits + "\n";
  FILE* f = std::fopen(path.c_str(), "w");
  std::fputs(text.c_str(), f);
  std::fclose(f);
  return path;
}

double largest_rod_displacement(const nlohmann::json& j) {
  double q = 0;
  for (const auto& seg : j["actuation"]["rod_displacements"])
    for (const auto& v : seg) q = std::max(q, std::abs(v.get<double>()));
  return q;
}

TEST(CliIk, RespectLimitsBoundsRodDisplacementAndFeed) {
  // A target the unbounded IK reaches with more than 0.3 mm on some rod and a feed over
  // 20 mm; with --respect-limits the answer stays inside the robot's box.
  const std::string robot = robot_with_limits("ik_limits.yaml", "{rod_displacement: 0.3mm, feed: [5mm, 20mm]}");
  const std::string ik = "ik --robot " + robot + " --target-position 30mm,9mm,95mm --position-only --json";
  const Result free = run(ik);
  ASSERT_EQ(free.code, 0) << free.out;
  const auto jf = nlohmann::json::parse(free.out);
  ASSERT_EQ(jf["status"], "converged");
  EXPECT_TRUE(largest_rod_displacement(jf) > 0.3e-3 || jf["feed"].get<double>() > 20e-3) << free.out;
  // The box excludes the free answer; the bounded IK ends at the closest pose inside the
  // box (exit 1: unreachable) or at another converged actuation inside it (exit 0).
  const Result bounded = run(ik + " --respect-limits");
  ASSERT_TRUE(bounded.code == 0 || bounded.code == 1) << bounded.out;
  const auto jb = nlohmann::json::parse(bounded.out.substr(0, bounded.out.rfind('}') + 1));
  EXPECT_EQ(jb["status"], bounded.code == 0 ? "converged" : "unreachable");
  EXPECT_LE(largest_rod_displacement(jb), 0.3e-3 * (1 + 1e-12)) << bounded.out;
  EXPECT_GE(jb["feed"].get<double>(), 5e-3 * (1 - 1e-12));
  EXPECT_LE(jb["feed"].get<double>(), 20e-3 * (1 + 1e-12));
}

TEST(CliIk, RespectLimitsWithoutABoundIsRefusedNamingTheFlag) {
  const std::string robot = robot_with_limits("ik_strain_only.yaml", "{rod_strain: 4%}");
  for (const std::string cmd : {"ik --target-position 10mm,0,95mm --position-only", "path --generate-paper-path p.csv"}) {
    const Result r = run(cmd + " --robot " + robot + " --respect-limits");
    EXPECT_EQ(r.code, 2) << r.out;
    EXPECT_NE(r.out.find("--respect-limits: the robot (" + robot + ") has no rod_displacement or feed limit"),
              std::string::npos)
        << r.out;
  }
  const Result r = run("ik --target-position 10mm,0,95mm --respect-limits");  // the embedded robot has none
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("the embedded paper robot"), std::string::npos) << r.out;
}

}  // namespace
