// The daemon's cycle with a scripted node on a loopback bus: engage, fault, hold, acknowledge,
// engage again - the safe state in the cycle a fault is detected.
#include <gtest/gtest.h>

#include <deque>
#include <vector>

#include "boomdamp/safety/fault.hpp"
#include "loop_rig.hpp"

namespace boomdamp::test {
namespace {

using safety::State;

State state(LoopRig& r) { return static_cast<State>(r.loop().status().state.load()); }

TEST(DaemonLoop, EngagesOnRequestAndDrivesTheValve) {
  LoopRig r("engage");
  r.ticks(20);
  EXPECT_EQ(state(r), State::kStandby);
  EXPECT_FALSE(r.last_enable);
  r.loop().requests().damping_on.store(true);
  r.ticks(5);
  EXPECT_EQ(state(r), State::kDamping);
  EXPECT_TRUE(r.last_enable);
  EXPECT_EQ(r.commands, 25);  // one VALVE_CMD per cycle
  r.loop().requests().damping_off.store(true);
  r.tick();
  EXPECT_EQ(state(r), State::kStandby);
  EXPECT_FALSE(r.last_enable);
  EXPECT_EQ(r.last_command, 0.0);
}

TEST(DaemonLoop, SensorLossHoldsTheValveWithinOneCycleOfTheTimeout) {
  LoopRig r("loss");
  r.ticks(20);
  r.loop().requests().damping_on.store(true);
  r.ticks(5);
  ASSERT_TRUE(r.last_enable);
  r.sensors_on = false;
  // CYL_STATE's DBC timeout is 10 ms: 5 ticks without it, the 6th cycle must hold.
  int held_after = -1;
  for (int i = 1; i <= 10 && held_after < 0; ++i) {
    r.tick();
    if (!r.last_enable) held_after = i;
  }
  EXPECT_GE(held_after, 5);
  EXPECT_LE(held_after, 6);
  // A timeout is a transient: HOLD, the cause named, nothing latched.
  EXPECT_EQ(state(r), State::kHold);
  EXPECT_EQ(static_cast<safety::Fault>(r.loop().status().hold_cause.load()),
            safety::Fault::kCylStateTimeout);
  EXPECT_EQ(r.loop().status().holds.load(), 1U);
  EXPECT_EQ(r.loop().status().first_fault.load(), 0);

  // Back after 20 ms: damping resumes by itself after the 200 ms resume settle time.
  r.ticks(10);
  r.sensors_on = true;
  r.ticks(95);
  EXPECT_EQ(state(r), State::kHold);
  r.ticks(10);
  EXPECT_EQ(state(r), State::kDamping);
  EXPECT_TRUE(r.last_enable);

  // Lost for longer than the 3 s hold: latched FAULT, which needs the operator.
  r.sensors_on = false;
  r.ticks(1600);
  EXPECT_EQ(state(r), State::kFault);
  EXPECT_EQ(static_cast<safety::Fault>(r.loop().status().first_fault.load()),
            safety::Fault::kCylStateTimeout);
  EXPECT_FALSE(r.last_enable);

  // Recovery without a restart: sensors back, acknowledge after the settle time, engage again.
  r.sensors_on = true;
  r.ticks(10);
  r.loop().requests().ack.store(true);
  r.tick();
  EXPECT_EQ(state(r), State::kFault);  // the cause has not been gone for 500 ms yet
  r.ticks(300);
  r.loop().requests().ack.store(true);
  r.tick();
  EXPECT_EQ(state(r), State::kStandby);
  r.loop().requests().damping_on.store(true);
  r.ticks(2);
  EXPECT_EQ(state(r), State::kDamping);
  EXPECT_TRUE(r.last_enable);
}

// A bus whose receive stamps the test chooses (the loopback bus stamps the real clock): what a
// socket holds after the loop thread was kept from running.
class ScriptedBus final : public bus::Bus {
 public:
  bus::BusStatus send(const can::Frame&) override { return bus::BusStatus::kOk; }
  bus::BusStatus receive(bus::TimedFrame& out) override {
    if (queue.empty()) return bus::BusStatus::kWouldBlock;
    out = queue.front();
    queue.pop_front();
    return bus::BusStatus::kOk;
  }
  int fd() const override { return -1; }
  bool wait_readable(int) override { return false; }
  std::string_view name() const override { return "scripted"; }
  bus::BusStats stats() const override { return {}; }
  void set_filters(std::span<const std::uint32_t>) override {}

