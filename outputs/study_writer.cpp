#include "outputs/study_writer.hpp"
#include "outputs/h5_types.hpp"
#include "outputs/file_lock.hpp"

#include <fcntl.h>
#include <hdf5_hl.h>
#include <unistd.h>
#include <zlib.h>

#include <cerrno>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <numeric>
#include <set>
#include <sstream>

namespace vcmap::out {

namespace fs = std::filesystem;
using h5::check;
using h5::check_id;

namespace {

using detail::native_type;
using detail::type_size;
using detail::unravel;

/// NAME of a netCDF "dimension without variable" scale, HDF5-LAYOUT.md item 4.
constexpr const char* kNetcdfDimOnly = "This is a netCDF dimension but not a netCDF variable.";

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

std::optional<Variable::Type> type_of(hid_t type) {
  const H5T_class_t cls = H5Tget_class(type);
  const std::size_t size = H5Tget_size(type);
  if (cls == H5T_FLOAT && size == 8) return Variable::Type::f64;
  if (cls == H5T_INTEGER) {
    const bool is_signed = H5Tget_sign(type) == H5T_SGN_2;
    if (size == 1 && !is_signed) return Variable::Type::u8;
    if (size == 4 && !is_signed) return Variable::Type::u32;
    if (size == 4 && is_signed) return Variable::Type::i32;
  }
  return std::nullopt;
}

bool is_reserved_var_attr(const std::string& name) {
  return name == "units" || name == "long_name" || name == "_FillValue" || name == "CLASS" ||
         name == "NAME" || name == "DIMENSION_LIST" || name == "REFERENCE_LIST";
}

std::string joined(const std::vector<std::string>& names) {
  std::string s;
  for (const auto& n : names) s += (s.empty() ? "" : ", ") + n;
  return s.empty() ? std::string("(none)") : s;
}

/// Property list of a dataset: attribute creation order tracked and indexed (item 1).
h5::PropList dataset_plist(std::string_view where) {
  h5::PropList dcpl = h5::make_plist(H5P_DATASET_CREATE, where);
  check(H5Pset_attr_creation_order(dcpl, H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED),
        "tracking attribute creation order", where);
  return dcpl;
}

void write_string_attr(hid_t obj, const std::string& name, const std::string& value, std::string_view where) {
  if (!value.empty()) h5::write_attribute(obj, name, value, where);
}

/// Name of the dataset `scale` (without the leading '/').
std::string object_name(hid_t obj) {
  const ssize_t n = H5Iget_name(obj, nullptr, 0);
  if (n <= 0) return {};
  std::string s(static_cast<std::size_t>(n) + 1, '\0');
  H5Iget_name(obj, s.data(), s.size());
  s.resize(static_cast<std::size_t>(n));
  const auto slash = s.rfind('/');
  return slash == std::string::npos ? s : s.substr(slash + 1);
}

herr_t first_scale_name(hid_t, unsigned, hid_t scale, void* data) {
  *static_cast<std::string*>(data) = object_name(scale);
  return 1;
}

/// Names of the scales attached to each dimension of `ds` ("" where none).
std::vector<std::string> dimension_names(hid_t ds, std::size_t rank, std::string_view where) {
  std::vector<std::string> names(rank);
  if (check(H5Aexists(ds, "DIMENSION_LIST"), "looking up DIMENSION_LIST", where) == 0) return names;
  for (std::size_t i = 0; i < rank; ++i)
    check(H5DSiterate_scales(ds, static_cast<unsigned>(i), nullptr, first_scale_name, &names[i]),
          "reading dimension scales", where);
  return names;
}

std::vector<std::string> split_words(const std::string& s) {
  std::vector<std::string> out;
  std::istringstream in(s);
  for (std::string w; in >> w;) out.push_back(w);
  return out;
}

std::vector<std::string> read_vlen_strings(hid_t ds, std::string_view where) {
  const auto dims = h5::dataset_dims(ds, where);
  const std::size_t n = dims.empty() ? 1 : static_cast<std::size_t>(dims[0]);
  h5::Datatype mem = h5::vlen_utf8_type(where);
  std::vector<char*> raw(n, nullptr);
  check(H5Dread(ds, mem, H5S_ALL, H5S_ALL, H5P_DEFAULT, raw.data()), "reading strings", where);
  std::vector<std::string> out;
  for (char* s : raw) out.emplace_back(s ? s : "");
  h5::Dataspace space(check_id(H5Dget_space(ds), "getting a dataspace", where));
  H5Dvlen_reclaim(mem, space, H5P_DEFAULT, raw.data());
  return out;
}

std::vector<double> read_doubles(hid_t ds, std::string_view where) {
  const auto dims = h5::dataset_dims(ds, where);
  std::size_t n = 1;
  for (hsize_t d : dims) n *= static_cast<std::size_t>(d);
  std::vector<double> v(n);
  if (n) check(H5Dread(ds, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()), "reading", where);
  return v;
}

std::string attr_string(hid_t obj, const std::string& name, std::string_view where) {
  auto v = h5::read_attribute(obj, name, where);
  if (v && std::holds_alternative<std::string>(*v)) return std::get<std::string>(*v);
  return {};
}

bool is_dataset(hid_t loc, const std::string& name, std::string_view where) {
  H5O_info_t info;
  check(H5Oget_info_by_name2(loc, name.c_str(), &info, H5O_INFO_BASIC, H5P_DEFAULT),
        "inspecting '" + name + "'", where);
  return info.type == H5O_TYPE_DATASET;
}

h5::File open_readonly(const fs::path& file) {
  if (!fs::exists(file)) throw OutputError("no such file: '" + file.string() + "'");
  const std::string at = h5::where(file.string());
  return h5::File(check_id(H5Fopen(file.c_str(), H5F_ACC_RDONLY, h5::file_access(at)), "opening for reading", at));
}

h5::Dataset open_dataset(hid_t f, const fs::path& file, const std::string& name) {
  const std::string at = h5::where(file.string());
  if (!h5::link_exists(f, name, at)) {
    std::vector<std::string> names;
    for (const auto& n : h5::link_names(f, at))
      if (is_dataset(f, n, at)) names.push_back(n);
    throw OutputError("'" + file.string() + "' has no dataset '" + name + "'; it has: " + joined(names));
  }
  return h5::Dataset(check_id(H5Dopen2(f, name.c_str(), H5P_DEFAULT), "opening dataset",
                              h5::where(file.string(), name)));
}

}  // namespace

// ---------------------------------------------------------------------------------------
// Writer

struct StudyWriter::Impl {
  StudySchema schema;
  WriterOptions options;
  fs::path final_path, partial_path;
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

