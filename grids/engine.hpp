// The parallel grid engine: evaluates a Study row by row.
//
// * The last axis is the row. The points of a row are solved in order, each warm-started
//   from the previous point's solution (FkSolution::as_guess(): x, Jacobian, residual and
//   conditions). The first point of a row, and the point after a failure, start cold
//   (straight robot); a cold solve that fails is retried by continuation, ramping the
//   actuation and the loads from the straight state.
// * Rows are independent and run in parallel with oneTBB (default) or OpenMP. A row's
//   results depend only on its inputs, so outputs are identical to the bit whatever the
//   thread count and backend.
// * Finished rows stream through a bounded queue to the calling thread, which hands them
//   to a sink (the HDF5 writer) in completion order; memory is bounded by the queue, not
//   by the grid.
// * A point that does not converge is a status (NaN outputs), never an exception.
//
// Usage:
//   const Engine engine(load_study_file("study.yaml"));
//   engine.run(rows, EngineOptions{}, [&](const RowResult& r) { writer.write(r); });
//
// The engine never prints; progress goes through a callback on the calling thread.
#pragma once

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/solvers/fk.hpp"
#include "core/solvers/ik.hpp"
#include "core/model/robot.hpp"
#include "grids/output_catalogue.hpp"
#include "grids/schema.hpp"
#include "grids/study.hpp"

namespace vcmap::grid {

namespace detail {
struct FkChain;
struct IkRowStart;
}

/// Parallel backend.
enum class Backend { tbb, openmp };
const char* to_string(Backend b);
/// "tbb" or "openmp"; nullopt otherwise.
std::optional<Backend> parse_backend(std::string_view text);


/// The results of one row: a column per layout variable (RowBuffer), plus what the
/// engine reports about the row.
struct RowResult : RowBuffer {
  std::size_t row = 0;                         ///< flat C-order index over the leading axes
  std::array<std::size_t, 4> status_counts{};  ///< points by SolveStatus value
  /// Bytes attached by EngineOptions::encode on the worker (e.g. the row's compressed
  /// chunks, one per column), and its work buffer. Empty without an encoder.
  std::vector<std::vector<unsigned char>> encoded;
  std::vector<unsigned char> encode_scratch;
  /// Sizes the columns for `layout` and fills them with fill values.
  void reset(const StudySchema& layout);
};

struct EngineOptions {
  Backend backend = Backend::tbb;
  int threads = 0;             ///< worker threads; 0 = hardware concurrency
  std::size_t queue_rows = 0;  ///< capacity of the row queue; 0 = 2 x threads + 2
  /// Called on the worker thread for each finished row before it is queued for the sink
  /// (e.g. to compress it, so that the single sink thread only does I/O). May throw: the
  /// run then stops like on a sink error.
  std::function<void(RowResult&)> encode;
};

/// Reported to the progress callback (on the calling thread) after each row and about
/// every 200 ms while waiting.
struct Progress {
  std::size_t rows_done = 0, rows_total = 0;      ///< of this run
  std::size_t points_done = 0, points_total = 0;  ///< of this run
  std::array<std::size_t, 4> status_counts{};     ///< points of this run by status
  double elapsed = 0;                             ///< [s] since run() started
  bool status_known = true;  ///< false when status_counts are not gathered (MPI progress)
};

struct RunSummary {
  std::size_t rows_done = 0, points_done = 0;
  std::array<std::size_t, 4> status_counts{};  ///< points by SolveStatus value
  double wall_seconds = 0;
  bool interrupted = false;  ///< the stop flag ended the run before every row was done
  int threads = 0;
  Backend backend = Backend::tbb;
  std::size_t queue_high_water = 0;  ///< most rows that waited for the sink at once
  double points_per_second() const { return wall_seconds > 0 ? points_done / wall_seconds : 0; }
};

/// "N max_iterations, M diverged" (or for IK studies "N unreachable, ..."): the points
/// of each status other than converged, or "none".
std::string describe_failures(StudyKind kind, const std::array<std::size_t, 4>& counts);

/// Called on the calling thread for each finished row, in completion order. May throw:
/// the run then stops (rows in flight are discarded) and run() rethrows.
using RowSink = std::function<void(const RowResult&)>;
using ProgressFn = std::function<void(const Progress&)>;
/// Hands out the next row to compute, or nullopt when there are no more. Called by the
/// worker threads one at a time (under the engine's lock), for pull-based (dynamic)
/// distribution, e.g. rows claimed from a counter shared by MPI ranks.
using RowSource = std::function<std::optional<std::size_t>()>;

/// Evaluates a study. Immutable after construction; run() may be called repeatedly.
class Engine {
 public:
  /// Prepares the study: output layout, and the robots of every distinct design
  /// combination when there are at most kMaxCachedDesigns of them (else they are built
  /// per row on the worker). Throws InputError only for a study that could not have
  /// come from the loader (e.g. no axes).
  explicit Engine(Study study);
  ~Engine();
  Engine(const Engine&) = delete;
  Engine& operator=(const Engine&) = delete;

