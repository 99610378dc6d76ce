#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "boomdamp/sim/metrics.hpp"

namespace boomdamp::sim {
namespace {

TEST(DecayMetrics, RecoversDampingOfASyntheticDecay) {
  const double zeta = 0.02, f = 0.8, wn = 2 * std::numbers::pi * f;
  const double wd = wn * std::sqrt(1 - zeta * zeta);
  std::vector<double> t, F;
  for (int i = 0; i <= 100 * 500; ++i) {
    const double ti = i * 0.002;
    t.push_back(ti);
    double dev = 0;
    if (ti >= 1 && ti < 10) dev = 60e3 * std::sin(wn * (ti - 1));
    if (ti >= 10) dev = 60e3 * std::exp(-zeta * wn * (ti - 10)) * std::cos(wd * (ti - 10));
    F.push_back(170e3 + dev);
  }
  const DecayMetrics m = decay_metrics(t, F, 1, 10);
  EXPECT_NEAR(m.static_force_N, 170e3, 1);
  EXPECT_NEAR(m.force_amplitude_N, 60e3, 100);
  EXPECT_NEAR(m.damping_ratio, zeta, 0.001);
  EXPECT_NEAR(m.decay_frequency_hz, wd / (2 * std::numbers::pi), 0.005);
  // |dev| < 5 % of 60 kN from t = ln(20)/(zeta wn) on, within one period.
  EXPECT_NEAR(m.settle_time_s, std::log(20) / (zeta * wn), 1.0 / f);
  EXPECT_TRUE(m.settled);
}

TEST(DecayMetrics, NeverSettlingIsReported) {
  std::vector<double> t, F;
  for (int i = 0; i <= 5000; ++i) {
    t.push_back(i * 0.002);
    F.push_back(1000 * std::sin(5.0 * i * 0.002));
  }
  const DecayMetrics m = decay_metrics(t, F, 0, 2);
  EXPECT_FALSE(m.settled);
  EXPECT_NEAR(m.settle_time_s, 8.0, 0.1);
}

}  // namespace
}  // namespace boomdamp::sim
