// A session's commissioning (issue 17) as the daemon's store keeps it (table commissioning,
// daemon/store), for the report page `boomdamp-hmi report --commissioning`: the session's last
// valve test and last boom test that were done (else the last aborted one, which says why) with
// what the analysis drew from them, and the suggestion's apply if there was one. Read-only, no
// daemon needed, no ImGui. The figures come from the rows' result_json
// (daemon/commission/include/boomdamp/commission/record.hpp).
#pragma once

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace boomdamp::hmi {

inline constexpr double kNoValue = std::numeric_limits<double>::quiet_NaN();

// One test's row: when, by whom, how it ended, what the test signal did.
struct CommissioningTest {
  bool present = false;
  double t_s = kNoValue;  // session time of its end
  std::string outcome;    // done | aborted
  std::string reason;     // why aborted / why the analysis refused
  std::string who;        // "technician (boomdampctl, uid 1000)"
  double duration_s = kNoValue, piston_travel_max_m = kNoValue, piston_speed_max_m_s = kNoValue;
  double travel_bound_m = kNoValue, speed_bound_m_s = kNoValue;
  std::size_t record_samples = 0;  // the raw record's samples (BLOB)
  // Attempts of the same kind that were aborted after this one (the page shows the last test
  // that was done: a later aborted try does not hide a good measurement), and the last's reason.
  int aborted_after = 0;
  std::string last_abort_reason;
};

struct ValvePicture {
  bool ok = false;
  double dead_band = kNoValue, offset = kNoValue, hysteresis = kNoValue;
  double gain_positive = kNoValue, gain_negative = kNoValue;
  // Every step: command, the opening eqs. 14-17 compute from its speed, its sweep (0 + rising,
  // 1 - rising, 2 - falling, 3 + falling), whether it was on its sweep's edge line.
  std::vector<double> command, opening;
  std::vector<int> sweep;
  std::vector<bool> used;
  struct Line {
    bool ok = false;
    double edge = kNoValue, slope = kNoValue;
  } lines[4];
  double edge_positive = kNoValue, edge_negative = kNoValue;                // measured
  double config_edge_positive = kNoValue, config_edge_negative = kNoValue;  // the config's
  std::vector<double> config_command, config_opening, proposed_command, proposed_opening;
};

struct BoomPicture {
  bool ok = false;
  std::vector<double> frequencies_hz, damping_ratios;
  double fit_quality = kNoValue, model_fit_quality = kNoValue;
  double force_swing_N = kNoValue, noise_N = kNoValue;
  // The ringdowns' force, measured and as the identified modes explain it (decimated).
  std::vector<double> t_s, force_N, force_model_N;
  bool suggestion_ok = false;
  std::string suggestion_reason;
  double c_N_per_m = kNoValue, d_Ns_per_m = kNoValue, predicted_settle_s = kNoValue;
  double decay_rate_1_s = kNoValue, current_decay_rate_1_s = kNoValue;
  bool on_limit = false;
};

struct CommissioningData {
  std::int64_t session = 0;
  std::string machine, config_file;
  int rows = 0;  // commissioning rows in the session (tests and applies)
  CommissioningTest valve_test, boom_test;
  ValvePicture valve;
  BoomPicture boom;
  bool applied = false;  // the last boom test's suggestion applied after it
  double applied_t_s = kNoValue, applied_c_N_per_m = kNoValue, applied_d_Ns_per_m = kNoValue;
  std::string applied_who;
  // The technician discarded the results after the tests shown (boomdampctl commission discard,
  // the wizard's DISCARD).
  bool discarded = false;
  double discarded_t_s = kNoValue;
  std::string discarded_who;
};

// False with *error when the file or the session is not there, or the file is older than the
// commissioning records (schema 1). A session without commissioning rows is no error: rows = 0.
bool ReadCommissioningFromDb(const std::string& db_path, std::int64_t session_id,
                             CommissioningData* out, std::string* error);

}  // namespace boomdamp::hmi
