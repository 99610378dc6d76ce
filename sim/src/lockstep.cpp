#include "boomdamp/sim/lockstep.hpp"

#include <chrono>
#include <cmath>
#include <fstream>
#include <stdexcept>

#include "boomdamp/sim/linear.hpp"
#include "boomdamp/sim/plant.hpp"
#include "boomdamp/sim/sensors.hpp"

namespace boomdamp::sim {

RunResult run_lockstep(const PlantConfig& config, const Scenario& sc, const RunOptions& opt) {
  if (!config.cylinder) throw std::invalid_argument(config.file + ": a run needs a [cylinder]");
  if (opt.damping) throw std::invalid_argument("damping on needs the control core");
  const Excitation& ex = sc.excitation;
  PlantOptions popt;
  popt.bench = ex.on_bench();
  Plant plant(config, popt);
  Sensors sensors(config.sensors);

  RunResult res;
  res.loop_rate_hz = 500;
  if (ex.kind == ExcitationKind::kTipShake) {
    res.shake_frequency_hz =
        ex.frequency_hz > 0 ? ex.frequency_hz : analyse_blocked(config).frequencies_hz.at(0);
  }
  const double dt = 1.0 / res.loop_rate_hz;
  const long steps = std::lround(sc.duration_s / dt);

  std::ofstream csv;
  if (!opt.csv_path.empty()) {
    csv.open(opt.csv_path);
    if (!csv) throw std::runtime_error("cannot write " + opt.csv_path);
    csv << "t_s,tip_force_N,rod_force_N,rod_force_sensor_N,piston_position_m,"
           "piston_velocity_m_s,v_set_m_s,valve_command,spool,p_A_Pa,p_B_Pa,tip_z_m,"
           "energy_J,damping\n";
  }
  std::vector<double> ts, fs;
  ts.reserve(steps + 1);
  fs.reserve(steps + 1);
  double energy_ref = 0;
  bool energy_ref_set = false;

  const auto wall0 = std::chrono::steady_clock::now();
  PlantInputs in;
  for (long k = 0; k <= steps; ++k) {
    const double t = k * dt;
    const Truth tr = plant.truth();
    std::optional<double> bench_force;
    if (popt.bench) bench_force = bench_force_N(ex, t);
    sensors.update(t, tr, bench_force);

    ts.push_back(t);
    fs.push_back(popt.bench ? *bench_force : tr.rod_force_N);
    res.max_piston_speed_m_s = std::max(res.max_piston_speed_m_s, std::abs(tr.piston_velocity_m_s));
    const double energy = tr.boom_energy_J + tr.oil_energy_J;
    if (t >= ex.end_s) {
      if (!energy_ref_set) energy_ref = energy, energy_ref_set = true;
      res.energy_increase_J = std::max(res.energy_increase_J, energy - energy_ref);
    }
    if (csv) {
      csv << t << ',' << in.tip_force_N << ',' << tr.rod_force_N << ','
          << sensors.readings().rod_force_N << ',' << tr.piston_position_m << ','
          << tr.piston_velocity_m_s << ",0," << in.valve_command << ',' << tr.spool << ','
          << tr.p_A_Pa << ',' << tr.p_B_Pa << ',' << tr.tip_z_m << ',' << energy << ",0\n";
    }
    if (k == steps) break;
    in.tip_force_N = tip_force_N(ex, t, res.shake_frequency_hz);
    plant.step(dt, in);
  }
  const double wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  res.simulated_s = sc.duration_s;
  res.realtime_factor = wall_s > 0 ? sc.duration_s / wall_s : 0;
  res.decay = decay_metrics(ts, fs, ex.start_s, ex.end_s, config.sensors.force_noise_N);
  const Truth last = plant.truth();
  res.final_tip_z_m = last.tip_z_m;
  res.final_piston_position_m = last.piston_position_m;
  res.relinearisations = plant.relinearisations();
  return res;
}

}  // namespace boomdamp::sim
