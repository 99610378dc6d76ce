#include "serve/control.hpp"

#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <charconv>
#include <cmath>
#include <cstring>
#include <stdexcept>

namespace boomdamp::sim::serve {
namespace {

// Beyond these a "push" is not a person at the end hose but a typo.
constexpr double kMaxTipForceN = 1e6;
constexpr double kMaxShakeHz = 100;
constexpr double kMaxDurationS = 24 * 3600.0;

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() &&
         (s.back() == ' ' || s.back() == '\t' || s.back() == '\r' || s.back() == '\n')) {
    s.remove_suffix(1);
  }
  return s;
}

std::vector<std::string_view> split_words(std::string_view s) {
  std::vector<std::string_view> words;
  std::size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && (s[i] == ' ' || s[i] == '\t')) ++i;
    const std::size_t begin = i;
    while (i < s.size() && s[i] != ' ' && s[i] != '\t') ++i;
    if (i > begin) words.push_back(s.substr(begin, i - begin));
  }
  return words;
}

bool to_double(std::string_view s, double& out) {
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  return ec == std::errc() && end == s.data() + s.size() && std::isfinite(out);
}

bool known_fault_kind(std::string_view word) {
  std::size_t n = 0;
  while (n < word.size() && ((word[n] >= 'a' && word[n] <= 'z') || word[n] == '_')) ++n;
  return kind_from_name(word.substr(0, n)).has_value();
}

void set_nonblocking(int fd) { fcntl(fd, F_SETFL, fcntl(fd, F_GETFL) | O_NONBLOCK); }

}  // namespace

ControlRequest parse_control_line(std::string_view raw_line) {
  ControlRequest req;
  const std::string_view line = trim(raw_line);
  const std::vector<std::string_view> w = split_words(line);
  if (w.empty()) {
    req.error = "empty command (commands: status, quit, clear, tip, shake, or a fault SPEC)";
    return req;
  }
  const std::string_view cmd = w[0];
  auto want_args = [&](std::size_t n, const char* usage) {
    if (w.size() == n + 1) return true;
    req.error = std::string("usage: ") + usage;
    return false;
  };
  if (cmd == "status" || cmd == "quit" || cmd == "clear") {
    if (!want_args(0, cmd == "status" ? "status" : cmd == "quit" ? "quit" : "clear")) return req;
    if (cmd == "status") {
      req.type = ControlRequest::Type::kStatus;
    } else if (cmd == "quit") {
      req.type = ControlRequest::Type::kQuit;
    } else {
      req.type = ControlRequest::Type::kNode;
      req.node.type = NodeCommand::Type::kClearFaults;
    }
    return req;
  }
  if (cmd == "tip") {
    if (!want_args(2, "tip FORCE_N DURATION_S")) return req;
    double f = 0, d = 0;
    if (!to_double(w[1], f) || std::abs(f) > kMaxTipForceN) {
      req.error = "tip: FORCE_N must be a number in [-1e6, 1e6] N";
    } else if (!to_double(w[2], d) || d <= 0 || d > kMaxDurationS) {
      req.error = "tip: DURATION_S must be a time in (0, 86400] s";
    } else {
      req.type = ControlRequest::Type::kNode;
      req.node.type = NodeCommand::Type::kTip;
      req.node.force_N = f;
      req.node.duration_s = d;
    }
    return req;
  }
  if (cmd == "shake") {
    if (!want_args(3, "shake AMPLITUDE_N FREQ_HZ DURATION_S (FREQ_HZ 0 = first mode)")) {
      return req;
    }
    double a = 0, hz = 0, d = 0;
    if (!to_double(w[1], a) || std::abs(a) > kMaxTipForceN) {
      req.error = "shake: AMPLITUDE_N must be a number in [-1e6, 1e6] N";
    } else if (!to_double(w[2], hz) || hz < 0 || hz > kMaxShakeHz) {
      req.error = "shake: FREQ_HZ must be in [0, 100] Hz (0 = the first mode)";
    } else if (!to_double(w[3], d) || d <= 0 || d > kMaxDurationS) {
      req.error = "shake: DURATION_S must be a time in (0, 86400] s";
    } else {
      req.type = ControlRequest::Type::kNode;
      req.node.type = NodeCommand::Type::kShake;
      req.node.force_N = a;
      req.node.frequency_hz = hz;
      req.node.duration_s = d;
    }
    return req;
  }
  if (!known_fault_kind(cmd)) {
    req.error = "unknown command '" + std::string(cmd) +
                "' (commands: status, quit, clear, tip, shake, or a fault SPEC; see --help)";
    return req;
  }
  if (w.size() != 1) {
    req.error = "a fault SPEC has no spaces: '" + std::string(line) + "'";
    return req;
  }
  ParsedFault pf = parse_fault_spec(cmd);
  if (!pf.ok()) {
    req.error = std::move(pf.error);
    return req;
  }
  req.type = ControlRequest::Type::kNode;
  req.node.type = NodeCommand::Type::kAddFault;
  req.node.fault = pf.fault;
  return req;
}

