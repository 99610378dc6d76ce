// The plant: the flexible boom (reduced frame model), the C-joint differential cylinder with its
// valve (seed eqs. 11-12 in full), and ground truth. Pure: no I/O, no clock; time advances only by
// step(). A bench mode replaces the boom by the dismounted cylinder driving a small sled (seed Fig.
// 9).
#pragma once

#include <Eigen/Dense>
#include <optional>
#include <vector>

#include "boomdamp/sim/plant_config.hpp"
#include "boomdamp/sim/structure.hpp"

namespace boomdamp::sim {

struct PlantInputs {
  double valve_command = 0;   // u in [-1, 1], + extends
  bool valve_enable = false;  // false: the spool returns to its spring-centred neutral
  double tip_force_N = 0;     // vertical force on the end hose, + up
  // Concrete pumping (issue 15): the delivery line's pressures, acting through the line's bends,
  // wall and jet (LineLoadShapes, sim/PUMPING.md). All 0: no line load.
  double line_pressure_Pa = 0;           // friction pressure at the boom's base
  double line_inertial_pressure_Pa = 0;  // rho L dQ/dt / A at the base
  double line_momentum_flux_Pa = 0;      // rho Q^2 / A
};

// Ground truth, never seen by the controller directly.
struct Truth {
  double time_s = 0;
  double piston_position_m = 0;  // stroke, 0 = retracted
  double piston_velocity_m_s = 0;
  double hydraulic_force_N = 0;  // p_A*A_A - p_B*A_B
  double rod_force_N = 0;        // what the rod transmits: hydraulic force minus friction
  double p_A_Pa = 0, p_B_Pa = 0, p0_Pa = 0;  // chambers; supply at the valve's P port
  double p_line_A_Pa = 0, p_line_B_Pa = 0;   // hoses between valve and counterbalance valves
  double counterbalance_A = 0, counterbalance_B = 0;  // poppet openings, 0..1
  double supply_flow_m3_s = 0;                        // what the pump delivers
  double spool = 0;                                   // spool position, normalised
  double valve_opening = 0;                           // effective opening after the valve curve
  double hinge_angle_rad = 0;                         // relative angle of the cylinder joint
  double lever_arm_m = 0;                             // d(stroke)/d(angle)
  double tip_z_m = 0;        // vertical tip displacement from the start pose
  double boom_energy_J = 0;  // kinetic + elastic + gravity (mechanical part only)
  double oil_energy_J = 0;   // energy stored in compressed oil (valve closed reference); NaN
                             // when not computed (Plant::truth(false), PlantNode::truth())
};

// The ideal passive element of seed eq. 7 in place of the hydraulics: the rod force is exactly
// c*(y0 - y) - d*ydot (perfect velocity tracking of eq. 10). For the linear analysis of eq. 9.
struct IdealElement {
  double c_N_per_m = 0;
  double d_Ns_per_m = 0;
  double y0_m = 0;  // spring base
};

// Switches that tests use to isolate pieces of physics.
struct PlantOptions {
  std::optional<IdealElement> ideal;
  bool bench = false;  // cylinder on a test bench instead of the boom
  bool structural_damping = true;
  bool friction = true;
  bool leakage = true;
  bool coulomb_friction = true;  // off for linearisation (not differentiable at rest)
};

// Pure pieces of the hydraulics, each validated against a hand calculation.
// Seal friction (N, opposing the velocity) at piston velocity v; `coulomb` false leaves only the
// viscous part (linearisation).
double seal_friction_N(const CylinderConfig& c, double velocity_m_s, bool coulomb = true);
// Effective bulk modulus of oil with entrained air at pressure p (CylinderConfig::air_fraction).
double effective_bulk_modulus_Pa(const CylinderConfig& c, double p_Pa);
// The opening (0..1) a counterbalance valve's pressures ask for: its poppet cracks when
// p_chamber + pilot_ratio * p_pilot reaches the cracking pressure, is open at full_open above it.
double counterbalance_target_opening(const CounterbalanceConfig& cb, double p_chamber_Pa,
                                     double p_pilot_Pa);
// Flow (m^3/s) from the hose into the chamber through a counterbalance valve whose poppet stands
// at `opening`: the check passes hose -> chamber above its cracking pressure, the poppet either
// way. Negative: out of the chamber.
double counterbalance_flow_m3_s(const CounterbalanceConfig& cb, double opening, double p_line_Pa,
                                double p_chamber_Pa, double laminar_pressure_Pa);

class Plant {
 public:
  explicit Plant(const PlantConfig& config, PlantOptions options = {});

