// Issue 15, the delivery line and the pose, against hand calculations: a filled line on a uniform
// cantilever (distributed mass added: f scales as sqrt(m / (m + dm))), the static C-cylinder force
// at two poses against the moment balance about the hinge (one of them pulling), and the loaders.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <numbers>
#include <sstream>

#include "boomdamp/sim/linear.hpp"
#include "boomdamp/sim/plant.hpp"
#include "boomdamp/sim/scenario.hpp"
#include "boomdamp/sim/structure.hpp"
#include "boomdamp/toml_reader.hpp"

namespace boomdamp::sim {
namespace {

const std::string kAssets = BOOMDAMP_ASSETS;

std::string file_text(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// The default plant's text without its [pipeline] table (what the file was before issue 15).
std::string default_without_pipeline() {
  std::string s = file_text(kAssets + "/plants/default.toml");
  const size_t a = s.find("[pipeline]");
  const size_t b = s.find("\n[", a + 1);
  return s.erase(a, b + 1 - a);
}

TEST(Pipeline, FilledLineOnCantileverScalesFrequencies) {
  // Uniform cantilever, 260 kg/m. A DN125 line (wall 20 kg/m) full of concrete at 2400 kg/m^3
  // adds dm = 20 + 2400 * pi/4 * 0.125^2 = 20 + 29.45 = 49.45 kg/m uniformly: every mode's
  // frequency sqrt(EI/m) beta^2 / (2 pi L^2) scales by sqrt(260 / 309.45) = 0.9166.
  const std::string base = file_text(kAssets + "/plants/cantilever.toml");
  const PlantConfig bare = parse_plant(base, "cantilever");
  const PlantConfig full =
      parse_plant(base + "\n[pipeline]\nwall_mass_kg_m = 20\nfilled = true\n", "cantilever+line");
  const PlantConfig empty = parse_plant(
      base + "\n[pipeline]\nwall_mass_kg_m = 20\nfilled = false\n", "cantilever+empty line");
  const double dm_full = 20 + 2400 * std::numbers::pi / 4 * 0.125 * 0.125;
  EXPECT_NEAR(full.pipeline->added_mass_per_length_kg_m(), dm_full, 1e-9);
  const auto f0 = locked_frequencies_hz(bare, 3);
  const auto f1 = locked_frequencies_hz(full, 3);
  const auto f2 = locked_frequencies_hz(empty, 3);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(f1[i] / f0[i] / std::sqrt(260 / (260 + dm_full)), 1.0, 0.01) << "mode " << i + 1;
    EXPECT_NEAR(f2[i] / f0[i] / std::sqrt(260 / (260 + 20.0)), 1.0, 0.01) << "mode " << i + 1;
  }
}

TEST(Pipeline, DefaultPlantIsTodaysPlantBitForBit) {
  // The default plant's links carry the full line already (in_link_mass = true): its [pipeline]
  // must change nothing, to the last bit.
  const PlantConfig with = load_plant(kAssets + "/plants/default.toml");
  const PlantConfig without = parse_plant(default_without_pipeline(), "default without line");
  ASSERT_TRUE(with.pipeline && !without.pipeline);
  const FrameModel a = assemble_frame(with, 0), b = assemble_frame(without, 0);
  EXPECT_TRUE(a.M == b.M);
  EXPECT_TRUE(a.gravity_N == b.gravity_N);
  EXPECT_EQ(analyse_blocked(with).frequencies_hz, analyse_blocked(without).frequencies_hz);
}

TEST(Pipeline, EmptyLineRaisesTheDefaultBoomsModes) {
  // Published measurements: every natural frequency falls by more than 10 % with the pipe full.
  PlantConfig p = load_plant(kAssets + "/plants/default.toml");
  const auto full = analyse_blocked(p).frequencies_hz;
  p.pipeline->filled = false;
  const auto empty = analyse_blocked(p).frequencies_hz;
  for (int i = 0; i < 3; ++i) EXPECT_GT(empty[i] / full[i], 1.10) << "mode " << i + 1;
}

TEST(Pipeline, BadKeysNameThemselves) {
  const std::string base = file_text(kAssets + "/plants/cantilever.toml");
  EXPECT_THROW(parse_plant(base + "\n[pipeline]\nfilled = true\n", "x"), ConfigError);  // no wall
  EXPECT_THROW(parse_plant(base + "\n[pipeline]\nwall_mass_kg_m = 20\nfiled = true\n", "x"),
               ConfigError);
  try {
    parse_plant(base +
                    "\n[pipeline]\nwall_mass_kg_m = 20\nin_link_mass = true\n"
                    "concrete_density_kg_m3 = 4000\ninner_diameter_m = 0.5\n",
                "x");
    FAIL() << "an empty line lighter than the concrete taken off";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("in_link_mass"), std::string::npos) << e.what();
  }
}

double static_force_at(const Pose& pose) {
  PlantConfig p = load_plant(kAssets + "/plants/default.toml");
  apply_pose(p, pose, "test");
  return analyse_blocked(p).static_cylinder_force_N;
}

TEST(Pose, StaticCForceAgainstTheMomentBalance) {
  // Moment about the C hinge of link C (1105 kg at 4.25 m), link D (720 kg at 8.5 + 4.5 m) and the
  // tip (250 kg at 8.5 + 9 m), with phi_C, phi_D the absolute angles of links C and D:
  //   M = g [1105*4.25 cos phi_C + 720 (8.5 cos phi_C + 4.5 cos phi_D)
  //          + 250 (8.5 cos phi_C + 9 cos phi_D)]
  //     = g [(4696.25 + 6120 + 2125) cos phi_C + (3240 + 2250) cos phi_D]
  //     = 9.81 (12941.25 cos phi_C + 5490 cos phi_D).
  // Lever arm (linkage of [cylinder.linkage], pivots 1.5 m from the hinge at 225 deg in B's frame
  // and -45 deg + C in C's): r = 1.5^2 sin(alpha)/l with alpha = 90 deg + C the angle between the
  // pivot arms and l = sqrt(1.5^2 + 1.5^2 - 2 1.5^2 cos alpha) = sqrt(4.5 (1 + sin C)).
  //
  // Pose 1, A=40 B=-20 C=0 D=-10: phi_C = 20 deg, phi_D = 10 deg;
  //   M = 9.81 (12941.25 * 0.939693 + 5490 * 0.984808) = 9.81 * 17567.4 = 172.34 kN m;
  //   r = 2.25 / 2.12132 = 1.06066 m;  F = 172.34 / 1.06066 = 162.48 kN (pushing).
  // Pose 2, A=75 B=10 C=20 D=0 (a tower): phi_C = phi_D = 105 deg, cos = -0.258819;
  //   M = 9.81 * 18431.25 * (-0.258819) = -46.80 kN m (the weight behind the hinge);
  //   l = sqrt(4.5 (1 + 0.342020)) = 2.45747 m, r = 2.25 cos(20 deg) / 2.45747 = 0.86036 m;
  //   F = -46.80 / 0.86036 = -54.39 kN: the cylinder pulls.
  EXPECT_NEAR(static_force_at({{"A", 40}, {"B", -20}, {"C", 0}, {"D", -10}}) / 162.48e3, 1.0, 1e-3);
  EXPECT_NEAR(static_force_at({{"A", 75}, {"B", 10}, {"C", 20}, {"D", 0}}) / -54.39e3, 1.0, 1e-3);
}

TEST(Pose, PullingCylinderHoldsItsPose) {
  // At the tower pose the rod side carries the load: p_B above p_A * phi, both above tank, and
  // with the valve closed the boom stays where it is (no drift, no blow-up).
  PlantConfig p = load_plant(kAssets + "/plants/default.toml");
  apply_pose(p, {{"A", 75}, {"B", 10}, {"C", 20}, {"D", 0}}, "test");
  Plant plant(p);
  const Truth t0 = plant.truth();
  EXPECT_NEAR(t0.hydraulic_force_N / -54.39e3, 1.0, 1e-3);
  EXPECT_GT(t0.p_B_Pa, t0.p_A_Pa * p.cylinder->area_ratio);
  EXPECT_GT(t0.p_A_Pa, p.cylinder->tank_pressure_Pa);
  plant.step(5.0, PlantInputs{});
  const Truth t1 = plant.truth();
  EXPECT_LT(std::abs(t1.tip_z_m), 2e-3);
  EXPECT_LT(std::abs(t1.piston_position_m - t0.piston_position_m), 2e-4);
  EXPECT_NEAR(t1.hydraulic_force_N / t0.hydraulic_force_N, 1.0, 0.02);
}

TEST(Pose, ParsedMergedAndChecked) {
  const Pose p = parse_pose_arg("A=40,B=-20,C=0,D=-10");
  ASSERT_EQ(p.size(), 4u);
  EXPECT_EQ(p[1].link, "B");
  EXPECT_EQ(p[1].deg, -20);
  const Pose m = merge_pose({{"A", 10}, {"C", 5}}, {{"C", -5}, {"D", 3}});
  ASSERT_EQ(m.size(), 3u);
  EXPECT_EQ(m[1].deg, -5);
  EXPECT_EQ(m[2].link, "D");
  for (const char* bad : {"", "A", "A=", "=3", "A=x", "A=200", "A=1,", "A=1;B=2"}) {
    EXPECT_THROW(parse_pose_arg(bad), ConfigError) << bad;
  }
  PlantConfig plant = load_plant(kAssets + "/plants/default.toml");
  EXPECT_THROW(apply_pose(plant, {{"E", 3}}, "t"), ConfigError);
  // C reaches -35.6 .. 56.3 deg through its 1.5 m stroke.
  EXPECT_NO_THROW(apply_pose(plant, {{"C", 55}}, "t"));
  EXPECT_NO_THROW(apply_pose(plant, {{"C", -35}}, "t"));
  EXPECT_THROW(apply_pose(plant, {{"C", 57}}, "t"), ConfigError);
  EXPECT_THROW(apply_pose(plant, {{"C", -36}}, "t"), ConfigError);
  EXPECT_NEAR(cylinder_stroke_m(*plant.cylinder, 0), 0.75, 1e-4);
}

TEST(Pose, FromPlantAndScenarioFiles) {
  const PlantConfig p =
      parse_plant(default_without_pipeline() + "\n[pose]\nA_deg = 40\nC_deg = 10\n", "posed plant");
  EXPECT_EQ(p.links[0].joint_angle_deg, 40);
  EXPECT_EQ(p.links[2].joint_angle_deg, 10);
  EXPECT_EQ(p.links[1].joint_angle_deg, 0);
  EXPECT_THROW(parse_plant(default_without_pipeline() + "\n[pose]\nA = 40\n", "x"), ConfigError);
  EXPECT_THROW(parse_plant(default_without_pipeline() + "\n[pose]\nC_deg = 80\n", "x"),
               ConfigError);
  const Scenario s = parse_scenario("duration_s = 1\n[pose]\nB_deg = -20\nD_deg = 5\n", "sc");
  ASSERT_EQ(s.pose.size(), 2u);
  EXPECT_EQ(s.pose[0].link, "B");
  EXPECT_EQ(s.pose[1].deg, 5);
  for (const char* f : {"pose-folded.toml", "pose-tower.toml"}) {
    const Scenario sc = load_scenario(kAssets + "/scenarios/" + f);
    PlantConfig q = load_plant(kAssets + "/plants/default.toml");
    EXPECT_NO_THROW(apply_pose(q, sc.pose, f)) << f;
  }
}

// Two links, no cylinder, no gravity: A 9 m horizontal, B 8.5 m turned up by 30 deg at its joint.
PlantConfig bent_line_plant() {
  return parse_plant(R"(
name = "one bend"
gravity_m_s2 = 0
[[links]]
name = "A"
length_m = 9.0
mass_per_length_kg_m = 260
bending_stiffness_N_m2 = 9.0e8
joint_angle_deg = 0
[[links]]
name = "B"
length_m = 8.5
mass_per_length_kg_m = 190
bending_stiffness_N_m2 = 4.5e8
joint_angle_deg = 30
[tip]
mass_kg = 0
[pipeline]
wall_mass_kg_m = 20
filled = true
end_hose_length_m = 4
)",
                     "one bend");
}

