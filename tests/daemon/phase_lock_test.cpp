// The loop's phase lock to the cylinder frames (issue 22 §2), on simulated clocks: a sensor node
// whose clock drifts +-200 ppm against the daemon's, frames that cross the bus with jitter, a
// loop that wakes late by a random latency and reads the newest frame that has arrived. Checked:
// the lock holds the frame -> wake lag at its target, never moves a deadline by more than its
// bound, lets go when the frames stop (the loop then runs at its own period) and locks again
// when they return.
#include "boomdamp/loop/phase_lock.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

using boomdamp::loop::PhaseLock;
using boomdamp::loop::PhaseLockConfig;

namespace {

constexpr std::int64_t kPeriod = 2'000'000;

struct Rig {
  double drift_ppm = 0;
  double node_phase_ns = 0;  // where the node's first frame falls in the loop's first period
  double transit_ns = 60'000;
  double jitter_ns = 40'000;  // +- uniform on the frames' arrival
  double wake_latency_max_ns = 60'000;
  std::int64_t frames_stop_after = -1, frames_resume_at = -1;  // cycle indices
  std::uint64_t seed = 1;

  struct Result {
    std::vector<double> lag_ns;         // woke - newest frame's arrival, per cycle (NaN: none)
    std::vector<std::int64_t> step_ns;  // the lock's nudge per cycle
    std::vector<bool> locked;
    std::vector<double> period_ns;  // deadline to deadline
  };

