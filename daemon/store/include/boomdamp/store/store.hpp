// The session store: one SQLite file holding every run of boomdampd as a session, with its audit
// log (events), its telemetry at [store] telemetry_rate_hz and the KPIs of every damping episode.
//
// Threads. The writer thread owns the write connection. Producers never wait on it: the hub (the
// thread that drains the RT loop's rings) and the IPC thread each push fixed-size records into
// their own preallocated SPSC rings; a full ring drops the record and counts it. The writer
// drains the rings into one transaction per batch_interval_ms (or at once after flush_soon()).
//
// Durability. WAL with synchronous=NORMAL: a committed transaction survives the daemon being
// killed (-9) — it is in the WAL file, and the next open replays it; after a power loss the last
// transactions may be lost (NORMAL does not fsync every commit), never the file's integrity.
// "Acknowledged means stored": every record pushed gets a sequence number per ring, and
// committed_hub_events()/committed_ipc_events() say how far the writer has committed; the IPC
// thread sends a command's reply only once the events it caused are committed (server.hpp).
//
// Failure. The database locked (busy_timeout), full or unwritable: the batch is rolled back and
// kept in memory (up to max_backlog_rows, then the oldest telemetry is dropped first), health()
// says ok = false with SQLite's message, and the writer retries every batch interval. Control is
// never affected. On recovery a store_error and a store_recovered event are written.
//
// Sessions. Opening the file closes every session still open — left by a daemon that was killed —
// as end_reason 'aborted' at its last committed batch; stop() ends ours as 'clean'.
//
// Schema (PRAGMA user_version = kSchemaVersion; migrations in store.cpp, applied in order):
//   sessions(id, started_unix_s, ended_unix_s, end_reason 'clean'|'aborted', daemon_version,
//            config_file, config_hash, machine_id, last_seen_unix_s)
//   events(id, session, t_s, wall_unix_s, kind, state_from, state_to, fault, fault_code, request,
//          reason, name, old_value, new_value, who_uid, who_gid, who_pid, who_role, who_client,
//          detail)
//   telemetry(session, seq, t_s, rod_force_N, piston_position_m, piston_velocity_m_s, v_set_m_s,
//             valve_command, valve_enable, spring_base_m, state)
//   kpis(id, session, start_t_s, end_t_s, amplitude_start_N, amplitude_max_N, amplitude_end_N,
//        decay_time_s, damping_ratio, estimates)
//   commissioning(id, session, t_s, wall_unix_s, kind, outcome, reason, who_uid, who_gid,
//                 who_pid, who_role, who_client, result_json, record_format, record BLOB)
//                 (schema 2: issue 17's record - figures, fit, suggestion, raw samples, who)
// t_s: seconds since the daemon started (CLOCK_MONOTONIC), the clock of the IPC telemetry.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "boomdamp/daemon/config.hpp"
#include "boomdamp/rt/spsc_ring.hpp"
#include "boomdamp/store/records.hpp"

namespace boomdamp::store {

inline constexpr int kSchemaVersion = 2;

class StoreError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct SessionMeta {
  std::string daemon_version, config_file, config_hash, machine_id;
  std::uint64_t t0_mono_ns = 0;  // the daemon's start (t_s = 0)
  double t0_unix_s = 0;          // the same instant on the wall clock
};

struct StoreHealth {
  bool enabled = false;
  bool ok = true;     // false while the database cannot be opened or written
  std::string error;  // SQLite's message of the last failure ("" when ok)
  std::string path;
  std::int64_t session_id = 0;  // 0 until the file is open
  std::uint64_t rows_written = 0;
  std::uint64_t dropped = 0;         // rings full + backlog overflow
  std::size_t backlog = 0;           // rows waiting for a successful commit
  std::size_t queue_high_water = 0;  // the fullest ring's high-water mark (records)
  // Per ring: the most records it held at once since start (written by the producer with relaxed
  // atomics, so reading it costs the hub and the RT path nothing), against its capacity.
  std::size_t telemetry_ring_high_water = 0;
  std::size_t telemetry_ring_capacity = 0;
  std::size_t event_ring_high_water = 0;  // the hub's and the IPC thread's rings, the fuller
  std::size_t event_ring_capacity = 0;
  std::size_t kpi_ring_high_water = 0;
  std::uint64_t commits = 0;
  double last_commit_ms = 0;  // duration of the last transaction
};

// Sequence-numbered SPSC ring: push() returns the record's number (1, 2, ...) or nullopt when
// full.
template <class T, std::size_t N>
class SeqRing {
 public:
  std::optional<std::uint64_t> push(const T& item) noexcept {
    if (!ring_.push(item)) return std::nullopt;
    return pushed_.fetch_add(1, std::memory_order_relaxed) + 1;
  }
  bool pop(T& out) noexcept { return ring_.pop(out); }
  std::uint64_t dropped() const noexcept { return ring_.dropped(); }
  std::size_t high_water() const noexcept { return ring_.high_water(); }
  std::uint64_t pushed() const noexcept { return pushed_.load(std::memory_order_relaxed); }