  std::string var_at(std::size_t i) const { return h5::where(partial_path.string(), schema.variables[i].name); }

  void open_datasets();
  void create_layout();
  /// Creates partial_path (truncating), lays out the schema, locks it, flushes.
  void create_file();
  /// Selects row `row` of variable `vi` in `space` (a dataspace of that variable).
  void select_row(std::size_t vi, std::size_t row, hid_t space) const;
  /// Writes the (checked) buffers of `row` and marks it pending done.
  void store_row(std::size_t row, std::span<const ConstBuffer> buffers);
  void flush();
  void close();
};

void StudyWriter::Impl::create_layout() {
  const std::size_t n_axes = schema.axes.size();
  // Global attributes first, in the order given (items 10, 8).
  for (const auto& [name, value] : schema.attributes) h5::write_attribute(file, name, value, at);
  std::string axes_attr;
  for (const auto& a : schema.axes) axes_attr += (axes_attr.empty() ? "" : " ") + a.name;
  h5::write_attribute(file, kGridAxesAttr, axes_attr, at);

  // Axes: 1-D float64 dimension scales with units and long_name (item 3).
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
  // Trailing dimensions (item 4).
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
      check(H5Dwrite(ds, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, ptrs.data()), "writing labels", w);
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

  // Variables: chunked one row per chunk, shuffle + deflate, NaN / integer fill (6, 7).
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
    // Every dimension gets its scale (item 5).
    for (std::size_t i = 0; i < n_axes; ++i)
      check(H5DSattach_scale(ds, scales[i], static_cast<unsigned>(i)), "attaching a dimension scale", w);
    for (std::size_t j = 0; j < v.trailing.size(); ++j)
      check(H5DSattach_scale(ds, scale_of(v.trailing[j]), static_cast<unsigned>(n_axes + j)),
            "attaching a dimension scale", w);
  }

