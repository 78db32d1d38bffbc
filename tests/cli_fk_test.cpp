// End-to-end checks of `vcmap fk`: JSON names scripts rely on, exit codes, and error
// messages that name the flag, the value and what was expected.
#include <gtest/gtest.h>

#include <array>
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
