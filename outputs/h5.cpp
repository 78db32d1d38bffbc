#include "outputs/h5.hpp"

#include <algorithm>
#include <cstdio>
#include <cstring>

namespace vcmap::out {

namespace h5 {

std::unique_lock<std::recursive_mutex> lock() {
  static std::recursive_mutex mutex;
  std::unique_lock<std::recursive_mutex> guard(mutex);
  silence_errors();
  return guard;
}

void silence_errors() {
  thread_local bool silenced = false;
  if (!silenced) {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    silenced = true;
  }
}

namespace {
herr_t collect_error(unsigned n, const H5E_error2_t* err, void* data) {
  auto& out = *static_cast<std::string*>(data);
  if (n) out += "; ";
  out += err->func_name ? err->func_name : "?";
  out += "(): ";
  out += err->desc ? err->desc : "";
  char minor[160] = "";
  if (H5Eget_msg(err->min_num, nullptr, minor, sizeof minor) > 0 && minor[0]) {
    out += " (";
    out += minor;
    out += ")";
  }
  return 0;
}
}  // namespace

std::string error_stack() {
  std::string out;
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_DOWNWARD, collect_error, &out);
  H5Eclear2(H5E_DEFAULT);
  return out.empty() ? std::string("no HDF5 error stack") : out;
}

void fail(std::string_view what, std::string_view where) {
  const std::string stack = error_stack();
  std::string msg = "HDF5: ";
  msg += what;
  msg += " failed for ";
  msg += where;
  msg += ": ";
  msg += stack;
  throw H5Error(msg);
}

hid_t check_id(hid_t id, std::string_view what, std::string_view where) {
  if (id < 0) fail(what, where);
  return id;
}

int check(int status, std::string_view what, std::string_view where) {
  if (status < 0) fail(what, where);
  return status;
}

std::string where(std::string_view file, std::string_view object) {
  std::string s;
  s.reserve(file.size() + object.size() + 16);
  s += '\'';
  s += file;
  s += '\'';
  if (!object.empty()) {
    s += " object '";
    s += object;
    s += "'";
  }
  return s;
}

Dataspace make_space(const std::vector<hsize_t>& dims, std::string_view where) {
  if (dims.empty()) return Dataspace(check_id(H5Screate(H5S_SCALAR), "creating a scalar dataspace", where));
  return Dataspace(check_id(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr),
                            "creating a dataspace", where));
}

Datatype fixed_utf8_type(std::size_t length, std::string_view where) {
  Datatype t(check_id(H5Tcopy(H5T_C_S1), "copying the string type", where));
  check(H5Tset_size(t, length + 1), "sizing a string type", where);
  check(H5Tset_strpad(t, H5T_STR_NULLTERM), "setting string padding", where);
  check(H5Tset_cset(t, H5T_CSET_UTF8), "setting UTF-8", where);
  return t;
}

Datatype vlen_utf8_type(std::string_view where) {
  Datatype t(check_id(H5Tcopy(H5T_C_S1), "copying the string type", where));
  check(H5Tset_size(t, H5T_VARIABLE), "making a variable-length string type", where);
  check(H5Tset_cset(t, H5T_CSET_UTF8), "setting UTF-8", where);
  return t;
}

PropList make_plist(hid_t cls, std::string_view where) {
  return PropList(check_id(H5Pcreate(cls), "creating a property list", where));
}

PropList small_transfer(std::size_t elements, std::string_view where) {
  PropList dxpl = make_plist(H5P_DATASET_XFER, where);
  const std::size_t bytes = std::max<std::size_t>(4096, elements * 64);
  check(H5Pset_buffer(dxpl, bytes, nullptr, nullptr), "sizing the conversion buffer", where);
  return dxpl;
}

PropList dataset_plist(std::string_view where) {
  PropList dcpl = make_plist(H5P_DATASET_CREATE, where);
  check(H5Pset_attr_creation_order(dcpl, H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED),
        "tracking attribute creation order", where);
  return dcpl;
}

void write_string_attr(hid_t obj, const std::string& name, const std::string& value, std::string_view where) {
  if (!value.empty()) write_attribute(obj, name, value, where);
}

PropList file_access(std::string_view where) {
  PropList fapl = make_plist(H5P_FILE_ACCESS, where);
  check(H5Pset_file_locking(fapl, false, true), "disabling HDF5 file locking", where);
  return fapl;
}

namespace {
template <class T>
void write_array_attribute(hid_t obj, const std::string& name, hid_t type, const std::vector<T>& v,
                           const std::string& at) {
  Dataspace space = make_space({static_cast<hsize_t>(v.size())}, at);
  Attribute a(check_id(H5Acreate2(obj, name.c_str(), type, space, H5P_DEFAULT, H5P_DEFAULT),
                       "creating attribute '" + name + "'", at));
  check(H5Awrite(a, type, v.data()), "writing attribute '" + name + "'", at);
}
}  // namespace

