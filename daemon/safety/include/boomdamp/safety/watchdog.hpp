// The watchdog: every check on what the daemon receives and computes, turned into a set of active
// fault conditions once per cycle. Pure: no I/O, no clock (time is passed in as CLOCK_MONOTONIC
// ns), no allocation after construction, nothing throws. The supervisor decides what to do about
// the conditions; the watchdog only says which are true now.
//
// One cycle of the RT loop, in this order (the order matters for "safe state in the same tick"):
//   1. for every frame read this cycle: decode() it, then on_cyl_state() / on_cyl_pressures() /
//      on_valve_status() with the decode status, counter, kernel receive time and values. Use the
//      values only if the call returned can::RxEvent::kAccepted.
//      on_hmi_heartbeat() for every heartbeat from the operator panel.
//   2. controller.step(...) with the accepted values.
//   3. faults = update(now_ns, {overrun, ControllerSample::from(out), enable sent last cycle, ...})
//   4. supervisor.step({faults, sensors_ready(), requests...}); write the valve command it allows.
// Because the controller's output is checked in step 3, before anything is written, a NaN from the
// controller never reaches the valve: the supervisor holds in the same tick.
//
// "Detected within one cycle": a condition that becomes true on a frame is reported by the next
// update() even if a later frame of the same cycle already cleared it; a time-based condition
// (timeout, persistence, budget) is reported by the first update() at or after the moment it
// becomes true.
#pragma once

#include <array>
#include <cstdint>
#include <string_view>

#include "boomdamp/can/codec.hpp"
#include "boomdamp/can/rx_monitor.hpp"
#include "boomdamp/control/controller.hpp"
#include "boomdamp/control/params.hpp"
#include "boomdamp/safety/element_power.hpp"
#include "boomdamp/safety/event_budget.hpp"
#include "boomdamp/safety/fault.hpp"

namespace boomdamp::safety {

inline constexpr std::uint64_t kNsPerMs = 1'000'000;

// Capacity of every event budget; a budget's max_events may be at most kBudgetCapacity - 1.
inline constexpr std::size_t kBudgetCapacity = 64;

// Every threshold of the watchdog, with its unit in its name, and why it is what it is. Ranges
// are declared once, in kWatchdogThresholds (below), and enforced by validate();
// the defaults fit the default machine (assets/plants/default.toml, assets/config/boomdampd.toml):
// 500 Hz sensor frames, strain-gauge noise 300 N (1 sigma), pressure noise 20 kPa, a 1.5 m stroke.
struct WatchdogConfig {
  // ---- Cylinder geometry: must match the controller's (with_controller_geometry()). ----
  double stroke_m = 1.5;            // [0.05, 10]
  double area_A_m2 = 0.0201;        // [1e-4, 1], piston side A_A
  double area_B_m2 = 0.0201 / 1.9;  // [1e-5, area_A_m2], rod side A_B = A_A / phi

  // ---- Physical ranges (X_out_of_range). ----
  // Position valid in [-margin, stroke + margin]: the encoder's zero is "fully retracted", so a
  // reading beyond either end by more than its reference error means a lost reference.
  double position_margin_m = 0.01;
  // |rod force| above this is a saturated or broken strain-gauge bridge: the sensor's full scale is
  // 500 kN (the DBC range); a real load that high is beyond the relief valves anyway.
  double force_max_abs_N = 480e3;
  // Any of p0, p_A, p_B above this: the secondary relief valves open at 35 MPa, so more is a
  // sensor fault. (No lower bound: the signals are unsigned on the bus, 0 Pa is a valid reading.)
  double pressure_max_Pa = 40e6;