 private:
  rt::SpscRing<T, N> ring_;
  std::atomic<std::uint64_t> pushed_{0};
};

class SessionStore {
 public:
  static constexpr std::size_t kTelemetryRing = 8192;  // 80 s at 100 Hz
  static constexpr std::size_t kEventRing = 2048;
  static constexpr std::size_t kKpiRing = 64;
  static constexpr std::size_t kCommissioningRing = 16;

  SessionStore(const daemon::StoreConfig& config, SessionMeta meta);
  ~SessionStore();
  SessionStore(const SessionStore&) = delete;
  SessionStore& operator=(const SessionStore&) = delete;

  // Starts the writer thread (which opens the file; failures show in health()). No-op when
  // [store] enabled = false.
  void start();
  // Commits what is queued, ends the session 'clean', joins the writer. Call after the producers
  // have pushed their last records.
  void stop();

  // Hub thread only.
  std::optional<std::uint64_t> push_hub_event(const EventRow& e) noexcept;
  bool push_telemetry(const TelemetryRow& t) noexcept;
  bool push_kpi(const KpiRow& k) noexcept;
  std::uint64_t hub_events_pushed() const noexcept { return hub_events_.pushed(); }
  // IPC thread only.
  std::optional<std::uint64_t> push_ipc_event(const EventRow& e) noexcept;
  // IPC thread only: the row is the writer's from here (false: the ring was full, it is
  // dropped and counted like any other row; or its kind or outcome is none the table takes).
  bool push_commissioning(std::unique_ptr<CommissioningRow> row) noexcept;
  // Any thread: commit what is queued now instead of at the next batch interval.
  void flush_soon() noexcept;

  std::uint64_t committed_hub_events() const noexcept { return committed_hub_.load(); }
  std::uint64_t committed_ipc_events() const noexcept { return committed_ipc_.load(); }
  // Cheap: a counter that changes whenever health() changes (ok/error/session).
  std::uint64_t health_generation() const noexcept { return health_gen_.load(); }
  bool ok() const noexcept { return ok_.load(); }
  bool enabled() const noexcept { return config_.enabled; }
  std::int64_t session_id() const noexcept { return session_id_.load(); }
  StoreHealth health() const;
  const std::string& path() const noexcept { return config_.path; }
  // An eventfd written (+1) after every commit, so the IPC thread can send waiting replies.
  void set_commit_notify_fd(int fd) noexcept { notify_fd_ = fd; }

 private:
  struct Impl;
  void run();
  void set_failed(const std::string& error);
  void set_ok();

  daemon::StoreConfig config_;
  SessionMeta meta_;
  SeqRing<EventRow, kEventRing> hub_events_;
  SeqRing<EventRow, kEventRing> ipc_events_;
  SeqRing<TelemetryRow, kTelemetryRing> telemetry_;
  SeqRing<KpiRow, kKpiRing> kpis_;
  SeqRing<CommissioningRow*, kCommissioningRing> commissioning_;
  std::atomic<std::uint64_t> committed_hub_{0}, committed_ipc_{0};
  std::atomic<std::uint64_t> health_gen_{0};
  std::atomic<bool> ok_{true};
  std::atomic<std::int64_t> session_id_{0};
  std::atomic<bool> stop_{false};
  int wake_fd_ = -1;
  int notify_fd_ = -1;
  std::thread thread_;
  mutable std::mutex health_mutex_;
  StoreHealth health_;  // guarded by health_mutex_
};

// Opens (creating if needed, with its directory 0750) and migrates a store file, then closes it.
// For tools and tests; the writer does the same on start. Throws StoreError.
void migrate_file(const std::string& path);

// For tools that are not the daemon (`boomdamp-sim commission --db`): appends one ended session
// with these commissioning rows (t_ns counted from meta.t0_mono_ns) in one transaction, through
// the writer's own statement. Returns the session's id. Throws StoreError.
std::int64_t write_commissioning_session(const std::string& path, const SessionMeta& meta,
                                         const std::vector<CommissioningRow>& rows);

}  // namespace boomdamp::store
