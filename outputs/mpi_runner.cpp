// The MPI strategy of the study runner (only in the -DVCMAP_MPI=ON build): rows
// distributed over the ranks (static blocks or a shared counter), each rank
// multi-threaded inside and compressing its rows; rank 0 writes every row into the one
// output file with the serial StudyWriter, the other ranks send it their encoded rows
// (outputs/mpi_writer.hpp). Rank 0 lays out, resumes, flushes and finalises exactly as
// the serial runner does, so the file, its kill -9 safety, its resume (with any rank
// count, or without MPI) and its write-failure handling are the serial ones.
#include <malloc.h>
#include <mpi.h>
#include <sys/prctl.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <exception>
#include <memory>
#include <numeric>
#include <optional>
#include <span>
#include <thread>
#include <vector>

#include "grids/mpi_distribute.hpp"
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

/// What a resume found wrong in the .partial (the serial runner says the same), for
/// RunStart::note; empty if nothing.
std::string resume_note(const ResumeReport& r) {
  std::string note;
  if (r.mask_damaged)
    note = "resume: the done mask of the .partial is damaged; rows were taken as finished where every variable "
           "holds them and their checksums are right";
  if (r.rows_damaged)
    note += std::string(note.empty() ? "" : "\n") + "resume: " + std::to_string(r.rows_damaged) + " of the " +
            std::to_string(r.rows_marked) +
            " finished rows of the .partial are missing or fail their checksum (damaged); they are recomputed";
  return note;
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
  // Rank 0's row collector calls MPI from a thread of its own while the main thread
  // waits for the engine: at least MPI_THREAD_SERIALIZED; the shared row counter is also
  // called from the engine's workers meanwhile: MPI_THREAD_MULTIPLE.
  if (job.size > 1 && session.provided() < MPI_THREAD_SERIALIZED)
    throw OutputError("the MPI library gives neither MPI_THREAD_SERIALIZED nor MPI_THREAD_MULTIPLE; "
                      "rank 0's writer thread needs one of them");
  if (job.dist == grid::Distribution::dynamic && session.provided() < MPI_THREAD_MULTIPLE && job.size > 1) {
    job.note = "note: the MPI library gives no MPI_THREAD_MULTIPLE; using static distribution";
    job.dist = grid::Distribution::static_blocks;
  }
  return job;
}

/// Rank 0 only: the room check and the serial writer, laid out or resumed exactly as a
/// single-process run does (the resume verifies every finished row's checksums and
/// recomputes a damaged one). Nullopt when a stop request ended the resume copy.
std::optional<StudyWriter> open_writer(const grid::Study& study, const StudySchema& schema, const fs::path& output,
                                       const RunOptions& options) {
  std::size_t rows_left = study.row_count();
  std::uintmax_t copy = 0;
  if (options.resume) {
    try {
      const fs::path partial = partial_path_for(output);
      rows_left -= std::min(rows_left, read_state(partial).rows_done);
      copy = fs::file_size(partial);
    } catch (const std::exception&) {
      rows_left = 0;  // open_for_resume says what is wrong with it
    }
  }
  if (options.check_free_space && (rows_left || copy)) detail::check_room(study, schema, output, rows_left, copy);
  WriterOptions wo = detail::writer_options(options);
  wo.stop = options.stop;
  if (!options.resume) return StudyWriter::create(output, schema, wo);
  try {
    return StudyWriter::open_for_resume(output, schema, wo);
  } catch (const Interrupted&) {
    return std::nullopt;
  }
}

