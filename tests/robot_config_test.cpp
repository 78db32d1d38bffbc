// Tests of the YAML reader layer and the robot config loader (core/model/config.hpp): the
// paper robot file equals paper_robot_spec() exactly, emit/parse round trips are exact,
// the examples load, and every error names file, line, key, value and what was expected.
#include "core/model/config.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

namespace vcmap {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;  // [rad/deg]
const std::string kSource = VCMAP_SOURCE_DIR;

#define EXPECT_CONTAINS(haystack, needle)                                             \
  EXPECT_NE(std::string(haystack).find(needle), std::string::npos)                   \
      << "expected to find [" << (needle) << "] in [" << (haystack) << "]"

/// Field-by-field exact comparison of two robot specs.
void ExpectSpecsEqual(const RobotSpec& a, const RobotSpec& b) {
  EXPECT_EQ(a.name, b.name);
  ASSERT_EQ(a.segments.size(), b.segments.size());
  for (std::size_t i = 0; i < a.segments.size(); ++i) {
    SCOPED_TRACE("segment " + std::to_string(i));
    const SegmentSpec& sa = a.segments[i];
    const SegmentSpec& sb = b.segments[i];
    EXPECT_EQ(sa.length, sb.length);
    EXPECT_EQ(sa.rod_total_length, sb.rod_total_length);
    EXPECT_EQ(sa.material.diameter, sb.material.diameter);
    EXPECT_EQ(sa.material.E, sb.material.E);
    EXPECT_EQ(sa.material.nu, sb.material.nu);
    ASSERT_EQ(sa.rods.size(), sb.rods.size());
    for (std::size_t j = 0; j < sa.rods.size(); ++j) {
      SCOPED_TRACE("rod " + std::to_string(j));
      EXPECT_EQ(sa.rods[j].angle, sb.rods[j].angle);
      EXPECT_EQ(sa.rods[j].pitch_radius, sb.rods[j].pitch_radius);
    }
  }
  EXPECT_EQ(a.stem.bending_stiffness, b.stem.bending_stiffness);
  EXPECT_EQ(a.stem.default_feed, b.stem.default_feed);
  EXPECT_EQ(a.end_effector_length, b.end_effector_length);
  EXPECT_EQ(a.default_base_rotation, b.default_base_rotation);
}

/// The InputError message of `f()`, or "" (and a test failure) if it does not throw.
template <typename F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  ADD_FAILURE() << "expected an InputError";
  return "";
}

std::string parse_error(const std::string& yaml, const std::string& source = "inline.yaml") {
  return error_of([&] { parse_robot_yaml(yaml, source); });
}

/// A valid robot whose text the error tests modify. Line numbers are 1-based:
///   1 name, 2 rod, 3 segments, 4 "- length", 5 rod_total_length, 6 rods.
const std::string kMinimal =
    "name: minimal\n"
    "rod: {diameter: 0.37mm, E: 50GPa}\n"
    "segments:\n"
    "  - length: 43mm\n"
    "    rod_total_length: 543mm\n"
    "    rods: {count: 4, pitch_radius: 0.85mm}\n";

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  std::ostringstream os;
  os << in.rdbuf();
  return os.str();
}

/// 1-based number of the first line of `path` containing "# ERROR"; 0 if none.
int marked_line(const std::string& path) {
  std::istringstream in(read_text(path));
  std::string line;
  for (int n = 1; std::getline(in, line); ++n) {
    if (line.find("# ERROR") != std::string::npos) return n;
  }
  return 0;
}

// ---- The paper robot --------------------------------------------------------------

TEST(RobotConfig, PaperRobotFileEqualsPaperRobotSpec) {
  const RobotSpec spec = load_robot_file(kSource + "/configs/paper_robot.yaml");
  ExpectSpecsEqual(spec, paper_robot_spec());
  // And the Table II values themselves, in SI units.
  ASSERT_EQ(spec.segments.size(), 2u);
  EXPECT_EQ(spec.segments[0].length, 43e-3);
  EXPECT_EQ(spec.segments[1].length, 25e-3);
  EXPECT_EQ(spec.segments[0].rod_total_length, 543e-3);
  EXPECT_EQ(spec.segments[1].rod_total_length, 568e-3);
  EXPECT_EQ(spec.segments[1].material.diameter, 0.37e-3);
  EXPECT_EQ(spec.segments[1].material.E, 50e9);
  EXPECT_EQ(spec.segments[1].material.nu, 0.33);
  EXPECT_EQ(spec.segments[1].rods[3].angle, 315 * kDeg);
  EXPECT_EQ(spec.segments[0].rods[2].pitch_radius, 0.85e-3);
  EXPECT_EQ(spec.end_effector_length, 10e-3);
  const RodMaterial& m = spec.segments[0].material;
  EXPECT_DOUBLE_EQ(spec.stem.bending_stiffness, 42.7 * m.E * m.inertia());
}

