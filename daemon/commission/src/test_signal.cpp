#include "boomdamp/commission/test_signal.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace boomdamp::commission {
namespace {
// The velocity estimate the bounds are checked on: the controller's filter at its default
// bandwidth (the encoder's 10 um steps at 500 Hz are no speed).
constexpr double kVelocityBandwidth_hz = 25;
bool finite(double x) { return std::isfinite(x); }
}  // namespace

const char* abort_name(AbortReason r) noexcept {
  switch (r) {
    case AbortReason::kNone:
      return "none";
    case AbortReason::kNotAtRest:
      return "not_at_rest";
    case AbortReason::kCondition:
      return "condition_active";
    case AbortReason::kReleased:
      return "hold_to_run_released";
    case AbortReason::kStopped:
      return "stopped";
    case AbortReason::kNotStandby:
      return "left_standby";
    case AbortReason::kTravel:
      return "travel_bound";
    case AbortReason::kSpeed:
      return "speed_bound";
    case AbortReason::kRecordFull:
      return "record_full";
    case AbortReason::kBadPlan:
      return "bad_plan";
    case AbortReason::kNotReady:
      return "not_ready";
    case AbortReason::kNoReturn:
      return "no_return";
  }
  return "unknown";
}

const char* kind_name(TestKind k) noexcept {
  switch (k) {
    case TestKind::kNone:
      return "none";
    case TestKind::kValve:
      return "valve";
    case TestKind::kBoom:
      return "boom";
  }
  return "unknown";
}

const char* state_name(TestState s) noexcept {
  switch (s) {
    case TestState::kIdle:
      return "idle";
    case TestState::kRunning:
      return "running";
    case TestState::kDone:
      return "done";
    case TestState::kAborted:
      return "aborted";
  }
  return "unknown";
}

const char* plan_problem(const TestPlan& p) noexcept {
  const auto in = [](double x, double lo, double hi) { return finite(x) && x >= lo && x <= hi; };
  if (p.kind != TestKind::kValve && p.kind != TestKind::kBoom) return "kind must be valve or boom";
  // The bounds are the outer limits: a plan may be tighter, never wider.
  if (!in(p.piston_travel_max_m, 1e-3, 0.02)) return "piston_travel_max_m outside 1-20 mm";
  if (!in(p.piston_speed_max_m_s, 1e-3, 0.02)) return "piston_speed_max_m_s outside 1-20 mm/s";
  if (!in(p.rest_s, 0.2, 10) || !in(p.rest_speed_max_m_s, 1e-4, 0.01) ||
      !in(p.rest_timeout_s, p.rest_s, 60)) {
    return "rest outside bounds";
  }
  if (!in(p.command_step, 1e-3, 0.05)) return "command_step outside 0.001-0.05";
  if (!in(p.command_max, p.command_step, 0.5)) return "command_max outside step-0.5";
  if (!in(p.step_settle_s, 0.05, 2) || !in(p.step_measure_s, 0.05, 2)) {
    return "step times outside 0.05-2 s";
  }
  if (!in(p.sweep_stop_speed_m_s, 1e-3, p.piston_speed_max_m_s)) {
    return "sweep_stop_speed_m_s above the speed bound";
  }
  if (!in(p.moving_speed_m_s, 1e-5, p.sweep_stop_speed_m_s)) return "moving_speed_m_s out of range";
  if (!in(p.pulse_command_positive, 0, p.command_max) ||
      !in(p.pulse_command_negative, -p.command_max, 0)) {
    return "pulse commands outside +-command_max";
  }
  if (!in(p.sweep_pause_s, 0, 5) || !in(p.kick_s, 0.02, 1) ||
      !in(p.compression_A_m_per_Pa, -1e-7, 1e-7) || !in(p.compression_B_m_per_Pa, -1e-7, 1e-7)) {
    return "sweep_pause_s or the compression terms out of range";
  }
  if (!in(p.pulse_s, 0.02, 1) || !in(p.ringdown_s, 2, 30))
    return "pulse or ringdown time out of range";
  if (!in(p.return_edge_positive, 0, p.command_max) ||
      !in(p.return_edge_negative, -p.command_max, 0)) {
    return "return edges outside +-command_max";
  }
  if (!in(p.return_ramp_per_s, 1e-3, 0.2) ||
      !in(p.return_speed_m_s, 5e-4, p.piston_speed_max_m_s) ||
      !in(p.return_tolerance_m, 1e-4, 0.005) || !in(p.return_timeout_s, 1, 30) ||
      !in(p.end_rest_s, 0, 5)) {
    return "return settings out of range";
  }
  return nullptr;
}