  // ---- Sample-to-sample steps beyond plausibility (X_noisy), between consecutive frames. ----
  // 2 mm in 2 ms is 1 m/s, six times the fastest the valve can move the piston (0.17 m/s).
  double position_step_max_m = 2e-3;
  // 10 kN: 300 N noise makes steps of ~2.5 kN at most (6 sigma of a difference); the boom's
  // vibration changes the force by < 1 kN per frame and pumping shocks by a few kN.
  // A step counts as noisy only if it also departs by more than the limit from the step before
  // (the signal's own slope): a sensor's spike or jump does, a fast but smooth swing does not. The
  // pumping envelope measured such swings: at the tower pose pumped at twice its first mode the
  // C-cylinder's load reverses through its counterbalance valves, p_B rising 0.25 -> 8.7 MPa in
  // 22 ms, the rod force slewing 17 kN a frame with 3 kN at most between consecutive steps; the
  // step alone called that force_noisy and stopped the damping at a quarter of the envelope. The
  // same rule holds for every signal; for a signal at rest (every test of a step) it is the step.
  double force_step_max_N = 10e3;
  // 8 MPa: 20 kPa noise is far below; a chamber of the cylinder cannot compress that fast.
  double pressure_step_max_Pa = 8e6;

  // ---- Frozen sensors (X_frozen): one value, bit for bit, in this many frames in a row. ----
  // Noise changes force (300 N at 1 N/bit) and pressures (20 kPa at 1 kPa/bit) in every frame, so a
  // value that repeats for 100 frames (0.2 s) comes from a stuck amplifier or a sender replaying
  // its last sample with a live counter. 0 disables a check: do that for a sensor whose noise is
  // below one bit.
  std::uint32_t force_frozen_frames = 100;
  std::uint32_t pressure_frozen_frames = 100;  // p0, p_A, p_B each
  // The incremental encoder legitimately repeats its count whenever the piston is still, so a
  // repeat only counts while we drive the piston: valve enabled and |v_set| above
  // position_frozen_min_speed_m_s. Frames without such a command neither count nor reset (a dip
  // of |v_set| through zero in an oscillation must not restart the count, or a frozen encoder
  // would never be caught during small oscillations). The numbers must leave no doubt: at
  // 5 mm/s for 100 frames (0.2 s) the piston travels 1 mm, 100 encoder steps, and not one was
  // seen. If the piston truly does not move although commanded (no supply pressure, valve stuck)
  // that is a fault of its own kind and reported the same way: damping is not working.
  // validate() requires min_speed * frames * CYL_STATE period >= 10 encoder steps.
  std::uint32_t position_frozen_frames = 100;
  double position_frozen_min_speed_m_s = 5e-3;

  // ---- force_implausible: strain-gauge force F vs the hydraulic force F_h = p_A*A_A - p_B*A_B.
  // They differ by the seals' friction, the gauges' zero error (~0.8 kN), noise and the two
  // messages' sampling skew, so only |F - F_h| > tolerance_N + tolerance_fraction * |F_h| held
  // for longer than the persistence time counts. Evaluated only while both messages are fresh.
  // The friction is what a healthy cylinder puts between the two whenever its piston slides, and
  // a pump maker's seals may have up to 3 % of the maximum force, 18 kN on this 603 kN cylinder
  // (the uncertainty set's high corner): 25 kN leaves the rest for the zero error and the skew.
  // At 10 kN the 18 kN plant raised this on 50 of the 80 points of the pumping envelope, damping
  // off as on, where C carries little load; a broken gauge or transducer (tens of kN, a stuck
  // bridge, a lost pressure) is still far beyond it.
  double force_tolerance_N = 25e3;
  double force_tolerance_fraction = 0.1;
  std::uint64_t force_implausible_persistence_ns = 100 * kNsPerMs;

  // ---- Receive errors (X_bad_checksum, X_bad_counter, X_wrong_length), per message and kind.
  // A single bad frame is bridged: it is not used, and the message's timeout (5 periods) covers the
  // gap. More than rx_errors_max errors of one kind within rx_error_window_ns means the link or
  // the sender is broken. The counter gap that follows a corrupt frame is charged to the corrupt
  // frame only (one cause, one fault).
  std::uint32_t rx_errors_max = 2;
  std::uint64_t rx_error_window_ns = 1000 * kNsPerMs;

