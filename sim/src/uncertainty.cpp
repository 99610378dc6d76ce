// The uncertainty set and its corners.
//
// How the corners are chosen. A set of k parameters has 2^k vertices (11 in
// assets/plants/uncertainty.toml: 2048 vertices, each five lockstep runs: too many for CI). The
// design searches them in three parts:
//  1. the nominal plant;
//  2. one at a time: every parameter alone at its low and its high, the others nominal (2k
//     corners). It gives each parameter's main effect and its worse direction;
//  3. a two-level fractional factorial for the interactions: a 2^(k-q) design from
//     p = ceil(log2(k + 1)) base factors (16 runs for k = 11: base factors 1-4, the others the
//     products 123, 124, 134, 234, 1234, 12, 13 — odd orders first), resolution III as soon as it
//     needs an even product (k = 11 does), then folded over (every run again with every sign
//     reversed, left out where that repeats a run): 32 runs of resolution IV for k = 11. Every
//     column is balanced (half its runs high) and orthogonal to every other; a resolution-IV design
//     is an orthogonal array of strength 3, so every pair and every triple of parameters is run at
//     all of its 4 resp. 8 level combinations, and a main effect is never aliased with a
//     two-parameter interaction (in the bare 16-run design it is).
// `boomdamp-sim corners` adds one adaptive corner, "oat-worst" (oat_worst_corner): every
// parameter at the level that did worse alone. 1 + 22 + 32 + 1 = 56 corners for the shipped file.
//
// Why that is a fair search for the worst corner: over a box, the figures that matter here (settle
// times, decay rates, limit cycles) are mostly monotone in each parameter (more dead band, friction
// or delay, a slower spool, softer oil: worse), so the worst lies at a vertex; part 2 finds each
// parameter's worse side, the oat-worst corner puts them all together, and part 3 samples the
// vertices evenly so that a worst case made by two or three parameters acting together (dead band
// with friction, delay with a slow spool) is run at every combination of their levels. It is not
// exhaustive: 56 of 2048 vertices; a worst case that needs four or more parameters at particular
// levels other than the oat-worst combination can be missed, and so can a worst case inside the
// box (a response that is not monotone, e.g. a resonance between the delay and the spool).
//
// Threads: run_lockstep is reentrant. Each run builds its own Plant, Sensors, daemon config (read
// from the file), DaemonLoop and its own in-process loopback bus (named from the pid and an atomic
// counter; the loopback registry is behind a mutex). sim/, the CAN node, the daemon's loop and the
// bus hold no other mutable static or global state (checked: no function-local statics but
// const tables and that counter). So the runs go to parallel_for (parallel.hpp): threads pulling
// from one atomic index; each writes only its own slot of the result vector.
#include "boomdamp/sim/uncertainty.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>

#include "boomdamp/toml_reader.hpp"
#include "parallel.hpp"

