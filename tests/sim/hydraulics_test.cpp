// The cylinder and valve alone (bench mode): steady piston velocity at a constant valve opening
// against the inverse of seed eqs. 14/15, and chamber pressures that stay physical.
#include <gtest/gtest.h>

#include <cmath>

#include "boomdamp/sim/plant.hpp"

namespace boomdamp::sim {
namespace {

const std::string kAssets = BOOMDAMP_ASSETS;

struct Steady {
  double velocity_m_s, p_A_Pa, p_B_Pa, opening, p_min_Pa, p_max_Pa;
};

Steady run_bench(double command) {
  const PlantConfig p = load_plant(kAssets + "/plants/default.toml");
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
  EXPECT_NEAR(plant.valve_opening(1.0), vc.gain_positive * (1 - vc.offset - vc.dead_band) /
                                            (1 - vc.dead_band), 1e-12);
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

}  // namespace
}  // namespace boomdamp::sim