  // ---- X_period_jitter: an inter-arrival time (kernel receive timestamps of frames with a
  // valid CRC) off the DBC period by more than period_tolerance_fraction * period is one jitter
  // event; more than jitter_events_max within jitter_window_ns is the fault. One late frame makes
  // two events (late, then the next one early). A gap as long as the timeout is the timeout's
  // (whether or not a cycle saw it), and so is the burst of frames a stalled sender queued
  // behind it: neither counts as jitter (a stall then holds for the resume settle time, not for
  // the jitter window). rx_time_ns must be the kernel's receive stamp, not the loop's time: the
  // loop reads frames only once per tick.
  double period_tolerance_fraction = 0.5;
  std::uint32_t jitter_events_max = 20;
  std::uint64_t jitter_window_ns = 1000 * kNsPerMs;

  // ---- valve_not_responding: VALVE_STATUS (fresh) says neutral while we send enable, or active
  // while we do not, for longer than this. Covers the valve's reaction plus its 10 ms status
  // period. (A silent valve is valve_status_timeout, not reported twice.)
  std::uint64_t valve_response_grace_ns = 100 * kNsPerMs;

  // ---- loop_overrun: more than overrun_max overruns within overrun_window_cycles cycles.
  std::uint32_t overrun_max = 5;
  std::uint32_t overrun_window_cycles = 500;

  // ---- loop_oscillation (issue 16): the valve loop itself oscillating - a d too low for the
  // valve, a slow spool, soft oil - at the spool or oil-column frequency (8-20 Hz), above the
  // boom's modes that the law damps (0.4-3 Hz; the 7.5 Hz third mode barely moves it). Watched on
  // the law's velocity set-value v_set = -(F - P - c(y0 - y))/d, where an oscillation of the loop
  // shows as one of the force: a swing of at least oscillation_velocity_swing_m_s from one extreme
  // to the next is a reversal; more than oscillation_reversals_max reversals within
  // oscillation_window_ns (12 in 1 s: 6 Hz, held for a second) while the valve is driven is the
  // fault. Not on the valve command: at rest the dead-band compensation flips it between the two
  // edges of the dead band (-0.03 / +0.04) on every sign change of a v_set of +-0.2 mm/s, 40 times
  // a second with a noisy force, while no oil moves (a false loop_oscillation in the lockstep at
  // lead 18 ms, force filter 40 Hz). 5 mm/s is 6 kN of force swing at d = 1.2e6 against the force
  // sensor's 300 N of noise. Measured in the lockstep on the default plant, damping on: at most 7
  // reversals in any second in every scenario of assets/scenarios (pumping-resonant and pump-start
  // the most); the 8 Hz spool with c = 6e6, d = 3e5 oscillates at 8.3 Hz, 17 a second.
  // tests/safety/watchdog_test.cpp, OscillationMonitor, has the synthetic cases.
  double oscillation_velocity_swing_m_s = 0.005;
  std::uint32_t oscillation_reversals_max = 12;
  std::uint64_t oscillation_window_ns = 1000 * kNsPerMs;
  // A reversal counts only while the element is not shown to absorb (element_power.hpp): the
  // boom's third mode (6.9-7.5 Hz) rung by the pump's strokes reverses v_set as often as the loop
  // oscillating would, but the element takes its energy, where an oscillating loop gives it. The
  // power F.v is taken above oscillation_highpass_hz (between the damped 3 Hz mode and the spool),
  // averaged over oscillation_power_time_ns; the element absorbs when mean(F.v) / mean(|F.v|) is
  // below oscillation_absorbing_ratio with more than oscillation_power_min_W moving. Measured in
  // the lockstep: -0.96 to -0.98 for the forced third mode at the 45 deg pose's pumping
  // resonance, +0.5 to +0.95 for the 8 Hz spool with d = 3e5; -0.5 sits between with margin both
  // ways. The force noise (300 N) and the encoder's 10 um steps move about 1 W.
  double oscillation_highpass_hz = 4.5;
  std::uint64_t oscillation_power_time_ns = 500 * kNsPerMs;
  double oscillation_absorbing_ratio = -0.5;
  double oscillation_power_min_W = 2.0;

