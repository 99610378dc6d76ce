// The damping state machine, after PX4's failsafe framework: pure, fed the watchdog's conditions
// and the operator's requests once per tick, time counted in ticks, actions taken in a fixed order
// of precedence. No I/O, no clock, no allocation, nothing throws.
//
// States (the values are DAEMON_STATE on CAN):
//   STANDBY  valve held (enable 0, spool neutral), everything monitored; damping may be started.
//   DAMPING  the controller drives the valve.
//   HOLD     damping paused by a transient (FaultClass::kTransient: a sensor late or silent for a
//            moment, irregular frames, missed deadlines): valve held exactly as in FAULT, the
//            operator's request for damping still standing. Back to DAMPING by itself, bumpless
//            (the controller engages afresh), once every condition has been healthy for
//            resume_settle_ns. Nothing to acknowledge.
//   FAULT    valve neutral; latched until every latched cause is gone (for cause_settle_ns) AND
//            the operator acknowledges. Then STANDBY: damping needs a new damping_on.
//   DEGRADED damping goes on without one of the two force sources (issue 19): the latched faults
//            all take away the same SensorGroup (fault.hpp) - the strain gauges (the loop uses
//            the force from the pressures) or the pressures (it uses the gauges alone, without
//            the plausibility check: force_implausible is then put down to the pressures too).
//            It behaves as DAMPING in every other respect (transients hold it, jog allowed).
//            Latched like a fault: back to DAMPING only by an ack once the causes have been gone
//            for cause_settle_ns - a sensor that lied is not trusted again by itself. Both groups
//            lost, or any other latching fault with them, is FAULT. In STANDBY such a latch keeps
//            STANDBY (the operator is told) and a damping_on starts DEGRADED.
//
// Precedence, highest first. Requests are one-shot (true in the tick they arrive) and are judged
// against the state at the start of the tick; at most one transition happens per tick.
//   1. A latching condition is active -> FAULT, valve neutral in this very tick, whatever else
//      was asked. damping_on is refused (kFaultActive), ack is refused (kCauseActive).
//      A transient escalates to the same (it is latched like a latching fault, and named): when
//      the transient episode - from the first tick with a transient condition until every
//      condition has been healthy for resume_settle_ns - lasts longer than hold_max_ns, in HOLD
//      or in STANDBY; or when a hold starts and more than hold_repeat_max holds have started
//      within hold_repeat_window_ns (that one does not hold: it latches).
//   2. In FAULT: ack -> STANDBY if the latched causes have been gone for cause_settle_ns, else
//      refused (kCauseSettling). damping_on is refused (kInFault) even together with an ack: the
//      operator acknowledges, sees STANDBY, then starts damping deliberately. damping_off is
//      already satisfied. A transient that is not latched does not block the ack.
//   3. damping_off -> STANDBY (from DAMPING or HOLD). A damping_on in the same tick is refused
//      (kOffRequested): "off" is the safe reading of a contradiction.
//   4. A transient condition in DAMPING -> HOLD in this very tick, the cause in the event.
//      In HOLD: -> DAMPING once the episode is over (healthy for resume_settle_ns, and every
//      sensor message fresh). damping_on in HOLD is already satisfied.
//   5. damping_on in STANDBY -> DAMPING if every sensor message is fresh and no transient is
//      active, else refused (kSensorsNotReady, kTransientActive): the start-up condition. In
//      DAMPING it is already satisfied.
//   6. ack outside FAULT: with degraded latches (their causes gone for cause_settle_ns) it
//      clears them, DEGRADED -> DAMPING; else refused as in FAULT; with nothing latched ignored.
// Independently, spring-base motion (the operator's jog) is allowed only in DAMPING, with no
// motion-stop condition (hmi_heartbeat_lost) active, and after a stop only once the jog control
// has been released: a dead-man's re-arm, so a stale jog held across a link loss or across the
// start of damping cannot move the boom by itself. Warnings (stroke_end) only log.
//
// What the caller does with the output: valve == kHold -> send enable 0 and u 0, and disengage the
// controller (or step it with damping_on = false); kControl -> send the controller's command. Jog
// rate = motion_allowed ? operator's rate : 0. HOLD holds the valve like STANDBY and FAULT.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

