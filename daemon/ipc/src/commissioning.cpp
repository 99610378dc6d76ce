#include "boomdamp/server/commissioning.hpp"

#include <cstdio>
#include <span>

namespace boomdamp::server {

using nlohmann::json;

std::string analyse_test(Commissioning& c, const commission::TestSignal& t,
                         const control::ControllerParams& p) {
  const commission::TestKind kind = c.running;
  c.running = commission::TestKind::kNone;
  char detail[96];
  if (t.state() != commission::TestState::kDone) {
    c.last = std::string(commission::kind_name(kind)) +
             " aborted: " + commission::abort_name(t.abort_reason());
    std::snprintf(detail, sizeof detail, "aborted: %s", commission::abort_name(t.abort_reason()));
    return detail;
  }
  c.last = std::string(commission::kind_name(kind)) + " done";
  if (kind == commission::TestKind::kValve) {
    c.valve = commission::fit_valve(
        std::span<const commission::StepResult>(&t.step_result(0), t.step_count()), p);
    if (!c.valve->ok) return "valve not fitted: " + c.valve->reason.substr(0, 70);
    std::snprintf(detail, sizeof detail,
                  "dead_band %.4f null %+.4f hysteresis %.4f gains %.3f %.3f", c.valve->dead_band,
                  c.valve->offset, c.valve->hysteresis, c.valve->gain_positive,
                  c.valve->gain_negative);
    return detail;
  }
  c.boom = commission::identify_boom(
      std::span<const commission::RecordSample>(&t.sample(0), t.sample_count()));
  c.suggestion = commission::suggest_spring_damper(*c.boom, p);
  if (!c.boom->ok) return "boom not identified: " + c.boom->reason.substr(0, 70);
  const auto f = [&](std::size_t i) {
    return i < c.boom->frequencies_hz.size() ? c.boom->frequencies_hz[i] : 0.0;
  };
  std::snprintf(detail, sizeof detail, "modes %.3f %.3f Hz fit %.3f c %.3g d %.3g settle %.2f s",
                f(0), f(1), c.boom->fit_quality, c.suggestion->c_N_per_m, c.suggestion->d_Ns_per_m,
                c.suggestion->predicted_settle_s);
  return detail;
}

namespace {

json curve_json(const control::ValveCurve& v) {
  json cmd = json::array(), open = json::array();
  for (std::size_t i = 0; i < v.size; ++i) {
    cmd.push_back(v.command[i]);
    open.push_back(v.opening[i]);
  }
  return {{"command", cmd}, {"opening", open}};
}

}  // namespace

json commission_json(const Commissioning& c, const loop::LoopStatus& s) {
  const auto state =
      static_cast<commission::TestState>(s.test_state.load(std::memory_order_acquire));
  json out{{"test",
            {{"kind", commission::kind_name(static_cast<commission::TestKind>(s.test_kind.load()))},
             {"state", commission::state_name(state)},
             {"abort_reason",
              commission::abort_name(static_cast<commission::AbortReason>(s.test_abort.load()))},
             {"progress", s.test_progress.load()}}},
           {"running", commission::kind_name(c.running)},
           {"last", c.last},
           {"valve", nullptr},
           {"boom", nullptr},
           {"suggestion", nullptr}};
  if (c.valve) {
    const commission::ValveFit& v = *c.valve;
    out["valve"] = {{"ok", v.ok},
                    {"reason", v.reason},
                    {"valve_dead_band", v.dead_band},
                    {"valve_offset", v.offset},
                    {"valve_gain_positive", v.gain_positive},
                    {"valve_gain_negative", v.gain_negative},
                    {"valve_hysteresis", v.hysteresis},
                    {"proposed_valve_curve", v.ok ? curve_json(v.curve) : json(nullptr)}};
  }
  if (c.boom) {
    const commission::BoomFit& b = *c.boom;
    out["boom"] = {{"ok", b.ok},
                   {"reason", b.reason},
                   {"identified_frequencies_hz", b.frequencies_hz},
                   {"identified_damping_ratios", b.damping_ratios},
                   {"fit_quality", b.fit_quality},
                   {"force_swing_N", b.force_swing_N},
                   {"noise_N", b.noise_N},
                   {"oil_stiffness_N_per_m", b.oil_stiffness_N_per_m}};
  }
  if (c.suggestion) {
    const commission::Suggestion& g = *c.suggestion;
    out["suggestion"] = {{"ok", g.ok},
                         {"reason", g.reason},
                         {"suggested_c_N_per_m", g.c_N_per_m},
                         {"suggested_d_Ns_per_m", g.d_Ns_per_m},
                         {"predicted_settle_s", g.predicted_settle_s},
                         {"decay_rate_1_s", g.decay_rate_1_s},
                         {"current_decay_rate_1_s", g.current_decay_rate_1_s},
                         {"on_limit", g.on_limit}};
  }
  return out;
}

json commission_summary_json(const Commissioning& c, const loop::LoopStatus& s) {
  const auto state =
      static_cast<commission::TestState>(s.test_state.load(std::memory_order_acquire));
  json out{{"running", commission::kind_name(c.running)},
           {"state", commission::state_name(state)},
           {"progress", s.test_progress.load()},
           {"last", c.last}};
  if (c.valve && c.valve->ok) {
    out["valve"] = {{"dead_band", c.valve->dead_band},
                    {"offset", c.valve->offset},
                    {"hysteresis", c.valve->hysteresis}};
  }
  if (c.boom && c.boom->ok) {
    json f = json::array();
    for (std::size_t i = 0; i < c.boom->frequencies_hz.size() && i < 3; ++i) {
      f.push_back(c.boom->frequencies_hz[i]);
    }
    out["modes_hz"] = f;
  }
  if (c.suggestion && c.suggestion->ok) {
    out["suggestion"] = {{"c_N_per_m", c.suggestion->c_N_per_m},
                         {"d_Ns_per_m", c.suggestion->d_Ns_per_m},
                         {"predicted_settle_s", c.suggestion->predicted_settle_s}};
  }
  return out;
}

}  // namespace boomdamp::server
