#include "boomdamp/server/status.hpp"

#include <cmath>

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

control::ValveAdaptation valve_adaptation_of(const loop::LoopStatus& st) {
  control::ValveAdaptation a;
  a.shift_positive = st.valve_shift_positive.load(std::memory_order_relaxed);
  a.shift_negative = st.valve_shift_negative.load(std::memory_order_relaxed);
  a.excited_positive_s = st.valve_excited_positive_s.load(std::memory_order_relaxed);
  a.excited_negative_s = st.valve_excited_negative_s.load(std::memory_order_relaxed);
  return a;
}

bool adaptation_worth_logging(const control::ValveAdaptation& logged,
                              const control::ValveAdaptation& now, std::uint64_t since_ns) {
  return since_ns >= kAdaptationLogInterval_ns &&
         (std::abs(now.shift_positive - logged.shift_positive) >= kAdaptationLogStep ||
          std::abs(now.shift_negative - logged.shift_negative) >= kAdaptationLogStep);
}

json valve_adaptation_json(const loop::LoopStatus& st, const control::ControllerParams& p) {
  const control::ValveAdaptation a = valve_adaptation_of(st);
  const control::ValveCurve q = control::proposed_valve_curve(p.valve_curve, a);
  json command = json::array(), opening = json::array();
  for (std::size_t i = 0; i < q.size; ++i) {
    command.push_back(q.command[i]);
    opening.push_back(q.opening[i]);
  }
  return json{{"enabled", p.valve_adapt_time_constant_s > 0},
              {"applied", p.valve_adapt_time_constant_s > 0 && p.valve_adapt_apply >= 0.5},
              {"null_shift", a.null_shift()},
              {"dead_band_shift", a.dead_band_shift()},
              {"shift_positive", a.shift_positive},
              {"shift_negative", a.shift_negative},
              {"excited_positive_s", a.excited_positive_s},
              {"excited_negative_s", a.excited_negative_s},
              {"proposed_valve_curve", {{"command", command}, {"opening", opening}}}};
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
