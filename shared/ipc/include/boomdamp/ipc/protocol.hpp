// The boomdamp IPC protocol, version 1: how boomdampd talks to the HMI (boomdamp-hmi), to
// boomdampctl and to anything else on the machine. This header is the contract; the daemon, the
// HMI and the tests all build against it, and tests/ipc/protocol_client.py is an independent
// implementation of the same text.
//
// ---- Transport ----------------------------------------------------------------------------------
// A Unix domain stream socket (filesystem path, never the abstract namespace):
//   [ipc] socket_path in the daemon config; default default_socket_path() below.
//   The directory is 0750 and the socket 0660, both with the group [ipc] socket_group (default:
//   the first of [ipc] operator_groups that exists): membership of that group is what lets a
//   user reach the socket at all; the role comes from the peer's credentials (see "Roles").
// Optionally a TCP listener ([ipc] tcp_listen, loopback unless tcp_allow_remote), same framing,
// where the hello must carry "token".
//
// ---- Framing ------------------------------------------------------------------------------------
// Every message, both directions: a u32 little-endian length N, 1 <= N <= kMaxMessageBytes, then N
// bytes of UTF-8 JSON holding one object. A length outside that range is a framing error: the
// receiver sends one error message (if it is the daemon) and closes, because it cannot find the
// next message boundary. A frame that is not valid UTF-8 JSON, not an object, or lacks "v"/"type"
// is answered with an error message and skipped (the framing is still intact).
//
// Every message carries "v": 1 (kProtocolVersion) and "type". Unknown extra fields are ignored by
// both sides, so fields can be added within version 1; removing or changing a field's meaning
// needs version 2.
//
// ---- Handshake ----------------------------------------------------------------------------------
// client -> {"v":1,"type":"hello","client":"boomdamp-hmi","version":"0.1.0"}     (+"token" on TCP)
// daemon -> {"v":1,"type":"welcome","role":"operator"|"technician","daemon_version":"0.1.0",
//            "protocol":1,"session_id":N|null,"telemetry_rate_hz":100,"client_id":K,
//            "params":[{"name":"spring_damper.c_N_per_m","value":930000,"default":930000,
//                       "min":10000,"max":1e8,"unit":"N/m","access":"operator"|"technician",
//                       "description":"..."}, ... every entry of control::kParamSpecs ...],
//            "schedule":[{"name","inclination_deg":[A,B,C,D],"line":"full"|"empty"|"any",
//                         "c_N_per_m","d_Ns_per_m"}, ... the config's [[schedule.point]]s ...]}
// or     -> {"v":1,"type":"error","code":"version","error":"protocol version 2 not supported; this
//            daemon speaks version 1"}  and the daemon closes the connection.
// A peer with no role (see "Roles"), a wrong TCP token, a second client beyond [ipc] max_clients or
// no hello within kHelloTimeoutMs gets an error ("code":"unauthorized" | "busy" | "timeout") and is
// closed. Anything but a hello before the welcome: error "code":"protocol", then close.
//
// ---- Commands (client -> daemon), each answered by exactly one reply with the same id ----------
// {"v":1,"type":"command","id":N,"cmd":NAME,"args":{...arguments...}}   N: any integer the client
// picks. The arguments are in "args", where the envelope cannot collide with them (session's own
// "id"). A command without "args" has its arguments beside the envelope's fields (the first form
// of version 1, still accepted); there a session's id cannot be "id": it is "session_id".
// {"v":1,"type":"reply","id":N,"ok":true, ...results...}
// {"v":1,"type":"reply","id":N,"ok":false,"code":"refused"|"invalid"|"forbidden","error":"..."}
//   refused    well-formed, but the daemon will not do it now (value outside the limits, the
//              supervisor refused damping because a sensor is not fresh, ...)
//   invalid    malformed: unknown cmd, missing or mistyped argument, unknown parameter name
//   forbidden  the caller's role may not do this (an operator changing a technician parameter)
// Every refused or forbidden command is written to the session's audit log (SQLite events).
// Replies can come out of order (a damping reply waits for the control loop and the store while a
// heartbeat's does not): match them by id.
//
//   damping    {"on":bool}        -> {"state":"damping"|"standby"|"fault"}
//              Waits until the control loop has taken the request (a few ms): refusals of the
//              supervisor come back as "refused" with "reason": "sensors_not_ready" |
//              "fault_active" | "in_fault" | "off_requested".
//   ack        {}                 -> {"state":...}; refused with "reason": "cause_active" |
//                                    "cause_settling". Outside FAULT an ack is a no-op, ok.
//   set        {"c_N_per_m"?:x, "d_Ns_per_m"?:x}   (at least one)
//              -> {"c_N_per_m":x,"d_Ns_per_m":x}; outside the current limits: refused, e.g.
//              "c_N_per_m 9e6 outside [3e5, 6e6] N/m". Nothing is applied unless all is valid.
//   set_param  {"name":"limits.c_max_N_per_m","value":x}   any entry of the params table
//              -> {"name":...,"old":x,"value":x}. Technician-only entries are "forbidden" for an
//              operator. Outside the entry's [min, max], or breaking a cross-rule (c outside the
//              new limits, c_min > c_max): refused, the message names the rule.
//   jog        {"rate_m_s":x}     spring-base rate, |x| <= spring_base.jog_rate_max_m_s
//              -> {"rate_m_s":x}. Counts as a heartbeat. Motion needs a heartbeat (jog or
//              heartbeat command) at least every 200 ms (watchdog.hmi_heartbeat_timeout_ms);
//              when they stop, the daemon's watchdog stops the motion in that cycle, without the
//              jog ramp (hmi_heartbeat_lost; re-armed once the jog is released), and
//              when the jogging client disconnects the rate is set to 0.
//   heartbeat  {}                 -> {}
//   subscribe  {"rate_hz"?:x}     telemetry at x Hz (default 50, clamped to the daemon's
//                                  telemetry rate) plus every event -> {"rate_hz":effective}
//   unsubscribe {}                -> {}
//   status     {}                 -> {"status":{...}}  (see "Status" below)
//   sessions   {"limit"?:n}       -> {"sessions":[{session}, ...]}  newest first, n <= 200 (50)
//   session    {"id":N,"telemetry"?:bool (false),"max_rows"?:n (1000000)}   ("session_id":N is
//              the same; an unknown session is refused, "invalid": "no session N")
//              -> {"session":{session},"counts":{"events":n,"telemetry":n,"kpis":n},
//                  "telemetry_stride":k}
//              then zero or more
//                 {"v":1,"type":"session_data","id":N,"table":"events"|"kpis"|"telemetry",
//                  "columns":[names],"rows":[[values], ...]}
//              and finally {"v":1,"type":"session_end","id":N,"rows":{"events":n,...}}.
//              Telemetry (only when asked) is every k-th row so that at most max_rows come.
//              Columns (the SQLite columns, store.hpp):
//                events     id, t_s, wall_unix_s, kind, state_from, state_to, fault, fault_code,
//                           request, reason, name, old_value, new_value, who_uid, who_gid,
//                           who_pid, who_role, who_client, detail
//                kpis       id, start_t_s, end_t_s, amplitude_start_N, amplitude_max_N,
//                           amplitude_end_N, decay_time_s, damping_ratio, estimates
//                telemetry  seq, t_s, rod_force_N, piston_position_m, piston_velocity_m_s,
//                           v_set_m_s, valve_command, valve_enable, spring_base_m, state
//   A {session} object: {"id","started_unix_s","ended_unix_s"|null,"end_reason":"clean"|
//   "aborted"|null,"daemon_version","config_hash","config_file","machine_id"}.
//
// Acknowledged means stored: a reply to damping, ack, set or set_param — and every refusal — is
// sent only after the command's audit event and the events it caused (state changes, parameter
// changes) are committed to SQLite; such replies carry "persisted": true. When the store is
// failing (or disabled, or took > 2 s) the reply is sent anyway, with "persisted": false.
// heartbeat, jog, subscribe, status, sessions and session replies do not wait for the store.
//
// ---- Messages the daemon sends unasked (after subscribe) ----------------------------------------
// {"v":1,"type":"telemetry","t_s":x, "rod_force_N","piston_position_m","piston_velocity_m_s",
//  "v_set_m_s","valve_command","valve_enable":bool,"supply_pressure_Pa","pressure_A_Pa",
//  "pressure_B_Pa","spring_base_m","state":"standby"|"damping"|"hold"|"degraded"|"fault",
//  "faults":[active names],"first_fault":name|"none","fault_action":sentence|"",
//  "hold_cause":name|"none" (in "hold": the transient that paused damping; it resumes by itself),
//  "sensor_lost":"none"|"strain_gauges"|"pressures" (what "degraded" damps without: the force
//  then comes from the pressures, or the gauges are used alone; rod_force_N is the force used),
//  "fault_details":[{"name","class":"latching"|"transient"|"motion_stop"|"warning","action"}]
//  (the active faults, most important first: first_fault is the one that tripped FAULT, perhaps
//  long cleared; these are what blocks re-engaging now), "valve_fault_code":n (the valve's own code
//  from its VALVE_STATUS, 0 = none),"c_N_per_m","d_Ns_per_m",
//  "limits":{"c_min_N_per_m","c_max_N_per_m","d_min_Ns_per_m","d_max_Ns_per_m"},
//  "loop":{"cycles","overruns","wake_p50_us","wake_p99_us"},
//  "link":{"sensors_ready":bool,"data_age_ms":x},
//  "kpi":{"amplitude_N":x,"decay_time_s":x|null,"damping_ratio":x|null,"valid":bool,
//         "reason":"valid"|"waiting"|"calm"|"not_decaying"|"irregular"},
//  "store":{"ok":bool,"error":"..."},
//  "pump":{"state":"absent"|"ok"|"lost","pumping":bool,"line_filled":bool,"strokes":n,
//          "delivery_rate_m3_h":x,"concrete_pressure_Pa":x},
//  "pose":{"state":"absent"|"ok"|"lost","inclination_deg":[A,B,C,D]},
//  "schedule":{"enabled":bool,"active":bool,"points":n,"weights":[w per point],
//              "at_pose":{"c_N_per_m","d_Ns_per_m"}|null},"skipped":n}
//   schedule (issue 18 §2): active = c_N_per_m and d_Ns_per_m slew towards the [schedule]'s
//   values at this pose (enabled, the pose ok); otherwise towards the fixed c, d. weights: each
//   point's share of the schedule's values at this pose (sum 1; [] without a pose or points);
//   at_pose: those values, whether the schedule is enabled or not (null without a pose).
//   pump, pose (issue 18): the pump controller's PUMP_STATE and the inclinometers' BOOM_POSE as
//   last accepted. absent: never heard (a machine without them; the values are zeros); ok: fresh
//   and clean; lost: heard once, now silent or failing its checks (a warning is active, the values
//   are the last good ones). strokes: stroke switches since the pump's power-up, modulo 256.
//   inclination_deg: each arm to the horizontal, + = its tip above its base.
//   t_s: seconds since the daemon started (CLOCK_MONOTONIC), the same clock as events and the
//   session's telemetry rows. data_age_ms: age of this sample when it was queued for this client.
//   wake_p50/p99_us: wake-up latency of the RT loop over the last second. kpi: from the force
//   peaks (daemon/hub/include/boomdamp/hub/kpi.hpp); decay_time_s and damping_ratio only from
//   a free decay (valid), null otherwise, and reason says why: waiting (no decay measured since
//   damping started or stopped acting), calm (no swing of 3 kN), not_decaying (a push going on),
//   irregular (uneven swings, not one mode ringing). skipped: telemetry messages this client missed
//   because it did not read fast enough.
// {"v":1,"type":"event","t_s":x,"kind":KIND, ...}   every event of the audit log, as it happens:
//   state_changed {"from","to","fault"?}   fault_raised / fault_cleared {"fault","code"}
//   acknowledged {}   request_refused {"request","reason"}      (from the supervisor)
//   param_changed {"name","old","new","who"}
//   command {"cmd","detail","who"}              damping on/off, ack, jog start/stop
//   command_refused {"cmd","reason","detail":code,"who"}
//   client_connected / client_disconnected {"detail":peer,"who"}
//   client_refused / client_dropped {"reason","detail":peer,"who"}
//   store_error {"reason":SQLite's message}   store_recovered {"detail"}
//   "who": {"uid","gid","pid" (null on TCP),"role","client" (the hello's name)}.
//
// ---- Status ----------------------------------------------------------------------------------
// {"version","state","first_fault","fault_action","hold_cause","holds" (since start),"sensor_lost",
//  "faults":[...],"fault_details":[...] (as in telemetry),"sensors_ready",
//  "valve":{"state":0 neutral|1 active|2 fault,"fault_code":n (the valve's own)},"cycles",
//  "overruns","uptime_s","role" (the caller's),"params":{"c_N_per_m",...every name: value},
//  "jog_rate_m_s","clients","telemetry_rate_hz",
//  "store":{"ok","error","path","session_id","rows_written","dropped","queue_high_water",
//           "telemetry_ring_high_water","telemetry_ring_capacity"},
//  "valve_adaptation":{...}, and "pump", "pose", "schedule" as in telemetry (issue 18), the
//  schedule with "table" as the welcome's "schedule"}
//
// ---- Roles ----------------------------------------------------------------------------------
// On the Unix socket the role comes from the peer's uid, gid and supplementary groups
// (SO_PEERCRED, SO_PEERGROUPS), mapped by the daemon config: technician if the uid is in
// [ipc] technician_uids (default [0]: root is a technician) or a group is in technician_groups;
// otherwise operator if the uid is in operator_uids or a group is in operator_groups; otherwise no
// role: refused at hello and audited. On TCP the role is [ipc] tcp_role once the token matches.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace boomdamp::ipc {

