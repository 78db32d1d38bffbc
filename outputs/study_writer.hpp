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
// open_for_resume() continues. Every chunk carries a Fletcher32 checksum, so that a
// damaged row is found (and recomputed by a resume) rather than copied.
//
// Write errors: a failed write (full disk, file-size limit, I/O error) throws WriteError
// and detaches the file from the disk, so that nothing after the failure reaches it: the
// .partial stays as its last flush left it (what a kill -9 at that moment leaves) and
// resumes once there is room. Before each flush the writer reserves room for it, so that
// a full disk stops the run between flushes, never inside one.
//
// Threads: a StudyWriter is meant to be driven by one thread (the engine's writer thread,
// fed through a queue). Every call takes h5::lock(), so calls from several threads are
// serialised rather than undefined, and other threads may use the vcmap::out readers
// (read_info, read_variable, ...) at the same time.
#pragma once

#include <atomic>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <variant>
#include <vector>

#include "grids/schema.hpp"
#include "outputs/file_lock.hpp"
#include "outputs/h5.hpp"

namespace vcmap::out {

/// The schema vocabulary (grids/schema.hpp), shared with the grid engine.
using grid::Axis;
using grid::Column;
using grid::ConstBuffer;
using grid::fill_value;
using grid::OutputError;
using grid::RowBuffer;
using grid::StudySchema;
using grid::TrailingDim;
using grid::type_name;
using grid::ValueType;
using grid::Variable;
using grid::kConnectivityName;
using grid::kDoneName;
using grid::kGridAxesAttr;

/// open_for_resume() found a .partial written for a different study.
class ResumeMismatch : public OutputError {
 public:
  using OutputError::OutputError;
};

/// Writing failed (a full disk, a file-size limit, an I/O error) or would fail (too
/// little free space to start). The .partial, if any, holds every row flushed before the
/// failure and resumes once there is room; what() names the cause and the room needed.
class WriteError : public OutputError {
 public:
  using OutputError::OutputError;
};

/// A stop request (WriterOptions::stop) ended open_for_resume() while it copied the
/// finished rows: the .partial is unchanged and nothing else was left behind.
class Interrupted : public OutputError {
 public:
  using OutputError::OutputError;
};

/// What open_for_resume() found in the .partial.
struct ResumeReport {
  std::size_t rows_marked = 0;   ///< rows the done mask marks written
  std::size_t rows_kept = 0;     ///< of those, copied (present and their checksums right)
  /// Rows marked written whose data is missing or fails its checksum: recomputed.
  std::size_t rows_damaged = 0;
  /// The done mask itself could not be read (damaged): rows were taken as written when
  /// every variable's chunk of them is stored and passes its checksum.
  bool mask_damaged = false;
  /// The .partial was shorter than its superblock records (its last writes failed, as an
  /// older vcmap could leave it after a full disk): extended by this many (zero) bytes
  /// so that it opens; rows in the missing part fail their checksums and are recomputed.
  std::uintmax_t bytes_restored = 0;
};

/// How a StudyWriter compresses, flushes and treats existing files.
struct WriterOptions {
  int deflate_level = 0;  ///< 0..9; 0 (default) disables deflate (README "Compression")
  bool shuffle = true;    ///< byte-shuffle filter before deflate
  /// Flush (H5Fflush, global scope) when this long has passed since the last flush,
  /// checked after each row [s]. A killed run loses at most this much work.
  std::chrono::duration<double> flush_interval{5.0};
  std::size_t flush_every_rows = 0;  ///< also flush after this many rows; 0 = by time only
  bool force = false;  ///< create(): replace an existing final file and discard a .partial
  /// open_for_resume(): global attributes that must be equal in the stored file and in the
  /// schema given (when the schema has them), else ResumeMismatch.
  std::vector<std::string> resume_must_match{"config_yaml"};
  /// open_for_resume(): checked between rows of the copy; when set, the copy is abandoned
  /// (its file removed, the .partial unchanged) and Interrupted is thrown.
  const std::atomic<bool>* stop = nullptr;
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
  /// overwrite. A done row whose chunks are missing, cannot be read back or fail their
  /// Fletcher32 checksum is treated as not done (recomputed); resume_report() counts them.
  /// The stored global attributes are kept (stored_attributes()); `resume_count` is
  /// incremented. The copy needs room for a second copy of the finished rows (the caller
  /// checks it: study_runner). On any error, or Interrupted by options.stop, the copy's
  /// file is removed and the .partial is left unchanged.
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
  /// What open_for_resume() found (all zero for a writer made by create()).
  const ResumeReport& resume_report() const;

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

  /// Writes `end_attributes` (e.g. end_time), `rows_done`, `complete`, flushes, closes,
  /// calls `before_rename` with the closed .partial (e.g. to write the XDMF sidecar, so
  /// that a final file never exists without it) and renames the .partial to
  /// final_path(), which it returns. Throws OutputError if rows are missing and
  /// !allow_incomplete, if a variable lacks the chunk of a row marked done (a finished
  /// file never holds never-written points), or if final_path() appeared meanwhile and
  /// !force; WriteError if writing fails.
  std::filesystem::path finalize(const Attributes& end_attributes = {}, bool allow_incomplete = false,
                                 const std::function<void(const std::filesystem::path&)>& before_rename = {});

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
  /// The done mask could not be read (it fails its checksum): `done` then marks the rows
  /// whose chunks are stored for every variable (their checksums not yet verified).
  bool mask_damaged = false;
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

}  // namespace vcmap::out
