// Shared helpers of the grid tests (study_config_test, grid_engine_test, ik_study_test):
// loading study text, the message of a config error, running an engine into rows,
// bitwise equality of rows, and the check that rows do not depend on the run's order.
#pragma once

#include <gtest/gtest.h>

#include <cstring>
#include <map>
#include <mutex>
#include <string>
#include <vector>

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

/// The rows of `e` are those of `ref` (a run over every row) to the bit whatever ran
/// before them: each of `singles` alone (compute_row: no cache, its chain of row starts
/// solved again), every row in reverse order and the rows `subset` alone (a resumed run),
/// on both backends with 2 threads.
inline void expect_rows_independent_of_order(const Engine& e, const std::map<std::size_t, RowResult>& ref,
                                             const std::vector<std::size_t>& singles,
                                             const std::vector<std::size_t>& subset) {
  for (std::size_t row : singles) {
    RowResult single;
    e.compute_row(row, &single);
    EXPECT_TRUE(bitwise_equal(single, ref.at(row))) << "row " << row << " alone";
  }
  for (Backend b : {Backend::tbb, Backend::openmp}) {
    std::vector<std::size_t> rows(ref.size());
    for (std::size_t r = 0; r < rows.size(); ++r) rows[r] = rows.size() - 1 - r;
    std::map<std::size_t, RowResult> got;
    std::mutex m;
    EngineOptions o;
    o.backend = b;
    o.threads = 2;
    auto keep = [&](const RowResult& r) {
      std::lock_guard<std::mutex> lock(m);
      got.emplace(r.row, r);
    };
    e.run(rows, o, keep);
    ASSERT_EQ(got.size(), ref.size());
    for (const auto& [row, r] : ref) EXPECT_TRUE(bitwise_equal(r, got.at(row))) << "row " << row << " reversed";
    got.clear();
    e.run(subset, o, keep);
    ASSERT_EQ(got.size(), subset.size());
    for (const auto& [row, r] : got) EXPECT_TRUE(bitwise_equal(r, ref.at(row))) << "row " << row << " of a subset";
  }
}

}  // namespace vcmap::grid::testing
