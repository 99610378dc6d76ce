#include "boomdamp/server/command.hpp"

#include <algorithm>
#include <cmath>
#include <initializer_list>

#include "boomdamp/server/param_check.hpp"

namespace boomdamp::server {

using nlohmann::json;
using Action = CommandDecision::Action;

namespace {

store::EventRow command_row(std::string_view name, std::string_view detail) {
  store::EventRow e;
  store::copy_text(e.kind, "command");
  store::copy_text(e.name, name);
  store::copy_text(e.detail, detail);
  return e;
}

// The rows of a parameter change: one per entry that changed.
void param_rows(const control::ControllerParams& before, const control::ControllerParams& after,
                std::vector<store::EventRow>* rows) {
  for (const control::ParamSpec& s : control::kParamSpecs) {
    const double was = before.*(s.field), is = after.*(s.field);
    if (was == is) continue;
    store::EventRow e;
    store::copy_text(e.kind, "param_changed");
    store::copy_text(e.name, std::string(s.section) + "." + std::string(s.key));
    e.has_values = true;
    e.old_value = was;
    e.new_value = is;
    rows->push_back(e);
  }
}

class Decider {
 public:
  Decider(const json& m, const CommandContext& ctx) : m_(m), ctx_(ctx) {}

  CommandDecision run() {
    const auto idp = m_.find("id");
    if (idp == m_.end() || !idp->is_number_integer()) {
      d_.action = Action::kProtocolError;
      d_.code = ipc::error_code::kProtocol;
      d_.text = "a command needs an integer \"id\"";
      return std::move(d_);
    }
    d_.id = idp->get<std::int64_t>();
    const auto cp = m_.find("cmd");
    if (cp == m_.end() || !cp->is_string()) {
      return refuse(ipc::code::kInvalid, "a command needs a string \"cmd\"");
    }
    d_.cmd = cp->get<std::string>();
    d_.counted = true;
    std::string args_error;
    a_ = ipc::command_args(m_, &args_error);
    if (a_ == nullptr) return refuse(ipc::code::kInvalid, d_.cmd + ": " + args_error);
    legacy_form_ = a_ == &m_;  // arguments beside the envelope's fields
    if (const std::string bad = unknown_argument(); !bad.empty()) {
      return refuse(ipc::code::kInvalid, d_.cmd + ": unknown argument '" + bad + "'");
    }
    const std::string& cmd = d_.cmd;
    if (cmd == ipc::cmd::kDamping || cmd == ipc::cmd::kAck) return damping_or_ack();
    if (cmd == ipc::cmd::kSet) return set();
    if (cmd == ipc::cmd::kSetParam) return set_param();
    if (cmd == ipc::cmd::kJog) return jog();
    if (cmd == ipc::cmd::kHeartbeat) {
      d_.heartbeat = true;
      return reply(ipc::make_reply(d_.id));
    }
    if (cmd == ipc::cmd::kSubscribe) return subscribe();
    if (cmd == ipc::cmd::kUnsubscribe) {
      d_.unsubscribe = true;
      return reply(ipc::make_reply(d_.id));
    }
    if (cmd == ipc::cmd::kStatus) {
      d_.action = Action::kStatus;
      return std::move(d_);
    }
    if (cmd == ipc::cmd::kSessions || cmd == ipc::cmd::kSession) return sessions_or_session();
    if (cmd == ipc::cmd::kCommission) return commission();
    return refuse(ipc::code::kInvalid, "unknown command '" + cmd + "'");
  }

 private:
  const json& args() const { return *a_; }

  CommandDecision refuse(std::string_view code, std::string text) {
    d_.action = Action::kRefuse;
    d_.code = code;
    d_.text = std::move(text);
    d_.audit.clear();
    return std::move(d_);
  }
  CommandDecision reply(json r) {
    d_.action = Action::kReply;
    d_.reply = std::move(r);
    return std::move(d_);
  }

  std::optional<double> number(const char* key) const {
    const auto it = args().find(key);
    if (it == args().end() || !it->is_number()) return std::nullopt;
    return it->get<double>();
  }

  std::string first_not_in(std::initializer_list<std::string_view> allowed) const {
    for (const auto& [k, v] : args().items()) {
      if (legacy_form_ && ipc::is_envelope_key(k)) continue;
      if (std::find(allowed.begin(), allowed.end(), k) == allowed.end()) return k;
    }
    return "";
  }
  std::string unknown_argument() const {
    const std::string& cmd = d_.cmd;
    if (cmd == ipc::cmd::kDamping) return first_not_in({"on"});
    if (cmd == ipc::cmd::kSet) return first_not_in({"c_N_per_m", "d_Ns_per_m"});
    if (cmd == ipc::cmd::kSetParam) return first_not_in({"name", "value"});
    if (cmd == ipc::cmd::kJog) return first_not_in({"rate_m_s"});
    if (cmd == ipc::cmd::kSubscribe) return first_not_in({"rate_hz"});
    if (cmd == ipc::cmd::kSessions) return first_not_in({"limit"});
    if (cmd == ipc::cmd::kCommission) return first_not_in({"action"});
    if (cmd == ipc::cmd::kSession)
      return first_not_in({"id", "session_id", "telemetry", "max_rows"});
    return first_not_in({});
  }

