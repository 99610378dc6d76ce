#include "session_store.hpp"

#include <sqlite3.h>

#include <cmath>
#include <memory>

#include "model.hpp"
#include "sqlite_read.hpp"

namespace boomdamp::hmi {

namespace {

using Stmt = StmtHandle;

double Col(sqlite3_stmt* s, int i) {
  return sqlite3_column_type(s, i) == SQLITE_NULL ? kNaN : sqlite3_column_double(s, i);
}
std::string Text(sqlite3_stmt* s, int i) { return ColumnText(s, i); }

}  // namespace

bool ReadSessionFromDb(const std::string& path, std::int64_t id, SessionData* out,
                       std::string* error) {
  const DbHandle db = OpenReadOnly(path, error);
  if (!db) return false;
  auto prepare = [&](const char* sql, Stmt* st) {
    sqlite3_stmt* s = nullptr;
    if (sqlite3_prepare_v2(db.get(), sql, -1, &s, nullptr) != SQLITE_OK) {
      *error = path + ": " + sqlite3_errmsg(db.get()) + " (is this a boomdampd session store?)";
      return false;
    }
    st->reset(s);
    sqlite3_bind_int64(s, 1, id);
    return true;
  };
  Stmt st;
  if (!prepare("SELECT started_unix_s, ended_unix_s, end_reason FROM sessions WHERE id = ?1",
               &st)) {
    return false;
  }
  if (sqlite3_step(st.get()) != SQLITE_ROW) {
    *error = path + " has no session " + std::to_string(id);
    return false;
  }
  out->summary.id = id;
  const double started = Col(st.get(), 0), ended = Col(st.get(), 1);
  out->summary.started = FormatUnixTime(started);
  out->summary.duration_s = std::isfinite(ended) ? ended - started : 0;
  out->summary.note = Text(st.get(), 2);

  if (!prepare("SELECT t_s, rod_force_N, piston_position_m, v_set_m_s, valve_command, state "
               "FROM telemetry WHERE session = ?1 ORDER BY seq",
               &st)) {
    return false;
  }
  int rc;
  while ((rc = sqlite3_step(st.get())) == SQLITE_ROW) {
    out->samples.push_back({Col(st.get(), 0), Col(st.get(), 1), Col(st.get(), 2), Col(st.get(), 3),
                            Col(st.get(), 4), ParseDampingState(Text(st.get(), 5))});
  }
  if (rc != SQLITE_DONE) {
    *error = path + ": " + sqlite3_errmsg(db.get());
    return false;
  }
  if (!prepare("SELECT start_t_s, end_t_s, amplitude_start_N, amplitude_max_N, "
               "amplitude_end_N, decay_time_s, damping_ratio FROM kpis WHERE session = ?1 "
               "ORDER BY start_t_s",
               &st)) {
    return false;
  }
  while (sqlite3_step(st.get()) == SQLITE_ROW) {
    out->kpis.push_back({Col(st.get(), 0), Col(st.get(), 1), Col(st.get(), 2), Col(st.get(), 3),
                         Col(st.get(), 4), Col(st.get(), 5), Col(st.get(), 6)});
  }
  if (!prepare("SELECT t_s, kind, coalesce(state_from, ''), coalesce(state_to, ''), "
               "coalesce(fault, '') FROM events WHERE session = ?1 ORDER BY t_s",
               &st)) {
    return false;
  }
  while (sqlite3_step(st.get()) == SQLITE_ROW) {
    std::string detail = Text(st.get(), 2);
    if (!detail.empty()) detail += " -> " + Text(st.get(), 3);
    if (const std::string f = Text(st.get(), 4); !f.empty())
      detail += (detail.empty() ? "" : " ") + f;
    out->events.push_back({Col(st.get(), 0), Text(st.get(), 1), detail});
  }
  if (out->summary.duration_s == 0 && out->samples.size() >= 2) {
    out->summary.duration_s = out->samples.back().t_s - out->samples.front().t_s;
  }
  return true;
}

}  // namespace boomdamp::hmi
