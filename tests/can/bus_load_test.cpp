#include "boomdamp/can/bus_load.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace boomdamp::can {
namespace {

TEST(WorstCaseFrameBits, StandardIdClassicFrames) {
  // Davis et al. 2007: 135 bits for 8 data bytes, 55 for none (47 unstuffed + 8 stuff bits).
  static_assert(worst_case_frame_bits(8) == 135);
  static_assert(worst_case_frame_bits(0) == 55);
  // 34 + 8 = 42 stuffable -> floor(41/4) = 10 stuff bits; + 13 fixed.
  EXPECT_EQ(worst_case_frame_bits(1), 42U + 10U + 13U);
}

// DBC at its own periods: three 8-byte frames every 2 ms, one every 10 ms, one every 100 ms, and
// the pump's and the inclinometers' every 20 ms (issue 18).
constexpr double kDbcBitsPerS = (3 * 500.0 + 100.0 + 10.0 + 2 * 50.0) * 135.0;  // 230850 bit/s

TEST(BusLoad, DbcPeriods) {
  for (const std::uint32_t bitrate : {1'000'000U, 500'000U, 250'000U}) {
    const BusLoad load = bus_load({.bitrate_bps = bitrate});
    EXPECT_DOUBLE_EQ(load.bits_per_s, kDbcBitsPerS);
    EXPECT_DOUBLE_EQ(load.fraction, kDbcBitsPerS / bitrate);
  }
  EXPECT_NEAR(bus_load({.bitrate_bps = 500'000}).fraction, 0.4617, 1e-4);
  // Issue 18's budget: at most 30 % of a 1 Mbit/s bus.
  EXPECT_LE(bus_load({.bitrate_bps = 1'000'000}).fraction, 0.30);
}

TEST(BusLoad, LoopRateRescalesOnlyTheLoopMessages) {
  EXPECT_DOUBLE_EQ(bus_load({.bitrate_bps = 500'000, .loop_rate_hz = 500.0}).bits_per_s,
                   kDbcBitsPerS);
  // 1 kHz: 3 x 1000 loop frames, heartbeat, valve status, pump and pose unchanged.
  EXPECT_DOUBLE_EQ(bus_load({.bitrate_bps = 1'000'000, .loop_rate_hz = 1000.0}).fraction,
                   (3 * 1000.0 + 210.0) * 135.0 / 1e6);
  EXPECT_DOUBLE_EQ(bus_load({.bitrate_bps = 250'000, .loop_rate_hz = 100.0}).bits_per_s,
                   (3 * 100.0 + 210.0) * 135.0);
}

TEST(BusLoad, SubsetOfMessages) {
  const std::array<const MessageDesc*, 1> only{&kDaemonHeartbeatDesc};
  EXPECT_DOUBLE_EQ(bus_load({.bitrate_bps = 125'000, .messages = only}).bits_per_s, 1350.0);
}

TEST(BusLoad, ImpossibleInputLooksOverloaded) {
  EXPECT_TRUE(std::isinf(bus_load({.bitrate_bps = 0}).fraction));
  EXPECT_TRUE(std::isinf(bus_load({.bitrate_bps = 500'000, .loop_rate_hz = -1.0}).fraction));
  EXPECT_TRUE(std::isinf(
      bus_load({.bitrate_bps = 500'000, .loop_rate_hz = std::numeric_limits<double>::quiet_NaN()})
          .fraction));
}

}  // namespace
}  // namespace boomdamp::can