  CommandDecision damping_or_ack() {
    if (d_.cmd == ipc::cmd::kAck) {
      d_.request = safety::Request::kAck;
      d_.audit.push_back(command_row(d_.cmd, ""));
    } else {
      const auto it = args().find("on");
      if (it == args().end() || !it->is_boolean()) {
        return refuse(ipc::code::kInvalid, "damping needs \"on\": true or false");
      }
      const bool on = it->get<bool>();
      d_.request = on ? safety::Request::kDampingOn : safety::Request::kDampingOff;
      d_.audit.push_back(command_row(d_.cmd, on ? "on" : "off"));
    }
    d_.action = Action::kLoopRequest;
    return std::move(d_);
  }

  CommandDecision apply(std::span<const ParamChange> changes, json reply_when_taken) {
    ParamDecision pd = check_param_changes(ctx_.params, ctx_.role, changes);
    if (!pd.ok) return refuse(pd.code, std::move(pd.text));
    param_rows(ctx_.params, pd.next, &d_.audit);
    d_.action = Action::kParams;
    d_.params = pd.next;
    d_.reply = std::move(reply_when_taken);
    return std::move(d_);
  }

  CommandDecision set() {
    const auto c_new = number("c_N_per_m"), d_new = number("d_Ns_per_m");
    if ((args().contains("c_N_per_m") && !c_new) || (args().contains("d_Ns_per_m") && !d_new) ||
        (!c_new && !d_new)) {
      return refuse(ipc::code::kInvalid, "set needs a number c_N_per_m and/or d_Ns_per_m");
    }
    std::vector<ParamChange> changes;
    if (c_new) changes.push_back({control::find_param(ipc::param::kC), *c_new});
    if (d_new) changes.push_back({control::find_param(ipc::param::kD), *d_new});
    CommandDecision out = apply(changes, json());
    // The reply names the set as it will run (what was not given stays as it is).
    if (out.action == Action::kParams) {
      out.reply = ipc::make_reply(
          out.id, {{"c_N_per_m", out.params.c_N_per_m}, {"d_Ns_per_m", out.params.d_Ns_per_m}});
    }
    return out;
  }

  CommandDecision set_param() {
    const auto np = args().find("name");
    const auto value = number("value");
    if (np == args().end() || !np->is_string() || !value) {
      return refuse(ipc::code::kInvalid,
                    "set_param needs a string \"name\" and a number \"value\"");
    }
    const std::string name = np->get<std::string>();
    const control::ParamSpec* spec = control::find_param(name);
    if (spec == nullptr) return refuse(ipc::code::kInvalid, "unknown parameter '" + name + "'");
    const ParamChange change{spec, *value};
    const double old = ctx_.params.*(spec->field);
    return apply({&change, 1},
                 ipc::make_reply(d_.id, {{"name", name}, {"old", old}, {"value", *value}}));
  }

  CommandDecision jog() {
    const auto rate = number("rate_m_s");
    if (!rate) return refuse(ipc::code::kInvalid, "jog needs a number rate_m_s");
    const double max = ctx_.params.jog_rate_max_m_s;
    if (!(std::abs(*rate) <= max)) {
      return refuse(ipc::code::kRefused, "rate_m_s " + ipc::format_number(*rate) + " outside " +
                                             range_text(-max, max, "m/s"));
    }
    // The spring base moves the boom only through the spring, i.e. while damping (DEGRADED too): a
    // jog in STANDBY, HOLD or FAULT would be taken and do nothing, and a panel would say it moves.
    // A stop (rate 0) is always taken.
    if (*rate != 0 && ctx_.state != safety::State::kDamping &&
        ctx_.state != safety::State::kDegraded) {
      return refuse(ipc::code::kRefused,
                    std::string("the spring base moves only while damping (now ") +
                        safety::state_name(ctx_.state) + ")");
    }
    d_.heartbeat = true;
    d_.jog_rate_m_s = *rate;
    // Starts and stops are logged; the heartbeat-rate updates in between are not.
    const bool was = ctx_.jog_rate_m_s != 0, is = *rate != 0;
    if (was != is)
      d_.audit.push_back(command_row("jog", is ? "start " + ipc::format_number(*rate) : "stop"));
    return reply(ipc::make_reply(d_.id, {{"rate_m_s", *rate}}));
  }

