// The HMI's connection to boomdampd (shared/ipc/include/boomdamp/ipc/protocol.hpp): a
// non-blocking Unix socket polled once per frame. It connects (retrying with exponential
// backoff), says hello, subscribes to telemetry, feeds everything it reads into the model and
// sends the model's commands. Nothing in Poll() waits: a dead or slow daemon never holds up a
// frame.
#pragma once

#include <boomdamp/ipc/protocol.hpp>
#include <cstdint>
#include <map>
#include <nlohmann/json_fwd.hpp>
#include <string>

#include "model.hpp"

namespace boomdamp::hmi {

class IpcClient {
 public:
  struct Options {
    std::string socket_path;
    std::string client_name = "boomdamp-hmi";
    std::string client_version = "0.1.0";
    double subscribe_rate_hz = ipc::kDefaultSubscribeRateHz;
    double backoff_min_s = 0.25;
    double backoff_max_s = 4.0;
    double hello_timeout_s = 3.0;
    std::size_t max_unsent_bytes = 1 << 20;  // a daemon that stops reading gets dropped
  };

  explicit IpcClient(Options options);
  IpcClient(const IpcClient&) = delete;
  IpcClient& operator=(const IpcClient&) = delete;
  ~IpcClient();

  void Poll(AppModel& model, double now_s);
  bool connected() const { return phase_ == Phase::kReady; }
  int fd() const { return fd_; }

 private:
  enum class Phase { kIdle, kHelloSent, kReady };

  void TryConnect(AppModel& model, double now_s);
  void Drop(AppModel& model, const std::string& reason, double now_s);
  void Queue(const nlohmann::json& msg);
  bool Flush(AppModel& model, double now_s);
  bool ReadAll(AppModel& model, double now_s);
  void Dispatch(AppModel& model, const nlohmann::json& msg, double now_s);
  void SendOutbox(AppModel& model);

  Options options_;
  Phase phase_ = Phase::kIdle;
  int fd_ = -1;
  ipc::FrameDecoder decoder_;
  std::string unsent_;
  double next_attempt_s_ = 0;
  double backoff_s_;
  double hello_sent_s_ = 0;
  std::int64_t next_private_id_;                // ids of the client's own commands (subscribe)
  std::map<std::int64_t, Command::Kind> sent_;  // model command id -> kind, for its reply
  struct PendingSession {
    SessionData data;
    std::int64_t command_id;
  };
  std::map<std::int64_t, PendingSession> sessions_;  // by command id
};

// Telemetry as the model takes it, from a telemetry message (exposed for tests).
Telemetry ParseTelemetry(const nlohmann::json& msg);
// The welcome's parameter table.
std::vector<ParamEntry> ParseParams(const nlohmann::json& welcome);
// The welcome's schedule points (none from a daemon without a schedule, or an older one).
std::vector<SchedulePointInfo> ParseSchedule(const nlohmann::json& welcome);
// The protocol message for a model command.
nlohmann::json CommandMessage(const Command& c);

}  // namespace boomdamp::hmi
