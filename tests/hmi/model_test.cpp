// The HMI's app state without any drawing: time advanced by hand, commands read from the outbox,
// replies fed back as the IPC client would.
#include "app/model.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <set>
#include <thread>

#include "app/scenes.hpp"
#include "app/script.hpp"
#include "app/session_data.hpp"
#include "app/tune.hpp"

namespace boomdamp::hmi {
namespace {

Telemetry Sample(double force_N, DampingState state = DampingState::kStandby) {
  Telemetry t;
  t.rod_force_N = force_N;
  t.state = state;
  t.sensors_ready = true;
  t.data_age_ms = 5;
  t.limits = Limits{3e5, 6e6, 7e5, 4e6};
  t.c_N_per_m = 9.3e5;
  t.d_Ns_per_m = 1.2e6;
  return t;
}

AppModel Connected(double t_s = 0) {
  AppModel m;
  m.OnConnecting("/tmp/x.sock", t_s);
  m.OnWelcome(Role::kOperator, FixtureParams(), t_s);
  m.OnTelemetry(Sample(170e3), t_s);
  return m;
}

TEST(Model, LiveNeedsFreshTelemetryReadySensorsAndYoungData) {
  AppModel m = Connected(10.0);
  EXPECT_TRUE(m.Live(10.2));
  EXPECT_TRUE(m.Live(10.5));
  EXPECT_FALSE(m.Live(10.51)) << "0.5 s without telemetry is stale";
  EXPECT_NE(m.NotLiveReason(11.0).find("no telemetry"), std::string::npos);

  Telemetry t = Sample(170e3);
  t.sensors_ready = false;
  m.OnTelemetry(t, 11.0);
  EXPECT_FALSE(m.Live(11.0));
  EXPECT_TRUE(m.LinkLive(11.0)) << "the daemon is there, only its sensors are not";
  EXPECT_EQ(m.NotLiveReason(11.0), "sensors not ready");

  t = Sample(170e3);
  t.data_age_ms = 400;
  m.OnTelemetry(t, 12.0);
  EXPECT_FALSE(m.Live(12.0));
  EXPECT_TRUE(m.LinkLive(12.0));
}

TEST(Model, DisconnectGreysAtOnceAndFailsWhatWasInFlight) {
  AppModel m = Connected(1.0);
  m.RequestDamping(true, 1.1);
  ASSERT_EQ(m.TakeOutbox().size(), 1u);
  ASSERT_TRUE(m.Pending("damping"));
  m.OnDisconnected("the daemon closed the connection", 1.45, 1.2);
  EXPECT_FALSE(m.Live(1.2));
  EXPECT_FALSE(m.LinkLive(1.2));
  EXPECT_EQ(m.link().phase, LinkPhase::kLost);
  const Feedback* fb = m.FeedbackFor("damping", 1.2);
  ASSERT_NE(fb, nullptr);
  EXPECT_FALSE(fb->pending);
  EXPECT_FALSE(fb->ok);
  // Nothing is queued for later: a request must not fire when the link comes back.
  m.RequestDamping(true, 1.3);
  EXPECT_TRUE(m.TakeOutbox().empty());
}

TEST(Model, CAndDRequestsAreClampedToTheLimits) {
  AppModel m = Connected();
  m.RequestC(9e6, 0.1);
  m.RequestD(1e3, 0.1);
  const auto out = m.TakeOutbox();
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[0].kind, Command::Kind::kSet);
  EXPECT_EQ(out[0].name, "c_N_per_m");
  EXPECT_DOUBLE_EQ(out[0].value, 6e6);
  EXPECT_EQ(out[1].name, "d_Ns_per_m");
  EXPECT_DOUBLE_EQ(out[1].value, 7e5);
}

TEST(Model, RefusalIsKeptForTheView) {
  AppModel m = Connected();
  m.RequestC(5e6, 0.1);
  const auto out = m.TakeOutbox();
  ASSERT_EQ(out.size(), 1u);
  m.OnReply(out[0].id, false, "c_N_per_m 5e6 outside [3e5, 4e6] N/m", 0.2);
  const Feedback* fb = m.FeedbackFor("c", 0.3);
  ASSERT_NE(fb, nullptr);
  EXPECT_FALSE(fb->ok);
  EXPECT_EQ(fb->text, "c_N_per_m 5e6 outside [3e5, 4e6] N/m");
  EXPECT_EQ(m.FeedbackFor("c", 0.2 + m.config().feedback_show_s + 0.1), nullptr);
}

TEST(Model, JogSendsOnPressHeartbeatsWhileHeldAndStopsOnRelease) {
  AppModel m = Connected(0);
  double t = 0;
  auto live_tick = [&](double dt) {
    t += dt;
    m.OnTelemetry(Sample(170e3), t);
    m.Tick(t);
  };
  m.SetJogInput(+1, t);
  auto out = m.TakeOutbox();
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].kind, Command::Kind::kJog);
  EXPECT_DOUBLE_EQ(out[0].value, 0.05) << "spring_base.jog_rate_max_m_s of the table";
  int heartbeats = 0;
  for (int i = 0; i < 10; ++i) {
    live_tick(0.05);
    m.SetJogInput(+1, t);
    for (const Command& c : m.TakeOutbox()) {
      ASSERT_EQ(c.kind, Command::Kind::kHeartbeat) << "no repeated jog while held";
      ++heartbeats;
    }
  }
  EXPECT_GE(heartbeats, 4);  // 0.5 s held, every 0.1 s
  EXPECT_LE(heartbeats, 5);
  m.SetJogInput(0, t);
  out = m.TakeOutbox();
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].kind, Command::Kind::kJog);
  EXPECT_DOUBLE_EQ(out[0].value, 0.0);
  live_tick(0.2);
  EXPECT_TRUE(m.TakeOutbox().empty()) << "no heartbeats once released";
}

