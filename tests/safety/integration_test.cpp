// Watchdog and supervisor together, wired as the RT loop will wire them (watchdog.hpp's cycle
// order), with frames through the real codec and the real damping controller: what the valve
// gets in the tick a fault is detected, and how fast jogging stops when the operator panel goes.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "boomdamp/control/controller.hpp"
#include "boomdamp/control/params.hpp"
#include "boomdamp/safety/supervisor.hpp"
#include "boomdamp/safety/watchdog.hpp"
#include "rig.hpp"

namespace boomdamp::safety {
namespace {

using testing::kMs;
using testing::kTick;
using testing::Rig;

// One daemon: rig (sensors + watchdog), controller, supervisor; what was sent to the valve.
struct Loop {
  Rig rig;
  Supervisor sup{kTick};
  control::DampingController ctl{control::default_params()};
  bool enable_sent = false;
  double u_sent = 0;
  double jog_m_s = 0;                      // the operator's spring-base rate
  std::optional<double> measured_force_N;  // what the controller is given instead of the rig's

  const SupervisorOutput& cycle(SupervisorInputs requests = {}) {
    rig.in.valve_enable_sent = enable_sent;
    rig.in.jog_requested = jog_m_s != 0;
    // 1. frames, 3. watchdog (rig.tick does both); the controller's output of this cycle must
    // be in the watchdog's inputs, so the controller runs first on the last accepted values.
    control::Measurements m;
    m.piston_position_m = rig.position_m;
    m.rod_force_N = measured_force_N ? *measured_force_N : rig.hydraulic_N();
    m.supply_pressure_Pa = rig.supply_Pa;
    m.pressure_A_Pa = rig.pressure_A_Pa;
    m.pressure_B_Pa = rig.pressure_B_Pa;
    control::Commands cmd;
    cmd.damping_on = sup.state() == State::kDamping;
    cmd.jog_rate_m_s = sup.output().motion_allowed ? jog_m_s : 0;
    const control::Output out = ctl.step(m, cmd, 2e-3);  // 2.
    rig.in.controller = ControllerSample::from(out);
    const FaultSet& faults = rig.tick();  // 1. + 3.
    requests.conditions = faults;
    requests.sensors_ready = rig.wd.sensors_ready();
    requests.jog_requested = rig.in.jog_requested;
    const SupervisorOutput& so = sup.step(requests);  // 4.
    if (so.valve == ValveAction::kHold) {
      ctl.disengage();
      enable_sent = false;
      u_sent = 0;
    } else {
      enable_sent = out.valve_enable;
      u_sent = out.valve_command;
    }
    rig.valve_state =
        enable_sent ? can::ValveStatus::kValveStateActive : can::ValveStatus::kValveStateNeutral;
    // An ideal cylinder: the piston follows the set-value while the valve is driven (a still
    // encoder under a moving command would rightly be position_frozen).
    rig.velocity_m_s = enable_sent ? out.v_set_m_s : 0;
    return so;
  }

