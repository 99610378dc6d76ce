// Commissioning in lockstep (issue 17): the daemon's very procedure - the test signals in
// DaemonLoop::cycle under its supervisor, the analysis of daemon/commission - against the
// simulated plant on the in-process bus, as `boomdamp-sim commission` runs it. The simulator
// knows the truth (the plant file's valve, its modes) and reports it beside what was measured;
// the procedure sees only the bus and the daemon's config.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "boomdamp/commission/analysis.hpp"
#include "boomdamp/commission/record.hpp"
#include "boomdamp/sim/plant_config.hpp"

namespace boomdamp::sim {

struct CommissionOptions {
  std::string config_path;  // daemon config ("" = the default)
  bool valve = true;        // run the valve characterisation
  bool boom = true;         // run the boom identification (and the suggestion)
  // The boom test's pulses from the measured valve (true) or from the config's curve.
  bool pulse_from_measured_valve = true;
  // For tests of the stops: faults of the machine's node (`serve --fault` syntax, times from the
  // start of the run), and the technician letting go of the hold-to-run control at this time.
  std::vector<std::string> faults;
  std::optional<double> release_at_s;
  double extra_delay_ms = 0;  // sensor-to-valve delay beyond the live loop's (as `run`)
  // Every cycle of the tests (the daemon's record, with the truth beside it), empty = none.
  std::string csv_path;
};

struct TestRun {
  // The test as the daemon keeps it in its session store (commission/record.hpp), for
  // `boomdamp-sim commission --db`: the same figures, drawing and raw record.
  std::optional<commission::KeptTest> kept;
  std::string state;              // done | aborted (commission::state_name)
  std::string abort_reason;       // commission::abort_name
  double start_s = 0, end_s = 0;  // run time
  // An abort: when the valve took its first held command after the cause (the run's time, to
  // the period: the valve's own view of the command the daemon's cycle sent), and how long after
  // the cause that was (the watchdog raising a condition, the control released). < 0: no abort.
  double hold_s = -1;
  double hold_after_cause_s = -1;
};

struct CommissionResult {
  commission::ValveFit valve;
  std::vector<commission::StepResult> valve_steps;  // the valve test's measured steps
  commission::BoomFit boom;
  commission::Suggestion suggestion;
  TestRun valve_run, boom_run;
  bool valve_ran = false, boom_ran = false;
  // Truth while a test signal ran: the piston's largest distance from where it started; the tip's
  // largest distance from where it started (tip_travel) and from where the piston's position
  // puts it statically (tip_excursion: the boom's swing, the straight line through the run's
  // (piston, tip) pairs taken out).
  double piston_travel_max_m = 0, piston_speed_max_m_s = 0;
  double tip_travel_max_m = 0, tip_excursion_max_m = 0;
  double duration_s = 0;  // machine time of the procedure, waits for the boom included
  std::vector<std::string> faults;
  // The plant's own valve (the simulator's truth), for the comparison.
  double valve_dead_band_true = 0, valve_offset_true = 0, valve_hysteresis_true = 0;
  double valve_gain_positive_true = 0, valve_gain_negative_true = 0;
};

CommissionResult run_commission(const PlantConfig& plant, const CommissionOptions& opt);

}  // namespace boomdamp::sim
