// A thin RAII layer over the HDF5 C API: move-only handles that close themselves, checks
// that turn HDF5 failures into exceptions carrying the HDF5 error stack and the file /
// object name, and attribute helpers following docs/hdf5-layout.md §4-§6.
//
// HDF5's automatic error printing is switched off for every thread that goes through
// this layer: library code never prints. Every public entry point of vcmap::out takes
// the lock from h5::lock(), so the writer may be driven by a dedicated thread while
// another thread reads a different file, even with an HDF5 built without thread safety.
#pragma once

#include <hdf5.h>

#include <cstdint>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <variant>
#include <vector>

#include "grids/schema.hpp"

namespace vcmap::out {

/// An HDF5 call failed. what() names the operation, the file and the object, then the
/// HDF5 error stack (innermost message last).
class H5Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Attribute values (grids/schema.hpp). Strings are written as fixed-length,
/// null-terminated UTF-8 scalars; scalars use a scalar dataspace; vectors a 1-D one.
using grid::AttrValue;
using grid::Attributes;
using grid::find_attribute;
using grid::to_string;

namespace h5 {

/// Serialises every use of HDF5 by vcmap::out (recursive: entry points may nest).
std::unique_lock<std::recursive_mutex> lock();

/// Turns off HDF5's automatic error printing for the calling thread (error stacks are
/// per thread in thread-safe builds). Cheap after the first call on a thread.
void silence_errors();

/// The calling thread's HDF5 error stack as "func(): message; func(): message".
std::string error_stack();

/// Throws H5Error("<what> failed for <where>: <stack>").
[[noreturn]] void fail(std::string_view what, std::string_view where);

/// Returns `id` if it is valid, else throws via fail().
hid_t check_id(hid_t id, std::string_view what, std::string_view where);

/// Returns `status` if it is non-negative (herr_t and htri_t), else throws via fail().
int check(int status, std::string_view what, std::string_view where);

/// A move-only owner of one HDF5 identifier, closed with `Close` on destruction.
template <herr_t (*Close)(hid_t)>
class Handle {
 public:
  Handle() = default;
  explicit Handle(hid_t id) : id_(id) {}
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  Handle(Handle&& other) noexcept : id_(std::exchange(other.id_, H5I_INVALID_HID)) {}
  Handle& operator=(Handle&& other) noexcept {
    if (this != &other) {
      reset();
      id_ = std::exchange(other.id_, H5I_INVALID_HID);
    }
    return *this;
  }
  ~Handle() { reset(); }

  hid_t get() const { return id_; }
  operator hid_t() const { return id_; }  // NOLINT: handles are passed to the C API
  bool valid() const { return id_ >= 0; }

  /// Closes now, ignoring errors (destructor semantics).
  void reset() {
    if (id_ >= 0) Close(id_);
    id_ = H5I_INVALID_HID;
  }
  /// Closes now and throws if HDF5 reports a failure (e.g. a file that cannot be flushed).
  void close(std::string_view where) {
    if (id_ < 0) return;
    const hid_t id = std::exchange(id_, H5I_INVALID_HID);
    check(Close(id), "closing", where);
  }

 private:
  hid_t id_ = H5I_INVALID_HID;
};

using File = Handle<H5Fclose>;
using Group = Handle<H5Gclose>;
using Dataset = Handle<H5Dclose>;
using Dataspace = Handle<H5Sclose>;
using Datatype = Handle<H5Tclose>;
using PropList = Handle<H5Pclose>;
using Attribute = Handle<H5Aclose>;

/// A simple dataspace of `dims` (a scalar one when dims is empty).
Dataspace make_space(const std::vector<hsize_t>& dims, std::string_view where);

/// Fixed-length, null-terminated UTF-8 string type holding `length` bytes plus the NUL.
Datatype fixed_utf8_type(std::size_t length, std::string_view where);

/// Variable-length UTF-8 string type.
Datatype vlen_utf8_type(std::string_view where);

/// Property list of `cls` (H5P_FILE_CREATE, H5P_DATASET_CREATE, ...).
PropList make_plist(hid_t cls, std::string_view where);

/// Dataset transfer list whose type-conversion and background buffers hold `elements`
/// values of up to 64 bytes (at least 4 KiB), for reading or writing a small dataset that
/// needs conversion (variable-length strings): HDF5's default allocates and zeroes 1 MiB
/// for each buffer on every such call (perf: 2 % of a workspace study's run).
PropList small_transfer(std::size_t elements, std::string_view where);

/// Dataset creation list with attribute creation order tracked and indexed
/// (docs/hdf5-layout.md §2): study files and summaries.
PropList dataset_plist(std::string_view where);

/// File access list used for every file vcmap::out opens: HDF5's flock()-based file
/// locking off, so readers can look at a study while it is written (the writer guards
/// against a second writer with its own fcntl lock), and so one process may open the
/// same file for writing and reading without "file locking flag values don't match".
PropList file_access(std::string_view where);

/// Creates (or replaces) attribute `name` on `obj`.
void write_attribute(hid_t obj, const std::string& name, const AttrValue& value,
                     std::string_view where);

/// write_attribute of a string, skipped when `value` is empty (an optional attribute).
void write_string_attr(hid_t obj, const std::string& name, const std::string& value, std::string_view where);

/// Writes a scalar attribute of the given native type (e.g. `_FillValue` of a uint8).
void write_scalar_attribute(hid_t obj, const std::string& name, hid_t native_type,
                            const void* value, std::string_view where);

/// Reads attribute `name` of `obj`; nullopt when absent or of a type this layer does not
/// map (references, compounds, ...).
std::optional<AttrValue> read_attribute(hid_t obj, const std::string& name,
                                        std::string_view where);

/// Names of the attributes of `obj`, in creation order when tracked, else by name.
std::vector<std::string> attribute_names(hid_t obj, std::string_view where);

/// Every attribute of `obj` that read_attribute maps, in creation order, skipping the
/// dimension-scale bookkeeping (CLASS, NAME, DIMENSION_LIST, REFERENCE_LIST) and
/// `_Netcdf4*` / `_NCProperties`.
Attributes read_attributes(hid_t obj, std::string_view where);

/// Names of the links directly in group `loc`, in creation order when tracked.
std::vector<std::string> link_names(hid_t loc, std::string_view where);

/// True if `loc` has a link called `name`.
bool link_exists(hid_t loc, const std::string& name, std::string_view where);

/// Dimensions of the dataspace of dataset `ds` (empty for a scalar).
std::vector<hsize_t> dataset_dims(hid_t ds, std::string_view where);

/// "<file>" or "<file>:/<object>", for messages.
std::string where(std::string_view file, std::string_view object = {});

}  // namespace h5
}  // namespace vcmap::out
