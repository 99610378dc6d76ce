// What a command asks of the daemon, decided without doing it. Pure: the command message, the
// client's role and what the daemon is (its parameters, the loop's state, ...) in; a decision out.
// The IPC server (server.cpp) carries the decision out: it sends the reply or the refusal, queues
// the loop request, writes the parameters, audits the rows. No socket, store or clock here, so
// every command x role x bad argument is one table row of tests/ipc/command_test.cpp, and the
// fuzz target tests/fuzz/ipc_command.cpp reaches every branch at full speed.
//
// Refusals are decided here where the arguments alone decide them. What only the I/O can say (the
// loop's request queue full, a session that is not in the store, the store unreadable) the server
// refuses in the same form.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "boomdamp/commission/test_signal.hpp"
#include "boomdamp/control/params.hpp"
#include "boomdamp/ipc/protocol.hpp"
#include "boomdamp/safety/supervisor.hpp"
#include "boomdamp/store/records.hpp"

namespace boomdamp::server {

// What the handler knows: the client's role, and the daemon as the IPC thread last saw it.
struct CommandContext {
  ipc::Role role = ipc::Role::kNone;
  control::ControllerParams params{};             // the set the daemon runs with (as last written)
  safety::State state = safety::State::kStandby;  // the loop's state (its status, this cycle)
  double jog_rate_m_s = 0;                        // the spring base's jog now (0: still)
  double telemetry_rate_hz = 50;                  // the daemon's; a subscription gets at most this
  bool store_enabled = true;                      // [store] enabled
  bool streaming = false;  // a session is still being sent on this connection
  // Commissioning (issue 17): a test is running in the loop; the last boom test's suggestion.
  bool commission_running = false;
  std::optional<std::pair<double, double>> commission_suggestion;  // (c, d)
  // The last valve test's play, for [valve] valve_hysteresis (inside its range).
  std::optional<double> commission_valve_hysteresis;
};

struct CommandDecision {
  enum class Action : std::uint8_t {
    kProtocolError,  // no integer id: an error message (not a reply), nothing audited
    kRefuse,         // refused (code, text): audited as command_refused, sent once stored
    kReply,          // `reply` now; with the effects below (heartbeat, jog, subscription)
    kLoopRequest,    // damping / ack: `request` to the loop, whose outcome is the reply
    kParams,         // the set `params` to the loop; `reply` once it has taken it and it is stored
    kStatus,         // the status reply (the server has the live figures)
    kSessions,       // the list of stored sessions (`sessions_limit` of them)
    kSession,        // one stored session, streamed (`session_*`)
    kCommission,     // a commissioning test: start, hold, stop or show (`commission_*`)
  };
  Action action = Action::kProtocolError;
  std::int64_t id = 0;
  std::string cmd = "?";
  bool counted = false;   // a command with a name (ServerStats::commands)
  std::string_view code;  // kRefuse: an ipc::code; kProtocolError: ipc::error_code::kProtocol
  std::string text;       // kRefuse / kProtocolError: the words
  nlohmann::json reply;   // kReply; kParams: the reply once taken
  // Rows to audit when carried out (the server fills in who and when): the command (damping, ack,
  // a jog's start or stop), each changed parameter (param_changed, old and new value).
  std::vector<store::EventRow> audit;

  safety::Request request = safety::Request::kDampingOn;  // kLoopRequest
  control::ControllerParams params{};                     // kParams: the whole new set

  // kReply's effects.
  bool heartbeat = false;              // jog, heartbeat: the operator's panel is alive
  std::optional<double> jog_rate_m_s;  // jog: the new rate
  std::optional<double> subscribe_hz;  // subscribe: the rate granted
  bool unsubscribe = false;

  int sessions_limit = 50;                    // kSessions
  std::int64_t session_id = 0;                // kSession
  bool session_telemetry = false;             // kSession: with its telemetry rows
  std::int64_t session_max_rows = 1'000'000;  // kSession: at most this many telemetry rows

  enum class CommissionOp : std::uint8_t { kStart, kHold, kStop, kShow, kDiscard };
  CommissionOp commission_op = CommissionOp::kShow;                    // kCommission
  commission::TestKind commission_kind = commission::TestKind::kNone;  // kStart
  bool commission_apply = false;  // kParams: `commission apply` (a commissioning row besides)
};

// `message` is a decoded frame of type "command" (ipc::FrameDecoder checked the envelope).
CommandDecision decide_command(const nlohmann::json& message, const CommandContext& ctx);

}  // namespace boomdamp::server
