#include "sqlite.hpp"

#include <cmath>

namespace boomdamp::store::sql {

namespace {

[[noreturn]] void fail(sqlite3* db, std::string_view what) {
  throw StoreError(std::string(what) + ": " + (db ? sqlite3_errmsg(db) : "no database"));
}

// Migration i takes user_version i to i + 1. Never edit one that has shipped: append.
constexpr const char* kMigrations[] = {
    // 0 -> 1: the first schema.
    R"sql(
CREATE TABLE sessions(
  id INTEGER PRIMARY KEY,
  started_unix_s REAL NOT NULL,
  ended_unix_s REAL,
  end_reason TEXT CHECK(end_reason IN ('clean', 'aborted')),
  daemon_version TEXT NOT NULL,
  config_file TEXT NOT NULL,
  config_hash TEXT NOT NULL,
  machine_id TEXT NOT NULL,
  last_seen_unix_s REAL
);
CREATE TABLE events(
  id INTEGER PRIMARY KEY,
  session INTEGER NOT NULL REFERENCES sessions(id),
  t_s REAL NOT NULL,
  wall_unix_s REAL NOT NULL,
  kind TEXT NOT NULL,
  state_from TEXT,
  state_to TEXT,
  fault TEXT,
  fault_code INTEGER,
  request TEXT,
  reason TEXT,
  name TEXT,
  old_value REAL,
  new_value REAL,
  who_uid INTEGER,
  who_gid INTEGER,
  who_pid INTEGER,
  who_role TEXT,
  who_client TEXT,
  detail TEXT
);
CREATE INDEX events_by_session ON events(session, t_s);
CREATE TABLE telemetry(
  session INTEGER NOT NULL REFERENCES sessions(id),
  seq INTEGER NOT NULL,
  t_s REAL NOT NULL,
  rod_force_N REAL,
  piston_position_m REAL,
  piston_velocity_m_s REAL,
  v_set_m_s REAL,
  valve_command REAL,
  valve_enable INTEGER,
  spring_base_m REAL,
  state TEXT,
  PRIMARY KEY(session, seq)
) WITHOUT ROWID;
CREATE TABLE kpis(
  id INTEGER PRIMARY KEY,
  session INTEGER NOT NULL REFERENCES sessions(id),
  start_t_s REAL NOT NULL,
  end_t_s REAL NOT NULL,
  amplitude_start_N REAL,
  amplitude_max_N REAL,
  amplitude_end_N REAL,
  decay_time_s REAL,
  damping_ratio REAL,
  estimates INTEGER NOT NULL
);
CREATE INDEX kpis_by_session ON kpis(session);
)sql",
    // 1 -> 2: commissioning records (issue 17).
    R"sql(
CREATE TABLE commissioning(
  id INTEGER PRIMARY KEY,
  session INTEGER NOT NULL REFERENCES sessions(id),
  t_s REAL NOT NULL,
  wall_unix_s REAL NOT NULL,
  kind TEXT NOT NULL CHECK(kind IN ('valve', 'boom', 'apply', 'discard')),
  outcome TEXT NOT NULL CHECK(outcome IN ('done', 'aborted', 'applied', 'discarded')),
  reason TEXT,
  who_uid INTEGER,
  who_gid INTEGER,
  who_pid INTEGER,
  who_role TEXT,
  who_client TEXT,
  result_json TEXT NOT NULL,
  record_format TEXT,
  record BLOB
);
CREATE INDEX commissioning_by_session ON commissioning(session, t_s);
)sql",
};
static_assert(std::size(kMigrations) == kSchemaVersion);

}  // namespace

Stmt::Stmt(sqlite3* db, std::string_view sql) : db_(db) {
  if (sqlite3_prepare_v2(db, sql.data(), static_cast<int>(sql.size()), &s_, nullptr) != SQLITE_OK) {
    fail(db, "prepare '" + std::string(sql.substr(0, 40)) + "'");
  }
}