TEST(RobotConfig, EmbeddedPaperRobotIsTheDefault) {
  const Robot robot = load_robot("");
  ExpectSpecsEqual(robot.spec(), paper_robot_spec());
  EXPECT_TRUE(robot.rods_balanced());
  EXPECT_TRUE(robot.warnings().empty());
  EXPECT_EQ(robot.total_rods(), 8);
  // The embedded text is the file.
  ExpectSpecsEqual(parse_robot_yaml(read_text(kSource + "/configs/paper_robot.yaml"), "f"),
                   robot.spec());
}

TEST(RobotConfig, LoadRobotFromFile) {
  const Robot robot = load_robot(kSource + "/configs/paper_robot.yaml");
  ExpectSpecsEqual(robot.spec(), paper_robot_spec());
}

// ---- Emit / parse round trips -----------------------------------------------------

RobotSpec odd_spec() {
  RobotSpec s;
  s.name = "odd: \"quoted\" # not a comment\nsecond line";
  for (int i = 0; i < 3; ++i) {
    SegmentSpec seg;
    seg.length = 0.0123456789 * (i + 1);
    seg.rod_total_length = 0.5 + 0.1 / 3.0 * i;
    seg.material = {0.3e-3 + 1e-5 * i, 48.5e9 + i, 0.3 + 0.01 * i};
    for (int j = 0; j < 3 + i; ++j) {
      seg.rods.push_back({0.1 + j * 2 * std::numbers::pi / (3 + i) + 0.7 * i,
                          (1.5 + 0.9 * i) * 1e-3 + 1e-7 * j});
    }
    s.segments.push_back(seg);
  }
  s.stem = {1.0 / 3.0 * 1e-3, 0.02};
  s.end_effector_length = 1e-2 / 7.0;
  s.default_base_rotation = -std::numbers::pi / 7.0;
  return s;
}

TEST(RobotConfig, EmitParseRoundTripIsExact) {
  std::vector<RobotSpec> specs = {paper_robot_spec(), odd_spec()};
  for (const char* f : {"single_segment.yaml", "three_segment_6rod.yaml",
                        "tapered_two_segment.yaml"}) {
    specs.push_back(load_robot_file(kSource + "/configs/examples/" + f));
  }
  for (const RobotSpec& spec : specs) {
    SCOPED_TRACE(spec.name);
    const std::string text = emit_robot_yaml(spec);
    const RobotSpec back = parse_robot_yaml(text, "emitted.yaml");
    ExpectSpecsEqual(back, spec);
    EXPECT_EQ(emit_robot_yaml(back), text);  // and the text is stable
  }
}

// ---- Examples and schema features ---------------------------------------------------

TEST(RobotConfig, ExampleSingleSegment) {
  const Robot r = load_robot(kSource + "/configs/examples/single_segment.yaml");
  ASSERT_EQ(r.num_segments(), 1);
  EXPECT_EQ(r.total_rods(), 4);
  EXPECT_EQ(r.spec().segments[0].length, 50e-3);
  EXPECT_EQ(r.spec().segments[0].material.diameter, 0.4e-3);
  EXPECT_EQ(r.spec().stem.bending_stiffness, 0.0);
  EXPECT_EQ(r.spec().end_effector_length, 0.0);
  EXPECT_TRUE(r.rods_balanced());
}

