#include "boomdamp/sim/linear.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <numbers>

#include "boomdamp/sim/plant.hpp"

namespace boomdamp::sim {
namespace {

// Only the low modes matter for damping the boom; faster ones are local and well damped.
constexpr double kBandHz = 20.0;
// The realised loop's reach: well below the 15 Hz spool.
constexpr double kRealisedBandHz = 10.0;

Eigen::MatrixXd jacobian(const Plant& plant, int n_states) {
  const Eigen::VectorXd x0 = plant.state();
  const PlantInputs in{};
  Eigen::MatrixXd A(n_states, n_states);
  for (int j = 0; j < n_states; ++j) {
    // Central differences with a step scaled to the state's magnitude.
    const double h = 1e-7 * std::max(1.0, std::abs(x0(j)));
    Eigen::VectorXd xp = x0, xm = x0;
    xp(j) += h;
    xm(j) -= h;
    A.col(j) = (plant.derivative(xp, in) - plant.derivative(xm, in)).head(n_states) / (2 * h);
  }
  return A;
}

ModalResult eigen_analysis(const Eigen::MatrixXd& A, double band_hz = kBandHz) {
  Eigen::EigenSolver<Eigen::MatrixXd> es(A, false);
  ModalResult r;
  struct Mode {
    double f, zeta;
  };
  std::vector<Mode> modes;
  double sigma_min = 1e300;
  const double band = 2 * std::numbers::pi * band_hz;
  for (int i = 0; i < es.eigenvalues().size(); ++i) {
    const std::complex<double> l = es.eigenvalues()(i);
    r.eigenvalues.push_back(l);
    const double mag = std::abs(l);
    // Pressure states with the valve closed leave one (near) zero eigenvalue: a conserved oil
    // mass combination, and leakage turns it into a slow creep (|lambda| ~ 1e-3). Not modes.
    if (mag < 1e-2) continue;
    if (l.imag() > 0) modes.push_back({mag / (2 * std::numbers::pi), -l.real() / mag});
    r.max_real_part_1_s = std::max(r.max_real_part_1_s, l.real());
    if (mag < band && -l.real() < sigma_min) {
      sigma_min = -l.real();
      r.dominant_damping_ratio = -l.real() / mag;
      r.dominant_frequency_hz = std::abs(l.imag()) / (2 * std::numbers::pi);
    }
  }
  std::sort(modes.begin(), modes.end(), [](const Mode& a, const Mode& b) { return a.f < b.f; });
  for (const Mode& m : modes) {
    r.frequencies_hz.push_back(m.f);
    r.damping_ratios.push_back(m.zeta);
  }
  r.slowest_decay_rate_1_s = sigma_min;
  return r;
}

ModalResult eigen_analysis(const Plant& plant, int n_states) {
  ModalResult r = eigen_analysis(jacobian(plant, n_states));
  r.static_cylinder_force_N = plant.truth().rod_force_N;
  return r;
}

// Pattern search over log10(c), log10(d) maximising score, inside [lc_lo, lc_hi] x [ld_lo, ld_hi]
// (the coarse grid's points clamped into the box, the refinement's steps too).
template <class Score>
std::pair<double, double> maximise(Score score, double lc_lo = 4, double lc_hi = 8,
                                   double ld_lo = 4, double ld_hi = 8) {
  const auto clamp_c = [&](double v) { return std::clamp(v, lc_lo, lc_hi); };
  const auto clamp_d = [&](double v) { return std::clamp(v, ld_lo, ld_hi); };
  double best_lc = clamp_c(6), best_ld = clamp_d(6), best = -1e300;
  for (double lc = 4; lc <= 8.001; lc += 0.25) {
    for (double ld = 4; ld <= 8.001; ld += 0.25) {
      const double s = score(clamp_c(lc), clamp_d(ld));
      if (s > best) best = s, best_lc = clamp_c(lc), best_ld = clamp_d(ld);
    }
  }
  for (double step = 0.125; step > 0.002; step *= 0.5) {
    bool improved = true;
    while (improved) {
      improved = false;
      for (const auto& [dc, dd] : {std::pair{step, 0.0}, {-step, 0.0}, {0.0, step}, {0.0, -step}}) {
        const double lc = clamp_c(best_lc + dc), ld = clamp_d(best_ld + dd);
        if (lc == best_lc && ld == best_ld) continue;
        const double s = score(lc, ld);
        if (s > best + 1e-9) {
          best = s, best_lc = lc, best_ld = ld;
          improved = true;
        }
      }
    }
  }
  return {std::pow(10, best_lc), std::pow(10, best_ld)};
}

}  // namespace

ModalResult analyse_blocked(const PlantConfig& config) {
  PlantOptions opt;
  opt.coulomb_friction = false;  // not differentiable at rest; the viscous part stays
  Plant plant(config, opt);
  // Mechanical states and, with a cylinder, the two chamber pressures. The spool is left out:
  // closed, inside its dead band, it does not couple.
  const int n = 2 * plant.n_q() + (plant.has_cylinder() ? 2 : 0);
  return eigen_analysis(plant, n);
}

ModalResult analyse_spring_damper(const PlantConfig& config, double c, double d) {
  if (!config.cylinder) throw std::invalid_argument("spring-damper analysis needs a [cylinder]");
  Plant held(config);
  const Truth t0 = held.truth();
  PlantOptions opt;
  opt.coulomb_friction = false;
  opt.ideal = IdealElement{c, d, t0.piston_position_m + t0.rod_force_N / c};
  Plant plant(config, opt);
  ModalResult r = eigen_analysis(plant, 2 * plant.n_q());
  r.static_cylinder_force_N = t0.rod_force_N;
  return r;
}

TuneResult tune_spring_damper(const PlantConfig& config) {
  const auto [c, d] = maximise([&](double lc, double ld) {
    return analyse_spring_damper(config, std::pow(10, lc), std::pow(10, ld)).slowest_decay_rate_1_s;
  });
  TuneResult t;
  t.c_N_per_m = c;
  t.d_Ns_per_m = d;
  t.modes = analyse_spring_damper(config, c, d);
  t.settle_time_estimate_s = 3.0 / t.modes.slowest_decay_rate_1_s;
  return t;
}

ModalResult analyse_realised(const PlantConfig& config, double c, double d,
                             const RealisationModel& loop) {
  if (!config.cylinder) throw std::invalid_argument("realised analysis needs a [cylinder]");
  const CylinderConfig& cyl = *config.cylinder;
  Plant held(config);
  const Truth t0 = held.truth();
  // Mechanics with the rod force as an input: an element of negligible stiffness whose spring base
  // is far away carries the static force, whatever the stroke.
  constexpr double kTiny = 1e-3;
  PlantOptions opt;
  opt.coulomb_friction = false;
  opt.ideal = IdealElement{kTiny, 0, t0.piston_position_m + t0.rod_force_N / kTiny};
  Plant plant(config, opt);
  const int nm = 2 * plant.n_q();
  const Eigen::MatrixXd Am = jacobian(plant, nm);
  // Input vector of the rod force: move the spring base by 1 N worth.
  Eigen::VectorXd bF;
  {
    PlantOptions o2 = opt;
    o2.ideal->y0_m += 1.0 / kTiny;
    Plant pushed(config, o2);
    pushed.set_state(plant.state());
    bF = (pushed.derivative(plant.state(), {}) - plant.derivative(plant.state(), {})).head(nm);
  }
  // Stroke and its rate from the hinge coordinate.
  const double r = t0.lever_arm_m;
  Eigen::RowVectorXd Cy = Eigen::RowVectorXd::Zero(nm), Cv = Eigen::RowVectorXd::Zero(nm);
  Cy(0) = r;
  Cv(plant.n_q()) = r;

  const double y = t0.piston_position_m;
  const double AA = plant.area_A_m2(), AB = plant.area_B_m2();
  const double VA = cyl.dead_volume_A_m3 + AA * y;
  const double VB = cyl.dead_volume_B_m3 + AB * (cyl.stroke_m - y);
  const double k_oil = cyl.oil_bulk_modulus_Pa * (AA * AA / VA + AB * AB / VB);
  const double ws = 2 * std::numbers::pi * cyl.spool_natural_frequency_hz;
  const double zs = cyl.spool_damping_ratio;
  const double wf = 2 * std::numbers::pi * loop.force_filter_hz;
  // Sample-and-hold + compute: about one period, plus what the machine adds.
  const double T = 1.0 / loop.loop_rate_hz + loop.extra_delay_s;
  const double ki = loop.integral_gain_1_per_s;
  const double b = cyl.viscous_friction_Ns_per_m;  // seals: the rod sees F_oil - b*y'

  // States: mechanics | F | F_filtered | delayed command | spool s, s' (velocity units) | e_int |
  // preload (the position hold's static-force estimate) | its rate (order 2); the hold's states
  // only with the hold.
  const int iF = nm, iFf = nm + 1, iD = nm + 2, iS = nm + 3, iSd = nm + 4, iE = nm + 5, iP = nm + 6,
            iPr = nm + 7;
  const double Th = loop.position_hold_s;
  const bool order2 = Th > 0 && loop.position_hold_order >= 2;
  const int ns = nm + (Th > 0 ? (order2 ? 8 : 7) : 6);
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(ns, ns);
  A.topLeftCorner(nm, nm) = Am - b * bF * Cv;
  A.block(0, iF, nm, 1) = bF;
  // Rod force: oil column between the valve's flow velocity and the stroke rate.
  A.row(iF).head(nm) = -k_oil * Cv;
  A(iF, iS) = k_oil * loop.valve_gain;
  // The strain gauges measure the rod force F_oil - b*y'; the filter smooths it.
  A(iFf, iF) = wf;
  A.row(iFf).head(nm) = -wf * b * Cv;
  A(iFf, iFf) = -wf;
  // v_cmd = v_set + lead * v_set' + ki e, v_set = -(F_f - P + c y)/d (perturbation, y0 fixed),
  // P' = (F_f - P)/T_hold.
  Eigen::RowVectorXd vset = Eigen::RowVectorXd::Zero(ns);
  vset(iFf) = -1.0 / d;
  vset.head(nm) = -c / d * Cy;
  Eigen::RowVectorXd vset_rate = Eigen::RowVectorXd::Zero(ns);
  vset_rate(iF) = -wf / d;
  vset_rate.head(nm) = (wf * b / d) * Cv - (c / d) * Cv;
  vset_rate(iFf) = wf / d;
  if (Th > 0 && !order2) {
    // P' = (F_f - P)/T
    vset(iP) = 1.0 / d;
    A(iP, iFf) = 1.0 / Th;
    A(iP, iP) = -1.0 / Th;
    vset_rate(iFf) += 1.0 / (d * Th);
    vset_rate(iP) -= 1.0 / (d * Th);
  } else if (order2) {
    // P' = 2 zeta w0 (F_f - P) + R, R' = w0^2 (F_f - P)
    const double w0 = 1.0 / Th, k1 = 2 * loop.position_hold_damping_ratio * w0;
    vset(iP) = 1.0 / d;
    A(iP, iFf) = k1;
    A(iP, iP) = -k1;
    A(iP, iPr) = 1;
    A(iPr, iFf) = w0 * w0;
    A(iPr, iP) = -w0 * w0;
    vset_rate(iFf) += k1 / d;
    vset_rate(iP) -= k1 / d;
    vset_rate(iPr) += 1.0 / d;
  }
  Eigen::RowVectorXd vcmd = vset + loop.lead_time_s * vset_rate;
  vcmd(iE) += ki;
  A.row(iD) = vcmd / T;
  A(iD, iD) -= 1.0 / T;
  A(iS, iSd) = 1;
  A(iSd, iD) = ws * ws;
  A(iSd, iS) = -ws * ws;
  A(iSd, iSd) = -2 * zs * ws;
  // e' = v_set - y'
  A.row(iE) = vset;
  A.row(iE).head(nm) -= Cv;
  if (loop.integral_leak_s > 0) A(iE, iE) -= 1.0 / loop.integral_leak_s;
  // The valve cannot act on modes above its bandwidth: they keep their structural damping and
  // only have to stay stable. The decay that matters is that of the modes it can reach.
  ModalResult res = eigen_analysis(A, kRealisedBandHz);
  res.static_cylinder_force_N = t0.rod_force_N;
  return res;
}

TuneResult tune_realised(const PlantConfig& config, const RealisationModel& loop) {
  return tune_realised(config, loop, 1e4, 1e8, 1e4, 1e8);
}

TuneResult tune_realised(const PlantConfig& config, const RealisationModel& loop, double c_min,
                         double c_max, double d_min, double d_max) {
  const auto [c, d] = maximise(
      [&](double lc, double ld) {
        const ModalResult m = analyse_realised(config, std::pow(10, lc), std::pow(10, ld), loop);
        return m.max_real_part_1_s < 0 ? m.slowest_decay_rate_1_s : m.slowest_decay_rate_1_s - 1e3;
      },
      std::log10(c_min), std::log10(c_max), std::log10(d_min), std::log10(d_max));
  TuneResult t;
  t.c_N_per_m = c;
  t.d_Ns_per_m = d;
  t.modes = analyse_realised(config, c, d, loop);
  t.settle_time_estimate_s = 3.0 / t.modes.slowest_decay_rate_1_s;
  return t;
}

}  // namespace boomdamp::sim
