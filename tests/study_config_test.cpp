// Study config loader (grids/study.hpp): axes, units, parameters, zipped axes, and every
// config error path with its file, line, key, value and expectation.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include "core/model/units.hpp"
#include "grids/engine.hpp"
#include "grids/study.hpp"
#include "grid_test_support.hpp"

namespace vcmap::grid {
namespace {

using testing::error_of;

constexpr double kDeg = std::numbers::pi / 180.0;

Study load(const std::string& text) { return load_study_yaml(text, "s.yaml"); }

TEST(StudyConfig, LinspaceLogspaceAndListsInSi) {
  const Study s = load(R"(
axes:
  - {param: tip_force, logspace: [1mN, 1N, 4]}
  - {param: feed, values: [0mm, 40mm, 80mm]}
  - {param: delta1, values: "0deg, 90deg"}
  - {param: theta1, linspace: {start: 0deg, stop: 90deg, count: 3}}
)");
  ASSERT_EQ(s.axes.size(), 4u);
  EXPECT_EQ(s.axes[0].name, "tip_force");
  ASSERT_EQ(s.axes[0].size(), 4u);
  EXPECT_DOUBLE_EQ(s.axes[0].values[0][0], 1e-3);
  EXPECT_NEAR(s.axes[0].values[0][1], 1e-2, 1e-15);
  EXPECT_NEAR(s.axes[0].values[0][2], 1e-1, 1e-15);
  EXPECT_EQ(s.axes[0].values[0][3], 1.0);  // exact end point
  EXPECT_EQ(s.axes[1].values[0], (std::vector<double>{0.0, 40e-3, 80e-3}));
  EXPECT_EQ(s.axes[2].values[0], (std::vector<double>{0.0, 90 * kDeg}));
  EXPECT_EQ(s.axes[3].values[0].front(), 0.0);
  EXPECT_DOUBLE_EQ(s.axes[3].values[0][1], 45 * kDeg);
  EXPECT_EQ(s.axes[3].values[0].back(), parse_quantity("90deg", Dimension::angle, "t"));
  EXPECT_EQ(s.row_length(), 3u);
  EXPECT_EQ(s.row_count(), 4u * 3u * 2u);
  EXPECT_EQ(s.point_count(), 72u);
  EXPECT_EQ(s.axes[0].params[0].units, "N");
  EXPECT_EQ(s.axes[3].params[0].units, "rad");
  EXPECT_EQ(s.axes[3].params[0].long_name, "bending angle of segment 1");
  EXPECT_EQ(s.axes[1].params[0].units, "m");
  // Defaults: the paper robot, configuration actuation zero, default outputs.
  EXPECT_EQ(s.robot.segments.size(), 2u);
  EXPECT_FALSE(s.rod_actuation());
  EXPECT_TRUE(s.outputs.tip);
  EXPECT_FALSE(s.outputs.discrepancy);
}

TEST(StudyConfig, WeightUnitsAndLoadDirections) {
  const Study s = load(R"(
conditions:
  tip_force: [0, 0, 10mN]
axes:
  - {param: distributed_force, values: [0g/m, 2g/m]}
  - {param: tip_force, values: [0g, 20g, 40g]}
)");
  EXPECT_NEAR(s.axes[1].values[0][1], 0.02 * 9.80665, 1e-15);
  EXPECT_NEAR(s.axes[0].values[0][1], 2e-3 * 9.80665, 1e-15);
  // The magnitude acts along the fixed load when it is non-zero, else along +y_w.
  EXPECT_EQ(s.axes[1].params[0].direction, Eigen::Vector3d::UnitZ());
  EXPECT_EQ(s.axes[0].params[0].direction, Eigen::Vector3d::UnitY());
  EXPECT_EQ(s.axes[0].params[0].units, "N m-1");
  const Study d = load(R"(
axes:
  - {param: tip_force, values: [0g, 20g], direction: [1, 1, 0]}
)");
  EXPECT_NEAR(d.axes[0].params[0].direction.x(), std::sqrt(0.5), 1e-15);
}

TEST(StudyConfig, EveryParameterFamilyResolves) {
  const std::vector<std::pair<std::string, Target>> cases = {
      {"theta2", Target::theta},          {"delta1", Target::delta},
      {"q2_3", Target::rod_displacement}, {"feed", Target::feed},
      {"base_rotation", Target::base_rotation},
      {"tip_force_x", Target::load_component},  {"tip_moment_z", Target::load_component},
      {"tip_force", Target::load_magnitude},     {"tip_force_polar", Target::load_polar},
      {"tip_force_azimuth", Target::load_azimuth},
      {"ring1_force_y", Target::load_component}, {"ring2_moment", Target::load_magnitude},
      {"distributed_force_y", Target::load_component}, {"gravity", Target::load_magnitude},
      {"distributed_moment_x", Target::load_component},
      {"length1", Target::segment_length},       {"L2", Target::segment_length},
      {"rod_total_length", Target::rod_total_length}, {"L_all2", Target::rod_total_length},
      {"rod_diameter", Target::rod_diameter},    {"rod_diameter2", Target::rod_diameter},
      {"pitch_radius", Target::pitch_radius},    {"E", Target::youngs_modulus},
      {"nu1", Target::poisson_ratio},            {"K_C", Target::stem_stiffness},
      {"stem_stiffness_rel_rod", Target::stem_stiffness_rel_rod},
      {"L_ee", Target::end_effector_length},
  };
  for (const auto& [name, target] : cases) {
    std::string values = "[0.001]";
    if (name == "nu1") values = "[0.3]";
    const std::string text = "axes:\n  - {param: " + name + ", values: " + values + "}\n" +
                             (name[0] == 'q' ? "conditions: {rods: [[0,0,0,0],[0,0,0,0]]}\n" : "");
    SCOPED_TRACE(name);
    const Study s = load(text);
    EXPECT_EQ(s.axes[0].params[0].target, target);
    EXPECT_EQ(is_design(target), s.has_design_axes());
  }
  // Canonical names replace the aliases (they name the HDF5 dimensions).
  EXPECT_EQ(load("axes: [{param: K_C, values: [1e-4]}]").axes[0].name, "stem_stiffness");
  EXPECT_EQ(load("axes: [{param: L_all, values: [0.6]}]").axes[0].name, "rod_total_length");
  EXPECT_EQ(load("axes: [{param: gravity, values: [0.1]}]").axes[0].name, "distributed_force");
  const Study q = load("axes: [{param: q1_2, values: [-1mm, 1mm]}]");
  EXPECT_TRUE(q.rod_actuation());  // q axes switch the actuation to rod space
  EXPECT_EQ(q.axes[0].params[0].segment, 0);
  EXPECT_EQ(q.axes[0].params[0].rod, 1);
}

TEST(StudyConfig, ZippedAxisAndOnePointGrid) {
  const Study s = load(R"(
axes:
  - name: bend
    zip:
      - {param: theta1, linspace: [0deg, 60deg, 4]}
      - {param: theta2, values: [0deg, 10deg, 20deg, 30deg]}
)");
  ASSERT_EQ(s.axes.size(), 1u);
  EXPECT_EQ(s.axes[0].name, "bend");
  EXPECT_TRUE(s.axes[0].zipped());
  EXPECT_EQ(s.axes[0].size(), 4u);
  EXPECT_EQ(s.point_count(), 4u);
  EXPECT_EQ(s.row_count(), 1u);
  const StudySchema layout = output_layout(s);
  EXPECT_GE(layout.index("theta2"), 0);  // the second zipped parameter is stored per point

  const Study one = load("axes: [{param: theta1, values: [30deg]}]");
  EXPECT_EQ(one.point_count(), 1u);
  EXPECT_EQ(one.row_count(), 1u);
}

TEST(StudyConfig, SolverOutputsAndConditions) {
  const Study s = load(R"(
conditions:
  theta: [0deg, 20deg]  # theta1: the axis (a fixed non-zero value would be refused)
  delta: [0deg, 90deg]
  feed: 40mm
  base_rotation: 15deg
  tip_moment: [0, 0, 1mNm]
  ring_force: [[0, 1mN, 0], [0, 0, 0]]
  distributed_force: [0, 2g/m, 0]
solver:
  integrator: euler
  steps_per_region: 40
  jacobian: fd
  tolerance: 1e-6
  max_iterations: 30
  continuation: [8]
  warm_start: false
outputs:
  shape: 11
  discrepancy: true
  cc: true
  rings: true
  rod_displacements: true
  assumption3: true
  tip_rotation: true
axes: [{param: theta1, values: [30deg]}]
)");
  EXPECT_EQ(s.solver.integrator, Integrator::euler);
  EXPECT_EQ(s.solver.steps_per_region, 40);
  EXPECT_EQ(s.solver.jacobian, JacobianMethod::forward_difference);
  EXPECT_EQ(s.solver.tolerance, 1e-6);
  EXPECT_EQ(s.cold.continuation, std::vector<int>{8});
  EXPECT_FALSE(s.cold.warm_start);
  EXPECT_EQ(*s.conditions.feed, 40e-3);
  EXPECT_DOUBLE_EQ(*s.conditions.base_rotation, 15 * kDeg);
  EXPECT_DOUBLE_EQ(s.conditions.actuation.theta[1], 20 * kDeg);
  EXPECT_EQ(s.conditions.loads.ring_force.size(), 2u);
  EXPECT_DOUBLE_EQ(s.conditions.loads.distributed_force.y(), 2e-3 * 9.80665);
  const StudySchema L = output_layout(s);
  for (const char* v : {"status", "iterations", "integrations", "residual", "tip_position",
                        "tip_rotation", "ring_position", "ring_rotation", "shape", "cc_shape",
                        "rod_displacement", "cc_tip_position", "cc_tip_rotation", "tip_discrepancy",
                        "tip_angle_discrepancy", "shape_discrepancy", "assumption3_error"}) {
    EXPECT_GE(L.index(v), 0) << v;
  }
  EXPECT_EQ(L.values_per_point(L.index("shape")), 33u);
  EXPECT_EQ(L.values_per_point(L.index("rod_displacement")), 8u);
  EXPECT_EQ(L.values_per_point(L.index("tip_rotation")), 9u);
  EXPECT_EQ(load("solver: {continuation: false}\naxes: [{param: feed, values: [0]}]").cold.continuation.size(), 0u);
}

TEST(StudyConfig, ExpectedBytesCountEveryVariable) {
  const Study s = load(R"(
outputs: {solver: true, tip: true}
axes:
  - {param: delta1, values: [0, 1, 2]}
  - {param: theta1, values: [0, 0.1]}
)");
  const StudySchema L = output_layout(s);
  // status 1 + iterations 4 + integrations 4 + residual 8 + tip 24 bytes per point.
  EXPECT_EQ(L.bytes_per_point(), 41u);
  const std::size_t expected = 6 * 41 + 8 * 5 /*axes*/ + 6 /*xyz labels*/ + 3 /*done*/;
  EXPECT_EQ(expected_output_bytes(s, L), expected);
}

TEST(StudyConfig, RelativeRobotPathAndInlineRobot) {
  const Study f = load_study_file(VCMAP_SOURCE_DIR "/tests/data/studies/robot_file.yaml");
  EXPECT_EQ(f.robot.segments.size(), 1u);
  const Study i = load(R"(
robot:
  name: inline
  rod: {diameter: 0.4mm, E: 50GPa}
  segments:
    - {length: 30mm, rod_total_length: 300mm, rods: {pitch_radius: 1mm, count: 4}}
axes: [{param: theta1, values: [10deg]}]
)");
  EXPECT_EQ(i.robot.name, "inline");
  EXPECT_EQ(i.robot.segments[0].length, 30e-3);
}

TEST(StudyConfig, EmbeddedDefaultStudyLoads) {
  const Study s = default_study();
  EXPECT_GT(s.point_count(), 1000u);
  EXPECT_LT(s.point_count(), 100000u);
  EXPECT_TRUE(s.outputs.discrepancy);
  EXPECT_GT(s.outputs.shape_samples, 0);
  EXPECT_EQ(s.config_text, default_study_yaml());
}

TEST(StudyConfig, ShippedStudiesLoad) {
  for (const char* name : {"default", "workspace", "discrepancy", "design_tradeoff", "small_workspace",
                           "small_discrepancy", "small_design"}) {
    SCOPED_TRACE(name);
    const Study s = load_study_file(std::string(VCMAP_SOURCE_DIR "/configs/studies/") + name + ".yaml");
    EXPECT_GT(s.point_count(), 0u);
  }
}

struct ErrorCase {
  const char* what;
  const char* yaml;
  std::vector<const char*> expected;  ///< substrings of the message
};

TEST(StudyConfig, EveryConfigErrorNamesFileLineKeyValueAndExpectation) {
  const std::vector<ErrorCase> cases = {
      {"empty", "", {"bad.yaml", "the study is empty"}},
      {"syntax", "axes: [\n  - {param: theta1", {"bad.yaml:", "YAML syntax error"}},
      {"unknown top key", "axis: []\n", {"bad.yaml:1:", "unknown key 'axis'", "did you mean 'axes'"}},
      {"missing axes", "name: x\n", {"missing required key 'axes'"}},
      {"axes not a list", "axes: {param: theta1}\n", {"bad.yaml:1: key axes", "expected a list"}},
      {"no axes", "axes: []\n", {"bad.yaml:1: key axes", "expected at least one axis"}},
      {"unknown param", "axes:\n  - {param: thta1, values: [0]}\n",
       {"bad.yaml:2: key axes[0].param", "unknown parameter 'thta1'", "did you mean 'theta1'"}},
      {"segment out of range", "axes:\n  - {param: theta3, values: [0]}\n",
       {"bad.yaml:2: key axes[0].param", "'theta3'", "segment 3 does not exist", "2 segment(s)"}},
      {"rod out of range", "conditions: {rods: [[0,0,0,0],[0,0,0,0]]}\naxes:\n  - {param: q1_5, values: [0]}\n",
       {"bad.yaml:3: key axes[0].param", "rod 5 of segment 1 does not exist", "4 rods"}},
      {"ring out of range", "axes:\n  - {param: ring3_force_y, values: [0]}\n",
       {"bad.yaml:2", "ring 3 does not exist"}},
      {"param not a string", "axes:\n  - {param: [a], values: [0]}\n",
       {"bad.yaml:2: key axes[0].param", "expected a string, got a list"}},
      {"no values", "axes:\n  - {param: theta1}\n",
       {"bad.yaml:2: key axes[0]", "expected one of values, linspace, logspace"}},
      {"two value kinds", "axes:\n  - {param: theta1, values: [0], linspace: [0, 1, 2]}\n",
       {"bad.yaml:2: key axes[0].linspace", "give only one of values, linspace, logspace"}},
      {"unknown axis key", "axes:\n  - {param: theta1, value: [0]}\n",
       {"bad.yaml:2", "unknown key 'value'", "did you mean 'values'"}},
      {"empty values", "axes:\n  - {param: theta1, values: []}\n", {"bad.yaml:2: key axes[0].values", "empty list"}},
      {"linspace items", "axes:\n  - {param: theta1, linspace: [0deg, 90deg]}\n",
       {"bad.yaml:2: key axes[0].linspace", "expected [start, stop, count]", "got 2 item(s)"}},
      {"linspace count zero", "axes:\n  - {param: theta1, linspace: [0deg, 90deg, 0]}\n",
       {"bad.yaml:2: key axes[0].linspace[2]", "\"0\" is out of range", "integer from 1"}},
      {"linspace count fraction", "axes:\n  - {param: theta1, linspace: [0deg, 90deg, 3.5]}\n",
       {"bad.yaml:2: key axes[0].linspace[2]", "\"3.5\" is not an integer"}},
      {"linspace map key", "axes:\n  - {param: theta1, linspace: {start: 0, end: 1, count: 3}}\n",
       {"bad.yaml:2", "unknown key 'end'"}},
      {"logspace sign", "axes:\n  - {param: tip_force, logspace: [0N, 1N, 3]}\n",
       {"bad.yaml:2: key axes[0].logspace", "[0N, 1N]", "non-zero and of the same sign"}},
      {"wrong unit", "axes:\n  - {param: theta1, values: [30mm]}\n",
       {"bad.yaml:2: key axes[0].values[0]", "\"30mm\"", "angle"}},
      {"wrong force unit", "axes:\n  - {param: tip_force_y, values: \"0, 40m\"}\n",
       {"bad.yaml:2: key axes[0].values", "40m", "force"}},
      {"negative feed", "axes:\n  - {param: feed, values: [10mm, -10mm]}\n",
       {"bad.yaml:2: key axes[0].values", "value 2 of feed = -0.01 m is invalid", "feed length >= 0"}},
      {"zero diameter", "axes:\n  - {param: rod_diameter, values: [0mm]}\n",
       {"bad.yaml:2: key axes[0].values", "rod_diameter = 0 m is invalid", "length > 0"}},
      {"nu out of range", "axes:\n  - {param: nu, linspace: [0.3, 0.6, 2]}\n",
       {"bad.yaml:2: key axes[0].linspace", "value 2 of nu = 0.6", "Poisson ratio in (-1, 0.5)"}},
      {"swept twice", "axes:\n  - {param: theta1, values: [0]}\n  - {param: theta1, values: [1]}\n",
       {"bad.yaml:3: key axes[1]", "'theta1' is swept twice (first at line 2)"}},
      {"alias swept twice", "axes:\n  - {param: K_C, values: [0]}\n  - {param: stem_stiffness, values: [1]}\n",
       {"bad.yaml:3", "'stem_stiffness' is swept twice"}},
      {"dimension twice", "axes:\n  - {param: theta1, values: [0], name: a}\n  - {param: theta2, values: [1], name: a}\n",
       {"bad.yaml:3: key axes[1]", "axis name 'a' is used twice (first at line 2)"}},
      {"reserved name", "axes:\n  - {param: theta1, values: [0], name: status}\n",
       {"bad.yaml:2: key axes[0]", "axis name 'status' is taken"}},
      {"invalid name", "axes:\n  - {param: theta1, values: [0], name: 1st}\n",
       {"bad.yaml:2: key axes[0].name", "axis name '1st' is invalid"}},
      {"zip of one", "axes:\n  - zip:\n      - {param: theta1, values: [0]}\n",
       {"bad.yaml:2: key axes[0].zip", "at least two parameters to zip, got 1"}},
      {"zip lengths", "axes:\n  - zip:\n      - {param: theta1, values: [0, 1, 2, 3]}\n      - {param: theta2, values: [0, 1, 2]}\n",
       {"bad.yaml:4: key axes[0].zip[1]", "theta2 has 3 values, expected as many as theta1 (4)"}},
      {"zip member name", "axes:\n  - zip:\n      - {param: theta1, values: [0], name: x}\n      - {param: theta2, values: [0]}\n",
       {"bad.yaml:3", "unknown key 'name'"}},
      {"theta with rods", "conditions: {rods: [[0,0,0,0],[0,0,0,0]]}\naxes:\n  - {param: theta1, values: [0]}\n",
       {"bad.yaml:3: key axes[0]", "rod displacements", "one kind of actuation"}},
      {"q axis with theta", "conditions: {theta: [0, 0]}\naxes:\n  - {param: q1_1, values: [0]}\n",
       {"bad.yaml:1: key conditions.theta", "need the fixed actuation as conditions.rods"}},
      {"dependent rods", "axes:\n  - {param: q1_1, values: [0]}\n  - {param: q1_3, values: [0]}\n",
       {"bad.yaml:2: key axes[0]", "q1_1 and q1_3", "not independent", "180 deg apart"}},
      {"component and magnitude",
       "axes:\n  - {param: tip_force_x, values: [0]}\n  - {param: tip_force, values: [0]}\n",
       {"bad.yaml:2: key axes[0]", "tip_force_x", "either components or magnitude"}},
      {"direction on component", "axes:\n  - {param: tip_force_x, values: [0], direction: [0, 1, 0]}\n",
       {"bad.yaml:2: key axes[0].direction", "applies only to a load magnitude"}},
      {"zero direction", "axes:\n  - {param: tip_force, values: [0], direction: [0, 0, 0]}\n",
       {"bad.yaml:2: key axes[0].direction", "non-zero direction"}},
      {"direction components", "axes:\n  - {param: tip_force, values: [0], direction: [0, 1]}\n",
       {"bad.yaml:2: key axes[0].direction", "expected 3 components", "got 2"}},
      {"all and one segment",
       "axes:\n  - {param: rod_diameter, values: [0.3mm]}\n  - {param: rod_diameter2, values: [0.3mm]}\n",
       {"bad.yaml:3: key axes[1]", "rod_diameter2 sets one segment's value", "every segment"}},
      {"K_C twice", "axes:\n  - {param: K_C, values: [0]}\n  - {param: stem_stiffness_rel_rod, values: [1]}\n",
       {"bad.yaml:2", "both set K_C"}},
      {"theta per segment", "conditions: {theta: [10deg]}\naxes: [{param: feed, values: [0]}]\n",
       {"bad.yaml:1: key conditions.theta", "one value per segment (2), got 1"}},
      {"vector components", "conditions: {tip_force: [0, 1N]}\naxes: [{param: feed, values: [0]}]\n",
       {"bad.yaml:1: key conditions.tip_force", "expected 3 components", "got 2"}},
      {"rods per segment", "conditions: {rods: [[0, 0, 0, 0]]}\naxes: [{param: feed, values: [0]}]\n",
       {"bad.yaml:1: key conditions.rods", "one list of rod displacements per segment (2), got 1"}},
      {"rods per rod", "conditions:\n  rods: [[0, 0, 0], [0, 0, 0, 0]]\naxes: [{param: feed, values: [0]}]\n",
       {"bad.yaml:2: key conditions.rods[0]", "segment 1 has 4 rods, got 3"}},
      {"antagonistic rods", "conditions:\n  rods: [[-1mm, -1mm, -1mm, -1mm], [0, 0, 0, 0]]\naxes: [{param: feed, values: [0]}]\n",
       {"bad.yaml:2: key conditions.rods", "not differential", "antagonistic"}},
      {"theta and rods", "conditions:\n  theta: [0, 0]\n  rods: [[0, 0, 0, 0], [0, 0, 0, 0]]\naxes: [{param: feed, values: [0]}]\n",
       {"bad.yaml:3: key conditions.rods", "either as theta/delta or as rods"}},
      {"negative fixed feed", "conditions: {feed: -1mm}\naxes: [{param: theta1, values: [0]}]\n",
       {"bad.yaml:1: key conditions.feed", "feed = -1mm is invalid"}},
      {"ring forces per ring", "conditions:\n  ring_force: [[0, 0, 0]]\naxes: [{param: feed, values: [0]}]\n",
       {"bad.yaml:2: key conditions.ring_force", "one [x, y, z] force per ring (2), got 1"}},
      {"unknown condition", "conditions: {tip_forces: [0, 0, 0]}\naxes: [{param: feed, values: [0]}]\n",
       {"bad.yaml:1", "unknown key 'tip_forces'", "did you mean 'tip_force'"}},
      {"integrator", "solver: {integrator: rk5}\naxes: [{param: feed, values: [0]}]\n",
       {"bad.yaml:1: key solver.integrator", "\"rk5\" is not a valid choice", "rk4, euler"}},
      {"steps", "solver: {steps_per_region: 0}\naxes: [{param: feed, values: [0]}]\n",
       {"bad.yaml:1: key solver.steps_per_region", "\"0\" is out of range"}},
      {"tolerance", "solver: {tolerance: 0}\naxes: [{param: feed, values: [0]}]\n",
       {"bad.yaml:1: key solver.tolerance", "tolerance = 0 is invalid", "from 1e-15 to 0.01"}},
      {"continuation", "solver: {continuation: maybe}\naxes: [{param: feed, values: [0]}]\n",
       {"bad.yaml:1: key solver.continuation", "\"maybe\" is not an integer"}},
      {"warm start", "solver: {warm_start: 2}\naxes: [{param: feed, values: [0]}]\n",
       {"bad.yaml:1: key solver.warm_start", "\"2\" is not a boolean"}},
      {"unknown solver key", "solver: {tolerence: 1e-8}\naxes: [{param: feed, values: [0]}]\n",
       {"bad.yaml:1", "unknown key 'tolerence'", "did you mean 'tolerance'"}},
      {"shape one", "outputs: {shape: 1}\naxes: [{param: feed, values: [0]}]\n",
       {"bad.yaml:1: key outputs.shape", "shape = 1 is invalid", "at least 2"}},
      {"shape text", "outputs: {shape: many}\naxes: [{param: feed, values: [0]}]\n",
       {"bad.yaml:1: key outputs.shape", "\"many\" is not an integer"}},
      {"lumped on two segments", "outputs: {lumped: true}\naxes: [{param: theta1, values: [0]}]\n",
       {"bad.yaml:1: key outputs.lumped", "one-segment robot", "2 segments", "expected false"}},
      {"lumped with a feed axis",
       "robot:\n  rod: {diameter: 0.4mm, E: 50GPa}\n  segments:\n    - {length: 30mm, rod_total_length: 300mm, rods: {pitch_radius: 1mm, count: 4}}\n"
       "outputs: {lumped: true}\naxes: [{param: feed, values: [0, 1mm]}]\n",
       {"bad.yaml:5: key outputs.lumped", "sweeps the feed", "line 6"}},
      {"unknown output", "outputs: {discrepency: true}\naxes: [{param: feed, values: [0]}]\n",
       {"bad.yaml:1", "unknown key 'discrepency'", "did you mean 'discrepancy'"}},
      {"robot file", "robot: nope.yaml\naxes: [{param: feed, values: [0]}]\n",
       {"bad.yaml:1: key robot", "robot file 'nope.yaml' not found"}},
      {"inline robot", "robot:\n  rod: {diameter: 0.4mm, E: 50GPa}\n  segments:\n    - {length: -30mm, rod_total_length: 300mm, rods: {pitch_radius: 1mm, count: 4}}\naxes: [{param: feed, values: [0]}]\n",
       {"bad.yaml:4: key robot.segments[0].length", "-30mm"}},
      {"too many points",
       "axes:\n  - {param: theta1, linspace: [0, 1, 100000]}\n  - {param: theta2, linspace: [0, 1, 100000]}\n  - {param: delta1, linspace: [0, 1, 1000]}\n",
       {"bad.yaml:1: key axes", "expected at most 2^40"}},
  };
  for (const ErrorCase& c : cases) {
    SCOPED_TRACE(c.what);
    const std::string msg = error_of(c.yaml);
    ASSERT_FALSE(msg.empty()) << "no error for: " << c.yaml;
    for (const char* e : c.expected) EXPECT_NE(msg.find(e), std::string::npos) << "missing '" << e << "' in: " << msg;
  }
}

TEST(StudyConfig, MissingStudyFileIsNamed) {
  try {
    load_study_file("no/such/study.yaml");
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no/such/study.yaml: cannot open the study file: no such file"),
              std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace vcmap::grid
