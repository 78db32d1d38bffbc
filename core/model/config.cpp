#include "core/model/config.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <filesystem>
#include <fstream>
#include <map>
#include <numbers>
#include <sstream>

#include "vcmap/embedded.hpp"

namespace vcmap {
namespace {

std::string squote(std::string_view s) { return "'" + std::string(s) + "'"; }

std::string join(const std::vector<std::string>& items) {
  std::string out;
  for (const std::string& s : items) {
    if (!out.empty()) out += ", ";
    out += s;
  }
  return out;
}

std::string lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

/// 1-based line of a yaml-cpp mark; 0 when the node has no position (null mark).
int line_of(const YAML::Mark& mark) { return mark.line >= 0 ? mark.line + 1 : 0; }

std::string child_path(const std::string& parent, std::string_view key) {
  return parent.empty() ? std::string(key) : parent + "." + std::string(key);
}

std::string describe_range(int min, int max) {
  const bool has_min = min != std::numeric_limits<int>::min();
  const bool has_max = max != std::numeric_limits<int>::max();
  if (has_min && has_max) {
    return "an integer from " + std::to_string(min) + " to " + std::to_string(max);
  }
  if (has_min) return "an integer >= " + std::to_string(min);
  if (has_max) return "an integer <= " + std::to_string(max);
  return "an integer";
}

/// A typical value of `dim` written with a unit, for messages.
std::string example_quantity(Dimension dim) {
  switch (dim) {
    case Dimension::length:
      return "43mm";
    case Dimension::angle:
      return "30deg";
    case Dimension::force:
      return "0.5N or 40g";
    case Dimension::moment:
      return "2mNm";
    case Dimension::mass:
      return "40g";
    case Dimension::pressure:
      return "50GPa";
    case Dimension::bending_stiffness:
      return "2000N*mm^2";
    case Dimension::force_per_length:
      return "1N/m or 5g/m";
    case Dimension::moment_per_length:
      return "0.1N*m/m";
    case Dimension::dimensionless:
      return "5%";
  }
  return "";
}

}  // namespace

// ---- closest_match -----------------------------------------------------------------

std::optional<std::string> closest_match(std::string_view word,
                                         const std::vector<std::string>& candidates) {
  const std::string w = lower(word);
  std::optional<std::string> best;
  std::size_t best_dist = std::max<std::size_t>(1, w.size() / 3) + 1;
  for (const std::string& cand : candidates) {
    const std::string c = lower(cand);
    // Levenshtein distance, one row at a time.
    std::vector<std::size_t> row(c.size() + 1);
    for (std::size_t j = 0; j <= c.size(); ++j) row[j] = j;
    for (std::size_t i = 1; i <= w.size(); ++i) {
      std::size_t diag = row[0];
      row[0] = i;
      for (std::size_t j = 1; j <= c.size(); ++j) {
        const std::size_t up = row[j];
        row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (w[i - 1] == c[j - 1] ? 0 : 1)});
        diag = up;
      }
    }
    if (row[c.size()] < best_dist) {
      best_dist = row[c.size()];
      best = cand;
    }
  }
  return best;
}

// ---- YamlNode ----------------------------------------------------------------------

YamlNode::YamlNode(std::shared_ptr<const std::string> source, YAML::Node node, std::string path,
                   int fallback_line)
    : source_(std::move(source)), node_(std::move(node)), path_(std::move(path)) {
  const int own = node_.IsDefined() ? line_of(node_.Mark()) : 0;
  line_ = own > 0 ? own : fallback_line;
}

YamlNode YamlNode::child(const YAML::Node& value, std::string path) const {
  return YamlNode(source_, value, std::move(path), line_);
}

YamlNode YamlNode::value_of(const YAML::const_iterator& entry) const {
  YamlNode c = child(entry->second, child_path(path_, entry->first.Scalar()));
  // A map value is located at its key: a block list or map value starts on a later line.
  if (const int key_line = line_of(entry->first.Mark()); key_line > 0) c.line_ = key_line;
  return c;
}

std::string YamlNode::location() const {
  std::string loc = *source_;
  if (line_ > 0) loc += ":" + std::to_string(line_);
  if (!path_.empty()) loc += ": key " + path_;
  return loc;
}

void YamlNode::fail(std::string_view message) const {
  throw InputError(location() + ": " + std::string(message));
}

