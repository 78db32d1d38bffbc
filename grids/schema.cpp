#include "grids/schema.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <set>
#include <type_traits>

namespace vcmap::grid {

namespace {

std::string number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

template <class T>
std::string join_numbers(const std::vector<T>& values) {
  std::string s = "[";
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (i) s += ", ";
    if constexpr (std::is_floating_point_v<T>)
      s += number(values[i]);
    else
      s += std::to_string(values[i]);
  }
  return s + "]";
}

std::string joined(const std::vector<std::string>& names) {
  std::string s;
  for (const auto& n : names) s += (s.empty() ? "" : ", ") + n;
  return s.empty() ? std::string("(none)") : s;
}

/// Attributes of a variable that the writers set themselves.
bool is_reserved_var_attr(const std::string& name) {
  return name == "units" || name == "long_name" || name == "_FillValue" || name == "CLASS" ||
         name == "NAME" || name == "DIMENSION_LIST" || name == "REFERENCE_LIST";
}

}  // namespace

// ---------------------------------------------------------------------------------------
// Attributes

const AttrValue* find_attribute(const Attributes& attrs, std::string_view name) {
  for (const auto& [key, value] : attrs)
    if (key == name) return &value;
  return nullptr;
}

void set_attribute(Attributes* attrs, const std::string& name, AttrValue value) {
  for (auto& [key, v] : *attrs)
    if (key == name) {
      v = std::move(value);
      return;
    }
  attrs->emplace_back(name, std::move(value));
}

std::string to_string(const AttrValue& value) {
  return std::visit(
      [](const auto& v) -> std::string {
        using T = std::decay_t<decltype(v)>;
        if constexpr (std::is_same_v<T, std::string>)
          return v;
        else if constexpr (std::is_same_v<T, double>)
          return number(v);
        else if constexpr (std::is_same_v<T, std::int64_t>)
          return std::to_string(v);
        else
          return join_numbers(v);
      },
      value);
}

// ---------------------------------------------------------------------------------------
// Types

const char* type_name(ValueType type) {
  switch (type) {
    case ValueType::f64: return "f64";
    case ValueType::u8: return "u8";
    case ValueType::u32: return "u32";
    case ValueType::i32: return "i32";
  }
  return "?";
}

double fill_value(ValueType type) {
  switch (type) {
    case ValueType::f64: return std::numeric_limits<double>::quiet_NaN();
    case ValueType::u8: return 255.0;
    case ValueType::u32: return 4294967295.0;
    case ValueType::i32: return -2147483647.0;
  }
  return 0.0;
}

std::size_t type_bytes(ValueType type) {
  switch (type) {
    case ValueType::f64: return 8;
    case ValueType::u8: return 1;
    case ValueType::u32: return 4;
    case ValueType::i32: return 4;
  }
  return 8;
}

// ---------------------------------------------------------------------------------------
// Schema

std::size_t TrailingDim::length() const {
  if (!labels.empty()) return labels.size();
  if (!coords.empty()) return coords.size();
  return size;
}

std::size_t StudySchema::row_length() const { return axes.empty() ? 0 : axes.back().values.size(); }

std::size_t StudySchema::row_count() const {
  std::size_t n = 1;
  for (std::size_t i = 0; i + 1 < axes.size(); ++i) n *= axes[i].values.size();
  return n;
}

std::size_t StudySchema::point_count() const { return row_count() * row_length(); }

std::size_t StudySchema::values_per_point(const Variable& v) const {
  std::size_t n = 1;
  for (const auto& t : v.trailing) n *= trailing_dim(t).length();
  return n;
}

std::size_t StudySchema::bytes_per_point() const {
  std::size_t b = 0;
  for (const Variable& v : variables) b += values_per_point(v) * type_bytes(v.type);
  return b;
}

int StudySchema::index(std::string_view name) const {
  for (std::size_t i = 0; i < variables.size(); ++i)
    if (variables[i].name == name) return static_cast<int>(i);
  return -1;
}

std::size_t StudySchema::variable_index(std::string_view name) const {
  const int i = index(name);
  if (i >= 0) return static_cast<std::size_t>(i);
  std::vector<std::string> names;
  for (const auto& v : variables) names.push_back(v.name);
  throw OutputError("no variable '" + std::string(name) + "' in the study; variables: " + joined(names));
}

const TrailingDim& StudySchema::trailing_dim(std::string_view name) const {
  for (const auto& t : trailing)
    if (t.name == name) return t;
  std::vector<std::string> names;
  for (const auto& t : trailing) names.push_back(t.name);
  throw OutputError("no trailing dimension '" + std::string(name) + "'; trailing dimensions: " + joined(names));
}

