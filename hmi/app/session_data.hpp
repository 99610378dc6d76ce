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

// The analysis settings of a recorded force: what a data sheet gives (the gauges' noise) and the
// smallest swing worth measuring. Defaults: the reference strain gauges (300 N, 1 sigma).
struct DecayAnalysis {
  double noise_band_N = 900;  // 3 sigma of the force reading: the band never goes inside it
  double min_swing_N = 3000;  // a smaller swing is a calm boom, not a decay to measure
  double smooth_s = 0.1;      // centred moving mean before extrema and settling: the gauges' noise
  double amplitude_smooth_s = 0.03;  // the same for the amplitude: a faster mode's ripple counts
};

// What the recorded force says about one episode: its free decay, the largest swing in it after
// a push, measured from the swing's peak until it stays within the settle band. Computed only on
// a free decay, and with the reason in words where there is none ("calm", "never decays", "ends
// before it decays"). The settle band is one rule for damping off and on: 5 % of the decay's
// largest swing, or the gauges' noise band where that is wider.
struct EpisodeKpis {
  bool valid = false;
  std::string reason;  // why not valid, in plain words; empty when valid
  double decay_t0_s = std::numeric_limits<double>::quiet_NaN();      // the swing's last peak
  double decay_t1_s = std::numeric_limits<double>::quiet_NaN();      // the next push or the end
  double static_force_N = std::numeric_limits<double>::quiet_NaN();  // what it settles to
  // The largest |F - F_static| from the push's start to the decay's end (what the paper's
  // "amplitude" is): compare two only for the same push.
  double amplitude_N = std::numeric_limits<double>::quiet_NaN();
  double swing_N = std::numeric_limits<double>::quiet_NaN();  // the decay's largest half swing
  double band_N = std::numeric_limits<double>::quiet_NaN();   // the settle band used
  bool band_is_noise = false;  // the band is the gauges' noise, not 5 % of the swing
  // Until |F - F_static| stays within the band, from decay_t0_s; NaN unless it did within the
  // episode (then settle_estimate_s gives the time the decay rate predicts).
  double settle_time_s = std::numeric_limits<double>::quiet_NaN();
  bool settled = false;
  double settle_estimate_s = std::numeric_limits<double>::quiet_NaN();  // ln(swing/band)/sigma
  double sigma_1_per_s = std::numeric_limits<double>::quiet_NaN();      // decay rate of the swings
  double damping_ratio = std::numeric_limits<double>::quiet_NaN();      // sigma / sqrt(sigma^2+w^2)
  double frequency_hz = std::numeric_limits<double>::quiet_NaN();
  int swings = 0;  // half swings the decay rate was fitted to
  // The swing was there when the episode began (damping switched while the boom rang): the
  // decay of the swing the episode before left, with no push of its own.
  bool from_episode_start = false;
  // Measured settle time, or the estimate where the episode ended first (then `settled` false).
  double SettleOrEstimate_s() const { return settled ? settle_time_s : settle_estimate_s; }
};

std::vector<Episode> FindEpisodes(const std::vector<SessionSample>& samples);
EpisodeKpis AnalyseEpisode(const std::vector<SessionSample>& samples, const Episode& episode,
                           const DecayAnalysis& analysis = {});

// The report's comparison, like with like: the largest free decay with damping off beside the
// largest with damping on, each from the episodes of its kind, and their ratios (NaN unless both
// are valid; the amplitudes' also when one swing runs through both, damping switched while it
// rang). `off` and `on` point into `episodes` (the episode the decay is in, or the longest
// of its kind when none has a valid decay); `why` says on the page what is compared and why.
struct EpisodeComparison {
  const Episode* off = nullptr;
  const Episode* on = nullptr;
  EpisodeKpis off_kpis;
  EpisodeKpis on_kpis;
  double amplitude_off_on = std::numeric_limits<double>::quiet_NaN();
  double settle_off_on = std::numeric_limits<double>::quiet_NaN();
  bool settle_estimated = false;  // one of the two settle figures is the decay rate's estimate
  std::string why;
};
EpisodeComparison CompareEpisodes(const std::vector<SessionSample>& samples,
                                  const std::vector<Episode>& episodes,
                                  const DecayAnalysis& analysis = {});

// A session's episodes and their comparison, computed once when the session arrives (not per
// frame). Held behind a pointer: the comparison points into `episodes`.
struct SessionAnalysis {
  std::vector<Episode> episodes;
  EpisodeComparison comparison;
};

struct SessionData {
  SessionSummary summary;
  std::vector<SessionSample> samples;  // ascending t
  std::vector<SessionKpi> kpis;
  std::vector<SessionEvent> events;
};

}  // namespace boomdamp::hmi
