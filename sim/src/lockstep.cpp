#include "boomdamp/sim/lockstep.hpp"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <deque>
#include <fstream>
#include <limits>
#include <memory>
#include <optional>
#include <stdexcept>

#include "boomdamp/bus/bus.hpp"
#include "boomdamp/can/codec.hpp"
#include "boomdamp/control/controller.hpp"
#include "boomdamp/daemon/config.hpp"
#include "boomdamp/loop/daemon_loop.hpp"
#include "boomdamp/safety/fault.hpp"
#include "boomdamp/sim/linear.hpp"
#include "boomdamp/sim/plant.hpp"
#include "boomdamp/sim/sensors.hpp"
#include "serve/plant_node.hpp"
#include "truck_loop.hpp"

namespace boomdamp::sim {
namespace {

// The sensor values as the daemon receives them: through the DBC's scaling and quantisation.
control::Measurements over_can(const SensorReadings& s, uint8_t counter) {
  can::CylState cyl{s.piston_position_m, s.rod_force_N};
  can::CylPressures pr{s.supply_pressure_Pa, s.pressure_A_Pa, s.pressure_B_Pa};
  const can::Frame f1 = can::encode(cyl, counter), f2 = can::encode(pr, counter);
  can::CylState cyl_rx{};
  can::CylPressures pr_rx{};
  if (can::decode(f1, cyl_rx) != can::DecodeStatus::kOk ||
      can::decode(f2, pr_rx) != can::DecodeStatus::kOk) {
    throw std::logic_error("lockstep: own sensor frames failed to decode");
  }
  return {cyl_rx.rod_force_N, cyl_rx.piston_position_m, pr_rx.supply_pressure_Pa,
          pr_rx.pressure_a_Pa, pr_rx.pressure_b_Pa};
}

PlantInputs valve_over_can(const control::Output& out, uint8_t counter) {
  can::ValveCmd cmd{static_cast<uint8_t>(out.valve_enable ? 1 : 0), out.valve_command};
  can::ValveCmd rx{};
  if (can::decode(can::encode(cmd, counter), rx) != can::DecodeStatus::kOk) {
    throw std::logic_error("lockstep: own valve frame failed to decode");
  }
  PlantInputs in;
  in.valve_enable = rx.valve_enable != 0;
  in.valve_command = rx.valve_command;
  return in;
}

}  // namespace

RunResult run_lockstep(const PlantConfig& file_config, const Scenario& sc, const RunOptions& opt) {
  // The scenario's [pose] over the plant file's (no pose: the plant as given, bit for bit).
  PlantConfig posed;
  if (!sc.pose.empty()) {
    posed = file_config;
    apply_pose(posed, sc.pose, sc.file);
  }
  const PlantConfig& config = sc.pose.empty() ? file_config : posed;
  if (!config.cylinder) throw std::invalid_argument(config.file + ": a run needs a [cylinder]");
  daemon::DaemonConfig dcfg = daemon::load_daemon_config(
      opt.config_path.empty() ? daemon::default_config_path() : opt.config_path);
  control::ControllerParams params = dcfg.controller;
  if (opt.c_N_per_m) params.c_N_per_m = *opt.c_N_per_m;
  if (opt.d_Ns_per_m) params.d_Ns_per_m = *opt.d_Ns_per_m;
  if (opt.valve_hysteresis) params.valve_hysteresis = *opt.valve_hysteresis;
  // A designer's --c/--d may lie outside the operator's limits: the limits widen to take them
  // (the table's own ranges still hold), so that the daemon's cycle runs what was asked for.
  params.c_min_N_per_m = std::min(params.c_min_N_per_m, params.c_N_per_m);
  params.c_max_N_per_m = std::max(params.c_max_N_per_m, params.c_N_per_m);
  params.d_min_Ns_per_m = std::min(params.d_min_Ns_per_m, params.d_Ns_per_m);
  params.d_max_Ns_per_m = std::max(params.d_max_Ns_per_m, params.d_Ns_per_m);
  if (const std::string bad = control::validate(params); !bad.empty()) {
    throw std::invalid_argument("run: " + bad);
  }
  dcfg.controller = params;
  control::DampingController controller(params);
  if (opt.extra_delay_ms < 0 || !std::isfinite(opt.extra_delay_ms)) {
    throw std::invalid_argument("run: --extra-delay-ms must be >= 0");
  }

  const std::vector<Excitation>& exs = sc.excitations;
  const double ex_start_s = sc.excitation_start_s(), ex_end_s = sc.excitation_end_s();
  PlantOptions popt;
  popt.bench = sc.on_bench();
  if (opt.ideal) {
    if (popt.bench) throw std::invalid_argument("the ideal element needs the boom, not the bench");
    const Truth t0 = Plant(config).truth();
    popt.ideal = IdealElement{params.c_N_per_m, params.d_Ns_per_m,
                              t0.piston_position_m + t0.rod_force_N / params.c_N_per_m};
  }
  // The law alone (bench, ideal element) steps a plant of its own; the truck's loop has its node's.
  std::optional<Plant> plant;
  if (popt.bench || opt.ideal) plant.emplace(config, popt);
  Sensors sensors(config.sensors);

  RunResult res;
  res.loop_rate_hz = dcfg.loop.rate_hz;
  // A shake of frequency 0 runs at the first mode with C blocked; the figure reported is the
  // first shake's.
  double first_mode_hz = 0;
  const auto shake = std::find_if(exs.begin(), exs.end(), [](const Excitation& e) {
    return e.kind == ExcitationKind::kTipShake;
  });
  if (needs_first_mode(exs)) first_mode_hz = analyse_blocked(config).frequencies_hz.at(0);
  for (const Excitation& e : exs) {
    if (e.kind != ExcitationKind::kPumping) continue;
    // Checks the stroke against its switch and ramps before the run (throws).
    const double T = pump_stroke_period_s(e, first_mode_hz);
    if (res.stroke_frequency_hz == 0) res.stroke_frequency_hz = 1 / T;
  }
  if (shake != exs.end()) {
    res.shake_frequency_hz = shake->frequency_hz > 0 ? shake->frequency_hz : first_mode_hz;
  }
  const double dt = 1.0 / res.loop_rate_hz;
  const long steps = std::lround(sc.duration_s / dt);
  // The boom's runs go through the truck's loop; the bench (a valve on a test rig) and the ideal
  // element (no valve at all) stay with the law alone.
  std::unique_ptr<TruckLoop> truck;
  if (!opt.faults.empty() && (popt.bench || opt.ideal)) {
    throw std::invalid_argument("run: --fault needs the boom and the daemon's cycle (off or on)");
  }
  if (!popt.bench && !opt.ideal) {
    truck = std::make_unique<TruckLoop>(config, dcfg, exs, first_mode_hz,
                                        lockstep_delay_ns(dcfg, opt.extra_delay_ms), opt.faults);
    res.daemon_cycle = true;
    res.valve_delay_ms = truck->delay_ms();
  }

  std::ofstream csv;
  if (!opt.csv_path.empty()) {
    csv.open(opt.csv_path);
    if (!csv) throw std::runtime_error("cannot write " + opt.csv_path);
    csv << "t_s,tip_force_N,rod_force_N,rod_force_sensor_N,piston_position_m,"
           "piston_velocity_m_s,v_set_m_s,valve_command,spool,p_A_Pa,p_B_Pa,tip_z_m,"
           "energy_J,damping,concrete_pressure_Pa\n";
  }
  std::vector<double> ts, fs, zs, us;
  std::vector<bool> actives;
  ts.reserve(steps + 1);
  fs.reserve(steps + 1);
  zs.reserve(steps + 1);
  us.reserve(steps + 1);
  actives.reserve(steps + 1);

  control::Commands cmd;
  cmd.damping_on = opt.damping && !opt.ideal;
  size_t next_event = 0;
  double energy_min = 0;
  bool energy_started = false;
  double verr_sq = 0;
  double piston_min = std::numeric_limits<double>::infinity();
  double piston_max = -std::numeric_limits<double>::infinity();
  long verr_n = 0;
  // Engage/disengage at rest: the tip's excursion in the 10 s after each switch.
  double switch_time = -1, switch_tip = 0;
  bool switch_at_rest = false;
  double switch_window_end = sc.duration_s;
  bool was_active = false;
  control::Output prev_out;
  double y0_engaged = 0, spring_engaged = 0, energy_at_end = 0;
  if (opt.damping) {
    switch_time = 0;
    switch_at_rest = exs.empty() || ex_start_s > 10;
    if (!sc.events.empty()) switch_window_end = sc.events.front().time_s;
  }
  const bool quiet_excitation = exs.empty();

  const auto wall0 = std::chrono::steady_clock::now();
  for (long k = 0; k <= steps; ++k) {
    const double t = k * dt;
    while (next_event < sc.events.size() && sc.events[next_event].time_s <= t + 1e-9) {
      const ScenarioEvent& e = sc.events[next_event++];
      if (e.action == ActionKind::kJog) {
        cmd.jog_rate_m_s = e.rate_m_s;
        continue;
      }
      const bool on = e.action == ActionKind::kDampingOn;
      if (on != cmd.damping_on) {
        cmd.damping_on = on;
        switch_time = t;
        switch_tip = truck ? truck->truth().tip_z_m : plant->truth().tip_z_m;
        switch_at_rest = quiet_excitation || t < ex_start_s || t > ex_end_s + 60;
        // Only until the operator does something else (a jog is meant to move the tip).
        switch_window_end =
            next_event < sc.events.size() ? sc.events[next_event].time_s : sc.duration_s;
      }
    }
    // This period: the truth the sensors sampled at t, the law's output from that sample, and
    // the command the valve holds (the truck's loop: from the previous sample; the law alone:
    // this one, applied at once).
    Truth tr;
    control::Output out;
    PlantInputs next;
    double sensed_force_N = 0;
    std::optional<double> bench_force;
    if (truck) {
      truck->period(cmd.damping_on, cmd.jog_rate_m_s);
      tr = truck->truth();
      out = truck->output();
      next = truck->node().inputs();
      sensed_force_N = truck->node().sensors().readings().rod_force_N;
    } else {
      tr = plant->truth();
      if (popt.bench) bench_force = bench_force_N(exs, t);
      sensors.update(t, tr, bench_force);
      const auto counter = static_cast<uint8_t>(k & 0xF);
      const control::Measurements meas = over_can(sensors.readings(), counter);
      out = controller.step(meas, cmd, dt);
      // As the valve receives it (through the DBC's quantisation): what its dead band sees.
      next = valve_over_can(out, counter);
      next.tip_force_N = tip_force_N(exs, t, first_mode_hz);
      const LineLoad line = line_load(exs, t, first_mode_hz, config);
      next.line_pressure_Pa = line.pressure_Pa;
      next.line_inertial_pressure_Pa = line.inertial_pressure_Pa;
      next.line_momentum_flux_Pa = line.momentum_flux_Pa;
      sensed_force_N = sensors.readings().rod_force_N;
    }
    if (switch_time == t) switch_tip = tr.tip_z_m;
    if (out.events & (control::kEventNonFiniteOutput | control::kEventNonFiniteInput)) {
      ++res.nonfinite_events;
    }
    if (out.active && !was_active) {
      ++res.damping_episodes;
      y0_engaged = out.spring_base_m;
      spring_engaged = out.spring_force_N;
    }
    if (out.active != was_active) {
      res.switch_step_v_set_m_s =
          std::max(res.switch_step_v_set_m_s, std::abs(out.v_set_m_s - prev_out.v_set_m_s));
      res.switch_step_u =
          std::max(res.switch_step_u, std::abs(out.valve_command - prev_out.valve_command));
    }
    if (out.active) {
      res.spring_base_travel_m = out.spring_base_m - y0_engaged;
      res.spring_force_change_N = out.spring_force_N - spring_engaged;
    }
    was_active = out.active;
    prev_out = out;
    if (out.active) res.damping_time_s += dt;

    ts.push_back(t);
    fs.push_back(popt.bench ? *bench_force : tr.rod_force_N);
    zs.push_back(tr.tip_z_m);
    us.push_back(next.valve_command);
    actives.push_back(out.active);
    res.max_piston_speed_m_s = std::max(res.max_piston_speed_m_s, std::abs(tr.piston_velocity_m_s));
    piston_min = std::min(piston_min, tr.piston_position_m);
    piston_max = std::max(piston_max, tr.piston_position_m);
    res.max_valve_command = std::max(res.max_valve_command, std::abs(out.valve_command));
    if (out.active) {
      const double e = tr.piston_velocity_m_s - out.v_set_m_s;
      verr_sq += e * e;
      ++verr_n;
      res.velocity_setpoint_peak_m_s =
          std::max(res.velocity_setpoint_peak_m_s, std::abs(out.v_set_m_s));
    }
    if (switch_time >= 0 && switch_at_rest && t - switch_time <= 10 && t < switch_window_end) {
      res.tip_jump_m = std::max(res.tip_jump_m, std::abs(tr.tip_z_m - switch_tip));
    }
    // Storage of a passive element: boom energy plus what the virtual spring (damping on) or the
    // closed oil columns (damping off) hold. It may only fall after the excitation.
    double storage = tr.boom_energy_J;
    if (out.active) {
      // With the position hold the element's force is P + c s - d v: a constant preload P is a
      // potential P s of its own, so only what P's slow change does (P' s) can count as energy
      // put in - the hold's own, active part.
      const double s = out.spring_base_m - tr.piston_position_m;
      storage += 0.5 * out.c_N_per_m * s * s + out.preload_N * s;
    } else {
      // The node's truth comes without it: the oil's energy of that sample, only where needed.
      storage +=
          truck ? truck->node().plant().oil_energy_J(tr.p_A_Pa, tr.p_B_Pa, tr.piston_position_m)
                : tr.oil_energy_J;
    }
    const bool free_decay = !popt.bench && t >= ex_end_s && cmd.jog_rate_m_s == 0;
    if (free_decay) {
      if (!energy_started) energy_min = energy_at_end = storage, energy_started = true;
      res.energy_increase_J = std::max(res.energy_increase_J, storage - energy_min);
      energy_min = std::min(energy_min, storage);
      res.energy_dissipated_J = std::max(res.energy_dissipated_J, energy_at_end - energy_min);
    } else {
      energy_started = false;
    }
    if (csv) {
      csv << t << ',' << next.tip_force_N << ',' << tr.rod_force_N << ',' << sensed_force_N << ','
          << tr.piston_position_m << ',' << tr.piston_velocity_m_s << ',' << out.v_set_m_s << ','
          << out.valve_command << ',' << tr.spool << ',' << tr.p_A_Pa << ',' << tr.p_B_Pa << ','
          << tr.tip_z_m << ',' << storage << ',' << (out.active ? 1 : 0)
          << ','
          // What the daemon heard of the pump (PUMP_STATE), not the plant's truth.
          << (truck ? truck->loop().machine().pump.concrete_pressure_Pa : 0.0) << '\n';
    }
    if (k == steps) break;
    if (!truck) plant->step(dt, next);
  }
  const double wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  res.simulated_s = sc.duration_s;
  res.realtime_factor = wall_s > 0 ? sc.duration_s / wall_s : 0;
  res.decay =
      decay_metrics(ts, fs, ex_start_s, ex_end_s, config.sensors.force_noise_N, sc.has_load_step());
  res.tip = tip_metrics(ts, zs, ex_start_s, sc.evaluation_start_s, sc.evaluation_end_s);
  res.force_rms_N =
      rms_about(ts, fs, res.decay.static_force_N, sc.evaluation_start_s, sc.evaluation_end_s);
  // At the limit: within a thousandth of +-1, well above the DBC's resolution (3.05e-5), which
  // turns the controller's clamped 1.0 into 0.99997.
  const ValveCurveConfig& vc = config.cylinder->valve_curve;
  res.valve = valve_metrics(us, actives, 1.0 - 1e-3, vc.offset, vc.dead_band);
  res.velocity_rms_error_m_s = verr_n > 0 ? std::sqrt(verr_sq / verr_n) : 0;
  res.valve_null_shift_learned = prev_out.valve_null_shift;
  res.valve_dead_band_shift_learned = prev_out.valve_dead_band_shift;
  {
    const double cfg_pos = control::invert_valve_curve(params.valve_curve, 1e-9, 0.0);
    const double cfg_neg = control::invert_valve_curve(params.valve_curve, -1e-9, 0.0);
    res.valve_null_shift_true = vc.offset - 0.5 * (cfg_pos + cfg_neg);
    res.valve_dead_band_shift_true = vc.dead_band - 0.5 * (cfg_pos - cfg_neg);
  }
  if (piston_min <= piston_max) {
    res.piston_min_m = piston_min;
    res.piston_max_m = piston_max;
    const double margin = dcfg.watchdog.stroke_end_margin_m;
    res.end_zone_reached = config.cylinder && !popt.bench &&
                           (piston_min < margin || piston_max > config.cylinder->stroke_m - margin);
  }
  const Truth last = truck ? truck->truth() : plant->truth();
  res.final_tip_z_m = last.tip_z_m;
  res.final_piston_position_m = last.piston_position_m;
  res.relinearisations =
      truck ? truck->node().plant().relinearisations() : plant->relinearisations();
  const Plant& stepped = truck ? truck->node().plant() : *plant;
  res.plant_step_s = stepped.step_s();
  res.integrator = integrator_name(stepped.integrator());
  if (truck) res.faults = truck->faults();
  return res;
}

}  // namespace boomdamp::sim
