// The watchdog, one check at a time, each at its boundary: just inside -> no fault, just outside
// -> the fault in that very cycle (or when the timeout/persistence elapses). Healthy traffic with
// the default plant's noise must raise nothing at all.
#include "boomdamp/safety/watchdog.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <string>

#include "boomdamp/control/params.hpp"
#include "rig.hpp"

namespace boomdamp::safety {
namespace {

using testing::Corruption;
using testing::kMs;
using testing::kT0;
using testing::kTick;
using testing::Link;
using testing::Rig;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

std::string names(const FaultSet& s) {
  std::string out;
  for (const FaultInfo& info : kFaultTable) {
    if (s.test(info.fault)) out += std::string(info.name) + " ";
  }
  return out.empty() ? "(none)" : out;
}

// ---- Configuration -------------------------------------------------------------------------

TEST(WatchdogConfig, DefaultsAreValid) { EXPECT_EQ(validate(WatchdogConfig{}), nullptr); }

TEST(WatchdogConfig, EveryFieldIsRangeChecked) {
  struct Case {
    const char* field;
    void (*mutate)(WatchdogConfig&);
  };
  const Case cases[] = {
      {"stroke_m", [](WatchdogConfig& c) { c.stroke_m = 0.01; }},
      {"stroke_m", [](WatchdogConfig& c) { c.stroke_m = kNaN; }},
      {"area_A_m2", [](WatchdogConfig& c) { c.area_A_m2 = 2; }},
      {"area_B_m2", [](WatchdogConfig& c) { c.area_B_m2 = c.area_A_m2 * 1.01; }},
      {"position_margin_m", [](WatchdogConfig& c) { c.position_margin_m = -0.001; }},
      {"force_max_abs_N", [](WatchdogConfig& c) { c.force_max_abs_N = 6e5; }},
      {"pressure_max_Pa", [](WatchdogConfig& c) { c.pressure_max_Pa = 1e8; }},
      {"position_step_max_m", [](WatchdogConfig& c) { c.position_step_max_m = 0; }},
      {"force_step_max_N", [](WatchdogConfig& c) { c.force_step_max_N = 10; }},
      {"pressure_step_max_Pa", [](WatchdogConfig& c) { c.pressure_step_max_Pa = 1e3; }},
      {"force_frozen_frames", [](WatchdogConfig& c) { c.force_frozen_frames = 5; }},
      {"pressure_frozen_frames", [](WatchdogConfig& c) { c.pressure_frozen_frames = 200'000; }},
      {"position_frozen_frames", [](WatchdogConfig& c) { c.position_frozen_frames = 1; }},
      {"position_frozen_min_speed_m_s",
       [](WatchdogConfig& c) { c.position_frozen_min_speed_m_s = 2; }},
      // 0.2 mm/s for 100 frames is 40 um: 4 encoder steps, too few to call the encoder frozen.
      {"position_frozen_min_speed_m_s",
       [](WatchdogConfig& c) { c.position_frozen_min_speed_m_s = 2e-4; }},
      {"force_tolerance_N", [](WatchdogConfig& c) { c.force_tolerance_N = -1; }},
      {"force_tolerance_fraction", [](WatchdogConfig& c) { c.force_tolerance_fraction = 1.5; }},
      {"force_implausible_persistence_ns",
       [](WatchdogConfig& c) { c.force_implausible_persistence_ns = 11'000 * kMs; }},
      {"rx_errors_max", [](WatchdogConfig& c) { c.rx_errors_max = 64; }},
      {"rx_error_window_ns", [](WatchdogConfig& c) { c.rx_error_window_ns = 0; }},
      {"period_tolerance_fraction", [](WatchdogConfig& c) { c.period_tolerance_fraction = 0.01; }},
      {"jitter_events_max", [](WatchdogConfig& c) { c.jitter_events_max = 64; }},
      {"jitter_window_ns", [](WatchdogConfig& c) { c.jitter_window_ns = 61'000 * kMs; }},
      {"valve_response_grace_ns", [](WatchdogConfig& c) { c.valve_response_grace_ns = kMs; }},
      {"overrun_max", [](WatchdogConfig& c) { c.overrun_max = 100; }},
      {"overrun_window_cycles", [](WatchdogConfig& c) { c.overrun_window_cycles = 0; }},
      {"overrun_window_cycles", [](WatchdogConfig& c) { c.overrun_window_cycles = 2'000'000; }},
      {"hmi_heartbeat_timeout_ns",
       [](WatchdogConfig& c) { c.hmi_heartbeat_timeout_ns = 201 * kMs; }},
      {"hmi_heartbeat_timeout_ns",
       [](WatchdogConfig& c) { c.hmi_heartbeat_timeout_ns = 19 * kMs; }},
      {"oscillation_velocity_swing_m_s",
       [](WatchdogConfig& c) { c.oscillation_velocity_swing_m_s = 0; }},
      {"oscillation_reversals_max", [](WatchdogConfig& c) { c.oscillation_reversals_max = 1; }},
      {"oscillation_reversals_max", [](WatchdogConfig& c) { c.oscillation_reversals_max = 64; }},
      {"oscillation_window_ns", [](WatchdogConfig& c) { c.oscillation_window_ns = 50 * kMs; }},
      {"stroke_end_margin_m", [](WatchdogConfig& c) { c.stroke_end_margin_m = -0.01; }},
      {"stroke_end_margin_m",
       [](WatchdogConfig& c) {
         c.stroke_m = 0.1;
         c.stroke_end_margin_m = 0.05;
       }},
  };
  for (const Case& k : cases) {
    WatchdogConfig c;
    k.mutate(c);
    const char* got = validate(c);
    ASSERT_NE(got, nullptr) << k.field;
    EXPECT_STREQ(got, k.field);
  }
  // The other side of some edges: these are valid.
  WatchdogConfig c;
  c.force_frozen_frames = 0;  // off
  c.position_frozen_frames = 10;
  c.position_frozen_min_speed_m_s = 0.05;  // 0.05 * 10 * 2 ms = 1 mm
  c.hmi_heartbeat_timeout_ns = 200 * kMs;
  c.rx_errors_max = 63;
  EXPECT_EQ(validate(c), nullptr);
}

TEST(WatchdogConfig, InvalidConfigFallsBackToDefaultsAndStaysFaulted) {
  WatchdogConfig bad;
  bad.force_step_max_N = -5;
  Rig rig(bad);
  EXPECT_FALSE(rig.wd.config_valid());
  EXPECT_EQ(rig.wd.config().force_step_max_N, WatchdogConfig{}.force_step_max_N);
  for (int i = 0; i < 1000; ++i) ASSERT_TRUE(rig.tick().test(Fault::kConfigInvalid)) << i;
  // Still supervising with the defaults: a 20 kN step is caught.
  rig.force_N = 100e3;
  rig.tick();
  rig.force_N = 120e3;
  EXPECT_TRUE(rig.tick().test(Fault::kForceNoisy));
}

TEST(WatchdogConfig, ControllerParamsInvalid) {
  Rig rig;
  rig.run(5);
  rig.in.controller_params_valid = false;
  EXPECT_TRUE(rig.tick().test(Fault::kConfigInvalid));
  rig.in.controller_params_valid = true;
  EXPECT_FALSE(rig.tick().test(Fault::kConfigInvalid));
}

TEST(WatchdogConfig, GeometryFromTheControllerParams) {
  const control::ControllerParams p = control::default_params();
  const WatchdogConfig c = with_controller_geometry(WatchdogConfig{}, p);
  EXPECT_DOUBLE_EQ(c.stroke_m, p.stroke_m);
  EXPECT_DOUBLE_EQ(c.area_A_m2, p.piston_area_m2);
  EXPECT_DOUBLE_EQ(c.area_B_m2, p.piston_area_m2 / p.area_ratio);
  EXPECT_EQ(validate(c), nullptr);
}

// ---- Healthy traffic raises nothing -------------------------------------------------------

TEST(WatchdogHealthy, StandbyAtRestForTenSeconds) {
  Rig rig;
  rig.run(5000);
  EXPECT_TRUE(rig.ever.none()) << names(rig.ever);
  EXPECT_TRUE(rig.wd.sensors_ready());
}

TEST(WatchdogHealthy, DampingAnOscillationWhileJoggingForTenSeconds) {
  Rig rig;
  rig.hmi_alive = true;
  rig.in.jog_requested = true;
  rig.run(10);
  const double w = 2 * std::numbers::pi * 0.8;  // first boom mode, rad/s
  for (int i = 0; i < 5000; ++i) {
    const double t = i * 2e-3;
    // The piston follows v_set 10 ms late; the force swings +-40 kN with it, and p_A carries it.
    const double v_set = 0.06 * std::cos(w * t);
    rig.drive(v_set);
    rig.velocity_m_s = 0.06 * std::cos(w * (t - 0.01));
    const double force = 170e3 + 40e3 * std::sin(w * t);
    rig.pressure_A_Pa = (force + rig.pressure_B_Pa * rig.cfg.area_B_m2) / rig.cfg.area_A_m2;
    rig.tick();
  }
  EXPECT_TRUE(rig.ever.none()) << names(rig.ever);
}

TEST(WatchdogHealthy, SlowCreepDoesNotLookFrozen) {
  // Commanded 6 mm/s, but the piston creeps at 1 mm/s (a sticky seal): one encoder step every
  // 5 frames is still a live encoder.
  Rig rig;
  rig.drive(6e-3);
  rig.velocity_m_s = 1e-3;
  rig.run(5000);
  EXPECT_FALSE(rig.ever.test(Fault::kPositionFrozen)) << names(rig.ever);
  EXPECT_TRUE(rig.ever.none()) << names(rig.ever);
}

// ---- Start-up ------------------------------------------------------------------------------

TEST(WatchdogStartup, SensorsReadyOnlyOnceEveryMessageIsFresh) {
  Rig rig;
  rig.valve.send = false;
  rig.run(3);
  EXPECT_FALSE(rig.wd.sensors_ready());  // valve status never seen
  rig.valve.send = true;
  rig.valve.every_ticks = 1;
  rig.tick();
  EXPECT_TRUE(rig.wd.sensors_ready());
}

// Up before the sensor node: waiting, nothing latched (issue 19). Not ready, so damping is
// refused with that reason; no timeout however long the wait.
TEST(WatchdogStartup, NothingEverArrivesIsWaitingNotATimeout) {
  Watchdog wd({}, kT0);
  for (std::uint64_t t = kT0; t <= kT0 + 5000 * kMs; t += 50 * kMs) {
    const FaultSet f = wd.update(t, {});
    EXPECT_FALSE(f.test(Fault::kCylStateTimeout)) << (t - kT0) / kMs;
    EXPECT_FALSE(f.test(Fault::kCylPressuresTimeout));
    EXPECT_FALSE(f.test(Fault::kValveStatusTimeout));
    EXPECT_FALSE(f.test(Fault::kPumpStateTimeout));
    EXPECT_FALSE(f.test(Fault::kBoomPoseTimeout));
    EXPECT_FALSE(wd.sensors_ready());
    EXPECT_FALSE(wd.pump_fresh());
    EXPECT_FALSE(wd.pose_fresh());
  }
}

// A machine without a pump controller or inclinometers on the bus (issue 18): the sensors are
// ready, nothing is reported about the messages it never sends, the schedule has no input.
TEST(WatchdogStartup, NoPumpOrPoseOnTheBusIsNoCondition) {
  Rig rig;
  EXPECT_TRUE(rig.run(2000).none()) << names(rig.ever);
  EXPECT_TRUE(rig.wd.sensors_ready());
  EXPECT_FALSE(rig.wd.pump_fresh());
  EXPECT_FALSE(rig.wd.pose_fresh());
  rig.pump.send = true;
  rig.pose.send = true;
  EXPECT_TRUE(rig.run(100).none()) << names(rig.ever);
  EXPECT_TRUE(rig.wd.pump_fresh());
  EXPECT_TRUE(rig.wd.pose_fresh());
}

// Once heard, a message that stops times out after its DBC timeout, whatever came before.
TEST(WatchdogStartup, AMessageHeardOnceTimesOutWhenItStops) {
  Rig rig;
  rig.run(3);
  ASSERT_TRUE(rig.wd.sensors_ready());
  rig.state.send = false;
  FaultSet f;
  for (int i = 0; i < 10 && !f.test(Fault::kCylStateTimeout); ++i) f = rig.tick();
  EXPECT_TRUE(f.test(Fault::kCylStateTimeout));
  EXPECT_FALSE(rig.wd.sensors_ready());
}

TEST(WatchdogStartup, WrongIdIsIgnored) {
  Watchdog wd({}, kT0);
  EXPECT_EQ(wd.on_cyl_state(can::DecodeStatus::kWrongId, 0, kT0, {}), can::RxEvent::kWrongId);
  EXPECT_EQ(wd.on_cyl_pressures(can::DecodeStatus::kWrongId, 0, kT0, {}), can::RxEvent::kWrongId);
  EXPECT_EQ(wd.on_valve_status(can::DecodeStatus::kWrongId, 0, kT0, {}), can::RxEvent::kWrongId);
  EXPECT_EQ(wd.rx_counts(Message::kCylState).received, 0U);
  EXPECT_TRUE(wd.update(kT0 + kMs, {}).none());
}

// ---- Per message: timeout, receive errors, jitter -----------------------------------------

struct MessageCase {
  const char* name;
  Link Rig::*link;
  Message message;
  std::uint64_t timeout_ns;
  Fault timeout, bad_checksum, bad_counter, wrong_length, jitter;
  // Damping needs it (sensors_ready); else a schedule input (issue 18): its own freshness flag.
  bool required = true;
  bool (Watchdog::*fresh)() const noexcept = nullptr;
};

const MessageCase kMessages[] = {
    {"cyl_state", &Rig::state, Message::kCylState, 10 * kMs, Fault::kCylStateTimeout,
     Fault::kCylStateBadChecksum, Fault::kCylStateBadCounter, Fault::kCylStateWrongLength,
     Fault::kCylStatePeriodJitter},
    {"cyl_pressures", &Rig::pressures, Message::kCylPressures, 10 * kMs,
     Fault::kCylPressuresTimeout, Fault::kCylPressuresBadChecksum, Fault::kCylPressuresBadCounter,
     Fault::kCylPressuresWrongLength, Fault::kCylPressuresPeriodJitter},
    {"valve_status", &Rig::valve, Message::kValveStatus, 50 * kMs, Fault::kValveStatusTimeout,
     Fault::kValveStatusBadChecksum, Fault::kValveStatusBadCounter, Fault::kValveStatusWrongLength,
     Fault::kValveStatusPeriodJitter},
    {"pump_state", &Rig::pump, Message::kPumpState, 100 * kMs, Fault::kPumpStateTimeout,
     Fault::kPumpStateBadChecksum, Fault::kPumpStateBadCounter, Fault::kPumpStateWrongLength,
     Fault::kPumpStatePeriodJitter, false, &Watchdog::pump_fresh},
    {"boom_pose", &Rig::pose, Message::kBoomPose, 100 * kMs, Fault::kBoomPoseTimeout,
     Fault::kBoomPoseBadChecksum, Fault::kBoomPoseBadCounter, Fault::kBoomPoseWrongLength,
     Fault::kBoomPosePeriodJitter, false, &Watchdog::pose_fresh},
};

// Whether the message counts as usable now: sensors_ready for the sensors, its own flag else.
bool usable(const MessageCase& m, const Rig& rig) {
  return m.required ? rig.wd.sensors_ready() : (rig.wd.*m.fresh)();
}

class PerMessage : public ::testing::TestWithParam<MessageCase> {};

TEST_P(PerMessage, TimeoutExactlyWhenItElapsesAndClearsWhenFramesReturn) {
  const MessageCase& m = GetParam();
  Rig rig;
  Link& link = rig.*m.link;
  link.send = true;
  rig.run(20);
  EXPECT_TRUE(usable(m, rig));
  // Run until a frame of this message was just sent, then silence it.
  while (link.last_rx_ns != rig.now) rig.tick();
  const std::uint64_t last_ns = link.last_rx_ns;
  link.send = false;
  while (rig.now + kTick <= last_ns + m.timeout_ns) {
    ASSERT_FALSE(rig.tick().test(m.timeout)) << "at +" << (rig.now - last_ns) / kMs << " ms";
  }
  ASSERT_EQ(rig.now, last_ns + m.timeout_ns);  // exactly the timeout: still fresh
  EXPECT_TRUE(rig.wd.update(last_ns + m.timeout_ns + 1, rig.in).test(m.timeout));
  EXPECT_FALSE(usable(m, rig));
  // A schedule input's loss is a warning: the sensors damping needs are still ready.
  if (!m.required) {
    EXPECT_TRUE(rig.wd.sensors_ready());
    EXPECT_EQ(fault_class(m.timeout), FaultClass::kWarning);
  }
  EXPECT_TRUE(rig.tick().test(m.timeout));
  EXPECT_EQ(rig.wd.episodes(m.timeout), 1U);
  EXPECT_EQ(rig.wd.rx_counts(m.message).timeouts, 1U);
  // The sender comes back: the condition clears with the first accepted frame.
  link.send = true;
  link.every_ticks = 1;
  EXPECT_FALSE(rig.tick().test(m.timeout));
  EXPECT_TRUE(usable(m, rig));
  // Only the timeout itself (and nothing else) was ever raised.
  EXPECT_EQ(rig.ever, FaultSet{m.timeout}) << names(rig.ever);
}

TEST_P(PerMessage, ErrorBudgetsPerKind) {
  const MessageCase& m = GetParam();
  struct Kind {
    Corruption corruption;
    Fault fault;
    can::RxEvent event;
  };
  const Kind kinds[] = {{Corruption::kBadChecksum, m.bad_checksum, can::RxEvent::kBadChecksum},
                        {Corruption::kSkipCounter, m.bad_counter, can::RxEvent::kCounterError},
                        {Corruption::kWrongLength, m.wrong_length, can::RxEvent::kWrongLength}};
  for (const Kind& k : kinds) {
    SCOPED_TRACE(fault_name(k.fault));
    Rig rig;
    Link& link = rig.*m.link;
    link.send = true;
    rig.run(10);
    // rx_errors_max (2) errors within the window: bridged, no fault.
    std::uint64_t first_error_ns = 0;
    for (std::uint32_t i = 0; i < rig.cfg.rx_errors_max; ++i) {
      link.next = k.corruption;
      ASSERT_FALSE(rig.tick_until_frame(link).test(k.fault));
      EXPECT_EQ(link.last_event, k.event);
      if (i == 0) first_error_ns = rig.now;
      rig.run(20);
    }
    ASSERT_FALSE(rig.ever.test(k.fault));
    // One more: the fault in that very cycle.
    link.next = k.corruption;
    EXPECT_TRUE(rig.tick_until_frame(link).test(k.fault));
    EXPECT_EQ(rig.wd.episodes(k.fault), 1U);
    // Values of a message over its error budget are not used, though frames still arrive.
    if (!m.required) {
      EXPECT_FALSE(usable(m, rig));
    }
    // It clears by itself once the first error leaves the window.
    while (rig.now + kTick < first_error_ns + rig.cfg.rx_error_window_ns) {
      ASSERT_TRUE(rig.tick().test(k.fault)) << (rig.now - first_error_ns) / kMs << " ms";
    }
    EXPECT_FALSE(rig.tick().test(k.fault));
    // Nothing but this kind of error was raised: a single bad frame is bridged by the timeout.
    EXPECT_EQ(rig.ever, FaultSet{k.fault}) << names(rig.ever);
  }
}

TEST_P(PerMessage, ErrorsSpreadWiderThanTheWindowAreNoFault) {
  const MessageCase& m = GetParam();
  Rig rig;
  Link& link = rig.*m.link;
  link.send = true;
  rig.run(10);
  // One bad CRC every 0.5 s and a bit: never three within one second.
  for (int i = 0; i < 10; ++i) {
    link.next = Corruption::kBadChecksum;
    rig.tick_until_frame(link);
    rig.run(250);
  }
  EXPECT_EQ(rig.wd.rx_counts(m.message).bad_crc, 10U);
  EXPECT_TRUE(rig.ever.none()) << names(rig.ever);
}

std::int64_t period_ns(const MessageCase& m) {
  if (!m.required) return 20'000'000;
  return m.message == Message::kValveStatus ? 10'000'000 : 2'000'000;
}

TEST_P(PerMessage, PeriodJitterToleranceEdge) {
  const MessageCase& m = GetParam();
  WatchdogConfig c;
  c.jitter_events_max = 0;  // every out-of-tolerance arrival is the fault: isolates the edge
  Rig rig(c);
  Link& link = rig.*m.link;
  link.send = true;
  rig.run(20);
  const auto tolerance_ns =
      static_cast<std::int64_t>(c.period_tolerance_fraction * static_cast<double>(period_ns(m)));
  // Late by exactly the tolerance, then early by it (the next frame is on time): inside.
  for (int i = 0; i < 5; ++i) {
    link.next_delay_ns = tolerance_ns;
    rig.tick_until_frame(link);
    rig.tick_until_frame(link);
  }
  // Early by exactly the tolerance, then late by it.
  link.next_delay_ns = -tolerance_ns;
  rig.tick_until_frame(link);
  rig.tick_until_frame(link);
  EXPECT_TRUE(rig.ever.none()) << names(rig.ever);
  // One nanosecond more: the fault in the cycle the late frame arrives.
  link.next_delay_ns = tolerance_ns + 1;
  EXPECT_TRUE(rig.tick_until_frame(link).test(m.jitter));
  EXPECT_EQ(rig.ever, FaultSet{m.jitter}) << names(rig.ever);
}

TEST_P(PerMessage, PeriodJitterBudget) {
  const MessageCase& m = GetParam();
  WatchdogConfig c;
  c.jitter_events_max = 3;
  Rig rig(c);
  Link& link = rig.*m.link;
  link.send = true;
  rig.run(20);
  const std::int64_t early_ns = -period_ns(m) * 3 / 4;  // a quarter period after its predecessor
  // One early frame makes 2 events: early, then the next one (on time) late.
  link.next_delay_ns = early_ns;
  rig.tick_until_frame(link);
  rig.tick_until_frame(link);
  // The third event is still within 3.
  link.next_delay_ns = early_ns;
  rig.tick_until_frame(link);
  ASSERT_TRUE(rig.ever.none()) << names(rig.ever);
  // The fourth is over the budget, in the cycle it arrives.
  EXPECT_TRUE(rig.tick_until_frame(link).test(m.jitter));
  EXPECT_EQ(rig.ever, FaultSet{m.jitter}) << names(rig.ever);
}

// A stalled sender (issue 19's sensor node on a loaded machine): silent past the timeout, then
// the frames it owed back to back. One cause, one fault: the timeout; the burst is not jitter,
// or every stall would hold for the whole jitter window instead of the resume settle time.
TEST(WatchdogJitter, AStalledSendersBurstIsTheTimeoutNotJitter) {
  WatchdogConfig c;
  c.jitter_events_max = 0;  // any counted jitter event would be the fault
  Rig rig(c);
  rig.run(20);
  rig.state.send = false;
  rig.run(10);  // 20 ms without CYL_STATE: its 10 ms timeout
  ASSERT_TRUE(rig.ever.test(Fault::kCylStateTimeout));
  for (int i = 0; i < 10; ++i) {
    rig.state.next_delay_ns = i * 1000;  // 1 us apart, in this one tick
    rig.send_cyl_state();
  }
  rig.state.send = true;
  EXPECT_FALSE(rig.tick().test(Fault::kCylStateTimeout));
  rig.run(50);
  EXPECT_EQ(rig.ever, FaultSet{Fault::kCylStateTimeout}) << names(rig.ever);
  // Irregular frames without such a gap still count.
  rig.state.next_delay_ns = 1'500'000;  // 1.5 ms late, over the 1 ms tolerance
  EXPECT_TRUE(rig.tick_until_frame(rig.state).test(Fault::kCylStatePeriodJitter));
  // And a gap just under the timeout is jitter, not a stall.
  WatchdogConfig c2;
  c2.jitter_events_max = 0;
  Rig r2(c2);
  r2.run(20);
  r2.state.send = false;
  r2.run(3);
  r2.state.send = true;
  r2.state.next_delay_ns = 1'000'000;  // 9 ms after the last frame: late, not timed out
  EXPECT_TRUE(r2.tick_until_frame(r2.state).test(Fault::kCylStatePeriodJitter));
  EXPECT_FALSE(r2.ever.test(Fault::kCylStateTimeout));
}

INSTANTIATE_TEST_SUITE_P(Watchdog, PerMessage, ::testing::ValuesIn(kMessages),
                         [](const auto& param_info) { return std::string(param_info.param.name); });

// ---- Physical ranges --------------------------------------------------------------------

TEST(WatchdogRange, PositionEdges) {
  Rig rig;
  rig.direct = true;
  const double hi = rig.cfg.stroke_m + rig.cfg.position_margin_m;
  rig.position_m = hi;
  EXPECT_FALSE(rig.tick().test(Fault::kPositionOutOfRange));
  rig.position_m = std::nextafter(hi, 10.0);
  EXPECT_TRUE(rig.tick().test(Fault::kPositionOutOfRange));
  rig.position_m = -rig.cfg.position_margin_m;
  EXPECT_FALSE(rig.tick().test(Fault::kPositionOutOfRange));
  rig.position_m = std::nextafter(-rig.cfg.position_margin_m, -10.0);
  EXPECT_TRUE(rig.tick().test(Fault::kPositionOutOfRange));
  rig.position_m = 0.75;
  EXPECT_FALSE(rig.tick().test(Fault::kPositionOutOfRange));
}

TEST(WatchdogRange, ForceEdges) {
  Rig rig;
  rig.direct = true;
  const double max = rig.cfg.force_max_abs_N;
  struct Step {
    double force_N;
    bool out;
  };
  for (const Step s : {Step{max, false}, Step{max + 1, true}, Step{-max, false},
                       Step{-max - 1, true}, Step{0, false}}) {
    rig.force_N = s.force_N;
    EXPECT_EQ(rig.tick().test(Fault::kForceOutOfRange), s.out) << s.force_N;
  }
}

TEST(WatchdogRange, EachPressureEdge) {
  struct Case {
    std::optional<double> Rig::*exact;
    Fault fault;
  };
  for (const Case c : {Case{&Rig::supply_exact_Pa, Fault::kSupplyPressureOutOfRange},
                       Case{&Rig::pressure_A_exact_Pa, Fault::kPressureAOutOfRange},
                       Case{&Rig::pressure_B_exact_Pa, Fault::kPressureBOutOfRange}}) {
    SCOPED_TRACE(fault_name(c.fault));
    Rig rig;
    rig.direct = true;
    rig.run(3);
    rig.*c.exact = rig.cfg.pressure_max_Pa;
    EXPECT_FALSE(rig.tick().test(c.fault));
    rig.*c.exact = std::nextafter(rig.cfg.pressure_max_Pa, 1e9);
    const FaultSet f = rig.tick();
    EXPECT_TRUE(f.test(c.fault));
    // Only this pressure is blamed.
    EXPECT_EQ(f.test(Fault::kSupplyPressureOutOfRange),
              c.fault == Fault::kSupplyPressureOutOfRange);
    EXPECT_EQ(f.test(Fault::kPressureAOutOfRange), c.fault == Fault::kPressureAOutOfRange);
    EXPECT_EQ(f.test(Fault::kPressureBOutOfRange), c.fault == Fault::kPressureBOutOfRange);
  }
}

TEST(WatchdogRange, ThroughTheCodecAFullScaleForceIsOutOfRange) {
  Rig rig;
  rig.force_N = 524287;  // the 20-bit signal's top: a broken bridge reads full scale
  EXPECT_TRUE(rig.tick().test(Fault::kForceOutOfRange));
}

// ---- Non-finite values ---------------------------------------------------------------------

TEST(WatchdogNonFinite, MeasurementsOfEachMessage) {
  Rig rig;
  rig.direct = true;
  rig.run(3);
  rig.position_m = kNaN;
  FaultSet f = rig.tick();
  EXPECT_TRUE(f.test(Fault::kMeasurementNonFinite));
  EXPECT_FALSE(f.test(Fault::kPositionOutOfRange));  // a NaN is not judged as a number
  rig.position_m = 0.75;
  EXPECT_FALSE(rig.tick().test(Fault::kMeasurementNonFinite));

  rig.pressure_B_exact_Pa = kInf;
  EXPECT_TRUE(rig.tick().test(Fault::kMeasurementNonFinite));
  rig.pressure_B_exact_Pa.reset();
  EXPECT_FALSE(rig.tick().test(Fault::kMeasurementNonFinite));

  rig.valve.every_ticks = 1;
  rig.spool_position = kNaN;
  EXPECT_TRUE(rig.tick().test(Fault::kMeasurementNonFinite));
  rig.spool_position = 0;
  EXPECT_FALSE(rig.tick().test(Fault::kMeasurementNonFinite));
}

TEST(WatchdogNonFinite, NonFiniteForceIsNeverComparedToThePressures) {
  Rig rig;
  rig.direct = true;
  rig.run(3);
  rig.force_N = kNaN;
  const FaultSet u = rig.run(200);
  EXPECT_TRUE(u.test(Fault::kMeasurementNonFinite));
  EXPECT_FALSE(u.test(Fault::kForceImplausible));
}

TEST(WatchdogNonFinite, ControllerOutput) {
  Rig rig;
  rig.run(3);
  struct Case {
    ControllerSample sample;
    Fault fault;
  };
  const Case cases[] = {
      {{.v_set_m_s = kNaN}, Fault::kControllerOutputNonFinite},
      {{.valve_command = kInf}, Fault::kControllerOutputNonFinite},
      {{.output_non_finite = true}, Fault::kControllerOutputNonFinite},
      {{.input_non_finite = true}, Fault::kMeasurementNonFinite},
  };
  for (const Case& c : cases) {
    rig.in.controller = c.sample;
    EXPECT_EQ(rig.tick(), FaultSet{c.fault}) << fault_name(c.fault);
    rig.in.controller = {};
    EXPECT_TRUE(rig.tick().none());
  }
}

TEST(WatchdogNonFinite, SampleFromControllerOutput) {
  control::Output out;
  out.v_set_m_s = 0.1;
  out.valve_command = -0.25;
  out.events = control::kEventNonFiniteOutput | control::kEventSpeedLimited;
  ControllerSample s = ControllerSample::from(out);
  EXPECT_EQ(s.v_set_m_s, 0.1);
  EXPECT_EQ(s.valve_command, -0.25);
  EXPECT_TRUE(s.output_non_finite);
  EXPECT_FALSE(s.input_non_finite);
  out.events = control::kEventNonFiniteInput;
  s = ControllerSample::from(out);
  EXPECT_FALSE(s.output_non_finite);
  EXPECT_TRUE(s.input_non_finite);
}

// ---- Frozen sensors ------------------------------------------------------------------------

// Holds one signal at a new constant value; expects the frozen fault exactly at the N-th frame.
void expect_frozen_at_n(Rig& rig, Fault fault, std::uint32_t n) {
  for (std::uint32_t frame = 1; frame < n; ++frame) {
    ASSERT_FALSE(rig.tick().test(fault)) << "frame " << frame;
  }
  EXPECT_TRUE(rig.tick().test(fault)) << "frame " << n;
}

TEST(WatchdogFrozen, ForceStuckForNFrames) {
  Rig rig;
  rig.run(10);
  rig.force_N = 123456;  // the amplifier sticks
  expect_frozen_at_n(rig, Fault::kForceFrozen, rig.cfg.force_frozen_frames);
  rig.force_N.reset();  // noise again
  EXPECT_FALSE(rig.tick().test(Fault::kForceFrozen));
}

TEST(WatchdogFrozen, EachPressureStuckForNFrames) {
  struct Case {
    std::optional<double> Rig::*exact;
    double Rig::*nominal;
    Fault fault;
  };
  for (const Case c :
       {Case{&Rig::supply_exact_Pa, &Rig::supply_Pa, Fault::kSupplyPressureFrozen},
        Case{&Rig::pressure_A_exact_Pa, &Rig::pressure_A_Pa, Fault::kPressureAFrozen},
        Case{&Rig::pressure_B_exact_Pa, &Rig::pressure_B_Pa, Fault::kPressureBFrozen}}) {
    SCOPED_TRACE(fault_name(c.fault));
    Rig rig;
    rig.run(10);
    // The transducer sticks at the nominal value: consistent with the force, only the noise is
    // gone.
    rig.*c.exact = rig.*c.nominal;
    expect_frozen_at_n(rig, c.fault, rig.cfg.pressure_frozen_frames);
    EXPECT_EQ(rig.ever, FaultSet{c.fault}) << names(rig.ever);
  }
}

TEST(WatchdogFrozen, ZeroFramesDisablesTheCheck) {
  WatchdogConfig c;
  c.force_frozen_frames = 0;
  Rig rig(c);
  rig.force_N = 150000;
  rig.force_bias_N = 0;
  rig.run(1000);
  EXPECT_FALSE(rig.ever.test(Fault::kForceFrozen));
}

TEST(WatchdogFrozen, EncoderStillAtRestIsFine) {
  Rig rig;
  rig.stand_by();
  rig.run(5000);  // 10 s without a single encoder step
  EXPECT_TRUE(rig.ever.none()) << names(rig.ever);
}

TEST(WatchdogFrozen, EncoderStillWhileDrivenAboveTheThreshold) {
  Rig rig;
  rig.drive(0.02);
  rig.velocity_m_s = 0.02;
  rig.run(10);
  rig.velocity_m_s = 0;    // the encoder stops counting; the command goes on
  rig.position_m += 1e-4;  // a fresh value: frame 1 of the frozen run
  expect_frozen_at_n(rig, Fault::kPositionFrozen, rig.cfg.position_frozen_frames);
}

TEST(WatchdogFrozen, EncoderStillWhileCommandBelowThresholdOrValveDisabled) {
  Rig rig;
  rig.drive(rig.cfg.position_frozen_min_speed_m_s);  // not above the threshold
  rig.run(2000);
  rig.in.valve_enable_sent = false;  // fast v_set, but the valve is not driven
  rig.in.controller.v_set_m_s = 0.1;
  rig.valve_state = can::ValveStatus::kValveStateNeutral;
  rig.run(2000);
  EXPECT_FALSE(rig.ever.test(Fault::kPositionFrozen)) << names(rig.ever);
}

TEST(WatchdogFrozen, FramesWithoutCommandNeitherCountNorReset) {
  // An oscillation with small amplitude: |v_set| dips under the threshold in between. The count
  // pauses there instead of restarting, so a frozen encoder is still caught.
  Rig rig;
  rig.drive(0.02);
  rig.velocity_m_s = 0.02;
  rig.run(5);
  rig.velocity_m_s = 0;
  rig.position_m += 1e-4;
  // Frame k is judged with the command of update k-1 (the one in effect while it was sampled).
  rig.run(50);                          // frames 1..50 of the frozen value, each counted: count 50
  rig.in.controller.v_set_m_s = 0.001;  // below the threshold
  rig.run(200);  // the first of these frames still counts (51), the rest pause
  rig.in.controller.v_set_m_s = -0.02;
  rig.tick();  // judged with the paused command: not counted
  for (int frame = 52; frame < 100; ++frame) {
    ASSERT_FALSE(rig.tick().test(Fault::kPositionFrozen)) << frame;
  }
  EXPECT_TRUE(rig.tick().test(Fault::kPositionFrozen));  // count reaches 100
}

// ---- Noisy (implausible steps) -------------------------------------------------------------

TEST(WatchdogNoisy, RealisticForceNoiseNeverTrips) {
  Rig rig;
  rig.force_noise_N = 300;
  rig.run(20000);  // 40 s, 20000 samples: the largest step is ~6 sigma of a difference
  EXPECT_FALSE(rig.ever.test(Fault::kForceNoisy));
  EXPECT_TRUE(rig.ever.none()) << names(rig.ever);
}

TEST(WatchdogNoisy, ForceStepOf20kNTripsInThatCycle) {
  Rig rig;
  rig.run(100);
  rig.force_bias_N += 20e3;
  EXPECT_TRUE(rig.tick().test(Fault::kForceNoisy));
  // A steady force afterwards: the condition clears (the supervisor keeps the latch).
  EXPECT_FALSE(rig.tick().test(Fault::kForceNoisy));
}

// The C-cylinder's load reversing through its counterbalance valves (the pumping envelope, tower
// pose at twice its first mode): the rod force swings 170 kN in 22 ms, up to 24 kN a frame,
// smoothly. That is the boom, not the gauges. A jump of 15 kN either way on the same swing is the
// gauges: caught in that frame, or in the next when the jump against the swing leaves that frame's
// step under the limit (the next step then departs from it).
TEST(WatchdogNoisy, AFastSmoothSwingIsNotNoiseAJumpOnItIs) {
  const auto swing = [](int i) {  // half a cosine from +80 kN to -90 kN over 11 frames
    const double x = std::clamp((i - 100) / 11.0, 0.0, 1.0);
    return -5e3 + 85e3 * std::cos(std::numbers::pi * x);
  };
  Rig rig;
  for (int i = 0; i < 200; ++i) {
    rig.force_N = swing(i);
    ASSERT_FALSE(rig.tick().test(Fault::kForceNoisy)) << i;
  }
  EXPECT_GT(std::abs(swing(106) - swing(105)), 2 * rig.cfg.force_step_max_N);
  for (const double jump_N : {-15e3, 15e3}) {
    Rig jump;
    int first = -1;
    for (int i = 0; i < 200; ++i) {
      jump.force_N = swing(i) + (i >= 105 ? jump_N : 0.0);
      if (jump.tick().test(Fault::kForceNoisy) && first < 0) first = i;
    }
    EXPECT_GE(first, 105) << jump_N;
    EXPECT_LE(first, 106) << jump_N;
  }
}

TEST(WatchdogNoisy, StepEdges) {
  struct Case {
    const char* name;
    Fault fault;
    double WatchdogConfig::*limit;
    void (*set)(Rig&, double);
    double base;
  };
  const Case cases[] = {
      {"position", Fault::kPositionNoisy, &WatchdogConfig::position_step_max_m,
       [](Rig& r, double v) { r.position_m = v; }, 0.0},
      {"force", Fault::kForceNoisy, &WatchdogConfig::force_step_max_N,
       [](Rig& r, double v) { r.force_N = v; }, 170e3},
      {"supply", Fault::kSupplyPressureNoisy, &WatchdogConfig::pressure_step_max_Pa,
       [](Rig& r, double v) { r.supply_exact_Pa = v; }, 20e6},
      {"pressure_A", Fault::kPressureANoisy, &WatchdogConfig::pressure_step_max_Pa,
       [](Rig& r, double v) { r.pressure_A_exact_Pa = v; }, 20e6},
      {"pressure_B", Fault::kPressureBNoisy, &WatchdogConfig::pressure_step_max_Pa,
       [](Rig& r, double v) { r.pressure_B_exact_Pa = v; }, 20e6},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    Rig rig;
    rig.direct = true;
    const double limit = rig.cfg.*c.limit;
    c.set(rig, c.base);
    rig.run(2);
    c.set(rig, c.base + limit);  // exactly the limit (exact in binary for these values)
    ASSERT_EQ((c.base + limit) - c.base, limit);
    EXPECT_FALSE(rig.tick().test(c.fault));
    c.set(rig, c.base);  // and back down, exactly the limit again
    EXPECT_FALSE(rig.tick().test(c.fault));
    c.set(rig, std::nextafter(c.base + limit, 1e12));
    EXPECT_TRUE(rig.tick().test(c.fault));
  }
}

TEST(WatchdogNoisy, ASpikeWithinOneCycleIsStillReported) {
  // Two CYL_STATE frames in one cycle: a step, then the same value again. The second clears the
  // flag, but the cycle's report keeps it.
  Rig rig;
  rig.direct = true;
  rig.force_N = 150e3;
  rig.run(3);
  const can::CylState step{.piston_position_m = rig.position_m, .rod_force_N = 190e3};
  ASSERT_EQ(
      rig.wd.on_cyl_state(can::DecodeStatus::kOk, rig.state.counter++ % 16, rig.now + kMs, step),
      can::RxEvent::kAccepted);
  rig.wd.on_cyl_state(can::DecodeStatus::kOk, rig.state.counter++ % 16, rig.now + kMs, step);
  EXPECT_TRUE(rig.wd.update(rig.now + kMs, rig.in).test(Fault::kForceNoisy));
  EXPECT_FALSE(rig.wd.update(rig.now + kMs + 1, rig.in).test(Fault::kForceNoisy));
}

TEST(WatchdogNoisy, NoStepIsJudgedAcrossARejectedFrame) {
  // After a rejected frame the previous value is no longer the neighbour of the next one.
  for (const Corruption c : {Corruption::kSkipCounter, Corruption::kBadChecksum}) {
    Rig rig;
    rig.run(10);
    rig.state.next = c;
    rig.tick();
    ASSERT_NE(rig.state.last_event, can::RxEvent::kAccepted);
    if (c == Corruption::kBadChecksum) {
      // The sender's counter moved on under the corrupt frame: the next one shows the gap.
      rig.tick();
      ASSERT_EQ(rig.state.last_event, can::RxEvent::kCounterError);
    }
    rig.force_bias_N += 20e3;
    EXPECT_FALSE(rig.tick().test(Fault::kForceNoisy));
    ASSERT_EQ(rig.state.last_event, can::RxEvent::kAccepted);
    // The step reference is back from here on.
    rig.force_bias_N += 20e3;
    EXPECT_TRUE(rig.tick().test(Fault::kForceNoisy));
  }
}

TEST(WatchdogRx, ACounterGapRightAfterACorruptFrameIsBlamedOnTheCorruptFrame) {
  // A corrupt frame consumed a counter value, so the next good frame is a counter error in the
  // receive monitor. It is one fault with one cause: only the checksum budget is charged.
  WatchdogConfig c;
  c.rx_errors_max = 0;
  Rig rig(c);
  rig.run(10);
  rig.state.next = Corruption::kBadChecksum;
  EXPECT_TRUE(rig.tick().test(Fault::kCylStateBadChecksum));
  const FaultSet f = rig.tick();
  EXPECT_EQ(rig.state.last_event, can::RxEvent::kCounterError);
  EXPECT_FALSE(f.test(Fault::kCylStateBadCounter));
  EXPECT_EQ(rig.wd.rx_counts(Message::kCylState).bad_counter, 1U);  // the monitor still counts
  // The same after a frame of the wrong length.
  rig.state.next = Corruption::kWrongLength;
  EXPECT_TRUE(rig.tick().test(Fault::kCylStateWrongLength));
  EXPECT_FALSE(rig.tick().test(Fault::kCylStateBadCounter));
  // A gap after a good frame is charged.
  rig.state.next = Corruption::kSkipCounter;
  EXPECT_TRUE(rig.tick().test(Fault::kCylStateBadCounter));
}

TEST(WatchdogNoisy, NoStepIsJudgedAcrossATimeout) {
  Rig rig;
  rig.run(10);
  rig.state.send = false;
  rig.run(10);  // 20 ms of silence: timed out
  rig.state.send = true;
  rig.force_bias_N += 50e3;
  const FaultSet f = rig.tick();
  EXPECT_FALSE(f.test(Fault::kForceNoisy));
}

// ---- Force plausibility --------------------------------------------------------------------

// A geometry where every number is exact in binary, so the edge is exact.
WatchdogConfig exact_geometry() {
  WatchdogConfig c;
  c.area_A_m2 = 0.015625;   // 2^-6
  c.area_B_m2 = 0.0078125;  // 2^-7
  c.force_tolerance_N = 10000;
  c.force_tolerance_fraction = 0.125;
  return c;
}

TEST(WatchdogImplausible, ToleranceAndPersistenceEdges) {
  Rig rig(exact_geometry());
  rig.direct = true;
  rig.pressure_A_exact_Pa = 10e6;
  rig.pressure_B_exact_Pa = 4e6;
  // F_h = 156250 - 31250 = 125000 N; tolerance = 10000 + 0.125 * 125000 = 25625 N.
  rig.force_N = 125000.0 + 25625.0;  // exactly at the tolerance: plausible forever
  rig.run(1000);
  EXPECT_FALSE(rig.ever.test(Fault::kForceImplausible));
  rig.force_N = 125000.0 + 25626.0;  // 1 N beyond (the step is tiny: no noisy)
  const std::uint64_t start_ns = rig.now + kTick;
  while (rig.now + kTick <= start_ns + rig.cfg.force_implausible_persistence_ns) {
    ASSERT_FALSE(rig.tick().test(Fault::kForceImplausible)) << (rig.now - start_ns) / kMs;
  }
  // Exactly the persistence time has passed with the disagreement; one cycle more is "longer".
  ASSERT_EQ(rig.now, start_ns + rig.cfg.force_implausible_persistence_ns);
  EXPECT_TRUE(rig.tick().test(Fault::kForceImplausible));
  rig.force_N = 125000.0;
  EXPECT_FALSE(rig.tick().test(Fault::kForceImplausible));
}

TEST(WatchdogImplausible, BelowTheNegativeSideToo) {
  Rig rig(exact_geometry());
  rig.direct = true;
  rig.pressure_A_exact_Pa = 10e6;
  rig.pressure_B_exact_Pa = 4e6;
  rig.force_N = 125000.0 - 25626.0;
  rig.run(60);
  EXPECT_TRUE(rig.tick().test(Fault::kForceImplausible));
}

TEST(WatchdogImplausible, ShortDisagreementsDoNotAccumulate) {
  Rig rig(exact_geometry());
  rig.direct = true;
  rig.pressure_A_exact_Pa = 10e6;
  rig.pressure_B_exact_Pa = 4e6;
  for (int i = 0; i < 20; ++i) {
    rig.force_N = 170e3;  // 45 kN off for 90 ms...
    rig.run(45);
    rig.force_N = 125e3;  // ... then agreeing again
    rig.run(5);
  }
  EXPECT_FALSE(rig.ever.test(Fault::kForceImplausible));
}

TEST(WatchdogImplausible, RelativeToleranceCoversALargeLoad) {
  // At F_h ~ 169 kN a 20 kN difference is beyond the absolute 10 kN but inside 10 + 16.9 kN.
  Rig rig;
  rig.force_bias_N = -20e3;
  rig.run(500);
  EXPECT_FALSE(rig.ever.test(Fault::kForceImplausible));
  // A strain-gauge bridge that lost its supply reads ~0 while the pressures carry the load.
  rig.force_N = 0;
  const FaultSet u = rig.run(60);
  EXPECT_TRUE(u.test(Fault::kForceImplausible));
}

TEST(WatchdogImplausible, NotComparedWhileAMessageIsStale) {
  Rig rig;
  rig.run(10);
  rig.force_N = 0;
  rig.pressures.send = false;  // the pressures time out after 10 ms: no comparison
  const FaultSet u = rig.run(200);
  EXPECT_TRUE(u.test(Fault::kCylPressuresTimeout));
  EXPECT_FALSE(u.test(Fault::kForceImplausible));
}

// ---- Valve ---------------------------------------------------------------------------------

TEST(WatchdogValve, FaultStateOrCodeOrUndefinedState) {
  Rig rig;
  rig.valve.every_ticks = 1;
  rig.run(5);
  rig.valve_state = can::ValveStatus::kValveStateFault;
  EXPECT_TRUE(rig.tick().test(Fault::kValveFault));
  rig.valve_state = can::ValveStatus::kValveStateNeutral;
  EXPECT_FALSE(rig.tick().test(Fault::kValveFault));
  rig.valve_fault_code = 17;
  EXPECT_TRUE(rig.tick().test(Fault::kValveFault));
  rig.valve_fault_code = 0;
  EXPECT_FALSE(rig.tick().test(Fault::kValveFault));
  rig.valve_state = 7;  // not a state the DBC defines
  EXPECT_TRUE(rig.tick().test(Fault::kValveFault));
  rig.valve_state = can::ValveStatus::kValveStateNeutral;
  EXPECT_FALSE(rig.tick().test(Fault::kValveFault));
}

TEST(WatchdogValve, NeutralWhileEnabledGraceEdge) {
  Rig rig;
  rig.run(10);
  rig.in.valve_enable_sent = true;  // we enable; the valve stays neutral
  const std::uint64_t start_ns = rig.now + kTick;
  while (rig.now + kTick <= start_ns + rig.cfg.valve_response_grace_ns) {
    ASSERT_FALSE(rig.tick().test(Fault::kValveNotResponding)) << (rig.now - start_ns) / kMs;
  }
  EXPECT_TRUE(rig.tick().test(Fault::kValveNotResponding));
}

TEST(WatchdogValve, ActiveWhileDisabled) {
  Rig rig;
  rig.valve_state = can::ValveStatus::kValveStateActive;  // moving on its own
  const FaultSet u = rig.run(60);
  EXPECT_TRUE(u.test(Fault::kValveNotResponding));
}

TEST(WatchdogValve, ValveFollowingWithinTheGraceIsFine) {
  Rig rig;
  for (int cycle = 0; cycle < 20; ++cycle) {
    rig.in.valve_enable_sent = true;
    rig.run(20);  // 40 ms late
    rig.valve_state = can::ValveStatus::kValveStateActive;
    rig.run(200);
    rig.in.valve_enable_sent = false;
    rig.run(20);
    rig.valve_state = can::ValveStatus::kValveStateNeutral;
    rig.run(200);
  }
  EXPECT_TRUE(rig.ever.none()) << names(rig.ever);
}

TEST(WatchdogValve, SilentValveIsATimeoutNotReportedTwice) {
  Rig rig;
  rig.run(10);
  rig.in.valve_enable_sent = true;
  rig.valve.send = false;
  const FaultSet u = rig.run(200);
  EXPECT_TRUE(u.test(Fault::kValveStatusTimeout));
  EXPECT_FALSE(u.test(Fault::kValveNotResponding));
}

// ---- Loop overruns -------------------------------------------------------------------------

TEST(WatchdogOverrun, BudgetEdge) {
  Rig rig;
  rig.run(10);
  const std::uint32_t n = rig.cfg.overrun_max;
  for (std::uint32_t i = 0; i < n; ++i) {
    rig.in.loop_overrun = true;
    ASSERT_FALSE(rig.tick().test(Fault::kLoopOverrun)) << i;
    rig.in.loop_overrun = false;
    rig.run(10);
  }
  rig.in.loop_overrun = true;
  EXPECT_TRUE(rig.tick().test(Fault::kLoopOverrun));  // the (N+1)-th within the window
  rig.in.loop_overrun = false;
  EXPECT_EQ(rig.wd.overruns(), n + 1);
  // The first overrun leaves the window overrun_window_cycles after it.
  const std::uint32_t elapsed = n * 11;  // cycles since the first overrun
  for (std::uint32_t c = elapsed + 1; c < rig.cfg.overrun_window_cycles; ++c) {
    ASSERT_TRUE(rig.tick().test(Fault::kLoopOverrun)) << c;
  }
  EXPECT_FALSE(rig.tick().test(Fault::kLoopOverrun));
}

TEST(WatchdogOverrun, SpreadOverExactlyTheWindowIsWithinBudget) {
  const auto spread = [](std::uint32_t gap_cycles) {
    Rig rig;
    const std::uint32_t n = rig.cfg.overrun_max;
    FaultSet u;
    for (std::uint32_t i = 0; i <= n; ++i) {
      rig.in.loop_overrun = true;
      u |= rig.tick();
      rig.in.loop_overrun = false;
      u |= rig.run(gap_cycles - 1);
    }
    return u.test(Fault::kLoopOverrun);
  };
  // N+1 overruns, the first and the last 500 cycles apart: not within one window of 500.
  EXPECT_FALSE(spread(100));
  // 495 cycles apart: within.
  EXPECT_TRUE(spread(99));
}

// ---- Operator link -------------------------------------------------------------------------

TEST(WatchdogHmi, HeartbeatAgeEdgeWhileJogging) {
  Rig rig;
  rig.hmi_alive = true;
  rig.in.jog_requested = true;
  rig.run(100);
  EXPECT_TRUE(rig.ever.none()) << names(rig.ever);
  while (rig.last_heartbeat_ns != rig.now) rig.tick();
  rig.hmi_alive = false;  // the panel's link drops right after a heartbeat
  const std::uint64_t last_ns = rig.last_heartbeat_ns;
  while (rig.now + kTick < last_ns + rig.cfg.hmi_heartbeat_timeout_ns) {
    ASSERT_FALSE(rig.tick().test(Fault::kHmiHeartbeatLost)) << (rig.now - last_ns) / kMs;
    ASSERT_TRUE(rig.wd.hmi_heartbeat_fresh());
  }
  // 200 ms old: no longer fresh.
  EXPECT_TRUE(rig.tick().test(Fault::kHmiHeartbeatLost));
  EXPECT_EQ(rig.now - last_ns, 200 * kMs);
  EXPECT_FALSE(rig.wd.hmi_heartbeat_fresh());
  // Released: only matters while jogging.
  rig.in.jog_requested = false;
  EXPECT_FALSE(rig.tick().test(Fault::kHmiHeartbeatLost));
  // The panel returns.
  rig.in.jog_requested = true;
  rig.wd.on_hmi_heartbeat(rig.now);
  EXPECT_FALSE(rig.tick().test(Fault::kHmiHeartbeatLost));
}

TEST(WatchdogHmi, NeverConnectedAndNotJoggingIsNothing) {
  Rig rig;
  rig.run(1000);
  EXPECT_TRUE(rig.ever.none());
  rig.in.jog_requested = true;  // a jog without any heartbeat ever
  EXPECT_TRUE(rig.tick().test(Fault::kHmiHeartbeatLost));
}

TEST(WatchdogHmi, AnOlderHeartbeatDoesNotAgeTheLink) {
  Rig rig;
  rig.in.jog_requested = true;
  rig.wd.on_hmi_heartbeat(rig.now + 150 * kMs);
  rig.wd.on_hmi_heartbeat(rig.now);  // overtaken on the IPC
  rig.run(150);                      // now = +300 ms: 150 ms after the newest
  EXPECT_FALSE(rig.ever.test(Fault::kHmiHeartbeatLost));
}

// ---- Stroke ends ---------------------------------------------------------------------------

TEST(WatchdogStrokeEnd, WarnsNearEitherEndOnlyWhileDriven) {
  Rig rig;
  rig.direct = true;
  rig.drive(0.0);
  const double margin = rig.cfg.stroke_end_margin_m;
  rig.position_m = margin;
  EXPECT_FALSE(rig.tick().test(Fault::kStrokeEnd));
  rig.position_m = std::nextafter(margin, 0.0);
  EXPECT_EQ(rig.tick(), FaultSet{Fault::kStrokeEnd});  // a warning only, nothing else
  rig.position_m = rig.cfg.stroke_m - margin;
  rig.run(2);
  EXPECT_FALSE(rig.tick().test(Fault::kStrokeEnd));
  rig.position_m = std::nextafter(rig.cfg.stroke_m - margin, 10.0);
  EXPECT_TRUE(rig.tick().test(Fault::kStrokeEnd));
  rig.stand_by();
  EXPECT_FALSE(rig.tick().test(Fault::kStrokeEnd));
  EXPECT_EQ(fault_class(Fault::kStrokeEnd), FaultClass::kWarning);
}

// ---- Telemetry -----------------------------------------------------------------------------

// ---- loop_oscillation: reversals of the velocity set-value while the valve is driven --------

// Drives the valve with v_set(t) = offset + amp * sin(2 pi f t) (m/s) for `seconds`; returns the
// first tick (from the start of the drive) that reported loop_oscillation, or -1.
long first_oscillation_tick(Rig& rig, double f_hz, double amp_m_s, double seconds,
                            double offset_m_s = 0.01) {
  rig.drive(0);
  const long n = std::lround(seconds / 0.002);
  for (long i = 0; i < n; ++i) {
    const double s = std::sin(2 * std::numbers::pi * f_hz * 0.002 * static_cast<double>(i));
    rig.in.controller.v_set_m_s = offset_m_s + amp_m_s * s;
    rig.in.controller.valve_command = 0.1 + 10 * amp_m_s * s;
    if (rig.tick().test(Fault::kLoopOscillation)) return i;
  }
  return -1;
}

TEST(OscillationMonitor, ASpoolFrequencyOscillationIsCaughtWithinASecond) {
  // 8.3 Hz, +-10 mm/s: the loop on the 8 Hz spool with d far too low (the lockstep oscillates so).
  // 16.6 reversals a second: the 13th comes 12 half periods (0.72 s) after the first (at ~0.06 s),
  // so the fault is up by ~0.8 s.
  Rig rig;
  const long tick = first_oscillation_tick(rig, 8.3, 0.01, 3);
  ASSERT_GE(tick, 0);
  EXPECT_LT(tick * 0.002, 1.0);
  EXPECT_GT(tick * 0.002, 0.7);
  Rig fast;  // at 15 Hz sooner
  const long tick15 = first_oscillation_tick(fast, 15, 0.01, 3);
  ASSERT_GE(tick15, 0);
  EXPECT_LT(tick15 * 0.002, 0.5);
}

TEST(OscillationMonitor, TheBoomsOwnModesAndNoiseAreNot) {
  {
    Rig rig;  // the damped first mode, full swing
    EXPECT_EQ(first_oscillation_tick(rig, 0.4, 0.08, 10), -1);
  }
  {
    Rig rig;  // the second mode, 3 Hz, at 6 reversals a second: below the budget of 12
    EXPECT_EQ(first_oscillation_tick(rig, 3.0, 0.05, 10), -1);
  }
  {
    Rig rig;  // the third mode, 7.5 Hz, as little as it moves v_set (a swing under 5 mm/s)
    EXPECT_EQ(first_oscillation_tick(rig, 7.5, 0.002, 10), -1);
  }
  {
    Rig rig;  // a fast dither below the swing threshold (force noise through the law)
    EXPECT_EQ(first_oscillation_tick(rig, 40, 0.002, 10), -1);
  }
}

// The boom's third mode rung by the pump (7 Hz, +-12 mm/s of v_set: 14 reversals a second, more
// than the budget), with the cylinder's force and position frames showing who drives it: the
// element taking its energy (the force opposes the piston's motion) is the boom's oscillation, not
// the loop's; the same reversals with the element giving energy are the loop's, caught within 1 s.
// Returns the first tick with loop_oscillation, or -1.
long forced_mode_tick(double force_per_velocity_Ns_m, double seconds) {
  Rig rig;
  rig.drive(0);
  const double w = 2 * std::numbers::pi * 7.0;
  const double v_amp = 0.011;  // piston: 0.25 mm at 7 Hz
  const long n = std::lround(seconds / 0.002);
  for (long i = 0; i < n; ++i) {
    const double t = 0.002 * static_cast<double>(i);
    rig.velocity_m_s = v_amp * std::cos(w * t);
    rig.force_N = 150e3 + force_per_velocity_Ns_m * rig.velocity_m_s;
    rig.in.controller.v_set_m_s = 0.012 * std::cos(w * t);
    rig.in.controller.valve_command = 0.1 * std::cos(w * t);
    if (rig.tick().test(Fault::kLoopOscillation)) return i;
  }
  return -1;
}

TEST(OscillationMonitor, AForcedModeTheElementDampsIsNotTheLoops) {
  EXPECT_EQ(forced_mode_tick(-1.2e6, 10), -1);
}

TEST(OscillationMonitor, TheSameReversalsWithTheElementGivingEnergyAreCaught) {
  const long tick = forced_mode_tick(+1.2e6, 3);
  ASSERT_GE(tick, 0);
  EXPECT_LT(tick * 0.002, 1.0);
}

TEST(OscillationMonitor, WithoutMotionEveryReversalCountsAsBefore) {
  // A spring-like element (force in phase with position, no work) or no motion at all gives no
  // evidence of absorbing: the reversals count (the synthetic cases above have no motion).
  Rig rig;
  const long tick = first_oscillation_tick(rig, 7.0, 0.012, 3);
  ASSERT_GE(tick, 0);
  EXPECT_LT(tick * 0.002, 1.0);
}

TEST(OscillationMonitor, TheCommandChatteringAcrossTheDeadBandAtRestIsNot) {
  // The boom at rest, damping on: v_set +-0.2 mm/s of force noise around 0, and the dead-band
  // compensation flipping the valve command between the dead band's edges on each sign change,
  // 40 times a second (the lockstep, nominal plant, lead 18 ms / force filter 40 Hz).
  Rig rig;
  rig.drive(0);
  for (int i = 0; i < 2500; ++i) {
    const double s = std::sin(2 * std::numbers::pi * 20 * 0.002 * i);
    rig.in.controller.v_set_m_s = 0.0002 * s;
    rig.in.controller.valve_command = s > 0 ? 0.04 : -0.03;
    ASSERT_FALSE(rig.tick().test(Fault::kLoopOscillation)) << i;
  }
}

TEST(OscillationMonitor, OnlyWhileTheValveIsDrivenAndItClearsWhenHeld) {
  Rig rig;
  ASSERT_GE(first_oscillation_tick(rig, 15, 0.02, 3), 0);
  rig.stand_by();
  EXPECT_FALSE(rig.tick().test(Fault::kLoopOscillation));  // held: nothing is oscillating now
  // The same set-value with the valve not enabled is not the loop's.
  for (int i = 0; i < 1500; ++i) {
    rig.in.controller.v_set_m_s = 0.02 * std::sin(2 * std::numbers::pi * 15 * 0.002 * i);
    ASSERT_FALSE(rig.tick().test(Fault::kLoopOscillation)) << i;
  }
}

TEST(WatchdogTelemetry, EpisodesCountRisingEdges) {
  Rig rig;
  for (int i = 0; i < 3; ++i) {
    rig.run(10);
    rig.in.controller.v_set_m_s = kNaN;
    rig.run(4);  // one episode of 4 cycles
    rig.in.controller.v_set_m_s = 0;
  }
  rig.tick();
  EXPECT_EQ(rig.wd.episodes(Fault::kControllerOutputNonFinite), 3U);
  EXPECT_EQ(rig.wd.episodes(Fault::kForceNoisy), 0U);
  EXPECT_EQ(rig.wd.cycles(), 43U);
  EXPECT_EQ(rig.wd.rx_counts(Message::kCylState).accepted, 43U);
  EXPECT_EQ(rig.wd.rx_counts(Message::kCylPressures).accepted, 43U);
  EXPECT_EQ(rig.wd.rx_counts(Message::kValveStatus).accepted, 9U);  // every 5th tick
}

}  // namespace
}  // namespace boomdamp::safety
