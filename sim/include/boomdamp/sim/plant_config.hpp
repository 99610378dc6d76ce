// Every physical parameter of a simulated machine, read from a plant TOML file
// (assets/plants/default.toml documents each value and its source).
#pragma once

#include <array>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace boomdamp::sim {

struct LinkConfig {
  std::string name;
  double length_m = 0;
  double mass_per_length_kg_m = 0;
  double bending_stiffness_N_m2 = 0;
  double axial_stiffness_N =
      0;                       // EA; default 20 m^-2 * EI (box section, radius of gyration 0.22 m)
  double joint_angle_deg = 0;  // relative to the previous link; the first link to horizontal
  // Rotational stiffness of the joint at the link's base (its holding cylinder). Absent = the joint
  // is rigid (a clamp). Ignored for the joint driven by the simulated C-cylinder.
  std::optional<double> joint_stiffness_N_m_per_rad;
  int elements = 0;  // 0 = structure.elements_per_link
};

struct StructureConfig {
  int elements_per_link = 8;
  double modal_damping_ratio = 0.01;  // of every fixed-interface elastic mode
  double modal_cutoff_hz = 80;        // elastic modes above are truncated
  int max_modes = 24;
  double relinearise_deg = 2.0;  // re-linearise the elastic model when C moved this far
};

// Redirection mechanism at the cylinder joint (seed Fig. 7): the cylinder runs between a pivot on
// the inner link and a pivot on the outer link, so its lever arm depends on the joint angle.
struct LinkageConfig {
  double base_arm_m = 1.5;        // hinge -> pivot on the inner link
  double base_angle_deg = 225;    // direction of that pivot in the inner link's frame
  double rod_arm_m = 1.5;         // hinge -> pivot on the outer link
  double rod_angle_deg = -45;     // direction of that pivot in the outer link's frame
  double retracted_length_m = 0;  // pin-to-pin length at stroke 0
};

// Measured-style valve curve: effective opening as a function of the spool position. Differs from
// the theoretical straight line by a dead band, an asymmetry and an offset (the paper measured
// one).
struct ValveCurveConfig {
  double dead_band = 0.04;     // |spool - offset| below this passes no flow
  double offset = 0.01;        // spool position of the hydraulic zero
  double gain_positive = 1.0;  // opening per unit spool beyond the dead band, u > 0 (P->A)
  double gain_negative = 0.9;  // same for u < 0 (A->T)
  // Width of the valve's hysteresis in spool (command) units: a play of this total width between
  // the spool and the metering edges, so a slow command sweep up meets a given opening this much
  // later than a sweep down. 0 (absent): none, the old behaviour.
  double hysteresis = 0;
};

// Pilot-operated counterbalance (load-holding) valves on both chambers, mounted on the cylinder
// between its ports and the hoses to the directional valve. Each passes oil into its chamber
// freely through a check valve; out of it only when p_chamber + pilot_ratio * p_pilot exceeds
// the cracking pressure, the pilot being the other chamber's hose. With the directional valve
// neutral its Y-centre vents both hoses to tank, so both valves shut and hold the load.
struct CounterbalanceConfig {
  bool enabled = false;  // absent: the directional valve feeds the chambers directly
  double cracking_pressure_Pa = 21e6;
  double pilot_ratio = 3.0;            // pilot area / seat area
  double full_open_pressure_Pa = 3e6;  // rise of p_chamber + ratio * p_pilot above cracking to full
  double flow_coefficient = 3e-6;      // m^3/(s*sqrt(Pa)) fully open (either direction)
  double time_constant_s = 0.01;       // first-order lag of the poppet's opening
  double check_cracking_pressure_Pa = 0.3e6;  // the free-flow check; fully open at twice this
  double line_volume_m3 = 2e-3;  // hose between the directional valve and this valve, per side
  double neutral_bleed_m3_s_Pa = 1e-11;  // Y-centre: hose -> tank, inside the dead band only
};