bool YamlNode::is_null() const { return !node_.IsDefined() || node_.IsNull(); }
bool YamlNode::is_scalar() const { return node_.IsDefined() && node_.IsScalar(); }
bool YamlNode::is_map() const { return node_.IsDefined() && node_.IsMap(); }
bool YamlNode::is_list() const { return node_.IsDefined() && node_.IsSequence(); }

std::string YamlNode::kind() const {
  if (is_null()) return "no value";
  if (is_map()) return "a map";
  if (is_list()) return "a list";
  return "a scalar (\"" + node_.Scalar() + "\")";
}

void YamlNode::expect_map() const {
  if (!is_map()) fail("expected a map (key: value pairs), got " + kind());
}

void YamlNode::expect_list() const {
  if (!is_list()) fail("expected a list, got " + kind());
}

bool YamlNode::has(std::string_view key) const {
  if (!is_map()) return false;
  for (auto it = node_.begin(); it != node_.end(); ++it) {
    if (it->first.IsScalar() && it->first.Scalar() == key) return true;
  }
  return false;
}

std::optional<YamlNode> YamlNode::find(std::string_view key) const {
  expect_map();
  for (auto it = node_.begin(); it != node_.end(); ++it) {
    if (!it->first.IsScalar() || it->first.Scalar() != key) continue;
    return value_of(it);
  }
  return std::nullopt;
}

YamlNode YamlNode::at(std::string_view key) const {
  expect_map();
  for (auto it = node_.begin(); it != node_.end(); ++it) {
    if (!it->first.IsScalar() || it->first.Scalar() != key) continue;
    return value_of(it);
  }
  YamlNode missing = child(YAML::Node(), child_path(path_, key));
  missing.fail("missing required key " + squote(key) +
               (path_.empty() ? std::string(" at the top level")
                              : " in the map " + path_ + " starting on line " +
                                    std::to_string(line_)));
}

std::vector<std::string> YamlNode::keys() const {
  expect_map();
  std::vector<std::string> out;
  for (auto it = node_.begin(); it != node_.end(); ++it) {
    if (it->first.IsScalar()) out.push_back(it->first.Scalar());
  }
  return out;
}

void YamlNode::check_keys(std::initializer_list<std::string_view> allowed) const {
  expect_map();
  std::vector<std::string> allowed_list(allowed.begin(), allowed.end());
  std::map<std::string, int> seen;  // key -> line of first occurrence
  for (auto it = node_.begin(); it != node_.end(); ++it) {
    const int key_line = line_of(it->first.Mark());
    if (!it->first.IsScalar()) {
      YamlNode k = child(it->first, path_);
      if (key_line > 0) k.line_ = key_line;
      k.fail("keys must be plain names, got " + k.kind() + " as a key");
    }
    const std::string key = it->first.Scalar();
    YamlNode k = child(it->second, child_path(path_, key));
    if (key_line > 0) k.line_ = key_line;
    if (std::find(allowed_list.begin(), allowed_list.end(), key) == allowed_list.end()) {
      std::string msg = "unknown key " + squote(key) + ": expected one of " + join(allowed_list);
      if (const auto guess = closest_match(key, allowed_list)) {
        msg += " (did you mean " + squote(*guess) + "?)";
      }
      k.fail(msg);
    }
    const auto [pos, inserted] = seen.emplace(key, key_line);
    if (!inserted) {
      k.fail("duplicate key " + squote(key) + " (first given on line " +
             std::to_string(pos->second) + ")");
    }
  }
}

void YamlNode::exclusive_keys(std::initializer_list<std::string_view> keys,
                              bool required) const {
  expect_map();
  std::vector<std::string> present, all;
  for (std::string_view k : keys) {
    all.emplace_back(k);
    if (has(k)) present.emplace_back(k);
  }
  if (present.size() > 1) {
    at(present[1]).fail("give only one of " + join(all) + ", not both " + squote(present[0]) +
                        " and " + squote(present[1]));
  }
  if (required && present.empty()) {
    fail("missing key: expected one of " + join(all));
  }
}

std::size_t YamlNode::size() const {
  expect_list();
  return node_.size();
}

std::vector<YamlNode> YamlNode::items() const {
  expect_list();
  std::vector<YamlNode> out;
  out.reserve(node_.size());
  for (std::size_t i = 0; i < node_.size(); ++i) out.push_back(item(i));
  return out;
}

