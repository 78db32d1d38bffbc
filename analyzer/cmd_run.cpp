// vcmap run: evaluates a study (grids/engine) and streams it into an HDF5 file
// (outputs/study_writer), with progress, interruption and resume.
//
//   vcmap run [STUDY.yaml] [-o OUT.h5] [--backend tbb|openmp] [--threads N] [--quiet]
//             [--force] [--resume]
//
// Without a study the embedded default study runs (configs/studies/default.yaml) and
// writes vcmap_default.h5. The file is written as OUT.h5.partial and renamed on success.
// SIGINT/SIGTERM stop cleanly: rows in flight are finished and written, the .partial is
// flushed and kept, and the command exits with 128 + signal and says how to resume. A
// second signal kills at once (the .partial stays readable as of its last flush).
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <memory>
#include <optional>
#include <span>
#include <sstream>
#include <thread>

#include "vcmap/version.hpp"
#include "analyzer/commands.hpp"
#include "analyzer/common.hpp"
#include "core/config.hpp"
#include "grids/engine.hpp"
#include "grids/study.hpp"
#include "outputs/study_writer.hpp"
#include "outputs/xdmf.hpp"
#ifdef VCMAP_MPI
#include "analyzer/run_mpi.hpp"
#endif

namespace vcmap::cli {

namespace fs = std::filesystem;

namespace {

std::atomic<bool> g_stop{false};
volatile std::sig_atomic_t g_signal = 0;

extern "C" void on_stop_signal(int sig) {
  if (g_stop.load()) {
    // Second signal: give up at once (the .partial is readable as of its last flush).
    std::signal(sig, SIG_DFL);
    std::raise(sig);
    return;
  }
  g_signal = sig;
  g_stop.store(true);
}

/// Installs the SIGINT/SIGTERM handlers for the lifetime of the object.
class SignalGuard {
 public:
  SignalGuard() {
    g_stop = false;
    g_signal = 0;
    struct sigaction sa {};
    sa.sa_handler = on_stop_signal;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, &old_int_);
    sigaction(SIGTERM, &sa, &old_term_);
  }
  ~SignalGuard() {
    sigaction(SIGINT, &old_int_, nullptr);
    sigaction(SIGTERM, &old_term_, nullptr);
  }

