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
  double damping_ratio = 0;      // from the logarithmic decrement of the free-decay peaks
  double decay_frequency_hz = 0; // from the spacing of those peaks
  int peaks_used = 0;
};

// `t_s` and `force_N` are samples at a fixed rate. `noise_floor_N` keeps noise ripples from being
// taken as peaks.
DecayMetrics decay_metrics(const std::vector<double>& t_s, const std::vector<double>& force_N,
                           double excitation_start_s, double excitation_end_s,
                           double noise_floor_N = 0);

}  // namespace boomdamp::sim
