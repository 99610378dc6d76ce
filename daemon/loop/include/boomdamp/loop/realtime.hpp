// The RT thread: real-time setup where the system permits it, and the loop on absolute deadlines
// (clock_nanosleep TIMER_ABSTIME on CLOCK_MONOTONIC). Overruns are counted and the missed
// deadlines skipped, never caught up in a burst.
#pragma once

#include <atomic>
#include <string>
#include <vector>

#include "boomdamp/daemon/config.hpp"
#include "boomdamp/loop/daemon_loop.hpp"
#include "boomdamp/loop/phase_lock.hpp"
#include "boomdamp/loop/timing.hpp"

namespace boomdamp::loop {

struct RealtimeReport {
  bool fifo = false;                  // SCHED_FIFO granted
  bool locked = false;                // mlockall granted
  bool pinned = false;                // CPU affinity set
  std::vector<std::string> warnings;  // one line each, for the log
};

// Call on the RT thread itself, before the loop. Never fails: what is not permitted becomes a
// warning, and the loop runs without it.
RealtimeReport setup_realtime(const daemon::LoopConfig& config);

// Runs cycles until `stop`, or `max_cycles` (0 = no limit). `stall_ns` is a test hook: a nonzero
// value makes the next cycle busy-wait that long (an RT thread stalled by something else).
// `phase_lock` (nullptr: free-running) steers each deadline to the cylinder frames.
void run_loop(DaemonLoop& loop, double rate_hz, const std::atomic<bool>& stop, LoopTiming& timing,
              std::atomic<std::uint64_t>& stall_ns, const PhaseLockConfig* phase_lock = nullptr,
              std::uint64_t max_cycles = 0);
// [loop]'s phase_lock keys as the lock's config (its period from rate_hz).
PhaseLockConfig phase_lock_config(const daemon::LoopConfig& config);

}  // namespace boomdamp::loop
