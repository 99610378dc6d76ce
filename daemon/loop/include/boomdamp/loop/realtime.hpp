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

// The calling thread, and every thread it starts from then on, off the RT thread's CPU
// ([loop] cpu): the daemon's own threads (IPC server, store, hub) then never share it with the
// loop. Nothing when cpu < 0 or the machine has one CPU. Returns a warning, empty when fine.
std::string keep_off_rt_cpu(const daemon::LoopConfig& config);

// Runs cycles until `stop`, or `max_cycles` (0 = no limit). `stall_ns` is a test hook: a nonzero
// value makes the next cycle busy-wait that long (an RT thread stalled by something else).
// `phase_lock` (nullptr: free-running) steers each deadline to the cylinder frames.
void run_loop(DaemonLoop& loop, double rate_hz, const std::atomic<bool>& stop, LoopTiming& timing,
              std::atomic<std::uint64_t>& stall_ns, const PhaseLockConfig* phase_lock = nullptr,
              std::uint64_t max_cycles = 0);
// [loop]'s phase_lock keys as the lock's config (its period from rate_hz).
PhaseLockConfig phase_lock_config(const daemon::LoopConfig& config);

}  // namespace boomdamp::loop
