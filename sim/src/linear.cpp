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

ModalResult eigen_analysis(const Plant& plant, int n_states) {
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
  Eigen::EigenSolver<Eigen::MatrixXd> es(A, false);
  ModalResult r;
  struct Mode {
    double f, zeta;
  };
  std::vector<Mode> modes;
  double sigma_min = 1e300;
  const double band = 2 * std::numbers::pi * kBandHz;
  for (int i = 0; i < es.eigenvalues().size(); ++i) {
    const std::complex<double> l = es.eigenvalues()(i);
    r.eigenvalues.push_back(l);
    const double mag = std::abs(l);
    // Pressure states with the valve closed leave one (near) zero eigenvalue: a conserved oil
    // mass combination, and leakage turns it into a slow creep (|lambda| ~ 1e-3). Not modes.
    if (mag < 1e-2) continue;
    if (l.imag() > 0) modes.push_back({mag / (2 * std::numbers::pi), -l.real() / mag});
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
  r.static_cylinder_force_N = plant.truth().rod_force_N;
  return r;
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
  auto score = [&](double lc, double ld) {
    return analyse_spring_damper(config, std::pow(10, lc), std::pow(10, ld))
        .slowest_decay_rate_1_s;
  };
  // Coarse log grid, then a shrinking pattern search around the best point.
  double best_lc = 6, best_ld = 6, best = -1;
  for (double lc = 4; lc <= 8.001; lc += 0.25) {
    for (double ld = 4; ld <= 8.001; ld += 0.25) {
      const double s = score(lc, ld);
      if (s > best) best = s, best_lc = lc, best_ld = ld;
    }
  }
  for (double step = 0.125; step > 0.002; step *= 0.5) {
    bool improved = true;
    while (improved) {
      improved = false;
      for (const auto& [dc, dd] :
           {std::pair{step, 0.0}, {-step, 0.0}, {0.0, step}, {0.0, -step}}) {
        const double s = score(best_lc + dc, best_ld + dd);
        if (s > best + 1e-9) {
          best = s, best_lc += dc, best_ld += dd;
          improved = true;
        }
      }
    }
  }
  TuneResult t;
  t.c_N_per_m = std::pow(10, best_lc);
  t.d_Ns_per_m = std::pow(10, best_ld);
  t.modes = analyse_spring_damper(config, t.c_N_per_m, t.d_Ns_per_m);
  t.settle_time_estimate_s = 3.0 / t.modes.slowest_decay_rate_1_s;
  return t;
}

}  // namespace boomdamp::sim
