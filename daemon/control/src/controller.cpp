#include "boomdamp/control/controller.hpp"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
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

double adaptation_shift(const ValveAdaptation& a, double opening, double blend) noexcept {
  if (!(blend > 0)) return opening >= 0 ? a.shift_positive : a.shift_negative;
  const double w = 0.5 * (std::clamp(opening / blend, -1.0, 1.0) + 1.0);
  return a.shift_negative + w * (a.shift_positive - a.shift_negative);
}

void adapt_valve(ValveAdaptation& a, const ControllerParams& p, const Measurements& m,
                 double u_applied, bool enabled, double v, double dt) noexcept {
  // The filters run on every cycle (a held valve is a command of 0: the spool goes to neutral),
  // so that they are settled when learning begins.
  const bool side_B = p.pressure_side_B >= 0.5;
  const double p_meter = side_B ? m.pressure_B_Pa : m.pressure_A_Pa;
  if (!a.u_init) {
    a.u_spool = u_applied;
    a.u_filter.reset(u_applied);
    a.p_filter.reset(p_meter);
    a.u_init = true;
  }
  a.u_spool +=
      (p.lead_time_s > 0 ? 1.0 - std::exp(-dt / p.lead_time_s) : 1.0) * (u_applied - a.u_spool);
  // The velocity estimate's filter, on the command: v_est is that filter applied to the piston's
  // velocity, so the two are compared at the same lag.
  a.u_filter.update(a.u_spool, dt, p.velocity_filter_hz);
  const double dp_dt = a.p_filter.update(p_meter, dt, p.velocity_filter_hz);
  const double u_f = a.u_filter.filtered();
  const double T = p.valve_adapt_time_constant_s, limit = p.valve_adapt_limit;
  // The flow through the metering edge, as a piston velocity: the measured one plus what the
  // oil's compression took (v = Q/A - V/(beta*A) dp/dt on the A side; on the B side the chamber
  // shrinks as the piston extends). Without it the boom squeezing the oil during pumping moves
  // the piston by ~9 mm/s with no flow, and the edges come out 0.01 off.
  const double y = m.piston_position_m;
  const double compression =
      side_B ? -(p.dead_volume_B_m3 + (p.piston_area_m2 / p.area_ratio) * (p.stroke_m - y)) /
                   (p.oil_bulk_modulus_Pa * p.piston_area_m2 / p.area_ratio) * dp_dt
             : (p.dead_volume_A_m3 + p.piston_area_m2 * std::max(y, 0.0)) /
                   (p.oil_bulk_modulus_Pa * p.piston_area_m2) * dp_dt;
  const double v_flow = v + compression;
  // Not too far from the edges: the line fit is local, the valve curve is not a line.
  if (!(T > 0) || !enabled || !(std::abs(v_flow) >= p.valve_adapt_min_speed_m_s) ||
      !(std::abs(v_flow) <= p.valve_adapt_max_speed_m_s)) {
    return;
  }
  // The command the config's curve says gives this motion (eqs. 14-17 inverted, no blend): what
  // was applied minus that is where the edge really lies, whatever the present estimate.
  const double opening = opening_for_velocity(p, v_flow, m);
  const double r = u_f - invert_valve_curve(p.valve_curve, opening, 0.0);
  if (!std::isfinite(r) || !std::isfinite(opening)) return;
  // Only while the command was beyond the edge (as now estimated) on the side the piston moves:
  // inside the dead band the piston still moves as the boom squeezes the oil columns, with no
  // flow through the valve, and those samples would teach a narrower dead band than the valve's.
  const double edge_pos = invert_valve_curve(p.valve_curve, 1e-9, 0.0);
  const double edge_neg = invert_valve_curve(p.valve_curve, -1e-9, 0.0);
  const bool positive = v_flow > 0;
  if (positive ? u_f < edge_pos + a.shift_positive : u_f > edge_neg + a.shift_negative) {
    return;
  }
  EdgeFit& f = positive ? a.fit_positive : a.fit_negative;
  const double keep = std::exp(-dt / T);
  f.w = keep * f.w + dt;
  f.wo = keep * f.wo + dt * opening;
  f.woo = keep * f.woo + dt * opening * opening;
  f.wr = keep * f.wr + dt * r;
  f.wor = keep * f.wor + dt * opening * r;
  (positive ? a.excited_positive_s : a.excited_negative_s) += dt;
  // The slope is shrunk towards 0 (ridge, prior spread kSlopePrior of the opening): from a
  // narrow spread of openings (a shake moves the piston one way only briefly) a free slope is
  // noise, and the intercept extrapolated with it is off by as much (0.008 in a 14 s shake);
  // from a wide one (pumping: openings 0-0.1) the fit is the plain least squares.
  const double mean_o = f.wo / f.w, var_o = f.woo / f.w - mean_o * mean_o;
  constexpr double kMinWeight_s = 1.0, kSlopePrior = 0.01;
  if (f.w < std::min(kMinWeight_s, 0.5 * T)) return;
  const double slope =
      (f.wor / f.w - mean_o * (f.wr / f.w)) / (std::max(var_o, 0.0) + kSlopePrior * kSlopePrior);
  const double shift = std::clamp(f.wr / f.w - slope * mean_o, -limit, limit);
  if (!std::isfinite(shift)) return;
  (positive ? a.shift_positive : a.shift_negative) = shift;
  (positive ? a.slope_positive : a.slope_negative) = slope;
  // The edges stay ordered: the A->T edge never passes the P->A edge.
  const double gap = edge_pos - edge_neg;
  if (a.shift_negative > a.shift_positive + gap) {
    if (positive) {
      a.shift_positive = a.shift_negative - gap;
    } else {
      a.shift_negative = a.shift_positive + gap;
    }
  }
}