  static constexpr std::size_t kMaxCachedDesigns = 4096;

  const Study& study() const { return study_; }
  /// The study's output schema (axes, trailing dimensions, variables; no attributes).
  const StudySchema& layout() const { return layout_; }

  /// Distinct robots the design axes give (1 without design axes).
  std::size_t design_count() const { return design_count_; }
  /// Design combinations whose robot is invalid (e.g. overlapping rods): their points
  /// get status invalid_input. Counted only when the designs are cached.
  std::size_t invalid_designs() const { return invalid_designs_; }
  /// The first such robot's validation message ("" if none).
  const std::string& first_design_error() const { return first_design_error_; }

  /// Computes `rows` (indices < study().row_count(), any order) in parallel and hands
  /// each to `sink` on the calling thread. When `stop` becomes true, no new row is
  /// started; rows in flight are finished and delivered, and the summary says
  /// interrupted.
  RunSummary run(const std::vector<std::size_t>& rows, const EngineOptions& options,
                 const RowSink& sink, const ProgressFn& progress = {},
                 const std::atomic<bool>* stop = nullptr) const;

  /// Like run(rows, ...), but the workers pull rows from `next` until it returns nullopt.
  /// `rows_hint` is the expected number of rows (for Progress::rows_total only); rows
  /// must be < study().row_count() (std::out_of_range otherwise, thrown by run()).
  RunSummary run(const RowSource& next, std::size_t rows_hint, const EngineOptions& options,
                 const RowSink& sink, const ProgressFn& progress = {},
                 const std::atomic<bool>* stop = nullptr) const;

  /// Every row, 0 .. row_count() - 1.
  RunSummary run_all(const EngineOptions& options, const RowSink& sink,
                     const ProgressFn& progress = {},
                     const std::atomic<bool>* stop = nullptr) const;

  /// Computes one row on the calling thread (tests and benchmarks).
  void compute_row(std::size_t row, RowResult* out) const;

  /// The robot and conditions of grid point `flat` (C order over all axes), as the
  /// engine would solve them. Returns false with a message for an invalid design.
  bool point_conditions(std::size_t flat, RobotSpec* robot, Conditions* conditions,
                        std::string* error) const;
  /// IK studies: the robot and IK conditions (target, fixed feed / base rotation, loads)
  /// of grid point `flat`, as the engine solves them.
  bool point_ik_conditions(std::size_t flat, RobotSpec* robot, IkConditions* conditions,
                           std::string* error) const;

  struct Worker;  ///< per-thread workspace (defined in engine.cpp)