inline constexpr int kProtocolVersion = 1;
inline constexpr std::size_t kHeaderBytes = 4;
inline constexpr std::size_t kMaxMessageBytes = 65536;
inline constexpr int kHelloTimeoutMs = 5000;
inline constexpr double kDefaultSubscribeRateHz = 50;
inline constexpr int kMaxSessionsListed = 200;

// Message "type" values.
namespace msg {
inline constexpr std::string_view kHello = "hello";
inline constexpr std::string_view kWelcome = "welcome";
inline constexpr std::string_view kError = "error";
inline constexpr std::string_view kCommand = "command";
inline constexpr std::string_view kReply = "reply";
inline constexpr std::string_view kTelemetry = "telemetry";
inline constexpr std::string_view kEvent = "event";
inline constexpr std::string_view kSessionData = "session_data";
inline constexpr std::string_view kSessionEnd = "session_end";
}  // namespace msg

// Command "cmd" values.
namespace cmd {
inline constexpr std::string_view kDamping = "damping";
inline constexpr std::string_view kAck = "ack";
inline constexpr std::string_view kSet = "set";
inline constexpr std::string_view kSetParam = "set_param";
inline constexpr std::string_view kJog = "jog";
inline constexpr std::string_view kHeartbeat = "heartbeat";
inline constexpr std::string_view kSubscribe = "subscribe";
inline constexpr std::string_view kUnsubscribe = "unsubscribe";
inline constexpr std::string_view kStatus = "status";
inline constexpr std::string_view kSessions = "sessions";
inline constexpr std::string_view kSession = "session";
// Issue 17, technicians only: {"action": "valve" | "boom"} starts a test (STANDBY only),
// "hold" is the hold-to-run control's heartbeat (every 100 ms while the test runs), "stop" ends
// it, "show" gives the test's progress and the last results, "apply" sets the suggested c, d,
// "discard" forgets the results (the technician's "not this one": apply is refused until the next
// boom test; the store keeps the records, with the discard and who).
inline constexpr std::string_view kCommission = "commission";
}  // namespace cmd

