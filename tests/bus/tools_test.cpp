// boomdamp-candump and boomdamp-canplayer as separate processes on a shared udp: bus, plus their
// usage and error handling. Every child is waited for with a deadline and killed past it.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <optional>
#include <string>
#include <vector>

#include "boomdamp/bus/bus.hpp"
#include "boomdamp/bus/candump.hpp"
#include "test_util.hpp"

extern char** environ;

namespace boomdamp::bus {
namespace {

using test::make_frame;
using test::receive_within;
using test::same_frame;
using test::seq_frame;
using test::seq_of;
using test::TempFile;

const std::string kCandump = BOOMDAMP_CANDUMP_TOOL;
const std::string kCanplayer = BOOMDAMP_CANPLAYER_TOOL;

// A child with stdout and stderr in temp files.
class Child {
 public:
  explicit Child(std::vector<std::string> args) {
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 1, out_.path().c_str(), O_WRONLY | O_TRUNC, 0);
    posix_spawn_file_actions_addopen(&actions, 2, err_.path().c_str(), O_WRONLY | O_TRUNC, 0);
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    if (posix_spawn(&pid_, argv[0], &actions, nullptr, argv.data(), environ) != 0) pid_ = -1;
    posix_spawn_file_actions_destroy(&actions);
  }
  ~Child() {
    if (pid_ > 0 && !exit_code_) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
  }
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;

  bool started() const { return pid_ > 0; }
  pid_t pid() const { return pid_; }
  // Exit code, or nullopt if still running (no wait).
  std::optional<int> poll() {
    if (exit_code_ || pid_ <= 0) return exit_code_;
    int status = 0;
    if (waitpid(pid_, &status, WNOHANG) == pid_) {
      exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    }
    return exit_code_;
  }
  // Waits up to timeout_ms, then kills: a hung tool fails the test instead of hanging it.
  std::optional<int> wait(int timeout_ms) {
    for (int i = 0; i < timeout_ms / 5 && !poll(); ++i) usleep(5000);
    return poll();
  }
  std::string out() const { return out_.read(); }
  std::string err() const { return err_.read(); }

 private:
  TempFile out_, err_;
  pid_t pid_ = -1;
  std::optional<int> exit_code_;
};

TEST(CandumpTool, RecordsFramesSentByAnotherProcess) {
  const std::string url = test::unique_multicast_url();
  TempFile log;
  auto bus = open_bus(url);
  Child rec({kCandump, url, "--count", "20", "--out", log.path(), "--duration", "10"});
  ASSERT_TRUE(rec.started());
  // The recorder joins when it is ready: send until it has its 20 frames and exits.
  std::uint32_t seq = 0;
  const std::uint64_t deadline = monotonic_now_ns() + 10'000'000'000ULL;
  while (!rec.poll() && monotonic_now_ns() < deadline) {
    bus->send(seq_frame(0x123, seq++));
    usleep(5000);
  }
  ASSERT_EQ(rec.wait(2000), 0) << rec.err();
  const auto lines = test::split_lines(log.read());
  ASSERT_EQ(lines.size(), 20U) << log.read();
  std::uint32_t expected_seq = 0;
  std::uint64_t last_time = 0;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const auto l = parse_candump_line(lines[i]);
    ASSERT_TRUE(l) << lines[i];
    EXPECT_EQ(l->iface, bus->name());
    EXPECT_EQ(l->frame.id, 0x123U);
    EXPECT_EQ(l->frame.len, 4);
    if (i == 0) expected_seq = seq_of(l->frame);
    EXPECT_EQ(seq_of(l->frame), expected_seq++) << "lost or reordered: " << lines[i];
    EXPECT_GE(l->time_ns, last_time);
    last_time = l->time_ns;
  }
}

