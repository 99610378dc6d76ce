// loopback:NAME — fan-out, own-frame suppression, ordering, ring overflow, slot reuse, filters.
#include <gtest/gtest.h>

#include <atomic>
#include <memory>
#include <thread>
#include <vector>

#include "boomdamp/bus/bus.hpp"
#include "test_util.hpp"

namespace boomdamp::bus {
namespace {

using test::make_frame;
using test::receive_within;
using test::same_frame;
using test::seq_frame;
using test::seq_of;

TEST(Loopback, FanOutReachesEveryOtherMemberOnce) {
  auto a = open_bus("loopback:fanout");
  auto b = open_bus("loopback:fanout");
  auto c = open_bus("loopback:fanout");
  const can::Frame f1 = make_frame(0x123, {1, 2, 3});
  ASSERT_EQ(a->send(f1), BusStatus::kOk);

  TimedFrame got{};
  for (Bus* r : {b.get(), c.get()}) {
    ASSERT_EQ(r->receive(got), BusStatus::kOk);
    EXPECT_TRUE(same_frame(got.frame, f1)) << test::describe(got.frame);
    EXPECT_EQ(r->receive(got), BusStatus::kWouldBlock) << "delivered twice";
  }
  EXPECT_EQ(a->receive(got), BusStatus::kWouldBlock) << "the sender saw its own frame";

  const can::Frame f2 = make_frame(0x7FF, {});
  ASSERT_EQ(c->send(f2), BusStatus::kOk);
  for (Bus* r : {a.get(), b.get()}) {
    ASSERT_EQ(r->receive(got), BusStatus::kOk);
    EXPECT_TRUE(same_frame(got.frame, f2));
  }
  EXPECT_EQ(c->receive(got), BusStatus::kWouldBlock);
  EXPECT_EQ(a->stats().tx, 1U);
  EXPECT_EQ(a->stats().rx, 1U);
  EXPECT_EQ(b->stats().rx, 2U);
}

TEST(Loopback, LoneMemberHearsNothing) {
  auto a = open_bus("loopback:alone");
  ASSERT_EQ(a->send(make_frame(0x10, {1})), BusStatus::kOk);
  TimedFrame got{};
  EXPECT_EQ(a->receive(got), BusStatus::kWouldBlock);
}

TEST(Loopback, FramesFromSeveralSendersArriveInSendOrder) {
  auto a = open_bus("loopback:order");
  auto b = open_bus("loopback:order");
  auto c = open_bus("loopback:order");
  for (std::uint32_t i = 0; i < 30; ++i) {
    Bus& sender = (i % 3 == 0) ? *a : *b;  // interleaved, unevenly
    ASSERT_EQ(sender.send(seq_frame(0x100, i)), BusStatus::kOk);
  }
  TimedFrame got{};
  std::uint64_t last_time = 0;
  for (std::uint32_t i = 0; i < 30; ++i) {
    ASSERT_EQ(c->receive(got), BusStatus::kOk) << i;
    EXPECT_EQ(seq_of(got.frame), i);
    EXPECT_GE(got.rx_time_ns, last_time);
    last_time = got.rx_time_ns;
  }
  EXPECT_EQ(c->receive(got), BusStatus::kWouldBlock);
}

TEST(Loopback, FullRingDropsNewFramesAndCountsThem) {
  auto a = open_bus("loopback:full");
  auto b = open_bus("loopback:full");
  constexpr std::uint32_t kExtra = 100;
  for (std::uint32_t i = 0; i < kLoopbackRingCapacity + kExtra; ++i) {
    // A full receiver does not make the sender fail: on CAN the sender cannot know either.
    ASSERT_EQ(a->send(seq_frame(0x200, i)), BusStatus::kOk);
  }
  EXPECT_EQ(a->stats().tx, kLoopbackRingCapacity + kExtra);
  EXPECT_EQ(a->stats().tx_dropped, 0U);
  EXPECT_EQ(b->stats().rx_dropped, kExtra);

  // What is kept is the oldest capacity frames, in order; the newest were dropped.
  TimedFrame got{};
  for (std::uint32_t i = 0; i < kLoopbackRingCapacity; ++i) {
    ASSERT_EQ(b->receive(got), BusStatus::kOk) << i;
    ASSERT_EQ(seq_of(got.frame), i);
  }
  EXPECT_EQ(b->receive(got), BusStatus::kWouldBlock);
  // There is room again.
  ASSERT_EQ(a->send(seq_frame(0x200, 7)), BusStatus::kOk);
  ASSERT_EQ(b->receive(got), BusStatus::kOk);
  EXPECT_EQ(b->stats().rx_dropped, kExtra);
}

TEST(Loopback, SlowReceiverDoesNotCostOthersFrames) {
  auto a = open_bus("loopback:slow");
  auto slow = open_bus("loopback:slow");
  auto fast = open_bus("loopback:slow");
  TimedFrame got{};
  std::uint32_t received = 0;
  for (std::uint32_t i = 0; i < 3 * kLoopbackRingCapacity; ++i) {
    ASSERT_EQ(a->send(seq_frame(0x300, i)), BusStatus::kOk);
    ASSERT_EQ(fast->receive(got), BusStatus::kOk);
    ASSERT_EQ(seq_of(got.frame), received++);
  }
  EXPECT_EQ(fast->stats().rx_dropped, 0U);
  EXPECT_EQ(slow->stats().rx_dropped, 2 * kLoopbackRingCapacity);
}

TEST(Loopback, NamesAreSeparateBuses) {
  auto x = open_bus("loopback:x");
  auto y = open_bus("loopback:y");
  auto x2 = open_bus("loopback:x");
  auto d1 = open_bus("loopback");
  auto d2 = open_bus("loopback");
  ASSERT_EQ(x->send(make_frame(0x1, {1})), BusStatus::kOk);
  ASSERT_EQ(d1->send(make_frame(0x2, {2})), BusStatus::kOk);
  TimedFrame got{};
  EXPECT_EQ(y->receive(got), BusStatus::kWouldBlock);
  ASSERT_EQ(x2->receive(got), BusStatus::kOk);
  EXPECT_EQ(got.frame.id, 0x1U);
  EXPECT_EQ(x2->receive(got), BusStatus::kWouldBlock);
  ASSERT_EQ(d2->receive(got), BusStatus::kOk);
  EXPECT_EQ(got.frame.id, 0x2U);
  EXPECT_EQ(x->name(), "x");
  EXPECT_EQ(d1->name(), "loopback");
}

TEST(Loopback, ReusedSlotStartsEmptyAndWithFreshCounters) {
  auto a = open_bus("loopback:reuse");
  auto b = open_bus("loopback:reuse");
  for (std::uint32_t i = 0; i < kLoopbackRingCapacity + 5; ++i) a->send(seq_frame(0x10, i));
  ASSERT_EQ(b->stats().rx_dropped, 5U);
  b.reset();
  auto b2 = open_bus("loopback:reuse");  // takes b's slot and rings
  TimedFrame got{};
  EXPECT_EQ(b2->receive(got), BusStatus::kWouldBlock) << "saw frames sent before it joined";
  EXPECT_EQ(b2->stats().rx_dropped, 0U);
  ASSERT_EQ(a->send(seq_frame(0x11, 99)), BusStatus::kOk);
  ASSERT_EQ(b2->receive(got), BusStatus::kOk);
  EXPECT_EQ(got.frame.id, 0x11U);
  EXPECT_EQ(seq_of(got.frame), 99U);
}

TEST(Loopback, BusIsFreshAfterLastMemberLeaves) {
  {
    auto a = open_bus("loopback:fresh");
    auto b = open_bus("loopback:fresh");
    a->send(make_frame(0x1, {}));
  }
  auto c = open_bus("loopback:fresh");
  auto d = open_bus("loopback:fresh");
  TimedFrame got{};
  EXPECT_EQ(c->receive(got), BusStatus::kWouldBlock);
  EXPECT_EQ(d->receive(got), BusStatus::kWouldBlock);
}

TEST(Loopback, SeventeenthMemberIsRefused) {
  std::vector<std::unique_ptr<Bus>> members;
  for (std::size_t i = 0; i < kLoopbackMaxMembers; ++i) members.push_back(open_bus("loopback:max"));
  try {
    open_bus("loopback:max");
    FAIL() << "no BusError";
  } catch (const BusError& e) {
    EXPECT_NE(std::string(e.what()).find("bus full"), std::string::npos) << e.what();
  }
  // Every member still reaches all 15 others.
  ASSERT_EQ(members[3]->send(make_frame(0x33, {3})), BusStatus::kOk);
  TimedFrame got{};
  for (std::size_t i = 0; i < members.size(); ++i) {
    EXPECT_EQ(members[i]->receive(got), i == 3 ? BusStatus::kWouldBlock : BusStatus::kOk) << i;
  }
  members.pop_back();
  EXPECT_NO_THROW(open_bus("loopback:max"));
}

TEST(Loopback, BadNamesAreRefused) {
  for (const char* url : {"loopback:", "loopback:has space", "loopback:sixteen_chars_xx",
                          "loopback:a#b", "loopback:a=b"}) {
    EXPECT_THROW(open_bus(url), BusError) << url;
  }
}

TEST(Loopback, FiltersPassOnlyListedIds) {
  auto a = open_bus("loopback:filter");
  auto b = open_bus("loopback:filter");
  const std::uint32_t ids[] = {0x100, 0x1234 | kExtendedIdFlag};
  b->set_filters(ids);
  a->send(make_frame(0x100, {1}));
  a->send(make_frame(0x101, {2}));
  EXPECT_EQ(a->send(make_frame(0x1234, {3})), BusStatus::kError);  // > 11 bits without the flag
  a->send(make_frame(0x1234 | kExtendedIdFlag, {4}));
  a->send(make_frame(0x234, {5}));
  TimedFrame got{};
  ASSERT_EQ(b->receive(got), BusStatus::kOk);
  EXPECT_EQ(got.frame.id, 0x100U);
  ASSERT_EQ(b->receive(got), BusStatus::kOk);
  EXPECT_EQ(got.frame.id, 0x1234U | kExtendedIdFlag);
  EXPECT_EQ(b->receive(got), BusStatus::kWouldBlock);

  b->set_filters({});  // nothing at all
  a->send(make_frame(0x100, {1}));
  EXPECT_EQ(b->receive(got), BusStatus::kWouldBlock);

  std::vector<std::uint32_t> many(kMaxFilterIds + 1, 0x555);
  b->set_filters(many);  // too many to keep: everything passes
  a->send(make_frame(0x101, {1}));
  EXPECT_EQ(b->receive(got), BusStatus::kOk);
}

TEST(Loopback, InvalidFramesAreRefusedAndCounted) {
  auto a = open_bus("loopback:invalid");
  auto b = open_bus("loopback:invalid");
  can::Frame too_long = make_frame(0x100, {});
  too_long.len = 9;
  EXPECT_EQ(a->send(too_long), BusStatus::kError);
  EXPECT_EQ(a->send(make_frame(0x800, {})), BusStatus::kError);  // not an 11-bit id
  EXPECT_EQ(a->send(make_frame(kExtendedIdFlag | 0x2000'0000U, {})), BusStatus::kError);
  EXPECT_EQ(a->send(make_frame(kExtendedIdFlag | kExtendedIdMask, {})), BusStatus::kOk);
  EXPECT_EQ(a->stats().tx_dropped, 3U);
  EXPECT_EQ(a->stats().tx, 1U);
  TimedFrame got{};
  ASSERT_EQ(b->receive(got), BusStatus::kOk);
  EXPECT_EQ(got.frame.id, kExtendedIdFlag | kExtendedIdMask);
  EXPECT_EQ(b->receive(got), BusStatus::kWouldBlock);
}

TEST(Loopback, TimestampIsTheSendTime) {
  auto a = open_bus("loopback:time");
  auto b = open_bus("loopback:time");
  const std::uint64_t before = monotonic_now_ns();
  a->send(make_frame(0x1, {}));
  const std::uint64_t after = monotonic_now_ns();
  TimedFrame got{};
  ASSERT_EQ(b->receive(got), BusStatus::kOk);
  EXPECT_GE(got.rx_time_ns, before);
  EXPECT_LE(got.rx_time_ns, after);
}

TEST(Loopback, WaitReadableTimesOutAndWakes) {
  auto a = open_bus("loopback:wait");
  auto b = open_bus("loopback:wait");
  EXPECT_EQ(a->fd(), -1);
  const std::uint64_t t0 = monotonic_now_ns();
  EXPECT_FALSE(b->wait_readable(30));
  const std::uint64_t waited_ms = (monotonic_now_ns() - t0) / 1'000'000;
  EXPECT_GE(waited_ms, 25U);
  EXPECT_LT(waited_ms, 1000U);
  a->send(make_frame(0x1, {}));
  EXPECT_TRUE(b->wait_readable(0));
}

// One producer thread and one consumer thread on the same ring, as the daemon and the simulator
// use it: nothing is reordered or corrupted, and every frame is either received or counted.
TEST(Loopback, ConcurrentSenderAndReceiverLoseNothingUncounted) {
  auto a = open_bus("loopback:threads");
  auto b = open_bus("loopback:threads");
  constexpr std::uint32_t kFrames = 200'000;
  std::atomic<bool> done{false};
  std::thread producer([&] {
    for (std::uint32_t i = 0; i < kFrames; ++i) a->send(seq_frame(0x42, i));
    done.store(true);
  });
  std::uint64_t received = 0;
  std::int64_t last = -1;
  bool in_order = true;
  TimedFrame got{};
  const std::uint64_t deadline = monotonic_now_ns() + 20'000'000'000ULL;
  while (monotonic_now_ns() < deadline) {
    // `done` read before the receive: if it was set and the ring is empty, nothing can follow.
    const bool producer_done = done.load();
    if (b->receive(got) == BusStatus::kOk) {
      const auto s = static_cast<std::int64_t>(seq_of(got.frame));
      if (s <= last || got.frame.id != 0x42 || got.frame.len != 4) in_order = false;
      last = s;
      ++received;
    } else if (producer_done) {
      break;
    }
  }
  producer.join();
  EXPECT_TRUE(in_order);
  EXPECT_EQ(received + b->stats().rx_dropped, kFrames);
  EXPECT_GT(received, 0U);
}

}  // namespace
}  // namespace boomdamp::bus
