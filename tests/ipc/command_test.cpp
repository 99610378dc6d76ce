// The pure command handler (issue 21, item 2): every command x role x bad argument as one row,
// the way tests/safety/supervisor_test.cpp walks every state x event. No socket, no daemon: the
// message and the context in, the decision out.
#include "boomdamp/server/command.hpp"

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "boomdamp/daemon/config.hpp"

using boomdamp::control::Access;
using boomdamp::control::ControllerParams;
using boomdamp::control::kParamSpecs;
using boomdamp::control::ParamSpec;
using boomdamp::ipc::Role;
using boomdamp::safety::Request;
using boomdamp::safety::State;
using boomdamp::server::CommandContext;
using boomdamp::server::CommandDecision;
using boomdamp::server::decide_command;
using Action = CommandDecision::Action;
using nlohmann::json;
namespace ipc = boomdamp::ipc;
namespace code = boomdamp::ipc::code;
namespace param = boomdamp::ipc::param;

namespace {

// The daemon's own config, its table entries at their defaults: c 9.3e5 in [3e5, 6e6] N/m,
// d 1.2e6 in [9e5, 4e6] N*s/m, jog at most 0.05 m/s.
ControllerParams defaults() {
  ControllerParams p =
      boomdamp::daemon::load_daemon_config(std::string(BOOMDAMP_ASSETS) + "/config/boomdampd.toml")
          .controller;
  for (const ParamSpec& s : kParamSpecs) p.*(s.field) = s.default_value;
  return p;
}

CommandContext context(Role role = Role::kOperator, State state = State::kStandby) {
  CommandContext ctx;
  ctx.role = role;
  ctx.params = defaults();
  ctx.state = state;
  ctx.telemetry_rate_hz = 100;
  return ctx;
}

json command(std::string_view cmd, json args = json::object()) {
  return ipc::make_command(7, cmd, std::move(args));
}

struct Row {
  const char* what;
  json message;
  Role role;
  State state;
  Action action;
  std::string_view code;  // kRefuse: the refusal's code
  const char* text;       // kRefuse: a part of its words
};

constexpr Role kOp = Role::kOperator;
constexpr Role kTech = Role::kTechnician;
constexpr State kStandby = State::kStandby;
constexpr State kDamping = State::kDamping;

std::vector<Row> table() {
  const json C = param::kC, CMax = param::kCMax, CMin = param::kCMin;
  return {
      // damping
      {"damping on",
       command("damping", {{"on", true}}),
       kOp,
       kStandby,
       Action::kLoopRequest,
       {},
       ""},
      {"damping off, technician",
       command("damping", {{"on", false}}),
       kTech,
       kDamping,
       Action::kLoopRequest,
       {},
       ""},
      {"damping without on", command("damping"), kOp, kStandby, Action::kRefuse, code::kInvalid,
       "damping needs \"on\""},
      {"damping on: 1", command("damping", {{"on", 1}}), kOp, kStandby, Action::kRefuse,
       code::kInvalid, "true or false"},
      {"damping, extra argument", command("damping", {{"on", true}, {"x", 1}}), kOp, kStandby,
       Action::kRefuse, code::kInvalid, "unknown argument 'x'"},
      // ack
      {"ack", command("ack"), kOp, State::kFault, Action::kLoopRequest, {}, ""},
      {"ack with an argument", command("ack", {{"on", true}}), kOp, State::kFault, Action::kRefuse,
       code::kInvalid, "unknown argument 'on'"},
      // set
      {"set c", command("set", {{"c_N_per_m", 1e6}}), kOp, kDamping, Action::kParams, {}, ""},
      {"set c and d",
       command("set", {{"c_N_per_m", 1e6}, {"d_Ns_per_m", 2e6}}),
       kOp,
       kStandby,
       Action::kParams,
       {},
       ""},
      {"set nothing", command("set"), kOp, kStandby, Action::kRefuse, code::kInvalid,
       "set needs a number"},
      {"set c a string", command("set", {{"c_N_per_m", "x"}}), kOp, kStandby, Action::kRefuse,
       code::kInvalid, "set needs a number"},
      {"set d a string", command("set", {{"c_N_per_m", 1e6}, {"d_Ns_per_m", "x"}}), kOp, kStandby,
       Action::kRefuse, code::kInvalid, "set needs a number"},
      {"set c above c_max", command("set", {{"c_N_per_m", 7e6}}), kOp, kStandby, Action::kRefuse,
       code::kRefused, "c_N_per_m 7e6 outside [3e5, 6e6] N/m"},
      {"set c past the table", command("set", {{"c_N_per_m", 1e9}}), kTech, kStandby,
       Action::kRefuse, code::kRefused, "outside"},
      {"set d below d_min", command("set", {{"d_Ns_per_m", 1e5}}), kOp, kStandby, Action::kRefuse,
       code::kRefused, "d_Ns_per_m 1e5 outside"},
      {"set, unknown argument", command("set", {{"e", 1}}), kOp, kStandby, Action::kRefuse,
       code::kInvalid, "unknown argument 'e'"},
      // set_param
      {"set_param c, operator",
       command("set_param", {{"name", C}, {"value", 1e6}}),
       kOp,
       kStandby,
       Action::kParams,
       {},
       ""},
      {"set_param c_max, operator", command("set_param", {{"name", CMax}, {"value", 5e6}}), kOp,
       kStandby, Action::kRefuse, code::kForbidden, "technician"},
      {"set_param c_max, technician",
       command("set_param", {{"name", CMax}, {"value", 5e6}}),
       kTech,
       kStandby,
       Action::kParams,
       {},
       ""},
      {"set_param c_min above c", command("set_param", {{"name", CMin}, {"value", 2e6}}), kTech,
       kStandby, Action::kRefuse, code::kRefused, ""},
      {"set_param unknown name", command("set_param", {{"name", "nope"}, {"value", 1}}), kTech,
       kStandby, Action::kRefuse, code::kInvalid, "unknown parameter 'nope'"},
      {"set_param without value", command("set_param", {{"name", C}}), kOp, kStandby,
       Action::kRefuse, code::kInvalid, "set_param needs"},
      {"set_param name a number", command("set_param", {{"name", 5}, {"value", 1}}), kOp, kStandby,
       Action::kRefuse, code::kInvalid, "set_param needs"},
      // jog
      {"jog while damping",
       command("jog", {{"rate_m_s", 0.02}}),
       kOp,
       kDamping,
       Action::kReply,
       {},
       ""},
      {"jog while degraded",
       command("jog", {{"rate_m_s", -0.01}}),
       kOp,
       State::kDegraded,
       Action::kReply,
       {},
       ""},
      {"jog in standby", command("jog", {{"rate_m_s", 0.01}}), kOp, kStandby, Action::kRefuse,
       code::kRefused, "only while damping (now standby)"},
      {"jog in hold", command("jog", {{"rate_m_s", 0.01}}), kTech, State::kHold, Action::kRefuse,
       code::kRefused, "(now hold)"},
      {"jog stop in standby",
       command("jog", {{"rate_m_s", 0}}),
       kOp,
       kStandby,
       Action::kReply,
       {},
       ""},
      {"jog too fast", command("jog", {{"rate_m_s", 0.06}}), kOp, kDamping, Action::kRefuse,
       code::kRefused, "rate_m_s 0.06 outside [-0.05, 0.05] m/s"},
      {"jog a string", command("jog", {{"rate_m_s", "fast"}}), kOp, kDamping, Action::kRefuse,
       code::kInvalid, "jog needs a number"},
      {"jog without rate", command("jog"), kOp, kDamping, Action::kRefuse, code::kInvalid,
       "jog needs a number"},
      // heartbeat, subscribe, unsubscribe, status
      {"heartbeat", command("heartbeat"), kOp, kStandby, Action::kReply, {}, ""},
      {"heartbeat with an argument", command("heartbeat", {{"x", 1}}), kOp, kStandby,
       Action::kRefuse, code::kInvalid, "unknown argument 'x'"},
      {"subscribe", command("subscribe"), kOp, kStandby, Action::kReply, {}, ""},
      {"subscribe at 0 Hz", command("subscribe", {{"rate_hz", 0}}), kOp, kStandby, Action::kRefuse,
       code::kInvalid, "rate_hz must be a number > 0"},
      {"subscribe at a string", command("subscribe", {{"rate_hz", "x"}}), kOp, kStandby,
       Action::kRefuse, code::kInvalid, "rate_hz must be a number > 0"},
      {"unsubscribe", command("unsubscribe"), kTech, kStandby, Action::kReply, {}, ""},
      {"status", command("status"), kOp, State::kFault, Action::kStatus, {}, ""},
      {"status with an argument", command("status", {{"all", true}}), kOp, kStandby,
       Action::kRefuse, code::kInvalid, "unknown argument 'all'"},
      // sessions, session
      {"sessions", command("sessions"), kOp, kStandby, Action::kSessions, {}, ""},
      {"sessions limit 0", command("sessions", {{"limit", 0}}), kOp, kStandby, Action::kRefuse,
       code::kInvalid, "limit must be an integer in [1, 200]"},
      {"sessions limit 201", command("sessions", {{"limit", 201}}), kOp, kStandby, Action::kRefuse,
       code::kInvalid, "limit must be"},
      {"sessions limit 1.5", command("sessions", {{"limit", 1.5}}), kOp, kStandby, Action::kRefuse,
       code::kInvalid, "limit must be"},
      {"session", command("session", {{"id", 3}}), kTech, kStandby, Action::kSession, {}, ""},
      {"session id a string", command("session", {{"id", "3"}}), kOp, kStandby, Action::kRefuse,
       code::kInvalid, "session needs an integer \"id\""},
      {"session telemetry 1", command("session", {{"id", 3}, {"telemetry", 1}}), kOp, kStandby,
       Action::kRefuse, code::kInvalid, "\"telemetry\" must be true or false"},
      {"session max_rows 0", command("session", {{"id", 3}, {"max_rows", 0}}), kOp, kStandby,
       Action::kRefuse, code::kInvalid, "max_rows must be an integer >= 1"},
      {"session, unknown argument", command("session", {{"id", 3}, {"from", 0}}), kOp, kStandby,
       Action::kRefuse, code::kInvalid, "unknown argument 'from'"},
      // the older form: arguments beside the envelope's fields, "id" the request's own
      {"session, older form",
       json{{"v", 1}, {"type", "command"}, {"id", 7}, {"cmd", "session"}, {"session_id", 2}},
       kOp,
       kStandby,
       Action::kSession,
       {},
       ""},
      {"session, older form without session_id",
       json{{"v", 1}, {"type", "command"}, {"id", 7}, {"cmd", "session"}}, kOp, kStandby,
       Action::kRefuse, code::kInvalid, "\"session_id\""},
      {"set, older form",
       json{{"v", 1}, {"type", "command"}, {"id", 7}, {"cmd", "set"}, {"c_N_per_m", 1e6}},
       kOp,
       kStandby,
       Action::kParams,
       {},
       ""},
      // commission (issue 17): technicians only, a test from STANDBY only
      {"commission valve",
       command("commission", {{"action", "valve"}}),
       kTech,
       kStandby,
       Action::kCommission,
       {},
       ""},
      {"commission boom",
       command("commission", {{"action", "boom"}}),
       kTech,
       kStandby,
       Action::kCommission,
       {},
       ""},
      {"commission by an operator", command("commission", {{"action", "show"}}), kOp, kStandby,
       Action::kRefuse, code::kForbidden, "for technicians"},
      {"commission while damping", command("commission", {{"action", "valve"}}), kTech, kDamping,
       Action::kRefuse, code::kRefused, "only in standby (now damping)"},
      {"commission hold",
       command("commission", {{"action", "hold"}}),
       kTech,
       kDamping,
       Action::kCommission,
       {},
       ""},
      {"commission stop",
       command("commission", {{"action", "stop"}}),
       kTech,
       kDamping,
       Action::kCommission,
       {},
       ""},
      {"commission show",
       command("commission", {{"action", "show"}}),
       kTech,
       State::kFault,
       Action::kCommission,
       {},
       ""},
      {"commission apply without a suggestion", command("commission", {{"action", "apply"}}), kTech,
       kStandby, Action::kRefuse, code::kRefused, "run the boom test first"},
      {"commission without an action", command("commission"), kTech, kStandby, Action::kRefuse,
       code::kInvalid, "valve, boom, hold, stop, show, apply or discard"},
      {"commission fly", command("commission", {{"action", "fly"}}), kTech, kStandby,
       Action::kRefuse, code::kInvalid, "valve, boom, hold, stop, show, apply or discard"},
      {"commission, extra argument", command("commission", {{"action", "show"}, {"x", 1}}), kTech,
       kStandby, Action::kRefuse, code::kInvalid, "unknown argument 'x'"},
      // the envelope
      {"unknown command", command("fly"), kTech, kStandby, Action::kRefuse, code::kInvalid,
       "unknown command 'fly'"},
      {"no id", json{{"v", 1}, {"type", "command"}, {"cmd", "status"}}, kOp, kStandby,
       Action::kProtocolError, ipc::error_code::kProtocol, "integer \"id\""},
      {"id 1.5", json{{"v", 1}, {"type", "command"}, {"id", 1.5}, {"cmd", "status"}}, kOp, kStandby,
       Action::kProtocolError, ipc::error_code::kProtocol, "integer \"id\""},
      {"no cmd", json{{"v", 1}, {"type", "command"}, {"id", 7}}, kOp, kStandby, Action::kRefuse,
       code::kInvalid, "a command needs a string \"cmd\""},
      {"args not an object",
       json{{"v", 1}, {"type", "command"}, {"id", 7}, {"cmd", "set"}, {"args", 5}}, kOp, kStandby,
       Action::kRefuse, code::kInvalid, "set: "},
  };
}

}  // namespace

