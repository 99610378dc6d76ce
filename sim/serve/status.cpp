#include "serve/status.hpp"

#include <cmath>
#include <nlohmann/json.hpp>

namespace boomdamp::sim::serve {
namespace {

using nlohmann::json;

json time_or_null(double t_s) { return std::isfinite(t_s) ? json(t_s) : json(nullptr); }
json mono_or_null(double t_s, std::uint64_t ns) {
  return std::isfinite(t_s) ? json(ns) : json(nullptr);
}

const char* state_name(std::uint8_t s) {
  switch (s) {
    case can::ValveStatus::kValveStateNeutral:
      return "neutral";
    case can::ValveStatus::kValveStateActive:
      return "active";
    case can::ValveStatus::kValveStateFault:
      return "fault";
    default:
      return "?";
  }
}

const char* action_name(ActionKind a) {
  switch (a) {
    case ActionKind::kDampingOn:
      return "damping_on";
    case ActionKind::kDampingOff:
      return "damping_off";
    case ActionKind::kJog:
      return "jog";
  }
  return "?";
}

template <class Array>
json per_message(const Array& a) {
  json j;
  std::uint64_t total = 0;
  for (std::size_t i = 0; i < kTxMessageCount; ++i) {
    j[std::string(kMessageTargetNames[i])] = a[i];
    total += a[i];
  }
  j["total"] = total;
  return j;
}

}  // namespace

void fill_snapshot(const PlantNode& node, StatusSnapshot& out) noexcept {
  out.ticks = node.ticks();
  out.sim_time_s = node.last_tick_s();
  out.truth = node.truth();
  out.inputs = node.inputs();
  out.valve = node.valve();
  out.excitation = node.excitation();
  out.valve_cmd = node.valve_cmd_counts();
  out.rx = node.rx_stats();
  out.tx = node.tx_counts();
  out.fault_stats = node.faults().stats();
  const auto faults = node.faults().faults();
  out.fault_count = static_cast<std::uint32_t>(faults.size());
  for (std::size_t i = 0; i < faults.size(); ++i) {
    out.faults[i] = faults[i];
    out.fault_active[i] = faults[i].active_at(out.sim_time_s);
  }
}

std::string status_json(const StatusSnapshot& s, const RunInfo& info) {
  const Truth& t = s.truth;
  const ValveView& v = s.valve;
  json j;
  j["sim_time_s"] = s.sim_time_s;
  j["ticks"] = s.ticks;
  j["mono_ns"] = s.mono_ns;
  j["finished"] = s.finished;
  j["plant"] = info.plant_name;
  j["bus"] = info.bus_url;
  j["rate_factor"] = info.rate_factor;
  j["period_s"] = info.period_s;
  j["first_mode_hz"] = info.first_mode_hz;
  j["truth"] = {{"piston_position_m", t.piston_position_m},
                {"piston_velocity_m_s", t.piston_velocity_m_s},
                {"rod_force_N", t.rod_force_N},
                {"hydraulic_force_N", t.hydraulic_force_N},
                {"tip_z_m", t.tip_z_m},
                {"p_A_Pa", t.p_A_Pa},
                {"p_B_Pa", t.p_B_Pa},
                {"p0_Pa", t.p0_Pa},
                {"spool", t.spool},
                {"hinge_angle_rad", t.hinge_angle_rad}};
  j["excitation"] = {{"tip_force_N", s.excitation.tip_force_N},
                     {"manual_tip_N", s.excitation.manual_tip_N},
                     {"shake_amplitude_N", s.excitation.shake_amplitude_N},
                     {"shake_frequency_hz", s.excitation.shake_frequency_hz}};
  j["valve"] = {
      {"state", state_name(v.state)},
      {"state_code", v.state},
      {"enable", v.enable},
      {"command", v.command},
      {"command_enable", v.command_enable},
      {"spool", t.spool},
      {"fault_code", v.fault_code},
      {"silent", v.silent},
      {"neutral_reason", to_string(v.neutral_reason)},
      {"timeout_ms", info.valve_timeout_ms},
      {"last_valid_cmd_s", time_or_null(v.last_valid_cmd_s)},
      {"last_valid_cmd_mono_ns", mono_or_null(v.last_valid_cmd_s, v.last_valid_cmd_mono_ns)},
      {"neutral_since_s", time_or_null(v.neutral_since_s)},
      {"neutral_since_mono_ns", mono_or_null(v.neutral_since_s, v.neutral_since_mono_ns)},
      {"timeout_neutral_s", time_or_null(v.timeout_neutral_s)},
      {"timeout_neutral_mono_ns", mono_or_null(v.timeout_neutral_s, v.timeout_neutral_mono_ns)},
      {"timeout_neutral_count", v.timeout_neutral_count},
      {"active_since_s", time_or_null(v.active_since_s)},
      {"activations", v.activations}};
  const can::RxCounts& c = s.valve_cmd;
  j["frames"] = {{"sent", per_message(s.tx.sent)},
                 {"suppressed", per_message(s.tx.suppressed)},
                 {"jitter_skipped", per_message(s.tx.jitter_skipped)},
                 {"received", s.rx.frames},
                 {"other_ids", s.rx.other_ids},
                 {"rejected", c.bad_crc + c.bad_counter + c.wrong_length},
                 {"valve_cmd",
                  {{"received", c.received},
                   {"accepted", c.accepted},
                   {"applied", s.rx.applied},
                   {"bad_crc", c.bad_crc},
                   {"bad_counter", c.bad_counter},
                   {"wrong_length", c.wrong_length},
                   {"timeouts", c.timeouts}}},
                 {"encode_saturated", s.tx.encode_saturated},
                 {"fault_not_finite", s.fault_stats.not_finite},
                 {"fault_saturated", s.fault_stats.saturated}};
  j["loop"] = {{"overruns", s.loop.overruns},
               {"resyncs", s.loop.resyncs},
               {"max_lateness_us", static_cast<double>(s.loop.max_lateness_ns) * 1e-3},
               {"bus_tx_errors", s.loop.bus_tx_errors},
               {"bus_rx_errors", s.loop.bus_rx_errors},
               {"log_dropped", s.loop.log_dropped},
               {"commands_applied", s.loop.commands_applied},
               {"status_skipped", info.status_skipped}};
  json faults = json::array();
  for (std::size_t i = 0; i < s.fault_count; ++i) {
    faults.push_back({{"spec", to_spec(s.faults[i])}, {"active", s.fault_active[i]}});
  }
  j["faults"] = faults;
  if (info.scenario != nullptr) {
    json events = json::array();
    for (const ScenarioEvent& e : info.scenario->events) {
      json ev = {{"time_s", e.time_s}, {"action", action_name(e.action)}};
      if (e.action == ActionKind::kJog) ev["rate_m_s"] = e.rate_m_s;
      events.push_back(ev);
    }
    j["scenario"] = {{"file", info.scenario->file},
                     {"name", info.scenario->name},
                     {"duration_s", info.scenario->duration_s},
                     {"events", events}};
  } else {
    j["scenario"] = nullptr;
  }
  return j.dump();
}

LogSample make_log_sample(const PlantNode& node) noexcept {
  const Truth& t = node.truth();
  const PlantInputs& in = node.inputs();
  return LogSample{node.last_tick_s(),
                   t.rod_force_N,
                   t.piston_position_m,
                   t.piston_velocity_m_s,
                   t.tip_z_m,
                   static_cast<std::uint8_t>(in.valve_enable ? 1 : 0),
                   in.valve_command,
                   t.spool,
                   node.valve().state,
                   t.p_A_Pa,
                   t.p_B_Pa,
                   in.tip_force_N};
}

bool write_log_row(std::FILE* f, const LogSample& s) {
  return std::fprintf(f, "%.6f,%.3f,%.8f,%.8f,%.8f,%u,%.6f,%.6f,%u,%.1f,%.1f,%.3f\n", s.t_s,
                      s.rod_force_N, s.piston_position_m, s.piston_velocity_m_s, s.tip_z_m,
                      static_cast<unsigned>(s.valve_enable), s.valve_command, s.spool,
                      static_cast<unsigned>(s.valve_state), s.p_A_Pa, s.p_B_Pa, s.tip_force_N) > 0;
}

}  // namespace boomdamp::sim::serve
