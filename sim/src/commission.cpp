#include "boomdamp/sim/commission.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <stdexcept>

#include "boomdamp/control/controller.hpp"
#include "boomdamp/daemon/config.hpp"
#include "truck_loop.hpp"

namespace boomdamp::sim {
namespace {

// Between the tests: the valve held until the boom is still (the first test's swing decays at
// the blocked boom's ~0.04 1/s, so this is not a wait for silence, only for the step to pass).
constexpr double kPause_s = 2.0;

struct Tracker {
  double y0 = 0, z0 = 0;
  double travel = 0, tip_travel = 0;
  // (piston, tip) pairs while a test ran, for the tip's excursion about the straight line.
  std::vector<double> ys, zs;
  void begin(const Truth& t) {
    y0 = t.piston_position_m;
    z0 = t.tip_z_m;
  }
  void add(const Truth& t) {
    travel = std::max(travel, std::abs(t.piston_position_m - y0));
    tip_travel = std::max(tip_travel, std::abs(t.tip_z_m - z0));
    ys.push_back(t.piston_position_m);
    zs.push_back(t.tip_z_m);
  }
  double excursion() const {
    if (ys.size() < 2) return 0;
    double n = 0, sy = 0, sz = 0, syy = 0, syz = 0;
    for (std::size_t i = 0; i < ys.size(); ++i) {
      n += 1, sy += ys[i], sz += zs[i], syy += ys[i] * ys[i], syz += ys[i] * zs[i];
    }
    const double den = n * syy - sy * sy;
    const double k = den > 0 ? (n * syz - sy * sz) / den : 0.0;
    const double a = (sz - k * sy) / n;
    double worst = 0;
    for (std::size_t i = 0; i < ys.size(); ++i)
      worst = std::max(worst, std::abs(zs[i] - a - k * ys[i]));
    return worst;
  }
};

}  // namespace

CommissionResult run_commission(const PlantConfig& config, const CommissionOptions& opt) {
  if (!config.cylinder)
    throw std::invalid_argument(config.file + ": commissioning needs a [cylinder]");
  const daemon::DaemonConfig dcfg = daemon::load_daemon_config(
      opt.config_path.empty() ? daemon::default_config_path() : opt.config_path);
  const control::ControllerParams& params = dcfg.controller;
  CommissionResult res;
  const ValveCurveConfig& vc = config.cylinder->valve_curve;
  res.valve_dead_band_true = vc.dead_band;
  res.valve_offset_true = vc.offset;
  res.valve_hysteresis_true = vc.hysteresis;
  res.valve_gain_positive_true = vc.gain_positive;
  res.valve_gain_negative_true = vc.gain_negative;

  const double dt = 1.0 / dcfg.loop.rate_hz;
  if (opt.extra_delay_ms < 0 || !std::isfinite(opt.extra_delay_ms)) {
    throw std::invalid_argument("commission: the extra delay must be >= 0");
  }
  TruckLoop truck(config, dcfg, {}, 0, lockstep_delay_ns(dcfg, opt.extra_delay_ms), opt.faults);
  double t = 0;
  Tracker track;
  std::ofstream csv;
  if (!opt.csv_path.empty()) {
    csv.open(opt.csv_path);
    if (!csv) throw std::runtime_error("cannot write " + opt.csv_path);
    csv << "t_s,test,state,phase,valve_enable,valve_command,piston_position_m,rod_force_N,"
           "tip_z_m,p_A_Pa,p_B_Pa\n";
  }
  const auto period = [&](bool hold_to_run) {
    loop::Requests& r = truck.loop().requests();
    if (hold_to_run && !(opt.release_at_s && t >= *opt.release_at_s)) {
      r.test_hold_ns.store(truck.now_ns(), std::memory_order_release);
    }
    truck.period(false, 0.0);
    t += dt;
    if (csv) {
      const loop::LoopStatus& st = truck.loop().status();
      const Truth& tr = truck.truth();
      const PlantInputs& in = truck.node().inputs();
      csv << t << ',' << int(st.test_kind.load()) << ',' << int(st.test_state.load()) << ','
          << int(truck.loop().test_signal().phase()) << ',' << (in.valve_enable ? 1 : 0) << ','
          << in.valve_command << ',' << tr.piston_position_m << ',' << tr.rod_force_N << ','
          << tr.tip_z_m << ',' << tr.p_A_Pa << ',' << tr.p_B_Pa << '\n';
    }
  };
  // The daemon's start: sensors ready, the boom at rest.
  for (double w = 0; w < kPause_s; w += dt) period(false);
  const double procedure_start = t;

  const auto run_test = [&](const commission::TestPlan& plan, TestRun& run) {
    loop::DaemonLoop& loop = truck.loop();
    loop.requests().test_plan = plan;
    loop.requests().test_pending.store(true, std::memory_order_release);
    run.start_s = t;
    track.begin(truck.truth());
    double cause_s = -1;
    const double limit = t + 170.0;
    for (bool started = false; t < limit;) {
      period(true);
      const auto st = static_cast<commission::TestState>(
          loop.status().test_state.load(std::memory_order_acquire));
      if (st == commission::TestState::kRunning) started = true;
      if (started || st == commission::TestState::kAborted) track.add(truck.truth());
      if (cause_s < 0 && (loop.supervisor().output().active.any() ||
                          (opt.release_at_s && t >= *opt.release_at_s))) {
        cause_s = t;
      }
      if (st == commission::TestState::kDone || st == commission::TestState::kAborted) {
        run.state = commission::state_name(st);
        run.abort_reason = commission::abort_name(loop.test_signal().abort_reason());
        run.end_s = t;
        if (st == commission::TestState::kAborted && cause_s >= 0) {
          // The valve's own view: the first period it took a held command after the cause.
          for (int k = 0; k < 100 && truck.node().inputs().valve_enable; ++k) period(false);
          run.hold_s = t;
          run.hold_after_cause_s = t - cause_s;
        }
        return;
      }
    }
    loop.requests().test_stop.store(true, std::memory_order_release);
    period(false);
    run.state = "aborted";
    run.abort_reason = "timeout";
    run.end_s = t;
  };

  // What the daemon's server does: the plan from the config, the measured valve, and the
  // sensors of now (as the bus delivered them).
  const auto sensed = [&] {
    const SensorReadings& r = truck.node().sensors().readings();
    control::Measurements m;
    m.rod_force_N = r.rod_force_N;
    m.piston_position_m = r.piston_position_m;
    m.supply_pressure_Pa = r.supply_pressure_Pa;
    m.pressure_A_Pa = r.pressure_A_Pa;
    m.pressure_B_Pa = r.pressure_B_Pa;
    return m;
  };
  if (opt.valve) {
    const commission::TestPlan plan =
        commission::make_plan(commission::TestKind::kValve, params, sensed(), nullptr);
    res.valve_ran = true;
    run_test(plan, res.valve_run);
    const commission::TestSignal& ts = truck.loop().test_signal();
    res.valve_steps.assign(&ts.step_result(0), &ts.step_result(0) + ts.step_count());
    if (ts.state() == commission::TestState::kDone) {
      res.valve = commission::fit_valve(
          std::span<const commission::StepResult>(&ts.step_result(0), ts.step_count()), params);
    } else {
      res.valve.reason = "the valve test was aborted: " + res.valve_run.abort_reason;
    }
    res.piston_speed_max_m_s = std::max(res.piston_speed_max_m_s, ts.max_speed_m_s());
    res.valve_run.kept =
        commission::keep_test(ts, ts.state() == commission::TestState::kDone ? &res.valve : nullptr,
                              nullptr, nullptr, params.valve_curve);
    for (double w = 0; w < kPause_s; w += dt) period(false);
  }
  if (opt.boom) {
    const commission::TestPlan plan =
        commission::make_plan(commission::TestKind::kBoom, params, sensed(),
                              opt.pulse_from_measured_valve && res.valve.ok ? &res.valve : nullptr);
    res.boom_ran = true;
    run_test(plan, res.boom_run);
    const commission::TestSignal& ts = truck.loop().test_signal();
    if (ts.state() == commission::TestState::kDone) {
      res.boom = commission::identify_boom(
          std::span<const commission::RecordSample>(&ts.sample(0), ts.sample_count()));
      res.suggestion = commission::suggest_spring_damper(res.boom, params);
    } else {
      res.boom.reason = "the boom test was aborted: " + res.boom_run.abort_reason;
      res.suggestion.reason = res.boom.reason;
    }
    res.piston_speed_max_m_s = std::max(res.piston_speed_max_m_s, ts.max_speed_m_s());
    const bool done = ts.state() == commission::TestState::kDone;
    res.boom_run.kept = commission::keep_test(ts, nullptr, done ? &res.boom : nullptr,
                                              done ? &res.suggestion : nullptr, params.valve_curve);
  }
  res.duration_s = t - procedure_start;
  res.piston_travel_max_m = track.travel;
  res.tip_travel_max_m = track.tip_travel;
  res.tip_excursion_max_m = track.excursion();
  res.faults = truck.faults();
  return res;
}

}  // namespace boomdamp::sim
