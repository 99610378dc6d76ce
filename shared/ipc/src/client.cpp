#include "boomdamp/ipc/client.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace boomdamp::ipc {

using nlohmann::json;
using Clock = std::chrono::steady_clock;

namespace {

std::string errno_text() { return std::strerror(errno); }

int remaining_ms(Clock::time_point deadline) {
  const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
  return left.count() < 0 ? 0 : static_cast<int>(left.count());
}

}  // namespace

Connection Connection::connect_unix(const std::string& path) {
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  // An empty path or a leading NUL would land in the abstract namespace: never.
  if (path.empty() || path.size() >= sizeof addr.sun_path) {
    throw ProtocolError("socket path '" + path + "' is empty or too long");
  }
  std::memcpy(addr.sun_path, path.c_str(), path.size() + 1);
  const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) throw ProtocolError("socket: " + errno_text());
  if (::connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
    const std::string e = errno_text();
    ::close(fd);
    throw ProtocolError("cannot connect to " + path + ": " + e);
  }
  return Connection(fd);
}

Connection Connection::connect_tcp(const std::string& host_port) {
  const auto colon = host_port.rfind(':');
  if (colon == std::string::npos) throw ProtocolError("'" + host_port + "' is not HOST:PORT");
  std::string host = host_port.substr(0, colon);
  if (host.size() > 1 && host.front() == '[' && host.back() == ']') {
    host = host.substr(1, host.size() - 2);
  }
  const std::string port = host_port.substr(colon + 1);
  addrinfo hints{};
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_NUMERICHOST | AI_NUMERICSERV;
  addrinfo* res = nullptr;
  if (const int rc = ::getaddrinfo(host.c_str(), port.c_str(), &hints, &res); rc != 0) {
    throw ProtocolError("'" + host_port + "': " + gai_strerror(rc));
  }
  const int fd = ::socket(res->ai_family, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) {
    ::freeaddrinfo(res);
    throw ProtocolError("socket: " + errno_text());
  }
  const int rc = ::connect(fd, res->ai_addr, res->ai_addrlen);
  ::freeaddrinfo(res);
  if (rc != 0) {
    const std::string e = errno_text();
    ::close(fd);
    throw ProtocolError("cannot connect to " + host_port + ": " + e);
  }
  const int one = 1;
  ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
  return Connection(fd);
}

Connection::Connection(Connection&& o) noexcept
    : fd_(o.fd_),
      next_id_(o.next_id_),
      decoder_(std::move(o.decoder_)),
      queue_(std::move(o.queue_)) {
  o.fd_ = -1;
}

Connection& Connection::operator=(Connection&& o) noexcept {
  if (this != &o) {
    close_fd();
    fd_ = o.fd_;
    o.fd_ = -1;
    next_id_ = o.next_id_;
    decoder_ = std::move(o.decoder_);
    queue_ = std::move(o.queue_);
  }
  return *this;
}

Connection::~Connection() { close_fd(); }

void Connection::close_fd() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

void Connection::send(const json& m) {
  const std::string frame = encode_frame(m);
  std::size_t done = 0;
  while (done < frame.size()) {
    // MSG_NOSIGNAL: a daemon that closed on us is an error to report, not a SIGPIPE.
    const ssize_t n = ::send(fd_, frame.data() + done, frame.size() - done, MSG_NOSIGNAL);
    if (n < 0) {
      if (errno == EINTR) continue;
      throw ProtocolError("send to boomdampd failed: " + errno_text());
    }
    done += static_cast<std::size_t>(n);
  }
}