YamlNode YamlNode::item(std::size_t i) const {
  expect_list();
  if (i >= node_.size()) {
    fail("item " + std::to_string(i) + " requested, but the list has only " +
         std::to_string(node_.size()) + " item(s)");
  }
  return child(node_[i], path_ + "[" + std::to_string(i) + "]");
}

std::string YamlNode::scalar_text(std::string_view what) const {
  if (is_null()) fail("no value given: expected " + std::string(what));
  if (!is_scalar()) fail("expected " + std::string(what) + ", got " + kind());
  return node_.Scalar();
}

double YamlNode::as_quantity(Dimension dim) const {
  std::string what;
  if (dim == Dimension::dimensionless) {
    what = "a number";
  } else {
    what = (dim == Dimension::angle ? "an " : "a ") + dimension_name(dim) + " (a number in " +
           si_unit(dim) + ", or a value with a unit such as " + example_quantity(dim) + ")";
  }
  return parse_quantity(scalar_text(what), dim, location());
}

std::vector<double> YamlNode::as_quantity_list(Dimension dim) const {
  if (is_list()) {
    std::vector<double> out;
    for (const YamlNode& it : items()) out.push_back(it.as_quantity(dim));
    if (out.empty()) fail("empty list: expected at least one " + dimension_name(dim));
    return out;
  }
  const std::string text = scalar_text("a list of " + dimension_name(dim) + " values");
  return parse_quantity_list(text, dim, location());
}

int YamlNode::as_int(int min, int max) const {
  const std::string expected = describe_range(min, max);
  const std::string text = scalar_text(expected);
  std::string_view digits = text;
  if (!digits.empty() && digits.front() == '+') digits.remove_prefix(1);
  long long v = 0;
  const auto [end, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), v);
  if (digits.empty() || ec != std::errc() || end != digits.data() + digits.size()) {
    fail("\"" + text + "\" is not an integer: expected " + expected);
  }
  if (v < min || v > max) fail("\"" + text + "\" is out of range: expected " + expected);
  return static_cast<int>(v);
}

bool YamlNode::as_bool() const {
  const std::string text = scalar_text("true or false");
  const std::string l = lower(text);
  if (l == "true" || l == "yes" || l == "on") return true;
  if (l == "false" || l == "no" || l == "off") return false;
  fail("\"" + text + "\" is not a boolean: expected true or false");
}

std::string YamlNode::as_string() const { return scalar_text("a string"); }

std::string YamlNode::as_choice(std::initializer_list<std::string_view> choices) const {
  std::vector<std::string> list(choices.begin(), choices.end());
  const std::string text = scalar_text("one of " + join(list));
  if (std::find(list.begin(), list.end(), text) != list.end()) return text;
  std::string msg = "\"" + text + "\" is not a valid choice: expected one of " + join(list);
  if (const auto guess = closest_match(text, list)) msg += " (did you mean " + squote(*guess) + "?)";
  fail(msg);
}

double YamlNode::quantity(std::string_view key, Dimension dim) const {
  return at(key).as_quantity(dim);
}

double YamlNode::quantity_or(std::string_view key, Dimension dim, double fallback) const {
  const auto n = find(key);
  return n ? n->as_quantity(dim) : fallback;
}

std::optional<double> YamlNode::optional_quantity(std::string_view key, Dimension dim) const {
  const auto n = find(key);
  if (!n) return std::nullopt;
  return n->as_quantity(dim);
}

int YamlNode::integer(std::string_view key, int min, int max) const {
  return at(key).as_int(min, max);
}

int YamlNode::integer_or(std::string_view key, int fallback, int min, int max) const {
  const auto n = find(key);
  return n ? n->as_int(min, max) : fallback;
}

bool YamlNode::boolean_or(std::string_view key, bool fallback) const {
  const auto n = find(key);
  return n ? n->as_bool() : fallback;
}

std::string YamlNode::string(std::string_view key) const { return at(key).as_string(); }

std::string YamlNode::string_or(std::string_view key, std::string_view fallback) const {
  const auto n = find(key);
  return n ? n->as_string() : std::string(fallback);
}

// ---- YamlDoc -----------------------------------------------------------------------