TEST(CommandHandler, EveryCommandByRoleAndBadArgument) {
  for (const Row& row : table()) {
    SCOPED_TRACE(row.what);
    const CommandDecision d = decide_command(row.message, context(row.role, row.state));
    EXPECT_EQ(static_cast<int>(d.action), static_cast<int>(row.action));
    if (row.action == Action::kRefuse || row.action == Action::kProtocolError) {
      EXPECT_EQ(d.code, row.code);
      EXPECT_NE(d.text.find(row.text), std::string::npos) << d.text;
      EXPECT_FALSE(d.text.empty());
      EXPECT_TRUE(d.audit.empty()) << "a refusal changes nothing to audit but itself";
    } else {
      EXPECT_TRUE(d.counted);
    }
    if (row.action != Action::kProtocolError) {
      EXPECT_EQ(d.id, 7);
    }
  }
}

TEST(CommandHandler, EveryParameterByRole) {
  // Each entry set to its table default (a change for none, as the set is at its defaults) and
  // to its max: the operator may set only the operator's entries.
  for (const ParamSpec& s : kParamSpecs) {
    const std::string name = std::string(s.section) + "." + std::string(s.key);
    for (Role role : {Role::kOperator, Role::kTechnician}) {
      SCOPED_TRACE(name + " as " + ipc::role_name(role));
      const CommandDecision d = decide_command(
          command("set_param", {{"name", name}, {"value", s.default_value}}), context(role));
      if (role == Role::kOperator && s.access == Access::kTechnician) {
        EXPECT_EQ(static_cast<int>(d.action), static_cast<int>(Action::kRefuse));
        EXPECT_EQ(d.code, code::kForbidden);
      } else {
        ASSERT_EQ(static_cast<int>(d.action), static_cast<int>(Action::kParams)) << d.text;
        EXPECT_TRUE(d.audit.empty()) << "no entry changed";
        EXPECT_EQ(d.reply["name"], name);
        EXPECT_EQ(d.reply["old"], s.default_value);
      }
    }
  }
}

