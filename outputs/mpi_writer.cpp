#include "outputs/mpi_writer.hpp"

#include <chrono>
#include <cstring>
#include <string>

namespace vcmap::out {

namespace {

using clock_type = std::chrono::steady_clock;

constexpr int kRowTag = 171, kEndTag = 172, kStopTag = 173, kFinalTag = 174;
/// Idle polls sleep this long: short against a row (about 3 core-ms), long against a poll.
constexpr auto kIdleSleep = std::chrono::microseconds(200);

double since(clock_type::time_point t0) { return std::chrono::duration<double>(clock_type::now() - t0).count(); }

void check_mpi(int rc, const char* what) {
  if (rc == MPI_SUCCESS) return;
  char msg[MPI_MAX_ERROR_STRING];
  int len = 0;
  MPI_Error_string(rc, msg, &len);
  throw OutputError(std::string("MPI: ") + what + " failed: " + std::string(msg, len));
}

/// Waits for `r` without spinning (Open MPI's MPI_Wait busy-polls).
void wait_quietly(MPI_Request* r) {
  for (;;) {
    int done = 0;
    check_mpi(MPI_Test(r, &done, MPI_STATUS_IGNORE), "MPI_Test");
    if (done) return;
    std::this_thread::sleep_for(kIdleSleep);
  }
}

/// A row message into `msg` (its capacity reused): [row, n, size_0 .. size_{n-1}] as
/// uint64, then the n chunks.
void pack(std::size_t row, const std::vector<std::vector<unsigned char>>& chunks, std::vector<unsigned char>* msg) {
  std::vector<std::uint64_t> head{row, chunks.size()};
  std::size_t total = 0;
  for (const auto& c : chunks) {
    head.push_back(c.size());
    total += c.size();
  }
  msg->resize(head.size() * sizeof(std::uint64_t) + total);
  std::memcpy(msg->data(), head.data(), head.size() * sizeof(std::uint64_t));
  unsigned char* p = msg->data() + head.size() * sizeof(std::uint64_t);
  for (const auto& c : chunks) {
    if (!c.empty()) std::memcpy(p, c.data(), c.size());
    p += c.size();
  }
}

std::size_t unpack(const std::vector<unsigned char>& msg, std::vector<std::vector<unsigned char>>* chunks) {
  auto word = [&](std::size_t i) {
    std::uint64_t v = 0;
    if ((i + 1) * sizeof v > msg.size()) throw OutputError("MPI: a row message of " + std::to_string(msg.size()) + " bytes is truncated");
    std::memcpy(&v, msg.data() + i * sizeof v, sizeof v);
    return v;
  };
  const std::size_t row = word(0), n = word(1);
  chunks->resize(n);
  std::size_t off = (2 + n) * sizeof(std::uint64_t);
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t len = word(2 + i);
    if (off + len > msg.size()) throw OutputError("MPI: a row message of " + std::to_string(msg.size()) + " bytes is truncated");
    (*chunks)[i].assign(msg.data() + off, msg.data() + off + len);
    off += len;
  }
  return row;
}

}  // namespace

// ---- RowSender ---------------------------------------------------------------------

RowSender::RowSender(MPI_Comm comm, std::atomic<bool>* stop, std::size_t max_in_flight_bytes)
    : comm_(comm), stop_(stop), max_bytes_(max_in_flight_bytes) {}

RowSender::~RowSender() {
  // Only after a failure (finish() not reached): the job is being aborted.
  for (InFlight& f : in_flight_)
    if (f.request != MPI_REQUEST_NULL) MPI_Request_free(&f.request);
}

void RowSender::reap(bool wait_all) {
  while (!in_flight_.empty()) {
    int done = 0;
    check_mpi(MPI_Test(&in_flight_.front().request, &done, MPI_STATUS_IGNORE), "MPI_Test of a row send");
    if (!done) {
      if (!wait_all && bytes_in_flight_ <= max_bytes_) return;
      std::this_thread::sleep_for(kIdleSleep);
      continue;
    }
    bytes_in_flight_ -= in_flight_.front().bytes.size();
    // Buffers are reused: a fresh one per row costs page faults and, when freed, heap
    // trims whose TLB shootdowns slowed the engine's threads by half (perf, this VM).
    spare_.push_back(std::move(in_flight_.front().bytes));
    in_flight_.pop_front();
  }
}