YamlDoc YamlDoc::from_string(const std::string& text, const std::string& source_name) {
  auto source = std::make_shared<const std::string>(source_name);
  try {
    return YamlDoc(source, YAML::Load(text));
  } catch (const YAML::ParserException& e) {
    std::string msg = source_name;
    if (e.mark.line >= 0) msg += ":" + std::to_string(e.mark.line + 1);
    msg += ": YAML syntax error";
    if (e.mark.column >= 0) msg += " at column " + std::to_string(e.mark.column + 1);
    throw InputError(msg + ": " + e.msg);
  } catch (const YAML::Exception& e) {
    throw InputError(source_name + ": cannot parse YAML: " + e.what());
  }
}

YamlDoc YamlDoc::from_file(const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::exists(path, ec)) {
    throw InputError(path + ": cannot open the file: no such file (looked for " +
                     fs::absolute(path, ec).string() + ")");
  }
  if (fs::is_directory(path, ec)) {
    throw InputError(path + ": cannot open the file: it is a directory, expected a YAML file");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot open the file for reading (permissions?)");
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw InputError(path + ": error while reading the file");
  return from_string(text.str(), path);
}

YamlNode YamlDoc::root() const { return YamlNode(source_, root_, "", 1); }

// ---- Robot config ------------------------------------------------------------------

namespace {

/// Where a RobotSpec field came from, so that Robot's validation messages (which name
/// keys like "segments[0].length") can be given the line of the file.
struct Origin {
  int line = 0;
  std::string yaml_path;  ///< full key path in the document
  std::string text;       ///< scalar text as written, "" for maps/lists
};

class Origins {
 public:
  void note(const std::string& robot_key, const YamlNode& n) {
    map_[robot_key] = {n.line(), n.path(), n.is_scalar() ? n.raw().Scalar() : std::string()};
  }
  /// The origin of `robot_key`, or of its closest recorded parent key.
  const Origin* lookup(std::string key) const {
    while (!key.empty()) {
      if (auto it = map_.find(key); it != map_.end()) return &it->second;
      const std::size_t cut = key.find_last_of(".[");
      if (cut == std::string::npos) break;
      key.resize(cut);
    }
    return nullptr;
  }

