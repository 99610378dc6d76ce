// What happens to the machine during a run: an excitation (the end hose pushed or shaken, or a
// force signal on the bench) and timed operator actions.
#pragma once

#include <string>
#include <string_view>
#include <vector>

namespace boomdamp::sim {

enum class ExcitationKind { kNone, kTipShake, kTipImpulse, kBenchSine, kBenchArbitrary };

struct Excitation {
  ExcitationKind kind = ExcitationKind::kNone;
  double amplitude_N = 0;
  double frequency_hz = 0;  // tip_shake: 0 = the first mode of the plant with C blocked
  double start_s = 0;
  double end_s = 0;
  std::vector<double> times_s;   // bench_arbitrary: piecewise-linear force signal
  std::vector<double> forces_N;
  bool on_bench() const {
    return kind == ExcitationKind::kBenchSine || kind == ExcitationKind::kBenchArbitrary;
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
  Excitation excitation;
  std::vector<ScenarioEvent> events;  // sorted by time
};

Scenario load_scenario(const std::string& path);
// The same from text in memory (fuzz targets, tests); `name` stands for the file in messages.
Scenario parse_scenario(std::string_view text, const std::string& name);

// Tip force (N) of a tip excitation at time t, with the resolved shake frequency.
double tip_force_N(const Excitation& e, double t_s, double frequency_hz);
// Bench force signal at time t (static part excluded: the signal is the force around zero).
double bench_force_N(const Excitation& e, double t_s);

}  // namespace boomdamp::sim
