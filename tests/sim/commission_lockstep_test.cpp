// The commissioning procedure in lockstep (issue 17): the daemon's test signals and analysis
// against the default plant through the truck's loop, judged by what the simulator knows and the
// procedure does not - the plant file's valve, its modes, its best passive element.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "boomdamp/daemon/config.hpp"
#include "boomdamp/sim/commission.hpp"
#include "boomdamp/sim/linear.hpp"
#include "boomdamp/sim/lockstep.hpp"

namespace boomdamp::sim {
namespace {

const std::string kAssets = BOOMDAMP_ASSETS;

const CommissionResult& nominal() {
  static const CommissionResult r = [] {
    CommissionOptions o;
    o.config_path = kAssets + "/config/boomdampd.toml";
    return run_commission(load_plant(kAssets + "/plants/default.toml"), o);
  }();
  return r;
}

TEST(CommissionLockstep, TheValveIsMeasuredWithinTheIssuesTolerance) {
  const CommissionResult& r = nominal();
  ASSERT_EQ(r.valve_run.state, "done") << r.valve_run.abort_reason;
  ASSERT_TRUE(r.valve.ok) << r.valve.reason;
  EXPECT_NEAR(r.valve.dead_band, r.valve_dead_band_true, 0.005);
  EXPECT_NEAR(r.valve.offset, r.valve_offset_true, 0.005);
  EXPECT_NEAR(r.valve.hysteresis, r.valve_hysteresis_true, 0.005);
  EXPECT_TRUE(r.faults.empty()) << r.faults.front();
}

TEST(CommissionLockstep, TheBoomsFirstModesAreTheBlockedModes) {
  const CommissionResult& r = nominal();
  ASSERT_EQ(r.boom_run.state, "done") << r.boom_run.abort_reason;
  ASSERT_TRUE(r.boom.ok) << r.boom.reason;
  const ModalResult blocked = analyse_blocked(load_plant(kAssets + "/plants/default.toml"));
  ASSERT_GE(r.boom.frequencies_hz.size(), 2U);
  for (int i = 0; i < 2; ++i) {
    EXPECT_NEAR(r.boom.frequencies_hz[i], blocked.frequencies_hz[i],
                0.03 * blocked.frequencies_hz[i])
        << "mode " << i;
  }
  EXPECT_GT(r.boom.fit_quality, 0.95);
}

TEST(CommissionLockstep, TheProcedureStaysInsideItsBounds) {
  const CommissionResult& r = nominal();
  EXPECT_LE(r.duration_s, 180.0);
  EXPECT_LE(r.piston_travel_max_m, 0.020);
  EXPECT_LE(r.piston_speed_max_m_s, 0.020);
  // The boom's swing about where the piston puts it (README, "Commissioning a pump"); the tip's
  // rigid travel with 15 mm of piston is ~16x that.
  EXPECT_LE(r.tip_excursion_max_m, 0.050);
}

TEST(CommissionLockstep, TheSuggestionDampsAKnockAsWellAsTunesOptimum) {
  const CommissionResult& r = nominal();
  ASSERT_TRUE(r.suggestion.ok) << r.suggestion.reason;
  const daemon::DaemonConfig cfg = daemon::load_daemon_config(kAssets + "/config/boomdampd.toml");
  const control::ControllerParams& p = cfg.controller;
  EXPECT_GE(r.suggestion.c_N_per_m, p.c_min_N_per_m);
  EXPECT_LE(r.suggestion.c_N_per_m, p.c_max_N_per_m);
  EXPECT_GE(r.suggestion.d_Ns_per_m, p.d_min_Ns_per_m);
  EXPECT_LE(r.suggestion.d_Ns_per_m, p.d_max_Ns_per_m);
  const PlantConfig plant = load_plant(kAssets + "/plants/default.toml");
  const Scenario knock = load_scenario(kAssets + "/scenarios/tip-impulse.toml");
  const TuneResult tuned = tune_spring_damper(plant);
  RunOptions a;
  a.config_path = kAssets + "/config/boomdampd.toml";
  a.damping = true;
  RunOptions b = a;
  a.c_N_per_m = r.suggestion.c_N_per_m;
  a.d_Ns_per_m = r.suggestion.d_Ns_per_m;
  b.c_N_per_m = tuned.c_N_per_m;
  b.d_Ns_per_m = tuned.d_Ns_per_m;
  const RunResult with_suggestion = run_lockstep(plant, knock, a);
  const double suggested = with_suggestion.decay.decay_rate_1_s;
  const double optimum = run_lockstep(plant, knock, b).decay.decay_rate_1_s;
  EXPECT_GE(suggested, 0.9 * optimum) << suggested << " against " << optimum;
  // And it settles, in the band the README's figures use: the decay rate is the first swings',
  // and the linear optimum on d_min (9e5, before commissioning.suggest_d_min) decayed as fast
  // but rang on for 85 s at small amplitude in 5 of 8 loop delays. The knock ends either at rest
  // (settled in ~2 s) or in a hunting limit cycle of 5-6 mm at the tip that keeps the force above
  // the 5 % band for 30-85 s, and which one changes with 0.2 ms of delay: so the settle time is
  // the median over eight delays, 0.6-2.0 ms (the suggestion: 1.91 s; 9e5: 85 s; fixed: 1.40 s).
  RunOptions fixed;
  fixed.config_path = a.config_path;
  fixed.damping = true;
  const auto median_settle_s = [&](RunOptions o) {
    std::vector<double> s;
    for (int i = 0; i < 8; ++i) {
      o.extra_delay_ms = 0.2 * i;
      const RunResult res = run_lockstep(plant, knock, o);
      s.push_back(res.decay.settled ? res.decay.settle_time_s : 1e9);
    }
    std::sort(s.begin(), s.end());
    return 0.5 * (s[3] + s[4]);
  };
  const double fixed_settle_s = median_settle_s(fixed);
  const double suggested_settle_s = median_settle_s(a);
  EXPECT_LE(suggested_settle_s, 2.0 * fixed_settle_s)
      << "fixed c, d settle in " << fixed_settle_s << " s (medians over the delays)";
  EXPECT_GE(r.suggestion.d_Ns_per_m, p.suggest_d_min_Ns_per_m);
}

// `commission apply` sets the valve test's play too: led through it, the suggestion does not hunt
// at rest at any of the eight delays (without it, 6 of 8 ring for 27-85 s; README,
// "Commissioning a pump").
TEST(CommissionLockstep, WithTheMeasuredPlayTheSuggestionSettlesAtEveryDelay) {
  const CommissionResult& r = nominal();
  ASSERT_TRUE(r.suggestion.ok) << r.suggestion.reason;
  ASSERT_TRUE(r.valve.ok) << r.valve.reason;
  const PlantConfig plant = load_plant(kAssets + "/plants/default.toml");
  const Scenario knock = load_scenario(kAssets + "/scenarios/tip-impulse.toml");
  for (int i = 0; i < 8; ++i) {
    RunOptions o;
    o.config_path = kAssets + "/config/boomdampd.toml";
    o.damping = true;
    o.c_N_per_m = r.suggestion.c_N_per_m;
    o.d_Ns_per_m = r.suggestion.d_Ns_per_m;
    o.valve_hysteresis = std::clamp(r.valve.hysteresis, 0.0, 0.1);
    o.extra_delay_ms = 0.2 * i;
    const RunResult res = run_lockstep(plant, knock, o);
    EXPECT_TRUE(res.decay.settled && res.decay.settle_time_s <= 2.5)
        << "delay +" << o.extra_delay_ms << " ms: " << res.decay.settle_time_s << " s";
    EXPECT_TRUE(res.faults.empty()) << res.faults.front();
  }
}

TEST(CommissionLockstep, ALostSensorMidStepHoldsTheValveWithinItsDetectionTime) {
  CommissionOptions o;
  o.config_path = kAssets + "/config/boomdampd.toml";
  o.boom = false;
  o.faults = {"drop:cyl_state@8+0.5"};  // mid-sweep: the valve test runs from 2 s
  const CommissionResult r = run_commission(load_plant(kAssets + "/plants/default.toml"), o);
  EXPECT_EQ(r.valve_run.state, "aborted");
  EXPECT_EQ(r.valve_run.abort_reason, "condition_active");
  // CYL_STATE's timeout is 10 ms; the valve takes the hold one 2 ms period after the cycle.
  EXPECT_GT(r.valve_run.hold_s, 8.0);
  EXPECT_LE(r.valve_run.hold_s - 8.0, 0.010 + 0.0045);
  EXPECT_FALSE(r.valve.ok);
}

// Issue 18 §1: the pump's and the pose's messages take nothing from the valve test, so losing
// them (a warning) does not end it, where a lost sensor does (above).
TEST(CommissionLockstep, ALostPoseOrPumpMessageDoesNotEndATest) {
  CommissionOptions o;
  o.config_path = kAssets + "/config/boomdampd.toml";
  o.boom = false;
  o.faults = {"drop:boom_pose@8", "bad_checksum:pump_state@8"};
  const CommissionResult r = run_commission(load_plant(kAssets + "/plants/default.toml"), o);
  EXPECT_EQ(r.valve_run.state, "done") << r.valve_run.abort_reason;
  EXPECT_TRUE(r.valve.ok) << r.valve.reason;
  EXPECT_NEAR(r.valve.dead_band, r.valve_dead_band_true, 0.005);
  // ... and the warnings were there to be ignored.
  const auto has = [&](const std::string& name) {
    return std::find(r.faults.begin(), r.faults.end(), name) != r.faults.end();
  };
  EXPECT_TRUE(has("boom_pose_timeout"));
  EXPECT_TRUE(has("pump_state_bad_checksum"));
}

TEST(CommissionLockstep, ReleasingTheHoldToRunControlHoldsTheValve) {
  CommissionOptions o;
  o.config_path = kAssets + "/config/boomdampd.toml";
  o.boom = false;
  o.release_at_s = 8.0;  // mid-sweep, the valve driven
  const CommissionResult r = run_commission(load_plant(kAssets + "/plants/default.toml"), o);
  EXPECT_EQ(r.valve_run.state, "aborted");
  EXPECT_EQ(r.valve_run.abort_reason, "hold_to_run_released");
  // The panel's last stamp ages for loop::kTestHoldTimeoutNs (300 ms); then one cycle, one period.
  EXPECT_GT(r.valve_run.hold_s - 8.0, 0.29);
  EXPECT_LE(r.valve_run.hold_s - 8.0, 0.300 + 0.0045);
  EXPECT_FALSE(r.valve.ok);
}

}  // namespace
}  // namespace boomdamp::sim