// Issue 17: the commissioning buttons are hold-to-run controls. The first frame held starts the
// test; while held a hold goes out every 0.1 s (the daemon ends the test 0.3 s after the last);
// the release sends a stop at once. Telemetry's `commissioning` reaches the model.
TEST(Model, ACommissioningTestStartsOnPressHoldsWhileHeldAndStopsOnRelease) {
  AppModel m = Connected(0);
  double t = 0;
  m.CommissionHeld("valve", t);
  auto out = m.TakeOutbox();
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].kind, Command::Kind::kCommission);
  EXPECT_EQ(out[0].name, "valve");
  EXPECT_TRUE(m.CommissionHolding());
  int holds = 0;
  for (int i = 0; i < 30; ++i) {  // 0.5 s of frames at 60 Hz
    t += 1.0 / 60;
    m.CommissionHeld("valve", t);
    for (const Command& c : m.TakeOutbox()) {
      ASSERT_EQ(c.kind, Command::Kind::kCommission);
      ASSERT_EQ(c.name, "hold") << "no second start while held";
      ++holds;
    }
  }
  EXPECT_GE(holds, 4);
  EXPECT_LE(holds, 5);
  m.CommissionRelease(t);
  out = m.TakeOutbox();
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].name, "stop");
  EXPECT_FALSE(m.CommissionHolding());
  m.CommissionRelease(t + 0.1);
  EXPECT_TRUE(m.TakeOutbox().empty()) << "one stop per release";

  Telemetry tm = Sample(170e3);
  CommissioningInfo ci;
  ci.running = "boom";
  ci.suggested_c_N_per_m = 9.9e5;
  tm.commissioning = ci;
  m.OnTelemetry(tm, t + 0.2);
  ASSERT_TRUE(m.commissioning());
  EXPECT_EQ(m.commissioning()->running, "boom");
  EXPECT_EQ(m.commissioning()->suggested_c_N_per_m, 9.9e5);
}

TEST(Model, TheWizardFollowsTheRunningTestAndStartsAgainAfterADiscard) {
  AppModel m = Connected(0);
  m.OnWelcome(Role::kTechnician, FixtureParams(), 0);
  EXPECT_EQ(m.wizard_step(), WizardStep::kValve);
  m.WizardGo(WizardStep::kSuggest);
  // A boom test started elsewhere (boomdampctl): the panel shows the test that moves the boom.
  Telemetry tm = Sample(170e3);
  CommissioningInfo ci;
  ci.running = "boom";
  tm.commissioning = ci;
  m.OnTelemetry(tm, 0.1);
  EXPECT_EQ(m.wizard_step(), WizardStep::kBoom);
  // Done: the technician moves on; the daemon's telemetry no longer moves the wizard.
  ci.running = "none";
  ci.suggested_c_N_per_m = 9.9e5;
  tm.commissioning = ci;
  m.WizardGo(WizardStep::kSuggest);
  m.OnTelemetry(tm, 0.2);
  EXPECT_EQ(m.wizard_step(), WizardStep::kSuggest);
  m.TakeOutbox();
  m.CommissionDiscard(0.3);
  const auto out = m.TakeOutbox();
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].kind, Command::Kind::kCommission);
  EXPECT_EQ(out[0].name, "discard");
  EXPECT_TRUE(m.Pending("commission_discard"));
  EXPECT_EQ(m.wizard_step(), WizardStep::kValve);
}

