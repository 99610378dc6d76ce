#include "boomdamp/sim/structure.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <numbers>
#include <stdexcept>

namespace boomdamp::sim {
namespace {

using Mat6 = Eigen::Matrix<double, 6, 6>;
using Vec6 = Eigen::Matrix<double, 6, 1>;

constexpr double kDegToRad = std::numbers::pi / 180.0;

struct Element {
  int link;
  std::array<int, 6> dofs;  // u1 w1 phi1 u2 w2 phi2, -1 = fixed
  double length_m, angle_rad;
  double mass_per_length_kg_m, EI_N_m2, EA_N;
  Node a, b;
};

// Local stiffness and consistent mass of a planar Euler-Bernoulli frame element, dofs
// [u1 w1 phi1 u2 w2 phi2] (Przemieniecki, Theory of Matrix Structural Analysis, ch. 5 and 11).
Mat6 local_stiffness(double L, double EI, double EA) {
  Mat6 k = Mat6::Zero();
  const double a = EA / L;
  k(0, 0) = a, k(0, 3) = -a, k(3, 0) = -a, k(3, 3) = a;
  const double b = EI / (L * L * L);
  const int w[4] = {1, 2, 4, 5};
  const double kb[4][4] = {{12, 6 * L, -12, 6 * L},
                           {6 * L, 4 * L * L, -6 * L, 2 * L * L},
                           {-12, -6 * L, 12, -6 * L},
                           {6 * L, 2 * L * L, -6 * L, 4 * L * L}};
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) k(w[i], w[j]) = b * kb[i][j];
  return k;
}

Mat6 local_mass(double L, double m_per_L) {
  Mat6 m = Mat6::Zero();
  const double mt = m_per_L * L;
  m(0, 0) = m(3, 3) = mt / 3.0;
  m(0, 3) = m(3, 0) = mt / 6.0;
  const int w[4] = {1, 2, 4, 5};
  const double mb[4][4] = {{156, 22 * L, 54, -13 * L},
                           {22 * L, 4 * L * L, 13 * L, -3 * L * L},
                           {54, 13 * L, 156, -22 * L},
                           {-13 * L, -3 * L * L, -22 * L, 4 * L * L}};
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) m(w[i], w[j]) = mt / 420.0 * mb[i][j];
  return m;
}

// Global -> local: [u_l, w_l] = R^T [u, w]; rotations unchanged.
Mat6 rotation(double angle) {
  const double c = std::cos(angle), s = std::sin(angle);
  Mat6 t = Mat6::Zero();
  for (int n = 0; n < 2; ++n) {
    const int o = 3 * n;
    t(o, o) = c, t(o, o + 1) = s;
    t(o + 1, o) = -s, t(o + 1, o + 1) = c;
    t(o + 2, o + 2) = 1;
  }
  return t;
}

void scatter(Eigen::MatrixXd& global, const Mat6& local, const std::array<int, 6>& dofs) {
  for (int i = 0; i < 6; ++i) {
    if (dofs[i] < 0) continue;
    for (int j = 0; j < 6; ++j) {
      if (dofs[j] < 0) continue;
      global(dofs[i], dofs[j]) += local(i, j);
    }
  }
}

}  // namespace