/// Phase 1: rank 0 opens the writer, every rank gets the rows to do. The code other
/// ranks get: 0 go on, 1 rank 0 failed (it rethrows its error), 2 a stop ended the
/// resume copy (the .partial unchanged).
int open_everywhere(const Job& job, const grid::Study& study, const StudySchema& schema, const fs::path& output,
                    const RunOptions& options, std::optional<StudyWriter>* writer, std::vector<std::uint8_t>* done) {
  int code = 0;
  std::exception_ptr error;
  if (job.rank == 0) {
    try {
      *writer = open_writer(study, schema, output, options);
      if (!*writer) code = 2;
      else
        for (std::size_t r = 0; r < done->size(); ++r) (*done)[r] = (*writer)->row_done(r) ? 1 : 0;
    } catch (...) {
      code = 1;
      error = std::current_exception();
    }
  }
  MPI_Bcast(&code, 1, MPI_INT, 0, job.comm);
  if (code == 1 && job.rank == 0) std::rethrow_exception(error);
  if (code == 0) MPI_Bcast(done->data(), static_cast<int>(done->size()), MPI_UINT8_T, 0, job.comm);
  return code;
}

/// What phase 2 leaves for the report.
struct Computed {
  grid::RunSummary sum;
  StopReason end = StopReason::none;  ///< how the run ended (identical on every rank)
  std::exception_ptr error;           ///< rank 0: the failure that ended it
  std::size_t rows_written = 0;       ///< rank 0: rows written (all ranks) this run
  MpiWriteStats stats;                ///< this rank's writes (rank 0) or sends
  double wall = 0;
};

/// Runs the engine over this rank's rows (dynamic: claimed from the shared counter).
grid::RunSummary run_engine(const Job& job, const grid::Engine& engine, const grid::EngineOptions& eo,
                            const std::vector<std::size_t>& rows, grid::SharedRowCounter* counter,
                            const grid::RowSink& sink, const grid::ProgressFn& progress, std::atomic<bool>* stop) {
  if (counter) {
    grid::RowSource next = [&]() -> std::optional<std::size_t> {
      const std::optional<std::size_t> i = counter->claim();
      if (!i) return std::nullopt;
      return rows[*i];
    };
    return engine.run(next, rows.size() / job.size, eo, sink, progress, stop);
  }
  const auto [b, e] = grid::static_block(rows.size(), job.rank, job.size);
  const std::vector<std::size_t> mine(rows.begin() + b, rows.begin() + e);
  return engine.run(mine, eo, sink, progress, stop);
}

/// Phase 2, rank 0: computes its rows and writes them, while its collector thread
/// writes the other ranks'.
void compute_on_rank0(const Job& job, const grid::Engine& engine, grid::EngineOptions eo, StudyWriter& writer,
                      const std::vector<std::size_t>& rows, grid::SharedRowCounter* counter, std::atomic<bool>* stop,
                      RunObserver& obs, Computed* c) {
  const auto t0 = std::chrono::steady_clock::now();
  std::atomic<std::size_t> written{0};
  std::optional<RowCollector> collector;
  if (job.size > 1) collector.emplace(job.comm, writer, stop, &written);
  double own_write = 0;
  auto sink = [&](const grid::RowResult& r) {
    const auto w0 = std::chrono::steady_clock::now();
    writer.write_encoded_row(r.row, r.encoded);
    own_write += std::chrono::duration<double>(std::chrono::steady_clock::now() - w0).count();
    c->stats.bytes += std::accumulate(r.encoded.begin(), r.encoded.end(), std::size_t{0},
                                      [](std::size_t n, const auto& v) { return n + v.size(); });
    written.fetch_add(1);
  };
  auto progress = [&](const grid::Progress&) {
    grid::Progress p;
    p.rows_done = written.load();
    p.rows_total = rows.size();
    p.points_done = p.rows_done * engine.study().row_length();
    p.points_total = rows.size() * engine.study().row_length();
    p.elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    p.status_known = false;
    obs.progress(p);
  };
  try {
    c->sum = run_engine(job, engine, eo, rows, counter, sink, progress, stop);
  } catch (...) {
    c->error = std::current_exception();
    if (collector) collector->fail();
  }
  c->end = c->error ? StopReason::failed : stop->load() ? StopReason::requested : StopReason::none;
  if (collector) {
    try {
      c->end = collector->finish();
    } catch (const std::exception& e) {  // an MPI call failed: the other ranks cannot be told
      obs.rank_error(job.rank, job.size, e.what());
      MPI_Abort(job.comm, 2);  // the file stays as of its last flush
      throw;
    }
    if (!c->error) c->error = collector->error();
    c->stats.bytes += collector->stats().bytes;
    c->stats.write_seconds = collector->stats().write_seconds;
  }
  c->stats.rows = written.load();  // every row written here, its own and the others'
  c->stats.write_seconds += own_write;
  c->rows_written = written.load();
}

