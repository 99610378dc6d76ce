// The uncertainty set of a plant (assets/plants/uncertainty.toml documents the format), the corners
// it is searched on, and lockstep runs of scenarios on those corners (`boomdamp-sim corners`).
// sim/src/uncertainty.cpp explains how the corners are chosen.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "boomdamp/sim/lockstep.hpp"
#include "boomdamp/sim/plant_config.hpp"
#include "boomdamp/sim/scenario.hpp"

namespace boomdamp::sim {

enum class UncertaintyKind {
  kDelta,     // low/high are added to the plant's value
  kRelative,  // the plant's value times (1 + low) / (1 + high)
  kValue,     // low/high are the values themselves
};

struct UncertainParameter {
  std::string name;  // one of uncertain_parameter_names()
  UncertaintyKind kind = UncertaintyKind::kValue;
  double low = 0;
  double high = 0;
};

struct UncertaintySet {
  std::string file;
  std::vector<UncertainParameter> parameters;
};

// Every parameter name the loader knows, in the order the file format lists them.
std::vector<std::string> uncertain_parameter_names();

// Throws boomdamp::ConfigError with one clear line naming the key.
UncertaintySet load_uncertainty(const std::string& path);
UncertaintySet parse_uncertainty(std::string_view text, const std::string& name);

// One corner: per parameter of the set, -1 (its low), 0 (the plant's own value) or +1 (its high).
struct Corner {
  std::string name;
  std::vector<int> levels;
};

// The design: "nominal", then each parameter alone at its low and its high ("NAME:low",
// "NAME:high"), then the folded-over two-level fractional factorial ("ff01", ...).
std::vector<Corner> corner_design(const UncertaintySet& set);
// Rows of the folded-over fractional factorial alone, each entry -1 or +1 (see the .cpp).
std::vector<std::vector<int>> fractional_factorial(int factors);

// Sets the corner's values in `plant` (a copy of the nominal) and `opt` (extra_delay_ms), touching
// nothing else. Throws std::invalid_argument naming the parameter and the level if a value lands
// outside what the plant loader accepts for that key.
void apply_corner(const UncertaintySet& set, const Corner& corner, PlantConfig& plant,
                  RunOptions& opt);
// Applies every parameter's low and high to the nominal alone: the factorial corners set the same
// values, so a set that passes this applies everywhere. Throws as apply_corner.
void check_uncertainty(const UncertaintySet& set, const PlantConfig& nominal);
// The values a parameter stands at in a plant and options (one per field it sets: the links').
std::vector<double> parameter_values(const UncertainParameter& p, const PlantConfig& plant,
                                     const RunOptions& opt);

// One figure of a corner: `key` is "SCENARIO.figure", stable for the JSON.
struct CornerFigure {
  std::string key;
  std::string label;  // for the table
  double value = 0;   // NaN: not measured (a run failed)
  bool higher_is_worse = true;
  bool not_settled = false;  // a settle time that is only the run's remaining time
};

struct CornerResult {
  Corner corner;
  std::vector<CornerFigure> figures;  // the same keys in the same order for every corner
  // Named faults the daemon's watchdog raised, "SCENARIO off|on: NAME", first first.
  std::vector<std::string> faults;
  std::vector<std::string> errors;  // a run that threw: "SCENARIO MODE: what"
};

struct CornersOptions {
  std::string config_path;  // daemon config; empty = its default
  int jobs = 1;             // threads (run_lockstep is reentrant: see the .cpp)
  // Faults of the machine's CAN node in the runs with damping on (`serve --fault` syntax): the
  // degraded modes on the uncertainty set (freeze:force@0.5: the gauges lost).
  std::vector<std::string> faults;
};

// Runs every scenario with damping off and on, and a knock (a scenario of tip impulses only)
// also with the ideal element at the config's c, d, on every corner. Figures per scenario:
// settle_off_s, settle_on_s (decay.settle_time_s: the one 5 % band), settle_on_noise_floor_s
// (the band widened to the force sensor's noise floor), amplitude_ratio (force_amplitude_N off /
// on), decay_rate_on_1_s, and for a knock decay_rate_ideal_1_s and decay_rate_ratio (on / ideal),
// limit_cycle_tip_m and energy_ratio (energy_increase_J / energy_dissipated_J) with damping on, and
// tip_drift_off_m (|tip_static_drift_m| with damping off: a valve that lets the boom sink).
std::vector<CornerResult> run_corners(const PlantConfig& nominal, const UncertaintySet& set,
                                      const std::vector<Scenario>& scenarios,
                                      const std::vector<Corner>& corners,
                                      const CornersOptions& opt);

// The one-at-a-time worst combination: each parameter at the level whose one-at-a-time corner
// gave the longer sum of settle_on_s over the scenarios, at the plant's own value where neither
// level did worse than the nominal. `results` must hold the nominal and the one-at-a-time corners.
Corner oat_worst_corner(const UncertaintySet& set, const std::vector<CornerResult>& results);

}  // namespace boomdamp::sim
