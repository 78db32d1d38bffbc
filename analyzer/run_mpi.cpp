#include "analyzer/run_mpi.hpp"

#include <fcntl.h>
#include <mpi.h>
#include <sys/prctl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <iostream>
#include <memory>
#include <optional>
#include <span>
#include <thread>
#include <vector>

#include "analyzer/common.hpp"
#include "grids/mpi_distribute.hpp"
#include "outputs/mpi_writer.hpp"
#include "outputs/xdmf.hpp"

namespace vcmap::cli {

namespace fs = std::filesystem;

bool launched_by_mpi() {
  return std::getenv("OMPI_COMM_WORLD_SIZE") || std::getenv("PMIX_RANK") || std::getenv("PMI_RANK");
}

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

void set_attr(out::Attributes* attrs, const std::string& name, out::AttrValue v) {
  for (auto& [k, value] : *attrs)
    if (k == name) {
      value = std::move(v);
      return;
    }
  attrs->emplace_back(name, std::move(v));
}

}  // namespace

int run_study_mpi(MpiRunContext& c) {
  // A rank whose launcher (mpirun, orted, slurmstepd) is killed dies with it instead of
  // writing on: the file is then left as of its last flush, for --resume.
  const pid_t launcher = getppid();
  prctl(PR_SET_PDEATHSIG, SIGKILL);
  if (getppid() != launcher) _exit(128 + SIGKILL);
  MpiSession session;
  MPI_Comm comm = MPI_COMM_WORLD;
  int rank = 0, size = 1, local_size = 1;
  MPI_Comm_rank(comm, &rank);
  MPI_Comm_size(comm, &size);
  {
    MPI_Comm node;
    MPI_Comm_split_type(comm, MPI_COMM_TYPE_SHARED, rank, MPI_INFO_NULL, &node);
    MPI_Comm_size(node, &local_size);
    MPI_Comm_free(&node);
  }
  const grid::Study& study = *c.study;
  const grid::Engine& engine = *c.engine;
  const int hw = std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  const int threads = c.threads > 0 ? c.threads : std::max(1, hw / local_size);
  auto dist = grid::parse_distribution(c.distribution);
  if (!dist) throw InputError("--distribution \"" + c.distribution + "\": expected static or dynamic");
  std::string note;
  if (*dist == grid::Distribution::dynamic && session.provided() < MPI_THREAD_MULTIPLE && size > 1) {
    note = "note: the MPI library gives no MPI_THREAD_MULTIPLE; using static distribution\n";
    dist = grid::Distribution::static_blocks;
  }
  set_attr(&c.schema.attributes, "threads", static_cast<std::int64_t>(threads));
  set_attr(&c.schema.attributes, "mpi_ranks", static_cast<std::int64_t>(size));
  set_attr(&c.schema.attributes, "distribution", std::string(grid::to_string(*dist)));

  // Phase 1, rank 0 alone: lay out the file (or rebuild it from the interrupted one) with
  // the serial writer, exactly as a single-process run does.
  int code = 0;
  std::string message;
  std::vector<std::uint8_t> done(study.row_count(), 0);
  const fs::path partial = out::partial_path_for(c.output);
  // Resume: the ranks write into a fresh layout (HDF5 1.10's collective filtered writes
  // hung on a file whose chunks were partly written serially), copy the done rows of the
  // interrupted run into it together, and rank 0 then renames it to the .partial.
  fs::path resume_base = c.output;
  resume_base += ".mpi";
  const fs::path layout = c.resume ? out::partial_path_for(resume_base) : partial;
  if (rank == 0) {
    try {
      std::optional<out::StudyWriter> w;
      if (c.resume) {
        // Checks that the study is unchanged and keeps the interrupted run's attributes.
        w.emplace(out::StudyWriter::open_for_resume(c.output, c.schema, c.writer_options));
        out::StudySchema fresh = c.schema;
        fresh.attributes = w->stored_attributes();
        for (std::size_t r = 0; r < done.size(); ++r) done[r] = w->row_done(r) ? 1 : 0;
        w->close();
        out::WriterOptions fo = c.writer_options;
        fo.force = true;  // a stray layout of an earlier killed resume
        out::StudyWriter::create(resume_base, fresh, fo).close();
      } else {
        w.emplace(out::StudyWriter::create(c.output, c.schema, c.writer_options));
        for (std::size_t r = 0; r < done.size(); ++r) done[r] = w->row_done(r) ? 1 : 0;
        w->close();
      }
    } catch (const out::ResumeMismatch& e) {
      code = kExitInputError;
      message = "the study changed since the interrupted run; refusing to resume (" + std::string(e.what()) +
                "); write the changed study to another file (-o), or pass --force to start over";
    } catch (const out::OutputError& e) {
      code = kExitInputError;
      message = e.what();
      if (!c.resume && fs::exists(partial)) {
        message += "; to continue the interrupted run: " + c.resume_cmd + "; to start over: --force";
      } else if (!c.resume && fs::exists(c.output)) {
        message += "; pass --force to overwrite it, or choose another -o";
      }
    } catch (const std::exception& e) {
      code = kExitInputError;
      message = e.what();
    }
  }
  MPI_Bcast(&code, 1, MPI_INT, 0, comm);
  if (code != 0) {
    if (rank == 0) throw InputError(message);
    return code;
  }
  MPI_Bcast(done.data(), static_cast<int>(done.size()), MPI_UINT8_T, 0, comm);
  std::vector<std::size_t> rows;
  for (std::size_t r = 0; r < done.size(); ++r)
    if (!done[r]) rows.push_back(r);

  if (rank == 0 && !c.quiet) {
    std::cerr << note << "study: " << study.name << " (" << study.source << ")\n"
              << "grid: " << study.point_count() << " points = " << study.row_count() << " rows x "
              << study.row_length() << " (" << study.axes.back().name << ", warm-started)";
    if (c.resume) std::cerr << "; resuming: " << rows.size() << " rows left";
    std::cerr << "\nmpi: " << size << " rank(s) x " << threads << " thread(s) (" << grid::to_string(c.backend)
              << "), " << grid::to_string(*dist) << " distribution; writing " << partial.string()
              << " (parallel HDF5, collective writes)\n";
  }

  // Rank 0 holds the serial writer's lock (an fcntl open-file-description lock) on the
  // file for the whole parallel phase, so a second `vcmap run --resume` is refused.
  int lock_fd = -1;
  if (rank == 0) {
    lock_fd = ::open(layout.c_str(), O_RDWR | O_CLOEXEC);
    struct flock fl {};
    fl.l_type = F_WRLCK;
    fl.l_whence = SEEK_SET;
    if (lock_fd >= 0 && ::fcntl(lock_fd, F_OFD_SETLK, &fl) != 0) {
      ::close(lock_fd);
      lock_fd = -1;
    }
  }
  struct LockRelease {
    int& fd;
    ~LockRelease() {
      if (fd >= 0) ::close(fd);
    }
  } lock_release{lock_fd};

  // Phase 2, every rank: compute and write collectively.
  const auto t0 = std::chrono::steady_clock::now();
  out::MpiWriterOptions mo;
  mo.flush_interval = c.writer_options.flush_interval;
  // One round per flush interval: every collective write costs each rank a fixed
  // synchronisation, so rounds are as rare as the flush policy allows (memory is bounded
  // by MpiWriterOptions::max_pending_bytes).
  mo.round_interval = c.writer_options.flush_interval;
  grid::RunSummary sum;
  std::size_t rows_total_done = 0;
  std::size_t copied_rows = 0;  ///< resume: done rows copied from the interrupted file
  std::optional<out::MpiStudyWriter> writer;
  try {
    writer.emplace(comm, layout, c.schema, c.resume ? std::vector<std::uint8_t>(done.size(), 0) : done, mo);
    if (c.resume) {
      // Every rank copies a block of the done rows from the interrupted file.
      std::vector<std::size_t> have;
      for (std::size_t r = 0; r < done.size(); ++r)
        if (done[r]) have.push_back(r);
      const auto [b, e] = grid::static_block(have.size(), rank, size);
      std::vector<out::RowReader> readers;
      if (b < e)
        for (const out::Variable& v : c.schema.variables) readers.emplace_back(partial, v.name);
      out::RowBuffer buf(c.schema);
      for (std::size_t i = b; i < e; ++i) {
        for (std::size_t vi = 0; vi < readers.size(); ++vi) {
          const out::ArrayData a = readers[vi].row(have[i]);
          switch (c.schema.variables[vi].type) {
            case out::Variable::Type::f64: std::copy(a.values.begin(), a.values.end(), buf.f64(vi).begin()); break;
            case out::Variable::Type::u8:
              std::transform(a.values.begin(), a.values.end(), buf.u8(vi).begin(),
                             [](double x) { return static_cast<std::uint8_t>(x); });
              break;
            case out::Variable::Type::u32:
              std::transform(a.values.begin(), a.values.end(), buf.u32(vi).begin(),
                             [](double x) { return static_cast<std::uint32_t>(x); });
              break;
            case out::Variable::Type::i32:
              std::transform(a.values.begin(), a.values.end(), buf.i32(vi).begin(),
                             [](double x) { return static_cast<std::int32_t>(x); });
              break;
          }
        }
        const std::vector<out::ConstBuffer> v = buf.views();
        writer->add(have[i], std::span<const out::ConstBuffer>(v));
        if (writer->wants_round()) writer->round(false, false);
      }
      readers.clear();
      for (;;) {
        const out::MpiStudyWriter::RoundResult r = writer->round(true, false);
        copied_rows = r.rows_total;
        if (r.all_finished) break;
      }
      if (rank == 0) {
        std::error_code ec;
        fs::rename(layout, partial, ec);  // the open file moves with its name
        if (ec)
          throw out::OutputError("cannot replace '" + partial.string() + "' by '" + layout.string() +
                                 "': " + ec.message());
      }
    }
    std::unique_ptr<grid::SharedRowCounter> counter;
    if (*dist == grid::Distribution::dynamic) counter = std::make_unique<grid::SharedRowCounter>(comm, rows.size());

    double last_print = -1e9;
    auto do_round = [&](bool finished) {
      const out::MpiStudyWriter::RoundResult r = writer->round(finished, c.stop->load());
      if (r.stop && !c.stop->load()) c.stop->store(true);
      rows_total_done = r.rows_total - copied_rows;
      const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      if (rank == 0 && !c.quiet && (el - last_print >= c.progress_interval || r.all_finished)) {
        last_print = el;
        const std::size_t pts = rows_total_done * study.row_length(), total = rows.size() * study.row_length();
        const double rate = el > 0 ? pts / el : 0;
        std::fprintf(stderr, "progress: %.1f%% (%zu/%zu points, %.0f points/s, ETA %.0f s)\n",
                     total ? 100.0 * pts / total : 100.0, pts, total, rate,
                     rate > 0 ? (total - pts) / rate : 0.0);
      }
      return r;
    };
    std::vector<out::ConstBuffer> views;
    auto sink = [&](const grid::RowResult& r) {
      views.clear();
      for (const grid::RowResult::Column& col : r.columns) {
        switch (col.type) {
          case grid::ValueType::f64: views.emplace_back(std::span<const double>(col.f64)); break;
          case grid::ValueType::u8: views.emplace_back(std::span<const std::uint8_t>(col.u8)); break;
          case grid::ValueType::i32: views.emplace_back(std::span<const std::int32_t>(col.i32)); break;
        }
      }
      writer->add(r.row, std::span<const out::ConstBuffer>(views));
      if (writer->wants_round()) do_round(false);
    };
    auto progress = [&](const grid::Progress&) {
      if (writer->wants_round()) do_round(false);
    };
    grid::EngineOptions eo;
    eo.backend = c.backend;
    eo.threads = threads;
    if (counter) {
      grid::RowSource next = [&]() -> std::optional<std::size_t> {
        const std::optional<std::size_t> i = counter->claim();
        if (!i) return std::nullopt;
        return rows[*i];
      };
      sum = engine.run(next, rows.size() / size, eo, sink, progress, c.stop);
    } else {
      const auto [b, e] = grid::static_block(rows.size(), rank, size);
      const std::vector<std::size_t> mine(rows.begin() + b, rows.begin() + e);
      sum = engine.run(mine, eo, sink, progress, c.stop);
    }
    while (!do_round(true).all_finished) {
    }
    counter.reset();  // collective
    writer->close();
  } catch (const std::exception& e) {
    std::cerr << "vcmap: error (rank " << rank << " of " << size << "): " << e.what() << "\n";
    MPI_Abort(comm, kExitInputError);
    return kExitInputError;
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  // Figures of every rank, for the summary and the benchmark script.
  const out::MpiWriterStats& st = writer->stats();
  double mine[6] = {static_cast<double>(sum.rows_done), sum.wall_seconds, st.write_seconds, st.flush_seconds,
                    st.wait_seconds, static_cast<double>(st.bytes_written)};
  std::vector<double> all(6 * static_cast<std::size_t>(size));
  MPI_Gather(mine, 6, MPI_DOUBLE, all.data(), 6, MPI_DOUBLE, 0, comm);
  unsigned long long counts[4], total_counts[4];
  for (int k = 0; k < 4; ++k) counts[k] = sum.status_counts[k];
  MPI_Reduce(counts, total_counts, 4, MPI_UNSIGNED_LONG_LONG, MPI_SUM, 0, comm);
  const std::size_t rows_done = writer->rows_done();
  const bool stopped = c.stop->load();
  writer.reset();

  if (rank != 0) return stopped ? 128 + (*c.signal ? static_cast<int>(*c.signal) : SIGINT) : kExitOk;

  std::array<std::size_t, 4> totals{};
  for (int k = 0; k < 4; ++k) totals[k] = static_cast<std::size_t>(total_counts[k]);
  const std::string failures = grid::describe_failures(study.kind, totals);
  const std::size_t points = rows_total_done * study.row_length();
  char rate[96];
  std::snprintf(rate, sizeof rate, "%.2f s, %.0f points/s", wall, wall > 0 ? points / wall : 0.0);
  if (!c.quiet) {
    for (int r = 0; r < size; ++r) {
      const double* a = &all[6 * static_cast<std::size_t>(r)];
      std::fprintf(stderr,
                   "rank %d: %.0f rows, engine %.2f s, collective writes %.3f s, flushes %.3f s, "
                   "round waits %.3f s, %.0f bytes uncompressed\n",
                   r, a[0], a[1], a[2], a[3], a[4], a[5]);
    }
  }
  if (stopped) {
    const int sig = *c.signal ? static_cast<int>(*c.signal) : SIGINT;
    std::cerr << "interrupted by " << (sig == SIGTERM ? "SIGTERM" : "SIGINT") << ": " << rows_total_done << " of "
              << rows.size() << " rows written this run (" << rows_done << " of " << study.row_count()
              << " in total), " << rate << "; failures: " << failures << "\n"
              << "partial results kept in " << partial.string() << "\n"
              << "resume with: " << c.resume_cmd << " (under mpirun with any number of ranks, or without)\n";
    return 128 + sig;
  }
  out::finalize_study_file(partial, c.output,
                           {{"end_time", iso_time_now()}, {"wall_time_seconds", wall}}, rows_done, study.row_count(),
                           c.writer_options.force);
  std::string xmf;
  if (engine.layout().index("shape") >= 0) {
    out::XdmfOptions xo;
    xo.cell_variables = {"tip_discrepancy", "status", "shape_discrepancy", "tip_angle_discrepancy"};
    xmf = out::write_xdmf(c.output, xo).xmf.string();
  }
  if (!c.quiet) {
    std::cerr << "done: " << points << " points";
    if (c.resume) std::cerr << " (resumed)";
    std::cerr << ", " << size << " rank(s) x " << threads << " thread(s), " << grid::to_string(*dist)
              << ", failures: " << failures << ", wall time " << rate << "\n";
  }
  std::cout << "wrote " << c.output.string();
  if (!xmf.empty()) std::cout << " (ParaView: " << xmf << ")";
  std::cout << "\n";
  return kExitOk;
}

}  // namespace vcmap::cli