TEST(CanplayerTool, PlaysALogOntoAUdpBusInItsRhythm) {
  std::string text;
  std::array<char, kMaxCandumpLineLength> buf{};
  for (std::uint32_t i = 0; i < 30; ++i) {
    const can::Frame f = i % 3 == 0 ? seq_frame(0x1ABCDE | kExtendedIdFlag, i) : seq_frame(0x42, i);
    text.append(buf.data(),
                format_candump_line(buf, 1'000'000'000ULL + i * 5'000'000ULL, "can0", f));
  }
  TempFile log(text);
  const std::string url = test::unique_multicast_url();
  auto bus = open_bus(url);
  Child player({kCanplayer, log.path(), "--bus", url});
  ASSERT_TRUE(player.started());
  std::vector<TimedFrame> got;
  TimedFrame tf{};
  while (got.size() < 30 && receive_within(*bus, tf, 3000) == BusStatus::kOk) got.push_back(tf);
  ASSERT_EQ(player.wait(3000), 0) << player.err();
  ASSERT_EQ(got.size(), 30U);
  for (std::uint32_t i = 0; i < 30; ++i) {
    EXPECT_EQ(seq_of(got[i].frame), i);
    EXPECT_EQ(got[i].frame.id, i % 3 == 0 ? (0x1ABCDEU | kExtendedIdFlag) : 0x42U);
  }
  // 145 ms of log: the gaps were kept (generous bounds for a loaded machine).
  const double span_ms = static_cast<double>(got.back().rx_time_ns - got.front().rx_time_ns) / 1e6;
  EXPECT_GE(span_ms, 100.0);
  EXPECT_LE(span_ms, 1000.0);
}

TEST(CandumpTool, CopiesAReplayAndStopsAtItsEnd) {
  const std::string in =
      "(1700000000.000000) vcan0 100#0011\n"
      "(1700000000.010000) vcan0 12345678#DEADBEEF\n"
      "(1700000000.020000) vcan0 7FF#\n";
  TempFile log(in);
  Child rec({kCandump, "replay:" + log.path()});
  ASSERT_EQ(rec.wait(5000), 0) << rec.err();
  const auto out = test::split_lines(rec.out());
  const auto expected = test::split_lines(in);
  ASSERT_EQ(out.size(), expected.size()) << rec.out();
  for (std::size_t i = 0; i < out.size(); ++i) {
    const auto a = parse_candump_line(out[i]);
    const auto b = parse_candump_line(expected[i]);
    ASSERT_TRUE(a && b) << out[i];
    EXPECT_TRUE(same_frame(a->frame, b->frame)) << out[i];
    EXPECT_EQ(a->iface, "vcan0");
  }
}

TEST(CandumpTool, DurationAndSignalsStopIt) {
  const std::uint64_t t0 = monotonic_now_ns();
  Child timed({kCandump, "loopback:quiet", "--duration", "0.3"});
  ASSERT_EQ(timed.wait(5000), 0) << timed.err();
  const double took_ms = static_cast<double>(monotonic_now_ns() - t0) / 1e6;
  EXPECT_GE(took_ms, 250.0);
  EXPECT_LE(took_ms, 3000.0);
  EXPECT_EQ(timed.out(), "");

  Child endless({kCandump, "loopback:quiet"});
  usleep(200'000);
  ASSERT_FALSE(endless.poll()) << "exited by itself: " << endless.err();
  kill(endless.pid(), SIGTERM);
  EXPECT_EQ(endless.wait(3000), 0);
}

TEST(CandumpTool, UsageAndErrors) {
  Child help({kCandump, "--help"});
  EXPECT_EQ(help.wait(3000), 0);
  EXPECT_NE(help.out().find("Usage: boomdamp-candump URL"), std::string::npos);

  Child none({kCandump});
  EXPECT_EQ(none.wait(3000), 2);
  Child bad_count({kCandump, "loopback", "--count", "x"});
  EXPECT_EQ(bad_count.wait(3000), 2);
  Child bad_duration({kCandump, "loopback", "--duration", "-1"});
  EXPECT_EQ(bad_duration.wait(3000), 2);

  Child bad_url({kCandump, "udp:10.1.2.3:42000"});
  EXPECT_EQ(bad_url.wait(3000), 1);
  EXPECT_EQ(bad_url.err().rfind("boomdamp-candump: udp:10.1.2.3:42000: address", 0), 0U)
      << bad_url.err();

  Child bad_out({kCandump, "loopback", "--out", "/nonexistent/dir/x.log"});
  EXPECT_EQ(bad_out.wait(3000), 1);
  EXPECT_NE(bad_out.err().find("No such file or directory"), std::string::npos) << bad_out.err();
}

TEST(CanplayerTool, UsageAndErrors) {
  Child help({kCanplayer, "--help"});
  EXPECT_EQ(help.wait(3000), 0);
  EXPECT_NE(help.out().find("Usage: boomdamp-canplayer FILE --bus URL"), std::string::npos);

  Child no_bus({kCanplayer, "/tmp/x.log"});
  EXPECT_EQ(no_bus.wait(3000), 2);
  Child bad_speed({kCanplayer, "/tmp/x.log", "--bus", "loopback", "--speed", "fast"});
  EXPECT_EQ(bad_speed.wait(3000), 2);

  Child missing({kCanplayer, "/nonexistent/x.log", "--bus", "loopback"});
  EXPECT_EQ(missing.wait(3000), 1);
  EXPECT_NE(missing.err().find("No such file"), std::string::npos) << missing.err();

  TempFile broken("(1.000000) vcan0 100#00\n(1.000000) vcan0 XYZ#00\n");
  Child malformed({kCanplayer, broken.path(), "--bus", "loopback"});
  EXPECT_EQ(malformed.wait(3000), 1);
  EXPECT_NE(malformed.err().find("line 2"), std::string::npos) << malformed.err();

  TempFile ok("(1.000000) vcan0 100#00\n");
  Child bad_bus({kCanplayer, ok.path(), "--bus", "socketcan:"});
  EXPECT_EQ(bad_bus.wait(3000), 1);
}

}  // namespace
}  // namespace boomdamp::bus
