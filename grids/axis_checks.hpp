// Checks of grid-axis values of the study loader (grids/study.cpp, every kind): an axis
// is a coordinate of the output file, so its values must be distinct (a repeated value is
// the same point computed twice and makes selecting by value ambiguous), and a
// linspace/logspace of several values must span a range.
#pragma once

#include <algorithm>
#include <numeric>
#include <string>
#include <vector>

#include "core/model/config.hpp"
#include "core/model/units.hpp"

namespace vcmap::grid {

/// Throws at `spec` when a `key` ([start, stop, count]) has count > 1 and start == stop:
/// that would be `count` identical coordinates.
inline void check_spacing(const YamlNode& spec, const std::string& key, double start, double stop, int count,
                          const std::string& start_text, const std::string& stop_text) {
  if (count > 1 && start == stop) {
    spec.fail(key + " [" + start_text + ", " + stop_text + ", " + std::to_string(count) +
              "] is degenerate: start equals stop, so the " + std::to_string(count) +
              " values would all be equal: expected start != stop, or count 1 (one value)");
  }
}

/// Index pairs (first, second) of the first repeated tuple of `columns` (all of one
/// length), in order of the second occurrence; {0, 0} when all tuples are distinct.
inline std::pair<std::size_t, std::size_t> first_repeat(const std::vector<std::vector<double>>& columns) {
  const std::size_t n = columns.empty() ? 0 : columns.front().size();
  std::vector<std::size_t> order(n);
  std::iota(order.begin(), order.end(), std::size_t{0});
  auto less = [&](std::size_t a, std::size_t b) {
    for (const auto& c : columns) {
      if (c[a] != c[b]) return c[a] < c[b];
    }
    return a < b;
  };
  std::sort(order.begin(), order.end(), less);
  std::pair<std::size_t, std::size_t> best{0, 0};
  for (std::size_t k = 1; k < n; ++k) {
    const std::size_t a = order[k - 1], b = order[k];
    bool same = true;
    for (const auto& c : columns) same = same && c[a] == c[b];
    if (same && (best.second == 0 || b < best.second)) best = {a, b};
  }
  return best;
}

/// Throws when `values` (of an axis named `name`, in SI `unit`) repeats a value; the
/// message names both positions (1-based) and the value. `node` is the values list; for
/// a YAML list the error points at the repeated item's line.
inline void check_distinct(const YamlNode& node, const std::string& name, const std::vector<double>& values,
                           const std::string& unit) {
  const auto [first, second] = first_repeat({values});
  if (second == 0) return;
  const YamlNode at = node.is_list() && node.size() == values.size() ? node.item(second) : node;
  at.fail("value " + std::to_string(second + 1) + " of " + name + " = " + format_exact(values[second]) +
          (unit.empty() ? "" : " " + unit) + " repeats value " + std::to_string(first + 1) +
          ": expected distinct values along an axis (each is a coordinate of the output)");
}

}  // namespace vcmap::grid
