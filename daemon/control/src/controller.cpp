#include "boomdamp/control/controller.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace boomdamp::control {

void VelocityEstimator::reset(double position_m) {
  x_ = position_m;
  v_ = 0;
  init_ = true;
}

double VelocityEstimator::update(double y, double dt, double bandwidth_hz) {
  if (!init_) reset(y);
  // x'' = w^2 (y - x) - 2 w x', integrated exactly enough by sub-stepping at w*h <= 0.2.
  const double w = 2 * std::numbers::pi * bandwidth_hz;
  const int n = std::max(1, static_cast<int>(std::ceil(w * dt / 0.2)));
  const double h = dt / n;
  for (int i = 0; i < n; ++i) {
    const double a = w * w * (y - x_) - 2 * w * v_;
    v_ += h * a;  // semi-implicit Euler: stable for w*h < 2
    x_ += h * v_;
  }
  return v_;
}

double opening_for_velocity(const ControllerParams& p, double v, const Measurements& m) {
  const double pT = p.tank_pressure_Pa, floor = p.min_pressure_drop_Pa;
  const double B = p.valve_flow_coefficient, A = p.piston_area_m2, phi = p.area_ratio;
  double dp;
  double area = A;
  if (p.pressure_side_B < 0.5) {
    // Eq. 14 (u > 0: P->A) and eq. 15 (u < 0: A->T), tank pressure kept.
    dp = v >= 0 ? m.supply_pressure_Pa - m.pressure_A_Pa : m.pressure_A_Pa - pT;
  } else {
    // Eq. 16 (u > 0: B->T) and eq. 17 (u < 0: P->B).
    dp = v >= 0 ? m.pressure_B_Pa - pT : m.supply_pressure_Pa - m.pressure_B_Pa;
    area = A / phi;
  }
  return area * v / (B * std::sqrt(std::max(dp, floor)));
}

Measurements degraded_measurements(const Measurements& m, Sensing sensing,
                                   const ControllerParams& p, double v_est_m_s,
                                   TrustedPressures& trusted) noexcept {
  Measurements out = m;
  const double A_A = p.piston_area_m2, A_B = p.piston_area_m2 / p.area_ratio;
  switch (sensing) {
    case Sensing::kBoth:
      if (trusted.candidate) {
        trusted.supply_pressure_Pa = trusted.candidate_supply_Pa;
        trusted.pressure_B_Pa = trusted.candidate_B_Pa;
        trusted.valid = true;
      }
      trusted.candidate_supply_Pa = m.supply_pressure_Pa;
      trusted.candidate_B_Pa = m.pressure_B_Pa;
      trusted.candidate = std::isfinite(m.supply_pressure_Pa) && std::isfinite(m.pressure_B_Pa);
      break;
    case Sensing::kNoGauge:
      out.rod_force_N = m.pressure_A_Pa * A_A - m.pressure_B_Pa * A_B -
                        p.seal_friction_N * std::tanh(v_est_m_s / kFrictionSmoothing_m_s);
      break;
    case Sensing::kNoPressures: {
      const double p_B = trusted.valid ? trusted.pressure_B_Pa : p.tank_pressure_Pa;
      out.pressure_B_Pa = p_B;
      out.pressure_A_Pa = (m.rod_force_N + p_B * A_B) / A_A;
      out.supply_pressure_Pa = trusted.valid
                                   ? trusted.supply_pressure_Pa
                                   : std::max(out.pressure_A_Pa, p_B) + 2 * p.min_pressure_drop_Pa;
      break;
    }
  }
  if (sensing != Sensing::kBoth) trusted.candidate = false;
  return out;
}

DampingController::DampingController(const ControllerParams& params) : p_(params) {
  c_ = p_.c_N_per_m;
  d_ = p_.d_Ns_per_m;
}

void DampingController::set_params(const ControllerParams& params) { p_ = params; }

void DampingController::disengage() {
  active_ = false;
  jog_rate_ = 0;
}

