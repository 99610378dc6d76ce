// The plant's equations and its two integrators.
//
// RK4 at time_step_s (0.2 ms) is the reference. What sets its step is not the structure (modes
// below 80 Hz, |lambda| <= 500 1/s) but three stiff couplings, found from the Jacobian's
// eigenvalues (issue 22's note): the seals' tanh friction at rest (-8800 1/s, on the hinge's
// small inertia), the counterbalance valves and the valve between small hose and chamber volumes
// (-3800 and -5400 1/s with the valve open), and the oil column (1100 rad/s). They live in eight
// states: the hinge's rate, the pressures in the chambers, the hoses and the supply line, and the
// counterbalance poppets that those pressures pilot.
//
// The multirate integrator is therefore not a split of structure from hydraulics (the structure
// is 25 % of a derivative: at most 1.3x) but ROS2, a linearly implicit Rosenbrock-W method
// implicit in exactly those states, at fast_step_s (1 ms): W = I - gamma h J with J's modal
// block exact and constant between re-linearisations (Omega^2, 2 zeta Omega, M_r's arrow), its
// stiff columns by forward differences of hinge_and_hydraulics() once per 2 ms, the seals' slope
// analytically at every step. ROS2 is second order for any W and L-stable for an exact one; the
// solve is O(n) plus a 7x7 (w_solve). A step halves on the embedded error estimate of the stiff
// pressures: a valve opening into a hose with air has a positive eigenvalue near 1/h there.
// Measured against RK4 (tests/sim/integrator_test.cpp, README): the damping-off figures within
// 0.2 %, on the corners too; with damping on, stick-slip against 18 kN of seals and the soft oil
// column's pumping are not yet within 1 %. Hence RK4 stays the default.
#include "boomdamp/sim/plant.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace boomdamp::sim {
namespace {

constexpr double kDegToRad = std::numbers::pi / 180.0;

// Orifice law sign(dp)*sqrt(|dp|), made smooth through zero: below the laminar pressure the flow
// turns linear in dp, so the stiff sqrt slope at dp -> 0 never appears.
double orifice(double dp, double p_lam) {
  return dp / std::sqrt(std::sqrt(dp * dp + p_lam * p_lam));
}

Eigen::Vector2d rotate(const Eigen::Vector2d& v, double a) {
  const double c = std::cos(a), s = std::sin(a);
  return {c * v.x() - s * v.y(), s * v.x() + c * v.y()};
}

// Atmospheric pressure: the reference state of air_fraction.
constexpr double kAtmosphere_Pa = 1e5;
// Below this the air model is cut off (the chamber would cavitate first; keeps K_eff finite).
constexpr double kMinAirPressure_Pa = 1e4;

// G(p) = integral of dp/K_eff(p): p/K_oil - a (p_atm/p)^(1/n), so that a closed volume of oil
// follows V(p) = V(p_ref) exp(-(G(p) - G(p_ref))).
double compliance_integral(const CylinderConfig& c, double p_Pa) {
  const double p = std::max(p_Pa, kMinAirPressure_Pa);
  return p_Pa / c.oil_bulk_modulus_Pa -
         c.air_fraction * std::pow(kAtmosphere_Pa / p, 1.0 / c.air_polytropic_exponent);
}

// cos and sin of the hinge angle's offset from the linearisation, which stays below
// relinearise_deg (a few degrees): below 0.05 rad their Taylor series to the 10th power is exact
// to rounding (the first term left out is < 1e-21 of the value) and costs a tenth of a sincos
// call, which was 5 % of a lockstep run. Larger angles (a coarse relinearise_deg) take the calls.
inline void small_angle_cos_sin(double a, double& c, double& s) {
  if (!(std::abs(a) < 0.05)) {
    c = std::cos(a);
    s = std::sin(a);
    return;
  }
  const double a2 = a * a;
  s = a * (1 - a2 / 6 * (1 - a2 / 20 * (1 - a2 / 42 * (1 - a2 / 72))));
  c = 1 - a2 / 2 * (1 - a2 / 12 * (1 - a2 / 30 * (1 - a2 / 56 * (1 - a2 / 90))));
}

// The bulk-modulus table: 10 kPa apart (linear interpolation is then ~2e-4 off the formula at
// tank pressure, far closer above), up to 50 MPa (beyond every relief setting).
constexpr double kModulusTableStep_Pa = 1e4;
constexpr double kModulusTableMax_Pa = 5e7;

}  // namespace

double seal_friction_N(const CylinderConfig& c, double v, bool coulomb) {
  double f = c.viscous_friction_Ns_per_m * v;
  if (coulomb) {
    // The Stribeck peak sits on top of the Coulomb level at rest and fades within ~2 v_S; the tanh
    // makes the sign change smooth (an explicit integrator cannot stick).
    const double vs = v / c.stribeck_velocity_m_s;
    f += (c.coulomb_friction_N + c.stribeck_friction_N * std::exp(-vs * vs)) *
         std::tanh(v / c.friction_smoothing_m_s);
  }
  return f;
}

double effective_bulk_modulus_Pa(const CylinderConfig& c, double p_Pa) {
  if (c.air_fraction <= 0) return c.oil_bulk_modulus_Pa;
  const double p = std::max(p_Pa, kMinAirPressure_Pa);
  const double n = c.air_polytropic_exponent;
  const double air = c.air_fraction * std::pow(kAtmosphere_Pa / p, 1.0 / n) / (n * p);
  return 1.0 / (1.0 / c.oil_bulk_modulus_Pa + air);
}

double counterbalance_target_opening(const CounterbalanceConfig& cb, double p_chamber_Pa,
                                     double p_pilot_Pa) {
  const double excess = p_chamber_Pa + cb.pilot_ratio * p_pilot_Pa - cb.cracking_pressure_Pa;
  return std::clamp(excess / cb.full_open_pressure_Pa, 0.0, 1.0);
}

