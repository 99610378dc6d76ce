// A client's connection (issue 21, item 2): framing both ways and the bounded send queue, on a
// real socket pair. The peer here is the test: it reads when it likes, or not at all.
#include "boomdamp/server/connection.hpp"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/socket.h>
#include <unistd.h>

#include <string>
#include <vector>

using boomdamp::server::ClientConnection;
using nlohmann::json;
namespace ipc = boomdamp::ipc;

namespace {

struct Pair {
  int daemon_fd = -1, peer_fd = -1;
  Pair() {
    int fds[2];
    EXPECT_EQ(::socketpair(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0, fds), 0);
    daemon_fd = fds[0];
    peer_fd = fds[1];
    // A small socket buffer, so that the send queue fills after a few frames.
    const int small = 4096;
    ::setsockopt(daemon_fd, SOL_SOCKET, SO_SNDBUF, &small, sizeof small);
    ::setsockopt(peer_fd, SOL_SOCKET, SO_RCVBUF, &small, sizeof small);
  }
  ~Pair() {
    if (peer_fd >= 0) ::close(peer_fd);
  }
  // Everything the peer can read now, as messages.
  std::vector<json> read_all(ipc::FrameDecoder& dec) const {
    std::vector<json> out;
    char buf[65536];
    for (;;) {
      const ssize_t n = ::recv(peer_fd, buf, sizeof buf, MSG_DONTWAIT);
      if (n <= 0) break;
      dec.feed(buf, static_cast<std::size_t>(n));
    }
    for (auto r = dec.next(); r.status != ipc::FrameDecoder::Status::kNeedMore; r = dec.next()) {
      EXPECT_EQ(r.status, ipc::FrameDecoder::Status::kMessage) << r.error;
      out.push_back(r.message);
    }
    return out;
  }
};

json telemetry(int i) {
  return json{{"v", 1}, {"type", "telemetry"}, {"n", i}, {"pad", std::string(900, 'x')}};
}

}  // namespace

TEST(ClientConnection, FramesGoOutWholeAndInOrder) {
  Pair p;
  ClientConnection c(p.daemon_fd, 64 * 1024);
  for (int i = 0; i < 3; ++i) c.send(ipc::make_reply(i));
  ipc::FrameDecoder dec;
  const auto got = p.read_all(dec);
  ASSERT_EQ(got.size(), 3U);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(got[static_cast<std::size_t>(i)]["id"], i);
  EXPECT_FALSE(c.wants_write());
  EXPECT_EQ(c.queued_bytes(), 0U);
}

TEST(ClientConnection, FramesComeInAcrossReads) {
  Pair p;
  ClientConnection c(p.daemon_fd, 64 * 1024);
  const std::string frame = ipc::encode_frame(ipc::make_command(5, "status"));
  // The frame in two pieces: nothing until the second.
  ASSERT_EQ(::send(p.peer_fd, frame.data(), 3, 0), 3);
  std::size_t got = 0;
  EXPECT_EQ(c.read_some(16384, &got), ClientConnection::ReadResult::kData);
  EXPECT_EQ(got, 3U);
  EXPECT_EQ(c.next_frame().status, ipc::FrameDecoder::Status::kNeedMore);
  ASSERT_EQ(::send(p.peer_fd, frame.data() + 3, frame.size() - 3, 0),
            static_cast<ssize_t>(frame.size() - 3));
  EXPECT_EQ(c.read_some(16384, &got), ClientConnection::ReadResult::kData);
  const auto r = c.next_frame();
  ASSERT_EQ(r.status, ipc::FrameDecoder::Status::kMessage);
  EXPECT_EQ(r.message["cmd"], "status");
  EXPECT_EQ(c.read_some(16384, &got), ClientConnection::ReadResult::kWouldBlock);
  EXPECT_FALSE(c.dead());
  // The peer goes: read says so, and the connection is dead.
  ::close(p.peer_fd);
  p.peer_fd = -1;
  EXPECT_EQ(c.read_some(16384, &got), ClientConnection::ReadResult::kClosed);
  EXPECT_TRUE(c.dead());
}

TEST(ClientConnection, TelemetryIsSkippedWhileTheQueueIsFullAndResumesWhenItDrains) {
  Pair p;
  const std::size_t limit = 16 * 1024;
  ClientConnection c(p.daemon_fd, limit);
  const std::uint64_t t0 = 1'000'000'000ULL;
  // A peer that does not read: the socket fills, then the queue up to its limit.
  int sent = 0;
  while (c.admit(2048, t0 + static_cast<std::uint64_t>(sent))) {
    c.send(telemetry(sent));
    ASSERT_LT(++sent, 1000) << "the queue never filled";
  }
  EXPECT_GT(sent, 2);
  EXPECT_EQ(c.skipped(), 1U);
  const std::uint64_t blocked = c.blocked_since();
  EXPECT_NE(blocked, 0U);
  EXPECT_FALSE(c.admit(2048, blocked + 5));
  EXPECT_EQ(c.skipped(), 2U);
  EXPECT_EQ(c.blocked_since(), blocked) << "blocked since the first skip";
  EXPECT_TRUE(c.wants_write());
  EXPECT_LE(c.queued_bytes(), limit);

  // Replies are never skipped: they queue past the limit.
  c.send(ipc::make_reply(99));
  EXPECT_GT(c.queued_bytes(), limit - 2048);

  // The peer reads; the queue drains; the client is no longer blocked.
  ipc::FrameDecoder dec;
  std::vector<json> got;
  for (int round = 0; round < 1000 && (c.wants_write() || got.empty()); ++round) {
    for (json& m : p.read_all(dec)) got.push_back(std::move(m));
    c.flush();
  }
  for (json& m : p.read_all(dec)) got.push_back(std::move(m));
  EXPECT_FALSE(c.wants_write());
  EXPECT_EQ(c.blocked_since(), 0U);
  ASSERT_EQ(got.size(), static_cast<std::size_t>(sent) + 1);
  for (int i = 0; i < sent; ++i) EXPECT_EQ(got[static_cast<std::size_t>(i)]["n"], i);
  EXPECT_EQ(got.back()["id"], 99);
  EXPECT_TRUE(c.admit(2048, t0 + 10));
}

TEST(ClientConnection, AMessageTooLargeForAFrameGoesAsAnError) {
  Pair p;
  ClientConnection c(p.daemon_fd, 1 << 20);
  c.send(json{{"v", 1}, {"type", "reply"}, {"blob", std::string(ipc::kMaxMessageBytes, 'y')}});
  ipc::FrameDecoder dec;
  const auto got = p.read_all(dec);
  ASSERT_EQ(got.size(), 1U);
  EXPECT_EQ(got[0]["type"], "error");
  EXPECT_NE(got[0]["error"].get<std::string>().find("too large"), std::string::npos);
}

TEST(ClientConnection, ASendToAPeerThatWentMarksItDead) {
  Pair p;
  ClientConnection c(p.daemon_fd, 64 * 1024);
  ::close(p.peer_fd);
  p.peer_fd = -1;
  c.send(ipc::make_reply(1));
  EXPECT_TRUE(c.dead());
  c.close_after_flush(5);
  EXPECT_TRUE(c.closing());
  EXPECT_EQ(c.closing_since(), 5U);
  c.close_after_flush(9);
  EXPECT_EQ(c.closing_since(), 5U) << "the first close counts";
}
