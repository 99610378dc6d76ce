#include "boomdamp/store/store.hpp"

#include <poll.h>
#include <pthread.h>
#include <sys/eventfd.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <ctime>
#include <deque>
#include <filesystem>
#include <initializer_list>
#include <string_view>
#include <vector>

#include "sqlite.hpp"

namespace boomdamp::store {

namespace {

std::uint64_t mono_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::uint64_t>(ts.tv_sec) * 1'000'000'000ULL +
         static_cast<std::uint64_t>(ts.tv_nsec);
}

double unix_now_s() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<double>(ts.tv_sec) + ts.tv_nsec * 1e-9;
}

void make_parent_dir(const std::string& path) {
  const std::filesystem::path dir = std::filesystem::path(path).parent_path();
  if (dir.empty()) return;
  std::error_code ec;
  if (std::filesystem::exists(dir, ec)) return;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw StoreError("cannot create " + dir.string() + ": " + ec.message());
  ::chmod(dir.c_str(), 0750);
}

sql::Db open_writer(const std::string& path, std::uint32_t busy_timeout_ms) {
  make_parent_dir(path);
  sql::Db db(path, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE, static_cast<int>(busy_timeout_ms));
  sql::configure_writer(db);
  sql::migrate(db);
  return db;
}

const char* state_text(int s) {
  return s < 0 ? nullptr : safety::state_name(static_cast<safety::State>(s));
}

constexpr const char* kInsertCommissioning =
    "INSERT INTO commissioning(session, t_s, wall_unix_s, kind, outcome, reason, who_uid, "
    "who_gid, who_pid, who_role, who_client, result_json, record_format, record) "
    "VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?)";

void write_commissioning_row(sql::Stmt& s, std::int64_t session, double t_s, double wall_unix_s,
                             const CommissioningRow& r) {
  s.bind(1, session).bind(2, t_s).bind(3, wall_unix_s).bind_text(4, r.kind);
  s.bind_text(5, r.outcome).bind_text_or_null(6, r.reason);
  if (r.who.present) {
    if (r.who.uid >= 0) s.bind(7, r.who.uid);
    if (r.who.gid >= 0) s.bind(8, r.who.gid);
    if (r.who.pid >= 0) s.bind(9, r.who.pid);
    s.bind_text(10, ipc::role_name(r.who.role)).bind_text_or_null(11, r.who.client);
  }
  s.bind_text(12, r.result_json.empty() ? std::string_view("{}") : r.result_json);
  if (!r.record_format.empty()) s.bind_text(13, r.record_format).bind_blob(14, r.record);
  s.run();
}

}  // namespace

void migrate_file(const std::string& path) { open_writer(path, 1000); }

std::int64_t write_commissioning_session(const std::string& path, const SessionMeta& meta,
                                         const std::vector<CommissioningRow>& rows) {
  sql::Db db = open_writer(path, 1000);
  db.exec("BEGIN IMMEDIATE");
  // A row's session time, from the session's monotonic start.
  const auto t_s_of = [&](const CommissioningRow& r) {
    return (static_cast<double>(r.t_ns) - static_cast<double>(meta.t0_mono_ns)) * 1e-9;
  };
  try {
    double end_s = meta.t0_unix_s;
    for (const CommissioningRow& r : rows) end_s = std::max(end_s, meta.t0_unix_s + t_s_of(r));
    sql::Stmt ins = db.prepare(
        "INSERT INTO sessions(started_unix_s, ended_unix_s, end_reason, daemon_version, "
        "config_file, config_hash, machine_id, last_seen_unix_s) "
        "VALUES (?, ?, 'clean', ?, ?, ?, ?, ?)");
    ins.bind(1, meta.t0_unix_s)
        .bind(2, end_s)
        .bind_text(3, meta.daemon_version)
        .bind_text(4, meta.config_file)
        .bind_text(5, meta.config_hash)
        .bind_text(6, meta.machine_id)
        .bind(7, end_s);
    ins.run();
    const std::int64_t session = db.last_insert_rowid();
    sql::Stmt s = db.prepare(kInsertCommissioning);
    for (const CommissioningRow& r : rows) {
      write_commissioning_row(s, session, t_s_of(r), meta.t0_unix_s + t_s_of(r), r);
    }
    db.exec("COMMIT");
    return session;
  } catch (const StoreError&) {
    db.exec("ROLLBACK");
    throw;
  }
}