double counterbalance_flow_m3_s(const CounterbalanceConfig& cb, double opening, double p_line_Pa,
                                double p_chamber_Pa, double laminar_pressure_Pa) {
  const double dp = p_line_Pa - p_chamber_Pa;
  const double check =
      std::clamp((dp - cb.check_cracking_pressure_Pa) / cb.check_cracking_pressure_Pa, 0.0, 1.0);
  return cb.flow_coefficient * std::max(opening, check) * orifice(dp, laminar_pressure_Pa);
}

Plant::Plant(const PlantConfig& config, PlantOptions options) : cfg_(config), opt_(options) {
  if (opt_.bench && !cfg_.cylinder) throw std::invalid_argument("bench mode needs a [cylinder]");
  const int cyl = cfg_.cylinder_link();
  theta0_ = cyl >= 0 ? cfg_.links[cyl].joint_angle_deg * kDegToRad : 0.0;
  if (opt_.bench) {
    nq_ = 1;
  } else {
    model_ = reduce(cfg_, theta0_);
    nq_ = model_.n_q();
  }
  theta_ref_ = theta0_;
  x_ = Eigen::VectorXd::Zero(2 * nq_ + kHydraulicStates);
  for (auto* v : {&k1_, &k2_, &k3_, &k4_, &tmp_}) v->resize(x_.size());
  Q_.resize(nq_);
  if (cfg_.cylinder && cfg_.cylinder->air_fraction > 0) {
    modulus_table_Pa_.resize(static_cast<size_t>(kModulusTableMax_Pa / kModulusTableStep_Pa) + 1);
    for (size_t i = 0; i < modulus_table_Pa_.size(); ++i) {
      modulus_table_Pa_[i] =
          effective_bulk_modulus_Pa(*cfg_.cylinder, static_cast<double>(i) * kModulusTableStep_Pa);
    }
    modulus_table_last_ = static_cast<double>(modulus_table_Pa_.size() - 1);
  }
  prepare_linearisation();
  reset_static();
}

void Plant::prepare_linearisation() {
  arrow_mass_ = false;
  multirate_ = false;
  bound_step_by_friction();
  if (opt_.bench) return;
  if (cfg_.cylinder) {
    const LinkageConfig& lk = cfg_.cylinder->linkage;
    const double a_in = model_.frame.inner_link_angle_rad;
    const double b1 = a_in + lk.base_angle_deg * kDegToRad;
    lk_base_m_ = lk.base_arm_m * Eigen::Vector2d(std::cos(b1), std::sin(b1));
    const double b2 = a_in + theta_ref_ + lk.rod_angle_deg * kDegToRad;
    lk_rod_cos_ = std::cos(b2);
    lk_rod_sin_ = std::sin(b2);
  }
  const int h = model_.frame.has_hinge ? 1 : 0;
  const int n = model_.n_modes();
  const double zeta = opt_.structural_damping ? cfg_.structure.modal_damping_ratio : 0.0;
  modal_stiffness_ = model_.omega_rad_s.array().square();
  modal_damping_ = 2 * zeta * model_.omega_rad_s.array();
  const Eigen::MatrixXd& M = model_.M_r;
  if (M.rows() != nq_ || n + h != nq_) return;
  if ((M.bottomRightCorner(n, n) - Eigen::MatrixXd::Identity(n, n)).cwiseAbs().maxCoeff() > 1e-9) {
    return;  // not M-normalised: the dense inverse
  }
  if (h == 1) {
    mass_coupling_ = M.col(0).tail(n);
    const double schur = M(0, 0) - mass_coupling_.squaredNorm();
    if (!(schur > 0)) return;
    hinge_schur_inv_ = 1.0 / schur;
  }
  arrow_mass_ = true;
  w_.diag_inv.resize(n);
  w_.scratch.resize(n);
  w_.time_s = -1e9;  // a new model: the next step refreshes and factors W
  w_.alpha = 0;
  multirate_ = cfg_.integrator == Integrator::kMultirate && cfg_.cylinder && h == 1 && !opt_.ideal;
}

void Plant::bound_step_by_friction() {
  step_max_s_ = cfg_.time_step_s;
  if (!cfg_.cylinder || opt_.ideal || !opt_.friction || !opt_.coulomb_friction) return;
  const CylinderConfig& c = *cfg_.cylinder;
  // The friction's slope at rest, d F / d v at v = 0 (the Stribeck term's own slope is 0 there).
  const double slope_Ns_per_m =
      c.viscous_friction_Ns_per_m +
      (c.coulomb_friction_N + c.stribeck_friction_N) / c.friction_smoothing_m_s;
  // The smallest mass the piston drives: the hinge's, the modes free, seen at the rod.
  double mass_kg = cfg_.bench.load_mass_kg;
  if (!opt_.bench) {
    if (!model_.frame.has_hinge || model_.M_r_inv.rows() < 1) return;
    double stroke_m = 0, lever_arm_m = 0;
    linkage(theta_ref_, stroke_m, lever_arm_m);
    mass_kg = 1.0 / (lever_arm_m * lever_arm_m * model_.M_r_inv(0, 0));
  }
  if (!(slope_Ns_per_m > 0) || !(mass_kg > 0)) return;
  step_max_s_ = std::min(step_max_s_, kFrictionStepBound / (slope_Ns_per_m / mass_kg));
}

void Plant::linkage_at(double cos_dq, double sin_dq, double& stroke_m, double& lever_arm_m) const {
  const LinkageConfig& lk = cfg_.cylinder->linkage;
  // cos/sin of (rod angle at theta_ref_) + dq by the addition theorem: one sincos per call.
  const double c2 = lk_rod_cos_ * cos_dq - lk_rod_sin_ * sin_dq;
  const double s2 = lk_rod_sin_ * cos_dq + lk_rod_cos_ * sin_dq;
  const Eigen::Vector2d p2 = lk.rod_arm_m * Eigen::Vector2d(c2, s2);
  const Eigen::Vector2d dp2 = lk.rod_arm_m * Eigen::Vector2d(-s2, c2);
  const Eigen::Vector2d d = p2 - lk_base_m_;
  const double length = d.norm();
  stroke_m = length - lk.retracted_length_m;
  lever_arm_m = d.dot(dp2) / length;
}

