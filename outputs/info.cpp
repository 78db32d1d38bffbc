#include "outputs/info.hpp"

#include <algorithm>
#include <cstdio>
#include <map>
#include <sstream>

namespace vcmap::out {

namespace fs = std::filesystem;

namespace {

std::string fmt(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

std::string shape_text(const std::vector<std::string>& dims, const std::vector<std::size_t>& shape) {
  std::string s = "[";
  for (std::size_t i = 0; i < shape.size(); ++i) {
    if (i) s += ", ";
    s += (i < dims.size() && !dims[i].empty() ? dims[i] : "?") + "=" + std::to_string(shape[i]);
  }
  return s + "]";
}

std::string percent(std::size_t a, std::size_t b) {
  if (b == 0) return "-";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f%%", 100.0 * static_cast<double>(a) / static_cast<double>(b));
  return buf;
}

std::vector<std::string> words(const std::string& s) {
  std::vector<std::string> out;
  std::istringstream in(s);
  for (std::string w; in >> w;) out.push_back(w);
  return out;
}

/// Points of done rows with status 0 and feasible == 1 (studies of a robot with limits).
/// Damaged rows are left out (read_info counts them).
void count_feasible(const StudyState& state, const StudySchema& s, const std::string& status, StudyInfo* info) {
  const auto it = std::find_if(s.variables.begin(), s.variables.end(),
                               [](const Variable& v) { return v.name == "feasible"; });
  if (it == s.variables.end() || s.values_per_point(*it) != 1) return;
  RowReader st(state.file, status), fe(state.file, "feasible");
  long long n = 0;
  for (std::size_t row = 0; row < state.done.size(); ++row) {
    if (!state.done[row]) continue;
    try {
      const std::vector<double> a = st.row(row).values, b = fe.row(row).values;
      for (std::size_t j = 0; j < a.size() && j < b.size(); ++j) n += (a[j] == 0 && b[j] == 1);
    } catch (const H5Error&) {
    }
  }
  info->converged_feasible = n;
}

}  // namespace

StudyInfo read_info(const fs::path& path, const InfoOptions& options) {
  StudyState state = read_state(path);
  StudyInfo info;
  info.file = state.file;
  info.partial = state.file.extension() == ".partial";
  info.file_bytes = fs::file_size(state.file);
  const StudySchema& s = state.schema;
  info.attributes = s.attributes;
  for (const auto& a : s.axes) {
    const auto [lo, hi] = std::minmax_element(a.values.begin(), a.values.end());
    info.axes.push_back({a.name, a.values.size(), *lo, *hi, a.units, a.long_name});
  }
  info.trailing = s.trailing;
  for (const auto& v : s.variables) {
    VariableInfo vi{v.name, v.type, {}, {}, v.units, v.long_name};
    for (const auto& a : s.axes) {
      vi.dims.push_back(a.name);
      vi.shape.push_back(a.values.size());
    }
    for (const auto& t : v.trailing) {
      vi.dims.push_back(t);
      vi.shape.push_back(s.trailing_dim(t).length());
    }
    info.variables.push_back(std::move(vi));
  }
  info.rows_total = s.row_count();
  info.rows_done = state.rows_done;
  info.mask_damaged = state.mask_damaged;
  info.points_total = s.point_count();
  info.points_done = state.rows_done * s.row_length();

  const auto it = std::find_if(s.variables.begin(), s.variables.end(),
                               [&](const Variable& v) { return v.name == options.status_variable; });
  if (it != s.variables.end() && s.values_per_point(*it) == 1) {
    info.status_variable = it->name;
    std::vector<std::string> meanings;
    std::vector<std::int64_t> values;
    for (const auto& [k, value] : it->extra_attrs) {
      if (k == "flag_meanings" && std::holds_alternative<std::string>(value))
        meanings = words(std::get<std::string>(value));
      if (k == "flag_values")
        std::visit(
            [&](const auto& v) {
              using T = std::decay_t<decltype(v)>;
              if constexpr (std::is_same_v<T, std::string>) {
              } else if constexpr (std::is_arithmetic_v<T>) {
                values.push_back(static_cast<std::int64_t>(v));
              } else {
                for (auto x : v) values.push_back(static_cast<std::int64_t>(x));
              }
            },
            value);
    }
    std::map<std::int64_t, std::size_t> counts;
    RowReader reader(state.file, it->name);
    for (std::size_t row = 0; row < state.done.size(); ++row) {
      if (!state.done[row]) continue;
      try {
        for (double v : reader.row(row).values) ++counts[static_cast<std::int64_t>(v)];
      } catch (const H5Error&) {
        ++info.rows_damaged;  // what --resume recomputes: said, not fatal
      }
    }
    for (const auto& [value, count] : counts) {
      std::string meaning = "unknown";
      for (std::size_t i = 0; i < values.size() && i < meanings.size(); ++i)
        if (values[i] == value) meaning = meanings[i];
      if (value == static_cast<std::int64_t>(fill_value(it->type))) meaning = "not_written";
      info.status_counts.push_back({value, meaning, count});
    }
    info.ik_status = std::find(meanings.begin(), meanings.end(), "unreachable") != meanings.end();
    count_feasible(state, s, it->name, &info);
  }
  return info;
}

std::string format_info(const StudyInfo& info, const InfoOptions& options) {
  std::ostringstream o;
  o << "file: " << info.file.string() << " (" << info.file_bytes << " bytes"
    << (info.partial ? ", unfinished run: resume it to complete" : "") << ")\n";

  const AttrValue* config = nullptr;
  o << "attributes:\n";
  for (const auto& [name, value] : info.attributes) {
    if (name == "config_yaml") {
      config = &value;
      continue;
    }
    std::string text = to_string(value);
    if (const auto nl = text.find('\n'); nl != std::string::npos) text = text.substr(0, nl) + " ...";
    if (text.size() > 100) text = text.substr(0, 97) + "...";
    o << "  " << name << ": " << text << "\n";
  }
  if (config && std::holds_alternative<std::string>(*config)) {
    const std::string& yaml = std::get<std::string>(*config);
    std::istringstream in(yaml);
    std::vector<std::string> lines;
    for (std::string line; std::getline(in, line);) lines.push_back(line);
    o << "config_yaml (" << lines.size() << " lines):\n";
    for (std::size_t i = 0; i < lines.size() && i < options.config_lines; ++i) o << "  | " << lines[i] << "\n";
    if (lines.size() > options.config_lines) o << "  | ... (" << lines.size() - options.config_lines << " more lines)\n";
  }

  o << "axes (the last one is the row):\n";
  for (const auto& a : info.axes) {
    o << "  " << a.name << ": " << a.size << " values";
    if (a.size > 1) o << " from " << fmt(a.min) << " to " << fmt(a.max);
    else o << " = " << fmt(a.min);
    if (!a.units.empty()) o << " " << a.units;
    if (!a.long_name.empty()) o << "  (" << a.long_name << ")";
    o << "\n";
  }
  if (!info.trailing.empty()) {
    o << "trailing dimensions:\n";
    for (const auto& t : info.trailing) {
      o << "  " << t.name << ": " << t.length();
      if (!t.labels.empty()) {
        o << " labels";
        for (const auto& l : t.labels) o << " " << l;
      } else if (!t.coords.empty()) {
        o << " values from " << fmt(t.coords.front()) << " to " << fmt(t.coords.back());
        if (!t.units.empty()) o << " " << t.units;
      }
      o << "\n";
    }
  }
  o << "variables:\n";
  for (const auto& v : info.variables) {
    o << "  " << v.name << " " << type_name(v.type) << " " << shape_text(v.dims, v.shape);
    if (!v.units.empty()) o << " " << v.units;
    if (!v.long_name.empty()) o << "  (" << v.long_name << ")";
    o << "\n";
  }
  o << "completion: " << info.rows_done << " / " << info.rows_total << " rows (" << info.points_done << " / "
    << info.points_total << " points, " << percent(info.rows_done, info.rows_total) << ")\n";
  if (info.mask_damaged)
    o << "damaged: the done mask fails its checksum; rows counted as done where every variable holds them\n";
  if (info.rows_damaged)
    o << "damaged: " << info.rows_damaged << " rows marked done cannot be read back (missing or failing their "
      << "checksum); a resume recomputes them\n";
  if (!info.status_variable.empty()) {
    o << "status of written points (" << info.status_variable << "):\n";
    std::size_t failed = 0;
    for (const auto& c : info.status_counts) {
      o << "  " << c.value << " " << c.meaning << ": " << c.count << " (" << percent(c.count, info.points_done)
        << ")\n";
      if (c.value != 0) failed += c.count;
    }
    o << "  failed (status != 0): " << failed << " of " << info.points_done << "\n";
    if (info.converged_feasible >= 0) {
      const auto n = static_cast<std::size_t>(info.converged_feasible);
      o << "  " << (info.ik_status ? "reachable and feasible" : "converged and feasible") << " (limits): " << n
        << " of " << info.points_done << " (" << percent(n, info.points_done) << ")\n";
    }
  }
  return o.str();
}

}  // namespace vcmap::out
