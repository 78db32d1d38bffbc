// The one vocabulary of a study's output, shared by the grid engine (which fills it) and
// the HDF5 writers (which lay it out and store it): axes, trailing (per-point)
// dimensions, variables, global attributes, and the row buffers the engine fills and the
// writer stores. There is no translation layer between the two: the engine's layout()
// is the writer's schema.
//
// A study's output is a set of variables of shape [axes..., trailing...]; the grid is the
// Cartesian product of the axes and the LAST axis is the row: the engine computes, and
// the writers store, whole rows (row index = flat C-order index over the leading axes).
// See docs/hdf5-layout.md for how a schema becomes a file.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <variant>
#include <vector>

namespace vcmap::grid {

/// A bad schema, a refused overwrite, a wrong buffer size: errors of the caller, with the
/// offending name and value in the message. (Also the base of the writers' errors.)
class OutputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Value of an attribute (global or of a variable). Strings are UTF-8; scalars and 1-D
/// vectors of the listed element types.
using AttrValue = std::variant<std::string, double, std::int64_t, std::vector<double>,
                               std::vector<std::uint8_t>, std::vector<std::int32_t>,
                               std::vector<std::uint32_t>, std::vector<std::int64_t>>;

/// Attributes in the order they are written (creation order is tracked in the file).
using Attributes = std::vector<std::pair<std::string, AttrValue>>;

/// The attribute `name` of `attrs`, or nullptr.
const AttrValue* find_attribute(const Attributes& attrs, std::string_view name);

/// Sets (or replaces, keeping its place) attribute `name` of `attrs`.
void set_attribute(Attributes* attrs, const std::string& name, AttrValue value);

/// A short human-readable rendering: strings as is, numbers with %.17g, vectors as [a, b].
std::string to_string(const AttrValue& value);

/// Element type of a variable, in memory and in the file.
enum class ValueType { f64, u8, u32, i32 };

/// The name of a ValueType: "f64", "u8", "u32", "i32".
const char* type_name(ValueType type);

/// Fill value of points that were not computed or did not converge: NaN for f64;
/// 255, 4294967295, -2147483647 for u8, u32, i32 (the netCDF default fills).
double fill_value(ValueType type);

/// Bytes per element.
std::size_t type_bytes(ValueType type);

/// One grid axis: a 1-D float64 dimension-scale dataset named `name`.
struct Axis {
  std::string name;            ///< dimension and dataset name, e.g. "delta1"
  std::vector<double> values;  ///< coordinate values in SI units, finite, non-empty
  std::string units;           ///< UDUNITS string, e.g. "rad", "N", "m"
  std::string long_name;       ///< for plot labels, e.g. "bending angle of segment 1"
};

/// A trailing (per-point) dimension such as xyz, sample or a 6x6 index. Exactly one of:
///  * labels non-empty: a variable-length UTF-8 string coordinate ("x","y","z"), so that
///    xarray's .sel(xyz="z") works;
///  * coords non-empty: a float64 coordinate with units (normalised arc length of `sample`);
///  * both empty: a netCDF "dimension without variable" of length `size`.
struct TrailingDim {
  std::string name;                 ///< dimension name, e.g. "xyz"
  std::size_t size = 0;             ///< length; may be 0 when labels or coords give it
  std::vector<std::string> labels;  ///< string coordinate values
  std::vector<double> coords;       ///< float coordinate values
  std::string units;                ///< units of coords
  std::string long_name;            ///< description of the coordinate

  /// The length: size, or the number of labels / coords.
  std::size_t length() const;
};

/// One data variable of shape [axes..., trailing...].
struct Variable {
  using Type = ValueType;
  std::string name;                   ///< dataset name
  Type type = Type::f64;              ///< stored (and buffer) element type
  std::vector<std::string> trailing;  ///< names of TrailingDims after the axes, in order
  std::string units;                  ///< UDUNITS string ("1" for dimensionless); may be empty
  std::string long_name;              ///< description
  Attributes extra_attrs;             ///< e.g. flag_values (uint8 vector), flag_meanings
};

/// Name of the completion-mask dataset (one byte per row).
inline constexpr const char* kDoneName = "done";
/// Global attribute listing the grid axes, space-separated, in order.
inline constexpr const char* kGridAxesAttr = "grid_axes";
/// Dataset the XDMF sidecar writer may add; not a study variable.
inline constexpr const char* kConnectivityName = "polyline_connectivity";

/// A study's output: what the engine computes and what a writer lays out.
struct StudySchema {
  std::vector<Axis> axes;             ///< grid axes; the last one is the row
  std::vector<TrailingDim> trailing;  ///< trailing dimensions referenced by variables
  std::vector<Variable> variables;    ///< data variables ("done" is reserved)
  Attributes attributes;              ///< global attributes (config_yaml, title, ...)