void write_scalar_attribute(hid_t obj, const std::string& name, hid_t native_type, const void* value,
                            std::string_view where) {
  const std::string at(where);
  if (check(H5Aexists(obj, name.c_str()), "looking up attribute '" + name + "'", at) > 0)
    check(H5Adelete(obj, name.c_str()), "replacing attribute '" + name + "'", at);
  Dataspace space = make_space({}, at);
  Attribute a(check_id(H5Acreate2(obj, name.c_str(), native_type, space, H5P_DEFAULT, H5P_DEFAULT),
                       "creating attribute '" + name + "'", at));
  check(H5Awrite(a, native_type, value), "writing attribute '" + name + "'", at);
}

void write_attribute(hid_t obj, const std::string& name, const AttrValue& value, std::string_view where) {
  const std::string at(where);
  if (check(H5Aexists(obj, name.c_str()), "looking up attribute '" + name + "'", at) > 0)
    check(H5Adelete(obj, name.c_str()), "replacing attribute '" + name + "'", at);
  std::visit(
      [&](const auto& v) {
        using T = std::decay_t<decltype(v)>;
        if constexpr (std::is_same_v<T, std::string>) {
          Datatype type = fixed_utf8_type(v.size(), at);
          Dataspace space = make_space({}, at);
          Attribute a(check_id(H5Acreate2(obj, name.c_str(), type, space, H5P_DEFAULT, H5P_DEFAULT),
                               "creating attribute '" + name + "'", at));
          check(H5Awrite(a, type, v.c_str()), "writing attribute '" + name + "'", at);
        } else if constexpr (std::is_same_v<T, double>) {
          write_scalar_attribute(obj, name, H5T_NATIVE_DOUBLE, &v, at);
        } else if constexpr (std::is_same_v<T, std::int64_t>) {
          write_scalar_attribute(obj, name, H5T_NATIVE_INT64, &v, at);
        } else if constexpr (std::is_same_v<T, std::vector<double>>) {
          write_array_attribute(obj, name, H5T_NATIVE_DOUBLE, v, at);
        } else if constexpr (std::is_same_v<T, std::vector<std::uint8_t>>) {
          write_array_attribute(obj, name, H5T_NATIVE_UINT8, v, at);
        } else if constexpr (std::is_same_v<T, std::vector<std::int32_t>>) {
          write_array_attribute(obj, name, H5T_NATIVE_INT32, v, at);
        } else if constexpr (std::is_same_v<T, std::vector<std::uint32_t>>) {
          write_array_attribute(obj, name, H5T_NATIVE_UINT32, v, at);
        } else {
          write_array_attribute(obj, name, H5T_NATIVE_INT64, v, at);
        }
      },
      value);
}

namespace {
template <class T>
std::vector<T> read_all(hid_t attr, hid_t mem_type, std::size_t n, const std::string& what,
                        const std::string& at) {
  std::vector<T> v(n);
  check(H5Aread(attr, mem_type, v.data()), what, at);
  return v;
}
}  // namespace