#include "boomdamp/safety/event_budget.hpp"
#include "boomdamp/safety/fault.hpp"

namespace boomdamp::safety {

enum class State : std::uint8_t {
  kStandby = 0,
  kDamping = 1,
  kFault = 2,
  kHold = 3,
  kDegraded = 4,
};
enum class ValveAction : std::uint8_t {
  kHold,     // VALVE_ENABLE 0: spool to neutral, the boom held by its counterbalance valves
  kControl,  // the controller's command goes out
};
enum class Request : std::uint8_t { kDampingOn, kDampingOff, kAck };
enum class Refusal : std::uint8_t {
  kNone,
  kFaultActive,      // damping_on while a latching condition is active
  kInFault,          // damping_on in FAULT: acknowledge first
  kSensorsNotReady,  // damping_on before every sensor message is fresh
  kOffRequested,     // damping_on together with damping_off: off wins
  kCauseActive,      // ack while a latched cause is still present
  kCauseSettling,    // ack before the causes have been gone for cause_settle_ns
  kTransientActive,  // damping_on in STANDBY while a transient condition is active
};

const char* state_name(State s) noexcept;      // "standby", "damping", "fault", "hold", "degraded"
const char* request_name(Request r) noexcept;  // "damping_on", "damping_off", "ack"
const char* refusal_name(Refusal r) noexcept;  // "none", "fault_active", ...
// What the operator can do about a refusal, in one sentence ("" for kNone): the HMI and
// boomdampctl show it beside the name.
const char* refusal_sentence(Refusal r) noexcept;

enum class EventKind : std::uint8_t {
  kStateChanged,    // from -> to; fault = the cause when entering FAULT
  kFaultRaised,     // a condition (any class) became active
  kFaultCleared,    // a condition's cause is gone (the latch may remain)
  kAcknowledged,    // the operator's ack cleared the latch
  kRequestRefused,  // request + reason
};

struct Event {
  EventKind kind = EventKind::kStateChanged;
  std::uint64_t tick = 0;
  State from = State::kStandby;
  State to = State::kStandby;
  Fault fault = Fault::kNone;
  Request request = Request::kDampingOn;
  Refusal reason = Refusal::kNone;
};

// Fixed-capacity FIFO of events for logging; the caller drains it every tick. Large enough that
// a tick can never overflow it when drained every tick (every condition raised at once, plus a
// state change, an ack and two refusals); if the caller does not drain it the newest events are
// dropped and counted, never the queue grown.
class EventQueue {
 public:
  static constexpr std::size_t kCapacity = 64;
  static_assert(kCapacity >= kFaultTable.size() + 4);

  bool push(const Event& e) noexcept;  // false (and dropped() + 1) when full
  bool pop(Event& out) noexcept;       // false when empty
  std::size_t size() const noexcept { return size_; }
  bool empty() const noexcept { return size_ == 0; }
  std::uint32_t dropped() const noexcept { return dropped_; }

 private:
  std::array<Event, kCapacity> events_{};
  std::size_t head_ = 0;
  std::size_t size_ = 0;
  std::uint32_t dropped_ = 0;
};

inline constexpr std::uint32_t kHoldRepeatCapacity = 64;

struct SupervisorConfig {
  // An ack is accepted only once every latched cause has been gone for this long, so a loose
  // connector that flickers cannot be acknowledged between two drop-outs. [0, 10 s]
  std::uint64_t cause_settle_ns = 500'000'000;