TEST(Pumping, BendForceOfOnePressurePulse) {
  // A pressure pulse of 8.5 MPa at the boom's base. The line pressure falls linearly to zero at
  // the hose's exit, 9 + 8.5 + 4 = 21.5 m downstream, so at the bend (9 m) it is
  //   p = 8.5e6 * 12.5 / 21.5 = 4.9419 MPa.
  // DN125: A = pi/4 * 0.125^2 = 0.0122718 m^2; the bend turns by 30 deg:
  //   F = p A 2 sin(15 deg) = 4.9419e6 * 0.0122718 * 0.517638 = 31.39 kN,
  // along the bisector e_in - e_out = (1, 0) - (cos 30, sin 30) = (0.13397, -0.5): outward of
  // the bend, 75 deg below the horizontal.
  const PlantConfig p = bent_line_plant();
  const FrameModel f = assemble_frame(p, 0);
  const LineLoadShapes line = line_load_shapes(p, f);
  EXPECT_NEAR(line.line_length_m, 21.5, 1e-12);
  const int joint = p.structure.elements_per_link;  // node at the end of link A
  ASSERT_NEAR(f.nodes[joint].x_m, 9.0, 1e-9);
  const double pulse_Pa = 8.5e6;
  const Eigen::Vector2d F(line.inertia(f.node_u[joint]) * pulse_Pa,
                          line.inertia(f.node_w[joint]) * pulse_Pa);
  EXPECT_NEAR(F.norm() / 31.39e3, 1.0, 1e-3) << F.transpose();
  EXPECT_NEAR(std::atan2(F.y(), F.x()) * 180 / std::numbers::pi, -75.0, 1e-6);
  // Nowhere else along the straight runs does the pulse push (the hose's turn is at the tip).
  for (int n = 1; n < static_cast<int>(f.nodes.size()) - 1; ++n) {
    if (n == joint) continue;
    EXPECT_EQ(line.inertia(f.node_w[n]), 0) << "node " << n;
  }
  // The friction pressure's forces on the free line sum to the entry force p A e_in (what the
  // pinned base takes): bends and wall shear balance the pressure everywhere else.
  Eigen::Vector2d sum(0, 0);
  for (size_t n = 1; n < f.nodes.size(); ++n) {
    sum += Eigen::Vector2d(line.friction(f.node_u[n]), line.friction(f.node_w[n]));
  }
  const double A = std::numbers::pi / 4 * 0.125 * 0.125;
  // Half the first element's shear sits on the pinned base node: the rest is A (1 - le/2/L).
  const double le = 9.0 / p.structure.elements_per_link;
  EXPECT_NEAR(sum.x() / (A * (1 - 0.5 * le / 21.5)), 1.0, 1e-9);
  EXPECT_NEAR(sum.y(), 0, 1e-12);
}