  // The done mask over the leading axes, uint8 with CF flags (items 9, 11).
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
  for (std::size_t vi = 0; vi < buffers.size(); ++vi) {
    const std::string w = var_at(vi);
    select_row(vi, row, var_spaces[vi]);
    h5::Dataspace mspace = h5::make_space({buffers[vi].count}, w);
    check(H5Dwrite(vars[vi], native_type(buffers[vi].type), mspace, var_spaces[vi], H5P_DEFAULT, buffers[vi].data),
          "writing row " + std::to_string(row), w);
  }
  if (!done[row]) {
    done[row] = 1;
    ++n_done;
  }
  pending.push_back(row);
  ++rows_since_flush;
}

void StudyWriter::Impl::flush() {
  if (!file.valid()) return;
  // Data first, then the done marks of the rows whose data is now on disk, so that a
  // kill at any moment never leaves a row marked done without its data (HDF5 may evict
  // cached chunks in any order between flushes).
  check(H5Fflush(file, H5F_SCOPE_GLOBAL), "flushing", at);
  if (!pending.empty()) {
    const std::string w = h5::where(partial_path.string(), kDoneName);
    std::vector<std::uint8_t> ones(pending.size(), 1);
    if (done_dims.empty()) {
      check(H5Dwrite(done_ds, H5T_NATIVE_UINT8, H5S_ALL, H5S_ALL, H5P_DEFAULT, ones.data()), "writing done", w);
    } else {
      std::vector<hsize_t> coords(pending.size() * done_dims.size());
      for (std::size_t i = 0; i < pending.size(); ++i) unravel(pending[i], done_dims, &coords[i * done_dims.size()]);
      h5::Dataspace fspace(check_id(H5Dget_space(done_ds), "getting a dataspace", w));
      check(H5Sselect_elements(fspace, H5S_SELECT_SET, pending.size(), coords.data()), "selecting rows", w);
      h5::Dataspace mspace = h5::make_space({pending.size()}, w);
      check(H5Dwrite(done_ds, H5T_NATIVE_UINT8, mspace, fspace, H5P_DEFAULT, ones.data()), "writing done", w);
    }
    check(H5Fflush(file, H5F_SCOPE_GLOBAL), "flushing", at);
    pending.clear();
  }
  last_flush = std::chrono::steady_clock::now();
  rows_since_flush = 0;
}

void StudyWriter::Impl::close() {
  if (!file.valid()) return;
  flush();
  vars.clear();
  var_spaces.clear();
  done_ds.close(h5::where(partial_path.string(), kDoneName));
  file.close(at);
  writer_lock.release();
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
  if (fs::exists(path) && !options.force)
    throw OutputError("'" + path.string() + "' exists; refusing to overwrite it without force");
  if (fs::exists(impl->partial_path) && !options.force)
    throw OutputError("'" + impl->partial_path.string() +
                      "' exists (an interrupted run): resume it, or pass force to start over");
  if (!path.parent_path().empty() && !fs::is_directory(path.parent_path()))
    throw OutputError("cannot write '" + path.string() + "': directory '" + path.parent_path().string() +
                      "' does not exist");

  if (fs::exists(impl->partial_path)) impl->writer_lock = FileLock(impl->partial_path);
  impl->create_file();
  return StudyWriter(std::move(impl));
}

void StudyWriter::Impl::create_file() {
  h5::PropList fcpl = h5::make_plist(H5P_FILE_CREATE, at);
  check(H5Pset_link_creation_order(fcpl, H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED),
        "tracking link creation order", at);
  check(H5Pset_attr_creation_order(fcpl, H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED),
        "tracking attribute creation order", at);
  file = h5::File(check_id(H5Fcreate(partial_path.c_str(), H5F_ACC_TRUNC, fcpl, h5::file_access(at)),
                           "creating the file", at));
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
    file.reset();
    writer_lock.release();
    std::error_code ec;
    fs::remove(partial_path, ec);
    throw;
  }
}

