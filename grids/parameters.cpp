#include "grids/parameters.hpp"

#include <Eigen/Dense>
#include <array>
#include <charconv>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string_view>

namespace vcmap::grid {

namespace {

// ---- How the engine applies a value ---------------------------------------------------

/// Segments a design value applies to: `p.segment`, or every segment.
template <typename F>
void for_segments(const Parameter& p, RobotSpec* spec, F&& f) {
  const int n = static_cast<int>(spec->segments.size());
  const int first = p.segment >= 0 ? p.segment : 0;
  const int last = p.segment >= 0 ? p.segment : n - 1;
  for (int i = first; i <= last; ++i) f(spec->segments[i]);
}

void set_segment_length(const Parameter& p, double v, const RobotSpec&, RobotSpec* spec) {
  spec->segments[p.segment].length = v;
}

void set_rod_total_length(const Parameter& p, double v, const RobotSpec& base, RobotSpec* spec) {
  if (p.segment >= 0) {
    spec->segments[p.segment].rod_total_length = v;
    return;
  }
  // Every segment: L_all,1 = v, the other segments keep their offsets.
  const double shift = v - base.segments[0].rod_total_length;
  for (std::size_t i = 0; i < spec->segments.size(); ++i) {
    spec->segments[i].rod_total_length = base.segments[i].rod_total_length + shift;
  }
}

void set_rod_diameter(const Parameter& p, double v, const RobotSpec&, RobotSpec* spec) {
  for_segments(p, spec, [v](SegmentSpec& s) { s.material.diameter = v; });
}

void set_pitch_radius(const Parameter& p, double v, const RobotSpec&, RobotSpec* spec) {
  for_segments(p, spec, [v](SegmentSpec& s) {
    for (RodSpec& r : s.rods) r.pitch_radius = v;
  });
}

void set_youngs_modulus(const Parameter& p, double v, const RobotSpec&, RobotSpec* spec) {
  for_segments(p, spec, [v](SegmentSpec& s) { s.material.E = v; });
}

void set_poisson_ratio(const Parameter& p, double v, const RobotSpec&, RobotSpec* spec) {
  for_segments(p, spec, [v](SegmentSpec& s) { s.material.nu = v; });
}

void set_stem_stiffness(const Parameter&, double v, const RobotSpec&, RobotSpec* spec) {
  spec->stem.bending_stiffness = v;
}

/// K_C relative to EI of one rod of segment 1 at this point's diameter and E.
void set_stem_stiffness_rel_rod(const Parameter&, double v, const RobotSpec&, RobotSpec* spec) {
  spec->stem.bending_stiffness = v * spec->segments[0].material.E * spec->segments[0].material.inertia();
}

void set_end_effector_length(const Parameter&, double v, const RobotSpec&, RobotSpec* spec) {
  spec->end_effector_length = v;
}

/// Bend angle of `p.segment`, or of every segment (`theta`).
void set_theta(const Robot&, const Parameter& p, double v, Conditions* c) {
  if (p.segment >= 0) {
    c->actuation.theta[p.segment] = v;
    return;
  }
  for (double& t : c->actuation.theta) t = v;
}
void set_delta(const Robot&, const Parameter& p, double v, Conditions* c) { c->actuation.delta[p.segment] = v; }
void set_feed(const Robot&, const Parameter&, double v, Conditions* c) { c->feed = v; }
void set_base_rotation(const Robot&, const Parameter&, double v, Conditions* c) { c->base_rotation = v; }

/// Sets rod `p.rod` of segment `p.segment` to v; the rods follow the differential form
/// q_i = Q_i alpha_i, and the bend component perpendicular to the rod keeps its value.
void set_rod_displacement(const Robot& robot, const Parameter& p, double v, Conditions* c) {
  const SegmentConstants& s = robot.segment(p.segment);
  Eigen::VectorXd& q = c->actuation.q[p.segment];
  Eigen::Vector2d alpha = s.W.ldlt().solve(s.Q.transpose() * q);
  const Eigen::Vector2d w = s.Q.row(p.rod).transpose();
  alpha += w * (v - w.dot(alpha)) / w.squaredNorm();
  q = s.Q * alpha;
}

void set_load_component(const Robot& robot, const Parameter& p, double v, Conditions* c) {
  size_ring_loads(c->loads, p.load, robot.num_segments());
  load_vector(c->loads, p.load, p.segment)[p.component] = v;
}

/// Disks of `p.segment`, or of every segment (`disks`); the domain makes v a whole number.
void set_disks(const Parameter& p, double v, std::vector<int>* disks) {
  const int k = static_cast<int>(v);
  if (p.segment >= 0) {
    (*disks)[p.segment] = k;
    return;
  }
  for (int& d : *disks) d = k;
}

void set_target_x(double v, TargetPose* t) { t->position.x() = v; }
void set_target_y(double v, TargetPose* t) { t->position.y() = v; }
void set_target_z(double v, TargetPose* t) { t->position.z() = v; }
void set_target_tilt(double v, TargetPose* t) { t->tilt = v; }
void set_target_azimuth(double v, TargetPose* t) { t->azimuth = v; }
void set_target_roll(double v, TargetPose* t) { t->roll = v; }

// ---- The registry ---------------------------------------------------------------------

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr Domain kPositiveLength{0, kInf, true, false, "a length > 0 [m]"};

/// One entry per Target, in the order of the name listing (parameter_names).
constexpr ParameterFamily kFamilies[] = {
    {.target = Target::theta, .pattern = "theta{segment?}", .role = Role::actuation, .dim = Dimension::angle,
     .long_name = "bending angle of segment {segment}", .long_name_all = "bending angle of every segment",
     .set_condition = set_theta},
    {.target = Target::delta, .pattern = "delta{segment}", .role = Role::actuation, .dim = Dimension::angle,
     .long_name = "bending direction of segment {segment}", .set_condition = set_delta},
    {.target = Target::rod_displacement, .pattern = "q{segment}_{rod}", .role = Role::actuation,
     .dim = Dimension::length, .long_name = "displacement of rod {rod} of segment {segment} (negative = pulled)",
     .set_condition = set_rod_displacement,
     .malformed = "is not a rod displacement name: expected q<segment>_<rod>, e.g. q1_2"},
    {.target = Target::feed, .pattern = "feed", .role = Role::operating, .dim = Dimension::length,
     .long_name = "stem feed length", .domain = {0, kInf, false, false, "a feed length >= 0 [m]"},
     .set_condition = set_feed},
    {.target = Target::base_rotation, .pattern = "base_rotation", .role = Role::operating,
     .dim = Dimension::angle, .long_name = "base rotation about z_w", .set_condition = set_base_rotation},
    {.target = Target::load_magnitude, .pattern = "{load}", .role = Role::load, .dim = std::nullopt,
     .long_name = "{load} magnitude{note}", .load_part = LoadPart::magnitude},
    {.target = Target::load_component, .pattern = "{load}_{axis}", .role = Role::load, .dim = std::nullopt,
     .long_name = "{load}, {axis}_w component", .load_part = LoadPart::component,
     .set_condition = set_load_component},
    {.target = Target::load_polar, .pattern = "{load}_polar", .role = Role::load, .dim = Dimension::angle,
     .long_name = "{load} direction: angle from +z_w", .load_part = LoadPart::polar},
    {.target = Target::load_azimuth, .pattern = "{load}_azimuth", .role = Role::load, .dim = Dimension::angle,
     .long_name = "{load} direction: azimuth about z_w from +x_w", .load_part = LoadPart::azimuth},
    {.target = Target::segment_length, .pattern = "length{segment}", .role = Role::design,
     .dim = Dimension::length, .long_name = "length of segment {segment}", .domain = kPositiveLength,
     .set_design = set_segment_length},
    {.target = Target::rod_total_length, .pattern = "rod_total_length{segment?}", .role = Role::design,
     .dim = Dimension::length, .long_name = "rod total length L_all of segment {segment}",
     .long_name_all = "rod total length L_all of segment 1 (other segments keep their offsets)",
     .domain = kPositiveLength, .set_design = set_rod_total_length},
    {.target = Target::rod_diameter, .pattern = "rod_diameter{segment?}", .role = Role::design,
     .dim = Dimension::length, .long_name = "rod diameter of segment {segment}", .long_name_all = "rod diameter",
     .domain = kPositiveLength, .set_design = set_rod_diameter},
    {.target = Target::pitch_radius, .pattern = "pitch_radius{segment?}", .role = Role::design,
     .dim = Dimension::length, .long_name = "pitch radius of the rods of segment {segment}",
     .long_name_all = "pitch radius of the rods", .domain = kPositiveLength, .set_design = set_pitch_radius},
    {.target = Target::youngs_modulus, .pattern = "E{segment?}", .role = Role::design,
     .dim = Dimension::pressure, .long_name = "Young's modulus of the rods of segment {segment}",
     .long_name_all = "Young's modulus of the rods", .domain = {0, kInf, true, false, "a modulus > 0 [Pa]"},
     .set_design = set_youngs_modulus},
    {.target = Target::poisson_ratio, .pattern = "nu{segment?}", .role = Role::design,
     .dim = Dimension::dimensionless, .long_name = "Poisson ratio of the rods of segment {segment}",
     .long_name_all = "Poisson ratio of the rods", .domain = {-1, 0.5, true, true, "a Poisson ratio in (-1, 0.5)"},
     .set_design = set_poisson_ratio},
    {.target = Target::stem_stiffness, .pattern = "stem_stiffness", .role = Role::design,
     .dim = Dimension::bending_stiffness, .long_name = "stem bending stiffness K_C",
     .domain = {0, kInf, false, false, "a bending stiffness >= 0 [N*m^2]"}, .set_design = set_stem_stiffness},
    {.target = Target::stem_stiffness_rel_rod, .pattern = "stem_stiffness_rel_rod", .role = Role::design,
     .dim = Dimension::dimensionless, .long_name = "stem bending stiffness K_C over EI of one rod of segment 1",
     .domain = {0, kInf, false, false, "a multiple >= 0 of the EI of one rod"},
     .set_design = set_stem_stiffness_rel_rod, .after_other_designs = true},
    {.target = Target::end_effector_length, .pattern = "end_effector_length", .role = Role::design,
     .dim = Dimension::length, .long_name = "end-effector length L_ee",
     .domain = {0, kInf, false, false, "a length >= 0 [m]"}, .set_design = set_end_effector_length},
    {.target = Target::target_x, .pattern = "target_x", .role = Role::ik_target, .dim = Dimension::length,
     .long_name = "IK target position, x_w component", .set_pose = set_target_x},
    {.target = Target::target_y, .pattern = "target_y", .role = Role::ik_target, .dim = Dimension::length,
     .long_name = "IK target position, y_w component", .set_pose = set_target_y},
    {.target = Target::target_z, .pattern = "target_z", .role = Role::ik_target, .dim = Dimension::length,
     .long_name = "IK target position, z_w component", .set_pose = set_target_z},
    {.target = Target::target_tilt, .pattern = "target_tilt", .role = Role::ik_target, .dim = Dimension::angle,
     .long_name = "IK target tilt: angle of its z axis from z_w",
     .domain = {0, std::numbers::pi + 1e-12, false, false, "a tilt angle in [0, 180] deg"},
     .set_pose = set_target_tilt},
    {.target = Target::target_tilt_azimuth, .pattern = "target_tilt_azimuth", .role = Role::ik_target,
     .dim = Dimension::angle, .long_name = "IK target tilt direction about z_w, from +x_w",
     .set_pose = set_target_azimuth},
    {.target = Target::target_roll, .pattern = "target_roll", .role = Role::ik_target, .dim = Dimension::angle,
     .long_name = "IK target roll about its own z axis", .set_pose = set_target_roll},
    {.target = Target::disks_per_segment, .pattern = "disks{segment?}", .role = Role::disk_layout,
     .dim = Dimension::dimensionless, .long_name = "disks of segment {segment} incl. its end disk",
     .long_name_all = "disks per segment incl. its end disk",
     .domain = {1, 1000, false, false, "a whole number of disks in [1, 1000]", true}, .set_layout = set_disks},
};

constexpr LoadFamily kLoadFamilies[] = {
    {LoadKind::tip_force, "tip_force", Dimension::force, "tip force"},
    {LoadKind::tip_moment, "tip_moment", Dimension::moment, "tip moment"},
    {LoadKind::distributed_force, "distributed_force", Dimension::force_per_length,
     "distributed force per length", " (weight per length along +y_w by default)"},
    {LoadKind::distributed_moment, "distributed_moment", Dimension::moment_per_length,
     "distributed moment per length"},
    {LoadKind::ring_force, "ring{ring}_force", Dimension::force, "force on ring {ring}"},
    {LoadKind::ring_moment, "ring{ring}_moment", Dimension::moment, "moment on ring {ring}"},
};

constexpr ParameterAlias kAliases[] = {
    {"K_C", "stem_stiffness", true},
    {"L_ee", "end_effector_length", true},
    {"L_all", "rod_total_length", true},
    {"gravity", "distributed_force", true},
    {"L_all{segment}", "rod_total_length{segment}", false},
    {"L{segment}", "length{segment}", false},
};

/// The role blocks of the name listing, in order; the first is chosen by the study kind.
constexpr Role kListedRoles[] = {Role::operating, Role::load, Role::design};

// ---- Patterns -------------------------------------------------------------------------

/// Parses an index as the loader always has: an int (from_chars, so "-1" too, which then
/// names a segment that does not exist) without a leading zero; nullopt otherwise.
std::optional<int> number(std::string_view digits) {
  if (digits.empty() || digits.front() == '0') return std::nullopt;
  int v = 0;
  const auto [end, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), v);
  if (ec != std::errc() || end != digits.data() + digits.size()) return std::nullopt;
  return v;
}

/// The values of a pattern's placeholders (1-based numbers as written).
struct Indices {
  std::optional<int> segment, rod, ring, axis;
  bool all_segments = false;  ///< {segment?} without a number
};

/// Matches `name` against `pattern`. A placeholder takes the text up to the first
/// occurrence of the next literal character (or the rest of the name).
bool match(std::string_view pattern, std::string_view name, Indices* out) {
  std::size_t i = 0, j = 0;
  while (i < pattern.size()) {
    if (pattern[i] != '{') {
      if (j >= name.size() || name[j] != pattern[i]) return false;
      ++i, ++j;
      continue;
    }
    const std::size_t close = pattern.find('}', i);
    const std::string_view key = pattern.substr(i + 1, close - i - 1);
    i = close + 1;
    std::size_t end = name.size();
    if (i < pattern.size()) {
      end = name.find(pattern[i], j);
      if (end == std::string_view::npos) return false;
    }
    const std::string_view text = name.substr(j, end - j);
    j = end;
    if (key == "axis") {
      if (text.size() != 1 || text[0] < 'x' || text[0] > 'z') return false;
      out->axis = text[0] - 'x';
      continue;
    }
    if (key == "segment?" && text.empty()) {
      out->all_segments = true;
      continue;
    }
    const std::optional<int> v = number(text);
    if (!v) return false;
    (key == "rod" ? out->rod : key == "ring" ? out->ring : out->segment) = *v;
  }
  return j == name.size();
}

/// `text` with every "{key}" replaced by `value`.
std::string replace(const std::string& text, std::string_view key, std::string_view value) {
  std::string k(1, '{');
  k.append(key).push_back('}');
  std::string out;
  std::size_t from = 0;
  for (std::size_t at = text.find(k); at != std::string::npos; at = text.find(k, from)) {
    out.append(text, from, at - from).append(value);
    from = at + k.size();
  }
  return out.append(text, from, std::string::npos);
}

/// The pattern of `f` for load `l` ({load} replaced); the pattern itself if not a load.
std::string pattern_of(const ParameterFamily& f, const LoadFamily* l) {
  return l ? replace(f.pattern, "load", l->pattern) : std::string(f.pattern);
}

/// Fills in the placeholders of a name pattern or a long_name template.
std::string expand(std::string text, const Indices& ix, const LoadFamily* l) {
  if (l) {
    text = replace(text, "load", l->noun);
    text = replace(text, "note", l->magnitude_note);
  }
  if (ix.all_segments) text = replace(text, "segment?", "");
  if (ix.segment) {
    text = replace(text, "segment?", std::to_string(*ix.segment));
    text = replace(text, "segment", std::to_string(*ix.segment));
  }
  if (ix.rod) text = replace(text, "rod", std::to_string(*ix.rod));
  if (ix.ring) text = replace(text, "ring", std::to_string(*ix.ring));
  if (ix.axis) text = replace(text, "axis", std::string(1, static_cast<char>('x' + *ix.axis)));
  return text;
}

bool is_load_family(const ParameterFamily& f) { return f.load_part != LoadPart::none; }

// ---- Resolution -----------------------------------------------------------------------

/// The canonical name of an alias; `name` itself if it is none.
std::string canonical_name(const std::string& name) {
  for (const ParameterAlias& a : kAliases) {
    Indices ix;
    if (match(a.pattern, name, &ix)) return expand(a.canonical, ix, nullptr);
  }
  return name;
}

/// The range error of the indices of a matched name for `robot`; empty if they exist.
std::string range_error(const Indices& ix, const RobotSpec& robot) {
  const int n = static_cast<int>(robot.segments.size());
  auto missing = [n](const char* what, int i) {
    return std::string(what) + " " + std::to_string(i) + " does not exist: the robot has " +
           std::to_string(n) + " segment(s), numbered 1 to " + std::to_string(n);
  };
  if (ix.segment && (*ix.segment < 1 || *ix.segment > n)) return missing("segment", *ix.segment);
  if (ix.rod) {
    const int m = static_cast<int>(robot.segments[*ix.segment - 1].rods.size());
    if (*ix.rod < 1 || *ix.rod > m) {
      return "rod " + std::to_string(*ix.rod) + " of segment " + std::to_string(*ix.segment) +
             " does not exist: the segment has " + std::to_string(m) + " rods, numbered 1 to " +
             std::to_string(m);
    }
  }
  if (ix.ring && (*ix.ring < 1 || *ix.ring > n)) return missing("ring", *ix.ring);
  return {};
}

/// The parameter of a name that matched family `f` (load `l`) with indices `ix`.
Parameter make_parameter(const std::string& name, const ParameterFamily& f, const LoadFamily* l,
                         const Indices& ix) {
  Parameter p;
  p.name = name;
  p.target = f.target;
  p.segment = ix.ring ? *ix.ring - 1 : ix.segment ? *ix.segment - 1 : -1;
  p.rod = ix.rod ? *ix.rod - 1 : -1;
  if (ix.axis) p.component = *ix.axis;
  if (l) p.load = l->kind;
  p.dim = f.dim ? *f.dim : l->dim;
  p.long_name = expand(ix.all_segments ? f.long_name_all : f.long_name, ix, l);
  return p;
}

/// True if `name` has the shape of the pattern of `f`: its first literal, then a
/// character of its second literal.
bool has_shape(const ParameterFamily& f, std::string_view name) {
  const std::string_view pattern = f.pattern;
  const std::size_t open = pattern.find('{'), close = pattern.find('}');
  if (open == std::string_view::npos || close + 1 >= pattern.size()) return false;
  const std::string_view lead = pattern.substr(0, open);
  return name.size() > lead.size() && name.substr(0, lead.size()) == lead &&
         name.find(pattern[close + 1], lead.size()) != std::string_view::npos;
}

}  // namespace

