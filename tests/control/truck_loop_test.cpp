// The lockstep runs what the truck runs (issue 14, section 3): the plant as its CAN node and the
// daemon's own cycle (watchdog, law, output check, supervisor), the valve acting when the live
// loop's command would arrive (locked to the frames: 0.6 ms after the sample it answers). A fault
// of the node is a fault of the run, named, with the valve held.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "boomdamp/sim/lockstep.hpp"

namespace boomdamp::sim {
namespace {

const std::string kAssets = BOOMDAMP_ASSETS;

RunResult knock(bool damping, RunOptions o = {}) {
  o.damping = damping;
  o.config_path = kAssets + "/config/boomdampd.toml";
  return run_lockstep(load_plant(kAssets + "/plants/default.toml"),
                      load_scenario(kAssets + "/scenarios/tip-impulse.toml"), o);
}

TEST(TruckLoop, BoomRunsGoThroughTheDaemonsCycleWithTheLiveDelay) {
  const RunResult on = knock(true);
  EXPECT_TRUE(on.daemon_cycle);
  // Locked to the sensor frames (the shipped [loop] phase_lock): the 0.2 ms lag plus the cycle's
  // work and the wire, 0.5 ms, acting at the plant's next 0.2 ms sub-step.
  EXPECT_DOUBLE_EQ(on.valve_delay_ms, 0.6);
  EXPECT_TRUE(on.faults.empty()) << on.faults.front();
  EXPECT_EQ(on.damping_episodes, 1);
  const RunResult off = knock(false);
  EXPECT_TRUE(off.daemon_cycle);
  EXPECT_TRUE(off.faults.empty());
  EXPECT_EQ(off.damping_episodes, 0);
  // The daemon damps through its cycle: the knock decays many times faster than the boom alone.
  EXPECT_GT(on.decay.decay_rate_1_s, 5 * off.decay.decay_rate_1_s);
}

TEST(TruckLoop, MoreDelayCostsDamping) {
  RunOptions o;
  o.extra_delay_ms = 3;  // the valve acts on arrival (its next 0.2 ms sub-step), not at a tick
  const RunResult late = knock(true, o);
  EXPECT_DOUBLE_EQ(late.valve_delay_ms, 3.6);
  const RunResult live = knock(true);
  // issue 16: was the decay rate; with the leaky integral the first swings decay alike, and the
  // settling is decided by which rest state the knock ends in (README, "The uncertainty set": the
  // settle time over a scan of delays): 1.92 s at 3.6 ms against 1.95 s at 0.6 ms. What grows
  // with the delay, steadily, is the first swing: 43.42 against 43.23 kN (6.6 ms: 43.56 kN).
  EXPECT_GT(late.decay.force_amplitude_N, live.decay.force_amplitude_N);
}

// Issue 16, section 4: a loop driven unstable on purpose - an 8 Hz spool (the slow end of the
// uncertainty set) with d far below the config's limit - oscillates at the spool and the
// watchdog's oscillation monitor holds the valve, named loop_oscillation. With the config's c, d
// the same plant damps the knock and raises nothing.
TEST(TruckLoop, AnUnstableLoopIsStoppedAsLoopOscillation) {
  PlantConfig slow = load_plant(kAssets + "/plants/default.toml");
  slow.cylinder->spool_natural_frequency_hz = 8.0;
  const Scenario s = load_scenario(kAssets + "/scenarios/tip-impulse.toml");
  RunOptions o;
  o.damping = true;
  o.config_path = kAssets + "/config/boomdampd.toml";
  const RunResult fine = run_lockstep(slow, s, o);
  EXPECT_TRUE(fine.faults.empty()) << fine.faults.front();
  o.c_N_per_m = 6e6;
  o.d_Ns_per_m = 3e5;
  const RunResult unstable = run_lockstep(slow, s, o);
  ASSERT_FALSE(unstable.faults.empty());
  EXPECT_NE(std::find(unstable.faults.begin(), unstable.faults.end(), "loop_oscillation"),
            unstable.faults.end());
}

// The cylinder's position frames stop for 0.1 s at 3 s, in the knock's ringdown: the watchdog
// names the timeout, the supervisor holds the valve (FAULT, latched: nobody acknowledges in a
// lockstep run) and the boom rings on undamped from there.
TEST(TruckLoop, AWatchdogFaultInALockstepRunIsNamedAndHoldsTheValve) {
  RunOptions o;
  // Corrupt frames latch: held from the fault on (3 bad frames, 6 ms), never re-engaged.
  o.faults = {"bad_checksum:cyl_state@3+0.1"};
  const RunResult r = knock(true, o);
  ASSERT_FALSE(r.faults.empty());
  EXPECT_EQ(r.faults.front(), "cyl_state_bad_checksum");
  EXPECT_NEAR(r.damping_time_s, 3.0, 0.03);
  EXPECT_EQ(r.damping_episodes, 1);
  // A 0.1 s silence is a transient: held from 10 ms after it began until 200 ms after it ended,
  // then damping resumes by itself (issue 19).
  o.faults = {"drop:cyl_state@3+0.1"};
  const RunResult stall = knock(true, o);
  ASSERT_FALSE(stall.faults.empty());
  EXPECT_EQ(stall.faults.front(), "cyl_state_timeout");
  EXPECT_EQ(stall.damping_episodes, 2);
  EXPECT_NEAR(stall.simulated_s - stall.damping_time_s, 0.1 - 0.01 + 0.2, 0.03);
  const RunResult clean = knock(true);
  EXPECT_NEAR(clean.damping_time_s, clean.simulated_s, 0.01);
  // A spec the node does not know is one clear error.
  o.faults = {"melt:everything"};
  try {
    knock(true, o);
    ADD_FAILURE() << "a bad fault spec was taken";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("--fault"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace boomdamp::sim
