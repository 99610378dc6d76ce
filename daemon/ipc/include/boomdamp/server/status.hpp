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
// enabled, ok, error, path, session_id, rows_written, dropped, backlog, commits, last_commit_ms,
// queue_high_water, and each ring's high water and capacity.
nlohmann::json store_health_json(const store::StoreHealth& health, std::int64_t session_id);
// clients_accepted, clients_refused, clients_dropped, telemetry_sent, telemetry_skipped,
// commands, commands_refused, protocol_errors.
nlohmann::json ipc_stats_json(const ServerStats& stats);

}  // namespace boomdamp::server