TEST(RobotConfig, ExampleThreeSegmentsSixRods) {
  const Robot r = load_robot(kSource + "/configs/examples/three_segment_6rod.yaml");
  ASSERT_EQ(r.num_segments(), 3);
  EXPECT_EQ(r.total_rods(), 18);
  for (int i = 0; i < 3; ++i) {
    ASSERT_EQ(r.spec().segments[i].rods.size(), 6u);
    for (int j = 0; j < 6; ++j) {
      EXPECT_NEAR(r.spec().segments[i].rods[j].angle, (20.0 * i + 60.0 * j) * kDeg, 1e-15);
      EXPECT_EQ(r.spec().segments[i].rods[j].pitch_radius, 1.5e-3);
    }
  }
  EXPECT_TRUE(r.rods_balanced());
  EXPECT_EQ(r.spec().stem.default_feed, 20e-3);
  const RodMaterial& m = r.spec().segments[0].material;
  EXPECT_EQ(r.spec().stem.bending_stiffness, 60 * m.E * m.inertia());
}

TEST(RobotConfig, ExampleTaperedOverridesRodMaterialPerSegment) {
  const Robot r = load_robot(kSource + "/configs/examples/tapered_two_segment.yaml");
  const RobotSpec& s = r.spec();
  EXPECT_EQ(s.segments[0].material.diameter, 0.37e-3);
  EXPECT_EQ(s.segments[1].material.diameter, 0.3e-3);  // override
  EXPECT_EQ(s.segments[1].material.E, 50e9);           // from the default
  EXPECT_EQ(s.segments[1].material.nu, 0.33);
  EXPECT_EQ(s.stem.bending_stiffness, 2e-3);  // "2000 N*mm^2"
  EXPECT_EQ(s.default_base_rotation, 30 * kDeg);
  EXPECT_EQ(s.segments[1].rods[2].angle, 300 * kDeg);
  EXPECT_EQ(s.segments[1].rods[2].pitch_radius, 0.9e-3);
}

TEST(RobotConfig, RodShorthandsAgree) {
  const auto with_rods = [](const std::string& rods) {
    std::string y = kMinimal;
    y.replace(y.find("    rods:"), std::string::npos, "    rods: " + rods + "\n");
    return parse_robot_yaml(y, "shorthand.yaml").segments[0].rods;
  };
  const auto even = with_rods("{count: 4, pitch_radius: 0.85mm, start_angle: 45deg}");
  const auto listed = with_rods("{pitch_radius: 0.85mm, angles: [45deg, 135deg, 225deg, 315deg]}");
  const auto text = with_rods("{pitch_radius: 0.85mm, angles: \"45deg, 135deg, 225deg, 315deg\"}");
  const auto full = with_rods(
      "[{angle: 45deg, pitch_radius: 0.85mm}, {angle: 135deg, pitch_radius: 0.85mm}, "
      "{angle: 225deg, pitch_radius: 0.85mm}, {angle: 315deg, pitch_radius: 0.85mm}]");
  ASSERT_EQ(even.size(), 4u);
  ASSERT_EQ(listed.size(), 4u);
  ASSERT_EQ(text.size(), 4u);
  ASSERT_EQ(full.size(), 4u);
  for (int j = 0; j < 4; ++j) {
    EXPECT_NEAR(even[j].angle, listed[j].angle, 1e-15);
    EXPECT_EQ(text[j].angle, listed[j].angle);
    EXPECT_EQ(full[j].angle, listed[j].angle);
    EXPECT_EQ(full[j].pitch_radius, 0.85e-3);
  }
}

TEST(RobotConfig, DefaultsForOptionalKeys) {
  const RobotSpec s = parse_robot_yaml(kMinimal, "m.yaml");
  EXPECT_EQ(s.segments[0].material.nu, 0.33);
  EXPECT_EQ(s.stem.bending_stiffness, 0.0);
  EXPECT_EQ(s.stem.default_feed, 0.0);
  EXPECT_EQ(s.end_effector_length, 0.0);
  EXPECT_EQ(s.default_base_rotation, 0.0);
  std::string unnamed = kMinimal;
  unnamed.erase(0, unnamed.find('\n') + 1);
  EXPECT_EQ(parse_robot_yaml(unnamed, "m.yaml").name, "robot");
}

TEST(RobotConfig, PlainNumbersAreSI) {
  const RobotSpec s = parse_robot_yaml(
      "rod: {diameter: 0.00037, E: 5e10}\n"
      "segments:\n"
      "  - {length: 0.043, rod_total_length: 0.543,\n"
      "     rods: {count: 4, pitch_radius: 0.00085, start_angle: 0.5}}\n"
      "end_effector_length: 0.01\n",
      "si.yaml");
  EXPECT_EQ(s.segments[0].length, 0.043);
  EXPECT_EQ(s.segments[0].material.E, 5e10);
  EXPECT_EQ(s.segments[0].rods[0].angle, 0.5);
  EXPECT_EQ(s.end_effector_length, 0.01);
}