struct CylinderConfig {
  std::string joint;  // name of the link whose base joint the cylinder drives ("C")
  double piston_area_m2 = 0;
  double area_ratio = 0;  // phi = A_A / A_B
  double stroke_m = 0;
  double dead_volume_A_m3 = 1e-3;
  double dead_volume_B_m3 = 1e-3;
  double oil_bulk_modulus_Pa = 0;
  double valve_flow_coefficient = 0;  // B_V in m^3/(s*sqrt(Pa)) per metering edge
  double supply_pressure_Pa = 0;
  double tank_pressure_Pa = 0;
  double relief_pressure_Pa = 35e6;
  double relief_flow_gain_m3_s_Pa = 2e-10;  // flow per Pa above the relief setting
  double laminar_pressure_Pa = 2e5;         // below this the orifice flow turns laminar
  double leakage_m3_s_Pa = 2e-14;           // internal leakage A <-> B
  double initial_pressure_B_Pa = 1e6;       // B-side pressure of the held boom at start
  // Seal friction F(v) = (F_C + F_S exp(-(v/v_S)^2)) tanh(v/v_eps) + b v: Coulomb, Stribeck
  // (the extra force to break away from rest, fading over v_S) and viscous.
  double coulomb_friction_N = 1000;
  double stribeck_friction_N = 0;  // absent: no Stribeck peak (the old behaviour)
  double stribeck_velocity_m_s = 0.01;
  double viscous_friction_Ns_per_m = 5000;
  double friction_smoothing_m_s = 2e-3;  // tanh width of the Coulomb term
  double end_stop_stiffness_N_m = 1e8;
  double spool_natural_frequency_hz = 15;
  double spool_damping_ratio = 0.7;
  double spool_max_rate_1_s = 0;  // slew-rate limit of the spool; 0 (absent): none
  // Entrained air: K_eff(p) = 1 / (1/K_oil + a (p_atm/p)^(1/n) / (n p)), a the free-air volume
  // fraction at atmospheric pressure, n its polytropic exponent, K_oil = oil_bulk_modulus_Pa.
  double air_fraction = 0;               // absent: K_eff = K_oil at every pressure
  double air_polytropic_exponent = 1.4;  // adiabatic; 1 = isothermal
  // Supply: a variable pump whose compensator holds supply_pressure_Pa, up to its maximum flow;
  // beyond, the supply pressure sags until the valve passes no more than the pump gives.
  double supply_flow_max_m3_s = 0;        // 0 (absent): an ideal pressure source
  double supply_volume_m3 = 2e-3;         // oil between pump and valve (hose, filter)
  double supply_time_constant_s = 0.02;   // the pump's swivel (displacement) lag
  double supply_pressure_droop_Pa = 1e6;  // compensator: full flow this far below the setting
  double supply_leakage_m3_s_Pa = 2e-12;  // P -> T past the spool (what lets an overshoot decay)
  CounterbalanceConfig counterbalance;
  LinkageConfig linkage;
  ValveCurveConfig valve_curve;
};

struct SensorConfig {
  double position_resolution_m = 1e-5;  // incremental encoder step
  double position_rate_hz = 500;
  double force_noise_N = 300;   // strain-gauge noise, 1 sigma
  double force_offset_N = 800;  // strain-gauge zero error
  double force_rate_hz = 500;
  double pressure_noise_Pa = 2e4;
  double pressure_rate_hz = 500;
  unsigned seed = 1;
};

// The unloaded cylinder on a test bench (seed Fig. 9): only the rod and a sled move.
struct BenchConfig {
  double load_mass_kg = 150;
  double load_damping_Ns_per_m = 2000;
};

// The concrete delivery line along the boom (issue 15): a steel pipe clamped to every link, full of
// concrete while pumping. Absent `[pipeline]`: no line modelled, the plant as before (the links'
// mass_per_length_kg_m is then all there is).
struct PipelineConfig {
  double inner_diameter_m = 0.125;       // DN125, the usual line of a 30-40 m truck boom
  double wall_mass_kg_m = 0;             // steel pipe, couplings and clamps per metre
  double concrete_density_kg_m3 = 2400;  // fresh normal-weight concrete
  bool filled = false;                   // the line full of concrete (pumping or just stopped)
  // true: the links' mass_per_length_kg_m already carry the line full (wall and concrete, as in
  // assets/plants/default.toml); [pipeline] then adds nothing when filled and takes the concrete
  // off when not. false: the links are the bare steel boxes and the line adds to them.
  bool in_link_mass = false;
  // The end hose (rubber, hanging from the tip): its concrete is part of [tip] mass_kg; its length
  // only sets where the line pressure falls to zero (sim/PUMPING.md).
  double end_hose_length_m = 4.0;
  // The doglegs at the joints B, C, D: the line runs beside the links' axis at this offset (+: on
  // the side of the links' local +z, the top of a boom laid out horizontally) and passes each
  // joint through a swivel on the pin, two opposite elbows: the pressure puts a couple p A h
  // across the joint (sim/PUMPING.md). 0: the line on the axis, no dogleg.
  double dogleg_offset_m = 0;
  double area_m2() const;        // inner cross-section
  double concrete_kg_m() const;  // concrete per metre of a full line
  // What the line adds to every link's mass per length (negative: concrete taken off).
  double added_mass_per_length_kg_m() const;
};

