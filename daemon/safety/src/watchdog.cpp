#include "boomdamp/safety/watchdog.hpp"

#include <bit>
#include <cmath>
#include <limits>
#include <tuple>

namespace boomdamp::safety {

namespace {

constexpr std::uint64_t kNsPerS = 1000 * kNsPerMs;

// NaN fails every comparison, so written this way a NaN parameter is out of range.
constexpr bool in_range(double v, double lo, double hi) { return v >= lo && v <= hi; }
constexpr bool in_range(std::uint64_t v, std::uint64_t lo, std::uint64_t hi) {
  return v >= lo && v <= hi;
}
constexpr bool frames_ok(std::uint32_t frames) {
  return frames == 0 || (frames >= 10 && frames <= 100'000);
}

// Nanoseconds from `from` to `to`, 0 if `to` lies before it: a clock hiccup must not fake an age
// through unsigned wrap-around.
constexpr std::uint64_t age_ns(std::uint64_t from, std::uint64_t to) {
  return to > from ? to - from : 0;
}

// Pressures are unsigned on the bus: 0 Pa is a valid reading and there is nothing below it.
constexpr double kNoLowerBound = -std::numeric_limits<double>::infinity();

constexpr Fault offset(Fault base, std::uint8_t k) {
  return static_cast<Fault>(fault_code(base) + k);
}

// The watchdog derives a message's or a signal's codes from its first one.
static_assert(offset(Fault::kCylStateTimeout, 4) == Fault::kCylStatePeriodJitter);
static_assert(offset(Fault::kCylPressuresTimeout, 4) == Fault::kCylPressuresPeriodJitter);
static_assert(offset(Fault::kValveStatusTimeout, 4) == Fault::kValveStatusPeriodJitter);
static_assert(offset(Fault::kPumpStateTimeout, 4) == Fault::kPumpStatePeriodJitter);
static_assert(offset(Fault::kBoomPoseTimeout, 4) == Fault::kBoomPosePeriodJitter);
static_assert(offset(Fault::kCylStateTimeout, 1) == Fault::kCylStateBadChecksum &&
              offset(Fault::kCylStateTimeout, 2) == Fault::kCylStateBadCounter &&
              offset(Fault::kCylStateTimeout, 3) == Fault::kCylStateWrongLength);
static_assert(offset(Fault::kPositionOutOfRange, 1) == Fault::kPositionFrozen &&
              offset(Fault::kPositionOutOfRange, 2) == Fault::kPositionNoisy);
static_assert(offset(Fault::kForceOutOfRange, 1) == Fault::kForceFrozen &&
              offset(Fault::kForceOutOfRange, 2) == Fault::kForceNoisy);
static_assert(offset(Fault::kSupplyPressureOutOfRange, 2) == Fault::kSupplyPressureNoisy);
static_assert(offset(Fault::kPressureAOutOfRange, 2) == Fault::kPressureANoisy);
static_assert(offset(Fault::kPressureBOutOfRange, 2) == Fault::kPressureBNoisy);

// Decoded values are always finite (integers times a factor), but the same watchdog also runs in
// the lockstep simulator and behind any other source of values, so it does not rely on the codec.
bool finite(double v) { return std::isfinite(v); }

}  // namespace

namespace {
using W = WatchdogConfig;
using K = WatchdogThreshold::Kind;
constexpr WatchdogThreshold real(const char* key, double W::*f, double lo, double hi,
                                 const char* unit, const char* why) noexcept {
  return {key, key, K::kReal, f, nullptr, nullptr, lo, hi, false, unit, why};
}
constexpr WatchdogThreshold count(const char* key, std::uint32_t W::*f, double lo, double hi,
                                  bool zero_is_off, const char* why) noexcept {
  return {key, key, K::kCount, nullptr, f, nullptr, lo, hi, zero_is_off, "", why};
}
constexpr WatchdogThreshold time(const char* key, const char* field, std::uint64_t W::*f,
                                 double lo_ms, double hi_ms, const char* why) noexcept {
  return {key, field, K::kTimeMs, nullptr, nullptr, f, lo_ms, hi_ms, false, "ms", why};
}
constexpr double kBudgetMax = kBudgetCapacity - 1;
}  // namespace

// The reasons in full are the comments on WatchdogConfig's fields; these are their one line.
const std::array<WatchdogThreshold, 30> kWatchdogThresholds = {{
    real("position_margin_m", &W::position_margin_m, 0, 0.5, "m",
         "beyond either end by more than this: the encoder lost its reference"),
    real("force_max_abs_N", &W::force_max_abs_N, 1e3, 5e5, "N",
         "the gauges' full scale is 500 kN (the DBC's range)"),
    real("pressure_max_Pa", &W::pressure_max_Pa, 1e6, 6e7, "Pa",
         "the relief valves open at 35 MPa: more is a sensor fault"),
    real("position_step_max_m", &W::position_step_max_m, 1e-4, 0.1, "m",
         "per frame; 2 mm in 2 ms is six times the fastest the valve moves the piston"),
    real("force_step_max_N", &W::force_step_max_N, 100, 1e6, "N",
         "per frame; above the gauges' noise (300 N) and the boom's own steps"),
    real("pressure_step_max_Pa", &W::pressure_step_max_Pa, 1e4, 6e7, "Pa",
         "per frame; a chamber cannot compress faster"),
    count("force_frozen_frames", &W::force_frozen_frames, 10, 100'000, true,
          "one value bit for bit this many frames is a stuck amplifier; 0 = off"),
    count("pressure_frozen_frames", &W::pressure_frozen_frames, 10, 100'000, true,
          "as the force, for p0, p_A, p_B each; 0 = off"),
    count("position_frozen_frames", &W::position_frozen_frames, 10, 100'000, true,
          "no encoder step in this many frames while driven; 0 = off"),
    real("position_frozen_min_speed_m_s", &W::position_frozen_min_speed_m_s, 1e-4, 1, "m/s",
         "driven at least this fast, and the frames at it must cover 10 encoder steps"),
    real("force_tolerance_N", &W::force_tolerance_N, 0, 1e6, "N",
         "gauges vs p_A*A_A - p_B*A_B: seal friction (to 3 % of the maximum force), zero error, "
         "noise and skew fit in it"),
    real("force_tolerance_fraction", &W::force_tolerance_fraction, 0, 1, "",
         "and this fraction of the hydraulic force on top"),
    time("force_implausible_persistence_ms", "force_implausible_persistence_ns",
         &W::force_implausible_persistence_ns, 0, 10'000,
         "the disagreement must last this long to count"),
    count("rx_errors_max", &W::rx_errors_max, 0, kBudgetMax, false,
          "bad frames of one kind bridged per window (an event budget holds 63)"),
    time("rx_error_window_ms", "rx_error_window_ns", &W::rx_error_window_ns, 1, 60'000,
         "the window of rx_errors_max"),
    real("period_tolerance_fraction", &W::period_tolerance_fraction, 0.05, 5, "",
         "an arrival off the DBC period by more than this fraction is one jitter event"),
    count("jitter_events_max", &W::jitter_events_max, 0, kBudgetMax, false,
          "jitter events per window (an event budget holds 63)"),
    time("jitter_window_ms", "jitter_window_ns", &W::jitter_window_ns, 1, 60'000,
         "the window of jitter_events_max"),
    time("valve_response_grace_ms", "valve_response_grace_ns", &W::valve_response_grace_ns, 10,
         5'000, "the valve's reaction plus its 10 ms status period"),
    count("overrun_max", &W::overrun_max, 0, kBudgetMax, false,
          "missed deadlines per window (an event budget holds 63)"),
    count("overrun_window_cycles", &W::overrun_window_cycles, 1, 1'000'000, false,
          "the window of overrun_max, in loop cycles"),
    real("oscillation_velocity_swing_m_s", &W::oscillation_velocity_swing_m_s, 1e-4, 1, "m/s",
         "a v_set swing this large is one reversal of the valve loop"),
    count("oscillation_reversals_max", &W::oscillation_reversals_max, 2, kBudgetMax, false,
          "reversals per window while driven: 12 in 1 s is 6 Hz, above the boom's modes"),
    time("oscillation_window_ms", "oscillation_window_ns", &W::oscillation_window_ns, 100, 10'000,
         "the window of oscillation_reversals_max"),
    real("oscillation_highpass_hz", &W::oscillation_highpass_hz, 1, 50, "Hz",
         "the element's power is judged above the modes the law damps (0.8, 3 Hz)"),
    time("oscillation_power_time_ms", "oscillation_power_time_ns", &W::oscillation_power_time_ns,
         50, 5'000, "the element's power averaged over about a few of its periods"),
    real("oscillation_absorbing_ratio", &W::oscillation_absorbing_ratio, -1, 0, "",
         "a reversal is the boom's while the element takes at least this share (-1: all)"),
    real("oscillation_power_min_W", &W::oscillation_power_min_W, 0, 1e5, "W",
         "below this much power moving the ratio is noise and every reversal counts"),
    time("hmi_heartbeat_timeout_ms", "hmi_heartbeat_timeout_ns", &W::hmi_heartbeat_timeout_ns, 20,
         200, "a jog needs a heartbeat this fresh: 200 ms is the requirement"),
    real("stroke_end_margin_m", &W::stroke_end_margin_m, 0, 0.5, "m",
         "the piston this near either end while driven stops, and under half the stroke"),
}};

double WatchdogThreshold::get(const WatchdogConfig& c) const noexcept {
  switch (kind) {
    case Kind::kReal:
      return c.*real;
    case Kind::kCount:
      return c.*count;
    case Kind::kTimeMs:
      return static_cast<double>(c.*time_ns) / kNsPerMs;
  }
  return 0;
}

void WatchdogThreshold::set(WatchdogConfig& c, double value) const noexcept {
  switch (kind) {
    case Kind::kReal:
      c.*real = value;
      break;
    case Kind::kCount:
      c.*count = static_cast<std::uint32_t>(value);
      break;
    case Kind::kTimeMs:
      c.*time_ns = static_cast<std::uint64_t>(std::llround(value * kNsPerMs));
  }
}

bool WatchdogThreshold::in_range(double v) const noexcept {
  if (kind == Kind::kCount && zero_is_off && v == 0) return true;
  return v >= min && v <= max;  // NaN fails both
}

const WatchdogThreshold* find_watchdog_threshold(std::string_view name) noexcept {
  for (const WatchdogThreshold& t : kWatchdogThresholds) {
    if (name == t.key || name == t.field) return &t;
  }
  return nullptr;
}

const char* validate(const WatchdogConfig& c) noexcept {
  if (!in_range(c.stroke_m, 0.05, 10)) return "stroke_m";
  if (!in_range(c.area_A_m2, 1e-4, 1)) return "area_A_m2";
  if (!in_range(c.area_B_m2, 1e-5, c.area_A_m2)) return "area_B_m2";
  for (const WatchdogThreshold& t : kWatchdogThresholds) {
    if (!t.in_range(t.get(c))) return t.field;
  }
  if (c.position_frozen_frames != 0) {
    // The piston must have travelled at least 10 encoder steps before "no step seen" means
    // anything; fewer and quantisation alone could explain a still reading.
    const auto& position_field = std::get<0>(can::MessageTraits<can::CylState>::kFields);
    const can::SignalDesc& pos = can::kCylStateSignals[position_field.signal_index];
    const double travel_m = c.position_frozen_min_speed_m_s * c.position_frozen_frames *
                            (can::kCylStateDesc.period_ms * 1e-3);
    if (travel_m < 10 * pos.factor) return "position_frozen_min_speed_m_s";
  }
  if (!(c.stroke_end_margin_m < 0.5 * c.stroke_m)) return "stroke_end_margin_m";
  return nullptr;
}

WatchdogConfig with_controller_geometry(WatchdogConfig config,
                                        const control::ControllerParams& params) noexcept {
  config.stroke_m = params.stroke_m;
  config.area_A_m2 = params.piston_area_m2;
  config.area_B_m2 = params.piston_area_m2 / params.area_ratio;
  return config;
}

ControllerSample ControllerSample::from(const control::Output& out) noexcept {
  return ControllerSample{
      .v_set_m_s = out.v_set_m_s,
      .valve_command = out.valve_command,
      .output_non_finite = (out.events & control::kEventNonFiniteOutput) != 0,
      .input_non_finite = (out.events & control::kEventNonFiniteInput) != 0,
  };
}

Watchdog::Rx::Rx(const can::MessageDesc& desc, const WatchdogConfig& cfg, std::uint64_t start_ns,
                 Fault first_code) noexcept
    : monitor(desc, start_ns),
      bad_checksum(cfg.rx_errors_max, cfg.rx_error_window_ns),
      bad_counter(cfg.rx_errors_max, cfg.rx_error_window_ns),
      wrong_length(cfg.rx_errors_max, cfg.rx_error_window_ns),
      jitter(cfg.jitter_events_max, cfg.jitter_window_ns),
      period_ns(std::uint64_t{desc.period_ms} * kNsPerMs),
      jitter_tolerance_ns(static_cast<std::uint64_t>(cfg.period_tolerance_fraction *
                                                     static_cast<double>(desc.period_ms) * 1e6)),
      timeout_fault(first_code),
      bad_checksum_fault(offset(first_code, 1)),
      bad_counter_fault(offset(first_code, 2)),
      wrong_length_fault(offset(first_code, 3)),
      jitter_fault(offset(first_code, 4)) {}

Watchdog::SignalLimits Watchdog::limits(double lo, double hi, double step_max,
                                        std::uint32_t frozen_frames, Fault out_of_range) noexcept {
  // Every signal's codes are out_of_range, frozen, noisy in a row (checked at the top).
  const Fault frozen = offset(out_of_range, 1), noisy = offset(out_of_range, 2);
  return {lo, hi, step_max, frozen_frames, out_of_range, frozen, noisy};
}

Watchdog::Watchdog(const WatchdogConfig& config, std::uint64_t start_ns) noexcept
    : cfg_(validate(config) == nullptr ? config : WatchdogConfig{}),
      config_valid_(validate(config) == nullptr),
      cyl_state_(can::kCylStateDesc, cfg_, start_ns, Fault::kCylStateTimeout),
      cyl_pressures_(can::kCylPressuresDesc, cfg_, start_ns, Fault::kCylPressuresTimeout),
      valve_status_(can::kValveStatusDesc, cfg_, start_ns, Fault::kValveStatusTimeout),
      pump_state_(can::kPumpStateDesc, cfg_, start_ns, Fault::kPumpStateTimeout),
      boom_pose_(can::kBoomPoseDesc, cfg_, start_ns, Fault::kBoomPoseTimeout),
      position_lim_(limits(-cfg_.position_margin_m, cfg_.stroke_m + cfg_.position_margin_m,
                           cfg_.position_step_max_m, cfg_.position_frozen_frames,
                           Fault::kPositionOutOfRange)),
      force_lim_(limits(-cfg_.force_max_abs_N, cfg_.force_max_abs_N, cfg_.force_step_max_N,
                        cfg_.force_frozen_frames, Fault::kForceOutOfRange)),
      supply_lim_(limits(kNoLowerBound, cfg_.pressure_max_Pa, cfg_.pressure_step_max_Pa,
                         cfg_.pressure_frozen_frames, Fault::kSupplyPressureOutOfRange)),
      pressure_A_lim_(limits(kNoLowerBound, cfg_.pressure_max_Pa, cfg_.pressure_step_max_Pa,
                             cfg_.pressure_frozen_frames, Fault::kPressureAOutOfRange)),
      pressure_B_lim_(limits(kNoLowerBound, cfg_.pressure_max_Pa, cfg_.pressure_step_max_Pa,
                             cfg_.pressure_frozen_frames, Fault::kPressureBOutOfRange)),
      reversal_budget_(cfg_.oscillation_reversals_max, cfg_.oscillation_window_ns),
      overrun_budget_(cfg_.overrun_max, cfg_.overrun_window_cycles) {
  element_power_.configure(cfg_.oscillation_highpass_hz,
                           static_cast<double>(can::kCylStateDesc.period_ms) * 1e-3,
                           static_cast<double>(cfg_.oscillation_power_time_ns) * 1e-9);
}

const can::RxCounts& Watchdog::rx_counts(Message m) const noexcept {
  switch (m) {
    case Message::kCylState:
      return cyl_state_.monitor.counts();
    case Message::kCylPressures:
      return cyl_pressures_.monitor.counts();
    case Message::kPumpState:
      return pump_state_.monitor.counts();
    case Message::kBoomPose:
      return boom_pose_.monitor.counts();
    case Message::kValveStatus:
      break;
  }
  return valve_status_.monitor.counts();
}

can::RxEvent Watchdog::on_frame(Rx& rx, can::DecodeStatus status, std::uint8_t counter,
                                std::uint64_t rx_time_ns) noexcept {
  const can::RxEvent event = rx.monitor.on_frame(status, counter, rx_time_ns);
  switch (event) {
    case can::RxEvent::kWrongId:  // not ours: the dispatcher routed it here by mistake
      return event;
    case can::RxEvent::kAccepted:
      rx.gap_explained = false;
      break;
    case can::RxEvent::kBadChecksum:
      rx.gap_explained = true;
      if (rx.bad_checksum.record(rx_time_ns)) pending_.set(rx.bad_checksum_fault);
      break;
    case can::RxEvent::kCounterError:
      if (!rx.gap_explained && rx.bad_counter.record(rx_time_ns)) {
        pending_.set(rx.bad_counter_fault);
      }
      rx.gap_explained = false;
      break;
    case can::RxEvent::kWrongLength:
      rx.gap_explained = true;
      if (rx.wrong_length.record(rx_time_ns)) pending_.set(rx.wrong_length_fault);
      break;
  }
  // Arrival times of frames with a valid CRC only: a corrupted frame's arrival says nothing about
  // the sender's timing, and a frame with a counter error still arrived when it arrived.
  if (status == can::DecodeStatus::kOk) {
    if (rx.have_last_rx) {
      // Signed, so that a frame stamped before its predecessor is a (large) deviation too.
      const auto interval_ns = static_cast<std::int64_t>(rx_time_ns - rx.last_rx_ns);
      const std::int64_t deviation_ns = interval_ns - static_cast<std::int64_t>(rx.period_ns);
      const std::uint64_t magnitude_ns = deviation_ns < 0
                                             ? static_cast<std::uint64_t>(-deviation_ns)
                                             : static_cast<std::uint64_t>(deviation_ns);
      if (interval_ns >= static_cast<std::int64_t>(rx.monitor.timeout_ns())) {
        // The timeout's gap; up to interval / period frames may follow it back to back.
        rx.catch_up_frames = static_cast<std::uint64_t>(interval_ns) / rx.period_ns;
      } else if (rx.catch_up_frames > 0 && deviation_ns < 0) {
        --rx.catch_up_frames;
      } else {
        rx.catch_up_frames = 0;
        if (magnitude_ns > rx.jitter_tolerance_ns && rx.jitter.record(rx_time_ns)) {
          pending_.set(rx.jitter_fault);
        }
      }
    }
    rx.have_last_rx = true;
    rx.last_rx_ns = rx_time_ns;
  }
  return event;
}

void Watchdog::check_signal(Signal& s, const SignalLimits& lim, double value,
                            bool count_repeat) noexcept {
  s.out_of_range = !in_range(value, lim.lo, lim.hi);
  // A step beyond plausibility that the previous step does not explain (watchdog.hpp, at
  // force_step_max_N): after a gap only the step itself is known.
  const double step = value - s.last;
  const double departure = s.slope_ref ? step - s.last_step : step;
  s.noisy = s.step_ref && std::abs(step) > lim.step_max && std::abs(departure) > lim.step_max;
  s.slope_ref = s.step_ref;
  s.last_step = s.step_ref ? step : 0.0;
  // Bit for bit: "the same value" must not depend on rounding, and it is what a replaying sender
  // produces.
  const auto bits = std::bit_cast<std::uint64_t>(value);
  if (s.have_last && bits == s.last_bits) {
    if (count_repeat && s.same_frames < std::numeric_limits<std::uint32_t>::max()) ++s.same_frames;
  } else {
    s.same_frames = 1;
  }
  s.frozen = lim.frozen_frames != 0 && s.same_frames >= lim.frozen_frames;
  s.last = value;
  s.last_bits = bits;
  s.have_last = true;
  s.step_ref = true;
  // Latch into this cycle's report: a later frame of the same cycle may clear the flags again.
  if (s.out_of_range) pending_.set(lim.out_of_range_fault);
  if (s.noisy) pending_.set(lim.noisy_fault);
  if (s.frozen) pending_.set(lim.frozen_fault);
}

void Watchdog::report_signal(FaultSet& f, const Signal& s, const SignalLimits& lim) const noexcept {
  if (s.out_of_range) f.set(lim.out_of_range_fault);
  if (s.noisy) f.set(lim.noisy_fault);
  if (s.frozen) f.set(lim.frozen_fault);
}

can::RxEvent Watchdog::on_cyl_state(can::DecodeStatus status, std::uint8_t counter,
                                    std::uint64_t rx_time_ns,
                                    const can::CylState& values) noexcept {
  const can::RxEvent event = on_frame(cyl_state_, status, counter, rx_time_ns);
  if (event == can::RxEvent::kWrongId) return event;
  if (event != can::RxEvent::kAccepted) {
    break_step(position_);
    break_step(force_);
    return event;
  }
  cyl_state_.non_finite = !finite(values.piston_position_m) || !finite(values.rod_force_N);
  if (cyl_state_.non_finite) {
    pending_.set(Fault::kMeasurementNonFinite);
    break_step(position_);
    break_step(force_);
    return event;
  }
  // The element's power above the damped modes, from consecutive frames only: a frame after a
  // gap or a rejected one starts it afresh (a gap is not a step of the boom).
  if (!position_.step_ref || !force_.step_ref) element_power_.reset();
  check_signal(position_, position_lim_, values.piston_position_m, motion_commanded_);
  check_signal(force_, force_lim_, values.rod_force_N, true);
  element_power_.step(values.rod_force_N, values.piston_position_m);
  return event;
}

can::RxEvent Watchdog::on_cyl_pressures(can::DecodeStatus status, std::uint8_t counter,
                                        std::uint64_t rx_time_ns,
                                        const can::CylPressures& values) noexcept {
  const can::RxEvent event = on_frame(cyl_pressures_, status, counter, rx_time_ns);
  if (event == can::RxEvent::kWrongId) return event;
  if (event != can::RxEvent::kAccepted) {
    break_step(supply_);
    break_step(pressure_A_);
    break_step(pressure_B_);
    return event;
  }
  cyl_pressures_.non_finite = !finite(values.supply_pressure_Pa) || !finite(values.pressure_a_Pa) ||
                              !finite(values.pressure_b_Pa);
  if (cyl_pressures_.non_finite) {
    pending_.set(Fault::kMeasurementNonFinite);
    break_step(supply_);
    break_step(pressure_A_);
    break_step(pressure_B_);
    return event;
  }
  check_signal(supply_, supply_lim_, values.supply_pressure_Pa, true);
  check_signal(pressure_A_, pressure_A_lim_, values.pressure_a_Pa, true);
  check_signal(pressure_B_, pressure_B_lim_, values.pressure_b_Pa, true);
  return event;
}

can::RxEvent Watchdog::on_valve_status(can::DecodeStatus status, std::uint8_t counter,
                                       std::uint64_t rx_time_ns,
                                       const can::ValveStatus& values) noexcept {
  const can::RxEvent event = on_frame(valve_status_, status, counter, rx_time_ns);
  if (event != can::RxEvent::kAccepted) return event;
  valve_status_.non_finite = !finite(values.spool_position);
  if (valve_status_.non_finite) pending_.set(Fault::kMeasurementNonFinite);
  have_valve_status_ = true;
  valve_state_ = values.valve_state;
  // A state the DBC does not define is not trusted any more than "fault".
  valve_reports_fault_ = values.valve_state > can::ValveStatus::kValveStateFault ||
                         values.valve_state == can::ValveStatus::kValveStateFault ||
                         values.valve_fault_code != 0;
  if (valve_reports_fault_) pending_.set(Fault::kValveFault);
  return event;
}

can::RxEvent Watchdog::on_pump_state(can::DecodeStatus status, std::uint8_t counter,
                                     std::uint64_t rx_time_ns) noexcept {
  return on_frame(pump_state_, status, counter, rx_time_ns);
}

can::RxEvent Watchdog::on_boom_pose(can::DecodeStatus status, std::uint8_t counter,
                                    std::uint64_t rx_time_ns) noexcept {
  return on_frame(boom_pose_, status, counter, rx_time_ns);
}

void Watchdog::on_hmi_heartbeat(std::uint64_t rx_time_ns) noexcept {
  // Keep the newest: heartbeats that overtook each other on the IPC must not age the link.
  if (!have_heartbeat_ || rx_time_ns > last_heartbeat_ns_) last_heartbeat_ns_ = rx_time_ns;
  have_heartbeat_ = true;
}

bool Watchdog::persists(bool condition, bool& running, std::uint64_t& since_ns,
                        std::uint64_t now_ns, std::uint64_t limit_ns) noexcept {
  if (!condition) {
    running = false;
    return false;
  }
  if (!running) {
    running = true;
    since_ns = now_ns;
  }
  return age_ns(since_ns, now_ns) > limit_ns;
}

const FaultSet& Watchdog::update(std::uint64_t now_ns, const CycleInputs& in) noexcept {
  ++cycle_;
  FaultSet f = pending_;
  pending_.clear();

  // ---- Receive supervision.
  for (Rx* rx : {&cyl_state_, &cyl_pressures_, &valve_status_, &pump_state_, &boom_pose_}) {
    rx->monitor.poll_timeout(now_ns);  // keeps the monitor's timeout count for telemetry
    // A message not heard once since start is no fault: the daemon is up before the sensor node
    // (STANDBY, sensors not ready, damping refused with that reason). It times out once heard.
    const bool heard = rx->monitor.counts().accepted > 0;
    if (heard && rx->monitor.health(now_ns) == can::RxHealth::kTimedOut) f.set(rx->timeout_fault);
    if (rx->bad_checksum.exceeded(now_ns)) f.set(rx->bad_checksum_fault);
    if (rx->bad_counter.exceeded(now_ns)) f.set(rx->bad_counter_fault);
    if (rx->wrong_length.exceeded(now_ns)) f.set(rx->wrong_length_fault);
    if (rx->jitter.exceeded(now_ns)) f.set(rx->jitter_fault);
    if (rx->non_finite) f.set(Fault::kMeasurementNonFinite);
  }
  const bool state_fresh = cyl_state_.monitor.health(now_ns) == can::RxHealth::kFresh;
  const bool pressures_fresh = cyl_pressures_.monitor.health(now_ns) == can::RxHealth::kFresh;
  const bool valve_fresh = valve_status_.monitor.health(now_ns) == can::RxHealth::kFresh;
  sensors_ready_ = state_fresh && pressures_fresh && valve_fresh;
  ready_without_pressures_ = state_fresh && valve_fresh;
  const auto usable = [&](const Rx& rx) {
    if (rx.monitor.health(now_ns) != can::RxHealth::kFresh) return false;
    for (std::uint8_t k = 0; k < 5; ++k) {
      if (f.test(offset(rx.timeout_fault, k))) return false;
    }
    return true;
  };
  pump_fresh_ = usable(pump_state_);
  pose_fresh_ = usable(boom_pose_);
  // Frames after a silence are not neighbours of the last one before it.
  if (!state_fresh) {
    break_step(position_);
    break_step(force_);
  }
  if (!pressures_fresh) {
    break_step(supply_);
    break_step(pressure_A_);
    break_step(pressure_B_);
  }

  // ---- Signals.
  report_signal(f, position_, position_lim_);
  report_signal(f, force_, force_lim_);
  report_signal(f, supply_, supply_lim_);
  report_signal(f, pressure_A_, pressure_A_lim_);
  report_signal(f, pressure_B_, pressure_B_lim_);

  // The strain gauges against the pressures, only while both are fresh and finite: a silent or
  // broken message has its own fault, and comparing against its last value would blame the wrong
  // sensor.
  const bool comparable = state_fresh && pressures_fresh && force_.have_last &&
                          pressure_A_.have_last && !cyl_state_.non_finite &&
                          !cyl_pressures_.non_finite;
  bool disagree = false;
  if (comparable) {
    const double hydraulic_N =
        pressure_A_.last * cfg_.area_A_m2 - pressure_B_.last * cfg_.area_B_m2;
    const double tolerance_N =
        cfg_.force_tolerance_N + cfg_.force_tolerance_fraction * std::abs(hydraulic_N);
    disagree = std::abs(force_.last - hydraulic_N) > tolerance_N;
  }
  if (persists(disagree, implausible_running_, implausible_since_ns_, now_ns,
               cfg_.force_implausible_persistence_ns)) {
    f.set(Fault::kForceImplausible);
  }

  // ---- Controller output.
  if (in.controller.output_non_finite || !finite(in.controller.v_set_m_s) ||
      !finite(in.controller.valve_command)) {
    f.set(Fault::kControllerOutputNonFinite);
  }
  if (in.controller.input_non_finite) f.set(Fault::kMeasurementNonFinite);

  // ---- Valve.
  if (valve_reports_fault_) f.set(Fault::kValveFault);
  const bool disobeys =
      valve_fresh && have_valve_status_ &&
      ((in.valve_enable_sent && valve_state_ == can::ValveStatus::kValveStateNeutral) ||
       (!in.valve_enable_sent && valve_state_ == can::ValveStatus::kValveStateActive));
  if (persists(disobeys, not_responding_running_, not_responding_since_ns_, now_ns,
               cfg_.valve_response_grace_ns)) {
    f.set(Fault::kValveNotResponding);
  }

  // ---- The loop's own oscillation: reversals of the velocity set-value while the valve is
  // driven. A reversal is a swing back of at least oscillation_velocity_swing_m_s from the last
  // extreme.
  const double v = in.controller.v_set_m_s;
  if (in.valve_enable_sent && finite(v)) {
    const double swing = cfg_.oscillation_velocity_swing_m_s;
    if (!swing_tracked_) {
      swing_tracked_ = true;
      swing_direction_ = 0;  // the first swing sets the direction; it is no reversal
      swing_extreme_m_s_ = v;
    } else if (swing_direction_ == 0) {
      if (std::abs(v - swing_extreme_m_s_) >= swing) {
        swing_direction_ = v > swing_extreme_m_s_ ? 1 : -1;
        swing_extreme_m_s_ = v;
      }
    } else if (swing_direction_ * (v - swing_extreme_m_s_) > 0) {
      swing_extreme_m_s_ = v;  // further the same way
    } else if (std::abs(v - swing_extreme_m_s_) >= swing) {
      // Counted unless the element is shown to take the oscillation's energy: then it is the
      // boom's, forced or ringing, and the element damps it (element_power.hpp). Without that
      // evidence (no motion, no force frames) every reversal counts, as before.
      const bool absorbing = element_power_.mean_abs_W() > cfg_.oscillation_power_min_W &&
                             element_power_.ratio() < cfg_.oscillation_absorbing_ratio;
      if (!absorbing) reversal_budget_.record(now_ns);
      swing_direction_ = -swing_direction_;
      swing_extreme_m_s_ = v;
    }
  } else {
    swing_tracked_ = false;  // held: the next drive starts a new count
    reversal_budget_.clear();
  }
  if (reversal_budget_.exceeded(now_ns)) f.set(Fault::kLoopOscillation);

  // ---- Loop timing (counted in cycles).
  if (in.loop_overrun) {
    ++overruns_;
    overrun_budget_.record(cycle_);
  }
  if (overrun_budget_.exceeded(cycle_)) f.set(Fault::kLoopOverrun);

  // ---- Configuration.
  if (!config_valid_ || !in.controller_params_valid) f.set(Fault::kConfigInvalid);

  // ---- Operator link: a dead-man for spring-base motion.
  hmi_fresh_ =
      have_heartbeat_ && age_ns(last_heartbeat_ns_, now_ns) < cfg_.hmi_heartbeat_timeout_ns;
  if (in.jog_requested && !hmi_fresh_) f.set(Fault::kHmiHeartbeatLost);

  // ---- Stroke ends, while we drive the piston.
  if (in.valve_enable_sent && position_.have_last && !cyl_state_.non_finite &&
      (position_.last < cfg_.stroke_end_margin_m ||
       position_.last > cfg_.stroke_m - cfg_.stroke_end_margin_m)) {
    f.set(Fault::kStrokeEnd);
  }

  // The command in effect while the next position frames are sampled. |NaN| > x is false: a
  // non-finite v_set commands nothing (and is a fault of its own above).
  motion_commanded_ = in.valve_enable_sent &&
                      std::abs(in.controller.v_set_m_s) > cfg_.position_frozen_min_speed_m_s;

  for (const FaultInfo& info : kFaultTable) {
    if (f.test(info.fault) && !active_.test(info.fault)) ++episodes_[fault_code(info.fault)];
  }
  active_ = f;
  return active_;
}

}  // namespace boomdamp::safety
