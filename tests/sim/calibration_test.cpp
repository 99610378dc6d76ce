// The default plant meets the calibration the plant-simulator issue fixes: static force, force
// swing of a tip shake and its uncontrolled decay (seed Fig. 8).
#include <gtest/gtest.h>

#include "boomdamp/sim/linear.hpp"
#include "boomdamp/sim/lockstep.hpp"

namespace boomdamp::sim {
namespace {

const std::string kAssets = BOOMDAMP_ASSETS;

TEST(Calibration, DefaultPlantTipShakeUncontrolled) {
  const PlantConfig p = load_plant(kAssets + "/plants/default.toml");
  const Scenario s = load_scenario(kAssets + "/scenarios/tip-shake.toml");
  const RunResult r = run_lockstep(p, s, {});
  EXPECT_NEAR(r.decay.static_force_N, 170e3, 17e3);
  EXPECT_NEAR(r.decay.force_amplitude_N, 60e3, 9e3);
  EXPECT_TRUE(r.decay.settled);
  EXPECT_GE(r.decay.settle_time_s, 40);
  EXPECT_LE(r.decay.settle_time_s, 80);
  EXPECT_NEAR(r.decay.decay_frequency_hz, r.shake_frequency_hz, 0.05);
  EXPECT_GT(r.decay.damping_ratio, 0.005);
  EXPECT_LT(r.decay.damping_ratio, 0.02);
  // Valve closed: nothing but the excitation puts energy in (5 %: seal leakage moves oil past the
  // piston over the 90 s, which the closed-chamber oil energy does not book: 12 J of 380 J).
  EXPECT_LE(r.energy_increase_J, 0.05 * r.energy_dissipated_J);
}

TEST(Calibration, FirstModeIsPlausible) {
  const ModalResult m = analyse_blocked(load_plant(kAssets + "/plants/default.toml"));
  ASSERT_FALSE(m.frequencies_hz.empty());
  EXPECT_GT(m.frequencies_hz[0], 0.5);
  EXPECT_LT(m.frequencies_hz[0], 1.2);
  EXPECT_NEAR(m.static_cylinder_force_N, 170e3, 17e3);
}

}  // namespace
}  // namespace boomdamp::sim
