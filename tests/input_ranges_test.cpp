// Hostile numbers in configs (issue 16): every numeric study, disk-map and solver input is
// finite and inside its documented range (README "Accepted ranges of numbers"). Each bad
// value is rejected with FILE:LINE and key; each boundary value is accepted.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include "core/model/limits.hpp"
#include "core/model/units.hpp"
#include "core/solvers/fk.hpp"
#include "core/solvers/ik_types.hpp"
#include "grid_test_support.hpp"
#include "grids/study.hpp"

namespace vcmap {
namespace {

using grid::testing::error_of;

/// Expects loading `yaml` to fail with a message holding every string of `parts`.
void expect_error(const std::string& yaml, const std::vector<std::string>& parts) {
  const std::string msg = error_of(yaml);
  ASSERT_FALSE(msg.empty()) << "accepted: " << yaml;
  for (const std::string& p : parts) EXPECT_NE(msg.find(p), std::string::npos) << "missing '" << p << "' in: " << msg;
}

void expect_ok(const std::string& yaml) { EXPECT_EQ(error_of(yaml), "") << yaml; }

constexpr const char* kFeedAxis = "axes: [{param: feed, values: [0]}]\n";

// ---- units -----------------------------------------------------------------------------

TEST(InputRanges, NanometreIsALengthUnit) {
  // `vcmap ik --help` and the README give the IK position tolerance as 1nm.
  EXPECT_EQ(parse_quantity("1nm", Dimension::length, "t"), 1e-9);
  EXPECT_EQ(parse_quantity("250 nm", Dimension::length, "t"), 250e-9);
  EXPECT_EQ(parse_quantity("1000nm", Dimension::length, "t"), parse_quantity("1um", Dimension::length, "t"));
  EXPECT_THROW(parse_quantity("1nm", Dimension::angle, "t"), InputError);
}

TEST(InputRanges, EveryUnitTheDocumentationNamesParses) {
  // The suffixes of README "Robot config files and units" and of the --help texts.
  const std::vector<std::pair<Dimension, std::vector<std::string>>> documented = {
      {Dimension::length, {"m", "cm", "mm", "um", "nm", "µm"}},
      {Dimension::angle, {"rad", "mrad", "deg", "°"}},
      {Dimension::force, {"N", "mN", "uN", "kN", "kg", "g", "mg"}},
      {Dimension::moment, {"N*m", "Nm", "mNm", "N*mm", "Nmm", "N m"}},
      {Dimension::pressure, {"Pa", "kPa", "MPa", "GPa"}},
      {Dimension::bending_stiffness, {"N*m^2", "N*mm^2"}},
      {Dimension::force_per_length, {"N/m", "mN/m", "N/mm", "g/m"}},
      {Dimension::dimensionless, {"%"}},
  };
  for (const auto& [dim, units] : documented) {
    for (const std::string& u : units) {
      SCOPED_TRACE(u);
      const double v = parse_quantity("2" + u, dim, "t");
      EXPECT_TRUE(std::isfinite(v) && v > 0);
    }
  }
}

// ---- solver options --------------------------------------------------------------------

TEST(InputRanges, StepCountsAreBoundedInTheSolverOptions) {
  FkOptions f;
  IkOptions k;
  std::string err;
  f.steps_per_region = k.steps_per_region = limits::kMaxStepsPerRegion;
  EXPECT_TRUE(f.IsValid(&err)) << err;
  EXPECT_TRUE(k.IsValid(&err)) << err;
  f.steps_per_region = k.steps_per_region = limits::kMaxStepsPerRegion + 1;
  EXPECT_FALSE(f.IsValid(&err));
  EXPECT_NE(err.find("from 1 to 100000"), std::string::npos) << err;
  EXPECT_FALSE(k.IsValid(&err));
  EXPECT_NE(err.find("from 1 to 100000"), std::string::npos) << err;
}

TEST(InputRanges, StudySolverKeys) {
  expect_ok("solver: {steps_per_region: 1}\n" + std::string(kFeedAxis));
  expect_ok("solver: {steps_per_region: 100000, jacobian_steps_per_region: 100000}\n" + std::string(kFeedAxis));
  expect_error("solver: {steps_per_region: 100001}\n" + std::string(kFeedAxis),
               {"bad.yaml:1: key solver.steps_per_region", "\"100001\" is out of range", "from 1 to 100000"});
  expect_error("solver: {steps_per_region: 10000000}\n" + std::string(kFeedAxis),
               {"bad.yaml:1: key solver.steps_per_region", "10000000"});
  expect_error("solver: {jacobian_steps_per_region: 100001}\n" + std::string(kFeedAxis),
               {"bad.yaml:1: key solver.jacobian_steps_per_region", "from 0 to 100000"});
  expect_ok("solver: {tolerance: 1e-15}\n" + std::string(kFeedAxis));
  expect_ok("solver: {tolerance: 0.01}\n" + std::string(kFeedAxis));
  for (const char* bad : {"9e-16", "0.011", "0", "-1e-8"}) {
    SCOPED_TRACE(bad);
    expect_error("solver: {tolerance: " + std::string(bad) + "}\n" + kFeedAxis,
                 {"bad.yaml:1: key solver.tolerance", std::string("tolerance = ") + bad, "from 1e-15 to 0.01"});
  }
  for (const char* bad : {".nan", "nan", ".inf", "-.inf"}) {
    SCOPED_TRACE(bad);
    expect_error("solver: {tolerance: " + std::string(bad) + "}\n" + kFeedAxis,
                 {"bad.yaml:1: key solver.tolerance", "not a finite number"});
  }
  expect_ok("solver: {max_iterations: 100000}\n" + std::string(kFeedAxis));
  expect_error("solver: {max_iterations: 100001}\n" + std::string(kFeedAxis),
               {"bad.yaml:1: key solver.max_iterations", "from 1 to 100000"});
}

TEST(InputRanges, IkStudyTolerances) {
  const std::string head = "kind: ik\nik:\n  target: {position: [0, 0, 90mm]}\n";
  const std::string axes = "axes: [{param: target_x, values: [0, 1mm]}]\n";
  expect_ok(head + "  position_tolerance: 1e-15\n  rotation_tolerance: 1e-15\n" + axes);
  expect_ok(head + "  position_tolerance: 1m\n  rotation_tolerance: 3.14159\n" + axes);
  expect_ok(head + "  position_tolerance: 1nm\n" + axes);
  expect_error(head + "  position_tolerance: 0\n" + axes,
               {"bad.yaml:4: key ik.position_tolerance", "position_tolerance = 0 is invalid", "from 1e-15 to 1 m"});
  expect_error(head + "  position_tolerance: 2m\n" + axes, {"bad.yaml:4: key ik.position_tolerance", "2m"});
  expect_error(head + "  rotation_tolerance: 4rad\n" + axes,
               {"bad.yaml:4: key ik.rotation_tolerance", "from 1e-15 to pi rad"});
  expect_error(head + "  steps_per_region: 100001\n" + axes, {"bad.yaml:4: key ik.steps_per_region", "from 1 to 100000"});
}

// ---- axes --------------------------------------------------------------------------------

TEST(InputRanges, DegenerateLinspaceAndLogspace) {
  expect_error("axes:\n  - {param: theta1, linspace: [10deg, 10deg, 5]}\n",
               {"bad.yaml:2: key axes[0].linspace", "[10deg, 10deg, 5] is degenerate", "start != stop"});
  expect_error("axes:\n  - {param: tip_force, logspace: {start: 1mN, stop: 1mN, count: 3}}\n",
               {"bad.yaml:2: key axes[0].logspace", "degenerate"});
  expect_error("axes:\n  - {param: theta1, linspace: [0, 0, 2]}\n", {"bad.yaml:2", "degenerate"});
  // Boundaries: one value with start == stop, two values with start != stop.
  expect_ok("axes:\n  - {param: theta1, linspace: [10deg, 10deg, 1]}\n");
  expect_ok("axes:\n  - {param: theta1, linspace: [10deg, 11deg, 2]}\n");
}

TEST(InputRanges, AxisValueCountIsBounded) {
  const grid::Study s = grid::load_study_yaml("axes:\n  - {param: theta1, linspace: [0, 1, 1000000]}\n", "ok.yaml");
  EXPECT_EQ(s.row_length(), 1'000'000u);
  expect_error("axes:\n  - {param: theta1, linspace: [0, 1, 1000001]}\n",
               {"bad.yaml:2: key axes[0].linspace[2]", "\"1000001\" is out of range", "from 1 to 1000000"});
}

TEST(InputRanges, RepeatedAxisValues) {
  expect_error("axes:\n  - param: theta1\n    values:\n      - 10deg\n      - 20deg\n      - 10deg\n",
               {"bad.yaml:6: key axes[0].values[2]", "value 3 of theta1", "repeats value 1", "distinct"});
  expect_error("axes:\n  - {param: feed, values: [0, 1mm, 1mm]}\n", {"bad.yaml:2", "value 3 of feed = 0.001 m", "repeats value 2"});
  // A zipped member may repeat a value as long as the combinations differ ...
  expect_ok("axes:\n  - zip:\n      - {param: theta1, values: [0, 10deg, 10deg]}\n"
            "      - {param: delta1, values: [0, 0, 90deg]}\n");
  // ... and a repeated combination is refused.
  expect_error("axes:\n  - zip:\n      - {param: theta1, values: [0, 10deg, 10deg]}\n"
               "      - {param: delta1, values: [0, 90deg, 90deg]}\n",
               {"bad.yaml:2: key axes[0].zip", "zipped value 3 of (theta1, delta1)", "repeats value 2"});
  expect_error("axes:\n  - {param: theta1, values: [.nan]}\n", {"bad.yaml:2: key axes[0].values", "not a finite number"});
}

// ---- fixed conditions overridden by axes ---------------------------------------------

TEST(InputRanges, ConditionOverriddenByAnAxisIsRefusedUnlessZero) {
  expect_error("conditions:\n  delta: [90deg, 0]\naxes:\n  - {param: delta1, values: [0, 1]}\n",
               {"bad.yaml:2: key conditions.delta[0]", "sets delta1 = 1.570796327 rad", "axis delta1 (line 4)",
                "never be used", "expected 0 there"});
  expect_error("conditions: {feed: 20mm}\naxes:\n  - {param: feed, values: [0, 1mm]}\n",
               {"bad.yaml:1: key conditions.feed", "axis feed (line 3)"});
  expect_error("conditions: {tip_force: [0, 20g, 0]}\naxes:\n  - {param: tip_force_y, values: [0, 1mN]}\n",
               {"bad.yaml:1: key conditions.tip_force[1]", "tip_force_y"});
  // `theta` sweeps every segment (no segment index): any non-zero fixed theta is named;
  // this once read theta[-1] (found by UBSan in the sanitizer stage).
  expect_error("conditions:\n  theta: [0, 45deg]\naxes:\n  - {param: theta, values: [0, 10deg], name: bend}\n",
               {"bad.yaml:2: key conditions.theta[1]", "axis bend (line 4)"});
  expect_ok("conditions:\n  theta: [0, 0]\naxes:\n  - {param: theta, values: [0, 10deg], name: bend}\n");
  // The placeholders of the shipped studies: a zero for the swept entry of a list.
  expect_ok("conditions:\n  theta: [0deg, 45deg]\n  delta: [0, 90deg]\naxes:\n  - {param: theta1, values: [0, 1]}\n"
            "  - {param: delta1, values: [0, 1]}\n");
  expect_ok("conditions: {tip_force: [0, 0, 20g]}\naxes:\n  - {param: tip_force_y, values: [0, 1mN]}\n");
  // A magnitude axis takes its direction from the fixed load: not an override.
  expect_ok("conditions: {tip_force: [0, 20g, 0]}\naxes:\n  - {param: tip_force, values: [0, 1mN]}\n");
}

// ---- disk studies (kind: disks) -------------------------------------------------------

std::string disk_study_error(const std::string& yaml) {
  try {
    grid::load_study_yaml("kind: disks\n" + yaml, "map.yaml");
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(InputRanges, DiskStudyAxesAndSolverKeys) {
  const std::string ok_axes = "axes:\n  - {param: theta, values: [10deg, 20deg]}\n";
  EXPECT_EQ(disk_study_error(ok_axes), "");
  std::string e = disk_study_error("axes:\n  - {param: theta, linspace: [10deg, 10deg, 5]}\n");
  EXPECT_NE(e.find("map.yaml:3"), std::string::npos) << e;
  EXPECT_NE(e.find("degenerate"), std::string::npos) << e;
  e = disk_study_error("axes:\n  - {param: theta, values: [10deg, 20deg, 10deg]}\n");
  EXPECT_NE(e.find("map.yaml:3"), std::string::npos) << e;
  EXPECT_NE(e.find("repeats"), std::string::npos) << e;
  e = disk_study_error("axes:\n  - {param: disks, values: [2, 4, 2]}\n  - {param: theta, values: [10deg]}\n");
  EXPECT_NE(e.find("repeats value 1"), std::string::npos) << e;
  e = disk_study_error("disk_model: {max_step: 1e-7}\n" + ok_axes);
  EXPECT_NE(e.find("map.yaml:2: key disk_model.max_step"), std::string::npos) << e;
  EXPECT_NE(e.find("from 1um to 1m"), std::string::npos) << e;
  EXPECT_EQ(disk_study_error("disk_model: {max_step: 1um, tolerance: 1e-15}\n" + ok_axes), "");
  EXPECT_EQ(disk_study_error("disk_model: {max_step: 1m, tolerance: 0.01}\n" + ok_axes), "");
  e = disk_study_error("disk_model: {tolerance: 0.5}\n" + ok_axes);
  EXPECT_NE(e.find("key disk_model.tolerance"), std::string::npos) << e;
  EXPECT_NE(e.find("from 1e-15 to 0.01"), std::string::npos) << e;
}

}  // namespace
}  // namespace vcmap