TEST(Pumping, DoglegCoupleAcrossEachJoint) {
  // The default boom (A 9, B 8.5, C 8.5, D 9 m, all horizontal, hose 4 m: L = 39 m) with its line
  // h = 0.35 m beside the links' axis. At the C hinge, 17.5 m down the line, the friction
  // pressure is p (1 - 17.5/39) = 0.551282 p, and the doglegs' couple on the hinge coordinate per
  // Pa at the base is
  //   0.551282 * A h = 0.551282 * 0.0122718 * 0.35 = 2.36785e-3 N m / Pa,
  // per Pa of momentum flux h = 0.35 m. At 6.5 MPa: 15.39 kN m, which the C-cylinder (lever arm
  // 1.06066 m at C = 0, see StaticCForceAgainstTheMomentBalance) takes as 14.51 kN.
  const PlantConfig with = load_plant(kAssets + "/plants/default.toml");
  ASSERT_TRUE(with.pipeline.has_value());
  ASSERT_NEAR(with.pipeline->dogleg_offset_m, 0.35, 1e-12);
  PlantConfig without = with;
  without.pipeline->dogleg_offset_m = 0;
  const ReducedModel a = reduce(with, 0), b = reduce(without, 0);
  const double per_Pa = a.line_q(0, 0) - b.line_q(0, 0);
  EXPECT_NEAR(per_Pa / 2.36785e-3, 1.0, 1e-5);
  EXPECT_NEAR((a.line_q(0, 1) - b.line_q(0, 1)) / 2.36785e-3, 1.0, 1e-5);  // inertia: the same
  EXPECT_NEAR(a.line_q(0, 2) - b.line_q(0, 2), 0.35, 1e-9);                // momentum: h
  Plant plant(with);
  double stroke = 0, lever = 0;
  plant.linkage(plant.static_hinge_angle_rad(), stroke, lever);
  EXPECT_NEAR(6.5e6 * per_Pa / lever / 14.51e3, 1.0, 1e-3);
  // At the sprung joints B and D the couple is -M on the inboard rotation and +M on the outboard
  // one; nothing at the turret (the riser is left out).
  const FrameModel f = assemble_frame(with, 0);
  const LineLoadShapes la = line_load_shapes(with, f), lb = line_load_shapes(without, f);
  ASSERT_EQ(f.joints.size(), 3U);
  const double A = std::numbers::pi / 4 * 0.125 * 0.125;
  const double s_joint[3] = {9.0, 17.5, 26.0};
  for (int k = 0; k < 3; ++k) {
    const FrameModel::Joint& j = f.joints[static_cast<size_t>(k)];
    ASSERT_NE(j.rot_in, j.rot_out) << "every joint of this boom is sprung or the hinge";
    const double M = (1 - s_joint[k] / 39.0) * A * 0.35;
    EXPECT_NEAR(la.friction(j.rot_in) - lb.friction(j.rot_in), -M, 1e-12) << k;
    EXPECT_NEAR(la.friction(j.rot_out) - lb.friction(j.rot_out), M, 1e-12) << k;
  }
  EXPECT_NEAR((la.friction - lb.friction).sum(), 0, 1e-15);
}