namespace {

template <class T>
std::string show(const T& v) {
  if constexpr (std::is_same_v<T, std::string>)
    return "'" + v + "'";
  else
    return std::to_string(v);
}

/// First line where two texts differ, for the config_yaml message.
std::string first_difference(const std::string& a, const std::string& b) {
  std::istringstream ia(a), ib(b);
  std::string la, lb;
  for (int line = 1;; ++line) {
    const bool ga = static_cast<bool>(std::getline(ia, la));
    const bool gb = static_cast<bool>(std::getline(ib, lb));
    if (!ga && !gb) return "they differ only in line endings";
    if (!ga || !gb || la != lb)
      return "first difference at line " + std::to_string(line) + ": stored '" + (ga ? la : "<end>") +
             "', now '" + (gb ? lb : "<end>") + "'";
  }
}

/// "" if the layouts agree, else the first difference.
std::string compare_schemas(const StudySchema& stored, const StudySchema& now) {
  auto names = [](const auto& list) {
    std::vector<std::string> n;
    for (const auto& x : list) n.push_back(x.name);
    return joined(n);
  };
  if (stored.axes.size() != now.axes.size() || names(stored.axes) != names(now.axes))
    return "axes are " + names(stored.axes) + " in the file, " + names(now.axes) + " now";
  for (std::size_t i = 0; i < now.axes.size(); ++i) {
    const Axis& a = stored.axes[i];
    const Axis& b = now.axes[i];
    if (a.values.size() != b.values.size())
      return "axis '" + a.name + "' has " + std::to_string(a.values.size()) + " values in the file, " +
             std::to_string(b.values.size()) + " now";
    for (std::size_t j = 0; j < a.values.size(); ++j)
      if (std::memcmp(&a.values[j], &b.values[j], sizeof(double)) != 0)
        return "axis '" + a.name + "' value " + std::to_string(j) + " is " + std::to_string(a.values[j]) +
               " in the file, " + std::to_string(b.values[j]) + " now";
    if (a.units != b.units) return "axis '" + a.name + "' units " + show(a.units) + " in the file, " + show(b.units) + " now";
  }
  if (names(stored.trailing) != names(now.trailing))
    return "trailing dimensions are " + names(stored.trailing) + " in the file, " + names(now.trailing) + " now";
  for (std::size_t i = 0; i < now.trailing.size(); ++i) {
    const TrailingDim& a = stored.trailing[i];
    const TrailingDim& b = now.trailing[i];
    if (a.length() != b.length() || a.labels != b.labels || a.coords != b.coords)
      return "trailing dimension '" + a.name + "' has other length, labels or coordinates";
  }
  if (names(stored.variables) != names(now.variables))
    return "variables are " + names(stored.variables) + " in the file, " + names(now.variables) + " now";
  for (std::size_t i = 0; i < now.variables.size(); ++i) {
    const Variable& a = stored.variables[i];
    const Variable& b = now.variables[i];
    if (a.type != b.type)
      return "variable '" + a.name + "' is " + type_name(a.type) + " in the file, " + type_name(b.type) + " now";
    if (a.trailing != b.trailing)
      return "variable '" + a.name + "' has trailing dimensions " + joined(a.trailing) + " in the file, " +
             joined(b.trailing) + " now";
    if (a.units != b.units)
      return "variable '" + a.name + "' units " + show(a.units) + " in the file, " + show(b.units) + " now";
  }
  return {};
}

}  // namespace

