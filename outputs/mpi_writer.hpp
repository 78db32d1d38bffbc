// The write path of an MPI run (only in the -DVCMAP_MPI=ON build): one writer, rank 0,
// writing through the ordinary serial StudyWriter; the other ranks send it their rows.
//
// Every rank's engine workers encode their rows (StudyWriter::encode_row: shuffle,
// deflate and Fletcher32, exactly the bytes HDF5's filters would store). A rank other
// than 0 sends each encoded row to rank 0 (RowSender: MPI point-to-point, non-blocking
// synchronous sends, a bound on the bytes in flight); rank 0 receives them on a thread of
// its own (RowCollector) and writes them with StudyWriter::write_encoded_row
// (H5Dwrite_chunk), while its engine computes and writes its own rows. So the file is
// written by one process through the serial HDF5 API (the MPI build's libhdf5 opened
// without the MPI-IO driver), with the serial writer's layout, flush order (data, then
// done marks), write failure handling, kill -9 safety and resume, and computing overlaps
// writing on every rank. Measured in README "Running on a cluster (MPI)", "### Scaling".
//
// Messages (tags): a row (kRowTag: row index, chunk sizes, chunk bytes), the end of a
// rank's rows (kEndTag), a stop request (kStopTag: to rank 0 from a rank whose stop flag
// was set, e.g. by SIGINT; from rank 0 to every rank, carrying the reason), so that a
// stop on any rank stops all, and rank 0's final word on how the run ended (kFinalTag). Nothing here busy-waits: Open MPI's blocking calls spin,
// which on a node whose cores all compute would take a core from the engine, so waits
// poll with short sleeps.
//
// Never prints, never exits; errors are exceptions naming the MPI call or the file.
#pragma once

#include <mpi.h>

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <exception>
#include <memory>
#include <thread>
#include <vector>

#include "outputs/study_writer.hpp"

namespace vcmap::out {

/// Why rank 0 asked every rank to stop (the payload of a stop message).
enum class StopReason : int {
  none = 0,
  requested = 1,  ///< a stop flag (signal) on some rank: an interrupted, resumable run
  failed = 2,     ///< rank 0 failed (a write error): the run ends with rank 0's error
};

/// Per-rank figures of the write path, for the run's report and benchmarks.
struct MpiWriteStats {
  std::size_t rows = 0;       ///< rank 0: rows written (all ranks'); others: rows sent
  std::size_t bytes = 0;      ///< encoded (compressed) bytes of those rows
  double write_seconds = 0;   ///< rank 0: in write_encoded_row; others: posting sends
  double wait_seconds = 0;    ///< waiting for room to send / for the other ranks' ends
};

/// A rank other than 0: sends its encoded rows to rank 0. Used from one thread.
class RowSender {
 public:
  /// `max_in_flight_bytes`: send() waits while this many bytes are not yet received.
  RowSender(MPI_Comm comm, std::atomic<bool>* stop, std::size_t max_in_flight_bytes = std::size_t{64} << 20);
  ~RowSender();  ///< cancels nothing: call finish() first (the destructor only frees)
  RowSender(const RowSender&) = delete;
  RowSender& operator=(const RowSender&) = delete;

  /// Posts row `row` (one encoded chunk per variable) for rank 0.
  void send(std::size_t row, const std::vector<std::vector<unsigned char>>& chunks);
  /// Completes finished sends, forwards a local stop request to rank 0 once, and takes
  /// rank 0's stop message (setting the stop flag). Cheap; call it often.
  void poll();
  /// After the last row: waits for every send, tells rank 0 this rank's rows ended, and
  /// waits for rank 0's final word (StopReason of the run, none if it completed).
  StopReason finish();
  const MpiWriteStats& stats() const { return stats_; }

 private:
  struct InFlight {
    MPI_Request request;
    std::vector<unsigned char> bytes;
  };
  void reap(bool wait_all);
  MPI_Comm comm_;
  std::atomic<bool>* stop_;
  std::size_t max_bytes_, bytes_in_flight_ = 0;
  std::deque<InFlight> in_flight_;
  std::vector<std::vector<unsigned char>> spare_;  ///< sent buffers, for reuse
  bool stop_sent_ = false;
  StopReason reason_ = StopReason::none;
  int stop_payload_ = 0;
  MPI_Request stop_request_ = MPI_REQUEST_NULL;
  MpiWriteStats stats_;
};

/// Rank 0: a thread that receives the other ranks' rows and writes them into `writer`
/// until every rank has sent its end. Also relays stop requests (see the file comment).
class RowCollector {
 public:
  RowCollector(MPI_Comm comm, StudyWriter& writer, std::atomic<bool>* stop, std::atomic<std::size_t>* rows_written);
  ~RowCollector();  ///< joins the thread (after finish())
  RowCollector(const RowCollector&) = delete;
  RowCollector& operator=(const RowCollector&) = delete;

  /// From rank 0's own rows: a write there failed; stop everyone (StopReason::failed).
  void fail();
  /// After rank 0's own rows: joins the thread once every rank has sent its end, then
  /// tells each rank how the run ended (failed when a write failed here or fail() was
  /// called). Throws only when an MPI call failed (the caller aborts the job).
  StopReason finish();
  /// The first write error of the collector's rows (after finish()), null if none.
  std::exception_ptr error() const { return error_; }
  const MpiWriteStats& stats() const { return stats_; }

 private:
  void loop();
  void write(const std::vector<unsigned char>& msg);
  void broadcast_stop(StopReason why);
  MPI_Comm comm_;
  int size_ = 1;
  StudyWriter& writer_;
  std::atomic<bool>* stop_;
  std::atomic<std::size_t>* rows_written_;
  std::atomic<int> failed_{0};          ///< rank 0's own rows failed (fail())
  StopReason told_ = StopReason::none;  ///< the stop already sent to every rank
  std::exception_ptr error_;            ///< the first write error of the collector's rows
  bool mpi_broken_ = false;             ///< an MPI call failed: finish() rethrows it
  std::vector<std::vector<unsigned char>> chunks_;  ///< the row being written
  std::vector<MPI_Request> stop_requests_;
  std::vector<int> stop_payload_;
  MpiWriteStats stats_;
  std::thread thread_;
};

}  // namespace vcmap::out
