#include "boomdamp/server/commissioning.hpp"

#include <cstdio>
#include <span>

#include "boomdamp/commission/record.hpp"

namespace boomdamp::server {

using nlohmann::json;

json pose_json(const std::optional<PoseAtTest>& pose) {
  if (!pose) return nullptr;
  return {{"inclination_deg",
           {pose->inclination_deg[0], pose->inclination_deg[1], pose->inclination_deg[2],
            pose->inclination_deg[3]}},
          {"line", pose->line_filled == 1   ? "full"
                   : pose->line_filled == 0 ? "empty"
                                            : "unknown"}};
}

std::string analyse_test(Commissioning& c, const commission::TestSignal& t,
                         const control::ControllerParams& p, const loop::MachineState& machine) {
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
  c.boom_pose.reset();
  if (machine.pose_heard && machine.pose_fresh) {
    PoseAtTest q;
    q.inclination_deg[0] = machine.pose.inclination_a_deg;
    q.inclination_deg[1] = machine.pose.inclination_b_deg;
    q.inclination_deg[2] = machine.pose.inclination_c_deg;
    q.inclination_deg[3] = machine.pose.inclination_d_deg;
    q.line_filled = machine.pump_heard && machine.pump_fresh ? machine.pump.line_filled : -1;
    c.boom_pose = q;
  }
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

store::CommissioningRow commissioning_row(const Commissioning& c, const commission::TestSignal& t,
                                          const control::ControllerParams& p) {
  const bool done = t.state() == commission::TestState::kDone;
  const bool valve = t.kind() == commission::TestKind::kValve;
  const json context{{"pose", done && !valve ? pose_json(c.boom_pose) : json(nullptr)}};
  commission::KeptTest k = commission::keep_test(
      t, done && valve && c.valve ? &*c.valve : nullptr,
      done && !valve && c.boom ? &*c.boom : nullptr,
      done && !valve && c.suggestion ? &*c.suggestion : nullptr, p.valve_curve, &context);
  store::CommissioningRow row;
  row.kind = std::move(k.kind);
  row.outcome = std::move(k.outcome);
  row.reason = std::move(k.reason);
  row.who = c.who;
  row.result_json = std::move(k.result_json);
  if (!k.record.empty()) {
    row.record_format = commission::kRecordFormat;
    row.record = std::move(k.record);
  }
  return row;
}

store::CommissioningRow apply_row(const Commissioning& c, const store::Who& who, double c_N_per_m,
                                  double d_Ns_per_m, double valve_hysteresis) {
  store::CommissioningRow row;
  row.kind = "apply";
  row.outcome = "applied";
  row.who = who;
  json r{{"kind", "apply"},
         {"outcome", "applied"},
         {"c_N_per_m", c_N_per_m},
         {"d_Ns_per_m", d_Ns_per_m},
         {"valve_hysteresis", valve_hysteresis},
         {"suggestion", c.suggestion ? commission::suggestion_json(*c.suggestion) : json(nullptr)},
         {"boom", c.boom ? commission::boom_json(*c.boom) : json(nullptr)},
         {"pose", pose_json(c.boom_pose)}};
  row.result_json = r.dump();
  return row;
}

store::CommissioningRow discard_row(const Commissioning& c, const store::Who& who) {
  store::CommissioningRow row;
  row.kind = "discard";
  row.outcome = "discarded";
  row.who = who;
  json r{{"kind", "discard"},
         {"outcome", "discarded"},
         {"valve", c.valve ? commission::valve_json(*c.valve) : json(nullptr)},
         {"boom", c.boom ? commission::boom_json(*c.boom) : json(nullptr)},
         {"suggestion", c.suggestion ? commission::suggestion_json(*c.suggestion) : json(nullptr)}};
  row.result_json = r.dump();
  return row;
}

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
  if (c.valve) out["valve"] = commission::valve_json(*c.valve);
  if (c.boom) out["boom"] = commission::boom_json(*c.boom);
  if (c.suggestion) out["suggestion"] = commission::suggestion_json(*c.suggestion);
  out["boom_pose"] = pose_json(c.boom_pose);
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