// How the plant is integrated (Plant::step). kRk4 is the reference: classical RK4 at
// time_step_s. kMultirate (the name issue 22 gave it) is the fast one: a linearly implicit
// Rosenbrock-W method (ROS2) at fast_step_s, implicit in the few stiff states (plant.cpp).
enum class Integrator { kRk4, kMultirate };
// "rk4" | "multirate" ("rosenbrock" is the same as "multirate"); nullopt for anything else.
std::optional<Integrator> parse_integrator(std::string_view name);
const char* integrator_name(Integrator i);

struct PlantConfig {
  std::string file;
  std::string name;
  double gravity_m_s2 = 9.81;
  std::vector<LinkConfig> links;
  double tip_mass_kg = 0;
  StructureConfig structure;
  std::optional<CylinderConfig> cylinder;
  SensorConfig sensors;
  BenchConfig bench;
  double time_step_s = 2e-4;  // RK4's fixed integration step
  // RK4 until the multirate one agrees with it on the uncertainty set too (README, "The
  // simulator's integrators"); `run --integrator multirate` or integrator = "multirate".
  Integrator integrator = Integrator::kRk4;
  double fast_step_s = 1e-3;  // the multirate integrator's largest step
  std::optional<PipelineConfig> pipeline;

  // The delivery line's length from the boom's base to the end hose's exit.
  double line_length_m() const;
  // A link's mass per length with the delivery line (its own value without [pipeline]).
  double link_mass_per_length_kg_m(size_t link) const;

  // Index of the link whose base joint the cylinder drives, -1 without a cylinder.
  int cylinder_link() const;
};

// A boom pose (issue 15): joint angles by link name, `[pose]` A_deg = 40 ... in a plant or scenario
// file, `--pose A=40,B=-20,C=0,D=-10` on the command line. Each sets that link's joint_angle_deg
// (the first link to horizontal, the others relative to the link before); the cylinder joint's
// angle is reached through the cylinder's stroke (the linkage), which must stay within its stroke.
struct JointAngle {
  std::string link;
  double deg = 0;
};
using Pose = std::vector<JointAngle>;

// "A=40,B=-20,C=0,D=-10" (ConfigError naming the bad part).
Pose parse_pose_arg(std::string_view text);
// `over`'s angles replace `base`'s for the same link, the others are kept.
Pose merge_pose(Pose base, const Pose& over);
// Sets the joint angles; ConfigError for a link the plant does not have or a C angle the
// cylinder cannot reach. `source` names the file or option in the message.
void apply_pose(PlantConfig& plant, const Pose& pose, const std::string& source);
// Pin-to-pin stroke of the cylinder (0 = retracted) at a relative hinge angle: the linkage alone.
double cylinder_stroke_m(const CylinderConfig& c, double hinge_angle_rad);
// What the boom's inclinometers read (BOOM_POSE, issue 18): the first four links' rigid-body
// angles to the horizontal, degrees, the cylinder's joint at `hinge_angle_rad` (the others at
// their joint_angle_deg); 0 for links the plant does not have.
std::array<double, 4> arm_inclinations_deg(const PlantConfig& plant, double hinge_angle_rad);

// Throws boomdamp::ConfigError with one clear line naming the key.
PlantConfig load_plant(const std::string& path);
// The same from text in memory (fuzz targets, tests); `name` stands for the file in messages.
PlantConfig parse_plant(std::string_view text, const std::string& name);

}  // namespace boomdamp::sim
