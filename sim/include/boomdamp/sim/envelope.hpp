// The pumping envelope (issue 18 §3): the boom pumped at stroke frequencies through its first mode,
// at every pose of a grid, with the line empty and full, damping off and on, each point a pair of
// lockstep runs (the daemon's own cycle, as `run` does). What a technician reads before a pump
// leaves the yard: where damping helps, by how much, and whether it is ever worse than off.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "boomdamp/sim/lockstep.hpp"
#include "boomdamp/sim/plant_config.hpp"
#include "boomdamp/sim/scenario.hpp"

namespace boomdamp::sim {

struct EnvelopePose {
  std::string name;
  Pose pose;  // empty: the plant file's own pose
};

// An envelope grid file (assets/envelope/default.toml documents every key).
struct EnvelopeGrid {
  std::string file;
  std::vector<EnvelopePose> poses;
  // The pose resonant_ratio is read at (a name of `poses`).
  std::string reference_pose;
  // Stroke frequencies as multiples of the first mode (C blocked) at each pose and fill: the
  // resonance moves with both, and the sweep goes through it everywhere.
  std::vector<double> frequency_factors;
  std::vector<bool> filled;  // the line's states run (false: empty, true: full of concrete)
  double pumping_s = 25;     // pumping time per run, from pump.start_s
  double transient_s = 5;    // left out of the RMS after the pump starts
  // The pump: stroke volume, switch, ramps, line pressure (its start_s is the pumping's start;
  // its frequency and end are set per point).
  Excitation pump;
};

// Throws boomdamp::ConfigError naming the key.
EnvelopeGrid load_envelope_grid(const std::string& path);
EnvelopeGrid parse_envelope_grid(std::string_view text, const std::string& name);

struct EnvelopePoint {
  std::string pose;
  bool filled = false;
  double frequency_factor = 0;
  double first_mode_hz = 0;  // C blocked, at this pose and fill
  double stroke_frequency_hz = 0;
  double rate_m3_h = 0;  // mean delivery: stroke volume x strokes per hour
  // False when the pump cannot stroke that fast (a stroke shorter than its switch and ramps): the
  // point is listed but not run, and counts in no figure.
  bool reachable = true;
  double tip_rms_off_m = 0, tip_rms_on_m = 0;
  double ratio = 0;  // off / on
  // tip_rms split into where the tip sits and how it bounces (TipMetrics): a boom that damping
  // walks away from its position shows in the offset, not in the bounce.
  double tip_offset_off_m = 0, tip_offset_on_m = 0;
  double tip_vibration_rms_off_m = 0, tip_vibration_rms_on_m = 0;
  double valve_saturated_fraction = 0;  // damping on
  bool end_zone_reached = false;        // either run, the daemon's stroke-end margin
  std::vector<std::string> faults_off, faults_on;
  std::string error;  // a run that threw, or why the point is not reachable
};

struct EnvelopeResult {
  std::vector<EnvelopePoint> points;
  int runs = 0;               // points run (reachable, no error)
  double worst_ratio = 0;     // lowest ratio over the run points
  int worst_point = -1;       // its index in points
  double resonant_ratio = 0;  // reference pose, the plant's fill, factor nearest 1
  int resonant_point = -1;
  bool never_worse = true;  // on <= off at every run point
  double max_valve_saturated_fraction = 0;
  bool end_zone_reached = false;
  double wall_s = 0;
};

struct EnvelopeOptions {
  RunOptions run;  // config, extra delay (a corner's): damping is set per run
  int jobs = 1;    // threads (run_lockstep is reentrant)
};

// The plant at one of the grid's poses with the line empty or full (throws std::invalid_argument
// for a plant without a [pipeline], ConfigError for a pose it cannot take).
PlantConfig envelope_plant(const PlantConfig& plant, const EnvelopeGrid& grid,
                           const EnvelopePose& pose, bool filled);

// The point grid: poses x filled x factors, in that nesting order; first modes resolved.
std::vector<EnvelopePoint> envelope_points(const PlantConfig& plant, const EnvelopeGrid& grid);
// The pumping scenario of one point (what both of its runs play).
Scenario envelope_scenario(const EnvelopeGrid& grid, const EnvelopePoint& point);
EnvelopeResult run_envelope(const PlantConfig& plant, const EnvelopeGrid& grid,
                            const EnvelopeOptions& opt);
// The figures over `points` (worst, resonant, never_worse ...), from the rows alone.
void summarise_envelope(const PlantConfig& plant, const EnvelopeGrid& grid, EnvelopeResult& r);

// The heatmap a technician reads at a glance: the ratio off/on over pose (rows) x stroke frequency
// (columns, as multiples of the first mode), line empty and full side by side. Green where damping
// helps by the goal (>= 10x), through yellow, to red where it does not help (<= 1x); grey where
// the pump cannot stroke that fast. `font_file` a TrueType font (DejaVu Sans). Throws
// std::runtime_error if the font or the file cannot be read or written.
void write_envelope_png(const EnvelopeResult& r, const EnvelopeGrid& grid, const std::string& title,
                        const std::string& font_file, const std::string& png_path);
// The colour of a ratio on the heatmap's scale, 0xRRGGBB (exposed for the tests).
unsigned envelope_ratio_colour(double ratio);

}  // namespace boomdamp::sim