void DampingController::engage(const Measurements& m) {
  active_ = true;
  c_ = p_.c_N_per_m;
  d_ = p_.d_Ns_per_m;
  // Bumpless: spring and preload carry exactly the present force, so v_set starts at 0.
  force_f_ = m.rod_force_N;
  // With the position hold the preload takes the static force and the spring starts relaxed: y0
  // is where the piston is held. Without it, the spring carries the force (y0 = y + F/c).
  preload_ = p_.position_hold_s > 0 ? force_f_ : 0.0;
  hold_was_on_ = p_.position_hold_s > 0;
  y0_ = m.piston_position_m + (force_f_ - preload_) / c_;
  y_ref_ = m.piston_position_m;
  v_set_prev_ = 0;
  v_set_rate_ = 0;
  jog_rate_ = 0;
}

double DampingController::limit_velocity(double v, double y, uint32_t& events) const {
  const double vmax = p_.max_piston_speed_m_s;
  if (std::abs(v) > vmax) {
    v = std::copysign(vmax, v);
    events |= kEventSpeedLimited;
  }
  // Towards a stroke end the allowed speed falls linearly to zero over the end zone.
  const double room = v > 0 ? p_.stroke_m - y : y;
  const double allowed = vmax * std::clamp(room / p_.end_zone_m, 0.0, 1.0);
  if (std::abs(v) > allowed) {
    v = std::copysign(allowed, v);
    events |= kEventEndZone;
  }
  return v;
}

