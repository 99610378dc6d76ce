// Lockstep runs: the plant, its sensors and the daemon's very cycle, stepped together at the
// daemon's loop rate on simulated time. Deterministic: same inputs, same output.
//
// A run on the boom (damping off or on) goes through what the truck runs: the plant as its CAN
// node (sim/serve/plant_node) and DaemonLoop::cycle (decode and check every frame, the watchdog,
// the law, the output check, the supervisor) on an in-process bus, the valve acting on the command
// as the live loop delivers it (locked to the sensor frames: 0.6 ms after the sample; free-running:
// one period, its worst case) plus --extra-delay-ms. A
// fault the watchdog raises holds the valve, as on the truck, and is named in `faults`. Bench
// runs (the valve on a test rig) and the ideal element run the law, or nothing, directly.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "boomdamp/sim/metrics.hpp"
#include "boomdamp/sim/plant_config.hpp"
#include "boomdamp/sim/scenario.hpp"

namespace boomdamp::sim {

struct RunOptions {
  bool damping = false;  // engaged from the start (scenario events may switch it)
  // Instead of the daemon's loop, the ideal passive element of eq. 7 (perfect velocity tracking)
  // with the same c, d: the limit the real loop is measured against, in the same metric.
  bool ideal = false;
  std::optional<double> c_N_per_m;   // override of the config's c
  std::optional<double> d_Ns_per_m;  // override of the config's d
  std::string config_path;           // daemon config (controller parameters)
  std::string csv_path;              // time series, empty = none
  double settle_before_s = 0;        // untouched rest before t = 0 (not recorded)
  // More sensor-to-valve delay than the live loop's (lockstep_delay_ns in truck_loop.hpp: locked
  // to the frames, the lag plus 0.3 ms; free-running, one period). The valve acts on arrival.
  double extra_delay_ms = 0;
  // Faults of the machine's CAN node, in `boomdamp-sim serve --fault` syntax (drop:cyl_state@5).
  std::vector<std::string> faults;
  // Over the config's [valve] valve_hysteresis: what `commission apply` sets, the play the valve
  // test measured.
  std::optional<double> valve_hysteresis;
};

struct RunResult {
  DecayMetrics decay;
  // The tip's vertical motion (truth) from its position just before the first excitation, over
  // the scenario's evaluation window; the limit cycle over the run's last 10 s.
  TipMetrics tip;
  double force_rms_N = 0;  // RMS of F - F_static over the evaluation window
  // Fractions of the damping-on samples: the command the valve received at its +-1 limit, and
  // inside the plant's own dead band around its own null shift (the truth, not the config's).
  ValveMetrics valve;
  double shake_frequency_hz = 0;
  double stroke_frequency_hz = 0;  // the first pumping excitation's strokes per second
  double realtime_factor = 0;
  double simulated_s = 0;
  double max_piston_speed_m_s = 0;
  double max_valve_command = 0;
  double tip_jump_m = 0;                  // largest tip displacement caused by engaging/disengaging
  double velocity_rms_error_m_s = 0;      // piston velocity vs v_set while damping
  double velocity_setpoint_peak_m_s = 0;  // peak |v_set| while damping
  double energy_increase_J = 0;           // largest rise of the storage after the excitation ends
  double energy_dissipated_J = 0;    // storage at the excitation's end minus its lowest value after
  double switch_step_v_set_m_s = 0;  // largest |change of v_set| across a damping on/off instant
  double switch_step_u = 0;          // largest |change of u| across a damping on/off instant
  double spring_base_travel_m = 0;   // y0 at the end minus y0 when damping engaged (jogging)
  double spring_force_change_N = 0;  // c*(y0 - y) at the end minus at engagement
  double final_tip_z_m = 0;
  double final_piston_position_m = 0;
  // The piston's range over the run (truth), and whether it came within the daemon's
  // [watchdog] stroke_end_margin_m of either end of the stroke at any sample (the end zones a
  // pumping envelope must keep clear of, issue 18).
  double piston_min_m = 0, piston_max_m = 0;
  bool end_zone_reached = false;
  double loop_rate_hz = 0;
  int relinearisations = 0;
  double plant_step_s = 0;  // the plant's integration step at the end (Plant::step_s)
  std::string integrator;   // "rk4" | "multirate": what stepped the plant (Plant::integrator)
  int damping_episodes = 0;
  int nonfinite_events = 0;
  double damping_time_s = 0;        // time the law drove the valve (the supervisor in DAMPING)
  bool daemon_cycle = false;        // the run went through DaemonLoop::cycle and the CAN node
  double valve_delay_ms = 0;        // sample -> valve acting on it (0: at once, the law alone)
  std::vector<std::string> faults;  // named faults the daemon's watchdog raised, first first
  // The valve adaptation (issue 16 SS3): what the controller learned by the end of the run, and
  // what it should have learned - the plant's dead-band edges against the config curve's (the
  // simulator knows both; the controller only the second).
  double valve_null_shift_learned = 0, valve_dead_band_shift_learned = 0;
  double valve_null_shift_true = 0, valve_dead_band_shift_true = 0;
};

RunResult run_lockstep(const PlantConfig& plant, const Scenario& scenario, const RunOptions& opt);

}  // namespace boomdamp::sim
