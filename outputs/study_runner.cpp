#include "outputs/study_runner.hpp"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <ctime>
#include <numeric>
#include <optional>
#include <span>
#include <sstream>
#include <thread>

#include "vcmap/version.hpp"
#include "core/model/config.hpp"
#include "core/model/units.hpp"
#include "grids/output_catalogue.hpp"
#include "outputs/write_fault.hpp"
#include "outputs/xdmf.hpp"

namespace vcmap::out {

namespace fs = std::filesystem;

namespace {

std::string hostname() {
  char buf[256] = {0};
  if (gethostname(buf, sizeof buf - 1) != 0) return "unknown";
  return buf;
}

const char* integrator_name(Integrator i) { return i == Integrator::rk4 ? "rk4" : "euler"; }

const char* jacobian_name(JacobianMethod j) {
  return j == JacobianMethod::automatic            ? "ad"
         : j == JacobianMethod::forward_difference ? "fd"
                                                   : "cd";
}

int resolved_threads(int threads) {
  return threads > 0 ? threads : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
}

bool stop_requested(const RunOptions& o) { return o.stop && o.stop->load(); }

/// The fields of a report known before any row is computed.
RunReport first_report(const fs::path& output, const RunOptions& options, int threads, std::size_t row_count) {
  RunReport rep;
  rep.output = output;
  rep.partial = partial_path_for(output);
  rep.resumed = options.resume;
  rep.row_count = row_count;
  rep.threads = threads;
  rep.backend = options.backend;
  return rep;
}

/// Checks the room a run needs (RunOptions::check_free_space); returns the rows the
/// .partial holds already (resume), 0 otherwise.
std::size_t check_serial_room(const grid::Study& study, const StudySchema& schema, const fs::path& output,
                              const RunOptions& options) {
  std::size_t rows_left = study.row_count(), held = 0;
  std::uintmax_t copy = 0;
  if (options.resume) {
    const fs::path partial = partial_path_for(output);
    try {
      const StudyState st = read_state(partial);
      held = st.rows_done;
      rows_left -= std::min(rows_left, held);
      copy = fs::file_size(partial);
    } catch (const std::exception&) {
      return 0;  // open_for_resume says what is wrong with it
    }
  }
  if (options.check_free_space) detail::check_room(study, schema, output, rows_left, copy);
  return held;
}

/// Lays out the .partial or resumes it; nullopt when a stop request ended the resume copy
/// (`rep` then says so; the .partial is unchanged).
std::optional<StudyWriter> open_writer(const StudySchema& schema, const fs::path& output, const RunOptions& options,
                                       RunObserver& obs, std::size_t held, RunReport* rep) {
  WriterOptions wo = detail::writer_options(options);
  wo.stop = options.stop;
  obs.phase(options.resume ? RunPhase::resume_copy : RunPhase::layout);
  if (!options.resume) return StudyWriter::create(output, schema, wo);
  try {
    return StudyWriter::open_for_resume(output, schema, wo);
  } catch (const Interrupted&) {
    rep->outcome = RunReport::Outcome::interrupted;
    rep->stopped_in = RunPhase::resume_copy;
    rep->rows_done = held;
    return std::nullopt;
  }
}

/// The compute phase: the engine's workers compute and encode rows, this thread writes them.
/// CPU time of the calling thread (or, with CLOCK_PROCESS_CPUTIME_ID, of the process) [s].
double cpu_seconds(clockid_t clock) {
  timespec t{};
  clock_gettime(clock, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

/// Time the calling thread spends in the writer, and CPU time the workers spend encoding.
struct ComputeCosts {
  double write_seconds = 0;
  std::atomic<std::int64_t> encode_cpu_ns{0};
};

grid::RunSummary compute_rows(const grid::Engine& engine, StudyWriter& writer, const std::vector<std::size_t>& rows,
                              const RunOptions& options, RunObserver& obs, int threads, ComputeCosts* costs) {
  grid::EngineOptions eo;
  eo.backend = options.backend;
  eo.threads = threads;
  // Workers compress their rows (shuffle + deflate + Fletcher32, exactly as HDF5's
  // filters would); the calling thread only writes the finished chunks.
  const StudySchema& wschema = writer.schema();
  const WriterOptions& wopts = writer.options();
  eo.encode = [&wschema, &wopts, costs](grid::RowResult& r) {
    thread_local std::vector<ConstBuffer> views;
    const double c0 = cpu_seconds(CLOCK_THREAD_CPUTIME_ID);
    r.views(&views);
    StudyWriter::encode_row(wschema, wopts, std::span<const ConstBuffer>(views), &r.encoded, &r.encode_scratch);
    costs->encode_cpu_ns += static_cast<std::int64_t>(1e9 * (cpu_seconds(CLOCK_THREAD_CPUTIME_ID) - c0));
  };
  return engine.run(
      rows, eo,
      [&](const grid::RowResult& r) {
        const auto w0 = std::chrono::steady_clock::now();
        writer.write_encoded_row(r.row, r.encoded);
        costs->write_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - w0).count();
      },
      [&](const grid::Progress& p) { obs.progress(p); }, options.stop);
}

/// What a resume found wrong in the .partial, for RunStart::note; empty if nothing.
std::string resume_note(const ResumeReport& r) {
  std::vector<std::string> lines;
  if (r.bytes_restored)
    lines.push_back("resume: the .partial was " + std::to_string(r.bytes_restored) +
                    " bytes shorter than its superblock records (its last writes failed); extended so that it opens");
  if (r.mask_damaged)
    lines.emplace_back("resume: the done mask of the .partial is damaged; rows were taken as finished where every "
                       "variable holds them and their checksums are right");
  if (r.rows_damaged)
    lines.push_back("resume: " + std::to_string(r.rows_damaged) + " of the " + std::to_string(r.rows_marked) +
                    " finished rows of the .partial are missing or fail their checksum (damaged); they are "
                    "recomputed");
  std::string note;
  for (const auto& l : lines) note += (note.empty() ? "" : "\n") + l;
  return note;
}

/// The serial strategy: this process computes every row and writes it.
RunReport run_serial(const grid::Study& study, const grid::Engine& engine, const StudySchema& schema,
                     const fs::path& output, const RunOptions& options, RunObserver& obs, int threads) {
  RunReport rep = first_report(output, options, threads, study.row_count());
  const std::size_t held = check_serial_room(study, schema, output, options);
  std::optional<StudyWriter> writer = open_writer(schema, output, options, obs, held, &rep);
  if (!writer) return rep;
  rep.resume = writer->resume_report();
  const std::vector<std::size_t> rows = writer->missing_rows();
  rep.rows_planned = rows.size();
  if (stop_requested(options)) {  // during the layout or the copy: the .partial is complete as it stands
    writer->close();
    rep.outcome = RunReport::Outcome::interrupted;
    rep.stopped_in = options.resume ? RunPhase::resume_copy : RunPhase::layout;
    rep.rows_done = writer->rows_done();
    return rep;
  }

  RunStart start;
  start.study = &study;
  start.partial = writer->partial_path();
  start.rows = rows.size();
  start.resume = options.resume;
  start.threads = threads;
  start.backend = options.backend;
  start.note = resume_note(rep.resume);
  obs.started(start);
  obs.phase(RunPhase::compute);
  ComputeCosts costs;
  const double cpu0 = cpu_seconds(CLOCK_PROCESS_CPUTIME_ID);
  const grid::RunSummary sum = compute_rows(engine, *writer, rows, options, obs, threads, &costs);
  rep.compute_cpu_seconds = cpu_seconds(CLOCK_PROCESS_CPUTIME_ID) - cpu0;
  rep.encode_cpu_seconds = 1e-9 * static_cast<double>(costs.encode_cpu_ns.load());
  const double write_seconds = costs.write_seconds;
  obs.computed();

  rep.rows_this_run = sum.rows_done;
  rep.points_this_run = sum.points_done;
  rep.status_counts = sum.status_counts;
  rep.failures = grid::describe_failures(study.kind, sum.status_counts);
  rep.wall_seconds = sum.wall_seconds;
  rep.write_seconds = write_seconds;
  rep.rows_done = writer->rows_done();
  if (sum.interrupted || stop_requested(options)) {
    writer->close();
    rep.outcome = RunReport::Outcome::interrupted;
    rep.stopped_in = sum.interrupted ? RunPhase::compute : RunPhase::finalise;
    return rep;
  }
  // From here on the stop request is not heeded: finalising is a few file operations,
  // and what it leaves is then a final file with its sidecar, never one without.
  obs.phase(RunPhase::finalise);
  const Attributes end = {
      {"end_time", iso_time_now()},
      {"wall_time_seconds", sum.wall_seconds},
      {"write_time_seconds", write_seconds},
  };
  rep.output = writer->finalize(end, false, [&](const fs::path& partial) {
    obs.phase(RunPhase::sidecar);
    rep.xmf = detail::write_sidecar(engine, partial);
  });
  rep.stop_ignored = stop_requested(options);
  return rep;
}

}  // namespace

const char* to_string(RunPhase p) {
  switch (p) {
    case RunPhase::layout: return "layout";
    case RunPhase::resume_copy: return "resume copy";
    case RunPhase::compute: return "compute";
    case RunPhase::finalise: return "finalise";
    case RunPhase::sidecar: return "sidecar";
  }
  return "?";
}

std::string iso_time_now() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

bool launched_by_mpi() {
  return std::getenv("OMPI_COMM_WORLD_SIZE") || std::getenv("PMIX_RANK") || std::getenv("PMI_RANK");
}

std::string solver_options_yaml(const grid::Study& s) {
  const FkOptions& o = s.solver;
  std::ostringstream os;
  os << "integrator: " << integrator_name(o.integrator) << "\n"
     << "steps_per_region: " << o.steps_per_region << "\n"
     << "jacobian: " << jacobian_name(o.jacobian) << "\n"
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
       << "  integrator: " << integrator_name(k.integrator) << "\n"
       << "  steps_per_region: " << k.steps_per_region << "\n"
       << "  position_tolerance: " << format_exact(k.position_tolerance) << "\n"
       << "  rotation_tolerance: " << format_exact(k.rotation_tolerance) << "\n"
       << "  max_iterations: " << k.max_iterations << "\n"
       << "  max_feed: " << (std::isfinite(k.max_feed) ? format_exact(k.max_feed) : std::string(".inf")) << "\n"
       << "  continuation: " << (k.continuation ? "true" : "false") << "\n"
       << "  refine: " << (k.refine ? "true" : "false") << "\n"
       << "  orientation_weight: " << format_exact(k.orientation_weight) << "\n";
  }
  if (s.kind == grid::StudyKind::disks) {  // the disk model's solver (vcmap disks --map may override it)
    const DiskOptions& d = s.disk.options;
    os << "disk_model:\n"
       << "  tolerance: " << format_exact(d.tolerance) << "\n"
       << "  max_step: " << format_exact(d.max_step) << "\n"
       << "  max_iterations: " << d.max_iterations << "\n"
       << "  max_continuation_steps: " << d.max_continuation_steps << "\n";
  }
  return os.str();
}

Attributes provenance_attributes(const grid::Study& study, const RunOptions& options, int threads) {
  const std::string start = iso_time_now();
  const std::string version = std::string("vcmap ") + VCMAP_VERSION + " (" + VCMAP_GIT_REVISION + ")";
  return {
      {"title", study.name},
      {"Conventions", std::string("CF-1.8")},
      {"source", version},
      {"history", start + " " + options.command_line},
      {"comment", study.description.empty() ? std::string("vcmap study") : study.description},
      {"config_yaml", study.config_text},
      {"study_source", study.source},
      {"robot_yaml", emit_robot_yaml(study.robot)},
      {"robot_source", study.robot_source},
      {"solver_options", solver_options_yaml(study)},
      {"vcmap_version", std::string(VCMAP_VERSION)},
      {"git_revision", std::string(VCMAP_GIT_REVISION)},
      {"backend", std::string(grid::to_string(options.backend))},
      {"threads", static_cast<std::int64_t>(threads)},
      {"host", hostname()},
      {"start_time", start},
  };
}

const std::vector<std::string>& xdmf_cell_variables() {
  static const std::vector<std::string> names = {"tip_discrepancy", "status", "shape_discrepancy",
                                                 "tip_angle_discrepancy"};
  return names;
}

RunReport run_study(const grid::Study& study, const fs::path& output, const RunOptions& options,
                    RunObserver* observer) {
  RunObserver none;
  RunObserver& obs = observer ? *observer : none;
  if (options.resume && options.force) throw OutputError("resume and force exclude each other");
  if (options.deflate_level < 0 || options.deflate_level > 9)
    throw OutputError("deflate level " + std::to_string(options.deflate_level) + ": expected 0 to 9");
  if (!(options.flush_interval >= 0))
    throw OutputError("flush interval " + format_exact(options.flush_interval) + ": expected a number >= 0 [s]");
  const grid::Engine engine(study);
  StudySchema schema = engine.layout();
  const int threads = resolved_threads(options.threads);
  schema.attributes = provenance_attributes(study, options, threads);
  if (options.strategy == RunStrategy::mpi)
    return detail::run_study_mpi(study, engine, std::move(schema), output, options, obs);
  return run_serial(study, engine, schema, output, options, obs, threads);
}

#ifndef VCMAP_MPI
bool mpi_available() { return false; }
#endif

namespace detail {

#ifndef VCMAP_MPI
RunReport run_study_mpi(const grid::Study&, const grid::Engine&, StudySchema, const fs::path&, const RunOptions&,
                        RunObserver&) {
  throw OutputError("this vcmap was built without MPI (configure with -DVCMAP_MPI=ON)");
}
#endif

WriterOptions writer_options(const RunOptions& o) {
  WriterOptions wo;
  wo.force = o.force;
  wo.deflate_level = o.deflate_level;
  wo.flush_interval = std::chrono::duration<double>(o.flush_interval);
  wo.resume_must_match = {"config_yaml", "robot_yaml", "solver_options"};
  return wo;
}

fs::path write_sidecar(const grid::Engine& engine, const fs::path& h5_path) {
  if (engine.layout().index("shape") < 0) return {};
  XdmfOptions xo;
  xo.cell_variables = xdmf_cell_variables();
  return write_xdmf(h5_path, xo).xmf;  // names the final file, also when written from the .partial
}

void check_room(const grid::Study& study, const StudySchema& layout, const fs::path& output, std::size_t rows,
                std::uintmax_t copy_bytes) {
  const std::size_t total = study.row_count();
  const std::uintmax_t estimate = grid::expected_output_bytes(study, layout);
  const std::uintmax_t rows_bytes =
      total ? static_cast<std::uintmax_t>(static_cast<long double>(estimate) * rows / total) : 0;
  const std::uintmax_t need = rows_bytes + copy_bytes;
  const auto free = fault::free_bytes(output.parent_path());
  if (!free || *free >= need) return;
  std::string what = fault::bytes_text(rows_bytes) + " for " + std::to_string(rows) + " rows (uncompressed estimate)";
  if (copy_bytes) what += " + " + fault::bytes_text(copy_bytes) + " for the copy of the .partial a resume makes";
  const fs::path dir = output.parent_path().empty() ? fs::path(".") : output.parent_path();
  throw WriteError("not enough free space for '" + output.string() + "': it needs up to " + what + ", only " +
                   fault::bytes_text(*free) + " are free in '" + dir.string() + "'");
}

}  // namespace detail

}  // namespace vcmap::out
