// Single-producer single-consumer ring of fixed capacity, allocated once. The real-time thread
// pushes and never waits: when the ring is full the item is dropped and counted. The consumer (a
// writer thread) pops at its leisure.
#pragma once

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>

namespace boomdamp::rt {

template <class T, std::size_t Capacity>
class SpscRing {
  static_assert((Capacity & (Capacity - 1)) == 0, "capacity must be a power of two");

 public:
  SpscRing() : slots_(std::make_unique<std::array<T, Capacity>>()) {}

  // Producer side. False (and counted) when full.
  bool push(const T& item) noexcept {
    const std::size_t head = head_.load(std::memory_order_relaxed);
    const std::size_t tail = tail_.load(std::memory_order_acquire);
    if (head - tail >= Capacity) {
      dropped_.fetch_add(1, std::memory_order_relaxed);
      return false;
    }
    (*slots_)[head & (Capacity - 1)] = item;
    head_.store(head + 1, std::memory_order_release);
    const std::size_t fill = head + 1 - tail;
    if (fill > high_water_.load(std::memory_order_relaxed)) {
      high_water_.store(fill, std::memory_order_relaxed);
    }
    return true;
  }

  // Consumer side.
  bool pop(T& out) noexcept {
    const std::size_t tail = tail_.load(std::memory_order_relaxed);
    if (tail == head_.load(std::memory_order_acquire)) return false;
    out = (*slots_)[tail & (Capacity - 1)];
    tail_.store(tail + 1, std::memory_order_release);
    return true;
  }

  std::size_t size() const noexcept {
    return head_.load(std::memory_order_acquire) - tail_.load(std::memory_order_acquire);
  }
  std::uint64_t dropped() const noexcept { return dropped_.load(std::memory_order_relaxed); }
  std::size_t high_water() const noexcept { return high_water_.load(std::memory_order_relaxed); }
  static constexpr std::size_t capacity() { return Capacity; }

 private:
  std::unique_ptr<std::array<T, Capacity>> slots_;
  alignas(64) std::atomic<std::size_t> head_{0};
  alignas(64) std::atomic<std::size_t> tail_{0};
  alignas(64) std::atomic<std::uint64_t> dropped_{0};
  std::atomic<std::size_t> high_water_{0};
};

}  // namespace boomdamp::rt