/// Phase 2, every rank: computes its rows; rank 0 writes every row (see mpi_writer.hpp).
Computed compute_and_write(const Job& job, const grid::Engine& engine, grid::Backend backend, StudyWriter* writer,
                           const StudySchema& schema, const WriterOptions& wo, const std::vector<std::size_t>& rows,
                           std::atomic<bool>* stop, RunObserver& obs) {
  const auto t0 = std::chrono::steady_clock::now();
  Computed c;
  std::unique_ptr<grid::SharedRowCounter> counter;
  if (job.dist == grid::Distribution::dynamic) counter = std::make_unique<grid::SharedRowCounter>(job.comm, rows.size());
  grid::EngineOptions eo;
  eo.backend = backend;
  eo.threads = job.threads;
  // Workers compress their rows exactly as the serial runner's do; only bytes travel.
  eo.encode = [&schema, &wo](grid::RowResult& r) {
    thread_local std::vector<ConstBuffer> views;
    r.views(&views);
    StudyWriter::encode_row(schema, wo, std::span<const ConstBuffer>(views), &r.encoded, &r.encode_scratch);
  };
  if (job.rank == 0) {
    compute_on_rank0(job, engine, eo, *writer, rows, counter.get(), stop, obs, &c);
  } else {
    RowSender sender(job.comm, stop);
    try {
      c.sum = run_engine(
          job, engine, eo, rows, counter.get(), [&](const grid::RowResult& r) { sender.send(r.row, r.encoded); },
          [&](const grid::Progress&) { sender.poll(); }, stop);
    } catch (const std::exception& e) {
      obs.rank_error(job.rank, job.size, e.what());
      MPI_Abort(job.comm, 2);  // the file stays as of its last flush
      throw;
    }
    c.end = sender.finish();
    c.stats = sender.stats();
  }
  counter.reset();  // collective
  c.wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return c;
}

