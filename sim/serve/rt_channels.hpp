// How the real-time loop of `serve` talks to its I/O thread without ever waiting (STYLE.md 4):
// a single-producer single-consumer ring for commands in and log samples out, and a try-lock box
// for the status snapshot. Both are allocated once; the RT side drops (and counts) rather than
// waits.
#pragma once

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <mutex>
#include <type_traits>

namespace boomdamp::sim::serve {

// Lock-free SPSC ring of trivially copyable T. One thread calls push(), one other calls pop().
template <class T, std::size_t N>
class SpscRing {
  static_assert(N >= 2 && (N & (N - 1)) == 0, "capacity must be a power of two");
  static_assert(std::is_trivially_copyable_v<T>);

 public:
  // False when full: the item is dropped, and counted by the caller.
  bool push(const T& item) noexcept {
    const std::size_t head = head_.load(std::memory_order_relaxed);
    if (head - tail_.load(std::memory_order_acquire) == N) return false;
    slots_[head & (N - 1)] = item;
    head_.store(head + 1, std::memory_order_release);
    return true;
  }

  bool pop(T& out) noexcept {
    const std::size_t tail = tail_.load(std::memory_order_relaxed);
    if (tail == head_.load(std::memory_order_acquire)) return false;
    out = slots_[tail & (N - 1)];
    tail_.store(tail + 1, std::memory_order_release);
    return true;
  }

  static constexpr std::size_t capacity() { return N; }

 private:
  std::array<T, N> slots_{};
  alignas(64) std::atomic<std::size_t> head_{0};
  alignas(64) std::atomic<std::size_t> tail_{0};
};

// The latest value of T, written by the RT thread and read by others. The writer only try-locks:
// if a reader holds the box this publish is skipped (the next one, a period later, goes in).
template <class T>
class TryLockBox {
  static_assert(std::is_trivially_copyable_v<T>);

 public:
  bool try_publish(const T& value) noexcept {
    if (!mutex_.try_lock()) {
      skipped_.fetch_add(1, std::memory_order_relaxed);
      return false;
    }
    value_ = value;
    published_ = true;
    mutex_.unlock();
    return true;
  }

  // False until the first publish.
  bool read(T& out) const {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!published_) return false;
    out = value_;
    return true;
  }

  std::uint64_t skipped() const noexcept { return skipped_.load(std::memory_order_relaxed); }

 private:
  mutable std::mutex mutex_;
  T value_{};
  bool published_ = false;
  std::atomic<std::uint64_t> skipped_{0};
};

}  // namespace boomdamp::sim::serve
