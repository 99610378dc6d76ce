// boomdamp-sim: the plant simulator's command line.
//   modes  linear analysis at the file's pose (C blocked, or with an ideal spring-damper)
//   run    a scenario in lockstep (uncontrolled or with the daemon's control code)
//   serve  the plant in real time as a CAN node on a bus, with fault injection
//   corners  the README's scenarios on the corners of an uncertainty set (sim/src/uncertainty.cpp)
//   commission  the commissioning procedure against the plant (sim/src/commission.cpp)
//   limits   the realised loop's stability on those corners over the config's allowed (c, d)
//   envelope the pumping envelope: poses x stroke frequencies x line empty/full, off and on
#include <CLI/CLI.hpp>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <numbers>
#include <set>
#include <thread>

#include "boomdamp/daemon/config.hpp"
#include "boomdamp/sim/commission.hpp"
#include "boomdamp/sim/envelope.hpp"
#include "boomdamp/sim/linear.hpp"
#include "boomdamp/sim/lockstep.hpp"
#include "boomdamp/sim/schedule.hpp"
#include "boomdamp/sim/uncertainty.hpp"
#include "boomdamp/store/store.hpp"
#include "boomdamp/toml_reader.hpp"
#include "serve/serve.hpp"

using boomdamp::ConfigError;
using nlohmann::json;
namespace sim = boomdamp::sim;
namespace commission = boomdamp::commission;

