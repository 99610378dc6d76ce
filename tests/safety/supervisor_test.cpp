// The supervisor: every state x every event from a table, then precedence, latch/ack/recovery,
// the settle time at its edge, the transient hold (resume, escalation), the motion dead-man and the
// event log. Ticks are stepped by hand.
#include "boomdamp/safety/supervisor.hpp"

#include <gtest/gtest.h>

#include <functional>
#include <set>
#include <string>
#include <vector>

namespace boomdamp::safety {
namespace {

constexpr std::uint64_t kTickNs = 2'000'000;
constexpr std::uint64_t kSettleNs = 10'000'000;  // 5 ticks: short, so the table stays readable
constexpr std::uint64_t kSettleTicks = kSettleNs / kTickNs;

std::vector<Event> drain(Supervisor& s) {
  std::vector<Event> out;
  Event e;
  while (s.events().pop(e)) out.push_back(e);
  return out;
}

std::vector<Refusal> refusals(const std::vector<Event>& events) {
  std::vector<Refusal> out;
  for (const Event& e : events) {
    if (e.kind == EventKind::kRequestRefused) out.push_back(e.reason);
  }
  return out;
}

const Event* find(const std::vector<Event>& events, EventKind kind) {
  for (const Event& e : events) {
    if (e.kind == kind) return &e;
  }
  return nullptr;
}

SupervisorInputs ready() {
  SupervisorInputs in;
  in.sensors_ready = true;
  in.ready_without_pressures = true;
  return in;
}

// ---- The table: every state x every event ---------------------------------------------------

enum class Setup {
  kStandby,
  kDamping,
  kHoldCauseActive,  // a transient paused damping and is still present
  kHoldSettling,     // ... gone for one tick
  kHoldSettled,      // ... gone for one tick less than the resume settle time
  kFaultCauseActive,
  kFaultSettling,
  kFaultSettled,
};
constexpr int kSetups = 8;
enum class Ev {
  kNothing,
  kDampingOn,
  kDampingOnSensorsNotReady,
  kDampingOff,
  kAck,
  kFault,               // a (further) latching condition
  kCauseCleared,        // every condition gone
  kMotionStop,          // hmi_heartbeat_lost
  kWarning,             // stroke_end
  kTransient,           // a (further) transient condition: cyl_pressures_timeout
  kDampingOnTransient,  // damping_on while a transient condition is active
};
constexpr int kEvents = 11;

const char* setup_name(Setup s) {
  switch (s) {
    case Setup::kStandby:
      return "standby";
    case Setup::kDamping:
      return "damping";
    case Setup::kHoldCauseActive:
      return "hold_cause_active";
    case Setup::kHoldSettling:
      return "hold_settling";
    case Setup::kHoldSettled:
      return "hold_settled";
    case Setup::kFaultCauseActive:
      return "fault_cause_active";
    case Setup::kFaultSettling:
      return "fault_settling";
    case Setup::kFaultSettled:
      return "fault_settled";
  }
  return "?";
}

const char* ev_name(Ev e) {
  switch (e) {
    case Ev::kNothing:
      return "nothing";
    case Ev::kDampingOn:
      return "damping_on";
    case Ev::kDampingOnSensorsNotReady:
      return "damping_on_sensors_not_ready";
    case Ev::kDampingOff:
      return "damping_off";
    case Ev::kAck:
      return "ack";
    case Ev::kFault:
      return "fault";
    case Ev::kCauseCleared:
      return "cause_cleared";
    case Ev::kMotionStop:
      return "motion_stop";
    case Ev::kWarning:
      return "warning";
    case Ev::kTransient:
      return "transient";
    case Ev::kDampingOnTransient:
      return "damping_on_transient";
  }
  return "?";
}

// Brings a supervisor into `setup`; returns the conditions that stand in that setup.
FaultSet arrange(Supervisor& s, Setup setup) {
  SupervisorInputs in = ready();
  s.step(in);
  if (setup == Setup::kStandby) return {};
  in.damping_on = true;
  s.step(in);
  if (setup == Setup::kDamping) return {};
  in.damping_on = false;
  if (setup == Setup::kHoldCauseActive || setup == Setup::kHoldSettling ||
      setup == Setup::kHoldSettled) {
    in.conditions = {Fault::kCylStateTimeout};
    s.step(in);
    if (setup == Setup::kHoldCauseActive) return in.conditions;
    in.conditions = {};
    s.step(in);  // gone for 1 tick
    if (setup == Setup::kHoldSettling) return {};
    for (std::uint64_t i = 2; i < kSettleTicks; ++i) s.step(in);
    return {};
  }
  in.conditions = {Fault::kCylStateBadChecksum};
  s.step(in);
  if (setup == Setup::kFaultCauseActive) return in.conditions;
  in.conditions = {};
  s.step(in);  // gone for 1 tick
  if (setup == Setup::kFaultSettling) return {};
  for (std::uint64_t i = 1; i < kSettleTicks; ++i) s.step(in);
  return {};
}

SupervisorInputs apply(Ev ev, const FaultSet& standing) {
  SupervisorInputs in = ready();
  in.conditions = standing;
  switch (ev) {
    case Ev::kNothing:
      break;
    case Ev::kDampingOn:
      in.damping_on = true;
      break;
    case Ev::kDampingOnSensorsNotReady:
      in.damping_on = true;
      in.sensors_ready = false;
      break;
    case Ev::kDampingOff:
      in.damping_off = true;
      break;
    case Ev::kAck:
      in.ack = true;
      break;
    case Ev::kFault:
      in.conditions.set(Fault::kValveFault);
      break;
    case Ev::kCauseCleared:
      in.conditions.clear();
      break;
    case Ev::kMotionStop:
      in.conditions.set(Fault::kHmiHeartbeatLost);
      break;
    case Ev::kWarning:
      in.conditions.set(Fault::kStrokeEnd);
      break;
    case Ev::kTransient:
      in.conditions.set(Fault::kCylPressuresTimeout);
      break;
    case Ev::kDampingOnTransient:
      in.damping_on = true;
      in.conditions.set(Fault::kLoopOverrun);
      break;
  }
  return in;
}

struct Row {
  Setup setup;
  Ev event;
  State state;
  ValveAction valve;
  bool motion_allowed;
  Refusal refusal;  // kNone: no request refused
};

constexpr State S = State::kStandby;
constexpr State D = State::kDamping;
constexpr State F = State::kFault;
constexpr State O = State::kHold;  // On hold
constexpr ValveAction H = ValveAction::kHold;
constexpr ValveAction C = ValveAction::kControl;
constexpr Refusal None = Refusal::kNone;

const Row kTable[] = {
    // STANDBY
    {Setup::kStandby, Ev::kNothing, S, H, false, None},
    {Setup::kStandby, Ev::kDampingOn, D, C, true, None},
    {Setup::kStandby, Ev::kDampingOnSensorsNotReady, S, H, false, Refusal::kSensorsNotReady},
    {Setup::kStandby, Ev::kDampingOff, S, H, false, None},
    {Setup::kStandby, Ev::kAck, S, H, false, None},
    {Setup::kStandby, Ev::kFault, F, H, false, None},
    {Setup::kStandby, Ev::kCauseCleared, S, H, false, None},
    {Setup::kStandby, Ev::kMotionStop, S, H, false, None},
    {Setup::kStandby, Ev::kWarning, S, H, false, None},
    {Setup::kStandby, Ev::kTransient, S, H, false, None},
    {Setup::kStandby, Ev::kDampingOnTransient, S, H, false, Refusal::kTransientActive},
    // DAMPING
    {Setup::kDamping, Ev::kNothing, D, C, true, None},
    {Setup::kDamping, Ev::kDampingOn, D, C, true, None},
    {Setup::kDamping, Ev::kDampingOnSensorsNotReady, D, C, true, None},
    {Setup::kDamping, Ev::kDampingOff, S, H, false, None},
    {Setup::kDamping, Ev::kAck, D, C, true, None},
    {Setup::kDamping, Ev::kFault, F, H, false, None},
    {Setup::kDamping, Ev::kCauseCleared, D, C, true, None},
    {Setup::kDamping, Ev::kMotionStop, D, C, false, None},
    {Setup::kDamping, Ev::kWarning, D, C, true, None},
    {Setup::kDamping, Ev::kTransient, O, H, false, None},
    {Setup::kDamping, Ev::kDampingOnTransient, O, H, false, None},
    // HOLD, its transient still present: damping_on is already satisfied, ack has nothing to do
    {Setup::kHoldCauseActive, Ev::kNothing, O, H, false, None},
    {Setup::kHoldCauseActive, Ev::kDampingOn, O, H, false, None},
    {Setup::kHoldCauseActive, Ev::kDampingOnSensorsNotReady, O, H, false, None},
    {Setup::kHoldCauseActive, Ev::kDampingOff, S, H, false, None},
    {Setup::kHoldCauseActive, Ev::kAck, O, H, false, None},
    {Setup::kHoldCauseActive, Ev::kFault, F, H, false, None},
    {Setup::kHoldCauseActive, Ev::kCauseCleared, O, H, false, None},
    {Setup::kHoldCauseActive, Ev::kMotionStop, O, H, false, None},
    {Setup::kHoldCauseActive, Ev::kWarning, O, H, false, None},
    {Setup::kHoldCauseActive, Ev::kTransient, O, H, false, None},
    {Setup::kHoldCauseActive, Ev::kDampingOnTransient, O, H, false, None},
    // HOLD, the transient gone for less than the resume settle time
    {Setup::kHoldSettling, Ev::kNothing, O, H, false, None},
    {Setup::kHoldSettling, Ev::kDampingOn, O, H, false, None},
    {Setup::kHoldSettling, Ev::kDampingOnSensorsNotReady, O, H, false, None},
    {Setup::kHoldSettling, Ev::kDampingOff, S, H, false, None},
    {Setup::kHoldSettling, Ev::kAck, O, H, false, None},
    {Setup::kHoldSettling, Ev::kFault, F, H, false, None},
    {Setup::kHoldSettling, Ev::kCauseCleared, O, H, false, None},
    {Setup::kHoldSettling, Ev::kMotionStop, O, H, false, None},
    {Setup::kHoldSettling, Ev::kWarning, O, H, false, None},
    {Setup::kHoldSettling, Ev::kTransient, O, H, false, None},
    {Setup::kHoldSettling, Ev::kDampingOnTransient, O, H, false, None},
    // HOLD, this tick completes the resume settle time: back to DAMPING without an ack, unless a
    // sensor is not fresh or a condition is back
    {Setup::kHoldSettled, Ev::kNothing, D, C, true, None},
    {Setup::kHoldSettled, Ev::kDampingOn, D, C, true, None},
    {Setup::kHoldSettled, Ev::kDampingOnSensorsNotReady, O, H, false, None},
    {Setup::kHoldSettled, Ev::kDampingOff, S, H, false, None},
    {Setup::kHoldSettled, Ev::kAck, D, C, true, None},
    {Setup::kHoldSettled, Ev::kFault, F, H, false, None},
    {Setup::kHoldSettled, Ev::kCauseCleared, D, C, true, None},
    {Setup::kHoldSettled, Ev::kMotionStop, D, C, false, None},
    {Setup::kHoldSettled, Ev::kWarning, D, C, true, None},
    {Setup::kHoldSettled, Ev::kTransient, O, H, false, None},
    {Setup::kHoldSettled, Ev::kDampingOnTransient, O, H, false, None},
    // FAULT, cause still present
    {Setup::kFaultCauseActive, Ev::kNothing, F, H, false, None},
    {Setup::kFaultCauseActive, Ev::kDampingOn, F, H, false, Refusal::kFaultActive},
    {Setup::kFaultCauseActive, Ev::kDampingOnSensorsNotReady, F, H, false, Refusal::kFaultActive},
    {Setup::kFaultCauseActive, Ev::kDampingOff, F, H, false, None},
    {Setup::kFaultCauseActive, Ev::kAck, F, H, false, Refusal::kCauseActive},
    {Setup::kFaultCauseActive, Ev::kFault, F, H, false, None},
    {Setup::kFaultCauseActive, Ev::kCauseCleared, F, H, false, None},
    {Setup::kFaultCauseActive, Ev::kMotionStop, F, H, false, None},
    {Setup::kFaultCauseActive, Ev::kWarning, F, H, false, None},
    {Setup::kFaultCauseActive, Ev::kTransient, F, H, false, None},
    {Setup::kFaultCauseActive, Ev::kDampingOnTransient, F, H, false, Refusal::kFaultActive},
    // FAULT, cause gone less than the settle time
    {Setup::kFaultSettling, Ev::kNothing, F, H, false, None},
    {Setup::kFaultSettling, Ev::kDampingOn, F, H, false, Refusal::kInFault},
    {Setup::kFaultSettling, Ev::kDampingOnSensorsNotReady, F, H, false, Refusal::kInFault},
    {Setup::kFaultSettling, Ev::kDampingOff, F, H, false, None},
    {Setup::kFaultSettling, Ev::kAck, F, H, false, Refusal::kCauseSettling},
    {Setup::kFaultSettling, Ev::kFault, F, H, false, None},
    {Setup::kFaultSettling, Ev::kCauseCleared, F, H, false, None},
    {Setup::kFaultSettling, Ev::kMotionStop, F, H, false, None},
    {Setup::kFaultSettling, Ev::kWarning, F, H, false, None},
    {Setup::kFaultSettling, Ev::kTransient, F, H, false, None},
    {Setup::kFaultSettling, Ev::kDampingOnTransient, F, H, false, Refusal::kInFault},
    // FAULT, cause gone for the settle time
    {Setup::kFaultSettled, Ev::kNothing, F, H, false, None},
    {Setup::kFaultSettled, Ev::kDampingOn, F, H, false, Refusal::kInFault},
    {Setup::kFaultSettled, Ev::kDampingOnSensorsNotReady, F, H, false, Refusal::kInFault},
    {Setup::kFaultSettled, Ev::kDampingOff, F, H, false, None},
    {Setup::kFaultSettled, Ev::kAck, S, H, false, None},
    {Setup::kFaultSettled, Ev::kFault, F, H, false, None},
    {Setup::kFaultSettled, Ev::kCauseCleared, F, H, false, None},
    {Setup::kFaultSettled, Ev::kMotionStop, F, H, false, None},
    {Setup::kFaultSettled, Ev::kWarning, F, H, false, None},
    {Setup::kFaultSettled, Ev::kTransient, F, H, false, None},
    {Setup::kFaultSettled, Ev::kDampingOnTransient, F, H, false, Refusal::kInFault},
};

TEST(SupervisorTable, CoversEveryStateAndEvent) {
  // Every setup x every event, each exactly once.
  int seen[kSetups][kEvents] = {};
  for (const Row& r : kTable) ++seen[static_cast<int>(r.setup)][static_cast<int>(r.event)];
  for (int s = 0; s < kSetups; ++s) {
    for (int e = 0; e < kEvents; ++e) EXPECT_EQ(seen[s][e], 1) << s << " x " << e;
  }
}

TEST(SupervisorTable, EveryStateTimesEveryEvent) {
  for (const Row& r : kTable) {
    SCOPED_TRACE(std::string(setup_name(r.setup)) + " x " + ev_name(r.event));
    Supervisor s(kTickNs,
                 SupervisorConfig{.cause_settle_ns = kSettleNs, .resume_settle_ns = kSettleNs});
    const FaultSet standing = arrange(s, r.setup);
    drain(s);
    const SupervisorOutput& out = s.step(apply(r.event, standing));
    EXPECT_EQ(out.state, r.state) << state_name(out.state);
    EXPECT_EQ(out.valve, r.valve);
    EXPECT_EQ(out.motion_allowed, r.motion_allowed);
    const std::vector<Refusal> refused = refusals(drain(s));
    if (r.refusal == Refusal::kNone) {
      EXPECT_TRUE(refused.empty()) << refusal_name(refused.front());
    } else {
      ASSERT_EQ(refused.size(), 1U);
      EXPECT_EQ(refused[0], r.refusal) << refusal_name(refused[0]);
    }
  }
}

// ---- Precedence ----------------------------------------------------------------------------

TEST(SupervisorPrecedence, FaultBeatsEveryRequestInTheSameTick) {
  Supervisor s(kTickNs);
  s.step(ready());
  SupervisorInputs in = ready();
  in.conditions = {Fault::kPositionNoisy};
  in.damping_on = true;
  in.ack = true;
  const SupervisorOutput& out = s.step(in);
  EXPECT_EQ(out.state, State::kFault);
  EXPECT_EQ(out.valve, ValveAction::kHold);
  const std::vector<Refusal> r = refusals(drain(s));
  EXPECT_EQ(r, (std::vector<Refusal>{Refusal::kFaultActive, Refusal::kCauseActive}));
}

TEST(SupervisorPrecedence, SafeStateInTheTickTheFaultArrives) {
  Supervisor s(kTickNs);
  SupervisorInputs in = ready();
  in.damping_on = true;
  ASSERT_EQ(s.step(in).valve, ValveAction::kControl);
  in.damping_on = false;
  ASSERT_EQ(s.step(in).valve, ValveAction::kControl);
  in.conditions = {Fault::kControllerOutputNonFinite};
  const SupervisorOutput& out = s.step(in);
  EXPECT_EQ(out.valve, ValveAction::kHold);
  EXPECT_EQ(out.state, State::kFault);
  EXPECT_FALSE(out.motion_allowed);
  EXPECT_EQ(out.ticks_in_state, 0U);
}

TEST(SupervisorPrecedence, OffBeatsOn) {
  for (const bool damping : {false, true}) {
    Supervisor s(kTickNs);
    SupervisorInputs in = ready();
    in.damping_on = damping;
    s.step(in);
    ASSERT_EQ(s.state(), damping ? State::kDamping : State::kStandby);
    drain(s);
    in.damping_on = true;
    in.damping_off = true;
    EXPECT_EQ(s.step(in).state, State::kStandby);
    EXPECT_EQ(refusals(drain(s)), std::vector<Refusal>{Refusal::kOffRequested});
  }
}

TEST(SupervisorPrecedence, AckAndOnTogetherOnlyAcknowledge) {
  Supervisor s(kTickNs, {.cause_settle_ns = 0});
  SupervisorInputs in = ready();
  in.conditions = {Fault::kPositionNoisy};
  s.step(in);
  in.conditions = {};
  s.step(in);
  drain(s);
  in.ack = true;
  in.damping_on = true;
  EXPECT_EQ(s.step(in).state, State::kStandby);  // one transition per tick
  EXPECT_EQ(refusals(drain(s)), std::vector<Refusal>{Refusal::kInFault});
  in.ack = false;
  EXPECT_EQ(s.step(in).state, State::kDamping);  // now a deliberate start
}

TEST(SupervisorPrecedence, NonLatchingConditionsNeverFault) {
  Supervisor s(kTickNs);
  SupervisorInputs in = ready();
  in.damping_on = true;
  s.step(in);
  in.damping_on = false;
  in.conditions = {Fault::kHmiHeartbeatLost, Fault::kStrokeEnd};
  for (int i = 0; i < 10'000; ++i) ASSERT_EQ(s.step(in).state, State::kDamping) << i;
  EXPECT_TRUE(s.output().latched.none());
  EXPECT_EQ(s.output().first_fault, Fault::kNone);
  EXPECT_EQ(s.output().active, in.conditions);
}

// ---- Latch, ack, recovery ------------------------------------------------------------------

TEST(SupervisorLatch, FullCycleWithoutRestart) {
  Supervisor s(kTickNs);  // default settle 500 ms = 250 ticks
  ASSERT_EQ(s.settle_ticks(), 250U);
  SupervisorInputs in = ready();
  in.damping_on = true;
  s.step(in);
  in.damping_on = false;

  for (int round = 0; round < 3; ++round) {
    SCOPED_TRACE(round);
    ASSERT_EQ(s.state(), State::kDamping);
    // Two faults start together: the lowest code is named first.
    in.conditions = {Fault::kValveFault, Fault::kCylPressuresBadCounter};
    s.step(in);
    EXPECT_EQ(s.state(), State::kFault);
    EXPECT_EQ(s.output().first_fault, Fault::kCylPressuresBadCounter);
    // A third fault later: latched too, but the first stays first. A transient while in FAULT
    // is reported but not latched: it did not cause the fault.
    in.conditions = {Fault::kValveFault, Fault::kControllerOutputNonFinite, Fault::kLoopOverrun};
    s.step(in);
    EXPECT_EQ(s.output().first_fault, Fault::kCylPressuresBadCounter);
    EXPECT_EQ(s.output().latched, (FaultSet{Fault::kValveFault, Fault::kCylPressuresBadCounter,
                                            Fault::kControllerOutputNonFinite}));
    // Ack while a cause is present: refused.
    in.ack = true;
    s.step(in);
    in.ack = false;
    EXPECT_EQ(s.state(), State::kFault);
    // Causes gone: the latch holds for as long as nobody acknowledges.
    in.conditions = {};
    for (int i = 0; i < 5000; ++i) ASSERT_EQ(s.step(in).state, State::kFault);
    EXPECT_EQ(s.output().latched.count(), 3);
    EXPECT_TRUE(s.output().active.none());
    in.ack = true;
    EXPECT_EQ(s.step(in).state, State::kStandby);
    in.ack = false;
    EXPECT_TRUE(s.output().latched.none());
    EXPECT_EQ(s.output().first_fault, Fault::kNone);
    // And damping again, same process.
    in.damping_on = true;
    EXPECT_EQ(s.step(in).state, State::kDamping);
    in.damping_on = false;
    drain(s);
  }
}

TEST(SupervisorLatch, SettleTimeEdge) {
  Supervisor s(kTickNs);  // 250 ticks
  SupervisorInputs in = ready();
  in.conditions = {Fault::kPositionFrozen};
  s.step(in);  // the last tick with the cause
  in.conditions = {};
  for (std::uint64_t i = 1; i < 249; ++i) s.step(in);
  in.ack = true;
  drain(s);
  s.step(in);  // 249 ticks after the cause was last seen: too early
  EXPECT_EQ(s.state(), State::kFault);
  EXPECT_EQ(refusals(drain(s)), std::vector<Refusal>{Refusal::kCauseSettling});
  s.step(in);  // 250: accepted
  EXPECT_EQ(s.state(), State::kStandby);
  EXPECT_TRUE(refusals(drain(s)).empty());
}

TEST(SupervisorLatch, AFlickeringCauseRestartsTheSettleTime) {
  Supervisor s(kTickNs, {.cause_settle_ns = kSettleNs});
  SupervisorInputs in = ready();
  in.conditions = {Fault::kCylStateBadChecksum};
  s.step(in);
  in.conditions = {};
  for (std::uint64_t i = 0; i < kSettleTicks - 1; ++i) s.step(in);
  in.conditions = {Fault::kCylStateBadChecksum};  // back for one tick
  s.step(in);
  in.conditions = {};
  in.ack = true;
  for (std::uint64_t i = 1; i < kSettleTicks; ++i) ASSERT_EQ(s.step(in).state, State::kFault);
  EXPECT_EQ(s.step(in).state, State::kStandby);
}

TEST(SupervisorLatch, SettleTimeRoundsUpToWholeTicks) {
  EXPECT_EQ(Supervisor(3'000'000, {.cause_settle_ns = 10'000'000}).settle_ticks(), 4U);
  EXPECT_EQ(Supervisor(2'000'000, {.cause_settle_ns = 10'000'000}).settle_ticks(), 5U);
  EXPECT_EQ(Supervisor(2'000'000, {.cause_settle_ns = 0}).settle_ticks(), 0U);
}

// ---- Spring-base motion (dead-man with re-arm) ----------------------------------------------

TEST(SupervisorMotion, StopsAndRearmsOnlyAfterRelease) {
  Supervisor s(kTickNs);
  SupervisorInputs in = ready();
  in.jog_requested = true;  // held from before damping started
  in.damping_on = true;
  EXPECT_FALSE(s.step(in).motion_allowed);
  in.damping_on = false;
  EXPECT_FALSE(s.step(in).motion_allowed);  // still held: a stale jog does not move the boom
  in.jog_requested = false;
  EXPECT_TRUE(s.step(in).motion_allowed);  // released: armed
  in.jog_requested = true;
  EXPECT_TRUE(s.step(in).motion_allowed);  // pressed: moves
  in.conditions = {Fault::kHmiHeartbeatLost};
  EXPECT_FALSE(s.step(in).motion_allowed);  // the link drops: stop in this tick
  EXPECT_EQ(s.state(), State::kDamping);    // damping continues
  in.conditions = {};
  EXPECT_FALSE(s.step(in).motion_allowed);  // link back, jog still held: stays stopped
  in.jog_requested = false;
  EXPECT_TRUE(s.step(in).motion_allowed);
  in.jog_requested = true;
  EXPECT_TRUE(s.step(in).motion_allowed);
  in.damping_off = true;
  EXPECT_FALSE(s.step(in).motion_allowed);  // no motion outside DAMPING
}

// ---- Events --------------------------------------------------------------------------------

TEST(SupervisorEvents, WhatALogSees) {
  Supervisor s(kTickNs, {.cause_settle_ns = 0});
  SupervisorInputs in = ready();
  in.damping_on = true;
  s.step(in);  // tick 1
  std::vector<Event> e = drain(s);
  ASSERT_EQ(e.size(), 1U);
  EXPECT_EQ(e[0].kind, EventKind::kStateChanged);
  EXPECT_EQ(e[0].from, State::kStandby);
  EXPECT_EQ(e[0].to, State::kDamping);
  EXPECT_EQ(e[0].tick, 1U);

  in.damping_on = false;
  in.conditions = {Fault::kValveNotResponding, Fault::kStrokeEnd};
  s.step(in);  // tick 2
  e = drain(s);
  ASSERT_EQ(e.size(), 3U);
  EXPECT_EQ(e[0].kind, EventKind::kFaultRaised);
  EXPECT_EQ(e[0].fault, Fault::kValveNotResponding);
  EXPECT_EQ(e[1].kind, EventKind::kFaultRaised);
  EXPECT_EQ(e[1].fault, Fault::kStrokeEnd);
  EXPECT_EQ(e[2].kind, EventKind::kStateChanged);
  EXPECT_EQ(e[2].to, State::kFault);
  EXPECT_EQ(e[2].fault, Fault::kValveNotResponding);  // the cause
  EXPECT_EQ(e[2].tick, 2U);

  s.step(in);  // nothing changed: nothing logged
  EXPECT_TRUE(drain(s).empty());

  in.conditions = {Fault::kStrokeEnd, Fault::kLoopOscillation};  // one clears, another starts
  s.step(in);
  e = drain(s);
  ASSERT_EQ(e.size(), 2U);
  EXPECT_EQ(e[0].kind, EventKind::kFaultCleared);
  EXPECT_EQ(e[0].fault, Fault::kValveNotResponding);
  EXPECT_EQ(e[1].kind, EventKind::kFaultRaised);
  EXPECT_EQ(e[1].fault, Fault::kLoopOscillation);

  in.conditions = {};
  in.ack = true;
  s.step(in);
  e = drain(s);
  ASSERT_NE(find(e, EventKind::kAcknowledged), nullptr);
  EXPECT_EQ(find(e, EventKind::kAcknowledged)->fault, Fault::kValveNotResponding);
  const Event* change = find(e, EventKind::kStateChanged);
  ASSERT_NE(change, nullptr);
  EXPECT_EQ(change->from, State::kFault);
  EXPECT_EQ(change->to, State::kStandby);
  EXPECT_EQ(e.size(), 4U);  // two cleared, acknowledged, state changed
}

TEST(SupervisorEvents, RefusalCarriesRequestAndReason) {
  Supervisor s(kTickNs);
  SupervisorInputs in;  // sensors not ready
  in.damping_on = true;
  s.step(in);
  const std::vector<Event> e = drain(s);
  ASSERT_EQ(e.size(), 1U);
  EXPECT_EQ(e[0].kind, EventKind::kRequestRefused);
  EXPECT_EQ(e[0].request, Request::kDampingOn);
  EXPECT_EQ(e[0].reason, Refusal::kSensorsNotReady);
}

TEST(SupervisorEvents, EveryConditionAtOnceFitsInOneTick) {
  Supervisor s(kTickNs);
  SupervisorInputs in = ready();
  for (const FaultInfo& info : kFaultTable) in.conditions.set(info.fault);
  in.damping_on = true;
  in.ack = true;
  s.step(in);
  EXPECT_EQ(s.events().size(), kFaultTable.size() + 3);  // raised x all, state, two refusals
  EXPECT_EQ(s.events().dropped(), 0U);
}

TEST(SupervisorEvents, QueueDropsTheNewestWhenNotDrained) {
  EventQueue q;
  Event e;
  for (std::size_t i = 0; i < EventQueue::kCapacity; ++i) {
    e.tick = i;
    ASSERT_TRUE(q.push(e));
  }
  e.tick = 999;
  EXPECT_FALSE(q.push(e));
  EXPECT_EQ(q.dropped(), 1U);
  EXPECT_EQ(q.size(), EventQueue::kCapacity);
  Event out;
  for (std::size_t i = 0; i < EventQueue::kCapacity; ++i) {
    ASSERT_TRUE(q.pop(out));
    EXPECT_EQ(out.tick, i);  // FIFO, the oldest kept
  }
  EXPECT_FALSE(q.pop(out));
  EXPECT_TRUE(q.empty());
  // Wraps around.
  for (std::size_t i = 0; i < 10; ++i) {
    e.tick = 100 + i;
    q.push(e);
    ASSERT_TRUE(q.pop(out));
    EXPECT_EQ(out.tick, 100 + i);
  }
}

// ---- The transient hold (issue 19) ----------------------------------------------------------

// Damping, then `cause` for `ticks` ticks.
SupervisorInputs engaged(Supervisor& s) {
  SupervisorInputs in = ready();
  in.damping_on = true;
  s.step(in);
  in.damping_on = false;
  EXPECT_EQ(s.state(), State::kDamping);
  return in;
}

TEST(SupervisorHold, ATransientPausesDampingAndItResumesWithoutAnAck) {
  // Default timing: resume after 200 ms = 100 ticks healthy.
  Supervisor s(kTickNs);
  SupervisorInputs in = engaged(s);
  drain(s);
  in.conditions = {Fault::kCylStateTimeout, Fault::kCylPressuresTimeout};
  const SupervisorOutput& out = s.step(in);
  EXPECT_EQ(out.state, State::kHold);
  EXPECT_EQ(out.valve, ValveAction::kHold);  // in the tick it arrives
  EXPECT_EQ(out.hold_cause, Fault::kCylStateTimeout);
  EXPECT_EQ(out.holds, 1U);
  EXPECT_TRUE(out.latched.none());
  EXPECT_EQ(out.first_fault, Fault::kNone);  // DAEMON_FAULT_CODE: nothing latched
  const std::vector<Event> ev = drain(s);
  const Event* change = find(ev, EventKind::kStateChanged);
  ASSERT_NE(change, nullptr);
  EXPECT_EQ(change->from, State::kDamping);
  EXPECT_EQ(change->to, State::kHold);
  EXPECT_EQ(change->fault, Fault::kCylStateTimeout);
  for (int i = 0; i < 5; ++i) ASSERT_EQ(s.step(in).state, State::kHold);
  in.conditions = {};
  // Healthy for 99 ticks: still holding, the cause still named.
  for (int i = 1; i < 100; ++i) {
    ASSERT_EQ(s.step(in).state, State::kHold) << i;
    ASSERT_EQ(s.output().hold_cause, Fault::kCylStateTimeout);
  }
  EXPECT_EQ(s.step(in).state, State::kDamping);
  EXPECT_EQ(s.output().valve, ValveAction::kControl);
  EXPECT_EQ(s.output().hold_cause, Fault::kNone);
  EXPECT_TRUE(refusals(drain(s)).empty());
}

TEST(SupervisorHold, ResumingNeedsFreshSensors) {
  Supervisor s(kTickNs, {.resume_settle_ns = kSettleNs});
  SupervisorInputs in = engaged(s);
  in.conditions = {Fault::kValveStatusTimeout};
  s.step(in);
  in.conditions = {};
  in.sensors_ready = false;
  for (int i = 0; i < 50; ++i) ASSERT_EQ(s.step(in).state, State::kHold);
  in.sensors_ready = true;
  EXPECT_EQ(s.step(in).state, State::kDamping);
}

TEST(SupervisorHold, AHoldLongerThanHoldMaxLatchesTheTransient) {
  // resume 10 ms, hold_max 40 ms = 20 ticks.
  Supervisor s(
      kTickNs,
      {.cause_settle_ns = kSettleNs, .resume_settle_ns = kSettleNs, .hold_max_ns = 40'000'000});
  SupervisorInputs in = engaged(s);
  in.conditions = {Fault::kCylStateTimeout};
  ASSERT_EQ(s.step(in).state, State::kHold);  // episode tick 0
  drain(s);
  for (int i = 1; i < 20; ++i) ASSERT_EQ(s.step(in).state, State::kHold) << i;
  const SupervisorOutput& out = s.step(in);  // 20 ticks = 40 ms into the episode
  EXPECT_EQ(out.state, State::kFault);
  EXPECT_EQ(out.first_fault, Fault::kCylStateTimeout);
  EXPECT_EQ(out.latched, FaultSet{Fault::kCylStateTimeout});
  const std::vector<Event> ev = drain(s);
  const Event* change = find(ev, EventKind::kStateChanged);
  ASSERT_NE(change, nullptr);
  EXPECT_EQ(change->from, State::kHold);
  EXPECT_EQ(change->fault, Fault::kCylStateTimeout);
  // Latched now: the ack waits for the cause to be gone for the settle time, as for any fault.
  in.ack = true;
  s.step(in);
  EXPECT_EQ(refusals(drain(s)), std::vector<Refusal>{Refusal::kCauseActive});
  in.conditions = {};
  for (std::uint64_t i = 1; i < kSettleTicks; ++i) ASSERT_EQ(s.step(in).state, State::kFault);
  EXPECT_EQ(s.step(in).state, State::kStandby);
}

TEST(SupervisorHold, AFlickeringTransientKeepsTheHoldAndThenLatches) {
  // A connector dropping out every 3 ticks never stays healthy for the 5-tick resume settle time:
  // the hold is one episode and latches at hold_max.
  Supervisor s(kTickNs, {.resume_settle_ns = kSettleNs, .hold_max_ns = 100'000'000});
  SupervisorInputs in = engaged(s);
  int ticks = 0;
  while (s.state() != State::kFault && ticks < 1000) {
    in.conditions = (ticks % 3 == 0) ? FaultSet{Fault::kCylStateTimeout} : FaultSet{};
    s.step(in);
    if (s.state() != State::kFault) {
      ASSERT_EQ(s.state(), State::kHold) << ticks;
    }
    ++ticks;
  }
  EXPECT_EQ(s.state(), State::kFault);
  EXPECT_GE(ticks, 50);  // not before 100 ms
  EXPECT_LE(ticks, 53);  // at the first transient tick after it
  EXPECT_EQ(s.output().holds, 1U);
}

TEST(SupervisorHold, OneHoldTooManyInTheWindowLatches) {
  // At most 2 holds in 1 s: the third within the second latches, the one after the window holds.
  Supervisor s(kTickNs, {.resume_settle_ns = kSettleNs,
                         .hold_repeat_max = 2,
                         .hold_repeat_window_ns = 1'000'000'000});
  SupervisorInputs in = engaged(s);
  auto one_hold = [&](State expected) {
    in.conditions = {Fault::kLoopOverrun};
    EXPECT_EQ(s.step(in).state, expected);
    in.conditions = {};
    for (std::uint64_t i = 0; i < kSettleTicks; ++i) s.step(in);
  };
  one_hold(State::kHold);
  ASSERT_EQ(s.state(), State::kDamping);
  for (int i = 0; i < 100; ++i) s.step(in);
  one_hold(State::kHold);
  ASSERT_EQ(s.state(), State::kDamping);
  one_hold(State::kFault);
  EXPECT_EQ(s.output().first_fault, Fault::kLoopOverrun);
  EXPECT_EQ(s.output().holds, 2U);
  // Acknowledged; a second later the window has moved on.
  in.ack = true;
  for (int i = 0; i < 300; ++i) s.step(in);
  in.ack = false;
  ASSERT_EQ(s.state(), State::kStandby);
  in.damping_on = true;
  s.step(in);
  in.damping_on = false;
  ASSERT_EQ(s.state(), State::kDamping);
  for (int i = 0; i < 500; ++i) s.step(in);
  one_hold(State::kHold);
  EXPECT_EQ(s.output().holds, 3U);
}

TEST(SupervisorHold, ALatchingFaultDuringAHoldFaults) {
  Supervisor s(kTickNs);
  SupervisorInputs in = engaged(s);
  in.conditions = {Fault::kCylStatePeriodJitter};
  ASSERT_EQ(s.step(in).state, State::kHold);
  in.conditions = {Fault::kCylStatePeriodJitter, Fault::kPositionFrozen};
  EXPECT_EQ(s.step(in).state, State::kFault);
  EXPECT_EQ(s.output().latched,
            FaultSet{Fault::kPositionFrozen});  // the transient did not cause it
  EXPECT_EQ(s.output().first_fault, Fault::kPositionFrozen);
  EXPECT_EQ(s.output().hold_cause, Fault::kNone);
}

TEST(SupervisorHold, InStandbyATransientRefusesDampingAndLatchesWhenItLasts) {
  Supervisor s(kTickNs, {.resume_settle_ns = kSettleNs, .hold_max_ns = 40'000'000});
  SupervisorInputs in = ready();
  s.step(in);
  in.conditions = {Fault::kValveStatusPeriodJitter};
  for (int i = 0; i < 20; ++i) ASSERT_EQ(s.step(in).state, State::kStandby) << i;
  EXPECT_EQ(s.step(in).state, State::kFault);
  EXPECT_EQ(s.output().first_fault, Fault::kValveStatusPeriodJitter);
  EXPECT_EQ(s.output().holds, 0U);
}

TEST(SupervisorHold, JogNeedsAReleaseAfterAHold) {
  Supervisor s(kTickNs, {.resume_settle_ns = kSettleNs});
  SupervisorInputs in = engaged(s);
  in.jog_requested = true;
  ASSERT_TRUE(s.step(in).motion_allowed);
  in.conditions = {Fault::kCylStateTimeout};
  EXPECT_FALSE(s.step(in).motion_allowed);
  in.conditions = {};
  for (std::uint64_t i = 0; i < kSettleTicks; ++i) s.step(in);
  ASSERT_EQ(s.state(), State::kDamping);
  EXPECT_FALSE(s.output().motion_allowed);  // the jog held through the hold does not move
  in.jog_requested = false;
  EXPECT_TRUE(s.step(in).motion_allowed);
}

// ---- Configuration and names ---------------------------------------------------------------

TEST(SupervisorConfig, Validate) {
  EXPECT_EQ(validate(SupervisorConfig{}, kTickNs), nullptr);
  EXPECT_STREQ(validate(SupervisorConfig{}, 0), "tick_period_ns");
  EXPECT_STREQ(validate(SupervisorConfig{}, 2'000'000'000), "tick_period_ns");
  EXPECT_STREQ(validate(SupervisorConfig{.cause_settle_ns = 10'000'000'001}, kTickNs),
               "cause_settle_ns");
  EXPECT_EQ(validate(SupervisorConfig{.cause_settle_ns = 10'000'000'000}, kTickNs), nullptr);
  EXPECT_STREQ(validate(SupervisorConfig{.resume_settle_ns = 1'000'000}, kTickNs),
               "resume_settle_ns");
  EXPECT_STREQ(validate(SupervisorConfig{.resume_settle_ns = 5'000'000'001}, kTickNs),
               "resume_settle_ns");
  EXPECT_STREQ(validate(SupervisorConfig{.hold_max_ns = 9'000'000}, kTickNs), "hold_max_ns");
  EXPECT_STREQ(validate(SupervisorConfig{.hold_max_ns = 60'000'000'001}, kTickNs), "hold_max_ns");
  // A hold must be able to end before it is too long.
  EXPECT_STREQ(
      validate(SupervisorConfig{.resume_settle_ns = 500'000'000, .hold_max_ns = 500'000'000},
               kTickNs),
      "hold_max_ns");
  EXPECT_STREQ(validate(SupervisorConfig{.hold_repeat_max = 0}, kTickNs), "hold_repeat_max");
  EXPECT_STREQ(validate(SupervisorConfig{.hold_repeat_max = kHoldRepeatCapacity}, kTickNs),
               "hold_repeat_max");
  EXPECT_EQ(validate(SupervisorConfig{.hold_repeat_max = kHoldRepeatCapacity - 1}, kTickNs),
            nullptr);
  EXPECT_STREQ(validate(SupervisorConfig{.hold_repeat_window_ns = 999'999'999}, kTickNs),
               "hold_repeat_window_ns");
  EXPECT_STREQ(validate(SupervisorConfig{.hold_repeat_window_ns = 3'600'000'000'001}, kTickNs),
               "hold_repeat_window_ns");
}

TEST(SupervisorConfig, InvalidMeansFaultForever) {
  Supervisor s(0);  // cannot count time
  EXPECT_FALSE(s.config_valid());
  SupervisorInputs in = ready();
  in.damping_on = true;
  for (int i = 0; i < 1000; ++i) {
    in.ack = (i % 2) == 0;
    const SupervisorOutput& out = s.step(in);
    ASSERT_EQ(out.state, State::kFault);
    ASSERT_EQ(out.valve, ValveAction::kHold);
    ASSERT_TRUE(out.active.test(Fault::kConfigInvalid));
  }
  EXPECT_EQ(s.output().first_fault, Fault::kConfigInvalid);
}

TEST(SupervisorNames, Stable) {
  EXPECT_STREQ(state_name(State::kStandby), "standby");
  EXPECT_STREQ(state_name(State::kDamping), "damping");
  EXPECT_STREQ(state_name(State::kFault), "fault");
  EXPECT_STREQ(state_name(State::kHold), "hold");
  EXPECT_STREQ(state_name(State::kDegraded), "degraded");
  EXPECT_STREQ(state_name(static_cast<State>(9)), "unknown");
  EXPECT_STREQ(request_name(Request::kDampingOn), "damping_on");
  EXPECT_STREQ(request_name(Request::kDampingOff), "damping_off");
  EXPECT_STREQ(request_name(Request::kAck), "ack");
  EXPECT_STREQ(request_name(static_cast<Request>(9)), "unknown");
  const std::pair<Refusal, const char*> refusals_[] = {
      {Refusal::kNone, "none"},
      {Refusal::kFaultActive, "fault_active"},
      {Refusal::kInFault, "in_fault"},
      {Refusal::kSensorsNotReady, "sensors_not_ready"},
      {Refusal::kOffRequested, "off_requested"},
      {Refusal::kCauseActive, "cause_active"},
      {Refusal::kCauseSettling, "cause_settling"},
      {Refusal::kTransientActive, "transient_active"},
      {static_cast<Refusal>(99), "unknown"},
  };
  for (const auto& [r, name] : refusals_) EXPECT_STREQ(refusal_name(r), name);
  // Every refusal has its own sentence; none has none.
  std::set<std::string> sentences;
  for (const auto& [r, name] : refusals_) {
    if (r == Refusal::kNone) {
      EXPECT_STREQ(refusal_sentence(r), "");
    } else if (std::string(name) == "unknown") {
      EXPECT_STREQ(refusal_sentence(r), "unknown refusal");
    } else {
      EXPECT_GT(std::string(refusal_sentence(r)).size(), 20U) << name;
      EXPECT_TRUE(sentences.insert(refusal_sentence(r)).second) << name;
    }
  }
  // DAEMON_STATE on CAN.
  EXPECT_EQ(static_cast<int>(State::kStandby), 0);
  EXPECT_EQ(static_cast<int>(State::kDamping), 1);
  EXPECT_EQ(static_cast<int>(State::kFault), 2);
  EXPECT_EQ(static_cast<int>(State::kHold), 3);
}

TEST(SupervisorOutput, TicksInState) {
  Supervisor s(kTickNs);
  SupervisorInputs in = ready();
  s.step(in);
  s.step(in);
  EXPECT_EQ(s.output().tick, 2U);
  EXPECT_EQ(s.output().ticks_in_state, 2U);
  in.damping_on = true;
  EXPECT_EQ(s.step(in).ticks_in_state, 0U);
  in.damping_on = false;
  EXPECT_EQ(s.step(in).ticks_in_state, 1U);
}

// ---- DEGRADED: one force source lost (issue 19 §3) -------------------------------------------

namespace degraded {

std::vector<Event> state_changes(const std::vector<Event>& events) {
  std::vector<Event> out;
  for (const Event& e : events) {
    if (e.kind == EventKind::kStateChanged) out.push_back(e);
  }
  return out;
}

}  // namespace degraded

TEST(SupervisorDegraded, GaugesLostWhileDampingGoOnFromThePressures) {
  Supervisor s(kTickNs, {.cause_settle_ns = kSettleNs});
  SupervisorInputs in = engaged(s);
  drain(s);
  in.conditions = {Fault::kForceFrozen};
  const SupervisorOutput& out = s.step(in);
  EXPECT_EQ(out.state, State::kDegraded);
  EXPECT_EQ(out.valve, ValveAction::kControl) << "damping goes on in the same tick";
  EXPECT_TRUE(out.motion_allowed) << "the operator can still move the boom";
  EXPECT_EQ(out.lost, SensorGroup::kForceGauge);
  EXPECT_EQ(out.first_fault, Fault::kForceFrozen);
  const std::vector<Event> c = degraded::state_changes(drain(s));
  ASSERT_EQ(c.size(), 1U);
  EXPECT_EQ(c[0].from, State::kDamping);
  EXPECT_EQ(c[0].to, State::kDegraded);
  EXPECT_EQ(c[0].fault, Fault::kForceFrozen);
  // Every gauge fault is the same loss.
  in.conditions = {Fault::kForceFrozen, Fault::kForceNoisy, Fault::kForceOutOfRange};
  EXPECT_EQ(s.step(in).state, State::kDegraded);
  EXPECT_TRUE(degraded::state_changes(drain(s)).empty());
}

TEST(SupervisorDegraded, PressuresLostGoOnOnTheGaugesAndImplausibleIsTheirs) {
  Supervisor s(kTickNs, {.cause_settle_ns = kSettleNs});
  SupervisorInputs in = engaged(s);
  // A chamber pressure that jumps makes the force look implausible too: both point at the
  // pressures, and damping goes on with the gauges.
  in.conditions = {Fault::kPressureANoisy, Fault::kForceImplausible};
  EXPECT_EQ(s.step(in).state, State::kDegraded);
  EXPECT_EQ(s.output().lost, SensorGroup::kPressures);
  // Implausible first, then the pressure fault that explains it: from the pressures to the gauges.
  Supervisor t(kTickNs, {.cause_settle_ns = kSettleNs});
  in = engaged(t);
  in.conditions = {Fault::kForceImplausible};
  EXPECT_EQ(t.step(in).lost, SensorGroup::kForceGauge);
  in.conditions = {Fault::kForceImplausible, Fault::kSupplyPressureFrozen};
  EXPECT_EQ(t.step(in).state, State::kDegraded);
  EXPECT_EQ(t.output().lost, SensorGroup::kPressures);
}

TEST(SupervisorDegraded, BothSourcesOrAnyOtherFaultWithThemIsAFault) {
  Supervisor s(kTickNs, {.cause_settle_ns = kSettleNs});
  SupervisorInputs in = engaged(s);
  in.conditions = {Fault::kForceFrozen};
  ASSERT_EQ(s.step(in).state, State::kDegraded);
  in.conditions = {Fault::kForceFrozen, Fault::kPressureBFrozen};
  EXPECT_EQ(s.step(in).state, State::kFault);
  EXPECT_EQ(s.output().valve, ValveAction::kHold);
  Supervisor t(kTickNs, {.cause_settle_ns = kSettleNs});
  in = engaged(t);
  in.conditions = {Fault::kForceFrozen};
  ASSERT_EQ(t.step(in).state, State::kDegraded);
  in.conditions = {Fault::kPositionNoisy};  // the position has no second source
  EXPECT_EQ(t.step(in).state, State::kFault);
  EXPECT_EQ(t.output().first_fault, Fault::kForceFrozen) << "the episode's first stays named";
}

TEST(SupervisorDegraded, OnlyAnAckAfterTheSettleTimeReturnsToBothSources) {
  Supervisor s(kTickNs, {.cause_settle_ns = kSettleNs});
  SupervisorInputs in = engaged(s);
  in.conditions = {Fault::kForceNoisy};
  ASSERT_EQ(s.step(in).state, State::kDegraded);
  drain(s);
  in.ack = true;
  EXPECT_EQ(s.step(in).state, State::kDegraded);
  EXPECT_EQ(refusals(drain(s)), std::vector<Refusal>{Refusal::kCauseActive});
  in.conditions = {};
  EXPECT_EQ(s.step(in).state, State::kDegraded) << "a sensor that lied is not trusted by itself";
  EXPECT_EQ(refusals(drain(s)), std::vector<Refusal>{Refusal::kCauseSettling});
  in.ack = false;
  for (std::uint64_t i = 0; i < kSettleTicks; ++i) ASSERT_EQ(s.step(in).state, State::kDegraded);
  in.ack = true;
  EXPECT_EQ(s.step(in).state, State::kDamping);
  EXPECT_EQ(s.output().lost, SensorGroup::kNone);
  EXPECT_EQ(s.output().first_fault, Fault::kNone);
  const std::vector<Event> e = drain(s);
  EXPECT_NE(find(e, EventKind::kAcknowledged), nullptr);
  EXPECT_EQ(degraded::state_changes(e).size(), 1U);
}

TEST(SupervisorDegraded, OffThenOnStartsDegradedAgain) {
  Supervisor s(kTickNs, {.cause_settle_ns = kSettleNs});
  SupervisorInputs in = engaged(s);
  in.conditions = {Fault::kPressureAFrozen};
  ASSERT_EQ(s.step(in).state, State::kDegraded);
  in.damping_off = true;
  EXPECT_EQ(s.step(in).state, State::kStandby);
  EXPECT_EQ(s.output().valve, ValveAction::kHold);
  EXPECT_EQ(s.output().lost, SensorGroup::kPressures) << "the latch stays: the operator is told";
  in.damping_off = false;
  in.damping_on = true;
  in.sensors_ready = false;  // without the pressures the gauges and the valve are enough
  EXPECT_EQ(s.step(in).state, State::kDegraded);
  // Gauges lost while in STANDBY: STANDBY stays, damping_on starts DEGRADED.
  Supervisor t(kTickNs, {.cause_settle_ns = kSettleNs});
  in = ready();
  in.conditions = {Fault::kForceOutOfRange};
  EXPECT_EQ(t.step(in).state, State::kStandby);
  in.damping_on = true;
  EXPECT_EQ(t.step(in).state, State::kDegraded);
  in.sensors_ready = false;  // ... but the force from the pressures needs CYL_PRESSURES
  in.damping_on = false;
  in.damping_off = true;
  t.step(in);
  in.damping_off = false;
  in.damping_on = true;
  EXPECT_EQ(t.step(in).state, State::kStandby);
  EXPECT_EQ(refusals(drain(t)).back(), Refusal::kSensorsNotReady);
}

TEST(SupervisorDegraded, PressuresSilentTooLongDegradeInsteadOfFaulting) {
  Supervisor s(
      kTickNs,
      {.cause_settle_ns = kSettleNs, .resume_settle_ns = kSettleNs, .hold_max_ns = 40'000'000});
  SupervisorInputs in = engaged(s);
  in.conditions = {Fault::kCylPressuresTimeout};
  in.sensors_ready = false;
  ASSERT_EQ(s.step(in).state, State::kHold) << "a short silence holds, as any transient";
  int ticks = 0;
  while (s.state() == State::kHold && ticks < 200) {
    s.step(in);
    ++ticks;
  }
  EXPECT_EQ(s.state(), State::kDegraded) << "after hold_max + resume settle, not FAULT";
  EXPECT_GE(ticks, 20);
  EXPECT_LE(ticks, 20 + 2 * static_cast<int>(kSettleTicks));
  EXPECT_EQ(s.output().lost, SensorGroup::kPressures);
  EXPECT_EQ(s.output().valve, ValveAction::kControl);
  EXPECT_TRUE(s.output().latched.test(Fault::kCylPressuresTimeout));
  // The latched silence is no reason to hold again.
  for (int i = 0; i < 100; ++i) ASSERT_EQ(s.step(in).state, State::kDegraded) << i;
  // Without the gauge and the valve frames there is nothing to damp on.
  in.ready_without_pressures = false;
  in.conditions = {Fault::kCylPressuresTimeout, Fault::kCylStateTimeout};
  EXPECT_EQ(s.step(in).state, State::kHold);
}

TEST(SupervisorDegraded, ATransientHoldsDegradedDampingAndResumesDegraded) {
  Supervisor s(kTickNs, {.cause_settle_ns = kSettleNs, .resume_settle_ns = kSettleNs});
  SupervisorInputs in = engaged(s);
  in.conditions = {Fault::kForceFrozen};
  ASSERT_EQ(s.step(in).state, State::kDegraded);
  in.conditions = {Fault::kForceFrozen, Fault::kLoopOverrun};
  EXPECT_EQ(s.step(in).state, State::kHold);
  EXPECT_EQ(s.output().valve, ValveAction::kHold);
  in.conditions = {Fault::kForceFrozen};
  for (std::uint64_t i = 0; i + 1 < kSettleTicks; ++i) ASSERT_EQ(s.step(in).state, State::kHold);
  EXPECT_EQ(s.step(in).state, State::kDegraded);
  EXPECT_EQ(s.output().lost, SensorGroup::kForceGauge);
}

TEST(SupervisorDegraded, AFaultAckedWhileAGaugeIsStillBadLeavesTheDegradation) {
  Supervisor s(kTickNs, {.cause_settle_ns = kSettleNs});
  SupervisorInputs in = engaged(s);
  in.conditions = {Fault::kValveNotResponding, Fault::kForceFrozen};
  ASSERT_EQ(s.step(in).state, State::kFault);
  in.conditions = {Fault::kForceFrozen};  // the valve is fine again, the gauge is not
  for (std::uint64_t i = 0; i < kSettleTicks; ++i) ASSERT_EQ(s.step(in).state, State::kFault);
  in.ack = true;
  EXPECT_EQ(s.step(in).state, State::kStandby) << "the gauge does not block the ack";
  in.ack = false;
  s.step(in);
  EXPECT_EQ(s.output().lost, SensorGroup::kForceGauge) << "latched again, as a degradation";
  EXPECT_EQ(s.output().first_fault, Fault::kForceFrozen);
  in.damping_on = true;
  EXPECT_EQ(s.step(in).state, State::kDegraded);
}

TEST(SupervisorDegraded, TheLostSensorsOwnSilenceDoesNotHold) {
  Supervisor s(kTickNs, {.cause_settle_ns = kSettleNs});
  SupervisorInputs in = engaged(s);
  in.conditions = {Fault::kCylPressuresBadChecksum};
  ASSERT_EQ(s.step(in).state, State::kDegraded);
  // Corrupt frames are not used: the message then times out. Damping does without it already.
  in.conditions = {Fault::kCylPressuresBadChecksum, Fault::kCylPressuresTimeout};
  in.sensors_ready = false;
  for (int i = 0; i < 2000; ++i) ASSERT_EQ(s.step(in).state, State::kDegraded) << i;
  EXPECT_EQ(s.output().holds, 0U);
  in.conditions = {Fault::kCylPressuresTimeout};
  for (int i = 0; i < 100; ++i) ASSERT_EQ(s.step(in).state, State::kDegraded) << i;
}

}  // namespace
}  // namespace boomdamp::safety
