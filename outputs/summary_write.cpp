// SUMMARY.h5 (docs/hdf5-layout.md §14), the CSV table and the Pareto front of a
// StudySummary (outputs/summary.hpp).
#include <hdf5_hl.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numeric>
#include <sstream>
#include <system_error>
#include <unistd.h>

#include "outputs/h5.hpp"
#include "outputs/summary.hpp"
#include "vcmap/version.hpp"

namespace vcmap::out {

namespace fs = std::filesystem;
using h5::check;
using h5::check_id;

namespace {

constexpr std::int64_t kInt64Fill = -9223372036854775806LL;  // netCDF's NC_FILL_INT64

std::string number(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

std::string short_number(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

using h5::dataset_plist;

struct Writer {
  const StudySummary& s;
  std::string file;
  h5::File f;
  std::vector<h5::Dataset> scales;
  std::vector<hsize_t> dims;

  void create() {
    const std::string at = h5::where(file);
    h5::PropList fcpl = h5::make_plist(H5P_FILE_CREATE, at);
    check(H5Pset_link_creation_order(fcpl, H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED),
          "tracking link creation order", at);
    check(H5Pset_attr_creation_order(fcpl, H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED),
          "tracking attribute creation order", at);
    h5::PropList fapl = h5::file_access(at);
    f = h5::File(check_id(H5Fcreate(file.c_str(), H5F_ACC_TRUNC, fcpl, fapl), "creating the file", at));
  }

  void attributes(const std::string& pareto_axes) {
    const std::string at = h5::where(file);
    std::string reduced;
    for (const auto& r : s.reduced_axes) reduced += (reduced.empty() ? "" : ",") + r;
    h5::write_attribute(f, "title", "design summary of " + (s.study_name.empty() ? s.source.string() : s.study_name),
                        at);
    h5::write_attribute(f, "Conventions", std::string("CF-1.8"), at);
    h5::write_attribute(f, "source", s.source.string(), at);
    h5::write_string_attr(f, "source_study_name", s.study_name, at);
    h5::write_attribute(f, "reduced_axes", reduced, at);
    h5::write_attribute(f, "volume_method", s.volume_method, at);
    h5::write_string_attr(f, "volume_note", s.volume_note, at);
    h5::write_attribute(f, "vcmap_version", std::string(VCMAP_VERSION), at);
    h5::write_attribute(f, "summary_kind", s.kind, at);
    h5::write_string_attr(f, "pareto_axes", pareto_axes, at);
  }

  void coordinates() {
    for (const auto& a : s.axes) {
      const std::string w = h5::where(file, a.name);
      h5::PropList dcpl = dataset_plist(w);
      h5::Dataspace space = h5::make_space({a.values.size()}, w);
      h5::Dataset ds(check_id(H5Dcreate2(f, a.name.c_str(), H5T_IEEE_F64LE, space, H5P_DEFAULT, dcpl, H5P_DEFAULT),
                              "creating coordinate dataset", w));
      check(H5Dwrite(ds, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, a.values.data()), "writing", w);
      check(H5DSset_scale(ds, a.name.c_str()), "making a dimension scale", w);
      h5::write_string_attr(ds, "units", a.units, w);
      h5::write_string_attr(ds, "long_name", a.long_name, w);
      scales.push_back(std::move(ds));
      dims.push_back(a.values.size());
    }
  }

  /// One variable over the kept axes: float64 (NaN fill), int64 or uint8 (flags).
  h5::Dataset variable(const std::string& name, hid_t file_type, hid_t mem_type, const void* fill, const void* data,
                       std::string_view where) {
    h5::PropList dcpl = dataset_plist(where);
    check(H5Pset_fill_value(dcpl, mem_type, fill), "setting the fill value", where);
    h5::Dataspace space = h5::make_space(dims, where);
    h5::Dataset ds(check_id(H5Dcreate2(f, name.c_str(), file_type, space, H5P_DEFAULT, dcpl, H5P_DEFAULT),
                            "creating dataset", where));
    check(H5Dwrite(ds, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data), "writing", where);
    for (std::size_t i = 0; i < scales.size(); ++i)
      check(H5DSattach_scale(ds, scales[i], static_cast<unsigned>(i)), "attaching a dimension scale", where);
    h5::write_scalar_attribute(ds, "_FillValue", mem_type, fill, where);
    return ds;
  }

  void data(const SummaryVariable& v) {
    const std::string w = h5::where(file, v.name);
    h5::Dataset ds;
    if (v.int64) {
      std::vector<std::int64_t> n(v.values.size());
      std::transform(v.values.begin(), v.values.end(), n.begin(), [](double x) { return static_cast<std::int64_t>(x); });
      ds = variable(v.name, H5T_STD_I64LE, H5T_NATIVE_INT64, &kInt64Fill, n.data(), w);
    } else {
      const double nan = std::numeric_limits<double>::quiet_NaN();
      ds = variable(v.name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, &nan, v.values.data(), w);
    }
    h5::write_attribute(ds, "units", v.units, w);
    h5::write_attribute(ds, "long_name", v.long_name, w);
    h5::write_attribute(ds, "better", v.better, w);
  }

  void pareto(const std::vector<std::uint8_t>& front, const std::string& axes) {
    const std::string w = h5::where(file, "pareto");
    const std::uint8_t fill = 255;
    h5::Dataset ds = variable("pareto", H5T_STD_U8LE, H5T_NATIVE_UINT8, &fill, front.data(), w);
    h5::write_attribute(ds, "long_name", "on the Pareto front of " + axes + " (not dominated)", w);
    h5::write_attribute(ds, "flag_values", std::vector<std::uint8_t>{0, 1}, w);
    h5::write_attribute(ds, "flag_meanings", std::string("dominated non_dominated"), w);
    h5::write_attribute(ds, "better", std::string("none"), w);
    h5::write_attribute(ds, "pareto_axes", axes, w);
  }
};

}  // namespace

void write_summary(const StudySummary& s, const fs::path& path, bool force, const std::vector<std::uint8_t>& pareto,
                   const std::string& pareto_axes) {
  if (!force && fs::exists(path))
    throw OutputError("'" + path.string() + "' exists: pass --force to replace it");
  if (!pareto.empty() && pareto.size() != s.combinations())
    throw OutputError("write_summary: pareto has " + std::to_string(pareto.size()) + " entries for " +
                      std::to_string(s.combinations()) + " combinations");
  const fs::path tmp = path.string() + ".partial";
  auto guard = h5::lock();
  h5::silence_errors();
  try {
    Writer w{s, tmp.string(), {}, {}, {}};
    w.create();
    w.attributes(pareto.empty() ? std::string() : pareto_axes);
    w.coordinates();
    for (const auto& v : s.variables) w.data(v);
    if (!pareto.empty()) w.pareto(pareto, pareto_axes);
    w.scales.clear();
    w.f.close(h5::where(tmp.string()));
  } catch (...) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw;
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw OutputError("cannot rename '" + tmp.string() + "' to '" + path.string() + "': " + ec.message());
  }
}

std::vector<std::uint8_t> pareto_front(const StudySummary& s, const std::string& x, const std::string& y) {
  const SummaryVariable* v[2] = {s.find(x), s.find(y)};
  const std::string names[2] = {x, y};
  for (int k = 0; k < 2; ++k) {
    if (!v[k]) {
      std::string have;
      for (const auto& var : s.variables)
        if (var.better != "none") have += (have.empty() ? "" : ", ") + var.name;
      throw OutputError("--pareto: unknown variable '" + names[k] + "'; the summary has: " + have);
    }
    if (v[k]->better == "none")
      throw OutputError("--pareto: variable '" + names[k] + "' has better=none (no sense to optimise)");
  }
  // Both senses turned into "higher is better"; sweep by x descending, y descending.
  const std::size_t n = s.combinations();
  const double sx = v[0]->better == "higher" ? 1.0 : -1.0, sy = v[1]->better == "higher" ? 1.0 : -1.0;
  std::vector<std::size_t> order;
  for (std::size_t i = 0; i < n; ++i)
    if (!std::isnan(v[0]->values[i]) && !std::isnan(v[1]->values[i])) order.push_back(i);
  auto X = [&](std::size_t i) { return sx * v[0]->values[i]; };
  auto Y = [&](std::size_t i) { return sy * v[1]->values[i]; };
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return X(a) != X(b) ? X(a) > X(b) : Y(a) > Y(b); });
  std::vector<std::uint8_t> front(n, 0);
  double best = -std::numeric_limits<double>::infinity();  // best y of strictly larger x
  for (std::size_t g = 0; g < order.size();) {
    std::size_t e = g;
    while (e < order.size() && X(order[e]) == X(order[g])) ++e;
    const double top = Y(order[g]);  // the group's largest y (sorted)
    for (std::size_t k = g; k < e; ++k)
      if (Y(order[k]) == top && top > best) front[order[k]] = 1;
    best = std::max(best, top);
    g = e;
  }
  return front;
}