void RowSender::send(std::size_t row, const std::vector<std::vector<unsigned char>>& chunks) {
  const auto t0 = clock_type::now();
  InFlight f{MPI_REQUEST_NULL, {}};
  if (!spare_.empty()) {
    f.bytes = std::move(spare_.back());
    spare_.pop_back();
  }
  pack(row, chunks, &f.bytes);
  // Synchronous mode: the send completes once rank 0 has matched it, so the bound on the
  // bytes in flight holds for rows small enough for Open MPI's eager protocol too (they
  // would otherwise pile up unbounded in rank 0's unexpected-message queue).
  check_mpi(MPI_Issend(f.bytes.data(), static_cast<int>(f.bytes.size()), MPI_BYTE, 0, kRowTag, comm_, &f.request),
            "MPI_Issend of a row");
  bytes_in_flight_ += f.bytes.size();
  stats_.bytes += f.bytes.size();
  ++stats_.rows;
  in_flight_.push_back(std::move(f));
  stats_.write_seconds += since(t0);
  const auto t1 = clock_type::now();
  reap(false);  // waits only while over the bound
  stats_.wait_seconds += since(t1);
  poll();
}

void RowSender::poll() {
  reap(false);
  if (stop_->load() && !stop_sent_) {
    stop_payload_ = static_cast<int>(StopReason::requested);
    check_mpi(MPI_Isend(&stop_payload_, 1, MPI_INT, 0, kStopTag, comm_, &stop_request_), "MPI_Isend of a stop");
    stop_sent_ = true;
  }
  int flag = 0;
  MPI_Status st;
  check_mpi(MPI_Iprobe(0, kStopTag, comm_, &flag, &st), "MPI_Iprobe");
  if (flag) {
    int why = 0;
    check_mpi(MPI_Recv(&why, 1, MPI_INT, 0, kStopTag, comm_, MPI_STATUS_IGNORE), "MPI_Recv of a stop");
    reason_ = static_cast<StopReason>(why);
    stop_sent_ = true;  // rank 0 knows
    stop_->store(true);
  }
}

StopReason RowSender::finish() {
  const auto t0 = clock_type::now();
  poll();
  reap(true);
  if (stop_request_ != MPI_REQUEST_NULL) wait_quietly(&stop_request_);
  int stopped = stop_->load() ? 1 : 0;
  MPI_Request end;
  check_mpi(MPI_Isend(&stopped, 1, MPI_INT, 0, kEndTag, comm_, &end), "MPI_Isend of the end of rows");
  wait_quietly(&end);
  // Rank 0's word on how the run ended; a stop message may come before it.
  int final_word = 0;
  for (;;) {
    int flag = 0;
    MPI_Status st;
    check_mpi(MPI_Iprobe(0, MPI_ANY_TAG, comm_, &flag, &st), "MPI_Iprobe");
    if (!flag) {
      std::this_thread::sleep_for(kIdleSleep);
      continue;
    }
    int v = 0;
    check_mpi(MPI_Recv(&v, 1, MPI_INT, 0, st.MPI_TAG, comm_, MPI_STATUS_IGNORE), "MPI_Recv from rank 0");
    if (st.MPI_TAG == kFinalTag) {
      final_word = v;
      break;
    }
    if (st.MPI_TAG == kStopTag) reason_ = static_cast<StopReason>(v);
  }
  stats_.wait_seconds += since(t0);
  return static_cast<StopReason>(final_word);
}

// ---- RowCollector ------------------------------------------------------------------

RowCollector::RowCollector(MPI_Comm comm, StudyWriter& writer, std::atomic<bool>* stop,
                           std::atomic<std::size_t>* rows_written)
    : comm_(comm), writer_(writer), stop_(stop), rows_written_(rows_written) {
  MPI_Comm_size(comm, &size_);
  thread_ = std::thread([this] { loop(); });
}