 private:
  std::map<std::string, Origin> map_;
};

/// Rod material fields as given in one `rod:` map (each optional).
struct MaterialInput {
  std::optional<double> diameter, E, nu;  // [m], [Pa], [-]
  std::optional<YamlNode> diameter_node, E_node, nu_node;
};

MaterialInput read_material(const YamlNode& n) {
  n.check_keys({"diameter", "E", "nu"});
  MaterialInput m;
  if ((m.diameter_node = n.find("diameter"))) m.diameter = m.diameter_node->as_quantity(Dimension::length);
  if ((m.E_node = n.find("E"))) m.E = m.E_node->as_quantity(Dimension::pressure);
  if ((m.nu_node = n.find("nu"))) m.nu = m.nu_node->as_quantity(Dimension::dimensionless);
  return m;
}

std::vector<RodSpec> read_rods(const YamlNode& rods, const std::string& key, Origins& origins) {
  std::vector<RodSpec> out;
  origins.note(key, rods);
  if (rods.is_list()) {
    const std::vector<YamlNode> items = rods.items();
    for (std::size_t j = 0; j < items.size(); ++j) {
      const YamlNode& r = items[j];
      const std::string rk = key + "[" + std::to_string(j) + "]";
      r.expect_map();
      r.check_keys({"angle", "pitch_radius"});
      const YamlNode angle = r.at("angle");
      const YamlNode radius = r.at("pitch_radius");
      out.push_back({angle.as_quantity(Dimension::angle), radius.as_quantity(Dimension::length)});
      origins.note(rk, r);
      origins.note(rk + ".angle", angle);
      origins.note(rk + ".pitch_radius", radius);
    }
    return out;
  }
  if (!rods.is_map()) {
    rods.fail("expected a list of rods ({angle, pitch_radius} each), or a map {count, "
              "pitch_radius, start_angle} for evenly spaced rods, or {angles, pitch_radius}; "
              "got " + rods.kind());
  }
  rods.check_keys({"count", "angles", "pitch_radius", "start_angle"});
  rods.exclusive_keys({"count", "angles"}, true);
  const YamlNode radius_node = rods.at("pitch_radius");
  const double radius = radius_node.as_quantity(Dimension::length);  // [m]
  if (const auto angles = rods.find("angles")) {
    if (rods.has("start_angle")) {
      rods.at("start_angle").fail("start_angle applies only with count; with angles, give "
                                  "every angle explicitly");
    }
    const std::vector<double> a = angles->as_quantity_list(Dimension::angle);
    for (std::size_t j = 0; j < a.size(); ++j) {
      const std::string rk = key + "[" + std::to_string(j) + "]";
      out.push_back({a[j], radius});
      const YamlNode item = angles->is_list() ? angles->item(j) : *angles;
      origins.note(rk, item);
      origins.note(rk + ".angle", item);
      origins.note(rk + ".pitch_radius", radius_node);
    }
    return out;
  }
  const YamlNode count_node = rods.at("count");
  const int count = count_node.as_int(1, 100000);
  const double start = rods.quantity_or("start_angle", Dimension::angle, 0.0);  // [rad]
  for (int j = 0; j < count; ++j) {
    out.push_back({start + 2.0 * std::numbers::pi * j / count, radius});
    origins.note(key + "[" + std::to_string(j) + "].pitch_radius", radius_node);
  }
  return out;
}

/// Moves the line of the offending key into a Robot validation message.
[[noreturn]] void relocate(const InputError& e, const YamlNode& node, const Origins& origins) {
  const std::string msg = e.what();
  const std::string prefix = node.source() + ": ";
  if (msg.rfind(prefix, 0) != 0) throw e;
  const std::string rest = msg.substr(prefix.size());
  const std::string robot_key = rest.substr(0, rest.find_first_of(" :"));
  const Origin* o = origins.lookup(robot_key);
  if (o == nullptr) throw e;
  const std::string full_key = node.path().empty() ? robot_key : node.path() + "." + robot_key;
  std::string out = node.source();
  if (o->line > 0) out += ":" + std::to_string(o->line);
  out += ": key " + (o->yaml_path == full_key ? full_key + rest.substr(robot_key.size())
                                              : o->yaml_path + ": " + rest);
  const bool has_unit = std::any_of(o->text.begin(), o->text.end(), [](char c) {
    return std::isalpha(static_cast<unsigned char>(c)) || c == '%';
  });
  if (has_unit) out += " (written \"" + o->text + "\")";
  throw InputError(out);
}

/// One positive limit value of dimension `dim` (a limit of 0 or below would make every
/// point infeasible, which is never what a designer means).
double read_positive_limit(const YamlNode& n, Dimension dim) {
  const double v = n.as_quantity(dim);
  if (!(v > 0)) {
    n.fail("expected a positive " + dimension_name(dim) + " limit, got \"" + n.scalar_text() + "\"");
  }
  return v;
}

/// The limits that may differ per segment; `where` is robot-wide or one segment's map.
SegmentLimits read_segment_limits(const YamlNode& n) {
  SegmentLimits s;
  if (const auto v = n.find("rod_strain")) s.rod_strain = read_positive_limit(*v, Dimension::dimensionless);
  if (const auto v = n.find("rod_force")) s.rod_force = read_positive_limit(*v, Dimension::force);
  if (const auto v = n.find("rod_displacement")) s.rod_displacement = read_positive_limit(*v, Dimension::length);
  if (const auto v = n.find("bend_angle")) s.bend_angle = read_positive_limit(*v, Dimension::angle);
  return s;
}

/// The robot-wide `limits:` map (README "Limits"): the per-segment limits and the feed range.
void read_robot_limits(const YamlNode& n, RobotLimits* limits) {
  n.expect_map();
  n.check_keys({"rod_strain", "rod_force", "rod_displacement", "feed", "bend_angle"});
  limits->all = read_segment_limits(n);
  if (const auto f = n.find("feed")) {
    const std::vector<double> v = f->as_quantity_list(Dimension::length);
    if (v.size() != 2 || !(v[0] >= 0) || !(v[1] >= v[0])) {
      f->fail("expected the allowed feed as [min, max] with 0 <= min <= max (e.g. [0mm, 80mm]), got " +
              std::to_string(v.size()) + " value(s)" +
              (v.size() == 2 ? " [" + format_exact(v[0]) + " m, " + format_exact(v[1]) + " m]" : std::string()));
    }
    limits->feed = std::array<double, 2>{v[0], v[1]};
  }
}

/// A segment's `limits:` override (the feed is the robot's, not a segment's).
SegmentLimits read_segment_override(const YamlNode& n) {
  n.expect_map();
  if (n.has("feed")) n.at("feed").fail("the feed range is a robot-wide limit: set it in the top-level limits map");
  n.check_keys({"rod_strain", "rod_force", "rod_displacement", "bend_angle"});
  return read_segment_limits(n);
}

}  // namespace

