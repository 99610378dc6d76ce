// The plant: the flexible boom (reduced frame model), the C-joint differential cylinder with its
// valve (seed eqs. 11-12 in full), and ground truth. Pure: no I/O, no clock; time advances only by
// step(). A bench mode replaces the boom by the dismounted cylinder driving a small sled (seed Fig. 9).
#pragma once

#include <Eigen/Dense>
#include <optional>

#include "boomdamp/sim/plant_config.hpp"
#include "boomdamp/sim/structure.hpp"

namespace boomdamp::sim {

struct PlantInputs {
  double valve_command = 0;  // u in [-1, 1], + extends
  bool valve_enable = false;  // false: the spool returns to its spring-centred neutral
  double tip_force_N = 0;     // vertical force on the end hose, + up
};

// Ground truth, never seen by the controller directly.
struct Truth {
  double time_s = 0;
  double piston_position_m = 0;   // stroke, 0 = retracted
  double piston_velocity_m_s = 0;
  double hydraulic_force_N = 0;   // p_A*A_A - p_B*A_B
  double rod_force_N = 0;         // what the rod transmits: hydraulic force minus friction
  double p_A_Pa = 0, p_B_Pa = 0, p0_Pa = 0;
  double spool = 0;               // spool position, normalised
  double valve_opening = 0;       // effective opening after the valve curve
  double hinge_angle_rad = 0;     // relative angle of the cylinder joint
  double lever_arm_m = 0;         // d(stroke)/d(angle)
  double tip_z_m = 0;             // vertical tip displacement from the start pose
  double boom_energy_J = 0;       // kinetic + elastic + gravity (mechanical part only)
  double oil_energy_J = 0;        // energy stored in compressed oil (valve closed reference)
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
  bool bench = false;            // cylinder on a test bench instead of the boom
  bool structural_damping = true;
  bool friction = true;
  bool leakage = true;
  bool coulomb_friction = true;  // off for linearisation (not differentiable at rest)
};

class Plant {
 public:
  explicit Plant(const PlantConfig& config, PlantOptions options = {});

  // Static equilibrium at the file's pose: valve closed, boom held by the oil columns.
  void reset_static();
  // Advances by dt_s in fixed sub-steps of config.time_step_s (classical RK4).
  void step(double dt_s, const PlantInputs& in);

  Truth truth() const;
  double time_s() const { return t_s_; }
  const PlantConfig& config() const { return cfg_; }
  const ReducedModel& model() const { return model_; }
  bool has_cylinder() const { return cfg_.cylinder.has_value(); }
  bool bench() const { return opt_.bench; }
  int relinearisations() const { return relinearisations_; }

  // State vector and its time derivative, for linear analysis and tests.
  const Eigen::VectorXd& state() const { return x_; }
  void set_state(const Eigen::VectorXd& x) { x_ = x; }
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

  // Cylinder kinematics at a hinge angle: stroke (m) and lever arm dy/dtheta (m/rad).
  void linkage(double hinge_angle_rad, double& stroke_m, double& lever_arm_m) const;
  // Effective valve opening for a spool position (the plant's "measured" valve curve).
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
  // Caches what derivative() would otherwise recompute at every call from the current
  // linearisation: the linkage's constant angles and the mass matrix's arrow structure. Call
  // whenever model_ or theta_ref_ change.
  void prepare_linearisation();
  // linkage() and the gravity moment at theta_ref_ + dq, given cos(dq) and sin(dq).
  void linkage_at(double cos_dq, double sin_dq, double& stroke_m, double& lever_arm_m) const;
  // out = M_r^-1 * Q, in O(n) when M_r is [[m, b^T], [b, I]] (M-normalised modes).
  void solve_mass(const Eigen::VectorXd& Q, Eigen::Ref<Eigen::VectorXd> out) const;
  double stroke_of_state(const Eigen::VectorXd& x) const;

  PlantConfig cfg_;
  PlantOptions opt_;
  ReducedModel model_;
  int nq_ = 0;
  Eigen::VectorXd x_;
  double t_s_ = 0;
  double theta0_ = 0;      // hinge angle of the start pose
  double theta_ref_ = 0;   // hinge angle of the current linearisation
  double tip_z0_ = 0;
  double p_A0_ = 0, p_B0_ = 0, V_A0_ = 0, V_B0_ = 0;  // oil energy reference
  int relinearisations_ = 0;
  // prepare_linearisation()'s cache.
  Eigen::Vector2d lk_base_m_{0, 0};           // the cylinder's base pivot
  double lk_rod_cos_ = 1, lk_rod_sin_ = 0;    // of the rod arm's angle at theta_ref_
  bool arrow_mass_ = false;                   // M_r's modal block is the identity
  Eigen::VectorXd mass_coupling_;             // M_r(1:, 0): hinge-mode coupling (hinge only)
  double hinge_schur_inv_ = 0;                // 1 / (M_r(0,0) - b.b)
  // RK4 scratch, allocated once.
  mutable Eigen::VectorXd k1_, k2_, k3_, k4_, tmp_, Q_;
};

}  // namespace boomdamp::sim