/// The figures of every rank and the status counts of all, on rank 0.
void gather_figures(const Job& job, const Computed& c, RunReport* rep) {
  const MpiWriteStats& st = c.stats;
  double mine[6] = {static_cast<double>(c.sum.rows_done), c.sum.wall_seconds, st.write_seconds,
                    static_cast<double>(st.rows), st.wait_seconds, static_cast<double>(st.bytes)};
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

RunStart start_info(const Job& job, const grid::Study& study, const StudyWriter& w, const RunOptions& options,
                    std::size_t rows) {
  RunStart start;
  start.note = job.note;
  const std::string damaged = resume_note(w.resume_report());
  if (!damaged.empty()) start.note += (start.note.empty() ? "" : "\n") + damaged;
  start.study = &study;
  start.partial = w.partial_path();
  start.rows = rows;
  start.resume = options.resume;
  start.threads = job.threads;
  start.backend = options.backend;
  start.ranks = job.size;
  start.distribution = grid::to_string(job.dist);
  return start;
}

/// The report's fields every rank knows.
RunReport first_report(const Job& job, const grid::Study& study, const fs::path& output, const RunOptions& options) {
  RunReport rep;
  rep.primary = job.rank == 0;
  rep.output = output;
  rep.partial = partial_path_for(output);
  rep.resumed = options.resume;
  rep.row_count = study.row_count();
  rep.threads = job.threads;
  rep.ranks = job.size;
  rep.backend = options.backend;
  rep.distribution = grid::to_string(job.dist);
  return rep;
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
  // glibc's heap trimming (and mmap for row-sized blocks) made every freed row buffer an
  // madvise / munmap, each a TLB shootdown across the threads, intercepted by Open MPI's
  // memory hooks besides: perf showed 40-50 % of a rank's time there, and 2 ranks x 1
  // thread took 2.0-2.6 s of engine time on discrepancy.yaml against 0.5-0.7 s with
  // trimming off (README "### Scaling"). Freed memory stays with the process instead
  // (bounded by the run's peak: the row queue and the sends in flight).
  mallopt(M_TRIM_THRESHOLD, 256 << 20);
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  MpiSession session;
  const Job job = make_job(session, options);
  grid::set_attribute(&schema.attributes, "threads", static_cast<std::int64_t>(job.threads));
  grid::set_attribute(&schema.attributes, "mpi_ranks", static_cast<std::int64_t>(job.size));
  grid::set_attribute(&schema.attributes, "distribution", std::string(grid::to_string(job.dist)));
  RunReport rep = first_report(job, study, output, options);
  std::optional<StudyWriter> writer;  // rank 0
  std::vector<std::uint8_t> done(study.row_count(), 0);
  const int opened = open_everywhere(job, study, schema, output, options, &writer, &done);
  if (opened == 1) {
    rep.outcome = RunReport::Outcome::failed_elsewhere;
    return rep;
  }
  if (opened == 2) {  // a stop during the resume copy: the .partial is unchanged
    rep.outcome = RunReport::Outcome::interrupted;
    rep.stopped_in = RunPhase::resume_copy;
    if (job.rank == 0) rep.rows_done = read_state(rep.partial).rows_done;
    return rep;
  }
  std::vector<std::size_t> rows;
  for (std::size_t r = 0; r < done.size(); ++r)
    if (!done[r]) rows.push_back(r);
  if (job.rank == 0) {
    rep.resume = writer->resume_report();
    obs.started(start_info(job, study, *writer, options, rows.size()));
  }
  std::atomic<bool> local_stop{false};
  std::atomic<bool>* stop = options.stop ? options.stop : &local_stop;
  const WriterOptions wo = detail::writer_options(options);  // the encoding: as the writer's
  Computed c =
      compute_and_write(job, engine, options.backend, writer ? &*writer : nullptr, schema, wo, rows, stop, obs);
  if (c.end == StopReason::failed) {
    if (job.rank != 0) {
      rep.outcome = RunReport::Outcome::failed_elsewhere;
      return rep;
    }
    writer.reset();  // closes; after a write failure the file stays as of its last flush
    std::rethrow_exception(c.error ? c.error : std::make_exception_ptr(OutputError("the MPI run failed")));
  }
  if (job.rank == 0) obs.computed();
  gather_figures(job, c, &rep);
  rep.outcome = c.end == StopReason::requested ? RunReport::Outcome::interrupted : RunReport::Outcome::completed;
  rep.rows_planned = rows.size();
  rep.wall_seconds = c.wall;
  if (job.rank != 0) return rep;
  rep.rows_this_run = c.rows_written;
  rep.points_this_run = c.rows_written * study.row_length();
  rep.write_seconds = c.stats.write_seconds;
  rep.failures = grid::describe_failures(study.kind, rep.status_counts);
  rep.rows_done = writer->rows_done();
  if (rep.outcome == RunReport::Outcome::interrupted) {
    writer->close();
    return rep;
  }
  const Attributes end = {
      {"end_time", iso_time_now()},
      {"wall_time_seconds", c.wall},
      {"write_time_seconds", c.stats.write_seconds},
  };
  rep.output = writer->finalize(end, false, [&](const fs::path& partial) { rep.xmf = write_sidecar(engine, partial); });
  return rep;
}

}  // namespace detail

}  // namespace vcmap::out