StudyWriter StudyWriter::open_for_resume(const fs::path& path, const StudySchema& expected,
                                         const WriterOptions& options) {
  auto guard = h5::lock();
  expected.validate();
  const fs::path partial = partial_path_for(path);
  if (!fs::exists(partial)) {
    if (fs::exists(path))
      throw OutputError("nothing to resume: '" + path.string() + "' is a finished study (no '" + partial.string() + "')");
    throw OutputError("nothing to resume: no '" + partial.string() + "'");
  }
  if (fs::exists(path) && !options.force)
    throw OutputError("'" + path.string() + "' exists; refusing to resume into it without force");

  FileLock writer_lock(partial);
  StudyState state = read_state(partial);
  if (std::string diff = compare_schemas(state.schema, expected); !diff.empty())
    throw ResumeMismatch("cannot resume '" + partial.string() + "': the study changed since the interrupted run (" +
                         diff + "); start over with force or rerun the original study");
  for (const auto& name : options.resume_must_match) {
    const AttrValue* now = find_attribute(expected.attributes, name);
    if (!now) continue;
    const AttrValue* before = find_attribute(state.schema.attributes, name);
    if (!before)
      throw ResumeMismatch("cannot resume '" + partial.string() + "': it has no attribute '" + name +
                           "' to compare the study with");
    if (*before != *now) {
      std::string detail;
      if (std::holds_alternative<std::string>(*before) && std::holds_alternative<std::string>(*now))
        detail = ": " + first_difference(std::get<std::string>(*before), std::get<std::string>(*now));
      throw ResumeMismatch("cannot resume '" + partial.string() + "': attribute '" + name +
                           "' changed since the interrupted run" + detail +
                           "; start over with force or rerun the original study");
    }
  }

  auto impl = std::make_unique<Impl>();
  impl->schema = expected;
  impl->schema.attributes = state.schema.attributes;
  std::int64_t count = 1;
  if (const AttrValue* c = find_attribute(impl->schema.attributes, "resume_count"))
    if (std::holds_alternative<std::int64_t>(*c)) count = std::get<std::int64_t>(*c) + 1;
  std::erase_if(impl->schema.attributes, [](const auto& a) { return a.first == "resume_count"; });
  impl->schema.attributes.emplace_back("resume_count", count);
  impl->options = options;
  impl->final_path = path;
  // Lay out a fresh file next to the .partial, copy the done rows into it, then replace.
  fs::path rebuild = partial;
  rebuild += ".resume";
  impl->partial_path = rebuild;
  impl->at = h5::where(rebuild.string());
  impl->create_file();
  {
    const std::string old_at = h5::where(partial.string());
    h5::File old(check_id(H5Fopen(partial.c_str(), H5F_ACC_RDONLY, h5::file_access(old_at)), "opening for resume", old_at));
    std::vector<h5::Dataset> old_vars;
    for (const auto& v : expected.variables)
      old_vars.emplace_back(check_id(H5Dopen2(old, v.name.c_str(), H5P_DEFAULT), "opening for resume",
                                     h5::where(partial.string(), v.name)));
    RowBuffer buf(expected);
    const std::vector<ConstBuffer> views = buf.views();
    for (std::size_t r = 0; r < state.done.size(); ++r) {
      if (!state.done[r]) continue;
      bool readable = true;
      for (std::size_t vi = 0; vi < old_vars.size() && readable; ++vi) {
        h5::Dataspace fspace(check_id(H5Dget_space(old_vars[vi]), "getting a dataspace", old_at));
        impl->select_row(vi, r, fspace);
        h5::Dataspace mspace = h5::make_space({views[vi].count}, old_at);
        // A row whose chunks cannot be read back (a write cut by the kill) is recomputed.
        if (H5Dread(old_vars[vi], native_type(expected.variables[vi].type), mspace, fspace, H5P_DEFAULT,
                    buf.raw(vi)) < 0) {
          H5Eclear2(H5E_DEFAULT);
          readable = false;
        }
      }
      if (readable) impl->store_row(r, views);
    }
  }
  impl->flush();
  std::error_code ec;
  fs::rename(rebuild, partial, ec);  // the open file and its lock move with the name
  if (ec)
    throw OutputError("cannot replace '" + partial.string() + "' by '" + rebuild.string() + "': " + ec.message());
  impl->partial_path = partial;
  impl->at = h5::where(partial.string());
  writer_lock.release();
  return StudyWriter(std::move(impl));
}