Excitation pump(double rate_m3_h) {
  Excitation e;
  e.kind = ExcitationKind::kPumping;
  e.rate_m3_h = rate_m3_h;
  e.stroke_volume_m3 = 0.0873;
  e.switch_time_s = 0.2;
  e.ramp_time_s = 0.15;
  e.start_s = 1;
  e.end_s = 100;
  return e;
}

TEST(Pumping, StrokeTiming) {
  // 160 m^3/h = 0.044444 m^3/s with 87.3 L strokes: T = 0.0873 / 0.044444 = 1.96425 s (30.5
  // strokes a minute). Each stroke: the switch (no flow) for 0.2 s, a 0.15 s half-cosine ramp
  // up, full flow Q = 0.0873 / (1.96425 - 0.2 - 0.15) = 0.054081 m^3/s, a 0.15 s ramp down.
  const Excitation e = pump(160);
  const double T = 0.0873 / (160.0 / 3600);
  EXPECT_NEAR(pump_stroke_period_s(e, 0), T, 1e-12);
  for (int k = 0; k < 5; ++k) {
    const double t_switch = 1 + k * T;
    for (double d : {1e-6, 0.05, 0.1, 0.1999}) {
      const PumpFlow f = pump_flow(e, t_switch + d, 0);
      EXPECT_TRUE(f.switching) << k << " " << d;
      EXPECT_EQ(f.flow_m3_s, 0) << k << " " << d;
      EXPECT_EQ(f.stroke, k);
    }
    EXPECT_GT(pump_flow(e, t_switch + 0.2001, 0).flow_m3_s, 0);
    EXPECT_FALSE(pump_flow(e, t_switch + 0.2001, 0).switching);
    EXPECT_NEAR(pump_flow(e, t_switch + 0.35, 0).flow_m3_s, 0.0873 / (T - 0.35), 1e-12);
    EXPECT_GT(pump_flow(e, t_switch - 1e-6, 0).flow_m3_s, -1e-12);
    EXPECT_LT(pump_flow(e, t_switch - 1e-6, 0).flow_m3_s, 1e-6);  // ramped down to the switch
  }
  // One stroke delivers its volume: the mean rate is what was asked for.
  double v = 0;
  const int n = 200000;
  for (int i = 0; i < n; ++i) v += pump_flow(e, 1 + (i + 0.5) * T / n, 0).flow_m3_s * T / n;
  EXPECT_NEAR(v / 0.0873, 1.0, 1e-6);
  // Nothing before start_s or after end_s; frequency 0 runs at the first mode.
  EXPECT_EQ(pump_flow(e, 0.5, 0).stroke, -1);
  EXPECT_EQ(pump_flow(e, 100.5, 0).flow_m3_s, 0);
  Excitation f = pump(0);
  f.rate_m3_h = 0;
  f.stroke_frequency_hz = 0;
  EXPECT_NEAR(pump_stroke_period_s(f, 0.81), 1 / 0.81, 1e-12);
  EXPECT_THROW(pump_stroke_period_s(f, 2.0), std::invalid_argument);  // 0.5 s < 0.2 + 2 * 0.15
}

