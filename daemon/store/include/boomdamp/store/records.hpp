// What flows into the session store, as fixed-size records: they travel through preallocated SPSC
// rings from the hub (the thread that drains the RT loop) and from the IPC thread to the store's
// writer thread, so copying one never allocates and a full ring drops instead of waiting.
//
// One EventRow type covers every row of the audit log: supervisor events (state changes, faults,
// refusals), operator commands, parameter changes with old/new and who, refused commands with the
// reason, clients refused or dropped, store alarms. The same row is what subscribers receive as an
// "event" message (event_json), so the HMI's event list and the database cannot disagree.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "boomdamp/ipc/protocol.hpp"
#include "boomdamp/safety/supervisor.hpp"

namespace boomdamp::store {

// Copies `s` into a fixed buffer, truncated, always NUL-terminated.
template <std::size_t N>
void copy_text(char (&dst)[N], std::string_view s) noexcept {
  const std::size_t n = s.size() < N - 1 ? s.size() : N - 1;
  std::memcpy(dst, s.data(), n);
  dst[n] = '\0';
}

// Who caused an event: the peer of an IPC connection. present = false for the control loop.
struct Who {
  bool present = false;
  std::int64_t uid = -1, gid = -1, pid = -1;  // -1: unknown (TCP peers)
  ipc::Role role = ipc::Role::kNone;
  char client[48]{};  // the hello's "client" (or "?" before the hello)
};

struct EventRow {
  std::uint64_t t_ns = 0;  // CLOCK_MONOTONIC
  char kind[24]{};         // state_changed, fault_raised, ..., param_changed, command, ...
  std::int8_t state_from = -1, state_to = -1;  // safety::State, -1 = none
  std::uint8_t fault_code = 0;                 // safety::fault_code, 0 = none
  char request[16]{};                          // the supervisor's request name
  char name[48]{};  // the parameter (param_changed) or the command (command, command_refused)
  bool has_values = false;
  double old_value = NAN, new_value = NAN;
  char reason[192]{};  // refusal reason, error text
  char detail[96]{};   // extra: peer address, command arguments
  Who who;
};

struct TelemetryRow {
  std::uint64_t t_ns = 0;
  double rod_force_N = 0, piston_position_m = 0, piston_velocity_m_s = 0;
  double v_set_m_s = 0, valve_command = 0, spring_base_m = 0;
  std::uint8_t state = 0;
  bool valve_enable = false;
};

// One damping episode (DAMPING entered .. left) with its KPIs (boomdamp/hub/kpi.hpp). NaN = no
// valid estimate in that episode (no free decay above the noise).
struct KpiRow {
  std::uint64_t start_ns = 0, end_ns = 0;
  double amplitude_start_N = NAN, amplitude_max_N = NAN, amplitude_end_N = NAN;
  double decay_time_s = NAN, damping_ratio = NAN;
  std::uint32_t estimates = 0;  // decrement estimates the medians come from
};

// A commissioning test's end, or the technician applying its suggestion: a row of table
// commissioning (issue 17). Unlike the rows above it is not fixed-size - a boom test's raw record
// is ~1 MB - so it travels as an owned pointer (SessionStore::push_commissioning), allocated by
// the IPC thread, which is not real-time; the writer frees it once committed.
struct CommissioningRow {
  std::uint64_t t_ns = 0;  // CLOCK_MONOTONIC: the test's end (or the apply)
  std::string kind;        // valve | boom | apply | discard
  std::string outcome;     // done | aborted | applied | discarded
  std::string reason;      // why aborted, or why the analysis refused (empty otherwise)
  Who who;
  std::string result_json;    // commission/record.hpp: figures, fit, suggestion, drawing
  std::string record_format;  // commission::kRecordFormat ("" when there is no record)
  std::vector<std::uint8_t> record;
};

// The supervisor's event at t_ns as a row (kind names as in boomdampd's --events JSON lines).
EventRow event_row(std::uint64_t t_ns, const safety::Event& e) noexcept;
const char* event_kind_name(safety::EventKind k) noexcept;

// The "event" message body without v/type: {"t_s","kind",...} (protocol.hpp). t0_ns: the daemon's
// start, so that t_s is on the clock of telemetry and the session's rows.
nlohmann::json event_json(const EventRow& e, std::uint64_t t0_ns);
nlohmann::json who_json(const Who& w);

}  // namespace boomdamp::store
