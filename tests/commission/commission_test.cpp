// Commissioning's pure parts (issue 17) on synthetic machines whose answers are known: the test
// signal against a valve with a known dead band, null and play; the ringdown identification
// against known modes; eq. 9's closed loop against a mass on a spring-damper.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <numbers>
#include <random>
#include <vector>

#include "boomdamp/commission/analysis.hpp"
#include "boomdamp/commission/record.hpp"
#include "boomdamp/commission/test_signal.hpp"
#include "boomdamp/daemon/config.hpp"

namespace boomdamp::commission {
namespace {

constexpr double kPi = std::numbers::pi;

control::ControllerParams config_params() {
  return daemon::load_daemon_config(std::string(BOOMDAMP_ASSETS) + "/config/boomdampd.toml")
      .controller;
}

// A valve that meters exactly as eqs. 14/15 assume, with its own edges and a play between spool
// and metering edge, on a piston that follows the flow (no boom, no oil): what the valve test
// must find whatever the boom does.
struct SyntheticValve {
  control::ControllerParams p;
  double edge_pos = 0.05, edge_neg = -0.03, play = 0.01, gain_pos = 1.0, gain_neg = 0.9;
  double metering = 0, y = 0.75;
  control::Measurements m() const {
    control::Measurements r;
    r.piston_position_m = y;
    r.rod_force_N = 170e3;
    r.supply_pressure_Pa = 30e6;
    r.pressure_A_Pa = 8.5e6;
    r.pressure_B_Pa = 3e6;
    return r;
  }
  void step(const TestOutput& out, double dt) {
    const double spool = out.enable ? out.command : 0.0;
    metering = std::clamp(metering, spool - 0.5 * play, spool + 0.5 * play);
    double opening = 0;
    if (metering > edge_pos) opening = gain_pos * (metering - edge_pos);
    if (metering < edge_neg) opening = gain_neg * (metering - edge_neg);
    const control::Measurements now = m();
    const double dp = opening >= 0 ? now.supply_pressure_Pa - now.pressure_A_Pa
                                   : now.pressure_A_Pa - p.tank_pressure_Pa;
    y += opening * p.valve_flow_coefficient * std::sqrt(dp) / p.piston_area_m2 * dt;
  }
};

TEST(CommissionPlan, TheIssuesBoundsAreTheOuterLimits) {
  TestPlan plan;
  EXPECT_EQ(plan_problem(plan), nullptr);
  plan.piston_travel_max_m = 0.021;
  EXPECT_NE(plan_problem(plan), nullptr);
  plan = TestPlan{};
  plan.piston_speed_max_m_s = 0.03;
  EXPECT_NE(plan_problem(plan), nullptr);
  plan = TestPlan{};
  plan.command_max = NAN;
  EXPECT_NE(plan_problem(plan), nullptr);
  plan = TestPlan{};
  plan.kind = TestKind::kNone;
  EXPECT_NE(plan_problem(plan), nullptr);
  TestSignal t;
  EXPECT_FALSE(t.start(plan, SyntheticValve{}.m()));
  EXPECT_EQ(t.state(), TestState::kAborted);
  EXPECT_EQ(t.abort_reason(), AbortReason::kBadPlan);
}

TEST(CommissionValve, TheSweepsFindTheEdgesAndThePlay) {
  const control::ControllerParams p = config_params();
  for (const double play : {0.0, 0.01, 0.02}) {
    SyntheticValve v;
    v.p = p;
    v.play = play;
    TestSignal t;
    TestPlan plan;
    ASSERT_TRUE(t.start(plan, v.m()));
    const double dt = 0.002;
    double worst_u = 0;
    for (int i = 0; i < 100'000 && t.running(); ++i) {
      const TestOutput out = t.step(v.m(), dt);
      worst_u = std::max(worst_u, std::abs(out.command));
      v.step(out, dt);
    }
    ASSERT_EQ(t.state(), TestState::kDone) << abort_name(t.abort_reason()) << " play " << play;
    EXPECT_LE(worst_u, plan.command_max);
    EXPECT_LE(t.max_travel_m(), plan.piston_travel_max_m);
    EXPECT_LE(t.max_speed_m_s(), plan.piston_speed_max_m_s);
    EXPECT_NEAR(t.start_position_m(), 0.75, 1e-9);
    EXPECT_NEAR(v.y, 0.75, plan.return_tolerance_m + 1e-4);  // brought back
    const ValveFit f = fit_valve(std::span(&t.step_result(0), t.step_count()), p);
    ASSERT_TRUE(f.ok) << f.reason;
    EXPECT_NEAR(f.edge_positive, 0.05, 0.002) << "play " << play;
    EXPECT_NEAR(f.edge_negative, -0.03, 0.002) << "play " << play;
    EXPECT_NEAR(f.offset, 0.01, 0.002);
    EXPECT_NEAR(f.dead_band, 0.04, 0.002);
    EXPECT_NEAR(f.hysteresis, play, 0.003) << "play " << play;
    // Gains in the plant file's terms: opening per command times (1 - dead band).
    EXPECT_NEAR(f.gain_positive, 1.0 * (1 - 0.04), 0.05);
    EXPECT_NEAR(f.gain_negative, 0.9 * (1 - 0.04), 0.05);
    // The proposed curve crosses zero where the edges were measured.
    EXPECT_NEAR(control::invert_valve_curve(f.curve, 1e-9, 0), f.edge_positive, 1e-6);
    EXPECT_NEAR(control::invert_valve_curve(f.curve, -1e-9, 0), f.edge_negative, 1e-6);
    // What apply sets: the measured play, never below 0 (a valve without play measures ~0 +-).
    EXPECT_EQ(proposed_valve_hysteresis(f), std::max(f.hysteresis, 0.0));
  }
  ValveFit wide;
  wide.hysteresis = -0.0003;
  EXPECT_EQ(proposed_valve_hysteresis(wide), 0.0);
  wide.hysteresis = 0.25;
  EXPECT_EQ(proposed_valve_hysteresis(wide), 0.1) << "the parameter's range";
}

TEST(CommissionValve, AValveThatDoesNotOpenIsRefusedWithTheReason) {
  const control::ControllerParams p = config_params();
  SyntheticValve v;
  v.p = p;
  v.edge_pos = 0.5;  // beyond command_max
  TestSignal t;
  ASSERT_TRUE(t.start(TestPlan{}, v.m()));
  for (int i = 0; i < 100'000 && t.running(); ++i) v.step(t.step(v.m(), 0.002), 0.002);
  const ValveFit f = fit_valve(std::span(&t.step_result(0), t.step_count()), p);
  EXPECT_FALSE(f.ok);
  EXPECT_NE(f.reason.find("+ rising"), std::string::npos) << f.reason;
}

TEST(CommissionValve, APistonThatKeepsMovingIsNotAtRest) {
  TestSignal t;
  TestPlan plan;
  plan.rest_timeout_s = 3;
  SyntheticValve v;
  ASSERT_TRUE(t.start(plan, v.m()));
  double time = 0;
  while (t.running() && time < 10) {
    control::Measurements m = v.m();
    m.piston_position_m += 0.002 * std::sin(2 * kPi * 0.8 * time);  // the boom still swinging
    const TestOutput out = t.step(m, 0.002);
    EXPECT_FALSE(out.enable);
    time += 0.002;
  }
  EXPECT_EQ(t.abort_reason(), AbortReason::kNotAtRest);
  EXPECT_NEAR(time, 3.0, 0.01);
}

TEST(CommissionValve, AnAbortHoldsAtOnce) {
  const control::ControllerParams p = config_params();
  SyntheticValve v;
  v.p = p;
  TestSignal t;
  ASSERT_TRUE(t.start(TestPlan{}, v.m()));
  bool driven = false;
  for (int i = 0; i < 5000 && !driven; ++i) {
    const TestOutput out = t.step(v.m(), 0.002);
    driven = out.enable && out.command != 0;
    v.step(out, 0.002);
  }
  ASSERT_TRUE(driven);
  t.abort(AbortReason::kReleased);
  EXPECT_FALSE(t.running());
  EXPECT_FALSE(t.step(v.m(), 0.002).enable);
  EXPECT_EQ(t.abort_reason(), AbortReason::kReleased);
}

// A boom test's record from known modes: the piston pulses, then the valve is held and the force
// rings as the sum of two damped modes; the piston gives way to it on an oil column of k.
std::vector<RecordSample> synthetic_ringdowns(double amplitude_N, double noise_N) {
  std::vector<RecordSample> rec;
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0, noise_N);
  const double dt = 0.002, k = 4e7;
  const double f[2] = {0.8, 3.0}, z[2] = {0.01, 0.02}, a[2] = {1.0, 0.5};
  double t = 0;
  const auto add = [&](Phase ph, double dur, bool ring) {
    for (double s = 0; s < dur; s += dt, t += dt) {
      double F = 0;
      if (ring) {
        for (int i = 0; i < 2; ++i) {
          const double w = 2 * kPi * f[i];
          F += amplitude_N * a[i] * std::exp(-z[i] * w * s) *
               std::cos(w * std::sqrt(1 - z[i] * z[i]) * s);
        }
      }
      RecordSample r;
      r.t_s = t;
      r.force_N = 170e3 + F + noise(rng);
      r.position_m = 0.75 - F / k;
      r.phase = static_cast<std::uint8_t>(ph);
      rec.push_back(r);
    }
  };
  add(Phase::kRest, 1.0, false);
  add(Phase::kPulse, 0.25, false);
  add(Phase::kRingdown, 12.0, true);
  add(Phase::kPulse, 0.25, false);
  add(Phase::kRingdown, 12.0, true);
  return rec;
}

TEST(CommissionBoom, TheRingdownsGiveTheModes) {
  const std::vector<RecordSample> rec = synthetic_ringdowns(8000, 300);
  const BoomFit fit = identify_boom(rec);
  ASSERT_TRUE(fit.ok) << fit.reason;
  ASSERT_GE(fit.frequencies_hz.size(), 2U);
  EXPECT_NEAR(fit.frequencies_hz[0], 0.8, 0.8 * 0.005);
  EXPECT_NEAR(fit.frequencies_hz[1], 3.0, 3.0 * 0.005);
  EXPECT_NEAR(fit.damping_ratios[0], 0.01, 0.002);
  EXPECT_NEAR(fit.damping_ratios[1], 0.02, 0.003);
  EXPECT_GT(fit.fit_quality, 0.99);
  EXPECT_NEAR(fit.noise_N, 300 / std::sqrt(10.0), 15);  // per 50 Hz block
  EXPECT_NEAR(fit.oil_stiffness_N_per_m, 4e7, 4e6);
}

TEST(CommissionBoom, TooLittleExcitationIsRefusedWithTheFigures) {
  const BoomFit fit = identify_boom(synthetic_ringdowns(500, 300));
  EXPECT_FALSE(fit.ok);
  EXPECT_NE(fit.reason.find("too little excitation"), std::string::npos) << fit.reason;
  // A record without a ringdown (a valve test's) is no boom test.
  std::vector<RecordSample> rec = synthetic_ringdowns(8000, 300);
  for (RecordSample& r : rec) {
    if (r.phase == static_cast<std::uint8_t>(Phase::kRingdown)) {
      r.phase = static_cast<std::uint8_t>(Phase::kSweep);
    }
  }
  EXPECT_NE(identify_boom(rec).reason.find("no ringdown"), std::string::npos);
}

// Eq. 9 on a boom that is a mass m at the rod: Z = m s^2, so with the element m s^2 + d s + c = 0
// decays at d / 2m while underdamped. Through the oil k, H = k Z / (k + Z) = k - (k^2/m) / (s^2 +
// k/m): one mode at sqrt(k/m), no damping, alpha = -k^2/m, h_inf = k.
TEST(CommissionSuggest, TheClosedLoopOfAMassIsTheTextbooks) {
  const double m = 2e5, k = 4e7;
  BoomFit fit;
  fit.ok = true;
  fit.sample_time_s = 0.02;
  fit.frequencies_hz = {std::sqrt(k / m) / (2 * kPi)};
  fit.damping_ratios = {0.0};
  fit.residue_alpha = {-k * k / m};
  fit.residue_beta = {0.0};
  fit.direct_stiffness_N_per_m = k;
  fit.oil_stiffness_N_per_m = k;
  for (const auto& [c, d] : {std::pair{1.5e6, 9e5}, std::pair{3e6, 1.2e6}, std::pair{6e6, 2e6}}) {
    ASSERT_LT(d * d, 4 * m * c);
    EXPECT_NEAR(closed_loop_decay_rate(fit, c, d), d / (2 * m), 1e-3 * d / (2 * m))
        << c << " " << d;
  }
  // Overdamped: the slow real root.
  const double c = 3e5, d = 4e6;
  const double slow = (d - std::sqrt(d * d - 4 * m * c)) / (2 * m);
  EXPECT_NEAR(closed_loop_decay_rate(fit, c, d), slow, 1e-3 * slow);
  // The best inside the limits: for a mass, the most c, critically damped: sqrt(c_max / m).
  control::ControllerParams p = config_params();
  const Suggestion s = suggest_spring_damper(fit, p);
  ASSERT_TRUE(s.ok) << s.reason;
  EXPECT_GE(s.c_N_per_m, p.c_min_N_per_m);
  EXPECT_LE(s.c_N_per_m, p.c_max_N_per_m);
  EXPECT_GE(s.d_Ns_per_m, p.d_min_Ns_per_m);
  EXPECT_LE(s.d_Ns_per_m, p.d_max_Ns_per_m);
  const double best = std::sqrt(p.c_max_N_per_m / m);
  EXPECT_NEAR(s.decay_rate_1_s, best, 0.01 * best);
  EXPECT_NEAR(s.d_Ns_per_m, 2 * std::sqrt(m * p.c_max_N_per_m),
              0.05 * 2 * std::sqrt(m * p.c_max_N_per_m));
  EXPECT_NEAR(s.predicted_settle_s, 3 / s.decay_rate_1_s, 1e-9);
}

// ---- What is kept of a test (commission/record.hpp) ----

TEST(CommissionRecord, TheRawRecordRoundTripsThroughItsBlob) {
  std::vector<RecordSample> rec(3);
  for (std::size_t i = 0; i < rec.size(); ++i) {
    rec[i].t_s = 0.002 * static_cast<double>(i);
    rec[i].command = -0.0123 * static_cast<double>(i);
    rec[i].position_m = 0.75 + 1e-7 * static_cast<double>(i);
    rec[i].force_N = 170512.25;
    rec[i].supply_pressure_Pa = 2.1e7;
    rec[i].pressure_A_Pa = 1.3e7;
    rec[i].pressure_B_Pa = 4.5e5;
    rec[i].phase = static_cast<std::uint8_t>(Phase::kRingdown);
    rec[i].enable = i % 2;
  }
  const std::vector<std::uint8_t> blob = pack_record(rec);
  ASSERT_EQ(blob.size(), rec.size() * kRecordColumns * sizeof(double));
  const std::vector<RecordSample> back = unpack_record(blob);
  ASSERT_EQ(back.size(), rec.size());
  for (std::size_t i = 0; i < rec.size(); ++i) {
    EXPECT_EQ(back[i].t_s, rec[i].t_s);
    EXPECT_EQ(back[i].command, rec[i].command);
    EXPECT_EQ(back[i].position_m, rec[i].position_m);
    EXPECT_EQ(back[i].force_N, rec[i].force_N);
    EXPECT_EQ(back[i].pressure_B_Pa, rec[i].pressure_B_Pa);
    EXPECT_EQ(back[i].phase, rec[i].phase);
    EXPECT_EQ(back[i].enable, rec[i].enable);
  }
  // The first column is time, little-endian float64 (what numpy.frombuffer('<f8') reads).
  double t1 = 0;
  std::memcpy(&t1, blob.data() + kRecordColumns * sizeof(double), sizeof t1);
  EXPECT_EQ(t1, 0.002);
  const std::vector<std::uint8_t> cut(blob.begin(), blob.end() - 1);
  EXPECT_THROW(unpack_record(cut), std::invalid_argument);
}

TEST(CommissionRecord, AValveTestIsKeptWithItsFiguresDrawingAndRecord) {
  const control::ControllerParams p = config_params();
  SyntheticValve v;
  v.p = p;
  v.play = 0.01;
  TestSignal t;
  ASSERT_TRUE(t.start(TestPlan{}, v.m()));
  for (int i = 0; i < 100'000 && t.running(); ++i) v.step(t.step(v.m(), 0.002), 0.002);
  ASSERT_EQ(t.state(), TestState::kDone);
  const ValveFit f = fit_valve(std::span(&t.step_result(0), t.step_count()), p);
  ASSERT_TRUE(f.ok) << f.reason;
  // Every step is a point; the ones on the edge lines are marked, as many as the lines took.
  ASSERT_EQ(f.points.size(), t.step_count());
  int used = 0, line_points = 0;
  for (const ValvePoint& pt : f.points) used += pt.used ? 1 : 0;
  for (const EdgeLine& l : f.lines) line_points += l.points;
  EXPECT_EQ(used, line_points);
  const KeptTest k = keep_test(t, &f, nullptr, nullptr, p.valve_curve);
  const nlohmann::json r = nlohmann::json::parse(k.result_json);
  EXPECT_EQ(k.kind, "valve");
  EXPECT_EQ(k.outcome, "done");
  EXPECT_TRUE(k.reason.empty());
  EXPECT_EQ(r["valve"]["valve_dead_band"].get<double>(), f.dead_band);
  EXPECT_EQ(r["plan"]["piston_travel_max_m"].get<double>(), 0.02);
  EXPECT_EQ(r["drawing"]["valve"]["steps"]["command"].size(), t.step_count());
  EXPECT_EQ(r["drawing"]["valve"]["lines"].size(), 4u);
  EXPECT_NEAR(r["drawing"]["valve"]["config_edge_positive"].get<double>(),
              control::invert_valve_curve(p.valve_curve, 1e-9, 0), 1e-12);
  EXPECT_EQ(k.record.size(), t.sample_count() * kRecordColumns * sizeof(double));
  EXPECT_EQ(unpack_record(k.record).back().t_s, t.sample(t.sample_count() - 1).t_s);
}

TEST(CommissionRecord, AnAbortedTestIsKeptWithItsReasonAndNoAnalysis) {
  TestSignal t;
  TestPlan plan;
  plan.kind = TestKind::kBoom;
  SyntheticValve v;
  v.p = config_params();
  ASSERT_TRUE(t.start(plan, v.m()));
  for (int i = 0; i < 100; ++i) v.step(t.step(v.m(), 0.002), 0.002);
  t.abort(AbortReason::kReleased);
  const KeptTest k = keep_test(t, nullptr, nullptr, nullptr, config_params().valve_curve);
  const nlohmann::json r = nlohmann::json::parse(k.result_json);
  EXPECT_EQ(k.kind, "boom");
  EXPECT_EQ(k.outcome, "aborted");
  EXPECT_EQ(k.reason, "hold_to_run_released");
  EXPECT_EQ(r["abort_reason"], "hold_to_run_released");
  EXPECT_TRUE(r["boom"].is_null());
  EXPECT_TRUE(r["suggestion"].is_null());
  EXPECT_FALSE(r["drawing"].contains("boom"));
  EXPECT_EQ(k.record.size(), t.sample_count() * kRecordColumns * sizeof(double));
}

}  // namespace
}  // namespace boomdamp::commission