// The writer thread's state: the connection, its statements and the rows not yet committed.
struct SessionStore::Impl {
  sql::Db db;
  sql::Stmt insert_event, insert_telemetry, insert_kpi, insert_commissioning, update_seen;
  std::int64_t session = 0;
  std::int64_t telemetry_seq = 0;
  std::deque<EventRow> events;
  std::deque<TelemetryRow> telemetry;
  std::deque<KpiRow> kpis;
  std::deque<std::unique_ptr<CommissioningRow>> commissioning;
  std::uint64_t popped_hub = 0, popped_ipc = 0;
  std::uint64_t overflow_dropped = 0;
  std::uint64_t rows_written = 0;
  std::uint64_t commits = 0;
  double last_commit_ms = 0;
  bool failing = false;
  std::string first_error;
  std::uint64_t failing_since_ns = 0;
  std::uint64_t dropped_at_failure = 0;
};

SessionStore::SessionStore(const daemon::StoreConfig& config, SessionMeta meta)
    : config_(config), meta_(std::move(meta)) {
  health_.enabled = config_.enabled;
  health_.path = config_.path;
}

SessionStore::~SessionStore() {
  stop();
  // Rows pushed after the writer's last drain (or with no writer at all) are still ours.
  CommissioningRow* row = nullptr;
  while (commissioning_.pop(row)) delete row;
}

void SessionStore::start() {
  if (!config_.enabled || thread_.joinable()) return;
  wake_fd_ = ::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
  thread_ = std::thread([this] {
    pthread_setname_np(pthread_self(), "boomdamp-store");
    run();
  });
}

void SessionStore::stop() {
  if (!thread_.joinable()) return;
  stop_.store(true);
  flush_soon();
  thread_.join();
  ::close(wake_fd_);
  wake_fd_ = -1;
}

std::optional<std::uint64_t> SessionStore::push_hub_event(const EventRow& e) noexcept {
  if (!config_.enabled) return std::nullopt;
  return hub_events_.push(e);
}
bool SessionStore::push_telemetry(const TelemetryRow& t) noexcept {
  return config_.enabled && telemetry_.push(t).has_value();
}
bool SessionStore::push_kpi(const KpiRow& k) noexcept {
  return config_.enabled && kpis_.push(k).has_value();
}
bool SessionStore::push_commissioning(std::unique_ptr<CommissioningRow> row) noexcept {
  if (!config_.enabled || !row) return false;
  // The table's CHECKs, here: a row that breaks them would fail its whole batch on every retry.
  const auto one_of = [](const std::string& v, std::initializer_list<std::string_view> names) {
    return std::find(names.begin(), names.end(), v) != names.end();
  };
  if (!one_of(row->kind, {"valve", "boom", "apply", "discard"}) ||
      !one_of(row->outcome, {"done", "aborted", "applied", "discarded"})) {
    return false;
  }
  if (!commissioning_.push(row.get())) return false;
  static_cast<void>(row.release());  // the writer's now (it deletes the row once committed)
  return true;
}
std::optional<std::uint64_t> SessionStore::push_ipc_event(const EventRow& e) noexcept {
  if (!config_.enabled) return std::nullopt;
  return ipc_events_.push(e);
}

void SessionStore::flush_soon() noexcept {
  if (wake_fd_ < 0) return;
  const std::uint64_t one = 1;
  [[maybe_unused]] const ssize_t n = ::write(wake_fd_, &one, sizeof one);
}

StoreHealth SessionStore::health() const {
  std::lock_guard lock(health_mutex_);
  StoreHealth h = health_;
  h.ok = ok_.load();
  h.session_id = session_id_.load();
  h.dropped += hub_events_.dropped() + ipc_events_.dropped() + telemetry_.dropped() +
               kpis_.dropped() + commissioning_.dropped();
  h.queue_high_water = std::max({hub_events_.high_water(), ipc_events_.high_water(),
                                 telemetry_.high_water(), kpis_.high_water()});
  h.telemetry_ring_high_water = telemetry_.high_water();
  h.telemetry_ring_capacity = kTelemetryRing;
  h.event_ring_high_water = std::max(hub_events_.high_water(), ipc_events_.high_water());
  h.event_ring_capacity = kEventRing;
  h.kpi_ring_high_water = kpis_.high_water();
  return h;
}

void SessionStore::set_failed(const std::string& error) {
  {
    std::lock_guard lock(health_mutex_);
    if (!ok_.load() && health_.error == error) return;
    health_.error = error;
  }
  ok_.store(false);
  health_gen_.fetch_add(1);
}