 private:
  void solve_row(std::size_t row, Worker& w, RowResult* out) const;
  /// One FK point: warm from *guess (nullptr: cold), cold after a failed warm solve, then
  /// the study's continuation stages; *iterations and *integrations accumulate.
  FkSolution solve_fk_point(const Robot& robot, Workspace& ws, const ResolvedConditions& rc,
                            const FkOutputs& outputs, const FkGuess* guess, int* iterations,
                            int* integrations) const;
  /// One point of a warm-started chain at row parameter p: the predicted start (or the
  /// previous point's), solve_fk_point, a fresh coarse Jacobian where the carried one
  /// served badly (or, `first`, at a chained row start), then the chain moved on to the
  /// next point's parameter p_next (NaN: none) or reset after a failure.
  FkSolution solve_chained_fk(const Robot& robot, Workspace& ws, const ResolvedConditions& rc,
                              const FkOutputs& outputs, double p, double p_next, bool first,
                              detail::FkChain* chain, int* iterations, int* integrations) const;
  /// Replaces sol->jacobian by a coarse AD Jacobian at sol->x (the LM's Jacobian grid):
  /// one dual integration, counted in *integrations. False (sol untouched) if it failed.
  bool refresh_jacobian(const Robot& robot, Workspace& ws, const ResolvedConditions& rc,
                        FkSolution* sol, int* integrations) const;
  /// Whether row starts chain along outer axis `axis` (detail::RowStarts): a warm-started
  /// FK or IK study, an outer axis of two or more values that sets no design parameter
  /// (IK: target positions only).
  bool chains_along(std::size_t axis) const;
  /// The row whose first point the first point of `row` starts from: the previous index
  /// of the last outer axis, or at that axis's chain heads the previous index of the
  /// outer axis before it; nullopt for a cold start.
  std::optional<std::size_t> row_start_parent(std::size_t row) const;
  /// Whether `row` is at index 0 of the last outer axis.
  bool first_of_last_outer(std::size_t row) const;
  /// The guess of the first point of `row`: the converged first point of its parent row;
  /// nullopt without a parent or after a failed parent start.
  std::optional<FkGuess> row_start_guess(std::size_t row, Worker& w) const;
  /// The first point of `row` solved from row_start_guess(row) (nullopt if it failed or is
  /// invalid), with the refreshed Jacobian, as the row itself solves it.
  std::optional<FkGuess> row_start(std::size_t row, Worker& w) const;
  /// An IK study's row. With `first`, only the row's first point, whose chains' states
  /// go to *first (the row start the next row's first point starts from).
  void solve_ik_row(std::size_t row, Worker& w, RowResult* out, detail::IkRowStart* first = nullptr) const;
  /// IK studies: the start of the first point of `row`, what the first point of its
  /// parent row (row_start_parent) left; empty without a parent. From the run's cache,
  /// or solved again (solve_ik_row with `first`).
  detail::IkRowStart ik_row_start_guess(std::size_t row, Worker& w) const;
  /// Disk studies (grids/disk_rows.cpp): the VCM and the disk model at each point of the
  /// row, each disk solve warm-started from the last converged point of the row.
  void solve_disk_row(std::size_t row, std::vector<std::size_t>* idx, RowResult* out) const;
  /// Compliance outputs (if requested) of the converged FK solution `sol` at point j.
  void store_compliance(Worker& w, const Robot& robot, std::size_t design, const FkSolution& sol,
                        RowResult* out, std::size_t j) const;
  /// The robot of the point at w.idx (nullptr for an invalid design) and its design index.
  const Robot* point_robot(Worker& w, std::size_t* design) const;
  /// The FK problem of point w.idx: its robot (point_robot()), that robot's shooting scales
  /// in w.ws, and its resolved conditions in *rc. Null when the design or the conditions
  /// are invalid. Shared by the FK row loop and row_start(), which must agree to the bit.
  const Robot* fk_point_problem(Worker& w, std::size_t* design, ResolvedConditions* rc) const;
  IkConditions ik_conditions(const Robot& robot, const std::vector<std::size_t>& idx) const;
  RunSummary run_impl(const std::vector<std::size_t>* rows, const RowSource* next, std::size_t rows_total,
                      const EngineOptions& options, const RowSink& sink, const ProgressFn& progress,
                      const std::atomic<bool>* stop) const;
  std::size_t design_index(const std::vector<std::size_t>& idx) const;
  RobotSpec design_spec(const std::vector<std::size_t>& idx) const;
  void apply_conditions(const Robot& robot, const std::vector<std::size_t>& idx,
                        Conditions* c) const;

  Study study_;
  StudySchema layout_;
  Robot base_robot_;
  std::vector<int> design_axes_;  ///< axes with a design parameter, outermost first
  std::size_t design_count_ = 1;
  std::vector<std::optional<Robot>> designs_;  ///< cached robots (empty if not cached)
  std::vector<std::string> design_errors_;
  std::size_t invalid_designs_ = 0;
  std::string first_design_error_;
  FkOutputs fk_outputs_;
  std::vector<double> samples_;  ///< normalised arc lengths of the recorded shape
  struct Columns;                ///< indices of the layout variables
  std::unique_ptr<Columns> cols_;
  struct LoadPlan;
  std::vector<LoadPlan> load_plans_;  ///< loads set by magnitude/polar/azimuth
};

}  // namespace vcmap::grid