Stmt& Stmt::bind(int i, double v) {
  if (sqlite3_bind_double(s_, i, v) != SQLITE_OK) fail(db_, "bind");
  return *this;
}
Stmt& Stmt::bind(int i, std::int64_t v) {
  if (sqlite3_bind_int64(s_, i, v) != SQLITE_OK) fail(db_, "bind");
  return *this;
}
Stmt& Stmt::bind_text(int i, std::string_view v) {
  if (sqlite3_bind_text(s_, i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT) !=
      SQLITE_OK) {
    fail(db_, "bind");
  }
  return *this;
}
Stmt& Stmt::bind_blob(int i, std::span<const std::uint8_t> v) {
  if (sqlite3_bind_blob64(s_, i, v.data(), v.size(), SQLITE_TRANSIENT) != SQLITE_OK) {
    fail(db_, "bind");
  }
  return *this;
}
Stmt& Stmt::bind_null(int i) {
  if (sqlite3_bind_null(s_, i) != SQLITE_OK) fail(db_, "bind");
  return *this;
}
Stmt& Stmt::bind_real_or_null(int i, double v) {
  return std::isfinite(v) ? bind(i, v) : bind_null(i);
}
Stmt& Stmt::bind_text_or_null(int i, std::string_view v) {
  return v.empty() ? bind_null(i) : bind_text(i, v);
}

bool Stmt::step() {
  const int rc = sqlite3_step(s_);
  if (rc == SQLITE_ROW) return true;
  if (rc == SQLITE_DONE) return false;
  // The statement must be reset before it can be used again, and reset() returns the same error.
  sqlite3_reset(s_);
  fail(db_, "step");
}

void Stmt::run() {
  while (step()) {
  }
  reset();
}

void Stmt::reset() {
  sqlite3_reset(s_);
  sqlite3_clear_bindings(s_);
}

std::string Stmt::text(int i) const {
  const auto* p = sqlite3_column_text(s_, i);
  return p == nullptr ? std::string() : std::string(reinterpret_cast<const char*>(p));
}

Db::Db(const std::string& path, int flags, int busy_timeout_ms) {
  const int rc = sqlite3_open_v2(path.c_str(), &db_, flags | SQLITE_OPEN_NOMUTEX, nullptr);
  if (rc != SQLITE_OK) {
    const std::string msg = db_ ? sqlite3_errmsg(db_) : sqlite3_errstr(rc);
    close();
    throw StoreError("cannot open " + path + ": " + msg);
  }
  sqlite3_extended_result_codes(db_, 1);
  sqlite3_busy_timeout(db_, busy_timeout_ms);
}

void Db::close() {
  if (db_ != nullptr) sqlite3_close_v2(db_);
  db_ = nullptr;
}

void Db::exec(std::string_view sql) {
  char* err = nullptr;
  const std::string s(sql);
  if (sqlite3_exec(db_, s.c_str(), nullptr, nullptr, &err) != SQLITE_OK) {
    std::string msg = err ? err : sqlite3_errmsg(db_);
    sqlite3_free(err);
    throw StoreError(msg);
  }
}

std::int64_t Db::scalar_int(std::string_view sql) {
  Stmt s = prepare(sql);
  if (!s.step()) return 0;
  return s.int64(0);
}

std::string Db::scalar_text(std::string_view sql) {
  Stmt s = prepare(sql);
  if (!s.step()) return "";
  return s.text(0);
}

void migrate(Db& db) {
  const std::int64_t v = db.scalar_int("PRAGMA user_version");
  if (v > kSchemaVersion) {
    throw StoreError("schema version " + std::to_string(v) + " is newer than this daemon's (" +
                     std::to_string(kSchemaVersion) + "): not writing to it");
  }
  for (std::int64_t i = v; i < kSchemaVersion; ++i) {
    db.exec("BEGIN IMMEDIATE");
    try {
      db.exec(kMigrations[i]);
      db.exec("PRAGMA user_version = " + std::to_string(i + 1));
      db.exec("COMMIT");
    } catch (...) {
      try {
        db.exec("ROLLBACK");
      } catch (const StoreError&) {
      }
      throw;
    }
  }
}

void configure_writer(Db& db) {
  // WAL lets the IPC thread (and sqlite3 on the command line) read while the writer writes, and a
  // commit is one append to the WAL: durable against a killed process with synchronous=NORMAL.
  const std::string mode = db.scalar_text("PRAGMA journal_mode=WAL");
  if (mode != "wal")
    throw StoreError("cannot switch the database to WAL (journal_mode " + mode + ")");
  db.exec("PRAGMA synchronous=NORMAL");
  db.exec("PRAGMA foreign_keys=ON");
}

}  // namespace boomdamp::store::sql