TEST(CommandHandler, ADampingRequestSaysWhatTheLoopIsAsked) {
  const CommandDecision on = decide_command(command("damping", {{"on", true}}), context());
  EXPECT_EQ(on.request, Request::kDampingOn);
  ASSERT_EQ(on.audit.size(), 1U);
  EXPECT_STREQ(on.audit[0].kind, "command");
  EXPECT_STREQ(on.audit[0].name, "damping");
  EXPECT_STREQ(on.audit[0].detail, "on");
  const CommandDecision off = decide_command(command("damping", {{"on", false}}), context());
  EXPECT_EQ(off.request, Request::kDampingOff);
  EXPECT_STREQ(off.audit[0].detail, "off");
  const CommandDecision ack = decide_command(command("ack"), context());
  EXPECT_EQ(ack.request, Request::kAck);
  EXPECT_STREQ(ack.audit[0].detail, "");
}

TEST(CommandHandler, ASetNamesTheWholeNewSetAndAuditsEachChange) {
  const CommandDecision d =
      decide_command(command("set", {{"c_N_per_m", 1e6}, {"d_Ns_per_m", 2e6}}), context());
  ASSERT_EQ(static_cast<int>(d.action), static_cast<int>(Action::kParams));
  EXPECT_EQ(d.params.c_N_per_m, 1e6);
  EXPECT_EQ(d.params.d_Ns_per_m, 2e6);
  EXPECT_EQ(d.reply["c_N_per_m"], 1e6);
  EXPECT_EQ(d.reply["d_Ns_per_m"], 2e6);
  ASSERT_EQ(d.audit.size(), 2U);
  EXPECT_STREQ(d.audit[0].kind, "param_changed");
  EXPECT_STREQ(d.audit[0].name, param::kC);
  EXPECT_EQ(d.audit[0].old_value, 9.3e5);
  EXPECT_EQ(d.audit[0].new_value, 1e6);
  EXPECT_STREQ(d.audit[1].name, param::kD);

  // Only c given: d stays as it runs, and the reply says so.
  const CommandDecision c_only = decide_command(command("set", {{"c_N_per_m", 1e6}}), context());
  EXPECT_EQ(c_only.reply["d_Ns_per_m"], 1.2e6);
  EXPECT_EQ(c_only.audit.size(), 1U);
  // The same value again: taken (and replied to) with nothing to audit.
  const CommandDecision same = decide_command(command("set", {{"c_N_per_m", 9.3e5}}), context());
  EXPECT_EQ(static_cast<int>(same.action), static_cast<int>(Action::kParams));
  EXPECT_TRUE(same.audit.empty());
}

