// YAML config reading with located error messages, and the robot config loader.
//
// Reader layer (shared by every config loader: the robot here, the study loader, ...)
// -----------------------------------------------------------------------------------
// A YamlDoc owns a parsed document; YamlNode is a cheap handle to one node that knows
// its source, its key path ("segments[0].rods[2].angle") and its 1-based line. Every
// error thrown through a YamlNode is an InputError whose message starts with
//
//     FILE:LINE: key PATH: ...        e.g. robot.yaml:12: key segments[0].length: ...
//
// and goes on with the offending value and what was expected. Typical loader code:
//
//     const YamlDoc doc = YamlDoc::from_file(path);        // syntax errors -> FILE:LINE
//     const YamlNode root = doc.root();
//     root.check_keys({"name", "axes", "solver"});          // unknown key -> did you mean
//     const std::string name = root.string_or("name", "study");
//     for (const YamlNode& axis : root.at("axes").items()) { // at(): required key
//       axis.check_keys({"variable", "values"});
//       const auto values = axis.at("values").as_quantity_list(Dimension::angle);
//       const int n = axis.integer_or("count", 10, 1, 100000);
//     }
//     if (bad) root.at("axes").fail("expected at most 3 axes, got 4");
//
// Quantities accept YAML numbers (SI) or strings with unit suffixes ("43mm", "60 deg");
// see core/model/units.hpp for the suffixes. Keys are case-sensitive.
//
// Robot loader
// ------------
// The robot config schema is documented in configs/paper_robot.yaml; parse_robot_yaml()
// reads it into a RobotSpec and validates it with the Robot constructor, moving the
// line of the offending key into Robot's messages. emit_robot_yaml() writes a RobotSpec
// back (SI values, exact round trip) for provenance records.
#pragma once

#include <yaml-cpp/yaml.h>

#include <initializer_list>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/model/robot.hpp"
#include "core/model/units.hpp"

namespace vcmap {

class YamlDoc;

/// Handle to one node of a YamlDoc: value accessors that throw located InputErrors.
/// Copyable and cheap; keeps the document's source name alive.
class YamlNode {
 public:
  // ---- Location -------------------------------------------------------------------
  /// The document's source name (file path, or the name given to from_string).
  const std::string& source() const { return *source_; }
  /// Key path from the document root, e.g. "segments[0].rods[2].angle"; "" at the root.
  const std::string& path() const { return path_; }
  /// 1-based line of the node (of its parent map when the key is missing); 0 if unknown.
  int line() const { return line_; }
  /// "FILE:LINE: key PATH" (parts that are unknown are left out).
  std::string location() const;
  /// Throws InputError(location() + ": " + message).
  [[noreturn]] void fail(std::string_view message) const;

  // ---- Shape ----------------------------------------------------------------------
  /// True for a node with no value: `key:`, `key: ~`, `key: null`, or a missing key.
  bool is_null() const;
  bool is_scalar() const;
  bool is_map() const;
  bool is_list() const;
  /// "a map", "a list", "a scalar" or "no value": for messages.
  std::string kind() const;
  /// Throws "expected a map (key: value pairs), got a list" unless this is a map.
  void expect_map() const;
  /// Throws unless this is a list (YAML sequence).
  void expect_list() const;

  // ---- Maps -----------------------------------------------------------------------
  /// True when this is a map that has `key` (even with a null value).
  bool has(std::string_view key) const;
  /// The value of a required key; throws "missing required key 'KEY'" (at this map's
  /// line) if absent. Throws unless this is a map.
  YamlNode at(std::string_view key) const;
  /// The value of an optional key, or nullopt when absent. A key written without a value
  /// (`key:`) is returned as a null node, which the accessors reject ("no value given"):
  /// an empty value is taken as a mistake, not as "use the default".
  std::optional<YamlNode> find(std::string_view key) const;
  /// The keys of this map, in file order.
  std::vector<std::string> keys() const;
  /// Rejects keys not in `allowed` ("unknown key 'lenght': expected one of length, ...
  /// (did you mean 'length'?)"), duplicate keys and non-scalar keys. Throws unless
  /// this is a map.
  void check_keys(std::initializer_list<std::string_view> allowed) const;
  /// Throws if more than one of `keys` is present ("give either A or B, not both").
  /// With `required`, also throws if none is present.
  void exclusive_keys(std::initializer_list<std::string_view> keys, bool required) const;

  // ---- Lists ----------------------------------------------------------------------
  /// Number of items of a list (throws unless this is a list).
  std::size_t size() const;
  /// The items of a list, with paths "PATH[i]" (throws unless this is a list).
  std::vector<YamlNode> items() const;
  /// Item i of a list (throws unless this is a list or when i is out of range).
  YamlNode item(std::size_t i) const;