FrameModel assemble_frame(const PlantConfig& plant, double hinge_angle_rad) {
  FrameModel f;
  const int cyl = plant.cylinder_link();
  f.has_hinge = cyl >= 1;
  f.hinge_angle_rad = hinge_angle_rad;

  std::vector<Element> elements;
  int ndof = 0;
  // Base node: pinned to the turret (translations fixed).
  f.nodes.push_back({0, 0});
  f.node_u.push_back(-1);
  f.node_w.push_back(-1);

  struct Spring {
    int a, b;  // b = -1: to ground
    double k;
  };
  std::vector<Spring> springs;

  double angle = 0;
  int prev_rot = -1;
  for (size_t i = 0; i < plant.links.size(); ++i) {
    const LinkConfig& link = plant.links[i];
    const bool is_hinge = static_cast<int>(i) == cyl;
    angle += is_hinge ? hinge_angle_rad : link.joint_angle_deg * kDegToRad;
    if (static_cast<int>(i) == cyl) f.inner_link_angle_rad = angle - hinge_angle_rad;

    // Rotation dof at the link's base.
    int rot0;
    if (i == 0) {
      if (link.joint_stiffness_N_m_per_rad) {
        rot0 = ndof++;
        springs.push_back({rot0, -1, *link.joint_stiffness_N_m_per_rad});
      } else {
        rot0 = -1;  // clamped
      }
    } else if (is_hinge) {
      rot0 = ndof++;  // free hinge: the cylinder acts here
    } else if (link.joint_stiffness_N_m_per_rad) {
      rot0 = ndof++;
      springs.push_back({prev_rot, rot0, *link.joint_stiffness_N_m_per_rad});
    } else {
      rot0 = prev_rot;  // rigid joint
    }
    if (is_hinge) f.hinge_node = static_cast<int>(f.nodes.size()) - 1;
    if (i > 0) f.joints.push_back({static_cast<int>(f.nodes.size()) - 1, prev_rot, rot0});

    const int n_el = link.elements > 0 ? link.elements : plant.structure.elements_per_link;
    const double le = link.length_m / n_el;
    int node_a = static_cast<int>(f.nodes.size()) - 1;
    int rot_a = rot0;
    for (int e = 0; e < n_el; ++e) {
      const Node a = f.nodes[node_a];
      const Node b{a.x_m + le * std::cos(angle), a.z_m + le * std::sin(angle)};
      f.nodes.push_back(b);
      f.node_u.push_back(ndof++);
      f.node_w.push_back(ndof++);
      const int rot_b = ndof++;
      const int node_b = static_cast<int>(f.nodes.size()) - 1;
      elements.push_back(
          {static_cast<int>(i),
           {f.node_u[node_a], f.node_w[node_a], rot_a, f.node_u[node_b], f.node_w[node_b], rot_b},
           le,
           angle,
           plant.link_mass_per_length_kg_m(i),
           link.bending_stiffness_N_m2,
           link.axial_stiffness_N,
           a,
           b});
      node_a = node_b;
      rot_a = rot_b;
    }
    prev_rot = rot_a;
  }
  f.tip_node = static_cast<int>(f.nodes.size()) - 1;

  f.K = Eigen::MatrixXd::Zero(ndof, ndof);
  f.M = Eigen::MatrixXd::Zero(ndof, ndof);
  f.gravity_N = Eigen::VectorXd::Zero(ndof);
  for (const Element& el : elements) {
    const Mat6 t = rotation(el.angle_rad);
    scatter(f.K, t.transpose() * local_stiffness(el.length_m, el.EI_N_m2, el.EA_N) * t, el.dofs);
    scatter(f.M, t.transpose() * local_mass(el.length_m, el.mass_per_length_kg_m) * t, el.dofs);
    const double q = -el.mass_per_length_kg_m * plant.gravity_m_s2;  // N/m along global z
    const double qa = q * std::sin(el.angle_rad), qt = q * std::cos(el.angle_rad);
    const double L = el.length_m;
    Vec6 fl;
    fl << qa * L / 2, qt * L / 2, qt * L * L / 12, qa * L / 2, qt * L / 2, -qt * L * L / 12;
    const Vec6 fg = t.transpose() * fl;
    for (int i = 0; i < 6; ++i)
      if (el.dofs[i] >= 0) f.gravity_N(el.dofs[i]) += fg(i);
  }
  for (const Spring& s : springs) {
    f.K(s.a, s.a) += s.k;
    if (s.b >= 0) {
      f.K(s.b, s.b) += s.k;
      f.K(s.a, s.b) -= s.k;
      f.K(s.b, s.a) -= s.k;
    }
  }
  // End hose as a point mass at the tip.
  f.M(f.node_u[f.tip_node], f.node_u[f.tip_node]) += plant.tip_mass_kg;
  f.M(f.node_w[f.tip_node], f.node_w[f.tip_node]) += plant.tip_mass_kg;
  f.gravity_N(f.node_w[f.tip_node]) -= plant.tip_mass_kg * plant.gravity_m_s2;

  if (!f.has_hinge) {
    f.L = Eigen::MatrixXd::Identity(ndof, ndof);
    return f;
  }

  // Hinge: the right-hand rotation dof is the base rotation of the cylinder link.
  const Element* first_outboard = nullptr;
  for (const Element& el : elements)
    if (el.link == cyl) {
      first_outboard = &el;
      break;
    }
  const int rot_right = first_outboard->dofs[2];
  int rot_left = -1;
  for (const Element& el : elements)
    if (el.link == cyl - 1) rot_left = el.dofs[5];

  f.L = Eigen::MatrixXd::Zero(ndof, ndof - 1);
  for (int d = 0, col = 0; d < ndof; ++d) {
    if (d == rot_right) continue;
    f.L(d, col++) = 1;
  }
  {
    // Column of rot_left in the locked numbering.
    const int col_left = rot_left < rot_right ? rot_left : rot_left - 1;
    f.L(rot_right, col_left) = 1;
  }

  const Node h = f.nodes[f.hinge_node];
  f.psi = Eigen::VectorXd::Zero(ndof);
  double m_out = 0;
  Eigen::Vector2d first_moment(0, 0);
  for (const Element& el : elements) {
    if (el.link < cyl) continue;
    for (int n = 0; n < 2; ++n) {
      const Node& p = n == 0 ? el.a : el.b;
      const int du = el.dofs[3 * n], dw = el.dofs[3 * n + 1], dr = el.dofs[3 * n + 2];
      if (!(std::abs(p.x_m - h.x_m) < 1e-12 && std::abs(p.z_m - h.z_m) < 1e-12)) {
        f.psi(du) = -(p.z_m - h.z_m);
        f.psi(dw) = p.x_m - h.x_m;
      }
      f.psi(dr) = 1;
    }
    const double me = el.mass_per_length_kg_m * el.length_m;
    m_out += me;
    first_moment += me * Eigen::Vector2d(0.5 * (el.a.x_m + el.b.x_m) - h.x_m,
                                         0.5 * (el.a.z_m + el.b.z_m) - h.z_m);
  }
  const Node tip = f.nodes[f.tip_node];
  f.tip_offset_m = {tip.x_m - h.x_m, tip.z_m - h.z_m};
  m_out += plant.tip_mass_kg;
  first_moment += plant.tip_mass_kg * f.tip_offset_m;
  f.outboard_mass_kg = m_out;
  f.outboard_cm_m = first_moment / m_out;
  return f;
}

