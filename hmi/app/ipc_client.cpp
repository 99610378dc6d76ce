#include "ipc_client.hpp"

#include <fcntl.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <nlohmann/json.hpp>

namespace boomdamp::hmi {

using nlohmann::json;

namespace {

// The client's own commands live far above the model's ids so that the two never meet.
constexpr std::int64_t kPrivateIdBase = std::int64_t{1} << 40;

std::optional<double> Num(const json& j, const char* key) {
  const auto it = j.find(key);
  if (it == j.end() || !it->is_number()) return std::nullopt;
  return it->get<double>();
}

// null (the daemon's "no estimate") becomes NaN.
double NumOrNaN(const json& j, const char* key) {
  const auto v = Num(j, key);
  return v ? *v : kNaN;
}

std::string Str(const json& j, const char* key) {
  const auto it = j.find(key);
  return it != j.end() && it->is_string() ? it->get<std::string>() : std::string();
}

DampingState StateOf(const json& v) {
  return v.is_string() ? ParseDampingState(v.get<std::string>()) : DampingState::kUnknown;
}

}  // namespace

Telemetry ParseTelemetry(const json& m) {
  Telemetry t;
  t.rod_force_N = Num(m, "rod_force_N");
  t.piston_position_m = Num(m, "piston_position_m");
  t.piston_velocity_m_s = Num(m, "piston_velocity_m_s");
  t.v_set_m_s = Num(m, "v_set_m_s");
  t.valve_command = Num(m, "valve_command");
  t.c_N_per_m = Num(m, "c_N_per_m");
  t.d_Ns_per_m = Num(m, "d_Ns_per_m");
  t.spring_base_m = Num(m, "spring_base_m");
  if (const auto it = m.find("state"); it != m.end()) t.state = StateOf(*it);
  if (const auto it = m.find("faults"); it != m.end() && it->is_array()) {
    std::vector<std::string> f;
    for (const json& x : *it) {
      if (x.is_string()) f.push_back(x.get<std::string>());
    }
    t.faults = std::move(f);
  }
  if (const auto it = m.find("first_fault"); it != m.end() && it->is_string()) {
    const std::string f = it->get<std::string>();
    t.first_fault = f == "none" ? "" : f;
  }
  if (const auto it = m.find("fault_action"); it != m.end() && it->is_string()) {
    t.fault_action = it->get<std::string>();
  }
  if (const auto it = m.find("hold_cause"); it != m.end() && it->is_string()) {
    const std::string f = it->get<std::string>();
    t.hold_cause = f == "none" ? "" : f;
  }
  if (const auto it = m.find("sensor_lost"); it != m.end() && it->is_string()) {
    const std::string g = it->get<std::string>();
    t.sensor_lost = g == "none" ? "" : g;
  }
  if (const auto it = m.find("fault_details"); it != m.end() && it->is_array()) {
    std::vector<FaultDetail> details;
    for (const json& x : *it) {
      if (!x.is_object()) continue;
      const auto str = [&x](const char* k) {
        const auto f = x.find(k);
        return f != x.end() && f->is_string() ? f->get<std::string>() : std::string();
      };
      if (str("name").empty()) continue;
      details.push_back({str("name"), str("class"), str("action")});
    }
    t.fault_details = std::move(details);
  }
  if (const auto it = m.find("limits"); it != m.end() && it->is_object()) {
    t.limits = Limits{NumOrNaN(*it, "c_min_N_per_m"), NumOrNaN(*it, "c_max_N_per_m"),
                      NumOrNaN(*it, "d_min_Ns_per_m"), NumOrNaN(*it, "d_max_Ns_per_m")};
  }
  if (const auto it = m.find("link"); it != m.end() && it->is_object()) {
    if (const auto r = it->find("sensors_ready"); r != it->end() && r->is_boolean()) {
      t.sensors_ready = r->get<bool>();
    }
    t.data_age_ms = Num(*it, "data_age_ms");
  }
  if (const auto it = m.find("kpi"); it != m.end() && it->is_object()) {
    Kpis k;
    k.amplitude_N = NumOrNaN(*it, "amplitude_N");
    k.decay_time_s = NumOrNaN(*it, "decay_time_s");
    k.damping_ratio = NumOrNaN(*it, "damping_ratio");
    t.kpi = k;
    // A daemon before protocol's "valid": an estimate was all it sent.
    const auto valid = it->find("valid");
    t.kpi->valid = valid != it->end() && valid->is_boolean()
                       ? valid->get<bool>()
                       : std::isfinite(t.kpi->decay_time_s) || std::isfinite(t.kpi->damping_ratio);
    if (const auto r = it->find("reason"); r != it->end() && r->is_string()) {
      t.kpi->reason = r->get<std::string>();
    }
  }
  if (const auto it = m.find("loop"); it != m.end() && it->is_object()) {
    t.loop_overruns = Num(*it, "overruns");
    t.loop_period_max_ms = Num(*it, "wake_p99_us");
    if (t.loop_period_max_ms) *t.loop_period_max_ms *= 1e-3;
  }
  if (const auto it = m.find("valve_adaptation"); it != m.end() && it->is_object()) {
    ValveAdaptationInfo v;
    const auto flag = [&](const char* key) {
      const auto f = it->find(key);
      return f != it->end() && f->is_boolean() && f->get<bool>();
    };
    v.enabled = flag("enabled");
    v.applied = flag("applied");
    v.null_shift = Num(*it, "null_shift").value_or(0.0);
    v.dead_band_shift = Num(*it, "dead_band_shift").value_or(0.0);
    v.excited_s = Num(*it, "excited_s").value_or(0.0);
    t.valve_adaptation = v;
  }
  if (const auto it = m.find("commissioning"); it != m.end() && it->is_object()) {
    CommissioningInfo ci;
    ci.running = Str(*it, "running");
    ci.state = Str(*it, "state");
    ci.progress = Num(*it, "progress").value_or(0.0);
    ci.last = Str(*it, "last");
    if (const auto v = it->find("valve"); v != it->end() && v->is_object()) {
      ci.dead_band = Num(*v, "dead_band");
      ci.offset = Num(*v, "offset");
      ci.hysteresis = Num(*v, "hysteresis");
    }
    if (const auto f = it->find("modes_hz"); f != it->end() && f->is_array()) {
      for (const auto& x : *f) {
        if (x.is_number()) ci.modes_hz.push_back(x.get<double>());
      }
    }
    if (const auto g = it->find("suggestion"); g != it->end() && g->is_object()) {
      ci.suggested_c_N_per_m = Num(*g, "c_N_per_m");
      ci.suggested_d_Ns_per_m = Num(*g, "d_Ns_per_m");
      ci.predicted_settle_s = Num(*g, "predicted_settle_s");
    }
    t.commissioning = ci;
  }
  const auto pump = m.find("pump");
  const auto pose = m.find("pose");
  if ((pump != m.end() && pump->is_object()) || (pose != m.end() && pose->is_object())) {
    MachineInfo mi;
    const auto flag = [](const json& j, const char* k) {
      const auto f = j.find(k);
      return f != j.end() && f->is_boolean() && f->get<bool>();
    };
    if (pump != m.end() && pump->is_object()) {
      if (const std::string st = Str(*pump, "state"); !st.empty()) mi.pump_state = st;
      mi.pumping = flag(*pump, "pumping");
      mi.line_filled = flag(*pump, "line_filled");
      mi.strokes = Num(*pump, "strokes").value_or(0.0);
      mi.delivery_rate_m3_h = Num(*pump, "delivery_rate_m3_h").value_or(0.0);
    }
    if (pose != m.end() && pose->is_object()) {
      if (const std::string st = Str(*pose, "state"); !st.empty()) mi.pose_state = st;
      if (const auto a = pose->find("inclination_deg");
          a != pose->end() && a->is_array() && a->size() == mi.inclination_deg.size()) {
        for (std::size_t i = 0; i < mi.inclination_deg.size(); ++i) {
          mi.inclination_deg[i] = (*a)[i].is_number() ? (*a)[i].get<double>() : 0.0;
        }
      }
    }
    if (const auto sc = m.find("schedule"); sc != m.end() && sc->is_object()) {
      mi.schedule_enabled = flag(*sc, "enabled");
      mi.schedule_active = flag(*sc, "active");
      if (const auto w = sc->find("weights"); w != sc->end() && w->is_array()) {
        for (const json& x : *w) mi.schedule_weights.push_back(x.is_number() ? x.get<double>() : 0);
      }
      if (const auto at = sc->find("at_pose"); at != sc->end() && at->is_object()) {
        mi.schedule_c_N_per_m = Num(*at, "c_N_per_m");
        mi.schedule_d_Ns_per_m = Num(*at, "d_Ns_per_m");
      }
    }
    t.machine = mi;
  }
  return t;
}

std::vector<SchedulePointInfo> ParseSchedule(const json& welcome) {
  std::vector<SchedulePointInfo> out;
  const auto it = welcome.find("schedule");
  if (it == welcome.end() || !it->is_array()) return out;
  for (const json& q : *it) {
    if (!q.is_object()) continue;
    SchedulePointInfo p;
    p.name = Str(q, "name");
    if (const auto a = q.find("inclination_deg");
        a != q.end() && a->is_array() && a->size() == p.inclination_deg.size()) {
      for (std::size_t i = 0; i < p.inclination_deg.size(); ++i) {
        p.inclination_deg[i] = (*a)[i].is_number() ? (*a)[i].get<double>() : 0.0;
      }
    }
    if (const std::string line = Str(q, "line"); !line.empty()) p.line = line;
    p.c_N_per_m = Num(q, "c_N_per_m").value_or(kNaN);
    p.d_Ns_per_m = Num(q, "d_Ns_per_m").value_or(kNaN);
    out.push_back(std::move(p));
  }
  return out;
}

std::vector<ParamEntry> ParseParams(const json& welcome) {
  std::vector<ParamEntry> out;
  const auto it = welcome.find("params");
  if (it == welcome.end() || !it->is_array()) return out;
  for (const json& p : *it) {
    if (!p.is_object()) continue;
    ParamEntry e;
    e.name = Str(p, "name");
    if (e.name.empty()) continue;
    e.value = NumOrNaN(p, "value");
    e.min = NumOrNaN(p, "min");
    e.max = NumOrNaN(p, "max");
    e.unit = Str(p, "unit");
    e.technician_only = Str(p, "access") == "technician";
    e.description = Str(p, "description");
    out.push_back(std::move(e));
  }
  return out;
}

json CommandMessage(const Command& c) {
  const auto id = static_cast<std::int64_t>(c.id);
  switch (c.kind) {
    case Command::Kind::kDamping:
      return ipc::make_command(id, ipc::cmd::kDamping, {{"on", c.on}});
    case Command::Kind::kSet:
      return ipc::make_command(id, ipc::cmd::kSet, {{c.name, c.value}});
    case Command::Kind::kSetParam:
      return ipc::make_command(id, ipc::cmd::kSetParam, {{"name", c.name}, {"value", c.value}});
    case Command::Kind::kJog:
      return ipc::make_command(id, ipc::cmd::kJog, {{"rate_m_s", c.value}});
    case Command::Kind::kHeartbeat:
      return ipc::make_command(id, ipc::cmd::kHeartbeat);
    case Command::Kind::kAck:
      return ipc::make_command(id, ipc::cmd::kAck);
    case Command::Kind::kSessions:
      return ipc::make_command(id, ipc::cmd::kSessions, {{"limit", 50}});
    case Command::Kind::kCommission:
      return ipc::make_command(id, ipc::cmd::kCommission, {{"action", c.name}});
    case Command::Kind::kSession:
      // Every k-th row up to 200k: enough for a plot of an hour at 50 Hz.
      return ipc::make_command(id, ipc::cmd::kSession,
                               {{"id", c.session_id}, {"telemetry", true}, {"max_rows", 200000}});
  }
  return ipc::make_command(id, ipc::cmd::kHeartbeat);
}

IpcClient::IpcClient(Options options)
    : options_(std::move(options)),
      backoff_s_(options_.backoff_min_s),
      next_private_id_(kPrivateIdBase) {}

IpcClient::~IpcClient() {
  if (fd_ >= 0) ::close(fd_);
}

void IpcClient::Drop(AppModel& model, const std::string& reason, double now_s) {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  phase_ = Phase::kIdle;
  decoder_ = ipc::FrameDecoder();
  unsent_.clear();
  sent_.clear();
  sessions_.clear();
  next_attempt_s_ = now_s + backoff_s_;
  backoff_s_ = std::min(backoff_s_ * 2, options_.backoff_max_s);
  model.OnDisconnected(reason, next_attempt_s_, now_s);
}

void IpcClient::TryConnect(AppModel& model, double now_s) {
  model.OnConnecting(options_.socket_path, now_s);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  if (options_.socket_path.empty() || options_.socket_path.size() >= sizeof addr.sun_path) {
    Drop(model, "socket path '" + options_.socket_path + "' is empty or too long", now_s);
    return;
  }
  std::memcpy(addr.sun_path, options_.socket_path.c_str(), options_.socket_path.size() + 1);
  fd_ = ::socket(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd_ < 0) {
    Drop(model, std::string("socket: ") + std::strerror(errno), now_s);
    return;
  }
  // A Unix socket connects or fails at once; EAGAIN (backlog full) is retried like a failure.
  if (::connect(fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
    Drop(model, options_.socket_path + ": " + std::strerror(errno), now_s);
    return;
  }
  Queue(ipc::make_hello(options_.client_name, options_.client_version));
  phase_ = Phase::kHelloSent;
  hello_sent_s_ = now_s;
}

void IpcClient::Queue(const json& msg) { unsent_ += ipc::encode_frame(msg); }

bool IpcClient::Flush(AppModel& model, double now_s) {
  while (!unsent_.empty()) {
    const ssize_t n = ::send(fd_, unsent_.data(), unsent_.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n > 0) {
      unsent_.erase(0, static_cast<std::size_t>(n));
      continue;
    }
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) break;
    if (n < 0 && errno == EINTR) continue;
    Drop(model, std::string("send: ") + std::strerror(errno), now_s);
    return false;
  }
  if (unsent_.size() > options_.max_unsent_bytes) {
    Drop(model, "the daemon does not read its socket", now_s);
    return false;
  }
  return true;
}

bool IpcClient::ReadAll(AppModel& model, double now_s) {
  char buf[16384];
  for (;;) {
    const ssize_t n = ::recv(fd_, buf, sizeof buf, MSG_DONTWAIT);
    if (n > 0) {
      decoder_.feed(buf, static_cast<std::size_t>(n));
      for (;;) {
        ipc::FrameDecoder::Result r = decoder_.next();
        if (r.status == ipc::FrameDecoder::Status::kNeedMore) break;
        if (r.status == ipc::FrameDecoder::Status::kBadLength) {
          Drop(model, "framing error from the daemon: " + r.error, now_s);
          return false;
        }
        if (r.status == ipc::FrameDecoder::Status::kBadFrame) continue;  // skipped, stream intact
        Dispatch(model, r.message, now_s);
        if (fd_ < 0) return false;  // Dispatch dropped the connection
      }
      continue;
    }
    if (n == 0) {
      Drop(model, "the daemon closed the connection", now_s);
      return false;
    }
    if (errno == EAGAIN || errno == EWOULDBLOCK) return true;
    if (errno == EINTR) continue;
    Drop(model, std::string("recv: ") + std::strerror(errno), now_s);
    return false;
  }
}

void IpcClient::Dispatch(AppModel& model, const json& m, double now_s) {
  const std::string type = Str(m, "type");
  if (type == ipc::msg::kTelemetry) {
    if (phase_ == Phase::kReady) model.OnTelemetry(ParseTelemetry(m), now_s);
  } else if (type == ipc::msg::kWelcome) {
    const auto role = ipc::role_from_name(Str(m, "role"));
    model.OnWelcome(role == ipc::Role::kTechnician ? Role::kTechnician : Role::kOperator,
                    ParseParams(m), now_s);
    model.OnSchedule(ParseSchedule(m));
    phase_ = Phase::kReady;
    backoff_s_ = options_.backoff_min_s;
    Queue(ipc::make_command(next_private_id_++, ipc::cmd::kSubscribe,
                            {{"rate_hz", options_.subscribe_rate_hz}}));
  } else if (type == ipc::msg::kError) {
    // Before the welcome the daemon closes after an error; after it, an error means the stream
    // is in doubt. Either way: start over, with the daemon's words as the reason.
    Drop(model, "daemon: " + Str(m, "error"), now_s);
  } else if (type == ipc::msg::kReply) {
    const std::int64_t id = m.value("id", std::int64_t{-1});
    const bool ok = m.value("ok", false);
    std::string error = Str(m, "error");
    if (const std::string reason = Str(m, "reason");
        !reason.empty() && error.find(reason) == std::string::npos) {
      error += error.empty() ? reason : " (" + reason + ")";
    }
    const auto kind = sent_.find(id);
    if (kind != sent_.end()) {
      if (ok && kind->second == Command::Kind::kSessions) {
        std::vector<SessionSummary> list;
        for (const json& s : m.value("sessions", json::array())) {
          SessionSummary summary;
          summary.id = s.value("id", std::int64_t{0});
          const double started = NumOrNaN(s, "started_unix_s");
          const double ended = NumOrNaN(s, "ended_unix_s");
          summary.started = FormatUnixTime(started);
          summary.duration_s = std::isfinite(ended) ? ended - started : 0;
          summary.note = Str(s, "end_reason");
          if (summary.note.empty()) summary.note = "running";
          list.push_back(summary);
        }
        model.OnSessions(std::move(list), now_s);
      }
      if (ok && kind->second == Command::Kind::kSession) {
        PendingSession& ps = sessions_[id];
        ps.command_id = id;
        const json s = m.value("session", json::object());
        ps.data.summary.id = s.value("id", std::int64_t{0});
        ps.data.summary.started = FormatUnixTime(NumOrNaN(s, "started_unix_s"));
        ps.data.summary.note = Str(s, "end_reason");
      }
      sent_.erase(kind);
    }
    model.OnReply(static_cast<std::uint64_t>(id), ok, error, now_s);
  } else if (type == ipc::msg::kSessionData) {
    const auto it = sessions_.find(m.value("id", std::int64_t{-1}));
    if (it == sessions_.end()) return;
    SessionData& d = it->second.data;
    const std::string table = Str(m, "table");
    const json cols = m.value("columns", json::array());
    auto col = [&](const char* name) -> int {
      for (std::size_t i = 0; i < cols.size(); ++i) {
        if (cols[i] == name) return static_cast<int>(i);
      }
      return -1;
    };
    auto num = [](const json& row, int i) {
      return i >= 0 && i < static_cast<int>(row.size()) && row[i].is_number() ? row[i].get<double>()
                                                                              : kNaN;
    };
    const json rows = m.value("rows", json::array());
    if (table == "telemetry") {
      const int t = col("t_s"), f = col("rod_force_N"), pos = col("piston_position_m"),
                v = col("v_set_m_s"), u = col("valve_command"), st = col("state");
      for (const json& row : rows) {
        const DampingState state = st >= 0 && st < static_cast<int>(row.size())
                                       ? StateOf(row[st])
                                       : DampingState::kUnknown;
        d.samples.push_back(
            {num(row, t), num(row, f), num(row, pos), num(row, v), num(row, u), state});
      }
    } else if (table == "kpis") {
      const int a = col("start_t_s"), b = col("end_t_s"), s0 = col("amplitude_start_N"),
                sm = col("amplitude_max_N"), se = col("amplitude_end_N"), dt = col("decay_time_s"),
                z = col("damping_ratio");
      for (const json& row : rows) {
        d.kpis.push_back({num(row, a), num(row, b), num(row, s0), num(row, sm), num(row, se),
                          num(row, dt), num(row, z)});
      }
    } else if (table == "events") {
      const int t = col("t_s"), k = col("kind");
      for (const json& row : rows) {
        const std::string kind = k >= 0 && k < static_cast<int>(row.size()) && row[k].is_string()
                                     ? row[k].get<std::string>()
                                     : "";
        d.events.push_back({num(row, t), kind, ""});
      }
    }
  } else if (type == ipc::msg::kSessionEnd) {
    const auto it = sessions_.find(m.value("id", std::int64_t{-1}));
    if (it == sessions_.end()) return;
    SessionData d = std::move(it->second.data);
    sessions_.erase(it);
    std::sort(d.samples.begin(), d.samples.end(),
              [](const SessionSample& a, const SessionSample& b) { return a.t_s < b.t_s; });
    if (!d.samples.empty()) {
      d.summary.duration_s = d.samples.back().t_s - d.samples.front().t_s;
    }
    model.OnSession(std::move(d), now_s);
  } else if (type == ipc::msg::kEvent) {
    // Keep the parameter table current when anyone (this HMI, boomdampctl) changes a value.
    if (Str(m, "kind") == "param_changed") {
      if (const auto v = Num(m, "new")) model.OnParamValue(Str(m, "name"), *v);
    }
  }
}

void IpcClient::SendOutbox(AppModel& model) {
  for (const Command& c : model.TakeOutbox()) {
    sent_[static_cast<std::int64_t>(c.id)] = c.kind;
    Queue(CommandMessage(c));
  }
}

void IpcClient::Poll(AppModel& model, double now_s) {
  if (phase_ == Phase::kIdle) {
    if (now_s < next_attempt_s_) return;
    TryConnect(model, now_s);
    if (fd_ < 0) return;
  }
  if (!ReadAll(model, now_s)) return;
  if (phase_ == Phase::kHelloSent && now_s - hello_sent_s_ > options_.hello_timeout_s) {
    Drop(model, "no welcome from the daemon", now_s);
    return;
  }
  if (phase_ == Phase::kReady) SendOutbox(model);
  Flush(model, now_s);
}

}  // namespace boomdamp::hmi