  void start_damping() {
    SupervisorInputs on;
    on.damping_on = true;
    ASSERT_EQ(cycle(on).state, State::kDamping);
    for (int i = 0; i < 20; ++i) ASSERT_EQ(cycle().state, State::kDamping) << i;
    ASSERT_TRUE(enable_sent);
  }
};

TEST(SafetyLoop, DampingIsRefusedUntilTheSensorsAreFresh) {
  Loop loop;
  loop.rig.state.send = false;  // position/force not there yet
  SupervisorInputs on;
  on.damping_on = true;
  EXPECT_EQ(loop.cycle(on).state, State::kStandby);
  bool refused = false;
  Event e;
  while (loop.sup.events().pop(e)) {
    refused |= e.kind == EventKind::kRequestRefused && e.reason == Refusal::kSensorsNotReady;
  }
  EXPECT_TRUE(refused);
  loop.rig.state.send = true;
  EXPECT_EQ(loop.cycle(on).state, State::kDamping);
}

TEST(SafetyLoop, SensorSilenceHoldsTheValveInTheTickTheTimeoutElapses) {
  Loop loop;
  loop.cycle();
  loop.start_damping();
  loop.rig.state.send = false;
  const std::uint64_t last_ns = loop.rig.state.last_rx_ns;
  // 10 ms timeout: fresh through +10 ms, faulted at the first tick after.
  while (loop.rig.now + kTick <= last_ns + 10 * kMs) {
    ASSERT_EQ(loop.cycle().valve, ValveAction::kControl);
  }
  const SupervisorOutput& out = loop.cycle();
  EXPECT_EQ(loop.rig.now, last_ns + 12 * kMs);
  // A timeout is a transient: HOLD, valve held in the same tick as for a fault.
  EXPECT_EQ(out.state, State::kHold);
  EXPECT_EQ(out.valve, ValveAction::kHold);
  EXPECT_FALSE(loop.enable_sent);
  EXPECT_EQ(out.hold_cause, Fault::kCylStateTimeout);
  EXPECT_EQ(out.first_fault, Fault::kNone);

  // The sensor returns after 50 ms: damping resumes by itself 200 ms later, nobody acknowledges.
  for (int i = 0; i < 25; ++i) ASSERT_EQ(loop.cycle().state, State::kHold);
  loop.rig.state.send = true;
  int resumed_after = -1;
  for (int i = 0; i < 200 && resumed_after < 0; ++i) {
    if (loop.cycle().state == State::kDamping) resumed_after = i;
  }
  EXPECT_GE(resumed_after, 95);  // 100 ticks of 2 ms healthy, the first fresh frame included
  EXPECT_LE(resumed_after, 105);
  EXPECT_TRUE(loop.enable_sent || loop.cycle().valve == ValveAction::kControl);

  // Silent for longer than the 3 s hold: latched, and then it needs the operator.
  loop.rig.state.send = false;
  for (int i = 0; i < 1400; ++i) ASSERT_NE(loop.cycle().state, State::kFault) << i;
  for (int i = 0; i < 200 && loop.sup.state() != State::kFault; ++i) loop.cycle();
  ASSERT_EQ(loop.sup.state(), State::kFault);
  EXPECT_EQ(loop.sup.output().first_fault, Fault::kCylStateTimeout);
  loop.rig.state.send = true;
  for (int i = 0; i < 300; ++i) loop.cycle();  // past the 500 ms settle time
  ASSERT_EQ(loop.sup.state(), State::kFault);  // latched until acknowledged
  SupervisorInputs ack;
  ack.ack = true;
  EXPECT_EQ(loop.cycle(ack).state, State::kStandby);
  loop.start_damping();
}

TEST(SafetyLoop, NonFiniteMeasurementNeverReachesTheValve) {
  Loop loop;
  loop.cycle();
  loop.start_damping();
  loop.measured_force_N = std::numeric_limits<double>::quiet_NaN();
  const SupervisorOutput& out = loop.cycle();
  EXPECT_EQ(out.valve, ValveAction::kHold);
  EXPECT_TRUE(out.latched.test(Fault::kMeasurementNonFinite));
  EXPECT_FALSE(loop.enable_sent);
  EXPECT_EQ(loop.u_sent, 0.0);
}

TEST(SafetyLoop, HeartbeatLossWhileJoggingStopsMotionWithin200ms) {
  Loop loop;
  loop.rig.hmi_alive = true;
  loop.cycle();
  loop.start_damping();
  loop.jog_m_s = 0.02;
  for (int i = 0; i < 100; ++i) ASSERT_TRUE(loop.cycle().motion_allowed) << i;
  while (loop.rig.last_heartbeat_ns != loop.rig.now) loop.cycle();
  loop.rig.hmi_alive = false;  // the panel dies right after a heartbeat
  const std::uint64_t last_ns = loop.rig.last_heartbeat_ns;
  std::uint64_t stopped_ns = 0;
  for (int i = 0; i < 200 && stopped_ns == 0; ++i) {
    if (!loop.cycle().motion_allowed) stopped_ns = loop.rig.now;
  }
  ASSERT_NE(stopped_ns, 0U);
  EXPECT_LE(stopped_ns - last_ns, 200 * kMs);
  EXPECT_GT(stopped_ns - last_ns, 190 * kMs);    // not earlier than the link's real timeout
  EXPECT_EQ(loop.sup.state(), State::kDamping);  // a motion stop, not a fault
  EXPECT_TRUE(loop.enable_sent);
  // The panel returns with the jog still held: motion stays stopped until it is released.
  loop.rig.hmi_alive = true;
  for (int i = 0; i < 100; ++i) ASSERT_FALSE(loop.cycle().motion_allowed) << i;
  loop.jog_m_s = 0;
  EXPECT_TRUE(loop.cycle().motion_allowed);
}

}  // namespace
}  // namespace boomdamp::safety
