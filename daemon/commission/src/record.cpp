#include "boomdamp/commission/record.hpp"

#include <bit>
#include <cstring>
#include <stdexcept>
#include <string>

namespace boomdamp::commission {

using nlohmann::json;

static_assert(std::endian::native == std::endian::little,
              "the record BLOB is little-endian float64: add a byte swap for this machine");

std::vector<std::uint8_t> pack_record(std::span<const RecordSample> record) {
  std::vector<std::uint8_t> out(record.size() * kRecordColumns * sizeof(double));
  std::uint8_t* p = out.data();
  for (const RecordSample& s : record) {
    const double row[kRecordColumns] = {s.t_s,
                                        s.command,
                                        s.position_m,
                                        s.force_N,
                                        s.supply_pressure_Pa,
                                        s.pressure_A_Pa,
                                        s.pressure_B_Pa,
                                        static_cast<double>(s.phase),
                                        static_cast<double>(s.enable)};
    std::memcpy(p, row, sizeof row);
    p += sizeof row;
  }
  return out;
}

std::vector<RecordSample> unpack_record(std::span<const std::uint8_t> blob) {
  constexpr std::size_t kRow = kRecordColumns * sizeof(double);
  if (blob.size() % kRow != 0) {
    throw std::invalid_argument("a commissioning record of " + std::to_string(blob.size()) +
                                " bytes is not a whole number of " + std::to_string(kRow) +
                                "-byte samples");
  }
  std::vector<RecordSample> out(blob.size() / kRow);
  for (std::size_t i = 0; i < out.size(); ++i) {
    double row[kRecordColumns];
    std::memcpy(row, blob.data() + i * kRow, kRow);
    RecordSample& s = out[i];
    s.t_s = row[0];
    s.command = row[1];
    s.position_m = row[2];
    s.force_N = row[3];
    s.supply_pressure_Pa = row[4];
    s.pressure_A_Pa = row[5];
    s.pressure_B_Pa = row[6];
    s.phase = static_cast<std::uint8_t>(row[7]);
    s.enable = static_cast<std::uint8_t>(row[8]);
  }
  return out;
}

json curve_json(const control::ValveCurve& v) {
  json cmd = json::array(), open = json::array();
  for (std::size_t i = 0; i < v.size; ++i) {
    cmd.push_back(v.command[i]);
    open.push_back(v.opening[i]);
  }
  return {{"command", cmd}, {"opening", open}};
}

json valve_json(const ValveFit& v) {
  return {{"ok", v.ok},
          {"reason", v.reason},
          {"valve_dead_band", v.dead_band},
          {"valve_offset", v.offset},
          {"valve_gain_positive", v.gain_positive},
          {"valve_gain_negative", v.gain_negative},
          {"valve_hysteresis", v.hysteresis},
          {"proposed_valve_curve", v.ok ? curve_json(v.curve) : json(nullptr)},
          {"proposed_valve_hysteresis", v.ok ? json(proposed_valve_hysteresis(v)) : json(nullptr)}};
}

json boom_json(const BoomFit& b) {
  return {{"ok", b.ok},
          {"reason", b.reason},
          {"identified_frequencies_hz", b.frequencies_hz},
          {"identified_damping_ratios", b.damping_ratios},
          {"fit_quality", b.fit_quality},
          {"force_swing_N", b.force_swing_N},
          {"noise_N", b.noise_N},
          {"oil_stiffness_N_per_m", b.oil_stiffness_N_per_m}};
}

json suggestion_json(const Suggestion& g) {
  return {{"ok", g.ok},
          {"reason", g.reason},
          {"suggested_c_N_per_m", g.c_N_per_m},
          {"suggested_d_Ns_per_m", g.d_Ns_per_m},
          {"predicted_settle_s", g.predicted_settle_s},
          {"decay_rate_1_s", g.decay_rate_1_s},
          {"current_decay_rate_1_s", g.current_decay_rate_1_s},
          {"on_limit", g.on_limit}};
}

json valve_drawing_json(const ValveFit& v, const control::ValveCurve& config_curve) {
  json cmd = json::array(), open = json::array(), vel = json::array(), sweep = json::array(),
       used = json::array();
  for (const ValvePoint& p : v.points) {
    cmd.push_back(p.command);
    open.push_back(p.opening);
    vel.push_back(p.velocity_m_s);
    sweep.push_back(p.sweep);
    used.push_back(p.used);
  }
  json lines = json::array();
  for (const EdgeLine& l : v.lines) {
    lines.push_back({{"ok", l.ok}, {"edge", l.edge}, {"slope", l.slope}, {"points", l.points}});
  }
  const double cfg_pos = control::invert_valve_curve(config_curve, 1e-9, 0.0);
  const double cfg_neg = control::invert_valve_curve(config_curve, -1e-9, 0.0);
  return {{"steps",
           {{"command", cmd},
            {"opening", open},
            {"velocity_m_s", vel},
            {"sweep", sweep},
            {"used", used}}},
          {"lines", lines},
          {"edge_positive", v.edge_positive},
          {"edge_negative", v.edge_negative},
          {"config_edge_positive", cfg_pos},
          {"config_edge_negative", cfg_neg},
          {"config_curve", curve_json(config_curve)},
          {"proposed_curve", v.ok ? curve_json(v.curve) : json(nullptr)}};
}

json boom_drawing_json(const BoomFit& b) {
  return {{"t_s", b.t_s},
          {"force_N", b.force_N},
          {"force_model_N", b.force_model_N},
          {"model_fit_quality", b.model_fit_quality}};
}

KeptTest keep_test(const TestSignal& t, const ValveFit* valve, const BoomFit* boom,
                   const Suggestion* suggestion, const control::ValveCurve& config_curve,
                   const json* context) {
  KeptTest k;
  k.kind = kind_name(t.kind());
  const bool done = t.state() == TestState::kDone;
  k.outcome = done ? "done" : "aborted";
  if (!done) {
    k.reason = abort_name(t.abort_reason());
  } else if (valve != nullptr && !valve->ok) {
    k.reason = valve->reason;
  } else if (boom != nullptr && !boom->ok) {
    k.reason = boom->reason;
  }
  const TestPlan& plan = t.plan();
  json r;
  r = {{"kind", k.kind},
       {"outcome", k.outcome},
       {"abort_reason", done ? json(nullptr) : json(k.reason)},
       {"duration_s", t.elapsed_s()},
       {"piston_travel_max_m", t.max_travel_m()},
       {"piston_speed_max_m_s", t.max_speed_m_s()},
       {"samples", t.sample_count()},
       {"plan",
        {{"piston_travel_max_m", plan.piston_travel_max_m},
         {"piston_speed_max_m_s", plan.piston_speed_max_m_s},
         {"command_step", plan.command_step},
         {"command_max", plan.command_max},
         {"pulse_command_positive", plan.pulse_command_positive},
         {"pulse_command_negative", plan.pulse_command_negative},
         {"ringdown_s", plan.ringdown_s}}}};
  json drawing = json::object();
  if (t.kind() == TestKind::kValve) {
    r["valve"] = valve != nullptr ? valve_json(*valve) : json(nullptr);
    if (valve != nullptr) drawing["valve"] = valve_drawing_json(*valve, config_curve);
  } else {
    r["boom"] = boom != nullptr ? boom_json(*boom) : json(nullptr);
    r["suggestion"] = suggestion != nullptr ? suggestion_json(*suggestion) : json(nullptr);
    if (boom != nullptr) drawing["boom"] = boom_drawing_json(*boom);
  }
  r["drawing"] = std::move(drawing);
  if (context != nullptr && context->is_object()) r.update(*context);
  k.result_json = r.dump();
  if (t.sample_count() > 0) k.record = pack_record(std::span(&t.sample(0), t.sample_count()));
  return k;
}

}  // namespace boomdamp::commission
