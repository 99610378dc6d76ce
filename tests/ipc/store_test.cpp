// The session store against real SQLite files: schema and migration, a session's life, a killed
// writer's session closed as aborted, commit sequence numbers, a locked and an unwritable file,
// full rings, and the writer's throughput.
#include "boomdamp/store/store.hpp"

#include <gtest/gtest.h>
#include <sqlite3.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <thread>

#include "boomdamp/store/reader.hpp"

using namespace boomdamp::store;
using nlohmann::json;

namespace {

std::uint64_t mono_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::uint64_t>(ts.tv_sec) * 1'000'000'000ULL +
         static_cast<std::uint64_t>(ts.tv_nsec);
}

bool eventually(const std::function<bool()>& f, double timeout_s = 5) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (std::chrono::steady_clock::now() < end) {
    if (f()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return f();
}

class TempDir {
 public:
  TempDir() {
    char tmpl[] = "/tmp/boomdamp-store-test-XXXXXX";
    path_ = ::mkdtemp(tmpl);
  }
  ~TempDir() { std::filesystem::remove_all(path_); }
  std::string file(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

// Direct SQL on the file, independent of the store's own reader.
struct Sql {
  explicit Sql(const std::string& path) { EXPECT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK); }
  ~Sql() { sqlite3_close(db); }
  std::string text(const std::string& q) {
    sqlite3_stmt* s = nullptr;
    EXPECT_EQ(sqlite3_prepare_v2(db, q.c_str(), -1, &s, nullptr), SQLITE_OK) << sqlite3_errmsg(db);
    std::string out;
    if (sqlite3_step(s) == SQLITE_ROW && sqlite3_column_text(s, 0)) {
      out = reinterpret_cast<const char*>(sqlite3_column_text(s, 0));
    }
    sqlite3_finalize(s);
    return out;
  }
  long long num(const std::string& q) { return std::atoll(text(q).c_str()); }
  int exec(const std::string& q) { return sqlite3_exec(db, q.c_str(), nullptr, nullptr, nullptr); }
  sqlite3* db = nullptr;
};

boomdamp::daemon::StoreConfig config(const std::string& path) {
  boomdamp::daemon::StoreConfig c;
  c.path = path;
  c.batch_interval_ms = 20;
  c.busy_timeout_ms = 50;
  return c;
}

SessionMeta meta(const char* machine = "pump-7") {
  return {
      "0.1.0-test", "/etc/boomdamp/boomdampd.toml", "fnv1a64:0123456789abcdef", machine, mono_ns(),
      1.7e9};
}

EventRow event(const char* kind, std::uint64_t t_ns) {
  EventRow e;
  e.t_ns = t_ns;
  copy_text(e.kind, kind);
  return e;
}

TelemetryRow telemetry(std::uint64_t t_ns, double force_N) {
  TelemetryRow t;
  t.t_ns = t_ns;
  t.rod_force_N = force_N;
  t.state = 1;
  return t;
}

}  // namespace

TEST(Store, CreatesTheSchemaInWalMode) {
  TempDir d;
  const std::string db = d.file("sub/dir/sessions.db");  // directories are created
  migrate_file(db);
  Sql s(db);
  EXPECT_EQ(s.num("PRAGMA user_version"), kSchemaVersion);
  EXPECT_EQ(s.text("PRAGMA journal_mode"), "wal");
  for (const char* t : {"sessions", "events", "telemetry", "kpis", "commissioning"}) {
    EXPECT_EQ(
        s.num(std::string("SELECT COUNT(*) FROM sqlite_master WHERE type='table' AND name='") + t +
              "'"),
        1)
        << t;
  }
  EXPECT_EQ(std::filesystem::status(d.file("sub/dir")).permissions() & std::filesystem::perms::all,
            std::filesystem::perms(0750));
  migrate_file(db);  // idempotent
  EXPECT_EQ(s.num("PRAGMA user_version"), kSchemaVersion);
}

TEST(Store, AFileOfSchemaOneGetsTheCommissioningTableAndKeepsItsRows) {
  TempDir d;
  const std::string db = d.file("s.db");
  migrate_file(db);
  {
    // What the first daemon left: schema 1, a session, no commissioning table.
    Sql s(db);
    ASSERT_EQ(s.exec("DROP TABLE commissioning; PRAGMA user_version = 1; INSERT INTO "
                     "sessions(started_unix_s, daemon_version, config_file, config_hash, "
                     "machine_id) VALUES (1.7e9, '0.1', 'c.toml', 'h', 'pump-1')"),
              SQLITE_OK);
  }
  migrate_file(db);
  Sql s(db);
  EXPECT_EQ(s.num("PRAGMA user_version"), 2);
  EXPECT_EQ(s.num("SELECT COUNT(*) FROM sessions WHERE machine_id = 'pump-1'"), 1);
  EXPECT_EQ(s.num("SELECT COUNT(*) FROM commissioning"), 0);
}

static CommissioningRow commissioning_row(const char* kind, const char* outcome, std::uint64_t t_ns,
                                          std::size_t record_bytes) {
  CommissioningRow r;
  r.t_ns = t_ns;
  r.kind = kind;
  r.outcome = outcome;
  r.who.present = true;
  r.who.uid = 1000;
  r.who.role = boomdamp::ipc::Role::kTechnician;
  copy_text(r.who.client, "boomdampctl");
  r.result_json = std::string(R"({"kind":")") + kind + R"("})";
  if (record_bytes > 0) {
    r.record_format = "f64le t_s";
    r.record.resize(record_bytes);
    for (std::size_t i = 0; i < record_bytes; ++i) r.record[i] = static_cast<std::uint8_t>(i);
  }
  return r;
}

TEST(Store, CommissioningRecordsAreStoredWholeWithWhoAndTheirRawRecord) {
  TempDir d;
  const std::string db = d.file("s.db");
  const SessionMeta m = meta();
  {
    SessionStore st(config(db), m);
    st.start();
    ASSERT_TRUE(eventually([&] { return st.session_id() > 0; }));
    // A boom test's record is ~1 MB: it goes through as one row, byte for byte.
    ASSERT_TRUE(st.push_commissioning(std::make_unique<CommissioningRow>(
        commissioning_row("boom", "done", m.t0_mono_ns + 3'000'000'000ULL, 1'000'008))));
    CommissioningRow aborted =
        commissioning_row("valve", "aborted", m.t0_mono_ns + 1'000'000'000ULL, 72);
    aborted.reason = "hold_to_run_released";
    ASSERT_TRUE(st.push_commissioning(std::make_unique<CommissioningRow>(aborted)));
    ASSERT_TRUE(st.push_commissioning(std::make_unique<CommissioningRow>(
        commissioning_row("apply", "applied", m.t0_mono_ns + 4'000'000'000ULL, 0))));
    ASSERT_FALSE(st.push_commissioning(nullptr));
    // A kind the table would refuse is refused here, not left to fail every batch.
    ASSERT_FALSE(st.push_commissioning(
        std::make_unique<CommissioningRow>(commissioning_row("knock", "done", m.t0_mono_ns, 0))));
    ASSERT_TRUE(eventually([&] { return st.health().rows_written >= 3; }));
    st.stop();
  }
  Sql s(db);
  EXPECT_EQ(s.num("SELECT COUNT(*) FROM commissioning"), 3);
  EXPECT_EQ(s.text("SELECT group_concat(kind || ':' || outcome, ',') FROM (SELECT kind, outcome "
                   "FROM commissioning ORDER BY t_s)"),
            "valve:aborted,boom:done,apply:applied");
  EXPECT_EQ(s.num("SELECT length(record) FROM commissioning WHERE kind = 'boom'"), 1'000'008);
  // Byte for byte: byte 1,000,000 (0-based) is 1,000,000 mod 256.
  EXPECT_EQ(s.text("SELECT hex(substr(record, 1000001, 1)) FROM commissioning WHERE kind = 'boom'"),
            "40");  // 1'000'000 % 256 = 64
  EXPECT_EQ(s.text("SELECT reason FROM commissioning WHERE kind = 'valve'"),
            "hold_to_run_released");
  EXPECT_EQ(s.text("SELECT who_role || ' ' || who_uid || ' ' || who_client FROM commissioning "
                   "WHERE kind = 'boom'"),
            "technician 1000 boomdampctl");
  EXPECT_EQ(s.text("SELECT record IS NULL AND record_format IS NULL FROM commissioning WHERE "
                   "kind = 'apply'"),
            "1");
  EXPECT_NEAR(std::atof(s.text("SELECT t_s FROM commissioning WHERE kind = 'boom'").c_str()), 3.0,
              1e-6);
  EXPECT_EQ(s.text("SELECT result_json FROM commissioning WHERE kind = 'boom'"),
            R"({"kind":"boom"})");
}

TEST(Store, ACommissioningSessionWrittenByATool) {
  TempDir d;
  const std::string db = d.file("s.db");
  SessionMeta m = meta("sim:default.toml");
  m.t0_mono_ns = 0;
  m.t0_unix_s = 0;
  const std::vector<CommissioningRow> rows = {
      commissioning_row("valve", "done", 26'000'000'000ULL, 144),
      commissioning_row("boom", "done", 55'000'000'000ULL, 72)};
  const std::int64_t id = write_commissioning_session(db, m, rows);
  EXPECT_EQ(id, 1);
  EXPECT_EQ(write_commissioning_session(db, m, rows), 2);  // appends
  Sql s(db);
  EXPECT_EQ(s.num("SELECT COUNT(*) FROM commissioning WHERE session = 1"), 2);
  EXPECT_EQ(s.text("SELECT end_reason || ' ' || ended_unix_s FROM sessions WHERE id = 1"),
            "clean 55.0");
  EXPECT_EQ(s.text("SELECT machine_id FROM sessions WHERE id = 2"), "sim:default.toml");
}

TEST(Store, RefusesAFileFromANewerDaemon) {
  TempDir d;
  const std::string db = d.file("s.db");
  {
    Sql s(db);
    s.exec("PRAGMA user_version = 99");
  }
  EXPECT_THROW(migrate_file(db), StoreError);
  SessionStore st(config(db), meta());
  st.start();
  ASSERT_TRUE(eventually([&] { return !st.ok(); }));
  EXPECT_NE(st.health().error.find("schema version 99 is newer"), std::string::npos)
      << st.health().error;
  st.stop();
}

TEST(Store, ASessionFromStartToCleanStop) {
  TempDir d;
  const std::string db = d.file("s.db");
  const SessionMeta m = meta();
  {
    SessionStore st(config(db), m);
    st.start();
    ASSERT_TRUE(eventually([&] { return st.session_id() > 0; }));
    EventRow e = event("param_changed", m.t0_mono_ns + 2'000'000'000ULL);
    copy_text(e.name, "spring_damper.c_N_per_m");
    e.has_values = true;
    e.old_value = 9.3e5;
    e.new_value = 1e6;
    e.who.present = true;
    e.who.uid = 65534;
    e.who.gid = 100;
    e.who.pid = 42;
    e.who.role = boomdamp::ipc::Role::kOperator;
    copy_text(e.who.client, "boomdampctl");
    // Pushed out of time order by two producers: the file holds them in time order.
    ASSERT_TRUE(st.push_ipc_event(e));
    EventRow sc = event("state_changed", m.t0_mono_ns + 1'000'000'000ULL);
    sc.state_from = 0;
    sc.state_to = 1;
    ASSERT_TRUE(st.push_hub_event(sc));
    for (int i = 0; i < 250; ++i)
      ASSERT_TRUE(st.push_telemetry(telemetry(m.t0_mono_ns + i * 10'000'000ULL, 170e3 + i)));
    KpiRow k;
    k.start_ns = m.t0_mono_ns + 1'000'000'000ULL;
    k.end_ns = m.t0_mono_ns + 2'500'000'000ULL;
    k.amplitude_max_N = 60e3;
    k.damping_ratio = 0.4;
    k.estimates = 3;
    ASSERT_TRUE(st.push_kpi(k));
    st.stop();
    EXPECT_TRUE(st.ok()) << st.health().error;
    EXPECT_EQ(st.health().rows_written, 253u);
  }
  Sql s(db);
  EXPECT_EQ(s.text("SELECT end_reason FROM sessions WHERE id = 1"), "clean");
  EXPECT_EQ(
      s.text("SELECT machine_id || ' ' || daemon_version || ' ' || config_hash FROM sessions"),
      "pump-7 0.1.0-test fnv1a64:0123456789abcdef");
  EXPECT_GE(s.num("SELECT ended_unix_s >= started_unix_s FROM sessions"), 1);
  EXPECT_EQ(s.text("SELECT group_concat(kind, ',') FROM (SELECT kind FROM events ORDER BY id)"),
            "state_changed,param_changed");
  EXPECT_EQ(s.text("SELECT name || ' ' || old_value || ' ' || new_value || ' ' || who_uid || ' ' "
                   "|| who_gid || "
                   "' ' || who_pid || ' ' || who_role || ' ' || who_client FROM events WHERE kind "
                   "= 'param_changed'"),
            "spring_damper.c_N_per_m 930000.0 1000000.0 65534 100 42 operator boomdampctl");
  EXPECT_EQ(
      s.text("SELECT state_from || '->' || state_to FROM events WHERE kind = 'state_changed'"),
      "standby->damping");
  EXPECT_EQ(s.num("SELECT COUNT(*) FROM telemetry"), 250);
  EXPECT_EQ(
      s.text(
          "SELECT printf('%.2f %.0f %s', t_s, rod_force_N, state) FROM telemetry WHERE seq = 101"),
      "1.00 170100 damping");
  EXPECT_EQ(s.text("SELECT printf('%.1f %.1f %.0f %.1f', start_t_s, end_t_s, amplitude_max_N, "
                   "damping_ratio) FROM kpis"),
            "1.0 2.5 60000 0.4");
  EXPECT_EQ(s.text("PRAGMA integrity_check"), "ok");

  SessionReader r(db);
  const json list = r.sessions(10);
  ASSERT_EQ(list.size(), 1u);
  EXPECT_EQ(list[0]["end_reason"], "clean");
  const auto counts = r.counts(1);
  EXPECT_EQ(counts.events, 2);
  EXPECT_EQ(counts.telemetry, 250);
  EXPECT_EQ(counts.kpis, 1);
  auto tel = r.telemetry(1, 10);  // every 10th row
  std::size_t rows = 0;
  while (!tel->done()) rows += tel->next_rows(1000).size();
  EXPECT_EQ(rows, 25u);
  auto ev = r.events(1);
  const json evrows = ev->next_rows(1 << 20);
  ASSERT_EQ(evrows.size(), 2u);
  EXPECT_EQ(evrows[0][3], "state_changed");  // id, t_s, wall_unix_s, kind
  EXPECT_FALSE(r.session(99));
}

TEST(Store, CommitSequenceNumbersAdvancePastWhatWasPushed) {
  TempDir d;
  SessionStore st(config(d.file("s.db")), meta());
  st.start();
  ASSERT_TRUE(eventually([&] { return st.session_id() > 0; }));
  std::uint64_t last = 0;
  for (int i = 0; i < 10; ++i) {
    const auto seq = st.push_ipc_event(event("command", mono_ns()));
    ASSERT_TRUE(seq);
    EXPECT_EQ(*seq, last + 1);
    last = *seq;
  }
  const auto t0 = std::chrono::steady_clock::now();
  st.flush_soon();
  ASSERT_TRUE(eventually([&] { return st.committed_ipc_events() >= last; }));
  // flush_soon() does not wait for the batch interval.
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::milliseconds(500));
  st.stop();
}

TEST(Store, AKilledWritersSessionIsClosedAsAbortedAndKeepsItsCommits) {
  TempDir d;
  const std::string db = d.file("s.db");
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    // The "daemon": commit some rows, then die without stop().
    SessionStore st(config(db), meta());
    st.start();
    if (!eventually([&] { return st.session_id() > 0; })) ::_exit(3);
    std::uint64_t seq = 0;
    for (int i = 0; i < 20; ++i) seq = st.push_ipc_event(event("command", mono_ns())).value_or(0);
    st.flush_soon();
    if (!eventually([&] { return st.committed_ipc_events() >= seq; })) ::_exit(4);
    ::kill(::getpid(), SIGKILL);
    ::_exit(5);
  }
  int wstatus = 0;
  ASSERT_EQ(::waitpid(child, &wstatus, 0), child);
  ASSERT_TRUE(WIFSIGNALED(wstatus)) << "child exited " << WEXITSTATUS(wstatus);
  {
    Sql s(db);
    EXPECT_EQ(s.text("PRAGMA integrity_check"), "ok");
    EXPECT_EQ(s.num("SELECT COUNT(*) FROM sessions WHERE ended_unix_s IS NULL"), 1);
    EXPECT_EQ(s.num("SELECT COUNT(*) FROM events"), 20);
  }
  SessionStore st(config(db), meta());
  st.start();
  ASSERT_TRUE(eventually([&] { return st.session_id() == 2; }));
  st.stop();
  Sql s(db);
  EXPECT_EQ(s.text("SELECT end_reason FROM sessions WHERE id = 1"), "aborted");
  EXPECT_EQ(s.num("SELECT ended_unix_s IS NOT NULL FROM sessions WHERE id = 1"), 1);
  EXPECT_EQ(s.text("SELECT end_reason FROM sessions WHERE id = 2"), "clean");
  EXPECT_EQ(s.num("SELECT COUNT(*) FROM events WHERE session = 1"), 20);
}

TEST(Store, ALockedFileIsAnAlarmAndNothingIsLost) {
  TempDir d;
  const std::string db = d.file("s.db");
  SessionStore st(config(db), meta());
  st.start();
  ASSERT_TRUE(eventually([&] { return st.session_id() > 0; }));
  Sql other(db);
  ASSERT_EQ(other.exec("BEGIN EXCLUSIVE"), SQLITE_OK);
  const std::uint64_t t = mono_ns();
  for (int i = 0; i < 100; ++i)
    ASSERT_TRUE(st.push_telemetry(telemetry(t + i * 10'000'000ULL, 1.0 * i)));
  const auto seq = st.push_ipc_event(event("command", t));
  ASSERT_TRUE(seq);
  ASSERT_TRUE(eventually([&] { return !st.ok(); }));
  EXPECT_NE(st.health().error.find("locked"), std::string::npos) << st.health().error;
  EXPECT_LT(st.committed_ipc_events(), *seq);
  // The producers are not held up while it fails.
  const auto p0 = std::chrono::steady_clock::now();
  for (int i = 0; i < 100; ++i)
    st.push_telemetry(telemetry(t + (100 + i) * 10'000'000ULL, 1.0 * i));
  EXPECT_LT(std::chrono::steady_clock::now() - p0, std::chrono::milliseconds(20));
  ASSERT_EQ(other.exec("COMMIT"), SQLITE_OK);
  ASSERT_TRUE(eventually([&] { return st.ok() && st.committed_ipc_events() >= *seq; }));
  st.stop();
  Sql s(db);
  EXPECT_EQ(s.num("SELECT COUNT(*) FROM telemetry"), 200);
  EXPECT_EQ(
      s.num("SELECT COUNT(*) FROM events WHERE kind = 'store_error' AND reason LIKE '%locked%'"),
      1);
  EXPECT_EQ(s.num("SELECT COUNT(*) FROM events WHERE kind = 'store_recovered' AND detail = "
                  "'dropped 0 rows'"),
            1);
}

TEST(Store, AnUnwritablePathIsAnAlarmNotAStop) {
  TempDir d;
  std::ofstream(d.file("plainfile")) << "x";
  SessionStore st(config(d.file("plainfile/s.db")), meta());
  st.start();
  ASSERT_TRUE(eventually([&] { return !st.ok(); }));
  EXPECT_NE(st.health().error.find("plainfile"), std::string::npos) << st.health().error;
  EXPECT_EQ(st.session_id(), 0);
  for (int i = 0; i < 10; ++i) EXPECT_TRUE(st.push_telemetry(telemetry(mono_ns(), 1)));
  st.stop();  // returns: the daemon can stop although nothing could be written
}

TEST(Store, FullRingsDropAndCountInsteadOfWaiting) {
  TempDir d;
  SessionStore st(config(d.file("s.db")), meta());  // not started: nobody drains
  int accepted = 0;
  for (std::size_t i = 0; i < SessionStore::kTelemetryRing + 100; ++i)
    accepted += st.push_telemetry(telemetry(i, 1));
  EXPECT_EQ(accepted, static_cast<int>(SessionStore::kTelemetryRing));
  EXPECT_EQ(st.health().dropped, 100u);
}

TEST(Store, DisabledStoreTakesNothing) {
  TempDir d;
  auto c = config(d.file("s.db"));
  c.enabled = false;
  SessionStore st(c, meta());
  st.start();
  EXPECT_FALSE(st.push_ipc_event(event("command", 1)));
  EXPECT_FALSE(st.push_telemetry(telemetry(1, 1)));
  st.stop();
  EXPECT_FALSE(std::filesystem::exists(d.file("s.db")));
}

TEST(Store, WriterThroughput) {
  TempDir d;
  const std::string db = d.file("s.db");
  SessionStore st(config(db), meta());
  st.start();
  ASSERT_TRUE(eventually([&] { return st.session_id() > 0; }));
  constexpr int kRows = 100000;
  const auto t0 = std::chrono::steady_clock::now();
  int pushed = 0;
  while (pushed < kRows) {
    if (st.push_telemetry(telemetry(static_cast<std::uint64_t>(pushed) * 10'000'000ULL, pushed))) {
      ++pushed;
    } else {
      st.flush_soon();
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  }
  st.stop();
  EXPECT_TRUE(st.ok()) << st.health().error;  // (its "dropped" counts this test's retried pushes)
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  Sql q(db);
  ASSERT_EQ(q.num("SELECT COUNT(*) FROM telemetry"), kRows);
  const double rate = kRows / s;
  std::printf("store writer: %d telemetry rows in %.2f s = %.0f rows/s\n", kRows, s, rate);
  RecordProperty("rows_per_s", static_cast<int>(rate));
  EXPECT_GT(rate, 10000);  // 100x the default telemetry_rate_hz
}
