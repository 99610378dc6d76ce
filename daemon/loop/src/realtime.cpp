#include "boomdamp/loop/realtime.hpp"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <time.h>

#include <cerrno>
#include <cstring>

#include "boomdamp/loop/phase_lock.hpp"

namespace boomdamp::loop {
namespace {

std::uint64_t now_ns() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::uint64_t>(ts.tv_sec) * 1000000000ULL + ts.tv_nsec;
}

timespec to_timespec(std::uint64_t ns) {
  timespec ts;
  ts.tv_sec = static_cast<time_t>(ns / 1000000000ULL);
  ts.tv_nsec = static_cast<long>(ns % 1000000000ULL);
  return ts;
}

// Touch a stack region now, so that page faults happen here and not in the loop.
__attribute__((noinline)) void prefault_stack() {
  constexpr std::size_t kBytes = std::size_t{256} * 1024;
  unsigned char buf[kBytes];
  for (std::size_t i = 0; i < kBytes; i += 4096) {
    *static_cast<volatile unsigned char*>(&buf[i]) = 0;
  }
  asm volatile("" : : "r"(buf) : "memory");  // keep the writes
}

}  // namespace

RealtimeReport setup_realtime(const daemon::LoopConfig& config) {
  RealtimeReport r;
  if (config.lock_memory) {
    if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) {
      r.locked = true;
      prefault_stack();
    } else {
      r.warnings.push_back(std::string("mlockall: ") + std::strerror(errno) +
                           " (page faults may delay the loop; run as the boomdamp service or "
                           "with CAP_IPC_LOCK)");
    }
  }
  sched_param sp{};
  sp.sched_priority = config.rt_priority;
  const int err = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
  if (err == 0) {
    r.fifo = true;
  } else {
    r.warnings.push_back(std::string("SCHED_FIFO priority ") + std::to_string(config.rt_priority) +
                         ": " + std::strerror(err) +
                         " (the loop runs at normal priority; grant CAP_SYS_NICE or run the "
                         "systemd unit)");
  }
  if (config.cpu >= 0) {
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(config.cpu, &set);
    const int e = pthread_setaffinity_np(pthread_self(), sizeof(set), &set);
    if (e == 0) {
      r.pinned = true;
    } else {
      r.warnings.push_back("CPU affinity " + std::to_string(config.cpu) + ": " + std::strerror(e));
    }
  }
  return r;
}

std::string keep_off_rt_cpu(const daemon::LoopConfig& config) {
  if (config.cpu < 0) return {};
  cpu_set_t set;
  CPU_ZERO(&set);
  if (sched_getaffinity(0, sizeof(set), &set) != 0) {
    return std::string("CPU affinity of the other threads: ") + std::strerror(errno);
  }
  if (!CPU_ISSET(config.cpu, &set) || CPU_COUNT(&set) < 2) return {};
  CPU_CLR(config.cpu, &set);
  const int e = pthread_setaffinity_np(pthread_self(), sizeof(set), &set);
  return e == 0 ? std::string()
                : std::string("CPU affinity of the other threads: ") + std::strerror(e);
}

PhaseLockConfig phase_lock_config(const daemon::LoopConfig& config) {
  PhaseLockConfig c;
  c.period_ns = static_cast<std::uint64_t>(1e9 / config.rate_hz);
  c.lag_ns = static_cast<std::uint64_t>(config.phase_lock_lag_us * 1e3);
  c.max_step_ns = static_cast<std::uint64_t>(config.phase_lock_max_step_us * 1e3);
  return c;
}

void run_loop(DaemonLoop& loop, double rate_hz, const std::atomic<bool>& stop, LoopTiming& timing,
              std::atomic<std::uint64_t>& stall_ns, const PhaseLockConfig* phase_lock,
              std::uint64_t max_cycles) {
  const auto period = static_cast<std::uint64_t>(1e9 / rate_hz);
  PhaseLock lock(phase_lock != nullptr ? *phase_lock : PhaseLockConfig{});
  std::uint64_t next = now_ns() + period;
  bool overrun = false;
  while (!stop.load(std::memory_order_relaxed)) {
    const timespec ts = to_timespec(next);
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
    }
    const std::uint64_t woke = now_ns();
    const std::uint64_t latency = woke > next ? woke - next : 0;
    timing.wake.add(latency);
    loop.cycle(woke, latency, overrun);
    if (const std::uint64_t stall = stall_ns.exchange(0, std::memory_order_relaxed)) {
      const std::uint64_t until = now_ns() + stall;
      while (now_ns() < until) {
      }
    }
    const std::uint64_t done = now_ns();
    timing.cycle.add(done - woke);
    ++timing.cycles;
    // The next deadline, nudged towards the cylinder frames' phase (a few us at most).
    if (phase_lock != nullptr) {
      const std::int64_t nudge = lock.update(woke, loop.cyl_state_rx_ns());
      next = static_cast<std::uint64_t>(static_cast<std::int64_t>(next) + nudge);
      timing.phase_locked = lock.locked();
      timing.phase_locks = lock.locks();
      timing.phase_error_ns = lock.error_ns();
    }
    // Skip every deadline already past: the loop keeps its phase and reports the miss.
    next += period;
    overrun = false;
    while (next <= done) {
      next += period;
      overrun = true;
      ++timing.overruns;
    }
    if (max_cycles != 0 && timing.cycles >= max_cycles) break;
  }
}

}  // namespace boomdamp::loop