  // HOLD -> DAMPING once every condition has been healthy for this long: long enough that a
  // connector dropping out every few tens of ms is not re-engaged between two drop-outs (the hold
  // then runs into hold_max_ns and latches), short against the boom's ~1.5 s first period, so that
  // damping is back within a fraction of an oscillation. [2 ms, 5 s]
  std::uint64_t resume_settle_ns = 200'000'000;
  // One transient episode longer than this latches FAULT: a sensor silent for seconds is a broken
  // cable, not a stall. A jitter or overrun budget stays exceeded until its events have aged out
  // of their window (1 s by default), so one burst already holds for about window + settle: 3 s
  // leaves room for a burst of up to ~1.5 s. The valve is held either way; the difference is
  // whether the operator must acknowledge. [10 ms, 60 s], > resume_settle_ns.
  std::uint64_t hold_max_ns = 3'000'000'000;
  // At most hold_repeat_max holds start within any hold_repeat_window_ns: one more latches FAULT
  // instead of holding. A link that drops out every ten seconds is broken, and an operator
  // must hear of it; the stalls of a loaded computer (issue 19: two in 48 s of scripts/demo on a
  // 2-core machine) stay below. [1, 63], [1 s, 1 h]
  std::uint32_t hold_repeat_max = 5;
  std::uint64_t hold_repeat_window_ns = 60'000'000'000;
};

// nullptr if valid, else the name of the offending field (a static string).
const char* validate(const SupervisorConfig& config, std::uint64_t tick_period_ns) noexcept;

struct SupervisorInputs {
  FaultSet conditions;         // Watchdog::update()
  bool sensors_ready = false;  // Watchdog::sensors_ready()
  // CYL_STATE and VALVE_STATUS fresh: enough to damp once the pressures are lost (DEGRADED).
  bool ready_without_pressures = false;
  bool damping_on = false;  // one-shot requests of this tick
  bool damping_off = false;
  bool ack = false;
  bool jog_requested = false;  // the operator's spring-base rate is not zero
};

struct SupervisorOutput {
  State state = State::kStandby;
  ValveAction valve = ValveAction::kHold;
  bool motion_allowed = false;       // spring-base motion (jog) may follow the operator
  Fault first_fault = Fault::kNone;  // first latched since the last ack: DAEMON_FAULT_CODE
  FaultSet latched;                  // latched since the last ack, cause gone or not
  FaultSet active;                   // every active condition of this tick, all classes
  std::uint64_t tick = 0;            // ticks stepped so far
  std::uint64_t ticks_in_state = 0;  // 0 in the tick of a transition
  Fault hold_cause = Fault::kNone;   // in HOLD: the transient that started it; else kNone
  std::uint32_t holds = 0;           // holds started since construction
  // The measurement the loop must do without (DEGRADED, and the STANDBY that would start it):
  // the group of the latched faults when they all share one, else kNone.
  SensorGroup lost = SensorGroup::kNone;
};

class Supervisor {
 public:
  // tick_period_ns: the period step() is called at (2 ms). An invalid config or period puts the
  // supervisor into FAULT with config_invalid for its whole life: it cannot count time, so it
  // must not allow damping.
  explicit Supervisor(std::uint64_t tick_period_ns, const SupervisorConfig& config = {}) noexcept;

  const SupervisorOutput& step(const SupervisorInputs& in) noexcept;

  const SupervisorOutput& output() const noexcept { return out_; }
  State state() const noexcept { return out_.state; }
  EventQueue& events() noexcept { return events_; }
  bool config_valid() const noexcept { return config_valid_; }
  std::uint64_t settle_ticks() const noexcept { return settle_ticks_; }

 private:
  void enter(State to, Fault cause) noexcept;
  void refuse(Request r, Refusal why) noexcept;
  // The ack's event; the latch and the first fault cleared.
  void acknowledge() noexcept;
  void push(Event e) noexcept;

  bool config_valid_;
  std::uint64_t settle_ticks_;
  SupervisorOutput out_;
  std::uint64_t entered_tick_ = 0;
  std::uint64_t last_cause_tick_ = 0;  // last tick with a latching condition active
  std::uint64_t last_fault_tick_ = 0;  // ... one that is a FAULT (not covered by a degraded mode)
  std::uint64_t resume_ticks_ = 1;
  std::uint64_t hold_max_ticks_ = 1;
  // The transient episode: from the first tick with a transient condition until every condition
  // has been healthy for resume_ticks_.
  bool episode_ = false;
  std::uint64_t episode_start_tick_ = 0;
  std::uint64_t last_transient_tick_ = 0;
  EventBudget<kHoldRepeatCapacity> hold_starts_;
  FaultSet previous_;   // conditions of the previous tick, for raised/cleared
  bool armed_ = false;  // jog released since the last motion stop
  EventQueue events_;
};

}  // namespace boomdamp::safety
