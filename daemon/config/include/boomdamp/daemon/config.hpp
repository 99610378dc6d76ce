// The daemon's config file (assets/config/boomdampd.toml): every key validated; an unknown key, a
// wrong type or a value out of range is one clear line naming the key, and nothing starts. The
// lockstep simulator reads the very same file, so a run in simulation uses the parameters the
// machine would.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "boomdamp/control/params.hpp"
#include "boomdamp/safety/supervisor.hpp"
#include "boomdamp/safety/watchdog.hpp"

namespace boomdamp::daemon {

struct LoopConfig {
  double rate_hz = 500;  // control loop; every sensor and command message runs at this rate
  int rt_priority = 80;  // SCHED_FIFO priority when permitted (1..99)
  // Pin the RT thread to this CPU, -1 = no pinning; the daemon's other threads then keep off it.
  int cpu = -1;
  bool lock_memory = true;  // mlockall + prefaulted stack when permitted
  // The deadlines locked to the cylinder frames' arrival (loop/phase_lock.hpp): the loop wakes
  // phase_lock_lag_us after each CYL_STATE frame, nudging a deadline by at most
  // phase_lock_max_step_us a cycle; false: free-running on the daemon's clock.
  bool phase_lock = true;
  double phase_lock_lag_us = 200;
  double phase_lock_max_step_us = 50;
};

struct BusConfig {
  std::string url = "udp:239.255.42.1:42000";  // socketcan:can0 on a machine
};

struct TelemetryConfig {
  double rate_hz = 100;  // samples handed from the RT thread to the writers
};

// [ipc]: the HMI / boomdampctl socket (shared/ipc/include/boomdamp/ipc/protocol.hpp).
struct IpcConfig {
  // Empty in the file: ipc::default_socket_path() ($RUNTIME_DIRECTORY, $XDG_RUNTIME_DIR/boomdamp,
  // /run/boomdamp). Always resolved after loading.
  std::string socket_path;
  // Group of the socket and its directory (0660 / 0750). Empty: the first group of
  // operator_groups that exists on this machine (else the daemon's own group).
  std::string socket_group;
  // Roles from the peer's credentials. Technician wins over operator. A group that does not exist
  // on this machine is ignored (with a warning at start), so one config serves every machine.
  std::vector<std::string> operator_groups{"boomdamp"};
  std::vector<std::string> technician_groups{"boomdamp-tech"};
  std::vector<std::int64_t> operator_uids{};
  std::vector<std::int64_t> technician_uids{0};  // root is a technician
  int max_clients = 16;
  // Per-client send queue. Full: telemetry for that client is skipped (and counted); still full
  // after client_stuck_timeout_ms: the client is dropped. Replies are never skipped.
  std::size_t client_queue_bytes = std::size_t{256} * 1024;
  std::uint32_t client_stuck_timeout_ms = 2000;
  // Optional TCP listener, "HOST:PORT" ("" = off). Loopback only unless tcp_allow_remote. Needs
  // tcp_token (>= 16 characters) in the hello; the role of every TCP client is tcp_role.
  std::string tcp_listen;
  bool tcp_allow_remote = false;
  std::string tcp_token;
  std::string tcp_role = "operator";  // "operator" | "technician"
};

// [store]: the SQLite session store (daemon/store/include/boomdamp/store/store.hpp).
struct StoreConfig {
  bool enabled = true;
  // Empty in the file: default_store_path(). Always resolved after loading.
  std::string path;
  std::string machine_id;                 // plant / machine identifier written into every session
  double telemetry_rate_hz = 100;         // telemetry rows per second, <= telemetry.rate_hz
  std::uint32_t batch_interval_ms = 100;  // one transaction per interval
  std::uint32_t busy_timeout_ms = 200;    // SQLite busy_timeout; longer blocks the writer thread
  // Rows kept in memory while the database fails (locked, full, read-only); beyond this the
  // oldest are dropped and counted.
  std::size_t max_backlog_rows = 60000;
};

struct DaemonConfig {
  std::string file;
  LoopConfig loop;
  BusConfig bus;
  TelemetryConfig telemetry;
  control::ControllerParams controller;
  safety::WatchdogConfig watchdog;
  safety::SupervisorConfig supervisor;
  IpcConfig ipc;
  StoreConfig store;
  // [[schedule.point]]'s names, index by index with controller.schedule.points ("" where a point
  // has none): for the technician's screen and `status`; the loop needs only the numbers.
  std::vector<std::string> schedule_names;
  // FNV-1a 64 of the config file's bytes, "fnv1a64:%016x": which config a session ran with.
  std::string file_hash;
};

// Throws boomdamp::ConfigError.
DaemonConfig load_daemon_config(const std::string& path);
// The same from text in memory (fuzz targets, tests); `name` stands for the file in messages and
// in DaemonConfig::file, and file_hash is the text's.
DaemonConfig parse_daemon_config(std::string_view text, const std::string& name);
// The default config: the repository's assets/config/boomdampd.toml for binaries running from
// the build tree's bin/ directory, /etc/boomdamp/boomdampd.toml for every other location (an
// installed binary). Decided at run time from /proc/self/exe, so that `cmake --install` and the
// .deb ship the very binaries that were tested.
std::string default_config_path();
// $STATE_DIRECTORY/sessions.db (systemd StateDirectory=), else
// $XDG_STATE_HOME/boomdamp/sessions.db, else ~/.local/state/boomdamp/sessions.db for a user
// other than root, else /var/lib/boomdamp/sessions.db.
std::string default_store_path();
// The [watchdog] keys as a Markdown table (key, default, range, why) from
// safety::kWatchdogThresholds: `boomdampd --watchdog-thresholds`, for the docs.
std::string watchdog_thresholds_markdown();
// FNV-1a, 64 bit: cheap, stable, enough to tell two config files apart (not a security hash).
std::uint64_t fnv1a64(std::string_view bytes) noexcept;

}  // namespace boomdamp::daemon
