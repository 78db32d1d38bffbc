// Internals of the serial study writer shared by its three source files:
// study_writer.cpp (layout, rows, flushes, finalize), study_resume.cpp (open_for_resume
// and its copy of the finished rows) and study_reader.cpp (the readers). Not installed,
// not included outside outputs/.
#pragma once

#include <hdf5_hl.h>

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "outputs/file_lock.hpp"
#include "outputs/h5.hpp"
#include "outputs/h5_types.hpp"
#include "outputs/study_writer.hpp"

namespace vcmap::out::fault {
struct DriverFile;  // outputs/write_fault.hpp
}  // namespace vcmap::out::fault

namespace vcmap::out {

namespace detail {

/// NAME of a netCDF "dimension without variable" scale, docs/hdf5-layout.md §3.
inline constexpr const char* kNetcdfDimOnly = "This is a netCDF dimension but not a netCDF variable.";

/// The variable type of a stored HDF5 type; nullopt for types StudyWriter never writes.
std::optional<Variable::Type> type_of(hid_t type);
/// Attributes of a variable that the writer sets itself (not Variable::extra_attrs).
bool is_reserved_var_attr(const std::string& name);
/// "a, b, c", or "(none)".
std::string joined(const std::vector<std::string>& names);
/// Names of the scales attached to each dimension of `ds` ("" where none).
std::vector<std::string> dimension_names(hid_t ds, std::size_t rank, std::string_view where);
std::vector<std::string> split_words(const std::string& s);
std::vector<std::string> read_vlen_strings(hid_t ds, std::string_view where);
std::vector<double> read_doubles(hid_t ds, std::string_view where);
std::string attr_string(hid_t obj, const std::string& name, std::string_view where);
bool is_dataset(hid_t loc, const std::string& name, std::string_view where);
/// Opens `file` read-only; OutputError saying what happened for a file shorter than its
/// superblock says (HDF5's "truncated file": a last write that failed), H5Error otherwise.
h5::File open_readonly(const std::filesystem::path& file);
/// The end of file a "truncated file" HDF5 error stack reports ("stored_eof = N"), 0 if
/// the stack is not that error.
std::uintmax_t stored_end(const std::string& h5_stack);
/// Opens dataset `name`; OutputError naming the datasets there if it is missing.
h5::Dataset open_dataset(hid_t f, const std::filesystem::path& file, const std::string& name);
/// True if the chunk of row `row` of chunked dataset `ds` is allocated in the file (a
/// row never written has none: reading it would give fill values). `lead` are the
/// leading (row) dimensions, `rank` the dataset's rank.
bool row_chunk_stored(hid_t ds, const std::vector<hsize_t>& lead, std::size_t rank, std::size_t row);
/// HDF5's Fletcher32 checksum (H5Z_FILTER_FLETCHER32) of `n` bytes, as the filter
/// computes it before appending it (little-endian) to a chunk.
std::uint32_t fletcher32(const unsigned char* data, std::size_t n);
/// Where open_for_resume lays out the copy of `partial`: `partial` + ".resume".
std::filesystem::path resume_copy_path(const std::filesystem::path& partial);
/// Refuses an output that cannot be written before anything is computed: `path` or
/// `partial` a directory, a missing directory, a folder we may not write in.
void check_target(const std::filesystem::path& path, const std::filesystem::path& partial);

}  // namespace detail

struct StudyWriter::Impl {
  StudySchema schema;
  WriterOptions options;
  std::filesystem::path final_path, partial_path;
  std::string at;  ///< quoted file name for messages

  FileLock writer_lock;
  h5::File file;  // declared first: destroyed after the datasets
  std::vector<h5::Dataset> vars;
  std::vector<h5::Dataspace> var_spaces;
  std::vector<std::vector<hsize_t>> var_dims;
  h5::Dataset done_ds;
  std::vector<hsize_t> done_dims;

  std::vector<std::uint8_t> done;   ///< in-memory mask, one byte per row
  std::size_t n_done = 0;
  std::vector<std::size_t> pending; ///< rows written since the last flush
  std::chrono::steady_clock::time_point last_flush = std::chrono::steady_clock::now();
  std::size_t rows_since_flush = 0;
  /// Non-empty once a write failed: the file is then detached from the disk (see
  /// fail_write) and every further write is refused with this message.
  std::string write_failure;
  ResumeReport resume;  ///< what open_for_resume found
  std::uintmax_t reserved_to = 0;  ///< the file's blocks are allocated on the disk up to here
  fault::DriverFile* driver = nullptr;  ///< the file's driver state (null: not ours, no reservation)

  std::string var_at(std::size_t i) const { return h5::where(partial_path.string(), schema.variables[i].name); }

  void open_datasets();
  void create_layout();
  /// Creates partial_path (truncating), lays out the schema, locks it, flushes.
  void create_file();
  /// Selects row `row` of variable `vi` in `space` (a dataspace of that variable).
  void select_row(std::size_t vi, std::size_t row, hid_t space) const;
  /// Writes the (checked) buffers of `row` and marks it pending done.
  void store_row(std::size_t row, std::span<const ConstBuffer> buffers);
  /// Marks `row` written (done on disk at the next flush) and flushes if the policy says so.
  void row_written(std::size_t row, bool may_flush);
  void flush();
  void close();
  /// Throws WriteError if an earlier write failed.
  void refuse_after_failure() const;
  /// A write (row, flush, attribute) failed with `e`: detaches the file from the disk so
  /// that closing it writes nothing more (the .partial stays as its last flush left it),
  /// then throws WriteError naming the cause and the room the rest of the study needs.
  [[noreturn]] void fail_write(const std::exception& e);
  /// Before a row's chunks and before a flush: makes sure the disk holds room for `bytes`
  /// more past the space HDF5 has allocated, plus a margin for the metadata that goes with
  /// them (fallocate, a MiB ahead), else fails the write naming `what`. Every write then
  /// lands in blocks the disk already gave: a full disk (or a file-size limit) stops the
  /// run before a write, never in the middle of one, and the file stays as its last flush
  /// left it (HDF5 updates its structures in place; a flush cut short would not).
  void reserve_room(std::uintmax_t bytes, const std::string& what);
  /// Throws OutputError unless every variable stores exactly the rows marked done.
  void check_every_row_stored() const;
};

}  // namespace vcmap::out
