// StudyWriter::open_for_resume: checks that a .partial belongs to the study, then
// copies its finished rows (verified: stored, checksums right) into a fresh layout that
// replaces it.
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <sstream>

#include "outputs/study_writer_impl.hpp"
#include "outputs/write_fault.hpp"

namespace vcmap::out {

namespace fs = std::filesystem;
using h5::check;
using h5::check_id;
using namespace detail;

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

namespace {

/// Throws ResumeMismatch if the stored study differs from `expected`.
void check_same_study(const StudyState& state, const StudySchema& expected, const WriterOptions& options,
                      const fs::path& partial) {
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

}

/// Reads row `r` of every variable of the old file into `buf`; false if a chunk is
/// missing, unreadable or fails its checksum.
bool read_finished_row(const std::vector<h5::Dataset>& old_vars, const StudyWriter::Impl& m, std::size_t r,
                       RowBuffer& buf, const std::vector<ConstBuffer>& views, const std::string& old_at) {
  for (std::size_t vi = 0; vi < old_vars.size(); ++vi) {
    // A chunk never written reads as fill values without an error: look it up first.
    if (!row_chunk_stored(old_vars[vi], m.done_dims, m.var_dims[vi].size(), r)) return false;
    h5::Dataspace fspace(check_id(H5Dget_space(old_vars[vi]), "getting a dataspace", old_at));
    m.select_row(vi, r, fspace);
    h5::Dataspace mspace = h5::make_space({views[vi].count}, old_at);
    // A row cut by a kill, or damaged since (Fletcher32 fails), is recomputed.
    if (H5Dread(old_vars[vi], native_type(m.schema.variables[vi].type), mspace, fspace, H5P_DEFAULT,
                buf.raw(vi)) < 0) {
      H5Eclear2(H5E_DEFAULT);
      return false;
    }
  }
  return true;
}

/// Copies the verified finished rows of `partial` into the freshly laid-out file of `m`.
void copy_finished_rows(StudyWriter::Impl& m, const fs::path& partial, const StudyState& state) {
  const std::string old_at = h5::where(partial.string());
  h5::File old(check_id(H5Fopen(partial.c_str(), H5F_ACC_RDONLY, h5::file_access(old_at)), "opening for resume",
                        old_at));
  std::vector<h5::Dataset> old_vars;
  for (const auto& v : m.schema.variables)
    old_vars.emplace_back(check_id(H5Dopen2(old, v.name.c_str(), H5P_DEFAULT), "opening for resume",
                                   h5::where(partial.string(), v.name)));
  RowBuffer buf(m.schema);
  const std::vector<ConstBuffer> views = buf.views();
  m.resume.mask_damaged = state.mask_damaged;
  for (std::size_t r = 0; r < state.done.size(); ++r) {
    if (!state.done[r]) continue;
    if (m.options.stop && m.options.stop->load())
      throw Interrupted("resume of '" + partial.string() + "' stopped while copying its finished rows (" +
                        std::to_string(m.resume.rows_kept) + " of " + std::to_string(state.rows_done) +
                        " copied); '" + partial.string() + "' is unchanged");
    ++m.resume.rows_marked;
    if (!read_finished_row(old_vars, m, r, buf, views, old_at)) {
      ++m.resume.rows_damaged;
      continue;
    }
    m.store_row(r, views);
    m.row_written(r, false);
    ++m.resume.rows_kept;
  }
}

/// A .partial shorter than its superblock records (HDF5: "truncated file") is extended to
/// that length, so that it opens; returns the bytes added (0 if it opened as it was).
std::uintmax_t restore_length(const fs::path& partial) {
  const h5::PropList fapl = h5::file_access(h5::where(partial.string()));  // named: see open_readonly
  const hid_t id = H5Fopen(partial.c_str(), H5F_ACC_RDONLY, fapl);
  if (id >= 0) {
    H5Fclose(id);
    return 0;
  }
  const std::uintmax_t end = stored_end(h5::error_stack());
  const std::uintmax_t size = fs::file_size(partial);
  if (end <= size) return 0;
  if (::truncate(partial.c_str(), static_cast<off_t>(end)) != 0)
    throw WriteError("cannot extend '" + partial.string() + "' to the " + std::to_string(end) +
                     " bytes its superblock records: " + fault::errno_text(errno));
  return end - size;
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
  if (fs::is_directory(path)) throw OutputError("cannot write '" + path.string() + "': it is a directory");
  if (fs::exists(path) && !options.force)
    throw OutputError("'" + path.string() + "' exists; refusing to resume into it without force");

  FileLock writer_lock(partial);
  const std::uintmax_t restored = restore_length(partial);
  StudyState state;
  try {
    state = read_state(partial);
  } catch (const H5Error& e) {
    throw OutputError("cannot resume '" + partial.string() + "': it is damaged beyond its rows (" + e.what() +
                      "); start over with force");
  }
  check_same_study(state, expected, options, partial);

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
  impl->resume.bytes_restored = restored;
  // Lay out a fresh file next to the .partial, copy the done rows into it, then replace.
  const fs::path rebuild = resume_copy_path(partial);
  impl->partial_path = rebuild;
  impl->at = h5::where(rebuild.string());
  impl->create_file();
  try {
    copy_finished_rows(*impl, partial, state);
    impl->flush();
  } catch (...) {
    // Stopped, a full disk, a damaged file: the copy goes, the .partial stays as it was.
    impl->vars.clear();
    impl->var_spaces.clear();
    impl->done_ds.reset();
    fault::detach_from_disk(impl->file);
    impl->file.reset();
    impl->writer_lock.release();
    std::error_code ec;
    fs::remove(rebuild, ec);
    throw;
  }
  std::error_code ec;
  fs::rename(rebuild, partial, ec);  // the open file and its lock move with the name
  if (ec)
    throw OutputError("cannot replace '" + partial.string() + "' by '" + rebuild.string() + "': " + ec.message());
  impl->partial_path = partial;
  impl->at = h5::where(partial.string());
  writer_lock.release();
  return StudyWriter(std::move(impl));
}

}  // namespace vcmap::out
