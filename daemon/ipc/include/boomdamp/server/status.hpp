// The daemon's status as JSON, one serialisation for the IPC `status` reply and for boomdampd's
// --status-json file at exit: each part is written here once, and each of the two adds what only
// it knows (the caller's role and the parameters; the loop's timing at exit).
#pragma once

#include <nlohmann/json.hpp>

#include "boomdamp/loop/daemon_loop.hpp"
#include "boomdamp/store/store.hpp"

namespace boomdamp::server {

struct ServerStats;

// state, first_fault, fault_action, hold_cause, holds, sensor_lost, sensors_ready,
// valve {state, fault_code}, cycles, overruns, tx_frames, tx_errors, rx_frames.
nlohmann::json loop_status_json(const loop::LoopStatus& status);
// The valve adaptation (issue 16 SS3): enabled, applied, null_shift, dead_band_shift,
// shift_positive, shift_negative, excited_positive_s, excited_negative_s, and
// proposed_valve_curve {command, opening}: the config's curve with the learned edges.
nlohmann::json valve_adaptation_json(const loop::LoopStatus& status,
                                     const control::ControllerParams& params);
// An estimate worth an event (and the store's copy): an edge moved by kAdaptationLogStep since
// the last logged one, and that one at least kAdaptationLogInterval_ns ago.
inline constexpr double kAdaptationLogStep = 0.001;
inline constexpr std::uint64_t kAdaptationLogInterval_ns = 10'000'000'000ull;
bool adaptation_worth_logging(const control::ValveAdaptation& logged,
                              const control::ValveAdaptation& now, std::uint64_t since_logged_ns);
// What the status publishes, back as the controller's state (for tests and the store).
control::ValveAdaptation valve_adaptation_of(const loop::LoopStatus& status);
// enabled, ok, error, path, session_id, rows_written, dropped, backlog, commits, last_commit_ms,
// queue_high_water, and each ring's high water and capacity.
nlohmann::json store_health_json(const store::StoreHealth& health, std::int64_t session_id);
// clients_accepted, clients_refused, clients_dropped, telemetry_sent, telemetry_skipped,
// commands, commands_refused, protocol_errors.
nlohmann::json ipc_stats_json(const ServerStats& stats);

}  // namespace boomdamp::server
