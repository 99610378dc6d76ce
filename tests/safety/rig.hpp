// A test rig for the watchdog: the supervised messages as the machine sends them, through
// the real codec (encode -> Frame -> decode -> on_*), one 2 ms tick at a time, with strain-gauge
// and pressure noise like the default plant's. Time only moves when a test calls tick().
#pragma once

#include <cmath>
#include <cstdint>
#include <optional>
#include <random>

#include "boomdamp/can/codec.hpp"
#include "boomdamp/safety/watchdog.hpp"

namespace boomdamp::safety::testing {

inline constexpr std::uint64_t kMs = 1'000'000;  // ns
inline constexpr std::uint64_t kTick = 2 * kMs;
inline constexpr std::uint64_t kT0 = 7'000 * kMs;  // arbitrary non-zero start of the clock

enum class Corruption { kNone, kBadChecksum, kSkipCounter, kWrongLength };

// One message's sender.
struct Link {
  bool send = true;
  std::uint32_t every_ticks = 1;  // period in ticks
  std::uint8_t counter = 0;
  Corruption next = Corruption::kNone;               // applied to the next frame only
  std::int64_t next_delay_ns = 0;                    // receive time offset of the next frame only
  std::uint64_t last_rx_ns = 0;                      // of the last frame sent
  std::uint64_t frames = 0;                          // sent so far
  can::RxEvent last_event = can::RxEvent::kWrongId;  // the watchdog's verdict on the last frame
};

class Rig {
 public:
  explicit Rig(const WatchdogConfig& config = {}) : wd(config, kT0), cfg(wd.config()) {
    valve.every_ticks = 5;  // VALVE_STATUS: 10 ms
    // PUMP_STATE and BOOM_POSE (issue 18): 20 ms, and silent unless a test wants them (a machine
    // without a pump controller or inclinometers on the bus).
    pump.every_ticks = 10;
    pose.every_ticks = 10;
    pump.send = false;
    pose.send = false;
  }

  Watchdog wd;
  WatchdogConfig cfg;
  std::uint64_t now = kT0;
  std::uint64_t ticks = 0;
  CycleInputs in;  // sticky: a test sets it, every tick() uses it

  Link state, pressures, valve;
  Link pump, pose;

  // The machine.
  double position_m = 0.75;
  double velocity_m_s = 0;  // integrated into position_m every tick
  double supply_Pa = 30e6, pressure_A_Pa = 10e6, pressure_B_Pa = 3e6;
  double force_bias_N = -1800;  // seal friction against the motion plus the gauges' zero error
  double force_noise_N = 300;   // 1 sigma, as the default plant
  double pressure_noise_Pa = 2e4;
  std::optional<double> force_N;  // exact strain-gauge value instead of the model
  std::optional<double> supply_exact_Pa, pressure_A_exact_Pa, pressure_B_exact_Pa;
  std::uint8_t valve_state = can::ValveStatus::kValveStateNeutral;
  std::uint8_t valve_fault_code = 0;
  double spool_position = 0;

  bool hmi_alive = false;              // heartbeats every hmi_every_ticks
  std::uint32_t hmi_every_ticks = 25;  // 50 ms
  std::uint64_t last_heartbeat_ns = 0;

  // true: values go to the watchdog as they are (no DBC quantisation), for exact boundaries.
  bool direct = false;

  FaultSet ever;  // union of everything reported since the last clear

  double hydraulic_N() const {
    return pressure_A_Pa * cfg.area_A_m2 - pressure_B_Pa * cfg.area_B_m2;
  }

  // Advance one tick: the machine moves, the frames due arrive, the watchdog updates.
  const FaultSet& tick() {
    now += kTick;
    ++ticks;
    position_m += velocity_m_s * 2e-3;
    if (due(state)) send_cyl_state();
    if (due(pressures)) send_cyl_pressures();
    if (due(valve)) send_valve_status();
    if (due(pump)) send(pump, can::PumpState{.pumping = 1, .delivery_rate_m3_per_h = 100.0});
    if (due(pose)) send(pose, can::BoomPose{.inclination_a_deg = 30.0});
    if (hmi_alive && (ticks - 1) % hmi_every_ticks == 0) {
      wd.on_hmi_heartbeat(now);
      last_heartbeat_ns = now;
    }
    const FaultSet& f = wd.update(now, in);
    ever |= f;
    return f;
  }

  // Ticks until `link` has sent a frame; returns what the watchdog reported in that tick.
  const FaultSet& tick_until_frame(const Link& link) {
    const std::uint64_t before = link.frames;
    while (true) {
      const FaultSet& f = tick();
      if (link.frames != before) return f;
    }
  }

  // Ticks n times; returns the union of what was reported.
  FaultSet run(std::uint32_t n) {
    FaultSet u;
    for (std::uint32_t i = 0; i < n; ++i) u |= tick();
    return u;
  }