void Plant::solve_mass(const Eigen::VectorXd& Q, Eigen::Ref<Eigen::VectorXd> out) const {
  if (!arrow_mass_) {
    out.noalias() = model_.M_r_inv * Q;
    return;
  }
  // [[m, b^T], [b, I]] [a; e] = [Q0; Qe]: e = Qe - b a, (m - b.b) a = Q0 - b.Qe.
  if (!model_.frame.has_hinge) {
    out = Q;
    return;
  }
  // Plain loops: for the ~10 entries of the reduced model, Eigen's expression set-up for a dot
  // product and an axpy on Ref blocks cost more than the arithmetic (7 % of a lockstep run).
  const int n = model_.n_modes();
  const double* b = mass_coupling_.data();
  const double* qe = Q.data() + 1;
  double bq = 0;
  for (int i = 0; i < n; ++i) bq += b[i] * qe[i];
  const double a = (Q(0) - bq) * hinge_schur_inv_;
  double* o = out.data();
  o[0] = a;
  for (int i = 0; i < n; ++i) o[1 + i] = qe[i] - a * b[i];
}

double Plant::area_A_m2() const { return cfg_.cylinder ? cfg_.cylinder->piston_area_m2 : 0; }
double Plant::area_B_m2() const {
  return cfg_.cylinder ? cfg_.cylinder->piston_area_m2 / cfg_.cylinder->area_ratio : 0;
}

void Plant::linkage(double hinge_angle_rad, double& stroke_m, double& lever_arm_m) const {
  const LinkageConfig& lk = cfg_.cylinder->linkage;
  const double a_in = model_.frame.inner_link_angle_rad;
  const double b1 = a_in + lk.base_angle_deg * kDegToRad;
  const double b2 = a_in + hinge_angle_rad + lk.rod_angle_deg * kDegToRad;
  const Eigen::Vector2d p1 = lk.base_arm_m * Eigen::Vector2d(std::cos(b1), std::sin(b1));
  const Eigen::Vector2d p2 = lk.rod_arm_m * Eigen::Vector2d(std::cos(b2), std::sin(b2));
  const Eigen::Vector2d dp2 = lk.rod_arm_m * Eigen::Vector2d(-std::sin(b2), std::cos(b2));
  const Eigen::Vector2d d = p2 - p1;
  const double length = d.norm();
  stroke_m = length - lk.retracted_length_m;
  lever_arm_m = d.dot(dp2) / length;
}

double Plant::valve_opening(double spool) const {
  const ValveCurveConfig& vc = cfg_.cylinder->valve_curve;
  const double s = std::clamp(spool, -1.0, 1.0) - vc.offset;
  const double span = 1.0 - vc.dead_band;
  if (s > vc.dead_band) return vc.gain_positive * (s - vc.dead_band) / span;
  if (s < -vc.dead_band) return vc.gain_negative * (s + vc.dead_band) / span;
  return 0.0;
}

inline double Plant::bulk_modulus_Pa(double p_Pa) const {
  if (modulus_table_Pa_.empty()) return cfg_.cylinder->oil_bulk_modulus_Pa;
  // Five calls per derivative: inline, and one range test.
  const double f = p_Pa / kModulusTableStep_Pa;
  if (!(f >= 1 && f < modulus_table_last_)) return effective_bulk_modulus_Pa(*cfg_.cylinder, p_Pa);
  const auto i = static_cast<size_t>(f);
  const double w = f - static_cast<double>(i);
  return (1 - w) * modulus_table_Pa_[i] + w * modulus_table_Pa_[i + 1];
}

double Plant::metering_edge(const Eigen::VectorXd& x) const {
  const double s = x(idx_spool());
  const double half = 0.5 * cfg_.cylinder->valve_curve.hysteresis;
  return half > 0 ? std::clamp(x(idx_spool_play()), s - half, s + half) : s;
}

double Plant::gravity_moment_Nm(double hinge_angle_rad) const {
  const FrameModel& f = model_.frame;
  const Eigen::Vector2d cm = rotate(f.outboard_cm_m, hinge_angle_rad - theta_ref_);
  return -cfg_.gravity_m_s2 * f.outboard_mass_kg * cm.x();
}

double Plant::stroke_of_state(const Eigen::VectorXd& x) const {
  if (opt_.bench) return x(0);
  double y, r;
  linkage(theta_ref_ + x(0), y, r);
  return y;
}