TEST(Model, JogLostLinkNeedsAReleaseBeforeItMovesAgain) {
  AppModel m = Connected(0);
  m.SetJogInput(-1, 0);
  m.TakeOutbox();
  m.OnDisconnected("gone", 1, 0.1);
  EXPECT_EQ(m.jog_direction(), 0);
  EXPECT_TRUE(m.jog_blocked());
  m.OnWelcome(Role::kOperator, FixtureParams(), 0.5);
  m.OnTelemetry(Sample(170e3), 0.5);
  m.SetJogInput(-1, 0.5);  // still held from before
  EXPECT_TRUE(m.TakeOutbox().empty());
  m.SetJogInput(0, 0.6);
  EXPECT_FALSE(m.jog_blocked());
  m.SetJogInput(-1, 0.7);
  const auto out = m.TakeOutbox();
  ASSERT_EQ(out.size(), 1u);
  EXPECT_DOUBLE_EQ(out[0].value, -0.05);
}

TEST(Model, JogStaleDataStopsTheMotion) {
  AppModel m = Connected(0);
  m.SetJogInput(1, 0);
  m.TakeOutbox();
  m.SetJogInput(1, 0.8);  // no telemetry since 0: stale
  const auto out = m.TakeOutbox();
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].kind, Command::Kind::kJog);
  EXPECT_DOUBLE_EQ(out[0].value, 0.0);
  EXPECT_EQ(m.jog_direction(), 0);
}

TEST(Model, AlarmsFollowFaultsAndAckClearsTheClearedOnes) {
  AppModel m = Connected(0);
  Telemetry t = Sample(170e3, DampingState::kFault);
  t.faults = std::vector<std::string>{"valve_fault", "valve_not_responding"};
  t.first_fault = "valve_fault";
  t.fault_action = "Valve reports a fault: ...";
  m.OnTelemetry(t, 1);
  ASSERT_EQ(m.alarms().size(), 2u);
  EXPECT_EQ(m.alarms()[0].action, "Valve reports a fault: ...");
  EXPECT_TRUE(m.HasUnacknowledged());
  t.faults = std::vector<std::string>{"valve_fault"};
  m.OnTelemetry(t, 2);
  EXPECT_FALSE(m.alarms()[1].Active());
  m.Acknowledge(2.1);
  const auto out = m.TakeOutbox();
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].kind, Command::Kind::kAck);
  m.OnReply(out[0].id, true, "", 2.2);
  ASSERT_EQ(m.alarms().size(), 1u);
  EXPECT_EQ(m.alarms()[0].name, "valve_fault");
}

TEST(Model, TheBlockingFaultIsWhatIsActiveNowNotTheFirstOfTheEpisode) {
  AppModel m = Connected(0);
  // FAULT tripped by a sensor timeout; the daemon's ranking says it is active.
  Telemetry t = Sample(170e3, DampingState::kFault);
  t.first_fault = "cyl_state_timeout";
  t.fault_action = "Position/force sensor silent: ...";
  t.faults = std::vector<std::string>{"cyl_state_timeout"};
  t.fault_details = std::vector<FaultDetail>{
      {"cyl_state_timeout", "latching", "Position/force sensor silent: ..."}};
  m.OnTelemetry(t, 1);
  ASSERT_NE(m.BlockingFault(), nullptr);
  EXPECT_EQ(m.BlockingFault()->name, "cyl_state_timeout");
  // It clears; nothing blocks but the acknowledgement.
  t.faults = std::vector<std::string>{};
  t.fault_details = std::vector<FaultDetail>{};
  m.OnTelemetry(t, 2);
  EXPECT_EQ(m.BlockingFault(), nullptr);
  // The force reading sticks: that blocks now, with its own sentence in the banner and the list,
  // while first_fault still names the timeout. A warning beside it does not outrank it.
  t.faults = std::vector<std::string>{"stroke_end", "force_frozen"};
  t.fault_details =
      std::vector<FaultDetail>{{"force_frozen", "latching", "Rod force reading stuck: ..."},
                               {"stroke_end", "warning", "Near a stroke end."}};
  m.OnTelemetry(t, 3);
  ASSERT_NE(m.BlockingFault(), nullptr);
  EXPECT_EQ(m.BlockingFault()->name, "force_frozen");
  EXPECT_EQ(m.first_fault(), "cyl_state_timeout");
  const auto frozen = std::find_if(m.alarms().begin(), m.alarms().end(), [](const Alarm& a) {
    return a.name == "force_frozen" && a.Active();
  });
  ASSERT_NE(frozen, m.alarms().end());
  EXPECT_EQ(frozen->action, "Rod force reading stuck: ...");
}