namespace {

json test_run_json(const sim::TestRun& r) {
  return json{{"state", r.state},     {"abort_reason", r.abort_reason},
              {"start_s", r.start_s}, {"end_s", r.end_s},
              {"hold_s", r.hold_s},   {"hold_after_cause_s", r.hold_after_cause_s}};
}

// `commission`: the keys first (a contract), then what a designer needs to judge them.
json commission_json(const sim::CommissionResult& r) {
  const commission::ValveFit& v = r.valve;
  const commission::BoomFit& b = r.boom;
  const commission::Suggestion& s = r.suggestion;
  json curve = json::object();
  if (v.ok) {
    curve["command"] =
        std::vector<double>(v.curve.command.begin(), v.curve.command.begin() + v.curve.size);
    curve["opening"] =
        std::vector<double>(v.curve.opening.begin(), v.curve.opening.begin() + v.curve.size);
  }
  json edges = json::array();
  for (const commission::EdgeLine& e : v.lines) {
    edges.push_back({{"edge", e.edge}, {"slope", e.slope}, {"points", e.points}, {"ok", e.ok}});
  }
  json steps = json::array();
  for (const commission::StepResult& st : r.valve_steps) {
    steps.push_back({{"command", st.command},
                     {"velocity_m_s", st.velocity_m_s},
                     {"sweep", st.sweep},
                     {"pressure_A_Pa", st.pressure_A_Pa},
                     {"pressure_B_Pa", st.pressure_B_Pa}});
  }
  return json{{"valve_dead_band", v.dead_band},
              {"valve_offset", v.offset},
              {"valve_gain_positive", v.gain_positive},
              {"valve_gain_negative", v.gain_negative},
              {"valve_hysteresis", v.hysteresis},
              {"identified_frequencies_hz", b.frequencies_hz},
              {"identified_damping_ratios", b.damping_ratios},
              {"fit_quality", b.fit_quality},
              {"suggested_c_N_per_m", s.c_N_per_m},
              {"suggested_d_Ns_per_m", s.d_Ns_per_m},
              {"predicted_settle_s", s.predicted_settle_s},
              {"tip_excursion_max_m", r.tip_excursion_max_m},
              {"piston_travel_max_m", r.piston_travel_max_m},
              {"duration_s", r.duration_s},
              {"valve",
               {{"ran", r.valve_ran},
                {"ok", v.ok},
                {"reason", v.reason},
                {"run", test_run_json(r.valve_run)},
                {"edge_positive", v.edge_positive},
                {"edge_negative", v.edge_negative},
                {"edges_by_sweep", edges},
                {"steps", steps},
                {"proposed_valve_curve", curve},
                {"true",
                 {{"dead_band", r.valve_dead_band_true},
                  {"offset", r.valve_offset_true},
                  {"hysteresis", r.valve_hysteresis_true},
                  {"gain_positive", r.valve_gain_positive_true},
                  {"gain_negative", r.valve_gain_negative_true}}}}},
              {"boom",
               {{"ran", r.boom_ran},
                {"ok", b.ok},
                {"reason", b.reason},
                {"run", test_run_json(r.boom_run)},
                {"amplitudes_N", b.amplitudes_N},
                {"force_swing_N", b.force_swing_N},
                {"noise_N", b.noise_N},
                {"oil_stiffness_N_per_m", b.oil_stiffness_N_per_m},
                {"model_fit_quality", b.model_fit_quality},
                {"direct_stiffness_N_per_m", b.direct_stiffness_N_per_m},
                {"residue_alpha", b.residue_alpha},
                {"residue_beta", b.residue_beta}}},
              {"suggestion",
               {{"ok", s.ok},
                {"reason", s.reason},
                {"decay_rate_1_s", s.decay_rate_1_s},
                {"current_decay_rate_1_s", s.current_decay_rate_1_s},
                {"on_limit", s.on_limit}}},
              {"tip_travel_max_m", r.tip_travel_max_m},
              {"piston_speed_max_m_s", r.piston_speed_max_m_s},
              {"faults", r.faults}};
}

json modes_json(const sim::ModalResult& m) {
  return json{{"frequencies_hz", m.frequencies_hz},
              {"damping_ratios", m.damping_ratios},
              {"static_cylinder_force_N", m.static_cylinder_force_N},
              {"slowest_decay_rate_1_s", m.slowest_decay_rate_1_s},
              {"dominant_damping_ratio", m.dominant_damping_ratio}};
}

json run_json(const sim::RunResult& r) {
  return json{{"static_force_N", r.decay.static_force_N},
              {"force_amplitude_N", r.decay.force_amplitude_N},
              {"amplitude_at_end_N", r.decay.amplitude_at_end_N},
              // One band for off and on: 5 % of the swing at the excitation's end (issue 14).
              {"settle_time_s", r.decay.settle_time_s},
              {"settled", r.decay.settled},
              {"settle_band_N", r.decay.settle_band_N},
              // The force sensor's 3 sigma, and the settle time on the band widened to it.
              {"noise_floor_N", r.decay.noise_floor_N},
              {"settle_time_noise_floor_s", r.decay.settle_time_noise_floor_s},
              {"tip_rms_m", r.tip.rms_m},
              {"tip_mean_offset_m", r.tip.mean_offset_m},
              {"tip_vibration_rms_m", r.tip.vibration_rms_m},
              {"tip_peak_m", r.tip.peak_m},
              {"tip_static_drift_m", r.tip.static_drift_m},
              {"limit_cycle_tip_m", r.tip.limit_cycle_m},
              {"tip_offset_10s_m", r.tip.offset_10s_m},
              {"force_rms_N", r.force_rms_N},
              {"valve_saturated_fraction", r.valve.saturated_fraction},
              {"valve_in_dead_band_fraction", r.valve.in_dead_band_fraction},
              // Issue 16 SS3: the valve adaptation's estimate at the end, and the plant's truth.
              {"valve_null_shift_learned", r.valve_null_shift_learned},
              {"valve_dead_band_shift_learned", r.valve_dead_band_shift_learned},
              {"valve_null_shift_true", r.valve_null_shift_true},
              {"valve_dead_band_shift_true", r.valve_dead_band_shift_true},
              // The named faults the daemon's watchdog raised in the run (the valve held from
              // then on, as on the truck: nobody acknowledges in a lockstep run).
              {"faults", r.faults},
              {"daemon_cycle", r.daemon_cycle},
              {"damping_time_s", r.damping_time_s},
              {"valve_delay_ms", r.valve_delay_ms},
              {"damping_ratio", r.decay.damping_ratio},
              {"decay_frequency_hz", r.decay.decay_frequency_hz},
              {"decay_rate_1_s", r.decay.decay_rate_1_s},
              {"identified_frequency_hz", r.decay.identified_frequency_hz},
              {"identified_damping_ratio", r.decay.identified_damping_ratio},
              {"shake_frequency_hz", r.shake_frequency_hz},
              {"stroke_frequency_hz", r.stroke_frequency_hz},  // pumping (issue 15)
              {"realtime_factor", r.realtime_factor},
              {"simulated_s", r.simulated_s},
              {"loop_rate_hz", r.loop_rate_hz},
              {"max_piston_speed_m_s", r.max_piston_speed_m_s},
              {"max_valve_command", r.max_valve_command},
              {"tip_jump_m", r.tip_jump_m},
              {"velocity_rms_error_m_s", r.velocity_rms_error_m_s},
              {"velocity_setpoint_peak_m_s", r.velocity_setpoint_peak_m_s},
              {"energy_increase_J", r.energy_increase_J},
              {"energy_dissipated_J", r.energy_dissipated_J},
              {"switch_step_v_set_m_s", r.switch_step_v_set_m_s},
              {"switch_step_u", r.switch_step_u},
              {"spring_base_travel_m", r.spring_base_travel_m},
              {"spring_force_change_N", r.spring_force_change_N},
              {"final_tip_z_m", r.final_tip_z_m},
              {"final_piston_position_m", r.final_piston_position_m},
              {"relinearisations", r.relinearisations},
              {"plant_step_s", r.plant_step_s},
              {"integrator", r.integrator},
              {"damping_episodes", r.damping_episodes},
              {"nonfinite_events", r.nonfinite_events}};
}

// Flat "key value" lines; nested objects as dotted keys (position_hold.hold_rates_1_s), to any
// depth, arrays of numbers or strings on one line.
void print_table(const json& j, const std::string& prefix = "") {
  for (const auto& [k0, v] : j.items()) {
    const std::string k = prefix + k0;
    if (v.is_object()) {
      print_table(v, k + ".");
    } else if (v.is_array()) {
      std::printf("%-28s", k.c_str());
      for (const auto& e : v) {
        if (e.is_string()) {
          std::printf(" %s", e.get<std::string>().c_str());
        } else if (e.is_number()) {
          std::printf(" %.4g", e.get<double>());
        } else {
          std::printf(" %s", e.dump().c_str());
        }
      }
      std::printf("\n");
    } else if (v.is_boolean()) {
      std::printf("%-28s %s\n", k.c_str(), v.get<bool>() ? "yes" : "no");
    } else if (v.is_string()) {
      std::printf("%-28s %s\n", k.c_str(), v.get<std::string>().c_str());
    } else if (v.is_number()) {
      std::printf("%-28s %.6g\n", k.c_str(), v.get<double>());
    } else {
      std::printf("%-28s %s\n", k.c_str(), v.dump().c_str());
    }
  }
}

// A scenario argument: a file, or a bare name ("tip-impulse") for the scenarios directory beside
// the plant's (assets/scenarios/ for assets/plants/default.toml).
std::string scenario_path_for(const std::string& arg, const std::string& plant_path) {
  if (arg.find('/') != std::string::npos || arg.ends_with(".toml")) return arg;
  return (std::filesystem::path(plant_path).parent_path() / ".." / "scenarios" / (arg + ".toml"))
      .lexically_normal()
      .string();
}

// `commission --db`: the tests as boomdampd's store keeps them, in a session of their own, so
// that `boomdamp-hmi report --commissioning` draws a simulated commissioning exactly as a real
// one. Times are the lockstep's (the session starts at the Unix epoch: a simulation has no
// wall clock, and a report made from it is the same on every run).
void write_commission_db(const std::string& path, const std::string& plant_path,
                         const std::string& config_path, const sim::CommissionResult& r) {
  boomdamp::store::SessionMeta meta;
  meta.daemon_version = "boomdamp-sim commission";
  meta.config_file = config_path.empty() ? boomdamp::daemon::default_config_path() : config_path;
  meta.config_hash = "";
  meta.machine_id = "sim:" + plant_path;
  meta.t0_mono_ns = 0;
  meta.t0_unix_s = 0;
  std::vector<boomdamp::store::CommissioningRow> rows;
  for (const sim::TestRun* run : {&r.valve_run, &r.boom_run}) {
    if (!run->kept) continue;
    boomdamp::store::CommissioningRow row;
    row.t_ns = static_cast<std::uint64_t>(std::llround(run->end_s * 1e9));
    row.kind = run->kept->kind;
    row.outcome = run->kept->outcome;
    row.reason = run->kept->reason;
    row.who.present = true;
    row.who.role = boomdamp::ipc::Role::kTechnician;
    boomdamp::store::copy_text(row.who.client, "boomdamp-sim commission");
    row.result_json = run->kept->result_json;
    if (!run->kept->record.empty()) {
      row.record_format = commission::kRecordFormat;
      row.record = run->kept->record;
    }
    rows.push_back(std::move(row));
  }
  const std::int64_t id = boomdamp::store::write_commissioning_session(path, meta, rows);
  std::fprintf(stderr, "boomdamp-sim commission: session %lld with %zu tests written to %s\n",
               static_cast<long long>(id), rows.size(), path.c_str());
}

// `tune --schedule --json`, `commission --schedule --json`: each point's pose, fill, inclinations
// and (c, d), with what `extra` adds of the method's own, and the table as the config takes it.
template <typename Extra>
json schedule_json(const std::vector<sim::SchedulePointResult>& pts, const std::string& how,
                   sim::ScheduleMethod method, const Extra& extra) {
  json rows = json::array();
  for (const sim::SchedulePointResult& p : pts) {
    json row{{"pose", p.pose},
             {"filled", p.filled},
             {"inclination_deg", p.inclination_deg},
             {"c_N_per_m", p.c_N_per_m},
             {"d_Ns_per_m", p.d_Ns_per_m}};
    extra(p, row);
    rows.push_back(std::move(row));
  }
  return json{{"points", rows}, {"toml", sim::schedule_toml(pts, how, method)}};
}

// `commission --uncertainty`: the procedure on every corner of the set, and what its suggestion
// gives against `tune`'s optimum on that corner's true plant - each by a knock through the
// daemon's loop (`run --damping on --c --d` on tip-impulse, the corner's extra delay included).
int commission_corners_main(const std::string& plant_path, const std::string& uncertainty_path,
                            const std::string& config_path, int jobs, bool as_json) {
  const sim::PlantConfig nominal = sim::load_plant(plant_path);
  const sim::UncertaintySet set = sim::load_uncertainty(uncertainty_path);
  sim::check_uncertainty(set, nominal);
  const std::vector<sim::Corner> design = sim::corner_design(set);
  const sim::Scenario knock = sim::load_scenario(scenario_path_for("tip-impulse", plant_path));
  struct Row {
    json j;
    double db_err = 0, off_err = 0, f1_err = 0, f2_err = 0, ratio = 0, duration = 0;
    double settle_ratio = 0;  // knock settle with the suggestion / with the config's fixed c, d
    double travel = 0, tip = 0;
    bool ok = false;
  };
  std::vector<Row> rows(design.size());
  std::atomic<std::size_t> next{0};
  const int threads =
      jobs > 0 ? jobs : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  const auto wall0 = std::chrono::steady_clock::now();
  {
    std::vector<std::jthread> pool;
    for (int t = 0; t < threads; ++t) {
      pool.emplace_back([&] {
        for (std::size_t i = next++; i < design.size(); i = next++) {
          Row& row = rows[i];
          try {
            sim::PlantConfig plant = nominal;
            sim::RunOptions ro;
            sim::apply_corner(set, design[i], plant, ro);
            ro.config_path = config_path;
            sim::CommissionOptions co;
            co.config_path = config_path;
            co.extra_delay_ms = ro.extra_delay_ms;
            const sim::CommissionResult r = sim::run_commission(plant, co);
            const sim::ModalResult blocked = sim::analyse_blocked(plant);
            const sim::TuneResult tuned = sim::tune_spring_damper(plant);
            const sim::ValveCurveConfig& vc = plant.cylinder->valve_curve;
            row.db_err = std::abs(r.valve.dead_band - vc.dead_band);
            row.off_err = std::abs(r.valve.offset - vc.offset);
            const auto ferr = [&](std::size_t k) {
              return k < r.boom.frequencies_hz.size() && k < blocked.frequencies_hz.size()
                         ? std::abs(r.boom.frequencies_hz[k] / blocked.frequencies_hz[k] - 1)
                         : 1.0;
            };
            row.f1_err = ferr(0);
            row.f2_err = ferr(1);
            double on_suggested = 0, on_tuned = 0;
            json settle_suggested = nullptr, settle_fixed = nullptr, settle_commissioned = nullptr;
            double on_commissioned = 0;
            if (r.suggestion.ok) {
              sim::RunOptions a = ro;
              a.damping = true;
              a.c_N_per_m = r.suggestion.c_N_per_m;
              a.d_Ns_per_m = r.suggestion.d_Ns_per_m;
              const sim::RunResult with = sim::run_lockstep(plant, knock, a);
              on_suggested = with.decay.decay_rate_1_s;
              // The decay rate is the first swings'; the settle (one band, off and on) also
              // sees a small late ring. Against the config's fixed c, d on the same corner.
              sim::RunOptions f = ro;
              f.damping = true;
              const sim::RunResult fixed = sim::run_lockstep(plant, knock, f);
              if (with.decay.settled) settle_suggested = with.decay.settle_time_s;
              if (fixed.decay.settled) settle_fixed = fixed.decay.settle_time_s;
              row.settle_ratio =
                  with.decay.settled && fixed.decay.settled && fixed.decay.settle_time_s > 0
                      ? with.decay.settle_time_s / fixed.decay.settle_time_s
                      : (with.decay.settled ? 0.0 : 1e9);
              sim::RunOptions b = ro;
              b.damping = true;
              b.c_N_per_m = tuned.c_N_per_m;
              b.d_Ns_per_m = tuned.d_Ns_per_m;
              on_tuned = sim::run_lockstep(plant, knock, b).decay.decay_rate_1_s;
              // As `commission apply` leaves the machine: the suggestion with the play the valve
              // test measured. (Not its curve: its exact edges make the resting loop creep and
              // pop, 19 of 31 corners' knocks ringing past 10 s against 5 without.)
              if (r.valve.ok) {
                sim::RunOptions m = a;
                m.valve_hysteresis = commission::proposed_valve_hysteresis(r.valve);
                const sim::RunResult comm = sim::run_lockstep(plant, knock, m);
                on_commissioned = comm.decay.decay_rate_1_s;
                if (comm.decay.settled) settle_commissioned = comm.decay.settle_time_s;
              }
            }
            row.ratio = on_tuned > 0 ? on_suggested / on_tuned : 0.0;
            row.duration = r.duration_s;
            row.travel = r.piston_travel_max_m;
            row.tip = r.tip_excursion_max_m;
            row.ok = r.valve.ok && r.boom.ok && r.suggestion.ok;
            json levels = json::object();
            for (std::size_t k = 0; k < set.parameters.size(); ++k) {
              const int l = design[i].levels[k];
              levels[set.parameters[k].name] = l < 0 ? "low" : l > 0 ? "high" : "nominal";
            }
            row.j = json{
                {"corner", design[i].name},
                {"levels", levels},
                {"ok", row.ok},
                {"valve_dead_band", r.valve.dead_band},
                {"valve_dead_band_true", vc.dead_band},
                {"valve_offset", r.valve.offset},
                {"valve_offset_true", vc.offset},
                {"valve_hysteresis", r.valve.hysteresis},
                {"valve_hysteresis_true", vc.hysteresis},
                {"identified_frequencies_hz", r.boom.frequencies_hz},
                {"blocked_frequencies_hz_true",
                 std::vector<double>(blocked.frequencies_hz.begin(),
                                     blocked.frequencies_hz.begin() +
                                         std::min<std::size_t>(3, blocked.frequencies_hz.size()))},
                {"fit_quality", r.boom.fit_quality},
                {"suggested_c_N_per_m", r.suggestion.c_N_per_m},
                {"suggested_d_Ns_per_m", r.suggestion.d_Ns_per_m},
                {"tune_c_N_per_m", tuned.c_N_per_m},
                {"tune_d_Ns_per_m", tuned.d_Ns_per_m},
                {"knock_decay_rate_suggested_1_s", on_suggested},
                {"knock_decay_rate_tune_1_s", on_tuned},
                {"decay_rate_ratio", row.ratio},
                {"knock_settle_suggested_s", settle_suggested},
                {"knock_settle_fixed_s", settle_fixed},
                {"knock_settle_commissioned_s", settle_commissioned},
                {"knock_decay_rate_commissioned_1_s", on_commissioned},
                {"duration_s", r.duration_s},
                {"piston_travel_max_m", r.piston_travel_max_m},
                {"tip_excursion_max_m", r.tip_excursion_max_m},
                {"reasons", {r.valve.reason, r.boom.reason, r.suggestion.reason}},
                {"faults", r.faults}};
          } catch (const std::exception& e) {
            row.j = json{{"corner", design[i].name}, {"ok", false}, {"error", e.what()}};
          }
        }
      });
    }
  }
  const double wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  json out_rows = json::array();
  double worst_db = 0, worst_off = 0, worst_f1 = 0, worst_f2 = 0, worst_ratio = 1e300;
  double worst_duration = 0, worst_travel = 0, worst_tip = 0;
  std::string at_ratio, at_settle;
  double worst_settle = 0;
  int failed = 0, rings_suggested = 0, rings_fixed = 0, rings_commissioned = 0;
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const Row& r = rows[i];
    out_rows.push_back(r.j);
    if (!r.ok) {
      ++failed;
      continue;
    }
    worst_db = std::max(worst_db, r.db_err);
    worst_off = std::max(worst_off, r.off_err);
    worst_f1 = std::max(worst_f1, r.f1_err);
    worst_f2 = std::max(worst_f2, r.f2_err);
    if (r.ratio < worst_ratio) worst_ratio = r.ratio, at_ratio = design[i].name;
    if (r.settle_ratio > worst_settle) worst_settle = r.settle_ratio, at_settle = design[i].name;
    const auto rings = [](const json& settle) {
      return settle.is_null() || settle.get<double>() > 10.0 ? 1 : 0;
    };
    rings_suggested += rings(r.j["knock_settle_suggested_s"]);
    rings_fixed += rings(r.j["knock_settle_fixed_s"]);
    rings_commissioned += rings(r.j["knock_settle_commissioned_s"]);
    worst_duration = std::max(worst_duration, r.duration);
    worst_travel = std::max(worst_travel, r.travel);
    worst_tip = std::max(worst_tip, r.tip);
  }
  const json summary{{"corners", rows.size()},
                     {"failed", failed},
                     {"worst_dead_band_error", worst_db},
                     {"worst_offset_error", worst_off},
                     {"worst_first_frequency_error", worst_f1},
                     {"worst_second_frequency_error", worst_f2},
                     {"worst_decay_rate_ratio", worst_ratio},
                     {"worst_decay_rate_ratio_corner", at_ratio},
                     {"nominal_decay_rate_ratio", rows.front().ratio},
                     // Knock settle with the suggestion over the fixed c, d's (1e9: never settled).
                     {"worst_settle_ratio", worst_settle},
                     {"worst_settle_ratio_corner", at_settle},
                     {"nominal_settle_ratio", rows.front().settle_ratio},
                     // Of the corners that completed, how many knocks ring past 10 s: with the
                     // suggestion, with the fixed c, d, and with the suggestion and the measured
                     // play (what `commission apply` sets).
                     {"knocks_ringing_suggested", rings_suggested},
                     {"knocks_ringing_fixed", rings_fixed},
                     {"knocks_ringing_commissioned", rings_commissioned},
                     {"worst_duration_s", worst_duration},
                     {"worst_piston_travel_m", worst_travel},
                     {"worst_tip_excursion_m", worst_tip},
                     {"wall_s", wall_s}};
  if (as_json) {
    std::cout << json{{"summary", summary}, {"rows", out_rows}}.dump(2) << "\n";
  } else {
    std::printf("%-34s %8s %8s %7s %7s %6s %6s\n", "corner", "db_err", "off_err", "f1_err",
                "f2_err", "ratio", "ok");
    for (std::size_t i = 0; i < rows.size(); ++i) {
      const Row& r = rows[i];
      std::printf("%-34s %8.4f %8.4f %6.2f%% %6.2f%% %6.2f %6s\n", design[i].name.c_str(), r.db_err,
                  r.off_err, 100 * r.f1_err, 100 * r.f2_err, r.ratio, r.ok ? "yes" : "NO");
    }
    std::printf("%s\n", summary.dump(2).c_str());
  }
  return failed == 0 ? 0 : 1;
}

