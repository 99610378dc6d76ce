// The telemetry message (issue 21, item 2): every key the HMI and boomdampctl read, from one
// sample, its KPIs and what the server adds; the KPIs' figures only when they are valid; the
// faults from the sample's own active set, most important first.
#include "boomdamp/server/telemetry_json.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "boomdamp/safety/fault.hpp"
#include "boomdamp/server/commissioning.hpp"

using boomdamp::hub::Kpi;
using boomdamp::hub::KpiReason;
using boomdamp::loop::TelemetrySample;
using boomdamp::server::fault_details;
using boomdamp::server::schedule_table_json;
using boomdamp::server::telemetry_json;
using boomdamp::server::TelemetryContext;
namespace safety = boomdamp::safety;

namespace {

void set_fault(std::array<std::uint64_t, 4>* words, safety::Fault f) {
  const auto c = safety::fault_code(f);
  (*words)[c / 64] |= std::uint64_t{1} << (c % 64);
}

}  // namespace

TEST(TelemetryJson, EveryKeyFromTheSampleAndTheContext) {
  TelemetrySample s;
  s.t_ns = 3'500'000'000ULL;
  s.rod_force_N = 170e3;
  s.piston_position_m = 0.7;
  s.valve_enable = true;
  s.state = static_cast<std::uint8_t>(safety::State::kDamping);
  s.c_N_per_m = 9.3e5;
  s.d_Ns_per_m = 1.2e6;
  Kpi kpi;
  kpi.amplitude_N = 12e3;
  kpi.decay_time_s = 2.5;
  kpi.damping_ratio = 0.08;
  kpi.valid = true;
  kpi.reason = KpiReason::kValid;
  boomdamp::control::ControllerParams params;
  params.c_min_N_per_m = 3e5;
  params.d_max_Ns_per_m = 4e6;
  TelemetryContext ctx;
  ctx.t0_ns = 1'000'000'000ULL;
  ctx.now_ns = 3'502'000'000ULL;
  ctx.wake_p50_ns = 20'000;
  ctx.wake_p99_ns = 80'000;
  ctx.cycles = 2500;
  ctx.overruns = 1;
  ctx.sensors_ready = true;
  ctx.params = &params;
  ctx.store_ok = false;
  ctx.store_error = "disk full";

  const auto j = telemetry_json(s, kpi, ctx);
  EXPECT_EQ(j["type"], "telemetry");
  EXPECT_DOUBLE_EQ(j["t_s"].get<double>(), 2.5);
  EXPECT_EQ(j["rod_force_N"], 170e3);
  EXPECT_EQ(j["valve_enable"], true);
  EXPECT_EQ(j["state"], "damping");
  EXPECT_EQ(j["limits"]["c_min_N_per_m"], 3e5);
  EXPECT_EQ(j["limits"]["d_max_Ns_per_m"], 4e6);
  EXPECT_EQ(j["loop"]["cycles"], 2500);
  EXPECT_DOUBLE_EQ(j["loop"]["wake_p99_us"].get<double>(), 80.0);
  EXPECT_EQ(j["link"]["sensors_ready"], true);
  EXPECT_DOUBLE_EQ(j["link"]["data_age_ms"].get<double>(), 2.0);
  EXPECT_EQ(j["kpi"]["decay_time_s"], 2.5);
  EXPECT_EQ(j["kpi"]["valid"], true);
  EXPECT_EQ(j["kpi"]["reason"], "valid");
  EXPECT_EQ(j["store"]["ok"], false);
  EXPECT_EQ(j["store"]["error"], "disk full");
  EXPECT_TRUE(j["faults"].empty());
  for (const char* key :
       {"piston_velocity_m_s", "v_set_m_s", "valve_command", "supply_pressure_Pa", "pressure_A_Pa",
        "pressure_B_Pa", "spring_base_m", "fault_details", "first_fault", "fault_action",
        "hold_cause", "sensor_lost", "valve_fault_code", "c_N_per_m", "d_Ns_per_m"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
}

// Issue 18 §1: what the pump controller and the inclinometers said, and whether it is usable.
TEST(TelemetryJson, PumpAndPoseWithTheirState) {
  TelemetrySample s;
  auto j = telemetry_json(s, Kpi{}, TelemetryContext{});
  EXPECT_EQ(j["pump"]["state"], "absent");
  EXPECT_EQ(j["pose"]["state"], "absent");
  EXPECT_EQ(j["pose"]["inclination_deg"].size(), 4U);
  s.machine.pump = {.pumping = 1,
                    .line_filled = 1,
                    .stroke_count = 200,
                    .delivery_rate_m3_per_h = 140.5,
                    .concrete_pressure_Pa = 7.5e6};
  s.machine.pump_heard = s.machine.pump_fresh = true;
  s.machine.pose = {.inclination_a_deg = 45,
                    .inclination_b_deg = 50,
                    .inclination_c_deg = 60,
                    .inclination_d_deg = 55};
  s.machine.pose_heard = true;  // heard once, not fresh now
  j = telemetry_json(s, Kpi{}, TelemetryContext{});
  EXPECT_EQ(j["pump"]["state"], "ok");
  EXPECT_EQ(j["pump"]["pumping"], true);
  EXPECT_EQ(j["pump"]["line_filled"], true);
  EXPECT_EQ(j["pump"]["strokes"], 200);
  EXPECT_DOUBLE_EQ(j["pump"]["delivery_rate_m3_h"].get<double>(), 140.5);
  EXPECT_DOUBLE_EQ(j["pump"]["concrete_pressure_Pa"].get<double>(), 7.5e6);
  EXPECT_EQ(j["pose"]["state"], "lost");
  EXPECT_EQ(j["pose"]["inclination_deg"][0], 45.0);
  EXPECT_EQ(j["pose"]["inclination_deg"][3], 55.0);
  // The schedule: enabled by the parameters, active by the sample.
  EXPECT_EQ(j["schedule"]["enabled"], false);
  EXPECT_EQ(j["schedule"]["active"], false);
  boomdamp::control::ControllerParams params = boomdamp::control::default_params();
  params.schedule_enabled = 1;
  params.schedule.size = 2;
  TelemetryContext ctx;
  ctx.params = &params;
  s.scheduled = true;
  j = telemetry_json(s, Kpi{}, ctx);
  EXPECT_EQ(j["schedule"]["enabled"], true);
  EXPECT_EQ(j["schedule"]["active"], true);
  EXPECT_EQ(j["schedule"]["points"], 2);
  // The pose lost: nowhere in the schedule.
  EXPECT_TRUE(j["schedule"]["weights"].empty());
  EXPECT_TRUE(j["schedule"]["at_pose"].is_null());
}

// Where the boom is in the schedule (issue 18 §2, the technician's screen): each point's share at
// the pose, the loop's (c, d) there whether or not the schedule is on, and the points themselves.
TEST(TelemetryJson, WhereTheBoomIsInTheSchedule) {
  namespace control = boomdamp::control;
  control::ControllerParams params = control::default_params();
  params.schedule_enabled = 0;  // off: the screen still shows what it would set
  params.schedule.size = 3;
  params.schedule.points[0] = {{0, 0, 0, 0}, 1, 1.0e6, 1.2e6};
  params.schedule.points[1] = {{40, 0, 0, 0}, 1, 2.0e6, 1.2e6};
  params.schedule.points[2] = {{0, 0, 0, 0}, 0, 3.0e6, 1.2e6};  // the line empty
  TelemetrySample s;
  s.machine.pose = {.inclination_a_deg = 10};
  s.machine.pose_heard = s.machine.pose_fresh = true;
  s.machine.pump.line_filled = 1;
  s.machine.pump_heard = s.machine.pump_fresh = true;
  TelemetryContext ctx;
  ctx.params = &params;
  const auto j = telemetry_json(s, Kpi{}, ctx);
  const auto& w = j["schedule"]["weights"];
  ASSERT_EQ(w.size(), 3U);
  // Inverse square distances 1/100, 1/900 and 1/(100 + 900) (the other fill 30 deg away).
  const double sum = 1.0 / 100 + 1.0 / 900 + 1.0 / 1000;
  EXPECT_NEAR(w[0].get<double>(), 0.01 / sum, 1e-4);
  EXPECT_NEAR(w[1].get<double>(), (1.0 / 900) / sum, 1e-4);
  EXPECT_NEAR(w[2].get<double>(), 0.001 / sum, 1e-4);
  double c = 0, d = 0;
  control::PoseInput pose{true, {10, 0, 0, 0}, 1};
  ASSERT_TRUE(control::schedule_values(params, pose, c, d));
  EXPECT_FALSE(control::schedule_gains(params, pose, c, d));  // off: the loop keeps the fixed
  EXPECT_DOUBLE_EQ(j["schedule"]["at_pose"]["c_N_per_m"].get<double>(), c);
  EXPECT_GT(c, 1.0e6);
  EXPECT_LT(c, 2.0e6);
  EXPECT_NEAR(j["schedule"]["at_pose"]["d_Ns_per_m"].get<double>(), 1.2e6, 1e-3);
  // On a point: all of it.
  s.machine.pose = {};
  const auto k = telemetry_json(s, Kpi{}, ctx);
  EXPECT_EQ(k["schedule"]["weights"][0], 1.0);
  EXPECT_EQ(k["schedule"]["weights"][2], 0.0);
  EXPECT_NEAR(k["schedule"]["at_pose"]["c_N_per_m"].get<double>(), 1.0e6, 1e-3);
  // The table, with the config's names.
  const auto t = schedule_table_json(params.schedule, {"yard", "reach"});
  ASSERT_EQ(t.size(), 3U);
  EXPECT_EQ(t[0]["name"], "yard");
  EXPECT_EQ(t[2]["name"], "");
  EXPECT_EQ(t[1]["line"], "full");
  EXPECT_EQ(t[2]["line"], "empty");
  EXPECT_EQ(t[1]["inclination_deg"][0], 40.0);
  EXPECT_EQ(t[1]["c_N_per_m"], 2.0e6);
}

TEST(TelemetryJson, KpiFiguresOnlyWhenValid) {
  TelemetrySample s;
  Kpi kpi;
  kpi.amplitude_N = 1e3;
  kpi.decay_time_s = 40;  // a leftover of an earlier estimate
  kpi.damping_ratio = 0.01;
  kpi.valid = false;
  kpi.reason = KpiReason::kCalm;
  TelemetryContext ctx;
  auto j = telemetry_json(s, kpi, ctx);
  EXPECT_TRUE(j["kpi"]["decay_time_s"].is_null());
  EXPECT_TRUE(j["kpi"]["damping_ratio"].is_null());
  EXPECT_EQ(j["kpi"]["reason"], "calm");
  EXPECT_EQ(j["kpi"]["amplitude_N"], 1e3);
  // Valid but not finite (no estimate yet): null, never NaN in JSON.
  kpi.valid = true;
  kpi.decay_time_s = NAN;
  j = telemetry_json(s, kpi, ctx);
  EXPECT_TRUE(j["kpi"]["decay_time_s"].is_null());
  EXPECT_EQ(j["kpi"]["damping_ratio"], 0.01);
  // A sample newer than "now" (clocks read in the other order): age 0, not a huge number.
  s.t_ns = 10;
  ctx.now_ns = 5;
  EXPECT_EQ(telemetry_json(s, kpi, ctx)["link"]["data_age_ms"], 0.0);
}

TEST(TelemetryJson, TheSamplesFaultsMostImportantFirst) {
  // One of each class, set in the table's reverse order: the details come latching first.
  std::array<std::uint64_t, 4> words{};
  std::array<const safety::FaultInfo*, 4> one{};
  for (const safety::FaultInfo& f : safety::kFaultTable) {
    auto& slot = one[static_cast<std::size_t>(f.fault_class)];
    if (slot == nullptr) slot = &f;
  }
  for (const safety::FaultInfo* f : one) {
    ASSERT_NE(f, nullptr);
    set_fault(&words, f->fault);
  }
  TelemetrySample s;
  s.faults = words;
  const auto j = telemetry_json(s, Kpi{}, TelemetryContext{});
  ASSERT_EQ(j["faults"].size(), 4U);
  const auto details = fault_details(words);
  ASSERT_EQ(details.size(), 4U);
  EXPECT_EQ(details[0]["class"], "latching");
  EXPECT_EQ(details[1]["class"], "transient");
  EXPECT_EQ(details[2]["class"], "motion_stop");
  EXPECT_EQ(details[3]["class"], "warning");
  for (const auto& d : details) EXPECT_FALSE(d["action"].get<std::string>().empty());
  EXPECT_EQ(j["fault_details"], details);
}

// Issue 17: telemetry carries the commissioning summary the technician's screen reads (the HMI's
// side: tests/hmi IpcMessages.CommissioningReachesTheTelemetry, the same keys).
TEST(TelemetryJson, CarriesTheCommissioningSummary) {
  boomdamp::server::Commissioning c;
  boomdamp::loop::LoopStatus status;
  status.test_state.store(static_cast<std::uint8_t>(boomdamp::commission::TestState::kRunning));
  status.test_progress.store(0.4);
  c.running = boomdamp::commission::TestKind::kBoom;
  c.last = "valve done";
  boomdamp::commission::ValveFit v;
  v.ok = true;
  v.dead_band = 0.0392;
  v.offset = 0.0108;
  v.hysteresis = 0.0088;
  c.valve = v;
  boomdamp::commission::BoomFit b;
  b.ok = true;
  b.frequencies_hz = {0.812, 3.028, 7.51, 15.1};
  c.boom = b;
  boomdamp::commission::Suggestion g;
  g.ok = true;
  g.c_N_per_m = 9.88e5;
  g.d_Ns_per_m = 1.02e6;
  g.predicted_settle_s = 0.98;
  c.suggestion = g;
  TelemetryContext ctx;
  const auto summary = boomdamp::server::commission_summary_json(c, status);
  ctx.commissioning = &summary;
  const auto j = telemetry_json(TelemetrySample{}, Kpi{}, ctx);
  const auto& s = j["commissioning"];
  EXPECT_EQ(s["running"], "boom");
  EXPECT_EQ(s["state"], "running");
  EXPECT_DOUBLE_EQ(s["progress"].get<double>(), 0.4);
  EXPECT_EQ(s["last"], "valve done");
  EXPECT_DOUBLE_EQ(s["valve"]["dead_band"].get<double>(), 0.0392);
  EXPECT_DOUBLE_EQ(s["valve"]["offset"].get<double>(), 0.0108);
  EXPECT_EQ(s["modes_hz"].size(), 3U);  // the first three
  EXPECT_DOUBLE_EQ(s["suggestion"]["d_Ns_per_m"].get<double>(), 1.02e6);
  EXPECT_LT(j.dump().size(), 2048U);  // what the server admits per message
  // Without it (a TelemetryContext of an older caller): no key.
  EXPECT_FALSE(
      telemetry_json(TelemetrySample{}, Kpi{}, TelemetryContext{}).contains("commissioning"));
}
