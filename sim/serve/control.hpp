// The control socket of `serve`: a Unix stream socket, one text command per line, one reply line
// per command ("ok", "error: ...", or the status JSON). Runs on the I/O thread, never on the
// real-time one, so it may allocate and block on its own socket.
//
// Commands:
//   SPEC                        a fault (fault_injection.hpp), at once or at @START_S
//   clear                       remove every fault
//   tip FORCE_N DURATION_S      push the end hose with a constant force (replaces a running push)
//   shake AMPLITUDE_N FREQ_HZ DURATION_S   shake it sinusoidally; FREQ_HZ 0 = the first mode
//   status                      one JSON line (status.hpp)
//   quit                        stop the simulation (exit 0, as on SIGTERM)
#pragma once

#include <cstddef>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "serve/plant_node.hpp"

namespace boomdamp::sim::serve {

struct ControlRequest {
  enum class Type : std::uint8_t { kStatus, kQuit, kNode };
  Type type = Type::kStatus;
  NodeCommand node;   // kNode
  std::string error;  // non-empty: the line is not a valid command; reply "error: " + error
  bool ok() const { return error.empty(); }
};

ControlRequest parse_control_line(std::string_view line);

// The command list, for --help.
std::string_view control_help() noexcept;

// Listens on a Unix stream socket path; any number of clients up to kMaxClients, each line handled
// in order. The path is removed on destruction.
class ControlServer {
 public:
  static constexpr std::size_t kMaxClients = 8;
  static constexpr std::size_t kMaxLineBytes = 1024;

  // Throws std::runtime_error (one line naming the path) if the socket cannot be made, or another
  // process is already serving on it. A stale socket file is replaced.
  explicit ControlServer(std::string path);
  ~ControlServer();
  ControlServer(const ControlServer&) = delete;
  ControlServer& operator=(const ControlServer&) = delete;

  // Waits up to timeout_ms for activity, accepts clients and answers every complete line with
  // handler(line) + "\n".
  void poll_once(int timeout_ms, const std::function<std::string(std::string_view)>& handler);

  const std::string& path() const { return path_; }

 private:
  struct Client {
    int fd;
    std::string buffer;
  };
  void close_client(std::size_t i);

  std::string path_;
  int listen_fd_ = -1;
  std::vector<Client> clients_;
};

}  // namespace boomdamp::sim::serve