// "code" of a failed reply.
namespace code {
inline constexpr std::string_view kRefused = "refused";
inline constexpr std::string_view kInvalid = "invalid";
inline constexpr std::string_view kForbidden = "forbidden";
}  // namespace code

// "code" of an error message (not tied to a command).
namespace error_code {
inline constexpr std::string_view kProtocol = "protocol";  // framing, JSON, order, unknown type
inline constexpr std::string_view kVersion = "version";
inline constexpr std::string_view kUnauthorized = "unauthorized";
inline constexpr std::string_view kBusy = "busy";
inline constexpr std::string_view kTimeout = "timeout";
inline constexpr std::string_view kDropped = "dropped";  // the daemon gave up on a slow reader
}  // namespace error_code

// The parameters a client addresses by name ("params", "set_param"): the names of the daemon's
// table (control::kParamSpecs, "section.key"), here so that a client does not spell them itself.
// tests/ipc checks each against the table.
namespace param {
inline constexpr const char* kC = "spring_damper.c_N_per_m";
inline constexpr const char* kD = "spring_damper.d_Ns_per_m";
inline constexpr const char* kCMin = "limits.c_min_N_per_m";
inline constexpr const char* kCMax = "limits.c_max_N_per_m";
inline constexpr const char* kDMin = "limits.d_min_Ns_per_m";
inline constexpr const char* kDMax = "limits.d_max_Ns_per_m";
inline constexpr const char* kJogRateMax = "spring_base.jog_rate_max_m_s";
inline constexpr const char* kStroke = "cylinder.stroke_m";
inline constexpr std::array<const char*, 8> kAll = {kC,    kD,    kCMin,       kCMax,
                                                    kDMin, kDMax, kJogRateMax, kStroke};
}  // namespace param

