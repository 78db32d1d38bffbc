// vcmap run: evaluates a study into an HDF5 file through the library's study runner
// (outputs/study_runner.hpp); this file only turns flags into RunOptions and prints.
//
//   vcmap run [STUDY.yaml] [-o OUT.h5] [--backend tbb|openmp] [--threads N] [--quiet]
//             [--force] [--resume]
//
// Without a study the embedded default study runs (configs/studies/default.yaml) and
// writes vcmap_default.h5. The file is written as OUT.h5.partial and renamed on success.
// SIGINT/SIGTERM stop cleanly: rows in flight are finished and written, the .partial is
// flushed and kept, and the command exits with 128 + signal and says how to resume. A
// second signal kills at once (the .partial stays readable as of its last flush).
// Under mpirun (-DVCMAP_MPI=ON build) the runner's MPI strategy distributes the rows.
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>

#include "analyzer/commands.hpp"
#include "analyzer/common.hpp"
#include "analyzer/stop_and_output.hpp"
#include "grids/engine.hpp"
#include "grids/study.hpp"
#include "outputs/study_runner.hpp"

namespace vcmap::cli {

namespace fs = std::filesystem;

namespace {

std::string duration_text(double s) {
  if (!std::isfinite(s) || s < 0) return "?";
  const long t = static_cast<long>(s + 0.5);
  char buf[32];
  if (t >= 3600) {
    std::snprintf(buf, sizeof buf, "%ld:%02ld:%02ld", t / 3600, (t / 60) % 60, t % 60);
  } else {
    std::snprintf(buf, sizeof buf, "%ld:%02ld", t / 60, t % 60);
  }
  return buf;
}

/// Progress on stderr: a redrawn bar on a terminal, plain lines every few seconds
/// otherwise, nothing with --quiet.
class ProgressPrinter {
 public:
  enum class Mode { bar, lines, none };
  ProgressPrinter(Mode mode, double line_interval) : mode_(mode), interval_(line_interval) {}

  void update(const grid::Progress& p) {
    if (mode_ == Mode::none) return;
    const double since = p.elapsed - last_;
    const bool finished = p.rows_done == p.rows_total;
    if (mode_ == Mode::bar ? since < 0.1 && !finished : since < interval_ && !finished) return;
    if (finished && printed_final_) return;
    printed_final_ = finished;
    last_ = p.elapsed;
    const double frac = p.points_total ? double(p.points_done) / double(p.points_total) : 1.0;
    const double rate = p.elapsed > 0 ? p.points_done / p.elapsed : 0.0;
    const double eta = rate > 0 ? (p.points_total - p.points_done) / rate : NAN;
    const std::size_t failed = p.points_done - p.status_counts[0];
    char failed_text[48] = "";
    if (p.status_known) std::snprintf(failed_text, sizeof failed_text, "  failed %zu", failed);
    char buf[256];
    if (mode_ == Mode::bar) {
      constexpr int kWidth = 30;
      const int fill = static_cast<int>(frac * kWidth);
      std::string bar(fill, '#');
      bar.resize(kWidth, '.');
      std::snprintf(buf, sizeof buf, "\r[%s] %5.1f%%  %zu/%zu points  %.0f points/s  ETA %s%s  ",
                    bar.c_str(), 100 * frac, p.points_done, p.points_total, rate,
                    duration_text(eta).c_str(), failed_text);
      std::cerr << buf << std::flush;
      drawn_ = true;
    } else {
      char failed_line[48] = "";
      if (p.status_known) std::snprintf(failed_line, sizeof failed_line, ", %zu failed", failed);
      std::snprintf(buf, sizeof buf, "progress: %.1f%% (%zu/%zu points, %.0f points/s, ETA %s%s)\n",
                    100 * frac, p.points_done, p.points_total, rate, duration_text(eta).c_str(), failed_line);
      std::cerr << buf << std::flush;
    }
  }
  /// Ends a bar line.
  void finish() {
    if (drawn_) std::cerr << "\n";
    drawn_ = false;
  }