  // The command side of a damping cycle: valve enabled and driven at v.
  void drive(double v_set_m_s) {
    in.valve_enable_sent = true;
    in.controller.v_set_m_s = v_set_m_s;
    valve_state = can::ValveStatus::kValveStateActive;
  }
  void stand_by() {
    in.valve_enable_sent = false;
    in.controller.v_set_m_s = 0;
    valve_state = can::ValveStatus::kValveStateNeutral;
  }

  can::CylState cyl_state_values() {
    const double f = force_N ? *force_N : hydraulic_N() + force_bias_N + force_noise_N * normal();
    return {.piston_position_m = position_m, .rod_force_N = f};
  }
  can::CylPressures cyl_pressures_values() {
    return {
        .supply_pressure_Pa = supply_exact_Pa ? *supply_exact_Pa : supply_Pa + noise_Pa(),
        .pressure_a_Pa = pressure_A_exact_Pa ? *pressure_A_exact_Pa : pressure_A_Pa + noise_Pa(),
        .pressure_b_Pa = pressure_B_exact_Pa ? *pressure_B_exact_Pa : pressure_B_Pa + noise_Pa()};
  }

  void send_cyl_state() { send(state, cyl_state_values()); }
  void send_cyl_pressures() { send(pressures, cyl_pressures_values()); }
  void send_valve_status() {
    send(valve, can::ValveStatus{.valve_state = valve_state,
                                 .spool_position = spool_position,
                                 .valve_fault_code = valve_fault_code});
  }

  // Routes a frame by id, as the daemon's dispatcher does.
  can::RxEvent feed(const can::Frame& frame, std::uint64_t rx_ns) {
    std::uint8_t counter = 0;
    switch (frame.id) {
      case can::kCylStateDesc.id: {
        can::CylState v;
        const can::DecodeStatus st = can::decode(frame, v, &counter);
        return wd.on_cyl_state(st, counter, rx_ns, v);
      }
      case can::kCylPressuresDesc.id: {
        can::CylPressures v;
        const can::DecodeStatus st = can::decode(frame, v, &counter);
        return wd.on_cyl_pressures(st, counter, rx_ns, v);
      }
      case can::kPumpStateDesc.id: {
        can::PumpState v;
        const can::DecodeStatus st = can::decode(frame, v, &counter);
        return wd.on_pump_state(st, counter, rx_ns);
      }
      case can::kBoomPoseDesc.id: {
        can::BoomPose v;
        const can::DecodeStatus st = can::decode(frame, v, &counter);
        return wd.on_boom_pose(st, counter, rx_ns);
      }
      default: {
        can::ValveStatus v;
        const can::DecodeStatus st = can::decode(frame, v, &counter);
        return wd.on_valve_status(st, counter, rx_ns, v);
      }
    }
  }

 private:
  bool due(const Link& l) const { return l.send && (ticks - 1) % l.every_ticks == 0; }

  double normal() { return normal_(rng_); }
  double noise_Pa() { return pressure_noise_Pa * normal(); }

  template <class Msg>
  void send(Link& link, const Msg& values) {
    const std::uint64_t rx_ns = now + static_cast<std::uint64_t>(link.next_delay_ns);
    link.next_delay_ns = 0;
    link.last_rx_ns = rx_ns;
    ++link.frames;
    if (link.next == Corruption::kSkipCounter) ++link.counter;  // one frame "lost"
    const Corruption c = link.next;
    link.next = Corruption::kNone;
    const std::uint8_t counter = link.counter++;
    if (direct && c == Corruption::kNone) {
      link.last_event = send_direct(values, counter, rx_ns);
      return;
    }
    can::Frame frame = can::encode(values, counter);
    if (c == Corruption::kBadChecksum) frame.data[7] ^= 0x01;
    if (c == Corruption::kWrongLength) frame.len = 7;
    link.last_event = feed(frame, rx_ns);
  }

  can::RxEvent send_direct(const can::CylState& v, std::uint8_t counter, std::uint64_t rx_ns) {
    return wd.on_cyl_state(can::DecodeStatus::kOk, counter % 16, rx_ns, v);
  }
  can::RxEvent send_direct(const can::CylPressures& v, std::uint8_t counter, std::uint64_t rx_ns) {
    return wd.on_cyl_pressures(can::DecodeStatus::kOk, counter % 16, rx_ns, v);
  }
  can::RxEvent send_direct(const can::ValveStatus& v, std::uint8_t counter, std::uint64_t rx_ns) {
    return wd.on_valve_status(can::DecodeStatus::kOk, counter % 16, rx_ns, v);
  }
  can::RxEvent send_direct(const can::PumpState&, std::uint8_t counter, std::uint64_t rx_ns) {
    return wd.on_pump_state(can::DecodeStatus::kOk, counter % 16, rx_ns);
  }
  can::RxEvent send_direct(const can::BoomPose&, std::uint8_t counter, std::uint64_t rx_ns) {
    return wd.on_boom_pose(can::DecodeStatus::kOk, counter % 16, rx_ns);
  }

  std::mt19937_64 rng_{20240611};
  std::normal_distribution<double> normal_{0.0, 1.0};
};

}  // namespace boomdamp::safety::testing