LineLoadShapes line_load_shapes(const PlantConfig& plant, const FrameModel& f) {
  const PipelineConfig pipe = plant.pipeline.value_or(PipelineConfig{});
  const double A = pipe.area_m2();
  const int ndof = static_cast<int>(f.K.rows());
  LineLoadShapes out;
  out.friction = out.inertia = out.momentum = Eigen::VectorXd::Zero(ndof);
  double boom_m = 0;
  for (const LinkConfig& l : plant.links) boom_m += l.length_m;
  const double L = boom_m + pipe.end_hose_length_m;
  out.line_length_m = L;
  auto add = [&](Eigen::VectorXd& v, size_t node, const Eigen::Vector2d& force) {
    if (f.node_u[node] >= 0) v(f.node_u[node]) += force.x();
    if (f.node_w[node] >= 0) v(f.node_w[node]) += force.y();
  };
  // Walk the nodes from the base: the line runs along each element; a change of direction between
  // consecutive elements is a bend at their common node.
  double s = 0;
  std::vector<double> s_node(f.nodes.size(), 0.0);  // the line's length from the base
  Eigen::Vector2d e_prev(0, 0);
  for (size_t k = 1; k < f.nodes.size(); ++k) {
    const Eigen::Vector2d d(f.nodes[k].x_m - f.nodes[k - 1].x_m,
                            f.nodes[k].z_m - f.nodes[k - 1].z_m);
    const double le = d.norm();
    const Eigen::Vector2d e = d / le;
    if (k > 1) {
      const Eigen::Vector2d turn = e_prev - e;  // |turn| = 2 sin(theta/2), along the bisector
      if (turn.norm() > 1e-12) {
        const double fall = 1.0 - s / L;
        add(out.friction, k - 1, fall * A * turn);
        add(out.inertia, k - 1, fall * A * turn);
        add(out.momentum, k - 1, turn);
      }
    }
    // Wall shear of the friction pressure's gradient A p / L per metre, along the flow; half to
    // each end of the element (consistent for a uniform axial load).
    const Eigen::Vector2d shear = A / L * le * e;
    add(out.friction, k - 1, 0.5 * shear);
    add(out.friction, k, 0.5 * shear);
    s += le;
    s_node[k] = s;
    e_prev = e;
  }
  // The doglegs: at each joint the line steps off its offset into the swivel on the pin and back,
  // two opposite elbows whose forces p A (e_in - e_out) sum to the joint's bend (above) and whose
  // moments about the pin are -p A h on the inboard link and +p A h on the outboard one, whatever
  // the joint's angle. A rigid joint carries the couple inside itself (its two rotations are one
  // dof: nothing); a sprung joint twists its cylinder's spring; C turns the hinge against the
  // cylinder.
  if (pipe.dogleg_offset_m != 0) {
    const double h = pipe.dogleg_offset_m;
    auto couple = [&](Eigen::VectorXd& v, const FrameModel::Joint& j, double moment) {
      if (j.rot_in >= 0) v(j.rot_in) -= moment;
      if (j.rot_out >= 0) v(j.rot_out) += moment;
    };
    for (const FrameModel::Joint& j : f.joints) {
      const double fall = 1.0 - s_node[static_cast<size_t>(j.node)] / L;
      couple(out.friction, j, fall * A * h);
      couple(out.inertia, j, fall * A * h);
      couple(out.momentum, j, h);
    }
  }
  // The end hose hangs straight down from the tip: its turn, its wall shear and its jet, all
  // carried by the tip (a hose transmits them in tension).
  const Eigen::Vector2d down(0, -1);
  const size_t tip = static_cast<size_t>(f.tip_node);
  const Eigen::Vector2d turn = e_prev - down;
  const double fall_tip = pipe.end_hose_length_m / L;
  add(out.friction, tip, fall_tip * A * turn + fall_tip * A * down);
  add(out.inertia, tip, fall_tip * A * turn);
  // The last turn's -e_out is the jet's reaction: over all bends the momentum term sums to
  // rho Q^2 / A (e_in - e_out), the control volume's balance.
  add(out.momentum, tip, turn);
  return out;
}