std::string_view control_help() noexcept {
  return R"(Control socket (--control PATH, Unix stream; one command per line, one reply line:
"ok", "error: ...", or JSON):
  SPEC                                 add a fault now (or at @START_S), e.g. drop:cyl_state+2
  clear                                remove every fault
  tip FORCE_N DURATION_S               push the end hose (N, + up)
  shake AMPLITUDE_N FREQ_HZ DURATION_S shake it; FREQ_HZ 0 = the first mode with C blocked
  status                               one JSON line: sim time, truth, valve, frame counts, faults
  quit                                 stop (exit 0)
)";
}

ControlServer::ControlServer(std::string path) : path_(std::move(path)) {
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  if (path_.empty() || path_.size() >= sizeof(addr.sun_path)) {
    throw std::runtime_error("--control " + path_ + ": a socket path must be 1.." +
                             std::to_string(sizeof(addr.sun_path) - 1) + " characters");
  }
  std::memcpy(addr.sun_path, path_.c_str(), path_.size() + 1);
  struct stat st {};
  if (lstat(path_.c_str(), &st) == 0) {
    if (!S_ISSOCK(st.st_mode)) {
      throw std::runtime_error("--control " + path_ + ": exists and is not a socket");
    }
    // A socket file: in use if someone answers, else left over from a killed run.
    const int probe = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    const bool live =
        probe >= 0 && connect(probe, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) == 0;
    if (probe >= 0) close(probe);
    if (live) throw std::runtime_error("--control " + path_ + ": another server is listening");
    unlink(path_.c_str());
  }
  listen_fd_ = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  if (listen_fd_ < 0) {
    throw std::runtime_error("--control " + path_ + ": socket: " + std::strerror(errno));
  }
  if (bind(listen_fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) != 0 ||
      listen(listen_fd_, 8) != 0) {
    const std::string why = std::strerror(errno);
    close(listen_fd_);
    throw std::runtime_error("--control " + path_ + ": " + why);
  }
}

ControlServer::~ControlServer() {
  for (const Client& c : clients_) close(c.fd);
  if (listen_fd_ >= 0) close(listen_fd_);
  unlink(path_.c_str());
}

void ControlServer::close_client(std::size_t i) {
  close(clients_[i].fd);
  clients_.erase(clients_.begin() + static_cast<std::ptrdiff_t>(i));
}

void ControlServer::poll_once(int timeout_ms,
                              const std::function<std::string(std::string_view)>& handler) {
  std::vector<pollfd> fds;
  fds.push_back({listen_fd_, POLLIN, 0});
  for (const Client& c : clients_) fds.push_back({c.fd, POLLIN, 0});
  if (poll(fds.data(), fds.size(), timeout_ms) <= 0) return;

  // Clients first (indices match fds[1..]), newest accepted afterwards.
  for (std::size_t i = clients_.size(); i-- > 0;) {
    if ((fds[i + 1].revents & (POLLIN | POLLHUP | POLLERR)) == 0) continue;
    char buf[512];
    const ssize_t n = read(clients_[i].fd, buf, sizeof(buf));
    if (n == 0 || (n < 0 && errno != EAGAIN && errno != EINTR)) {
      close_client(i);
      continue;
    }
    if (n < 0) continue;
    Client& c = clients_[i];
    c.buffer.append(buf, static_cast<std::size_t>(n));
    bool drop = false;
    for (std::size_t nl; (nl = c.buffer.find('\n')) != std::string::npos;) {
      const std::string line = c.buffer.substr(0, nl);
      c.buffer.erase(0, nl + 1);
      const std::string reply = handler(line) + "\n";
      // Replies are one short line; a client that does not read them is dropped, not waited for.
      if (send(c.fd, reply.data(), reply.size(), MSG_NOSIGNAL | MSG_DONTWAIT) !=
          static_cast<ssize_t>(reply.size())) {
        drop = true;
        break;
      }
    }
    if (!drop && c.buffer.size() > kMaxLineBytes) {
      const std::string reply = "error: line longer than " + std::to_string(kMaxLineBytes) + "\n";
      send(c.fd, reply.data(), reply.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
      drop = true;
    }
    if (drop) close_client(i);
  }
  if ((fds[0].revents & POLLIN) != 0) {
    for (int i = 0; i < 8; ++i) {
      const int fd = accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC);
      if (fd < 0) break;
      if (clients_.size() >= kMaxClients) {
        const char msg[] = "error: too many control clients\n";
        send(fd, msg, sizeof(msg) - 1, MSG_NOSIGNAL | MSG_DONTWAIT);
        close(fd);
        continue;
      }
      set_nonblocking(fd);
      clients_.push_back({fd, {}});
    }
  }
}

}  // namespace boomdamp::sim::serve
