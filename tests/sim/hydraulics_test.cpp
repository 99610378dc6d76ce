// The cylinder and valve alone (bench mode): steady piston velocity at a constant valve opening
// against the inverse of seed eqs. 14/15, and chamber pressures that stay physical.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "boomdamp/sim/plant.hpp"

namespace boomdamp::sim {
namespace {

const std::string kAssets = BOOMDAMP_ASSETS;

struct Steady {
  double velocity_m_s, p_A_Pa, p_B_Pa, opening, p_min_Pa, p_max_Pa;
};

Steady run_bench(double command) {
  // The valve law alone: fed from an ideal pressure source, straight into the chambers (the
  // counterbalance valves and the finite pump have their own tests below).
  PlantConfig p = load_plant(kAssets + "/plants/default.toml");
  p.cylinder->counterbalance.enabled = false;
  p.cylinder->supply_flow_max_m3_s = 0;
  // The Stribeck drop sets the 150 kg sled on its oil spring into stick-slip at low speed: real,
  // but not the valve law this checks (SealFriction below has it).
  p.cylinder->stribeck_friction_N = 0;
  PlantOptions opt;
  opt.bench = true;
  Plant plant(p, opt);
  PlantInputs in;
  in.valve_enable = true;
  in.valve_command = command;
  double p_min = 1e300, p_max = -1e300;
  for (int i = 0; i < 400; ++i) {  // 0.8 s: spool and pressures settle in < 0.3 s
    plant.step(0.002, in);
    const Truth t = plant.truth();
    p_min = std::min({p_min, t.p_A_Pa, t.p_B_Pa});
    p_max = std::max({p_max, t.p_A_Pa, t.p_B_Pa});
  }
  const Truth t = plant.truth();
  return {t.piston_velocity_m_s, t.p_A_Pa, t.p_B_Pa, t.valve_opening, p_min, p_max};
}

class BenchVelocity : public ::testing::TestWithParam<double> {};

TEST_P(BenchVelocity, MatchesInverseOfEq14) {
  const PlantConfig p = load_plant(kAssets + "/plants/default.toml");
  const CylinderConfig& c = *p.cylinder;
  const Steady s = run_bench(GetParam());
  ASSERT_NE(s.opening, 0.0);
  // Eq. 14 solved for the velocity (u > 0: P->A edge), eq. 15 for u < 0 (A->T edge), with the
  // plant's effective opening and the tank pressure kept.
  const double dp = s.opening > 0 ? c.supply_pressure_Pa - s.p_A_Pa : s.p_A_Pa - c.tank_pressure_Pa;
  const double expected = s.opening * c.valve_flow_coefficient * std::sqrt(dp) / c.piston_area_m2;
  EXPECT_NEAR(s.velocity_m_s / expected, 1.0, 0.02)
      << "u=" << GetParam() << " v=" << s.velocity_m_s << " expected " << expected;
  EXPECT_GE(s.p_min_Pa, c.tank_pressure_Pa * 0.5);
  EXPECT_LE(s.p_max_Pa, c.relief_pressure_Pa * 1.01);
}

INSTANTIATE_TEST_SUITE_P(Openings, BenchVelocity, ::testing::Values(0.2, 0.5, 1.0, -0.3, -0.8));

TEST(Hydraulics, ClosedValveHoldsTheBoom) {
  const PlantConfig p = load_plant(kAssets + "/plants/default.toml");
  Plant plant(p);
  const Truth t0 = plant.truth();
  for (int i = 0; i < 10 * 500; ++i) plant.step(0.002, {});
  const Truth t = plant.truth();
  EXPECT_NEAR(t.piston_position_m, t0.piston_position_m, 1e-3);  // only seal leakage: < 1 mm
  EXPECT_NEAR(t.rod_force_N, t0.rod_force_N, 0.005 * t0.rod_force_N);
}

TEST(Hydraulics, ValveCurveHasDeadBandOffsetAndAsymmetry) {
  const PlantConfig p = load_plant(kAssets + "/plants/default.toml");
  Plant plant(p);
  const ValveCurveConfig& vc = p.cylinder->valve_curve;
  EXPECT_EQ(plant.valve_opening(0.0), 0.0);
  EXPECT_EQ(plant.valve_opening(vc.offset + vc.dead_band * 0.99), 0.0);
  EXPECT_GT(plant.valve_opening(vc.offset + vc.dead_band * 1.5), 0.0);
  EXPECT_LT(plant.valve_opening(vc.offset - vc.dead_band * 1.5), 0.0);
  EXPECT_NEAR(plant.valve_opening(1.0),
              vc.gain_positive * (1 - vc.offset - vc.dead_band) / (1 - vc.dead_band), 1e-12);
  EXPECT_LT(std::abs(plant.valve_opening(-0.5)), plant.valve_opening(0.5));
}

TEST(Hydraulics, ReliefValveLimitsPressure) {
  // Drive the piston into its end stop with full flow: the relief valve must hold p_A.
  const PlantConfig p = load_plant(kAssets + "/plants/default.toml");
  PlantOptions opt;
  opt.bench = true;
  Plant plant(p, opt);
  PlantInputs in{1.0, true, 0};
  double p_max = 0;
  for (int i = 0; i < 20 * 500; ++i) {
    plant.step(0.002, in);
    p_max = std::max(p_max, plant.truth().p_A_Pa);
  }
  EXPECT_GT(plant.truth().piston_position_m, p.cylinder->stroke_m - 0.01);
  EXPECT_LT(p_max, p.cylinder->relief_pressure_Pa * 1.05);
  EXPECT_GT(p_max, p.cylinder->supply_pressure_Pa * 0.9);
}

// ---- Issue 14: the elements of a real boom cylinder, each against a hand calculation ----

PlantConfig default_plant() { return load_plant(kAssets + "/plants/default.toml"); }

// The default plant with one element switched off so that another can be checked alone.
PlantConfig without_counterbalance() {
  PlantConfig p = default_plant();
  p.cylinder->counterbalance.enabled = false;
  return p;
}

CounterbalanceConfig hand_counterbalance() {
  CounterbalanceConfig cb;
  cb.enabled = true;
  cb.cracking_pressure_Pa = 21e6;
  cb.pilot_ratio = 3;
  cb.full_open_pressure_Pa = 3e6;
  cb.flow_coefficient = 3e-6;
  cb.time_constant_s = 0.01;
  cb.check_cracking_pressure_Pa = 0.3e6;
  return cb;
}

TEST(Counterbalance, CracksAtCrackingPressureLessPilotAssist) {
  const CounterbalanceConfig cb = hand_counterbalance();
  // p_chamber 10 MPa: the pilot must supply (21 - 10) MPa / 3 = 3.667 MPa before the poppet moves.
  EXPECT_EQ(counterbalance_target_opening(cb, 10e6, 3.6e6), 0.0);
  EXPECT_EQ(counterbalance_target_opening(cb, 10e6, 0.0), 0.0);
  EXPECT_NEAR(counterbalance_target_opening(cb, 10e6, 3.7e6), 0.1 / 3, 1e-9);  // (10+11.1-21)/3
  EXPECT_NEAR(counterbalance_target_opening(cb, 10e6, 4e6), 1.0 / 3, 1e-9);    // (10+12-21)/3
  EXPECT_EQ(counterbalance_target_opening(cb, 10e6, 5e6), 1.0);                // (10+15-21)/3 > 1
  // Without pilot the chamber alone must reach the cracking pressure.
  EXPECT_EQ(counterbalance_target_opening(cb, 20.9e6, 0), 0.0);
  EXPECT_GT(counterbalance_target_opening(cb, 21.1e6, 0), 0.0);
  // Shut: nothing leaves the chamber, however high its pressure.
  EXPECT_EQ(counterbalance_flow_m3_s(cb, 0, 0.3e6, 10e6, 2e5), 0.0);
  // A third open, 10 MPa -> 0.3 MPa: Q = -K x sqrt(dp) = -3e-6/3 * sqrt(9.7e6) = -3.114e-3 m^3/s.
  EXPECT_NEAR(counterbalance_flow_m3_s(cb, 1.0 / 3, 0.3e6, 10e6, 2e5), -3.1145e-3, 3e-6);
  // The check: nothing into the chamber below its cracking pressure, free flow at twice it.
  EXPECT_EQ(counterbalance_flow_m3_s(cb, 0, 10.25e6, 10e6, 2e5), 0.0);
  // 1 MPa across the check (open fully at 0.6 MPa): K sqrt(dp) with the laminar rounding
  // (1 + (p_lam/dp)^2)^(-1/4) = 0.990243: 3e-6 * 1000 * 0.990243 = 2.97073e-3 m^3/s.
  EXPECT_NEAR(counterbalance_flow_m3_s(cb, 0, 11e6, 10e6, 2e5), 2.97073e-3, 1e-8);
}

TEST(Counterbalance, PlantChamberFlowsOnlyAboveCracking) {
  // In the plant: chamber A at 10 MPa, its hose at tank, the pilot (hose B) below and above the
  // 3.667 MPa the hand calculation gives. The piston at rest, seal leakage off: dp_A/dt is the
  // counterbalance flow alone.
  PlantConfig p = without_counterbalance();
  p.cylinder->counterbalance = hand_counterbalance();
  p.cylinder->air_fraction = 0;
  PlantOptions opt;
  opt.bench = true;
  opt.leakage = false;
  Plant plant(p, opt);
  Eigen::VectorXd x = plant.state();
  const double VA = p.cylinder->dead_volume_A_m3 + plant.area_A_m2() * x(0);
  const double E = p.cylinder->oil_bulk_modulus_Pa;
  x(plant.idx_pA()) = 10e6;
  x(plant.idx_line_A()) = 0.3e6;
  x(plant.idx_line_B()) = 3.6e6;
  Eigen::VectorXd dx = plant.derivative(x, {});
  EXPECT_EQ(dx(plant.idx_pA()), 0.0);
  EXPECT_EQ(dx(plant.idx_cb_A()), 0.0);  // the poppet does not move below cracking
  x(plant.idx_line_B()) = 4e6;
  dx = plant.derivative(x, {});
  EXPECT_NEAR(dx(plant.idx_cb_A()), (1.0 / 3) / 0.01, 1e-6);  // first order towards 1/3, tau 10 ms
  x(plant.idx_cb_A()) = 1.0 / 3;
  dx = plant.derivative(x, {});
  EXPECT_NEAR(dx(plant.idx_pA()) * VA / E, -3.1145e-3, 5e-6);
}

TEST(Counterbalance, HoldsTheBoomWithTheValveNeutral) {
  const PlantConfig p = default_plant();
  ASSERT_TRUE(p.cylinder->counterbalance.enabled);
  Plant plant(p);
  const Truth t0 = plant.truth();
  const double hold_s = 20;
  double cb_max = 0, drift_max_m = 0;
  for (int i = 0; i < static_cast<int>(hold_s * 500); ++i) {
    plant.step(0.002, {});  // valve disabled: spring-centred neutral
    const Truth t = plant.truth();
    cb_max = std::max({cb_max, t.counterbalance_A, t.counterbalance_B});
    drift_max_m = std::max(drift_max_m, std::abs(t.piston_position_m - t0.piston_position_m));
  }
  const Truth t = plant.truth();
  EXPECT_EQ(cb_max, 0.0);  // p_A + 3 p_T = 11.1 MPa stays far below the 20 MPa cracking pressure
  EXPECT_NEAR(t.p_line_A_Pa, p.cylinder->tank_pressure_Pa, 1e3);  // hoses vented
  // With both poppets shut only the piston seal passes oil, A -> B: q = 2e-14 * (10.04 - 3) MPa =
  // 1.41e-7 m^3/s (p_A = (170 kN + 3 MPa * A_B) / A_A = 10.04 MPa). Whatever the pressures do, the
  // piston cannot move faster than the leak fills or empties the smaller (rod-side) chamber:
  // |dy| <= q t / A_B = 1.41e-7 * 20 / 0.0106 = 0.266 mm.
  const double q_m3_s = p.cylinder->leakage_m3_s_Pa * (t0.p_A_Pa - t0.p_B_Pa);
  const double bound_m = q_m3_s * hold_s / plant.area_B_m2();
  EXPECT_NEAR(bound_m, 2.66e-4, 0.05e-4);
  EXPECT_LT(drift_max_m, bound_m);
  EXPECT_NEAR(t.rod_force_N, t0.rod_force_N, 0.005 * t0.rod_force_N);
}

TEST(SealFriction, BreakawayIsCoulombPlusStribeck) {
  CylinderConfig c = *default_plant().cylinder;
  c.coulomb_friction_N = 6000;
  c.stribeck_friction_N = 3000;
  c.stribeck_velocity_m_s = 0.01;
  c.viscous_friction_Ns_per_m = 5000;
  c.friction_smoothing_m_s = 1e-5;  // a sharp sign change, so the peak is the textbook one
  double peak_N = 0, v_peak = 0;
  for (double v = 1e-6; v < 0.1; v *= 1.01) {
    const double f = seal_friction_N(c, v);
    if (f > peak_N) peak_N = f, v_peak = v;
  }
  // Breakaway F_C + F_S = 9 kN just off rest; 0.1 m/s = 10 v_S: the Stribeck part has gone
  // (e^-100), leaving F_C + b v = 6000 + 500 N.
  EXPECT_NEAR(peak_N, 9000, 0.005 * 9000);
  EXPECT_LT(v_peak, 0.1 * c.stribeck_velocity_m_s);
  EXPECT_NEAR(seal_friction_N(c, 0.1), 6500, 1e-6);
  EXPECT_NEAR(seal_friction_N(c, -0.1), -6500, 1e-6);
  // At v_S the Stribeck part is down to 1/e: 6000 + 3000/e + 50 = 7153.6 N.
  EXPECT_NEAR(seal_friction_N(c, 0.01), 6000 + 3000 / std::exp(1.0) + 50, 0.5);
  EXPECT_NEAR(seal_friction_N(c, 0.01, false), 50, 1e-9);  // linearisation: viscous only
}

TEST(SealFriction, PistonBreaksAwayAtTheBreakawayForce) {
  // On the bench: the valve opens a little, oil flows into A while the piston sticks, the
  // pressure force climbs until it passes the breakaway force and the piston jumps. A heavy sled
  // (2 t) keeps the steep friction slope (9 kN / 0.5 mm/s) integrable in the 0.2 ms step.
  PlantConfig p = without_counterbalance();
  CylinderConfig& c = *p.cylinder;
  c.coulomb_friction_N = 6000;
  c.stribeck_friction_N = 3000;
  c.stribeck_velocity_m_s = 0.01;
  c.friction_smoothing_m_s = 5e-4;
  c.leakage_m3_s_Pa = 0;
  p.bench.load_mass_kg = 2e3;
  p.bench.load_damping_Ns_per_m = 0;
  PlantOptions opt;
  opt.bench = true;
  Plant plant(p, opt);
  // Opening (0.062 - 0.005 - 0.01 - 0.04) / 0.96 = 0.0073: 3.5 mm/s once moving, and the force
  // climbs at ~0.12 kN/ms while the piston sticks.
  PlantInputs in{0.062, true, 0};
  double F_at_breakaway = 0;
  Truth prev = plant.truth();
  const double F0 = prev.hydraulic_force_N;  // the bench preload: p_B on A_B against p_A on A_A
  for (int i = 0; i < 20000 && F_at_breakaway == 0; ++i) {
    plant.step(0.0005, in);
    const Truth t = plant.truth();
    // Broken away: the velocity is past the friction peak (at ~3 eps = 1.5 mm/s), where the
    // friction falls as the piston speeds up.
    if (t.piston_velocity_m_s > 4 * c.friction_smoothing_m_s) {
      F_at_breakaway = prev.hydraulic_force_N;
    }
    prev = t;
  }
  ASSERT_GT(F_at_breakaway, 0);
  // The peak of (F_C + F_S e^-(v/v_S)^2) tanh(v/eps) with eps = v_S/20 is 8.89 kN at 1.6 mm/s
  // (1 % below F_C + F_S); the hydraulic force that breaks the piston away must reach it (plus
  // what the preload balanced at rest), and not much more: the sled's inertia lags the jump.
  EXPECT_GT(F_at_breakaway - F0, 0.97 * 9000);
  EXPECT_LT(F_at_breakaway - F0, 1.08 * 9000);
}

// The rod force, damping off, through a knock (3 kN at the tip for 0.3 s) and 4 s of ringing,
// sampled at the cylinder frames' 2 ms.
std::vector<double> knock_rod_force_N(const PlantConfig& p) {
  Plant plant(p);
  PlantInputs in;
  std::vector<double> f;
  for (int i = 0; i < 2150; ++i) {
    in.tip_force_N = i < 150 ? 3000.0 : 0.0;
    plant.step(0.002, in);
    f.push_back(plant.truth(false).rod_force_N);
  }
  return f;
}

TEST(SealFriction, HighFrictionCutsTheStepInsteadOfChattering) {
  // 18 kN of Coulomb friction (the uncertainty set's high corner) through the tanh's 12 mm/s is a
  // damper of 1.6e6 N*s/m on the hinge's ~70 kg at the rod: at the file's 0.2 ms the explicit step
  // was unstable there and the rod force chattered by tens of kN a frame, which the watchdog called
  // force_noisy with the valve closed. The plant cuts its sub-step instead.
  PlantConfig p = load_plant(kAssets + "/plants/default.toml");
  EXPECT_EQ(Plant(p).step_s(), p.time_step_s);  // the default plant keeps its step
  p.cylinder->coulomb_friction_N = 18000;
  const double step_s = Plant(p).step_s();
  EXPECT_LT(step_s, 0.5 * p.time_step_s);
  EXPECT_GT(step_s, 0.25 * p.time_step_s);
  const std::vector<double> f = knock_rod_force_N(p);
  double step_max_N = 0;
  for (std::size_t i = 1; i < f.size(); ++i)
    step_max_N = std::max(step_max_N, std::abs(f[i] - f[i - 1]));
  // The knock's own force steps are ~2 kN a frame; the watchdog's limit is 10 kN.
  EXPECT_LT(step_max_N, 5e3);
  // And it is converged: a file step a quarter as long gives the same force to 0.1 % of its swing.
  PlantConfig fine = p;
  fine.time_step_s = p.time_step_s / 4;
  const std::vector<double> g = knock_rod_force_N(fine);
  double diff_N = 0, swing_N = 0;
  for (std::size_t i = 0; i < f.size(); ++i) {
    diff_N = std::max(diff_N, std::abs(f[i] - g[i]));
    swing_N = std::max(swing_N, std::abs(g[i] - g[0]));
  }
  EXPECT_LT(diff_N, 1e-3 * swing_N) << "swing " << swing_N << " N";
}

TEST(Valve, HysteresisWidth) {
  // A slow triangle of the command: the metering edges follow the spool with a play of the
  // hysteresis' width, so a given opening is reached at a spool position higher by exactly that
  // width on the way up than on the way down.
  PlantConfig p = without_counterbalance();
  p.cylinder->valve_curve.hysteresis = 0.02;
  p.cylinder->supply_flow_max_m3_s = 0;
  PlantOptions opt;
  opt.bench = true;
  Plant plant(p, opt);
  const double target_opening = 0.05, rate_1_s = 0.1, dt = 1e-3;
  double up = NAN, down = NAN, prev_s = 0, prev_o = 0;
  for (int i = 0; i < 6000; ++i) {  // 0 -> 0.15 -> -0.15 (the piston stays off its stops)
    const double t = i * dt;
    const double u = t < 1.5 ? rate_1_s * t : 0.15 - rate_1_s * (t - 1.5);
    plant.step(dt, {u, true, 0});
    const Truth tr = plant.truth();
    const double s = tr.spool, o = tr.valve_opening;
    auto cross = [&] { return prev_s + (s - prev_s) * (target_opening - prev_o) / (o - prev_o); };
    if (std::isnan(up) && prev_o < target_opening && o >= target_opening) up = cross();
    if (t > 1.5 && std::isnan(down) && prev_o > target_opening && o <= target_opening)
      down = cross();
    prev_s = s, prev_o = o;
  }
  ASSERT_FALSE(std::isnan(up));
  ASSERT_FALSE(std::isnan(down));
  EXPECT_NEAR(up - down, 0.02, 5e-4);
  // And the curve itself is unchanged: on the way up the edge is w/2 behind the spool.
  const ValveCurveConfig& vc = p.cylinder->valve_curve;
  const double edge_up = up - 0.01;
  EXPECT_NEAR(vc.gain_positive * (edge_up - vc.offset - vc.dead_band) / (1 - vc.dead_band),
              target_opening, 5e-4);
}

TEST(Valve, SpoolSlewRateLimit) {
  PlantConfig p = without_counterbalance();
  p.cylinder->spool_max_rate_1_s = 10;
  p.cylinder->supply_flow_max_m3_s = 0;
  PlantOptions opt;
  opt.bench = true;
  Plant plant(p, opt);
  const double dt = 2e-4;
  double rate_max = 0, t10 = NAN, t90 = NAN, prev = 0;
  for (int i = 1; i <= 2000; ++i) {  // a step 0 -> 1 at t = 0
    plant.step(dt, {1.0, true, 0});
    const double s = plant.truth().spool;
    rate_max = std::max(rate_max, (s - prev) / dt);
    if (std::isnan(t10) && s >= 0.1) t10 = i * dt;
    if (std::isnan(t90) && s >= 0.9) t90 = i * dt;
    prev = s;
  }
  // The unlimited 15 Hz, zeta 0.7 spool would peak at ~0.46 omega = 43 1/s; limited, it moves at
  // 10 1/s, so 0.1 -> 0.9 takes 0.8 / 10 = 80 ms.
  EXPECT_LE(rate_max, 10 * 1.0001);
  EXPECT_GE(rate_max, 10 * 0.999);
  EXPECT_NEAR(t90 - t10, 0.08, 0.002);
}

TEST(Valve, BulkModulusFallsAtLowPressureWithAir) {
  CylinderConfig c = *default_plant().cylinder;
  c.oil_bulk_modulus_Pa = 1.2e9;
  c.air_fraction = 0.005;
  c.air_polytropic_exponent = 1.4;
  // K = 1/(1/K_oil + a (p_atm/p)^(1/n) / (n p)):
  //  10 MPa: (0.01)^(1/1.4) = 0.037276; 0.005*0.037276/1.4e7 = 1.3313e-11; 1/(8.3333e-10 +
  //          1.3313e-11) = 1.1811e9 Pa;
  //   1 MPa: (0.1)^(1/1.4) = 0.19307; 0.005*0.19307/1.4e6 = 6.8954e-10; 1/(1.52287e-9) = 6.5665e8.
  EXPECT_NEAR(effective_bulk_modulus_Pa(c, 10e6), 1.1811e9, 0.0005e9);
  EXPECT_NEAR(effective_bulk_modulus_Pa(c, 1e6), 6.5665e8, 0.0005e8);
  c.air_fraction = 0;
  EXPECT_EQ(effective_bulk_modulus_Pa(c, 1e6), 1.2e9);
}

TEST(Supply, PressureSagsAtFullFlow) {
  // The valve opened wide and fast on the bench: the pump gives at most Q_max = 2.5e-3 m^3/s, so
  // in the steady state the piston runs at Q_max / A_A and the supply pressure is whatever pushes
  // Q_max through the P->A edge: p_s = p_A + (Q_max / (B_V o))^2 (turbulent orifice).
  PlantConfig p = without_counterbalance();
  const CylinderConfig& c = *p.cylinder;
  ASSERT_NEAR(c.supply_flow_max_m3_s, 2.5e-3, 1e-12);
  PlantOptions opt;
  opt.bench = true;
  Plant plant(p, opt);
  double p_s_min = 1e300;
  for (int i = 0; i < 300; ++i) {  // 0.6 s
    plant.step(0.002, {1.0, true, 0});
    p_s_min = std::min(p_s_min, plant.truth().p0_Pa);
  }
  const Truth t = plant.truth();
  const double o = t.valve_opening;  // 1 * (1 - 0.01 - 0.04) / (1 - 0.04) = 0.98958
  EXPECT_NEAR(o, 0.95 / 0.96, 1e-9);
  const double v_expected = c.supply_flow_max_m3_s / c.piston_area_m2;  // 0.1244 m/s
  EXPECT_NEAR(t.piston_velocity_m_s, v_expected, 0.01 * v_expected);
  const double dp = std::pow(c.supply_flow_max_m3_s / (c.valve_flow_coefficient * o), 2);
  EXPECT_NEAR(dp, 1.857e6, 0.01e6);  // (2.5e-3 / (1.854e-6 * 0.98958))^2 = 1362.6^2
  EXPECT_NEAR(t.p0_Pa, t.p_A_Pa + dp, 0.02 * dp);
  EXPECT_LT(t.p0_Pa, 0.2 * c.supply_pressure_Pa);  // 30 MPa set, a few MPa seen
  EXPECT_NEAR(t.supply_flow_m3_s, c.supply_flow_max_m3_s, 1e-9);
  EXPECT_LE(p_s_min, t.p0_Pa + 1e3);
  // Valve closed again: the pump refills its hose and is back at the setting.
  // (The lagging pump overshoots into its relief; the spool's P -> T leakage lets that decay.)
  for (int i = 0; i < 2500; ++i) plant.step(0.002, {0.0, true, 0});
  EXPECT_NEAR(plant.truth().p0_Pa, c.supply_pressure_Pa, 0.01 * c.supply_pressure_Pa);
}

TEST(Supply, CompensatorDroopBelowMaximumFlow) {
  // Below Q_max the compensator holds p_set - droop * Q / Q_max: at a small opening the pump gives
  // what the valve takes, a fraction of Q_max, and the supply sits that fraction of 1 MPa low.
  PlantConfig p = without_counterbalance();
  const CylinderConfig& c = *p.cylinder;
  PlantOptions opt;
  opt.bench = true;
  Plant plant(p, opt);
  for (int i = 0; i < 400; ++i) plant.step(0.002, {0.2, true, 0});
  const Truth t = plant.truth();
  const double Q = t.supply_flow_m3_s;
  ASSERT_GT(Q, 0.1 * c.supply_flow_max_m3_s);
  ASSERT_LT(Q, 0.9 * c.supply_flow_max_m3_s);
  EXPECT_NEAR(t.p0_Pa,
              c.supply_pressure_Pa - c.supply_pressure_droop_Pa * Q / c.supply_flow_max_m3_s, 2e4);
}

}  // namespace
}  // namespace boomdamp::sim
