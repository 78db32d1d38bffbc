#include "core/paper/disk_scenarios.hpp"

#include <filesystem>
#include <sstream>

#include "core/model/config.hpp"
#include "core/paper/fig8.hpp"

namespace vcmap {

namespace {

constexpr int kMaxDisks = 1000;

/// Disk counts "10" or "10, 5"; on bad text, `*error` says why (without a location).
std::vector<int> split_disk_counts(const std::string& text, int segments, std::string* error) {
  std::vector<int> v;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    const auto b = item.find_first_not_of(" \t"), e = item.find_last_not_of(" \t");
    const std::string t = b == std::string::npos ? "" : item.substr(b, e - b + 1);
    std::size_t pos = 0;
    int k = 0;
    try {
      k = std::stoi(t, &pos);
    } catch (const std::exception&) {
      pos = std::string::npos;
    }
    if (pos != t.size() || t.empty() || k < 1 || k > kMaxDisks) {
      *error = "\"" + t + "\" is invalid: expected an integer from 1 to " + std::to_string(kMaxDisks);
      return {};
    }
    v.push_back(k);
  }
  if (v.empty()) {
    *error = "no disk count given: expected an integer from 1 to " + std::to_string(kMaxDisks);
    return {};
  }
  if (v.size() == 1 && segments > 1) v.assign(static_cast<std::size_t>(segments), v[0]);
  if (static_cast<int>(v.size()) != segments)
    *error = std::to_string(v.size()) + " values for " + std::to_string(segments) +
             " segments: expected one, or one per segment";
  return v;
}

/// `disks`: a YAML integer, a list of integers or a string "10, 5"; one or one per segment.
std::vector<int> read_disks(const YamlNode& node, int segments) {
  std::vector<int> v;
  if (node.is_list()) {
    for (const YamlNode& item : node.items()) v.push_back(item.as_int(1, kMaxDisks));
  } else {
    std::string error;
    v = split_disk_counts(node.scalar_text("a disk count, or one per segment"), segments, &error);
    if (!error.empty()) node.fail(error);
    return v;
  }
  if (v.size() == 1 && segments > 1) v.assign(static_cast<std::size_t>(segments), v[0]);
  if (static_cast<int>(v.size()) != segments)
    node.fail(std::to_string(v.size()) + " disk counts for " + std::to_string(segments) +
              " segments: expected one, or one per segment");
  return v;
}

/// theta / delta: one value per segment, 0 when the key is absent.
std::vector<double> per_segment(const YamlNode& s, const char* key, int segments) {
  const auto node = s.find(key);
  if (!node) return std::vector<double>(static_cast<std::size_t>(segments), 0.0);
  std::vector<double> v = node->as_quantity_list(Dimension::angle);
  if (static_cast<int>(v.size()) != segments)
    node->fail(std::to_string(v.size()) + " value(s) given: expected one per segment (" +
               std::to_string(segments) + ")");
  return v;
}

Eigen::Vector3d vec3(const YamlNode& s, const char* key, Dimension dim) {
  const auto node = s.find(key);
  if (!node) return Eigen::Vector3d::Zero();
  const std::vector<double> v = node->as_quantity_list(dim);
  if (v.size() != 3)
    node->fail(std::to_string(v.size()) + " component(s) given: expected three, world x,y,z (e.g. 0,20mN,0)");
  return {v[0], v[1], v[2]};
}

DiskCase read_case(const YamlNode& s, std::size_t index, int segments) {
  s.expect_map();
  s.check_keys({"name", "description", "paper", "disks", "theta", "delta", "tip_force", "tip_moment"});
  DiskCase c;
  c.name = s.string_or("name", "scenario" + std::to_string(index + 1));
  c.description = s.string_or("description", "");
  c.paper = s.string_or("paper", "");
  c.disks = read_disks(s.at("disks"), segments);
  c.conditions.actuation =
      Actuation::configuration(per_segment(s, "theta", segments), per_segment(s, "delta", segments));
  c.conditions.loads.tip_force = vec3(s, "tip_force", Dimension::force);
  c.conditions.loads.tip_moment = vec3(s, "tip_moment", Dimension::moment);
  return c;
}

}  // namespace

std::vector<int> parse_disk_counts(const std::string& text, int segments, const std::string& where) {
  std::string error;
  std::vector<int> v = split_disk_counts(text, segments, &error);
  if (!error.empty()) throw InputError(where + ": " + error);
  return v;
}

namespace {

DiskScenarioFile read_scenarios(const YamlDoc& doc, const RobotFileLoader& load_robot) {
  const std::string& source = doc.source();
  const YamlNode root = doc.root();
  root.expect_map();
  root.check_keys({"robot", "scenarios"});
  DiskScenarioFile out;
  out.robot = fig8_robot_spec();
  if (const auto r = root.find("robot")) {
    std::filesystem::path rp(r->scalar_text("a robot config path"));
    if (rp.empty()) r->fail("an empty path: expected a robot config file");
    if (rp.is_relative()) rp = std::filesystem::path(source).parent_path() / rp;
    out.robot = load_robot ? load_robot(rp.string()) : load_robot_file(rp.string());
  }
  const int segments = static_cast<int>(out.robot.segments.size());
  const YamlNode list = root.at("scenarios");
  list.expect_list();
  if (list.size() == 0) list.fail("an empty list: expected at least one scenario");
  const std::vector<YamlNode> items = list.items();
  for (std::size_t i = 0; i < items.size(); ++i) out.cases.push_back(read_case(items[i], i, segments));
  return out;
}

}  // namespace

DiskScenarioFile parse_disk_scenarios_yaml(const std::string& text, const std::string& source,
                                           const RobotFileLoader& load_robot) {
  return read_scenarios(YamlDoc::from_string(text, source), load_robot);
}

DiskScenarioFile load_disk_scenarios(const std::string& path) {
  return read_scenarios(YamlDoc::from_file(path), {});  // a missing file or bad syntax: FILE:LINE
}

}  // namespace vcmap