void Plant::reset_static() {
  x_.setZero();
  t_s_ = 0;
  w_.time_s = -1e9;
  if (theta_ref_ != theta0_) {
    model_ = reduce(cfg_, theta0_);
    theta_ref_ = theta0_;
    prepare_linearisation();
  }
  const int h = (!opt_.bench && model_.frame.has_hinge) ? 1 : 0;
  if (!opt_.bench) {
    // Elastic static deflection under gravity: Omega^2 eta = Phi^T g.
    for (int i = 0; i < model_.n_modes(); ++i) {
      const double w = model_.omega_rad_s(i);
      x_(h + i) = model_.gravity_eta(i) / (w * w);
    }
  }
  if (!cfg_.cylinder) return;
  const CylinderConfig& c = *cfg_.cylinder;
  double y = 0.5 * c.stroke_m, force = 0;
  if (opt_.bench) {
    x_(0) = y;
  } else {
    double r;
    linkage(theta0_, y, r);
    force = -gravity_moment_Nm(theta0_) / r;
  }
  p_B0_ = c.initial_pressure_B_Pa;
  p_A0_ = (force + p_B0_ * area_B_m2()) / area_A_m2();
  if (force < 0) {
    // A pulling cylinder (the outboard part's weight behind the hinge, issue 15's poses): the rod
    // side carries the load. The piston side keeps what it holds at zero force, so the pressures
    // run on continuously through F = 0.
    p_A0_ = p_B0_ * area_B_m2() / area_A_m2();
    p_B0_ = (p_A0_ * area_A_m2() - force) / area_B_m2();
  }
  x_(idx_pA()) = p_A0_;
  x_(idx_pB()) = p_B0_;
  // Valve neutral: its Y-centre has vented both hoses, the counterbalance poppets are shut, the
  // pump stands at its setting delivering nothing.
  x_(idx_line_A()) = x_(idx_line_B()) = c.tank_pressure_Pa;
  x_(idx_supply()) = c.supply_pressure_Pa;
  V_A0_ = c.dead_volume_A_m3 + area_A_m2() * y;
  V_B0_ = c.dead_volume_B_m3 + area_B_m2() * (c.stroke_m - y);
  auto reference = [&](double p_ref, double V0) {
    OilReference r;
    r.p_Pa = p_ref;
    r.V_m3 = V0;
    r.G = compliance_integral(c, p_ref);
    r.integrand =
        p_ref * V0 * std::exp(-(compliance_integral(c, p_ref) - r.G)) / bulk_modulus_Pa(p_ref);
    return r;
  };
  oil_ref_A_ = reference(p_A0_, V_A0_);
  oil_ref_B_ = reference(p_B0_, V_B0_);
  tip_z0_ = 0;
  tip_z0_ = truth().tip_z_m;
}

struct Plant::Forces {
  double y, ydot, r;  // stroke, velocity, lever arm
  double F_hyd, F_fric, F_stop;
  double QA, QB;  // net flow into each chamber (m^3/s), piston motion excluded
  double opening;
};

Eigen::VectorXd Plant::derivative(const Eigen::VectorXd& x, const PlantInputs& in) const {
  Eigen::VectorXd dx(x.size());
  derivative(x, in, dx);
  return dx;
}

void Plant::derivative(const Eigen::VectorXd& x, const PlantInputs& in, Eigen::VectorXd& dx) const {
  // The mechanical part is written whole below (q' = qdot, qdot' by solve_mass or the bench's
  // sled); the hinge's and the hydraulics' by hinge_and_hydraulics().
  dx.head(nq_) = x.segment(nq_, nq_);
  const bool hinge = !opt_.bench && model_.frame.has_hinge;
  Eigen::VectorXd& Q = Q_;
  Q.setZero();
  Q(0) = hinge_and_hydraulics(x, in, dx);

  if (opt_.bench) {
    dx(nq_) = Q(0) / cfg_.bench.load_mass_kg;
    return;
  }

  const int h = hinge ? 1 : 0;
  const int n = model_.n_modes();
  {
    // Omega^2 and 2 zeta Omega of each mode, from prepare_linearisation().
    const double* k = modal_stiffness_.data();
    const double* c = modal_damping_.data();
    const double* g = model_.gravity_eta.data();
    const double* eta = x.data() + h;
    const double* eta_dot = x.data() + nq_ + h;
    double* q = Q.data() + h;
    for (int i = 0; i < n; ++i) q[i] += g[i] - k[i] * eta[i] - c[i] * eta_dot[i];
  }
  if (in.tip_force_N != 0) Q += model_.tip_w_q * in.tip_force_N;
  if (in.line_pressure_Pa != 0 || in.line_inertial_pressure_Pa != 0 ||
      in.line_momentum_flux_Pa != 0) {
    Q.noalias() +=
        model_.line_q * Eigen::Vector3d(in.line_pressure_Pa, in.line_inertial_pressure_Pa,
                                        in.line_momentum_flux_Pa);
  }
  solve_mass(Q, dx.segment(nq_, nq_));
}

