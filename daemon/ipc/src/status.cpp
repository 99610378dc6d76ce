#include "boomdamp/server/status.hpp"

#include "boomdamp/server/server.hpp"

namespace boomdamp::server {

using nlohmann::json;

json loop_status_json(const loop::LoopStatus& st) {
  const auto first = static_cast<safety::Fault>(st.first_fault.load());
  return json{
      {"state", safety::state_name(static_cast<safety::State>(st.state.load()))},
      {"first_fault", safety::fault_name(first)},
      {"fault_action", safety::fault_action(first)},
      {"hold_cause", safety::fault_name(static_cast<safety::Fault>(st.hold_cause.load()))},
      {"holds", st.holds.load()},
      {"sensor_lost",
       safety::sensor_group_name(static_cast<safety::SensorGroup>(st.sensor_lost.load()))},
      {"sensors_ready", st.sensors_ready.load()},
      {"valve", {{"state", st.valve_state.load()}, {"fault_code", st.valve_fault_code.load()}}},
      {"cycles", st.cycles.load()},
      {"overruns", st.overruns.load()},
      {"tx_frames", st.tx_frames.load()},
      {"tx_errors", st.tx_errors.load()},
      {"rx_frames", st.rx_frames.load()},
  };
}

json store_health_json(const store::StoreHealth& h, std::int64_t session_id) {
  return json{{"enabled", h.enabled},
              {"ok", h.ok},
              {"error", h.error},
              {"path", h.path},
              {"session_id", session_id},
              {"rows_written", h.rows_written},
              {"dropped", h.dropped},
              {"backlog", h.backlog},
              {"commits", h.commits},
              {"last_commit_ms", h.last_commit_ms},
              {"queue_high_water", h.queue_high_water},
              {"telemetry_ring_high_water", h.telemetry_ring_high_water},
              {"telemetry_ring_capacity", h.telemetry_ring_capacity},
              {"event_ring_high_water", h.event_ring_high_water},
              {"event_ring_capacity", h.event_ring_capacity},
              {"kpi_ring_high_water", h.kpi_ring_high_water}};
}

json ipc_stats_json(const ServerStats& s) {
  return json{{"clients_accepted", s.clients_accepted},   {"clients_refused", s.clients_refused},
              {"clients_dropped", s.clients_dropped},     {"telemetry_sent", s.telemetry_sent},
              {"telemetry_skipped", s.telemetry_skipped}, {"commands", s.commands},
              {"commands_refused", s.commands_refused},   {"protocol_errors", s.protocol_errors}};
}

}  // namespace boomdamp::server
