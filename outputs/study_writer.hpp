// The study writer: one HDF5 file per study, laid out as docs/hdf5-layout.md says so
// that xarray (netcdf4 and h5netcdf engines), ncdump, h5py, MATLAB and ParaView (through
// the XDMF sidecar of xdmf.hpp) open it labelled.
//
// The grid is the Cartesian product of the axes; the LAST axis is the row. The engine
// hands over whole rows (row index = flat C-order index over the leading axes), each a
// contiguous buffer of row_length x prod(trailing dims) values per variable. The writer
// never holds more than the row it is writing (plus HDF5's chunk cache, one row per chunk),
// and a `done` mask of one byte per row.
//
// Files are written to `path + ".partial"`; finalize() renames to `path`. A run killed at
// any point leaves a .partial that is readable as of its last flush and that
// open_for_resume() continues.
//
// Threads: a StudyWriter is meant to be driven by one thread (the engine's writer thread,
// fed through a queue). Every call takes h5::lock(), so calls from several threads are
// serialised rather than undefined, and other threads may use the vcmap::out readers
// (read_info, read_variable, ...) at the same time.
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <variant>
#include <vector>

#include "outputs/h5.hpp"

namespace vcmap::out {

/// A bad schema, a refused overwrite, a wrong buffer size: errors of the caller, with the
/// offending name and value in the message.
class OutputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// open_for_resume() found a .partial written for a different study.
class ResumeMismatch : public OutputError {
 public:
  using OutputError::OutputError;
};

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
  enum class Type { f64, u8, u32, i32 };
  std::string name;                   ///< dataset name
  Type type = Type::f64;              ///< stored (and buffer) element type
  std::vector<std::string> trailing;  ///< names of TrailingDims after the axes, in order
  std::string units;                  ///< UDUNITS string ("1" for dimensionless); may be empty
  std::string long_name;              ///< description
  Attributes extra_attrs;             ///< e.g. flag_values (uint8 vector), flag_meanings
};

/// The name of a Variable::Type: "f64", "u8", "u32", "i32".
const char* type_name(Variable::Type type);

/// Fill value of each type: NaN for f64; 255, 4294967295, -2147483647 for u8, u32, i32
/// (the netCDF default fills of those types).
double fill_value(Variable::Type type);

/// Everything create() needs to lay out a study.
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
  Variable::Type type;
  const void* data;
  std::size_t count;  ///< number of elements

  ConstBuffer(std::span<const double> v) : type(Variable::Type::f64), data(v.data()), count(v.size()) {}
  ConstBuffer(std::span<const std::uint8_t> v) : type(Variable::Type::u8), data(v.data()), count(v.size()) {}
  ConstBuffer(std::span<const std::uint32_t> v) : type(Variable::Type::u32), data(v.data()), count(v.size()) {}
  ConstBuffer(std::span<const std::int32_t> v) : type(Variable::Type::i32), data(v.data()), count(v.size()) {}
};

/// Owning buffers for one row of every variable of a schema, pre-filled with each
/// variable's fill value, so an engine can fill them point by point and hand them to
/// StudyWriter::write_row. Point p of variable v occupies
/// [p * values_per_point(v), (p + 1) * values_per_point(v)).
class RowBuffer {
 public:
  explicit RowBuffer(const StudySchema& schema);

  std::size_t variable_count() const { return data_.size(); }
  /// Typed access by variable index; throws OutputError if the type does not match.
  std::span<double> f64(std::size_t var);
  std::span<std::uint8_t> u8(std::size_t var);
  std::span<std::uint32_t> u32(std::size_t var);
  std::span<std::int32_t> i32(std::size_t var);
  /// Sets every value back to its fill value (NaN / integer fill).
  void reset();
  /// Views in schema order, for write_row.
  std::vector<ConstBuffer> views() const;
  /// Storage of variable `var` in its own element type, for readers filling a row.
  void* raw(std::size_t var);

