// Commissioning analysis (issue 17): what the test signals' records say about this valve and this
// boom, and the spring-damper they suggest. Off the RT thread (allocates, Eigen); pure: records
// and the controller's nominal parameters in, results out.
//
// Valve: per side and sweep direction, a straight line through (command, opening) of the steps
// the piston moved at, the opening computed from the measured speed and pressures exactly as
// the controller's eqs. 14-17 would (the config's flow coefficient): where it crosses zero is
// that edge as approached from that side. Rising and falling edges differ by the valve's
// hysteresis; their means are the edges, whose middle is the hydraulic null and whose half
// distance the dead band.
//
// Boom: the force ringdowns with the valve held, by the eigensystem realisation algorithm (a
// subspace fit of the Hankel matrix of the force, Kung/Juang) -> the modes as the C-joint sees
// them, blocked by its oil (what `boomdamp-sim modes` computes). Then, with those poles fixed, the
// force's answer to the oil the valve let in (y_flow = y + F / k_oil, k_oil the oil columns'
// stiffness from the ringdowns: the piston against the force with the valve held) by linear
// least squares over the whole record, pulses and ringdowns:
//   H(s) = F / y_flow = h_inf + sum_j (alpha_j + beta_j s) / (s^2 + 2 zeta_j w_j s + w_j^2).
// The boom's dynamic stiffness at the rod is then Z = H / (1 - H / k_oil), and seed eq. 9 - how
// a spring-damper at C moves the modes - is the roots of Z(s) + c + d s = 0. The suggestion is
// the (c, d) inside the technician's limits that maximise their slowest decay rate, as
// `boomdamp-sim tune` does on a plant file.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "boomdamp/commission/test_signal.hpp"
#include "boomdamp/control/params.hpp"

namespace boomdamp::commission {

struct EdgeLine {
  double edge = 0;   // command at zero opening (the line's crossing)
  double slope = 0;  // opening per command
  int points = 0;
  bool ok = false;
};

// One valve-test step as the fit saw it: the opening eqs. 14-17 compute from its speed and
// pressures (the config's flow coefficient), and whether it was on its sweep's edge line.
struct ValvePoint {
  double command = 0, opening = 0, velocity_m_s = 0;
  std::uint8_t sweep = 0;
  bool used = false;
};

struct ValveFit {
  bool ok = false;
  std::string reason;  // why not (empty when ok)
  // In the plant file's terms: opening = gain * (command - offset -+ dead_band) / (1 - dead_band).
  double dead_band = 0, offset = 0;
  double gain_positive = 0, gain_negative = 0;  // per the config's flow coefficient
  double hysteresis = 0;                        // rising minus falling edge, mean of both sides
  double edge_positive = 0, edge_negative = 0;  // the edges without hysteresis
  // Per sweep: 0 + rising, 1 - rising, 2 - falling, 3 + falling.
  EdgeLine lines[4];
  // The config's curve with its edges where they were measured: the proposed [valve_curve].
  control::ValveCurve curve{};
  // Every step (for the report's picture of the measured curve), also when the fit failed.
  std::vector<ValvePoint> points;
};

ValveFit fit_valve(std::span<const StepResult> steps, const control::ControllerParams& p);
// What `commission apply` sets as [valve] valve_hysteresis: the measured play inside the
// parameter's range (a valve without play can measure a little below 0).
double proposed_valve_hysteresis(const ValveFit& fit) noexcept;

// The plan a test runs with, the daemon's and the lockstep's alike: the bounds; the
// edges the piston is brought back with and the boom test's pulses (6 mm/s at the pressures of
// now) from the measured valve when there is one, else from the config's curve; the oil's
// compression from [cylinder] at the piston's position of now.
TestPlan make_plan(TestKind kind, const control::ControllerParams& p,
                   const control::Measurements& now, const ValveFit* measured);

struct BoomFit {
  bool ok = false;
  std::string reason;
  double sample_time_s = 0;  // of the decimated record the fits use
  std::vector<double> frequencies_hz, damping_ratios, amplitudes_N;  // ascending frequency
  double fit_quality = 0;  // R^2 of the ringdown model on the ringdowns' force (0..1)
  double force_swing_N = 0, noise_N = 0;  // the ringdowns' largest swing; the rest's noise
  double oil_stiffness_N_per_m = 0;       // -dF/dy over the ringdowns (valve held)
  // The model of the force's answer to the valve's oil, H(s) above (per mode, the modes'
  // order), and how well it explains the whole record's force (R^2).
  std::vector<double> residue_alpha, residue_beta;
  double direct_stiffness_N_per_m = 0;  // h_inf: ~ k_oil when the model is right
  double model_fit_quality = 0;
  // For drawing: the ringdown part of the record, measured and modelled (decimated).
  std::vector<double> t_s, force_N, force_model_N;
};

BoomFit identify_boom(std::span<const RecordSample> record);

struct Suggestion {
  bool ok = false;
  std::string reason;
  double c_N_per_m = 0, d_Ns_per_m = 0;
  double decay_rate_1_s = 0;      // slowest decay of the identified model with (c, d)
  double predicted_settle_s = 0;  // 3 / decay rate: to 5 %
  // The same model with the config's (c, d) of now, for the technician's comparison.
  double current_decay_rate_1_s = 0;
  // How much room the suggestion leaves to the technician's limits: the smallest ratio of
  // d to d_min and c to c_min (1 = on a limit), and whether the optimum lies on a limit.
  bool on_limit = false;
};

// The slowest decay rate (1/s, < 0 unstable) of the identified model with the ideal element
// (c, d): the slowest root below 15 Hz of Z(s) + c + d s.
double closed_loop_decay_rate(const BoomFit& fit, double c_N_per_m, double d_Ns_per_m);
Suggestion suggest_spring_damper(const BoomFit& fit, const control::ControllerParams& p);

}  // namespace boomdamp::commission
