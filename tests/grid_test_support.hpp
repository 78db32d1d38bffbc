// Shared helpers of the grid tests (study_config_test, grid_engine_test, ik_study_test):
// loading study text, the message of a config error, running an engine into rows, and
// bitwise equality of rows.
#pragma once

#include <cstring>
#include <map>
#include <string>

#include "grids/engine.hpp"
#include "grids/study.hpp"

namespace vcmap::grid::testing {

/// The message of the InputError thrown by loading `text` as "bad.yaml", or "" if none.
inline std::string error_of(const std::string& text) {
  try {
    load_study_yaml(text, "bad.yaml");
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

/// Rows of a run over every row, by row index.
inline std::map<std::size_t, RowResult> run_rows(const Engine& e, Backend b, int threads,
                                                 RunSummary* summary = nullptr) {
  std::map<std::size_t, RowResult> rows;
  EngineOptions o;
  o.backend = b;
  o.threads = threads;
  const RunSummary s = e.run_all(o, [&](const RowResult& r) { rows[r.row] = r; });
  if (summary) *summary = s;
  return rows;
}

/// Same columns, same bytes (NaN payloads included).
inline bool bitwise_equal(const RowResult& a, const RowResult& b) {
  if (a.columns.size() != b.columns.size()) return false;
  for (std::size_t v = 0; v < a.columns.size(); ++v) {
    const auto& x = a.columns[v];
    const auto& y = b.columns[v];
    if (x.f64.size() != y.f64.size() || x.u8 != y.u8 || x.i32 != y.i32) return false;
    if (!x.f64.empty() && std::memcmp(x.f64.data(), y.f64.data(), 8 * x.f64.size()) != 0) return false;
  }
  return true;
}

}  // namespace vcmap::grid::testing