TEST(Model, HoldNamesItsCauseAndOnlyALatchedTransientBlocks) {
  AppModel m = Connected(0);
  // A sensor stall pauses damping: HOLD names the transient; nothing to acknowledge.
  Telemetry t = Sample(170e3, DampingState::kHold);
  t.hold_cause = "cyl_state_timeout";
  t.first_fault = "";
  t.faults = std::vector<std::string>{"cyl_state_timeout"};
  t.fault_details = std::vector<FaultDetail>{
      {"cyl_state_timeout", "transient", "Position/force sensor silent: ..."}};
  m.OnTelemetry(t, 1);
  EXPECT_EQ(m.state(), DampingState::kHold);
  EXPECT_STREQ(DampingStateName(m.state()), "HOLD");
  EXPECT_EQ(ParseDampingState("hold"), DampingState::kHold);
  EXPECT_EQ(m.hold_cause(), "cyl_state_timeout");
  EXPECT_EQ(m.BlockingFault(), nullptr);
  EXPECT_FALSE(m.HasUnacknowledged());
  // Damping is back: the cause is forgotten.
  Telemetry back = Sample(170e3, DampingState::kDamping);
  back.faults = std::vector<std::string>{};
  back.fault_details = std::vector<FaultDetail>{};
  m.OnTelemetry(back, 2);
  EXPECT_EQ(m.hold_cause(), "");
  // The stall lasted beyond the hold: FAULT latched it, and while it is present it blocks.
  Telemetry latched = Sample(170e3, DampingState::kFault);
  latched.first_fault = "cyl_state_timeout";
  latched.faults = t.faults;
  latched.fault_details = t.fault_details;
  m.OnTelemetry(latched, 3);
  ASSERT_NE(m.BlockingFault(), nullptr);
  EXPECT_EQ(m.BlockingFault()->name, "cyl_state_timeout");
  // A transient in FAULT that did not cause it does not block.
  latched.first_fault = "valve_fault";
  m.OnTelemetry(latched, 4);
  EXPECT_EQ(m.BlockingFault(), nullptr);
}

TEST(Model, WithoutFaultDetailsTheFirstFaultBlocksWhileActive) {
  // An older daemon sends no fault_details: the first fault, while it is among the active ones.
  AppModel m = Connected(0);
  Telemetry t = Sample(170e3, DampingState::kFault);
  t.first_fault = "valve_fault";
  t.fault_action = "Valve reports a fault: ...";
  t.faults = std::vector<std::string>{"valve_fault"};
  m.OnTelemetry(t, 1);
  ASSERT_NE(m.BlockingFault(), nullptr);
  EXPECT_EQ(m.BlockingFault()->name, "valve_fault");
  EXPECT_EQ(m.BlockingFault()->action, "Valve reports a fault: ...");
  t.faults = std::vector<std::string>{};
  m.OnTelemetry(t, 2);
  EXPECT_EQ(m.BlockingFault(), nullptr);
}

TEST(Model, StaticLoadIsTheWindowMean) {
  AppModel m = Connected(0);
  for (int i = 0; i < 1500; ++i) {
    const double t = i * 0.02;
    m.OnTelemetry(Sample(170e3 + 10e3 * std::sin(2 * M_PI * 0.8 * t)), t);
  }
  double s = 0, band = 0;
  ASSERT_TRUE(m.StaticLoad(30.0, &s, &band));
  EXPECT_NEAR(s, 170e3, 300);
  EXPECT_NEAR(band, 0.05 * 170e3, 20);
}

