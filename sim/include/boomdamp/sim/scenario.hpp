// What happens to the machine during a run: excitations (the end hose pushed, shaken or loaded, or
// a force signal on the bench), several at once if need be, and timed operator actions.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "boomdamp/sim/plant_config.hpp"

namespace boomdamp::sim {

enum class ExcitationKind {
  kNone,
  kTipShake,
  kTipImpulse,
  kTipLoadStep,  // a weight hung at the tip at start_s and left there (the end hose filling)
  kPumping,      // the twin-cylinder concrete pump delivering through the line (sim/PUMPING.md)
  kBenchSine,
  kBenchArbitrary
};

struct Excitation {
  ExcitationKind kind = ExcitationKind::kNone;
  // Tip force, + up; tip_load_step: the weight, + pulls the tip down (a load is a weight).
  double amplitude_N = 0;
  double frequency_hz = 0;  // tip_shake: 0 = the first mode of the plant with C blocked
  double start_s = 0;
  double end_s = 0;             // tip_load_step: the run's end (the weight stays)
  std::vector<double> times_s;  // bench_arbitrary: piecewise-linear force signal
  std::vector<double> forces_N;
  // pumping: strokes from a mean delivery rate (rate_m3_h > 0) or a stroke frequency (strokes per
  // second, 0 = the first mode of the plant at its pose with C blocked); each stroke delivers
  // stroke_volume_m3, begins with the switch (flow zero for switch_time_s), ramps up over
  // ramp_time_s and down over ramp_time_s before the next switch; line_pressure_Pa is the
  // friction pressure at the boom's base at full flow.
  double rate_m3_h = 0;
  double stroke_frequency_hz = 0;
  double stroke_volume_m3 = 0.0873;  // a 230 mm x 2100 mm delivery cylinder
  double switch_time_s = 0.2;
  double ramp_time_s = 0.15;
  double line_pressure_Pa = 6.5e6;
  bool on_bench() const {
    return kind == ExcitationKind::kBenchSine || kind == ExcitationKind::kBenchArbitrary;
  }
  // When the boom is left to itself after this excitation: a load step's transient starts at the
  // step, the others' free response at their end.
  // When the boom is free of it: a load step stays; a pump stops ramp_time_s after end_s.
  double free_from_s() const {
    if (kind == ExcitationKind::kTipLoadStep) return start_s;
    return kind == ExcitationKind::kPumping ? end_s + ramp_time_s : end_s;
  }
};

enum class ActionKind { kDampingOn, kDampingOff, kJog };

struct ScenarioEvent {
  double time_s = 0;
  ActionKind action = ActionKind::kDampingOn;
  double rate_m_s = 0;  // jog: spring-base rate from this time on (0 stops)
};

struct Scenario {
  std::string file;
  std::string name;
  double duration_s = 0;
  // `[excitation]` (one) or `[[excitation]]` (several, their forces add up), in file order; never
  // kind none (that is an empty list). Either all on the bench or all at the tip.
  std::vector<Excitation> excitations;
  std::vector<ScenarioEvent> events;  // sorted by time
  // `[pose]`: joint angles the run sets on the plant (over the plant file's; `--pose` over both).
  Pose pose;
  // The span tip_rms_m, tip_peak_m and force_rms_N are taken over (`[evaluation]` start_s, end_s):
  // by default from the first excitation's start (0 without one) to the end of the run.
  double evaluation_start_s = 0;
  double evaluation_end_s = 0;

  bool on_bench() const { return !excitations.empty() && excitations.front().on_bench(); }
  // Earliest start, 0 without excitations: the static force and tip position are taken before it.
  double excitation_start_s() const;
  // Latest free_from_s(), 0 without excitations: settle times count from here.
  double excitation_end_s() const;
  // A load stays on: the force settles to a new static value, not back to the one before.
  bool has_load_step() const;
};

Scenario load_scenario(const std::string& path);
// The same from text in memory (fuzz targets, tests); `name` stands for the file in messages.
Scenario parse_scenario(std::string_view text, const std::string& name);

// Tip force (N, + up) of a tip excitation at time t, with the resolved shake frequency.
double tip_force_N(const Excitation& e, double t_s, double frequency_hz);
// The sum over all excitations; a shake of frequency 0 runs at `first_mode_hz`.
double tip_force_N(const std::vector<Excitation>& es, double t_s, double first_mode_hz);
// The pump's delivery at time t: the flow, its rate of change, and where in its stroke it is.
struct PumpFlow {
  double flow_m3_s = 0;
  double dflow_m3_s2 = 0;
  double fraction = 0;     // flow / the stroke's full flow, 0..1
  bool switching = false;  // the cylinders are changing over: no flow
  long stroke = -1;        // index of the stroke since start_s (-1 before, or after end_s)
  double stroke_period_s = 0;
};
// Stroke period of a pumping excitation (first_mode_hz resolves stroke_frequency_hz = 0); throws
// std::invalid_argument if the stroke is too short for its switch and ramps.
double pump_stroke_period_s(const Excitation& e, double first_mode_hz);
PumpFlow pump_flow(const Excitation& e, double t_s, double first_mode_hz);
// The delivery line's pressures at time t over all pumping excitations (PlantInputs' line_*).
struct LineLoad {
  double pressure_Pa = 0, inertial_pressure_Pa = 0, momentum_flux_Pa = 0;
};
LineLoad line_load(const std::vector<Excitation>& es, double t_s, double first_mode_hz,
                   const PlantConfig& plant);
// True if an excitation runs at the plant's first mode (a shake or a stroke frequency of 0).
bool needs_first_mode(const std::vector<Excitation>& es);

// Bench force signal at time t (static part excluded: the signal is the force around zero).
double bench_force_N(const Excitation& e, double t_s);
double bench_force_N(const std::vector<Excitation>& es, double t_s);

}  // namespace boomdamp::sim
