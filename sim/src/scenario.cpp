#include "boomdamp/sim/scenario.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "boomdamp/toml_reader.hpp"

namespace boomdamp::sim {

namespace {

Scenario scenario_from_table(const toml::table& root, const std::string& path) {
  TableReader r(root, path);
  Scenario s;
  s.file = path;
  s.name = r.get_string("name", "unnamed");
  s.duration_s = r.require_double("duration_s", 0.01, 3600);
  if (auto er = r.get_table("excitation")) {
    Excitation& e = s.excitation;
    const std::string kind = er->require_string("kind");
    if (kind == "none") e.kind = ExcitationKind::kNone;
    else if (kind == "tip_shake") e.kind = ExcitationKind::kTipShake;
    else if (kind == "tip_impulse") e.kind = ExcitationKind::kTipImpulse;
    else if (kind == "bench_sine") e.kind = ExcitationKind::kBenchSine;
    else if (kind == "bench_arbitrary") e.kind = ExcitationKind::kBenchArbitrary;
    else er->fail("kind", "must be none, tip_shake, tip_impulse, bench_sine or bench_arbitrary");
    e.amplitude_N = er->get_double("amplitude_N", 0, -1e7, 1e7);
    e.frequency_hz = er->get_double("frequency_hz", 0, 0, 1000);
    e.start_s = er->get_double("start_s", 0, 0, s.duration_s);
    e.end_s = er->get_double("end_s", s.duration_s, e.start_s, s.duration_s);
    e.times_s = er->get_double_array("times_s");
    e.forces_N = er->get_double_array("forces_N");
    if (e.kind == ExcitationKind::kBenchArbitrary) {
      if (e.times_s.size() < 2 || e.times_s.size() != e.forces_N.size()) {
        er->fail("forces_N", "needs as many values as times_s, at least 2");
      }
      if (!std::is_sorted(e.times_s.begin(), e.times_s.end())) {
        er->fail("times_s", "must be increasing");
      }
    }
    if ((e.kind == ExcitationKind::kBenchSine) && e.frequency_hz <= 0) {
      er->fail("frequency_hz", "must be > 0 for bench_sine");
    }
    er->finish();
  }
  for (TableReader& ev : r.get_table_array("events")) {
    ScenarioEvent e;
    e.time_s = ev.require_double("time_s", 0, s.duration_s);
    const std::string action = ev.require_string("action");
    if (action == "damping_on") e.action = ActionKind::kDampingOn;
    else if (action == "damping_off") e.action = ActionKind::kDampingOff;
    else if (action == "jog") e.action = ActionKind::kJog;
    else ev.fail("action", "must be damping_on, damping_off or jog");
    e.rate_m_s = ev.get_double("rate_m_s", 0, -1, 1);
    ev.finish();
    s.events.push_back(e);
  }
  std::stable_sort(s.events.begin(), s.events.end(),
                   [](const ScenarioEvent& a, const ScenarioEvent& b) { return a.time_s < b.time_s; });
  r.finish();
  return s;
}

}  // namespace

Scenario load_scenario(const std::string& path) {
  return scenario_from_table(TableReader::parse_file(path), path);
}

Scenario parse_scenario(std::string_view text, const std::string& name) {
  return scenario_from_table(TableReader::parse_text(text, name), name);
}

double tip_force_N(const Excitation& e, double t_s, double frequency_hz) {
  if (t_s < e.start_s || t_s >= e.end_s) return 0;
  switch (e.kind) {
    case ExcitationKind::kTipShake:
      return e.amplitude_N * std::sin(2 * std::numbers::pi * frequency_hz * (t_s - e.start_s));
    case ExcitationKind::kTipImpulse:
      return e.amplitude_N;
    default:
      return 0;
  }
}

double bench_force_N(const Excitation& e, double t_s) {
  if (t_s < e.start_s || t_s >= e.end_s) return 0;
  if (e.kind == ExcitationKind::kBenchSine) {
    return e.amplitude_N * std::sin(2 * std::numbers::pi * e.frequency_hz * (t_s - e.start_s));
  }
  if (e.kind == ExcitationKind::kBenchArbitrary) {
    const double t = t_s - e.start_s;
    if (t <= e.times_s.front()) return e.forces_N.front();
    if (t >= e.times_s.back()) return e.forces_N.back();
    const auto it = std::upper_bound(e.times_s.begin(), e.times_s.end(), t);
    const size_t i = static_cast<size_t>(it - e.times_s.begin());
    const double a = (t - e.times_s[i - 1]) / (e.times_s[i] - e.times_s[i - 1]);
    return e.forces_N[i - 1] + a * (e.forces_N[i] - e.forces_N[i - 1]);
  }
  return 0;
}

}  // namespace boomdamp::sim
