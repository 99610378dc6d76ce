// Linear analysis of the plant about its static pose (seed eqs. 5-9): the Jacobian of the very
// equations the simulator integrates, taken numerically, and its eigenvalues.
#pragma once

#include <complex>
#include <vector>

#include "boomdamp/sim/plant_config.hpp"

namespace boomdamp::sim {

struct ModalResult {
  std::vector<double> frequencies_hz;  // undamped natural frequency |lambda|/2pi, ascending
  std::vector<double> damping_ratios;  // -Re(lambda)/|lambda| of the same modes
  std::vector<std::complex<double>> eigenvalues;  // all, including real ones
  double static_cylinder_force_N = 0;
  // Slowest decay rate over all eigenvalues below the analysis band (real ones included):
  // the figure that decides how fast the boom settles (settle to 5 % ~ 3 / sigma_min).
  double slowest_decay_rate_1_s = 0;
  double dominant_damping_ratio = 0;  // damping ratio of the eigenvalue that sets sigma_min
  double dominant_frequency_hz = 0;
  double max_real_part_1_s = -1e300;  // > 0: unstable
};

// C blocked by its oil columns (valve closed); without a cylinder the plain structure.
ModalResult analyse_blocked(const PlantConfig& plant);
// C carrying the ideal spring-damper of eq. 7 with stiffness c and damping d (cylinder units).
ModalResult analyse_spring_damper(const PlantConfig& plant, double c_N_per_m, double d_Ns_per_m);

// How the daemon realises the element: the valve's velocity response (spool second order), the
// oil column between valve flow and rod, the force filter and one cycle of delay.
struct RealisationModel {
  double loop_rate_hz = 500;
  double force_filter_hz = 20;
  double integral_gain_1_per_s = 15;
  double lead_time_s = 0.012;
  // The controller's position hold (preload following the filtered force); 0 = without.
  double position_hold_s = 0;
  // Its order (1: a low-pass of position_hold_s; 2: a type-2 tracking loop of natural frequency
  // 1/position_hold_s and this damping ratio).
  int position_hold_order = 1;
  double position_hold_damping_ratio = 0.7;
  double integral_leak_s = 0;  // the integrated error's leak; 0 = a pure integral
  // What the plant differs in from what the controller assumes (the uncertainty set's corners,
  // `boomdamp-sim limits`): the valve's flow per commanded flow (its gain against the config's
  // curve), and a delay beyond the loop's one period (bus, valve electronics), taken as a lag.
  double valve_gain = 1;
  double extra_delay_s = 0;
};

// The loop as built: eq. 10 computed from the filtered measured force, the piston driven by the
// valve through the oil column (stiffness at the pose), the velocity controller's integral. The
// ideal element is its limit for an infinitely fast valve and stiff oil.
ModalResult analyse_realised(const PlantConfig& plant, double c_N_per_m, double d_Ns_per_m,
                             const RealisationModel& loop);

struct TuneResult {
  double c_N_per_m = 0;
  double d_Ns_per_m = 0;
  ModalResult modes;
  double settle_time_estimate_s = 0;  // 3 / sigma_min
};

// The (c, d) that maximise the slowest decay rate: the best a passive element at C can do.
TuneResult tune_spring_damper(const PlantConfig& plant);
// The same for the realised loop: what this valve and this loop rate can reach.
TuneResult tune_realised(const PlantConfig& plant, const RealisationModel& loop);
// ... with (c, d) inside a box (the config's [limits]: what the daemon would allow).
TuneResult tune_realised(const PlantConfig& plant, const RealisationModel& loop, double c_min,
                         double c_max, double d_min, double d_max);

}  // namespace boomdamp::sim