  // One 2 ms period of the sensor node's frames, stamped t_ns (the valve status every 5th).
  void sensor_period(std::uint64_t t_ns) {
    queue.push_back({can::encode(can::CylState{0.75, 170e3 + 100.0 * (n % 3)}, counter), t_ns});
    queue.push_back({can::encode(can::CylPressures{30e6, 10.05e6, 3e6}, counter), t_ns + 1000});
    if (n % 5 == 0) {
      queue.push_back({can::encode(can::ValveStatus{can::ValveStatus::kValveStateActive, 0.0, 0},
                                   status_counter++),
                       t_ns + 2000});
    }
    ++counter;
    ++n;
  }

  std::deque<bus::TimedFrame> queue;
  std::uint8_t counter = 0, status_counter = 0;
  std::uint64_t n = 0;
};

TEST(DaemonLoop, AStalledLoopReadsTheBacklogAndSeesNoSilentSensor) {
  const daemon::DaemonConfig cfg =
      daemon::load_daemon_config(std::string(BOOMDAMP_ASSETS) + "/config/boomdampd.toml");
  ScriptedBus b;
  std::uint64_t t = 1'000'000'000;
  loop::DaemonLoop l(cfg, b, t);
  auto period = [&] {
    t += 2'000'000;
    b.sensor_period(t - 300'000);
  };
  for (int i = 0; i < 30; ++i) {
    period();
    l.cycle(t, 10'000, false);
  }
  l.requests().damping_on.store(true);
  for (int i = 0; i < 5; ++i) {
    period();
    l.cycle(t, 10'000, false);
  }
  ASSERT_EQ(static_cast<State>(l.status().state.load()), State::kDamping);
  // The loop thread stalls 100 ms (this VM has done that to a SCHED_FIFO thread): 50 periods,
  // 110 frames, wait in the socket. The newest are fresh when the loop runs again.
  const std::uint64_t stall_start = t;
  for (int i = 0; i < 50; ++i) period();
  ASSERT_GT(b.queue.size(), 64U);
  l.cycle(t, t - stall_start - 2'000'000, true);
  EXPECT_TRUE(b.queue.empty()) << b.queue.size() << " frames left unread";
  EXPECT_FALSE(l.watchdog().active().test(safety::Fault::kCylStateTimeout));
  EXPECT_FALSE(l.watchdog().active().test(safety::Fault::kCylPressuresTimeout));
  EXPECT_EQ(static_cast<State>(l.status().state.load()), State::kDamping);

  // The bound stays: a flood in one period is read 64 frames per cycle, the rest in the next
  // cycles; after a stall the budget grows with the periods missed, up to 16 periods' worth.
  can::Frame junk{};
  junk.id = 0x123;
  junk.len = 8;
  t += 2'000'000;
  for (int i = 0; i < 3000; ++i) b.queue.push_back({junk, t - 1000});
  l.cycle(t, 10'000, false);
  EXPECT_EQ(b.queue.size(), 3000U - 64U);
  t += 100'000'000;
  l.cycle(t, 98'000'000, true);
  EXPECT_EQ(b.queue.size(), 3000U - 64U - 16U * 64U);
}

// Issue 19 §3: the gauges disagree with the pressures - damping goes on with the force from the
// pressures (DEGRADED), one cycle held while the controller re-engages on it.
TEST(DaemonLoop, ImplausibleForceDegradesToTheForceFromThePressures) {
  LoopRig r("implausible");
  r.ticks(20);
  r.loop().requests().damping_on.store(true);
  r.ticks(5);
  ASSERT_EQ(state(r), State::kDamping);
  r.force_N = 100e3;  // the gauges say 100 kN while the pressures say ~170 kN
  int held = 0;
  for (int i = 0; i < 100; ++i) {
    r.tick();
    held += r.last_enable ? 0 : 1;
  }
  EXPECT_EQ(state(r), State::kDegraded);
  EXPECT_TRUE(r.last_enable) << "damping goes on";
  EXPECT_EQ(held, 1) << "one cycle held at the change of source";
  EXPECT_EQ(r.loop().status().sensor_lost.load(),
            static_cast<std::uint8_t>(safety::SensorGroup::kForceGauge));
  // What damping acts on: p_A*A_A - p_B*A_B = 10.05 MPa * 0.0201 - 3 MPa * 0.0201 / 1.9
  // = 170.3 kN, less at most the 1 kN seal friction; not the gauges' 100 kN.
  loop::TelemetrySample s, last;
  while (r.loop().telemetry().pop(s)) last = s;
  EXPECT_NEAR(last.rod_force_N, 170.3e3, 1.5e3);
  EXPECT_EQ(last.state, static_cast<std::uint8_t>(State::kDegraded));
  // Each sample carries its cycle's active conditions (issue 21, item 3): a client's fault list
  // does not depend on having seen every raised/cleared event.
  safety::FaultSet carried;
  for (std::size_t w = 0; w < last.faults.size(); ++w) {
    for (int b = 0; b < 64; ++b) {
      if (last.faults[w] >> b & 1U) carried.set(static_cast<safety::Fault>(w * 64 + b));
    }
  }
  EXPECT_TRUE(carried.test(safety::Fault::kForceImplausible));
  EXPECT_EQ(last.faults, r.loop().supervisor().output().active.words());
}

TEST(DaemonLoop, EventsAndTelemetryReachTheRings) {
  LoopRig r("rings");
  r.ticks(20);
  r.loop().requests().damping_on.store(true);
  r.ticks(50);
  loop::LoggedEvent e;
  bool saw_damping = false;
  while (r.loop().events().pop(e)) {
    saw_damping |=
        e.event.kind == safety::EventKind::kStateChanged && e.event.to == State::kDamping;
  }
  EXPECT_TRUE(saw_damping);
  loop::TelemetrySample s;
  int n = 0;
  while (r.loop().telemetry().pop(s)) ++n;
  EXPECT_EQ(n, 70 / 5);  // 100 Hz telemetry from a 500 Hz loop
  EXPECT_NEAR(s.rod_force_N, 170e3, 1e3);
}

// Issue 18 §1: the pump's and the pose's frames reach telemetry; losing them is a warning, and
// damping goes on (the schedule falls back to the fixed c, d).
TEST(DaemonLoop, PumpAndPoseReachTelemetryAndTheirLossDoesNotStopDamping) {
  LoopRig r("pump-pose");
  r.pump_on = r.pose_on = true;
  r.pump = {.pumping = 1,
            .line_filled = 1,
            .stroke_count = 7,
            .delivery_rate_m3_per_h = 120.0,
            .concrete_pressure_Pa = 6e6};
  r.pose = {.inclination_a_deg = 45.0,
            .inclination_b_deg = 30.0,
            .inclination_c_deg = 10.0,
            .inclination_d_deg = -5.0};
  r.ticks(20);
  r.loop().requests().damping_on.store(true);
  r.ticks(50);
  ASSERT_EQ(state(r), State::kDamping);
  loop::TelemetrySample s;
  while (r.loop().telemetry().pop(s)) {
  }
  EXPECT_TRUE(s.machine.pump_heard && s.machine.pump_fresh);
  EXPECT_TRUE(s.machine.pose_heard && s.machine.pose_fresh);
  EXPECT_EQ(s.machine.pump.stroke_count, 7);
  EXPECT_NEAR(s.machine.pump.delivery_rate_m3_per_h, 120.0, 0.01);
  EXPECT_NEAR(s.machine.pose.inclination_a_deg, 45.0, 0.05);
  EXPECT_NEAR(s.machine.pose.inclination_d_deg, -5.0, 0.05);

  r.pose_on = false;  // the inclinometers' cable cut: 100 ms timeout
  r.ticks(100);
  EXPECT_EQ(state(r), State::kDamping);
  EXPECT_TRUE(r.last_enable);
  while (r.loop().telemetry().pop(s)) {
  }
  EXPECT_TRUE(s.machine.pose_heard);
  EXPECT_FALSE(s.machine.pose_fresh);
  EXPECT_TRUE(s.machine.pump_fresh);
  safety::FaultSet active;
  for (std::size_t w = 0; w < 4; ++w) {
    for (int b = 0; b < 64; ++b) {
      if ((s.faults[w] >> b) & 1U) active.set(static_cast<safety::Fault>(w * 64 + b));
    }
  }
  EXPECT_EQ(active, safety::FaultSet{safety::Fault::kBoomPoseTimeout});
}

// Issue 18 §2 through the daemon's cycle: the shipped [schedule] switched on, the inclinometers
// reporting the tower pose with the line full: c and d slew to that point's; the inclinometers
// lost: back to the fixed c, d, damping on all along.
TEST(DaemonLoop, TheScheduleFollowsTheReportedPoseAndFallsBackWithoutIt) {
  LoopRig r("schedule", [](daemon::DaemonConfig& c) { c.controller.schedule_enabled = 1; });
  const control::ControllerParams& p = r.config().controller;
  ASSERT_GE(p.schedule.size, 2U);
  const control::SchedulePoint& tower = p.schedule.points[p.schedule.size - 1];
  ASSERT_EQ(tower.line_filled, 1);
  r.pump_on = r.pose_on = true;
  r.pump.line_filled = 1;
  r.pose = {.inclination_a_deg = tower.inclination_deg[0],
            .inclination_b_deg = tower.inclination_deg[1],
            .inclination_c_deg = tower.inclination_deg[2],
            .inclination_d_deg = tower.inclination_deg[3]};
  r.ticks(20);
  r.loop().requests().damping_on.store(true);
  r.ticks(2000);  // 4 s: eight slew time constants
  ASSERT_EQ(state(r), State::kDamping);
  EXPECT_TRUE(r.loop().last_output().scheduled);
  // The pose travels quantised to 0.05 deg: within a hair of the point.
  EXPECT_NEAR(r.loop().last_output().c_N_per_m, tower.c_N_per_m, 0.01 * tower.c_N_per_m);
  EXPECT_NEAR(r.loop().last_output().d_Ns_per_m, tower.d_Ns_per_m, 0.01 * tower.d_Ns_per_m);
  loop::TelemetrySample s;
  while (r.loop().telemetry().pop(s)) {
  }
  EXPECT_TRUE(s.scheduled);
  r.pose_on = false;
  r.ticks(2000);
  EXPECT_EQ(state(r), State::kDamping);
  EXPECT_FALSE(r.loop().last_output().scheduled);
  EXPECT_NEAR(r.loop().last_output().c_N_per_m, p.c_N_per_m, 0.01 * p.c_N_per_m);
  EXPECT_NEAR(r.loop().last_output().d_Ns_per_m, p.d_Ns_per_m, 0.01 * p.d_Ns_per_m);
}

// Requests with an id (the IPC server's path): each one taken gets its own outcome, the
// supervisor's decision in that cycle, pushed after that cycle's events.
TEST(DaemonLoop, EveryRequestIdGetsTheSupervisorsOutcome) {
  LoopRig r("outcomes");
  r.sensors_on = false;
  auto post = [&](std::uint64_t id, safety::Request q) {
    ASSERT_TRUE(r.loop().request_queue().push({id, q}));
  };
  auto drain = [&] {
    std::vector<loop::RequestOutcome> out;
    loop::RequestOutcome o;
    while (r.loop().request_outcomes().pop(o)) out.push_back(o);
    return out;
  };
  // Sensors never heard: damping on is refused, and says why; off and ack are accepted.
  post(11, safety::Request::kDampingOn);
  post(12, safety::Request::kAck);
  r.tick();
  auto out = drain();
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[0].id, 11u);
  EXPECT_FALSE(out[0].accepted);
  EXPECT_EQ(out[0].reason, safety::Refusal::kSensorsNotReady);
  EXPECT_EQ(out[1].id, 12u);
  EXPECT_TRUE(out[1].accepted);
  EXPECT_EQ(static_cast<State>(out[1].state), State::kStandby);
  // The refusal event of that cycle is in the event ring, with the same request.
  loop::LoggedEvent e;
  int refusals = 0;
  while (r.loop().events().pop(e)) {
    if (e.event.kind == safety::EventKind::kRequestRefused) {
      ++refusals;
      EXPECT_EQ(e.event.request, safety::Request::kDampingOn);
    }
  }
  EXPECT_EQ(refusals, 1);

  // Sensors fresh: accepted, state damping from that very cycle.
  r.sensors_on = true;
  r.ticks(20);
  drain();
  post(13, safety::Request::kDampingOn);
  r.tick();
  out = drain();
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].id, 13u);
  EXPECT_TRUE(out[0].accepted);
  EXPECT_EQ(static_cast<State>(out[0].state), State::kDamping);
  // On and off in the same cycle: off wins, the on is refused by name.
  post(14, safety::Request::kDampingOn);
  post(15, safety::Request::kDampingOff);
  r.tick();
  out = drain();
  ASSERT_EQ(out.size(), 2u);
  EXPECT_FALSE(out[0].accepted);
  EXPECT_EQ(out[0].reason, safety::Refusal::kOffRequested);
  EXPECT_TRUE(out[1].accepted);
  EXPECT_EQ(static_cast<State>(out[1].state), State::kStandby);
  // Nothing posted: nothing answered.
  r.ticks(3);
  EXPECT_TRUE(drain().empty());
}

}  // namespace
}  // namespace boomdamp::test