enum class Role : std::uint8_t { kNone, kOperator, kTechnician };
const char* role_name(Role r) noexcept;  // "none", "operator", "technician"
std::optional<Role> role_from_name(std::string_view name) noexcept;

// ---- Framing ----

class ProtocolError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Length header + payload. Throws ProtocolError if the payload is empty or longer than
// kMaxMessageBytes.
std::string encode_payload(std::string_view payload);
// msg.dump() framed. Strings that are not valid UTF-8 are replaced (U+FFFD), never thrown on.
std::string encode_frame(const nlohmann::json& msg);

// Incremental decoder for one byte stream: feed() what read() returned, then call next() until it
// says kNeedMore. Never throws; bounded memory (at most one frame plus one read buffered).
class FrameDecoder {
 public:
  enum class Status : std::uint8_t {
    kMessage,    // `message` holds a JSON object with "v" and "type"
    kNeedMore,   // no complete frame buffered
    kBadFrame,   // a complete frame that is not a valid message: `error` says why; skipped
    kBadLength,  // length 0 or > kMaxMessageBytes: the stream is unusable, close it
  };
  // The implicit move of std::string and json is noexcept:
  // NOLINTNEXTLINE(bugprone-exception-escape)
  struct Result {
    Status status = Status::kNeedMore;
    nlohmann::json message;
    std::string error;
  };