// Where the element with the position hold turns passive (Re Z >= 0 above it; controller.cpp).
double passive_above_hz(const sim::RealisationModel& loop, double c, double d) {
  const double T = loop.position_hold_s;
  if (!(T > 0)) return 0.0;
  const double w2 = loop.position_hold_order >= 2
                        ? 1.0 / (T * T) + 2 * loop.position_hold_damping_ratio / T * c / d
                        : c / (d * T);
  return std::sqrt(w2) / (2 * std::numbers::pi);
}

json corner_json(const sim::UncertaintySet& set, const sim::PlantConfig& nominal,
                 const sim::CornerResult& r) {
  json levels = json::object(), values = json::object(), figures = json::object();
  sim::PlantConfig plant = nominal;
  sim::RunOptions opt;
  sim::apply_corner(set, r.corner, plant, opt);
  for (std::size_t i = 0; i < set.parameters.size(); ++i) {
    const sim::UncertainParameter& p = set.parameters[i];
    const int l = r.corner.levels[i];
    levels[p.name] = l < 0 ? "low" : l > 0 ? "high" : "nominal";
    const std::vector<double> v = sim::parameter_values(p, plant, opt);
    values[p.name] = v.size() == 1 ? json(v[0]) : json(v);
  }
  json not_settled = json::array();
  for (const sim::CornerFigure& f : r.figures) {
    figures[f.key] = std::isfinite(f.value) ? json(f.value) : json(nullptr);
    if (f.not_settled) not_settled.push_back(f.key);
  }
  // not_settled: the settle figures that are only the run's remaining time.
  return json{{"name", r.corner.name}, {"levels", levels},           {"values", values},
              {"figures", figures},    {"not_settled", not_settled}, {"faults", r.faults},
              {"errors", r.errors}};
}

std::string fig_text(const sim::CornerFigure& f) {
  if (std::isnan(f.value)) return "failed";
  if (std::isinf(f.value)) return "inf";
  char b[48];
  std::snprintf(b, sizeof b, f.not_settled ? "not settled (%.3g)" : "%.3g", f.value);
  return b;
}

// A corner's settings in a few words: the parameters off their nominal.
std::string corner_settings(const sim::UncertaintySet& set, const sim::Corner& c) {
  std::string s;
  for (std::size_t i = 0; i < set.parameters.size(); ++i) {
    if (c.levels[i] == 0) continue;
    s += (s.empty() ? "" : ", ") + set.parameters[i].name + (c.levels[i] < 0 ? " low" : " high");
  }
  return s.empty() ? "the nominal plant" : s;
}