  // ---- Scalars --------------------------------------------------------------------
  /// The scalar's text as written (without quotes); throws "expected a S, got a map".
  /// @param what  noun for the message, e.g. "a number", "a string".
  std::string scalar_text(std::string_view what = "a scalar value") const;
  /// A quantity in SI units: a YAML number, or a string with a unit suffix.
  double as_quantity(Dimension dim) const;
  /// A list of quantities: either a YAML list (each item its own suffix) or one string
  /// "30deg, 45deg" (see parse_quantity_list).
  std::vector<double> as_quantity_list(Dimension dim) const;
  /// An integer (no fraction, no unit) within [min, max].
  int as_int(int min = std::numeric_limits<int>::min(),
             int max = std::numeric_limits<int>::max()) const;
  /// true/false (also yes/no, on/off, case-insensitive).
  bool as_bool() const;
  /// Any scalar, as text.
  std::string as_string() const;
  /// A string that must be one of `choices` (with a "did you mean" on a close miss).
  std::string as_choice(std::initializer_list<std::string_view> choices) const;

  // ---- Shorthands for map fields (required / optional with fallback) --------------
  double quantity(std::string_view key, Dimension dim) const;  ///< [SI]
  double quantity_or(std::string_view key, Dimension dim, double fallback) const;
  std::optional<double> optional_quantity(std::string_view key, Dimension dim) const;
  int integer(std::string_view key, int min = std::numeric_limits<int>::min(),
              int max = std::numeric_limits<int>::max()) const;
  int integer_or(std::string_view key, int fallback, int min = std::numeric_limits<int>::min(),
                 int max = std::numeric_limits<int>::max()) const;
  bool boolean_or(std::string_view key, bool fallback) const;
  std::string string(std::string_view key) const;
  std::string string_or(std::string_view key, std::string_view fallback) const;

  /// The underlying yaml-cpp node, for anything the accessors do not cover.
  const YAML::Node& raw() const { return node_; }

 private:
  friend class YamlDoc;
  YamlNode(std::shared_ptr<const std::string> source, YAML::Node node, std::string path,
           int fallback_line);
  YamlNode child(const YAML::Node& value, std::string path) const;
  YamlNode value_of(const YAML::const_iterator& entry) const;

  std::shared_ptr<const std::string> source_;
  YAML::Node node_;
  std::string path_;
  int line_ = 0;
};

/// A parsed YAML document. Syntax errors throw InputError "FILE:LINE: YAML syntax error
/// at column C: ...".
class YamlDoc {
 public:
  /// Reads and parses a file; a missing or unreadable file throws InputError naming it.
  static YamlDoc from_file(const std::string& path);
  /// Parses `text`; `source_name` stands for the file name in messages.
  static YamlDoc from_string(const std::string& text, const std::string& source_name);

  /// The root node (path ""). An empty document gives a null root.
  YamlNode root() const;
  const std::string& source() const { return *source_; }

 private:
  YamlDoc(std::shared_ptr<const std::string> source, YAML::Node root)
      : source_(std::move(source)), root_(std::move(root)) {}
  std::shared_ptr<const std::string> source_;
  YAML::Node root_;
};

/// The candidate closest to `word` (case-insensitive edit distance <= max(1, |word|/3)),
/// for "did you mean" hints; nullopt when none is close.
std::optional<std::string> closest_match(std::string_view word,
                                         const std::vector<std::string>& candidates);

// ---- Robot config ----------------------------------------------------------------

/// Source name used in messages for the embedded paper robot.
inline constexpr const char* kEmbeddedPaperRobotSource = "configs/paper_robot.yaml (embedded)";

/// Reads a robot from a YAML map node (the document root, or e.g. the `robot:` key of a
/// study file) and validates it (Robot constructor). Errors name file, line and key.
RobotSpec parse_robot_node(const YamlNode& node);

/// Parses robot YAML text (schema: configs/paper_robot.yaml) and validates it.
/// @param source_name  names the text in messages, e.g. its file path.
RobotSpec parse_robot_yaml(const std::string& text, const std::string& source_name);

/// Reads and validates a robot config file.
RobotSpec load_robot_file(const std::string& path);

/// The robot of a config file; an empty path gives the embedded paper robot
/// (configs/paper_robot.yaml compiled in, equal to paper_robot_spec()).
Robot load_robot(const std::string& path_or_empty);

/// YAML text of `spec` in the robot config schema, all values SI and written exactly,
/// so that parse_robot_yaml(emit_robot_yaml(s), ...) reproduces s bit for bit. Used to
/// record the resolved robot as provenance. Does not validate.
std::string emit_robot_yaml(const RobotSpec& spec);

}  // namespace vcmap