double Plant::hinge_and_hydraulics(const Eigen::VectorXd& x, const PlantInputs& in,
                                   Eigen::VectorXd& dx) const {
  dx.tail<kHydraulicStates>().setZero();
  const bool hinge = !opt_.bench && model_.frame.has_hinge;
  double Q0 = 0;
  double cos_dq = 1, sin_dq = 0;  // of the hinge angle's offset from theta_ref_ (x(0))
  bool have_dq = false;
  if (cfg_.cylinder) {
    const CylinderConfig& c = *cfg_.cylinder;
    double y, r = 1.0;
    if (opt_.bench) {
      y = x(0);
    } else {
      small_angle_cos_sin(x(0), cos_dq, sin_dq);
      have_dq = true;
      linkage_at(cos_dq, sin_dq, y, r);
    }
    const double ydot = r * x(nq_);
    const double pA = x(idx_pA()), pB = x(idx_pB());
    const double AA = area_A_m2(), AB = area_B_m2();

    // Valve (seed eqs. 11/12): u >= 0 connects P->A and B->T, u < 0 A->T and P->B. Its ports are
    // the chambers, or with counterbalance valves the hoses to them.
    const CounterbalanceConfig& cb = c.counterbalance;
    const double edge = metering_edge(x);
    const double opening = valve_opening(edge);
    const double B = c.valve_flow_coefficient, pl = c.laminar_pressure_Pa;
    const bool pump = c.supply_flow_max_m3_s > 0;
    const double p0 = pump ? x(idx_supply()) : c.supply_pressure_Pa, pT = c.tank_pressure_Pa;
    const double pa = cb.enabled ? x(idx_line_A()) : pA, pb = cb.enabled ? x(idx_line_B()) : pB;
    double QA, QB, Q_supply;
    if (opening >= 0) {
      QA = B * opening * orifice(p0 - pa, pl);
      QB = -B * opening * orifice(pb - pT, pl);
      Q_supply = QA;
    } else {
      QA = B * opening * orifice(pa - pT, pl);
      QB = -B * opening * orifice(p0 - pb, pl);
      Q_supply = QB;
    }
    const double kr = c.relief_flow_gain_m3_s_Pa;
    if (pump) {
      // Compensator: full displacement at droop below the setting, none at it; the swashplate
      // follows with a first-order lag. The pump's own relief caps an overshoot.
      const double target =
          c.supply_flow_max_m3_s *
          std::clamp((c.supply_pressure_Pa - p0) / c.supply_pressure_droop_Pa, 0.0, 1.0);
      dx(idx_pump_flow()) = (target - x(idx_pump_flow())) / c.supply_time_constant_s;
      const double relief = kr * std::max(0.0, p0 - c.relief_pressure_Pa);
      const double leak = c.supply_leakage_m3_s_Pa * (p0 - pT);
      dx(idx_supply()) = bulk_modulus_Pa(p0) / c.supply_volume_m3 *
                         (x(idx_pump_flow()) - Q_supply - relief - leak);
    }
    if (cb.enabled) {
      // The Y-centre vents the hoses while the spool sits inside its overlap.
      const double vc_db = c.valve_curve.dead_band;
      const double centre =
          vc_db > 0 ? std::max(0.0, 1.0 - std::abs(edge - c.valve_curve.offset) / vc_db) : 0.0;
      const double g_bleed = cb.neutral_bleed_m3_s_Pa * centre;
      QA += -g_bleed * (pa - pT) + kr * std::max(0.0, pT - pa);
      QB += -g_bleed * (pb - pT) + kr * std::max(0.0, pT - pb);
      const double Q_cb_A = counterbalance_flow_m3_s(cb, x(idx_cb_A()), pa, pA, pl);
      const double Q_cb_B = counterbalance_flow_m3_s(cb, x(idx_cb_B()), pb, pB, pl);
      dx(idx_line_A()) = bulk_modulus_Pa(pa) / cb.line_volume_m3 * (QA - Q_cb_A);
      dx(idx_line_B()) = bulk_modulus_Pa(pb) / cb.line_volume_m3 * (QB - Q_cb_B);
      // Each poppet is piloted by the other side's hose.
      dx(idx_cb_A()) =
          (counterbalance_target_opening(cb, pA, pb) - x(idx_cb_A())) / cb.time_constant_s;
      dx(idx_cb_B()) =
          (counterbalance_target_opening(cb, pB, pa) - x(idx_cb_B())) / cb.time_constant_s;
      QA = Q_cb_A;
      QB = Q_cb_B;
    }
    // Relief valves to tank and anti-cavitation check valves from tank.
    QA -= kr * std::max(0.0, pA - c.relief_pressure_Pa) - kr * std::max(0.0, pT - pA);
    QB -= kr * std::max(0.0, pB - c.relief_pressure_Pa) - kr * std::max(0.0, pT - pB);
    if (opt_.leakage) {
      const double q_leak = c.leakage_m3_s_Pa * (pA - pB);
      QA -= q_leak;
      QB += q_leak;
    }
    const double VA = std::max(0.5 * c.dead_volume_A_m3, c.dead_volume_A_m3 + AA * y);
    const double VB =
        std::max(0.5 * c.dead_volume_B_m3, c.dead_volume_B_m3 + AB * (c.stroke_m - y));
    dx(idx_pA()) = bulk_modulus_Pa(pA) / VA * (QA - AA * ydot);
    dx(idx_pB()) = bulk_modulus_Pa(pB) / VB * (QB + AB * ydot);

    const double F_fric = opt_.friction ? seal_friction_N(c, ydot, opt_.coulomb_friction) : 0.0;
    double F_stop = 0;
    if (y < 0) F_stop = -c.end_stop_stiffness_N_m * y;
    if (y > c.stroke_m) F_stop = -c.end_stop_stiffness_N_m * (y - c.stroke_m);
    double F_rod = pA * AA - pB * AB - F_fric + F_stop;
    if (opt_.ideal) {
      F_rod = opt_.ideal->c_N_per_m * (opt_.ideal->y0_m - y) - opt_.ideal->d_Ns_per_m * ydot;
      dx(idx_pA()) = dx(idx_pB()) = 0;
    }

    if (opt_.bench) {
      Q0 = F_rod - cfg_.bench.load_damping_Ns_per_m * ydot;
    } else {
      Q0 = F_rod * r;
    }

    // Spool: second order towards the command; spring-centred when disabled.
    const double w = 2 * std::numbers::pi * c.spool_natural_frequency_hz;
    const double u = in.valve_enable ? std::clamp(in.valve_command, -1.0, 1.0) : 0.0;
    const double rate_max = c.spool_max_rate_1_s;
    dx(idx_spool()) =
        rate_max > 0 ? std::clamp(x(idx_spool_rate()), -rate_max, rate_max) : x(idx_spool_rate());
    dx(idx_spool_rate()) =
        w * w * (u - x(idx_spool())) - 2 * c.spool_damping_ratio * w * x(idx_spool_rate());
  }

  if (hinge) {
    if (!have_dq) small_angle_cos_sin(x(0), cos_dq, sin_dq);
    // gravity_moment_Nm(theta_ref_ + x(0)), with the rotation's cos/sin already at hand.
    const Eigen::Vector2d& cm = model_.frame.outboard_cm_m;
    Q0 -= cfg_.gravity_m_s2 * model_.frame.outboard_mass_kg * (cos_dq * cm.x() - sin_dq * cm.y());
  }
  return Q0;
}

void Plant::step(double dt_s, const PlantInputs& in) {
  if (multirate_) {
    step_multirate(dt_s, in);
    return;
  }
  // An ideal damper on the hinge is a stiff term (d r^2 over the smallest effective inertia of the
  // reduced model): the reference runs with it take ten times finer steps.
  const double h_max = opt_.ideal ? 0.1 * cfg_.time_step_s : step_max_s_;
  const int n = std::max(1, static_cast<int>(std::ceil(dt_s / h_max - 1e-9)));
  const double h = dt_s / n;
  for (int i = 0; i < n; ++i) {
    derivative(x_, in, k1_);
    tmp_ = x_ + 0.5 * h * k1_;
    derivative(tmp_, in, k2_);
    tmp_ = x_ + 0.5 * h * k2_;
    derivative(tmp_, in, k3_);
    tmp_ = x_ + h * k3_;
    derivative(tmp_, in, k4_);
    x_ += (h / 6.0) * (k1_ + 2 * k2_ + 2 * k3_ + k4_);
    project_after_step();
  }
  t_s_ += dt_s;
}