const StudySchema& StudyWriter::schema() const { return impl_->schema; }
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
  const bool by_rows = m.options.flush_every_rows > 0 && m.rows_since_flush >= m.options.flush_every_rows;
  const bool by_time = std::chrono::steady_clock::now() - m.last_flush >= m.options.flush_interval;
  if (by_rows || by_time) m.flush();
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
  std::vector<hsize_t> offset;
  for (std::size_t vi = 0; vi < chunks.size(); ++vi) {
    offset.assign(m.var_dims[vi].size(), 0);
    if (!m.done_dims.empty()) unravel(row, m.done_dims, offset.data());
    check(H5Dwrite_chunk(m.vars[vi], H5P_DEFAULT, 0, offset.data(), chunks[vi].size(), chunks[vi].data()),
          "writing row " + std::to_string(row), m.var_at(vi));
  }
  if (!m.done[row]) {
    m.done[row] = 1;
    ++m.n_done;
  }
  m.pending.push_back(row);
  ++m.rows_since_flush;
  const bool by_rows = m.options.flush_every_rows > 0 && m.rows_since_flush >= m.options.flush_every_rows;
  const bool by_time = std::chrono::steady_clock::now() - m.last_flush >= m.options.flush_interval;
  if (by_rows || by_time) m.flush();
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
  h5::write_attribute(impl_->file, name, value, impl_->at);
}

void StudyWriter::flush() {
  auto guard = h5::lock();
  impl_->flush();
}

void StudyWriter::close() {
  auto guard = h5::lock();
  impl_->close();
}

