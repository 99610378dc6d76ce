// "More than N events within any window of W": the overrun budget of the RT loop, and the error
// and jitter budgets of every received message. Exact sliding window, not buckets: it keeps the
// times of the last N+1 events, and the budget is exceeded while the oldest of them is younger than
// W. So the condition becomes true at the (N+1)-th event inside a window and clears by itself once
// events have aged out, which is the clear-condition the supervisor needs.
//
// Time is whatever unit the caller counts in (ns, or cycles), as long as it is one monotonic
// unit per budget. Fixed capacity, no allocation, noexcept: it lives on the RT thread.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

namespace boomdamp::safety {

template <std::size_t Capacity>
class EventBudget {
  static_assert(Capacity >= 1);

 public:
  // The largest N a budget of this capacity can hold.
  static constexpr std::uint32_t kMaxEvents = static_cast<std::uint32_t>(Capacity - 1);

  // max_events above kMaxEvents is clamped to it; configs are validated before they get here.
  constexpr EventBudget(std::uint32_t max_events, std::uint64_t window) noexcept
      : ring_size_((max_events > kMaxEvents ? kMaxEvents : max_events) + 1U), window_(window) {}

  // Records an event at t; returns exceeded(t).
  constexpr bool record(std::uint64_t t) noexcept {
    times_[next_] = t;
    next_ = (next_ + 1) % ring_size_;
    if (stored_ < ring_size_) ++stored_;
    return exceeded(t);
  }

  // More than max_events events in (now - window, now]. An event stamped after `now` (a caller's
  // clock hiccup) counts as inside the window: when in doubt, the budget is spent.
  constexpr bool exceeded(std::uint64_t now) const noexcept {
    if (stored_ < ring_size_) return false;
    const std::uint64_t oldest = times_[next_];  // the ring is full: next_ is the oldest slot
    return now < oldest || now - oldest < window_;
  }

  constexpr void clear() noexcept {
    next_ = 0;
    stored_ = 0;
  }

  constexpr std::uint32_t max_events() const noexcept { return ring_size_ - 1U; }
  constexpr std::uint64_t window() const noexcept { return window_; }

 private:
  std::array<std::uint64_t, Capacity> times_{};
  std::uint32_t ring_size_;  // max_events + 1
  std::uint64_t window_;
  std::uint32_t next_ = 0;
  std::uint32_t stored_ = 0;
};

}  // namespace boomdamp::safety
