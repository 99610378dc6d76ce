// Figures of a recorded force signal after an excitation, as the paper reads its Figs. 8, 14, 15.
#pragma once

#include <vector>

namespace boomdamp::sim {

struct DecayMetrics {
  double static_force_N = 0;     // mean force before the excitation
  double force_amplitude_N = 0;  // largest |F - F_static| from the excitation's start on
  double amplitude_at_end_N = 0; // envelope of |F - F_static| over the last second of excitation
  double settle_time_s = 0;      // after the excitation ends until |F - F_static| stays < 5 % of
                                 // amplitude_at_end_N; the remaining run time if it never does
  bool settled = false;
  double settle_band_N = 0;      // the band used: max(5 % of amplitude_at_end_N, noise floor)
  double damping_ratio = 0;      // from the logarithmic decrement of the free-decay peaks
  double decay_frequency_hz = 0; // from the spacing of those peaks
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

// `t_s` and `force_N` are samples at a fixed rate. `noise_floor_N` (the force sensor's noise) is
// the smallest settle band, and keeps noise ripples from being taken as peaks.
DecayMetrics decay_metrics(const std::vector<double>& t_s, const std::vector<double>& force_N,
                           double excitation_start_s, double excitation_end_s,
                           double noise_floor_N = 0);

}  // namespace boomdamp::sim