std::optional<AttrValue> read_attribute(hid_t obj, const std::string& name, std::string_view where) {
  const std::string at(where);
  const std::string what = "reading attribute '" + name + "'";
  if (check(H5Aexists(obj, name.c_str()), what, at) == 0) return std::nullopt;
  Attribute a(check_id(H5Aopen(obj, name.c_str(), H5P_DEFAULT), what, at));
  Datatype type(check_id(H5Aget_type(a), what, at));
  Dataspace space(check_id(H5Aget_space(a), what, at));
  const H5S_class_t space_class = H5Sget_simple_extent_type(space);
  if (space_class == H5S_NULL) return std::nullopt;
  const bool scalar = space_class == H5S_SCALAR;
  const auto n = static_cast<std::size_t>(check_id(H5Sget_simple_extent_npoints(space), what, at));

  switch (H5Tget_class(type)) {
    case H5T_STRING: {
      std::vector<std::string> parts;
      const H5T_cset_t cset = H5Tget_cset(type);
      if (check(H5Tis_variable_str(type), what, at) > 0) {
        Datatype mem = vlen_utf8_type(at);
        check(H5Tset_cset(mem, cset), what, at);
        std::vector<char*> raw(n, nullptr);
        check(H5Aread(a, mem, raw.data()), what, at);
        for (char* s : raw) parts.emplace_back(s ? s : "");
        H5Dvlen_reclaim(mem, space, H5P_DEFAULT, raw.data());
      } else {
        const std::size_t size = H5Tget_size(type);
        Datatype mem(check_id(H5Tcopy(H5T_C_S1), what, at));
        check(H5Tset_size(mem, size), what, at);
        check(H5Tset_cset(mem, cset), what, at);
        check(H5Tset_strpad(mem, H5Tget_strpad(type)), what, at);
        std::vector<char> raw(n * size + 1, '\0');
        check(H5Aread(a, mem, raw.data()), what, at);
        for (std::size_t i = 0; i < n; ++i) {
          const char* s = raw.data() + i * size;
          std::size_t len = strnlen(s, size);
          while (len > 0 && s[len - 1] == ' ' && H5Tget_strpad(type) == H5T_STR_SPACEPAD) --len;
          parts.emplace_back(s, len);
        }
      }
      std::string joined;
      for (std::size_t i = 0; i < parts.size(); ++i) joined += (i ? "\n" : "") + parts[i];
      return joined;
    }
    case H5T_FLOAT: {
      auto v = read_all<double>(a, H5T_NATIVE_DOUBLE, n, what, at);
      if (scalar) return v.at(0);
      return v;
    }
    case H5T_INTEGER: {
      if (scalar) return read_all<std::int64_t>(a, H5T_NATIVE_INT64, n, what, at).at(0);
      const std::size_t size = H5Tget_size(type);
      const bool is_signed = H5Tget_sign(type) == H5T_SGN_2;
      if (size == 1 && !is_signed) return read_all<std::uint8_t>(a, H5T_NATIVE_UINT8, n, what, at);
      if (size == 4 && is_signed) return read_all<std::int32_t>(a, H5T_NATIVE_INT32, n, what, at);
      if (size == 4 && !is_signed) return read_all<std::uint32_t>(a, H5T_NATIVE_UINT32, n, what, at);
      return read_all<std::int64_t>(a, H5T_NATIVE_INT64, n, what, at);
    }
    default:
      return std::nullopt;
  }
}

namespace {
herr_t collect_attr_name(hid_t, const char* name, const H5A_info_t*, void* data) {
  static_cast<std::vector<std::string>*>(data)->emplace_back(name);
  return 0;
}
herr_t collect_link_name(hid_t, const char* name, const H5L_info_t*, void* data) {
  static_cast<std::vector<std::string>*>(data)->emplace_back(name);
  return 0;
}
}  // namespace

std::vector<std::string> attribute_names(hid_t obj, std::string_view where) {
  std::vector<std::string> names;
  if (H5Aiterate2(obj, H5_INDEX_CRT_ORDER, H5_ITER_INC, nullptr, collect_attr_name, &names) < 0) {
    H5Eclear2(H5E_DEFAULT);  // creation order not tracked on this object
    names.clear();
    check(H5Aiterate2(obj, H5_INDEX_NAME, H5_ITER_INC, nullptr, collect_attr_name, &names),
          "listing attributes", where);
  }
  return names;
}

Attributes read_attributes(hid_t obj, std::string_view where) {
  static const char* const internal[] = {"CLASS", "NAME", "DIMENSION_LIST", "REFERENCE_LIST",
                                         "_NCProperties"};
  Attributes out;
  for (const std::string& name : attribute_names(obj, where)) {
    if (std::find(std::begin(internal), std::end(internal), name) != std::end(internal)) continue;
    if (name.rfind("_Netcdf4", 0) == 0) continue;
    if (auto v = read_attribute(obj, name, where)) out.emplace_back(name, std::move(*v));
  }
  return out;
}

std::vector<std::string> link_names(hid_t loc, std::string_view where) {
  std::vector<std::string> names;
  if (H5Literate(loc, H5_INDEX_CRT_ORDER, H5_ITER_INC, nullptr, collect_link_name, &names) < 0) {
    H5Eclear2(H5E_DEFAULT);  // creation order not tracked in this group
    names.clear();
    check(H5Literate(loc, H5_INDEX_NAME, H5_ITER_INC, nullptr, collect_link_name, &names),
          "listing links", where);
  }
  return names;
}

bool link_exists(hid_t loc, const std::string& name, std::string_view where) {
  return check(H5Lexists(loc, name.c_str(), H5P_DEFAULT), "looking up '" + name + "'", where) > 0;
}

std::vector<hsize_t> dataset_dims(hid_t ds, std::string_view where) {
  Dataspace space(check_id(H5Dget_space(ds), "getting a dataspace", where));
  const int rank = check(H5Sget_simple_extent_ndims(space), "getting the rank", where);
  std::vector<hsize_t> dims(static_cast<std::size_t>(rank));
  if (rank > 0) check(H5Sget_simple_extent_dims(space, dims.data(), nullptr), "getting dimensions", where);
  return dims;
}

}  // namespace h5
}  // namespace vcmap::out
