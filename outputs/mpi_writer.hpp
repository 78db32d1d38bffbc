// Parallel HDF5 writing of a study by all ranks of an MPI job into one file (only in the
// -DVCMAP_MPI=ON build, against Debian's libhdf5-openmpi-dev).
//
// The file is laid out (or rebuilt for resume, with its done rows copied) by rank 0 with
// the serial StudyWriter, so that its layout is exactly the serial one; then every rank
// opens it with MPI-IO (H5Pset_fapl_mpio, collective metadata reads and writes) and the
// ranks write their rows in rounds:
//
// * add() (local) queues a finished row; round() (collective) writes the rows every rank
//   queued since the last round with one collective H5Dwrite per variable (each rank
//   selects the union of its rows; HDF5 1.10 writes deflated datasets in parallel only
//   collectively). The allreduce that opens the round also carries "still computing",
//   "stop" and rank 0's flush decision, so ranks stop and flush together.
// * Flushes keep the serial writer's order: H5Fflush, then the done marks of the rows
//   written since the previous flush, then H5Fflush again: a row is never marked done
//   before its data is on disk, and a killed job is resumed like a serial one (with any
//   number of ranks, or by the serial program).
//
// Never prints, never exits; errors are OutputError / H5Error naming file and object.
#pragma once

#include <mpi.h>

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <vector>

#include "outputs/study_writer.hpp"

namespace vcmap::out {

struct MpiWriterOptions {
  /// Rank 0 asks for a flush (with done marks) when this long has passed since the last.
  std::chrono::duration<double> flush_interval{5.0};
  /// wants_round() after this long since the previous round...
  std::chrono::duration<double> round_interval{1.0};
  /// ...or when this many bytes of rows are queued on this rank.
  std::size_t max_pending_bytes = std::size_t{64} << 20;
};

/// Per-rank figures of a writer, for benchmarks.
struct MpiWriterStats {
  std::size_t rounds = 0, flushes = 0;
  std::size_t rows_written = 0;   ///< by this rank
  std::size_t bytes_written = 0;  ///< by this rank, uncompressed
  double write_seconds = 0;       ///< in collective row writes (incl. waiting for others)
  double flush_seconds = 0;       ///< in flushes and done-mark writes
  double wait_seconds = 0;        ///< in the allreduce that opens each round
};

class MpiStudyWriter {
 public:
  /// Collective over `comm`: opens `partial` (made by StudyWriter for `schema`) for
  /// parallel writing. `done` is the mask the file holds (identical on every rank).
  MpiStudyWriter(MPI_Comm comm, const std::filesystem::path& partial, const StudySchema& schema,
                 std::vector<std::uint8_t> done, const MpiWriterOptions& options = {});
  ~MpiStudyWriter();  ///< releases handles; call close() (collective) first
  MpiStudyWriter(const MpiStudyWriter&) = delete;
  MpiStudyWriter& operator=(const MpiStudyWriter&) = delete;

  /// Local: copies row `row` (one buffer per schema variable, in schema order) into the
  /// queue of the next round. Throws OutputError on a wrong buffer or row.
  void add(std::size_t row, std::span<const ConstBuffer> buffers);
  /// Local: time for a round (round_interval elapsed or the queue is over its bytes).
  bool wants_round() const;

  struct RoundResult {
    bool all_finished = false;    ///< every rank had finished; nothing more will come
    bool stop = false;            ///< some rank asked to stop
    std::size_t rows_total = 0;   ///< rows written by all ranks so far (this run)
  };
  /// Collective: writes the queued rows of every rank. `finished`: this rank will add no
  /// more rows; `stop`: ask every rank to stop starting rows.
  RoundResult round(bool finished, bool stop);

  /// Collective: flushes (data, then done marks) and closes the file.
  void close();

  /// Rows marked done in the file, over all ranks (valid after close()).
  std::size_t rows_done() const;
  const MpiWriterStats& stats() const { return stats_; }

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
  MpiWriterStats stats_;
};

/// Serial (rank 0, after the parallel writer has closed): writes `end_attributes`,
/// `rows_done`, `complete` into `partial` and renames it to `final_path`. Throws
/// OutputError if `final_path` appeared meanwhile and !force.
void finalize_study_file(const std::filesystem::path& partial, const std::filesystem::path& final_path,
                         const Attributes& end_attributes, std::size_t rows_done, std::size_t row_count,
                         bool force);

}  // namespace vcmap::out
