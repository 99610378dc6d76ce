// Live damping KPIs from the rod force, computed off the RT thread from the telemetry stream:
// the current oscillation amplitude about the mean, the damping ratio from the logarithmic
// decrement of successive peaks, and the time the oscillation needs to decay to 5 %.
//
// Pure: fed (t_s, force_N) samples, no clock, no I/O. The force is low-passed (the strain gauges'
// noise) and its slow mean tracked (a two-section average over mean_tau_s each, which follows the
// static force as the boom is moved but not the oscillation); extrema are found with a hysteresis:
// a reversal smaller than hysteresis_N is noise, not a peak. Each extremum's amplitude is its
// distance from the mean, a_i = |E_i - m|. For a free decay F = m + A e^(-sigma t) cos(omega t):
//   sigma = ln(a_j / a_k) / (t_k - t_j)      over a run of extrema,
//   delta = sigma * T  (T = twice the mean time between extrema),  zeta = delta / sqrt(4 pi^2 +
//   delta^2), decay time to 5 % = ln(20) / sigma,      amplitude = a_last.
// The run used is the one of decreasing amplitudes (each at least min_decrease below the one
// before) that ends with the newest extremum, up to `swings` + 1 extrema: a ringdown after a shake
// is measured from its own peaks, not mixed with the forced part. The run's oldest peak (the last
// forced one) is left out once the run has two ratios; with damping on the boom often comes to rest
// within one or two half-periods, and then that one ratio must do. Without
// such a run (a steady or growing oscillation) the last `swings` + 1 extrema are used and the
// estimate is marked not decaying (damping ratio ~0 or negative).
// Once no extremum has come for stale_half_periods half-periods the oscillation is below the
// hysteresis: the amplitude is then half the force's range over the last such window, and the last
// decrement estimate is kept (it describes the decay that just happened).
//
// An estimate is valid - shown, and counted in the episode's medians - only if it is a free decay
// of one mode: a run of decreasing swings (not a push going on), the first at least
// min_amplitude_N (not the gauges' noise on a calm boom), its half periods even (within
// +-35 % of their mean) and its period one a boom has (min_period_s .. max_period_s), its decay
// time under max_decay_time_s. Otherwise `reason` says why, and the raw figures stay for tests and
// logs. When damping starts or stops acting the peaks before belong to the other state: the run
// starts afresh and nothing is valid until the new state has its own decay.
#pragma once

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <optional>

#include "boomdamp/store/records.hpp"

namespace boomdamp::hub {

struct KpiConfig {
  double filter_hz = 8;           // first-order low-pass before peak detection
  double hysteresis_N = 1000;     // ~7 sigma of the filtered strain-gauge noise (300 N raw)
  double mean_tau_s = 5;          // the mean follows the static force over this time
  std::size_t swings = 4;         // the decrement is taken over at most this many half-periods
  double min_decrease = 0.05;     // a peak this much smaller than the one before is "decaying"
  double stale_half_periods = 3;  // no extremum for this long: the oscillation has died down
  double max_window_s = 5;        // bound of that window (and before any period is known)
  double min_amplitude_N = 3000;  // a smaller swing is a calm boom: 3x the hysteresis
  double min_period_s = 0.2;      // the modes a boom has: 0.1 .. 5 Hz
  double max_period_s = 10;
  double max_decay_time_s = 600;  // slower is no measurable decay
};

// Why an estimate is not shown. kValid: it is.
enum class KpiReason : std::uint8_t { kValid, kWaiting, kCalm, kNotDecaying, kIrregular };
// "valid", "waiting", "calm", "not_decaying", "irregular": the IPC's kpi.reason.
const char* kpi_reason_name(KpiReason r);

struct Kpi {
  double amplitude_N = 0;
  double decay_time_s = NAN;   // NaN: no estimate, or not decaying (sigma <= 0)
  double damping_ratio = NAN;  // NaN: no estimate; < 0: growing
  double sigma_1_per_s = NAN;  // decay rate of the last estimate
  bool new_estimate = false;   // this sample completed a new decrement estimate
  bool decaying = false;       // the last estimate came from a run of decreasing swings
  std::uint64_t estimates = 0;
  bool valid = false;  // decay_time_s and damping_ratio describe a free decay (see above)
  KpiReason reason = KpiReason::kWaiting;
};

class KpiEstimator {
 public:
  explicit KpiEstimator(const KpiConfig& config = {}) : cfg_(config) {}
  void reset();
  // damping_acts: the supervisor in DAMPING or DEGRADED for this sample.
  const Kpi& update(double t_s, double force_N, bool damping_acts = false);
  const Kpi& kpi() const { return kpi_; }

 private:
  struct Extremum {
    double t_s, amplitude_N;  // distance from the mean when it was found
  };
  void on_extremum(double t_s, double force_N);
  double half_period_s() const;

  KpiConfig cfg_;
  Kpi kpi_;
  bool started_ = false;
  bool damping_acts_ = false;
  double last_t_ = 0, y_ = 0, mean1_ = 0, mean_ = 0;
  std::uint64_t samples_ = 0;
  int dir_ = 0;  // +1 looking for a maximum, -1 for a minimum, 0 not yet known
  double run_ext_ = 0, run_t_ = 0, run_max_ = 0, run_max_t_ = 0, run_min_ = 0, run_min_t_ = 0;
  std::array<Extremum, 8> ext_{};  // the last extrema, newest at (n_ - 1) % size
  std::size_t n_ = 0;
  // Window of the "died down" amplitude.
  double win_start_ = 0, win_max_ = 0, win_min_ = 0;
};

// One damping episode from entering DAMPING to leaving it, summarised for the store: amplitude at
// the start, the largest and the last; decay time and damping ratio as the medians of the
// valid estimates (free decays) made during the episode, robust against one odd swing. A forced
// oscillation during the episode (someone shaking the hose) says nothing about the damping and is
// left out.
class EpisodeTracker {
 public:
  // Per telemetry sample. Returns the finished episode when DAMPING was left.
  std::optional<store::KpiRow> update(std::uint64_t t_ns, bool damping, const Kpi& kpi);
  // The daemon stops: the running episode, if any, ends here.
  std::optional<store::KpiRow> finish(std::uint64_t t_ns);

 private:
  static constexpr std::size_t kMaxEstimates = 64;
  store::KpiRow close(std::uint64_t t_ns);
  bool active_ = false;
  store::KpiRow row_;
  std::array<double, kMaxEstimates> decay_{}, zeta_{};
  std::size_t count_ = 0;
  double last_amplitude_ = NAN;
};

}  // namespace boomdamp::hub