bool Connection::read_available() {
  char buf[16384];
  for (;;) {
    const ssize_t n = ::recv(fd_, buf, sizeof buf, MSG_DONTWAIT);
    if (n == 0) return false;
    if (n < 0) {
      if (errno == EINTR) continue;
      if (errno == EAGAIN || errno == EWOULDBLOCK) break;
      if (errno == ECONNRESET) return false;
      throw ProtocolError("receive from boomdampd failed: " + errno_text());
    }
    decoder_.feed(buf, static_cast<std::size_t>(n));
    for (;;) {
      FrameDecoder::Result r = decoder_.next();
      if (r.status == FrameDecoder::Status::kNeedMore) break;
      if (r.status == FrameDecoder::Status::kBadLength) throw ProtocolError(r.error);
      if (r.status == FrameDecoder::Status::kBadFrame) {
        throw ProtocolError("bad message from boomdampd: " + r.error);
      }
      queue_.push_back(std::move(r.message));
    }
    if (static_cast<std::size_t>(n) < sizeof buf) break;
  }
  return true;
}

std::optional<json> Connection::pop_message() {
  if (queue_.empty()) return std::nullopt;
  json m = std::move(queue_.front());
  queue_.pop_front();
  return m;
}

std::optional<json> Connection::wait_message(int timeout_ms) {
  const auto deadline = Clock::now() + std::chrono::milliseconds(timeout_ms);
  for (;;) {
    if (auto m = pop_message()) return m;
    pollfd p{fd_, POLLIN, 0};
    const int rc = ::poll(&p, 1, remaining_ms(deadline));
    if (rc < 0 && errno != EINTR) throw ProtocolError("poll: " + errno_text());
    if (rc > 0 && !read_available() && queue_.empty()) {
      throw ProtocolError("boomdampd closed the connection");
    }
    if (queue_.empty() && Clock::now() >= deadline) return std::nullopt;
  }
}

json Connection::hello(std::string_view client, std::string_view version, std::string_view token,
                       int timeout_ms) {
  send(make_hello(client, version, token));
  const auto deadline = Clock::now() + std::chrono::milliseconds(timeout_ms);
  for (;;) {
    std::optional<json> m;
    try {
      m = wait_message(remaining_ms(deadline));
    } catch (const ProtocolError&) {
      // The daemon may have sent its error and closed: report the error, not the EOF.
      if (auto q = pop_message())
        m = std::move(q);
      else
        throw;
    }
    if (!m)
      throw ProtocolError("no welcome from boomdampd within " + std::to_string(timeout_ms) + " ms");
    const std::string type = m->value("type", "");
    if (type == msg::kWelcome) return *m;
    if (type == msg::kError)
      throw ProtocolError("boomdampd: " + m->value("error", std::string("error")));
  }
}

std::int64_t Connection::send_command(std::string_view c, json args) {
  const std::int64_t id = next_id_++;
  send(make_command(id, c, std::move(args)));
  return id;
}

json Connection::command(std::string_view c, json args, int timeout_ms) {
  const std::int64_t id = send_command(c, std::move(args));
  const auto deadline = Clock::now() + std::chrono::milliseconds(timeout_ms);
  std::deque<json> others;
  for (;;) {
    if (queue_.empty()) {
      pollfd p{fd_, POLLIN, 0};
      const int left = remaining_ms(deadline);
      const int rc = ::poll(&p, 1, left);
      if (rc < 0 && errno != EINTR) throw ProtocolError("poll: " + errno_text());
      const bool open = rc <= 0 || read_available();
      if (queue_.empty()) {
        if (!open) throw ProtocolError("boomdampd closed the connection");
        if (Clock::now() >= deadline) {
          for (auto& o : others) queue_.push_back(std::move(o));
          throw ProtocolError("no reply from boomdampd to '" + std::string(c) + "' within " +
                              std::to_string(timeout_ms) + " ms");
        }
        continue;
      }
    }
    json m = std::move(queue_.front());
    queue_.pop_front();
    const std::string type = m.value("type", "");
    if (type == msg::kReply && m.value("id", std::int64_t{-1}) == id) {
      // Keep what came before the reply in arrival order for wait_message().
      for (auto it = others.rbegin(); it != others.rend(); ++it) queue_.push_front(std::move(*it));
      return m;
    }
    if (type == msg::kError)
      throw ProtocolError("boomdampd: " + m.value("error", std::string("error")));
    others.push_back(std::move(m));
  }
}

}  // namespace boomdamp::ipc