void StudySchema::validate() const {
  std::set<std::string> names{kDoneName, kConnectivityName};
  auto check_name = [&](const std::string& name, const char* what) {
    if (name.empty()) throw OutputError(std::string(what) + " with an empty name");
    if (name.find('/') != std::string::npos || name.find('.') == 0)
      throw OutputError(std::string(what) + " name '" + name + "' must not contain '/' or start with '.'");
    if (!names.insert(name).second)
      throw OutputError(std::string(what) + " name '" + name +
                        "' is already used (axis, trailing dimension, variable, or reserved: done, polyline_connectivity)");
  };
  if (axes.empty()) throw OutputError("a study needs at least one axis");
  for (const auto& a : axes) {
    check_name(a.name, "axis");
    if (a.values.empty()) throw OutputError("axis '" + a.name + "' has no values");
    for (std::size_t i = 0; i < a.values.size(); ++i)
      if (!std::isfinite(a.values[i]))
        throw OutputError("axis '" + a.name + "' value " + std::to_string(i) + " is not finite");
  }
  for (const auto& t : trailing) {
    check_name(t.name, "trailing dimension");
    if (!t.labels.empty() && !t.coords.empty())
      throw OutputError("trailing dimension '" + t.name + "' has both labels and coords; give one");
    const std::size_t given = !t.labels.empty() ? t.labels.size() : t.coords.size();
    if (given && t.size && t.size != given)
      throw OutputError("trailing dimension '" + t.name + "' has size " + std::to_string(t.size) + " but " +
                        std::to_string(given) + " labels/coords");
    if (t.length() == 0) throw OutputError("trailing dimension '" + t.name + "' has length 0");
    for (double c : t.coords)
      if (!std::isfinite(c)) throw OutputError("trailing dimension '" + t.name + "' has a non-finite coordinate");
  }
  for (const auto& v : variables) {
    check_name(v.name, "variable");
    std::set<std::string> used;
    for (const auto& t : v.trailing) {
      trailing_dim(t);  // throws if unknown
      if (!used.insert(t).second)
        throw OutputError("variable '" + v.name + "' uses dimension '" + t +
                          "' twice; xarray cannot index repeated dimensions: declare two trailing dims");
    }
    for (const auto& [k, value] : v.extra_attrs)
      if (is_reserved_var_attr(k))
        throw OutputError("variable '" + v.name + "': attribute '" + k + "' is set by the writer");
    std::size_t chunk = type_bytes(v.type) * row_length() * values_per_point(v);
    if (chunk >= (std::size_t{1} << 32))
      throw OutputError("variable '" + v.name + "': one row is " + std::to_string(chunk) +
                        " bytes, over HDF5's 4 GiB chunk limit; make the last axis shorter");
  }
  for (const auto& [k, value] : attributes)
    if (k == kGridAxesAttr) throw OutputError(std::string("global attribute '") + kGridAxesAttr + "' is set by the writer");
}

// ---------------------------------------------------------------------------------------
// Row buffers

void Column::assign(ValueType t, std::size_t count) {
  type = t;
  switch (t) {
    case ValueType::f64: f64.assign(count, std::numeric_limits<double>::quiet_NaN()); break;
    case ValueType::u8: u8.assign(count, 255); break;
    case ValueType::u32: u32.assign(count, 4294967295u); break;
    case ValueType::i32: i32.assign(count, -2147483647); break;
  }
}

std::size_t Column::size() const {
  switch (type) {
    case ValueType::f64: return f64.size();
    case ValueType::u8: return u8.size();
    case ValueType::u32: return u32.size();
    case ValueType::i32: return i32.size();
  }
  return 0;
}

ConstBuffer Column::view() const {
  switch (type) {
    case ValueType::u8: return ConstBuffer(std::span<const std::uint8_t>(u8));
    case ValueType::u32: return ConstBuffer(std::span<const std::uint32_t>(u32));
    case ValueType::i32: return ConstBuffer(std::span<const std::int32_t>(i32));
    case ValueType::f64: break;
  }
  return ConstBuffer(std::span<const double>(f64));
}

void* Column::data() {
  switch (type) {
    case ValueType::u8: return u8.data();
    case ValueType::u32: return u32.data();
    case ValueType::i32: return i32.data();
    case ValueType::f64: break;
  }
  return f64.data();
}

void RowBuffer::assign(const StudySchema& schema) {
  schema_ = &schema;
  const std::size_t L = schema.row_length();
  columns.resize(schema.variables.size());
  for (std::size_t v = 0; v < schema.variables.size(); ++v) {
    const Variable& var = schema.variables[v];
    columns[v].assign(var.type, L * schema.values_per_point(var));
  }
}

template <class T>
std::span<T> RowBuffer::get(std::size_t var, std::vector<T> Column::*member, ValueType type) {
  if (var >= columns.size())
    throw OutputError("RowBuffer: variable index " + std::to_string(var) + " out of range (" +
                      std::to_string(columns.size()) + " variables)");
  if (columns[var].type != type) {
    const std::string name = schema_ && var < schema_->variables.size() ? schema_->variables[var].name
                                                                       : std::to_string(var);
    throw OutputError("RowBuffer: variable '" + name + "' is of another type");
  }
  return columns[var].*member;
}

std::span<double> RowBuffer::f64(std::size_t var) { return get(var, &Column::f64, ValueType::f64); }
std::span<std::uint8_t> RowBuffer::u8(std::size_t var) { return get(var, &Column::u8, ValueType::u8); }
std::span<std::uint32_t> RowBuffer::u32(std::size_t var) { return get(var, &Column::u32, ValueType::u32); }
std::span<std::int32_t> RowBuffer::i32(std::size_t var) { return get(var, &Column::i32, ValueType::i32); }

void RowBuffer::reset() {
  for (Column& c : columns) c.assign(c.type, c.size());
}

void* RowBuffer::raw(std::size_t var) {
  if (var >= columns.size())
    throw OutputError("RowBuffer: variable index " + std::to_string(var) + " out of range");
  return columns[var].data();
}

std::vector<ConstBuffer> RowBuffer::views() const {
  std::vector<ConstBuffer> out;
  views(&out);
  return out;
}

void RowBuffer::views(std::vector<ConstBuffer>* out) const {
  out->clear();
  out->reserve(columns.size());
  for (const Column& c : columns) out->push_back(c.view());
}

}  // namespace vcmap::grid
