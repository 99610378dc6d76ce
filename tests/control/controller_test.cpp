// The control core piece by piece: eq. 10, bumpless engage, parameter changes, spring-base jog,
// velocity estimate, the inverse valve curve, eqs. 14-17, anti-windup, non-finite handling.
#include "boomdamp/control/controller.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

namespace boomdamp::control {
namespace {

constexpr double kDt = 0.002;

Measurements at_rest(double force_N = 170e3, double y_m = 0.75) {
  return {force_N, y_m, 30e6, 10e6, 3e6};
}

ControllerParams plain() {
  ControllerParams p = default_params();
  p.parameter_slew_s = 0;  // tests of the law see c and d at once
  p.position_hold_s = 0;   // the seed's element; the position hold has its own tests
  p.lead_time_s = 0;
  p.integral_gain_1_per_s = 0;
  p.force_filter_hz = 250;
  return p;
}

TEST(SpringDamper, EngageIsBumpless) {
  DampingController ctl(plain());
  const Output off = ctl.step(at_rest(), {false, 0}, kDt);
  EXPECT_FALSE(off.valve_enable);
  EXPECT_EQ(off.valve_command, 0.0);
  const Output on = ctl.step(at_rest(), {true, 0}, kDt);
  EXPECT_TRUE(on.active);
  EXPECT_NEAR(on.v_set_m_s, 0.0, 1e-12);
  EXPECT_NEAR(on.spring_force_N, 170e3, 1e-6);
  EXPECT_NEAR(on.spring_base_m, 0.75 + 170e3 / plain().c_N_per_m, 1e-12);
}

TEST(SpringDamper, Eq10) {
  ControllerParams p = plain();
  p.force_filter_hz = 250;
  DampingController ctl(p);
  ctl.step(at_rest(), {true, 0}, kDt);
  // A force 10 kN above the spring's: the piston yields (retracts) at 10 kN / d.
  Output o{};
  for (int i = 0; i < 200; ++i) o = ctl.step(at_rest(180e3), {true, 0}, kDt);
  const double spring = p.c_N_per_m * (o.spring_base_m - 0.75);
  EXPECT_NEAR(o.v_set_m_s, -(180e3 - spring) / p.d_Ns_per_m, 1e-9);
  EXPECT_LT(o.v_set_m_s, 0);
  // The piston moved to where the spring carries the force: v_set returns to 0.
  const double y_eq = o.spring_base_m - 180e3 / p.c_N_per_m;
  o = ctl.step(at_rest(180e3, y_eq), {true, 0}, kDt);
  EXPECT_NEAR(o.v_set_m_s, 0.0, 1e-6);
}

TEST(SpringDamper, ChangingCKeepsTheSpringForce) {
  ControllerParams p = plain();
  p.parameter_slew_s = 0.5;
  DampingController ctl(p);
  ctl.step(at_rest(), {true, 0}, kDt);
  p.c_N_per_m *= 3;
  p.d_Ns_per_m *= 2;
  ctl.set_params(p);
  double worst_v = 0;
  Output o{};
  for (int i = 0; i < 2000; ++i) {  // 4 s: eight time constants of the blend
    o = ctl.step(at_rest(), {true, 0}, kDt);
    worst_v = std::max(worst_v, std::abs(o.v_set_m_s));
  }
  EXPECT_LT(worst_v, 1e-9);  // the boom at rest is not jolted
  EXPECT_NEAR(o.c_N_per_m, p.c_N_per_m, 0.01 * p.c_N_per_m);
  EXPECT_NEAR(o.d_Ns_per_m, p.d_Ns_per_m, 0.01 * p.d_Ns_per_m);
  EXPECT_NEAR(o.spring_force_N, 170e3, 1e-3);
}

TEST(SpringDamper, DChangeIsSlewed) {
  ControllerParams p = plain();
  p.parameter_slew_s = 0.5;
  DampingController ctl(p);
  ctl.step(at_rest(), {true, 0}, kDt);
  const double d0 = p.d_Ns_per_m;
  p.d_Ns_per_m = 2 * d0;
  ctl.set_params(p);
  const Output o = ctl.step(at_rest(), {true, 0}, kDt);
  EXPECT_LT(o.d_Ns_per_m - d0, 0.01 * d0);  // one cycle moves it by dt/slew only
  EXPECT_GT(o.d_Ns_per_m, d0);
}

TEST(SpringDamper, JogIsRateAndAccelerationLimited) {
  ControllerParams p = plain();
  DampingController ctl(p);
  ctl.step(at_rest(), {true, 0}, kDt);
  double y0_prev = ctl.step(at_rest(), {true, 0}, kDt).spring_base_m;
  double rate_prev = 0, max_rate = 0, max_accel = 0;
  for (int i = 0; i < 2000; ++i) {
    const Output o = ctl.step(at_rest(), {true, 1.0}, kDt);  // operator asks far too much
    const double rate = (o.spring_base_m - y0_prev) / kDt;
    max_rate = std::max(max_rate, rate);
    max_accel = std::max(max_accel, std::abs(rate - rate_prev) / kDt);
    y0_prev = o.spring_base_m, rate_prev = rate;
  }
  EXPECT_NEAR(max_rate, p.jog_rate_max_m_s, 1e-9);
  EXPECT_LE(max_accel, p.jog_accel_m_s2 * 1.0001);
}

TEST(SpringDamper, MotionStopHaltsTheSpringBaseInOneCycleAReleaseRamps) {
  ControllerParams p = plain();
  const auto jog_at_full_rate = [&](DampingController& ctl) {
    ctl.step(at_rest(), {true, 0}, kDt);
    for (int i = 0; i < 1000; ++i) ctl.step(at_rest(), {true, p.jog_rate_max_m_s}, kDt);
    return ctl.step(at_rest(), {true, p.jog_rate_max_m_s}, kDt).spring_base_m;
  };
  DampingController stopped(p);
  const double y_stop = jog_at_full_rate(stopped);
  const Output o1 = stopped.step(at_rest(), {true, 0, true}, kDt);
  const Output o2 = stopped.step(at_rest(), {true, 0, true}, kDt);
  EXPECT_EQ(o1.spring_base_m, y_stop);  // stands still in the cycle of the stop
  EXPECT_EQ(o2.spring_base_m, y_stop);
  // Re-armed and jogged again: it ramps up from rest as any jog does.
  const Output o3 = stopped.step(at_rest(), {true, p.jog_rate_max_m_s}, kDt);
  EXPECT_NEAR((o3.spring_base_m - y_stop) / kDt, p.jog_accel_m_s2 * kDt, 1e-9);

  DampingController released(p);
  const double y_rel = jog_at_full_rate(released);
  const Output r1 = released.step(at_rest(), {true, 0}, kDt);
  EXPECT_GT(r1.spring_base_m, y_rel);  // still moving: the ramp of a released jog
  EXPECT_NEAR((r1.spring_base_m - y_rel) / kDt, p.jog_rate_max_m_s - p.jog_accel_m_s2 * kDt, 1e-9);
}

TEST(SpringDamper, JogStopsAtTheStrokeRange) {
  ControllerParams p = plain();
  DampingController ctl(p);
  ctl.step(at_rest(), {true, 0}, kDt);
  Output o{};
  uint32_t events = 0;
  for (int i = 0; i < 60 * 500; ++i) {
    o = ctl.step(at_rest(), {true, 0.05}, kDt);
    events |= o.events;
  }
  EXPECT_TRUE(events & kEventJogLimited);
  // The spring's rest position stays out of the end zone.
  EXPECT_LE(o.spring_base_m - 170e3 / p.c_N_per_m, p.stroke_m - p.end_zone_m + 1e-9);
}

TEST(SpringDamper, SpeedAndEndZoneLimits) {
  ControllerParams p = plain();
  DampingController ctl(p);
  ctl.step(at_rest(), {true, 0}, kDt);
  Output o = ctl.step(at_rest(170e3 - 1e6), {true, 0}, kDt);  // a huge pull: extend fast
  EXPECT_NEAR(o.v_set_m_s, p.max_piston_speed_m_s, 1e-12);
  EXPECT_TRUE(o.events & kEventSpeedLimited);
  // Near the extended end the allowed speed falls linearly to zero.
  DampingController near_end(p);
  const double y = p.stroke_m - 0.25 * p.end_zone_m;
  near_end.step(at_rest(170e3, y), {true, 0}, kDt);
  o = near_end.step(at_rest(170e3 - 1e6, y), {true, 0}, kDt);
  EXPECT_NEAR(o.v_set_m_s, 0.25 * p.max_piston_speed_m_s, 1e-9);
  EXPECT_TRUE(o.events & kEventEndZone);
  o = near_end.step(at_rest(170e3 + 1e6, y), {true, 0}, kDt);  // away from the end: full speed
  EXPECT_NEAR(o.v_set_m_s, -p.max_piston_speed_m_s, 1e-9);
}

TEST(SpringDamper, DisengageHolds) {
  DampingController ctl(plain());
  ctl.step(at_rest(), {true, 0}, kDt);
  ctl.step(at_rest(175e3), {true, 0}, kDt);
  const Output o = ctl.step(at_rest(175e3), {false, 0}, kDt);
  EXPECT_FALSE(o.valve_enable);
  EXPECT_EQ(o.valve_command, 0.0);
  EXPECT_FALSE(ctl.active());
}

// The position hold (issue 16): eq. 10 on F - preload, the preload a slow estimate of F. These
// tests are of order 1 (a low-pass); order 2 has its own below.
ControllerParams held(double hold_s = 2.5) {
  ControllerParams p = plain();
  p.position_hold_s = hold_s;
  p.position_hold_order = 1;
  return p;
}

// The piston follows v_set exactly (an ideal actuator) under a force the test prescribes.
struct IdealPiston {
  double y_m = 0.75;
  template <class ForceAt>
  Output run(DampingController& ctl, double t0_s, double t1_s, ForceAt force_at) {
    Output o{};
    for (double t = t0_s; t < t1_s; t += kDt) {
      o = ctl.step(at_rest(force_at(t), y_m), {true, 0}, kDt);
      y_m += o.v_set_m_s * kDt;
    }
    return o;
  }
};

TEST(PositionHold, EngageIsBumplessAndTheSpringStartsRelaxed) {
  DampingController ctl(held());
  const Output on = ctl.step(at_rest(), {true, 0}, kDt);
  EXPECT_NEAR(on.v_set_m_s, 0.0, 1e-12);
  EXPECT_NEAR(on.preload_N, 170e3, 1e-6);
  EXPECT_NEAR(on.spring_force_N, 0.0, 1e-6);
  EXPECT_NEAR(on.spring_base_m, 0.75, 1e-12);  // y0 is where the piston is held
}

TEST(PositionHold, ASlowLoadStepYieldsThenReturns) {
  // A 10 kN step of the static force (the hose filling): the seed's element settles dF/c = 10.8
  // mm away and stays; with the hold the piston yields as much at first (same spring, same
  // damper at the step) and comes back.
  const auto step = [](double t) { return t < 1.0 ? 170e3 : 180e3; };
  DampingController seed(plain()), hold(held());
  IdealPiston ys, yh;
  ys.run(seed, 0, 1.0, step);
  yh.run(hold, 0, 1.0, step);
  ys.run(seed, 1.0, 3.0, step);
  yh.run(hold, 1.0, 3.0, step);
  const double sag = 10e3 / plain().c_N_per_m;
  EXPECT_LT(ys.y_m, 0.75 - 0.7 * sag);
  EXPECT_LT(yh.y_m, 0.75 - 0.2 * sag);  // it does yield: the element is still soft at first
  ys.run(seed, 3.0, 11.0, step);
  const Output o = yh.run(hold, 3.0, 11.0, step);
  EXPECT_NEAR(ys.y_m, 0.75 - sag, 0.02 * sag);
  // 10 s after the step: the exponential tail of the analysis in controller.cpp, < 5 % of sag.
  EXPECT_GT(yh.y_m, 0.75 - 0.05 * sag);
  EXPECT_NEAR(o.preload_N, 180e3, 0.05 * 10e3);
  yh.run(hold, 11.0, 30.0, step);
  EXPECT_NEAR(yh.y_m, 0.75, 1e-4 * sag);
}

// Work the boom does on the element over whole periods of a force oscillation around the static
// force: > 0 is energy taken out of the boom (passive), < 0 put in.
double work_into_element_J(const ControllerParams& p, double f_hz) {
  DampingController ctl(p);
  IdealPiston y;
  const double period = 1.0 / f_hz, amp = 5e3;
  const auto force = [&](double t) {
    return 170e3 + amp * std::sin(2 * std::numbers::pi * t / period);
  };
  y.run(ctl, 0, 4 * period, force);  // transient out
  double work = 0;
  for (double t = 4 * period; t < 8 * period; t += kDt) {
    const Output o = ctl.step(at_rest(force(t), y.y_m), {true, 0}, kDt);
    work += force(t) * -o.v_set_m_s * kDt;  // the rod retracts (v < 0) under a pushing force
    y.y_m += o.v_set_m_s * kDt;
  }
  return work;
}

TEST(PositionHold, PassiveAboveSqrtCOverDTAndAServoBelow) {
  const ControllerParams p = held();
  const double f_p =
      std::sqrt(p.c_N_per_m / (p.d_Ns_per_m * p.position_hold_s)) / (2 * std::numbers::pi);
  EXPECT_NEAR(f_p, 0.089, 0.002);
  // At the damped boom's first mode and at the undamped one it takes energy out, as the seed's
  // element does (and nearly as much: the washout's phase lead at 0.4 Hz is 9 degrees).
  for (const double f : {0.4, 0.8, 3.0}) {
    const double w_hold = work_into_element_J(p, f), w_seed = work_into_element_J(plain(), f);
    EXPECT_GT(w_hold, 0) << f << " Hz";
    EXPECT_GT(w_hold, 0.85 * w_seed) << f << " Hz";
  }
  // Well below f_p it is a position servo and puts energy in: the price of holding position.
  EXPECT_LT(work_into_element_J(p, 0.3 * f_p), 0);
  EXPECT_GT(work_into_element_J(plain(), 0.3 * f_p), 0);
}

TEST(PositionHold, TurningItOnOrOffWhileEngagedDoesNotJumpVSet) {
  ControllerParams p = plain();
  DampingController ctl(p);
  IdealPiston y;
  const auto force = [](double t) {
    return 170e3 + 4e3 * std::sin(2 * std::numbers::pi * 0.5 * t);
  };
  Output before = y.run(ctl, 0, 1.3, force);
  p.position_hold_s = 2.5;
  ctl.set_params(p);
  Output after = ctl.step(at_rest(force(1.3), y.y_m), {true, 0}, kDt);
  // One cycle of the force's own change, no more.
  EXPECT_NEAR(after.v_set_m_s, before.v_set_m_s, 2e-4);
  EXPECT_NEAR(after.preload_N, force(1.3), 50);
  before = y.run(ctl, 1.3 + kDt, 5.0, force);
  p.position_hold_s = 0;
  ctl.set_params(p);
  after = ctl.step(at_rest(force(5.0), y.y_m), {true, 0}, kDt);
  EXPECT_NEAR(after.v_set_m_s, before.v_set_m_s, 2e-4);
  EXPECT_DOUBLE_EQ(after.preload_N, before.preload_N);  // frozen
}

// Order 2 (the default): a tracking loop that follows a ramp of the static force without lag,
// where order 1 lags it by its time constant.
ControllerParams held2() {
  ControllerParams p = plain();
  p.position_hold_s = 3.5;
  p.position_hold_order = 2;
  p.position_hold_damping_ratio = 0.7;
  return p;
}

TEST(PositionHoldOrder2, FollowsARisingLoadWithoutLag) {
  // The line filling: the static force rises at 0.5 kN/s for 40 s.
  const auto ramp = [](double t) { return 170e3 + 500.0 * std::min(t, 40.0); };
  DampingController one(held(3.5)), two(held2());
  IdealPiston y1, y2;
  const Output o1 = y1.run(one, 0, 39.0, ramp);
  const Output o2 = y2.run(two, 0, 39.0, ramp);
  // Order 1 lags by T * rate = 1.75 kN, and the piston sags that through the spring.
  EXPECT_NEAR(ramp(39.0) - o1.preload_N, 3.5 * 500.0, 100.0);
  EXPECT_NEAR(y1.y_m, 0.75 - 3.5 * 500.0 / plain().c_N_per_m, 2e-4);
  // Order 2 follows it: no lag, the piston where it was.
  EXPECT_LT(std::abs(ramp(39.0) - o2.preload_N), 30.0);
  EXPECT_NEAR(y2.y_m, 0.75, 5e-5);
  // And after the ramp it settles on the new force.
  const Output end = y2.run(two, 39.0, 80.0, ramp);
  EXPECT_NEAR(end.preload_N, ramp(80.0), 20.0);
  EXPECT_NEAR(y2.y_m, 0.75, 5e-5);
}

TEST(PositionHoldOrder2, PassiveAboveItsEdgeAndAServoBelow) {
  const ControllerParams p = held2();
  const double w0 = 1.0 / p.position_hold_s;
  const double f_p =
      std::sqrt(w0 * w0 + 2 * p.position_hold_damping_ratio * w0 * p.c_N_per_m / p.d_Ns_per_m) /
      (2 * std::numbers::pi);
  EXPECT_NEAR(f_p, 0.0996, 0.002);
  for (const double f : {0.4, 0.8, 3.0}) {
    const double w_hold = work_into_element_J(p, f), w_seed = work_into_element_J(plain(), f);
    EXPECT_GT(w_hold, 0) << f << " Hz";
    EXPECT_GT(w_hold, 0.75 * w_seed) << f << " Hz";
  }
  EXPECT_LT(work_into_element_J(p, 0.3 * f_p), 0);
}

TEST(PositionHoldOrder2, ChangingTheOrderWhileEngagedDoesNotJumpVSet) {
  ControllerParams p = held(3.5);
  DampingController ctl(p);
  IdealPiston y;
  const auto force = [](double t) {
    return 170e3 + 300.0 * t + 4e3 * std::sin(2 * std::numbers::pi * 0.5 * t);
  };
  Output before = y.run(ctl, 0, 3.3, force);
  p.position_hold_order = 2;
  ctl.set_params(p);
  Output after = ctl.step(at_rest(force(3.3), y.y_m), {true, 0}, kDt);
  EXPECT_NEAR(after.v_set_m_s, before.v_set_m_s, 2e-4);
  before = y.run(ctl, 3.3 + kDt, 9.0, force);
  p.position_hold_order = 1;
  ctl.set_params(p);
  after = ctl.step(at_rest(force(9.0), y.y_m), {true, 0}, kDt);
  EXPECT_NEAR(after.v_set_m_s, before.v_set_m_s, 2e-4);
}

TEST(PositionHold, JogMovesTheHeldPosition) {
  ControllerParams p = held();
  DampingController ctl(p);
  double y = 0.75;
  Output o{};
  for (int i = 0; i < 5000; ++i) {  // 5 s jog out at 0.02 m/s, then 5 s still
    o = ctl.step(at_rest(170e3, y), {true, i < 2500 ? 0.02 : 0.0}, kDt);
    y += o.v_set_m_s * kDt;
  }
  EXPECT_NEAR(o.spring_base_m, 0.75 + 0.02 * 5.0, 0.005);
  EXPECT_NEAR(y, o.spring_base_m, 2e-3);  // the piston is where y0 is: no offset of F/c
}

// Issue 18: the delivery line's couple at C, fed forward from PUMP_STATE's concrete pressure.
Commands pumping(double pressure_Pa, bool heard = true) {
  Commands c{true, 0};
  c.line_pressure_valid = heard;
  c.concrete_pressure_Pa = pressure_Pa;
  return c;
}

TEST(LineCoupleFeedForward, TheCouplesForceDoesNotMoveThePiston) {
  for (const double k : {0.0, 2e-3}) {
    ControllerParams p = plain();
    p.line_couple_N_per_Pa = k;
    DampingController ctl(p);
    ctl.step(at_rest(180e3), pumping(5e6), kDt);
    // A stroke switch: the pressure 5 -> 6.5 MPa, and the rod force by the couple it makes.
    Output o{};
    for (int i = 0; i < 50; ++i) o = ctl.step(at_rest(183e3), pumping(6.5e6), kDt);
    if (k == 0) {
      EXPECT_NEAR(o.v_set_m_s, -3e3 / p.d_Ns_per_m, 1e-6);  // the seed's element yields
    } else {
      EXPECT_NEAR(o.v_set_m_s, 0.0, 1e-9);  // the couple is taken out
    }
    // A force that is not the couple's still moves it, at the seed's eq. 10.
    for (int i = 0; i < 50; ++i) o = ctl.step(at_rest(193e3), pumping(6.5e6), kDt);
    EXPECT_NEAR(o.v_set_m_s, -(10e3 + (k == 0 ? 3e3 : 0.0)) / p.d_Ns_per_m, 1e-6);
  }
}

TEST(LineCoupleFeedForward, ThePumpLostFadesItOutWithoutAStep) {
  ControllerParams p = plain();
  p.line_couple_N_per_Pa = 2e-3;
  p.parameter_slew_s = 0.5;
  DampingController ctl(p);
  // The pump heard before damping is switched on (the loop steps the law every cycle): the
  // feed-forward has faded in by the time it engages.
  Commands standby = pumping(6.5e6);
  standby.damping_on = false;
  for (int i = 0; i < 300; ++i) ctl.step(at_rest(183e3), standby, kDt);
  Output o{};
  for (int i = 0; i < 100; ++i) o = ctl.step(at_rest(183e3), pumping(6.5e6), kDt);
  EXPECT_NEAR(o.v_set_m_s, 0.0, 1e-9);
  // PUMP_STATE lost: the 13 kN of feed-forward fade out over the slew time, v_set never steps.
  double prev = o.v_set_m_s, max_step = 0;
  for (int i = 0; i < 400; ++i) {
    o = ctl.step(at_rest(183e3), pumping(0, false), kDt);
    max_step = std::max(max_step, std::abs(o.v_set_m_s - prev));
    prev = o.v_set_m_s;
  }
  EXPECT_LT(max_step, 13e3 / p.d_Ns_per_m * kDt / 0.5 * 1.01);
  // Faded out: the element sees the whole force (the spring takes it up as the piston yields).
  EXPECT_LT(o.v_set_m_s, -1e-4);
}

TEST(VelocityEstimator, FollowsARampAndRejectsQuantisation) {
  VelocityEstimator est;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> jitter(-0.5, 0.5);
  double worst = 0;
  for (int i = 0; i < 2000; ++i) {
    const double t = i * kDt;
    const double y = 0.75 + 0.05 * std::sin(2 * std::numbers::pi * 0.5 * t);
    const double quantised = std::round(y / 1e-5 + jitter(rng)) * 1e-5;  // 10 um encoder
    const double v = est.update(quantised, kDt, 25);
    const double truth =
        0.05 * 2 * std::numbers::pi * 0.5 * std::cos(2 * std::numbers::pi * 0.5 * t);
    if (t > 0.5) worst = std::max(worst, std::abs(v - truth));
  }
  // Raw differences of a 10 um encoder at 2 ms jitter by 5 mm/s. The estimate lags by
  // 2/(2 pi 25 Hz) = 13 ms, 4 % of this 0.5 Hz sine's 157 mm/s; noise adds little on top.
  EXPECT_LT(worst, 0.05 * 0.157);
  // A constant speed is estimated within 1 % once the filter has settled (what is left is the
  // ripple of the sampled staircase inside the filter).
  VelocityEstimator ramp;
  double v = 0;
  for (int i = 0; i < 500; ++i) v = ramp.update(0.5 + 0.02 * i * kDt, kDt, 25);
  EXPECT_NEAR(v, 0.02, 0.01 * 0.02);
}

TEST(VelocityController, OpeningFollowsEqs14To17) {
  ControllerParams p = plain();
  const Measurements m = at_rest();
  const double v = 0.05;
  EXPECT_NEAR(opening_for_velocity(p, v, m),
              p.piston_area_m2 * v / (p.valve_flow_coefficient * std::sqrt(30e6 - 10e6)), 1e-12);
  EXPECT_NEAR(
      opening_for_velocity(p, -v, m),
      -p.piston_area_m2 * v / (p.valve_flow_coefficient * std::sqrt(10e6 - p.tank_pressure_Pa)),
      1e-12);
  p.pressure_side_B = 1;
  const double AB = p.piston_area_m2 / p.area_ratio;
  EXPECT_NEAR(opening_for_velocity(p, v, m),
              AB * v / (p.valve_flow_coefficient * std::sqrt(3e6 - p.tank_pressure_Pa)), 1e-12);
  EXPECT_NEAR(opening_for_velocity(p, -v, m),
              -AB * v / (p.valve_flow_coefficient * std::sqrt(30e6 - 3e6)), 1e-12);
  // A stalled drop does not blow up: the floor applies.
  const Measurements stall{0, 0.75, 30e6, 30e6, 0};
  EXPECT_TRUE(std::isfinite(opening_for_velocity(p, v, stall)));
}

TEST(ValveCurve, InverseUndoesTheMeasuredCurve) {
  const ControllerParams p = default_params();
  // Inside the bench curve's reach: openings -0.8745 .. 1.0247 (assets/config/boomdampd.toml).
  for (double o = -0.87; o <= 1.02; o += 0.01) {
    if (std::abs(o) < 0.011) continue;
    const double u = invert_valve_curve(p.valve_curve, o, 0.01);
    EXPECT_NEAR(valve_curve_opening(p.valve_curve, u), o, 1e-9) << o;
  }
  // The dead band is jumped: a tiny positive opening needs the band's upper edge.
  EXPECT_NEAR(invert_valve_curve(p.valve_curve, 1e-6, 0), 0.04, 1e-4);
  EXPECT_NEAR(invert_valve_curve(p.valve_curve, -1e-6, 0), -0.03, 1e-4);
}

TEST(ValveCurve, BlendKeepsTheCommandContinuous) {
  const ControllerParams p = default_params();
  double prev = invert_valve_curve(p.valve_curve, -0.05, 0.02);
  for (double o = -0.05; o <= 0.05; o += 1e-4) {
    const double u = invert_valve_curve(p.valve_curve, o, 0.02);
    EXPECT_LT(std::abs(u - prev), 0.01) << o;
    EXPECT_GE(u, prev - 1e-12);  // monotone
    prev = u;
  }
}

// Issue 16 SS2: the valve's play. The command leads by half of it in the direction it moves, and
// turns over within hysteresis_blend of travel after a reversal; without it, bit for bit the
// command of before.
TEST(VelocityController, TheCommandLeadsThroughTheValvesPlay) {
  ControllerParams p = plain();
  ControllerParams q = p;
  q.valve_hysteresis = 0.01;
  q.hysteresis_blend = 0.002;
  DampingController plain_ctl(p), led(q);
  const double h = q.valve_hysteresis, blend = q.hysteresis_blend;
  double prev_diff = 0, prev_u = 0, turn_u = 0;
  int direction = 0, full_up = 0, full_down = 0;
  for (int i = 0; i < 2000; ++i) {
    // A force swing of +-20 kN at 0.5 Hz: v_set (and the command) swings +-17 mm/s.
    const double t = i * kDt;
    const Measurements m = at_rest(170e3 + 20e3 * std::sin(2 * std::numbers::pi * 0.5 * t));
    const Output a = plain_ctl.step(m, {true, 0}, kDt);
    const Output b = led.step(m, {true, 0}, kDt);
    ASSERT_TRUE(b.valve_enable);
    const double u = a.valve_command, diff = b.valve_command - u;
    if (i > 0) {
      // The lead is a play's inverse: it changes by at most h/blend per unit of command travel.
      EXPECT_LE(std::abs(diff - prev_diff), h / blend * std::abs(u - prev_u) + 1e-12) << t;
      const int d = u > prev_u ? 1 : (u < prev_u ? -1 : direction);
      if (d != direction) turn_u = prev_u, direction = d;
      // More than the blend past the last turning point: the full h/2, the way the command moves.
      if (std::abs(u - turn_u) > blend + 1e-9) {
        EXPECT_NEAR(diff, 0.5 * h * direction, 1e-12) << t;
        (direction > 0 ? full_up : full_down)++;
      }
      EXPECT_LE(std::abs(diff), 0.5 * h + 1e-12);
    }
    prev_diff = diff;
    prev_u = u;
  }
  EXPECT_GT(full_up, 100);
  EXPECT_GT(full_down, 100);
  // Off: the same command as a controller that never heard of it.
  ControllerParams r = p;
  r.valve_hysteresis = 0;
  r.hysteresis_blend = 0.05;
  DampingController off(r), ref(p);
  for (int i = 0; i < 500; ++i) {
    const Measurements m = at_rest(170e3 + 20e3 * std::sin(0.01 * i));
    EXPECT_EQ(off.step(m, {true, 0}, kDt).valve_command, ref.step(m, {true, 0}, kDt).valve_command);
  }
}

TEST(VelocityController, IntegralIsBoundedWhenSaturated) {
  ControllerParams p = plain();
  p.integral_gain_1_per_s = 20;
  DampingController ctl(p);
  // Low supply pressure: the valve cannot reach the asked speed.
  const Measurements weak{170e3, 0.75, 12e6, 10e6, 3e6};
  ctl.step(weak, {true, 0}, kDt);
  // The piston is stuck (y constant) while the law asks to extend at full speed.
  Output o{};
  uint32_t events = 0;
  Measurements pull = weak;
  pull.rod_force_N = 170e3 - 1e6;
  for (int i = 0; i < 5000; ++i) {
    o = ctl.step(pull, {true, 0}, kDt);
    events |= o.events;
  }
  EXPECT_TRUE(events & kEventValveSaturated);
  EXPECT_LE(o.valve_command, 1.0);
  // Released: the command comes back at once instead of unwinding seconds of error.
  Measurements released = weak;
  released.rod_force_N = o.spring_force_N;
  o = ctl.step(released, {true, 0}, kDt);
  EXPECT_LT(std::abs(o.valve_command), 0.9);
}

TEST(SafeOutputs, NonFiniteInputHolds) {
  DampingController ctl(plain());
  ctl.step(at_rest(), {true, 0}, kDt);
  Measurements m = at_rest();
  m.pressure_A_Pa = std::nan("");
  const Output o = ctl.step(m, {true, 0}, kDt);
  EXPECT_FALSE(o.valve_enable);
  EXPECT_EQ(o.valve_command, 0.0);
  EXPECT_TRUE(o.events & kEventNonFiniteInput);
  EXPECT_FALSE(ctl.active());
}

TEST(SafeOutputs, NonFiniteOutputBecomesZero) {
  ControllerParams p = plain();
  p.min_pressure_drop_Pa = 0;  // let the inverse divide by zero: 0/0 at v = 0
  DampingController ctl(p);
  const Measurements stall{170e3, 0.75, 10e6, 10e6, 3e6};
  const Output o = ctl.step(stall, {true, 0}, kDt);
  EXPECT_TRUE(o.events & kEventNonFiniteOutput);
  EXPECT_EQ(o.valve_command, 0.0);
  EXPECT_FALSE(o.valve_enable);
}

// DEGRADED sensing: the force from the pressures, or p_A from the gauges (issue 19 §3).
TEST(DegradedMeasurements, ForceFromThePressuresLessSealFriction) {
  ControllerParams p = default_params();
  p.piston_area_m2 = 0.02;
  p.area_ratio = 2.0;
  p.seal_friction_N = 1000;
  Measurements m;
  m.rod_force_N = 5e3;  // the gauges' stuck value: not used
  m.pressure_A_Pa = 10e6;
  m.pressure_B_Pa = 3e6;
  m.supply_pressure_Pa = 30e6;
  TrustedPressures t;
  // 10 MPa * 0.02 - 3 MPa * 0.01 = 170 kN; the seals take 1 kN against the motion.
  EXPECT_NEAR(degraded_measurements(m, Sensing::kNoGauge, p, 0.05, t).rod_force_N, 169e3, 1);
  EXPECT_NEAR(degraded_measurements(m, Sensing::kNoGauge, p, -0.05, t).rod_force_N, 171e3, 1);
  EXPECT_NEAR(degraded_measurements(m, Sensing::kNoGauge, p, 0.0, t).rod_force_N, 170e3, 1);
  EXPECT_DOUBLE_EQ(degraded_measurements(m, Sensing::kNoGauge, p, 0.0, t).pressure_A_Pa, 10e6);
  const Measurements both = degraded_measurements(m, Sensing::kBoth, p, 0.0, t);
  EXPECT_DOUBLE_EQ(both.rod_force_N, 5e3);
}

TEST(DegradedMeasurements, PressuresFromTheGaugesWithTheLastTrustedOnes) {
  ControllerParams p = default_params();
  p.piston_area_m2 = 0.02;
  p.area_ratio = 2.0;
  Measurements m;
  m.rod_force_N = 170e3;
  m.supply_pressure_Pa = 30e6;
  m.pressure_B_Pa = 3e6;
  m.pressure_A_Pa = 10e6;
  TrustedPressures t;
  // Nothing trusted yet: p_B = tank, p0 a margin above p_A.
  Measurements g = degraded_measurements(m, Sensing::kNoPressures, p, 0.0, t);
  EXPECT_DOUBLE_EQ(g.pressure_B_Pa, p.tank_pressure_Pa);
  EXPECT_NEAR(g.pressure_A_Pa, (170e3 + p.tank_pressure_Pa * 0.01) / 0.02, 1);
  EXPECT_NEAR(g.supply_pressure_Pa, g.pressure_A_Pa + 2 * p.min_pressure_drop_Pa, 1);
  // Two cycles with both sources: the first sample becomes trusted in the second.
  degraded_measurements(m, Sensing::kBoth, p, 0.0, t);
  EXPECT_FALSE(t.valid);
  degraded_measurements(m, Sensing::kBoth, p, 0.0, t);
  EXPECT_TRUE(t.valid);
  // The sample that made the supervisor drop the pressures is never kept: it arrives in the
  // last kBoth cycle, and the next cycle is already kNoPressures.
  Measurements bad = m;
  bad.supply_pressure_Pa = 65e6;
  bad.pressure_B_Pa = 0;
  degraded_measurements(bad, Sensing::kBoth, p, 0.0, t);
  g = degraded_measurements(bad, Sensing::kNoPressures, p, 0.0, t);
  EXPECT_DOUBLE_EQ(g.supply_pressure_Pa, 30e6);
  EXPECT_DOUBLE_EQ(g.pressure_B_Pa, 3e6);
  EXPECT_NEAR(g.pressure_A_Pa, (170e3 + 3e6 * 0.01) / 0.02, 1);  // = 10 MPa, as measured
  EXPECT_DOUBLE_EQ(g.rod_force_N, 170e3);
  EXPECT_GT(opening_for_velocity(p, 0.01, g), 0);
}

}  // namespace
}  // namespace boomdamp::control