void Plant::project_after_step() {
  if (cfg_.cylinder) {
    const CylinderConfig& c = *cfg_.cylinder;
    const double rate_max = c.spool_max_rate_1_s;
    if (rate_max > 0) x_(idx_spool_rate()) = std::clamp(x_(idx_spool_rate()), -rate_max, rate_max);
    x_(idx_spool_play()) = metering_edge(x_);
    x_(idx_cb_A()) = std::clamp(x_(idx_cb_A()), 0.0, 1.0);
    x_(idx_cb_B()) = std::clamp(x_(idx_cb_B()), 0.0, 1.0);
    x_(idx_pump_flow()) = std::max(0.0, x_(idx_pump_flow()));
  }
  if (cfg_.cylinder && !opt_.bench) {
    const double s = x_(idx_spool());
    if (std::abs(s) > 1) {  // spool against its mechanical stop
      x_(idx_spool()) = std::clamp(s, -1.0, 1.0);
      x_(idx_spool_rate()) = 0;
    }
    if (std::abs(x_(0)) > cfg_.structure.relinearise_deg * kDegToRad) {
      relinearise(theta_ref_ + x_(0));
    }
  }
}

// ROS2 (Verwer, Spee, Blom & Hundsdorfer 1999): with W = I - gamma h J,
//   W k1 = f(x),  W k2 = f(x + h k1) - 2 k1,  x+ = x + 3/2 h k1 + 1/2 h k2,  gamma = 1 + 1/sqrt 2.
// It is second order for any W (a W-method), and L-stable when J is the Jacobian.
void Plant::step_multirate(double dt_s, const PlantInputs& in) {
  const int n = std::max(1, static_cast<int>(std::ceil(dt_s / cfg_.fast_step_s - 1e-9)));
  const double h = dt_s / n;
  const double t_end_s = t_s_ + dt_s;
  for (int i = 0; i < n; ++i) advance_rosenbrock(h, in);
  t_s_ = t_end_s;
}

void Plant::advance_rosenbrock(double h, const PlantInputs& in) {
  // Halving without recursion: pos counts h / 2^kMaxHalvings from the step's start, depth is the
  // level of the step being tried; a step that completes its parent's interval climbs back.
  constexpr long kUnits = 1L << kMaxHalvings;
  long pos = 0;
  int depth = 0;
  while (pos < kUnits) {
    if (!try_rosenbrock(std::ldexp(h, -depth), in, depth)) {
      ++halvings_;
      ++depth;
      continue;
    }
    pos += kUnits >> depth;
    while (depth > 0 && pos % (kUnits >> (depth - 1)) == 0) --depth;
  }
}

bool Plant::try_rosenbrock(double h, const PlantInputs& in, int depth) {
  constexpr double kGamma = 1.0 + 0.5 * std::numbers::sqrt2;
  const double alpha = kGamma * h;
  // (abs: reset_static() and set_state() may take the clock or the state back.)
  if (depth > 0 || !(std::abs(t_s_ - w_.time_s) < kJacobianInterval_s)) {
    refresh_w(in);
    w_.time_s = t_s_;
    factor_w(alpha);
  } else {
    // The seals' slope, the stiffest term, changes within a step as the piston stops: it is
    // taken at every step (an O(n) update of the factors); the rest of J each period.
    w_.cv0 = w_.cv0_rest - friction_moment_slope(x_);
    if (alpha != w_.alpha) {
      factor_w(alpha);
    } else {
      w_.schur_inv = 1 / (w_.a00_rest - alpha * w_.cv0);
    }
  }
  derivative(x_, in, k1_);
  w_solve(k1_);
  tmp_ = x_ + h * k1_;
  derivative(tmp_, in, k2_);
  k2_ -= 2 * k1_;
  w_solve(k2_);
  if (depth < kMaxHalvings) {
    // The embedded first-order solution x + h k1 differs by h (k1 + k2) / 2: on the stiff
    // pressures, more than the tolerance halves the step.
    double err = 0;
    for (int a = 0; a < kStiffPressures; ++a) {
      const int i = stiff_index(a);
      err = std::max(err, 0.5 * h * std::abs(k1_(i) + k2_(i)) /
                              (kPressureTolerance_Pa + kRelativeTolerance * std::abs(x_(i))));
    }
    if (!(err <= 1)) return false;
  }
  x_ += (1.5 * h) * k1_ + (0.5 * h) * k2_;
  project_after_step();
  t_s_ += h;
  return true;
}

void Plant::refresh_w(const PlantInputs& in) {
  // The stiff part of the Jacobian by forward differences of hinge_and_hydraulics(): its columns
  // qdot0 and the seven stiff hydraulic states, in their rows. The modal rows are the constants
  // Omega^2, 2 zeta Omega and M_r between relinearisations.
  tmp_ = x_;
  const double Q0_base = hinge_and_hydraulics(tmp_, in, k3_);
  StiffVector base;
  for (int a = 0; a < kStiffStates; ++a) base(a) = k3_(stiff_index(a));
  auto column = [&](int c, double& dQ0, auto dh) {
    const double d = 1e-7 * std::max(std::abs(x_(c)), 1e-2);
    tmp_(c) = x_(c) + d;
    const double Q0 = hinge_and_hydraulics(tmp_, in, k3_);
    tmp_(c) = x_(c);
    dQ0 = (Q0 - Q0_base) / d;
    for (int a = 0; a < kStiffStates; ++a) dh(a) = (k3_(stiff_index(a)) - base(a)) / d;
  };
  column(nq_, w_.cv0, w_.hv.col(0));
  w_.cv0_rest = w_.cv0 + friction_moment_slope(x_);
  for (int a = 0; a < kStiffStates; ++a) column(stiff_index(a), w_.p(a), w_.H.col(a));
}