bool Domain::contains(double v) const {
  return std::isfinite(v) && (lo_open ? v > lo : v >= lo) && (hi_open ? v < hi : v <= hi) &&
         (!integer || v == std::floor(v));
}

std::span<const ParameterFamily> parameter_families() { return kFamilies; }
std::span<const LoadFamily> load_families() { return kLoadFamilies; }
std::span<const ParameterAlias> parameter_aliases() { return kAliases; }

const ParameterFamily& parameter_family(Target t) {
  static const std::array<const ParameterFamily*, std::size(kFamilies)> by_target = [] {
    std::array<const ParameterFamily*, std::size(kFamilies)> a{};
    for (const ParameterFamily& f : kFamilies) a.at(static_cast<std::size_t>(f.target)) = &f;
    return a;
  }();
  const std::size_t i = static_cast<std::size_t>(t);
  if (i >= by_target.size() || !by_target[i]) throw std::logic_error("Target without a registry family");
  return *by_target[i];
}

bool is_design(Target t) { return parameter_family(t).role == Role::design; }
bool is_ik_target(Target t) { return parameter_family(t).role == Role::ik_target; }

Resolved resolve_parameter(const std::string& given, const RobotSpec& robot) {
  const std::string name = canonical_name(given);
  Resolved r;
  for (const ParameterFamily& f : kFamilies) {
    const bool load = is_load_family(f);
    for (const LoadFamily& l : std::span(kLoadFamilies, load ? std::size(kLoadFamilies) : 1)) {
      const LoadFamily* lp = load ? &l : nullptr;
      Indices ix;
      if (!match(pattern_of(f, lp), name, &ix)) continue;
      r.error = range_error(ix, robot);
      if (r.error.empty()) r.parameter = make_parameter(name, f, lp, ix);
      return r;
    }
    if (f.malformed && has_shape(f, name)) {
      r.error = "'" + given + "' " + f.malformed;
      return r;
    }
  }
  r.unknown = true;
  r.error = "unknown parameter";
  return r;
}