  // Static equilibrium at the file's pose: valve closed, boom held by the oil columns.
  void reset_static();
  // Advances by dt_s: with the multirate integrator (PlantConfig::integrator) in steps of at most
  // fast_step_s, else in sub-steps of time_step_s (classical RK4, the reference). The ideal
  // element, the bench and a model whose mass matrix is not an arrow take RK4.
  void step(double dt_s, const PlantInputs& in);

  // `with_oil_energy` false leaves Truth::oil_energy_J NaN: its Simpson integral (with air, a pow
  // and an exp per point) was 5 % of a lockstep run, whose sensors never read it.
  Truth truth(bool with_oil_energy = true) const;
  // Energy in the compressed oil of the two chambers (Truth::oil_energy_J) at these pressures and
  // this piston position: what truth() gives, for a Truth taken without it.
  double oil_energy_J(double p_A_Pa, double p_B_Pa, double piston_position_m) const;
  double time_s() const { return t_s_; }
  const PlantConfig& config() const { return cfg_; }
  const ReducedModel& model() const { return model_; }
  bool has_cylinder() const { return cfg_.cylinder.has_value(); }
  bool bench() const { return opt_.bench; }
  int relinearisations() const { return relinearisations_; }
  // Steps the multirate integrator halved on its error estimate (advance_rosenbrock).
  long step_halvings() const { return halvings_; }
  // The RK4 sub-step in use: the file's time_step_s, or less where the seals' friction needs it
  // (bound_step_by_friction).
  double step_s() const { return multirate_ ? cfg_.fast_step_s : step_max_s_; }
  // The integrator in use: multirate when the file asks for it and the plant allows it.
  Integrator integrator() const { return multirate_ ? Integrator::kMultirate : Integrator::kRk4; }

  // State vector and its time derivative, for linear analysis and tests.
  const Eigen::VectorXd& state() const { return x_; }
  void set_state(const Eigen::VectorXd& x) {
    x_ = x;
    w_.time_s = -1e9;  // the multirate integrator's W is of the old state
  }
  Eigen::VectorXd derivative(const Eigen::VectorXd& x, const PlantInputs& in) const;
  // The same into a preallocated vector: no allocation, for the integrator.
  void derivative(const Eigen::VectorXd& x, const PlantInputs& in, Eigen::VectorXd& dx) const;

  // Layout of the state vector.
  int n_q() const { return nq_; }
  int idx_q(int i) const { return i; }
  int idx_qdot(int i) const { return nq_ + i; }
  int idx_pA() const { return 2 * nq_; }
  int idx_pB() const { return 2 * nq_ + 1; }
  int idx_spool() const { return 2 * nq_ + 2; }
  int idx_spool_rate() const { return 2 * nq_ + 3; }
  int idx_line_A() const { return 2 * nq_ + 4; }  // hose pressures (counterbalance only)
  int idx_line_B() const { return 2 * nq_ + 5; }
  int idx_cb_A() const { return 2 * nq_ + 6; }  // counterbalance poppet openings
  int idx_cb_B() const { return 2 * nq_ + 7; }
  int idx_spool_play() const { return 2 * nq_ + 8; }  // metering-edge position behind the play
  int idx_supply() const { return 2 * nq_ + 9; }      // supply pressure
  int idx_pump_flow() const { return 2 * nq_ + 10; }
  static constexpr int kHydraulicStates = 11;  // everything after q, qdot