double Plant::friction_moment_slope(const Eigen::VectorXd& x) const {
  if (!opt_.friction) return 0;
  const CylinderConfig& c = *cfg_.cylinder;
  double cos_dq, sin_dq, y, r;
  small_angle_cos_sin(x(0), cos_dq, sin_dq);
  linkage_at(cos_dq, sin_dq, y, r);
  const double v = r * x(nq_);
  double slope = c.viscous_friction_Ns_per_m;
  if (opt_.coulomb_friction) {
    const double vs = v / c.stribeck_velocity_m_s;
    const double e = std::exp(-vs * vs);
    const double th = std::tanh(v / c.friction_smoothing_m_s);
    slope += (c.coulomb_friction_N + c.stribeck_friction_N * e) * (1 - th * th) /
                 c.friction_smoothing_m_s -
             c.stribeck_friction_N * e * 2 * vs / c.stribeck_velocity_m_s * th;
  }
  return slope * r * r;
}

void Plant::factor_w(double alpha) {
  w_.alpha = alpha;
  w_.Mh_inv = (StiffMatrix::Identity() - alpha * w_.H).inverse();
  w_.g = alpha * (w_.Mh_inv * w_.hv);
  const int n = model_.n_modes();
  const double* b = mass_coupling_.data();
  double a00 = model_.M_r(0, 0) - alpha * w_.p.dot(w_.g);
  for (int i = 0; i < n; ++i) {
    const double d_i = 1 + alpha * alpha * modal_stiffness_(i) + alpha * modal_damping_(i);
    w_.diag_inv(i) = 1 / d_i;
    a00 -= b[i] * b[i] / d_i;
  }
  w_.a00_rest = a00;
  w_.schur_inv = 1 / (a00 - alpha * w_.cv0);
}

void Plant::w_solve(Eigen::VectorXd& r) {
  // W = I - alpha J in blocks: q' = qdot; M qdot' = Q(qdot0, p) - Omega^2 eta - 2 zeta Omega
  // eta'; p' = f(qdot0, p) for the seven stiff hydraulic states p. The q rows give kq = rq + alpha
  // kv; the pressures' kp = kp0 + g kv0; what is left is M's arrow in kv, solved in O(n).
  const int n = model_.n_modes();
  const double alpha = w_.alpha;
  const double* b = mass_coupling_.data();
  StiffVector rp;
  for (int a = 0; a < kStiffStates; ++a) rp(a) = r(stiff_index(a));
  const StiffVector kp0 = w_.Mh_inv * rp;
  double* rq = r.data();
  double* rv = r.data() + nq_;
  double* re = w_.scratch.data();
  double r0 = model_.M_r(0, 0) * rv[0] + alpha * w_.p.dot(kp0);
  for (int i = 0; i < n; ++i) r0 += b[i] * rv[1 + i];
  double s = r0;
  for (int i = 0; i < n; ++i) {
    re[i] = b[i] * rv[0] + rv[1 + i] - alpha * modal_stiffness_(i) * rq[1 + i];
    s -= b[i] * re[i] * w_.diag_inv(i);
  }
  const double kv0 = s * w_.schur_inv;
  rv[0] = kv0;
  for (int i = 0; i < n; ++i) rv[1 + i] = (re[i] - b[i] * kv0) * w_.diag_inv(i);
  for (int i = 0; i < nq_; ++i) rq[i] += alpha * rv[i];
  const StiffVector kp = kp0 + kv0 * w_.g;
  for (int a = 0; a < kStiffStates; ++a) r(stiff_index(a)) = kp(a);
}

void Plant::relinearise(double hinge_angle_rad) {
  const double delta = hinge_angle_rad - theta_ref_;
  const int n_old = model_.n_modes();
  // Elastic displacement and velocity fields in full dofs of the old model.
  const Eigen::VectorXd u = model_.Phi * x_.segment(1, n_old);
  const Eigen::VectorXd v = model_.Phi * x_.segment(nq_ + 1, n_old);
  const double theta_dot = x_(nq_);
  const FrameModel old_frame = model_.frame;

  ReducedModel next = reduce(cfg_, hinge_angle_rad);
  // The outboard part's elastic displacements relative to the hinge rotate with it; the hinge's own
  // displacement belongs to the inner links and stays. (Rotating the absolute displacements would
  // tear the first outboard element axially.) Rotations are angles and stay.
  auto carry = [&](const Eigen::VectorXd& field) {
    Eigen::VectorXd out = field;
    const int hu = old_frame.node_u[old_frame.hinge_node],
              hw = old_frame.node_w[old_frame.hinge_node];
    const Eigen::Vector2d uh =
        (hu >= 0 && hw >= 0) ? Eigen::Vector2d(field(hu), field(hw)) : Eigen::Vector2d(0, 0);
    for (size_t k = old_frame.hinge_node + 1; k < old_frame.nodes.size(); ++k) {
      const int du = old_frame.node_u[k], dw = old_frame.node_w[k];
      const Eigen::Vector2d r = uh + rotate(Eigen::Vector2d(field(du), field(dw)) - uh, delta);
      out(du) = r.x();
      out(dw) = r.y();
    }
    // eta = Phi^T M u for M-orthonormal modes (least squares in the mass metric).
    return Eigen::VectorXd(next.Phi.transpose() * next.frame.M * out);
  };
  const Eigen::VectorXd eta = carry(u), eta_dot = carry(v);

  const Eigen::VectorXd hydraulics = x_.tail(kHydraulicStates);
  model_ = std::move(next);
  theta_ref_ = hinge_angle_rad;
  nq_ = model_.n_q();
  x_ = Eigen::VectorXd::Zero(2 * nq_ + kHydraulicStates);
  for (auto* k : {&k1_, &k2_, &k3_, &k4_, &tmp_}) k->resize(x_.size());
  Q_.resize(nq_);
  prepare_linearisation();
  x_(0) = 0;
  x_.segment(1, model_.n_modes()) = eta;
  x_(nq_) = theta_dot;
  x_.segment(nq_ + 1, model_.n_modes()) = eta_dot;
  x_.tail(kHydraulicStates) = hydraulics;
  ++relinearisations_;
}

