// The study runner: runs a study into its HDF5 file, the one way every caller (the
// `vcmap run` command, the Python package, tests) runs a study.
//
//   out::RunOptions o;                 // threads, backend, resume/force, deflate, ...
//   const out::RunReport r = out::run_study(grid::load_study_file("s.yaml"), "s.h5", o);
//
// It owns everything between a parsed study and a finished file: the provenance
// attributes (docs/hdf5-layout.md §6), creating the `.partial` or continuing an
// interrupted one (refused when the study, robot or solver options changed), the lock
// on the file, the compression of rows on the engine's workers, the writes, finalising
// (end attributes, rename) and the ParaView sidecar (XDMF) when shapes are stored.
//
// Two strategies: serial (this process, oneTBB or OpenMP threads) and, in the
// -DVCMAP_MPI=ON build, MPI (rows distributed over the ranks of an MPI job, one file
// written through parallel HDF5). Both give files identical to the bit.
//
// The runner never prints and never exits: what a caller shows goes through the
// RunObserver; a stop request (options.stop, e.g. set by a signal handler) ends the run
// cleanly with the rows in flight written and the .partial kept (RunReport::interrupted).
// Errors are exceptions: ResumeMismatch (the study changed), WriteError (a write failed,
// or there is too little room to start; the .partial keeps every flushed row), FileBusy
// (another process writes the file), OutputError (a refused overwrite, a .partial in the
// way, ...), H5Error, InputError.
#pragma once

#include <array>
#include <atomic>
#include <cstddef>
#include <filesystem>
#include <string>
#include <vector>

#include "grids/engine.hpp"
#include "grids/study.hpp"
#include "outputs/study_writer.hpp"

