// ElementPower (daemon/safety/include/boomdamp/safety/element_power.hpp): the sign of the power
// the C-cylinder puts into the boom above the damped modes, from force and position alone.
#include "boomdamp/safety/element_power.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

namespace boomdamp::safety {
namespace {

constexpr double kPeriod_s = 0.002;

// Feeds `seconds` of y = y0 + a sin(wt) and F = F0 + gain_v * v + gain_y * (y - y0).
ElementPower feed(double f_hz, double a_m, double gain_v, double gain_y, double seconds) {
  ElementPower p;
  p.configure(4.5, kPeriod_s, 0.5);
  const double w = 2 * std::numbers::pi * f_hz;
  for (long i = 0; i * kPeriod_s < seconds; ++i) {
    const double t = static_cast<double>(i) * kPeriod_s;
    const double y = a_m * std::sin(w * t), v = a_m * w * std::cos(w * t);
    p.step(170e3 + gain_v * v + gain_y * y, 0.75 + y);
  }
  return p;
}

TEST(ElementPower, ADamperTakesASourceGivesASpringDoesNeither) {
  // 7 Hz, 0.25 mm of stroke: 11 mm/s, d = 1.2e6: 13 kN (the pumped third mode's size).
  const ElementPower damper = feed(7, 2.5e-4, -1.2e6, 0, 5);
  EXPECT_LT(damper.ratio(), -0.95);
  EXPECT_LT(damper.mean_W(), -20);
  const ElementPower source = feed(7, 2.5e-4, +1.2e6, 0, 5);
  EXPECT_GT(source.ratio(), 0.95);
  const ElementPower spring = feed(7, 2.5e-4, 0, -5e7, 5);
  EXPECT_LT(std::abs(spring.ratio()), 0.1);
  EXPECT_GT(spring.mean_abs_W(), 20);  // moving, but not working
}

TEST(ElementPower, TheDampedModesBelowTheHighPassHardlyCount) {
  // The first mode at 0.8 Hz, the same force: its power is filtered out, to a few per cent of
  // what the same swing at 7 Hz moves.
  const double a7 = 2.5e-4, a08 = a7 * 7 / 0.8;  // the same velocity amplitude
  const ElementPower high = feed(7, a7, -1.2e6, 0, 10);
  const ElementPower low = feed(0.8, a08, -1.2e6, 0, 10);
  EXPECT_LT(low.mean_abs_W(), 0.05 * high.mean_abs_W());
}

TEST(ElementPower, ItStartsAtRestAtTheFirstSampleAndResets) {
  ElementPower p;
  p.configure(4.5, kPeriod_s, 0.5);
  for (int i = 0; i < 1000; ++i) p.step(170e3, 0.75);  // a static load is no power
  EXPECT_EQ(p.mean_abs_W(), 0);
  EXPECT_EQ(p.ratio(), 0);
  ElementPower moving = feed(7, 2.5e-4, 1.2e6, 0, 2);
  ASSERT_GT(moving.ratio(), 0.9);
  moving.reset();
  EXPECT_EQ(moving.ratio(), 0);
  EXPECT_EQ(moving.mean_abs_W(), 0);
}

}  // namespace
}  // namespace boomdamp::safety
