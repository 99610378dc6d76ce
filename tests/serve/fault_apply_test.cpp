// FaultInjector on encoded frames: each kind does exactly what a receiver would see from a broken
// sender, decoded with the real codec and supervised by the real RxMonitor.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "boomdamp/can/codec.hpp"
#include "boomdamp/can/rx_monitor.hpp"
#include "serve/fault_injection.hpp"

namespace boomdamp::sim::serve {
namespace {

Fault spec(const std::string& s) {
  const ParsedFault p = parse_fault_spec(s);
  EXPECT_TRUE(p.ok()) << p.error;
  return p.fault;
}

can::Frame cyl_state(double pos_m, double force_N, std::uint8_t counter) {
  return can::encode(can::CylState{pos_m, force_N}, counter);
}

can::Frame cyl_pressures(double a_Pa, std::uint8_t counter) {
  return can::encode(can::CylPressures{2e7, a_Pa, 3e6}, counter);
}

bool same(const can::Frame& a, const can::Frame& b) {
  return a.id == b.id && a.len == b.len && a.data == b.data;
}

TEST(FaultApply, NoFaultLeavesTheFrameAlone) {
  FaultInjector inj(1);
  can::Frame f = cyl_state(0.75, 1234, 3);
  const can::Frame before = f;
  EXPECT_EQ(inj.apply(TxMessage::kCylState, f, 0.0), TxVerdict::kSend);
  EXPECT_TRUE(same(f, before));
}

TEST(FaultApply, DropOnlyInItsWindowAndOnlyItsMessage) {
  FaultInjector inj(1);
  ASSERT_TRUE(inj.add(spec("drop:cyl_state@5+2"), 0.0));
  can::Frame f = cyl_state(0.75, 0, 0);
  EXPECT_EQ(inj.apply(TxMessage::kCylState, f, 4.99), TxVerdict::kSend);
  EXPECT_EQ(inj.apply(TxMessage::kCylState, f, 5.0), TxVerdict::kSuppress);
  EXPECT_EQ(inj.apply(TxMessage::kCylState, f, 6.99), TxVerdict::kSuppress);
  EXPECT_EQ(inj.apply(TxMessage::kCylState, f, 7.0), TxVerdict::kSend);
  can::Frame p = cyl_pressures(1e7, 0);
  EXPECT_EQ(inj.apply(TxMessage::kCylPressures, p, 6.0), TxVerdict::kSend);
  EXPECT_EQ(inj.stats().suppressed, 2U);
}

TEST(FaultApply, BusSilenceSuppressesEverything) {
  FaultInjector inj(1);
  ASSERT_TRUE(inj.add(spec("bus_silence@1+1"), 0.0));
  EXPECT_TRUE(inj.bus_silent(1.5));
  EXPECT_FALSE(inj.bus_silent(2.0));
  can::Frame a = cyl_state(0.7, 0, 0), b = cyl_pressures(1e7, 0);
  can::Frame c = can::encode(can::ValveStatus{1, 0.2, 0}, 0);
  EXPECT_EQ(inj.apply(TxMessage::kCylState, a, 1.5), TxVerdict::kSuppress);
  EXPECT_EQ(inj.apply(TxMessage::kCylPressures, b, 1.5), TxVerdict::kSuppress);
  EXPECT_EQ(inj.apply(TxMessage::kValveStatus, c, 1.5), TxVerdict::kSuppress);
  EXPECT_EQ(inj.apply(TxMessage::kValveStatus, c, 2.5), TxVerdict::kSend);
}

TEST(FaultApply, FreezeHoldsTheValueWithLiveCounterAndCrc) {
  FaultInjector inj(1);
  ASSERT_TRUE(inj.add(spec("freeze:force@1"), 0.0));
  can::RxMonitor mon(can::kCylStateDesc, 0);
  for (int i = 0; i < 20; ++i) {
    const double t = (90 + i) / 100.0;
    can::Frame f = cyl_state(0.5 + 0.001 * i, 1000.0 + 100 * i, static_cast<std::uint8_t>(i));
    ASSERT_EQ(inj.apply(TxMessage::kCylState, f, t), TxVerdict::kSend);
    can::CylState out{};
    std::uint8_t ctr = 0;
    ASSERT_EQ(can::decode(f, out, &ctr), can::DecodeStatus::kOk);
    EXPECT_EQ(mon.on_frame(can::DecodeStatus::kOk, ctr, 0), can::RxEvent::kAccepted);
    // Before t = 1 live; from the frame at t = 1 (i = 10) on, the force it carried then.
    EXPECT_DOUBLE_EQ(out.rod_force_N, i < 10 ? 1000.0 + 100 * i : 2000.0) << i;
    EXPECT_NEAR(out.piston_position_m, 0.5 + 0.001 * i, 1e-5);  // the other signal stays live
  }
}

TEST(FaultApply, NanIsSentAsZeroAndReported) {
  FaultInjector inj(1);
  ASSERT_TRUE(inj.add(spec("nan:pressure_a"), 0.0));
  can::Frame f = cyl_pressures(1.2e7, 4);
  ASSERT_EQ(inj.apply(TxMessage::kCylPressures, f, 0.0), TxVerdict::kSend);
  can::CylPressures out{};
  ASSERT_EQ(can::decode(f, out), can::DecodeStatus::kOk);
  EXPECT_EQ(out.pressure_a_Pa, 0.0);
  EXPECT_EQ(out.pressure_b_Pa, 3e6);
  EXPECT_EQ(inj.stats().not_finite, 1U);
}

TEST(FaultApply, RawBypassesScalingAndSaturation) {
  FaultInjector inj(1);
  ASSERT_TRUE(inj.add(spec("raw:pressure_a=0xFFFF"), 0.0));
  can::Frame f = cyl_pressures(1e7, 0);
  ASSERT_EQ(inj.apply(TxMessage::kCylPressures, f, 0.0), TxVerdict::kSend);
  can::CylPressures out{};
  ASSERT_EQ(can::decode(f, out), can::DecodeStatus::kOk);
  EXPECT_DOUBLE_EQ(out.pressure_a_Pa, 65535e3);  // above the DBC's 60 MPa
  EXPECT_GT(out.pressure_a_Pa, can::kCylPressuresSignals[3].max);
}

TEST(FaultApply, ValueSaturatesRangeArrivesExactly) {
  FaultInjector inj(1);
  ASSERT_TRUE(inj.add(spec("value:force=9e9"), 0.0));
  ASSERT_TRUE(inj.add(spec("range:position=2.5"), 0.0));
  can::Frame f = cyl_state(0.75, 1000, 0);
  ASSERT_EQ(inj.apply(TxMessage::kCylState, f, 0.0), TxVerdict::kSend);
  can::CylState out{};
  ASSERT_EQ(can::decode(f, out), can::DecodeStatus::kOk);
  EXPECT_DOUBLE_EQ(out.rod_force_N, 524287.0);  // the 20-bit signed maximum
  EXPECT_NEAR(out.piston_position_m, 2.5, 1e-9);
  EXPECT_EQ(inj.stats().saturated, 1U);
}

TEST(FaultApply, TheLastFaultOnASignalWins) {
  FaultInjector inj(1);
  ASSERT_TRUE(inj.add(spec("value:force=1000"), 0.0));
  ASSERT_TRUE(inj.add(spec("value:force=2000"), 0.0));
  can::Frame f = cyl_state(0.75, 0, 0);
  inj.apply(TxMessage::kCylState, f, 0.0);
  can::CylState out{};
  ASSERT_EQ(can::decode(f, out), can::DecodeStatus::kOk);
  EXPECT_DOUBLE_EQ(out.rod_force_N, 2000);
}

TEST(FaultApply, NoiseHasTheAskedSigma) {
  FaultInjector inj(7);
  ASSERT_TRUE(inj.add(spec("noise:force=50000@2+1"), 0.0));
  double sum = 0, sum_sq = 0;
  const int n = 4000;
  for (int i = 0; i < n; ++i) {
    can::Frame f = cyl_state(0.75, 100000, static_cast<std::uint8_t>(i));
    inj.apply(TxMessage::kCylState, f, 2.5);
    can::CylState out{};
    ASSERT_EQ(can::decode(f, out), can::DecodeStatus::kOk);
    sum += out.rod_force_N;
    sum_sq += out.rod_force_N * out.rod_force_N;
  }
  const double mean = sum / n, sigma = std::sqrt(sum_sq / n - mean * mean);
  EXPECT_NEAR(mean, 100000, 3000);
  EXPECT_NEAR(sigma, 50000, 3000);
  // Outside its window: untouched.
  can::Frame f = cyl_state(0.75, 100000, 0);
  inj.apply(TxMessage::kCylState, f, 3.0);
  can::CylState out{};
  ASSERT_EQ(can::decode(f, out), can::DecodeStatus::kOk);
  EXPECT_DOUBLE_EQ(out.rod_force_N, 100000);
}

TEST(FaultApply, BadCounterBreaksEverySequenceButNotTheCrc) {
  FaultInjector inj(1);
  ASSERT_TRUE(inj.add(spec("bad_counter:cyl_state"), 0.0));
  can::RxMonitor mon(can::kCylStateDesc, 0);
  const int n = 40;
  for (int i = 0; i < n; ++i) {
    can::Frame f = cyl_state(0.75, 0, static_cast<std::uint8_t>(i));
    inj.apply(TxMessage::kCylState, f, 0.0);
    can::CylState out{};
    std::uint8_t ctr = 0;
    const can::DecodeStatus st = can::decode(f, out, &ctr);
    ASSERT_EQ(st, can::DecodeStatus::kOk);
    mon.on_frame(st, ctr, 0);
  }
  // The first frame is accepted whatever its counter (RxMonitor), every other one is out of order.
  EXPECT_EQ(mon.counts().accepted, 1U);
  EXPECT_EQ(mon.counts().bad_counter, static_cast<std::uint32_t>(n - 1));
}

TEST(FaultApply, BadChecksumAndWrongLength) {
  FaultInjector inj(1);
  ASSERT_TRUE(inj.add(spec("bad_checksum:cyl_pressures"), 0.0));
  ASSERT_TRUE(inj.add(spec("wrong_length:cyl_state"), 0.0));
  ASSERT_TRUE(inj.add(spec("wrong_length:valve_status=3"), 0.0));
  can::Frame p = cyl_pressures(1e7, 0);
  inj.apply(TxMessage::kCylPressures, p, 0.0);
  can::CylPressures po{};
  EXPECT_EQ(can::decode(p, po), can::DecodeStatus::kBadChecksum);
  EXPECT_EQ(p.len, 8);
  can::Frame s = cyl_state(0.75, 0, 0);
  inj.apply(TxMessage::kCylState, s, 0.0);
  EXPECT_EQ(s.len, 7);
  can::CylState so{};
  EXPECT_EQ(can::decode(s, so), can::DecodeStatus::kWrongLength);
  can::Frame v = can::encode(can::ValveStatus{1, 0.1, 0}, 0);
  inj.apply(TxMessage::kValveStatus, v, 0.0);
  EXPECT_EQ(v.len, 3);
}

TEST(FaultApply, SignalFaultOnValveStatus) {
  FaultInjector inj(1);
  ASSERT_TRUE(inj.add(spec("raw:valve_state=9"), 0.0));
  can::Frame v = can::encode(can::ValveStatus{1, 0.1, 0}, 0);
  inj.apply(TxMessage::kValveStatus, v, 0.0);
  can::ValveStatus out{};
  ASSERT_EQ(can::decode(v, out), can::DecodeStatus::kOk);
  EXPECT_EQ(out.valve_state, 9);
  EXPECT_NEAR(out.spool_position, 0.1, 1e-4);
}

TEST(FaultApply, ValveAndJitterQueries) {
  FaultInjector inj(1);
  ASSERT_TRUE(inj.add(spec("valve_fault=7@6+1"), 0.0));
  ASSERT_TRUE(inj.add(spec("valve_silent@8"), 0.0));
  ASSERT_TRUE(inj.add(spec("jitter:cyl_state=1.5@2+1"), 0.0));
  ASSERT_TRUE(inj.add(spec("jitter:cyl_state=3@2.5+1"), 0.0));
  EXPECT_EQ(inj.valve_fault_code(5.9), 0);
  EXPECT_EQ(inj.valve_fault_code(6.5), 7);
  EXPECT_EQ(inj.valve_fault_code(7.0), 0);
  EXPECT_FALSE(inj.valve_silent(7.9));
  EXPECT_TRUE(inj.valve_silent(100));
  EXPECT_EQ(inj.jitter_periods(TxMessage::kCylState, 1.9), 0);
  EXPECT_EQ(inj.jitter_periods(TxMessage::kCylState, 2.2), 1.5);
  EXPECT_EQ(inj.jitter_periods(TxMessage::kCylState, 2.7), 3);  // the larger of the two
  EXPECT_EQ(inj.jitter_periods(TxMessage::kCylPressures, 2.7), 0);
}

TEST(FaultApply, StartNowExpireClearAndCapacity) {
  FaultInjector inj(1);
  Fault f = spec("drop:cyl_state+1");  // start_now
  ASSERT_TRUE(inj.add(f, 3.0));
  EXPECT_FALSE(inj.faults()[0].start_now);
  EXPECT_EQ(to_spec(inj.faults()[0]), "drop:cyl_state@3+1") << "the resolved window";
  can::Frame s = cyl_state(0.75, 0, 0);
  EXPECT_EQ(inj.apply(TxMessage::kCylState, s, 2.9), TxVerdict::kSend);
  EXPECT_EQ(inj.apply(TxMessage::kCylState, s, 3.0), TxVerdict::kSuppress);
  inj.expire(3.5);
  EXPECT_EQ(inj.faults().size(), 1U);
  inj.expire(4.0);
  EXPECT_EQ(inj.faults().size(), 0U);

  // Expiring keeps the order of the rest (the last on a signal must still win).
  ASSERT_TRUE(inj.add(spec("value:force=1@0+1"), 0.0));
  ASSERT_TRUE(inj.add(spec("value:force=2"), 0.0));
  ASSERT_TRUE(inj.add(spec("value:force=3"), 0.0));
  inj.expire(1.5);
  ASSERT_EQ(inj.faults().size(), 2U);
  EXPECT_EQ(inj.faults()[0].value, 2);
  EXPECT_EQ(inj.faults()[1].value, 3);

  inj.clear();
  EXPECT_EQ(inj.faults().size(), 0U);
  for (std::size_t i = 0; i < FaultInjector::kMaxFaults; ++i) {
    ASSERT_TRUE(inj.add(spec("bad_checksum:cyl_state"), 0.0));
  }
  EXPECT_FALSE(inj.add(spec("bad_checksum:cyl_state"), 0.0));
  EXPECT_EQ(inj.faults().size(), FaultInjector::kMaxFaults);
}

}  // namespace
}  // namespace boomdamp::sim::serve