TEST(RobotConfig, RobotNestedInAnotherDocument) {
  const YamlDoc doc = YamlDoc::from_string(
      "study: demo\n"
      "robot:\n"
      "  rod: {diameter: 0.37mm, E: 50GPa}\n"
      "  segments:\n"
      "    - length: -43mm\n"
      "      rod_total_length: 543mm\n"
      "      rods: {count: 4, pitch_radius: 0.85mm}\n",
      "study.yaml");
  const std::string msg = error_of([&] { parse_robot_node(doc.root().at("robot")); });
  EXPECT_CONTAINS(msg, "study.yaml:5: key robot.segments[0].length");
  EXPECT_CONTAINS(msg, "-43mm");
}

// ---- Error files: one per error class -------------------------------------------------

struct BadCase {
  const char* file;
  std::vector<std::string> expected;  ///< substrings besides FILE:LINE
};

TEST(RobotConfig, BadRobotFilesNameFileLineKeyValueAndExpectation) {
  const std::vector<BadCase> cases = {
      {"negative_length.yaml",
       {"key segments[1].length", "-0.025", "\"-25mm\"", "expected a finite positive number"}},
      {"too_few_rods.yaml", {"key segments[0].rods", "2 rod(s)", "expected at least 3"}},
      {"coincident_rods.yaml",
       {"key segments[1].rods[1]", "segments[0].rods[1]", "overlap", "0 mm apart",
        "expected at least one rod diameter"}},
      {"nan_value.yaml", {"key rod.E", "\".nan\" is not a finite number", "expected a number in Pa"}},
      {"unknown_key.yaml",
       {"key segments[0].lenght", "unknown key 'lenght'", "expected one of length,",
        "did you mean 'length'"}},
      {"wrong_type.yaml", {"key segments[0].length", "expected a length", "got a map"}},
      {"wrong_unit.yaml",
       {"key segments[0].rod_total_length", "\"5N\" is not a length", "expected a number in m"}},
      {"syntax_error.yaml", {"YAML syntax error", "column"}},
      {"missing_key.yaml",
       {"key segments[0].rod_total_length", "missing required key 'rod_total_length'"}},
      {"duplicate_key.yaml", {"key segments[0].length", "duplicate key 'length'", "line 6"}},
      {"short_rod_total_length.yaml",
       {"key segments[1].rod_total_length", "0.06", "\"60mm\"", "expected at least the arc length"}},
  };
  for (const BadCase& c : cases) {
    SCOPED_TRACE(c.file);
    const std::string path = kSource + "/tests/data/bad_robots/" + c.file;
    const int line = marked_line(path);
    ASSERT_GT(line, 0) << "no '# ERROR' marker in " << path;
    const std::string msg = error_of([&] { load_robot_file(path); });
    EXPECT_EQ(msg.rfind(path + ":" + std::to_string(line) + ": ", 0), 0u)
        << "message should start with FILE:LINE: " << msg;
    for (const std::string& s : c.expected) EXPECT_CONTAINS(msg, s);
    // load_robot (the CLI entry point) reports the same.
    EXPECT_EQ(error_of([&] { load_robot(path); }), msg);
  }
}

TEST(RobotConfig, MissingFile) {
  const std::string path = kSource + "/tests/data/bad_robots/does_not_exist.yaml";
  const std::string msg = error_of([&] { load_robot(path); });
  EXPECT_CONTAINS(msg, path + ": cannot open the file: no such file");
  EXPECT_CONTAINS(error_of([&] { load_robot_file(kSource + "/tests/data/bad_robots"); }),
                  "it is a directory");
}

// ---- Error messages of inline texts ---------------------------------------------------