 private:
  using Storage = std::variant<std::vector<double>, std::vector<std::uint8_t>,
                               std::vector<std::uint32_t>, std::vector<std::int32_t>>;
  template <class T>
  std::span<T> get(std::size_t var);
  std::vector<std::string> names_;
  std::vector<Storage> data_;
};

/// How a StudyWriter compresses, flushes and treats existing files.
struct WriterOptions {
  int deflate_level = 4;  ///< 0..9; 0 disables deflate
  bool shuffle = true;    ///< byte-shuffle filter before deflate
  /// Flush (H5Fflush, global scope) when this long has passed since the last flush,
  /// checked after each row [s]. A killed run loses at most this much work.
  std::chrono::duration<double> flush_interval{5.0};
  std::size_t flush_every_rows = 0;  ///< also flush after this many rows; 0 = by time only
  bool force = false;  ///< create(): replace an existing final file and discard a .partial
  /// open_for_resume(): global attributes that must be equal in the stored file and in the
  /// schema given (when the schema has them), else ResumeMismatch.
  std::vector<std::string> resume_must_match{"config_yaml"};
};

/// Streams rows of a study into `<path>.partial`; see the file comment.
class StudyWriter {
 public:
  /// Lays out a new study in `path + ".partial"`. Throws OutputError if `path` exists
  /// (unless options.force) or if a .partial exists (unless options.force: resume it
  /// instead), H5Error on HDF5 failures.
  static StudyWriter create(const std::filesystem::path& path, const StudySchema& schema,
                            const WriterOptions& options = {});

  /// Continues `path + ".partial"` left by an interrupted run. Throws ResumeMismatch
  /// (naming the difference) if its axes, trailing dimensions or variables differ from
  /// `expected`, or if an attribute in options.resume_must_match differs; OutputError if
  /// there is no .partial or `path` exists already and !options.force.
  ///
  /// The rows marked done are copied, one row at a time, into a freshly laid-out file that
  /// then replaces the .partial: a killed HDF5 writer may have left chunk-index entries
  /// pointing past the last flush, which writing into the old file in place would
  /// overwrite. A done row that cannot be read back is treated as not done (recomputed).
  /// The stored global attributes are kept (stored_attributes()); `resume_count` is
  /// incremented.
  static StudyWriter open_for_resume(const std::filesystem::path& path, const StudySchema& expected,
                                     const WriterOptions& options = {});

  StudyWriter(StudyWriter&&) noexcept;
  StudyWriter& operator=(StudyWriter&&) noexcept;
  /// Closes like close(), swallowing errors; the .partial stays.
  ~StudyWriter();

  const StudySchema& schema() const;
  const std::filesystem::path& final_path() const;
  const std::filesystem::path& partial_path() const;
  std::size_t row_count() const;
  std::size_t row_length() const;
  bool row_done(std::size_t row) const;
  std::size_t rows_done() const;
  /// Rows not yet written, ascending.
  std::vector<std::size_t> missing_rows() const;
  /// Global attributes as stored in the file (for resume: the original run's).
  Attributes stored_attributes() const;

  /// Writes row `row` (< row_count()): one buffer per schema variable, in schema order, of
  /// row_length() * values_per_point() elements of the variable's type. Marks the row done
  /// (on disk at the next flush, after its data) and flushes if the policy says so.
  void write_row(std::size_t row, std::span<const ConstBuffer> buffers);
  void write_row(std::size_t row, const RowBuffer& buffers);

  /// Encodes a row as write_row would store it: for each variable (one chunk per row),
  /// the bytes that HDF5's shuffle and deflate filters of this writer's options produce.
  /// Thread-safe and free of HDF5 calls, so the engine's workers compress in parallel
  /// and the single writing thread only does I/O (write_encoded_row). Buffers as for
  /// write_row; `chunks` gets one byte string per variable, `scratch` is a work buffer
  /// (reuse both per worker). Throws OutputError on a mismatch.
  static void encode_row(const StudySchema& schema, const WriterOptions& options,
                         std::span<const ConstBuffer> buffers, std::vector<std::vector<unsigned char>>* chunks,
                         std::vector<unsigned char>* scratch);
  /// Writes a row made by encode_row with this writer's schema() and options() (direct
  /// chunk writes, H5Dwrite_chunk): the file then holds exactly what write_row would
  /// have stored. Same done/flush semantics as write_row.
  void write_encoded_row(std::size_t row, const std::vector<std::vector<unsigned char>>& chunks);
  const WriterOptions& options() const;

