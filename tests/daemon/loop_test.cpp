// The daemon's cycle with a scripted node on a loopback bus: engage, fault, hold, acknowledge,
// engage again - the safe state in the cycle a fault is detected.
#include <gtest/gtest.h>

#include "boomdamp/safety/fault.hpp"
#include "loop_rig.hpp"

namespace boomdamp::test {
namespace {

using safety::State;

State state(LoopRig& r) { return static_cast<State>(r.loop().status().state.load()); }

TEST(DaemonLoop, EngagesOnRequestAndDrivesTheValve) {
  LoopRig r("engage");
  r.ticks(20);
  EXPECT_EQ(state(r), State::kStandby);
  EXPECT_FALSE(r.last_enable);
  r.loop().requests().damping_on.store(true);
  r.ticks(5);
  EXPECT_EQ(state(r), State::kDamping);
  EXPECT_TRUE(r.last_enable);
  EXPECT_EQ(r.commands, 25);  // one VALVE_CMD per cycle
  r.loop().requests().damping_off.store(true);
  r.tick();
  EXPECT_EQ(state(r), State::kStandby);
  EXPECT_FALSE(r.last_enable);
  EXPECT_EQ(r.last_command, 0.0);
}

TEST(DaemonLoop, SensorLossHoldsTheValveWithinOneCycleOfTheTimeout) {
  LoopRig r("loss");
  r.ticks(20);
  r.loop().requests().damping_on.store(true);
  r.ticks(5);
  ASSERT_TRUE(r.last_enable);
  r.sensors_on = false;
  // CYL_STATE's DBC timeout is 10 ms: 5 ticks without it, the 6th cycle must hold.
  int held_after = -1;
  for (int i = 1; i <= 10 && held_after < 0; ++i) {
    r.tick();
    if (!r.last_enable) held_after = i;
  }
  EXPECT_GE(held_after, 5);
  EXPECT_LE(held_after, 6);
  EXPECT_EQ(state(r), State::kFault);
  EXPECT_EQ(static_cast<safety::Fault>(r.loop().status().first_fault.load()),
            safety::Fault::kCylStateTimeout);

  // Recovery without a restart: sensors back, acknowledge after the settle time, engage again.
  r.sensors_on = true;
  r.ticks(10);
  r.loop().requests().ack.store(true);
  r.tick();
  EXPECT_EQ(state(r), State::kFault);  // the cause has not been gone for 500 ms yet
  r.ticks(300);
  r.loop().requests().ack.store(true);
  r.tick();
  EXPECT_EQ(state(r), State::kStandby);
  r.loop().requests().damping_on.store(true);
  r.ticks(2);
  EXPECT_EQ(state(r), State::kDamping);
  EXPECT_TRUE(r.last_enable);
}

TEST(DaemonLoop, ImplausibleForceFaults) {
  LoopRig r("implausible");
  r.ticks(20);
  r.loop().requests().damping_on.store(true);
  r.ticks(5);
  ASSERT_EQ(state(r), State::kDamping);
  r.force_N = 100e3;  // the gauges say 100 kN while the pressures say ~170 kN
  r.ticks(100);
  EXPECT_EQ(state(r), State::kFault);
  EXPECT_FALSE(r.last_enable);
}

TEST(DaemonLoop, EventsAndTelemetryReachTheRings) {
  LoopRig r("rings");
  r.ticks(20);
  r.loop().requests().damping_on.store(true);
  r.ticks(50);
  loop::LoggedEvent e;
  bool saw_damping = false;
  while (r.loop().events().pop(e)) {
    saw_damping |= e.event.kind == safety::EventKind::kStateChanged &&
                   e.event.to == State::kDamping;
  }
  EXPECT_TRUE(saw_damping);
  loop::TelemetrySample s;
  int n = 0;
  while (r.loop().telemetry().pop(s)) ++n;
  EXPECT_EQ(n, 70 / 5);  // 100 Hz telemetry from a 500 Hz loop
  EXPECT_NEAR(s.rod_force_N, 170e3, 1e3);
}

}  // namespace
}  // namespace boomdamp::test
