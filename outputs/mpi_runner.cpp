// The MPI strategy of the study runner (only in the -DVCMAP_MPI=ON build): rows
// distributed over the ranks (static blocks or a shared counter), each rank
// multi-threaded inside, all ranks writing the one output file through parallel HDF5
// (outputs/mpi_writer.hpp).
#include <mpi.h>
#include <sys/prctl.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <exception>
#include <memory>
#include <optional>
#include <span>
#include <thread>
#include <vector>

#include "grids/mpi_distribute.hpp"
#include "outputs/file_lock.hpp"
#include "outputs/mpi_writer.hpp"
#include "outputs/study_runner.hpp"

namespace vcmap::out {

namespace fs = std::filesystem;

bool mpi_available() { return true; }

namespace {

/// MPI_Init_thread / MPI_Finalize for the lifetime of the object.
class MpiSession {
 public:
  MpiSession() {
    int argc = 0;
    char** argv = nullptr;
    MPI_Init_thread(&argc, &argv, MPI_THREAD_MULTIPLE, &provided_);
  }
  ~MpiSession() {
    int finalized = 0;
    MPI_Finalized(&finalized);
    if (!finalized) MPI_Finalize();
  }
  int provided() const { return provided_; }

 private:
  int provided_ = 0;
};

/// Copies row `row` of every variable of `partial` into `buf`.
void read_row_into(std::vector<RowReader>& readers, const StudySchema& schema, std::size_t row, RowBuffer* buf) {
  for (std::size_t vi = 0; vi < readers.size(); ++vi) {
    const ArrayData a = readers[vi].row(row);
    switch (schema.variables[vi].type) {
      case ValueType::f64: std::copy(a.values.begin(), a.values.end(), buf->f64(vi).begin()); break;
      case ValueType::u8:
        std::transform(a.values.begin(), a.values.end(), buf->u8(vi).begin(),
                       [](double x) { return static_cast<std::uint8_t>(x); });
        break;
      case ValueType::u32:
        std::transform(a.values.begin(), a.values.end(), buf->u32(vi).begin(),
                       [](double x) { return static_cast<std::uint32_t>(x); });
        break;
      case ValueType::i32:
        std::transform(a.values.begin(), a.values.end(), buf->i32(vi).begin(),
                       [](double x) { return static_cast<std::int32_t>(x); });
        break;
    }
  }
}

/// Phase 1, rank 0 alone: lays out the file (or rebuilds it from the interrupted one)
/// with the serial writer, exactly as a single-process run does; fills `done`.
void lay_out(const fs::path& output, const fs::path& resume_base, const StudySchema& schema, const RunOptions& o,
             std::vector<std::uint8_t>* done) {
  const WriterOptions wo = detail::writer_options(o);
  std::optional<StudyWriter> w;
  if (o.resume) {
    // Checks that the study is unchanged and keeps the interrupted run's attributes.
    w.emplace(StudyWriter::open_for_resume(output, schema, wo));
    StudySchema fresh = schema;
    fresh.attributes = w->stored_attributes();
    for (std::size_t r = 0; r < done->size(); ++r) (*done)[r] = w->row_done(r) ? 1 : 0;
    w->close();
    WriterOptions fo = wo;
    fo.force = true;  // a stray layout of an earlier killed resume
    StudyWriter::create(resume_base, fresh, fo).close();
  } else {
    w.emplace(StudyWriter::create(output, schema, wo));
    for (std::size_t r = 0; r < done->size(); ++r) (*done)[r] = w->row_done(r) ? 1 : 0;
    w->close();
  }
}

/// Every rank copies a block of the done rows of the interrupted file into the fresh
/// layout; returns the rows copied (over all ranks).
std::size_t copy_done_rows(MpiStudyWriter& writer, const fs::path& partial, const StudySchema& schema,
                           const std::vector<std::uint8_t>& done, int rank, int size) {
  std::vector<std::size_t> have;
  for (std::size_t r = 0; r < done.size(); ++r)
    if (done[r]) have.push_back(r);
  const auto [b, e] = grid::static_block(have.size(), rank, size);
  std::vector<RowReader> readers;
  if (b < e)
    for (const Variable& v : schema.variables) readers.emplace_back(partial, v.name);
  RowBuffer buf(schema);
  for (std::size_t i = b; i < e; ++i) {
    read_row_into(readers, schema, have[i], &buf);
    const std::vector<ConstBuffer> v = buf.views();
    writer.add(have[i], std::span<const ConstBuffer>(v));
    if (writer.wants_round()) writer.round(false, false);
  }
  readers.clear();
  for (;;) {
    const MpiStudyWriter::RoundResult r = writer.round(true, false);
    if (r.all_finished) return r.rows_total;
  }
}

/// The ranks of the job and how each computes.
struct Job {
  MPI_Comm comm = MPI_COMM_WORLD;
  int rank = 0, size = 1;
  int threads = 1;  ///< per rank
  grid::Distribution dist = grid::Distribution::dynamic;
  std::string note;  ///< a distribution fallback, for RunStart
};

Job make_job(const MpiSession& session, const RunOptions& options) {
  Job job;
  int local_size = 1;
  MPI_Comm_rank(job.comm, &job.rank);
  MPI_Comm_size(job.comm, &job.size);
  MPI_Comm node;
  MPI_Comm_split_type(job.comm, MPI_COMM_TYPE_SHARED, job.rank, MPI_INFO_NULL, &node);
  MPI_Comm_size(node, &local_size);
  MPI_Comm_free(&node);
  const int hw = std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  job.threads = options.threads > 0 ? options.threads : std::max(1, hw / local_size);
  const auto dist = grid::parse_distribution(options.distribution);
  if (!dist) throw OutputError("distribution \"" + options.distribution + "\": expected static or dynamic");
  job.dist = *dist;
  if (job.dist == grid::Distribution::dynamic && session.provided() < MPI_THREAD_MULTIPLE && job.size > 1) {
    job.note = "note: the MPI library gives no MPI_THREAD_MULTIPLE; using static distribution";
    job.dist = grid::Distribution::static_blocks;
  }
  return job;
}

/// Where the job writes: the .partial, or for resume a fresh layout next to it
/// (HDF5 1.10's collective filtered writes hung on a file whose chunks were partly
/// written serially) that replaces the .partial once the done rows are copied in.
struct Files {
  fs::path output, partial, resume_base, layout;
  Files(const fs::path& out, bool resume) : output(out), partial(partial_path_for(out)), resume_base(out) {
    resume_base += ".mpi";
    layout = resume ? partial_path_for(resume_base) : partial;
  }
};

/// Phase 1: rank 0 lays out the file, every rank gets the done mask. False on the other
/// ranks when rank 0 failed (rank 0 rethrows its error).
bool lay_out_everywhere(const Job& job, const Files& f, const StudySchema& schema, const RunOptions& options,
                        std::vector<std::uint8_t>* done) {
  int code = 0;
  std::exception_ptr error;
  if (job.rank == 0) {
    try {
      lay_out(f.output, f.resume_base, schema, options, done);
    } catch (...) {
      code = 1;
      error = std::current_exception();
    }
  }
  MPI_Bcast(&code, 1, MPI_INT, 0, job.comm);
  if (code != 0) {
    if (job.rank == 0) std::rethrow_exception(error);
    return false;
  }
  MPI_Bcast(done->data(), static_cast<int>(done->size()), MPI_UINT8_T, 0, job.comm);
  return true;
}

/// What phase 2 leaves for the report.
struct Computed {
  grid::RunSummary sum;
  std::size_t rows_written = 0;  ///< rows written by all ranks this run
  std::size_t rows_done = 0;     ///< rows marked done in the file
  MpiWriterStats stats;
  double wall = 0;
};

/// Phase 2, every rank: computes its rows and writes them collectively in rounds.
Computed compute_and_write(const Job& job, const Files& f, const grid::Study& study, const grid::Engine& engine,
                           const StudySchema& schema, const RunOptions& options, const std::vector<std::uint8_t>& done,
                           const std::vector<std::size_t>& rows, std::atomic<bool>* stop, RunObserver& obs) {
  const auto t0 = std::chrono::steady_clock::now();
  MpiWriterOptions mo;
  mo.flush_interval = std::chrono::duration<double>(options.flush_interval);
  // One round per flush interval: every collective write costs each rank a fixed
  // synchronisation, so rounds are as rare as the flush policy allows (memory is bounded
  // by MpiWriterOptions::max_pending_bytes).
  mo.round_interval = mo.flush_interval;
  Computed c;
  std::size_t copied_rows = 0;  // resume: done rows copied from the interrupted file
  MpiStudyWriter writer(job.comm, f.layout, schema,
                        options.resume ? std::vector<std::uint8_t>(done.size(), 0) : done, mo);
  if (options.resume) {
    copied_rows = copy_done_rows(writer, f.partial, schema, done, job.rank, job.size);
    if (job.rank == 0) {
      std::error_code ec;
      fs::rename(f.layout, f.partial, ec);  // the open file moves with its name
      if (ec)
        throw OutputError("cannot replace '" + f.partial.string() + "' by '" + f.layout.string() + "': " + ec.message());
    }
  }
  std::unique_ptr<grid::SharedRowCounter> counter;
  if (job.dist == grid::Distribution::dynamic) counter = std::make_unique<grid::SharedRowCounter>(job.comm, rows.size());
  auto do_round = [&](bool finished) {
    const MpiStudyWriter::RoundResult r = writer.round(finished, stop->load());
    if (r.stop && !stop->load()) stop->store(true);
    c.rows_written = r.rows_total - copied_rows;
    if (job.rank == 0) {
      grid::Progress p;
      p.rows_done = c.rows_written;
      p.rows_total = rows.size();
      p.points_done = c.rows_written * study.row_length();
      p.points_total = rows.size() * study.row_length();
      p.elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      p.status_known = false;
      obs.progress(p);
    }
    return r;
  };
  std::vector<ConstBuffer> views;
  auto sink = [&](const grid::RowResult& r) {
    r.views(&views);
    writer.add(r.row, std::span<const ConstBuffer>(views));
    if (writer.wants_round()) do_round(false);
  };
  auto progress = [&](const grid::Progress&) {
    if (writer.wants_round()) do_round(false);
  };
  grid::EngineOptions eo;
  eo.backend = options.backend;
  eo.threads = job.threads;
  if (counter) {
    grid::RowSource next = [&]() -> std::optional<std::size_t> {
      const std::optional<std::size_t> i = counter->claim();
      if (!i) return std::nullopt;
      return rows[*i];
    };
    c.sum = engine.run(next, rows.size() / job.size, eo, sink, progress, stop);
  } else {
    const auto [b, e] = grid::static_block(rows.size(), job.rank, job.size);
    const std::vector<std::size_t> mine(rows.begin() + b, rows.begin() + e);
    c.sum = engine.run(mine, eo, sink, progress, stop);
  }
  while (!do_round(true).all_finished) {
  }
  counter.reset();  // collective
  writer.close();
  c.rows_done = writer.rows_done();
  c.stats = writer.stats();
  c.wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return c;
}

/// The figures of every rank and the status counts of all, on rank 0.
void gather_figures(const Job& job, const Computed& c, RunReport* rep) {
  const MpiWriterStats& st = c.stats;
  double mine[6] = {static_cast<double>(c.sum.rows_done), c.sum.wall_seconds, st.write_seconds, st.flush_seconds,
                    st.wait_seconds, static_cast<double>(st.bytes_written)};
  std::vector<double> all(6 * static_cast<std::size_t>(job.size));
  MPI_Gather(mine, 6, MPI_DOUBLE, all.data(), 6, MPI_DOUBLE, 0, job.comm);
  unsigned long long counts[4], total_counts[4];
  for (int k = 0; k < 4; ++k) counts[k] = c.sum.status_counts[k];
  MPI_Reduce(counts, total_counts, 4, MPI_UNSIGNED_LONG_LONG, MPI_SUM, 0, job.comm);
  if (job.rank != 0) return;
  for (int k = 0; k < 4; ++k) rep->status_counts[k] = static_cast<std::size_t>(total_counts[k]);
  for (int r = 0; r < job.size; ++r) {
    const double* a = &all[6 * static_cast<std::size_t>(r)];
    rep->rank_figures.push_back({a[0], a[1], a[2], a[3], a[4], a[5]});
  }
}

RunStart start_info(const Job& job, const grid::Study& study, const Files& f, const RunOptions& options,
                    std::size_t rows) {
  RunStart start;
  start.note = job.note;
  start.study = &study;
  start.partial = f.partial;
  start.rows = rows;
  start.resume = options.resume;
  start.threads = job.threads;
  start.backend = options.backend;
  start.ranks = job.size;
  start.distribution = grid::to_string(job.dist);
  return start;
}

}  // namespace

namespace detail {

RunReport run_study_mpi(const grid::Study& study, const grid::Engine& engine, StudySchema schema,
                        const fs::path& output, const RunOptions& options, RunObserver& obs) {
  // A rank whose launcher (mpirun, orted, slurmstepd) is killed dies with it instead of
  // writing on: the file is then left as of its last flush, for resume.
  const pid_t launcher = getppid();
  prctl(PR_SET_PDEATHSIG, SIGKILL);
  if (getppid() != launcher) _exit(128 + SIGKILL);
  MpiSession session;
  const Job job = make_job(session, options);
  grid::set_attribute(&schema.attributes, "threads", static_cast<std::int64_t>(job.threads));
  grid::set_attribute(&schema.attributes, "mpi_ranks", static_cast<std::int64_t>(job.size));
  grid::set_attribute(&schema.attributes, "distribution", std::string(grid::to_string(job.dist)));
  const Files f(output, options.resume);
  RunReport rep;
  rep.primary = job.rank == 0;
  rep.output = output;
  rep.partial = f.partial;
  std::vector<std::uint8_t> done(study.row_count(), 0);
  if (!lay_out_everywhere(job, f, schema, options, &done)) {
    rep.outcome = RunReport::Outcome::failed_elsewhere;
    return rep;
  }
  std::vector<std::size_t> rows;
  for (std::size_t r = 0; r < done.size(); ++r)
    if (!done[r]) rows.push_back(r);
  if (job.rank == 0) obs.started(start_info(job, study, f, options, rows.size()));

  // Rank 0 holds the serial writer's lock on the file for the whole parallel phase, so
  // a second resume of the study is refused.
  std::optional<FileLock> lock;
  if (job.rank == 0) lock = FileLock::try_lock(f.layout);
  std::atomic<bool> local_stop{false};
  std::atomic<bool>* stop = options.stop ? options.stop : &local_stop;
  Computed c;
  try {
    c = compute_and_write(job, f, study, engine, schema, options, done, rows, stop, obs);
  } catch (const std::exception& e) {
    obs.rank_error(job.rank, job.size, e.what());
    MPI_Abort(job.comm, 2);
    throw;
  }
  if (job.rank == 0) obs.computed();
  gather_figures(job, c, &rep);
  const bool stopped = stop->load();
  rep.outcome = stopped ? RunReport::Outcome::interrupted : RunReport::Outcome::completed;
  rep.rows_done = c.rows_done;
  rep.resumed = options.resume;
  rep.rows_planned = rows.size();
  rep.rows_this_run = c.rows_written;
  rep.row_count = study.row_count();
  rep.points_this_run = c.rows_written * study.row_length();
  rep.wall_seconds = c.wall;
  rep.threads = job.threads;
  rep.ranks = job.size;
  rep.backend = options.backend;
  rep.distribution = grid::to_string(job.dist);
  if (job.rank != 0) return rep;
  rep.failures = grid::describe_failures(study.kind, rep.status_counts);
  if (stopped) return rep;
  // The sidecar first, from the closed .partial: a final file never exists without it.
  rep.xmf = write_sidecar(engine, f.partial);
  finalize_study_file(f.partial, output, {{"end_time", iso_time_now()}, {"wall_time_seconds", c.wall}},
                      rep.rows_done, study.row_count(), options.force);
  return rep;
}

}  // namespace detail

}  // namespace vcmap::out