TEST(Model, ParamRequestClampsAndAReplyUpdatesTheTable) {
  AppModel m = Connected();
  m.RequestParam("limits.c_max_N_per_m", 5e8, 0.1);
  auto out = m.TakeOutbox();
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].kind, Command::Kind::kSetParam);
  EXPECT_DOUBLE_EQ(out[0].value, 1e8);
  m.OnReply(out[0].id, true, "", 0.2);
  EXPECT_DOUBLE_EQ(m.FindParam("limits.c_max_N_per_m")->value, 1e8);
}

// Issue 20 item 5: the technician's editor advertised [1e4, 1e8] for c, where the daemon takes
// only what the operator's limits allow; a typed value went out clamped or not at all.
TEST(Model, AllowedRangeIsWhatTheDaemonTakesNow) {
  AppModel m = Connected();
  const auto range = [&m](const char* name) { return m.AllowedRange(*m.FindParam(name)); };
  AppModel::Range r = range("spring_damper.c_N_per_m");
  EXPECT_DOUBLE_EQ(r.lo, 3e5);
  EXPECT_DOUBLE_EQ(r.hi, 6e6);
  EXPECT_TRUE(r.narrowed);
  EXPECT_FALSE(r.Contains(8e6));
  r = range("spring_damper.d_Ns_per_m");
  EXPECT_DOUBLE_EQ(r.lo, 7e5);
  EXPECT_DOUBLE_EQ(r.hi, 4e6);
  // A limit may not pass the value it bounds (the daemon's validate() refuses c_max < c).
  r = range("limits.c_max_N_per_m");
  EXPECT_DOUBLE_EQ(r.lo, 9.3e5);
  EXPECT_DOUBLE_EQ(r.hi, 1e8);
  r = range("limits.c_min_N_per_m");
  EXPECT_DOUBLE_EQ(r.lo, 1e4);
  EXPECT_DOUBLE_EQ(r.hi, 9.3e5);
  r = range("limits.d_min_Ns_per_m");
  EXPECT_DOUBLE_EQ(r.hi, 1.2e6);
  r = range("limits.d_max_Ns_per_m");
  EXPECT_DOUBLE_EQ(r.lo, 1.2e6);
  // Anything else: the table's own range.
  r = range("limits.end_zone_m");
  EXPECT_DOUBLE_EQ(r.lo, 0.001);
  EXPECT_DOUBLE_EQ(r.hi, 1);
  EXPECT_FALSE(r.narrowed);
  // New limits in telemetry move the range at once.
  Telemetry t = Sample(170e3);
  t.limits = Limits{4e5, 2e6, 7e5, 4e6};
  m.OnTelemetry(t, 0.1);
  EXPECT_DOUBLE_EQ(range("spring_damper.c_N_per_m").hi, 2e6);
}

TEST(Model, ATypedParameterGoesOutAsTypedAndItsRefusalIsKeptWhole) {
  AppModel m = Connected();
  m.RequestParamAsTyped("spring_damper.c_N_per_m", 8e6, 0.1);
  auto out = m.TakeOutbox();
  ASSERT_EQ(out.size(), 1u);
  EXPECT_DOUBLE_EQ(out[0].value, 8e6) << "not clamped: the daemon decides and says why";
  const std::string reason = "c_N_per_m 8e6 outside [3e5, 6e6] N/m";
  m.OnReply(out[0].id, false, reason, 0.2);
  const Feedback* fb = m.FeedbackFor("param:spring_damper.c_N_per_m", 0.3);
  ASSERT_NE(fb, nullptr);
  EXPECT_FALSE(fb->ok);
  EXPECT_EQ(fb->text, reason);
  EXPECT_DOUBLE_EQ(m.FindParam("spring_damper.c_N_per_m")->value, 9.3e5) << "refused: unchanged";
}

// Issue 20 item 11: the force plot shades where damping engaged, paused or faulted, and a link
// outage is not a state at all.
TEST(Model, StatesAreKeptOnePerChangeAndALostLinkIsUnknown) {
  AppModel m = Connected(0);
  m.OnTelemetry(Sample(170e3, DampingState::kStandby), 1);
  m.OnTelemetry(Sample(170e3, DampingState::kDamping), 2);
  m.OnTelemetry(Sample(170e3, DampingState::kDamping), 3);
  m.OnTelemetry(Sample(170e3, DampingState::kHold), 4);
  m.OnDisconnected("reset", 6, 5);
  m.OnDisconnected("reset", 7, 6);
  const TimeSeries& s = m.states();
  ASSERT_EQ(s.size(), 4u);
  EXPECT_EQ(s[0].t_s, 0);
  EXPECT_EQ(s[1].value, static_cast<double>(DampingState::kDamping));
  EXPECT_EQ(s[1].t_s, 2);
  EXPECT_EQ(s[2].value, static_cast<double>(DampingState::kHold));
  EXPECT_EQ(s[3].value, static_cast<double>(DampingState::kUnknown));
  EXPECT_EQ(s[3].t_s, 5);
}

