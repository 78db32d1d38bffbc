// The serial study writer: layout, rows (encoded by the workers or written through
// HDF5), flushes, write failures, finalize. open_for_resume is in study_resume.cpp, the
// readers in study_reader.cpp, the shared internals in study_writer_impl.hpp.
#include <fcntl.h>
#include <unistd.h>
#include <zlib.h>

#include <cerrno>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <numeric>

#include "outputs/study_writer_impl.hpp"
#include "outputs/write_fault.hpp"

namespace vcmap::out {

namespace fs = std::filesystem;
using h5::check;
using h5::check_id;
using namespace detail;

namespace {

std::string dim_only_name(std::size_t n) {
  char buf[96];
  std::snprintf(buf, sizeof buf, "%s%10d", kNetcdfDimOnly, static_cast<int>(n));
  return buf;
}

hid_t file_type(Variable::Type t) {
  switch (t) {
    case Variable::Type::f64: return H5T_IEEE_F64LE;
    case Variable::Type::u8: return H5T_STD_U8LE;
    case Variable::Type::u32: return H5T_STD_U32LE;
    case Variable::Type::i32: return H5T_STD_I32LE;
  }
  return H5T_IEEE_F64LE;
}

/// Writes the fill value of `t` into `out` (at least 8 bytes) in the native type.
void fill_bytes(Variable::Type t, void* out) {
  switch (t) {
    case Variable::Type::f64: {
      const double v = std::numeric_limits<double>::quiet_NaN();
      std::memcpy(out, &v, sizeof v);
      break;
    }
    case Variable::Type::u8: {
      const std::uint8_t v = 255;
      std::memcpy(out, &v, sizeof v);
      break;
    }
    case Variable::Type::u32: {
      const std::uint32_t v = 4294967295u;
      std::memcpy(out, &v, sizeof v);
      break;
    }
    case Variable::Type::i32: {
      const std::int32_t v = -2147483647;
      std::memcpy(out, &v, sizeof v);
      break;
    }
  }
}

using h5::dataset_plist;
using h5::write_string_attr;

}  // namespace

void StudyWriter::Impl::create_layout() {
  const std::size_t n_axes = schema.axes.size();
  // Global attributes first, in the order given (docs/hdf5-layout.md §6).
  for (const auto& [name, value] : schema.attributes) h5::write_attribute(file, name, value, at);
  std::string axes_attr;
  for (const auto& a : schema.axes) axes_attr += (axes_attr.empty() ? "" : " ") + a.name;
  h5::write_attribute(file, kGridAxesAttr, axes_attr, at);

  // Axes: 1-D float64 dimension scales with units and long_name (docs/hdf5-layout.md §3).
  std::vector<h5::Dataset> scales;
  std::vector<std::string> scale_names;
  for (const auto& a : schema.axes) {
    const std::string w = h5::where(partial_path.string(), a.name);
    h5::PropList dcpl = dataset_plist(w);
    h5::Dataspace space = h5::make_space({a.values.size()}, w);
    h5::Dataset ds(check_id(H5Dcreate2(file, a.name.c_str(), H5T_IEEE_F64LE, space, H5P_DEFAULT, dcpl, H5P_DEFAULT),
                            "creating axis dataset", w));
    check(H5Dwrite(ds, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, a.values.data()), "writing axis values", w);
    check(H5DSset_scale(ds, a.name.c_str()), "making a dimension scale", w);
    write_string_attr(ds, "units", a.units, w);
    write_string_attr(ds, "long_name", a.long_name, w);
    scales.push_back(std::move(ds));
    scale_names.push_back(a.name);
  }
  // Trailing dimensions (docs/hdf5-layout.md §3).
  for (const auto& t : schema.trailing) {
    const std::string w = h5::where(partial_path.string(), t.name);
    h5::PropList dcpl = dataset_plist(w);
    h5::Dataspace space = h5::make_space({t.length()}, w);
    h5::Dataset ds;
    if (!t.labels.empty()) {
      h5::Datatype type = h5::vlen_utf8_type(w);
      ds = h5::Dataset(check_id(H5Dcreate2(file, t.name.c_str(), type, space, H5P_DEFAULT, dcpl, H5P_DEFAULT),
                                "creating coordinate dataset", w));
      std::vector<const char*> ptrs;
      for (const auto& l : t.labels) ptrs.push_back(l.c_str());
      const h5::PropList dxpl = h5::small_transfer(ptrs.size(), w);
      check(H5Dwrite(ds, type, H5S_ALL, H5S_ALL, dxpl, ptrs.data()), "writing labels", w);
      check(H5DSset_scale(ds, t.name.c_str()), "making a dimension scale", w);
    } else if (!t.coords.empty()) {
      ds = h5::Dataset(check_id(
          H5Dcreate2(file, t.name.c_str(), H5T_IEEE_F64LE, space, H5P_DEFAULT, dcpl, H5P_DEFAULT),
          "creating coordinate dataset", w));
      check(H5Dwrite(ds, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, t.coords.data()), "writing coords", w);
      check(H5DSset_scale(ds, t.name.c_str()), "making a dimension scale", w);
      write_string_attr(ds, "units", t.units, w);
    } else {
      ds = h5::Dataset(check_id(
          H5Dcreate2(file, t.name.c_str(), H5T_IEEE_F32BE, space, H5P_DEFAULT, dcpl, H5P_DEFAULT),
          "creating dimension dataset", w));
      check(H5DSset_scale(ds, dim_only_name(t.length()).c_str()), "making a dimension scale", w);
    }
    if (!t.labels.empty() || !t.coords.empty()) write_string_attr(ds, "long_name", t.long_name, w);
    scales.push_back(std::move(ds));
    scale_names.push_back(t.name);
  }
  auto scale_of = [&](const std::string& name) -> hid_t {
    for (std::size_t i = 0; i < scale_names.size(); ++i)
      if (scale_names[i] == name) return scales[i];
    throw OutputError("no dimension '" + name + "'");
  };

  // Variables: chunked one row per chunk, shuffle + deflate, NaN / integer fill (docs/hdf5-layout.md §7, §4).
  for (std::size_t vi = 0; vi < schema.variables.size(); ++vi) {
    const Variable& v = schema.variables[vi];
    const std::string w = var_at(vi);
    std::vector<hsize_t> dims, chunk;
    for (std::size_t i = 0; i < n_axes; ++i) {
      dims.push_back(schema.axes[i].values.size());
      chunk.push_back(i + 1 == n_axes ? dims.back() : 1);
    }
    for (const auto& t : v.trailing) {
      dims.push_back(schema.trailing_dim(t).length());
      chunk.push_back(dims.back());
    }
    h5::PropList dcpl = dataset_plist(w);
    check(H5Pset_chunk(dcpl, static_cast<int>(chunk.size()), chunk.data()), "setting the chunk shape", w);
    if (options.shuffle) check(H5Pset_shuffle(dcpl), "enabling shuffle", w);
    if (options.deflate_level > 0)
      check(H5Pset_deflate(dcpl, static_cast<unsigned>(options.deflate_level)), "enabling deflate", w);
    // Last in the pipeline, so that it covers the stored bytes: a damaged row is found.
    check(H5Pset_fletcher32(dcpl), "enabling the Fletcher32 checksum", w);
    alignas(8) unsigned char fill[8];
    fill_bytes(v.type, fill);
    check(H5Pset_fill_value(dcpl, native_type(v.type), fill), "setting the fill value", w);
    h5::Dataspace space = h5::make_space(dims, w);
    h5::Dataset ds(check_id(
        H5Dcreate2(file, v.name.c_str(), file_type(v.type), space, H5P_DEFAULT, dcpl, H5P_DEFAULT),
        "creating variable", w));
    write_string_attr(ds, "long_name", v.long_name, w);
    write_string_attr(ds, "units", v.units, w);
    h5::write_scalar_attribute(ds, "_FillValue", native_type(v.type), fill, w);
    for (const auto& [k, value] : v.extra_attrs) h5::write_attribute(ds, k, value, w);
    // Every dimension gets its scale (docs/hdf5-layout.md §3).
    for (std::size_t i = 0; i < n_axes; ++i)
      check(H5DSattach_scale(ds, scales[i], static_cast<unsigned>(i)), "attaching a dimension scale", w);
    for (std::size_t j = 0; j < v.trailing.size(); ++j)
      check(H5DSattach_scale(ds, scale_of(v.trailing[j]), static_cast<unsigned>(n_axes + j)),
            "attaching a dimension scale", w);
  }

  // The done mask over the leading axes, uint8 with CF flags (docs/hdf5-layout.md §5, §8).
  {
    const std::string w = h5::where(partial_path.string(), kDoneName);
    std::vector<hsize_t> dims;
    for (std::size_t i = 0; i + 1 < n_axes; ++i) dims.push_back(schema.axes[i].values.size());
    h5::PropList dcpl = dataset_plist(w);
    if (!dims.empty()) {
      // One chunk up to 1 Mi rows; beyond, chunks of whole trailing sub-blocks.
      constexpr hsize_t kMaxChunk = hsize_t{1} << 20;
      std::vector<hsize_t> chunk = dims;
      hsize_t total = std::accumulate(dims.begin(), dims.end(), hsize_t{1}, std::multiplies<>());
      for (std::size_t i = 0; i < chunk.size() && total > kMaxChunk; ++i) {
        total /= chunk[i];
        chunk[i] = 1;
        if (i + 1 == chunk.size()) chunk[i] = std::min<hsize_t>(dims[i], kMaxChunk);
      }
      check(H5Pset_chunk(dcpl, static_cast<int>(chunk.size()), chunk.data()), "setting the chunk shape", w);
      if (options.deflate_level > 0)
        check(H5Pset_deflate(dcpl, static_cast<unsigned>(options.deflate_level)), "enabling deflate", w);
      check(H5Pset_fletcher32(dcpl), "enabling the Fletcher32 checksum", w);
    }
    const std::uint8_t zero = 0;
    check(H5Pset_fill_value(dcpl, H5T_NATIVE_UINT8, &zero), "setting the fill value", w);
    h5::Dataspace space = h5::make_space(dims, w);
    h5::Dataset ds(check_id(H5Dcreate2(file, kDoneName, H5T_STD_U8LE, space, H5P_DEFAULT, dcpl, H5P_DEFAULT),
                            "creating the done mask", w));
    h5::write_attribute(ds, "long_name", std::string("row written (all points along the last axis)"), w);
    h5::write_attribute(ds, "flag_values", std::vector<std::uint8_t>{0, 1}, w);
    h5::write_attribute(ds, "flag_meanings", std::string("pending written"), w);
    for (std::size_t i = 0; i < dims.size(); ++i)
      check(H5DSattach_scale(ds, scales[i], static_cast<unsigned>(i)), "attaching a dimension scale", w);
  }
}

void StudyWriter::Impl::open_datasets() {
  vars.clear();
  var_spaces.clear();
  var_dims.clear();
  for (std::size_t vi = 0; vi < schema.variables.size(); ++vi) {
    const std::string w = var_at(vi);
    h5::Dataset ds(check_id(H5Dopen2(file, schema.variables[vi].name.c_str(), H5P_DEFAULT), "opening variable", w));
    var_spaces.emplace_back(check_id(H5Dget_space(ds), "getting a dataspace", w));
    var_dims.push_back(h5::dataset_dims(ds, w));
    vars.push_back(std::move(ds));
  }
  const std::string w = h5::where(partial_path.string(), kDoneName);
  done_ds = h5::Dataset(check_id(H5Dopen2(file, kDoneName, H5P_DEFAULT), "opening the done mask", w));
  done_dims = h5::dataset_dims(done_ds, w);
}

void StudyWriter::Impl::select_row(std::size_t vi, std::size_t row, hid_t space) const {
  const std::vector<hsize_t>& dims = var_dims[vi];
  std::vector<hsize_t> start(dims.size(), 0), count = dims;
  if (!done_dims.empty()) unravel(row, done_dims, start.data());
  for (std::size_t i = 0; i < done_dims.size(); ++i) count[i] = 1;
  check(H5Sselect_hyperslab(space, H5S_SELECT_SET, start.data(), nullptr, count.data(), nullptr),
        "selecting row " + std::to_string(row), var_at(vi));
}

void StudyWriter::Impl::store_row(std::size_t row, std::span<const ConstBuffer> buffers) {
  refuse_after_failure();
  std::uintmax_t bytes = 0;  // uncompressed: the most the filters may store
  for (const ConstBuffer& b : buffers) bytes += b.count * type_size(b.type) + 64;
  reserve_room(bytes, "row " + std::to_string(row));
  try {
    for (std::size_t vi = 0; vi < buffers.size(); ++vi) {
      const std::string w = var_at(vi);
      select_row(vi, row, var_spaces[vi]);
      h5::Dataspace mspace = h5::make_space({buffers[vi].count}, w);
      check(H5Dwrite(vars[vi], native_type(buffers[vi].type), mspace, var_spaces[vi], H5P_DEFAULT,
                     buffers[vi].data),
            "writing row " + std::to_string(row), w);
    }
  } catch (const H5Error& e) {
    fail_write(e);
  }
}

void StudyWriter::Impl::row_written(std::size_t row, bool may_flush) {
  if (!done[row]) {
    done[row] = 1;
    ++n_done;
  }
  pending.push_back(row);
  ++rows_since_flush;
  if (!may_flush) return;
  const bool by_rows = options.flush_every_rows > 0 && rows_since_flush >= options.flush_every_rows;
  const bool by_time = std::chrono::steady_clock::now() - last_flush >= options.flush_interval;
  if (by_rows || by_time) flush();
}

void StudyWriter::Impl::refuse_after_failure() const {
  if (!write_failure.empty()) throw WriteError(write_failure);
}

void StudyWriter::Impl::fail_write(const std::exception& e) {
  if (write_failure.empty()) {
    const WriteError* own = dynamic_cast<const WriteError*>(&e);
    const int err = own ? 0 : fault::errno_in(e.what());
    fault::detach_from_disk(file);
    const std::size_t kept = n_done - std::min(n_done, pending.size());
    const std::size_t left = done.size() - kept;
    const std::uintmax_t need = static_cast<std::uintmax_t>(left) * schema.bytes_per_point() * schema.row_length();
    std::string msg = "writing '" + partial_path.string() + "' failed: ";
    if (own || !err) {
      msg += e.what();
    } else {  // the errno says it all; of HDF5's stack keep only the operation
      std::string op = e.what();
      if (op.rfind("HDF5: ", 0) == 0) op.erase(0, 6);
      if (const auto cut = op.find(": H5"); cut != std::string::npos) op.resize(cut);
      msg += fault::errno_text(err) + " (" + op + ")";
    }
    msg += "; it keeps the " + std::to_string(kept) + " of " + std::to_string(done.size()) +
           " rows flushed before the failure; the other " + std::to_string(left) + " rows need up to " +
           fault::bytes_text(need) + " more (uncompressed)";
    if (const auto free = fault::free_bytes(partial_path.parent_path()))
      msg += ", " + fault::bytes_text(*free) + " are free there";
    write_failure = msg;
  }
  throw WriteError(write_failure);
}

void StudyWriter::Impl::reserve_room(std::uintmax_t bytes, const std::string& what) {
  // Slack for the metadata allocated with the data (B-tree nodes, aggregator blocks of a
  // few KiB), then a MiB ahead so that fallocate runs about once per MiB written.
  constexpr std::uintmax_t kSlack = std::uintmax_t{256} << 10, kAhead = std::uintmax_t{1} << 20;
  if (!driver) return;  // not our driver: nothing to reserve with
  const std::uintmax_t end = fault::allocated_end(*driver);
  // A truncate since (HDF5 trims the file to its allocation at flushes) gave back what
  // was reserved past it.
  reserved_to = std::min(reserved_to, fault::file_end(*driver));
  if (end + bytes + kSlack <= reserved_to) return;
  const std::uintmax_t to = end + bytes + kSlack + kAhead;
  // From the lower of the end of the last reservation and HDF5's end: blocks HDF5
  // allocated since then may be holes on the disk still.
  if (const int err = fault::reserve(driver, std::min(reserved_to, end), to))
    fail_write(WriteError("no room for " + what + ": " + fault::errno_text(err)));
  reserved_to = to;
}

void StudyWriter::Impl::flush() {
  if (!file.valid()) return;
  refuse_after_failure();
  reserve_room(0, "the next flush");
  // Data first, then the done marks of the rows whose data is now on disk, so that a
  // kill at any moment never leaves a row marked done without its data (HDF5 may evict
  // cached chunks in any order between flushes).
  try {
    check(H5Fflush(file, H5F_SCOPE_GLOBAL), "flushing", at);
    if (!pending.empty()) {
      const std::string w = h5::where(partial_path.string(), kDoneName);
      std::vector<std::uint8_t> ones(pending.size(), 1);
      if (done_dims.empty()) {
        check(H5Dwrite(done_ds, H5T_NATIVE_UINT8, H5S_ALL, H5S_ALL, H5P_DEFAULT, ones.data()), "writing done", w);
      } else {
        std::vector<hsize_t> coords(pending.size() * done_dims.size());
        for (std::size_t i = 0; i < pending.size(); ++i)
          unravel(pending[i], done_dims, &coords[i * done_dims.size()]);
        h5::Dataspace fspace(check_id(H5Dget_space(done_ds), "getting a dataspace", w));
        check(H5Sselect_elements(fspace, H5S_SELECT_SET, pending.size(), coords.data()), "selecting rows", w);
        h5::Dataspace mspace = h5::make_space({pending.size()}, w);
        check(H5Dwrite(done_ds, H5T_NATIVE_UINT8, mspace, fspace, H5P_DEFAULT, ones.data()), "writing done", w);
      }
      check(H5Fflush(file, H5F_SCOPE_GLOBAL), "flushing", at);
      pending.clear();
    }
  } catch (const H5Error& e) {
    fail_write(e);
  }
  last_flush = std::chrono::steady_clock::now();
  rows_since_flush = 0;
}

void StudyWriter::Impl::close() {
  if (!file.valid()) return;
  // After a write failure the file is detached: no flush (it would mark rows done whose
  // data never reached the disk); closing then only releases HDF5's memory.
  std::exception_ptr error;
  if (write_failure.empty()) {
    try {
      flush();
    } catch (...) {
      error = std::current_exception();
    }
  }
  vars.clear();
  var_spaces.clear();
  done_ds.reset();
  try {
    file.close(at);
  } catch (const H5Error& e) {
    if (!error) error = std::make_exception_ptr(e);
  }
  writer_lock.release();
  if (error) std::rethrow_exception(error);
}

StudyWriter::StudyWriter(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
StudyWriter::StudyWriter(StudyWriter&&) noexcept = default;
StudyWriter& StudyWriter::operator=(StudyWriter&& other) noexcept {
  if (this != &other) {
    try {
      if (impl_) {
        auto guard = h5::lock();
        impl_->close();
      }
    } catch (...) {
    }
    impl_ = std::move(other.impl_);
  }
  return *this;
}
StudyWriter::~StudyWriter() {
  if (!impl_) return;
  try {
    auto guard = h5::lock();
    impl_->close();
  } catch (...) {
    // A destructor cannot report; the .partial stays for resume.
  }
}

fs::path partial_path_for(const fs::path& path) {
  fs::path p = path;
  p += ".partial";
  return p;
}

namespace detail {

fs::path resume_copy_path(const fs::path& partial) {
  fs::path p = partial;
  p += ".resume";
  return p;
}

void check_target(const fs::path& path, const fs::path& partial) {
  for (const fs::path& p : {path, partial})
    if (fs::is_directory(p))
      throw OutputError("cannot write '" + p.string() + "': it is a directory; -o must name a file");
  const fs::path dir = path.parent_path();
  if (!dir.empty() && !fs::is_directory(dir))
    throw OutputError("cannot write '" + path.string() + "': directory '" + dir.string() + "' does not exist");
  // Try the .partial now, so that a folder we may not write in is said plainly (and before
  // anything is computed), not as HDF5's error stack.
  const bool existed = fs::exists(partial);
  const int fd = ::open(partial.c_str(), O_WRONLY | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0)
    throw OutputError("cannot write '" + partial.string() + "': " + std::strerror(errno));
  ::close(fd);
  if (!existed) ::unlink(partial.c_str());
}

}  // namespace detail

StudyWriter StudyWriter::create(const fs::path& path, const StudySchema& schema, const WriterOptions& options) {
  auto guard = h5::lock();
  schema.validate();
  if (options.deflate_level < 0 || options.deflate_level > 9)
    throw OutputError("deflate_level " + std::to_string(options.deflate_level) + " is not in 0..9");
  auto impl = std::make_unique<Impl>();
  impl->schema = schema;
  impl->options = options;
  impl->final_path = path;
  impl->partial_path = partial_path_for(path);
  impl->at = h5::where(impl->partial_path.string());
  check_target(path, impl->partial_path);
  if (fs::exists(path) && !options.force)
    throw OutputError("'" + path.string() + "' exists; refusing to overwrite it without force");
  if (FileLock::held_elsewhere(impl->partial_path))
    throw FileBusy("'" + impl->partial_path.string() +
                   "' is being written by another process; wait for it to end or stop it");
  if (fs::exists(impl->partial_path) && !options.force)
    throw OutputError("'" + impl->partial_path.string() +
                      "' exists (an interrupted run): resume it, or pass force to start over");

  if (fs::exists(impl->partial_path)) impl->writer_lock = FileLock(impl->partial_path);
  // A copy left by a resume that was killed while copying: of no use once we start over.
  std::error_code ec;
  fs::remove(resume_copy_path(impl->partial_path), ec);
  impl->create_file();
  return StudyWriter(std::move(impl));
}

void StudyWriter::Impl::create_file() {
  h5::PropList fcpl = h5::make_plist(H5P_FILE_CREATE, at);
  check(H5Pset_link_creation_order(fcpl, H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED),
        "tracking link creation order", at);
  check(H5Pset_attr_creation_order(fcpl, H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED),
        "tracking attribute creation order", at);
  h5::PropList fapl = h5::file_access(at);
  if (!fault::use_detachable_driver(fapl)) h5::fail("selecting the writers' file driver", at);
  file = h5::File(check_id(H5Fcreate(partial_path.c_str(), H5F_ACC_TRUNC, fcpl, fapl), "creating the file", at));
  driver = fault::driver_file(file);
  try {
    if (!writer_lock.held()) writer_lock = FileLock(partial_path);
    create_layout();
    open_datasets();
    done.assign(schema.row_count(), 0);
    n_done = 0;
    flush();
  } catch (...) {
    // A half-laid-out file is of no use to resume: remove it so the next run starts clean.
    vars.clear();
    var_spaces.clear();
    done_ds.reset();
    fault::detach_from_disk(file);  // the file is removed: closing it need write nothing
    file.reset();
    writer_lock.release();
    std::error_code ec;
    fs::remove(partial_path, ec);
    throw;
  }
}

const StudySchema& StudyWriter::schema() const { return impl_->schema; }
const ResumeReport& StudyWriter::resume_report() const { return impl_->resume; }
const fs::path& StudyWriter::final_path() const { return impl_->final_path; }
const fs::path& StudyWriter::partial_path() const { return impl_->partial_path; }
std::size_t StudyWriter::row_count() const { return impl_->done.size(); }
std::size_t StudyWriter::row_length() const { return impl_->schema.row_length(); }
bool StudyWriter::is_open() const { return impl_ && impl_->file.valid(); }

bool StudyWriter::row_done(std::size_t row) const {
  auto guard = h5::lock();
  if (row >= impl_->done.size())
    throw OutputError("row " + std::to_string(row) + " out of range (" + std::to_string(impl_->done.size()) + " rows)");
  return impl_->done[row] != 0;
}

std::size_t StudyWriter::rows_done() const {
  auto guard = h5::lock();
  return impl_->n_done;
}

std::vector<std::size_t> StudyWriter::missing_rows() const {
  auto guard = h5::lock();
  std::vector<std::size_t> out;
  for (std::size_t i = 0; i < impl_->done.size(); ++i)
    if (!impl_->done[i]) out.push_back(i);
  return out;
}

Attributes StudyWriter::stored_attributes() const {
  auto guard = h5::lock();
  if (!is_open()) return impl_->schema.attributes;
  Attributes attrs = h5::read_attributes(impl_->file, impl_->at);
  std::erase_if(attrs, [](const auto& a) { return a.first == kGridAxesAttr; });
  return attrs;
}

void StudyWriter::write_row(std::size_t row, std::span<const ConstBuffer> buffers) {
  auto guard = h5::lock();
  Impl& m = *impl_;
  if (!m.file.valid()) throw OutputError("write_row on a closed writer of '" + m.partial_path.string() + "'");
  if (row >= m.done.size())
    throw OutputError("row " + std::to_string(row) + " out of range (" + std::to_string(m.done.size()) +
                      " rows) for '" + m.partial_path.string() + "'");
  if (buffers.size() != m.schema.variables.size())
    throw OutputError("write_row got " + std::to_string(buffers.size()) + " buffers for " +
                      std::to_string(m.schema.variables.size()) + " variables of '" + m.partial_path.string() + "'");
  for (std::size_t vi = 0; vi < buffers.size(); ++vi) {
    const Variable& v = m.schema.variables[vi];
    const std::size_t expected = m.schema.row_length() * m.schema.values_per_point(v);
    if (buffers[vi].type != v.type || buffers[vi].count != expected)
      throw OutputError("write_row: buffer for variable '" + v.name + "' holds " + std::to_string(buffers[vi].count) +
                        " " + type_name(buffers[vi].type) + " values; expected " + std::to_string(expected) + " " +
                        type_name(v.type) + " (row_length x prod(trailing))");
  }
  m.store_row(row, buffers);
  m.row_written(row, true);
}

void StudyWriter::encode_row(const StudySchema& schema, const WriterOptions& options,
                             std::span<const ConstBuffer> buffers,
                             std::vector<std::vector<unsigned char>>* chunks, std::vector<unsigned char>* scratch) {
  static_assert(std::endian::native == std::endian::little,
                "encoded rows are stored as-is: the file types are little-endian");
  if (buffers.size() != schema.variables.size())
    throw OutputError("encode_row got " + std::to_string(buffers.size()) + " buffers for " +
                      std::to_string(schema.variables.size()) + " variables");
  chunks->resize(buffers.size());
  for (std::size_t vi = 0; vi < buffers.size(); ++vi) {
    const Variable& v = schema.variables[vi];
    const std::size_t count = schema.row_length() * schema.values_per_point(v);
    if (buffers[vi].type != v.type || buffers[vi].count != count)
      throw OutputError("encode_row: buffer for variable '" + v.name + "' holds " +
                        std::to_string(buffers[vi].count) + " " + type_name(buffers[vi].type) + " values; expected " +
                        std::to_string(count) + " " + type_name(v.type));
    const std::size_t esize = type_size(v.type), nbytes = count * esize;
    const auto* src = static_cast<const unsigned char*>(buffers[vi].data);
    // HDF5's shuffle filter: byte b of element i goes to b * count + i (elements > 1 byte).
    if (options.shuffle && esize > 1 && count > 1) {
      scratch->resize(nbytes);
      unsigned char* d = scratch->data();
      for (std::size_t b = 0; b < esize; ++b)
        for (std::size_t i = 0; i < count; ++i) d[b * count + i] = src[i * esize + b];
      src = d;
    }
    std::vector<unsigned char>& dst = (*chunks)[vi];
    if (options.deflate_level > 0) {
      // HDF5's deflate filter: one zlib stream (compress2) at the dataset's level.
      uLongf len = compressBound(static_cast<uLong>(nbytes));
      dst.resize(len);
      const int rc = compress2(dst.data(), &len, src, static_cast<uLong>(nbytes), options.deflate_level);
      if (rc != Z_OK) throw OutputError("encode_row: zlib compress2 failed (code " + std::to_string(rc) + ")");
      dst.resize(len);
    } else {
      dst.assign(src, src + nbytes);
    }
    // HDF5's Fletcher32 filter, last in the pipeline: the checksum of the stored bytes,
    // appended little-endian (H5Z_filter_fletcher32).
    const std::uint32_t sum = fletcher32(dst.data(), dst.size());
    for (int k = 0; k < 4; ++k) dst.push_back(static_cast<unsigned char>(sum >> (8 * k)));
  }
}

void StudyWriter::write_encoded_row(std::size_t row, const std::vector<std::vector<unsigned char>>& chunks) {
  auto guard = h5::lock();
  Impl& m = *impl_;
  if (!m.file.valid()) throw OutputError("write_encoded_row on a closed writer of '" + m.partial_path.string() + "'");
  if (row >= m.done.size())
    throw OutputError("row " + std::to_string(row) + " out of range (" + std::to_string(m.done.size()) +
                      " rows) for '" + m.partial_path.string() + "'");
  if (chunks.size() != m.schema.variables.size())
    throw OutputError("write_encoded_row got " + std::to_string(chunks.size()) + " chunks for " +
                      std::to_string(m.schema.variables.size()) + " variables of '" + m.partial_path.string() + "'");
  m.refuse_after_failure();
  std::uintmax_t bytes = 0;
  for (const auto& c : chunks) bytes += c.size();
  m.reserve_room(bytes, "row " + std::to_string(row));
  std::vector<hsize_t> offset;
  try {
    for (std::size_t vi = 0; vi < chunks.size(); ++vi) {
      offset.assign(m.var_dims[vi].size(), 0);
      if (!m.done_dims.empty()) unravel(row, m.done_dims, offset.data());
      check(H5Dwrite_chunk(m.vars[vi], H5P_DEFAULT, 0, offset.data(), chunks[vi].size(), chunks[vi].data()),
            "writing row " + std::to_string(row), m.var_at(vi));
    }
  } catch (const H5Error& e) {
    m.fail_write(e);
  }
  m.row_written(row, true);
}

const WriterOptions& StudyWriter::options() const { return impl_->options; }

void StudyWriter::write_row(std::size_t row, const RowBuffer& buffers) {
  const std::vector<ConstBuffer> views = buffers.views();
  write_row(row, std::span<const ConstBuffer>(views));
}

void StudyWriter::set_attribute(const std::string& name, const AttrValue& value) {
  auto guard = h5::lock();
  if (!is_open()) throw OutputError("set_attribute on a closed writer of '" + impl_->partial_path.string() + "'");
  if (name == kGridAxesAttr) throw OutputError(std::string("attribute '") + kGridAxesAttr + "' is set by the writer");
  impl_->refuse_after_failure();
  try {
    h5::write_attribute(impl_->file, name, value, impl_->at);
  } catch (const H5Error& e) {
    impl_->fail_write(e);
  }
}

void StudyWriter::flush() {
  auto guard = h5::lock();
  impl_->flush();
}

void StudyWriter::close() {
  auto guard = h5::lock();
  impl_->close();
}

void StudyWriter::Impl::check_every_row_stored() const {
  // The done mask is the writer's own bookkeeping; the chunks are what a reader gets.
  // A row marked done must have a chunk in every variable, else the finished file would
  // hold fill values presented as results.
  for (std::size_t vi = 0; vi < vars.size(); ++vi) {
    hsize_t n = 0;
    h5::Dataspace all(check_id(H5Dget_space(vars[vi]), "getting a dataspace", var_at(vi)));
    check(H5Dget_num_chunks(vars[vi], all, &n), "counting chunks", var_at(vi));
    if (n != n_done)
      throw OutputError("cannot finalize '" + partial_path.string() + "': variable '" + schema.variables[vi].name +
                        "' has " + std::to_string(n) + " rows stored, the done mask marks " +
                        std::to_string(n_done) + " (resume it to recompute the missing rows)");
  }
}

fs::path StudyWriter::finalize(const Attributes& end_attributes, bool allow_incomplete,
                               const std::function<void(const fs::path&)>& before_rename) {
  auto guard = h5::lock();
  Impl& m = *impl_;
  if (!m.file.valid()) throw OutputError("finalize on a closed writer of '" + m.partial_path.string() + "'");
  m.refuse_after_failure();
  if (m.n_done < m.done.size() && !allow_incomplete) {
    const auto missing = missing_rows();
    throw OutputError("cannot finalize '" + m.partial_path.string() + "': " + std::to_string(missing.size()) + " of " +
                      std::to_string(m.done.size()) + " rows are not written (first: row " +
                      std::to_string(missing.front()) + ")");
  }
  m.check_every_row_stored();
  try {
    for (const auto& [name, value] : end_attributes) h5::write_attribute(m.file, name, value, m.at);
    h5::write_attribute(m.file, "rows_done", static_cast<std::int64_t>(m.n_done), m.at);
    h5::write_attribute(m.file, "complete", static_cast<std::int64_t>(m.n_done == m.done.size()), m.at);
  } catch (const H5Error& e) {
    m.fail_write(e);
  }
  m.close();
  if (before_rename) before_rename(m.partial_path);
  if (fs::exists(m.final_path) && !m.options.force)
    throw OutputError("'" + m.final_path.string() + "' appeared while the study ran; refusing to overwrite it "
                      "without force (the result stays in '" + m.partial_path.string() + "')");
  std::error_code ec;
  fs::rename(m.partial_path, m.final_path, ec);
  if (ec)
    throw OutputError("cannot rename '" + m.partial_path.string() + "' to '" + m.final_path.string() +
                      "': " + ec.message());
  return m.final_path;
}

}  // namespace vcmap::out