TEST(RobotConfig, ErrorsInSchemaStructure) {
  EXPECT_CONTAINS(parse_error(""), "inline.yaml:1: the robot config is empty");
  EXPECT_CONTAINS(parse_error("- a\n- b\n"), "inline.yaml:1: expected a map (key: value pairs), got a list");
  EXPECT_CONTAINS(parse_error(kMinimal + "end_efector_length: 1mm\n"),
                  "inline.yaml:7: key end_efector_length: unknown key 'end_efector_length'");
  EXPECT_CONTAINS(parse_error(kMinimal + "end_efector_length: 1mm\n"),
                  "did you mean 'end_effector_length'");
  EXPECT_CONTAINS(parse_error("name: x\nrod: {diameter: 1mm, E: 1GPa}\n"),
                  "inline.yaml:1: key segments: missing required key 'segments' at the top level");
  EXPECT_CONTAINS(parse_error("rod: {diameter: 1mm, E: 1GPa}\nsegments: []\n"),
                  "inline.yaml:2: key segments: expected at least one segment");
  EXPECT_CONTAINS(parse_error("rod: {diameter: 1mm, E: 1GPa}\nsegments: 3\n"),
                  "inline.yaml:2: key segments: expected a list, got a scalar (\"3\")");
  EXPECT_CONTAINS(parse_error("rod: {diameter: 1mm, E: 1GPa}\nsegments: [5mm]\n"),
                  "key segments[0]: expected a map");
}

TEST(RobotConfig, ErrorsInRods) {
  const auto with_rods = [](const std::string& rods) {
    std::string y = kMinimal;
    y.replace(y.find("    rods:"), std::string::npos, "    rods: " + rods + "\n");
    return parse_error(y);
  };
  std::string msg = with_rods("{count: 2, pitch_radius: 0.85mm}");
  EXPECT_CONTAINS(msg, "inline.yaml:6: key segments[0].rods: 2 rod(s) given, expected at least 3");
  msg = with_rods("{count: -1, pitch_radius: 0.85mm}");
  EXPECT_CONTAINS(msg, "inline.yaml:6: key segments[0].rods.count: \"-1\" is out of range");
  msg = with_rods("{count: 4.5, pitch_radius: 0.85mm}");
  EXPECT_CONTAINS(msg, "\"4.5\" is not an integer");
  msg = with_rods("{count: 4, angles: [0deg, 90deg, 180deg, 270deg], pitch_radius: 1mm}");
  EXPECT_CONTAINS(msg, "key segments[0].rods.angles: give only one of count, angles");
  msg = with_rods("{pitch_radius: 1mm}");
  EXPECT_CONTAINS(msg, "key segments[0].rods: missing key: expected one of count, angles");
  msg = with_rods("{angles: [0deg, 90deg, 180deg], pitch_radius: 1mm, start_angle: 5deg}");
  EXPECT_CONTAINS(msg, "key segments[0].rods.start_angle: start_angle applies only with count");
  msg = with_rods("{count: 4}");
  EXPECT_CONTAINS(msg, "missing required key 'pitch_radius'");
  msg = with_rods("four");
  EXPECT_CONTAINS(msg, "inline.yaml:6: key segments[0].rods: expected a list of rods");
  msg = with_rods("[{angle: 0deg, pitch_radius: 1mm}, {angle: 120deg}, {angle: 240deg, pitch_radius: 1mm}]");
  EXPECT_CONTAINS(msg, "key segments[0].rods[1].pitch_radius: missing required key 'pitch_radius'");
  msg = with_rods("[{angle: 0deg, pitch_radius: 1mm}, {angle: 120mm, pitch_radius: 1mm}, {angle: 240deg, pitch_radius: 1mm}]");
  EXPECT_CONTAINS(msg, "inline.yaml:6: key segments[0].rods[1].angle: \"120mm\" is not an angle");
  msg = with_rods("{pitch_radius: 0.85mm, angles: [0deg, 90deg, 1e-9deg, 270deg]}");
  EXPECT_CONTAINS(msg, "key segments[0].rods.angles[2]: segments[0].rods[2] and segments[0].rods[0] overlap");
  msg = with_rods("{pitch_radius: 0.85mm, angles: \"30, 90deg, 180deg\"}");
  EXPECT_CONTAINS(msg, "mixes items with and without a unit");
  msg = with_rods("{pitch_radius: -0.85mm, count: 4}");
  EXPECT_CONTAINS(msg, "inline.yaml:6: key segments[0].rods.pitch_radius: segments[0].rods[0].pitch_radius = -0.00085 is invalid");
  EXPECT_CONTAINS(msg, "\"-0.85mm\"");
}