  std::size_t row_length() const;  ///< size of the last axis
  std::size_t row_count() const;   ///< product of the sizes of the other axes (1 if none)
  std::size_t point_count() const; ///< row_count() * row_length()
  /// prod(trailing dims of `v`): values per grid point.
  std::size_t values_per_point(const Variable& v) const;
  std::size_t values_per_point(std::size_t var) const { return values_per_point(variables.at(var)); }
  /// Bytes of all variables for one grid point.
  std::size_t bytes_per_point() const;
  /// Index of variable `name` in `variables`, or -1.
  int index(std::string_view name) const;
  /// Index of variable `name` in `variables`; throws OutputError naming what exists.
  std::size_t variable_index(std::string_view name) const;
  /// The TrailingDim called `name`; throws OutputError.
  const TrailingDim& trailing_dim(std::string_view name) const;
  /// Throws OutputError naming the first problem (empty or duplicate names, non-finite or
  /// missing axis values, unknown or repeated trailing dims, a label count != size, ...).
  void validate() const;
};

/// A read-only view of one variable's values for one row, of the variable's own type.
struct ConstBuffer {
  ValueType type;
  const void* data;
  std::size_t count;  ///< number of elements

  ConstBuffer(std::span<const double> v) : type(ValueType::f64), data(v.data()), count(v.size()) {}
  ConstBuffer(std::span<const std::uint8_t> v) : type(ValueType::u8), data(v.data()), count(v.size()) {}
  ConstBuffer(std::span<const std::uint32_t> v) : type(ValueType::u32), data(v.data()), count(v.size()) {}
  ConstBuffer(std::span<const std::int32_t> v) : type(ValueType::i32), data(v.data()), count(v.size()) {}
};

/// One row of one variable: row_length x values_per_point values of the variable's type
/// (only the vector of `type` is used), point-major: point j occupies
/// [j * vpp, (j + 1) * vpp).
struct Column {
  ValueType type = ValueType::f64;
  std::vector<double> f64;
  std::vector<std::uint8_t> u8;
  std::vector<std::uint32_t> u32;
  std::vector<std::int32_t> i32;

  /// Sets the type and sizes the vector of that type to `count` fill values.
  void assign(ValueType t, std::size_t count);
  std::size_t size() const;
  ConstBuffer view() const;
  void* data();
};

/// Buffers for one row of every variable of a schema, pre-filled with each variable's
/// fill value: the engine fills them point by point and a writer stores them.
class RowBuffer {
 public:
  RowBuffer() = default;
  /// Sized for `schema` (which must outlive the buffer: its names are used in errors).
  explicit RowBuffer(const StudySchema& schema) { assign(schema); }

  /// Sizes the columns for `schema` and fills them with fill values (storage is reused).
  void assign(const StudySchema& schema);
  std::size_t variable_count() const { return columns.size(); }
  /// Typed access by variable index; throws OutputError if the type does not match.
  std::span<double> f64(std::size_t var);
  std::span<std::uint8_t> u8(std::size_t var);
  std::span<std::uint32_t> u32(std::size_t var);
  std::span<std::int32_t> i32(std::size_t var);
  /// Sets every value back to its fill value.
  void reset();
  /// Views in schema order, for the writers.
  std::vector<ConstBuffer> views() const;
  /// Appends the views in schema order to `out` (cleared first), without allocating when
  /// `out` has the capacity.
  void views(std::vector<ConstBuffer>* out) const;
  /// Storage of variable `var` in its own element type, for readers filling a row.
  void* raw(std::size_t var);

  std::vector<Column> columns;  ///< in StudySchema::variables order

 private:
  template <class T>
  std::span<T> get(std::size_t var, std::vector<T> Column::*member, ValueType type);
  const StudySchema* schema_ = nullptr;
};

}  // namespace vcmap::grid