void set_compression(TestPlan& plan, const control::ControllerParams& p, double y) noexcept {
  plan.compression_A_m_per_Pa = plan.compression_B_m_per_Pa = 0;
  if (!(p.oil_bulk_modulus_Pa > 0) || !(p.piston_area_m2 > 0) || !(p.area_ratio > 0)) return;
  if (p.pressure_side_B >= 0.5) {
    // B meters: its volume shrinks as the piston extends; the flow out of it is A_B dy/dt less
    // what its oil expands by.
    const double AB = p.piston_area_m2 / p.area_ratio;
    plan.compression_B_m_per_Pa =
        -(p.dead_volume_B_m3 + AB * std::max(0.0, p.stroke_m - y)) / (p.oil_bulk_modulus_Pa * AB);
  } else {
    plan.compression_A_m_per_Pa = (p.dead_volume_A_m3 + p.piston_area_m2 * std::max(0.0, y)) /
                                  (p.oil_bulk_modulus_Pa * p.piston_area_m2);
  }
}

TestSignal::TestSignal() : samples_(std::make_unique<std::array<RecordSample, kMaxSamples>>()) {}

void TestSignal::enter(Phase p) noexcept {
  phase_ = p;
  phase_t_ = 0;
}

void TestSignal::refuse(TestKind kind, AbortReason why) noexcept {
  plan_.kind = kind;
  n_samples_ = 0;
  n_steps_ = 0;
  finish(TestState::kAborted, why);
}

bool TestSignal::start(const TestPlan& plan, const control::Measurements& m) noexcept {
  if (plan_problem(plan) != nullptr || !finite(m.piston_position_m)) {
    refuse(plan.kind, AbortReason::kBadPlan);
    return false;
  }
  plan_ = plan;
  state_ = TestState::kRunning;
  abort_ = AbortReason::kNone;
  t_ = 0;
  y_start_ = y_ = m.piston_position_m;
  v_ = 0;
  rest_min_ = rest_max_ = y_;
  max_travel_m_ = max_speed_m_s_ = 0;
  velocity_.reset(y_);
  sweep_ = 0;
  magnitude_ = command_ = 0;
  top_magnitude_[0] = top_magnitude_[1] = 0;
  first_motion_[0] = first_motion_[1] = 0;
  still_steps_ = 0;
  boom_part_ = 0;
  return_extra_ = 0;
  n_samples_ = 0;
  n_steps_ = 0;
  enter(Phase::kRest);
  return true;
}

void TestSignal::finish(TestState s, AbortReason why) noexcept {
  state_ = s;
  abort_ = why;
  enter(Phase::kIdle);
}

void TestSignal::abort(AbortReason why) noexcept {
  if (state_ == TestState::kRunning) finish(TestState::kAborted, why);
}

double TestSignal::progress() const noexcept {
  if (state_ == TestState::kDone) return 1.0;
  if (state_ != TestState::kRunning) return 0.0;
  switch (phase_) {
    case Phase::kRest:
      return 0.02;
    case Phase::kSweep:
    case Phase::kPause:
    case Phase::kKick:
      return 0.05 + 0.2 * sweep_;
    case Phase::kPulse:
    case Phase::kRingdown:
      return 0.05 + 0.2 * boom_part_ +
             0.2 * std::min(1.0, phase_t_ /
                                     (phase_ == Phase::kPulse ? plan_.pulse_s : plan_.ringdown_s));
    case Phase::kReturn:
      return 0.9;
    case Phase::kEndRest:
      return 0.97;
    case Phase::kIdle:
      break;
  }
  return 0.0;
}