RowCollector::~RowCollector() {
  if (thread_.joinable()) thread_.join();
}

void RowCollector::fail() {
  failed_.store(1);
  stop_->store(true);
}

void RowCollector::broadcast_stop(StopReason why) {
  if (told_ != StopReason::none) return;
  told_ = why;
  stop_payload_.assign(static_cast<std::size_t>(size_), static_cast<int>(why));
  stop_requests_.assign(static_cast<std::size_t>(size_), MPI_REQUEST_NULL);
  for (int r = 1; r < size_; ++r)
    check_mpi(MPI_Isend(&stop_payload_[r], 1, MPI_INT, r, kStopTag, comm_, &stop_requests_[r]), "MPI_Isend of a stop");
}

void RowCollector::write(const std::vector<unsigned char>& msg) {
  std::vector<std::vector<unsigned char>>& chunks = chunks_;  // reused, as the sender's buffers
  const std::size_t row = unpack(msg, &chunks);
  if (error_ || failed_.load()) return;  // after a write failure: drained, not written
  const auto t0 = clock_type::now();
  try {
    writer_.write_encoded_row(row, chunks);
    rows_written_->fetch_add(1);
    ++stats_.rows;
    stats_.bytes += msg.size();
  } catch (...) {
    error_ = std::current_exception();
    stop_->store(true);  // rank 0's engine starts no more rows
  }
  stats_.write_seconds += since(t0);
}

void RowCollector::loop() {
  int ended = 1;  // rank 0 sends nothing to itself
  std::vector<unsigned char> buf;
  try {
    while (ended < size_) {
      if (error_ || failed_.load()) broadcast_stop(StopReason::failed);
      else if (stop_->load()) broadcast_stop(StopReason::requested);
      int flag = 0;
      MPI_Status st;
      check_mpi(MPI_Iprobe(MPI_ANY_SOURCE, MPI_ANY_TAG, comm_, &flag, &st), "MPI_Iprobe");
      if (!flag) {
        std::this_thread::sleep_for(kIdleSleep);
        continue;
      }
      int n = 0;
      check_mpi(MPI_Get_count(&st, MPI_BYTE, &n), "MPI_Get_count");
      buf.resize(static_cast<std::size_t>(n));
      check_mpi(MPI_Recv(buf.data(), n, MPI_BYTE, st.MPI_SOURCE, st.MPI_TAG, comm_, MPI_STATUS_IGNORE), "MPI_Recv");
      if (st.MPI_TAG == kRowTag) {
        write(buf);
      } else if (st.MPI_TAG == kStopTag) {
        stop_->store(true);
      } else if (st.MPI_TAG == kEndTag) {
        ++ended;
      }
    }
  } catch (...) {
    // An MPI failure here leaves ranks waiting: the runner aborts the job (the file is
    // as of its last flush, like after a kill).
    if (!error_) error_ = std::current_exception();
    failed_.store(1);
    mpi_broken_ = true;
  }
}

StopReason RowCollector::finish() {
  if (thread_.joinable()) thread_.join();
  if (mpi_broken_) std::rethrow_exception(error_);
  const StopReason why = error_ || failed_.load() ? StopReason::failed
                         : stop_->load()          ? StopReason::requested
                                                  : StopReason::none;
  for (MPI_Request& r : stop_requests_)
    if (r != MPI_REQUEST_NULL) wait_quietly(&r);
  std::vector<int> word(static_cast<std::size_t>(size_), static_cast<int>(why));
  std::vector<MPI_Request> finals(static_cast<std::size_t>(size_), MPI_REQUEST_NULL);
  for (int r = 1; r < size_; ++r)
    check_mpi(MPI_Isend(&word[r], 1, MPI_INT, r, kFinalTag, comm_, &finals[r]), "MPI_Isend of the final word");
  for (MPI_Request& r : finals)
    if (r != MPI_REQUEST_NULL) wait_quietly(&r);
  return why;
}

}  // namespace vcmap::out