TEST(RobotConfig, ErrorsInMaterialAndStem) {
  // No diameter anywhere.
  std::string y = kMinimal;
  y.replace(y.find("diameter: 0.37mm, "), 18, "");
  EXPECT_CONTAINS(parse_error(y), "inline.yaml:4: key segments[0]: no rod diameter given");
  // A bad default diameter is reported at its own line, naming the segment that uses it.
  y = kMinimal;
  y.replace(y.find("0.37mm"), 6, "-0.37mm");
  std::string msg = parse_error(y);
  EXPECT_CONTAINS(msg, "inline.yaml:2: key rod.diameter: segments[0].rod.diameter = -0.00037 is invalid");
  // nu out of range, in a per-segment override.
  y = kMinimal + "    rod: {nu: 0.7}\n";
  msg = parse_error(y);
  EXPECT_CONTAINS(msg, "inline.yaml:7: key segments[0].rod.nu = 0.7 is invalid: expected a Poisson ratio");
  EXPECT_CONTAINS(parse_error(kMinimal + "    rod: {d: 1mm}\n"),
                  "inline.yaml:7: key segments[0].rod.d: unknown key 'd': expected one of diameter, E, nu");
  // Stem.
  msg = parse_error(kMinimal + "stem: {bending_stiffness: 1N*m^2, bending_stiffness_rel_rod: 4}\n");
  EXPECT_CONTAINS(msg, "inline.yaml:7: key stem.bending_stiffness_rel_rod: give only one of");
  msg = parse_error(kMinimal + "stem:\n  bending_stiffness_rel_rod: -4\n");
  EXPECT_CONTAINS(msg, "inline.yaml:8: key stem.bending_stiffness_rel_rod: stem.bending_stiffness = ");
  EXPECT_CONTAINS(msg, "is invalid: expected a finite number >= 0");
  msg = parse_error(kMinimal + "stem:\n  feed: -1cm\n");
  EXPECT_CONTAINS(msg, "inline.yaml:8: key stem.feed = -0.01 is invalid");
  msg = parse_error(kMinimal + "stem:\n  bending_stiffness: 5N\n");
  EXPECT_CONTAINS(msg, "inline.yaml:8: key stem.bending_stiffness: \"5N\" is not a bending stiffness");
  msg = parse_error(kMinimal + "end_effector_length: -1mm\n");
  EXPECT_CONTAINS(msg, "inline.yaml:7: key end_effector_length = -0.001 is invalid");
  msg = parse_error(kMinimal + "base_rotation: .inf\n");
  EXPECT_CONTAINS(msg, "inline.yaml:7: key base_rotation: \".inf\" is not a finite number");
  // An optional key written without a value is a mistake, not "use the default".
  msg = parse_error(kMinimal + "base_rotation:\n");
  EXPECT_CONTAINS(msg, "inline.yaml:7: key base_rotation: no value given: expected an angle");
  msg = parse_error(kMinimal + "stem: ~\n");
  EXPECT_CONTAINS(msg, "inline.yaml:7: key stem: expected a map (key: value pairs), got no value");
}

TEST(RobotConfig, NullRequiredValue) {
  std::string y = kMinimal;
  y.replace(y.find("43mm"), 4, "");
  EXPECT_CONTAINS(parse_error(y), "inline.yaml:4: key segments[0].length: no value given: expected a length");
}

// ---- The reader layer on its own --------------------------------------------------