TEST(CommandHandler, AJogLogsItsStartAndStopNotTheUpdatesBetween) {
  CommandContext ctx = context(Role::kOperator, State::kDamping);
  const CommandDecision start = decide_command(command("jog", {{"rate_m_s", 0.02}}), ctx);
  EXPECT_TRUE(start.heartbeat);
  ASSERT_TRUE(start.jog_rate_m_s);
  EXPECT_EQ(*start.jog_rate_m_s, 0.02);
  ASSERT_EQ(start.audit.size(), 1U);
  EXPECT_STREQ(start.audit[0].detail, "start 0.02");
  EXPECT_EQ(start.reply["rate_m_s"], 0.02);

  ctx.jog_rate_m_s = 0.02;
  EXPECT_TRUE(decide_command(command("jog", {{"rate_m_s", 0.03}}), ctx).audit.empty());
  const CommandDecision stop = decide_command(command("jog", {{"rate_m_s", 0}}), ctx);
  ASSERT_EQ(stop.audit.size(), 1U);
  EXPECT_STREQ(stop.audit[0].detail, "stop");
  // A stop is taken in any state: the panel must always be able to stop the boom.
  ctx.state = State::kFault;
  EXPECT_EQ(static_cast<int>(decide_command(command("jog", {{"rate_m_s", 0}}), ctx).action),
            static_cast<int>(Action::kReply));
}