  // Cylinder kinematics at a hinge angle: stroke (m) and lever arm dy/dtheta (m/rad).
  void linkage(double hinge_angle_rad, double& stroke_m, double& lever_arm_m) const;
  // Effective valve opening for a metering-edge position (the plant's "measured" valve curve;
  // with hysteresis the edges stand up to half its width behind the spool).
  double valve_opening(double spool) const;
  // Generalised forces on q from everything but the cylinder, given the state.
  double gravity_moment_Nm(double hinge_angle_rad) const;
  double static_hinge_angle_rad() const { return theta0_; }
  // Piston area on the A side and on the B side.
  double area_A_m2() const;
  double area_B_m2() const;

 private:
  struct Forces;
  void relinearise(double hinge_angle_rad);
  // What a step does after the integrator: clamps of the spool, poppets and pump; the play; the
  // re-linearisation.
  void project_after_step();
  void step_multirate(double dt_s, const PlantInputs& in);
  // One ROS2 step of h from x_, or steps halved where its error estimate on the stiff pressures
  // says h was too long: a valve opening into a hose with air in it, whose pressure rise
  // steepens as the air compresses (a positive eigenvalue near 1/h).
  void advance_rosenbrock(double h, const PlantInputs& in);
  // One ROS2 step of h at halving level `depth`: false, x_ untouched, where the error estimate
  // asks for a shorter one and kMaxHalvings allows it.
  bool try_rosenbrock(double h, const PlantInputs& in, int depth);
  static constexpr int kMaxHalvings = 6;
  static constexpr double kPressureTolerance_Pa = 1e5;
  static constexpr double kRelativeTolerance = 1e-2;
  long halvings_ = 0;
  // W = I - alpha J for step_multirate(), at the current state (w_).
  void refresh_w(const PlantInputs& in);
  void factor_w(double alpha);
  // d(rod's friction moment)/d(qdot0) at x: r^2 dF/dv.
  double friction_moment_slope(const Eigen::VectorXd& x) const;
  // How often refresh_w runs: once per loop period at the daemon's 500 Hz.
  static constexpr double kJacobianInterval_s = 2e-3 - 1e-9;
  // r = W^-1 r.
  void w_solve(Eigen::VectorXd& r);
  // The hydraulic states' derivatives (into dx's tail) and the state-dependent generalised force
  // on q0 (the rod's moment and the outboard weight's; the bench: the rod's force less the sled's
  // damping), from q0, qdot0 and the hydraulic states alone.
  double hinge_and_hydraulics(const Eigen::VectorXd& x, const PlantInputs& in,
                              Eigen::VectorXd& dx) const;
  // Caches what derivative() would otherwise recompute at every call from the current
  // linearisation: the linkage's constant angles and the mass matrix's arrow structure. Call
  // whenever model_ or theta_ref_ change.
  void prepare_linearisation();
  // The seals' tanh friction is a damper of slope (F_C + F_S) / friction_smoothing_m_s at rest,
  // acting on the smallest mass the piston drives (the hinge's, modes free, at the rod): an
  // eigenvalue of -slope / mass, on the real axis, where explicit RK4 is stable only for
  // |lambda| h < 2.785. On the default plant |lambda| h = 1.76 at 0.2 ms; 18 kN of Coulomb friction
  // makes it 4.7 and the plant chatters (force steps of tens of kN that the watchdog calls
  // force_noisy, damping off as on), where 0.1 and 0.05 ms agree to four digits. So the sub-step
  // is cut to keep |lambda| h <= kFrictionStepBound. Called by prepare_linearisation().
  void bound_step_by_friction();
  static constexpr double kFrictionStepBound = 2.0;
  // linkage() and the gravity moment at theta_ref_ + dq, given cos(dq) and sin(dq).
  void linkage_at(double cos_dq, double sin_dq, double& stroke_m, double& lever_arm_m) const;
  // out = M_r^-1 * Q, in O(n) when M_r is [[m, b^T], [b, I]] (M-normalised modes).
  void solve_mass(const Eigen::VectorXd& Q, Eigen::Ref<Eigen::VectorXd> out) const;
  double stroke_of_state(const Eigen::VectorXd& x) const;
  // Where the metering edges stand: the spool, less the play of the valve's hysteresis.
  double metering_edge(const Eigen::VectorXd& x) const;
  // effective_bulk_modulus_Pa() from a table (linear between 10 kPa points up to 50 MPa, the
  // formula outside): its pow() would be the costliest call of a derivative, five times over.
  double bulk_modulus_Pa(double p_Pa) const;

