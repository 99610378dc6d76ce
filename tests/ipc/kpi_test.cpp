// The live KPI estimator against synthetic force signals with known decay, at the telemetry rate
// and with the strain gauges' noise; and the per-episode summary.
#include "boomdamp/server/kpi.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

using namespace boomdamp::server;

namespace {

constexpr double kRateHz = 100, kStaticN = 170e3, kNoiseN = 300;

struct Signal {
  double amplitude_N, freq_hz, zeta;
};

// Runs 3 s of rest (the boom before the excitation, as the daemon sees it from its start), then
// `seconds` of F = F_static + A e^(-zeta w t) cos(w_d t) + noise through the estimator.
Kpi run(KpiEstimator& k, const Signal& s, double seconds, unsigned seed = 1) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0, kNoiseN);
  const double w = 2 * std::numbers::pi * s.freq_hz;
  const double wd = w * std::sqrt(std::max(0.0, 1 - s.zeta * s.zeta));
  constexpr double kRestS = 3;
  for (int i = 0; i < static_cast<int>(kRestS * kRateHz); ++i)
    k.update(i / kRateHz, kStaticN + noise(rng));
  Kpi last;
  for (int i = 0; i < static_cast<int>(seconds * kRateHz); ++i) {
    const double t = i / kRateHz;
    const double f =
        kStaticN + s.amplitude_N * std::exp(-s.zeta * w * t) * std::cos(wd * t) + noise(rng);
    last = k.update(kRestS + t, f);
  }
  return last;
}

}  // namespace

TEST(Kpi, SteadyOscillationHasItsAmplitudeAndNoDamping) {
  KpiEstimator k;
  const Kpi r = run(k, {60e3, 0.81, 0.0}, 10);
  EXPECT_NEAR(r.amplitude_N, 60e3, 0.03 * 60e3);
  EXPECT_NEAR(r.damping_ratio, 0.0, 0.005);
  EXPECT_TRUE(std::isnan(r.decay_time_s) || r.decay_time_s > 300) << r.decay_time_s;
  EXPECT_GT(r.estimates, 10u);
}

TEST(Kpi, LightlyDampedBoomDecrementMatches) {
  // The uncontrolled boom: zeta 0.01..0.02, 5 % in ~60 s.
  KpiEstimator k;
  const Signal s{60e3, 0.81, 0.02};
  const Kpi r = run(k, s, 12);
  EXPECT_NEAR(r.damping_ratio, s.zeta, 0.1 * s.zeta);
  const double sigma = s.zeta * 2 * std::numbers::pi * s.freq_hz;
  EXPECT_NEAR(r.decay_time_s, std::log(20.0) / sigma, 0.1 * std::log(20.0) / sigma);
}

TEST(Kpi, StronglyDampedDecayFromTheFirstSwings) {
  // Damping on: the oscillation is gone within a few swings, the estimate must come from those.
  KpiEstimator k;
  const Signal s{60e3, 0.81, 0.3};
  const Kpi r = run(k, s, 3);
  ASSERT_GE(r.estimates, 1u);
  EXPECT_NEAR(r.damping_ratio, s.zeta, 0.15 * s.zeta);
  const double sigma = s.zeta * 2 * std::numbers::pi * s.freq_hz;
  EXPECT_NEAR(r.decay_time_s, std::log(20.0) / sigma, 0.2 * std::log(20.0) / sigma);
}

TEST(Kpi, RingdownAfterAForcedOscillationIsMeasuredFromItsOwnSwings) {
  // Someone shakes the hose for 5 s (steady swings), then lets go: the boom rings down at zeta 0.3.
  KpiEstimator k;
  const Kpi forced = run(k, {20e3, 0.81, 0.0}, 5.0);  // t = 3 .. 8 s
  EXPECT_FALSE(forced.decaying);
  EXPECT_NEAR(forced.damping_ratio, 0.0, 0.01);
  // Continue from the same phase: the free decay starts at t = 5 s with the forced amplitude.
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0, kNoiseN);
  const double w = 2 * std::numbers::pi * 0.81, z = 0.3, wd = w * std::sqrt(1 - z * z);
  Kpi last;
  std::vector<double> zetas;
  for (int i = 0; i < 300; ++i) {
    const double t = i / kRateHz;
    const double f =
        kStaticN + 20e3 * std::exp(-z * w * t) * std::cos(wd * t + w * 5.0) + noise(rng);
    last = k.update(8.0 + t, f);
    if (last.new_estimate && last.decaying) zetas.push_back(last.damping_ratio);
  }
  ASSERT_GE(zetas.size(), 2u);
  // The first ratio spans the release (biased low); once the run has free peaks only it is right.
  EXPECT_GT(zetas.front(), 0.3 * z);
  EXPECT_NEAR(zetas.back(), z, 0.2 * z);
}