std::string role_misuse(const Parameter& p, StudyKind kind, const std::string& given) {
  const Role role = parameter_family(p.target).role;
  if (kind == StudyKind::fk && role == Role::ik_target) {
    return "'" + given + "' is a target pose parameter of IK studies: expected `kind: ik` at the top of the "
           "study (with an `ik:` section) or an FK parameter such as theta1";
  }
  if (kind != StudyKind::disks && role == Role::disk_layout) {
    return "'" + given + "' sets the disks of the discrete-disk model: expected `kind: disks` at the top of the "
           "study";
  }
  if (kind == StudyKind::disks && (role == Role::design || role == Role::ik_target)) {
    return "'" + given + "' is a " + (role == Role::design ? "design" : "target pose") + " parameter, which a "
           "disk study does not sweep: expected an actuation, operating, load or disk-layout parameter "
           "(theta, delta1, tip_force, tip_force_y, disks, ...)";
  }
  if (kind == StudyKind::ik && role == Role::actuation) {
    std::string targets;
    for (const ParameterFamily& f : kFamilies) {
      if (f.role == Role::ik_target) targets += (targets.empty() ? "" : ", ") + std::string(f.pattern);
    }
    return "'" + given + "' is an actuation parameter, which an IK study solves for: expected a target "
           "pose parameter (" + targets + "), feed, base_rotation, a load or a design parameter";
  }
  return {};
}