  void feed(const char* data, std::size_t size);
  Result next();
  // After kBadLength every next() returns kBadLength again.
  bool broken() const { return broken_; }
  std::size_t buffered() const { return buffer_.size() - offset_; }

 private:
  std::string buffer_;
  std::size_t offset_ = 0;
  bool broken_ = false;
  std::uint32_t bad_length_ = 0;
};

// "" if `m` is a well-formed envelope of this version, else the error text to send.
// A wrong "v" gives version_error(v).
std::string check_envelope(const nlohmann::json& m);
std::string version_error(std::int64_t v);

// ---- Builders (both sides) ----

nlohmann::json make_hello(std::string_view client, std::string_view version,
                          std::string_view token = {});
// {"v":1,"type":"command","id":id,"cmd":cmd,"args":{...}}.
nlohmann::json make_command(std::int64_t id, std::string_view cmd,
                            nlohmann::json args = nlohmann::json::object());
// Where a command's arguments are: its "args" object, or, for a command without one (the older
// form), the command itself with the envelope's keys (is_envelope_key) left out. nullptr with
// *error set when "args" is not an object.
const nlohmann::json* command_args(const nlohmann::json& command, std::string* error);
bool is_envelope_key(std::string_view key);
nlohmann::json make_reply(std::int64_t id, nlohmann::json results = nlohmann::json::object());
nlohmann::json make_refusal(std::int64_t id, std::string_view code, std::string_view error);
nlohmann::json make_error(std::string_view error_code, std::string_view error);

// ---- Numbers in messages ----

// Compact, exact-enough text for limits in error messages: 9e6, 3e5, 1.2e6, 0.15, 930000 -> 9.3e5.
std::string format_number(double v);

// ---- Where the socket is ----

// The daemon's default: $RUNTIME_DIRECTORY/boomdampd.sock (systemd RuntimeDirectory=), else
// $XDG_RUNTIME_DIR/boomdamp/boomdampd.sock, else /run/boomdamp/boomdampd.sock.
std::string default_socket_path();
// Where a client looks when not told: $BOOMDAMP_SOCKET if set, else the first existing of
// $XDG_RUNTIME_DIR/boomdamp/boomdampd.sock and /run/boomdamp/boomdampd.sock (the service's),
// else the last. A user's shell has XDG_RUNTIME_DIR set while the service does not.
std::string client_socket_path();

}  // namespace boomdamp::ipc
