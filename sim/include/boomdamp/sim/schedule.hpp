// Pose-scheduled c and d made on a model (issue 18 §2): `boomdamp-sim tune --schedule`. At every
// pose of an envelope grid, with the line empty and full, the realised loop's best (c, d) inside
// the config's [limits] (the box the stability analysis over the uncertainty set allows; the CLI
// floors d at the config's fixed d, see `tune --below-fixed-d`), and the
// pose as the daemon will see it (the arms' inclinations at the static equilibrium). The output
// is the daemon config's [schedule] table; the daemon interpolates between the points
// (control::schedule_gains).
#pragma once

#include <array>
#include <string>
#include <vector>

#include "boomdamp/sim/envelope.hpp"
#include "boomdamp/sim/linear.hpp"
#include "boomdamp/sim/plant_config.hpp"

namespace boomdamp::sim {

struct SchedulePointResult {
  std::string pose;
  bool filled = false;
  std::array<double, 4> inclination_deg{};  // what BOOM_POSE reads at this pose, held
  double first_mode_hz = 0;                 // C blocked
  double c_N_per_m = 0, d_Ns_per_m = 0;     // the realised optimum inside the limits
  double settle_estimate_s = 0;             // 3 / slowest decay rate, realised loop
  double fixed_settle_estimate_s = 0;       // the same with the config's fixed c, d
  bool fixed_stable = true;                 // the fixed c, d's realised loop is stable here
  // commission --schedule: the procedure's outcome here ("done", or why it gave no suggestion:
  // such a point is left out of the table) and the modes it identified.
  std::string outcome = "done";
  std::vector<double> modes_hz;
};

struct ScheduleTuneOptions {
  RealisationModel loop;  // the daemon's loop (rate, filters, gains)
  double c_min_N_per_m = 3e5, c_max_N_per_m = 6e6;
  double d_min_Ns_per_m = 9e5, d_max_Ns_per_m = 4e6;
  double fixed_c_N_per_m = 9.3e5, fixed_d_Ns_per_m = 1.2e6;  // for the comparison
  int jobs = 1;                                              // threads
};

// One point per pose x fill of the grid, in the grid's order.
std::vector<SchedulePointResult> tune_schedule(const PlantConfig& plant, const EnvelopeGrid& grid,
                                               const ScheduleTuneOptions& opt);

// The same table made as a technician without a plant file makes it (issue 17, 18 §2): at every
// pose and fill of the grid, the commissioning procedure in lockstep (the valve test, the boom
// test, the daemon's suggestion, what `boomdampctl commission point` prints there). c, d are the
// suggestion's; settle_estimate_s its predicted settle; the pose what the inclinometers read with
// the boom held there. The plant is used only as the machine: nothing of it reaches the numbers
// but through the daemon's tests.
struct CommissionScheduleOptions {
  std::string config_path;  // the daemon config ("" = the default)
  int jobs = 1;
};
std::vector<SchedulePointResult> commission_schedule(const PlantConfig& plant,
                                                     const EnvelopeGrid& grid,
                                                     const CommissionScheduleOptions& opt);

// The daemon config's [schedule] table for `points` (enabled = 1), with a comment saying how it
// was made (`how`: the command line; `method`: which of the two above made the points). Points
// whose outcome is not "done" are listed as comments.
enum class ScheduleMethod { kModel, kCommissioned };
std::string schedule_toml(const std::vector<SchedulePointResult>& points, const std::string& how,
                          ScheduleMethod method);

}  // namespace boomdamp::sim