namespace {

/// Appends every name of `pattern` for `robot`, each placeholder over its range
/// ({rod}: the rods of the segment `segment` expanded before it).
void expand_names(const std::string& pattern, const RobotSpec& robot, int segment,
                  std::vector<std::string>* out) {
  const std::size_t open = pattern.find('{');
  if (open == std::string::npos) {
    out->push_back(pattern);
    return;
  }
  const std::size_t close = pattern.find('}', open);
  const std::string key = pattern.substr(open + 1, close - open - 1);
  const std::string head = pattern.substr(0, open), tail = pattern.substr(close + 1);
  auto each = [&](const std::string& text, int seg) { expand_names(head + text + tail, robot, seg, out); };
  if (key == "axis") {
    for (const char* a : {"x", "y", "z"}) each(a, segment);
    return;
  }
  if (key == "segment?") each("", segment);
  const std::size_t count = key == "rod" ? robot.segments[segment - 1].rods.size() : robot.segments.size();
  for (std::size_t i = 1; i <= count; ++i) {
    each(std::to_string(i), key == "rod" ? segment : static_cast<int>(i));
  }
}

bool has_ring(const LoadFamily& l) { return std::string_view(l.pattern).find("{ring}") != std::string_view::npos; }

/// The load block: load by load (the fixed loads, then ring by ring), each load with
/// every load family.
void list_loads(const RobotSpec& robot, std::vector<std::string>* out) {
  std::vector<std::string> loads;
  for (const LoadFamily& l : kLoadFamilies) {
    if (!has_ring(l)) loads.push_back(l.pattern);
  }
  for (std::size_t i = 1; i <= robot.segments.size(); ++i) {
    for (const LoadFamily& l : kLoadFamilies) {
      if (has_ring(l)) loads.push_back(replace(l.pattern, "ring", std::to_string(i)));
    }
  }
  for (const std::string& load : loads) {
    for (const ParameterFamily& f : kFamilies) {
      if (is_load_family(f)) expand_names(replace(f.pattern, "load", load), robot, 0, out);
    }
  }
}

/// The block of one role: its families, then its listed aliases.
void list_role(Role role, const RobotSpec& robot, std::vector<std::string>* out) {
  if (role == Role::load) {
    list_loads(robot, out);
  } else {
    for (const ParameterFamily& f : kFamilies) {
      if (f.role == role) expand_names(f.pattern, robot, 0, out);
    }
  }
  for (const ParameterAlias& a : kAliases) {
    if (!a.listed) continue;
    const Resolved r = resolve_parameter(a.canonical, robot);
    if (r.parameter && parameter_family(r.parameter->target).role == role) out->push_back(a.pattern);
  }
}

}  // namespace

