// boomdampd's IPC server: the protocol of shared/ipc/include/boomdamp/ipc/protocol.hpp on a Unix
// socket (and optionally TCP), run by one thread of its own — never the RT thread.
//
// The parts, each tested alone (tests/ipc): command.hpp decides what a command asks (pure),
// pending.hpp holds the replies that wait, connection.hpp is one client's socket and send queue,
// telemetry_json.hpp writes the telemetry, status.hpp the status. This thread carries it out.
//
// Inputs. damping and ack become loop::LoopRequests with an id of this server's in the loop's
// request queue (an SPSC ring); the loop answers each id with the supervisor's outcome, which the
// hub brings back after the events of that cycle. Jog, heartbeats and parameters are writes of
// loop::Requests (atomics; parameters as a whole set through Requests::params + params_pending,
// taken by the RT thread at a cycle boundary). The hub (the thread draining the RT loop's rings)
// pushes telemetry, supervisor events and outcomes into an SPSC ring; nothing here ever waits for
// a client or for the hub.
//
// Outputs. Each client has a bounded send queue: when it is full, telemetry for that client is
// skipped (and counted); if it stays full for client_stuck_timeout_ms the client is dropped. A
// slow or dead client therefore costs the loop nothing and the other clients nothing.
//
// Acknowledged means stored: a reply to damping / ack / set / set_param (or a refusal of any
// command) waits — without blocking the thread — until (1) the control loop has answered the
// request (its outcome by id: accepted with the new state, or refused with the supervisor's
// reason) and (2) the session store has committed the command's audit event and every event the
// hub had pushed by then. If the store is failing or takes longer than 2 s the reply
// goes out with "persisted": false.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "boomdamp/hub/hub.hpp"
#include "boomdamp/hub/kpi.hpp"
#include "boomdamp/loop/daemon_loop.hpp"
#include "boomdamp/rt/spsc_ring.hpp"
#include "boomdamp/server/roles.hpp"
#include "boomdamp/store/records.hpp"
#include "boomdamp/store/store.hpp"

namespace boomdamp::server {

// What the hub hands to the IPC thread.
struct HubItem {
  enum class Kind : std::uint8_t { kTelemetry, kEvent, kOutcome };
  Kind kind = Kind::kTelemetry;
  // kTelemetry
  loop::TelemetrySample sample;  // with its cycle's active faults (sample.faults)
  hub::Kpi kpi;
  std::uint64_t wake_p50_ns = 0, wake_p99_ns = 0;  // over the last second of samples
  // kEvent
  store::EventRow event;
  // kOutcome: the loop's answer to one request (by id); every event of the cycle that took it
  // was pushed before this item, and the hub had pushed `store_events` events to the store by then.
  loop::RequestOutcome outcome;
  std::uint64_t store_events = 0;
};

struct ServerStats {
  std::uint64_t clients_accepted = 0, clients_refused = 0, clients_dropped = 0;
  std::uint64_t telemetry_sent = 0, telemetry_skipped = 0;
  std::uint64_t commands = 0, commands_refused = 0, protocol_errors = 0;
};

class IpcServer {
 public:
  static constexpr std::size_t kHubRing = 4096;

  IpcServer(const daemon::DaemonConfig& config, loop::DaemonLoop& loop, store::SessionStore& store,
            std::uint64_t t0_ns, std::string daemon_version);
  ~IpcServer();
  IpcServer(const IpcServer&) = delete;
  IpcServer& operator=(const IpcServer&) = delete;

  // Resolves roles, creates the socket directory (0750) and socket (0660, socket group), removes a
  // stale socket (only when nobody answers on it), opens the TCP listener if configured. Throws
  // std::runtime_error with one line ("another boomdampd is serving on PATH").
  void listen();
  void start();
  // Closes every client and listener and removes the socket file. Joins the thread.
  void stop();

  // Hub thread only: queue an item (false + counted when full), then wake the IPC thread once.
  bool push(const HubItem& item) noexcept { return hub_.push(item); }
  void notify() noexcept;

  // Warnings for the daemon's log (groups that do not exist, socket ownership).
  const std::vector<std::string>& warnings() const { return warnings_; }
  ServerStats stats() const;
  std::uint64_t hub_dropped() const noexcept { return hub_.dropped(); }
  const std::string& socket_path() const { return config_.ipc.socket_path; }

 private:
  struct Impl;
  void run();

  daemon::DaemonConfig config_;
  loop::DaemonLoop& loop_;
  store::SessionStore& store_;
  std::uint64_t t0_ns_;
  std::string version_;
  RoleMap roles_;
  std::vector<std::string> warnings_;
  rt::SpscRing<HubItem, kHubRing> hub_;
  int wake_fd_ = -1;
  int unix_fd_ = -1, tcp_fd_ = -1;
  std::atomic<bool> stop_{false};
  std::thread thread_;
  std::unique_ptr<Impl> impl_;
};

// The hub's sink into the server: telemetry (with its KPIs and active faults), events and the
// loop's outcomes as HubItems; an outcome carries how many events the hub had handed the store
// by then, so that its reply waits for them to be committed.
class IpcSink final : public hub::Sink {
 public:
  IpcSink(IpcServer& ipc, store::SessionStore& store) : ipc_(ipc), store_(store) {}
  void on_event(const loop::LoggedEvent& e, const store::EventRow& row) override;
  void on_telemetry(const hub::TelemetryItem& item) override;
  void on_outcome(const loop::RequestOutcome& outcome) override;
  void flush() override { ipc_.notify(); }

 private:
  IpcServer& ipc_;
  store::SessionStore& store_;
};

}  // namespace boomdamp::server
