// Distribution of study rows over MPI ranks (only in the -DVCMAP_MPI=ON build).
//
// * static: rank r computes the r-th contiguous block of the rows to do (sizes differ by
//   at most one row), through Engine::run(rows, ...).
// * dynamic: rows are claimed one chunk at a time from a counter shared by all ranks, an
//   MPI-3 window on rank 0 incremented with MPI_Fetch_and_op (passive target, no
//   dispenser thread), through Engine::run(RowSource, ...). Rows of unequal cost (the
//   workspace boundary converges slower) then balance themselves.
//
// Both hand out indices into the same list of rows to do (identical on every rank), so
// every row is computed by exactly one rank. Never prints, never exits.
#pragma once

#include <mpi.h>

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string_view>
#include <utility>
#include <vector>

namespace vcmap::grid {

enum class Distribution { static_blocks, dynamic };
const char* to_string(Distribution d);
/// "static" or "dynamic"; nullopt otherwise.
std::optional<Distribution> parse_distribution(std::string_view text);

/// Rows [begin, end) of `count` rows for `rank` of `size` (contiguous blocks).
std::pair<std::size_t, std::size_t> static_block(std::size_t count, int rank, int size);

/// A row counter shared by the ranks of `comm`: claim() returns the next index in
/// [0, count), or nullopt once all are claimed. Collective construction and destruction.
/// claim() may be called from any thread (needs MPI_THREAD_MULTIPLE when another thread
/// makes MPI calls meanwhile) but not concurrently with itself (the engine calls its
/// RowSource under a lock). Throws std::runtime_error naming the failed MPI call.
class SharedRowCounter {
 public:
  SharedRowCounter(MPI_Comm comm, std::size_t count, std::size_t chunk = 1);
  ~SharedRowCounter();  ///< collective (MPI_Win_free)
  SharedRowCounter(const SharedRowCounter&) = delete;
  SharedRowCounter& operator=(const SharedRowCounter&) = delete;

  std::optional<std::size_t> claim();
  std::size_t claimed() const { return claimed_; }  ///< indices this rank took

 private:
  MPI_Win win_ = MPI_WIN_NULL;
  std::uint64_t* base_ = nullptr;
  std::size_t count_, chunk_;
  std::size_t next_ = 0, end_ = 0;  ///< the current local chunk [next_, end_)
  std::size_t claimed_ = 0;
  bool exhausted_ = false;
};

}  // namespace vcmap::grid