void TestSignal::begin_step(double command) noexcept {
  command_ = command;
  st_ = s1_ = sx_ = sy_ = sxx_ = sxy_ = sps_ = spa_ = spb_ = 0;
  enter(Phase::kSweep);
}

void TestSignal::finish_step() noexcept {
  // The speed: the slope of the line through the window's positions (times from the window's
  // start), the pressures: their means.
  const double den = s1_ * sxx_ - sx_ * sx_;
  const double v = den > 0 ? (s1_ * sxy_ - sx_ * sy_) / den : 0.0;
  if (n_steps_ < kMaxSteps && s1_ > 0) {
    StepResult& r = steps_[n_steps_++];
    r.command = command_;
    r.velocity_m_s = v;
    r.supply_pressure_Pa = sps_ / s1_;
    r.pressure_A_Pa = spa_ / s1_;
    r.pressure_B_Pa = spb_ / s1_;
    r.sweep = static_cast<std::uint8_t>(sweep_);
  }
  const int side = (sweep_ == 0 || sweep_ == 3) ? 0 : 1;
  const double sign = side == 0 ? 1.0 : -1.0;
  const bool moving = sign * v >= plan_.moving_speed_m_s;
  const bool rising = sweep_ <= 1;
  if (rising) {
    if (moving && first_motion_[side] == 0) first_motion_[side] = magnitude_;
    // The travel guard keeps room for the rest of the sweeps within the bound.
    const bool far = std::abs(y_ - y_start_) > 0.6 * plan_.piston_travel_max_m;
    if (sign * v >= plan_.sweep_stop_speed_m_s ||
        magnitude_ + plan_.command_step > plan_.command_max || far) {
      top_magnitude_[side] = magnitude_;
      next_sweep();
      return;
    }
    magnitude_ += plan_.command_step;
  } else {
    still_steps_ = moving ? 0 : still_steps_ + 1;
    if (still_steps_ >= 2 || magnitude_ - plan_.command_step <= 0) {
      next_sweep();
      return;
    }
    magnitude_ -= plan_.command_step;
  }
  begin_step(sign * magnitude_);
}

bool TestSignal::next_sweep() noexcept {
  ++sweep_;
  still_steps_ = 0;
  return_extra_ = 0;
  return_side_ = -1;
  // Every sweep starts from where the test started: the piston brought back there (and the
  // boom left a pause to settle), so that it swings about its start instead of walking away.
  enter(Phase::kReturn);
  if (sweep_ >= 4) return false;
  // Rising from the first step; falling from one step below that side's rising top, after a
  // kick at the top that sets the valve's play as the rising sweep left it. Its first steps may
  // still only take up the play at the top's speed; the analysis skips those.
  const int side = (sweep_ == 0 || sweep_ == 3) ? 0 : 1;
  magnitude_ = sweep_ <= 1
                   ? plan_.command_step
                   : std::max(plan_.command_step, top_magnitude_[side] - plan_.command_step);
  return true;
}

// After the return between sweeps: the pause, the kick (falling sweeps), the first step.
void TestSignal::begin_sweep() noexcept {
  const double sign = (sweep_ == 0 || sweep_ == 3) ? 1.0 : -1.0;
  if (phase_ == Phase::kReturn && sweep_ > 0 && plan_.sweep_pause_s > 0) {
    enter(Phase::kPause);
  } else if (phase_ != Phase::kKick && sweep_ >= 2) {
    enter(Phase::kKick);
  } else {
    begin_step(sign * magnitude_);
  }
}