namespace boomdamp::sim {

namespace {

using Fields = std::vector<double*> (*)(PlantConfig&, RunOptions&);

CylinderConfig& cyl(PlantConfig& p) {
  if (!p.cylinder) throw std::invalid_argument(p.file + ": the uncertainty set needs a [cylinder]");
  return *p.cylinder;
}

struct Spec {
  const char* name;
  double min, max;  // what the plant loader (or RunOptions) accepts for the value
  Fields fields;
};

// The ranges are plant_config.cpp's for the same keys.
const std::vector<Spec>& specs() {
  static const std::vector<Spec> s = {
      {"valve_dead_band", 0, 0.5,
       [](PlantConfig& p, RunOptions&) {
         return std::vector<double*>{&cyl(p).valve_curve.dead_band};
       }},
      {"valve_offset", -0.2, 0.2,
       [](PlantConfig& p, RunOptions&) {
         return std::vector<double*>{&cyl(p).valve_curve.offset};
       }},
      {"valve_gain_positive", 0.1, 3,
       [](PlantConfig& p, RunOptions&) {
         return std::vector<double*>{&cyl(p).valve_curve.gain_positive};
       }},
      {"valve_gain_negative", 0.1, 3,
       [](PlantConfig& p, RunOptions&) {
         return std::vector<double*>{&cyl(p).valve_curve.gain_negative};
       }},
      {"valve_gain", 0.1, 3,
       [](PlantConfig& p, RunOptions&) {
         return std::vector<double*>{&cyl(p).valve_curve.gain_positive,
                                     &cyl(p).valve_curve.gain_negative};
       }},
      {"valve_hysteresis", 0, 0.2,
       [](PlantConfig& p, RunOptions&) {
         return std::vector<double*>{&cyl(p).valve_curve.hysteresis};
       }},
      {"valve_flow_coefficient", 1e-10, 1e-2,
       [](PlantConfig& p, RunOptions&) {
         return std::vector<double*>{&cyl(p).valve_flow_coefficient};
       }},
      {"coulomb_friction_N", 0, 1e6,
       [](PlantConfig& p, RunOptions&) {
         return std::vector<double*>{&cyl(p).coulomb_friction_N};
       }},
      {"stribeck_friction_N", 0, 1e6,
       [](PlantConfig& p, RunOptions&) {
         return std::vector<double*>{&cyl(p).stribeck_friction_N};
       }},
      {"viscous_friction_Ns_per_m", 0, 1e8,
       [](PlantConfig& p, RunOptions&) {
         return std::vector<double*>{&cyl(p).viscous_friction_Ns_per_m};
       }},
      {"spool_natural_frequency_hz", 0.5, 500,
       [](PlantConfig& p, RunOptions&) {
         return std::vector<double*>{&cyl(p).spool_natural_frequency_hz};
       }},
      {"spool_max_rate_1_s", 0, 1e4,
       [](PlantConfig& p, RunOptions&) {
         return std::vector<double*>{&cyl(p).spool_max_rate_1_s};
       }},
      {"oil_bulk_modulus_Pa", 1e7, 1e10,
       [](PlantConfig& p, RunOptions&) {
         return std::vector<double*>{&cyl(p).oil_bulk_modulus_Pa};
       }},
      {"air_fraction", 0, 0.2,
       [](PlantConfig& p, RunOptions&) { return std::vector<double*>{&cyl(p).air_fraction}; }},
      {"extra_delay_ms", 0, 1000,
       [](PlantConfig&, RunOptions& o) { return std::vector<double*>{&o.extra_delay_ms}; }},
      {"tip_mass_kg", 0, 1e5,
       [](PlantConfig& p, RunOptions&) { return std::vector<double*>{&p.tip_mass_kg}; }},
      {"bending_stiffness_N_m2", 1, 1e13,
       [](PlantConfig& p, RunOptions&) {
         std::vector<double*> f;
         for (LinkConfig& l : p.links) f.push_back(&l.bending_stiffness_N_m2);
         return f;
       }},
      {"mass_per_length_kg_m", 0.01, 1e5,
       [](PlantConfig& p, RunOptions&) {
         std::vector<double*> f;
         for (LinkConfig& l : p.links) f.push_back(&l.mass_per_length_kg_m);
         return f;
       }},
  };
  return s;
}

const Spec* find_spec(std::string_view name) {
  for (const Spec& s : specs()) {
    if (name == s.name) return &s;
  }
  return nullptr;
}

const Spec& spec_of(const UncertainParameter& p) {
  const Spec* s = find_spec(p.name);
  if (s == nullptr) throw std::invalid_argument("unknown uncertain parameter '" + p.name + "'");
  return *s;
}

std::string fmt(double v) {
  std::ostringstream o;
  o << v;
  return o.str();
}

const char* kind_name(UncertaintyKind k) {
  switch (k) {
    case UncertaintyKind::kDelta:
      return "delta";
    case UncertaintyKind::kRelative:
      return "relative";
    case UncertaintyKind::kValue:
      return "value";
  }
  return "?";
}

// What a parameter sets, to refuse two that set the same field (valve_gain and a per-edge gain).
std::vector<std::string> field_tags(const std::string& name) {
  if (name == "valve_gain") return {"valve_gain_positive", "valve_gain_negative"};
  return {name};
}

double apply_level(const UncertainParameter& p, double nominal, int level) {
  const double x = level < 0 ? p.low : p.high;
  switch (p.kind) {
    case UncertaintyKind::kDelta:
      return nominal + x;
    case UncertaintyKind::kRelative:
      return nominal * (1 + x);
    case UncertaintyKind::kValue:
      return x;
  }
  return nominal;
}

}  // namespace

std::vector<std::string> uncertain_parameter_names() {
  std::vector<std::string> n;
  for (const Spec& s : specs()) n.emplace_back(s.name);
  return n;
}

namespace {

UncertaintySet read_uncertainty(const toml::table& root, const std::string& name) {
  TableReader r(root, name);
  UncertaintySet set;
  set.file = name;
  std::map<std::string, std::string> owner;  // field -> the parameter that sets it
  for (TableReader& pr : r.require_table_array("parameter")) {
    UncertainParameter p;
    p.name = pr.require_string("name");
    const Spec* spec = find_spec(p.name);
    if (spec == nullptr) {
      std::string known;
      for (const Spec& s : specs()) known += (known.empty() ? "" : ", ") + std::string(s.name);
      pr.fail("name", "unknown parameter '" + p.name + "' (known: " + known + ")");
    }
    const std::string kind = pr.require_string("kind");
    if (kind == "delta") {
      p.kind = UncertaintyKind::kDelta;
    } else if (kind == "relative") {
      p.kind = UncertaintyKind::kRelative;
    } else if (kind == "value") {
      p.kind = UncertaintyKind::kValue;
    } else {
      pr.fail("kind", "must be \"delta\", \"relative\" or \"value\", got \"" + kind + "\"");
    }
    p.low = pr.require_double("low");
    p.high = pr.require_double("high");
    if (!(p.low < p.high)) pr.fail("high", "must be above low (" + fmt(p.low) + ")");
    if (p.kind == UncertaintyKind::kRelative && p.low <= -1) {
      pr.fail("low",
              "a relative low must be above -1 (the value times 1 + low), got " + fmt(p.low));
    }
    if (p.kind == UncertaintyKind::kValue && (p.low < spec->min || p.high > spec->max)) {
      pr.fail(p.low < spec->min ? "low" : "high", "must be in [" + fmt(spec->min) + ", " +
                                                      fmt(spec->max) + "], got " +
                                                      fmt(p.low < spec->min ? p.low : p.high));
    }
    for (const std::string& f : field_tags(p.name)) {
      const auto [it, fresh] = owner.emplace(f, p.name);
      if (!fresh) {
        pr.fail("name", "'" + p.name + "' sets what '" + it->second + "' already sets");
      }
    }
    pr.finish();
    set.parameters.push_back(p);
  }
  if (set.parameters.empty()) r.fail("parameter", "needs at least one [[parameter]]");
  if (set.parameters.size() > 31) {
    r.fail("parameter", "at most 31 parameters (the design grows with them), got " +
                            std::to_string(set.parameters.size()));
  }
  r.finish();
  return set;
}

}  // namespace

UncertaintySet parse_uncertainty(std::string_view text, const std::string& name) {
  return read_uncertainty(TableReader::parse_text(text, name), name);
}

UncertaintySet load_uncertainty(const std::string& path) {
  return read_uncertainty(TableReader::parse_file(path), path);
}

std::vector<std::vector<int>> fractional_factorial(int factors) {
  if (factors < 1) return {};
  int p = 1;
  while ((1 << p) - 1 < factors) ++p;
  // Columns: subsets of the p base factors as bit masks; the base factors first, then the
  // odd-order interactions from the highest order down, then the even ones. Odd columns alone
  // (up to 2^(p-1) of them) make a resolution-IV design; an even column makes it resolution III,
  // and the fold-over below brings it back to IV.
  std::vector<unsigned> columns;
  for (int j = 0; j < p; ++j) columns.push_back(1U << j);
  for (const int parity : {1, 0}) {
    for (int order = p; order >= 2; --order) {
      if (order % 2 != parity) continue;
      for (unsigned m = 1; m < (1U << p); ++m) {
        if (std::popcount(m) == order) columns.push_back(m);
      }
    }
  }
  columns.resize(static_cast<std::size_t>(factors));
  std::vector<std::vector<int>> rows;
  for (unsigned r = 0; r < (1U << p); ++r) {
    std::vector<int> row;
    for (const unsigned m : columns) {
      // The product of the base factors in m, each -1 (bit clear) or +1 (bit set).
      row.push_back(std::popcount(m & ~r) % 2 == 0 ? 1 : -1);
    }
    rows.push_back(row);
  }
  // The fold-over: every run again with every sign reversed (a full factorial folds onto itself).
  const std::size_t n = rows.size();
  for (std::size_t i = 0; i < n; ++i) {
    std::vector<int> mirror = rows[i];
    for (int& v : mirror) v = -v;
    if (std::find(rows.begin(), rows.end(), mirror) == rows.end()) rows.push_back(mirror);
  }
  return rows;
}

std::vector<Corner> corner_design(const UncertaintySet& set) {
  const std::size_t k = set.parameters.size();
  std::vector<Corner> corners;
  corners.push_back({"nominal", std::vector<int>(k, 0)});
  for (std::size_t i = 0; i < k; ++i) {
    for (const int level : {-1, 1}) {
      Corner c{set.parameters[i].name + (level < 0 ? ":low" : ":high"), std::vector<int>(k, 0)};
      c.levels[i] = level;
      corners.push_back(c);
    }
  }
  // (With one parameter the factorial's two runs are the one-at-a-time corners: left out.)
  int n = 0;
  for (const std::vector<int>& row : fractional_factorial(static_cast<int>(k))) {
    if (std::any_of(corners.begin(), corners.end(),
                    [&](const Corner& c) { return c.levels == row; })) {
      continue;
    }
    char name[16];
    std::snprintf(name, sizeof name, "ff%02d", ++n);
    corners.push_back({name, row});
  }
  return corners;
}

void apply_corner(const UncertaintySet& set, const Corner& corner, PlantConfig& plant,
                  RunOptions& opt) {
  if (corner.levels.size() != set.parameters.size()) {
    throw std::invalid_argument("corner " + corner.name + ": " +
                                std::to_string(corner.levels.size()) + " levels for " +
                                std::to_string(set.parameters.size()) + " parameters");
  }
  for (std::size_t i = 0; i < set.parameters.size(); ++i) {
    const int level = corner.levels[i];
    if (level == 0) continue;
    const UncertainParameter& p = set.parameters[i];
    const Spec& spec = spec_of(p);
    for (double* f : spec.fields(plant, opt)) {
      const double v = apply_level(p, *f, level);
      if (!std::isfinite(v) || v < spec.min || v > spec.max) {
        throw std::invalid_argument(set.file + ": parameter '" + p.name + "' at its " +
                                    (level < 0 ? "low" : "high") + " (" + kind_name(p.kind) + " " +
                                    fmt(level < 0 ? p.low : p.high) + ") gives " + fmt(v) + " on " +
                                    (plant.file.empty() ? "the plant" : plant.file) +
                                    ", outside [" + fmt(spec.min) + ", " + fmt(spec.max) + "]");
      }
      *f = v;
    }
  }
}

void check_uncertainty(const UncertaintySet& set, const PlantConfig& nominal) {
  for (const Corner& c : corner_design(set)) {
    if (c.name.rfind("ff", 0) == 0) break;  // the factorial sets the same values
    PlantConfig p = nominal;
    RunOptions o;
    apply_corner(set, c, p, o);
  }
}

std::vector<double> parameter_values(const UncertainParameter& p, const PlantConfig& plant,
                                     const RunOptions& opt) {
  PlantConfig pc = plant;
  RunOptions oc = opt;
  std::vector<double> v;
  for (const double* f : spec_of(p).fields(pc, oc)) v.push_back(*f);
  return v;
}

// --- Runs ---------------------------------------------------------------------------------------

namespace {

enum Mode { kOff = 0, kOn = 1, kIdeal = 2 };
constexpr int kModes = 3;
const char* mode_name(int m) { return m == kOff ? "off" : m == kOn ? "on" : "ideal"; }

bool is_knock(const Scenario& s) {
  return !s.excitations.empty() &&
         std::all_of(s.excitations.begin(), s.excitations.end(),
                     [](const Excitation& e) { return e.kind == ExcitationKind::kTipImpulse; });
}

double ratio(double a, double b) {
  if (!std::isfinite(a) || !std::isfinite(b)) return std::numeric_limits<double>::quiet_NaN();
  if (b > 0) return a / b;
  return a > 0 ? std::numeric_limits<double>::infinity() : 0.0;
}

}  // namespace

std::vector<CornerResult> run_corners(const PlantConfig& nominal, const UncertaintySet& set,
                                      const std::vector<Scenario>& scenarios,
                                      const std::vector<Corner>& corners,
                                      const CornersOptions& opt) {
  const std::size_t ns = scenarios.size();
  struct Job {
    std::size_t corner, scenario;
    int mode;
  };
  std::vector<Job> jobs;
  for (std::size_t c = 0; c < corners.size(); ++c) {
    for (std::size_t s = 0; s < ns; ++s) {
      for (int m = 0; m < kModes; ++m) {
        if (m == kIdeal && !is_knock(scenarios[s])) continue;
        jobs.push_back({c, s, m});
      }
    }
  }
  const auto slot = [&](const Job& j) { return (j.corner * ns + j.scenario) * kModes + j.mode; };
  std::vector<RunResult> results(corners.size() * ns * kModes);
  std::vector<std::string> errors(results.size());
  std::vector<bool> done(results.size(), false);
  for (const Job& j : jobs) done[slot(j)] = true;

  parallel_for(jobs.size(), opt.jobs, [&](std::size_t i) {
    const Job& j = jobs[i];
    try {
      PlantConfig plant = nominal;
      RunOptions ro;
      ro.config_path = opt.config_path;
      apply_corner(set, corners[j.corner], plant, ro);
      ro.damping = j.mode != kOff;
      ro.ideal = j.mode == kIdeal;
      if (j.mode == kOn) ro.faults = opt.faults;
      results[slot(j)] = run_lockstep(plant, scenarios[j.scenario], ro);
    } catch (const std::exception& e) {
      errors[slot(j)] = e.what();
    }
  });

  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  std::vector<CornerResult> out;
  for (std::size_t c = 0; c < corners.size(); ++c) {
    CornerResult cr;
    cr.corner = corners[c];
    for (std::size_t s = 0; s < ns; ++s) {
      const std::string& sn = scenarios[s].name;
      bool ok[kModes];
      const RunResult* r[kModes];
      for (int m = 0; m < kModes; ++m) {
        const std::size_t k = (c * ns + s) * kModes + m;
        ok[m] = done[k] && errors[k].empty();
        r[m] = &results[k];
        if (!errors[k].empty()) cr.errors.push_back(sn + " " + mode_name(m) + ": " + errors[k]);
        if (ok[m] && m != kIdeal) {
          for (const std::string& f : r[m]->faults)
            cr.faults.push_back(sn + " " + mode_name(m) + ": " + f);
        }
      }
      const auto fig = [&](const std::string& key, const std::string& label, bool valid, double v,
                           bool higher_is_worse, bool not_settled = false) {
        cr.figures.push_back({sn + "." + key, sn + ": " + label, valid ? v : kNaN, higher_is_worse,
                              valid && not_settled});
      };
      fig("settle_off_s", "settle to 5 %, damping off (s)", ok[kOff], r[kOff]->decay.settle_time_s,
          true, !r[kOff]->decay.settled);
      fig("settle_on_s", "settle to 5 %, damping on (s)", ok[kOn], r[kOn]->decay.settle_time_s,
          true, !r[kOn]->decay.settled);
      fig("settle_on_noise_floor_s", "settle to the noise-floor band, damping on (s)", ok[kOn],
          r[kOn]->decay.settle_time_noise_floor_s, true, !r[kOn]->decay.settled_noise_floor);
      fig("amplitude_ratio", "force amplitude off / on", ok[kOff] && ok[kOn],
          ratio(r[kOff]->decay.force_amplitude_N, r[kOn]->decay.force_amplitude_N), false);
      fig("decay_rate_on_1_s", "decay rate, damping on (1/s)", ok[kOn],
          r[kOn]->decay.decay_rate_1_s, false);
      if (is_knock(scenarios[s])) {
        fig("decay_rate_ideal_1_s", "decay rate, ideal element at the config's c, d (1/s)",
            ok[kIdeal], r[kIdeal]->decay.decay_rate_1_s, false);
        fig("decay_rate_ratio", "decay rate, damping on / ideal", ok[kOn] && ok[kIdeal],
            ratio(r[kOn]->decay.decay_rate_1_s, r[kIdeal]->decay.decay_rate_1_s), false);
      }
      fig("limit_cycle_tip_m", "tip limit cycle, damping on (m)", ok[kOn],
          r[kOn]->tip.limit_cycle_m, true);
      fig("energy_ratio", "energy increase / dissipated, damping on", ok[kOn],
          ratio(r[kOn]->energy_increase_J, r[kOn]->energy_dissipated_J), true);
      fig("tip_drift_off_m", "tip drift at the end, damping off (m)", ok[kOff],
          std::abs(r[kOff]->tip.static_drift_m), true);
    }
    out.push_back(std::move(cr));
  }
  return out;
}

Corner oat_worst_corner(const UncertaintySet& set, const std::vector<CornerResult>& results) {
  const auto score = [&](const std::string& name) {
    for (const CornerResult& r : results) {
      if (r.corner.name != name) continue;
      double s = 0;
      for (const CornerFigure& f : r.figures) {
        if (f.key.size() < 12 || f.key.compare(f.key.size() - 12, 12, ".settle_on_s") != 0)
          continue;
        // A run that failed counts as the worst there is.
        s += std::isnan(f.value) ? std::numeric_limits<double>::infinity() : f.value;
      }
      if (!r.errors.empty()) s = std::numeric_limits<double>::infinity();
      return s;
    }
    throw std::invalid_argument("oat_worst_corner: no corner named " + name);
  };
  const double nominal = score("nominal");
  Corner c{"oat-worst", std::vector<int>(set.parameters.size(), 0)};
  for (std::size_t i = 0; i < set.parameters.size(); ++i) {
    const double lo = score(set.parameters[i].name + ":low");
    const double hi = score(set.parameters[i].name + ":high");
    if (std::max(lo, hi) <= nominal) continue;
    c.levels[i] = hi >= lo ? 1 : -1;
  }
  return c;
}

}  // namespace boomdamp::sim
