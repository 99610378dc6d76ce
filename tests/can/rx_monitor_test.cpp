// RxMonitor: time is stepped by hand, every boundary checked on both sides.
#include "boomdamp/can/rx_monitor.hpp"

#include <gtest/gtest.h>

#include <cstdint>

namespace boomdamp::can {
namespace {

constexpr std::uint64_t kMs = 1'000'000;    // ns
constexpr std::uint64_t kT0 = 5'000 * kMs;  // arbitrary, non-zero start of the monotonic clock

TEST(RxMonitor, TimeoutComesFromTheTable) {
  EXPECT_EQ(RxMonitor(kCylStateDesc, 0).timeout_ns(), 10 * kMs);
  EXPECT_EQ(RxMonitor(kValveCmdDesc, 0).timeout_ns(), 50 * kMs);
  EXPECT_EQ(RxMonitor(kDaemonHeartbeatDesc, 0).timeout_ns(), 500 * kMs);
}

TEST(RxMonitor, FirstFrameAcceptedWhateverItsCounter) {
  RxMonitor m(kCylStateDesc, kT0);
  EXPECT_EQ(m.on_frame(DecodeStatus::kOk, 9, kT0 + 1), RxEvent::kAccepted);
  EXPECT_EQ(m.on_frame(DecodeStatus::kOk, 10, kT0 + 2), RxEvent::kAccepted);
  EXPECT_EQ(m.counts().accepted, 2U);
  EXPECT_EQ(m.counts().bad_counter, 0U);
}

TEST(RxMonitor, CounterWrapsFrom15To0) {
  RxMonitor m(kCylStateDesc, kT0);
  for (std::uint8_t c : {13, 14, 15, 0, 1, 2}) {
    EXPECT_EQ(m.on_frame(DecodeStatus::kOk, c, kT0), RxEvent::kAccepted) << int{c};
  }
  EXPECT_EQ(m.counts().bad_counter, 0U);
  EXPECT_EQ(m.counts().received, 6U);
}

TEST(RxMonitor, CounterJumpIsOneErrorThenResynchronises) {
  RxMonitor m(kCylStateDesc, kT0);
  EXPECT_EQ(m.on_frame(DecodeStatus::kOk, 3, kT0), RxEvent::kAccepted);
  EXPECT_EQ(m.on_frame(DecodeStatus::kOk, 5, kT0), RxEvent::kCounterError);  // 4 was lost
  EXPECT_EQ(m.on_frame(DecodeStatus::kOk, 6, kT0), RxEvent::kAccepted);
  EXPECT_EQ(m.on_frame(DecodeStatus::kOk, 15, kT0), RxEvent::kCounterError);
  EXPECT_EQ(m.on_frame(DecodeStatus::kOk, 0, kT0), RxEvent::kAccepted);  // resynced across wrap
  EXPECT_EQ(m.counts().bad_counter, 2U);
  EXPECT_EQ(m.counts().accepted, 3U);
  EXPECT_EQ(m.counts().received, 5U);
}

TEST(RxMonitor, RepeatedCounterIsAnError) {
  RxMonitor m(kCylStateDesc, kT0);
  m.on_frame(DecodeStatus::kOk, 7, kT0);
  EXPECT_EQ(m.on_frame(DecodeStatus::kOk, 7, kT0), RxEvent::kCounterError);
  EXPECT_EQ(m.on_frame(DecodeStatus::kOk, 15, kT0), RxEvent::kCounterError);  // 15 = 0 - 1 mod 16
}

TEST(RxMonitor, CorruptFrameDoesNotAdvanceTheCounter) {
  RxMonitor m(kCylStateDesc, kT0);
  m.on_frame(DecodeStatus::kOk, 1, kT0);
  EXPECT_EQ(m.on_frame(DecodeStatus::kBadChecksum, 2, kT0), RxEvent::kBadChecksum);
  // Frame 2 never arrived intact: 3 follows 1, a gap.
  EXPECT_EQ(m.on_frame(DecodeStatus::kOk, 3, kT0), RxEvent::kCounterError);
  EXPECT_EQ(m.on_frame(DecodeStatus::kWrongLength, 4, kT0), RxEvent::kWrongLength);
  EXPECT_EQ(m.counts().bad_crc, 1U);
  EXPECT_EQ(m.counts().wrong_length, 1U);
  EXPECT_EQ(m.counts().bad_counter, 1U);
  EXPECT_EQ(m.counts().received, 4U);
  EXPECT_EQ(m.counts().accepted, 1U);
}

TEST(RxMonitor, WrongIdIsIgnored) {
  RxMonitor m(kCylStateDesc, kT0);
  m.on_frame(DecodeStatus::kOk, 1, kT0);
  EXPECT_EQ(m.on_frame(DecodeStatus::kWrongId, 9, kT0), RxEvent::kWrongId);
  EXPECT_EQ(m.counts().received, 1U);
  EXPECT_EQ(m.on_frame(DecodeStatus::kOk, 2, kT0), RxEvent::kAccepted);  // counter unaffected
}

TEST(RxMonitor, TimeoutBoundary) {
  RxMonitor m(kCylStateDesc, kT0);
  const std::uint64_t t = kT0 + 3 * kMs;
  ASSERT_EQ(m.on_frame(DecodeStatus::kOk, 0, t), RxEvent::kAccepted);
  EXPECT_EQ(m.health(t), RxHealth::kFresh);
  EXPECT_EQ(m.health(t + 10 * kMs), RxHealth::kFresh);  // exactly timeout_ms: still fine
  EXPECT_FALSE(m.poll_timeout(t + 10 * kMs));
  EXPECT_EQ(m.health(t + 10 * kMs + 1), RxHealth::kTimedOut);
  EXPECT_TRUE(m.poll_timeout(t + 10 * kMs + 1));
  EXPECT_FALSE(m.poll_timeout(t + 20 * kMs)) << "one event per episode";
  EXPECT_EQ(m.counts().timeouts, 1U);

  ASSERT_EQ(m.on_frame(DecodeStatus::kOk, 1, t + 30 * kMs), RxEvent::kAccepted);
  EXPECT_EQ(m.health(t + 30 * kMs), RxHealth::kFresh);
  EXPECT_FALSE(m.poll_timeout(t + 40 * kMs));
  EXPECT_TRUE(m.poll_timeout(t + 40 * kMs + 1));  // a new episode
  EXPECT_EQ(m.counts().timeouts, 2U);
}

TEST(RxMonitor, MessageThatNeverArrivesTimesOutAfterArming) {
  RxMonitor m(kValveStatusDesc, kT0);  // 50 ms
  EXPECT_EQ(m.health(kT0), RxHealth::kNeverReceived);
  EXPECT_EQ(m.health(kT0 + 50 * kMs), RxHealth::kNeverReceived);
  EXPECT_FALSE(m.poll_timeout(kT0 + 50 * kMs));
  EXPECT_EQ(m.health(kT0 + 50 * kMs + 1), RxHealth::kTimedOut);
  EXPECT_TRUE(m.poll_timeout(kT0 + 50 * kMs + 1));
}

TEST(RxMonitor, InvalidFramesDoNotKeepTheMessageAlive) {
  RxMonitor m(kCylStateDesc, kT0);
  ASSERT_EQ(m.on_frame(DecodeStatus::kOk, 4, kT0), RxEvent::kAccepted);
  // A sender stuck on counter 4, plus CRC garbage, every 2 ms: the data is stale.
  for (std::uint64_t t = kT0 + 2 * kMs; t <= kT0 + 12 * kMs; t += 2 * kMs) {
    EXPECT_EQ(m.on_frame(DecodeStatus::kOk, 4, t), RxEvent::kCounterError);
    m.on_frame(DecodeStatus::kBadChecksum, 5, t);
  }
  EXPECT_EQ(m.health(kT0 + 10 * kMs + 1), RxHealth::kTimedOut);
}

TEST(RxMonitor, ClockGoingBackwardsIsNotATimeout) {
  RxMonitor m(kCylStateDesc, kT0);
  m.on_frame(DecodeStatus::kOk, 0, kT0);
  EXPECT_EQ(m.health(kT0 - 1000 * kMs), RxHealth::kFresh);
  m.on_frame(DecodeStatus::kOk, 1, kT0 - 5 * kMs);  // does not move the reference back
  EXPECT_EQ(m.health(kT0 + 10 * kMs), RxHealth::kFresh);
  EXPECT_EQ(m.health(kT0 + 10 * kMs + 1), RxHealth::kTimedOut);
}

TEST(RxMonitor, ResetForgetsCounterAndRearms) {
  RxMonitor m(kCylStateDesc, kT0);
  m.on_frame(DecodeStatus::kOk, 0, kT0);
  ASSERT_TRUE(m.poll_timeout(kT0 + 11 * kMs));
  m.reset(kT0 + 100 * kMs);
  EXPECT_EQ(m.health(kT0 + 100 * kMs), RxHealth::kNeverReceived);
  EXPECT_EQ(m.on_frame(DecodeStatus::kOk, 9, kT0 + 101 * kMs), RxEvent::kAccepted);
  EXPECT_EQ(m.counts().timeouts, 1U) << "counts are lifetime statistics";
}

}  // namespace
}  // namespace boomdamp::can