TestOutput TestSignal::valve_step(const control::Measurements& m, double dt) noexcept {
  if (phase_t_ >= plan_.step_settle_s) {
    const double t = phase_t_ - plan_.step_settle_s;
    // Positions relative to the start keep the sums well conditioned.
    // The flow's position: the piston's, plus what the metering chamber's oil took up.
    const double y = m.piston_position_m - y_start_ +
                     plan_.compression_A_m_per_Pa * m.pressure_A_Pa +
                     plan_.compression_B_m_per_Pa * m.pressure_B_Pa;
    s1_ += 1;
    sx_ += t;
    sy_ += y;
    sxx_ += t * t;
    sxy_ += t * y;
    sps_ += m.supply_pressure_Pa;
    spa_ += m.pressure_A_Pa;
    spb_ += m.pressure_B_Pa;
  }
  const TestOutput out{true, command_};
  if (phase_t_ + 0.5 * dt >= plan_.step_settle_s + plan_.step_measure_s) finish_step();
  return out;
}

TestOutput TestSignal::boom_step(double) noexcept {
  if (phase_ == Phase::kPulse) {
    if (phase_t_ < plan_.pulse_s) {
      const bool pos = boom_part_ == 0;
      const double edge = pos ? plan_.return_edge_positive : plan_.return_edge_negative;
      const double peak = pos ? plan_.pulse_command_positive : plan_.pulse_command_negative;
      return {true, edge + (peak - edge) * std::sin(std::numbers::pi * phase_t_ / plan_.pulse_s)};
    }
    ++boom_part_;
    enter(Phase::kRingdown);
    return {};
  }
  // Ringdown: the valve held.
  if (phase_t_ >= plan_.ringdown_s) {
    ++boom_part_;
    if (boom_part_ >= 4) {
      return_extra_ = 0;
      return_side_ = -1;
      enter(Phase::kReturn);
    } else {
      enter(Phase::kPulse);
    }
  }
  return {};
}

TestOutput TestSignal::return_step(double dt) noexcept {
  const double err = y_start_ - y_;
  const int side = err > 0 ? 0 : 1;
  // Back within the tolerance, or past the start (the side of the error changed: the valve's
  // lag carries the piston a little over; chasing it back and forth only rings the boom).
  if (return_side_ < 0) return_side_ = side;
  if (std::abs(err) <= plan_.return_tolerance_m || side != return_side_) {
    if (plan_.kind == TestKind::kValve && sweep_ < 4) {
      begin_sweep();
    } else {
      enter(Phase::kEndRest);
    }
    return {};
  }
  if (phase_t_ > plan_.return_timeout_s) {
    finish(TestState::kAborted, AbortReason::kNoReturn);
    return {};
  }
  const double sign = side == 0 ? 1.0 : -1.0;
  // The least command that moved the piston this run (valve test), else the plan's edge.
  double edge = side == 0 ? plan_.return_edge_positive : -plan_.return_edge_negative;
  if (first_motion_[side] > 0) edge = first_motion_[side];
  // Moving the wrong way, or too slowly: more command; too fast: less (never below the edge).
  const double v_toward = sign * v_;
  if (v_toward < 0.5 * plan_.return_speed_m_s) {
    return_extra_ += plan_.return_ramp_per_s * dt;
  } else if (v_toward > plan_.return_speed_m_s) {
    return_extra_ = std::max(0.0, return_extra_ - plan_.return_ramp_per_s * dt);
  }
  const double mag = std::min(plan_.command_max, edge + return_extra_);
  return {true, sign * mag};
}