 private:
  struct sigaction old_int_ {}, old_term_ {};
};

std::string hostname() {
  char buf[256] = {0};
  if (gethostname(buf, sizeof buf - 1) != 0) return "unknown";
  return buf;
}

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

std::string solver_options_yaml(const grid::Study& s) {
  const FkOptions& o = s.solver;
  std::ostringstream os;
  os << "integrator: " << (o.integrator == Integrator::rk4 ? "rk4" : "euler") << "\n"
     << "steps_per_region: " << o.steps_per_region << "\n"
     << "jacobian: "
     << (o.jacobian == JacobianMethod::automatic            ? "ad"
         : o.jacobian == JacobianMethod::forward_difference ? "fd"
                                                            : "cd")
     << "\n"
     << "jacobian_steps_per_region: " << o.jacobian_steps_per_region << "\n"
     << "tolerance: " << format_exact(o.tolerance) << "\n"
     << "max_iterations: " << o.max_iterations << "\n"
     << "broyden: " << (o.broyden ? "true" : "false") << "\n"
     << "max_broyden_iterations: " << o.max_broyden_iterations << "\n"
     << "plain_newton: " << (o.plain_newton ? "true" : "false") << "\n"
     << "fd_step: " << format_exact(o.fd_step) << "\n"
     << "continuation: [";
  for (std::size_t i = 0; i < s.cold.continuation.size(); ++i) {
    os << (i ? ", " : "") << s.cold.continuation[i];
  }
  os << "]\nwarm_start: " << (s.cold.warm_start ? "true" : "false") << "\n";
  if (s.kind == grid::StudyKind::ik) {
    const IkOptions& k = s.ik.options;
    os << "ik:\n"
       << "  method: " << to_string(k.method) << "\n"
       << "  integrator: " << (k.integrator == Integrator::rk4 ? "rk4" : "euler") << "\n"
       << "  steps_per_region: " << k.steps_per_region << "\n"
       << "  position_tolerance: " << format_exact(k.position_tolerance) << "\n"
       << "  rotation_tolerance: " << format_exact(k.rotation_tolerance) << "\n"
       << "  max_iterations: " << k.max_iterations << "\n"
       << "  max_feed: " << (std::isfinite(k.max_feed) ? format_exact(k.max_feed) : std::string(".inf")) << "\n"
       << "  continuation: " << (k.continuation ? "true" : "false") << "\n"
       << "  refine: " << (k.refine ? "true" : "false") << "\n"
       << "  orientation_weight: " << format_exact(k.orientation_weight) << "\n";
  }
  return os.str();
}

out::Variable::Type to_out(grid::ValueType t) {
  switch (t) {
    case grid::ValueType::f64: return out::Variable::Type::f64;
    case grid::ValueType::u8: return out::Variable::Type::u8;
    case grid::ValueType::i32: return out::Variable::Type::i32;
  }
  return out::Variable::Type::f64;
}

/// The HDF5 schema of a study: its axes, the engine's trailing dims and variables.
out::StudySchema make_schema(const grid::Engine& engine) {
  const grid::Study& s = engine.study();
  out::StudySchema schema;
  for (const grid::GridAxis& a : s.axes) {
    out::Axis ax;
    ax.name = a.name;
    ax.values = a.values.front();
    ax.units = a.params.front().units;
    ax.long_name = a.params.front().long_name;
    if (a.zipped()) {
      ax.long_name += " (zipped with";
      for (std::size_t m = 1; m < a.params.size(); ++m) ax.long_name += " " + a.params[m].name;
      ax.long_name += ")";
    }
    schema.axes.push_back(std::move(ax));
  }
  for (const grid::TrailingDimension& d : engine.layout().trailing) {
    out::TrailingDim t;
    t.name = d.name;
    t.size = d.size;
    t.labels = d.labels;
    t.coords = d.coords;
    t.units = d.units;
    t.long_name = d.long_name;
    schema.trailing.push_back(std::move(t));
  }
  for (const grid::OutputVariable& v : engine.layout().variables) {
    out::Variable var;
    var.name = v.name;
    var.type = to_out(v.type);
    var.trailing = v.trailing;
    var.units = v.units;
    var.long_name = v.long_name;
    if (!v.flag_values.empty()) {
      var.extra_attrs.emplace_back("flag_values", v.flag_values);
      var.extra_attrs.emplace_back("flag_meanings", v.flag_meanings);
    }
    schema.variables.push_back(std::move(var));
  }
  return schema;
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
    char buf[256];
    if (mode_ == Mode::bar) {
      constexpr int kWidth = 30;
      const int fill = static_cast<int>(frac * kWidth);
      std::string bar(fill, '#');
      bar.resize(kWidth, '.');
      std::snprintf(buf, sizeof buf, "\r[%s] %5.1f%%  %zu/%zu points  %.0f points/s  ETA %s  failed %zu  ",
                    bar.c_str(), 100 * frac, p.points_done, p.points_total, rate,
                    duration_text(eta).c_str(), failed);
      std::cerr << buf << std::flush;
      drawn_ = true;
    } else {
      std::snprintf(buf, sizeof buf, "progress: %.1f%% (%zu/%zu points, %.0f points/s, ETA %s, %zu failed)\n",
                    100 * frac, p.points_done, p.points_total, rate, duration_text(eta).c_str(), failed);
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
  int deflate = 4;
  std::string distribution = "dynamic";  ///< MPI build only
};

std::string shell_quote(const std::string& s) {
  if (!s.empty() && s.find_first_of(" \t'\"\\$`!*?;&|<>()") == std::string::npos) return s;
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

int run_study(const RunFlags& f, const std::string& command_line) {
  const bool embedded = f.study.empty();
  const grid::Study study = embedded ? grid::default_study() : grid::load_study_file(f.study);
  const auto backend = grid::parse_backend(f.backend);
  if (!backend) throw InputError("--backend \"" + f.backend + "\": expected tbb or openmp");
  fs::path output = f.output;
  if (output.empty()) {
    output = embedded ? fs::path("vcmap_default.h5")
                      : fs::path(fs::path(f.study).stem().string() + ".h5");
  }
  if (f.resume && f.force) throw InputError("--resume and --force exclude each other");

  const grid::Engine engine(study);
  out::StudySchema schema = make_schema(engine);
  const std::string start = iso_time_now();
  const std::string version = std::string("vcmap ") + VCMAP_VERSION + " (" + VCMAP_GIT_REVISION + ")";
  const int threads = f.threads > 0 ? f.threads
                                    : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  schema.attributes = {
      {"title", study.name},
      {"Conventions", std::string("CF-1.8")},
      {"source", version},
      {"history", start + " " + command_line},
      {"comment", study.description.empty() ? std::string("vcmap study") : study.description},
      {"config_yaml", study.config_text},
      {"study_source", study.source},
      {"robot_yaml", emit_robot_yaml(study.robot)},
      {"robot_source", study.robot_source},
      {"solver_options", solver_options_yaml(study)},
      {"vcmap_version", std::string(VCMAP_VERSION)},
      {"git_revision", std::string(VCMAP_GIT_REVISION)},
      {"backend", std::string(grid::to_string(*backend))},
      {"threads", static_cast<std::int64_t>(threads)},
      {"host", hostname()},
      {"start_time", start},
  };

  out::WriterOptions wo;
  wo.force = f.force;
  wo.deflate_level = f.deflate;
  wo.flush_interval = std::chrono::duration<double>(f.flush_interval);
  wo.resume_must_match = {"config_yaml", "robot_yaml", "solver_options"};
  const std::string resume_cmd =
      "vcmap run" + (embedded ? std::string() : " " + shell_quote(f.study)) + " -o " +
      shell_quote(output.string()) + " --resume";

#ifdef VCMAP_MPI
  if (launched_by_mpi()) {
    MpiRunContext mc;
    mc.study = &study;
    mc.engine = &engine;
    mc.schema = schema;
    mc.writer_options = wo;
    mc.output = output;
    mc.resume = f.resume;
    mc.force = f.force;
    mc.quiet = f.quiet;
    mc.threads = f.threads;
    mc.backend = *backend;
    mc.distribution = f.distribution;
    mc.progress_interval = f.progress_interval;
    mc.resume_cmd = resume_cmd;
    mc.stop = &g_stop;
    mc.signal = &g_signal;
    SignalGuard guard;
    return run_study_mpi(mc);
  }
#endif

  std::optional<out::StudyWriter> writer;
  std::vector<std::size_t> rows;
  try {
    if (f.resume) {
      writer.emplace(out::StudyWriter::open_for_resume(output, schema, wo));
      rows = writer->missing_rows();
    } else {
      writer.emplace(out::StudyWriter::create(output, schema, wo));
      rows.resize(study.row_count());
      for (std::size_t r = 0; r < rows.size(); ++r) rows[r] = r;
    }
  } catch (const out::ResumeMismatch& e) {
    throw InputError("the study changed since the interrupted run; refusing to resume (" +
                     std::string(e.what()) +
                     "); write the changed study to another file (-o), or pass --force to start over");
  } catch (const out::OutputError& e) {
    std::string hint;
    if (!f.resume && fs::exists(out::partial_path_for(output))) {
      hint = "; to continue the interrupted run: " + resume_cmd + "; to start over: --force";
    } else if (!f.resume && fs::exists(output)) {
      hint = "; pass --force to overwrite it, or choose another -o";
    }
    throw InputError(std::string(e.what()) + hint);
  }

  if (!f.quiet) {
    std::cerr << "study: " << study.name << " (" << study.source << ")\n"
              << "grid: " << study.point_count() << " points = " << study.row_count() << " rows x "
              << study.row_length() << " (" << study.axes.back().name << ", warm-started)";
    if (f.resume) std::cerr << "; resuming: " << rows.size() << " rows left";
    std::cerr << "\nbackend: " << grid::to_string(*backend) << ", " << threads << " thread(s); writing "
              << writer->partial_path().string() << "\n";
  }

  ProgressPrinter::Mode mode = f.quiet ? ProgressPrinter::Mode::none
                               : isatty(STDERR_FILENO) ? ProgressPrinter::Mode::bar
                                                       : ProgressPrinter::Mode::lines;
  ProgressPrinter printer(mode, f.progress_interval);
  grid::EngineOptions eo;
  eo.backend = *backend;
  eo.threads = threads;

  grid::RunSummary sum;
  double write_seconds = 0;  // time the calling thread spends in the writer (I/O only)
  // Workers compress their rows (shuffle + deflate, exactly as HDF5's filters would);
  // the calling thread only writes the finished chunks.
  const out::StudySchema& wschema = writer->schema();
  const out::WriterOptions& wopts = writer->options();
  eo.encode = [&wschema, &wopts](grid::RowResult& r) {
    thread_local std::vector<out::ConstBuffer> views;
    views.clear();
    for (const grid::RowResult::Column& c : r.columns) {
      switch (c.type) {
        case grid::ValueType::f64: views.emplace_back(std::span<const double>(c.f64)); break;
        case grid::ValueType::u8: views.emplace_back(std::span<const std::uint8_t>(c.u8)); break;
        case grid::ValueType::i32: views.emplace_back(std::span<const std::int32_t>(c.i32)); break;
      }
    }
    out::StudyWriter::encode_row(wschema, wopts, std::span<const out::ConstBuffer>(views), &r.encoded,
                                 &r.encode_scratch);
  };
  {
    SignalGuard guard;
    sum = engine.run(
        rows, eo,
        [&](const grid::RowResult& r) {
          const auto w0 = std::chrono::steady_clock::now();
          writer->write_encoded_row(r.row, r.encoded);
          write_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - w0).count();
        },
        [&](const grid::Progress& p) { printer.update(p); }, &g_stop);
    printer.finish();
  }

  auto failures = [&]() { return grid::describe_failures(study.kind, sum.status_counts); };
  char rate[64];
  std::snprintf(rate, sizeof rate, "%.1f s, %.0f points/s", sum.wall_seconds, sum.points_per_second());

  if (sum.interrupted) {
    writer->close();
    const int sig = g_signal ? static_cast<int>(g_signal) : SIGINT;
    std::cerr << "interrupted by " << (sig == SIGTERM ? "SIGTERM" : "SIGINT") << ": " << sum.rows_done
              << " of " << rows.size() << " rows written this run (" << writer->rows_done() << " of "
              << writer->row_count() << " in total), " << rate << "; failures: " << failures() << "\n"
              << "partial results kept in " << writer->partial_path().string() << "\n"
              << "resume with: " << resume_cmd << "\n";
    return 128 + sig;
  }

  const out::Attributes end = {
      {"end_time", iso_time_now()},
      {"wall_time_seconds", sum.wall_seconds},
      {"write_time_seconds", write_seconds},
  };
  const fs::path final_path = writer->finalize(end);
  std::string xmf;
  if (engine.layout().index("shape") >= 0) {
    out::XdmfOptions xo;
    xo.cell_variables = {"tip_discrepancy", "status", "shape_discrepancy", "tip_angle_discrepancy"};
    xmf = out::write_xdmf(final_path, xo).xmf.string();
  }
  if (!f.quiet) {
    std::cerr << "done: " << sum.points_done << " points";
    if (f.resume) std::cerr << " (resumed)";
    std::cerr << ", failures: " << failures() << ", wall time " << rate << "\n";
    char wr[160];
    std::snprintf(wr, sizeof wr, "writer: %.2f s in the writer on the calling thread, %.1f %% of the wall time",
                  write_seconds, sum.wall_seconds > 0 ? 100 * write_seconds / sum.wall_seconds : 0.0);
    std::cerr << wr << "\n";
  }
  std::cout << "wrote " << final_path.string();
  if (!xmf.empty()) std::cout << " (ParaView: " << xmf << ")";
  std::cout << "\n";
  return kExitOk;
}

}  // namespace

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
  sub->add_option("--threads", f->threads, "Worker threads (default: all cores)")->check(CLI::Range(1, 1024));
  sub->add_flag("--quiet,-q", f->quiet, "No progress or summary (errors and the output path only)");
  sub->add_flag("--force", f->force, "Overwrite an existing output and discard an interrupted .partial");
  sub->add_flag("--resume", f->resume,
                "Continue an interrupted run from OUT.h5.partial (refused if the study changed)");
  sub->add_option("--flush-interval", f->flush_interval,
                  "Flush the file at least this often [s] (default 5; a kill loses at most this much)")
      ->check(CLI::Range(0.0, 3600.0));
  sub->add_option("--deflate", f->deflate,
                  "Deflate level of the datasets, 0 (shuffle only, fastest) to 9 (default 4); "
                  "the data read back is the same")
      ->check(CLI::Range(0, 9));
  sub->add_option("--progress-interval", f->progress_interval,
                  "Seconds between progress lines when stderr is not a terminal (default 5)")
      ->check(CLI::Range(0.0, 3600.0));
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
