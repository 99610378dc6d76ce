#include "boomdamp/store/reader.hpp"

#include "sqlite.hpp"

namespace boomdamp::store {

using nlohmann::json;

namespace {

json value_of(const sql::Stmt& s, int i) {
  switch (s.type(i)) {
    case SQLITE_INTEGER:
      return s.int64(i);
    case SQLITE_FLOAT:
      return s.real(i);
    case SQLITE_TEXT:
      return s.text(i);
    default:
      return nullptr;
  }
}

constexpr const char* kSessionColumns =
    "id, started_unix_s, ended_unix_s, end_reason, daemon_version, config_file, config_hash, "
    "machine_id";

json session_of(const sql::Stmt& s) {
  json j = json::object();
  for (int i = 0; i < s.columns(); ++i) j[s.name(i)] = value_of(s, i);
  return j;
}

}  // namespace

SessionReader::SessionReader(const std::string& path, int busy_timeout_ms)
    : db_(std::make_unique<sql::Db>(path, SQLITE_OPEN_READONLY, busy_timeout_ms)) {
  const std::int64_t v = db_->scalar_int("PRAGMA user_version");
  if (v == 0) throw StoreError(path + " is not a boomdamp session store (user_version 0)");
  if (v > kSchemaVersion) {
    throw StoreError(path + " has schema version " + std::to_string(v) + ", newer than " +
                     std::to_string(kSchemaVersion));
  }
}

SessionReader::~SessionReader() = default;

json SessionReader::sessions(int limit) {
  sql::Stmt s = db_->prepare(std::string("SELECT ") + kSessionColumns +
                             " FROM sessions ORDER BY id DESC LIMIT ?");
  s.bind(1, limit);
  json out = json::array();
  while (s.step()) out.push_back(session_of(s));
  return out;
}

std::optional<json> SessionReader::session(std::int64_t id) {
  sql::Stmt s =
      db_->prepare(std::string("SELECT ") + kSessionColumns + " FROM sessions WHERE id = ?");
  s.bind(1, id);
  if (!s.step()) return std::nullopt;
  return session_of(s);
}

SessionReader::Counts SessionReader::counts(std::int64_t id) {
  Counts c;
  auto count = [&](const char* table) {
    sql::Stmt s = db_->prepare(std::string("SELECT COUNT(*) FROM ") + table + " WHERE session = ?");
    s.bind(1, id);
    return s.step() ? s.int64(0) : 0;
  };
  c.events = count("events");
  c.telemetry = count("telemetry");
  c.kpis = count("kpis");
  return c;
}

std::optional<std::string> SessionReader::last_event_detail(std::string_view kind,
                                                            std::string_view name) {
  sql::Stmt s = db_->prepare(
      "SELECT detail FROM events WHERE kind = ? AND name = ? AND detail IS NOT NULL "
      "ORDER BY id DESC LIMIT 1");
  s.bind_text(1, kind);
  s.bind_text(2, name);
  if (!s.step()) return std::nullopt;
  return s.text(0);
}

SessionReader::Cursor::Cursor(std::string table, std::unique_ptr<sql::Stmt> stmt)
    : table_(std::move(table)), stmt_(std::move(stmt)), columns_(json::array()) {
  for (int i = 0; i < stmt_->columns(); ++i) columns_.push_back(stmt_->name(i));
}

SessionReader::Cursor::~Cursor() = default;

json SessionReader::Cursor::next_rows(std::size_t max_bytes) {
  json rows = json::array();
  std::size_t bytes = 0;
  while (!done_ && bytes < max_bytes) {
    if (!stmt_->step()) {
      done_ = true;
      stmt_.reset();  // ends the read transaction: the writer's checkpoints may proceed
      break;
    }
    json row = json::array();
    for (int i = 0; i < stmt_->columns(); ++i) row.push_back(value_of(*stmt_, i));
    bytes += row.dump().size() + 1;
    rows.push_back(std::move(row));
    ++rows_;
  }
  return rows;
}

std::unique_ptr<SessionReader::Cursor> SessionReader::events(std::int64_t id) {
  auto s = std::make_unique<sql::Stmt>(db_->prepare(
      "SELECT id, t_s, wall_unix_s, kind, state_from, state_to, fault, fault_code, request, "
      "reason, name, old_value, new_value, who_uid, who_gid, who_pid, who_role, who_client, "
      "detail FROM events WHERE session = ? ORDER BY t_s, id"));
  s->bind(1, id);
  return std::unique_ptr<Cursor>(new Cursor("events", std::move(s)));
}

std::unique_ptr<SessionReader::Cursor> SessionReader::kpis(std::int64_t id) {
  auto s = std::make_unique<sql::Stmt>(db_->prepare(
      "SELECT id, start_t_s, end_t_s, amplitude_start_N, amplitude_max_N, amplitude_end_N, "
      "decay_time_s, damping_ratio, estimates FROM kpis WHERE session = ? ORDER BY start_t_s"));
  s->bind(1, id);
  return std::unique_ptr<Cursor>(new Cursor("kpis", std::move(s)));
}

std::unique_ptr<SessionReader::Cursor> SessionReader::telemetry(std::int64_t id,
                                                                std::int64_t stride) {
  auto s = std::make_unique<sql::Stmt>(db_->prepare(
      "SELECT seq, t_s, rod_force_N, piston_position_m, piston_velocity_m_s, v_set_m_s, "
      "valve_command, valve_enable, spring_base_m, state FROM telemetry "
      "WHERE session = ? AND (seq - 1) % ? = 0 ORDER BY seq"));
  s->bind(1, id).bind(2, stride < 1 ? std::int64_t{1} : stride);
  return std::unique_ptr<Cursor>(new Cursor("telemetry", std::move(s)));
}

}  // namespace boomdamp::store