Truth Plant::truth(bool with_oil_energy) const {
  Truth t;
  t.time_s = t_s_;
  const bool hinge = !opt_.bench && model_.frame.has_hinge;
  const int h = hinge ? 1 : 0;
  if (!opt_.bench) {
    const int n = model_.n_modes();
    const Eigen::VectorXd qd = x_.segment(nq_, nq_);
    double e = 0.5 * qd.dot(model_.M_r * qd);
    for (int i = 0; i < n; ++i) {
      const double w = model_.omega_rad_s(i), eta = x_(h + i);
      e += 0.5 * w * w * eta * eta - model_.gravity_eta(i) * eta;
    }
    const FrameModel& f = model_.frame;
    const int tw = f.node_w[f.tip_node];
    double tip = model_.Phi.row(tw).dot(x_.segment(h, n));
    if (hinge) {
      const double th = theta_ref_ + x_(0);
      const Eigen::Vector2d cm = rotate(f.outboard_cm_m, th - theta_ref_);
      e += cfg_.gravity_m_s2 * f.outboard_mass_kg * cm.y();
      tip += f.nodes[f.hinge_node].z_m + rotate(f.tip_offset_m, th - theta_ref_).y();
      t.hinge_angle_rad = th;
    } else {
      tip += f.nodes[f.tip_node].z_m;
    }
    t.tip_z_m = tip - tip_z0_;
    t.boom_energy_J = e;
  }
  if (!cfg_.cylinder) return t;
  const CylinderConfig& c = *cfg_.cylinder;
  double y, r = 1.0;
  if (opt_.bench) {
    y = x_(0);
  } else {
    linkage(theta_ref_ + x_(0), y, r);
  }
  t.piston_position_m = y;
  t.lever_arm_m = r;
  t.piston_velocity_m_s = r * x_(nq_);
  t.p_A_Pa = x_(idx_pA());
  t.p_B_Pa = x_(idx_pB());
  t.p0_Pa = c.supply_flow_max_m3_s > 0 ? x_(idx_supply()) : c.supply_pressure_Pa;
  t.p_line_A_Pa = c.counterbalance.enabled ? x_(idx_line_A()) : t.p_A_Pa;
  t.p_line_B_Pa = c.counterbalance.enabled ? x_(idx_line_B()) : t.p_B_Pa;
  t.counterbalance_A = x_(idx_cb_A());
  t.counterbalance_B = x_(idx_cb_B());
  t.supply_flow_m3_s = x_(idx_pump_flow());
  t.hydraulic_force_N = t.p_A_Pa * area_A_m2() - t.p_B_Pa * area_B_m2();
  const double fric =
      opt_.friction ? seal_friction_N(c, t.piston_velocity_m_s, opt_.coulomb_friction) : 0.0;
  t.rod_force_N = t.hydraulic_force_N - fric;
  if (opt_.ideal) {
    t.hydraulic_force_N = t.rod_force_N = opt_.ideal->c_N_per_m * (opt_.ideal->y0_m - y) -
                                          opt_.ideal->d_Ns_per_m * t.piston_velocity_m_s;
  }
  t.spool = x_(idx_spool());
  t.valve_opening = valve_opening(metering_edge(x_));
  if (opt_.bench) {
    const double v = x_(nq_);
    t.boom_energy_J = 0.5 * cfg_.bench.load_mass_kg * v * v;
  }
  t.oil_energy_J = with_oil_energy ? oil_energy_J(t.p_A_Pa, t.p_B_Pa, y) : std::nan("");
  return t;
}

double Plant::oil_energy_J(double p_A_Pa, double p_B_Pa, double piston_position_m) const {
  if (!cfg_.cylinder) return 0;
  const CylinderConfig& c = *cfg_.cylinder;
  const double y = piston_position_m;
  // Energy in the oil of a closed chamber: -integral p dV with p = p0 + E ln(V0/V).
  auto oil = [&](double p_ref, double V0, double V) {
    const double E = c.oil_bulk_modulus_Pa;
    return -(p_ref * (V - V0) + E * (V * std::log(V0 / V) + V - V0));
  };
  // With air the modulus depends on pressure: integral of p dV/dp' dp' from p_ref to p along the
  // closed chamber's V(p') = V0 exp(-(G(p') - G(p_ref))), by Simpson's rule.
  // The reference end (G0 and the integrand there) is the same at every call: from
  // reset_static().
  auto oil_with_air = [&](const OilReference& ref, double p) {
    constexpr int kIntervals = 6;  // smooth integrand; 6 and 16 intervals agree to 1e-5
    const double p_ref = ref.p_Pa, V0 = ref.V_m3, G0 = ref.G;
    const double dp = (p - p_ref) / kIntervals;
    double sum = 0;
    for (int i = 0; i <= kIntervals; ++i) {
      const double pi = p_ref + i * dp;
      const double f =
          i == 0 ? ref.integrand
                 : pi * V0 * std::exp(-(compliance_integral(c, pi) - G0)) / bulk_modulus_Pa(pi);
      sum += (i == 0 || i == kIntervals) ? f : (i % 2 ? 4 * f : 2 * f);
    }
    return sum * dp / 3;
  };
  const double VA = c.dead_volume_A_m3 + area_A_m2() * y;
  const double VB = c.dead_volume_B_m3 + area_B_m2() * (c.stroke_m - y);
  return c.air_fraction > 0 ? oil_with_air(oil_ref_A_, p_A_Pa) + oil_with_air(oil_ref_B_, p_B_Pa)
                            : oil(p_A0_, V_A0_, VA) + oil(p_B0_, V_B0_, VB);
}

}  // namespace boomdamp::sim
