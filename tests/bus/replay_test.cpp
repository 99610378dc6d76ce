// replay:FILE — content, timing against CLOCK_MONOTONIC (wide margins: the machine is shared and
// noisy), speed scaling, end of log, and the errors of open().
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "boomdamp/bus/bus.hpp"
#include "boomdamp/bus/candump.hpp"
#include "test_util.hpp"

namespace boomdamp::bus {
namespace {

using test::make_frame;
using test::same_frame;
using test::seq_frame;
using test::seq_of;
using test::TempFile;

std::string line(std::uint64_t t_ns, std::string_view iface, const can::Frame& f) {
  std::array<char, kMaxCandumpLineLength> buf{};
  return std::string(buf.data(), format_candump_line(buf, t_ns, iface, f));
}

// n frames, `step_ms` apart, starting at an arbitrary wall-clock time.
std::string evenly_spaced_log(int n, int step_ms) {
  std::string log;
  for (int i = 0; i < n; ++i) {
    log += line(1'700'000'000'000'000'000ULL + std::uint64_t(i) * step_ms * 1'000'000ULL, "vcan0",
                seq_frame(0x100, static_cast<std::uint32_t>(i)));
  }
  return log;
}

struct Played {
  std::vector<TimedFrame> frames;
  std::vector<std::uint64_t> received_at;  // monotonic time at which receive() returned each
  std::uint64_t opened_at = 0;
  BusStatus end = BusStatus::kOk;
};

Played play(const std::string& url, int max_ms = 5000) {
  Played p;
  p.opened_at = monotonic_now_ns();
  auto bus = open_bus(url);
  const std::uint64_t deadline = p.opened_at + std::uint64_t(max_ms) * 1'000'000ULL;
  TimedFrame tf{};
  while (monotonic_now_ns() < deadline) {
    bus->wait_readable(50);
    const BusStatus st = bus->receive(tf);
    if (st == BusStatus::kOk) {
      p.frames.push_back(tf);
      p.received_at.push_back(monotonic_now_ns());
    } else if (st != BusStatus::kWouldBlock) {
      p.end = st;
      break;
    }
  }
  return p;
}

double ms_between(std::uint64_t a, std::uint64_t b) { return static_cast<double>(b - a) / 1e6; }

TEST(Replay, YieldsTheLogsDataFramesInOrder) {
  const std::string log =
      "(1700000000.000000) can3 100#0011\n"
      "(1700000000.001000) can3 12345678#DEADBEEF\n"
      "(1700000000.002000) can3 123#R\n"                      // remote: skipped
      "(1700000000.003000) can3 20000004#0004000000000000\n"  // error frame: skipped
      "\n"
      "# a comment, ignored like canplayer does\n"
      "(1700000000.004000) can3 7FF#\n";
  TempFile f(log);
  auto bus = open_bus("replay:" + f.path() + "?speed=0");
  EXPECT_EQ(bus->name(), "can3");
  EXPECT_EQ(bus->fd(), -1);
  TimedFrame tf{};
  ASSERT_EQ(bus->receive(tf), BusStatus::kOk);
  EXPECT_TRUE(same_frame(tf.frame, make_frame(0x100, {0x00, 0x11})));
  ASSERT_EQ(bus->receive(tf), BusStatus::kOk);
  EXPECT_TRUE(
      same_frame(tf.frame, make_frame(0x12345678 | kExtendedIdFlag, {0xDE, 0xAD, 0xBE, 0xEF})));
  ASSERT_EQ(bus->receive(tf), BusStatus::kOk);
  EXPECT_TRUE(same_frame(tf.frame, make_frame(0x7FF, {})));
  EXPECT_EQ(bus->receive(tf), BusStatus::kDown);
  EXPECT_EQ(bus->receive(tf), BusStatus::kDown) << "the end stays the end";
  EXPECT_TRUE(bus->wait_readable(1000)) << "kDown is news: must not sleep";
  EXPECT_EQ(bus->stats().rx, 3U);
}

TEST(Replay, SendIsAcceptedAndCounted) {
  TempFile f(evenly_spaced_log(1, 1));
  auto bus = open_bus("replay:" + f.path());
  EXPECT_EQ(bus->send(make_frame(0x1, {1})), BusStatus::kOk);
  EXPECT_EQ(bus->send(make_frame(0x2, {})), BusStatus::kOk);
  can::Frame bad = make_frame(0x1, {});
  bad.len = 9;
  EXPECT_EQ(bus->send(bad), BusStatus::kError);
  EXPECT_EQ(bus->stats().tx, 2U);
  EXPECT_EQ(bus->stats().tx_dropped, 1U);
}

TEST(Replay, RealTimeSpeedTakesTheLogsDuration) {
  TempFile f(evenly_spaced_log(21, 10));  // 200 ms
  const Played p = play("replay:" + f.path());
  ASSERT_EQ(p.frames.size(), 21U);
  EXPECT_EQ(p.end, BusStatus::kDown);
  const double total_ms = ms_between(p.opened_at, p.received_at.back());
  EXPECT_GE(total_ms, 150.0);
  EXPECT_LE(total_ms, 600.0);
  for (std::size_t i = 0; i < p.frames.size(); ++i) {
    EXPECT_EQ(seq_of(p.frames[i].frame), i);
    // Never early: a frame is not handed out before its scheduled time.
    EXPECT_GE(p.received_at[i], p.frames[i].rx_time_ns) << i;
    // The schedule itself is exact, whatever the machine's latency.
    if (i > 0) {
      EXPECT_EQ(p.frames[i].rx_time_ns - p.frames[i - 1].rx_time_ns, 10'000'000U) << i;
    }
  }
  EXPECT_LE(ms_between(p.opened_at, p.received_at.front()), 100.0) << "first frame is due at once";
}

TEST(Replay, SpeedScalesTime) {
  TempFile f(evenly_spaced_log(21, 10));                        // 200 ms of log
  const Played fast = play("replay:" + f.path() + "?speed=4");  // 50 ms
  ASSERT_EQ(fast.frames.size(), 21U);
  const double fast_ms = ms_between(fast.opened_at, fast.received_at.back());
  EXPECT_GE(fast_ms, 35.0);
  EXPECT_LE(fast_ms, 150.0 + 100.0);
  EXPECT_EQ(fast.frames[1].rx_time_ns - fast.frames[0].rx_time_ns, 2'500'000U);

  TempFile g(evenly_spaced_log(11, 10));                          // 100 ms of log
  const Played slow = play("replay:" + g.path() + "?speed=0.5");  // 200 ms
  ASSERT_EQ(slow.frames.size(), 11U);
  const double slow_ms = ms_between(slow.opened_at, slow.received_at.back());
  EXPECT_GE(slow_ms, 150.0);
  EXPECT_LE(slow_ms, 600.0);
}

TEST(Replay, SpeedZeroIsAsFastAsPossible) {
  TempFile f(evenly_spaced_log(101, 1000));  // 100 s of log
  const std::uint64_t t0 = monotonic_now_ns();
  auto bus = open_bus("replay:" + f.path() + "?speed=0");
  TimedFrame tf{};
  int n = 0;
  while (bus->receive(tf) == BusStatus::kOk) ++n;  // no waiting at all
  EXPECT_EQ(n, 101);
  EXPECT_LT(ms_between(t0, monotonic_now_ns()), 2000.0);
  EXPECT_EQ(bus->receive(tf), BusStatus::kDown);
}

TEST(Replay, NothingBeforeItsTimeAndWaitReadableTimesOut) {
  const std::string log = line(5'000'000'000ULL, "vcan0", make_frame(0x1, {})) +
                          line(5'400'000'000ULL, "vcan0", make_frame(0x2, {}));  // +400 ms
  TempFile f(log);
  auto bus = open_bus("replay:" + f.path());
  TimedFrame tf{};
  ASSERT_EQ(bus->receive(tf), BusStatus::kOk);
  EXPECT_EQ(bus->receive(tf), BusStatus::kWouldBlock);
  const std::uint64_t t0 = monotonic_now_ns();
  EXPECT_FALSE(bus->wait_readable(30));
  const double waited = ms_between(t0, monotonic_now_ns());
  EXPECT_GE(waited, 25.0);
  EXPECT_LT(waited, 300.0);
  EXPECT_EQ(bus->receive(tf), BusStatus::kWouldBlock);
  EXPECT_TRUE(bus->wait_readable(2000));
  ASSERT_EQ(bus->receive(tf), BusStatus::kOk);
  EXPECT_EQ(tf.frame.id, 0x2U);
}

TEST(Replay, BackwardsTimestampsDoNotRunTheScheduleBackwards) {
  const std::string log = line(10'000'000'000ULL, "vcan0", make_frame(0x1, {})) +
                          line(10'020'000'000ULL, "vcan0", make_frame(0x2, {})) +
                          line(9'000'000'000ULL, "vcan0", make_frame(0x3, {}));  // a merge glitch
  TempFile f(log);
  const Played p = play("replay:" + f.path());
  ASSERT_EQ(p.frames.size(), 3U);
  EXPECT_EQ(p.frames[2].rx_time_ns, p.frames[1].rx_time_ns);
}

TEST(Replay, FiltersApply) {
  TempFile f("(1.000000) vcan0 100#01\n(1.000000) vcan0 200#02\n(1.000000) vcan0 100#03\n");
  auto bus = open_bus("replay:" + f.path() + "?speed=0");
  const std::uint32_t ids[] = {0x100};
  bus->set_filters(ids);
  TimedFrame tf{};
  ASSERT_EQ(bus->receive(tf), BusStatus::kOk);
  EXPECT_EQ(tf.frame.data[0], 1);
  ASSERT_EQ(bus->receive(tf), BusStatus::kOk);
  EXPECT_EQ(tf.frame.data[0], 3);
  EXPECT_EQ(bus->receive(tf), BusStatus::kDown);
}

TEST(Replay, EmptyLogEndsAtOnce) {
  TempFile f("");
  auto bus = open_bus("replay:" + f.path());
  TimedFrame tf{};
  EXPECT_EQ(bus->receive(tf), BusStatus::kDown);
  EXPECT_EQ(bus->name(), "replay");
}

std::string open_error(const std::string& url) {
  try {
    open_bus(url);
  } catch (const BusError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(Replay, OpenErrorsAreClear) {
  EXPECT_NE(open_error("replay:/nonexistent/boomdamp.log").find("No such file"), std::string::npos)
      << open_error("replay:/nonexistent/boomdamp.log");
  EXPECT_NE(open_error("replay:").find("expected replay:FILE"), std::string::npos);

  TempFile bad("(1.000000) vcan0 100#00\n(1.000000) vcan0 100#0\n");
  const std::string e = open_error("replay:" + bad.path());
  EXPECT_NE(e.find("line 2"), std::string::npos) << e;
  EXPECT_NE(e.find("100#0'"), std::string::npos) << e;
  EXPECT_EQ(e.find('\n'), std::string::npos) << e;

  TempFile good(evenly_spaced_log(2, 1));
  for (const char* speed : {"-1", "abc", "", "inf", "nan", "1e-9", "2x"}) {
    const std::string msg = open_error("replay:" + good.path() + "?speed=" + speed);
    EXPECT_NE(msg.find("bad speed"), std::string::npos) << speed << ": " << msg;
  }
  EXPECT_NE(open_error("replay:" + good.path() + "?rate=2").find("unknown option"),
            std::string::npos);
}

}  // namespace
}  // namespace boomdamp::bus
