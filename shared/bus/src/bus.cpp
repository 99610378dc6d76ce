// open_bus(): URL dispatch, plus the clock helpers every transport uses.
#include "boomdamp/bus/bus.hpp"

#include <linux/sock_diag.h>
#include <poll.h>
#include <sys/socket.h>
#include <time.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <string>

#include "bus_internal.hpp"

namespace boomdamp::bus {

namespace {

std::uint64_t clock_ns(clockid_t clock) noexcept {
  timespec ts{};
  // Cannot fail for these clocks with a valid pointer; vDSO, so no syscall on the RT path.
  clock_gettime(clock, &ts);
  return static_cast<std::uint64_t>(ts.tv_sec) * 1'000'000'000ULL +
         static_cast<std::uint64_t>(ts.tv_nsec);
}

bool starts_with(std::string_view s, std::string_view prefix) {
  return s.substr(0, prefix.size()) == prefix;
}

}  // namespace

std::string_view to_string(BusStatus status) {
  switch (status) {
    case BusStatus::kOk:
      return "ok";
    case BusStatus::kWouldBlock:
      return "would block";
    case BusStatus::kError:
      return "error";
    case BusStatus::kBusOff:
      return "bus off";
    case BusStatus::kDown:
      return "down";
  }
  return "unknown";
}

std::uint64_t monotonic_now_ns() noexcept { return clock_ns(CLOCK_MONOTONIC); }

std::unique_ptr<Bus> open_bus(std::string_view url) {
  if (starts_with(url, "socketcan:")) return detail::open_socketcan(url, url.substr(10));
  if (starts_with(url, "udp:")) return detail::open_udp(url, url.substr(4));
  if (url == "loopback") return detail::open_loopback(url, "loopback");
  if (starts_with(url, "loopback:")) return detail::open_loopback(url, url.substr(9));
  if (starts_with(url, "replay:")) return detail::open_replay(url, url.substr(7));
  throw BusError("'" + std::string(url) +
                 "': unknown bus URL (expected socketcan:IFACE, udp:ADDR:PORT, loopback[:NAME] or "
                 "replay:FILE[?speed=N])");
}

namespace detail {

std::uint64_t realtime_now_ns() noexcept { return clock_ns(CLOCK_REALTIME); }

// SO_TIMESTAMPNS stamps are CLOCK_REALTIME, which NTP may step; our time base is CLOCK_MONOTONIC.
// We take the frame's age on the realtime clock (now_real - stamp) and subtract it from
// now_mono. The age is short (the frame was queued a moment ago), so a slew during it is
// negligible; a step between stamp and read would make the age absurd, so an age that is negative
// or over one second is not trusted and the read time is used instead. Cost: two vDSO clock reads.
std::uint64_t kernel_realtime_to_monotonic_ns(const timespec& stamp) noexcept {
  const std::uint64_t now_mono = monotonic_now_ns();
  const std::int64_t now_real = static_cast<std::int64_t>(realtime_now_ns());
  const std::int64_t stamp_ns =
      static_cast<std::int64_t>(stamp.tv_sec) * 1'000'000'000LL + stamp.tv_nsec;
  const std::int64_t age_ns = now_real - stamp_ns;
  if (age_ns < 0 || age_ns > 1'000'000'000LL || static_cast<std::uint64_t>(age_ns) > now_mono) {
    return now_mono;
  }
  return now_mono - static_cast<std::uint64_t>(age_ns);
}

std::uint64_t socket_rx_drops(int fd, std::uint64_t fallback) noexcept {
  std::uint32_t info[SK_MEMINFO_VARS] = {};
  socklen_t len = sizeof(info);
  if (getsockopt(fd, SOL_SOCKET, SO_MEMINFO, info, &len) != 0 ||
      len < sizeof(std::uint32_t) * (SK_MEMINFO_DROPS + 1)) {
    return fallback;
  }
  return std::max<std::uint64_t>(info[SK_MEMINFO_DROPS], fallback);
}

std::string errno_text(std::string_view what, int err) {
  return std::string(what) + ": " + std::strerror(err);
}

void sleep_until_ns(std::uint64_t deadline_ns) noexcept {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(deadline_ns / 1'000'000'000ULL);
  ts.tv_nsec = static_cast<long>(deadline_ns % 1'000'000'000ULL);
  // Absolute: on EINTR simply sleep again to the same deadline.
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

bool poll_readable(int fd, int timeout_ms) noexcept {
  pollfd p{fd, POLLIN, 0};
  const int n = poll(&p, 1, timeout_ms);
  return n > 0 && (p.revents & (POLLIN | POLLERR)) != 0;
}

bool is_valid_iface_name(std::string_view name) noexcept {
  if (name.empty() || name.size() > 15) return false;
  for (const char c : name) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '_' || c == '.' || c == '-';
    if (!ok) return false;
  }
  return true;
}

}  // namespace detail
}  // namespace boomdamp::bus