TEST(Model, TenMinutesOfForceAtFiftyHertzAreKept) {
  AppModel m = Connected(0);
  for (int i = 0; i < 600 * 50; ++i) m.OnTelemetry(Sample(170e3 + i), i * 0.02);
  double lo = 0, hi = 0;
  ASSERT_TRUE(m.force().RangeSince(600 * 0.02 * 50 - m.config().trend_s, &lo, &hi));
  EXPECT_LE(lo, 170e3 + 1) << "the oldest sample of the 10 minutes is still there";
}

TEST(Model, TheSpringStretchIsShownOnlyWhileDamping) {
  AppModel m = Connected(0);
  Telemetry t = Sample(170e3, DampingState::kStandby);
  t.spring_base_m = 0.0;
  t.piston_position_m = 0.75;
  m.OnTelemetry(t, 1);
  EXPECT_TRUE(std::isnan(m.SpringStretch_m())) << "no spring base in STANDBY";
  t.state = DampingState::kDamping;
  t.spring_base_m = 0.75 + 170e3 / 9.3e5;
  m.OnTelemetry(t, 2);
  EXPECT_NEAR(m.SpringStretch_m(), 0.1828, 1e-3);
}

TEST(Tune, ParsesTheFourKeysAndRejectsMissingOnes) {
  TuneSuggestion s;
  std::string e;
  ASSERT_TRUE(ParseTuneJson(R"({"c_N_per_m":930572,"d_Ns_per_m":813123,
      "slowest_decay_rate_1_s":3.03,"settle_time_estimate_s":0.99,"other":[1]})",
                            &s, &e))
      << e;
  EXPECT_DOUBLE_EQ(s.c_N_per_m, 930572);
  EXPECT_DOUBLE_EQ(s.settle_time_estimate_s, 0.99);
  EXPECT_FALSE(
      ParseTuneJson(R"({"c_N_per_m":1,"d_Ns_per_m":2,"slowest_decay_rate_1_s":3})", &s, &e));
  EXPECT_NE(e.find("settle_time_estimate_s"), std::string::npos);
  EXPECT_FALSE(ParseTuneJson("not json", &s, &e));
}

