// Commissioning test signals in the daemon's cycle (issue 17): they run only from STANDBY while the
// technician holds the hold-to-run control, and anything else - a stop, a release, a watchdog
// condition, a damping request - holds the valve in the very cycle it is seen.
#include <gtest/gtest.h>

#include "boomdamp/commission/test_signal.hpp"
#include "boomdamp/safety/fault.hpp"
#include "loop_rig.hpp"

namespace boomdamp::test {
namespace {

using commission::AbortReason;
using commission::TestKind;
using commission::TestState;
using safety::State;

TestState test_state(LoopRig& r) {
  return static_cast<TestState>(r.loop().status().test_state.load());
}
AbortReason test_abort(LoopRig& r) {
  return static_cast<AbortReason>(r.loop().status().test_abort.load());
}

// One tick with the hold-to-run control held (its heartbeat stamped at this cycle's time).
void held_tick(LoopRig& r) {
  r.loop().requests().test_hold_ns.store(r.now_ns() + 2'000'000);
  r.tick();
}

void start_valve_test(LoopRig& r) {
  commission::TestPlan plan;
  plan.kind = TestKind::kValve;
  r.loop().requests().test_plan = plan;
  r.loop().requests().test_pending.store(true);
}

// The rig's piston stands still (its encoder dithers by 60 um): after the 1 s rest the first
// step of the + rising sweep goes out, the valve enabled.
void run_into_first_step(LoopRig& r) {
  r.ticks(20);
  ASSERT_EQ(static_cast<State>(r.loop().status().state.load()), State::kStandby);
  start_valve_test(r);
  held_tick(r);
  ASSERT_EQ(test_state(r), TestState::kRunning);
  for (int i = 0; i < 520; ++i) held_tick(r);
  ASSERT_EQ(test_state(r), TestState::kRunning);
  ASSERT_TRUE(r.last_enable);
  ASSERT_GT(r.last_command, 0.0);
  ASSERT_LE(r.last_command, 0.01);
}

TEST(CommissionLoop, ATestDrivesTheValveOnlyWhileHeld) {
  LoopRig r("cm_release");
  run_into_first_step(r);
  // Released: the stamp ages; the cycle after kTestHoldTimeoutNs holds the valve.
  int held_after = -1;
  for (int i = 1; i <= 200 && held_after < 0; ++i) {
    r.tick();
    if (!r.last_enable) held_after = i;
  }
  EXPECT_GE(held_after, static_cast<int>(loop::kTestHoldTimeoutNs / 2'000'000) - 1);
  EXPECT_LE(held_after, static_cast<int>(loop::kTestHoldTimeoutNs / 2'000'000) + 2);
  EXPECT_EQ(test_state(r), TestState::kAborted);
  EXPECT_EQ(test_abort(r), AbortReason::kReleased);
  // The supervisor never left STANDBY: nothing to acknowledge, no fault.
  EXPECT_EQ(static_cast<State>(r.loop().status().state.load()), State::kStandby);
  r.ticks(10);
  EXPECT_FALSE(r.last_enable);
}

TEST(CommissionLoop, AStopHoldsTheValveInThatCycle) {
  LoopRig r("cm_stop");
  run_into_first_step(r);
  r.loop().requests().test_stop.store(true);
  held_tick(r);
  EXPECT_FALSE(r.last_enable);
  EXPECT_EQ(r.last_command, 0.0);
  EXPECT_EQ(test_abort(r), AbortReason::kStopped);
}

TEST(CommissionLoop, ASilentSensorHoldsTheValveWithinOneCycleOfItsTimeout) {
  LoopRig r("cm_sensor");
  run_into_first_step(r);
  r.sensors_on = false;
  // CYL_STATE's DBC timeout is 10 ms, as for damping: the 6th cycle at the latest holds.
  int held_after = -1;
  for (int i = 1; i <= 10 && held_after < 0; ++i) {
    held_tick(r);
    if (!r.last_enable) held_after = i;
  }
  EXPECT_GE(held_after, 5);
  EXPECT_LE(held_after, 6);
  EXPECT_EQ(test_abort(r), AbortReason::kCondition);
}

TEST(CommissionLoop, ADampingRequestEndsTheTestAndDampingTakesOver) {
  LoopRig r("cm_damping");
  run_into_first_step(r);
  r.loop().requests().damping_on.store(true);
  held_tick(r);
  EXPECT_EQ(test_abort(r), AbortReason::kNotStandby);
  EXPECT_EQ(static_cast<State>(r.loop().status().state.load()), State::kDamping);
}

TEST(CommissionLoop, RefusedUnlessInStandbyWithTheSensorsReady) {
  LoopRig r("cm_refused");
  r.ticks(20);
  r.loop().requests().damping_on.store(true);
  r.ticks(5);
  ASSERT_EQ(static_cast<State>(r.loop().status().state.load()), State::kDamping);
  start_valve_test(r);
  held_tick(r);
  EXPECT_EQ(test_state(r), TestState::kAborted);
  EXPECT_EQ(test_abort(r), AbortReason::kNotReady);
  EXPECT_TRUE(r.last_enable);  // damping goes on driving the valve

  // A plan wider than the bounds is refused as such (the record stays empty).
  LoopRig q("cm_badplan");
  q.ticks(20);
  commission::TestPlan plan;
  plan.piston_travel_max_m = 0.05;
  q.loop().requests().test_plan = plan;
  q.loop().requests().test_pending.store(true);
  held_tick(q);
  EXPECT_EQ(test_abort(q), AbortReason::kBadPlan);
  EXPECT_EQ(q.loop().test_signal().sample_count(), 0U);
  EXPECT_FALSE(q.last_enable);
}

}  // namespace
}  // namespace boomdamp::test
