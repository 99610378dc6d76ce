#include "boomdamp/server/telemetry_json.hpp"

#include <cmath>

#include "boomdamp/control/controller.hpp"
#include "boomdamp/ipc/protocol.hpp"
#include "boomdamp/safety/fault.hpp"
#include "boomdamp/safety/supervisor.hpp"

namespace boomdamp::server {

using nlohmann::json;

namespace {

bool active(const std::array<std::uint64_t, 4>& words, unsigned code) {
  return ((words[code / 64] >> (code % 64)) & 1U) != 0;
}

json finite_or_null(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

const char* class_name(safety::FaultClass c) {
  switch (c) {
    case safety::FaultClass::kLatching:
      return "latching";
    case safety::FaultClass::kTransient:
      return "transient";
    case safety::FaultClass::kMotionStop:
      return "motion_stop";
    case safety::FaultClass::kWarning:
      return "warning";
  }
  return "latching";
}

}  // namespace

json fault_names(const std::array<std::uint64_t, 4>& words) {
  json out = json::array();
  for (const safety::FaultInfo& f : safety::kFaultTable) {
    if (active(words, safety::fault_code(f.fault))) out.push_back(f.name);
  }
  return out;
}

json fault_details(const std::array<std::uint64_t, 4>& words) {
  json out = json::array();
  for (const safety::FaultClass c :
       {safety::FaultClass::kLatching, safety::FaultClass::kTransient,
        safety::FaultClass::kMotionStop, safety::FaultClass::kWarning}) {
    for (const safety::FaultInfo& f : safety::kFaultTable) {
      if (f.fault_class != c || !active(words, safety::fault_code(f.fault))) continue;
      out.push_back({{"name", f.name}, {"class", class_name(c)}, {"action", f.action}});
    }
  }
  return out;
}

json telemetry_json(const loop::TelemetrySample& s, const hub::Kpi& kpi,
                    const TelemetryContext& ctx) {
  const control::ControllerParams none{};
  const control::ControllerParams& p = ctx.params != nullptr ? *ctx.params : none;
  const auto first = static_cast<safety::Fault>(s.first_fault);
  const double t_s = (static_cast<double>(s.t_ns) - static_cast<double>(ctx.t0_ns)) * 1e-9;
  json out{
      {"v", ipc::kProtocolVersion},
      {"type", ipc::msg::kTelemetry},
      {"t_s", t_s},
      {"rod_force_N", s.rod_force_N},
      {"piston_position_m", s.piston_position_m},
      {"piston_velocity_m_s", s.piston_velocity_m_s},
      {"v_set_m_s", s.v_set_m_s},
      {"valve_command", s.valve_command},
      {"valve_enable", s.valve_enable},
      {"supply_pressure_Pa", s.supply_pressure_Pa},
      {"pressure_A_Pa", s.pressure_A_Pa},
      {"pressure_B_Pa", s.pressure_B_Pa},
      {"spring_base_m", s.spring_base_m},
      {"state", safety::state_name(static_cast<safety::State>(s.state))},
      {"faults", fault_names(s.faults)},
      {"fault_details", fault_details(s.faults)},
      {"first_fault", safety::fault_name(first)},
      {"fault_action", safety::fault_action(first)},
      {"hold_cause", safety::fault_name(static_cast<safety::Fault>(s.hold_cause))},
      {"sensor_lost", safety::sensor_group_name(static_cast<safety::SensorGroup>(s.sensor_lost))},
      {"valve_fault_code", s.valve_fault_code},
      {"c_N_per_m", s.c_N_per_m},
      {"d_Ns_per_m", s.d_Ns_per_m},
      {"limits",
       {{"c_min_N_per_m", p.c_min_N_per_m},
        {"c_max_N_per_m", p.c_max_N_per_m},
        {"d_min_Ns_per_m", p.d_min_Ns_per_m},
        {"d_max_Ns_per_m", p.d_max_Ns_per_m}}},
      {"loop",
       {{"cycles", ctx.cycles},
        {"overruns", ctx.overruns},
        {"wake_p50_us", static_cast<double>(ctx.wake_p50_ns) * 1e-3},
        {"wake_p99_us", static_cast<double>(ctx.wake_p99_ns) * 1e-3}}},
      {"link",
       {{"sensors_ready", ctx.sensors_ready},
        {"data_age_ms",
         ctx.now_ns >= s.t_ns ? static_cast<double>(ctx.now_ns - s.t_ns) * 1e-6 : 0.0}}},
      {"kpi",
       {{"amplitude_N", kpi.amplitude_N},
        {"decay_time_s", kpi.valid ? finite_or_null(kpi.decay_time_s) : json(nullptr)},
        {"damping_ratio", kpi.valid ? finite_or_null(kpi.damping_ratio) : json(nullptr)},
        {"valid", kpi.valid},
        {"reason", hub::kpi_reason_name(kpi.reason)}}},
      {"store", {{"ok", ctx.store_ok}, {"error", ctx.store_error}}},
      {"valve_adaptation",
       {{"enabled", p.valve_adapt_time_constant_s > 0},
        {"applied", p.valve_adapt_time_constant_s > 0 && p.valve_adapt_apply >= 0.5},
        {"null_shift", ctx.valve_null_shift},
        {"dead_band_shift", ctx.valve_dead_band_shift},
        {"excited_s", ctx.valve_excited_s}}},
  };
  out.update(machine_json(s, p));
  if (ctx.commissioning != nullptr) out["commissioning"] = *ctx.commissioning;
  return out;
}

json machine_json(const loop::TelemetrySample& s, const control::ControllerParams& p) {
  const loop::MachineState& m = s.machine;
  const auto link_state = [](bool heard, bool fresh) {
    return !heard ? "absent" : fresh ? "ok" : "lost";
  };
  json out = json::object();
  out["pump"] = {{"state", link_state(m.pump_heard, m.pump_fresh)},
                 {"pumping", m.pump.pumping != 0},
                 {"line_filled", m.pump.line_filled != 0},
                 {"strokes", m.pump.stroke_count},
                 {"delivery_rate_m3_h", m.pump.delivery_rate_m3_per_h},
                 {"concrete_pressure_Pa", m.pump.concrete_pressure_Pa}};
  out["pose"] = {{"state", link_state(m.pose_heard, m.pose_fresh)},
                 {"inclination_deg",
                  {m.pose.inclination_a_deg, m.pose.inclination_b_deg, m.pose.inclination_c_deg,
                   m.pose.inclination_d_deg}}};
  out["schedule"] = {
      {"enabled", p.schedule_enabled >= 0.5}, {"active", s.scheduled}, {"points", p.schedule.size}};
  // Where the boom is in the schedule, as the loop reads the pose (daemon_loop.cpp): each
  // point's share, and the (c, d) the schedule gives here, switched on or not.
  control::PoseInput pose;
  pose.valid = m.pose_heard && m.pose_fresh;
  pose.inclination_deg = {m.pose.inclination_a_deg, m.pose.inclination_b_deg,
                          m.pose.inclination_c_deg, m.pose.inclination_d_deg};
  pose.line_filled = m.pump_heard && m.pump_fresh ? m.pump.line_filled : -1;
  control::ScheduleWeights w{};
  json weights = json::array();
  json here = nullptr;
  double c = 0, d = 0;
  if (control::schedule_weights(p.schedule, pose, w)) {
    for (std::size_t i = 0; i < p.schedule.size; ++i) {
      weights.push_back(std::round(w[i] * 1e4) / 1e4);  // 0.01 %: enough to read, short
    }
    if (control::schedule_values(p, pose, c, d)) here = {{"c_N_per_m", c}, {"d_Ns_per_m", d}};
  }
  out["schedule"]["weights"] = std::move(weights);
  out["schedule"]["at_pose"] = std::move(here);
  return out;
}

json schedule_table_json(const control::Schedule& sc, const std::vector<std::string>& names) {
  json out = json::array();
  for (std::size_t i = 0; i < sc.size && i < control::kMaxSchedulePoints; ++i) {
    const control::SchedulePoint& q = sc.points[i];
    out.push_back({{"name", i < names.size() ? names[i] : std::string()},
                   {"inclination_deg", q.inclination_deg},
                   {"line", q.line_filled == 1   ? "full"
                            : q.line_filled == 0 ? "empty"
                                                 : "any"},
                   {"c_N_per_m", q.c_N_per_m},
                   {"d_Ns_per_m", q.d_Ns_per_m}});
  }
  return out;
}

}  // namespace boomdamp::server
