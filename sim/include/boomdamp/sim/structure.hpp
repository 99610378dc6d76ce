// The boom's structure: planar Euler-Bernoulli frame elements (Hermite cubic bending, linear axial)
// assembled for one pose, and its reduction to few coordinates.
//
// Why this formulation: the only joint that moves much is the cylinder joint C. Its relative angle
// theta is kept as a nonlinear coordinate (gravity moment, lever arm and cylinder stroke are
// evaluated at the true angle); the elastic deformation is expanded in the fixed-interface modes of
// the boom with C locked (Craig-Bampton with the hinge rotation as the one boundary coordinate).
// When theta leaves the angle the modes were computed at by more than `relinearise_deg`, the plant
// re-assembles at the new pose and projects the elastic state onto the new modes.
#pragma once

#include <Eigen/Dense>
#include <vector>

#include "boomdamp/sim/plant_config.hpp"

namespace boomdamp::sim {

struct Node {
  double x_m = 0, z_m = 0;
};

struct FrameModel {
  // Full finite-element model of the free-hinge structure (C not connected; without a cylinder the
  // plain structure). DOF order per node: u (x), w (z), then rotation dofs.
  Eigen::MatrixXd K;          // N/m, N/rad ...
  Eigen::MatrixXd M;          // kg, kg m ...
  Eigen::VectorXd gravity_N;  // consistent nodal gravity loads
  std::vector<Node> nodes;
  std::vector<int> node_u, node_w;  // dof index of each node's translations (-1 = fixed)
  int tip_node = 0;
  // The joints between links (B, C, D; not the turret's): the node, the rotation dof of the
  // inboard link's end and of the outboard link's base (the same dof at a rigid joint; a spring
  // between them at a sprung one; at C the free hinge's).
  struct Joint {
    int node = 0;
    int rot_in = -1, rot_out = -1;
  };
  std::vector<Joint> joints;
  // Locked-hinge transformation: full = L * locked (identity without a cylinder).
  Eigen::MatrixXd L;
  // Hinge data (valid with a cylinder).
  bool has_hinge = false;
  int hinge_node = 0;
  Eigen::VectorXd psi;  // rigid rotation of the outboard part about the hinge, per rad
  double outboard_mass_kg = 0;
  Eigen::Vector2d outboard_cm_m{0, 0};  // CM of links C.. and tip relative to the hinge (x, z)
  Eigen::Vector2d tip_offset_m{0, 0};   // tip node relative to the hinge
  double inner_link_angle_rad = 0;      // absolute angle of the link inboard of the hinge
  double hinge_angle_rad = 0;           // relative hinge angle this model was assembled at
};

// Assembles the frame at the file's pose, with the cylinder joint's relative angle replaced by
// `hinge_angle_rad` (ignored without a cylinder).
FrameModel assemble_frame(const PlantConfig& plant, double hinge_angle_rad);

// The delivery line's loads while pumping (issue 15, sim/PUMPING.md), as nodal force vectors in
// full dofs per Pa of three pressures:
//  - friction: the pump's line pressure at the boom's base, falling linearly along the line to
//    zero at the end hose's exit; it acts at every bend (p A 2 sin(theta/2) along the bisector,
//    the joints and the hose's turn at the tip) and as wall shear along every straight run;
//  - inertia: the pressure that accelerates the concrete column (rho L dQ/dt / A at the base,
//    falling the same way): at the bends only (it moves the concrete, not the wall);
//  - momentum: rho Q^2 / A at every bend, and the jet leaving the hose (at the tip).
struct LineLoadShapes {
  Eigen::VectorXd friction, inertia, momentum;
  double line_length_m = 0;  // boom line plus end hose
};
LineLoadShapes line_load_shapes(const PlantConfig& plant, const FrameModel& frame);

// The reduced model: q = [theta - theta_ref (if hinge), eta_1..eta_n].
struct ReducedModel {
  FrameModel frame;
  Eigen::MatrixXd Phi;  // full dofs x n: locked modes expanded to the full dofs, M-normalised
  Eigen::VectorXd omega_rad_s;  // of each retained mode
  Eigen::MatrixXd M_r;          // reduced mass matrix (identity block for the modes)
  Eigen::MatrixXd M_r_inv;
  Eigen::VectorXd gravity_eta;  // Phi^T * gravity (constant generalised gravity of the modes)
  Eigen::VectorXd tip_w_q;      // generalised force per N of vertical tip force, over q
  // Generalised forces of line_load_shapes() per Pa: columns friction, inertia, momentum.
  Eigen::Matrix<double, Eigen::Dynamic, 3> line_q;
  int n_modes() const { return static_cast<int>(omega_rad_s.size()); }
  int n_q() const { return n_modes() + (frame.has_hinge ? 1 : 0); }
};

ReducedModel reduce(const PlantConfig& plant, double hinge_angle_rad);

// All eigenfrequencies (Hz) of the structure with the hinge locked (or of the plain structure).
std::vector<double> locked_frequencies_hz(const PlantConfig& plant, int count);

// Static displacement of the locked structure under a nodal load vector in full dofs.
Eigen::VectorXd locked_static_displacement(const FrameModel& frame, const Eigen::VectorXd& load);

}  // namespace boomdamp::sim