TEST(Tune, JobReportsAFailingCommand) {
  TuneJob job;
  job.Start("/bin/false", "nothing.toml");
  std::optional<TuneStatus> st;
  for (int i = 0; i < 500 && !st; ++i) {
    st = job.Poll();
    if (!st) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_TRUE(st.has_value());
  EXPECT_EQ(st->state, TuneState::kFailed);
}

TEST(Script, ParsesStepsAndNamesTheBadLine) {
  std::vector<ScriptStep> steps;
  std::string e;
  ASSERT_TRUE(
      ParseScript("# comment\nwait_live 10\nclick damping_toggle\n"
                  "expect_text state_banner DAMPING\nsnapshot /tmp/a.png\nquit\n",
                  "s", &steps, &e))
      << e;
  ASSERT_EQ(steps.size(), 5u);
  EXPECT_EQ(steps[0].kind, ScriptStep::Kind::kWaitLive);
  EXPECT_DOUBLE_EQ(steps[0].seconds, 10);
  EXPECT_EQ(steps[1].arg, "damping_toggle");
  EXPECT_EQ(steps[2].arg2, "DAMPING");
  steps.clear();
  EXPECT_FALSE(ParseScript("sleep 1\nfly away\n", "s", &steps, &e));
  EXPECT_EQ(e, "s:2: unknown step 'fly'");
  EXPECT_FALSE(ParseScript("wait_live\n", "s", &steps, &e));
}

TEST(Session, DegradedIsDampingOnInTheReportAndTheModel) {
  EXPECT_EQ(ParseDampingState("degraded"), DampingState::kDegraded);
  EXPECT_STREQ(DampingStateName(DampingState::kDegraded), "DEGRADED");
  EXPECT_TRUE(DampingActs(DampingState::kDegraded));
  EXPECT_FALSE(DampingActs(DampingState::kHold));
  // DAMPING, then DEGRADED (a sensor lost): one damping-on episode; HOLD splits it.
  std::vector<SessionSample> s;
  for (int i = 0; i < 30; ++i) {
    const DampingState st = i < 10   ? DampingState::kDamping
                            : i < 20 ? DampingState::kDegraded
                                     : (i < 22 ? DampingState::kHold : DampingState::kDegraded);
    s.push_back({0.1 * i, 170e3, 0.75, 0, 0, st});
  }
  const std::vector<Episode> eps = FindEpisodes(s);
  ASSERT_EQ(eps.size(), 3u);
  EXPECT_TRUE(eps[0].damping_on);
  EXPECT_EQ(eps[0].last, 19u);
  EXPECT_FALSE(eps[1].damping_on);
  EXPECT_TRUE(eps[2].damping_on);
  // The model takes telemetry's sensor_lost.
  AppModel m;
  Telemetry t;
  t.state = DampingState::kDegraded;
  t.sensor_lost = "pressures";
  m.OnTelemetry(t, 1.0);
  EXPECT_EQ(m.state(), DampingState::kDegraded);
  EXPECT_EQ(m.sensor_lost(), "pressures");
}

TEST(Session, EpisodesAndKpisOfTheFixture) {
  const SessionData s = FixtureSession(1);
  const std::vector<Episode> eps = FindEpisodes(s.samples);
  ASSERT_EQ(eps.size(), 2u);
  EXPECT_FALSE(eps[0].damping_on);
  EXPECT_TRUE(eps[1].damping_on);
  EXPECT_NEAR(eps[1].t0_s, 78, 0.05);
  const EpisodeKpis off = AnalyseEpisode(s.samples, eps[0]);
  const EpisodeKpis on = AnalyseEpisode(s.samples, eps[1]);
  EXPECT_NEAR(off.static_force_N, 170.5e3, 2e3);
  EXPECT_NEAR(off.amplitude_N, 60e3, 3e3);
  EXPECT_GT(off.settle_time_s, 30);
  EXPECT_LT(on.settle_time_s, 3);
  // The fixture's undamped mode: sigma 0.041 1/s at 0.81 Hz -> zeta = 0.041 / (2 pi 0.81) = 0.008.
  EXPECT_NEAR(off.damping_ratio, 0.008, 0.003);
}

// A recorded force as the store keeps it (100 rows/s), with the gauges' noise (300 N, 1 sigma).
class Recording {
 public:
  void Add(double t_s, double force_N, DampingState state) {
    samples.push_back({t_s, force_N + 300 * Gauss(), 0.742, 0, 0, state});
  }
  std::vector<SessionSample> samples;

 private:
  double Uniform() {
    state_ = state_ * 6364136223846793005ull + 1442695040888963407ull;
    return (static_cast<double>(state_ >> 11) + 0.5) / 9007199254740992.0;
  }
  double Gauss() { return std::sqrt(-2 * std::log(Uniform())) * std::cos(2 * M_PI * Uniform()); }
  std::uint64_t state_ = 42;
};

// Issue 20, item 6: "the report compared a calm OFF stretch with a jog transient and concluded
// amplitude off/on 0.1x". Neither is a decay: nothing is compared, and the page says why.
TEST(Report, ACalmBoomAndAJogAreNoDecaysAndNothingIsCompared) {
  Recording r;
  for (int i = 0; i < 3000; ++i) r.Add(0.01 * i, 170e3, DampingState::kStandby);
  for (int i = 3000; i < 6000; ++i) {
    const double t = 0.01 * i;
    r.Add(t, 170e3 + 20e3 * std::clamp((t - 35) / 10, 0.0, 1.0), DampingState::kDamping);
  }
  const std::vector<Episode> eps = FindEpisodes(r.samples);
  ASSERT_EQ(eps.size(), 2u);
  const EpisodeComparison c = CompareEpisodes(r.samples, eps);
  EXPECT_FALSE(c.off_kpis.valid);
  EXPECT_NE(c.off_kpis.reason.find("no swing"), std::string::npos) << c.off_kpis.reason;
  EXPECT_FALSE(c.on_kpis.valid);
  EXPECT_NE(c.on_kpis.reason.find("without swinging"), std::string::npos) << c.on_kpis.reason;
  EXPECT_TRUE(std::isnan(c.amplitude_off_on));
  EXPECT_TRUE(std::isnan(c.settle_off_on));
  EXPECT_EQ(c.why.rfind("Not compared", 0), 0u) << c.why;
}

// A shake that goes on to the episode's end is no decay, however its swings wobble.
TEST(Report, ASteadyShakeIsNoDecay) {
  Recording r;
  for (int i = 0; i < 3000; ++i) {
    const double t = 0.01 * i;
    r.Add(t, 170e3 + 20e3 * std::min(t / 3, 1.0) * std::sin(2 * M_PI * 0.8 * t),
          DampingState::kStandby);
  }
  const EpisodeKpis k = AnalyseEpisode(r.samples, FindEpisodes(r.samples).front());
  EXPECT_FALSE(k.valid);
  EXPECT_NE(k.reason.find("decay"), std::string::npos) << k.reason;
}

// "For a genuine off->on test (+-48 kN to +-0.7 kN in ~2 s) it said 1.4x and an OFF settle 3.8 s
// for a stretch that never settled." One swing runs through both episodes: the OFF decay has no
// settle time (its decay rate gives the estimate, marked so), the ON one settles in its own, and
// the amplitudes are not compared.
TEST(Report, AnOffToOnSwitchWhileRingingComparesSettleTimesOnly) {
  Recording r;
  const double w = 2 * M_PI * 0.8, sigma_off = 0.01 * w, sigma_on = 0.3 * w;
  for (int i = 0; i < 6000; ++i) {
    const double t = 0.01 * i;
    const double a = t < 10   ? 48e3 * t / 10
                     : t < 30 ? 48e3 * std::exp(-sigma_off * (t - 10))
                              : 48e3 * std::exp(-sigma_off * 20 - sigma_on * (t - 30));
    r.Add(t, 170e3 + a * std::sin(w * t), t < 30 ? DampingState::kStandby : DampingState::kDamping);
  }
  const EpisodeComparison c = CompareEpisodes(r.samples, FindEpisodes(r.samples));
  const EpisodeKpis& off = c.off_kpis;
  const EpisodeKpis& on = c.on_kpis;
  ASSERT_TRUE(off.valid) << off.reason;
  ASSERT_TRUE(on.valid) << on.reason;
  EXPECT_FALSE(off.settled);
  EXPECT_TRUE(std::isnan(off.settle_time_s)) << "it never settled";
  EXPECT_NEAR(off.decay_t0_s, 10, 0.7);
  EXPECT_NEAR(off.damping_ratio, 0.01, 0.002);
  // ln(swing / band) / sigma: from +-48 kN into +-2.4 kN at 0.05 1/s.
  EXPECT_NEAR(off.settle_estimate_s, std::log(20.0) / sigma_off, 4);
  EXPECT_TRUE(on.settled);
  EXPECT_TRUE(on.from_episode_start);
  // From its first peak after the switch (a quarter period in) into the gauges' noise band at
  // 1.5 1/s, to within the half period between peaks.
  const double first_peak_N = 48e3 * std::exp(-sigma_off * 20 - sigma_on * 0.3);
  EXPECT_NEAR(on.decay_t0_s, 30.3, 0.1);
  EXPECT_DOUBLE_EQ(on.band_N, 900);
  EXPECT_NEAR(on.settle_time_s, std::log(first_peak_N / 900) / sigma_on, M_PI / w);
  EXPECT_TRUE(std::isnan(c.amplitude_off_on)) << "one swing: no amplitude ratio";
  EXPECT_TRUE(c.settle_estimated);
  EXPECT_NEAR(c.settle_off_on, off.settle_estimate_s / on.settle_time_s, 1e-9);
  EXPECT_GT(c.settle_off_on, 15);
  EXPECT_NE(c.why.find("only the settle times compare"), std::string::npos) << c.why;
}

TEST(Scenes, EveryOneBuildsAndNamesAreUnique) {
  std::set<std::string> names;
  for (const SceneSpec& s : Scenes()) {
    EXPECT_TRUE(names.insert(s.name).second) << s.name;
    AppModel m;
    SceneSpec spec;
    ASSERT_TRUE(BuildScene(s.name, &m, &spec)) << s.name;
    EXPECT_TRUE(m.TakeOutbox().empty()) << s.name;
  }
  AppModel m;
  SceneSpec spec;
  EXPECT_FALSE(BuildScene("no_such_scene", &m, &spec));
}

}  // namespace
}  // namespace boomdamp::hmi
