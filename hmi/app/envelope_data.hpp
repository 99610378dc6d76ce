// The pumping envelope as `boomdamp-sim envelope --json` writes it (issue 18 §3), for the report
// page `boomdamp-hmi report --envelope FILE`: the points in the sim's order, the poses and the
// stroke factors in their grid order, the figures. No ImGui.
#pragma once

#include <limits>
#include <string>
#include <vector>

namespace boomdamp::hmi {

struct EnvelopeCell {
  std::string pose;
  bool filled = false;
  double frequency_factor = 0;
  double stroke_frequency_hz = 0;
  double rate_m3_h = 0;
  bool reachable = true;
  bool run = false;  // reachable and no run failed: the figures below are valid
  double tip_rms_off_m = std::numeric_limits<double>::quiet_NaN();
  double tip_rms_on_m = std::numeric_limits<double>::quiet_NaN();
  double ratio = std::numeric_limits<double>::quiet_NaN();
  double valve_saturated_fraction = 0;
  bool end_zone_reached = false;
  std::string first_fault_on;  // the fault that stopped the damped run, empty if none
};

struct EnvelopeData {
  std::string source;  // the file
  std::string grid, corner, reference_pose;
  std::vector<std::string> poses;         // rows, in the grid's order
  std::vector<double> frequency_factors;  // columns
  std::vector<bool> fills;                // panels: the line states present, empty first
  std::vector<EnvelopeCell> cells;
  double worst_ratio = std::numeric_limits<double>::quiet_NaN();
  double resonant_ratio = std::numeric_limits<double>::quiet_NaN();
  int worst_point = -1, resonant_point = -1;
  bool never_worse = false;
  double max_valve_saturated_fraction = 0;
  bool end_zone_reached = false;

  // The cell at (pose, fill, factor), nullptr if the grid has none.
  const EnvelopeCell* Find(const std::string& pose, bool filled, double factor) const;
};

// False with *error naming what is missing or wrong.
bool ParseEnvelopeJson(const std::string& text, EnvelopeData* out, std::string* error);
bool ReadEnvelopeFile(const std::string& path, EnvelopeData* out, std::string* error);

}  // namespace boomdamp::hmi
