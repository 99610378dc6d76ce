// The valve adaptation (issue 16 SS3) on its own: a synthetic valve whose dead-band edges lie
// off the config's curve, driven through its dead band; what adapt_valve learns from the
// commands and the (filtered) motion they give.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "boomdamp/control/controller.hpp"

namespace boomdamp::control {
namespace {

constexpr double kDt = 0.002;

struct TrueValve {
  double shift_positive = 0, shift_negative = 0;  // edges against the config's curve
  double gain_positive = 1, gain_negative = 1;    // against the config's
  double pressure_swing_Pa = 0;                   // p_A's oscillation (the boom squeezing)
  double bulk_modulus_Pa = 1.4e9;
};

// The command sweeps through the dead band and out to +-0.1 at 0.5 Hz (a damping loop's
// typical reach); the piston moves with the flow the true valve passes, less what p_A's
// compression takes. Returns what was learned after `duration_s`.
ValveAdaptation learn(const ControllerParams& p, const TrueValve& tv, double duration_s,
                      double amplitude = 0.1, bool enabled = true) {
  ValveAdaptation a;
  VelocityEstimator vel;
  double y = 0.75, spool = 0;
  const Measurements base{170e3, y, 30e6, 10e6, 3e6};
  for (double t = 0; t < duration_s; t += kDt) {
    const double u = 0.005 + amplitude * std::sin(2 * std::numbers::pi * 0.5 * t);
    spool += (1 - std::exp(-kDt / 0.012)) * ((enabled ? u : 0.0) - spool);
    // The true valve: the config's curve with its edges moved and its gains scaled.
    const double shift = spool > 0.005 ? tv.shift_positive : tv.shift_negative;
    double opening = valve_curve_opening(p.valve_curve, spool - shift);
    opening *= opening > 0 ? tv.gain_positive : tv.gain_negative;
    Measurements m = base;
    m.pressure_A_Pa += tv.pressure_swing_Pa * std::sin(2 * std::numbers::pi * 0.8 * t);
    const double dpA = tv.pressure_swing_Pa * 2 * std::numbers::pi * 0.8 *
                       std::cos(2 * std::numbers::pi * 0.8 * t);
    const double dp = opening >= 0 ? m.supply_pressure_Pa - m.pressure_A_Pa
                                   : m.pressure_A_Pa - p.tank_pressure_Pa;
    const double q = p.valve_flow_coefficient * opening * std::sqrt(std::max(dp, 0.0));
    const double V_A = p.dead_volume_A_m3 + p.piston_area_m2 * y;
    y += kDt * (q - V_A / tv.bulk_modulus_Pa * dpA) / p.piston_area_m2;
    m.piston_position_m = y;
    const double v = vel.update(y, kDt, p.velocity_filter_hz);
    adapt_valve(a, p, m, enabled ? u : 0.0, enabled, v, kDt);
  }
  return a;
}

TEST(ValveAdaptation, LearnsShiftedEdges) {
  const ControllerParams p = default_params();
  TrueValve tv;
  tv.shift_positive = 0.012;
  tv.shift_negative = -0.008;  // a null +0.002, a dead band 0.010 wider per side
  const ValveAdaptation a = learn(p, tv, 60);
  EXPECT_NEAR(a.shift_positive, 0.012, 0.002);
  EXPECT_NEAR(a.shift_negative, -0.008, 0.002);
  EXPECT_NEAR(a.null_shift(), 0.002, 0.002);
  EXPECT_NEAR(a.dead_band_shift(), 0.010, 0.002);
  EXPECT_GT(a.excited_positive_s, 5.0);
  EXPECT_GT(a.excited_negative_s, 5.0);
}

TEST(ValveAdaptation, AGainErrorIsNotTakenForAShift) {
  // Edges where the config has them, the gains 10 % off either way: the fit's slope takes them.
  const ControllerParams p = default_params();
  TrueValve tv;
  tv.gain_positive = 1.1;
  tv.gain_negative = 0.9;
  const ValveAdaptation a = learn(p, tv, 60);
  EXPECT_NEAR(a.shift_positive, 0.0, 0.002);
  EXPECT_NEAR(a.shift_negative, 0.0, 0.002);
  EXPECT_LT(a.slope_positive, 0.0);  // a stronger edge needs less command per opening
  EXPECT_GT(a.slope_negative, 0.0);
}

TEST(ValveAdaptation, TheOilsCompressionIsNotFlow) {
  // p_A swinging +-2 MPa at the boom's frequency moves the piston ~6 mm/s with no flow. With the
  // compliance the config gives the edges are still found; a config that thought the oil rigid
  // (bulk modulus at its maximum, no dead volume) would be led off.
  ControllerParams p = default_params();
  TrueValve tv;
  tv.shift_positive = 0.01;
  tv.pressure_swing_Pa = 2e6;
  tv.bulk_modulus_Pa = p.oil_bulk_modulus_Pa;
  const ValveAdaptation a = learn(p, tv, 60);
  EXPECT_NEAR(a.shift_positive, 0.01, 0.002);
  EXPECT_NEAR(a.shift_negative, 0.0, 0.002);
  ControllerParams rigid = p;
  rigid.oil_bulk_modulus_Pa = 3e9;
  rigid.dead_volume_A_m3 = 0;
  rigid.dead_volume_B_m3 = 0;
  const ValveAdaptation b = learn(rigid, tv, 60);
  EXPECT_GT(std::abs(b.shift_positive - 0.01) + std::abs(b.shift_negative), 0.003);
}

TEST(ValveAdaptation, BoundedByTheLimit) {
  const ControllerParams p = default_params();
  TrueValve tv;
  tv.shift_positive = 0.06;
  tv.shift_negative = 0.06;
  const ValveAdaptation a = learn(p, tv, 60, 0.2);
  EXPECT_LE(a.shift_positive, p.valve_adapt_limit + 1e-12);
  EXPECT_LE(a.shift_negative, p.valve_adapt_limit + 1e-12);
  EXPECT_NEAR(a.shift_positive, p.valve_adapt_limit, 1e-9);
}

TEST(ValveAdaptation, FrozenWhileNotExcited) {
  const ControllerParams p = default_params();
  TrueValve tv;
  tv.shift_positive = 0.01;
  // The valve held: nothing is learned, however long.
  const ValveAdaptation held = learn(p, tv, 30, 0.1, false);
  EXPECT_EQ(held.shift_positive, 0.0);
  EXPECT_EQ(held.shift_negative, 0.0);
  EXPECT_EQ(held.excited_positive_s + held.excited_negative_s, 0.0);
  // Commands that stay inside the dead band move nothing: nothing is learned either.
  const ValveAdaptation inside = learn(p, tv, 30, 0.02);
  EXPECT_EQ(inside.shift_positive, 0.0);
  EXPECT_EQ(inside.shift_negative, 0.0);
  // Off (time constant 0): nothing is learned from a full sweep.
  ControllerParams off = p;
  off.valve_adapt_time_constant_s = 0;
  const ValveAdaptation none = learn(off, tv, 30);
  EXPECT_EQ(none.shift_positive, 0.0);
  EXPECT_EQ(none.excited_positive_s, 0.0);
}

TEST(ValveAdaptation, TheShiftIsContinuousThroughTheDeadBand) {
  ValveAdaptation a;
  a.shift_positive = 0.01;
  a.shift_negative = -0.004;
  const double blend = 0.002;
  EXPECT_DOUBLE_EQ(adaptation_shift(a, 0.5, blend), 0.01);
  EXPECT_DOUBLE_EQ(adaptation_shift(a, -0.5, blend), -0.004);
  EXPECT_DOUBLE_EQ(adaptation_shift(a, 0.0, blend), 0.003);
  double prev = adaptation_shift(a, -3 * blend, blend);
  for (double o = -3 * blend; o <= 3 * blend; o += blend / 50) {
    const double s = adaptation_shift(a, o, blend);
    EXPECT_LE(std::abs(s - prev), 0.014 / 100 + 1e-12) << o;
    EXPECT_GE(s, prev - 1e-15);  // monotonic: the inverse curve stays monotonic
    prev = s;
  }
}

TEST(ValveAdaptation, TheControllerAppliesAndKeepsWhatItLearned) {
  // The same force step, the same v_set: with the A->T edge known 0.01 lower the command is
  // 0.01 lower; disengaging keeps the estimate (the valve is the same valve), reset forgets it.
  ControllerParams p = default_params();
  p.parameter_slew_s = 0;
  p.position_hold_s = 0;
  p.integral_gain_1_per_s = 0;
  p.lead_time_s = 0;
  // The piston does not move in this test (v_est = 0): nothing is learned during it.
  p.valve_adapt_apply = 1;
  const Measurements rest{170e3, 0.75, 30e6, 10e6, 3e6};
  Measurements push = rest;
  push.rod_force_N = 200e3;  // v_set < 0: the A->T edge
  const auto command = [&](DampingController& ctl) {
    ctl.step(rest, {true, 0}, kDt);
    Output o{};
    for (int i = 0; i < 50; ++i) o = ctl.step(push, {true, 0}, kDt);
    return o;
  };
  DampingController plain_ctl(p);
  const Output a = command(plain_ctl);
  ValveAdaptation learned;
  learned.shift_negative = -0.01;
  learned.shift_positive = 0.004;
  DampingController adapted(p);
  adapted.set_adaptation(learned);
  const Output b = command(adapted);
  ASSERT_LT(a.v_set_m_s, -1e-3);
  EXPECT_NEAR(b.v_set_m_s, a.v_set_m_s, 1e-12);
  EXPECT_NEAR(b.valve_command - a.valve_command, -0.01, 1e-9);
  EXPECT_NEAR(b.valve_null_shift, -0.003, 1e-12);
  EXPECT_NEAR(b.valve_dead_band_shift, 0.007, 1e-12);
  adapted.disengage();
  adapted.step(rest, {false, 0}, kDt);
  EXPECT_EQ(adapted.adaptation().shift_negative, -0.01);
  EXPECT_EQ(adapted.adaptation().excited_negative_s, 0.0);
  // Switched off (time constant 0) or not applied: the config's curve as it is, the estimate
  // kept.
  for (const bool learn_off : {true, false}) {
    ControllerParams off = p;
    (learn_off ? off.valve_adapt_time_constant_s : off.valve_adapt_apply) = 0;
    adapted.set_params(off);
    adapted.disengage();
    EXPECT_NEAR(command(adapted).valve_command, a.valve_command, 1e-9);
    EXPECT_EQ(adapted.adaptation().shift_negative, -0.01);
  }
  adapted.set_params(p);
  adapted.disengage();
  adapted.reset_adaptation();
  EXPECT_EQ(adapted.adaptation().shift_negative, 0.0);
  EXPECT_NEAR(command(adapted).valve_command, a.valve_command, 1e-9);
}

TEST(ValveAdaptation, TheProposedCurveMovesTheEdges) {
  // The shipped curve (-1, -0.5, -0.03, 0.04, 0.5, 1): edges -0.03 and 0.04.
  const ValveCurve c = default_params().valve_curve;
  ValveAdaptation a;
  a.shift_positive = 0.012;
  a.shift_negative = -0.004;
  const ValveCurve q = proposed_valve_curve(c, a);
  ASSERT_EQ(q.size, c.size);
  EXPECT_NEAR(invert_valve_curve(q, 1e-9, 0.0), invert_valve_curve(c, 1e-9, 0.0) + 0.012, 1e-9);
  EXPECT_NEAR(invert_valve_curve(q, -1e-9, 0.0), invert_valve_curve(c, -1e-9, 0.0) - 0.004, 1e-9);
  EXPECT_EQ(q.command[0], c.command[0]);
  EXPECT_EQ(q.command[c.size - 1], c.command[c.size - 1]);
  for (std::size_t i = 0; i < q.size; ++i) EXPECT_EQ(q.opening[i], c.opening[i]);
  for (std::size_t i = 1; i < q.size; ++i) EXPECT_GT(q.command[i], q.command[i - 1]);
  // The proposal, read back by the config's rules, is a valid curve.
  ControllerParams p = default_params();
  p.valve_curve = q;
  EXPECT_EQ(validate(p), "");
  // Nothing learned: the config's curve.
  const ValveCurve same = proposed_valve_curve(c, ValveAdaptation{});
  for (std::size_t i = 0; i < c.size; ++i) EXPECT_EQ(same.command[i], c.command[i]);
}

}  // namespace
}  // namespace boomdamp::control