  // Commissioning: the technician's. A test moves the boom by itself, so it starts only from
  // STANDBY (the loop checks again in the cycle that takes it) and never beside another.
  CommandDecision commission() {
    using Op = CommandDecision::CommissionOp;
    if (ctx_.role != ipc::Role::kTechnician) {
      return refuse(ipc::code::kForbidden, "commissioning is for technicians");
    }
    const auto ap = args().find("action");
    const std::string action =
        (ap != args().end() && ap->is_string()) ? ap->get<std::string>() : "";
    if (action == "valve" || action == "boom") {
      if (ctx_.state != safety::State::kStandby) {
        return refuse(ipc::code::kRefused,
                      std::string("a commissioning test starts only in standby (now ") +
                          safety::state_name(ctx_.state) + "): damping off first");
      }
      if (ctx_.commission_running) return refuse(ipc::code::kRefused, "a test is running");
      d_.commission_op = Op::kStart;
      d_.commission_kind =
          action == "valve" ? commission::TestKind::kValve : commission::TestKind::kBoom;
      d_.audit.push_back(command_row("commission", action + " start"));
    } else if (action == "hold") {
      d_.commission_op = Op::kHold;
    } else if (action == "stop") {
      d_.commission_op = Op::kStop;
      d_.audit.push_back(command_row("commission", "stop"));
    } else if (action == "show") {
      d_.commission_op = Op::kShow;
    } else if (action == "discard") {
      if (ctx_.commission_running) return refuse(ipc::code::kRefused, "a test is running");
      d_.commission_op = Op::kDiscard;
      d_.audit.push_back(command_row("commission", "discard"));
    } else if (action == "apply") {
      if (!ctx_.commission_suggestion) {
        return refuse(ipc::code::kRefused, "no suggestion to apply: run the boom test first");
      }
      const auto [c, d] = *ctx_.commission_suggestion;
      // With the valve test's play: leading the command through the play this valve has keeps
      // the suggestion from hunting at rest (README, "Commissioning a pump").
      const std::optional<double> h = ctx_.commission_valve_hysteresis;
      const ParamChange changes[] = {
          {control::find_param(ipc::param::kC), c},
          {control::find_param(ipc::param::kD), d},
          {control::find_param("valve.valve_hysteresis"), h.value_or(0)}};
      json reply{{"c_N_per_m", c}, {"d_Ns_per_m", d}};
      if (h) reply["valve_hysteresis"] = *h;
      CommandDecision out = apply(std::span<const ParamChange>(changes, h ? 3 : 2),
                                  ipc::make_reply(d_.id, std::move(reply)));
      out.commission_apply = out.action == Action::kParams;
      return out;
    } else {
      return refuse(ipc::code::kInvalid,
                    "commission needs \"action\": valve, boom, hold, stop, show, apply or "
                    "discard");
    }
    d_.action = Action::kCommission;
    return std::move(d_);
  }

  CommandDecision subscribe() {
    double rate = ipc::kDefaultSubscribeRateHz;
    if (args().contains("rate_hz")) {
      const auto r = number("rate_hz");
      if (!r || !(*r > 0)) return refuse(ipc::code::kInvalid, "rate_hz must be a number > 0");
      rate = *r;
    }
    rate = std::min(rate, ctx_.telemetry_rate_hz);
    d_.subscribe_hz = rate;
    return reply(ipc::make_reply(d_.id, {{"rate_hz", rate}}));
  }

  CommandDecision sessions_or_session() {
    if (!ctx_.store_enabled) {
      return refuse(ipc::code::kRefused, "the session store is disabled ([store] enabled = false)");
    }
    if (d_.cmd == ipc::cmd::kSessions) {
      if (const auto it = args().find("limit"); it != args().end()) {
        if (!it->is_number_integer() || it->get<std::int64_t>() < 1 ||
            it->get<std::int64_t>() > ipc::kMaxSessionsListed) {
          return refuse(ipc::code::kInvalid, "limit must be an integer in [1, " +
                                                 std::to_string(ipc::kMaxSessionsListed) + "]");
        }
        d_.sessions_limit = static_cast<int>(it->get<std::int64_t>());
      }
      d_.action = Action::kSessions;
      return std::move(d_);
    }
    // In the older form "id" is the envelope's (the request's own id): only "session_id".
    auto sid = args().find("session_id");
    if (sid == args().end() && !legacy_form_) sid = args().find("id");
    if (sid == args().end() || !sid->is_number_integer()) {
      return refuse(ipc::code::kInvalid,
                    legacy_form_
                        ? "session needs an integer \"session_id\" (or \"args\": {\"id\": N})"
                        : "session needs an integer \"id\"");
    }
    if (const auto t = args().find("telemetry"); t != args().end()) {
      if (!t->is_boolean())
        return refuse(ipc::code::kInvalid, "\"telemetry\" must be true or false");
      d_.session_telemetry = t->get<bool>();
    }
    if (const auto t = args().find("max_rows"); t != args().end()) {
      if (!t->is_number_integer() || t->get<std::int64_t>() < 1) {
        return refuse(ipc::code::kInvalid, "max_rows must be an integer >= 1");
      }
      d_.session_max_rows = t->get<std::int64_t>();
    }
    if (ctx_.streaming) {
      return refuse(ipc::code::kRefused, "a session is still being sent on this connection");
    }
    d_.session_id = sid->get<std::int64_t>();
    d_.action = Action::kSession;
    return std::move(d_);
  }

  const json& m_;
  const CommandContext& ctx_;
  const json* a_ = nullptr;
  bool legacy_form_ = false;
  CommandDecision d_;
};

}  // namespace

CommandDecision decide_command(const json& message, const CommandContext& ctx) {
  return Decider(message, ctx).run();
}

}  // namespace boomdamp::server
