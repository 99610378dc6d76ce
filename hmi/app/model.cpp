#include "model.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>

namespace boomdamp::hmi {

const char* DampingStateName(DampingState s) {
  switch (s) {
    case DampingState::kStandby:
      return "STANDBY";
    case DampingState::kDamping:
      return "DAMPING";
    case DampingState::kFault:
      return "FAULT";
    case DampingState::kHold:
      return "HOLD";
    case DampingState::kDegraded:
      return "DEGRADED";
    case DampingState::kUnknown:
      break;
  }
  return "UNKNOWN";
}

DampingState ParseDampingState(const std::string& s) {
  std::string u;
  for (char ch : s) u += static_cast<char>(std::toupper(static_cast<unsigned char>(ch)));
  if (u == "STANDBY") return DampingState::kStandby;
  if (u == "DAMPING") return DampingState::kDamping;
  if (u == "FAULT") return DampingState::kFault;
  if (u == "HOLD") return DampingState::kHold;
  if (u == "DEGRADED") return DampingState::kDegraded;
  return DampingState::kUnknown;
}

std::string ParamEntry::Section() const {
  const auto dot = name.find('.');
  return dot == std::string::npos ? "" : name.substr(0, dot);
}
std::string ParamEntry::Key() const {
  const auto dot = name.find('.');
  return dot == std::string::npos ? name : name.substr(dot + 1);
}

bool Limits::Known() const {
  return std::isfinite(c_min_N_per_m) && std::isfinite(c_max_N_per_m) &&
         std::isfinite(d_min_Ns_per_m) && std::isfinite(d_max_Ns_per_m);
}

namespace {
// 50 Hz telemetry for the 30 s plot with room to spare; a faster daemon only shortens what fits.
// Ten minutes of force at up to 100 Hz of telemetry (1 MB): the long trend reads the same ring.
constexpr std::size_t kForceCapacity = 65536;
constexpr std::size_t kStateCapacity = 1024;
constexpr std::size_t kMotionCapacity = 2048;
}  // namespace

AppModel::AppModel() : AppModel(Config{}) {}

AppModel::AppModel(const Config& config)
    : config_(config),
      force_(kForceCapacity),
      states_(kStateCapacity),
      velocity_(kMotionCapacity),
      v_set_(kMotionCapacity) {}

// ---- from the IPC client ----

void AppModel::OnConnecting(const std::string& socket_path, double now_s) {
  (void)now_s;
  link_.socket_path = socket_path;
  ++link_.attempts;
  link_.next_retry_s = kNaN;
  Touch();
}

void AppModel::OnWelcome(Role role, std::vector<ParamEntry> params, double now_s) {
  link_.phase = LinkPhase::kConnected;
  link_.changed_s = now_s;
  link_.attempts = 0;
  link_.last_error.clear();
  link_.next_retry_s = kNaN;
  welcomed_ = true;
  role_ = role;
  if (role_ != Role::kTechnician) screen = Screen::kOperator;
  params_ = std::move(params);
  // Until telemetry says otherwise, c and d are what the table holds.
  if (const ParamEntry* c = FindParam(ipc::param::kC)) c_N_per_m_ = c->value;
  if (const ParamEntry* d = FindParam(ipc::param::kD)) d_Ns_per_m_ = d->value;
  Touch();
}

void AppModel::OnSchedule(std::vector<SchedulePointInfo> points) {
  schedule_ = std::move(points);
  if (schedule_.empty() && tech_page == TechPage::kSchedule) tech_page = TechPage::kSessions;
  Touch();
}

void AppModel::OnDisconnected(const std::string& reason, double next_retry_s, double now_s) {
  if (link_.phase == LinkPhase::kConnected) {
    link_.phase = LinkPhase::kLost;
    link_.changed_s = now_s;
  }
  link_.last_error = reason;
  link_.next_retry_s = next_retry_s;
  // Nothing in flight will be answered now.
  for (const auto& [id, f] : in_flight_) {
    if (!f.purpose.empty()) {
      feedback_[f.purpose] = {false, false, "link lost before the daemon answered", now_s};
    }
  }
  in_flight_.clear();
  outbox_.clear();
  StopJogLocally();
  // From here the state is not known: the plot shades nothing until telemetry returns.
  if (states_.empty() || states_.back().value != static_cast<double>(DampingState::kUnknown)) {
    states_.Push(now_s, static_cast<double>(DampingState::kUnknown));
  }
  Touch();
}

void AppModel::OnTelemetry(const Telemetry& t, double now_s) {
  last_telemetry_s_ = now_s;
  if (t.rod_force_N) {
    force_N_ = *t.rod_force_N;
    force_.Push(now_s, force_N_);
  }
  if (t.piston_position_m) position_m_ = *t.piston_position_m;
  if (t.piston_velocity_m_s) {
    velocity_m_s_ = *t.piston_velocity_m_s;
    velocity_.Push(now_s, velocity_m_s_);
  }
  if (t.v_set_m_s) {
    v_set_now_m_s_ = *t.v_set_m_s;
    v_set_.Push(now_s, v_set_now_m_s_);
  }
  if (t.valve_command) valve_command_ = *t.valve_command;
  if (t.state) {
    if (states_.empty() || states_.back().value != static_cast<double>(*t.state)) {
      states_.Push(now_s, static_cast<double>(*t.state));
    }
    state_ = *t.state;
  }
  if (t.first_fault) first_fault_ = *t.first_fault;
  if (t.fault_action) fault_action_ = *t.fault_action;
  if (t.hold_cause) hold_cause_ = *t.hold_cause;
  if (t.state && *t.state != DampingState::kHold) hold_cause_.clear();
  if (t.sensor_lost) sensor_lost_ = *t.sensor_lost;
  first_fault_detail_ = {first_fault_, "latching", fault_action_};
  if (t.fault_details) {
    fault_details_ = *t.fault_details;
    have_fault_details_ = true;
  }
  if (t.faults) {
    faults_ = *t.faults;
    for (const std::string& f : faults_) {
      const bool known = std::any_of(alarms_.begin(), alarms_.end(),
                                     [&](const Alarm& a) { return a.name == f && a.Active(); });
      if (!known) alarms_.push_back({f, "", now_s, kNaN});
    }
    for (Alarm& a : alarms_) {
      if (a.Active() && std::find(faults_.begin(), faults_.end(), a.name) == faults_.end()) {
        a.cleared_s = now_s;
        // Cleared outside FAULT: it paused damping at most, and the daemon resumed by itself.
        a.transient = a.transient && state_ != DampingState::kFault;
      }
    }
    constexpr double kTransientHistory_s = 60;
    alarms_.erase(std::remove_if(alarms_.begin(), alarms_.end(),
                                 [&](const Alarm& a) {
                                   return !a.Active() && a.transient &&
                                          now_s - a.cleared_s > kTransientHistory_s;
                                 }),
                  alarms_.end());
  }
  if (!first_fault_.empty() && !fault_action_.empty()) {
    for (Alarm& a : alarms_) {
      if (a.name == first_fault_ && a.action.empty()) a.action = fault_action_;
    }
  }
  // Every active alarm gets its sentence, not only the first fault: the list agrees with the
  // banner whichever of them it names.
  for (const FaultDetail& d : fault_details_) {
    for (Alarm& a : alarms_) {
      if (a.name == d.name && a.Active() && a.action.empty()) a.action = d.action;
      if (a.name == d.name && a.Active()) a.transient = d.fault_class == "transient";
    }
  }
  if (t.c_N_per_m) c_N_per_m_ = *t.c_N_per_m;
  if (t.d_Ns_per_m) d_Ns_per_m_ = *t.d_Ns_per_m;
  if (t.limits) telemetry_limits_ = *t.limits;
  if (t.spring_base_m) spring_base_m_ = *t.spring_base_m;
  if (t.sensors_ready) sensors_ready_ = *t.sensors_ready, sensors_ready_known_ = true;
  if (t.data_age_ms) data_age_ms_ = *t.data_age_ms;
  if (t.kpi) kpis_ = *t.kpi;
  if (t.loop_overruns) loop_overruns_ = *t.loop_overruns;
  if (t.loop_period_max_ms) loop_period_max_ms_ = *t.loop_period_max_ms;
  if (t.valve_adaptation) valve_adaptation_ = t.valve_adaptation;
  if (t.commissioning) {
    commissioning_ = t.commissioning;
    if (commissioning_->running == "valve") wizard_step_ = WizardStep::kValve;
    if (commissioning_->running == "boom") wizard_step_ = WizardStep::kBoom;
  }
  if (t.machine) machine_ = *t.machine;
  Touch();
}

const FaultDetail* AppModel::BlockingFault() const {
  if (have_fault_details_) {
    // A transient blocks only once it has latched, i.e. it lasted or repeated too long: then it
    // is the first fault of the episode.
    for (const FaultDetail& d : fault_details_) {
      if (d.fault_class == "latching" ||
          (d.fault_class == "transient" && state_ == DampingState::kFault &&
           d.name == first_fault_)) {
        return &d;
      }
    }
    return nullptr;
  }
  if (first_fault_.empty() ||
      std::find(faults_.begin(), faults_.end(), first_fault_) == faults_.end()) {
    return nullptr;
  }
  // Kept in step with first_fault_ and fault_action_ by OnTelemetry.
  return &first_fault_detail_;
}

void AppModel::OnReply(std::uint64_t id, bool ok, const std::string& error, double now_s) {
  const auto it = in_flight_.find(id);
  if (it == in_flight_.end()) return;  // a heartbeat's, or one from before a reconnect
  const std::string purpose = it->second.purpose;
  const Command cmd = it->second.command;
  in_flight_.erase(it);
  if (purpose.empty()) return;
  feedback_[purpose] = {false, ok, ok ? "" : (error.empty() ? "refused" : error), now_s};
  if (ok && purpose == "ack") {
    alarms_.erase(
        std::remove_if(alarms_.begin(), alarms_.end(), [](const Alarm& a) { return !a.Active(); }),
        alarms_.end());
  }
  if (ok && cmd.kind == Command::Kind::kSetParam) OnParamValue(cmd.name, cmd.value);
  Touch();
}

void AppModel::OnParamValue(const std::string& name, double value) {
  for (ParamEntry& p : params_) {
    if (p.name == name) p.value = value;
  }
  Touch();
}

void AppModel::OnSessions(std::vector<SessionSummary> sessions, double now_s) {
  (void)now_s;
  sessions_ = std::move(sessions);
  Touch();
}

void AppModel::OnSession(SessionData session, double now_s) {
  (void)now_s;
  selected_session_ = session.summary.id;
  session_ = std::move(session);
  auto analysis = std::make_shared<SessionAnalysis>();
  analysis->episodes = FindEpisodes(session_->samples);
  analysis->comparison = CompareEpisodes(session_->samples, analysis->episodes);
  session_analysis_ = std::move(analysis);
  Touch();
}

void AppModel::OnTune(TuneStatus status) {
  tune_ = std::move(status);
  Touch();
}

// ---- what the views read ----

bool AppModel::LinkLive(double now_s) const {
  return link_.phase == LinkPhase::kConnected && std::isfinite(last_telemetry_s_) &&
         now_s - last_telemetry_s_ <= config_.stale_after_s;
}

bool AppModel::Live(double now_s) const {
  if (!LinkLive(now_s)) return false;
  if (sensors_ready_known_ && !sensors_ready_) return false;
  return !(std::isfinite(data_age_ms_) && data_age_ms_ > config_.max_data_age_ms);
}

std::string AppModel::NotLiveReason(double now_s) const {
  char buf[160];
  switch (link_.phase) {
    case LinkPhase::kConnecting:
      return link_.last_error.empty() ? "connecting to the daemon"
                                      : "no daemon: " + link_.last_error;
    case LinkPhase::kLost:
      return "link lost: " +
             (link_.last_error.empty() ? std::string("daemon gone") : link_.last_error);
    case LinkPhase::kConnected:
      break;
  }
  if (!std::isfinite(last_telemetry_s_)) return "no telemetry yet";
  if (now_s - last_telemetry_s_ > config_.stale_after_s) {
    std::snprintf(buf, sizeof buf, "no telemetry for %.1f s", now_s - last_telemetry_s_);
    return buf;
  }
  if (sensors_ready_known_ && !sensors_ready_) return "sensors not ready";
  if (std::isfinite(data_age_ms_) && data_age_ms_ > config_.max_data_age_ms) {
    std::snprintf(buf, sizeof buf, "sensor data %.0f ms old", data_age_ms_);
    return buf;
  }
  return "";
}

double AppModel::DataAge_s(double now_s) const {
  if (!std::isfinite(last_telemetry_s_)) return kNaN;
  return now_s - last_telemetry_s_ + (std::isfinite(data_age_ms_) ? data_age_ms_ * 1e-3 : 0.0);
}

bool AppModel::HasUnacknowledged() const {
  return state_ == DampingState::kFault ||
         std::any_of(alarms_.begin(), alarms_.end(), [](const Alarm& a) { return a.NeedsAck(); });
}

double AppModel::stroke_m() const {
  const ParamEntry* p = FindParam(ipc::param::kStroke);
  return p != nullptr && std::isfinite(p->value) && p->value > 0 ? p->value : 1.5;
}

bool AppModel::StaticLoad(double now_s, double* static_N, double* band_N) const {
  if (!force_.MeanSince(now_s - config_.history_s, static_N)) return false;
  *band_N = config_.band_fraction * std::abs(*static_N);
  return true;
}

Limits AppModel::limits() const {
  if (telemetry_limits_.Known()) return telemetry_limits_;
  Limits l;
  auto value = [this](const char* name) {
    const ParamEntry* p = FindParam(name);
    return p != nullptr ? p->value : kNaN;
  };
  l.c_min_N_per_m = value(ipc::param::kCMin);
  l.c_max_N_per_m = value(ipc::param::kCMax);
  l.d_min_Ns_per_m = value(ipc::param::kDMin);
  l.d_max_Ns_per_m = value(ipc::param::kDMax);
  return l;
}

const ParamEntry* AppModel::FindParam(const std::string& name) const {
  for (const ParamEntry& p : params_) {
    if (p.name == name) return &p;
  }
  return nullptr;
}

const Feedback* AppModel::FeedbackFor(const std::string& purpose, double now_s) const {
  const auto it = feedback_.find(purpose);
  if (it == feedback_.end()) return nullptr;
  if (!it->second.pending && now_s - it->second.t_s > config_.feedback_show_s) return nullptr;
  return &it->second;
}

bool AppModel::Pending(const std::string& purpose) const {
  const auto it = feedback_.find(purpose);
  return it != feedback_.end() && it->second.pending;
}

// ---- what the views want ----

std::uint64_t AppModel::Send(Command c, const std::string& purpose, double now_s) {
  Touch();
  // Never queue for later: a damping or jog request must not fire when a link comes back.
  if (link_.phase != LinkPhase::kConnected) {
    if (!purpose.empty()) feedback_[purpose] = {false, false, "not connected to the daemon", now_s};
    return 0;
  }
  c.id = next_id_++;
  outbox_.push_back(c);
  in_flight_[c.id] = {purpose, c};
  if (!purpose.empty()) feedback_[purpose] = {true, false, "", now_s};
  return c.id;
}

void AppModel::RequestDamping(bool on, double now_s) {
  Command c{Command::Kind::kDamping};
  c.on = on;
  Send(c, "damping", now_s);
}

void AppModel::RequestC(double c_N_per_m, double now_s) {
  const Limits l = limits();
  if (l.Known()) c_N_per_m = std::clamp(c_N_per_m, l.c_min_N_per_m, l.c_max_N_per_m);
  Command c{Command::Kind::kSet};
  c.name = "c_N_per_m";
  c.value = c_N_per_m;
  Send(c, "c", now_s);
}

void AppModel::RequestD(double d_Ns_per_m, double now_s) {
  const Limits l = limits();
  if (l.Known()) d_Ns_per_m = std::clamp(d_Ns_per_m, l.d_min_Ns_per_m, l.d_max_Ns_per_m);
  Command c{Command::Kind::kSet};
  c.name = "d_Ns_per_m";
  c.value = d_Ns_per_m;
  Send(c, "d", now_s);
}

double AppModel::SpringStretch_m() const {
  if (!(DampingActs(state_) || state_ == DampingState::kHold)) return kNaN;
  return spring_base_m_ - position_m_;
}

AppModel::Range AppModel::AllowedRange(const ParamEntry& e) const {
  Range r{e.min, e.max, false};
  const Limits l = limits();
  const auto narrow = [&r](double lo, double hi) {
    if (std::isfinite(lo) && lo > r.lo) {
      r.lo = lo;
      r.narrowed = true;
    }
    if (std::isfinite(hi) && hi < r.hi) {
      r.hi = hi;
      r.narrowed = true;
    }
  };
  const auto current = [this](const char* name, double telemetry) {
    if (std::isfinite(telemetry)) return telemetry;
    const ParamEntry* p = FindParam(name);
    return p != nullptr ? p->value : kNaN;
  };
  const double c = current(ipc::param::kC, c_N_per_m_);
  const double d = current(ipc::param::kD, d_Ns_per_m_);
  if (e.name == ipc::param::kC) narrow(l.c_min_N_per_m, l.c_max_N_per_m);
  if (e.name == ipc::param::kD) narrow(l.d_min_Ns_per_m, l.d_max_Ns_per_m);
  if (e.name == ipc::param::kCMin) narrow(kNaN, c);
  if (e.name == ipc::param::kCMax) narrow(c, kNaN);
  if (e.name == ipc::param::kDMin) narrow(kNaN, d);
  if (e.name == ipc::param::kDMax) narrow(d, kNaN);
  return r;
}

void AppModel::RequestParam(const std::string& name, double value, double now_s) {
  if (const ParamEntry* p = FindParam(name)) {
    if (std::isfinite(p->min) && std::isfinite(p->max)) value = std::clamp(value, p->min, p->max);
  }
  RequestParamAsTyped(name, value, now_s);
}

void AppModel::RequestParamAsTyped(const std::string& name, double value, double now_s) {
  Command c{Command::Kind::kSetParam};
  c.name = name;
  c.value = value;
  Send(c, "param:" + name, now_s);
}

double AppModel::JogRate_m_s() const {
  const ParamEntry* p = FindParam(ipc::param::kJogRateMax);
  return p != nullptr && std::isfinite(p->value) && p->value > 0 ? p->value
                                                                 : config_.jog_rate_default_m_s;
}

void AppModel::StopJogLocally() {
  if (jog_direction_ != 0) jog_blocked_ = true;
  jog_direction_ = 0;
}

void AppModel::SetJogInput(int direction, double now_s) {
  direction = direction > 0 ? 1 : (direction < 0 ? -1 : 0);
  if (jog_blocked_) {
    if (direction == 0) {
      jog_blocked_ = false;
      Touch();
    }
    return;
  }
  // Moving the boom on data we cannot trust is what hold-to-move exists to prevent.
  if (direction != 0 && !Live(now_s)) {
    if (jog_direction_ != 0) {
      Command stop{Command::Kind::kJog};
      Send(stop, "jog", now_s);
      StopJogLocally();
    }
    return;
  }
  if (direction == jog_direction_) return;
  Command c{Command::Kind::kJog};
  c.value = direction * JogRate_m_s();
  jog_direction_ = direction;
  last_heartbeat_s_ = now_s;
  Send(c, "jog", now_s);
}

void AppModel::Acknowledge(double now_s) { Send(Command{Command::Kind::kAck}, "ack", now_s); }

void AppModel::CommissionHeld(const std::string& test, double now_s) {
  if (commission_held_ != test) {
    commission_held_ = test;
    Command c{Command::Kind::kCommission};
    c.name = test;
    Send(c, "commission", now_s);
    commission_hold_sent_s_ = now_s;
    return;
  }
  if (now_s - commission_hold_sent_s_ >= 0.1) {
    Command c{Command::Kind::kCommission};
    c.name = "hold";
    Send(c, "", now_s);
    commission_hold_sent_s_ = now_s;
  }
}

void AppModel::CommissionRelease(double now_s) {
  if (commission_held_.empty()) return;
  commission_held_.clear();
  Command c{Command::Kind::kCommission};
  c.name = "stop";
  Send(c, "", now_s);
}

void AppModel::CommissionApply(double now_s) {
  Command c{Command::Kind::kCommission};
  c.name = "apply";
  Send(c, "commission_apply", now_s);
}

void AppModel::CommissionDiscard(double now_s) {
  Command c{Command::Kind::kCommission};
  c.name = "discard";
  Send(c, "commission_discard", now_s);
  wizard_step_ = WizardStep::kValve;
}

void AppModel::RequestSessions(double now_s) {
  sessions_requested_ = true;
  Send(Command{Command::Kind::kSessions}, "sessions", now_s);
}

void AppModel::SelectSession(std::int64_t id, double now_s) {
  selected_session_ = id;
  Command c{Command::Kind::kSession};
  c.session_id = id;
  Send(c, "session", now_s);
}

void AppModel::Tick(double now_s) {
  if (jog_direction_ != 0 && link_.phase == LinkPhase::kConnected &&
      now_s - last_heartbeat_s_ >= config_.heartbeat_period_s) {
    last_heartbeat_s_ = now_s;
    Send(Command{Command::Kind::kHeartbeat}, "", now_s);
  }
}

std::vector<Command> AppModel::TakeOutbox() {
  std::vector<Command> out;
  out.swap(outbox_);
  return out;
}

const char* KpiReasonText(const std::string& reason) {
  if (reason == "calm") return "calm: no swing to measure";
  if (reason == "not_decaying") return "not decaying: the boom is being pushed";
  if (reason == "irregular") return "uneven swings: not one mode ringing";
  if (reason == "waiting") return "waiting for the boom to ring down";
  return "no free decay measured";
}

}  // namespace boomdamp::hmi
