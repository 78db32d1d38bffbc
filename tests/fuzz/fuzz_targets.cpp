#include "tests/fuzz/fuzz_targets.hpp"

#include <cmath>
#include <sstream>

#include "core/model/config.hpp"
#include "core/model/targets_csv.hpp"
#include "core/model/units.hpp"
#include "core/paper/disk_scenarios.hpp"
#include "grids/study.hpp"

namespace vcmap::fuzz {

namespace {

// Relative robot paths of a study resolve against configs/studies (so that the seeds'
// `robot: ../paper_robot.yaml` loads); a disk study against configs/disks.
const std::string kStudyBase = std::string(VCMAP_SOURCE_DIR) + "/configs/studies";
const std::string kMapBase = std::string(VCMAP_SOURCE_DIR) + "/configs/disks";
const std::string kMapSource = kMapBase + "/fuzz_map.yaml";
const std::string kScenarioSource = kMapBase + "/fuzz_scenarios.yaml";

void check(bool ok, const std::string& what) {
  if (!ok) throw Finding(what);
}

/// An InputError must name the place: the input's source name, or (for a robot file a
/// study or map refers to) that file's absolute path.
void check_message(const InputError& e, const std::string& source) {
  const std::string m = e.what();
  check(m.rfind(source, 0) == 0 || (!m.empty() && m[0] == '/'),
        "InputError not naming the source \"" + source + "\": " + m);
}

void check_finite(const std::vector<double>& v, const std::string& what) {
  for (const double x : v) check(std::isfinite(x), what + " holds a non-finite value");
}

void robot_yaml(const std::string& text) {
  const std::string source = "fuzz_robot.yaml";
  RobotSpec spec;
  try {
    spec = parse_robot_yaml(text, source);
  } catch (const InputError& e) {
    check_message(e, source);
    return;
  }
  // Documented round trip (config.hpp): the emitted YAML parses back to the same spec,
  // which must validate again; equal emissions mean bit-equal values (format_exact).
  const std::string emitted = emit_robot_yaml(spec);
  RobotSpec again;
  try {
    again = parse_robot_yaml(emitted, "emitted.yaml");
  } catch (const InputError& e) {
    throw Finding(std::string("an accepted robot does not parse back from its emission: ") + e.what() +
                  "\n--- emitted:\n" + emitted);
  }
  check(emit_robot_yaml(again) == emitted, "emit(parse(emit(spec))) != emit(spec):\n" + emitted);
}

void study_yaml(const std::string& text) {
  const std::string source = "fuzz_study.yaml";
  grid::Study s;
  try {
    s = grid::load_study_yaml(text, source, kStudyBase);
  } catch (const InputError& e) {
    check_message(e, source);
    return;
  }
  check(!s.axes.empty(), "a study without axes was accepted");
  std::size_t points = 1;
  for (const grid::GridAxis& a : s.axes) {
    check(a.size() >= 1, "axis " + a.name + " is empty");
    check(a.values.size() == a.params.size(), "axis " + a.name + ": values per parameter");
    for (const auto& v : a.values) {
      check(v.size() == a.size(), "axis " + a.name + ": zipped parameters of unequal size");
      check_finite(v, "axis " + a.name);
    }
    points *= a.size();
  }
  check(s.point_count() == points, "point_count() != product of the axis sizes");
}

void disk_map(const std::string& input) {
  // The assumption map is a study of kind disks (`vcmap disks --map`); an input without a
  // kind is read as one, so that the fuzzer explores the disk-specific keys.
  const std::string text = input.find("kind:") == std::string::npos ? "kind: disks\n" + input : input;
  grid::Study s;
  try {
    s = grid::load_study_yaml(text, kMapSource, kMapBase);
  } catch (const InputError& e) {
    check_message(e, kMapSource);
    return;
  }
  check(s.point_count() >= 1, "a study without points was accepted");
  for (const grid::GridAxis& a : s.axes)
    for (const auto& v : a.values) check_finite(v, "axis " + a.name);
  if (s.kind != grid::StudyKind::disks) return;
  check(s.disk.disks.size() == s.robot.segments.size(), "disks per segment");
  for (const int d : s.disk.disks) check(d >= 1, "a disk count below 1");
  std::string err;
  check(s.disk.options.IsValid(&err), "accepted disk options are invalid: " + err);
}

void disk_scenarios(const std::string& text) {
  DiskScenarioFile f;
  try {
    f = parse_disk_scenarios_yaml(text, kScenarioSource);
  } catch (const InputError& e) {
    check_message(e, kScenarioSource);
    return;
  }
  check(!f.cases.empty(), "a scenario file without scenarios was accepted");
  const std::size_t n = f.robot.segments.size();
  for (const DiskCase& c : f.cases) {
    check(c.disks.size() == n, "disk counts per segment");
    for (const int d : c.disks) check(d >= 1 && d <= 1000, "a disk count outside 1..1000");
    const Actuation& a = c.conditions.actuation;
    check(a.theta.size() == n && a.delta.size() == n, "theta/delta per segment");
    check_finite(a.theta, "theta");
    check_finite(a.delta, "delta");
    check(c.conditions.loads.tip_force.allFinite() && c.conditions.loads.tip_moment.allFinite(),
          "a non-finite tip load");
  }
}

void targets_csv(const std::string& text) {
  const std::string source = "fuzz_targets.csv";
  std::istringstream in(text);
  bool rot = false;
  std::vector<Pose> targets;
  try {
    targets = parse_targets_csv(in, source, &rot);
  } catch (const InputError& e) {
    check_message(e, source);
    return;
  }
  check(!targets.empty(), "no targets, yet accepted");
  for (const Pose& p : targets) {
    check(p.p.allFinite(), "a non-finite target position");
    double dev;
    check(is_rotation(p.R, &dev), "a target orientation that is not a rotation");
  }
}

constexpr Dimension kDimensions[] = {
    Dimension::length,   Dimension::angle,    Dimension::force,
    Dimension::moment,   Dimension::mass,     Dimension::pressure,
    Dimension::bending_stiffness, Dimension::force_per_length, Dimension::moment_per_length,
    Dimension::dimensionless};

void units(const std::string& text) {
  const std::string where = "--fuzz";
  for (const Dimension dim : kDimensions) {
    try {
      const double v = parse_quantity(text, dim, where);
      check(std::isfinite(v), "parse_quantity accepted a non-finite value");
      // format_exact: the shortest text that parses back exactly (units.hpp).
      const double back = parse_quantity(format_exact(v), dim, where);
      check(back == v && std::signbit(back) == std::signbit(v),
            "format_exact(" + format_exact(v) + ") does not parse back exactly");
    } catch (const InputError& e) {
      check_message(e, where);
    }
    try {
      check_finite(parse_quantity_list(text, dim, where), "parse_quantity_list");
    } catch (const InputError& e) {
      check_message(e, where);
    }
  }
}

}  // namespace

const std::vector<Target>& all_targets() {
  static const std::vector<Target> all = {Target::robot_yaml, Target::study_yaml, Target::disk_map,
                                          Target::targets_csv, Target::units, Target::disk_scenarios};
  return all;
}

std::string target_name(Target t) {
  switch (t) {
    case Target::robot_yaml: return "robot_yaml";
    case Target::study_yaml: return "study_yaml";
    case Target::disk_map: return "disk_map";
    case Target::targets_csv: return "targets_csv";
    case Target::units: return "units";
    case Target::disk_scenarios: return "disk_scenarios";
  }
  return "?";
}

void run_one(Target t, std::string_view data) {
  const std::string text(data);
  switch (t) {
    case Target::robot_yaml: return robot_yaml(text);
    case Target::study_yaml: return study_yaml(text);
    case Target::disk_map: return disk_map(text);
    case Target::targets_csv: return targets_csv(text);
    case Target::units: return units(text);
    case Target::disk_scenarios: return disk_scenarios(text);
  }
}

}  // namespace vcmap::fuzz