fs::path StudyWriter::finalize(const Attributes& end_attributes, bool allow_incomplete) {
  auto guard = h5::lock();
  Impl& m = *impl_;
  if (!m.file.valid()) throw OutputError("finalize on a closed writer of '" + m.partial_path.string() + "'");
  if (m.n_done < m.done.size() && !allow_incomplete) {
    const auto missing = missing_rows();
    throw OutputError("cannot finalize '" + m.partial_path.string() + "': " + std::to_string(missing.size()) + " of " +
                      std::to_string(m.done.size()) + " rows are not written (first: row " +
                      std::to_string(missing.front()) + ")");
  }
  for (const auto& [name, value] : end_attributes) h5::write_attribute(m.file, name, value, m.at);
  h5::write_attribute(m.file, "rows_done", static_cast<std::int64_t>(m.n_done), m.at);
  h5::write_attribute(m.file, "complete", static_cast<std::int64_t>(m.n_done == m.done.size()), m.at);
  m.close();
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

// ---------------------------------------------------------------------------------------
// Readers

StudySchema read_schema(const fs::path& file) {
  auto guard = h5::lock();
  h5::File f = open_readonly(file);
  const std::string at = h5::where(file.string());
  StudySchema schema;
  schema.attributes = h5::read_attributes(f, at);
  std::vector<std::string> axis_names;
  if (const AttrValue* a = find_attribute(schema.attributes, kGridAxesAttr))
    if (std::holds_alternative<std::string>(*a)) axis_names = split_words(std::get<std::string>(*a));
  if (axis_names.empty())
    throw OutputError("'" + file.string() + "' is not a vcmap study file (no '" + kGridAxesAttr + "' attribute)");
  std::erase_if(schema.attributes, [](const auto& a) { return a.first == kGridAxesAttr; });

  for (const auto& name : axis_names) {
    h5::Dataset ds = open_dataset(f, file, name);
    const std::string w = h5::where(file.string(), name);
    schema.axes.push_back({name, read_doubles(ds, w), attr_string(ds, "units", w), attr_string(ds, "long_name", w)});
  }
  for (const auto& name : h5::link_names(f, at)) {
    if (!is_dataset(f, name, at) || name == kDoneName || name == kConnectivityName) continue;
    if (std::find(axis_names.begin(), axis_names.end(), name) != axis_names.end()) continue;
    const std::string w = h5::where(file.string(), name);
    h5::Dataset ds(check_id(H5Dopen2(f, name.c_str(), H5P_DEFAULT), "opening dataset", w));
    h5::Datatype type(check_id(H5Dget_type(ds), "getting the type", w));
    if (check(H5DSis_scale(ds), "checking for a dimension scale", w) > 0) {
      TrailingDim t;
      t.name = name;
      const auto dims = h5::dataset_dims(ds, w);
      t.size = dims.empty() ? 1 : static_cast<std::size_t>(dims[0]);
      const std::string scale_name = attr_string(ds, "NAME", w);
      if (scale_name.rfind(kNetcdfDimOnly, 0) == 0) {
        // a dimension without variable: size only
      } else if (H5Tget_class(type) == H5T_STRING) {
        t.labels = read_vlen_strings(ds, w);
      } else {
        t.coords = read_doubles(ds, w);
        t.units = attr_string(ds, "units", w);
      }
      t.long_name = attr_string(ds, "long_name", w);
      schema.trailing.push_back(std::move(t));
      continue;
    }
    const auto vtype = type_of(type);
    if (!vtype) continue;  // not written by StudyWriter
    Variable v;
    v.name = name;
    v.type = *vtype;
    const auto dims = h5::dataset_dims(ds, w);
    const auto dnames = dimension_names(ds, dims.size(), w);
    for (std::size_t i = axis_names.size(); i < dnames.size(); ++i) v.trailing.push_back(dnames[i]);
    v.units = attr_string(ds, "units", w);
    v.long_name = attr_string(ds, "long_name", w);
    for (auto& [k, value] : h5::read_attributes(ds, w))
      if (!is_reserved_var_attr(k)) v.extra_attrs.emplace_back(k, std::move(value));
    schema.variables.push_back(std::move(v));
  }
  return schema;
}

StudyState read_state(const fs::path& path) {
  auto guard = h5::lock();
  StudyState state;
  state.file = path;
  if (!fs::exists(path)) {
    const fs::path partial = partial_path_for(path);
    if (!fs::exists(partial))
      throw OutputError("no study file '" + path.string() + "' nor '" + partial.string() + "'");
    state.file = partial;
  }
  state.schema = read_schema(state.file);
  h5::File f = open_readonly(state.file);
  h5::Dataset ds = open_dataset(f, state.file, kDoneName);
  const std::string w = h5::where(state.file.string(), kDoneName);
  state.done.resize(state.schema.row_count());
  check(H5Dread(ds, H5T_NATIVE_UINT8, H5S_ALL, H5S_ALL, H5P_DEFAULT, state.done.data()), "reading the done mask", w);
  for (auto& d : state.done) d = d ? 1 : 0;
  state.rows_done = static_cast<std::size_t>(std::count(state.done.begin(), state.done.end(), 1));
  return state;
}

struct RowReader::Impl {
  fs::path file;
  std::string name, at;
  h5::File f;
  h5::Dataset ds;
  ArrayData meta;                   ///< name, type, dims, shape of the whole dataset
  std::vector<hsize_t> dims, lead;  ///< full dims; leading (row) dims
  std::size_t rows = 1;

  Impl(const fs::path& path, const std::string& var) : file(path), name(var), at(h5::where(path.string(), var)) {
    f = open_readonly(file);
    ds = open_dataset(f, file, name);
    h5::Datatype type(check_id(H5Dget_type(ds), "getting the type", at));
    if (H5Tget_class(type) == H5T_STRING) throw OutputError(at + " holds strings, not numbers");
    meta.name = name;
    meta.type = type_of(type).value_or(Variable::Type::f64);
    dims = h5::dataset_dims(ds, at);
    meta.dims = dimension_names(ds, dims.size(), at);
    if (check(H5DSis_scale(ds), "checking for a dimension scale", at) > 0 && dims.size() == 1) meta.dims = {name};
    for (hsize_t d : dims) meta.shape.push_back(static_cast<std::size_t>(d));
  }

  void init_rows() {
    std::size_t n_axes = 0;
    if (auto a = h5::read_attribute(f, kGridAxesAttr, at); a && std::holds_alternative<std::string>(*a))
      n_axes = split_words(std::get<std::string>(*a)).size();
    if (n_axes == 0 || n_axes > dims.size()) throw OutputError(at + " is not a study variable with rows");
    lead.assign(dims.begin(), dims.begin() + static_cast<std::ptrdiff_t>(n_axes - 1));
    for (hsize_t d : lead) rows *= static_cast<std::size_t>(d);
  }

  ArrayData read(const std::vector<hsize_t>& start, const std::vector<hsize_t>& count, std::size_t skip) {
    ArrayData out;
    out.name = meta.name;
    out.type = meta.type;
    out.dims.assign(meta.dims.begin() + static_cast<std::ptrdiff_t>(skip), meta.dims.end());
    std::size_t n = 1;
    for (std::size_t i = skip; i < count.size(); ++i) {
      out.shape.push_back(static_cast<std::size_t>(count[i]));
      n *= static_cast<std::size_t>(count[i]);
    }
    out.values.resize(n);
    if (n == 0) return out;
    h5::Dataspace fspace(check_id(H5Dget_space(ds), "getting a dataspace", at));
    if (!count.empty())
      check(H5Sselect_hyperslab(fspace, H5S_SELECT_SET, start.data(), nullptr, count.data(), nullptr),
            "selecting", at);
    h5::Dataspace mspace = h5::make_space({n}, at);
    check(H5Dread(ds, H5T_NATIVE_DOUBLE, mspace, fspace, H5P_DEFAULT, out.values.data()), "reading", at);
    return out;
  }
};

RowReader::RowReader(const fs::path& file, const std::string& name) {
  auto guard = h5::lock();
  impl_ = std::make_unique<Impl>(file, name);
  impl_->init_rows();
}
RowReader::RowReader(RowReader&&) noexcept = default;
RowReader& RowReader::operator=(RowReader&&) noexcept = default;
RowReader::~RowReader() {
  auto guard = h5::lock();
  impl_.reset();
}
std::size_t RowReader::row_count() const { return impl_->rows; }

ArrayData RowReader::row(std::size_t row) {
  auto guard = h5::lock();
  Impl& m = *impl_;
  if (row >= m.rows)
    throw OutputError(m.at + ": row " + std::to_string(row) + " out of range (" + std::to_string(m.rows) + " rows)");
  std::vector<hsize_t> start(m.dims.size(), 0), count = m.dims;
  unravel(row, m.lead, start.data());
  for (std::size_t i = 0; i < m.lead.size(); ++i) count[i] = 1;
  return m.read(start, count, m.lead.size());
}

ArrayData read_variable(const fs::path& file, const std::string& name) {
  auto guard = h5::lock();
  RowReader::Impl m(file, name);
  return m.read(std::vector<hsize_t>(m.dims.size(), 0), m.dims, 0);
}

ArrayData read_row(const fs::path& file, const std::string& name, std::size_t row) {
  return RowReader(file, name).row(row);
}

std::vector<std::string> dataset_names(const fs::path& file) {
  auto guard = h5::lock();
  h5::File f = open_readonly(file);
  const std::string at = h5::where(file.string());
  std::vector<std::string> out;
  for (const auto& n : h5::link_names(f, at))
    if (is_dataset(f, n, at)) out.push_back(n);
  return out;
}

std::vector<unsigned char> read_dataset_bytes(const fs::path& file, const std::string& name) {
  auto guard = h5::lock();
  h5::File f = open_readonly(file);
  h5::Dataset ds = open_dataset(f, file, name);
  const std::string w = h5::where(file.string(), name);
  h5::Datatype type(check_id(H5Dget_type(ds), "getting the type", w));
  std::vector<unsigned char> out;
  if (H5Tget_class(type) == H5T_STRING && check(H5Tis_variable_str(type), "checking the string type", w) > 0) {
    for (const auto& s : read_vlen_strings(ds, w)) {
      out.insert(out.end(), s.begin(), s.end());
      out.push_back(0);
    }
    return out;
  }
  const auto dims = h5::dataset_dims(ds, w);
  std::size_t n = 1;
  for (hsize_t d : dims) n *= static_cast<std::size_t>(d);
  out.resize(n * H5Tget_size(type));
  if (n) check(H5Dread(ds, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()), "reading", w);
  return out;
}

}  // namespace vcmap::out
