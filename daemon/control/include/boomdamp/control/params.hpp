// Every parameter of the damping controller, declared once: key, default, min, max, unit, who may
// change it. The daemon's config loader, its IPC "set" command and the HMI's limits all read this
// one table; the daemon, not the HMI, enforces it.
//
// These are the controller's *nominal* view of the machine. They come from the daemon's config,
// never from a plant file: a real controller does not know the plant exactly.
#pragma once

#include <array>
#include <cstddef>
#include <optional>
#include <string>
#include <string_view>

namespace boomdamp::control {

// The measured valve curve (seed section 3): effective opening as a function of the command,
// sampled at increasing commands. At most kMaxCurvePoints points; fixed size so the RT thread can
// copy it without allocating.
inline constexpr std::size_t kMaxCurvePoints = 32;
struct ValveCurve {
  std::array<double, kMaxCurvePoints> command{};
  std::array<double, kMaxCurvePoints> opening{};
  std::size_t size = 0;
};

// Pose-scheduled c and d (issue 18 §2): the element's (c, d) at a few poses of the boom, each
// pose the four arms' inclinations (A-D, degrees to the horizontal, what BOOM_POSE carries) and
// the delivery line's fill. In between, inverse-distance weighting (schedule_gains() in
// controller.hpp). Fixed size, so the RT thread copies it with the parameters.
inline constexpr std::size_t kMaxSchedulePoints = 32;
inline constexpr std::size_t kPoseArms = 4;
struct SchedulePoint {
  std::array<double, kPoseArms> inclination_deg{};
  int line_filled = -1;  // 1: line full, 0: empty, -1: either
  double c_N_per_m = 0, d_Ns_per_m = 0;
};
struct Schedule {
  std::array<SchedulePoint, kMaxSchedulePoints> points{};
  std::size_t size = 0;
};

struct ControllerParams {
  // Virtual spring-damper (seed eq. 10).
  double c_N_per_m;
  double d_Ns_per_m;
  double c_min_N_per_m, c_max_N_per_m;
  double d_min_Ns_per_m, d_max_Ns_per_m;
  double max_piston_speed_m_s;  // |v_set| limit
  double end_zone_m;            // speed towards a stroke end falls to 0 over this distance
  double parameter_slew_s;      // time constant with which c and d changes blend in
  // Position hold: the spring's preload follows the static rod force with this time constant, so
  // that a slow load does not sag the boom through the soft virtual spring. 0: the seed's element.
  double position_hold_s;
  // 1: the preload is F low-passed with position_hold_s; 2: a type-2 tracking loop of natural
  // frequency 1/position_hold_s and this damping ratio, which follows a ramp of the static force.
  double position_hold_order;
  double position_hold_damping_ratio;
  // Spring-base motion (the operator moves the boom through the spring).
  double jog_rate_max_m_s;
  double jog_accel_m_s2;
  // Nominal cylinder and circuit.
  double piston_area_m2;  // A_P = A_A
  double area_ratio;      // phi = A_A / A_B
  double stroke_m;
  // Seal friction (Coulomb): the rod force is the hydraulic force less this, against the motion.
  // Only used while the strain gauges are lost (DEGRADED): force from the pressures.
  double seal_friction_N;
  // The oil columns' compliance, for the valve adaptation: the piston moves with no flow as the
  // boom squeezes the oil (v = Q/A - V/(beta*A) dp/dt).
  double oil_bulk_modulus_Pa;     // effective, with the hoses (data sheet and hydraulic plan)
  double dead_volume_A_m3;        // oil between the valve and the piston at y = 0, A side
  double dead_volume_B_m3;        // the same, B side, at full stroke
  double valve_flow_coefficient;  // B_V, m^3/(s*sqrt(Pa)) per edge
  double tank_pressure_Pa;
  double min_pressure_drop_Pa;  // floor under the sqrt of eqs. 14-17
  // The valve's hysteresis: the metering edges lag the spool by up to half of it (a play).
  double valve_hysteresis;  // command units; 0 = not compensated
  // Velocity controller (seed Fig. 5).
  double integral_gain_1_per_s;  // velocity correction per m of integrated velocity error
  double integral_limit_m;       // anti-windup: |integrated error| bound
  double integral_leak_s;        // the integrated error forgets with this time constant (0: never)
  double proportional_gain;      // correction per (m/s) of velocity error, dimensionless
  double lead_time_s;            // feed-forward of dv_set/dt: compensates the spool lag
  double velocity_filter_hz;     // bandwidth of the velocity estimate
  double force_filter_hz;        // first-order low-pass on the strain-gauge force (noise)
  double opening_blend;          // |opening| below which the dead-band jump is blended
  double hysteresis_blend;       // command travel over which the play compensation turns
  double pressure_side_B;        // 0: eqs. 14/15 from p_A, 1: eqs. 16/17 from p_B
  // Online valve adaptation (issue 16 SS3): the dead-band edges' shifts follow what the motion
  // shows with this time constant (of excited time); 0 = off.
  double valve_adapt_time_constant_s;
  double valve_adapt_limit;          // |shift| bound per edge (command units)
  double valve_adapt_min_speed_m_s;  // |v_est| below this teaches nothing (frozen)
  double valve_adapt_max_speed_m_s;  // nor above this: far from the edges the gains count
  double valve_adapt_apply;          // 1: the learned edges replace the config's; 0: learned,
                                     // shown and proposed only
  // Pose-scheduled c and d: 1 uses `schedule` while the pose is known (c, d above are then the
  // fallback), 0 the fixed c, d always.
  double schedule_enabled;
  // The commissioning's suggestion searches d from max(d_min, this) (issue 17): the identified
  // model is linear and its optimum lies on d_min, where the nonlinear loop limit-cycles.
  // Feed-forward of the delivery line's couple (issue 18): the element sees the rod force less
  // this times the concrete pressure, so that the pump's pressure pulses do not move the piston.
  double line_couple_N_per_Pa;
  double suggest_d_min_Ns_per_m;
  ValveCurve valve_curve;
  Schedule schedule;
};

enum class Access { kOperator, kTechnician };

struct ParamSpec {
  std::string_view section;  // TOML table of the daemon config
  std::string_view key;      // key in that table (unit in the name)
  double default_value, min, max;
  std::string_view unit;
  Access access;
  std::string_view description;
  double ControllerParams::*field;
};

// The table. Defaults of c and d come from `boomdamp-sim tune` on the default plant.
extern const std::array<ParamSpec, 43> kParamSpecs;

// Defaults from the table, with the default valve curve.
ControllerParams default_params();
// nullptr if unknown. `name` is "section.key".
const ParamSpec* find_param(std::string_view name);
// Checks every entry's range and the cross-parameter rules (c inside its limits, ...); empty
// string = valid. Builds its message: not for the RT thread.
std::string validate(const ControllerParams& p);
// The same checks without a word and without allocating: the RT thread's (a parameter swap).
bool valid(const ControllerParams& p) noexcept;
// The first rule broken (a static text, nullptr = valid) and, for a range, its entry.
const char* first_problem(const ControllerParams& p, const ParamSpec** out_of_range) noexcept;

// Inverse of the valve curve: the command that gives `opening`. Inside +-opening_blend the jump
// across the dead band is blended linearly, so u stays continuous through v_set = 0.
double invert_valve_curve(const ValveCurve& curve, double opening, double blend);
// Forward curve (command -> opening), for tests and the HMI plot.
double valve_curve_opening(const ValveCurve& curve, double command);

}  // namespace boomdamp::control
