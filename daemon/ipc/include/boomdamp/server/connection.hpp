// One client's socket, as the IPC server drives it: non-blocking I/O, the protocol's framing, and a
// bounded send queue (backpressure). Nothing here knows the protocol's meaning: the server decodes
// the frames this collects and hands it the messages to send.
//
// Backpressure. Replies always queue; telemetry is offered with the room it needs and skipped when
// the queue has not got it (counted). From the first skip the client is "blocked" until its queue
// has drained to half the limit; the server drops a client blocked longer than its
// client_stuck_timeout_ms, or one whose queue of replies grew past 4x the limit.
#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>
#include <nlohmann/json.hpp>
#include <string>

#include "boomdamp/ipc/protocol.hpp"

namespace boomdamp::server {

class ClientConnection {
 public:
  // Takes `fd` (a connected, non-blocking stream socket) and closes it when destroyed.
  ClientConnection(int fd, std::size_t queue_limit_bytes) : fd_(fd), limit_(queue_limit_bytes) {}
  ~ClientConnection();
  ClientConnection(const ClientConnection&) = delete;
  ClientConnection& operator=(const ClientConnection&) = delete;

  int fd() const { return fd_; }

  // ---- sending ----
  // Queues one message as a frame and sends what the socket takes now. A message too large for a
  // frame goes as a protocol error instead (it is the daemon's fault, not the client's).
  void send(const nlohmann::json& message);
  // Before a message that may be skipped (telemetry): true when `reserve_bytes` more fit under
  // the limit; else the message is skipped, counted, and the client is blocked from now.
  bool admit(std::size_t reserve_bytes, std::uint64_t now_ns);
  // Whether `bytes` more fit under the limit (without queuing anything).
  bool has_room(std::size_t bytes) const { return out_bytes_ + bytes <= limit_; }
  // Sends what the socket takes (POLLOUT). A send error other than EAGAIN marks the client dead.
  void flush();
  bool wants_write() const { return !out_.empty(); }
  std::size_t queued_bytes() const { return out_bytes_; }
  std::uint64_t skipped() const { return skipped_; }
  // Since when telemetry is being skipped (0: not blocked).
  std::uint64_t blocked_since() const { return blocked_since_; }

  // ---- receiving ----
  enum class ReadResult : std::uint8_t { kData, kWouldBlock, kClosed };
  // One recv() of at most `max_bytes` into the frame decoder; kClosed (and dead) on EOF or an
  // error. `*got` is the number of bytes read.
  ReadResult read_some(std::size_t max_bytes, std::size_t* got);
  ipc::FrameDecoder::Result next_frame() { return decoder_.next(); }

  // ---- closing ----
  // Close once the queue has gone out (the server gives it kCloseFlushNs).
  void close_after_flush(std::uint64_t now_ns) {
    if (!closing_) {
      closing_ = true;
      closing_since_ = now_ns;
    }
  }
  bool closing() const { return closing_; }
  std::uint64_t closing_since() const { return closing_since_; }
  void mark_dead() { dead_ = true; }
  bool dead() const { return dead_; }

 private:
  int fd_;
  std::size_t limit_;
  ipc::FrameDecoder decoder_;
  std::deque<std::string> out_;
  std::size_t out_bytes_ = 0, out_offset_ = 0;
  std::uint64_t skipped_ = 0;
  std::uint64_t blocked_since_ = 0;
  bool closing_ = false;
  std::uint64_t closing_since_ = 0;
  bool dead_ = false;
};

}  // namespace boomdamp::server