  /// Sets (or replaces) a global attribute now.
  void set_attribute(const std::string& name, const AttrValue& value);

  /// Writes the row data, then the pending done marks, to disk (two global H5Fflush).
  void flush();

  /// Flushes and closes, keeping the .partial (interrupted run). Idempotent.
  void close();

  /// Writes `end_attributes` (e.g. end_time), `rows_done`, `complete`, flushes, closes and
  /// renames the .partial to final_path(), which it returns. Throws OutputError if rows
  /// are missing and !allow_incomplete, or if final_path() appeared meanwhile and !force.
  std::filesystem::path finalize(const Attributes& end_attributes = {}, bool allow_incomplete = false);

  bool is_open() const;

  struct Impl;

 private:
  explicit StudyWriter(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

/// `path + ".partial"`.
std::filesystem::path partial_path_for(const std::filesystem::path& path);

/// What an interrupted (or finished) study file holds, read without opening it for writing.
struct StudyState {
  std::filesystem::path file;         ///< the file actually read
  StudySchema schema;                 ///< axes, trailing dims, variables, global attributes
  std::vector<std::uint8_t> done;     ///< one byte per row, flat C order over leading axes
  std::size_t rows_done = 0;          ///< number of non-zero entries of done
};

/// Reads the schema and done mask of a study file written by StudyWriter (either path
/// itself or its .partial). Throws OutputError if neither exists.
StudyState read_state(const std::filesystem::path& path);

/// The schema of a study file (axes from the `grid_axes` attribute).
StudySchema read_schema(const std::filesystem::path& file);

/// A whole dataset read back, converted to double (integers exactly; fills kept as their
/// integer values, NaN for float fills).
struct ArrayData {
  std::string name;
  Variable::Type type = Variable::Type::f64;
  std::vector<std::string> dims;   ///< dimension names (from the attached scales)
  std::vector<std::size_t> shape;
  std::vector<double> values;      ///< C order
};

/// Reads variable (or axis, or `done`) `name` of `file` completely: for tests and small
/// files. Throws OutputError naming the datasets that exist when `name` is missing.
ArrayData read_variable(const std::filesystem::path& file, const std::string& name);

/// Reads one row of variable `name`: row_length x prod(trailing) values.
ArrayData read_row(const std::filesystem::path& file, const std::string& name, std::size_t row);

/// Reads variable `name` of a study file row by row, keeping the file open.
class RowReader {
 public:
  RowReader(const std::filesystem::path& file, const std::string& name);
  RowReader(RowReader&&) noexcept;
  RowReader& operator=(RowReader&&) noexcept;
  ~RowReader();
  std::size_t row_count() const;
  /// Row `row`: shape [row_length, trailing...], dims named likewise.
  ArrayData row(std::size_t row);

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

/// Names of all datasets in the root group, in creation order.
std::vector<std::string> dataset_names(const std::filesystem::path& file);

/// The raw bytes of dataset `name` in its stored type (variable-length strings are read
/// as their concatenated UTF-8 text with NUL separators), for bit-for-bit comparisons.
std::vector<unsigned char> read_dataset_bytes(const std::filesystem::path& file, const std::string& name);

/// Name of the completion-mask dataset.
inline constexpr const char* kDoneName = "done";
/// Global attribute listing the grid axes, space-separated, in order.
inline constexpr const char* kGridAxesAttr = "grid_axes";
/// Dataset the XDMF sidecar writer may add (xdmf.hpp); not a study variable.
inline constexpr const char* kConnectivityName = "polyline_connectivity";

}  // namespace vcmap::out