Output DampingController::step(const Measurements& m, const Commands& cmd, double dt) {
  Output out;
  const bool finite = std::isfinite(m.rod_force_N) && std::isfinite(m.piston_position_m) &&
                      std::isfinite(m.supply_pressure_Pa) && std::isfinite(m.pressure_A_Pa) &&
                      std::isfinite(m.pressure_B_Pa) && std::isfinite(dt) && dt > 0;
  if (!finite) {
    disengage();
    out.events = kEventNonFiniteInput;
    out.v_est_m_s = vel_.velocity_m_s();
    return out;
  }
  out.v_est_m_s = vel_.update(m.piston_position_m, dt, p_.velocity_filter_hz);
  const double af = 1.0 - std::exp(-2 * std::numbers::pi * p_.force_filter_hz * dt);
  force_f_ += af * (m.rod_force_N - force_f_);
  if (!active_ && !cmd.damping_on) force_f_ = m.rod_force_N;

  if (!cmd.damping_on) {
    if (active_) disengage();
    out.spring_base_m = y0_;
    out.c_N_per_m = c_, out.d_Ns_per_m = d_;
    return out;  // hold: valve disabled, spool to neutral
  }
  if (!active_) engage(m);

  // c and d blend towards their set values; a change of c re-bases y0 so that the spring force
  // c*(y0 - y) is the same before and after the change.
  const double k = p_.parameter_slew_s > 0 ? std::min(1.0, dt / p_.parameter_slew_s) : 1.0;
  const double c_new = c_ + k * (p_.c_N_per_m - c_);
  y0_ = m.piston_position_m + c_ * (y0_ - m.piston_position_m) / c_new;
  c_ = c_new;
  d_ += k * (p_.d_Ns_per_m - d_);

  // Position hold (issue 16): the preload follows the filtered force with time constant T, so
  // eq. 10 sees F - preload. Mechanical impedance of the element, F = -Z(s) v:
  //   Z(s) = (d + c/s) (1 + 1/(s T)),  Re Z(jw) = d - c/(w^2 T),
  // passive (Re Z >= 0) above w_p = sqrt(c/(d T)): 0.09 Hz at the defaults (c 9.3e5, d 1.2e6,
  // T 2.5 s), a decade below the damped boom's first mode (~0.4 Hz). Below w_p it is a position
  // servo on y0 (a 1 kN slow load leaves no sag after ~4 T). Turning the hold on while engaged
  // sets the preload to the present force and moves y0 by the same amount in force, so v_set does
  // not jump; turning it off freezes the preload.
  if (p_.position_hold_s > 0) {
    if (!hold_was_on_) {
      y0_ -= (force_f_ - preload_) / c_;
      preload_ = force_f_;
    }
    preload_ += (1.0 - std::exp(-dt / p_.position_hold_s)) * (force_f_ - preload_);
  }
  hold_was_on_ = p_.position_hold_s > 0;

  // Spring-base jog: the operator's rate, limited in size and in change per cycle.
  const double target = std::clamp(cmd.jog_rate_m_s, -p_.jog_rate_max_m_s, p_.jog_rate_max_m_s);
  const double dmax = p_.jog_accel_m_s2 * dt;
  jog_rate_ += std::clamp(target - jog_rate_, -dmax, dmax);
  if (cmd.stop_motion) jog_rate_ = 0;
  // Keep the spring's rest position (y0 - (F - preload)/c) inside the stroke, end zones excluded.
  const double y_rest_lo = p_.end_zone_m, y_rest_hi = p_.stroke_m - p_.end_zone_m;
  double y0_next = y0_ + jog_rate_ * dt;
  const double offset = (force_f_ - preload_) / c_;
  const double y0_lo = std::min(y0_, y_rest_lo + offset), y0_hi = std::max(y0_, y_rest_hi + offset);
  if (y0_next < y0_lo || y0_next > y0_hi) {
    y0_next = std::clamp(y0_next, y0_lo, y0_hi);
    jog_rate_ = 0;
    out.events |= kEventJogLimited;
  }
  y0_ = y0_next;

  // Eq. 10.
  const double spring = c_ * (y0_ - m.piston_position_m);
  double v_set = -(force_f_ - preload_ - spring) / d_;
  v_set = limit_velocity(v_set, m.piston_position_m, out.events);

  // Velocity controller (Fig. 5): static inverse + lead + P + integral of the output error.
  const double rate_raw = (v_set - v_set_prev_) / dt;
  const double a = std::min(1.0, 2 * std::numbers::pi * p_.velocity_filter_hz * dt);
  v_set_rate_ += a * (rate_raw - v_set_rate_);
  v_set_prev_ = v_set;
  double err_int = y_ref_ - m.piston_position_m;
  const double v_cmd = v_set + p_.lead_time_s * v_set_rate_ +
                       p_.proportional_gain * (v_set - out.v_est_m_s) +
                       p_.integral_gain_1_per_s * err_int;
  const double opening = opening_for_velocity(p_, v_cmd, m);
  double u = invert_valve_curve(p_.valve_curve, opening, p_.opening_blend);
  const bool saturated = std::abs(u) >= 1.0;
  if (saturated) out.events |= kEventValveSaturated;
  u = std::clamp(u, -1.0, 1.0);
  // Anti-windup: integrate only while the valve can still act in the error's direction, and
  // bound the integrated error.
  y_ref_ += v_set * dt;
  err_int = y_ref_ - m.piston_position_m;
  if (saturated && err_int * u > 0) y_ref_ -= v_set * dt;
  if (p_.integral_leak_s > 0) {
    y_ref_ += (m.piston_position_m - y_ref_) * (1.0 - std::exp(-dt / p_.integral_leak_s));
  }
  y_ref_ = m.piston_position_m +
           std::clamp(y_ref_ - m.piston_position_m, -p_.integral_limit_m, p_.integral_limit_m);

  // coverage: output-check begin (scripts/coverage holds these lines at 100 %)
  if (!std::isfinite(u) || !std::isfinite(v_set)) {
    out.events |= kEventNonFiniteOutput;
    disengage();
    return out;  // u = 0, valve disabled
  }
  // coverage: output-check end
  out.valve_command = u;
  out.valve_enable = true;
  out.v_set_m_s = v_set;
  out.spring_base_m = y0_;
  out.spring_force_N = spring;
  out.preload_N = preload_;
  out.c_N_per_m = c_;
  out.d_Ns_per_m = d_;
  out.active = true;
  return out;
}

}  // namespace boomdamp::control