  PlantConfig cfg_;
  PlantOptions opt_;
  ReducedModel model_;
  int nq_ = 0;
  Eigen::VectorXd x_;
  double t_s_ = 0;
  double theta0_ = 0;     // hinge angle of the start pose
  double theta_ref_ = 0;  // hinge angle of the current linearisation
  double tip_z0_ = 0;
  double p_A0_ = 0, p_B0_ = 0, V_A0_ = 0, V_B0_ = 0;  // oil energy reference
  // A chamber's oil energy reference with air: the compliance integral G and p V / K_eff there.
  struct OilReference {
    double p_Pa = 0, V_m3 = 0, G = 0, integrand = 0;
  };
  OilReference oil_ref_A_, oil_ref_B_;
  int relinearisations_ = 0;
  double step_max_s_ = 0;  // bound_step_by_friction()
  // prepare_linearisation()'s cache.
  Eigen::Vector2d lk_base_m_{0, 0};         // the cylinder's base pivot
  double lk_rod_cos_ = 1, lk_rod_sin_ = 0;  // of the rod arm's angle at theta_ref_
  bool arrow_mass_ = false;                 // M_r's modal block is the identity
  Eigen::VectorXd mass_coupling_;           // M_r(1:, 0): hinge-mode coupling (hinge only)
  double hinge_schur_inv_ = 0;              // 1 / (M_r(0,0) - b.b)
  Eigen::VectorXd modal_stiffness_;         // Omega_i^2 of the retained modes
  Eigen::VectorXd modal_damping_;           // 2 zeta Omega_i (0 without structural damping)
  std::vector<double> modulus_table_Pa_;    // K_eff at i * kModulusTableStep_Pa (air only)
  double modulus_table_last_ = 0;           // its last index: interpolated below it
  // The multirate integrator's W (refresh_w, factor_w), its scratch allocated at each
  // linearisation. Its stiff hydraulic states: the pressures in the chambers, the hoses and the
  // supply line, and the counterbalance poppets (each piloted by the other side's hose: with them
  // explicit, the 18 kN corner's chambers drifted 1 MPa apart from RK4's after a shake).
  static constexpr int kStiffStates = 7;
  static constexpr int kStiffPressures = 5;  // the first five
  int stiff_index(int a) const {
    // pA pB line_A line_B supply cb_A cb_B
    constexpr int kOffset[kStiffStates] = {0, 1, 4, 5, 9, 6, 7};
    return 2 * nq_ + kOffset[a];
  }
  using StiffVector = Eigen::Matrix<double, kStiffStates, 1>;
  using StiffMatrix = Eigen::Matrix<double, kStiffStates, kStiffStates>;
  struct WMatrix {
    double alpha = 0, cv0 = 0, schur_inv = 0;
    double cv0_rest = 0;   // cv0 less the seals' part (friction_moment_slope)
    double a00_rest = 0;   // the arrow's corner less alpha cv0
    double time_s = -1e9;  // of the last refresh_w
    StiffVector p, hv, g;
    StiffMatrix H, Mh_inv;
    Eigen::VectorXd diag_inv, scratch;
  };
  bool multirate_ = false;
  WMatrix w_;
  // RK4 scratch, allocated once.
  mutable Eigen::VectorXd k1_, k2_, k3_, k4_, tmp_, Q_;
};

}  // namespace boomdamp::sim
