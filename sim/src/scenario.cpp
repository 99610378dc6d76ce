#include "boomdamp/sim/scenario.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

#include "boomdamp/toml_reader.hpp"
#include "pose_reader.hpp"

namespace boomdamp::sim {

namespace {

struct KindSpec {
  std::string_view name;
  ExcitationKind kind;
  // The keys this kind reads besides `kind`. Another kind's key is refused: a frequency on a knock
  // or an end on a load that stays would otherwise be silently ignored.
  std::vector<std::string_view> keys;
};

const std::vector<KindSpec>& kind_specs() {
  static const std::vector<KindSpec> specs = {
      {"none", ExcitationKind::kNone, {}},
      {"tip_shake", ExcitationKind::kTipShake, {"amplitude_N", "frequency_hz", "start_s", "end_s"}},
      {"tip_impulse", ExcitationKind::kTipImpulse, {"amplitude_N", "start_s", "end_s"}},
      {"tip_load_step", ExcitationKind::kTipLoadStep, {"amplitude_N", "start_s"}},
      {"pumping",
       ExcitationKind::kPumping,
       {"rate_m3_h", "stroke_frequency_hz", "stroke_volume_m3", "switch_time_s", "ramp_time_s",
        "line_pressure_Pa", "start_s", "end_s"}},
      {"bench_sine",
       ExcitationKind::kBenchSine,
       {"amplitude_N", "frequency_hz", "start_s", "end_s"}},
      {"bench_arbitrary",
       ExcitationKind::kBenchArbitrary,
       {"start_s", "end_s", "times_s", "forces_N"}},
  };
  return specs;
}

Excitation excitation_from_table(TableReader& er, double duration_s) {
  Excitation e;
  const std::string kind = er.require_string("kind");
  const auto& specs = kind_specs();
  const auto spec =
      std::find_if(specs.begin(), specs.end(), [&](const KindSpec& k) { return k.name == kind; });
  if (spec == specs.end()) {
    er.fail("kind",
            "must be none, tip_shake, tip_impulse, tip_load_step, pumping, bench_sine or "
            "bench_arbitrary");
  }
  e.kind = spec->kind;
  for (std::string_view key : {"amplitude_N", "frequency_hz", "start_s", "end_s", "times_s",
                               "forces_N", "rate_m3_h", "stroke_frequency_hz", "stroke_volume_m3",
                               "switch_time_s", "ramp_time_s", "line_pressure_Pa"}) {
    if (er.has(key) && std::find(spec->keys.begin(), spec->keys.end(), key) == spec->keys.end()) {
      er.fail(key, "not used by kind " + kind);
    }
  }
  e.amplitude_N = er.get_double("amplitude_N", 0, -1e7, 1e7);
  e.frequency_hz = er.get_double("frequency_hz", 0, 0, 1000);
  e.start_s = er.get_double("start_s", 0, 0, duration_s);
  e.end_s = er.get_double("end_s", duration_s, e.start_s, duration_s);
  e.times_s = er.get_double_array("times_s");
  e.forces_N = er.get_double_array("forces_N");
  if (e.kind == ExcitationKind::kBenchArbitrary) {
    if (e.times_s.size() < 2 || e.times_s.size() != e.forces_N.size()) {
      er.fail("forces_N", "needs as many values as times_s, at least 2");
    }
    if (!std::is_sorted(e.times_s.begin(), e.times_s.end())) {
      er.fail("times_s", "must be increasing");
    }
  }
  if (e.kind == ExcitationKind::kPumping) {
    if (er.has("rate_m3_h") == er.has("stroke_frequency_hz")) {
      er.fail("rate_m3_h", "pumping needs rate_m3_h or stroke_frequency_hz, one of them");
    }
    if (er.has("rate_m3_h")) e.rate_m3_h = er.require_double("rate_m3_h", 1, 1000);
    e.stroke_frequency_hz = er.get_double("stroke_frequency_hz", 0, 0, 10);
    e.stroke_volume_m3 = er.get_double("stroke_volume_m3", e.stroke_volume_m3, 1e-3, 1);
    e.switch_time_s = er.get_double("switch_time_s", e.switch_time_s, 0, 5);
    e.ramp_time_s = er.get_double("ramp_time_s", e.ramp_time_s, 0.01, 5);
    e.line_pressure_Pa = er.get_double("line_pressure_Pa", e.line_pressure_Pa, 0, 5e7);
    const double T = e.rate_m3_h > 0             ? e.stroke_volume_m3 / (e.rate_m3_h / 3600)
                     : e.stroke_frequency_hz > 0 ? 1 / e.stroke_frequency_hz
                                                 : 1e9;  // the first mode: checked at the run
    if (T <= e.switch_time_s + 2 * e.ramp_time_s) {
      er.fail(
          e.rate_m3_h > 0 ? "rate_m3_h" : "stroke_frequency_hz",
          "the stroke (" + std::to_string(T) + " s) is shorter than switch_time_s + 2 ramp_time_s");
    }
  }
  if ((e.kind == ExcitationKind::kBenchSine) && e.frequency_hz <= 0) {
    er.fail("frequency_hz", "must be > 0 for bench_sine");
  }
  er.finish();
  return e;
}

Scenario scenario_from_table(const toml::table& root, const std::string& path) {
  TableReader r(root, path);
  Scenario s;
  s.file = path;
  s.name = r.get_string("name", "unnamed");
  s.duration_s = r.require_double("duration_s", 0.01, 3600);
  // `[excitation]` is one table, `[[excitation]]` an array of them; the readers name the key as
  // `excitation.amplitude_N` or `excitation[1].amplitude_N`, so a bad value says which one.
  std::vector<TableReader> readers;
  if (const toml::node* node = root.get("excitation"); node != nullptr && node->is_array()) {
    readers = r.get_table_array("excitation");
  } else if (auto one = r.get_table("excitation")) {
    readers.push_back(*one);
  }
  for (TableReader& er : readers) {
    const Excitation e = excitation_from_table(er, s.duration_s);
    if (e.kind == ExcitationKind::kNone) continue;
    if (!s.excitations.empty() && e.on_bench() != s.on_bench()) {
      er.fail("kind", "bench and tip excitations cannot share a scenario (the bench has no boom)");
    }
    s.excitations.push_back(e);
  }
  for (TableReader& ev : r.get_table_array("events")) {
    ScenarioEvent e;
    e.time_s = ev.require_double("time_s", 0, s.duration_s);
    const std::string action = ev.require_string("action");
    if (action == "damping_on")
      e.action = ActionKind::kDampingOn;
    else if (action == "damping_off")
      e.action = ActionKind::kDampingOff;
    else if (action == "jog")
      e.action = ActionKind::kJog;
    else
      ev.fail("action", "must be damping_on, damping_off or jog");
    e.rate_m_s = ev.get_double("rate_m_s", 0, -1, 1);
    ev.finish();
    s.events.push_back(e);
  }
  std::stable_sort(
      s.events.begin(), s.events.end(),
      [](const ScenarioEvent& a, const ScenarioEvent& b) { return a.time_s < b.time_s; });
  s.pose = read_pose_table(root, r);
  s.evaluation_start_s = s.excitation_start_s();
  s.evaluation_end_s = s.duration_s;
  if (auto ev = r.get_table("evaluation")) {
    s.evaluation_start_s = ev->get_double("start_s", s.evaluation_start_s, 0, s.duration_s);
    s.evaluation_end_s = ev->get_double("end_s", s.duration_s, s.evaluation_start_s, s.duration_s);
    ev->finish();
  }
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

double Scenario::excitation_start_s() const {
  double t = excitations.empty() ? 0.0 : excitations.front().start_s;
  for (const Excitation& e : excitations) t = std::min(t, e.start_s);
  return t;
}

double Scenario::excitation_end_s() const {
  double t = 0;
  for (const Excitation& e : excitations) t = std::max(t, e.free_from_s());
  return t;
}

bool Scenario::has_load_step() const {
  return std::any_of(excitations.begin(), excitations.end(),
                     [](const Excitation& e) { return e.kind == ExcitationKind::kTipLoadStep; });
}

double tip_force_N(const Excitation& e, double t_s, double frequency_hz) {
  if (e.kind == ExcitationKind::kTipLoadStep) return t_s >= e.start_s ? -e.amplitude_N : 0.0;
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

double tip_force_N(const std::vector<Excitation>& es, double t_s, double first_mode_hz) {
  double f = 0;
  for (const Excitation& e : es) {
    f += tip_force_N(e, t_s, e.frequency_hz > 0 ? e.frequency_hz : first_mode_hz);
  }
  return f;
}

bool needs_first_mode(const std::vector<Excitation>& es) {
  return std::any_of(es.begin(), es.end(), [](const Excitation& e) {
    return (e.kind == ExcitationKind::kTipShake && e.frequency_hz <= 0) ||
           (e.kind == ExcitationKind::kPumping && e.rate_m3_h <= 0 && e.stroke_frequency_hz <= 0);
  });
}

double pump_stroke_period_s(const Excitation& e, double first_mode_hz) {
  double T = 0;
  if (e.rate_m3_h > 0) {
    T = e.stroke_volume_m3 / (e.rate_m3_h / 3600);
  } else {
    const double f = e.stroke_frequency_hz > 0 ? e.stroke_frequency_hz : first_mode_hz;
    T = f > 0 ? 1 / f : 0;
  }
  if (!(T > e.switch_time_s + 2 * e.ramp_time_s)) {
    throw std::invalid_argument("pumping: a stroke of " + std::to_string(T) +
                                " s is shorter than switch_time_s + 2 ramp_time_s");
  }
  return T;
}

PumpFlow pump_flow(const Excitation& e, double t_s, double first_mode_hz) {
  PumpFlow p;
  const double T = pump_stroke_period_s(e, first_mode_hz);
  p.stroke_period_s = T;
  if (t_s >= e.end_s && t_s < e.end_s + e.ramp_time_s && e.end_s > e.start_s) {
    // The pump stops: the pistons slow down as at a stroke's end, from whatever the flow was at
    // end_s. (Cut off in one step, the line pressure's couple at the doglegs put a 10 kN step
    // into the rod force in one frame, which the watchdog rightly took for a broken gauge.)
    const PumpFlow at_end = pump_flow(e, std::nextafter(e.end_s, e.start_s), first_mode_hz);
    const double a = std::numbers::pi * (t_s - e.end_s) / e.ramp_time_s;
    const double q_end = at_end.flow_m3_s;
    p.stroke = at_end.stroke;
    p.fraction = at_end.fraction * 0.5 * (1 + std::cos(a));
    p.flow_m3_s = q_end * 0.5 * (1 + std::cos(a));
    p.dflow_m3_s2 = -q_end * 0.5 * std::numbers::pi / e.ramp_time_s * std::sin(a);
    return p;
  }
  if (t_s < e.start_s || t_s >= e.end_s) return p;
  const double k = std::floor((t_s - e.start_s) / T);
  p.stroke = static_cast<long>(k);
  const double tau = t_s - e.start_s - k * T;
  const double sw = e.switch_time_s, tr = e.ramp_time_s;
  // Each half-cosine ramp delivers half of what full flow would over it: the stroke's volume
  // passes in T - sw - tr at full flow.
  const double q_full = e.stroke_volume_m3 / (T - sw - tr);
  const double pi = std::numbers::pi;
  double s = 1, ds = 0;
  if (tau < sw) {
    s = 0;
    p.switching = true;
  } else if (tau < sw + tr) {
    const double a = pi * (tau - sw) / tr;
    s = 0.5 * (1 - std::cos(a));
    ds = 0.5 * pi / tr * std::sin(a);
  } else if (tau > T - tr) {
    const double a = pi * (tau - (T - tr)) / tr;
    s = 0.5 * (1 + std::cos(a));
    ds = -0.5 * pi / tr * std::sin(a);
  }
  p.fraction = s;
  p.flow_m3_s = s * q_full;
  p.dflow_m3_s2 = ds * q_full;
  return p;
}

LineLoad line_load(const std::vector<Excitation>& es, double t_s, double first_mode_hz,
                   const PlantConfig& plant) {
  LineLoad l;
  const PipelineConfig pipe = plant.pipeline.value_or(PipelineConfig{});
  const double A = pipe.area_m2(), rho = pipe.concrete_density_kg_m3;
  for (const Excitation& e : es) {
    if (e.kind != ExcitationKind::kPumping) continue;
    const PumpFlow f = pump_flow(e, t_s, first_mode_hz);
    // The concrete's yield stress and wall friction: the pressure follows the flow
    // (sim/PUMPING.md).
    l.pressure_Pa += e.line_pressure_Pa * f.fraction;
    l.inertial_pressure_Pa += rho * plant.line_length_m() * f.dflow_m3_s2 / A;
    l.momentum_flux_Pa += rho * f.flow_m3_s * f.flow_m3_s / A;
  }
  return l;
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

double bench_force_N(const std::vector<Excitation>& es, double t_s) {
  double f = 0;
  for (const Excitation& e : es) f += bench_force_N(e, t_s);
  return f;
}

}  // namespace boomdamp::sim