  // ---- hmi_heartbeat_lost: while the operator jogs, a heartbeat at most this old is required.
  // The heartbeat is fresh while its age is below the timeout: at exactly 200 ms motion stops.
  // 200 ms is the requirement, so the range ends there.
  std::uint64_t hmi_heartbeat_timeout_ns = 200 * kNsPerMs;

  // ---- stroke_end: piston within this of either end while the valve is driven; less than half
  // the stroke.
  double stroke_end_margin_m = 0.02;
};

// One threshold of WatchdogConfig, declared once: its key in the daemon config's [watchdog] table
// (a time is written in ms there and kept in ns), the range validate() enforces, its unit and
// why. The config loader, validate(), the config error (which names the range and the reason)
// and `boomdampd --watchdog-thresholds` (the table for the docs) all read kWatchdogThresholds.
// The cylinder's geometry is not among them: it is the controller's (with_controller_geometry()).
struct WatchdogThreshold {
  enum class Kind : std::uint8_t { kReal, kCount, kTimeMs };
  const char* key;    // the config key
  const char* field;  // the WatchdogConfig field (what validate() names)
  Kind kind;
  double WatchdogConfig::*real;
  std::uint32_t WatchdogConfig::*count;
  std::uint64_t WatchdogConfig::*time_ns;
  double min, max;   // in the key's unit (ms for a time)
  bool zero_is_off;  // a count of 0 switches the check off; else min..max
  const char* unit;
  const char* why;  // the range's reason, one line
  // The value in the key's unit, and set from it.
  double get(const WatchdogConfig& c) const noexcept;
  void set(WatchdogConfig& c, double value) const noexcept;
  bool in_range(double value) const noexcept;
};
extern const std::array<WatchdogThreshold, 30> kWatchdogThresholds;
// By config key or field name; nullptr if none.
const WatchdogThreshold* find_watchdog_threshold(std::string_view key_or_field) noexcept;

// nullptr if valid, else the name of the first field that is out of its range (a static string).
const char* validate(const WatchdogConfig& config) noexcept;

// The controller's nominal cylinder (stroke, A_A, A_B = A_A / phi) copied into `config`, so the
// watchdog and the control law cannot disagree about the machine.
WatchdogConfig with_controller_geometry(WatchdogConfig config,
                                        const control::ControllerParams& params) noexcept;

// What the watchdog checks of one controller step.
struct ControllerSample {
  double v_set_m_s = 0;            // piston velocity set-value
  double valve_command = 0;        // u
  bool output_non_finite = false;  // the controller replaced a NaN/inf output (and held)
  bool input_non_finite = false;   // the controller was given a NaN/inf measurement

  static ControllerSample from(const control::Output& out) noexcept;
};

// Everything of one cycle that is not a frame.
struct CycleInputs {
  bool loop_overrun = false;  // the deadline before this cycle was missed
  ControllerSample controller;
  bool valve_enable_sent = false;       // VALVE_ENABLE of the VALVE_CMD sent in the previous cycle
  bool jog_requested = false;           // the operator's spring-base rate is not zero
  bool controller_params_valid = true;  // control::validate(params) was empty at the last swap
};

// The supervised messages, for the per-message accessors.
enum class Message : std::uint8_t { kCylState, kCylPressures, kValveStatus, kPumpState, kBoomPose };

class Watchdog {
 public:
  // start_ns arms the receive timeouts: a message that never arrives times out its DBC timeout
  // after it. An invalid config (validate() != nullptr) is replaced by the defaults, so the
  // machine stays supervised, and config_invalid is reported for as long as this watchdog lives.
  Watchdog(const WatchdogConfig& config, std::uint64_t start_ns) noexcept;