// `envelope`: the keys per point and at the top (a contract), then what a designer needs.
json envelope_json(const sim::EnvelopeResult& r, const sim::EnvelopeGrid& g,
                   const std::string& corner, int jobs) {
  const auto num = [](double v) { return std::isfinite(v) ? json(v) : json(nullptr); };
  json rows = json::array();
  for (const sim::EnvelopePoint& p : r.points) {
    const bool ran = p.reachable && p.error.empty();
    rows.push_back(
        {{"pose", p.pose},
         {"filled", p.filled},
         {"stroke_frequency_hz", p.stroke_frequency_hz},
         {"rate_m3_h", p.rate_m3_h},
         {"tip_rms_off_m", ran ? num(p.tip_rms_off_m) : json(nullptr)},
         {"tip_rms_on_m", ran ? num(p.tip_rms_on_m) : json(nullptr)},
         {"ratio", ran ? num(p.ratio) : json(nullptr)},
         {"valve_saturated_fraction", ran ? json(p.valve_saturated_fraction) : json(nullptr)},
         {"end_zone_reached", p.end_zone_reached},
         {"tip_offset_off_m", ran ? num(p.tip_offset_off_m) : json(nullptr)},
         {"tip_offset_on_m", ran ? num(p.tip_offset_on_m) : json(nullptr)},
         {"tip_vibration_rms_off_m", ran ? num(p.tip_vibration_rms_off_m) : json(nullptr)},
         {"tip_vibration_rms_on_m", ran ? num(p.tip_vibration_rms_on_m) : json(nullptr)},
         {"frequency_factor", p.frequency_factor},
         {"first_mode_hz", p.first_mode_hz},
         {"reachable", p.reachable},
         {"faults_off", p.faults_off},
         {"faults_on", p.faults_on},
         {"error", p.error}});
  }
  json poses = json::array();
  for (const sim::EnvelopePose& p : g.poses) {
    json angles = json::object();
    for (const sim::JointAngle& a : p.pose) angles[a.link + "_deg"] = a.deg;
    poses.push_back({{"name", p.name}, {"angles", angles}});
  }
  const auto point_of = [&](int i) { return i < 0 ? json(nullptr) : json(i); };
  return json{{"points", rows},
              {"worst_ratio", num(r.worst_ratio)},
              {"resonant_ratio", num(r.resonant_ratio)},
              {"never_worse", r.never_worse},
              {"wall_s", r.wall_s},
              {"runs", r.runs},
              {"worst_point", point_of(r.worst_point)},
              {"resonant_point", point_of(r.resonant_point)},
              {"max_valve_saturated_fraction", r.max_valve_saturated_fraction},
              {"end_zone_reached", r.end_zone_reached},
              {"reference_pose", g.reference_pose},
              {"poses", poses},
              {"frequency_factors", g.frequency_factors},
              {"grid", g.file},
              {"corner", corner},
              {"jobs", jobs}};
}

int envelope_main(const std::string& plant_path, const std::string& grid_path,
                  const std::string& config_path, const std::string& uncertainty_path,
                  const std::string& corner_name, int jobs, bool as_json,
                  const std::string& png_path, const std::string& font_path) {
  sim::PlantConfig plant = sim::load_plant(plant_path);
  const sim::EnvelopeGrid grid = sim::load_envelope_grid(grid_path);
  sim::EnvelopeOptions eo;
  eo.run.config_path = config_path;
  eo.jobs = jobs > 0 ? jobs : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  std::string corner = "nominal";
  if (!uncertainty_path.empty() || !corner_name.empty()) {
    if (uncertainty_path.empty() || corner_name.empty()) {
      std::fprintf(stderr, "boomdamp-sim envelope: --uncertainty and --corner go together\n");
      return 2;
    }
    const sim::UncertaintySet set = sim::load_uncertainty(uncertainty_path);
    const std::vector<sim::Corner> design = sim::corner_design(set);
    const auto it = std::find_if(design.begin(), design.end(),
                                 [&](const sim::Corner& c) { return c.name == corner_name; });
    if (it == design.end()) {
      std::fprintf(stderr, "boomdamp-sim envelope: %s has no corner \"%s\" (see `corners`)\n",
                   uncertainty_path.c_str(), corner_name.c_str());
      return 2;
    }
    sim::apply_corner(set, *it, plant, eo.run);
    corner = corner_name;
  }
  const sim::EnvelopeResult r = sim::run_envelope(plant, grid, eo);
  if (!png_path.empty()) {
    sim::write_envelope_png(r, grid,
                            "Pumping envelope: " + plant.name + " (" + corner + "), " +
                                std::to_string(r.runs) + " points, damping off and on",
                            font_path, png_path);
  }
  if (as_json) {
    std::cout << envelope_json(r, grid, corner, eo.jobs).dump(2) << "\n";
    return 0;
  }
  std::printf("%-12s %-5s %6s %8s %8s %10s %10s %7s %5s %s\n", "pose", "line", "f/f1", "f_Hz",
              "m3/h", "off_m", "on_m", "ratio", "sat%", "notes");
  for (const sim::EnvelopePoint& p : r.points) {
    std::string notes = p.error;
    if (p.end_zone_reached) notes += " end zone";
    for (const std::string& f : p.faults_on) notes += " on:" + f;
    for (const std::string& f : p.faults_off) notes += " off:" + f;
    if (!p.reachable || !p.error.empty()) {
      std::printf("%-12s %-5s %6.2f %8.3f %8.0f %10s %10s %7s %5s %s\n", p.pose.c_str(),
                  p.filled ? "full" : "empty", p.frequency_factor, p.stroke_frequency_hz,
                  p.rate_m3_h, "-", "-", "-", "-", notes.c_str());
      continue;
    }
    std::printf("%-12s %-5s %6.2f %8.3f %8.0f %10.4f %10.4f %7.2f %5.1f %s\n", p.pose.c_str(),
                p.filled ? "full" : "empty", p.frequency_factor, p.stroke_frequency_hz, p.rate_m3_h,
                p.tip_rms_off_m, p.tip_rms_on_m, p.ratio, 100 * p.valve_saturated_fraction,
                notes.c_str());
  }
  std::printf(
      "%d points run in %.1f s (%d jobs); worst ratio %.2f, resonant %.2f, never worse: "
      "%s, valve saturated at most %.2f %%, end zone %s\n",
      r.runs, r.wall_s, eo.jobs, r.worst_ratio, r.resonant_ratio, r.never_worse ? "yes" : "no",
      100 * r.max_valve_saturated_fraction, r.end_zone_reached ? "reached" : "never reached");
  return 0;
}

int corners_main(const std::string& plant_path, const std::string& uncertainty_path,
                 const std::string& config_path, std::vector<std::string> scenario_args, int jobs,
                 bool as_json, bool as_table, const std::vector<std::string>& faults,
                 const std::string& integrator) {
  const auto wall0 = std::chrono::steady_clock::now();
  sim::PlantConfig nominal = sim::load_plant(plant_path);
  if (!integrator.empty()) nominal.integrator = *sim::parse_integrator(integrator);
  const sim::UncertaintySet set = sim::load_uncertainty(uncertainty_path);
  try {
    sim::check_uncertainty(set, nominal);  // a value outside what the plant takes: a bad file
  } catch (const std::invalid_argument& e) {
    throw ConfigError(e.what());
  }
  if (scenario_args.empty()) scenario_args = {"tip-impulse", "tip-shake"};
  std::vector<sim::Scenario> scenarios;
  for (const std::string& a : scenario_args) {
    scenarios.push_back(sim::load_scenario(scenario_path_for(a, plant_path)));
  }
  sim::CornersOptions co;
  co.config_path = config_path;
  co.faults = faults;
  co.jobs = jobs > 0 ? jobs : std::max(1U, std::thread::hardware_concurrency());

  std::vector<sim::Corner> design = sim::corner_design(set);
  std::vector<sim::CornerResult> results = sim::run_corners(nominal, set, scenarios, design, co);
  // The adaptive corner: every parameter at its worse side, unless the design has it already.
  const sim::Corner worst_guess = sim::oat_worst_corner(set, results);
  std::string oat_worst_is = worst_guess.name;
  for (const sim::Corner& c : design) {
    if (c.levels == worst_guess.levels) oat_worst_is = c.name;
  }
  if (oat_worst_is == worst_guess.name) {
    for (sim::CornerResult& r : sim::run_corners(nominal, set, scenarios, {worst_guess}, co)) {
      results.push_back(std::move(r));
    }
  }
  const double wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();

  const sim::CornerResult& nom = results.front();
  json corners = json::array(), worst = json::object(), params = json::array();
  for (const sim::CornerResult& r : results) corners.push_back(corner_json(set, nominal, r));
  // Per figure: the corner where it is worst (a failed run is reported in `errors`, not here).
  std::vector<std::size_t> worst_of(nom.figures.size(), 0);
  std::vector<int> ties_of(nom.figures.size(), 0);
  for (std::size_t f = 0; f < nom.figures.size(); ++f) {
    double best = std::numeric_limits<double>::quiet_NaN();
    for (std::size_t c = 0; c < results.size(); ++c) {
      const double v = results[c].figures[f].value;
      if (std::isnan(v)) continue;
      const bool worse = nom.figures[f].higher_is_worse ? v > best : v < best;
      if (std::isnan(best) || worse) {
        best = v;
        worst_of[f] = c;
      }
    }
    // Corners as bad as the worst (settle times that all ran out at the run's end, say).
    int ties = 0;
    for (std::size_t c = 0; c < results.size(); ++c) {
      const double v = results[c].figures[f].value;
      if (c != worst_of[f] && std::abs(v - best) <= 1e-9 * std::max(1.0, std::abs(best))) ++ties;
    }
    ties_of[f] = ties;
    const double nv = nom.figures[f].value;
    worst[nom.figures[f].key] = {{"corner", results[worst_of[f]].corner.name},
                                 {"as_bad", ties},
                                 {"value", std::isfinite(best) ? json(best) : json(nullptr)},
                                 {"nominal", std::isfinite(nv) ? json(nv) : json(nullptr)},
                                 {"higher_is_worse", nom.figures[f].higher_is_worse}};
  }
  std::vector<std::string> with_faults, with_errors;
  for (const sim::CornerResult& r : results) {
    if (!r.faults.empty()) with_faults.push_back(r.corner.name);
    if (!r.errors.empty()) with_errors.push_back(r.corner.name);
  }
  sim::RunOptions nominal_opt;
  for (const sim::UncertainParameter& p : set.parameters) {
    const std::vector<double> v = sim::parameter_values(p, nominal, nominal_opt);
    const char* kind = p.kind == sim::UncertaintyKind::kDelta      ? "delta"
                       : p.kind == sim::UncertaintyKind::kRelative ? "relative"
                                                                   : "value";
    params.push_back({{"name", p.name},
                      {"kind", kind},
                      {"low", p.low},
                      {"high", p.high},
                      {"nominal", v.size() == 1 ? json(v[0]) : json(v)}});
  }
  const std::size_t k = set.parameters.size();
  const std::size_t ff = design.size() - 1 - 2 * k;
  json scenario_names = json::array();
  for (const sim::Scenario& s : scenarios) scenario_names.push_back(s.name);

  if (as_json) {
    json out{{"plant", plant_path},
             {"uncertainty", uncertainty_path},
             {"config", config_path},
             {"scenarios", scenario_names},
             {"parameters", params},
             {"design",
              {{"nominal", 1},
               {"one_at_a_time", 2 * k},
               {"fractional_factorial", ff},
               {"oat_worst", oat_worst_is},
               {"total", results.size()}}},
             {"corners", corners},
             {"nominal", corners.front()},
             {"worst", worst},
             {"corners_with_faults", with_faults},
             {"corners_with_errors", with_errors},
             {"jobs", co.jobs},
             {"wall_s", wall_s}};
    std::cout << out.dump(2) << "\n";
  }
  if (as_table || !as_json) {
    std::printf("| figure | nominal | worst | worst corner |\n|---|---|---|---|\n");
    std::vector<std::size_t> named;  // worst corners that are not one parameter alone
    for (std::size_t f = 0; f < nom.figures.size(); ++f) {
      const sim::CornerResult& w = results[worst_of[f]];
      const std::string more =
          ties_of[f] > 0 ? " and " + std::to_string(ties_of[f]) + " more" : std::string();
      std::printf("| %s | %s | %s | `%s`%s |\n", nom.figures[f].label.c_str(),
                  fig_text(nom.figures[f]).c_str(), fig_text(w.figures[f]).c_str(),
                  w.corner.name.c_str(), more.c_str());
      if (w.corner.name.find(':') == std::string::npos && w.corner.name != "nominal" &&
          std::find(named.begin(), named.end(), worst_of[f]) == named.end()) {
        named.push_back(worst_of[f]);
      }
    }
    // The faults by name and run, with how many corners raised each.
    std::map<std::string, int> fault_count;
    for (const sim::CornerResult& r : results) {
      std::set<std::string> seen;
      for (const std::string& f : r.faults) {
        if (seen.insert(f).second) ++fault_count[f];
      }
    }
    std::string fl;
    for (const auto& [f, n] : fault_count) {
      fl += (fl.empty() ? "" : "; ") + f + " (" + std::to_string(n) + ")";
    }
    std::string nf;
    for (const std::string& f : nom.faults) nf += (nf.empty() ? "" : "; ") + f;
    std::printf("| corners with a named fault | %s | %zu of %zu | %s |\n",
                nf.empty() ? "none" : nf.c_str(), with_faults.size(), results.size(),
                fl.empty() ? "–" : fl.c_str());
    std::printf("\n");
    for (const std::size_t c : named) {
      std::printf("- `%s`: %s\n", results[c].corner.name.c_str(),
                  corner_settings(set, results[c].corner).c_str());
    }
    if (!with_errors.empty()) {
      std::printf("- runs that failed: %s (see --json `errors`)\n",
                  [&] {
                    std::string s;
                    for (const std::string& n : with_errors) s += (s.empty() ? "" : ", ") + n;
                    return s;
                  }()
                      .c_str());
    }
    std::printf(
        "\n%zu corners (1 nominal, %zu one at a time, %zu fractional factorial, oat-worst%s)"
        " x %zu scenarios, %.0f s wall with %d jobs\n",
        results.size(), 2 * k, ff,
        oat_worst_is == worst_guess.name ? "" : (" = `" + oat_worst_is + "`").c_str(),
        scenarios.size(), wall_s, co.jobs);
  }
  return 0;
}

