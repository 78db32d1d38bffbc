// A bounded multi-producer / single-consumer queue: the grid workers push finished rows,
// the single writer thread pops them. push() blocks while the queue is full, which bounds
// the memory of a run whatever the grid size (at most capacity rows wait to be written).
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <deque>
#include <mutex>
#include <utility>

namespace vcmap::grid {

template <class T>
class BoundedQueue {
 public:
  /// @param capacity  maximum number of queued items (>= 1)
  explicit BoundedQueue(std::size_t capacity) : capacity_(capacity < 1 ? 1 : capacity) {}

  BoundedQueue(const BoundedQueue&) = delete;
  BoundedQueue& operator=(const BoundedQueue&) = delete;

  /// Blocks while the queue is full. Returns false (and drops `item`) once close() was
  /// called, so that producers never block on a consumer that has gone away.
  bool push(T item) {
    std::unique_lock<std::mutex> lock(mutex_);
    not_full_.wait(lock, [&] { return closed_ || items_.size() < capacity_; });
    if (closed_) return false;
    items_.push_back(std::move(item));
    if (items_.size() > high_water_) high_water_ = items_.size();
    not_empty_.notify_one();
    return true;
  }

  enum class Pop { item, timeout, closed };

  /// Waits up to `timeout` for an item. Returns Pop::closed once the queue is closed and
  /// empty (items pushed before close() are still delivered).
  Pop pop_for(T* out, std::chrono::milliseconds timeout) {
    std::unique_lock<std::mutex> lock(mutex_);
    if (!not_empty_.wait_for(lock, timeout, [&] { return closed_ || !items_.empty(); })) {
      return Pop::timeout;
    }
    if (items_.empty()) return Pop::closed;
    *out = std::move(items_.front());
    items_.pop_front();
    not_full_.notify_one();
    return Pop::item;
  }

  /// No more pushes: wakes every waiting producer and consumer.
  void close() {
    std::lock_guard<std::mutex> lock(mutex_);
    closed_ = true;
    not_full_.notify_all();
    not_empty_.notify_all();
  }

  std::size_t capacity() const { return capacity_; }
  /// Largest number of items that were queued at once.
  std::size_t high_water() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return high_water_;
  }

 private:
  const std::size_t capacity_;
  mutable std::mutex mutex_;
  std::condition_variable not_full_, not_empty_;
  std::deque<T> items_;
  std::size_t high_water_ = 0;
  bool closed_ = false;
};

}  // namespace vcmap::grid