  Result run(int cycles, PhaseLockConfig cfg = {}) const {
    cfg.period_ns = kPeriod;
    PhaseLock lock(cfg);
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> jitter(-jitter_ns, jitter_ns);
    std::uniform_real_distribution<double> wake(5'000, wake_latency_max_ns);
    const double node_period = kPeriod * (1 + drift_ppm * 1e-6);
    Result r;
    double deadline = 1e9;
    std::int64_t next_frame = 0;
    double newest_rx = 0;
    for (int k = 0; k < cycles; ++k) {
      const double woke = deadline + wake(rng);
      // Every frame that has arrived by now (sent by the node at its own period).
      for (;;) {
        const bool silent = frames_stop_after >= 0 && k >= frames_stop_after &&
                            (frames_resume_at < 0 || k < frames_resume_at);
        const double sent = 1e9 + node_phase_ns + static_cast<double>(next_frame) * node_period;
        const double rx = sent + transit_ns + jitter(rng);
        if (rx > woke) break;
        if (!silent) newest_rx = rx;
        ++next_frame;
      }
      const bool fresh = newest_rx > 0 && woke - newest_rx < 1.5 * kPeriod;
      r.lag_ns.push_back(fresh ? woke - newest_rx : NAN);
      const std::int64_t step =
          lock.update(static_cast<std::uint64_t>(woke), static_cast<std::uint64_t>(newest_rx));
      r.step_ns.push_back(step);
      r.locked.push_back(lock.locked());
      const double next = deadline + kPeriod + static_cast<double>(step);
      r.period_ns.push_back(next - deadline);
      deadline = next;
    }
    return r;
  }
};

double quantile(std::vector<double> v, double q) {
  v.erase(std::remove_if(v.begin(), v.end(), [](double x) { return std::isnan(x); }), v.end());
  std::sort(v.begin(), v.end());
  return v.empty() ? NAN : v[static_cast<std::size_t>(q * static_cast<double>(v.size() - 1))];
}

}  // namespace

TEST(PhaseLock, HoldsTheLagAgainstAClockThatDrifts) {
  for (const double ppm : {-200.0, 0.0, 200.0}) {
    for (const double phase : {100'000.0, 900'000.0, 1'700'000.0, 1'990'000.0}) {
      SCOPED_TRACE("drift " + std::to_string(ppm) + " ppm, phase " + std::to_string(phase));
      Rig rig;
      rig.drift_ppm = ppm;
      rig.node_phase_ns = phase;
      const auto r = rig.run(20'000);
      // Locked within a second (a whole period of phase at 50 us a cycle is 40 cycles).
      const auto first = std::find(r.locked.begin(), r.locked.end(), true);
      ASSERT_NE(first, r.locked.end());
      EXPECT_LT(first - r.locked.begin(), 500);
      // From 2 s on: locked throughout, the frame -> wake lag at 200 us +- the jitter and the
      // wake latency (p1..p99 within 90..340 us), never a period late.
      const std::vector<double> settled(r.lag_ns.begin() + 1000, r.lag_ns.end());
      EXPECT_TRUE(std::all_of(r.locked.begin() + 1000, r.locked.end(), [](bool b) { return b; }));
      EXPECT_GT(quantile(settled, 0.01), 90'000);
      EXPECT_LT(quantile(settled, 0.99), 340'000);
      EXPECT_LT(quantile(settled, 1.0), 0.5 * kPeriod);
      // Every nudge within its bound; the loop's period follows the node's.
      for (const std::int64_t s : r.step_ns) EXPECT_LE(std::abs(s), 50'000);
      double sum = 0;
      for (std::size_t i = 1000; i < r.period_ns.size(); ++i) sum += r.period_ns[i];
      const double mean = sum / static_cast<double>(r.period_ns.size() - 1000);
      EXPECT_NEAR(mean, kPeriod * (1 + ppm * 1e-6), 2.0);
    }
  }
}

TEST(PhaseLock, FreeRunsWhenTheFramesStopAndLocksAgainWhenTheyReturn) {
  Rig rig;
  rig.drift_ppm = 150;
  rig.node_phase_ns = 1'200'000;
  rig.frames_stop_after = 3000;
  rig.frames_resume_at = 6000;
  const auto r = rig.run(9000);
  EXPECT_TRUE(r.locked[2999]);
  // Let go within lost_cycles of the last frame; from then on exactly its own period.
  EXPECT_FALSE(r.locked[3000 + 30]);
  for (int k = 3001; k < 6000; ++k) {
    ASSERT_EQ(r.step_ns[static_cast<std::size_t>(k)], 0) << k;
    ASSERT_EQ(r.period_ns[static_cast<std::size_t>(k)], kPeriod) << k;
  }
  // The frames return (at a phase the drift has moved): locked again, and the lag back.
  EXPECT_TRUE(r.locked[8000]);
  const std::vector<double> back(r.lag_ns.begin() + 8000, r.lag_ns.end());
  EXPECT_LT(quantile(back, 0.99), 340'000);
}

TEST(PhaseLock, OutliersMoveNothing) {
  // Heavy jitter on a few frames: a stall of the bus delays one frame in fifty by 1.2 ms.
  PhaseLockConfig cfg;
  cfg.period_ns = kPeriod;
  PhaseLock lock(cfg);
  std::uint64_t woke = 1'000'000'000, rx = woke - 200'000;
  for (int k = 0; k < 100; ++k) {
    lock.update(woke, rx);
    woke += kPeriod;
    rx += kPeriod;
  }
  ASSERT_TRUE(lock.locked());
  const std::int64_t before = lock.error_ns();
  EXPECT_EQ(lock.update(woke, rx - 1'200'000), 0) << "an outlier";
  EXPECT_EQ(lock.error_ns(), before);
  EXPECT_TRUE(lock.locked());
  // A stamp that does not change (no new frame) counts as none.
  EXPECT_EQ(lock.update(woke + kPeriod, rx - 1'200'000), 0);
}

TEST(PhaseLock, ItSteersTheRightWay) {
  // The frame waited 1.2 ms: wake earlier; it came 1.9 ms before the wake, i.e. just after the
  // last one: wake later (not a period earlier).
  for (const auto& [waited, sign] : {std::pair{1'200'000, -1}, std::pair{1'900'000, +1}}) {
    PhaseLockConfig cfg;
    cfg.period_ns = kPeriod;
    PhaseLock lock(cfg);
    std::uint64_t woke = 1'000'000'000;
    std::int64_t last = 0;
    for (int k = 0; k < 20; ++k) {
      last = lock.update(woke, woke - static_cast<std::uint64_t>(waited));
      woke += kPeriod;
    }
    ASSERT_TRUE(lock.locked());
    EXPECT_EQ(last > 0 ? 1 : -1, sign) << waited;
  }
}
