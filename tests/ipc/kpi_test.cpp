// The live KPI estimator against synthetic force signals with known decay, at the telemetry rate
// and with the strain gauges' noise; and the per-episode summary.
#include "boomdamp/hub/kpi.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

using namespace boomdamp::hub;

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
  // A push going on: no decay to show.
  EXPECT_FALSE(r.valid);
  EXPECT_EQ(r.reason, KpiReason::kNotDecaying);
}

TEST(Kpi, LightlyDampedBoomDecrementMatches) {
  // The uncontrolled boom: zeta 0.01..0.02, 5 % in ~60 s.
  KpiEstimator k;
  const Signal s{60e3, 0.81, 0.02};
  const Kpi r = run(k, s, 12);
  EXPECT_NEAR(r.damping_ratio, s.zeta, 0.1 * s.zeta);
  const double sigma = s.zeta * 2 * std::numbers::pi * s.freq_hz;
  EXPECT_NEAR(r.decay_time_s, std::log(20.0) / sigma, 0.1 * std::log(20.0) / sigma);
  EXPECT_TRUE(r.valid);
  EXPECT_EQ(r.reason, KpiReason::kValid);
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
  EXPECT_TRUE(r.valid);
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
  // "A negative damping ratio in standby" is not shown: a growing swing is no decay.
  EXPECT_FALSE(r.valid);
  EXPECT_EQ(r.reason, KpiReason::kNotDecaying);
}

// Issue 20, item 6: "decay time 2085 s on a calm boom". A swing under 3 kN (the gauges' noise
// and a boom barely moving) is calm, whatever its peaks say; once it has died the reason stays.
TEST(Kpi, ACalmBoomShowsNoDecay) {
  KpiEstimator k;
  const Kpi r = run(k, {1800, 0.81, 0.002}, 20);
  EXPECT_GT(r.estimates, 0u) << "its peaks are seen";
  EXPECT_FALSE(r.valid);
  EXPECT_EQ(r.reason, KpiReason::kCalm);
  KpiEstimator quiet;
  const Kpi n = run(quiet, {0, 0.81, 0}, 20);
  EXPECT_FALSE(n.valid);
  EXPECT_EQ(n.reason, KpiReason::kCalm);
}

// "Decay 29.6 s beside zeta 0.51": that pair means extrema 18 s apart - the boom moved slowly (a
// jog back and forth, the hose filling), not a mode ringing. No boom mode is that slow, and the
// slow mean follows such motion: no estimate of it is shown.
TEST(Kpi, SlowMotionIsNoModeRinging) {
  KpiEstimator k;
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0, kNoiseN);
  int estimates = 0, valid = 0;
  for (int i = 0; i < static_cast<int>(150 * kRateHz); ++i) {
    const double t = i / kRateHz;
    const double f =
        kStaticN + 20e3 * std::exp(-0.05 * t) * std::cos(2 * std::numbers::pi * t / 36);
    const Kpi& r = k.update(t, f + noise(rng));
    estimates += r.new_estimate;
    valid += r.new_estimate && r.valid;
    if (r.new_estimate) {
      EXPECT_TRUE(r.reason == KpiReason::kCalm || r.reason == KpiReason::kIrregular)
          << kpi_reason_name(r.reason) << " at " << t << " s";
    }
  }
  EXPECT_GT(estimates, 0);
  EXPECT_EQ(valid, 0);
}

// Damping engaged: the decay measured in standby is not the damped boom's. Nothing is valid until
// the damped boom has rung down by itself.
TEST(Kpi, AStateChangeStartsAfresh) {
  KpiEstimator k;
  const Kpi off = run(k, {60e3, 0.81, 0.02}, 12);
  ASSERT_TRUE(off.valid);
  const Kpi now = k.update(15.01, kStaticN, true);
  EXPECT_FALSE(now.valid);
  EXPECT_EQ(now.reason, KpiReason::kWaiting);
  EXPECT_STREQ(kpi_reason_name(now.reason), "waiting");
  // The boom, still swinging at +-50 kN, rings down at zeta 0.3 with damping on.
  std::mt19937 rng(11);
  std::normal_distribution<double> noise(0, kNoiseN);
  const double w = 2 * std::numbers::pi * 0.81, z = 0.3;
  Kpi last;
  for (int i = 1; i < 300; ++i) {
    const double t = i / kRateHz;
    last = k.update(15.01 + t,
                    kStaticN + 50e3 * std::exp(-z * w * t) * std::cos(w * t) + noise(rng), true);
  }
  ASSERT_TRUE(last.valid) << kpi_reason_name(last.reason);
  EXPECT_NEAR(last.damping_ratio, z, 0.3 * z);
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
    k.valid = true;
    k.damping_ratio = zetas[i];
    k.decay_time_s = 1.0 + i;
    EXPECT_FALSE(e.update(2'100'000'000ULL + i * 100'000'000ULL, true, k));
  }
  // A push during the episode: an estimate, but no free decay - not counted.
  k.valid = false;
  k.reason = KpiReason::kNotDecaying;
  k.damping_ratio = -0.05;
  k.decay_time_s = NAN;
  EXPECT_FALSE(e.update(2'450'000'000, true, k));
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