TEST(Kpi, AmplitudeFallsOnceTheOscillationHasDied) {
  KpiEstimator k;
  const Kpi early = run(k, {60e3, 0.81, 0.3}, 1.0);
  EXPECT_GT(early.amplitude_N, 10e3);
  KpiEstimator k2;
  const Kpi late = run(k2, {60e3, 0.81, 0.3}, 12);
  EXPECT_LT(late.amplitude_N, 1500);  // noise only is left
  // The decay that happened is still reported (its last ratio comes from peaks near the noise).
  EXPECT_NEAR(late.damping_ratio, 0.3, 0.35 * 0.3);
}

TEST(Kpi, NoiseAloneGivesNoEstimateAndASmallAmplitude) {
  KpiEstimator k;
  const Kpi r = run(k, {0, 0.81, 0}, 20);
  EXPECT_EQ(r.estimates, 0u);
  EXPECT_TRUE(std::isnan(r.damping_ratio));
  EXPECT_LT(r.amplitude_N, 1500);
}

TEST(Kpi, GrowingOscillationHasNegativeDampingAndNoDecayTime) {
  KpiEstimator k;
  const Kpi r = run(k, {5e3, 0.81, -0.02}, 10);
  EXPECT_LT(r.damping_ratio, 0);
  EXPECT_TRUE(std::isnan(r.decay_time_s));
}

TEST(Kpi, NonFiniteSamplesAreIgnored) {
  KpiEstimator k;
  run(k, {60e3, 0.81, 0.0}, 5);
  const Kpi before = k.kpi();
  k.update(5.0, NAN);
  k.update(NAN, 1.0);
  EXPECT_EQ(k.kpi().estimates, before.estimates);
  EXPECT_DOUBLE_EQ(k.kpi().amplitude_N, before.amplitude_N);
}

TEST(Episodes, OneRowPerDampingEpisodeWithMedians) {
  EpisodeTracker e;
  Kpi k;
  k.amplitude_N = 1000;
  EXPECT_FALSE(e.update(1'000'000'000, false, k));
  EXPECT_FALSE(e.update(2'000'000'000, true, k));  // starts
  const double zetas[] = {0.3, 0.5, 0.4};
  for (int i = 0; i < 3; ++i) {
    k.amplitude_N = 30e3 - 10e3 * i;
    k.new_estimate = true;
    k.decaying = true;
    k.damping_ratio = zetas[i];
    k.decay_time_s = 1.0 + i;
    EXPECT_FALSE(e.update(2'100'000'000ULL + i * 100'000'000ULL, true, k));
  }
  k.new_estimate = false;
  k.amplitude_N = 500;
  EXPECT_FALSE(e.update(3'000'000'000, true, k));
  const auto row = e.update(3'010'000'000, false, k);
  ASSERT_TRUE(row);
  EXPECT_EQ(row->start_ns, 2'000'000'000u);
  EXPECT_EQ(row->end_ns, 3'010'000'000u);
  EXPECT_DOUBLE_EQ(row->amplitude_start_N, 1000);
  EXPECT_DOUBLE_EQ(row->amplitude_max_N, 30e3);
  EXPECT_DOUBLE_EQ(row->amplitude_end_N, 500);
  EXPECT_DOUBLE_EQ(row->damping_ratio, 0.4);
  EXPECT_DOUBLE_EQ(row->decay_time_s, 2.0);
  EXPECT_EQ(row->estimates, 3u);
  EXPECT_FALSE(e.update(3'020'000'000, false, k));  // nothing open any more
}

TEST(Episodes, StoppingClosesTheOpenEpisode) {
  EpisodeTracker e;
  Kpi k;
  e.update(1, true, k);
  const auto row = e.finish(5);
  ASSERT_TRUE(row);
  EXPECT_EQ(row->end_ns, 5u);
  EXPECT_TRUE(std::isnan(row->damping_ratio));
  EXPECT_FALSE(e.finish(6));
}
