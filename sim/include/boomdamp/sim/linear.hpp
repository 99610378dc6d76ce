// Linear analysis of the plant about its static pose (seed eqs. 5-9): the Jacobian of the very
// equations the simulator integrates, taken numerically, and its eigenvalues.
#pragma once

#include <complex>
#include <vector>

#include "boomdamp/sim/plant_config.hpp"

namespace boomdamp::sim {

struct ModalResult {
  std::vector<double> frequencies_hz;   // undamped natural frequency |lambda|/2pi, ascending
  std::vector<double> damping_ratios;   // -Re(lambda)/|lambda| of the same modes
  std::vector<std::complex<double>> eigenvalues;  // all, including real ones
  double static_cylinder_force_N = 0;
  // Slowest decay rate over all eigenvalues below the analysis band (real ones included):
  // the figure that decides how fast the boom settles (settle to 5 % ~ 3 / sigma_min).
  double slowest_decay_rate_1_s = 0;
  double dominant_damping_ratio = 0;  // damping ratio of the eigenvalue that sets sigma_min
  double dominant_frequency_hz = 0;
};

// C blocked by its oil columns (valve closed); without a cylinder the plain structure.
ModalResult analyse_blocked(const PlantConfig& plant);
// C carrying the ideal spring-damper of eq. 7 with stiffness c and damping d (cylinder units).
ModalResult analyse_spring_damper(const PlantConfig& plant, double c_N_per_m, double d_Ns_per_m);

struct TuneResult {
  double c_N_per_m = 0;
  double d_Ns_per_m = 0;
  ModalResult modes;
  double settle_time_estimate_s = 0;  // 3 / sigma_min
};

// The (c, d) that maximise the slowest decay rate: the best a passive element at C can do.
TuneResult tune_spring_damper(const PlantConfig& plant);

}  // namespace boomdamp::sim
