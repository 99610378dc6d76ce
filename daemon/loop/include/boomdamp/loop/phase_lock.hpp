// The loop's deadlines locked to the cylinder frames (issue 22). The sensor node sends CYL_STATE
// on its own clock; a loop that free-runs on the daemon's meets each frame at a random phase, so
// the frame waits 0..2 ms before the law sees it (end-to-end 1.5-2 ms measured), and every
// millisecond of delay costs damping. PhaseLock steers the next deadline so that the loop wakes a
// fixed, short lag after the frame arrives (its kernel receive stamp): frame -> command is then
// the lag plus one cycle's work.
//
// Pure: the wake time and the newest frame's stamp in, a bounded nudge of the next deadline out.
// - Each cycle moves at most max_step_ns (a few tens of us of a 2 ms period): the lock can never
//   cost a cycle; the node's clock drifting by 200 ppm is 0.4 us per cycle.
// - It steers only once lock_frames frames in a row agreed with each other within jitter_max_ns;
//   a frame that disagrees (late on the bus, a scheduling stall) moves nothing.
// - Without a new frame for lost_cycles cycles (the node is silent, the bus is down) it lets go:
//   the loop free-runs at its own period, as without the lock, and locks again when frames come.
// No busy wait: the loop still sleeps until its (nudged) absolute deadline.
#pragma once

#include <cstdint>

namespace boomdamp::loop {

struct PhaseLockConfig {
  std::uint64_t period_ns = 2'000'000;
  // Frame arrival -> wake: above the frames' jitter and the wake-up latency, so that the frame is
  // in before the loop reads; below it, the cycle would take the frame before (one period old).
  std::uint64_t lag_ns = 200'000;
  std::uint64_t max_step_ns = 50'000;     // the most one cycle's deadline moves
  double gain = 0.5;                      // of the phase error corrected per cycle (then bounded)
  std::uint64_t jitter_max_ns = 250'000;  // a frame further than this from the others is an outlier
  int lock_frames = 8;                    // frames in a row that agree before it steers
  int lost_cycles = 25;                   // cycles without a usable frame before it lets go
};

class PhaseLock {
 public:
  explicit PhaseLock(const PhaseLockConfig& config) noexcept : cfg_(config) {}

  // One cycle: `woke_ns` when it woke, `frame_rx_ns` the receive stamp of the newest cylinder
  // frame it took (0 or the same stamp as before: none new). Returns how far to move the next
  // deadline, in ns (+: later), within +-max_step_ns; 0 while not locked.
  std::int64_t update(std::uint64_t woke_ns, std::uint64_t frame_rx_ns) noexcept;

  bool locked() const noexcept { return locked_; }
  // The filtered phase error: frame -> wake minus lag_ns, wrapped to +-period/2.
  std::int64_t error_ns() const noexcept { return static_cast<std::int64_t>(error_f_); }
  std::uint64_t locks() const noexcept { return locks_; }  // times it has locked (re-locks too)

 private:
  void let_go() noexcept;

  PhaseLockConfig cfg_;
  std::uint64_t last_rx_ns_ = 0;
  double error_f_ = 0;  // ns
  bool have_error_ = false;
  int agreeing_ = 0, missing_ = 0;
  bool locked_ = false;
  std::uint64_t locks_ = 0;
};

}  // namespace boomdamp::loop
