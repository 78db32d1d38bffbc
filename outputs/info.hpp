// `vcmap info out.h5`: what a study file holds, as a struct and as text. Reads finished
// files and interrupted `.partial` ones; never prints.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "outputs/study_writer.hpp"

namespace vcmap::out {

/// One grid axis of a study file.
struct AxisInfo {
  std::string name;
  std::size_t size = 0;
  double min = 0.0, max = 0.0;  ///< [units]
  std::string units, long_name;
};

/// One data variable of a study file.
struct VariableInfo {
  std::string name;
  Variable::Type type = Variable::Type::f64;
  std::vector<std::string> dims;   ///< axes then trailing dimensions
  std::vector<std::size_t> shape;
  std::string units, long_name;
};

/// Points of done rows with one status value.
struct StatusCount {
  std::int64_t value = 0;
  std::string meaning;   ///< from flag_meanings, or "unknown"
  std::size_t count = 0;
};

struct StudyInfo {
  std::filesystem::path file;      ///< the file read (may be the .partial)
  bool partial = false;            ///< an unfinished run (name ends in .partial)
  Attributes attributes;           ///< global attributes, in creation order
  std::vector<AxisInfo> axes;
  std::vector<TrailingDim> trailing;
  std::vector<VariableInfo> variables;
  std::size_t rows_total = 0, rows_done = 0;
  std::size_t points_total = 0, points_done = 0;
  std::string status_variable;     ///< empty when the file has none
  std::vector<StatusCount> status_counts;  ///< over done rows, ascending value, non-zero counts
  /// Rows marked done whose status cannot be read back (missing, or failing their
  /// checksum): damaged; a resume recomputes them. Not in status_counts.
  std::size_t rows_damaged = 0;
  /// Studies of a robot with limits (a `feasible` variable): points of done rows that
  /// converged (IK: are reachable) and are feasible; -1 without such a variable.
  long long converged_feasible = -1;
  bool ik_status = false;  ///< the status meanings are the IK's (converged = reachable)
  bool mask_damaged = false;  ///< the done mask fails its checksum (StudyState::mask_damaged)
  std::uintmax_t file_bytes = 0;
};

struct InfoOptions {
  std::string status_variable = "status";  ///< uint8 variable with flag_values/flag_meanings
  std::size_t config_lines = 12;           ///< lines of config_yaml shown by format_info
};

/// Reads `path` (or, when it does not exist, `path.partial`). Memory: one row of the
/// status variable at a time. Throws OutputError / H5Error naming the file.
StudyInfo read_info(const std::filesystem::path& path, const InfoOptions& options = {});

/// The multi-line report printed by `vcmap info`.
std::string format_info(const StudyInfo& info, const InfoOptions& options = {});

}  // namespace vcmap::out