ValveCurve proposed_valve_curve(const ValveCurve& c, const ValveAdaptation& a) noexcept {
  ValveCurve out = c;
  if (c.size < 2) return out;
  // Zero-opening points above the dead band's middle belong to the P->A edge, those below it
  // to the A->T edge.
  const double middle =
      0.5 * (invert_valve_curve(c, 1e-9, 0.0) + invert_valve_curve(c, -1e-9, 0.0));
  for (std::size_t i = 1; i + 1 < c.size; ++i) {
    const bool positive = c.opening[i] > 0 || (c.opening[i] == 0 && c.command[i] > middle);
    out.command[i] = c.command[i] + (positive ? a.shift_positive : a.shift_negative);
  }
  // Increasing, and inside the outermost points.
  for (std::size_t i = 1; i + 1 < c.size; ++i) {
    out.command[i] = std::clamp(out.command[i], out.command[i - 1] + 1e-6,
                                out.command[c.size - 1] - 1e-6 * static_cast<double>(c.size - i));
  }
  return out;
}

std::uint32_t valve_curve_hash(const ValveCurve& c) noexcept {
  // FNV-1a over the points' bytes.
  std::uint32_t h = 2166136261u;
  const auto mix = [&](double v) {
    unsigned char b[sizeof v];
    std::memcpy(b, &v, sizeof v);
    for (unsigned char x : b) h = (h ^ x) * 16777619u;
  };
  for (std::size_t i = 0; i < c.size; ++i) mix(c.command[i]), mix(c.opening[i]);
  return h;
}

std::string format_valve_adaptation(const ValveAdaptation& a, std::uint32_t curve_hash) {
  char b[128];
  std::snprintf(b, sizeof b, "pos %+.6f neg %+.6f excited %.1f %.1f curve %08x", a.shift_positive,
                a.shift_negative, a.excited_positive_s, a.excited_negative_s, curve_hash);
  return b;
}