// `limits`: the realised loop's linear analysis (sim/src/linear.cpp, as in `tune`) on every corner
// of the uncertainty set, over the config's allowed (c, d) box. A corner enters as its plant
// (spool, oil, masses, stiffness: what the analysis models) and as what the controller does not
// know of it: the valve's gain against the nominal's on either side (both are tried, the worse
// counts) and the extra delay. Dead band, null, hysteresis and Coulomb friction are nonlinear and
// not in the analysis: the lockstep corners (`corners`) see those.
struct LimitsCase {
  sim::PlantConfig plant;
  sim::RealisationModel gain_positive, gain_negative;
};

int limits_main(const std::string& plant_path, const std::string& uncertainty_path,
                const std::string& config_path, int jobs, int grid, double margin_1_s, bool as_json,
                bool check) {
  const auto wall0 = std::chrono::steady_clock::now();
  const sim::PlantConfig nominal = sim::load_plant(plant_path);
  if (!nominal.cylinder) throw ConfigError(plant_path + ": the limits need a [cylinder]");
  const sim::UncertaintySet set = sim::load_uncertainty(uncertainty_path);
  try {
    sim::check_uncertainty(set, nominal);
  } catch (const std::invalid_argument& e) {
    throw ConfigError(e.what());
  }
  const boomdamp::daemon::DaemonConfig dc = boomdamp::daemon::load_daemon_config(
      config_path.empty() ? boomdamp::daemon::default_config_path() : config_path);
  const auto& cp = dc.controller;
  sim::RealisationModel base;
  base.loop_rate_hz = dc.loop.rate_hz;
  base.force_filter_hz = cp.force_filter_hz;
  base.integral_gain_1_per_s = cp.integral_gain_1_per_s;
  base.lead_time_s = cp.lead_time_s;
  base.integral_leak_s = cp.integral_leak_s;
  base.position_hold_s = cp.position_hold_s;
  base.position_hold_order = static_cast<int>(cp.position_hold_order + 0.5);
  base.position_hold_damping_ratio = cp.position_hold_damping_ratio;

  const std::vector<sim::Corner> design = sim::corner_design(set);
  std::vector<LimitsCase> cases;
  const sim::ValveCurveConfig& vn = nominal.cylinder->valve_curve;
  for (const sim::Corner& k : design) {
    LimitsCase lc{nominal, base, base};
    sim::RunOptions ro;
    sim::apply_corner(set, k, lc.plant, ro);
    const sim::ValveCurveConfig& v = lc.plant.cylinder->valve_curve;
    lc.gain_positive.valve_gain = v.gain_positive / vn.gain_positive;
    lc.gain_negative.valve_gain = v.gain_negative / vn.gain_negative;
    lc.gain_positive.extra_delay_s = lc.gain_negative.extra_delay_s = ro.extra_delay_ms / 1e3;
    cases.push_back(std::move(lc));
  }
  // max Re(lambda) of the realised loop at (c, d) on one case, the worse valve side, and the
  // frequency of that eigenvalue (0: a real one).
  const auto rightmost = [&](const LimitsCase& lc, double c, double d) {
    std::pair<double, double> best{-1e300, 0};
    for (const sim::RealisationModel* m : {&lc.gain_positive, &lc.gain_negative}) {
      for (const auto& l : sim::analyse_realised(lc.plant, c, d, *m).eigenvalues) {
        if (l.real() > best.first) best = {l.real(), std::abs(l.imag()) / (2 * std::numbers::pi)};
      }
    }
    return best;
  };
  const auto max_real = [&](const LimitsCase& lc, double c, double d) {
    return rightmost(lc, c, d).first;
  };

  // The grid over the allowed box, log-spaced, its edges and corners included; the config's own
  // (c, d) as one more point.
  const int n = std::max(2, grid);
  std::vector<std::pair<double, double>> points;
  const auto logspace = [n](double lo, double hi, int i) {
    return lo * std::pow(hi / lo, static_cast<double>(i) / (n - 1));
  };
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      points.emplace_back(logspace(cp.c_min_N_per_m, cp.c_max_N_per_m, i),
                          logspace(cp.d_min_Ns_per_m, cp.d_max_Ns_per_m, j));
    }
  }
  points.emplace_back(cp.c_N_per_m, cp.d_Ns_per_m);
  // Every (point, case) pair on the worker threads.
  const std::size_t total = points.size() * cases.size();
  std::vector<double> re(total, 0);
  std::atomic<std::size_t> next{0};
  const int threads =
      jobs > 0 ? jobs : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  {
    std::vector<std::jthread> pool;
    for (int t = 0; t < threads; ++t) {
      pool.emplace_back([&] {
        for (std::size_t i = next++; i < total; i = next++) {
          const auto& [c, d] = points[i / cases.size()];
          re[i] = max_real(cases[i % cases.size()], c, d);
        }
      });
    }
  }
  struct Worst {
    double re = -1e300;
    std::size_t k = 0;
  };
  std::vector<Worst> per_point(points.size());
  for (std::size_t i = 0; i < total; ++i) {
    Worst& w = per_point[i / cases.size()];
    if (re[i] > w.re) w = {re[i], i % cases.size()};
  }
  // The stable range of d at each grid c: 16 log-spaced d from a quarter of d_min to d_max, each
  // checked on every corner (stopping at the first unstable one). Too little d reaches the spool
  // and the oil column, too much leaves the boom's structural modes to a loop whose lag makes it
  // slightly active there: the range is bounded on both sides.
  constexpr int kScan = 16;
  const double d_scan_lo = 0.25 * cp.d_min_Ns_per_m, d_scan_hi = cp.d_max_Ns_per_m;
  const auto d_scan = [&](int j) {
    return d_scan_lo * std::pow(d_scan_hi / d_scan_lo, static_cast<double>(j) / (kScan - 1));
  };
  const auto stable_all = [&](double c, double d) {
    for (const LimitsCase& lc : cases) {
      if (max_real(lc, c, d) >= -margin_1_s) return false;
    }
    return true;
  };
  constexpr double kNone = std::numeric_limits<double>::quiet_NaN();
  std::vector<double> d_stable_min(n, kNone), d_stable_max(n, kNone);
  {
    std::vector<std::uint8_t> ok(static_cast<std::size_t>(n) * kScan, 0);
    std::vector<std::jthread> pool;
    std::atomic<int> next_job{0};
    for (int t = 0; t < threads; ++t) {
      pool.emplace_back([&] {
        for (int job = next_job++; job < n * kScan; job = next_job++) {
          const double c = logspace(cp.c_min_N_per_m, cp.c_max_N_per_m, job / kScan);
          ok[static_cast<std::size_t>(job)] = stable_all(c, d_scan(job % kScan)) ? 1 : 0;
        }
      });
    }
    pool.clear();  // joins
    for (int i = 0; i < n; ++i) {
      for (int j = 0; j < kScan; ++j) {
        if (!ok[static_cast<std::size_t>(i * kScan + j)]) continue;
        if (std::isnan(d_stable_min[i])) d_stable_min[i] = d_scan(j);
        d_stable_max[i] = d_scan(j);
      }
    }
  }
  // What the box would need: d_min at least the largest lower end, d_max at most the smallest
  // upper end (NaN where some c has no stable d at all).
  double d_min_needed = 0, d_max_allowed = std::numeric_limits<double>::infinity();
  for (int i = 0; i < n; ++i) {
    if (std::isnan(d_stable_min[i])) {
      d_min_needed = d_max_allowed = kNone;
      break;
    }
    d_min_needed = std::max(d_min_needed, d_stable_min[i]);
    d_max_allowed = std::min(d_max_allowed, d_stable_max[i]);
  }
  const auto num = [](double v) { return std::isfinite(v) ? json(v) : json(nullptr); };

  json pts = json::array();
  std::size_t unstable = 0;
  Worst box_worst;
  std::size_t box_worst_point = 0;
  for (std::size_t p = 0; p < points.size(); ++p) {
    const bool is_config = p + 1 == points.size();
    if (!is_config && per_point[p].re > box_worst.re) {
      box_worst = per_point[p];
      box_worst_point = p;
    }
    if (per_point[p].re >= -margin_1_s) ++unstable;
    pts.push_back({{"c_N_per_m", points[p].first},
                   {"d_Ns_per_m", points[p].second},
                   {"max_real_part_1_s", per_point[p].re},
                   {"worst_corner", design[per_point[p].k].name},
                   {"config", is_config}});
  }
  // The config's own point, corner by corner: what a technician sees as "where and how".
  json config_corners = json::array();
  for (std::size_t k = 0; k < cases.size(); ++k) {
    const auto [r, f] = rightmost(cases[k], cp.c_N_per_m, cp.d_Ns_per_m);
    config_corners.push_back(
        {{"corner", design[k].name}, {"max_real_part_1_s", r}, {"frequency_hz", f}});
  }
  json boundary = json::array();
  for (int i = 0; i < n; ++i) {
    boundary.push_back({{"c_N_per_m", logspace(cp.c_min_N_per_m, cp.c_max_N_per_m, i)},
                        {"d_stable_min_Ns_per_m", num(d_stable_min[i])},
                        {"d_stable_max_Ns_per_m", num(d_stable_max[i])}});
  }
  const bool box_stable = unstable == 0;
  const double wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  const json out{{"corners", cases.size()},
                 {"margin_1_s", margin_1_s},
                 {"c_min_N_per_m", cp.c_min_N_per_m},
                 {"c_max_N_per_m", cp.c_max_N_per_m},
                 {"d_min_Ns_per_m", cp.d_min_Ns_per_m},
                 {"d_max_Ns_per_m", cp.d_max_Ns_per_m},
                 {"allowed_box_stable", box_stable},
                 {"unstable_points", unstable},
                 {"worst",
                  {{"c_N_per_m", points[box_worst_point].first},
                   {"d_Ns_per_m", points[box_worst_point].second},
                   {"max_real_part_1_s", box_worst.re},
                   {"corner", design[box_worst.k].name}}},
                 {"config_point", pts.back()},
                 {"config_corners", config_corners},
                 {"d_min_needed_Ns_per_m", num(d_min_needed)},
                 {"d_max_allowed_Ns_per_m", num(d_max_allowed)},
                 {"boundary", boundary},
                 {"points", pts},
                 {"wall_s", wall_s}};
  if (as_json) {
    std::printf("%s\n", out.dump(2).c_str());
  } else {
    std::printf(
        "%zu corners x %zu (c, d) points (%d x %d over the allowed box + the config's), "
        "%.1f s\n",
        cases.size(), points.size(), n, n, wall_s);
    std::printf(
        "allowed box  c %.3g..%.3g N/m, d %.3g..%.3g N*s/m: %s (%zu points with max Re >= "
        "-%.3g 1/s)\n",
        cp.c_min_N_per_m, cp.c_max_N_per_m, cp.d_min_Ns_per_m, cp.d_max_Ns_per_m,
        box_stable ? "stable on every corner" : "NOT stable on every corner", unstable, margin_1_s);
    std::printf("worst point  c %.3g, d %.3g: max Re %.3g 1/s on %s\n",
                points[box_worst_point].first, points[box_worst_point].second, box_worst.re,
                design[box_worst.k].name.c_str());
    std::printf("config point c %.3g, d %.3g: max Re %.3g 1/s on %s\n", cp.c_N_per_m, cp.d_Ns_per_m,
                per_point.back().re, design[per_point.back().k].name.c_str());
    std::printf("d stable on every corner, per c (16 d from %.3g to %.3g):\n", d_scan_lo,
                d_scan_hi);
    for (int i = 0; i < n; ++i) {
      if (std::isnan(d_stable_min[i])) {
        std::printf("  c %.3g N/m: none\n", logspace(cp.c_min_N_per_m, cp.c_max_N_per_m, i));
      } else {
        std::printf("  c %.3g N/m: d %.3g..%.3g N*s/m\n",
                    logspace(cp.c_min_N_per_m, cp.c_max_N_per_m, i), d_stable_min[i],
                    d_stable_max[i]);
      }
    }
    if (std::isnan(d_min_needed)) {
      std::printf("no d range is stable on every corner at every c of the box\n");
    } else {
      std::printf("the box needs d_min >= %.3g and d_max <= %.3g N*s/m (config %.3g..%.3g)\n",
                  d_min_needed, d_max_allowed, cp.d_min_Ns_per_m, cp.d_max_Ns_per_m);
    }
  }
  return check && !box_stable ? 1 : 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"boomdamp-sim: flexible concrete-pump boom with the C-joint cylinder"};
  app.require_subcommand(1);

  std::string plant_path, scenario_path, config_path, csv_path, damping = "off";
  std::optional<double> c, d;
  double extra_delay_ms = 0;
  std::vector<std::string> run_faults;
  bool as_json = false;
  std::string pose_arg;  // --pose A=40,B=-20,C=0,D=-10 (issue 15)
  const char* pose_help = "Joint angles LINK=DEG,... over the files' [pose] (A=40,B=-20,C=0,D=-10)";

  CLI::App* modes = app.add_subcommand("modes", "Linear modes at the plant file's pose");
  modes->add_option("--plant", plant_path, "Plant TOML file")->required();
  modes->add_option("--c", c, "Ideal spring stiffness at C (N/m); needs --d");
  modes->add_option("--d", d, "Ideal damping at C (N*s/m); needs --c");
  modes->add_flag("--json", as_json, "Print JSON");
  modes->add_option("--pose", pose_arg, pose_help);

  CLI::App* run = app.add_subcommand("run", "Run a scenario in lockstep");
  run->add_option("--plant", plant_path, "Plant TOML file")->required();
  run->add_option("--scenario", scenario_path, "Scenario TOML file")->required();
  run->add_option("--damping", damping,
                  "on (the daemon's control code) | off (valve closed) | ideal (the passive "
                  "element of eq. 7, perfect velocity tracking: the limit)")
      ->check(CLI::IsMember({"on", "off", "ideal"}));
  run->add_option("--c", c, "Spring stiffness c (N/m), overrides the config");
  run->add_option("--d", d, "Damping d (N*s/m), overrides the config");
  run->add_option("--config", config_path, "boomdampd config (controller parameters)");
  run->add_option("--extra-delay-ms", extra_delay_ms,
                  "Sensor-to-valve delay beyond the live loop's (lock: lag + 0.3 ms; free-running: "
                  "one period)")
      ->check(CLI::NonNegativeNumber);
  run->add_option("--fault", run_faults,
                  "A fault of the machine's CAN node, as `serve --fault` (drop:cyl_state@5+0.1); "
                  "repeatable");
  std::string integrator;
  const char* integrator_help =
      "Over the plant file's `integrator`: rk4 (the reference and default: classical RK4 at "
      "time_step_s) | multirate (the fast one: linearly implicit Rosenbrock-W, ROS2, at "
      "fast_step_s; sim/src/plant.cpp)";
  run->add_option("--integrator", integrator, integrator_help)
      ->check(CLI::IsMember({"rk4", "multirate"}));
  run->add_option("--csv", csv_path, "Write the time series to this CSV file");
  run->add_flag("--json", as_json, "Print JSON");
  run->add_option("--pose", pose_arg, pose_help);

  CLI::App* tune = app.add_subcommand(
      "tune", "Best passive spring-damper at C: (c, d) maximising the slowest decay rate");
  tune->add_option("--plant", plant_path, "Plant TOML file")->required();
  tune->add_option("--config", config_path,
                   "boomdampd config (loop rate, filters) for the realised loop");
  tune->add_flag("--json", as_json, "Print JSON");
  tune->add_option("--pose", pose_arg, pose_help);
  bool tune_schedule = false;
  std::string schedule_grid_path;
  int tune_jobs = 0;
  tune->add_flag("--schedule", tune_schedule,
                 "Pose-scheduled c, d: the realised optimum inside the config's [limits] at every "
                 "pose and fill of --grid, printed as the config's [schedule] table");
  tune->add_option("--grid", schedule_grid_path,
                   "Envelope grid whose poses and line states the schedule covers (--schedule)");
  tune->add_option("--jobs", tune_jobs, "Threads for --schedule (default: all cores)")
      ->check(CLI::NonNegativeNumber);
  bool schedule_full_box = false;
  tune->add_flag("--below-fixed-d", schedule_full_box,
                 "--schedule: let d go down to [limits] d_min (default: not below the config's "
                 "fixed d, which the uncertainty set's acceptance runs hold; below it the "
                 "nonlinear loop limit-cycles although the linear one is stable)");

  std::string uncertainty_path;
  std::vector<std::string> corner_scenarios;
  std::vector<std::string> corner_faults;
  int jobs = 0;
  bool as_table = false;
  CLI::App* corners = app.add_subcommand(
      "corners", "The README's scenarios on the corners of an uncertainty set, damping off and on");
  corners->add_option("--plant", plant_path, "Plant TOML file (the nominal)")->required();
  corners
      ->add_option("--uncertainty", uncertainty_path,
                   "Uncertainty set (assets/plants/uncertainty.toml documents the format)")
      ->required();
  corners->add_option("--config", config_path, "boomdampd config (controller parameters)");
  corners->add_option("--scenario", corner_scenarios,
                      "Scenario file, or a name in the scenarios directory beside the plant's; "
                      "repeatable (default: tip-impulse and tip-shake)");
  corners->add_option("--fault", corner_faults,
                      "A fault of the machine's CAN node in the runs with damping on, as `serve "
                      "--fault` (freeze:force@0.5: the strain gauges lost); repeatable");
  corners->add_option("--jobs", jobs, "Runs in parallel (threads; default: all cores)")
      ->check(CLI::NonNegativeNumber);
  corners->add_option("--integrator", integrator, integrator_help)
      ->check(CLI::IsMember({"rk4", "multirate"}));
  corners->add_flag("--json", as_json, "Print JSON");
  corners->add_flag("--table", as_table,
                    "Print the Markdown table: nominal beside the worst corner");

  int grid = 5;
  double margin_1_s = 0.0;
  bool check = false;
  CLI::App* limits = app.add_subcommand(
      "limits",
      "The realised loop's stability over the uncertainty set's corners and the config's allowed "
      "(c, d) box: where d_min and c_max must lie");
  limits->add_option("--plant", plant_path, "Plant TOML file (the nominal)")->required();
  limits
      ->add_option("--uncertainty", uncertainty_path,
                   "Uncertainty set (assets/plants/uncertainty.toml documents the format)")
      ->required();
  limits->add_option("--config", config_path, "boomdampd config (its [limits], its loop)");
  limits->add_option("--grid", grid, "Points per axis of the (c, d) grid over the box (default 5)")
      ->check(CLI::Range(2, 50));
  limits
      ->add_option("--margin", margin_1_s,
                   "Stable means max Re(lambda) below minus this (1/s; default 0)")
      ->check(CLI::NonNegativeNumber);
  limits->add_option("--jobs", jobs, "Threads (default: all cores)")->check(CLI::NonNegativeNumber);
  limits->add_flag("--json", as_json, "Print JSON");
  limits->add_flag("--check", check, "Exit 1 if an allowed (c, d) is not stable on every corner");

  bool skip_valve = false, skip_boom = false, pulse_from_config = false;
  std::vector<std::string> commission_faults;
  std::optional<double> release_at_s;
  CLI::App* commission = app.add_subcommand(
      "commission",
      "The commissioning procedure (the daemon's test signals and analysis, in lockstep): the "
      "valve measured, the boom identified, c and d suggested");
  commission->add_option("--plant", plant_path, "Plant TOML file (the machine)")->required();
  commission->add_option("--config", config_path, "boomdampd config (what the daemon knows)");
  commission->add_option("--pose", pose_arg, pose_help);
  commission->add_flag("--no-valve", skip_valve, "Skip the valve characterisation");
  commission->add_flag("--no-boom", skip_boom, "Skip the boom identification and the suggestion");
  commission->add_flag("--pulse-from-config", pulse_from_config,
                       "The boom test's pulses from the config's valve curve, not the measured");
  commission->add_option("--fault", commission_faults,
                         "A fault of the machine's CAN node, as `serve --fault`; repeatable");
  commission->add_option("--release-at", release_at_s,
                         "The technician lets go of the hold-to-run control at this time (s)");
  commission->add_option("--uncertainty", uncertainty_path,
                         "Run on every corner of this uncertainty set: measured against the truth, "
                         "the suggestion's knock against tune's optimum's");
  commission->add_option("--jobs", jobs, "Corners in parallel (threads; default: all cores)")
      ->check(CLI::NonNegativeNumber);
  commission->add_option("--csv", csv_path, "Write every cycle of the tests to this CSV file");
  std::string commission_db;
  commission->add_option("--db", commission_db,
                         "Append the tests to this session store as the daemon keeps them (one "
                         "session; `boomdamp-hmi report --commissioning` draws it)");
  commission->add_flag("--json", as_json, "Print JSON");
  bool commission_schedule = false;
  std::string commission_grid;
  commission->add_flag("--schedule", commission_schedule,
                       "The procedure at every pose and fill of --grid, its suggestions printed as "
                       "the config's [schedule] table (as `boomdampctl commission point` pose by "
                       "pose); --jobs threads");
  commission->add_option("--grid", commission_grid,
                         "Envelope grid whose poses and line states --schedule commissions");

  std::string grid_path, png_path, corner_name;
  std::string font_path = std::string(BOOMDAMP_FONT_DIR) + "/DejaVuSans.ttf";
  CLI::App* envelope = app.add_subcommand(
      "envelope",
      "The pumping envelope: poses x stroke frequencies through the first mode x line empty and "
      "full, damping off and on (tip RMS off/on per point)");
  envelope->add_option("--plant", plant_path, "Plant TOML file (with a [pipeline])")->required();
  envelope
      ->add_option("--grid", grid_path,
                   "Envelope grid (assets/envelope/default.toml documents the format)")
      ->required();
  envelope->add_option("--config", config_path, "boomdampd config (controller parameters)");
  envelope->add_option("--uncertainty", uncertainty_path,
                       "Uncertainty set whose --corner the plant is taken at");
  envelope->add_option("--corner", corner_name,
                       "A corner of --uncertainty by name (nominal, friction_N:high, ff07, ...)");
  envelope->add_option("--jobs", jobs, "Runs in parallel (threads; default: all cores)")
      ->check(CLI::NonNegativeNumber);
  envelope->add_option("--png", png_path, "Write the heatmap of the ratio to this PNG file");
  envelope->add_option("--font", font_path, "TrueType font for the PNG (default: DejaVu Sans)");
  envelope->add_flag("--json", as_json, "Print JSON");

  boomdamp::sim::serve::ServeOptions serve_opts;
  CLI::App* serve = boomdamp::sim::serve::add_serve_subcommand(app, serve_opts);

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "boomdamp-sim: %s (see --help)\n", e.what());
    return 2;
  }
  // serve loads its own files and reports its own errors (sim/serve/serve.hpp).
  if (serve->parsed()) return boomdamp::sim::serve::serve_main(serve_opts);

  try {
    if (limits->parsed()) {
      return limits_main(plant_path, uncertainty_path, config_path, jobs, grid, margin_1_s, as_json,
                         check);
    }
    if (envelope->parsed()) {
      return envelope_main(plant_path, grid_path, config_path, uncertainty_path, corner_name, jobs,
                           as_json, png_path, font_path);
    }
    if (commission->parsed() && !uncertainty_path.empty()) {
      return commission_corners_main(plant_path, uncertainty_path, config_path, jobs, as_json);
    }
    if (corners->parsed()) {
      return corners_main(plant_path, uncertainty_path, config_path, corner_scenarios, jobs,
                          as_json, as_table, corner_faults, integrator);
    }
    sim::PlantConfig plant = sim::load_plant(plant_path);
    if (!integrator.empty()) plant.integrator = *sim::parse_integrator(integrator);
    const sim::Pose pose = pose_arg.empty() ? sim::Pose{} : sim::parse_pose_arg(pose_arg);
    if (!run->parsed()) sim::apply_pose(plant, pose, "--pose");  // run: over the scenario's
    json out;
    if (modes->parsed()) {
      if (c.has_value() != d.has_value()) {
        std::fprintf(stderr, "boomdamp-sim: --c and --d go together\n");
        return 2;
      }
      if (c && (*c <= 0 || *d <= 0)) {
        std::fprintf(stderr, "boomdamp-sim: --c and --d must be > 0\n");
        return 2;
      }
      out = modes_json(c ? sim::analyse_spring_damper(plant, *c, *d) : sim::analyse_blocked(plant));
    } else if (commission->parsed() && commission_schedule) {
      if (commission_grid.empty())
        throw std::invalid_argument("commission --schedule needs --grid");
      sim::CommissionScheduleOptions so;
      so.config_path = config_path;
      so.jobs =
          jobs > 0 ? jobs : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
      const sim::EnvelopeGrid g = sim::load_envelope_grid(commission_grid);
      const std::vector<sim::SchedulePointResult> pts = sim::commission_schedule(plant, g, so);
      const std::string how = "boomdamp-sim commission --schedule --plant " + plant_path +
                              " --grid " + commission_grid +
                              (config_path.empty() ? std::string() : " --config " + config_path);
      if (!as_json) {
        std::fputs(sim::schedule_toml(pts, how, sim::ScheduleMethod::kCommissioned).c_str(),
                   stdout);
        return 0;
      }
      out = schedule_json(pts, how, sim::ScheduleMethod::kCommissioned,
                          [](const sim::SchedulePointResult& p, json& row) {
                            row["outcome"] = p.outcome;
                            row["identified_frequencies_hz"] = p.modes_hz;
                            row["predicted_settle_s"] = p.settle_estimate_s;
                          });
    } else if (commission->parsed()) {
      sim::CommissionOptions copt;
      copt.config_path = config_path;
      copt.valve = !skip_valve;
      copt.boom = !skip_boom;
      copt.pulse_from_measured_valve = !pulse_from_config;
      copt.faults = commission_faults;
      copt.release_at_s = release_at_s;
      copt.csv_path = csv_path;
      const sim::CommissionResult res = sim::run_commission(plant, copt);
      if (!commission_db.empty()) write_commission_db(commission_db, plant_path, config_path, res);
      out = commission_json(res);
    } else if (tune->parsed() && tune_schedule) {
      if (schedule_grid_path.empty()) throw std::invalid_argument("tune --schedule needs --grid");
      const boomdamp::daemon::DaemonConfig dc = boomdamp::daemon::load_daemon_config(
          config_path.empty() ? boomdamp::daemon::default_config_path() : config_path);
      sim::ScheduleTuneOptions so;
      so.loop.loop_rate_hz = dc.loop.rate_hz;
      so.loop.force_filter_hz = dc.controller.force_filter_hz;
      so.loop.integral_gain_1_per_s = dc.controller.integral_gain_1_per_s;
      so.loop.lead_time_s = dc.controller.lead_time_s;
      so.loop.integral_leak_s = dc.controller.integral_leak_s;
      so.c_min_N_per_m = dc.controller.c_min_N_per_m;
      so.c_max_N_per_m = dc.controller.c_max_N_per_m;
      so.d_min_Ns_per_m = schedule_full_box
                              ? dc.controller.d_min_Ns_per_m
                              : std::max(dc.controller.d_min_Ns_per_m, dc.controller.d_Ns_per_m);
      so.d_max_Ns_per_m = dc.controller.d_max_Ns_per_m;
      so.fixed_c_N_per_m = dc.controller.c_N_per_m;
      so.fixed_d_Ns_per_m = dc.controller.d_Ns_per_m;
      so.jobs = tune_jobs > 0 ? tune_jobs
                              : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
      const sim::EnvelopeGrid g = sim::load_envelope_grid(schedule_grid_path);
      const std::vector<sim::SchedulePointResult> pts = sim::tune_schedule(plant, g, so);
      const std::string how = "boomdamp-sim tune --schedule --plant " + plant_path + " --grid " +
                              schedule_grid_path +
                              (config_path.empty() ? std::string() : " --config " + config_path) +
                              (schedule_full_box ? " --below-fixed-d" : "");
      if (!as_json) {
        std::fputs(sim::schedule_toml(pts, how, sim::ScheduleMethod::kModel).c_str(), stdout);
        return 0;
      }
      out = schedule_json(pts, how, sim::ScheduleMethod::kModel,
                          [](const sim::SchedulePointResult& p, json& row) {
                            row["first_mode_hz"] = p.first_mode_hz;
                            row["settle_estimate_s"] = p.settle_estimate_s;
                            row["fixed_settle_estimate_s"] = p.fixed_settle_estimate_s;
                            row["fixed_stable"] = p.fixed_stable;
                          });
    } else if (tune->parsed()) {
      const sim::TuneResult t = sim::tune_spring_damper(plant);
      const sim::ModalResult blocked = sim::analyse_blocked(plant);
      const boomdamp::daemon::DaemonConfig dc = boomdamp::daemon::load_daemon_config(
          config_path.empty() ? boomdamp::daemon::default_config_path() : config_path);
      sim::RealisationModel loop;
      loop.loop_rate_hz = dc.loop.rate_hz;
      loop.force_filter_hz = dc.controller.force_filter_hz;
      loop.integral_gain_1_per_s = dc.controller.integral_gain_1_per_s;
      loop.lead_time_s = dc.controller.lead_time_s;
      loop.integral_leak_s = dc.controller.integral_leak_s;
      const sim::TuneResult real = sim::tune_realised(plant, loop);
      const sim::ModalResult real_at_ideal =
          sim::analyse_realised(plant, t.c_N_per_m, t.d_Ns_per_m, loop);
      // The config's c, d with the position hold in the loop: still stable, the oscillatory
      // modes' decay (what a knock sees) beside the hold's own slow real poles.
      sim::RealisationModel held_loop = loop;
      held_loop.position_hold_s = dc.controller.position_hold_s;
      held_loop.position_hold_order = static_cast<int>(dc.controller.position_hold_order + 0.5);
      held_loop.position_hold_damping_ratio = dc.controller.position_hold_damping_ratio;
      const double c_cfg = dc.controller.c_N_per_m, d_cfg = dc.controller.d_Ns_per_m;
      const sim::ModalResult with_hold = sim::analyse_realised(plant, c_cfg, d_cfg, held_loop);
      const sim::ModalResult without_hold = sim::analyse_realised(plant, c_cfg, d_cfg, loop);
      const auto oscillatory_decay = [](const sim::ModalResult& m) {
        double s = 1e300;
        for (const auto& l : m.eigenvalues) {
          const double f = std::abs(l.imag()) / (2 * std::numbers::pi);
          if (f > 0.05 && f < 10.0) s = std::min(s, -l.real());
        }
        return s;
      };
      std::vector<double> hold_rates;
      for (const auto& l : with_hold.eigenvalues) {
        if (std::abs(l.imag()) < 1e-6 && std::abs(l) < 2.0 && std::abs(l) > 1e-2) {
          hold_rates.push_back(-l.real());
        }
      }
      std::sort(hold_rates.begin(), hold_rates.end());
      out = json{{"c_N_per_m", t.c_N_per_m},
                 {"d_Ns_per_m", t.d_Ns_per_m},
                 {"optimum_damping_ratio", t.modes.dominant_damping_ratio},
                 {"slowest_decay_rate_1_s", t.modes.slowest_decay_rate_1_s},
                 {"settle_time_estimate_s", t.settle_time_estimate_s},
                 {"frequencies_hz", t.modes.frequencies_hz},
                 {"damping_ratios", t.modes.damping_ratios},
                 {"blocked_frequencies_hz", blocked.frequencies_hz},
                 {"blocked_damping_ratios", blocked.damping_ratios},
                 {"realised",
                  {{"c_N_per_m", real.c_N_per_m},
                   {"d_Ns_per_m", real.d_Ns_per_m},
                   {"slowest_decay_rate_1_s", real.modes.slowest_decay_rate_1_s},
                   {"settle_time_estimate_s", real.settle_time_estimate_s},
                   {"dominant_damping_ratio", real.modes.dominant_damping_ratio},
                   {"max_real_part_1_s", real.modes.max_real_part_1_s},
                   {"at_ideal_optimum_decay_rate_1_s", real_at_ideal.slowest_decay_rate_1_s}}},
                 {"position_hold",
                  {{"position_hold_s", held_loop.position_hold_s},
                   {"c_N_per_m", c_cfg},
                   {"d_Ns_per_m", d_cfg},
                   {"position_hold_order", held_loop.position_hold_order},
                   {"passive_above_hz", passive_above_hz(held_loop, c_cfg, d_cfg)},
                   {"max_real_part_1_s", with_hold.max_real_part_1_s},
                   {"oscillatory_decay_rate_1_s", oscillatory_decay(with_hold)},
                   {"oscillatory_decay_rate_without_hold_1_s", oscillatory_decay(without_hold)},
                   {"hold_rates_1_s", hold_rates}}}};
    } else {
      sim::Scenario scenario = sim::load_scenario(scenario_path);
      scenario.pose = sim::merge_pose(scenario.pose, pose);
      sim::RunOptions opt;
      opt.damping = damping == "on";
      opt.ideal = damping == "ideal";
      opt.c_N_per_m = c;
      opt.d_Ns_per_m = d;
      opt.config_path = config_path;
      opt.csv_path = csv_path;
      opt.extra_delay_ms = extra_delay_ms;
      opt.faults = run_faults;
      out = run_json(sim::run_lockstep(plant, scenario, opt));
    }
    if (as_json) {
      std::cout << out.dump(2) << "\n";
    } else {
      print_table(out);
    }
  } catch (const ConfigError& e) {
    std::fprintf(stderr, "boomdamp-sim: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "boomdamp-sim: %s\n", e.what());
    return 1;
  }
  return 0;
}
