#include "grids/mpi_distribute.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace vcmap::grid {

const char* to_string(Distribution d) { return d == Distribution::static_blocks ? "static" : "dynamic"; }

std::optional<Distribution> parse_distribution(std::string_view text) {
  if (text == "static") return Distribution::static_blocks;
  if (text == "dynamic") return Distribution::dynamic;
  return std::nullopt;
}

std::pair<std::size_t, std::size_t> static_block(std::size_t count, int rank, int size) {
  const std::size_t r = static_cast<std::size_t>(rank), n = static_cast<std::size_t>(size);
  return {count * r / n, count * (r + 1) / n};
}

namespace {
void check_mpi(int rc, const char* what) {
  if (rc == MPI_SUCCESS) return;
  char msg[MPI_MAX_ERROR_STRING];
  int len = 0;
  MPI_Error_string(rc, msg, &len);
  throw std::runtime_error(std::string("MPI: ") + what + " failed: " + std::string(msg, len));
}
}  // namespace

SharedRowCounter::SharedRowCounter(MPI_Comm comm, std::size_t count, std::size_t chunk)
    : count_(count), chunk_(std::max<std::size_t>(1, chunk)) {
  int rank = 0;
  MPI_Comm_rank(comm, &rank);
  const MPI_Aint bytes = rank == 0 ? static_cast<MPI_Aint>(sizeof(std::uint64_t)) : 0;
  check_mpi(MPI_Win_allocate(bytes, sizeof(std::uint64_t), MPI_INFO_NULL, comm, &base_, &win_),
            "MPI_Win_allocate of the shared row counter");
  if (rank == 0) *base_ = 0;
  MPI_Barrier(comm);  // the counter is zero before anyone claims
  check_mpi(MPI_Win_lock_all(0, win_), "MPI_Win_lock_all");
}

SharedRowCounter::~SharedRowCounter() {
  if (win_ == MPI_WIN_NULL) return;
  MPI_Win_unlock_all(win_);
  MPI_Win_free(&win_);
}

std::optional<std::size_t> SharedRowCounter::claim() {
  if (next_ >= end_) {
    if (exhausted_) return std::nullopt;
    const std::uint64_t add = chunk_;
    std::uint64_t old = 0;
    check_mpi(MPI_Fetch_and_op(&add, &old, MPI_UINT64_T, 0, 0, MPI_SUM, win_), "MPI_Fetch_and_op");
    check_mpi(MPI_Win_flush(0, win_), "MPI_Win_flush");
    if (old >= count_) {
      exhausted_ = true;
      return std::nullopt;
    }
    next_ = static_cast<std::size_t>(old);
    end_ = std::min(count_, next_ + chunk_);
  }
  ++claimed_;
  return next_++;
}

}  // namespace vcmap::grid