ReducedModel reduce(const PlantConfig& plant, double hinge_angle_rad) {
  ReducedModel r;
  r.frame = assemble_frame(plant, hinge_angle_rad);
  const FrameModel& f = r.frame;
  const Eigen::MatrixXd Kl = f.L.transpose() * f.K * f.L;
  const Eigen::MatrixXd Ml = f.L.transpose() * f.M * f.L;
  Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> es(Kl, Ml);
  if (es.info() != Eigen::Success) throw std::runtime_error("structure: eigen solver failed");

  const double omega_cut = 2 * std::numbers::pi * plant.structure.modal_cutoff_hz;
  std::vector<int> keep;
  for (int i = 0; i < es.eigenvalues().size(); ++i) {
    const double w = std::sqrt(std::max(0.0, es.eigenvalues()(i)));
    if (w > omega_cut || static_cast<int>(keep.size()) >= plant.structure.max_modes) break;
    keep.push_back(i);
  }
  if (keep.empty()) throw std::runtime_error("structure: no mode below modal_cutoff_hz");
  const int n = static_cast<int>(keep.size());
  r.omega_rad_s.resize(n);
  Eigen::MatrixXd V(Kl.rows(), n);
  for (int j = 0; j < n; ++j) {
    r.omega_rad_s(j) = std::sqrt(std::max(0.0, es.eigenvalues()(keep[j])));
    V.col(j) = es.eigenvectors().col(keep[j]);
  }
  r.Phi = f.L * V;
  r.gravity_eta = r.Phi.transpose() * f.gravity_N;

  const int h = f.has_hinge ? 1 : 0;
  const int nq = n + h;
  Eigen::MatrixXd T(f.K.rows(), nq);
  if (h) T.col(0) = f.psi;
  T.rightCols(n) = r.Phi;
  r.M_r = T.transpose() * f.M * T;
  r.M_r_inv = r.M_r.inverse();
  r.tip_w_q = T.row(f.node_w[f.tip_node]).transpose();
  const LineLoadShapes line = line_load_shapes(plant, f);
  r.line_q.resize(nq, 3);
  r.line_q.col(0) = T.transpose() * line.friction;
  r.line_q.col(1) = T.transpose() * line.inertia;
  r.line_q.col(2) = T.transpose() * line.momentum;
  return r;
}

std::vector<double> locked_frequencies_hz(const PlantConfig& plant, int count) {
  const int cyl = plant.cylinder_link();
  const double hinge = cyl >= 0 ? plant.links[cyl].joint_angle_deg * kDegToRad : 0.0;
  const FrameModel f = assemble_frame(plant, hinge);
  const Eigen::MatrixXd Kl = f.L.transpose() * f.K * f.L;
  const Eigen::MatrixXd Ml = f.L.transpose() * f.M * f.L;
  Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> es(Kl, Ml, Eigen::EigenvaluesOnly);
  std::vector<double> out;
  for (int i = 0; i < es.eigenvalues().size() && static_cast<int>(out.size()) < count; ++i) {
    out.push_back(std::sqrt(std::max(0.0, es.eigenvalues()(i))) / (2 * std::numbers::pi));
  }
  return out;
}

Eigen::VectorXd locked_static_displacement(const FrameModel& frame, const Eigen::VectorXd& load) {
  const Eigen::MatrixXd Kl = frame.L.transpose() * frame.K * frame.L;
  const Eigen::VectorXd x = Kl.ldlt().solve(frame.L.transpose() * load);
  return frame.L * x;
}

}  // namespace boomdamp::sim