TEST(Pumping, LineLoadOfTheStroke) {
  // At full flow the friction pressure is the set line pressure, the momentum flux rho Q^2 / A;
  // in the ramp up the column's acceleration adds rho L dQ/dt / A.
  const PlantConfig p = load_plant(kAssets + "/plants/default.toml");
  const Excitation e = [] {
    Excitation x = pump(160);
    x.line_pressure_Pa = 6.5e6;
    return x;
  }();
  const double T = pump_stroke_period_s(e, 0), A = std::numbers::pi / 4 * 0.125 * 0.125;
  const double Q = 0.0873 / (T - 0.35);
  const LineLoad full = line_load({e}, 1 + 0.5 * T, 0, p);
  EXPECT_NEAR(full.pressure_Pa, 6.5e6, 1e-6);
  EXPECT_NEAR(full.momentum_flux_Pa, 2400 * Q * Q / A, 1e-9);
  EXPECT_EQ(full.inertial_pressure_Pa, 0);
  const LineLoad ramp = line_load({e}, 1 + 0.2 + 0.075, 0, p);  // mid-ramp: dQ/dt = Q pi / (2 tr)
  EXPECT_NEAR(ramp.inertial_pressure_Pa / (2400 * 39.0 * Q * std::numbers::pi / 0.3 / A), 1.0,
              1e-9);
  EXPECT_NEAR(ramp.pressure_Pa, 0.5 * 6.5e6, 1e-6);
  const LineLoad sw = line_load({e}, 1 + 0.1, 0, p);
  EXPECT_EQ(sw.pressure_Pa, 0);
  EXPECT_EQ(sw.momentum_flux_Pa, 0);
}

TEST(Pumping, ScenarioKeysAndFiles) {
  const std::string head = "duration_s = 60\n[excitation]\nkind = \"pumping\"\n";
  EXPECT_NO_THROW(parse_scenario(head + "rate_m3_h = 100\n", "x"));
  EXPECT_THROW(parse_scenario(head + "rate_m3_h = 100\nstroke_frequency_hz = 0.4\n", "x"),
               ConfigError);
  EXPECT_THROW(parse_scenario(head + "line_pressure_Pa = 6e6\n", "x"), ConfigError);
  EXPECT_THROW(parse_scenario(head + "stroke_frequency_hz = 2\n", "x"), ConfigError);  // too short
  EXPECT_THROW(parse_scenario(head + "rate_m3_h = 100\namplitude_N = 3\n", "x"), ConfigError);
  for (const char* f : {"pumping-resonant.toml", "pumping-nominal.toml", "pump-start.toml"}) {
    const Scenario s = load_scenario(kAssets + "/scenarios/" + f);
    EXPECT_TRUE(std::any_of(s.excitations.begin(), s.excitations.end(), [](const Excitation& e) {
      return e.kind == ExcitationKind::kPumping;
    })) << f;
  }
}

}  // namespace
}  // namespace boomdamp::sim
