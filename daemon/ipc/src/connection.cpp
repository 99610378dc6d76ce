#include "boomdamp/server/connection.hpp"

#include <sys/socket.h>
#include <unistd.h>

#include <array>
#include <cerrno>

namespace boomdamp::server {

ClientConnection::~ClientConnection() {
  if (fd_ >= 0) ::close(fd_);
}

void ClientConnection::send(const nlohmann::json& message) {
  if (dead_) return;
  std::string frame;
  try {
    frame = ipc::encode_frame(message);
  } catch (const ipc::ProtocolError& e) {
    frame = ipc::encode_frame(ipc::make_error(
        ipc::error_code::kProtocol, std::string("internal: reply too large: ") + e.what()));
  }
  out_bytes_ += frame.size();
  out_.push_back(std::move(frame));
  flush();
}

bool ClientConnection::admit(std::size_t reserve_bytes, std::uint64_t now_ns) {
  if (has_room(reserve_bytes)) return true;
  ++skipped_;
  if (blocked_since_ == 0) blocked_since_ = now_ns;
  return false;
}

void ClientConnection::flush() {
  while (!out_.empty() && !dead_) {
    const std::string& f = out_.front();
    const ssize_t n =
        ::send(fd_, f.data() + out_offset_, f.size() - out_offset_, MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n < 0) {
      if (errno == EINTR) continue;
      if (errno == EAGAIN || errno == EWOULDBLOCK) break;
      dead_ = true;
      break;
    }
    out_offset_ += static_cast<std::size_t>(n);
    out_bytes_ -= static_cast<std::size_t>(n);
    if (out_offset_ == f.size()) {
      out_.pop_front();
      out_offset_ = 0;
    }
  }
  if (blocked_since_ != 0 && out_bytes_ <= limit_ / 2) blocked_since_ = 0;
}

ClientConnection::ReadResult ClientConnection::read_some(std::size_t max_bytes, std::size_t* got) {
  std::array<char, 16384> buf;
  *got = 0;
  for (;;) {
    const std::size_t want = max_bytes < buf.size() ? max_bytes : buf.size();
    const ssize_t n = ::recv(fd_, buf.data(), want, MSG_DONTWAIT);
    if (n == 0) {
      dead_ = true;
      return ReadResult::kClosed;
    }
    if (n < 0) {
      if (errno == EINTR) continue;
      if (errno == EAGAIN || errno == EWOULDBLOCK) return ReadResult::kWouldBlock;
      dead_ = true;
      return ReadResult::kClosed;
    }
    *got = static_cast<std::size_t>(n);
    decoder_.feed(buf.data(), *got);
    return ReadResult::kData;
  }
}

}  // namespace boomdamp::server