void SessionStore::set_ok() {
  if (ok_.load()) return;
  {
    std::lock_guard lock(health_mutex_);
    health_.error.clear();
  }
  ok_.store(true);
  health_gen_.fetch_add(1);
}

void SessionStore::run() {
  Impl im;
  const auto batch_ns = static_cast<std::uint64_t>(config_.batch_interval_ms) * 1'000'000ULL;
  std::uint64_t next_batch = mono_ns() + batch_ns;
  std::uint64_t next_open = 0;
  auto wall_of = [&](std::uint64_t t_ns) {
    return meta_.t0_unix_s +
           (static_cast<double>(t_ns) - static_cast<double>(meta_.t0_mono_ns)) * 1e-9;
  };
  auto t_s_of = [&](std::uint64_t t_ns) {
    return (static_cast<double>(t_ns) - static_cast<double>(meta_.t0_mono_ns)) * 1e-9;
  };
  auto store_event = [&](const char* kind, std::string_view reason, std::string_view detail) {
    EventRow e;
    e.t_ns = mono_ns();
    copy_text(e.kind, kind);
    copy_text(e.reason, reason);
    copy_text(e.detail, detail);
    im.events.push_back(e);
  };

  auto try_open = [&] {
    try {
      im.db = open_writer(config_.path, config_.busy_timeout_ms);
      // A daemon killed before stop() left its session open: it ended at its last commit.
      im.db.exec(
          "UPDATE sessions SET ended_unix_s = COALESCE(last_seen_unix_s, started_unix_s), "
          "end_reason = 'aborted' WHERE ended_unix_s IS NULL");
      sql::Stmt ins = im.db.prepare(
          "INSERT INTO sessions(started_unix_s, daemon_version, config_file, config_hash, "
          "machine_id, last_seen_unix_s) VALUES (?, ?, ?, ?, ?, ?)");
      ins.bind(1, meta_.t0_unix_s)
          .bind_text(2, meta_.daemon_version)
          .bind_text(3, meta_.config_file)
          .bind_text(4, meta_.config_hash)
          .bind_text(5, meta_.machine_id)
          .bind(6, meta_.t0_unix_s);
      ins.run();
      im.session = im.db.last_insert_rowid();
      im.insert_event = im.db.prepare(
          "INSERT INTO events(session, t_s, wall_unix_s, kind, state_from, state_to, fault, "
          "fault_code, request, reason, name, old_value, new_value, who_uid, who_gid, who_pid, "
          "who_role, who_client, detail) VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)");
      im.insert_telemetry = im.db.prepare(
          "INSERT INTO telemetry(session, seq, t_s, rod_force_N, piston_position_m, "
          "piston_velocity_m_s, v_set_m_s, valve_command, valve_enable, spring_base_m, state) "
          "VALUES (?,?,?,?,?,?,?,?,?,?,?)");
      im.insert_kpi = im.db.prepare(
          "INSERT INTO kpis(session, start_t_s, end_t_s, amplitude_start_N, amplitude_max_N, "
          "amplitude_end_N, decay_time_s, damping_ratio, estimates) VALUES (?,?,?,?,?,?,?,?,?)");
      im.insert_commissioning = im.db.prepare(kInsertCommissioning);
      im.update_seen = im.db.prepare("UPDATE sessions SET last_seen_unix_s = ? WHERE id = ?");
      session_id_.store(im.session);
      health_gen_.fetch_add(1);
      return true;
    } catch (const StoreError& e) {
      im.db.close();
      if (!im.failing) {
        im.failing = true;
        im.first_error = e.what();
        im.failing_since_ns = mono_ns();
      }
      set_failed(e.what());
      return false;
    }
  };

  auto drain = [&] {
    // At most one ring's worth each: a producer as fast as this loop must not keep it draining
    // (and the batch growing) forever.
    EventRow e;
    for (std::size_t n = 0; n < kEventRing && hub_events_.pop(e); ++n) {
      im.events.push_back(e);
      ++im.popped_hub;
    }
    for (std::size_t n = 0; n < kEventRing && ipc_events_.pop(e); ++n) {
      im.events.push_back(e);
      ++im.popped_ipc;
    }
    TelemetryRow t;
    for (std::size_t n = 0; n < kTelemetryRing && telemetry_.pop(t); ++n) im.telemetry.push_back(t);
    KpiRow k;
    for (std::size_t n = 0; n < kKpiRing && kpis_.pop(k); ++n) im.kpis.push_back(k);
    CommissioningRow* row = nullptr;
    for (std::size_t n = 0; n < kCommissioningRing && commissioning_.pop(row); ++n)
      im.commissioning.emplace_back(row);
    // Bounded memory while the file fails: telemetry goes first, the audit log last. A
    // commissioning record is a technician's minutes of work: it goes only when nothing else is
    // left to go, and at most kCommissioningRing of them are kept (a boom test's is ~1 MB).
    while (im.commissioning.size() > kCommissioningRing) {
      im.commissioning.pop_front();
      ++im.overflow_dropped;
    }
    while (im.events.size() + im.telemetry.size() + im.kpis.size() + im.commissioning.size() >
           config_.max_backlog_rows) {
      if (!im.telemetry.empty()) {
        im.telemetry.pop_front();
      } else if (!im.events.empty()) {
        im.events.pop_front();
      } else if (!im.kpis.empty()) {
        im.kpis.pop_front();
      } else {
        im.commissioning.pop_front();
      }
      ++im.overflow_dropped;
    }
  };

  auto commit = [&] {
    const std::uint64_t t_begin = mono_ns();
    // Events of both producers in time order, so that ids follow time as well.
    std::stable_sort(im.events.begin(), im.events.end(),
                     [](const EventRow& a, const EventRow& b) { return a.t_ns < b.t_ns; });
    std::int64_t seq = im.telemetry_seq;
    try {
      im.db.exec("BEGIN IMMEDIATE");
      for (const EventRow& e : im.events) {
        sql::Stmt& s = im.insert_event;
        s.bind(1, im.session).bind(2, t_s_of(e.t_ns)).bind(3, wall_of(e.t_ns)).bind_text(4, e.kind);
        if (const char* f = state_text(e.state_from)) s.bind_text(5, f);
        if (const char* t = state_text(e.state_to)) s.bind_text(6, t);
        if (e.fault_code != 0) {
          s.bind_text(7, safety::fault_name(static_cast<safety::Fault>(e.fault_code)));
          s.bind(8, static_cast<std::int64_t>(e.fault_code));
        }
        s.bind_text_or_null(9, e.request).bind_text_or_null(10, e.reason);
        s.bind_text_or_null(11, e.name);
        if (e.has_values) s.bind_real_or_null(12, e.old_value).bind_real_or_null(13, e.new_value);
        if (e.who.present) {
          if (e.who.uid >= 0) s.bind(14, e.who.uid);
          if (e.who.gid >= 0) s.bind(15, e.who.gid);
          if (e.who.pid >= 0) s.bind(16, e.who.pid);
          s.bind_text(17, ipc::role_name(e.who.role)).bind_text_or_null(18, e.who.client);
        }
        s.bind_text_or_null(19, e.detail);
        s.run();
      }
      for (const TelemetryRow& t : im.telemetry) {
        sql::Stmt& s = im.insert_telemetry;
        s.bind(1, im.session)
            .bind(2, ++seq)
            .bind(3, t_s_of(t.t_ns))
            .bind_real_or_null(4, t.rod_force_N)
            .bind_real_or_null(5, t.piston_position_m)
            .bind_real_or_null(6, t.piston_velocity_m_s)
            .bind_real_or_null(7, t.v_set_m_s)
            .bind_real_or_null(8, t.valve_command)
            .bind(9, t.valve_enable ? 1 : 0)
            .bind_real_or_null(10, t.spring_base_m)
            .bind_text(11, safety::state_name(static_cast<safety::State>(t.state)));
        s.run();
      }
      for (const KpiRow& k : im.kpis) {
        sql::Stmt& s = im.insert_kpi;
        s.bind(1, im.session)
            .bind(2, t_s_of(k.start_ns))
            .bind(3, t_s_of(k.end_ns))
            .bind_real_or_null(4, k.amplitude_start_N)
            .bind_real_or_null(5, k.amplitude_max_N)
            .bind_real_or_null(6, k.amplitude_end_N)
            .bind_real_or_null(7, k.decay_time_s)
            .bind_real_or_null(8, k.damping_ratio)
            .bind(9, static_cast<std::int64_t>(k.estimates));
        s.run();
      }
      for (const auto& r : im.commissioning) {
        write_commissioning_row(im.insert_commissioning, im.session, t_s_of(r->t_ns),
                                wall_of(r->t_ns), *r);
      }
      im.update_seen.bind(1, unix_now_s()).bind(2, im.session);
      im.update_seen.run();
      im.db.exec("COMMIT");
    } catch (const StoreError& e) {
      try {
        im.db.exec("ROLLBACK");
      } catch (const StoreError&) {
        // No transaction to roll back (BEGIN itself failed): nothing to undo.
      }
      if (!im.failing) {
        im.failing = true;
        im.first_error = e.what();
        im.failing_since_ns = mono_ns();
        im.dropped_at_failure = im.overflow_dropped;
      }
      set_failed(e.what());
      return;
    }
    im.telemetry_seq = seq;
    im.rows_written +=
        im.events.size() + im.telemetry.size() + im.kpis.size() + im.commissioning.size();
    im.events.clear();
    im.telemetry.clear();
    im.kpis.clear();
    im.commissioning.clear();
    committed_hub_.store(im.popped_hub);
    committed_ipc_.store(im.popped_ipc);
    ++im.commits;
    im.last_commit_ms = static_cast<double>(mono_ns() - t_begin) * 1e-6;
    {
      std::lock_guard lock(health_mutex_);
      health_.rows_written = im.rows_written;
      health_.dropped = im.overflow_dropped;
      health_.backlog = 0;
      health_.commits = im.commits;
      health_.last_commit_ms = im.last_commit_ms;
    }
    if (im.failing) {
      // Recovered: say in the log itself what happened while it could not be written.
      im.failing = false;
      const double gap_s = static_cast<double>(mono_ns() - im.failing_since_ns) * 1e-9;
      char detail[96];
      std::snprintf(detail, sizeof detail, "for %.1f s", gap_s);
      store_event("store_error", im.first_error, detail);
      std::snprintf(detail, sizeof detail, "dropped %llu rows",
                    static_cast<unsigned long long>(im.overflow_dropped - im.dropped_at_failure));
      store_event("store_recovered", "", detail);
      set_ok();
    }
    if (notify_fd_ >= 0) {
      const std::uint64_t one = 1;
      [[maybe_unused]] const ssize_t n = ::write(notify_fd_, &one, sizeof one);
    }
  };

  for (;;) {
    const std::uint64_t now = mono_ns();
    const int timeout_ms =
        next_batch > now ? static_cast<int>((next_batch - now) / 1'000'000ULL) + 1 : 0;
    pollfd p{wake_fd_, POLLIN, 0};
    const int rc = ::poll(&p, 1, timeout_ms);
    bool urgent = false;
    if (rc > 0) {
      std::uint64_t v = 0;
      [[maybe_unused]] const ssize_t n = ::read(wake_fd_, &v, sizeof v);
      urgent = true;
    }
    const bool stopping = stop_.load();
    const std::uint64_t t = mono_ns();
    // While failing, a wake-up does not bring the retry forward: each failed attempt may have
    // waited busy_timeout_ms already.
    if ((!urgent || im.failing) && t < next_batch && !stopping) continue;
    if (!im.db.is_open() && t >= next_open) {
      if (!try_open()) next_open = t + 2'000'000'000ULL;
    }
    drain();
    if (im.db.is_open() && (!im.events.empty() || !im.telemetry.empty() || !im.kpis.empty() ||
                            !im.commissioning.empty() || (stopping && !im.failing))) {
      commit();
    }
    if (im.failing || !im.db.is_open()) {
      std::lock_guard lock(health_mutex_);
      health_.backlog =
          im.events.size() + im.telemetry.size() + im.kpis.size() + im.commissioning.size();
      health_.dropped = im.overflow_dropped;
    }
    next_batch = mono_ns() + batch_ns;
    if (stopping) break;
  }
  if (im.db.is_open() && !im.failing) {
    try {
      sql::Stmt end = im.db.prepare(
          "UPDATE sessions SET ended_unix_s = ?, end_reason = 'clean', last_seen_unix_s = ? "
          "WHERE id = ?");
      const double now_s = unix_now_s();
      end.bind(1, now_s).bind(2, now_s).bind(3, im.session);
      end.run();
    } catch (const StoreError& e) {
      set_failed(e.what());
    }
  }
  // Statements before the connection: sqlite3_close_v2 would otherwise keep it as a zombie.
  im.insert_event = {};
  im.insert_telemetry = {};
  im.insert_kpi = {};
  im.insert_commissioning = {};
  im.update_seen = {};
  im.db.close();
}

}  // namespace boomdamp::store