RobotSpec parse_robot_node(const YamlNode& node) {
  if (node.is_null()) {
    node.fail("the robot config is empty: expected a map with keys name, rod, segments, stem, "
              "end_effector_length, base_rotation");
  }
  node.expect_map();
  node.check_keys({"name", "rod", "segments", "stem", "end_effector_length", "base_rotation", "limits"});
  Origins origins;
  RobotSpec spec;
  spec.name = node.string_or("name", "robot");

  MaterialInput defaults;
  if (const auto rod = node.find("rod")) defaults = read_material(*rod);

  const YamlNode segments = node.at("segments");
  origins.note("segments", segments);
  if (segments.size() == 0) segments.fail("expected at least one segment, got an empty list");
  const std::vector<YamlNode> seg_nodes = segments.items();
  for (std::size_t i = 0; i < seg_nodes.size(); ++i) {
    const YamlNode& s = seg_nodes[i];
    const std::string key = "segments[" + std::to_string(i) + "]";
    s.expect_map();
    s.check_keys({"length", "rod_total_length", "rod", "rods", "limits"});
    origins.note(key, s);
    SegmentSpec seg;
    const YamlNode length = s.at("length");
    seg.length = length.as_quantity(Dimension::length);
    origins.note(key + ".length", length);
    const YamlNode total = s.at("rod_total_length");
    seg.rod_total_length = total.as_quantity(Dimension::length);
    origins.note(key + ".rod_total_length", total);

    MaterialInput own;
    if (const auto rod = s.find("rod")) own = read_material(*rod);
    const auto pick = [&](const std::optional<double>& mine, const std::optional<YamlNode>& mine_node,
                          const std::optional<double>& dflt, const std::optional<YamlNode>& dflt_node,
                          const char* field) -> std::optional<double> {
      const std::string rk = key + ".rod." + field;
      if (mine) {
        origins.note(rk, *mine_node);
        return mine;
      }
      if (dflt) {
        origins.note(rk, *dflt_node);
        return dflt;
      }
      return std::nullopt;
    };
    const auto d = pick(own.diameter, own.diameter_node, defaults.diameter,
                        defaults.diameter_node, "diameter");
    const auto E = pick(own.E, own.E_node, defaults.E, defaults.E_node, "E");
    const auto nu = pick(own.nu, own.nu_node, defaults.nu, defaults.nu_node, "nu");
    for (const auto& [value, field] : {std::pair{d, "diameter"}, std::pair{E, "E"}}) {
      if (!value) {
        s.fail(std::string("no rod ") + field + " given: set rod." + field +
               " at the top level (default for all segments) or " + key + ".rod." + field);
      }
    }
    seg.material.diameter = *d;
    seg.material.E = *E;
    if (nu) seg.material.nu = *nu;  // else the RodMaterial default (0.33, nitinol)

    seg.rods = read_rods(s.at("rods"), key + ".rods", origins);
    spec.segments.push_back(std::move(seg));
    if (const auto lim = s.find("limits")) {
      spec.limits.segments.resize(seg_nodes.size());
      spec.limits.segments[i] = read_segment_override(*lim);
    }
  }

  if (const auto stem = node.find("stem")) {
    stem->expect_map();
    stem->check_keys({"bending_stiffness", "bending_stiffness_rel_rod", "feed"});
    stem->exclusive_keys({"bending_stiffness", "bending_stiffness_rel_rod"}, false);
    origins.note("stem", *stem);
    if (const auto k = stem->find("bending_stiffness")) {
      spec.stem.bending_stiffness = k->as_quantity(Dimension::bending_stiffness);
      origins.note("stem.bending_stiffness", *k);
    } else if (const auto rel = stem->find("bending_stiffness_rel_rod")) {
      // K_C = rel x EI of one rod of segment 1 (the paper's K_C = 42.7 K_B).
      const RodMaterial& m = spec.segments.front().material;
      spec.stem.bending_stiffness = rel->as_quantity(Dimension::dimensionless) * m.E * m.inertia();
      origins.note("stem.bending_stiffness", *rel);
    }
    if (const auto feed = stem->find("feed")) {
      spec.stem.default_feed = feed->as_quantity(Dimension::length);
      origins.note("stem.feed", *feed);
    }
  }
  if (const auto ee = node.find("end_effector_length")) {
    spec.end_effector_length = ee->as_quantity(Dimension::length);
    origins.note("end_effector_length", *ee);
  }
  if (const auto lim = node.find("limits")) read_robot_limits(*lim, &spec.limits);
  if (const auto phi = node.find("base_rotation")) {
    spec.default_base_rotation = phi->as_quantity(Dimension::angle);
    origins.note("base_rotation", *phi);
  }

  try {
    const Robot validated(spec, node.source());
  } catch (const InputError& e) {
    relocate(e, node, origins);
  }
  return spec;
}