TEST(CommandHandler, ASubscriptionGetsAtMostTheDaemonsRate) {
  const CommandContext ctx = context();  // telemetry at 100 Hz
  EXPECT_EQ(*decide_command(command("subscribe"), ctx).subscribe_hz, ipc::kDefaultSubscribeRateHz);
  EXPECT_EQ(*decide_command(command("subscribe", {{"rate_hz", 10}}), ctx).subscribe_hz, 10);
  const CommandDecision fast = decide_command(command("subscribe", {{"rate_hz", 500}}), ctx);
  EXPECT_EQ(*fast.subscribe_hz, 100);
  EXPECT_EQ(fast.reply["rate_hz"], 100);
  EXPECT_TRUE(decide_command(command("unsubscribe"), ctx).unsubscribe);
}

TEST(CommandHandler, SessionsNeedTheStoreAndOneStreamAtATime) {
  CommandContext ctx = context();
  const CommandDecision list = decide_command(command("sessions", {{"limit", 5}}), ctx);
  EXPECT_EQ(list.sessions_limit, 5);
  EXPECT_EQ(decide_command(command("sessions"), ctx).sessions_limit, 50);
  const CommandDecision one =
      decide_command(command("session", {{"id", 3}, {"telemetry", true}, {"max_rows", 100}}), ctx);
  EXPECT_EQ(static_cast<int>(one.action), static_cast<int>(Action::kSession));
  EXPECT_EQ(one.session_id, 3);
  EXPECT_TRUE(one.session_telemetry);
  EXPECT_EQ(one.session_max_rows, 100);
  // The older form's "session_id" (its "id" is the request's).
  const CommandDecision older = decide_command(
      json{{"v", 1}, {"type", "command"}, {"id", 9}, {"cmd", "session"}, {"session_id", 2}}, ctx);
  EXPECT_EQ(older.session_id, 2);
  EXPECT_EQ(older.id, 9);

  ctx.streaming = true;
  const CommandDecision busy = decide_command(command("session", {{"id", 3}}), ctx);
  EXPECT_EQ(busy.code, code::kRefused);
  EXPECT_NE(busy.text.find("still being sent"), std::string::npos);
  ctx.streaming = false;
  ctx.store_enabled = false;
  for (const json& m : {command("sessions"), command("session", {{"id", 3}})}) {
    const CommandDecision off = decide_command(m, ctx);
    EXPECT_EQ(off.code, code::kRefused) << m.dump();
    EXPECT_NE(off.text.find("store is disabled"), std::string::npos) << m.dump();
  }
}

