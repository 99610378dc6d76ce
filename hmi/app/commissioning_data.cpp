#include "commissioning_data.hpp"

#include <sqlite3.h>

#include <memory>
#include <nlohmann/json.hpp>

#include "sqlite_read.hpp"

namespace boomdamp::hmi {

namespace {

using nlohmann::json;

// commission::kRecordColumns little-endian float64s per sample (commission/record.hpp).
constexpr std::size_t kRecordSampleBytes = 9 * sizeof(double);

std::string Text(sqlite3_stmt* s, int i) { return ColumnText(s, i); }

double Num(const json& j, const char* key) {
  const auto it = j.find(key);
  return it != j.end() && it->is_number() ? it->get<double>() : kNoValue;
}
bool Flag(const json& j, const char* key) {
  const auto it = j.find(key);
  return it != j.end() && it->is_boolean() && it->get<bool>();
}
std::vector<double> Numbers(const json& j, const char* key) {
  std::vector<double> out;
  const auto it = j.find(key);
  if (it == j.end() || !it->is_array()) return out;
  for (const json& x : *it) out.push_back(x.is_number() ? x.get<double>() : kNoValue);
  return out;
}
const json& Obj(const json& j, const char* key) {
  static const json kEmpty = json::object();
  const auto it = j.find(key);
  return it != j.end() && it->is_object() ? *it : kEmpty;
}

void ReadCurve(const json& j, std::vector<double>* cmd, std::vector<double>* open) {
  *cmd = Numbers(j, "command");
  *open = Numbers(j, "opening");
  if (cmd->size() != open->size()) cmd->clear(), open->clear();
}

void ReadTest(const json& r, CommissioningTest* t) {
  t->duration_s = Num(r, "duration_s");
  t->piston_travel_max_m = Num(r, "piston_travel_max_m");
  t->piston_speed_max_m_s = Num(r, "piston_speed_max_m_s");
  const json& plan = Obj(r, "plan");
  t->travel_bound_m = Num(plan, "piston_travel_max_m");
  t->speed_bound_m_s = Num(plan, "piston_speed_max_m_s");
}

void ReadValve(const json& r, ValvePicture* v) {
  *v = ValvePicture{};
  const json& f = Obj(r, "valve");
  v->ok = Flag(f, "ok");
  v->dead_band = Num(f, "valve_dead_band");
  v->offset = Num(f, "valve_offset");
  v->hysteresis = Num(f, "valve_hysteresis");
  v->gain_positive = Num(f, "valve_gain_positive");
  v->gain_negative = Num(f, "valve_gain_negative");
  const json& d = Obj(Obj(r, "drawing"), "valve");
  const json& steps = Obj(d, "steps");
  v->command = Numbers(steps, "command");
  v->opening = Numbers(steps, "opening");
  for (double s : Numbers(steps, "sweep")) v->sweep.push_back(static_cast<int>(s));
  if (const auto it = steps.find("used"); it != steps.end() && it->is_array()) {
    for (const json& u : *it) v->used.push_back(u.is_boolean() && u.get<bool>());
  }
  const std::size_t n = v->command.size();
  if (v->opening.size() != n || v->sweep.size() != n || v->used.size() != n) {
    v->command.clear(), v->opening.clear(), v->sweep.clear(), v->used.clear();
  }
  if (const auto it = d.find("lines"); it != d.end() && it->is_array()) {
    for (std::size_t i = 0; i < it->size() && i < 4; ++i) {
      v->lines[i].ok = Flag((*it)[i], "ok");
      v->lines[i].edge = Num((*it)[i], "edge");
      v->lines[i].slope = Num((*it)[i], "slope");
    }
  }
  v->edge_positive = Num(d, "edge_positive");
  v->edge_negative = Num(d, "edge_negative");
  v->config_edge_positive = Num(d, "config_edge_positive");
  v->config_edge_negative = Num(d, "config_edge_negative");
  ReadCurve(Obj(d, "config_curve"), &v->config_command, &v->config_opening);
  ReadCurve(Obj(d, "proposed_curve"), &v->proposed_command, &v->proposed_opening);
}

void ReadBoom(const json& r, BoomPicture* b) {
  *b = BoomPicture{};
  const json& f = Obj(r, "boom");
  b->ok = Flag(f, "ok");
  b->frequencies_hz = Numbers(f, "identified_frequencies_hz");
  b->damping_ratios = Numbers(f, "identified_damping_ratios");
  b->fit_quality = Num(f, "fit_quality");
  b->force_swing_N = Num(f, "force_swing_N");
  b->noise_N = Num(f, "noise_N");
  const json& d = Obj(Obj(r, "drawing"), "boom");
  b->t_s = Numbers(d, "t_s");
  b->force_N = Numbers(d, "force_N");
  b->force_model_N = Numbers(d, "force_model_N");
  b->model_fit_quality = Num(d, "model_fit_quality");
  if (b->force_N.size() != b->t_s.size() || b->force_model_N.size() != b->t_s.size()) {
    b->t_s.clear(), b->force_N.clear(), b->force_model_N.clear();
  }
  const json& g = Obj(r, "suggestion");
  b->suggestion_ok = Flag(g, "ok");
  if (const auto it = g.find("reason"); it != g.end() && it->is_string()) {
    b->suggestion_reason = it->get<std::string>();
  }
  b->c_N_per_m = Num(g, "suggested_c_N_per_m");
  b->d_Ns_per_m = Num(g, "suggested_d_Ns_per_m");
  b->predicted_settle_s = Num(g, "predicted_settle_s");
  b->decay_rate_1_s = Num(g, "decay_rate_1_s");
  b->current_decay_rate_1_s = Num(g, "current_decay_rate_1_s");
  b->on_limit = Flag(g, "on_limit");
}

}  // namespace

bool ReadCommissioningFromDb(const std::string& path, std::int64_t id, CommissioningData* out,
                             std::string* error) {
  const DbHandle db = OpenReadOnly(path, error);
  if (!db) return false;
  using Stmt = StmtHandle;
  const auto prepare = [&](const char* sql, const char* why_not) -> Stmt {
    sqlite3_stmt* s = nullptr;
    if (sqlite3_prepare_v2(db.get(), sql, -1, &s, nullptr) != SQLITE_OK) {
      *error = path + ": " + sqlite3_errmsg(db.get()) + why_not;
      return nullptr;
    }
    sqlite3_bind_int64(s, 1, id);
    return Stmt(s);
  };
  Stmt st = prepare("SELECT machine_id, config_file FROM sessions WHERE id = ?1",
                    " (is this a boomdampd session store?)");
  if (!st) return false;
  if (sqlite3_step(st.get()) != SQLITE_ROW) {
    *error = path + " has no session " + std::to_string(id);
    return false;
  }
  *out = CommissioningData{};
  out->session = id;
  out->machine = Text(st.get(), 0);
  out->config_file = Text(st.get(), 1);
  st = prepare(
      "SELECT t_s, kind, outcome, coalesce(reason, ''), coalesce(who_role, ''), "
      "coalesce(who_client, ''), who_uid, result_json, length(record) FROM commissioning "
      "WHERE session = ?1 ORDER BY t_s, id",
      " (a store from before the commissioning records, schema 1: open it once with a newer "
      "boomdampd)");
  if (!st) return false;
  int rc;
  while ((rc = sqlite3_step(st.get())) == SQLITE_ROW) {
    ++out->rows;
    const double t_s = sqlite3_column_double(st.get(), 0);
    const std::string kind = Text(st.get(), 1);
    std::string who = Text(st.get(), 4);
    const std::string client = Text(st.get(), 5);
    if (!client.empty()) who += " (" + client;
    if (sqlite3_column_type(st.get(), 6) != SQLITE_NULL) {
      who += (client.empty() ? " (uid " : ", uid ") +
             std::to_string(sqlite3_column_int64(st.get(), 6));
    }
    if (who.find('(') != std::string::npos) who += ")";
    static const json kNone = json::object();
    const json r = json::parse(Text(st.get(), 7), nullptr, false);
    const json& result = r.is_object() ? r : kNone;
    if (kind == "discard") {
      out->discarded = out->valve_test.present || out->boom_test.present;
      out->discarded_t_s = t_s;
      out->discarded_who = who;
      continue;
    }
    if (kind == "apply") {
      out->applied = out->boom_test.present;
      out->applied_t_s = t_s;
      out->applied_c_N_per_m = Num(result, "c_N_per_m");
      out->applied_d_Ns_per_m = Num(result, "d_Ns_per_m");
      out->applied_who = who;
      continue;
    }
    CommissioningTest t;
    t.present = true;
    t.t_s = t_s;
    t.outcome = Text(st.get(), 2);
    t.reason = Text(st.get(), 3);
    t.who = who;
    t.record_samples =
        static_cast<std::size_t>(sqlite3_column_int64(st.get(), 8)) / kRecordSampleBytes;
    ReadTest(result, &t);
    const bool valve = kind == "valve";
    if (!valve && kind != "boom") continue;
    CommissioningTest& shown = valve ? out->valve_test : out->boom_test;
    if (t.outcome != "done" && shown.present && shown.outcome == "done") {
      ++shown.aborted_after;  // a good measurement stays on the page
      shown.last_abort_reason = t.reason;
      continue;
    }
    shown = t;
    out->discarded = false;  // a discard counts only after the tests it discards
    if (valve) {
      ReadValve(result, &out->valve);
    } else {
      out->applied = false;  // an apply counts only after the test it applies
      ReadBoom(result, &out->boom);
    }
  }
  if (rc != SQLITE_DONE) {
    *error = path + ": " + sqlite3_errmsg(db.get());
    return false;
  }
  return true;
}

}  // namespace boomdamp::hmi
