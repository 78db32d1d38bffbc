#include "outputs/mpi_writer.hpp"
#include "outputs/h5_types.hpp"

#include <hdf5.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <numeric>
#include <string>

namespace vcmap::out {

namespace fs = std::filesystem;
using h5::check;
using h5::check_id;
using clock_type = std::chrono::steady_clock;

namespace {

using detail::native_type;
using detail::type_size;
using detail::unravel;

double since(clock_type::time_point t0) {
  return std::chrono::duration<double>(clock_type::now() - t0).count();
}

}  // namespace

struct MpiStudyWriter::Impl {
  MPI_Comm comm = MPI_COMM_NULL;
  int rank = 0, size = 1;
  fs::path partial;
  std::string at;
  StudySchema schema;
  MpiWriterOptions options;
  std::vector<std::size_t> count_per_row;  ///< values per row of each variable
  h5::File file;
  std::vector<h5::Dataset> vars;
  std::vector<std::vector<hsize_t>> var_dims;
  h5::Dataset done_ds;
  std::vector<hsize_t> done_dims;
  h5::PropList dxpl;

  std::vector<std::uint8_t> done;
  struct Pending {
    std::size_t row;
    std::vector<std::vector<unsigned char>> data;  ///< per variable, native bytes
  };
  std::vector<Pending> pending;
  std::size_t pending_bytes = 0;
  std::vector<std::size_t> unflushed;  ///< rows of this rank written since the last flush
  clock_type::time_point last_round = clock_type::now(), last_flush = clock_type::now();
  std::size_t rows_total = 0;
  bool closed = false;

  std::string var_at(std::size_t vi) const { return h5::where(partial.string(), schema.variables[vi].name); }

  /// Selects `rows` (ascending) of variable `vi` in `space`, or nothing.
  void select_rows(std::size_t vi, const std::vector<std::size_t>& rows, hid_t space) const {
    const std::vector<hsize_t>& dims = var_dims[vi];
    if (rows.empty()) {
      check(H5Sselect_none(space), "selecting nothing", var_at(vi));
      return;
    }
    std::vector<hsize_t> start(dims.size(), 0), count = dims;
    for (std::size_t i = 0; i < done_dims.size(); ++i) count[i] = 1;
    bool first = true;
    for (std::size_t r : rows) {
      if (!done_dims.empty()) unravel(r, done_dims, start.data());
      check(H5Sselect_hyperslab(space, first ? H5S_SELECT_SET : H5S_SELECT_OR, start.data(), nullptr,
                                count.data(), nullptr),
            "selecting row " + std::to_string(r), var_at(vi));
      first = false;
    }
  }

  void write_pending(MpiWriterStats& st) {
    std::sort(pending.begin(), pending.end(), [](const Pending& a, const Pending& b) { return a.row < b.row; });
    std::vector<std::size_t> rows;
    for (const Pending& p : pending) rows.push_back(p.row);
    std::vector<unsigned char> buf;
    for (std::size_t vi = 0; vi < vars.size(); ++vi) {
      const std::string w = var_at(vi);
      const std::size_t bytes_row = count_per_row[vi] * type_size(schema.variables[vi].type);
      buf.resize(bytes_row * rows.size());
      for (std::size_t i = 0; i < pending.size(); ++i)
        std::memcpy(buf.data() + i * bytes_row, pending[i].data[vi].data(), bytes_row);
      h5::Dataspace fspace(check_id(H5Dget_space(vars[vi]), "getting a dataspace", w));
      select_rows(vi, rows, fspace);
      const hsize_t n = std::max<hsize_t>(1, count_per_row[vi] * rows.size());
      h5::Dataspace mspace = h5::make_space({n}, w);
      if (rows.empty()) check(H5Sselect_none(mspace), "selecting nothing", w);
      check(H5Dwrite(vars[vi], native_type(schema.variables[vi].type), mspace, fspace, dxpl,
                     rows.empty() ? nullptr : buf.data()),
            "collectively writing " + std::to_string(rows.size()) + " row(s)", w);
      st.bytes_written += buf.size();
    }
    st.rows_written += rows.size();
    unflushed.insert(unflushed.end(), rows.begin(), rows.end());
    pending.clear();
    pending_bytes = 0;
  }