  // One call per received frame of that id, in arrival order, before update(). `values` are read
  // only for an accepted frame. Returns the receive monitor's verdict.
  can::RxEvent on_cyl_state(can::DecodeStatus status, std::uint8_t counter,
                            std::uint64_t rx_time_ns, const can::CylState& values) noexcept;
  can::RxEvent on_cyl_pressures(can::DecodeStatus status, std::uint8_t counter,
                                std::uint64_t rx_time_ns, const can::CylPressures& values) noexcept;
  can::RxEvent on_valve_status(can::DecodeStatus status, std::uint8_t counter,
                               std::uint64_t rx_time_ns, const can::ValveStatus& values) noexcept;
  // The schedule's inputs (issue 18): supervised like the others (CRC, counter, length, period,
  // timeout once first heard), but each of their conditions is a warning. The values are the
  // caller's to keep; pump_fresh()/pose_fresh() say whether they may be used.
  can::RxEvent on_pump_state(can::DecodeStatus status, std::uint8_t counter,
                             std::uint64_t rx_time_ns) noexcept;
  can::RxEvent on_boom_pose(can::DecodeStatus status, std::uint8_t counter,
                            std::uint64_t rx_time_ns) noexcept;
  void on_hmi_heartbeat(std::uint64_t rx_time_ns) noexcept;

  // Once per cycle: the conditions active now (all classes; the supervisor sorts them).
  const FaultSet& update(std::uint64_t now_ns, const CycleInputs& in) noexcept;

  const FaultSet& active() const noexcept { return active_; }
  // At the last update(): every supervised message fresh (received and not timed out). The
  // supervisor refuses to start damping without it.
  bool sensors_ready() const noexcept { return sensors_ready_; }
  // ... all but CYL_PRESSURES: enough for damping once the pressures are lost (DEGRADED).
  bool ready_without_pressures() const noexcept { return ready_without_pressures_; }
  // At the last update(): PUMP_STATE / BOOM_POSE accepted within their timeout and none of their
  // conditions active (an error budget exceeded means its values are not to be trusted either).
  bool pump_fresh() const noexcept { return pump_fresh_; }
  bool pose_fresh() const noexcept { return pose_fresh_; }
  // At the last update(): a heartbeat younger than hmi_heartbeat_timeout_ns.
  bool hmi_heartbeat_fresh() const noexcept { return hmi_fresh_; }

  // Telemetry: how often each condition became active (rising edges) since construction.
  std::uint32_t episodes(Fault f) const noexcept { return episodes_[fault_code(f)]; }
  const can::RxCounts& rx_counts(Message m) const noexcept;
  std::uint64_t cycles() const noexcept { return cycle_; }
  std::uint32_t overruns() const noexcept { return overruns_; }  // lifetime total

  // The config in use (the defaults if the given one was invalid).
  const WatchdogConfig& config() const noexcept { return cfg_; }
  bool config_valid() const noexcept { return config_valid_; }

 private:
  // Receive supervision of one message: the monitor plus the error and jitter budgets.
  struct Rx {
    Rx(const can::MessageDesc& desc, const WatchdogConfig& cfg, std::uint64_t start_ns,
       Fault first_code) noexcept;
    can::RxMonitor monitor;
    EventBudget<kBudgetCapacity> bad_checksum, bad_counter, wrong_length, jitter;
    std::uint64_t period_ns;
    std::uint64_t jitter_tolerance_ns;
    bool have_last_rx = false;
    std::uint64_t last_rx_ns = 0;
    bool non_finite = false;  // the last accepted frame carried a NaN/inf
    // The last frame was corrupt (CRC or length): the sender's counter moved on under it, so the
    // next good frame's counter gap is that frame's, not a lost one.
    bool gap_explained = false;
    // After a gap at least as long as the timeout: the frames that may have queued behind it,
    // whose early arrival is the same gap again, not irregular timing (one cause, one fault).
    std::uint64_t catch_up_frames = 0;
    Fault timeout_fault, bad_checksum_fault, bad_counter_fault, wrong_length_fault, jitter_fault;
  };

