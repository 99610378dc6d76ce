// A recorded damping session as the technician screen and `boomdamp-hmi report` see it: where it
// came from (the daemon's `session` reply or its SQLite file) does not matter here.
#pragma once

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace boomdamp::hmi {

// kHold: damping paused by a transient (valve held); it resumes by itself. kDegraded: damping on
// with one force source lost (the strain gauges or the pressures).
enum class DampingState : std::uint8_t { kUnknown, kStandby, kDamping, kFault, kHold, kDegraded };

// Damping acts on the boom: DAMPING or DEGRADED.
constexpr bool DampingActs(DampingState s) {
  return s == DampingState::kDamping || s == DampingState::kDegraded;
}

struct SessionSummary {
  std::int64_t id = 0;
  std::string started;  // local time, "2024-06-01 10:23"
  double duration_s = 0;
  std::string note;  // the daemon's end reason ("clean", "aborted", "running"); may be empty
};

// "YYYY-MM-DD HH:MM" in local time.
std::string FormatUnixTime(double unix_s);

struct SessionSample {
  double t_s;  // from the session's start
  double force_N;
  double position_m;
  double v_set_m_s;
  double valve_command;  // u, -1..1
  DampingState state;
};

// One damping episode's KPIs as the daemon stored them (kpis table).
struct SessionKpi {
  double start_t_s;
  double end_t_s;
  double amplitude_start_N;
  double amplitude_max_N;
  double amplitude_end_N;
  double decay_time_s;   // NaN: no estimate
  double damping_ratio;  // NaN: no estimate
};

struct SessionEvent {
  double t_s;
  std::string kind;
  std::string detail;
};

// A maximal run of samples with damping on (DAMPING or DEGRADED) or off (anything else).
struct Episode {
  double t0_s;
  double t1_s;
  bool damping_on;
  std::size_t first;  // sample indices, inclusive
  std::size_t last;
  double Duration_s() const { return t1_s - t0_s; }
};

// What the recorded force says about one episode, computed the way README's table is: the
// static force is the episode's final level, the settle time counts from the largest swing until
// |F - F_static| stays within 5 % of that swing (or the gauges' noise band, if wider).
struct EpisodeKpis {
  double static_force_N = std::numeric_limits<double>::quiet_NaN();
  double amplitude_N = std::numeric_limits<double>::quiet_NaN();  // largest |F - F_static|
  double settle_time_s = std::numeric_limits<double>::quiet_NaN();
  double damping_ratio = std::numeric_limits<double>::quiet_NaN();  // log decrement of peaks
};

struct SessionData {
  SessionSummary summary;
  std::vector<SessionSample> samples;  // ascending t
  std::vector<SessionKpi> kpis;
  std::vector<SessionEvent> events;
};

std::vector<Episode> FindEpisodes(const std::vector<SessionSample>& samples);
EpisodeKpis AnalyseEpisode(const std::vector<SessionSample>& samples, const Episode& episode,
                           double noise_band_N = 900.0);
// The longest episode with damping on / off; nullptr if there is none.
const Episode* LongestEpisode(const std::vector<Episode>& episodes, bool damping_on);

// The report's comparison: the longest episode off beside the longest on, and their ratios (NaN
// unless both exist and the on figures are positive). `off` and `on` point into `episodes`.
struct EpisodeComparison {
  const Episode* off = nullptr;
  const Episode* on = nullptr;
  EpisodeKpis off_kpis;
  EpisodeKpis on_kpis;
  double amplitude_off_on = std::numeric_limits<double>::quiet_NaN();
  double settle_off_on = std::numeric_limits<double>::quiet_NaN();
};
EpisodeComparison CompareLongestEpisodes(const std::vector<SessionSample>& samples,
                                         const std::vector<Episode>& episodes);

}  // namespace boomdamp::hmi