  /// Collective: data to disk, then the done marks of `unflushed`, then those too. The
  /// done mask is one chunk shared by all rows: rank 0 writes every rank's marks, so that
  /// no chunk has two writers (HDF5 1.10's shared-chunk exchange of filtered collective
  /// writes hung in testing).
  void flush(MpiWriterStats& st) {
    const auto t0 = clock_type::now();
    check(H5Fflush(file, H5F_SCOPE_GLOBAL), "flushing", at);
    const std::string w = h5::where(partial.string(), kDoneName);
    {
      std::vector<unsigned long long> mine(unflushed.begin(), unflushed.end());
      int n = static_cast<int>(mine.size());
      std::vector<int> counts(size), displs(size);
      MPI_Gather(&n, 1, MPI_INT, counts.data(), 1, MPI_INT, 0, comm);
      std::vector<unsigned long long> all;
      if (rank == 0) {
        for (int r = 1; r < size; ++r) displs[r] = displs[r - 1] + counts[r - 1];
        all.resize(static_cast<std::size_t>(displs[size - 1] + counts[size - 1]));
      }
      MPI_Gatherv(mine.data(), n, MPI_UNSIGNED_LONG_LONG, all.data(), counts.data(), displs.data(),
                  MPI_UNSIGNED_LONG_LONG, 0, comm);
      unflushed.assign(all.begin(), all.end());  // empty on ranks > 0
    }
    std::sort(unflushed.begin(), unflushed.end());
    h5::Dataspace fspace(check_id(H5Dget_space(done_ds), "getting a dataspace", w));
    if (unflushed.empty()) {
      check(H5Sselect_none(fspace), "selecting nothing", w);
    } else if (done_dims.empty()) {
      check(H5Sselect_all(fspace), "selecting the done flag", w);
    } else {
      std::vector<hsize_t> start(done_dims.size()), one(done_dims.size(), 1);
      bool first = true;
      for (std::size_t r : unflushed) {
        unravel(r, done_dims, start.data());
        check(H5Sselect_hyperslab(fspace, first ? H5S_SELECT_SET : H5S_SELECT_OR, start.data(), nullptr,
                                  one.data(), nullptr),
              "selecting row " + std::to_string(r), w);
        first = false;
      }
    }
    std::vector<std::uint8_t> ones(std::max<std::size_t>(1, unflushed.size()), 1);
    h5::Dataspace mspace = h5::make_space({ones.size()}, w);
    if (unflushed.empty()) check(H5Sselect_none(mspace), "selecting nothing", w);
    check(H5Dwrite(done_ds, H5T_NATIVE_UINT8, mspace, fspace, dxpl, ones.data()), "writing done marks", w);
    check(H5Fflush(file, H5F_SCOPE_GLOBAL), "flushing", at);
    for (std::size_t r : unflushed) done[r] = 1;  // rank 0 holds the whole mask
    unflushed.clear();
    last_flush = clock_type::now();
    ++st.flushes;
    st.flush_seconds += since(t0);
  }
};

MpiStudyWriter::MpiStudyWriter(MPI_Comm comm, const fs::path& partial, const StudySchema& schema,
                               std::vector<std::uint8_t> done, const MpiWriterOptions& options)
    : impl_(std::make_unique<Impl>()) {
  auto guard = h5::lock();
  Impl& m = *impl_;
  m.comm = comm;
  MPI_Comm_rank(comm, &m.rank);
  MPI_Comm_size(comm, &m.size);
  m.partial = partial;
  m.at = h5::where(partial.string());
  m.schema = schema;
  m.options = options;
  m.done = std::move(done);
  if (m.done.size() != schema.row_count())
    throw OutputError("MpiStudyWriter: done mask of " + std::to_string(m.done.size()) + " rows for a study of " +
                      std::to_string(schema.row_count()) + " rows");
  for (const Variable& v : schema.variables) m.count_per_row.push_back(schema.row_length() * schema.values_per_point(v));

  h5::PropList fapl = h5::file_access(m.at);
  check(H5Pset_fapl_mpio(fapl, comm, MPI_INFO_NULL), "selecting the MPI-IO driver", m.at);
  check(H5Pset_all_coll_metadata_ops(fapl, true), "asking for collective metadata reads", m.at);
  check(H5Pset_coll_metadata_write(fapl, true), "asking for collective metadata writes", m.at);
  m.file = h5::File(check_id(H5Fopen(partial.c_str(), H5F_ACC_RDWR, fapl), "opening for parallel writing", m.at));
  for (std::size_t vi = 0; vi < schema.variables.size(); ++vi) {
    const std::string w = m.var_at(vi);
    h5::Dataset ds(check_id(H5Dopen2(m.file, schema.variables[vi].name.c_str(), H5P_DEFAULT), "opening variable", w));
    m.var_dims.push_back(h5::dataset_dims(ds, w));
    m.vars.push_back(std::move(ds));
  }
  const std::string w = h5::where(partial.string(), kDoneName);
  m.done_ds = h5::Dataset(check_id(H5Dopen2(m.file, kDoneName, H5P_DEFAULT), "opening the done mask", w));
  m.done_dims = h5::dataset_dims(m.done_ds, w);
  m.dxpl = h5::make_plist(H5P_DATASET_XFER, m.at);
  check(H5Pset_dxpl_mpio(m.dxpl, H5FD_MPIO_COLLECTIVE), "asking for collective transfers", m.at);
  // Collective at the HDF5 level (required for deflate), independent MPI-IO underneath:
  // each rank's chunks are its own, so two-phase collective buffering only moves data
  // between ranks (measured 20 % less write time; VCMAP_MPIO_INDIVIDUAL=0 turns it off).
  // VCMAP_MPIO_CHUNK=one|multi picks HDF5's chunk I/O mode (default: HDF5 decides;
  // multi measured 2-3x slower). Knobs for measurements, README "Running on a cluster".
  if (const char* e = std::getenv("VCMAP_MPIO_INDIVIDUAL"); !e || *e != '0')
    check(H5Pset_dxpl_mpio_collective_opt(m.dxpl, H5FD_MPIO_INDIVIDUAL_IO), "asking for individual MPI-IO", m.at);
  if (const char* e = std::getenv("VCMAP_MPIO_CHUNK"); e && (*e == 'o' || *e == 'm'))
    check(H5Pset_dxpl_mpio_chunk_opt(m.dxpl, *e == 'o' ? H5FD_MPIO_CHUNK_ONE_IO : H5FD_MPIO_CHUNK_MULTI_IO),
          "choosing the chunk I/O mode", m.at);
}

MpiStudyWriter::~MpiStudyWriter() {
  if (!impl_) return;
  auto guard = h5::lock();
  impl_->vars.clear();
  impl_->done_ds.reset();
  impl_->file.reset();
}

void MpiStudyWriter::add(std::size_t row, std::span<const ConstBuffer> buffers) {
  Impl& m = *impl_;
  if (row >= m.done.size())
    throw OutputError("row " + std::to_string(row) + " out of range (" + std::to_string(m.done.size()) +
                      " rows) for '" + m.partial.string() + "'");
  if (buffers.size() != m.schema.variables.size())
    throw OutputError("MpiStudyWriter::add got " + std::to_string(buffers.size()) + " buffers for " +
                      std::to_string(m.schema.variables.size()) + " variables of '" + m.partial.string() + "'");
  Impl::Pending p;
  p.row = row;
  for (std::size_t vi = 0; vi < buffers.size(); ++vi) {
    const Variable& v = m.schema.variables[vi];
    if (buffers[vi].type != v.type || buffers[vi].count != m.count_per_row[vi])
      throw OutputError("MpiStudyWriter::add: buffer for variable '" + v.name + "' holds " +
                        std::to_string(buffers[vi].count) + " " + type_name(buffers[vi].type) + " values; expected " +
                        std::to_string(m.count_per_row[vi]) + " " + type_name(v.type));
    const auto* b = static_cast<const unsigned char*>(buffers[vi].data);
    p.data.emplace_back(b, b + buffers[vi].count * type_size(v.type));
    m.pending_bytes += p.data.back().size();
  }
  m.pending.push_back(std::move(p));
}

bool MpiStudyWriter::wants_round() const {
  const Impl& m = *impl_;
  return m.pending_bytes >= m.options.max_pending_bytes || clock_type::now() - m.last_round >= m.options.round_interval;
}

MpiStudyWriter::RoundResult MpiStudyWriter::round(bool finished, bool stop) {
  auto guard = h5::lock();
  Impl& m = *impl_;
  const auto t0 = clock_type::now();
  // [still computing, stop, rows queued, flush due (rank 0 decides)]
  long long in[4] = {finished ? 0 : 1, stop ? 1 : 0, static_cast<long long>(m.pending.size()),
                     m.rank == 0 && clock_type::now() - m.last_flush >= m.options.flush_interval ? 1 : 0};
  long long out[4] = {0, 0, 0, 0};
  MPI_Allreduce(in, out, 4, MPI_LONG_LONG, MPI_SUM, m.comm);
  stats_.wait_seconds += since(t0);
  ++stats_.rounds;
  RoundResult r;
  r.all_finished = out[0] == 0;
  r.stop = out[1] > 0;
  if (out[2] > 0) {
    const auto t1 = clock_type::now();
    m.write_pending(stats_);
    stats_.write_seconds += since(t1);
    m.rows_total += static_cast<std::size_t>(out[2]);
  }
  if (out[3] > 0 || r.all_finished) m.flush(stats_);
  r.rows_total = m.rows_total;
  m.last_round = clock_type::now();
  return r;
}

void MpiStudyWriter::close() {
  auto guard = h5::lock();
  Impl& m = *impl_;
  if (m.closed) return;
  if (!m.pending.empty()) m.write_pending(stats_);  // only reached when every rank calls close()
  m.flush(stats_);
  // Every rank learns the whole done mask (each knows only its own rows).
  std::vector<std::uint8_t> all(m.done.size());
  MPI_Allreduce(m.done.data(), all.data(), static_cast<int>(m.done.size()), MPI_UINT8_T, MPI_MAX, m.comm);
  m.done = std::move(all);
  m.vars.clear();
  m.done_ds.close(h5::where(m.partial.string(), kDoneName));
  m.dxpl.reset();
  m.file.close(m.at);
  m.closed = true;
}

std::size_t MpiStudyWriter::rows_done() const {
  return static_cast<std::size_t>(std::count(impl_->done.begin(), impl_->done.end(), 1));
}

void finalize_study_file(const fs::path& partial, const fs::path& final_path, const Attributes& end_attributes,
                         std::size_t rows_done, std::size_t row_count, bool force) {
  auto guard = h5::lock();
  const std::string at = h5::where(partial.string());
  {
    h5::File f(check_id(H5Fopen(partial.c_str(), H5F_ACC_RDWR, h5::file_access(at)), "opening to finalize", at));
    for (const auto& [name, value] : end_attributes) h5::write_attribute(f, name, value, at);
    h5::write_attribute(f, "rows_done", static_cast<std::int64_t>(rows_done), at);
    h5::write_attribute(f, "complete", static_cast<std::int64_t>(rows_done == row_count), at);
    f.close(at);
  }
  if (fs::exists(final_path) && !force)
    throw OutputError("'" + final_path.string() + "' appeared while the study ran; refusing to overwrite it "
                      "without force (the result stays in '" + partial.string() + "')");
  std::error_code ec;
  fs::rename(partial, final_path, ec);
  if (ec)
    throw OutputError("cannot rename '" + partial.string() + "' to '" + final_path.string() + "': " + ec.message());
}

}  // namespace vcmap::out
