#include "boomdamp/safety/supervisor.hpp"

#include "boomdamp/can/messages.gen.hpp"

namespace boomdamp::safety {

// The state goes on CAN as DAEMON_STATE: the enum must keep the DBC's values.
static_assert(static_cast<std::uint8_t>(State::kStandby) ==
              can::DaemonHeartbeat::kDaemonStateStandby);
static_assert(static_cast<std::uint8_t>(State::kDamping) ==
              can::DaemonHeartbeat::kDaemonStateDamping);
static_assert(static_cast<std::uint8_t>(State::kFault) == can::DaemonHeartbeat::kDaemonStateFault);
static_assert(static_cast<std::uint8_t>(State::kHold) == can::DaemonHeartbeat::kDaemonStateHold);
static_assert(static_cast<std::uint8_t>(State::kDegraded) ==
              can::DaemonHeartbeat::kDaemonStateDegraded);

namespace {
constexpr std::uint64_t kMaxSettleNs = 10'000'000'000;
constexpr std::uint64_t kMaxResumeSettleNs = 5'000'000'000;
constexpr std::uint64_t kMaxHoldNs = 60'000'000'000;
constexpr std::uint64_t kMaxHoldWindowNs = 3'600'000'000'000;

std::uint64_t ticks_ceil(std::uint64_t ns, std::uint64_t period_ns) noexcept {
  return (ns + period_ns - 1) / period_ns;
}
constexpr std::uint64_t kMaxTickPeriodNs = 1'000'000'000;

FaultSet group_members(SensorGroup g) noexcept {
  FaultSet out;
  for (const FaultInfo& info : kFaultTable) {
    if (info.group == g) out.set(info.fault);
  }
  return out;
}
const FaultSet kGaugeFaults = group_members(SensorGroup::kForceGauge);
const FaultSet kPressureFaults = group_members(SensorGroup::kPressures);

// The faults of `latched` that a degraded mode covers, and that mode: all of one group (with the
// pressures lost, force_implausible is theirs as well: the check compares against them).
struct Coverage {
  SensorGroup lost = SensorGroup::kNone;
  FaultSet covered;
};
Coverage coverage(const FaultSet& latched) noexcept {
  const bool pressures = (latched & kPressureFaults).any();
  FaultSet gauge = latched & kGaugeFaults;
  if (pressures) gauge.reset(Fault::kForceImplausible);
  Coverage c;
  if (pressures && !gauge.any()) {
    c.lost = SensorGroup::kPressures;
    c.covered = kPressureFaults;
    c.covered.set(Fault::kForceImplausible);
  } else if (gauge.any() && !pressures) {
    c.lost = SensorGroup::kForceGauge;
    c.covered = kGaugeFaults;
  }
  return c;
}
}  // namespace

const char* state_name(State s) noexcept {
  switch (s) {
    case State::kStandby:
      return "standby";
    case State::kDamping:
      return "damping";
    case State::kFault:
      return "fault";
    case State::kHold:
      return "hold";
    case State::kDegraded:
      return "degraded";
  }
  return "unknown";
}

const char* request_name(Request r) noexcept {
  switch (r) {
    case Request::kDampingOn:
      return "damping_on";
    case Request::kDampingOff:
      return "damping_off";
    case Request::kAck:
      return "ack";
  }
  return "unknown";
}

const char* refusal_name(Refusal r) noexcept {
  switch (r) {
    case Refusal::kNone:
      return "none";
    case Refusal::kFaultActive:
      return "fault_active";
    case Refusal::kInFault:
      return "in_fault";
    case Refusal::kSensorsNotReady:
      return "sensors_not_ready";
    case Refusal::kOffRequested:
      return "off_requested";
    case Refusal::kCauseActive:
      return "cause_active";
    case Refusal::kCauseSettling:
      return "cause_settling";
    case Refusal::kTransientActive:
      return "transient_active";
  }
  return "unknown";
}

const char* refusal_sentence(Refusal r) noexcept {
  switch (r) {
    case Refusal::kNone:
      return "";
    case Refusal::kFaultActive:
      return "a fault is still present: damping can start once it has cleared";
    case Refusal::kInFault:
      return "the machine is in FAULT: acknowledge the fault first";
    case Refusal::kSensorsNotReady:
      return "not every sensor is reporting yet: wait for the sensors";
    case Refusal::kOffRequested:
      return "damping off was asked for at the same time, and off wins";
    case Refusal::kCauseActive:
      return "the cause is still present: acknowledge once it has cleared";
    case Refusal::kCauseSettling:
      return "the cause has only just cleared: acknowledge again in a moment";
    case Refusal::kTransientActive:
      return "a sensor is paused: damping can start once it is back";
  }
  return "unknown refusal";
}

bool EventQueue::push(const Event& e) noexcept {
  if (size_ == kCapacity) {
    ++dropped_;
    return false;
  }
  events_[(head_ + size_) % kCapacity] = e;
  ++size_;
  return true;
}

bool EventQueue::pop(Event& out) noexcept {
  if (size_ == 0) return false;
  out = events_[head_];
  head_ = (head_ + 1) % kCapacity;
  --size_;
  return true;
}

const char* validate(const SupervisorConfig& config, std::uint64_t tick_period_ns) noexcept {
  if (tick_period_ns == 0 || tick_period_ns > kMaxTickPeriodNs) return "tick_period_ns";
  if (config.cause_settle_ns > kMaxSettleNs) return "cause_settle_ns";
  if (config.resume_settle_ns < 2'000'000 || config.resume_settle_ns > kMaxResumeSettleNs) {
    return "resume_settle_ns";
  }
  if (config.hold_max_ns < 10'000'000 || config.hold_max_ns > kMaxHoldNs ||
      config.hold_max_ns <= config.resume_settle_ns) {
    return "hold_max_ns";
  }
  if (config.hold_repeat_max < 1 || config.hold_repeat_max >= kHoldRepeatCapacity) {
    return "hold_repeat_max";
  }
  if (config.hold_repeat_window_ns < 1'000'000'000 ||
      config.hold_repeat_window_ns > kMaxHoldWindowNs) {
    return "hold_repeat_window_ns";
  }
  return nullptr;
}

Supervisor::Supervisor(std::uint64_t tick_period_ns, const SupervisorConfig& config) noexcept
    : config_valid_(validate(config, tick_period_ns) == nullptr),
      // Rounded up: the causes are gone for at least cause_settle_ns, never a tick less.
      settle_ticks_(config_valid_ ? ticks_ceil(config.cause_settle_ns, tick_period_ns) : 0),
      resume_ticks_(config_valid_ ? ticks_ceil(config.resume_settle_ns, tick_period_ns) : 1),
      hold_max_ticks_(config_valid_ ? ticks_ceil(config.hold_max_ns, tick_period_ns) : 1),
      hold_starts_(config.hold_repeat_max,
                   config_valid_ ? ticks_ceil(config.hold_repeat_window_ns, tick_period_ns) : 1) {}

void Supervisor::push(Event e) noexcept {
  e.tick = out_.tick;
  events_.push(e);
}

void Supervisor::enter(State to, Fault cause) noexcept {
  if (out_.state == to) return;
  Event e;
  e.kind = EventKind::kStateChanged;
  e.from = out_.state;
  e.to = to;
  e.fault = cause;
  push(e);
  out_.state = to;
  entered_tick_ = out_.tick;
}

void Supervisor::acknowledge() noexcept {
  Event e;
  e.kind = EventKind::kAcknowledged;
  e.fault = out_.first_fault;
  push(e);
  out_.latched.clear();
  out_.first_fault = Fault::kNone;
}

void Supervisor::refuse(Request r, Refusal why) noexcept {
  Event e;
  e.kind = EventKind::kRequestRefused;
  e.request = r;
  e.reason = why;
  push(e);
}

const SupervisorOutput& Supervisor::step(const SupervisorInputs& in) noexcept {
  ++out_.tick;
  FaultSet conditions = in.conditions;
  if (!config_valid_) conditions.set(Fault::kConfigInvalid);

  // Log every edge of every condition, whatever its class: the log tells the whole story even
  // when the state does not change (a second fault while in FAULT, a warning).
  for (const FaultInfo& info : kFaultTable) {
    const bool now = conditions.test(info.fault);
    if (now == previous_.test(info.fault)) continue;
    Event e;
    e.kind = now ? EventKind::kFaultRaised : EventKind::kFaultCleared;
    e.fault = info.fault;
    push(e);
  }

  const FaultSet transient_all = conditions.of_class(FaultClass::kTransient);
  // A transient that escalated is latched; while it is still present it is a cause like a
  // latching fault (it blocks the ack), and no longer a reason to hold. Nor is a transient of a
  // sensor that damping already does without (the pressure frames' timeout once their content
  // was found corrupt).
  const FaultSet transient =
      transient_all.without(out_.latched).without(coverage(out_.latched).covered);
  const FaultSet latching =
      conditions.of_class(FaultClass::kLatching) | (transient_all & out_.latched);
  const State start = out_.state;
  const bool running = start == State::kDamping || start == State::kDegraded;

  // The transient episode: opened by a transient condition, closed once every condition has been
  // healthy for the resume settle time.
  if (transient.any()) {
    if (!episode_) {
      episode_ = true;
      episode_start_tick_ = out_.tick;
    }
    last_transient_tick_ = out_.tick;
  }
  // What a degraded mode covers is no reason to hold or to stay held.
  const FaultSet uncovered = latching.without(coverage(out_.latched | latching).covered);
  const bool healthy_settled =
      !transient.any() && !uncovered.any() && out_.tick - last_transient_tick_ >= resume_ticks_;
  if (episode_ && healthy_settled) episode_ = false;
  const bool episode_too_long = episode_ && transient.any() &&
                                (start == State::kHold || start == State::kStandby) &&
                                out_.tick - episode_start_tick_ >= hold_max_ticks_;
  // A hold that would start now but is one too many.
  const bool would_hold = running && transient.any() && !uncovered.any() && !in.damping_off;
  const bool too_many_holds = would_hold && hold_starts_.record(out_.tick);

  FaultSet escalated;
  if (episode_too_long || too_many_holds) escalated = transient;
  const FaultSet causes = latching | escalated;
  const Coverage cover = coverage(out_.latched | causes);
  const FaultSet fault_causes = causes.without(cover.covered);
  if (causes.any()) {
    // The first fault is kept from the first tick of the episode; among faults starting together
    // the lowest code (FaultSet::first) is named.
    last_cause_tick_ = out_.tick;
    if (out_.first_fault == Fault::kNone) out_.first_fault = causes.first();
  }
  const FaultSet fresh = causes.without(out_.latched);
  out_.latched |= causes;
  // Where damping goes once it runs: on both sources, or on the one left.
  const State run_state = out_.latched.any() ? State::kDegraded : State::kDamping;
  const bool ready =
      in.sensors_ready || (cover.lost == SensorGroup::kPressures && in.ready_without_pressures);
  // A hold whose transients all just escalated into a degraded latch does not start: damping
  // goes on degraded instead.
  const bool hold_now = would_hold && transient.without(out_.latched).any();

  if (fault_causes.any()) {
    // 1. A fault beats every request.
    last_fault_tick_ = out_.tick;
    if (in.damping_on) refuse(Request::kDampingOn, Refusal::kFaultActive);
    if (in.ack) refuse(Request::kAck, Refusal::kCauseActive);
    const FaultSet fresh_faults = fresh & fault_causes;
    enter(State::kFault, fresh_faults.any() ? fresh_faults.first() : fault_causes.first());
  } else if (start == State::kFault) {
    // 2. Latched, causes gone: only an ack after the settle time leaves FAULT. A cause that a
    // degraded mode covers does not keep it: the ack clears everything, and what is still active
    // latches again in the next tick, as a degraded latch of STANDBY.
    if (in.ack) {
      if (out_.tick - last_fault_tick_ >= settle_ticks_) {
        acknowledge();
        enter(State::kStandby, Fault::kNone);
      } else {
        refuse(Request::kAck, Refusal::kCauseSettling);
      }
    }
    if (in.damping_on) refuse(Request::kDampingOn, Refusal::kInFault);
  } else if (in.damping_off) {
    // 3. Off beats on, and ends a hold.
    if (in.damping_on) refuse(Request::kDampingOn, Refusal::kOffRequested);
    enter(State::kStandby, Fault::kNone);
  } else if (hold_now) {
    // 4. A transient pauses damping; the request stands.
    ++out_.holds;
    out_.hold_cause = transient.first();
    enter(State::kHold, out_.hold_cause);
  } else if (start == State::kHold) {
    if (healthy_settled && ready) enter(run_state, fresh.any() ? fresh.first() : Fault::kNone);
  } else if (in.damping_on && start == State::kStandby) {
    // 5. The start-up condition.
    if (!ready) {
      refuse(Request::kDampingOn, Refusal::kSensorsNotReady);
    } else if (transient.any()) {
      refuse(Request::kDampingOn, Refusal::kTransientActive);
    } else {
      enter(run_state, Fault::kNone);
    }
  } else if (start == State::kDamping && run_state == State::kDegraded) {
    // A sensor group lost while damping: damping goes on without it, the cause named.
    enter(State::kDegraded, fresh.any() ? fresh.first() : out_.latched.first());
  }
  // 6. An ack outside FAULT clears degraded latches whose causes have settled.
  if (in.ack && start != State::kFault && !fault_causes.any() && out_.latched.any()) {
    if (causes.any()) {
      refuse(Request::kAck, Refusal::kCauseActive);
    } else if (out_.tick - last_cause_tick_ < settle_ticks_) {
      refuse(Request::kAck, Refusal::kCauseSettling);
    } else {
      acknowledge();
      if (out_.state == State::kDegraded && start == State::kDegraded) {
        enter(State::kDamping, Fault::kNone);
      }
    }
  }
  if (out_.state != State::kHold) out_.hold_cause = Fault::kNone;
  out_.lost = coverage(out_.latched).lost;

  // Spring-base motion: a dead-man with re-arm on release.
  const bool motion_stop = conditions.of_class(FaultClass::kMotionStop).any();
  const bool runs = out_.state == State::kDamping || out_.state == State::kDegraded;
  armed_ = runs && !motion_stop && (armed_ || !in.jog_requested);

  out_.valve = runs ? ValveAction::kControl : ValveAction::kHold;
  out_.motion_allowed = armed_;
  out_.active = conditions;
  out_.ticks_in_state = out_.tick - entered_tick_;
  previous_ = conditions;
  return out_;
}

}  // namespace boomdamp::safety
