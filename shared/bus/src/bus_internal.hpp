// Pieces shared by the transports; not part of the public API.
#pragma once

#include <time.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>

#include "boomdamp/bus/bus.hpp"

namespace boomdamp::bus::detail {

// A counter with one writer thread and any number of readers. A relaxed load + store instead of
// fetch_add: no locked instruction on the RT path, and correct because only one thread writes.
class Counter {
 public:
  void add(std::uint64_t n = 1) noexcept {
    value_.store(value_.load(std::memory_order_relaxed) + n, std::memory_order_relaxed);
  }
  std::uint64_t get() const noexcept { return value_.load(std::memory_order_relaxed); }

 private:
  std::atomic<std::uint64_t> value_{0};
};

// The userspace half of set_filters() for transports without a kernel filter. Fixed storage so that
// set_filters() does not allocate either; a list longer than kMaxFilterIds accepts everything (see
// bus.hpp).
class IdFilter {
 public:
  void set(std::span<const std::uint32_t> ids) noexcept {
    if (ids.size() > kMaxFilterIds) {
      active_ = false;
      count_ = 0;
      return;
    }
    std::copy(ids.begin(), ids.end(), ids_.begin());
    count_ = ids.size();
    active_ = true;
  }
  bool accepts(std::uint32_t id) const noexcept {
    if (!active_) return true;
    for (std::size_t i = 0; i < count_; ++i) {
      if (ids_[i] == id) return true;
    }
    return false;
  }

 private:
  std::array<std::uint32_t, kMaxFilterIds> ids_{};
  std::size_t count_ = 0;
  bool active_ = false;
};

std::uint64_t realtime_now_ns() noexcept;

// A kernel receive timestamp (CLOCK_REALTIME, from SO_TIMESTAMPNS) on CLOCK_MONOTONIC; see bus.cpp.
std::uint64_t kernel_realtime_to_monotonic_ns(const timespec& stamp) noexcept;

// The kernel's count of datagrams/frames dropped because the socket's receive queue was full
// (SO_MEMINFO, SK_MEMINFO_DROPS). SO_RXQ_OVFL alone is not enough: it stamps the count on the next
// frame queued *after* the drops, so a receiver that fell behind learns of them only once the
// bus delivers again. One getsockopt, no blocking; `fallback` if the kernel refuses.
std::uint64_t socket_rx_drops(int fd, std::uint64_t fallback) noexcept;

// "what failed: strerror(errno)" — the tail of a BusError message.
std::string errno_text(std::string_view what, int err);

// Sleeps until `deadline_ns` on CLOCK_MONOTONIC (absolute, so a signal cannot stretch it).
void sleep_until_ns(std::uint64_t deadline_ns) noexcept;

// poll() on one fd for POLLIN; EINTR counts as "not readable yet".
bool poll_readable(int fd, int timeout_ms) noexcept;

// A name usable as the interface field of a candump line: 1..15 characters (IFNAMSIZ - 1) from
// [A-Za-z0-9_.-], so no space, '#', '=' (canplayer's assignments) or '(' can break a log line.
bool is_valid_iface_name(std::string_view name) noexcept;

std::unique_ptr<Bus> open_socketcan(std::string_view url, std::string_view iface);
std::unique_ptr<Bus> open_udp(std::string_view url, std::string_view address);
std::unique_ptr<Bus> open_loopback(std::string_view url, std::string_view name);
std::unique_ptr<Bus> open_replay(std::string_view url, std::string_view spec);

}  // namespace boomdamp::bus::detail