namespace boomdamp::server {
namespace {

TEST(CommandHandler, CommissioningStartsOneTestAndAppliesTheSuggestionAudited) {
  CommandContext ctx = context(Role::kTechnician, State::kStandby);
  CommandDecision d = decide_command(command("commission", {{"action", "boom"}}), ctx);
  ASSERT_EQ(d.action, Action::kCommission);
  EXPECT_EQ(d.commission_op, CommandDecision::CommissionOp::kStart);
  EXPECT_EQ(d.commission_kind, commission::TestKind::kBoom);
  ASSERT_EQ(d.audit.size(), 1U);
  EXPECT_STREQ(d.audit[0].detail, "boom start");
  // Not beside another.
  ctx.commission_running = true;
  d = decide_command(command("commission", {{"action", "valve"}}), ctx);
  EXPECT_EQ(d.action, Action::kRefuse);
  EXPECT_NE(d.text.find("a test is running"), std::string::npos) << d.text;
  // A hold is no audit row (ten a second), a stop is.
  EXPECT_TRUE(decide_command(command("commission", {{"action", "hold"}}), ctx).audit.empty());
  EXPECT_EQ(decide_command(command("commission", {{"action", "stop"}}), ctx).audit.size(), 1U);
  // Apply: the suggestion becomes the set, each change audited as for `set`.
  ctx.commission_suggestion = std::pair{1.1e6, 1.3e6};
  d = decide_command(command("commission", {{"action", "apply"}}), ctx);
  ASSERT_EQ(d.action, Action::kParams);
  EXPECT_EQ(d.params.c_N_per_m, 1.1e6);
  EXPECT_EQ(d.params.d_Ns_per_m, 1.3e6);
  ASSERT_EQ(d.audit.size(), 2U);
  EXPECT_STREQ(d.audit[0].kind, "param_changed");
  EXPECT_TRUE(d.commission_apply) << "the apply is a commissioning record besides";
  EXPECT_EQ(d.params.valve_hysteresis, ctx.params.valve_hysteresis) << "no valve test: untouched";
  // After a valve test its play comes with it, as [valve] valve_hysteresis.
  ctx.commission_valve_hysteresis = 0.0088;
  d = decide_command(command("commission", {{"action", "apply"}}), ctx);
  ASSERT_EQ(d.action, Action::kParams);
  EXPECT_EQ(d.params.valve_hysteresis, 0.0088);
  EXPECT_EQ(d.params.c_N_per_m, 1.1e6);
  ASSERT_EQ(d.audit.size(), 3U);
  ctx.commission_valve_hysteresis.reset();
  // A suggestion outside the limits of now (changed since) is refused like any set.
  ctx.commission_suggestion = std::pair{9e6, 1.3e6};
  EXPECT_EQ(decide_command(command("commission", {{"action", "apply"}}), ctx).action,
            Action::kRefuse);
  // Discard: audited, not while a test runs, not for an operator; a plain `set` is no apply.
  d = decide_command(command("commission", {{"action", "discard"}}), ctx);
  EXPECT_EQ(d.action, Action::kRefuse) << "a test is still running";
  ctx.commission_running = false;
  d = decide_command(command("commission", {{"action", "discard"}}), ctx);
  ASSERT_EQ(d.action, Action::kCommission);
  EXPECT_EQ(d.commission_op, CommandDecision::CommissionOp::kDiscard);
  ASSERT_EQ(d.audit.size(), 1U);
  EXPECT_STREQ(d.audit[0].detail, "discard");
  EXPECT_EQ(decide_command(command("commission", {{"action", "discard"}}),
                           context(Role::kOperator, State::kStandby))
                .action,
            Action::kRefuse);
  EXPECT_FALSE(decide_command(command("set", {{"c_N_per_m", 1e6}}), ctx).commission_apply);
}

}  // namespace
}  // namespace boomdamp::server