namespace vcmap::out {

/// Where the rows are computed.
enum class RunStrategy {
  serial,  ///< this process, EngineOptions threads
  mpi,     ///< every rank of the MPI job (only in the -DVCMAP_MPI=ON build)
};

struct RunOptions {
  RunStrategy strategy = RunStrategy::serial;
  grid::Backend backend = grid::Backend::tbb;
  /// Worker threads; 0 = all cores (serial), the node's cores / ranks on the node (MPI).
  int threads = 0;
  bool resume = false;  ///< continue `output.partial` (refused if the study changed)
  bool force = false;   ///< replace an existing output and discard a .partial
  int deflate_level = 0;        ///< 0..9; 0 = shuffle only (README "Compression")
  double flush_interval = 5.0;  ///< [s]: a killed run loses at most this much work
  /// The command that started the run, recorded in the `history` attribute.
  std::string command_line;
  /// MPI: "dynamic" (a shared row counter) or "static" (blocks).
  std::string distribution = "dynamic";
  /// Set (by a signal handler, another thread, ...) to stop: no new row is started. The
  /// MPI strategy also sets it when another rank asked to stop. Serial: heeded in every
  /// phase (RunPhase); once finalising has begun it runs to its end (a few file
  /// operations), so that the result is either a final file with its sidecar or the
  /// .partial, never a final file without its sidecar.
  std::atomic<bool>* stop = nullptr;
  /// Serial: refuse to start (WriteError) when the file system has less free space than
  /// the study's uncompressed size estimate (grid::expected_output_bytes) for the rows
  /// still to compute, plus, for a resume, a copy of the .partial.
  bool check_free_space = true;
};

/// The phases of a serial run, in order (RunObserver::phase, RunReport::stopped_in).
enum class RunPhase {
  layout,       ///< creating the .partial and its datasets
  resume_copy,  ///< resume: copying the finished rows of the .partial into a fresh layout
  compute,      ///< computing and writing rows
  finalise,     ///< end attributes, checks, closing
  sidecar,      ///< the XDMF sidecar, then the rename to the final name
};
const char* to_string(RunPhase p);

/// What a run is about to do (RunObserver::started).
struct RunStart {
  const grid::Study* study = nullptr;
  std::filesystem::path partial;  ///< the file being written
  std::size_t rows = 0;           ///< rows this run computes
  bool resume = false;
  int threads = 0;  ///< per process
  grid::Backend backend = grid::Backend::tbb;
  int ranks = 1;            ///< MPI ranks (1 serial)
  std::string distribution; ///< MPI: static or dynamic
  std::string note;         ///< e.g. a distribution fallback; empty if none
};

/// Per-rank figures of an MPI run.
struct RankFigures {
  double rows = 0;            ///< rows this rank computed
  double engine_seconds = 0;  ///< wall time of its engine
  double write_seconds = 0;   ///< rank 0: writing rows (its own and received); others: sending them
  double rows_moved = 0;      ///< rank 0: rows it wrote; others: rows it sent to rank 0
  double wait_seconds = 0;    ///< waiting for sends to complete / for the writer
  double bytes = 0;           ///< compressed bytes of its rows
};

/// Callbacks on the calling thread (MPI: on rank 0, except rank_error). Default: nothing.
class RunObserver {
 public:
  virtual ~RunObserver() = default;
  virtual void started(const RunStart&) {}
  /// Serial: a phase begins (on the calling thread).
  virtual void phase(RunPhase) {}
  /// After each row and about every 200 ms (serial); after each write round (MPI, where
  /// Progress::status_known is false).
  virtual void progress(const grid::Progress&) {}
  /// The compute phase is over (e.g. to end a progress bar).
  virtual void computed() {}
  /// MPI: rank `rank` of `size` failed with `what`; the job is aborted right after.
  virtual void rank_error(int /*rank*/, int /*size*/, const std::string& /*what*/) {}
};

struct RunReport {
  enum class Outcome {
    completed,    ///< the file is final (output), with its XDMF sidecar if any
    interrupted,  ///< stopped: partial holds every finished row; resume continues it
    failed_elsewhere,  ///< MPI, ranks other than 0: rank 0 threw the error
  };
  Outcome outcome = Outcome::completed;
  /// interrupted: the phase the stop request ended (compute unless it came earlier).
  RunPhase stopped_in = RunPhase::compute;
  /// completed although a stop was requested (it came once finalising had begun).
  bool stop_ignored = false;
  ResumeReport resume;  ///< resume: what the .partial held (damaged rows are recomputed)
  bool primary = true;  ///< MPI: rank 0 (the other ranks' reports hold only the outcome)
  std::filesystem::path output;   ///< the final file
  std::filesystem::path partial;  ///< the .partial
  std::filesystem::path xmf;      ///< ParaView sidecar written, empty if none
  bool resumed = false;
  std::size_t rows_planned = 0;   ///< rows this run had to compute
  std::size_t rows_this_run = 0;  ///< rows written this run
  std::size_t rows_done = 0;      ///< rows in the file now
  std::size_t row_count = 0;      ///< rows of the study
  std::size_t points_this_run = 0;
  std::array<std::size_t, 4> status_counts{};  ///< points of this run by status
  std::string failures;  ///< grid::describe_failures of status_counts
  double wall_seconds = 0;
  double write_seconds = 0;  ///< serial: time the calling thread spent writing
  /// Serial: CPU time the workers spent compressing rows (shuffle, deflate, Fletcher32),
  /// and the process's CPU time over the compute phase (its share is what compression
  /// costs, whatever else the machine is doing).
  double encode_cpu_seconds = 0;
  double compute_cpu_seconds = 0;
  int threads = 0;
  int ranks = 1;
  grid::Backend backend = grid::Backend::tbb;
  std::string distribution;
  std::vector<RankFigures> rank_figures;  ///< MPI, rank 0: one per rank
  double points_per_second() const { return wall_seconds > 0 ? points_this_run / wall_seconds : 0; }
};

/// Runs `study` into `output` (written as output + ".partial", renamed when complete).
RunReport run_study(const grid::Study& study, const std::filesystem::path& output, const RunOptions& options,
                    RunObserver* observer = nullptr);

/// The global attributes a run records (title, Conventions, source, history, comment,
/// config_yaml, study_source, robot_yaml, robot_source, solver_options, vcmap_version,
/// git_revision, backend, threads, host, start_time). docs/hdf5-layout.md §6.
Attributes provenance_attributes(const grid::Study& study, const RunOptions& options, int threads);

/// The study's solver options as YAML (the `solver_options` attribute; resume refuses a
/// changed one).
std::string solver_options_yaml(const grid::Study& study);

/// The variables the XDMF sidecar shows as cell data, when the study stores shapes.
const std::vector<std::string>& xdmf_cell_variables();

/// UTC now as "YYYY-MM-DDTHH:MM:SSZ".
std::string iso_time_now();

/// True when a launcher started this process as an MPI rank (mpirun/mpiexec of Open MPI,
/// or Slurm's srun with PMI/PMIx): OMPI_COMM_WORLD_SIZE, PMIX_RANK or PMI_RANK is set.
bool launched_by_mpi();

/// Whether this build has the MPI strategy.
bool mpi_available();

namespace detail {
/// The MPI strategy (mpi_runner.cpp; throws OutputError in a build without MPI).
RunReport run_study_mpi(const grid::Study& study, const grid::Engine& engine, StudySchema schema,
                        const std::filesystem::path& output, const RunOptions& options, RunObserver& observer);
/// The serial writer's options for `options`.
WriterOptions writer_options(const RunOptions& options);
/// Final step of both strategies: the XDMF sidecar of a finished study file (written from
/// the closed .partial just before its rename, or from the final file), if it has shapes.
std::filesystem::path write_sidecar(const grid::Engine& engine, const std::filesystem::path& h5_path);
/// Serial and MPI: throws WriteError unless the file system of `output` has room for the
/// `rows` of `study` still to compute (uncompressed estimate) plus `copy_bytes`.
void check_room(const grid::Study& study, const StudySchema& layout, const std::filesystem::path& output,
                std::size_t rows, std::uintmax_t copy_bytes);
}  // namespace detail

}  // namespace vcmap::out