 private:
  Mode mode_;
  double interval_;
  double last_ = -1e9;
  bool drawn_ = false, printed_final_ = false;
};

struct RunFlags {
  std::string study;
  std::string output;
  std::string backend = "tbb";
  int threads = 0;
  bool quiet = false;
  bool force = false;
  bool resume = false;
  double flush_interval = 5.0;
  double progress_interval = 5.0;
  int deflate = 0;  // shuffle only: README "Compression"
  bool no_space_check = false;
  std::string distribution = "dynamic";  ///< MPI build only
};

std::string shell_quote(const std::string& s) {
  if (!s.empty() && s.find_first_of(" \t'\"\\$`!*?;&|<>()") == std::string::npos) return s;
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

/// What the command shows of a run: the plan, progress, MPI rank errors.
class CliObserver : public out::RunObserver {
 public:
  CliObserver(bool quiet, double progress_interval)
      : quiet_(quiet),
        printer_(quiet ? ProgressPrinter::Mode::none
                 : isatty(STDERR_FILENO) ? ProgressPrinter::Mode::bar
                                         : ProgressPrinter::Mode::lines,
                 progress_interval) {}

  void started(const out::RunStart& s) override {
    if (quiet_) return;
    const grid::Study& study = *s.study;
    if (!s.note.empty()) std::cerr << s.note << "\n";
    std::cerr << "study: " << study.name << " (" << study.source << ")\n"
              << "grid: " << study.point_count() << " points = " << study.row_count() << " rows x "
              << study.row_length() << " (" << study.axes.back().name << ", warm-started)";
    if (s.resume) std::cerr << "; resuming: " << s.rows << " rows left";
    if (!s.distribution.empty()) {  // the MPI strategy
      std::cerr << "\nmpi: " << s.ranks << " rank(s) x " << s.threads << " thread(s) (" << grid::to_string(s.backend)
                << "), " << s.distribution << " distribution; writing " << s.partial.string()
                << " (rank 0 writes; the other ranks send it their compressed rows)\n";
    } else {
      std::cerr << "\nbackend: " << grid::to_string(s.backend) << ", " << s.threads << " thread(s); writing "
                << s.partial.string() << "\n";
    }
  }
  void progress(const grid::Progress& p) override { printer_.update(p); }
  void computed() override { printer_.finish(); }
  void rank_error(int rank, int size, const std::string& what) override {
    std::cerr << "vcmap: error (rank " << rank << " of " << size << "): " << what << "\n";
  }

 private:
  bool quiet_;
  ProgressPrinter printer_;
};

/// The message of a run a signal stopped, by the phase it stopped.
void report_interrupted(const out::RunReport& r, int sig, const char* rate, const std::string& resume_cmd) {
  const char* name = sig == SIGTERM ? "SIGTERM" : "SIGINT";
  const std::string partial = r.partial.string();
  switch (r.stopped_in) {
    case out::RunPhase::layout:
      std::cerr << "interrupted by " << name << " while laying out the file: no rows computed\n";
      break;
    case out::RunPhase::resume_copy:
      std::cerr << "interrupted by " << name << " while copying the finished rows for the resume: " << partial
                << " is unchanged (" << r.rows_done << " of " << r.row_count << " rows)\n";
      break;
    case out::RunPhase::compute:
      std::cerr << "interrupted by " << name << ": " << r.rows_this_run << " of " << r.rows_planned
                << " rows written this run (" << r.rows_done << " of " << r.row_count << " in total), " << rate
                << "; failures: " << r.failures << "\n";
      break;
    default:
      std::cerr << "interrupted by " << name << " after the last row, before finalising: all " << r.rows_done
                << " rows are written\n";
  }
  std::cerr << "partial results kept in " << partial << "\n"
            << "resume with: " << resume_cmd << "\n";
}

/// Prints the end of a run and returns the exit code.
int report_run(const out::RunReport& r, const RunFlags& f, const std::string& resume_cmd) {
  // Under mpirun, a rank other than 0 that stops because a signal or another rank's
  // failure stopped the run exits with 0: the rank that failed, or rank 0 after its
  // report of the interruption, carries the exit code. A non-zero code here would race
  // that report, since mpirun kills the remaining ranks at the first one.
  if (!r.primary) return kExitOk;
  if (r.outcome == out::RunReport::Outcome::failed_elsewhere) return kExitInputError;
  const bool mpi = !r.distribution.empty();
  const int sig = StopSignals::signal_number();
  char rate[96];
  std::snprintf(rate, sizeof rate, mpi ? "%.2f s, %.0f points/s" : "%.1f s, %.0f points/s", r.wall_seconds,
                r.points_per_second());
  if (mpi && !f.quiet) {
    for (std::size_t k = 0; k < r.rank_figures.size(); ++k) {
      const out::RankFigures& a = r.rank_figures[k];
      std::fprintf(stderr,
                   "rank %zu: %.0f rows computed, engine %.2f s; %s %.3f s for %.0f rows, waits %.3f s, "
                   "%.0f bytes compressed\n",
                   k, a.rows, a.engine_seconds, k == 0 ? "writes" : "sends", a.write_seconds, a.rows_moved,
                   a.wait_seconds, a.bytes);
    }
  }
  if (r.outcome == out::RunReport::Outcome::interrupted) {
    report_interrupted(r, sig, rate, resume_cmd + (mpi ? " (under mpirun with any number of ranks, or without)" : ""));
    return 128 + sig;
  }
  if (r.stop_ignored)
    std::cerr << "note: " << (sig == SIGTERM ? "SIGTERM" : "SIGINT")
              << " came after the last row, while finalising; the file was completed\n";
  if (!f.quiet) {
    std::cerr << "done: " << r.points_this_run << " points";
    if (r.resumed) std::cerr << " (resumed)";
    if (mpi) std::cerr << ", " << r.ranks << " rank(s) x " << r.threads << " thread(s), " << r.distribution;
    std::cerr << ", failures: " << r.failures << ", wall time " << rate << "\n";
    if (!mpi) {
      char wr[256];
      std::snprintf(wr, sizeof wr,
                    "writer: %.2f s in the writer on the calling thread, %.1f %% of the wall time; compression "
                    "%.2f s CPU on the workers, %.1f %% of the run's CPU time",
                    r.write_seconds, r.wall_seconds > 0 ? 100 * r.write_seconds / r.wall_seconds : 0.0,
                    r.encode_cpu_seconds,
                    r.compute_cpu_seconds > 0 ? 100 * r.encode_cpu_seconds / r.compute_cpu_seconds : 0.0);
      std::cerr << wr << "\n";
    }
  }
  std::cout << "wrote " << r.output.string();
  if (!r.xmf.empty()) std::cout << " (ParaView: " << r.xmf.string() << ")";
  std::cout << "\n";
  return kExitOk;
}

/// Runs `study` (loaded from f.study, or the embedded default when it is empty); the
/// resume hint starts with `resume_base` (default "vcmap run STUDY").
int run_loaded(const grid::Study& study, const RunFlags& f, const std::string& command_line,
               std::string resume_base = {}) {
  const bool embedded = f.study.empty();
  if (!f.quiet) print_robot_warnings(Robot(study.robot, study.robot_source));
  const auto backend = grid::parse_backend(f.backend);
  if (!backend) throw InputError("--backend \"" + f.backend + "\": expected tbb or openmp");
  fs::path output = f.output;
  if (output.empty()) {
    output = embedded ? fs::path("vcmap_default.h5")
                      : fs::path(fs::path(f.study).stem().string() + ".h5");
  }
  if (f.resume && f.force) throw InputError("--resume and --force exclude each other");
  if (resume_base.empty()) resume_base = "vcmap run" + (embedded ? std::string() : " " + shell_quote(f.study));
  const std::string resume_cmd = resume_base + " -o " + shell_quote(output.string()) + " --resume";

  out::RunOptions o;
  o.strategy = out::launched_by_mpi() && out::mpi_available() ? out::RunStrategy::mpi : out::RunStrategy::serial;
  o.backend = *backend;
  o.threads = f.threads;
  o.resume = f.resume;
  o.force = f.force;
  o.deflate_level = f.deflate;
  o.flush_interval = f.flush_interval;
  o.command_line = command_line;
  o.distribution = f.distribution;
  o.stop = &StopSignals::stop_flag();
  o.check_free_space = !f.no_space_check;
  CliObserver observer(f.quiet, f.progress_interval);
  out::RunReport report;
  try {
    StopSignals guard;  // every phase: layout, resume copy, compute, finalise, sidecar
    report = out::run_study(study, output, o, &observer);
  } catch (const out::ResumeMismatch& e) {
    throw InputError("the study changed since the interrupted run; refusing to resume (" +
                     std::string(e.what()) +
                     "); write the changed study to another file (-o), or pass --force to start over");
  } catch (const out::WriteError& e) {
    std::cerr << "vcmap: error: " << e.what() << "\n";
    if (fs::exists(out::partial_path_for(output)))
      std::cerr << "once there is room, resume with: " << resume_cmd << "\n";
    else if (std::string(e.what()).rfind("not enough free space", 0) == 0)
      std::cerr << "free space, write elsewhere (-o), or pass --no-space-check if compression will make it fit\n";
    return kExitWriteError;
  } catch (const out::FileBusy& e) {
    throw InputError(e.what());  // no hint: resuming or forcing would be refused alike
  } catch (const out::OutputError& e) {
    std::string hint;
    if (!f.resume && fs::exists(out::partial_path_for(output)) && !fs::is_directory(output)) {
      hint = "; to continue the interrupted run: " + resume_cmd + "; to start over: --force";
    } else if (!f.resume && fs::exists(output) && !fs::is_directory(output)) {
      hint = "; pass --force to overwrite it, or choose another -o";
    }
    throw InputError(std::string(e.what()) + hint);
  }
  return report_run(report, f, resume_cmd);
}

int run_study(const RunFlags& f, const std::string& command_line) {
  const grid::Study study = f.study.empty() ? grid::default_study() : grid::load_study_file(f.study);
  return run_loaded(study, f, command_line);
}

}  // namespace

int run_study_as_run(const grid::Study& study, const StudyRunRequest& r, const std::string& command_line) {
  RunFlags f;
  f.study = r.study_path;
  f.output = r.output;
  f.threads = r.threads;
  f.quiet = r.quiet;
  f.force = r.force;
  f.resume = r.resume;
  return run_loaded(study, f, command_line, r.resume_base);
}

Runner register_run(CLI::App& app) {
  auto f = std::make_shared<RunFlags>();
  CLI::App* sub = app.add_subcommand(
      "run", "Run a study (default: the embedded paper-robot workspace and discrepancy map) into HDF5");
  sub->add_option("study", f->study, "Study YAML (configs/studies/*.yaml); none = the embedded default study")
      ->check(CLI::ExistingFile);
  sub->add_option("-o,--output", f->output,
                  "Output HDF5 file (default: vcmap_default.h5, or STUDY's name with .h5, in the "
                  "current directory)");
  sub->add_option("--backend", f->backend, "Parallel backend: tbb (default) or openmp")
      ->check(CLI::IsMember({"tbb", "openmp"}));
  sub->add_option("--threads", f->threads, "Worker threads (default: all cores)")->check(integer_in(1, 1024));
  sub->add_flag("--quiet,-q", f->quiet, "No progress or summary (errors and the output path only)");
  sub->add_flag("--force", f->force, "Overwrite an existing output and discard an interrupted .partial");
  sub->add_flag("--resume", f->resume,
                "Continue an interrupted run from OUT.h5.partial (refused if the study changed)");
  sub->add_option("--flush-interval", f->flush_interval,
                  "Flush the file at least this often [s] (default 5; a kill loses at most this much)")
      ->check(number_in(0.0, 3600.0));
  sub->add_option("--deflate", f->deflate,
                  "Deflate level of the datasets, 0 (shuffle only, the default: fastest) to 9; 1 stores "
                  "11-25 % fewer bytes for 3-50 % more CPU, higher levels about 1 % fewer still; the data "
                  "read back is the same")
      ->check(integer_in(0, 9));
  sub->add_flag("--no-space-check", f->no_space_check,
                "Start even if the free space is below the study's uncompressed size estimate");
  sub->add_option("--progress-interval", f->progress_interval,
                  "Seconds between progress lines when stderr is not a terminal (default 5)")
      ->check(number_in(0.0, 3600.0));
#ifdef VCMAP_MPI
  sub->add_option("--distribution", f->distribution,
                  "Under mpirun: rows to ranks in static blocks, or dynamic (a shared counter; default)")
      ->check(CLI::IsMember({"static", "dynamic"}));
#endif
  return [sub, f]() -> int {
    if (!sub->parsed()) return -1;
    std::string cmd = "vcmap run";
    if (!f->study.empty()) cmd += " " + shell_quote(f->study);
    if (!f->output.empty()) cmd += " -o " + shell_quote(f->output);
    if (f->backend != "tbb") cmd += " --backend " + f->backend;
    if (f->threads > 0) cmd += " --threads " + std::to_string(f->threads);
    if (f->resume) cmd += " --resume";
    if (f->force) cmd += " --force";
    return run_study(*f, cmd);
  };
}

}  // namespace vcmap::cli