RobotSpec parse_robot_yaml(const std::string& text, const std::string& source_name) {
  return parse_robot_node(YamlDoc::from_string(text, source_name).root());
}

RobotSpec load_robot_file(const std::string& path) {
  return parse_robot_node(YamlDoc::from_file(path).root());
}

Robot load_robot(const std::string& path_or_empty) {
  if (path_or_empty.empty()) {
    return Robot(parse_robot_yaml(embedded::kPaperRobotYaml, kEmbeddedPaperRobotSource),
                 kEmbeddedPaperRobotSource);
  }
  return Robot(load_robot_file(path_or_empty), path_or_empty);
}

namespace {

/// The set fields of `s` as "key: value" items (SI), comma separated.
std::string limit_items(const SegmentLimits& s) {
  std::string out;
  const auto item = [&out](const char* key, const std::optional<double>& v) {
    if (v) out += (out.empty() ? "" : ", ") + std::string(key) + ": " + format_exact(*v);
  };
  item("rod_strain", s.rod_strain);
  item("rod_force", s.rod_force);
  item("rod_displacement", s.rod_displacement);
  item("bend_angle", s.bend_angle);
  return out;
}

/// The limits (written only when some are set, so that robots without limits keep their
/// provenance text).
void emit_limits(const RobotLimits& l, std::ostringstream& os) {
  if (!l.any()) return;
  std::string all = limit_items(l.all);
  if (l.feed) {
    all += (all.empty() ? "" : ", ") + std::string("feed: [") + format_exact((*l.feed)[0]) + ", " +
           format_exact((*l.feed)[1]) + "]";
  }
  os << "limits: {" << all << "}  # [1], [N], [m], [rad]; feed [m]\n";
}

}  // namespace

std::string emit_robot_yaml(const RobotSpec& spec) {
  const auto num = [](double v) { return format_exact(v); };
  YAML::Emitter name;
  name << YAML::DoubleQuoted << spec.name;
  std::ostringstream os;
  os << "# Robot as resolved by vcmap; every value in SI units (m, rad, Pa, N*m^2).\n"
     << "name: " << name.c_str() << "\n"
     << "segments:\n";
  for (std::size_t i = 0; i < spec.segments.size(); ++i) {
    const SegmentSpec& s = spec.segments[i];
    os << "  - length: " << num(s.length) << "  # [m]\n"
       << "    rod_total_length: " << num(s.rod_total_length) << "  # [m]\n"
       << "    rod: {diameter: " << num(s.material.diameter) << ", E: " << num(s.material.E)
       << ", nu: " << num(s.material.nu) << "}  # [m], [Pa], [-]\n"
       << "    rods:  # angle [rad], pitch_radius [m]\n";
    for (const RodSpec& r : s.rods) {
      os << "      - {angle: " << num(r.angle) << ", pitch_radius: " << num(r.pitch_radius)
         << "}\n";
    }
    if (i < spec.limits.segments.size() && spec.limits.segments[i].any()) {
      os << "    limits: {" << limit_items(spec.limits.segments[i]) << "}\n";
    }
  }
  os << "stem: {bending_stiffness: " << num(spec.stem.bending_stiffness)
     << ", feed: " << num(spec.stem.default_feed) << "}  # [N*m^2], [m]\n"
     << "end_effector_length: " << num(spec.end_effector_length) << "  # [m]\n"
     << "base_rotation: " << num(spec.default_base_rotation) << "  # [rad]\n";
  emit_limits(spec.limits, os);
  return os.str();
}

}  // namespace vcmap