TestOutput TestSignal::step(const control::Measurements& m, double dt) noexcept {
  if (state_ != TestState::kRunning) return {};
  t_ += dt;
  phase_t_ += dt;
  y_ = m.piston_position_m;
  if (!finite(y_) || !finite(m.rod_force_N)) {
    finish(TestState::kAborted, AbortReason::kCondition);
    return {};
  }
  v_ = velocity_.update(y_, dt, kVelocityBandwidth_hz);
  const double travel = std::abs(y_ - y_start_);
  max_travel_m_ = std::max(max_travel_m_, travel);
  max_speed_m_s_ = std::max(max_speed_m_s_, std::abs(v_));
  if (travel > plan_.piston_travel_max_m) {
    finish(TestState::kAborted, AbortReason::kTravel);
    return {};
  }
  if (std::abs(v_) > plan_.piston_speed_max_m_s) {
    finish(TestState::kAborted, AbortReason::kSpeed);
    return {};
  }
  if (n_samples_ >= kMaxSamples) {
    finish(TestState::kAborted, AbortReason::kRecordFull);
    return {};
  }
  // The test keeps itself inside the bounds (the aborts above are for what it cannot help): a
  // kick or a pulse that makes the piston faster than 3/4 of the speed bound ends there; a sweep
  // whose step is still that fast once settled, or that has taken the piston 3/4 of the travel
  // bound away, ends there too (valve held until the next sweep).
  const bool fast = std::abs(v_) > 0.75 * plan_.piston_speed_max_m_s;
  const bool far = travel > 0.75 * plan_.piston_travel_max_m;
  if (fast && phase_ == Phase::kKick) {
    begin_sweep();  // the kick has done enough
  } else if (phase_ == Phase::kSweep && (far || (fast && phase_t_ >= plan_.step_settle_s))) {
    if (sweep_ <= 1) top_magnitude_[sweep_ == 0 ? 0 : 1] = magnitude_;
    next_sweep();
  } else if (fast && phase_ == Phase::kPulse) {
    ++boom_part_;
    enter(Phase::kRingdown);
  }
  const Phase phase = phase_;
  TestOutput out{};
  switch (phase_) {
    case Phase::kRest:
      rest_min_ = std::min(rest_min_, y_);
      rest_max_ = std::max(rest_max_, y_);
      if (phase_t_ + 0.5 * dt >= plan_.rest_s) {
        if (rest_max_ - rest_min_ > plan_.rest_speed_max_m_s * plan_.rest_s) {
          // Still moving (swinging from a test before, or sinking): another window, up to
          // rest_timeout_s in all.
          if (t_ + 0.5 * dt >= plan_.rest_timeout_s) {
            finish(TestState::kAborted, AbortReason::kNotAtRest);
            return {};
          }
          rest_min_ = rest_max_ = y_;
          phase_t_ = 0;
          break;
        }
        // The start is where the boom rested, not the first sample's encoder count.
        y_start_ = 0.5 * (rest_min_ + rest_max_);
        if (plan_.kind == TestKind::kValve) {
          sweep_ = -1;
          next_sweep();
        } else {
          enter(Phase::kPulse);
        }
      }
      break;
    case Phase::kSweep:
      out = valve_step(m, dt);
      break;
    case Phase::kPause:
      if (phase_t_ + 0.5 * dt >= plan_.sweep_pause_s) begin_sweep();
      break;
    case Phase::kKick: {
      const int side = sweep_ == 3 ? 0 : 1;
      const double sign = side == 0 ? 1.0 : -1.0;
      if (phase_t_ + 0.5 * dt >= plan_.kick_s) {
        begin_sweep();
      } else {
        // A ramp from just below where that side first moved up to its top: a step from rest
        // would ring the piston on its oil to three times the top's speed.
        const double top = std::min(plan_.command_max, top_magnitude_[side]);
        const double from = std::max(0.0, first_motion_[side] - plan_.command_step);
        out = {true, sign * (from + (top - from) * std::min(1.0, phase_t_ / plan_.kick_s))};
      }
      break;
    }
    case Phase::kPulse:
    case Phase::kRingdown:
      out = boom_step(dt);
      break;
    case Phase::kReturn:
      out = return_step(dt);
      break;
    case Phase::kEndRest:
      if (phase_t_ + 0.5 * dt >= plan_.end_rest_s) {
        finish(TestState::kDone, AbortReason::kNone);
        return {};
      }
      break;
    case Phase::kIdle:
      break;
  }
  if (state_ != TestState::kRunning) return {};
  RecordSample& s = (*samples_)[n_samples_++];
  s.t_s = t_;
  s.command = out.enable ? out.command : 0.0;
  s.enable = out.enable ? 1 : 0;
  s.position_m = y_;
  s.force_N = m.rod_force_N;
  s.supply_pressure_Pa = m.supply_pressure_Pa;
  s.pressure_A_Pa = m.pressure_A_Pa;
  s.pressure_B_Pa = m.pressure_B_Pa;
  s.phase = static_cast<std::uint8_t>(phase);
  return out;
}

}  // namespace boomdamp::commission
