// The simulated node with time stepped by hand: frame schedule, the valve's command supervision and
// timeout to the exact tick, valve faults, jitter, and the excitation commands. The integration
// test checks the same behaviour through the real process, with real-time margins; this one pins
// the logic down exactly.
#include "serve/plant_node.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <numbers>
#include <optional>
#include <string>
#include <vector>

#include "boomdamp/sim/plant_config.hpp"
#include "boomdamp/sim/scenario.hpp"

namespace boomdamp::sim::serve {
namespace {

constexpr double kTickS = 0.002;

struct Sent {
  std::uint64_t tick;
  can::Frame frame;
};

// A node on the default plant, fed and ticked by hand. The "monotonic" clock is the sim clock.
struct Rig {
  explicit Rig(NodeOptions o = {}, const Pose& pose = {})
      : cfg(load_plant(BOOMDAMP_ASSETS "/plants/default.toml")) {
    if (!pose.empty()) apply_pose(cfg, pose, "test");
    node.emplace(cfg, o);
  }

  void command(bool enable, double u) { command_raw(can::encode(cmd(enable, u), counter++)); }
  void command_raw(const can::Frame& f) { node->on_frame(f, node->now_ns(), node->now_ns()); }
  // A command arriving offset_ns after the last tick (before the next one).
  void command_after_tick(bool enable, double u, std::uint64_t offset_ns) {
    const std::uint64_t t = node->now_ns() - static_cast<std::uint64_t>(kTickS * 1e9) + offset_ns;
    node->on_frame(can::encode(cmd(enable, u), counter++), t, t);
  }
  static can::ValveCmd cmd(bool enable, double u) {
    return can::ValveCmd{static_cast<std::uint8_t>(enable ? 1 : 0), u};
  }

  void tick() {
    const std::uint64_t k = node->ticks();
    node->tick(node->now_ns(), batch);
    for (std::size_t i = 0; i < batch.count; ++i) sent.push_back({k, batch.frames[i]});
  }
  void run(double seconds, bool commanding = false, bool enable = true, double u = 0) {
    const auto n = static_cast<int>(std::lround(seconds / kTickS));
    for (int i = 0; i < n; ++i) {
      if (commanding) command(enable, u);
      tick();
    }
  }

  std::vector<Sent> of(std::uint32_t id) const {
    std::vector<Sent> out;
    for (const Sent& s : sent) {
      if (s.frame.id == id) out.push_back(s);
    }
    return out;
  }
  std::optional<can::ValveStatus> last_status() const {
    const std::vector<Sent> st = of(can::kValveStatusDesc.id);
    if (st.empty()) return std::nullopt;
    can::ValveStatus v{};
    if (can::decode(st.back().frame, v) != can::DecodeStatus::kOk) return std::nullopt;
    return v;
  }
  void add_fault(const std::string& spec) {
    const ParsedFault p = parse_fault_spec(spec);
    ASSERT_TRUE(p.ok()) << p.error;
    NodeCommand c;
    c.fault = p.fault;
    ASSERT_EQ(node->apply(c), CommandResult::kOk);
  }

