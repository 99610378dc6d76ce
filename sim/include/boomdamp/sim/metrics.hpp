// Figures of a recorded force signal after an excitation, as the paper reads its Figs. 8, 14, 15.
#pragma once

#include <vector>

namespace boomdamp::sim {

struct DecayMetrics {
  double static_force_N = 0;  // mean force before the excitation
  // What the force settles back to: static_force_N, or with a load that stays on the mean over
  // the run's last second (the new static force). The deviations below are taken from it.
  double settled_force_N = 0;
  double force_amplitude_N = 0;   // largest |F - F_static| from the excitation's start on
  double amplitude_at_end_N = 0;  // envelope of |F - F_settled| over the last second of excitation
  // One band for damping off and on (issue 14): after the excitation ends until |F - F_settled|
  // stays < 5 % of amplitude_at_end_N; the remaining run time if it never does.
  double settle_time_s = 0;
  bool settled = false;
  double settle_band_N = 0;  // that band: 5 % of amplitude_at_end_N
  double noise_floor_N = 0;  // the force sensor's 3 sigma: what the machine itself can resolve
  // The old view: the band widened to the noise floor where that is wider, max(5 %, noise floor).
  double settle_time_noise_floor_s = 0;
  bool settled_noise_floor = false;
  double damping_ratio = 0;       // from the logarithmic decrement of the free-decay peaks
  double decay_frequency_hz = 0;  // from the spacing of those peaks
  int peaks_used = 0;
  // Decay rate sigma (1/s) of the RMS envelope of F - F_static after the excitation, until the
  // envelope reaches half the settle band: the measured counterpart of the linear analysis'
  // slowest_decay_rate_1_s (settle to 5 % ~ 3 / sigma).
  double decay_rate_1_s = 0;
  // Modal identification of the free decay (AR model of the decimated signal): the lowest mode's
  // frequency and damping ratio. Works where the log decrement cannot: a heavily damped mode
  // gives fewer than two peaks.
  double identified_frequency_hz = 0;
  double identified_damping_ratio = 0;
  bool identified = false;
};

struct IdentifiedMode {
  double frequency_hz, damping_ratio;
};
// Fits an AR(order) model to x (sampled every dt_s) by least squares and returns its oscillatory
// poles as continuous-time modes, ascending in frequency.
std::vector<IdentifiedMode> identify_modes(const std::vector<double>& x, double dt_s, int order);

// `t_s` and `force_N` are samples at a fixed rate. `noise_sigma_N` (the force sensor's noise,
// 1 sigma) sets noise_floor_N, and keeps noise ripples from being taken as peaks or decay.
// `load_stays`: a load remains after the excitation (a tip load step), so the force settles to
// the run's final mean instead of the static force before.
DecayMetrics decay_metrics(const std::vector<double>& t_s, const std::vector<double>& force_N,
                           double excitation_start_s, double excitation_end_s,
                           double noise_sigma_N = 0, bool load_stays = false);

// A signal's motion about its static value before the excitation.
struct TipMetrics {
  double rms_m = 0;  // RMS of z - z_static over the evaluation window
  // The same split in two: the mean of z - z_static over the window (where the tip sits: a sag, or
  // a boom walked up by the valve loop), and the RMS of z about that mean (how it bounces).
  // rms_m^2 = mean_offset_m^2 + vibration_rms_m^2.
  double mean_offset_m = 0;
  double vibration_rms_m = 0;
  double peak_m = 0;          // largest |z - z_static| over the evaluation window
  double static_drift_m = 0;  // z at the end minus z_static
  double limit_cycle_m = 0;   // (max z - min z) / 2 over the last limit_cycle_window_s of the run
  // Mean z - z_static over the second around reference_s + 10 s: where a slow load (the hose
  // filling) has left the tip 10 s after it came (issue 16's position hold). NaN if the run ends
  // before that.
  double offset_10s_m = 0;
};
// z_static is the last sample before `reference_s` (the first sample if none is earlier).
TipMetrics tip_metrics(const std::vector<double>& t_s, const std::vector<double>& z_m,
                       double reference_s, double window_start_s, double window_end_s,
                       double limit_cycle_window_s = 10);

// RMS of x - reference over the samples with window_start_s <= t <= window_end_s (0 if none).
double rms_about(const std::vector<double>& t_s, const std::vector<double>& x, double reference,
                 double window_start_s, double window_end_s);

// Where the valve command sat while damping was on, as fractions of those samples (0 if none).
struct ValveMetrics {
  double saturated_fraction = 0;     // |u| >= saturation_limit
  double in_dead_band_fraction = 0;  // |u - offset| < dead_band: the valve passes no flow
};
ValveMetrics valve_metrics(const std::vector<double>& command, const std::vector<bool>& active,
                           double saturation_limit, double offset, double dead_band);

}  // namespace boomdamp::sim