  struct SignalLimits {
    double lo, hi;  // valid range
    double step_max;
    std::uint32_t frozen_frames;  // 0 = off
    Fault out_of_range_fault, frozen_fault, noisy_fault;
  };

  // Per-signal history for the range, step and freeze checks.
  struct Signal {
    double last = 0;
    std::uint64_t last_bits = 0;
    bool have_last = false;  // a previous accepted value exists (for the freeze count)
    bool step_ref = false;   // ... and it came from the frame right before (for the step check)
    // The step into `last` from the frame right before it (slope_ref: there was one): what the
    // signal's own motion predicts for the next step.
    double last_step = 0;
    bool slope_ref = false;
    std::uint32_t same_frames = 0;  // frames carrying last_bits
    bool out_of_range = false, frozen = false, noisy = false;
  };

  static SignalLimits limits(double lo, double hi, double step_max, std::uint32_t frozen_frames,
                             Fault out_of_range) noexcept;
  can::RxEvent on_frame(Rx& rx, can::DecodeStatus status, std::uint8_t counter,
                        std::uint64_t rx_time_ns) noexcept;
  // The frame is not accepted, or arrived after a timeout: the previous value is no longer the
  // immediate predecessor of the next one, so its step must not be judged.
  static void break_step(Signal& s) noexcept {
    s.step_ref = false;
    s.slope_ref = false;
  }
  void check_signal(Signal& s, const SignalLimits& lim, double value, bool count_repeat) noexcept;
  void report_signal(FaultSet& f, const Signal& s, const SignalLimits& lim) const noexcept;
  // Persistence timer: true once `condition` has held at every update for longer than `limit_ns`.
  static bool persists(bool condition, bool& running, std::uint64_t& since_ns, std::uint64_t now_ns,
                       std::uint64_t limit_ns) noexcept;

  WatchdogConfig cfg_;
  bool config_valid_;

  Rx cyl_state_, cyl_pressures_, valve_status_;
  Rx pump_state_, boom_pose_;
  bool pump_fresh_ = false, pose_fresh_ = false;

  SignalLimits position_lim_, force_lim_, supply_lim_, pressure_A_lim_, pressure_B_lim_;
  Signal position_, force_, supply_, pressure_A_, pressure_B_;

  // Valve status as last accepted.
  bool have_valve_status_ = false;
  std::uint8_t valve_state_ = 0;
  bool valve_reports_fault_ = false;

  // Commanded motion in effect while the next position frames are sampled (for position_frozen).
  bool motion_commanded_ = false;

  bool implausible_running_ = false;
  std::uint64_t implausible_since_ns_ = 0;
  bool not_responding_running_ = false;
  std::uint64_t not_responding_since_ns_ = 0;

  bool have_heartbeat_ = false;
  std::uint64_t last_heartbeat_ns_ = 0;
  bool hmi_fresh_ = false;

  // The valve command's reversals (loop_oscillation): direction of the last swing (+1 up, -1
  // down, 0 none yet) and the extreme reached since.
  EventBudget<kBudgetCapacity> reversal_budget_;
  int swing_direction_ = 0;
  double swing_extreme_m_s_ = 0;
  bool swing_tracked_ = false;
  ElementPower element_power_;

  EventBudget<kBudgetCapacity> overrun_budget_;
  std::uint32_t overruns_ = 0;
  std::uint64_t cycle_ = 0;

  FaultSet pending_;  // raised by frames since the last update()
  FaultSet active_;
  bool sensors_ready_ = false;
  bool ready_without_pressures_ = false;
  std::array<std::uint32_t, 256> episodes_{};
};

}  // namespace boomdamp::safety