  PlantConfig cfg;
  std::optional<PlantNode> node;
  TxBatch batch;
  std::uint8_t counter = 0;
  std::vector<Sent> sent;
};

TEST(PlantNode, FrameScheduleCountersAndValues) {
  Rig rig;
  for (int k = 0; k < 50; ++k) {
    rig.tick();
    const Truth& t = rig.node->truth();
    // Each tick: CYL_STATE then CYL_PRESSURES; VALVE_STATUS every 10 ms = 5 ticks; PUMP_STATE
    // and BOOM_POSE every 20 ms = 10 ticks.
    const std::size_t expected = 2 + (k % 5 == 0 ? 1 : 0) + (k % 10 == 0 ? 2 : 0);
    ASSERT_EQ(rig.batch.count, expected) << k;
    can::CylState cs{};
    std::uint8_t c = 0;
    ASSERT_EQ(can::decode(rig.batch.frames[0], cs, &c), can::DecodeStatus::kOk);
    EXPECT_EQ(c, k % 16);
    EXPECT_NEAR(cs.piston_position_m, t.piston_position_m, 1e-5);
    // Strain gauges: the rod force plus the 800 N zero error and 300 N (1 sigma) noise.
    EXPECT_NEAR(cs.rod_force_N, t.rod_force_N + 800, 5 * 300);
    can::CylPressures p{};
    ASSERT_EQ(can::decode(rig.batch.frames[1], p, &c), can::DecodeStatus::kOk);
    EXPECT_EQ(c, k % 16);
    EXPECT_NEAR(p.pressure_a_Pa, t.p_A_Pa, 5 * 2e4 + 1000);
    EXPECT_NEAR(p.pressure_b_Pa, t.p_B_Pa, 5 * 2e4 + 1000);
    if (k % 5 == 0) {
      can::ValveStatus v{};
      ASSERT_EQ(can::decode(rig.batch.frames[2], v, &c), can::DecodeStatus::kOk);
      EXPECT_EQ(c, (k / 5) % 16);
      EXPECT_EQ(v.valve_state, can::ValveStatus::kValveStateNeutral);
    }
  }
  EXPECT_EQ(rig.node->valve().neutral_reason, NeutralReason::kStartup);
  EXPECT_EQ(rig.node->tx_counts().sent[0], 50U);
  EXPECT_EQ(rig.node->tx_counts().sent[2], 10U);
  EXPECT_EQ(rig.node->tx_counts().sent[3], 5U);
  EXPECT_EQ(rig.node->tx_counts().sent[4], 5U);
}

TEST(PlantNode, PumpStateAndBoomPoseSayWhatThePumpAndThePoseAre) {
  // Issue 18 §1: pumping-nominal (100 m3/h from 2 s to 42 s) on the tower pose.
  NodeOptions o;
  o.excitations = load_scenario(BOOMDAMP_ASSETS "/scenarios/pumping-nominal.toml").excitations;
  const Scenario tower = load_scenario(BOOMDAMP_ASSETS "/scenarios/pose-tower.toml");
  Rig rig(o, tower.pose);
  const double period_s = pump_stroke_period_s(o.excitations[0], 0.0);
  EXPECT_NEAR(period_s, 0.0873 * 3600 / 100, 1e-9);
  rig.run(10.0);
  const std::vector<Sent> pump = rig.of(can::kPumpStateDesc.id);
  const std::vector<Sent> pose = rig.of(can::kBoomPoseDesc.id);
  ASSERT_EQ(pump.size(), 500U);
  ASSERT_EQ(pose.size(), 500U);
  const bool filled = rig.cfg.pipeline && rig.cfg.pipeline->filled;
  std::uint8_t last_counter = 15;
  for (const Sent& s : pump) {
    const double t = static_cast<double>(s.tick) * kTickS;
    can::PumpState p{};
    std::uint8_t c = 0;
    ASSERT_EQ(can::decode(s.frame, p, &c), can::DecodeStatus::kOk);
    EXPECT_EQ(c, (last_counter + 1) % 16);
    last_counter = c;
    EXPECT_EQ(p.line_filled, filled ? 1 : 0);
    if (t < 2.0) {
      EXPECT_EQ(p.pumping, 0) << t;
      EXPECT_EQ(p.stroke_count, 0) << t;
      EXPECT_EQ(p.delivery_rate_m3_per_h, 0.0) << t;
    } else if (t > 2.0 + 1e-9) {
      EXPECT_EQ(p.pumping, 1) << t;
      // Each stroke begins with its switch: the first at the start.
      const int switches = 1 + static_cast<int>(std::floor((t - 2.0) / period_s + 1e-9));
      EXPECT_EQ(p.stroke_count, switches) << t;
      EXPECT_NEAR(p.delivery_rate_m3_per_h, 100.0, 0.01) << t;
      EXPECT_GE(p.concrete_pressure_Pa, 0.0);
    }
  }
  // The arms to the horizontal: A, A+B, A+B+C (C at the cylinder's hinge angle), + D.
  can::BoomPose b{};
  ASSERT_EQ(can::decode(pose.back().frame, b), can::DecodeStatus::kOk);
  const double hinge_deg = rig.node->truth().hinge_angle_rad * 180 / std::numbers::pi;
  EXPECT_NEAR(hinge_deg, 20.0, 1.0) << "the tower's C held near its 20 deg";
  EXPECT_NEAR(b.inclination_a_deg, 75.0, 0.05);
  EXPECT_NEAR(b.inclination_b_deg, 85.0, 0.05);
  EXPECT_NEAR(b.inclination_c_deg, 85.0 + hinge_deg, 0.1);
  EXPECT_NEAR(b.inclination_d_deg, b.inclination_c_deg, 0.05);
}

TEST(PlantNode, ValidCommandsActivateAndTheTimeoutNeutralisesOnTheExactTick) {
  Rig rig;
  rig.run(0.1);
  const double y0 = rig.node->truth().piston_position_m;
  rig.command(true, 0.3);
  rig.tick();
  EXPECT_TRUE(rig.node->valve().enable);
  EXPECT_EQ(rig.node->valve().state, can::ValveStatus::kValveStateActive);
  EXPECT_EQ(rig.node->valve().activations, 1U);
  rig.run(0.5, true, true, 0.3);
  EXPECT_GT(rig.node->truth().spool, 0.2);
  EXPECT_GT(rig.node->truth().piston_position_m - y0, 0.005) << "u > 0 extends";
  ASSERT_TRUE(rig.last_status());
  EXPECT_EQ(rig.last_status()->valve_state, can::ValveStatus::kValveStateActive);
  EXPECT_NEAR(rig.last_status()->spool_position, rig.node->truth().spool, 1e-3);

  // The last command arrives on this tick; none after.
  rig.command(true, 0.3);
  const double last_s = rig.node->now_s();
  int ticks = 0;
  while (rig.node->valve().enable && ticks < 1000) {
    rig.tick();
    ++ticks;
  }
  const ValveView& v = rig.node->valve();
  EXPECT_DOUBLE_EQ(v.last_valid_cmd_s, last_s);
  // Neutral on the first tick more than 50 ms after the last command: 26 ticks = 52 ms.
  EXPECT_EQ(ticks, 27);  // 26 ticks of silence, and the tick that decides
  EXPECT_NEAR(v.timeout_neutral_s - v.last_valid_cmd_s, 0.052, 1e-9);
  EXPECT_DOUBLE_EQ(v.neutral_since_s, v.timeout_neutral_s);
  EXPECT_EQ(v.neutral_reason, NeutralReason::kTimeout);
  EXPECT_EQ(v.timeout_neutral_count, 1U);
  EXPECT_EQ(v.state, can::ValveStatus::kValveStateNeutral);
  // VALVE_STATUS says so within one of its periods, and the spool springs back.
  rig.run(0.010);
  EXPECT_EQ(rig.last_status()->valve_state, can::ValveStatus::kValveStateNeutral);
  rig.run(0.3);
  EXPECT_LT(std::abs(rig.node->truth().spool), 0.05);
}

// A command acts when it arrives, at the plant's first 0.2 ms sub-step boundary at or after it,
// not at the next 2 ms tick (the loop locked to the frames answers 0.2-0.5 ms after its sample).
TEST(PlantNode, ACommandActsWhenItArrivesOnThePlantsSubSteps) {
  auto rig_at = [](std::uint64_t offset_ns) {
    auto r = std::make_unique<Rig>();
    r->run(0.1, true, true, 0.0);  // enabled, at rest
    r->command_after_tick(true, 0.5, offset_ns);
    r->tick();
    return r;
  };
  EXPECT_EQ(rig_at(0)->node->substep_ns(), 200'000U);
  const auto at_0_5ms = rig_at(500'000), at_0_6ms = rig_at(600'000);
  const auto at_1_2ms = rig_at(1'200'000), at_tick = rig_at(2'000'000);
  // 0.5 and 0.6 ms act at the same boundary, 0.6 ms: the same plant, bit for bit.
  EXPECT_EQ(at_0_5ms->node->truth().spool, at_0_6ms->node->truth().spool);
  EXPECT_EQ(at_0_5ms->node->truth().p_A_Pa, at_0_6ms->node->truth().p_A_Pa);
  // Earlier is further on: the spool has had 1.4 ms, 0.8 ms and nothing of the new command.
  EXPECT_GT(at_0_6ms->node->truth().spool, at_1_2ms->node->truth().spool);
  EXPECT_GT(at_1_2ms->node->truth().spool, at_tick->node->truth().spool);
  EXPECT_GT(at_0_6ms->node->truth().spool, 1e-3);
  // A command at the tick is one the plant sees from that tick on, as before: nothing yet.
  EXPECT_LT(std::abs(at_tick->node->truth().spool), 1e-6);
  // A held command acts on arrival too.
  const auto held = rig_at(600'000);
  held->run(0.02, true, true, 0.5);
  held->command_after_tick(false, 0.0, 200'000);
  EXPECT_FALSE(held->node->inputs().valve_enable);
}

TEST(PlantNode, TheTimeoutIsConfigurable) {
  NodeOptions o;
  o.valve_timeout_ms = 20;
  Rig rig(o);
  rig.run(0.1, true, true, 0.1);
  ASSERT_TRUE(rig.node->valve().enable);
  rig.run(0.1);
  const ValveView& v = rig.node->valve();
  EXPECT_NEAR(v.timeout_neutral_s - v.last_valid_cmd_s, 0.022, 1e-9);
}

TEST(PlantNode, OnlyFramesWithRightLengthCrcAndCounterAreApplied) {
  Rig rig;
  rig.run(0.02, true, true, 0.3);
  const double u = rig.node->valve().command;
  ASSERT_NEAR(u, 0.3, 1e-4);
  const std::uint32_t applied = static_cast<std::uint32_t>(rig.node->rx_stats().applied);

  // Out of sequence (one counter value skipped): rejected, and the monitor re-syncs to it.
  rig.counter = static_cast<std::uint8_t>(rig.counter + 1);
  rig.command(true, -0.5);
  EXPECT_DOUBLE_EQ(rig.node->valve().command, u);
  // Corrupted CRC and wrong length: rejected.
  can::Frame bad = can::encode(Rig::cmd(true, -0.5), rig.counter);
  bad.data[0] = static_cast<std::uint8_t>(~bad.data[0]);
  rig.command_raw(bad);
  can::Frame short_frame = can::encode(Rig::cmd(true, -0.5), rig.counter);
  short_frame.len = 6;
  rig.command_raw(short_frame);
  EXPECT_DOUBLE_EQ(rig.node->valve().command, u);
  const can::RxCounts& c = rig.node->valve_cmd_counts();
  EXPECT_EQ(c.bad_counter, 1U);
  EXPECT_EQ(c.bad_crc, 1U);
  EXPECT_EQ(c.wrong_length, 1U);
  EXPECT_EQ(rig.node->rx_stats().applied, applied);
  // The next frame in sequence after the re-sync is taken.
  rig.command(true, -0.5);
  EXPECT_NEAR(rig.node->valve().command, -0.5, 1e-4);
  EXPECT_EQ(rig.node->rx_stats().applied, applied + 1);

  // Frames of other ids are counted and ignored.
  rig.command_raw(can::encode(can::DaemonHeartbeat{1, 0, 0}, 0));
  EXPECT_EQ(rig.node->rx_stats().other_ids, 1U);
  EXPECT_NEAR(rig.node->valve().command, -0.5, 1e-4);
}

TEST(PlantNode, AStuckCounterTimesOutWhileFramesKeepComing) {
  Rig rig;
  rig.run(0.05, true, true, 0.2);
  ASSERT_TRUE(rig.node->valve().enable);
  const std::uint8_t stuck = rig.counter;
  for (int i = 0; i < 100 && rig.node->valve().enable; ++i) {
    rig.command_raw(can::encode(Rig::cmd(true, 0.2), stuck));
    rig.tick();
  }
  EXPECT_FALSE(rig.node->valve().enable);
  EXPECT_EQ(rig.node->valve().neutral_reason, NeutralReason::kTimeout);
  EXPECT_NEAR(rig.node->valve().timeout_neutral_s - rig.node->valve().last_valid_cmd_s, 0.052,
              0.0021);
}

TEST(PlantNode, EnableZeroIsNeutralWithoutATimeout) {
  Rig rig;
  rig.run(0.2, true, false, 0.5);
  const ValveView& v = rig.node->valve();
  EXPECT_FALSE(v.enable);
  EXPECT_EQ(v.neutral_reason, NeutralReason::kDisabled);
  EXPECT_EQ(v.state, can::ValveStatus::kValveStateNeutral);
  EXPECT_EQ(v.timeout_neutral_count, 0U);
  EXPECT_EQ(rig.node->inputs().valve_command, 0.0);
  EXPECT_EQ(rig.last_status()->valve_state, can::ValveStatus::kValveStateNeutral);
}

TEST(PlantNode, ValveFaultReportsFaultAndDropsTheSpool) {
  Rig rig;
  rig.run(0.2, true, true, 0.4);
  ASSERT_GT(rig.node->truth().spool, 0.3);
  rig.add_fault("valve_fault=9+0.3");
  rig.run(0.3, true, true, 0.4);
  const ValveView& v = rig.node->valve();
  EXPECT_EQ(v.state, can::ValveStatus::kValveStateFault);
  EXPECT_EQ(v.fault_code, 9);
  EXPECT_FALSE(v.enable);
  EXPECT_EQ(v.neutral_reason, NeutralReason::kValveFault);
  EXPECT_LT(std::abs(rig.node->truth().spool), 0.05);
  const auto st = rig.last_status();
  ASSERT_TRUE(st);
  EXPECT_EQ(st->valve_state, can::ValveStatus::kValveStateFault);
  EXPECT_EQ(st->valve_fault_code, 9);
  // The fault ends: valid commands make it active again.
  rig.run(0.05, true, true, 0.4);
  EXPECT_TRUE(rig.node->valve().enable);
  EXPECT_EQ(rig.last_status()->valve_state, can::ValveStatus::kValveStateActive);
  EXPECT_EQ(rig.last_status()->valve_fault_code, 0);
}

TEST(PlantNode, SilentValveSendsNothingAndDoesNotAct) {
  Rig rig;
  rig.run(0.1, true, true, 0.4);
  rig.add_fault("valve_silent+0.2");
  const std::size_t before = rig.of(can::kValveStatusDesc.id).size();
  rig.run(0.2, true, true, 0.4);
  EXPECT_EQ(rig.of(can::kValveStatusDesc.id).size(), before);
  EXPECT_FALSE(rig.node->valve().enable);
  EXPECT_EQ(rig.node->valve().neutral_reason, NeutralReason::kValveSilent);
  EXPECT_EQ(rig.node->inputs().valve_enable, false);
  EXPECT_GT(rig.of(can::kCylStateDesc.id).size(), 140U);  // the sensors are still alive
  rig.run(0.05, true, true, 0.4);
  EXPECT_GT(rig.of(can::kValveStatusDesc.id).size(), before);
  EXPECT_TRUE(rig.node->valve().enable);
}

TEST(PlantNode, DropKeepsTheCounterCountingAsForLostFrames) {
  Rig rig;
  rig.add_fault("drop:cyl_state@0.01+0.01");
  rig.run(0.04);
  const std::vector<Sent> cs = rig.of(can::kCylStateDesc.id);
  ASSERT_EQ(cs.size(), 15U);  // 20 ticks, ticks 5..9 dropped
  for (std::size_t i = 1; i < cs.size(); ++i) {
    std::uint8_t a = 0, b = 0;
    can::CylState m{};
    can::decode(cs[i - 1].frame, m, &a);
    can::decode(cs[i].frame, m, &b);
    EXPECT_EQ((b - a + 16) % 16, static_cast<int>(cs[i].tick - cs[i - 1].tick) % 16);
  }
  EXPECT_EQ(rig.node->tx_counts().suppressed[0], 5U);
  EXPECT_EQ(rig.of(can::kCylPressuresDesc.id).size(), 20U);
}

TEST(PlantNode, JitterDelaysFramesButKeepsTheirOrder) {
  Rig rig;
  rig.add_fault("jitter:valve_status=3");
  rig.run(4.0);
  const std::vector<Sent> st = rig.of(can::kValveStatusDesc.id);
  ASSERT_GT(st.size(), 100U);
  std::map<std::uint64_t, int> gaps;
  for (std::size_t i = 1; i < st.size(); ++i) {
    ++gaps[st[i].tick - st[i - 1].tick];
    std::uint8_t a = 0, b = 0;
    can::ValveStatus v{};
    can::decode(st[i - 1].frame, v, &a);
    can::decode(st[i].frame, v, &b);
    EXPECT_EQ(b, (a + 1) % 16) << "late, not lost: the counter stays in sequence";
  }
  EXPECT_LT(gaps.begin()->first, 5U) << "some frames closer than the 10 ms period";
  EXPECT_GT(gaps.rbegin()->first, 5U) << "some frames further apart";
  // A frame is at most 3 periods late and the next nominal slot follows within one period.
  EXPECT_LE(gaps.rbegin()->first, 20U);
  EXPECT_GT(rig.node->tx_counts().jitter_skipped[2], 0U);
  EXPECT_LT(st.size(), 400U);  // fewer than the 400 nominal slots of 4 s
}

TEST(PlantNode, TipAndShakeCommands) {
  NodeOptions o;
  o.first_mode_hz = 0.8;
  Rig rig(o);
  const double z0 = rig.node->truth().tip_z_m;
  NodeCommand tip;
  tip.type = NodeCommand::Type::kTip;
  tip.force_N = 5000;
  tip.duration_s = 0.5;
  rig.node->apply(tip);
  rig.run(0.25);
  EXPECT_DOUBLE_EQ(rig.node->excitation().tip_force_N, 5000);
  EXPECT_DOUBLE_EQ(rig.node->inputs().tip_force_N, 5000);
  rig.run(0.25);
  EXPECT_GT(rig.node->truth().tip_z_m - z0, 0.002) << "pushed up, the tip goes up";
  rig.run(0.01);
  EXPECT_DOUBLE_EQ(rig.node->excitation().tip_force_N, 0);
  EXPECT_DOUBLE_EQ(rig.node->excitation().manual_tip_N, 0);

  NodeCommand shake;
  shake.type = NodeCommand::Type::kShake;
  shake.force_N = 2000;
  shake.frequency_hz = 0;  // the first mode
  shake.duration_s = 2;
  rig.node->apply(shake);
  const double t0 = rig.node->now_s();
  double peak = 0;
  for (int i = 0; i < 500; ++i) {
    rig.tick();
    const double t = rig.node->last_tick_s();
    EXPECT_NEAR(rig.node->inputs().tip_force_N,
                2000 * std::sin(2 * std::numbers::pi * 0.8 * (t - t0)), 1e-6);
    peak = std::max(peak, std::abs(rig.node->inputs().tip_force_N));
  }
  EXPECT_DOUBLE_EQ(rig.node->excitation().shake_frequency_hz, 0.8);
  EXPECT_NEAR(peak, 2000, 5);
}

TEST(PlantNode, ScenarioExcitationRunsOnTheSimClock) {
  NodeOptions o;
  o.excitations = load_scenario(BOOMDAMP_ASSETS "/scenarios/tip-impulse.toml").excitations;
  Rig rig(o);
  for (int i = 0; i < 750; ++i) {
    rig.tick();
    const double t = rig.node->last_tick_s();
    const bool on = t >= 1.0 && t < 1.3;
    EXPECT_DOUBLE_EQ(rig.node->inputs().tip_force_N, on ? 3000.0 : 0.0) << t;
  }
}

}  // namespace
}  // namespace boomdamp::sim::serve