std::vector<std::string> parameter_names(const RobotSpec& robot, StudyKind kind) {
  std::vector<std::string> out;
  list_role(kind == StudyKind::ik ? Role::ik_target : Role::actuation, robot, &out);
  for (Role role : kListedRoles) {
    if (kind == StudyKind::disks && role == Role::design) role = Role::disk_layout;
    list_role(role, robot, &out);
  }
  return out;
}

Eigen::Vector3d& load_vector(Loads& L, LoadKind kind, int ring) {
  switch (kind) {
    case LoadKind::tip_force: return L.tip_force;
    case LoadKind::tip_moment: return L.tip_moment;
    case LoadKind::ring_force: return L.ring_force[ring];
    case LoadKind::ring_moment: return L.ring_moment[ring];
    case LoadKind::distributed_force: return L.distributed_force;
    case LoadKind::distributed_moment: return L.distributed_moment;
  }
  return L.tip_force;
}

void size_ring_loads(Loads& L, LoadKind kind, int segments) {
  if (kind == LoadKind::ring_force && L.ring_force.empty()) L.ring_force.assign(segments, Eigen::Vector3d::Zero());
  if (kind == LoadKind::ring_moment && L.ring_moment.empty()) L.ring_moment.assign(segments, Eigen::Vector3d::Zero());
}

}  // namespace vcmap::grid
