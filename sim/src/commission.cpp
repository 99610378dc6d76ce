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

// The boom test's pulse speed: enough force swing to stand 20x out of the strain gauges' noise
// through a 12 s ringdown, with the tip moving no more than ~40 mm rigidly (2.4 mm of piston).
constexpr double kPulseSpeed_m_s = 0.006;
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
  TruckLoop truck(config, dcfg, {}, 0,
                  static_cast<int>(std::ceil(opt.extra_delay_ms * 1e-3 / dt - 1e-9)), opt.faults);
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

  const double edge_pos = control::invert_valve_curve(params.valve_curve, 1e-9, 0.0);
  const double edge_neg = control::invert_valve_curve(params.valve_curve, -1e-9, 0.0);
  if (opt.valve) {
    commission::TestPlan plan;
    plan.kind = commission::TestKind::kValve;
    plan.return_edge_positive = edge_pos;
    plan.return_edge_negative = edge_neg;
    commission::set_compression(plan, params, truck.truth().piston_position_m);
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
    for (double w = 0; w < kPause_s; w += dt) period(false);
  }
  if (opt.boom) {
    commission::TestPlan plan;
    plan.kind = commission::TestKind::kBoom;
    // The pulse: the command that gives kPulseSpeed_m_s at the pressures of the held boom, from
    // the measured edges and gains if there are some, else from the config's curve.
    control::Measurements m;
    const Truth tr = truck.truth();
    m.supply_pressure_Pa = tr.p0_Pa;
    m.pressure_A_Pa = tr.p_A_Pa;
    m.pressure_B_Pa = tr.p_B_Pa;
    const double o_pos = control::opening_for_velocity(params, kPulseSpeed_m_s, m);
    const double o_neg = control::opening_for_velocity(params, -kPulseSpeed_m_s, m);
    if (opt.pulse_from_measured_valve && res.valve.ok) {
      plan.pulse_command_positive =
          res.valve.edge_positive + o_pos / (res.valve.gain_positive / (1 - res.valve.dead_band));
      plan.pulse_command_negative =
          res.valve.edge_negative + o_neg / (res.valve.gain_negative / (1 - res.valve.dead_band));
      plan.return_edge_positive = res.valve.edge_positive;
      plan.return_edge_negative = res.valve.edge_negative;
    } else {
      plan.pulse_command_positive = control::invert_valve_curve(params.valve_curve, o_pos, 0.0);
      plan.pulse_command_negative = control::invert_valve_curve(params.valve_curve, o_neg, 0.0);
      plan.return_edge_positive = edge_pos;
      plan.return_edge_negative = edge_neg;
    }
    plan.pulse_command_positive = std::clamp(plan.pulse_command_positive, 0.0, plan.command_max);
    plan.pulse_command_negative = std::clamp(plan.pulse_command_negative, -plan.command_max, 0.0);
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
  }
  res.duration_s = t - procedure_start;
  res.piston_travel_max_m = track.travel;
  res.tip_travel_max_m = track.tip_travel;
  res.tip_excursion_max_m = track.excursion();
  res.faults = truck.faults();
  return res;
}

}  // namespace boomdamp::sim