bool parse_valve_adaptation(std::string_view text, ValveAdaptation& a, std::uint32_t& curve_hash) {
  // "pos X neg X excited X X curve HHHHHHHH", single spaces, nothing else.
  std::array<std::string_view, 9> tok{};
  std::size_t n = 0;
  while (!text.empty()) {
    const std::size_t sp = text.find(' ');
    if (n == tok.size()) return false;
    tok[n++] = text.substr(0, sp);
    text = sp == std::string_view::npos ? std::string_view{} : text.substr(sp + 1);
  }
  if (n != tok.size() || tok[0] != "pos" || tok[2] != "neg" || tok[4] != "excited" ||
      tok[7] != "curve" || tok[8].size() != 8) {
    return false;
  }
  const auto number = [](std::string_view t, double& out) {
    if (!t.empty() && t.front() == '+') t.remove_prefix(1);
    const auto [end, ec] = std::from_chars(t.data(), t.data() + t.size(), out);
    return ec == std::errc() && end == t.data() + t.size() && std::isfinite(out);
  };
  ValveAdaptation r;
  std::uint32_t h = 0;
  const auto [end, ec] = std::from_chars(tok[8].data(), tok[8].data() + 8, h, 16);
  if (!number(tok[1], r.shift_positive) || !number(tok[3], r.shift_negative) ||
      !number(tok[5], r.excited_positive_s) || !number(tok[6], r.excited_negative_s) ||
      ec != std::errc() || end != tok[8].data() + 8) {
    return false;
  }
  a = r;
  curve_hash = h;
  return true;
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

bool schedule_weights(const Schedule& sc, const PoseInput& pose, ScheduleWeights& w) noexcept {
  if (sc.size == 0 || sc.size > kMaxSchedulePoints || !pose.valid) return false;
  for (const double a : pose.inclination_deg) {
    if (!std::isfinite(a)) return false;
  }
  // Inverse distance weighting (Shepard, power 2): a point the pose sits on (within 1e-3 deg)
  // takes it all (shared with any other point there).
  ScheduleWeights raw{};
  double w_sum = 0;
  bool exact = false;
  for (std::size_t i = 0; i < sc.size; ++i) {
    const SchedulePoint& q = sc.points[i];
    double d2 = 0;
    for (std::size_t a = 0; a < kPoseArms; ++a) {
      const double e = pose.inclination_deg[a] - q.inclination_deg[a];
      d2 += e * e;
    }
    if (pose.line_filled >= 0 && q.line_filled >= 0 && q.line_filled != pose.line_filled) {
      d2 += kScheduleFillDistanceDeg * kScheduleFillDistanceDeg;
    }
    const bool here = d2 < 1e-6;
    if (here && !exact) {  // the first exact point restarts the sums: only exact ones count
      exact = true;
      raw.fill(0);
      w_sum = 0;
    }
    if (exact && !here) continue;
    raw[i] = here ? 1.0 : 1.0 / d2;
    w_sum += raw[i];
  }
  if (!(w_sum > 0) || !std::isfinite(w_sum)) return false;
  for (std::size_t i = 0; i < kMaxSchedulePoints; ++i) w[i] = raw[i] / w_sum;
  return true;
}

bool schedule_values(const ControllerParams& p, const PoseInput& pose, double& c_N_per_m,
                     double& d_Ns_per_m) noexcept {
  const Schedule& sc = p.schedule;
  ScheduleWeights w{};
  if (!schedule_weights(sc, pose, w)) return false;
  // In log c and log d: a geometric mean, never outside the points' range.
  // Divided by the weights' own sum (1 but for rounding), so that equal values give that value.
  double lc = 0, ld = 0, w_sum = 0;
  for (std::size_t i = 0; i < sc.size; ++i) {
    if (w[i] == 0) continue;
    w_sum += w[i];
    lc += w[i] * std::log(sc.points[i].c_N_per_m);
    ld += w[i] * std::log(sc.points[i].d_Ns_per_m);
  }
  const double c = std::exp(lc / w_sum), d = std::exp(ld / w_sum);
  if (!std::isfinite(c) || !std::isfinite(d)) return false;
  c_N_per_m = std::clamp(c, p.c_min_N_per_m, p.c_max_N_per_m);
  d_Ns_per_m = std::clamp(d, p.d_min_Ns_per_m, p.d_max_Ns_per_m);
  return true;
}

bool schedule_gains(const ControllerParams& p, const PoseInput& pose, double& c_N_per_m,
                    double& d_Ns_per_m) noexcept {
  if (p.schedule_enabled < 0.5) return false;
  return schedule_values(p, pose, c_N_per_m, d_Ns_per_m);
}

DampingController::DampingController(const ControllerParams& params) : p_(params) {
  c_ = p_.c_N_per_m;
  d_ = p_.d_Ns_per_m;
}

void DampingController::set_params(const ControllerParams& params) { p_ = params; }

void DampingController::set_adaptation(const ValveAdaptation& learned) {
  adapt_ = ValveAdaptation{};
  const double limit = p_.valve_adapt_limit;
  if (std::isfinite(learned.shift_positive) && std::isfinite(learned.shift_negative)) {
    adapt_.shift_positive = std::clamp(learned.shift_positive, -limit, limit);
    adapt_.shift_negative = std::clamp(learned.shift_negative, -limit, limit);
  }
  adapt_.excited_positive_s = learned.excited_positive_s;
  adapt_.excited_negative_s = learned.excited_negative_s;
}

void DampingController::disengage() {
  active_ = false;
  play_init_ = false;
  jog_rate_ = 0;
}

void DampingController::engage(const Measurements& m, double c_N_per_m, double d_Ns_per_m) {
  active_ = true;
  c_ = c_N_per_m;
  d_ = d_Ns_per_m;
  // Bumpless: spring and preload carry exactly the present force, so v_set starts at 0.
  force_f_ = m.rod_force_N - ff_N_;
  // With the position hold the preload takes the static force and the spring starts relaxed: y0
  // is where the piston is held. Without it, the spring carries the force (y0 = y + F/c).
  preload_ = p_.position_hold_s > 0 ? force_f_ : 0.0;
  hold_rate_N_s_ = 0;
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
    u_last_ = 0;
    u_last_enabled_ = false;
    out.events = kEventNonFiniteInput;
    out.v_est_m_s = vel_.velocity_m_s();
    return out;
  }
  out.v_est_m_s = vel_.update(m.piston_position_m, dt, p_.velocity_filter_hz);
  adapt_valve(adapt_, p_, m, u_last_, u_last_enabled_, out.v_est_m_s, dt);
  u_last_ = 0;  // until a command is sent below
  u_last_enabled_ = false;
  out.valve_null_shift = adapt_.null_shift();
  out.valve_dead_band_shift = adapt_.dead_band_shift();
  // The delivery line's couple at C (issue 18): each stroke switch steps the concrete pressure,
  // and the couple it makes at the doglegs steps the rod force. The element ignores that part,
  // as the locked oil column does, and damps the boom's answer to it. The pressure is an outside
  // signal, so the element's impedance - its passivity - is unchanged. The blend fades it in and
  // out (a pump lost or heard again), never a step of v_set.
  if (cmd.line_pressure_valid && std::isfinite(cmd.concrete_pressure_Pa)) {
    ff_pressure_Pa_ = cmd.concrete_pressure_Pa;
  }
  const double fade = p_.parameter_slew_s > 0 ? std::min(1.0, dt / p_.parameter_slew_s) : 1.0;
  ff_blend_ = std::clamp(ff_blend_ + (cmd.line_pressure_valid ? fade : -fade), 0.0, 1.0);
  ff_N_ = ff_blend_ * p_.line_couple_N_per_Pa * ff_pressure_Pa_;
  const double f_element = m.rod_force_N - ff_N_;
  const double af = 1.0 - std::exp(-2 * std::numbers::pi * p_.force_filter_hz * dt);
  force_f_ += af * (f_element - force_f_);
  if (!active_ && !cmd.damping_on) force_f_ = f_element;

  if (!cmd.damping_on) {
    if (active_) disengage();
    out.spring_base_m = y0_;
    out.c_N_per_m = c_, out.d_Ns_per_m = d_;
    return out;  // hold: valve disabled, spool to neutral
  }
  // The set values: the schedule's at this pose, else the fixed ones.
  double c_set = p_.c_N_per_m, d_set = p_.d_Ns_per_m;
  out.scheduled = schedule_gains(p_, cmd.pose, c_set, d_set);
  if (!active_) engage(m, c_set, d_set);

  // c and d blend towards their set values; a change of c re-bases y0 so that the spring force
  // c*(y0 - y) is the same before and after the change. The same for the schedule's: a pose
  // lost or regained, or the boom moving, slews c and d, never steps them.
  const double k = p_.parameter_slew_s > 0 ? std::min(1.0, dt / p_.parameter_slew_s) : 1.0;
  const double c_new = c_ + k * (c_set - c_);
  y0_ = m.piston_position_m + c_ * (y0_ - m.piston_position_m) / c_new;
  c_ = c_new;
  d_ += k * (d_set - d_);

  // Position hold (issue 16): eq. 10 sees F - P, P the preload, a slow estimate of the static
  // force F_f. Mechanical impedance of the element, F = -Z(s) v, with P = H(s) F_f:
  //   Z(s) = (d + c/s) / (1 - H(s)).
  // Order 1 (the default), H = 1/(1 + sT):  Z = (d + c/s)(1 + 1/(sT)), Re Z(jw) = d - c/(w^2 T),
  //   passive above sqrt(c/(d T)): 0.09 Hz at the defaults (c 9.3e5, d 1.2e6, T 2.5 s), a decade
  //   below the damped boom's first mode (~0.4 Hz). It lags a ramp of the static force (the line
  //   filling while pumping) by T.
  // Order 2, H = (2 zeta w0 s + w0^2)/(s^2 + 2 zeta w0 s + w0^2), w0 = 1/T: a tracking loop with
  //   two integrators, so a ramp is followed without lag;
  //   Z = (d + c/s)(1 + 2 zeta w0/s + w0^2/s^2), Re Z(jw) = d - (d w0^2 + 2 zeta w0 c)/w^2,
  //   passive above sqrt(w0^2 + 2 zeta w0 c/d): 0.10 Hz at T 3.5 s, zeta 0.7. Not the default,
  //   for what the corners measured (README, "Position hold").
  // Below that edge it is a position servo on y0. Turning the hold on while engaged sets the
  // preload to the present force and moves y0 by the same amount in force, so v_set does not
  // jump; turning it off freezes the preload; changing the order keeps the preload (its rate
  // starts from 0).
  if (p_.position_hold_s > 0) {
    if (!hold_was_on_) {
      y0_ -= (force_f_ - preload_) / c_;
      preload_ = force_f_;
      hold_rate_N_s_ = 0;
    }
    if (p_.position_hold_order >= 1.5) {
      const double w0 = 1.0 / p_.position_hold_s, e = force_f_ - preload_;
      // Semi-implicit Euler: w0 * dt is 6e-4 at the defaults.
      hold_rate_N_s_ += dt * w0 * w0 * e;
      preload_ += dt * (2 * p_.position_hold_damping_ratio * w0 * e + hold_rate_N_s_);
    } else {
      hold_rate_N_s_ = 0;
      preload_ += (1.0 - std::exp(-dt / p_.position_hold_s)) * (force_f_ - preload_);
    }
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
  // The config's curve; its dead-band edges moved to where the adaptation found them when it is
  // applied (apply 1 and on).
  double u = invert_valve_curve(p_.valve_curve, opening, p_.opening_blend);
  if (p_.valve_adapt_apply >= 0.5 && p_.valve_adapt_time_constant_s > 0) {
    u += adaptation_shift(adapt_, opening, p_.opening_blend);
  }
  // The valve's play (issue 16 SS2): its metering edges follow the spool only after the spool
  // has moved back by the hysteresis h, so after each reversal the first h of command travel
  // does nothing. The command leads by h/2 the way it moves: the inverse of a play. Which way it
  // moves comes from a play of width hysteresis_blend on the command itself; the lead turns
  // over linearly within that travel. Off by default (valve_hysteresis = 0), for what the
  // corners measured (README, "Robust damping").
  const double m_cmd = u;  // where the curve wants the metering edge
  if (p_.valve_hysteresis > 0) {
    const double half_blend = 0.5 * p_.hysteresis_blend;
    if (!play_init_) play_ = m_cmd, play_init_ = true;
    play_ = std::clamp(play_, m_cmd - half_blend, m_cmd + half_blend);
    u += 0.5 * p_.valve_hysteresis * std::clamp((m_cmd - play_) / half_blend, -1.0, 1.0);
  }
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
  // The adaptation learns where the metering edges are: it is given the command they follow.
  u_last_ = std::clamp(m_cmd, -1.0, 1.0);
  u_last_enabled_ = !saturated;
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