TEST(RobotConfig, YamlNodeAccessors) {
  const YamlDoc doc = YamlDoc::from_string(
      "count: 12\n"
      "flag: yes\n"
      "mode: forward\n"
      "angles: [10deg, 20deg]\n"
      "text_angles: 10deg, 20deg\n"
      "nested:\n"
      "  deep: {x: 3mm}\n",
      "t.yaml");
  const YamlNode root = doc.root();
  EXPECT_EQ(root.line(), 1);
  EXPECT_EQ(root.location(), "t.yaml:1");
  EXPECT_EQ(root.integer("count"), 12);
  EXPECT_EQ(root.integer_or("missing", 7), 7);
  EXPECT_TRUE(root.boolean_or("flag", false));
  EXPECT_EQ(root.string("mode"), "forward");
  EXPECT_EQ(root.string_or("absent", "dflt"), "dflt");
  EXPECT_EQ(root.at("mode").as_choice({"forward", "inverse"}), "forward");
  EXPECT_EQ(root.at("angles").as_quantity_list(Dimension::angle),
            (std::vector<double>{10 * kDeg, 20 * kDeg}));
  EXPECT_EQ(root.at("text_angles").as_quantity_list(Dimension::angle),
            (std::vector<double>{10 * kDeg, 20 * kDeg}));
  const YamlNode x = root.at("nested").at("deep").at("x");
  EXPECT_EQ(x.path(), "nested.deep.x");
  EXPECT_EQ(x.line(), 7);
  EXPECT_EQ(x.location(), "t.yaml:7: key nested.deep.x");
  EXPECT_EQ(x.as_quantity(Dimension::length), 3e-3);
  EXPECT_EQ(root.at("angles").item(1).path(), "angles[1]");
  EXPECT_EQ(root.at("angles").size(), 2u);
  EXPECT_EQ(root.keys(), (std::vector<std::string>{"count", "flag", "mode", "angles",
                                                    "text_angles", "nested"}));
  EXPECT_EQ(root.quantity_or("nope", Dimension::length, 1.5), 1.5);
  EXPECT_FALSE(root.optional_quantity("nope", Dimension::length).has_value());
  EXPECT_TRUE(root.has("nested"));
  EXPECT_FALSE(root.has("nope"));
  EXPECT_FALSE(root.find("nope").has_value());
}

TEST(RobotConfig, YamlNodeErrors) {
  const YamlDoc doc = YamlDoc::from_string(
      "count: 12.5\n"
      "flag: maybe\n"
      "mode: forwrd\n"
      "big: 99999999999\n"
      "list: [1, 2]\n",
      "t.yaml");
  const YamlNode root = doc.root();
  EXPECT_CONTAINS(error_of([&] { root.integer("count"); }),
                  "t.yaml:1: key count: \"12.5\" is not an integer");
  EXPECT_CONTAINS(error_of([&] { root.integer("big"); }), "t.yaml:4: key big: \"99999999999\" is out of range");
  EXPECT_CONTAINS(error_of([&] { root.integer("count", 1, 10); }), "an integer from 1 to 10");
  EXPECT_CONTAINS(error_of([&] { root.boolean_or("flag", true); }),
                  "t.yaml:2: key flag: \"maybe\" is not a boolean");
  const std::string choice = error_of([&] { root.at("mode").as_choice({"forward", "inverse"}); });
  EXPECT_CONTAINS(choice, "t.yaml:3: key mode: \"forwrd\" is not a valid choice");
  EXPECT_CONTAINS(choice, "did you mean 'forward'");
  EXPECT_CONTAINS(error_of([&] { root.string("list"); }), "t.yaml:5: key list: expected a string, got a list");
  EXPECT_CONTAINS(error_of([&] { root.at("list").item(5); }), "the list has only 2 item(s)");
  EXPECT_CONTAINS(error_of([&] { root.at("list").at("x"); }), "expected a map");
  EXPECT_CONTAINS(error_of([&] { root.check_keys({"count", "flag"}); }),
                  "t.yaml:3: key mode: unknown key 'mode': expected one of count, flag");
  EXPECT_CONTAINS(error_of([&] { root.at("list").fail("custom problem"); }),
                  "t.yaml:5: key list: custom problem");
}

TEST(RobotConfig, SyntaxErrorNamesLineAndColumn) {
  const std::string msg =
      error_of([] { YamlDoc::from_string("a: 1\nb: [1, 2\nc: 3\n", "s.yaml"); });
  EXPECT_CONTAINS(msg, "s.yaml:");
  EXPECT_CONTAINS(msg, "YAML syntax error at column");
  EXPECT_CONTAINS(error_of([] { YamlDoc::from_string("a: 1\n\tb: 2\n", "tab.yaml"); }),
                  "tab.yaml:2: YAML syntax error");
}

TEST(RobotConfig, ClosestMatch) {
  const std::vector<std::string> keys = {"length", "rod_total_length", "rods", "rod"};
  EXPECT_EQ(closest_match("lenght", keys), "length");
  EXPECT_EQ(closest_match("Length", keys), "length");
  EXPECT_EQ(closest_match("rod_total_lenth", keys), "rod_total_length");
  EXPECT_EQ(closest_match("rodz", keys), "rods");
  EXPECT_FALSE(closest_match("completely_else", keys).has_value());
}

}  // namespace
}  // namespace vcmap
