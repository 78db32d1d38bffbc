// The readers of study files (read_schema, read_state, RowReader, read_variable, ...)
// and the helpers they share with the writer (study_writer_impl.hpp).
#include <algorithm>
#include <cstdlib>
#include <sstream>

#include "outputs/study_writer_impl.hpp"

namespace vcmap::out {

namespace fs = std::filesystem;
using h5::check;
using h5::check_id;

namespace {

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


}  // namespace

namespace detail {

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
  const h5::PropList dxpl = h5::small_transfer(n, where);
  check(H5Dread(ds, mem, H5S_ALL, H5S_ALL, dxpl, raw.data()), "reading strings", where);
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
  const h5::PropList fapl = h5::file_access(at);  // named: closing it would clear the error stack
  const hid_t id = H5Fopen(file.c_str(), H5F_ACC_RDONLY, fapl);
  if (id < 0) {
    const std::string stack = h5::error_stack();
    if (stored_end(stack) > 0)
      throw OutputError("'" + file.string() + "' ends before the end its superblock records (" + stack +
                        "): its last writes never reached the disk (a write error); a resume extends it "
                        "to that length and recomputes what is missing");
    throw H5Error("HDF5: opening for reading failed for " + at + ": " + stack);
  }
  return h5::File(id);
}

std::uintmax_t stored_end(const std::string& h5_stack) {
  const std::string key = "stored_eof = ";
  const auto at = h5_stack.find(key);
  if (h5_stack.find("truncated file") == std::string::npos || at == std::string::npos) return 0;
  return std::strtoull(h5_stack.c_str() + at + key.size(), nullptr, 10);
}

h5::Dataset open_dataset(hid_t f, const fs::path& file, const std::string& name) {
  const std::string at = h5::where(file.string());
  if (!h5::link_exists(f, name, at)) {
    std::vector<std::string> names;
    for (const auto& n : h5::link_names(f, at))
      if (is_dataset(f, n, at)) names.push_back(n);
    // Appended piecewise: GCC 12 reports a false -Wrestrict for the chained operator+ here.
    std::string msg = "'";
    msg += file.string();
    msg += "' has no dataset '";
    msg += name;
    msg += "'; it has: ";
    msg += joined(names);
    throw OutputError(msg);
  }
  return h5::Dataset(check_id(H5Dopen2(f, name.c_str(), H5P_DEFAULT), "opening dataset",
                              h5::where(file.string(), name)));
}

bool row_chunk_stored(hid_t ds, const std::vector<hsize_t>& lead, std::size_t rank, std::size_t row) {
  std::vector<hsize_t> offset(rank, 0);
  if (!lead.empty()) unravel(row, lead, offset.data());
  hsize_t bytes = 0;
  if (H5Dget_chunk_storage_size(ds, offset.data(), &bytes) < 0) {
    H5Eclear2(H5E_DEFAULT);
    return false;
  }
  return bytes > 0;
}

std::uint32_t fletcher32(const unsigned char* data, std::size_t n) {
  // H5_checksum_fletcher32 of HDF5 (H5checksum.c): big-endian 16-bit words, sums
  // folded every 360 words, an odd last byte taken as the high byte of a word.
  std::uint32_t sum1 = 0, sum2 = 0;
  std::size_t words = n / 2;
  while (words) {
    std::size_t t = words > 360 ? 360 : words;
    words -= t;
    do {
      sum1 += (static_cast<std::uint32_t>(data[0]) << 8) | data[1];
      data += 2;
      sum2 += sum1;
    } while (--t);
    sum1 = (sum1 & 0xffff) + (sum1 >> 16);
    sum2 = (sum2 & 0xffff) + (sum2 >> 16);
  }
  if (n % 2) {
    sum1 += static_cast<std::uint32_t>(*data) << 8;
    sum2 += sum1;
    sum1 = (sum1 & 0xffff) + (sum1 >> 16);
    sum2 = (sum2 & 0xffff) + (sum2 >> 16);
  }
  sum1 = (sum1 & 0xffff) + (sum1 >> 16);
  sum2 = (sum2 & 0xffff) + (sum2 >> 16);
  return (sum2 << 16) | sum1;
}

}  // namespace detail

using namespace detail;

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
  state.done.resize(state.schema.row_count());
  if (H5Dread(ds, H5T_NATIVE_UINT8, H5S_ALL, H5S_ALL, H5P_DEFAULT, state.done.data()) < 0) {
    // A damaged mask (its checksum fails): a row counts as written when every variable
    // has its chunk; a resume then verifies their checksums before keeping them.
    H5Eclear2(H5E_DEFAULT);
    state.mask_damaged = true;
    const std::vector<hsize_t> lead = h5::dataset_dims(ds, h5::where(state.file.string(), kDoneName));
    std::vector<h5::Dataset> vars;
    std::vector<std::size_t> ranks;
    for (const auto& v : state.schema.variables) {
      vars.push_back(open_dataset(f, state.file, v.name));
      ranks.push_back(h5::dataset_dims(vars.back(), h5::where(state.file.string(), v.name)).size());
    }
    for (std::size_t r = 0; r < state.done.size(); ++r) {
      bool all = true;
      for (std::size_t vi = 0; vi < vars.size() && all; ++vi) all = row_chunk_stored(vars[vi], lead, ranks[vi], r);
      state.done[r] = all ? 1 : 0;
    }
  }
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