std::string combination_label(const StudySummary& s, std::size_t c) {
  std::vector<std::string> parts(s.axes.size());
  for (std::size_t a = s.axes.size(); a-- > 0;) {
    const auto& ax = s.axes[a];
    parts[a] = ax.name + "=" + short_number(ax.values[c % ax.values.size()]) + (ax.units.empty() ? "" : " " + ax.units);
    c /= ax.values.size();
  }
  std::string out;
  for (const auto& p : parts) out += (out.empty() ? "" : ", ") + p;
  return out.empty() ? "(none)" : out;
}

std::string summary_csv(const StudySummary& s, const std::vector<std::uint8_t>& pareto) {
  std::ostringstream o;
  std::vector<std::string> head;
  for (const auto& a : s.axes) head.push_back(a.name);
  for (const auto& v : s.variables) head.push_back(v.name);
  if (!pareto.empty()) head.emplace_back("pareto");
  auto line = [&o](const std::vector<std::string>& cells) {
    for (std::size_t i = 0; i < cells.size(); ++i) o << (i ? "," : "") << cells[i];
    o << "\n";
  };
  line(head);
  for (std::size_t c = 0; c < s.combinations(); ++c) {
    std::vector<std::string> cells(s.axes.size());
    std::size_t r = c;
    for (std::size_t a = s.axes.size(); a-- > 0;) {
      cells[a] = number(s.axes[a].values[r % s.axes[a].values.size()]);
      r /= s.axes[a].values.size();
    }
    for (const auto& v : s.variables)
      cells.push_back(v.int64 ? std::to_string(static_cast<long long>(v.values[c])) : number(v.values[c]));
    if (!pareto.empty()) cells.push_back(std::to_string(pareto[c]));
    line(cells);
  }
  return o.str();
}

}  // namespace vcmap::out
