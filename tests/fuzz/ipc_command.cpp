// Fuzz target: the IPC server's command handler (daemon/ipc/src/command.cpp) directly, without the
// socket: every branch of every command at full speed (through the socket, fuzz_ipc_server, ~100
// execs/s). The input is the ipc_server target's: byte 0, then frames (u32 LE length + JSON), so
// the two share seeds. Byte 0 also chooses the context: the client's role, the loop's state, a
// session being streamed, the store enabled, the spring base jogging, a commissioning test
// running (with a suggestion to apply).
//
// Each decoded message goes to decide_command(); what it decides must be what the daemon promises
// to do and nothing else (checked below), and its effects carry over to the next message as in the
// daemon (a set stays set, a jog keeps going).
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>

#include "boomdamp/control/params.hpp"
#include "boomdamp/ipc/protocol.hpp"
#include "boomdamp/server/command.hpp"
#include "fuzz_check.hpp"

namespace ipc = boomdamp::ipc;
namespace control = boomdamp::control;
namespace safety = boomdamp::safety;
using boomdamp::server::CommandContext;
using boomdamp::server::CommandDecision;
using Action = CommandDecision::Action;
using nlohmann::json;

namespace {

CommandContext context_of(std::uint8_t b) {
  CommandContext ctx;
  ctx.role = (b & 1U) != 0 ? ipc::Role::kTechnician : ipc::Role::kOperator;
  ctx.state = static_cast<safety::State>((b >> 1U) % 5U);
  ctx.streaming = (b & 0x10U) != 0;
  ctx.store_enabled = (b & 0x20U) == 0;
  ctx.jog_rate_m_s = (b & 0x40U) != 0 ? 0.01 : 0.0;
  // A commissioning test running, and the last boom test's suggestion to apply.
  ctx.commission_running = (b & 0x80U) != 0;
  if ((b & 0x80U) != 0) ctx.commission_suggestion = std::pair{1.1e6, 1.3e6};
  ctx.params = control::default_params();
  ctx.telemetry_rate_hz = 100;
  return ctx;
}

bool is_refusal_code(std::string_view c) {
  return c == ipc::code::kInvalid || c == ipc::code::kRefused || c == ipc::code::kForbidden;
}

void check(const json& m, CommandContext* ctx) {
  const CommandDecision d = boomdamp::server::decide_command(m, *ctx);
  const auto id = m.find("id");
  const bool has_id = id != m.end() && id->is_number_integer();
  FUZZ_CHECK((d.action == Action::kProtocolError) == !has_id);
  if (has_id) FUZZ_CHECK(d.id == id->get<std::int64_t>());
  switch (d.action) {
    case Action::kProtocolError:
      FUZZ_CHECK(d.code == ipc::error_code::kProtocol && !d.text.empty() && !d.counted);
      return;
    case Action::kRefuse:
      FUZZ_CHECK(is_refusal_code(d.code) && !d.text.empty());
      FUZZ_CHECK(d.audit.empty());  // a refusal changes nothing
      return;
    case Action::kLoopRequest:
      FUZZ_CHECK(d.cmd == ipc::cmd::kDamping || d.cmd == ipc::cmd::kAck);
      FUZZ_CHECK(d.audit.size() == 1);
      return;
    case Action::kParams: {
      const control::ControllerParams& p = d.params;
      FUZZ_CHECK(control::validate(p).empty());
      FUZZ_CHECK(p.c_N_per_m >= p.c_min_N_per_m && p.c_N_per_m <= p.c_max_N_per_m);
      FUZZ_CHECK(p.d_Ns_per_m >= p.d_min_Ns_per_m && p.d_Ns_per_m <= p.d_max_Ns_per_m);
      std::size_t changed = 0;
      for (const control::ParamSpec& s : control::kParamSpecs) {
        const double was = ctx->params.*(s.field), is = p.*(s.field);
        if (was == is) continue;
        ++changed;
        FUZZ_CHECK(std::isfinite(is) && is >= s.min && is <= s.max);
        // An operator changes only the operator's entries.
        FUZZ_CHECK(ctx->role == ipc::Role::kTechnician || s.access == control::Access::kOperator);
      }
      FUZZ_CHECK(d.audit.size() == changed);  // every change audited, nothing else
      FUZZ_CHECK(d.reply.is_object() && d.reply["ok"] == true);
      (void)ipc::encode_frame(d.reply);
      ctx->params = p;
      return;
    }
    case Action::kReply:
      FUZZ_CHECK(d.reply.is_object() && d.reply["ok"] == true);
      (void)ipc::encode_frame(d.reply);
      if (d.jog_rate_m_s) {
        const double r = *d.jog_rate_m_s;
        FUZZ_CHECK(std::abs(r) <= ctx->params.jog_rate_max_m_s);
        FUZZ_CHECK(r == 0 || ctx->state == safety::State::kDamping ||
                   ctx->state == safety::State::kDegraded);
        FUZZ_CHECK(d.audit.size() == ((ctx->jog_rate_m_s != 0) != (r != 0) ? 1U : 0U));
        ctx->jog_rate_m_s = r;
      } else {
        FUZZ_CHECK(d.audit.empty());
      }
      if (d.subscribe_hz)
        FUZZ_CHECK(*d.subscribe_hz > 0 && *d.subscribe_hz <= ctx->telemetry_rate_hz);
      return;
    case Action::kStatus:
      FUZZ_CHECK(d.audit.empty());
      return;
    case Action::kSessions:
      FUZZ_CHECK(ctx->store_enabled);
      FUZZ_CHECK(d.sessions_limit >= 1 && d.sessions_limit <= ipc::kMaxSessionsListed);
      return;
    case Action::kSession:
      FUZZ_CHECK(ctx->store_enabled && !ctx->streaming && d.session_max_rows >= 1);
      return;
    case Action::kCommission: {
      // Technicians only; a test starts only from STANDBY and never beside another; a discard
      // never while one runs; a start, a stop and a discard are audited, a hold (ten a second)
      // and a show are not.
      using Op = CommandDecision::CommissionOp;
      FUZZ_CHECK(ctx->role == ipc::Role::kTechnician);
      if (d.commission_op == Op::kStart) {
        FUZZ_CHECK(ctx->state == safety::State::kStandby && !ctx->commission_running);
        FUZZ_CHECK(d.commission_kind == boomdamp::commission::TestKind::kValve ||
                   d.commission_kind == boomdamp::commission::TestKind::kBoom);
      }
      if (d.commission_op == Op::kDiscard) FUZZ_CHECK(!ctx->commission_running);
      FUZZ_CHECK(d.audit.size() == (d.commission_op == Op::kStart || d.commission_op == Op::kStop ||
                                            d.commission_op == Op::kDiscard
                                        ? 1U
                                        : 0U));
      return;
    }
  }
  FUZZ_CHECK(false);  // an action the switch does not know
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  CommandContext ctx = context_of(data[0]);
  ipc::FrameDecoder dec;
  dec.feed(reinterpret_cast<const char*>(data + 1), size - 1);
  for (int frames = 0; frames < 256; ++frames) {
    const ipc::FrameDecoder::Result r = dec.next();
    if (r.status == ipc::FrameDecoder::Status::kNeedMore ||
        r.status == ipc::FrameDecoder::Status::kBadLength)
      break;
    if (r.status != ipc::FrameDecoder::Status::kMessage) continue;
    // The server hands the handler only commands, after the hello.
    if (r.message["type"] != ipc::msg::kCommand) continue;
    check(r.message, &ctx);
  }
  return 0;
}
