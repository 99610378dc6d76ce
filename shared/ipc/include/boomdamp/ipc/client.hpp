// A client connection to boomdampd (protocol.hpp): connect, hello, commands, and the messages the
// daemon sends unasked. Used by boomdampctl and usable by the HMI: either call the blocking
// helpers (command(), wait_message()) or put fd() into your own poll loop and call
// read_available() when it is readable.
#pragma once

#include <chrono>
#include <cstdint>
#include <deque>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "boomdamp/ipc/protocol.hpp"

namespace boomdamp::ipc {

class Connection {
 public:
  // Throw ProtocolError with one line ("cannot connect to PATH: No such file or directory").
  static Connection connect_unix(const std::string& path);
  static Connection connect_tcp(const std::string& host_port);  // "127.0.0.1:7420"

  Connection(Connection&& o) noexcept;
  Connection& operator=(Connection&& o) noexcept;
  Connection(const Connection&) = delete;
  Connection& operator=(const Connection&) = delete;
  ~Connection();

  // Sends hello and waits for the welcome (returned). Throws ProtocolError with the daemon's
  // error text if it answers with an error, or on timeout/EOF.
  nlohmann::json hello(std::string_view client, std::string_view version,
                       std::string_view token = {}, int timeout_ms = 3000);

  // Sends a command with a fresh id and waits for its reply; messages that arrive meanwhile are
  // queued for wait_message(). Throws ProtocolError on EOF, timeout or a daemon error message.
  nlohmann::json command(std::string_view cmd, nlohmann::json args = nlohmann::json::object(),
                         int timeout_ms = 5000);
  // Sends without waiting; returns the id used.
  std::int64_t send_command(std::string_view cmd, nlohmann::json args = nlohmann::json::object());
  void send(const nlohmann::json& msg);

  // The next message (queued first), waiting up to timeout_ms; nullopt on timeout. Throws
  // ProtocolError on EOF or a framing error.
  std::optional<nlohmann::json> wait_message(int timeout_ms);

  // For a caller's own poll loop: reads what is there without blocking, decodes complete frames
  // into the queue. False on EOF (the daemon closed). Throws ProtocolError on a framing error.
  bool read_available();
  std::optional<nlohmann::json> pop_message();

  int fd() const { return fd_; }

 private:
  explicit Connection(int fd) : fd_(fd) {}
  void close_fd();

  int fd_ = -1;
  std::int64_t next_id_ = 1;
  FrameDecoder decoder_;
  std::deque<nlohmann::json> queue_;
};

}  // namespace boomdamp::ipc
