// The control socket's command parser and server, and the RT hand-off channels.
#include "serve/control.hpp"

#include <gtest/gtest.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <string>
#include <thread>

#include "serve/rt_channels.hpp"

namespace boomdamp::sim::serve {
namespace {

ControlRequest parse_ok(const std::string& line) {
  const ControlRequest r = parse_control_line(line);
  EXPECT_TRUE(r.ok()) << line << ": " << r.error;
  return r;
}

std::string parse_error(const std::string& line) {
  const ControlRequest r = parse_control_line(line);
  EXPECT_FALSE(r.ok()) << line;
  EXPECT_EQ(r.error.find('\n'), std::string::npos);
  return r.error;
}

TEST(ControlLine, Commands) {
  EXPECT_EQ(parse_ok("status").type, ControlRequest::Type::kStatus);
  EXPECT_EQ(parse_ok("  status \r\n").type, ControlRequest::Type::kStatus);
  EXPECT_EQ(parse_ok("quit").type, ControlRequest::Type::kQuit);
  const ControlRequest clear = parse_ok("clear");
  EXPECT_EQ(clear.type, ControlRequest::Type::kNode);
  EXPECT_EQ(clear.node.type, NodeCommand::Type::kClearFaults);

  const ControlRequest tip = parse_ok("tip -5000 1.5");
  EXPECT_EQ(tip.node.type, NodeCommand::Type::kTip);
  EXPECT_DOUBLE_EQ(tip.node.force_N, -5000);
  EXPECT_DOUBLE_EQ(tip.node.duration_s, 1.5);

  const ControlRequest shake = parse_ok("shake 2000 0 10");
  EXPECT_EQ(shake.node.type, NodeCommand::Type::kShake);
  EXPECT_DOUBLE_EQ(shake.node.force_N, 2000);
  EXPECT_DOUBLE_EQ(shake.node.frequency_hz, 0);
  EXPECT_DOUBLE_EQ(shake.node.duration_s, 10);

  const ControlRequest fault = parse_ok("drop:cyl_state+2");
  EXPECT_EQ(fault.type, ControlRequest::Type::kNode);
  EXPECT_EQ(fault.node.type, NodeCommand::Type::kAddFault);
  EXPECT_EQ(fault.node.fault.kind, FaultKind::kDrop);
  EXPECT_TRUE(fault.node.fault.start_now);
  EXPECT_DOUBLE_EQ(fault.node.fault.duration_s, 2);
  EXPECT_FALSE(parse_ok("noise:force=50000@2+1").node.fault.start_now);
}

TEST(ControlLine, Errors) {
  EXPECT_NE(parse_error("").find("empty command"), std::string::npos);
  EXPECT_NE(parse_error("hello").find("unknown command 'hello'"), std::string::npos);
  EXPECT_NE(parse_error("status now").find("usage: status"), std::string::npos);
  EXPECT_NE(parse_error("quit 1").find("usage: quit"), std::string::npos);
  EXPECT_NE(parse_error("tip 5000").find("usage: tip FORCE_N DURATION_S"), std::string::npos);
  EXPECT_NE(parse_error("tip x 1").find("FORCE_N"), std::string::npos);
  EXPECT_NE(parse_error("tip 2e6 1").find("FORCE_N"), std::string::npos);
  EXPECT_NE(parse_error("tip 100 0").find("DURATION_S"), std::string::npos);
  EXPECT_NE(parse_error("tip 100 nan").find("DURATION_S"), std::string::npos);
  EXPECT_NE(parse_error("shake 100 1").find("usage: shake"), std::string::npos);
  EXPECT_NE(parse_error("shake 100 -1 1").find("FREQ_HZ"), std::string::npos);
  EXPECT_NE(parse_error("shake 100 101 1").find("FREQ_HZ"), std::string::npos);
  EXPECT_NE(parse_error("shake 100 1 -2").find("DURATION_S"), std::string::npos);
  // Fault specs carry the parser's own message.
  EXPECT_NE(parse_error("noise:force").find("noise needs =SIGMA"), std::string::npos);
  EXPECT_NE(parse_error("drop:cyl_state +2").find("no spaces"), std::string::npos);
}

TEST(SpscRing, FifoFullEmpty) {
  SpscRing<int, 4> ring;
  int out = 0;
  EXPECT_FALSE(ring.pop(out));
  for (int i = 0; i < 4; ++i) EXPECT_TRUE(ring.push(i));
  EXPECT_FALSE(ring.push(99)) << "full: dropped, not overwritten";
  for (int i = 0; i < 4; ++i) {
    ASSERT_TRUE(ring.pop(out));
    EXPECT_EQ(out, i);
  }
  EXPECT_FALSE(ring.pop(out));
}

TEST(SpscRing, TwoThreadsKeepOrderAndLoseNothing) {
  SpscRing<std::uint64_t, 64> ring;
  constexpr std::uint64_t kN = 200'000;
  // Both sides give up at a deadline, so a starved thread on a loaded machine fails the test
  // instead of hanging it.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  std::atomic<bool> give_up{false};
  std::thread producer([&] {
    for (std::uint64_t i = 0; i < kN && !give_up; ++i) {
      while (!ring.push(i) && !give_up) std::this_thread::yield();
    }
  });
  std::uint64_t expected = 0, v = 0;
  bool in_order = true;
  while (expected < kN && std::chrono::steady_clock::now() < deadline) {
    if (ring.pop(v)) {
      in_order = in_order && v == expected;
      ++expected;
    } else {
      std::this_thread::yield();
    }
  }
  give_up = true;
  producer.join();
  EXPECT_TRUE(in_order);
  EXPECT_EQ(expected, kN);
}

TEST(TryLockBox, PublishReadAndSkipWhileHeld) {
  TryLockBox<int> box;
  int out = 0;
  EXPECT_FALSE(box.read(out));
  EXPECT_TRUE(box.try_publish(5));
  ASSERT_TRUE(box.read(out));
  EXPECT_EQ(out, 5);
  // A reader reading all the time: the writer never waits; what it could not publish it counts.
  std::atomic<bool> reading{false}, stop{false};
  std::thread reader([&] {
    int v = 0;
    reading = true;
    while (!stop) box.read(v);
  });
  while (!reading) std::this_thread::yield();
  std::uint64_t failed = 0;
  for (int i = 1; i <= 200'000; ++i) {
    if (!box.try_publish(i)) ++failed;
  }
  stop = true;
  reader.join();
  EXPECT_EQ(box.skipped(), failed);
  // Uncontended again: the next publish goes in (however many were skipped, possibly all).
  EXPECT_TRUE(box.try_publish(-1));
  ASSERT_TRUE(box.read(out));
  EXPECT_EQ(out, -1);
  EXPECT_EQ(box.skipped(), failed);
}

// ---- ControlServer ------------------------------------------------------------------------------

std::string temp_socket_path(const char* tag) {
  const char* dir = std::getenv("TMPDIR");
  return std::string(dir != nullptr ? dir : "/tmp") + "/bd-ctl-" + tag + "-" +
         std::to_string(getpid()) + ".sock";
}

int connect_to(const std::string& path) {
  const int fd = socket(AF_UNIX, SOCK_STREAM, 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::strncpy(addr.sun_path, path.c_str(), sizeof(addr.sun_path) - 1);
  if (connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) != 0) {
    close(fd);
    return -1;
  }
  return fd;
}

// Serves until `lines` replies came back on fd (or ~2 s passed); returns what was read.
std::string serve_and_read(ControlServer& server, int fd, int lines) {
  std::string got;
  auto handler = [](std::string_view line) { return "echo:" + std::string(line); };
  for (int i = 0; i < 200; ++i) {
    server.poll_once(10, handler);
    pollfd p{fd, POLLIN, 0};
    while (poll(&p, 1, 0) == 1 && (p.revents & POLLIN) != 0) {
      char buf[256];
      const ssize_t n = read(fd, buf, sizeof(buf));
      if (n <= 0) return got;
      got.append(buf, static_cast<std::size_t>(n));
    }
    int count = 0;
    for (const char c : got) count += c == '\n';
    if (count >= lines) break;
  }
  return got;
}

TEST(ControlServer, AnswersEveryLineInOrderAndRemovesItsPath) {
  const std::string path = temp_socket_path("order");
  {
    ControlServer server(path);
    const int fd = connect_to(path);
    ASSERT_GE(fd, 0);
    const std::string two = "status\nclear\npartial";
    ASSERT_EQ(write(fd, two.data(), two.size()), static_cast<ssize_t>(two.size()));
    EXPECT_EQ(serve_and_read(server, fd, 2), "echo:status\necho:clear\n");
    ASSERT_EQ(write(fd, "\n", 1), 1);
    EXPECT_EQ(serve_and_read(server, fd, 1), "echo:partial\n");
    close(fd);
  }
  struct stat st {};
  EXPECT_NE(lstat(path.c_str(), &st), 0) << "socket path left behind";
}

TEST(ControlServer, TooLongALineIsAnErrorNotAHang) {
  const std::string path = temp_socket_path("long");
  ControlServer server(path);
  const int fd = connect_to(path);
  ASSERT_GE(fd, 0);
  const std::string junk(ControlServer::kMaxLineBytes + 10, 'x');
  ASSERT_EQ(write(fd, junk.data(), junk.size()), static_cast<ssize_t>(junk.size()));
  EXPECT_NE(serve_and_read(server, fd, 1).find("error: line longer than"), std::string::npos);
  close(fd);
}

TEST(ControlServer, StaleSocketIsReplacedLiveOneAndNonSocketAreRefused) {
  const std::string path = temp_socket_path("stale");
  {
    // A socket file nobody listens on, as a killed run leaves it.
    const int fd = socket(AF_UNIX, SOCK_STREAM, 0);
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    std::strncpy(addr.sun_path, path.c_str(), sizeof(addr.sun_path) - 1);
    ASSERT_EQ(bind(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)), 0);
    close(fd);
  }
  ControlServer server(path);
  try {
    ControlServer second(path);
    ADD_FAILURE() << "a second server on a live path";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("another server is listening"), std::string::npos);
  }

  const std::string file = temp_socket_path("file");
  std::FILE* f = std::fopen(file.c_str(), "w");
  ASSERT_NE(f, nullptr);
  std::fclose(f);
  try {
    ControlServer s(file);
    ADD_FAILURE() << "a regular file taken as a socket";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("not a socket"), std::string::npos);
  }
  std::remove(file.c_str());
  EXPECT_THROW(ControlServer(std::string(200, 'a')), std::runtime_error);
}

}  // namespace
}  // namespace boomdamp::sim::serve
