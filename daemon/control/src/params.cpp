#include "boomdamp/control/params.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace boomdamp::control {

using P = ControllerParams;
constexpr Access kOp = Access::kOperator;
constexpr Access kTech = Access::kTechnician;

const std::array<ParamSpec, 43> kParamSpecs = {{
    // Defaults as in assets/config/boomdampd.toml, which says where they come from.
    {"spring_damper", "c_N_per_m", 9.3e5, 1e4, 1e8, "N/m", kOp,
     "virtual spring stiffness c (seed eq. 10)", &P::c_N_per_m},
    {"spring_damper", "d_Ns_per_m", 1.2e6, 1e4, 1e8, "N*s/m", kOp,
     "virtual damping d (seed eq. 10)", &P::d_Ns_per_m},
    {"limits", "c_min_N_per_m", 3.0e5, 1e4, 1e8, "N/m", kTech, "lowest c an operator may set",
     &P::c_min_N_per_m},
    {"limits", "c_max_N_per_m", 6.0e6, 1e4, 1e8, "N/m", kTech, "highest c an operator may set",
     &P::c_max_N_per_m},
    {"limits", "d_min_Ns_per_m", 9.0e5, 1e4, 1e8, "N*s/m", kTech, "lowest d an operator may set",
     &P::d_min_Ns_per_m},
    {"limits", "d_max_Ns_per_m", 4.0e6, 1e4, 1e8, "N*s/m", kTech, "highest d an operator may set",
     &P::d_max_Ns_per_m},
    {"limits", "max_piston_speed_m_s", 0.15, 0.001, 2, "m/s", kTech,
     "limit of |v_set|; the valve reaches ~0.17 m/s", &P::max_piston_speed_m_s},
    {"limits", "end_zone_m", 0.08, 0.001, 1, "m", kTech,
     "speed towards a stroke end falls to zero over this distance", &P::end_zone_m},
    {"spring_damper", "parameter_slew_s", 0.5, 0, 10, "s", kTech,
     "c and d changes blend in over this time so that the boom is not jolted",
     &P::parameter_slew_s},
    {"spring_damper", "position_hold_s", 2.5, 0, 60, "s", kTech,
     "time constant with which the spring's preload follows the static force (order 2: one over "
     "its natural frequency): the boom holds its position under slow loads; 0 = the seed's "
     "element (a slow load sags it by dF/c)",
     &P::position_hold_s},
    {"spring_damper", "position_hold_order", 1, 1, 2, "", kTech,
     "1: the preload follows the static force through a low-pass of position_hold_s (it lags a "
     "rising load by that); 2: through a type-2 tracking loop of natural frequency "
     "1/position_hold_s, which follows a ramp without lag",
     &P::position_hold_order},
    {"spring_damper", "position_hold_damping_ratio", 0.7, 0.3, 3, "", kTech,
     "damping ratio of the order-2 position hold's tracking loop", &P::position_hold_damping_ratio},
    {"spring_base", "jog_rate_max_m_s", 0.05, 0.001, 0.5, "m/s", kTech,
     "fastest spring-base motion an operator can command", &P::jog_rate_max_m_s},
    {"spring_base", "jog_accel_m_s2", 0.1, 0.001, 10, "m/s^2", kTech, "rate limit of the jog rate",
     &P::jog_accel_m_s2},
    {"cylinder", "piston_area_m2", 0.0201, 1e-4, 1, "m^2", kTech, "A_P, piston side",
     &P::piston_area_m2},
    {"cylinder", "area_ratio", 1.90, 1.0001, 20, "", kTech, "phi = A_A / A_B", &P::area_ratio},
    {"cylinder", "stroke_m", 1.5, 0.05, 10, "m", kTech, "cylinder stroke", &P::stroke_m},
    {"cylinder", "seal_friction_N", 1000, 0, 50e3, "N", kTech,
     "seal friction (data sheet): subtracted from p_A*A_A - p_B*A_B against the motion when the "
     "force comes from the pressures (strain gauges lost)",
     &P::seal_friction_N},
    {"cylinder", "oil_bulk_modulus_Pa", 1.4e9, 1e8, 3e9, "Pa", kTech,
     "effective bulk modulus of the oil columns with their hoses (valve adaptation: the piston's "
     "motion from the oil's compression is not flow through the valve)",
     &P::oil_bulk_modulus_Pa},
    {"cylinder", "dead_volume_A_m3", 2.5e-3, 0, 1, "m^3", kTech,
     "oil between the valve and the piston, A side, piston retracted (hoses, end cap)",
     &P::dead_volume_A_m3},
    {"cylinder", "dead_volume_B_m3", 2.5e-3, 0, 1, "m^3", kTech,
     "oil between the valve and the piston, B side, piston extended", &P::dead_volume_B_m3},
    {"valve", "valve_flow_coefficient", 1.8e-6, 1e-10, 1e-2, "m^3/(s*sqrt(Pa))", kTech,
     "B_V per metering edge (data sheet)", &P::valve_flow_coefficient},
    {"valve", "tank_pressure_Pa", 0.3e6, 0, 5e6, "Pa", kTech, "return line pressure",
     &P::tank_pressure_Pa},
    {"valve", "min_pressure_drop_Pa", 0.5e6, 1e3, 1e7, "Pa", kTech,
     "floor under the pressure drop of eqs. 14-17 (keeps u finite near a stall)",
     &P::min_pressure_drop_Pa},
    {"valve", "valve_hysteresis", 0, 0, 0.1, "", kTech,
     "the valve's hysteresis (bench or commissioning, command units): the play between the "
     "spool and its metering edges; the command leads by half of it in the direction it moves; "
     "0 = not compensated",
     &P::valve_hysteresis},
    {"velocity_controller", "integral_gain_1_per_s", 15, 0, 1000, "1/s", kTech,
     "gain on the integrated velocity error (seed Fig. 5)", &P::integral_gain_1_per_s},
    {"velocity_controller", "integral_limit_m", 0.01, 0, 1, "m", kTech,
     "anti-windup bound of the integrated velocity error", &P::integral_limit_m},
    {"velocity_controller", "integral_leak_s", 0.3, 0, 100, "s", kTech,
     "the integrated velocity error decays with this time constant; 0 = a pure integral",
     &P::integral_leak_s},
    {"velocity_controller", "proportional_gain", 0.0, 0, 10, "", kTech,
     "correction per unit of velocity error", &P::proportional_gain},
    {"velocity_controller", "lead_time_s", 0.012, 0, 0.1, "s", kTech,
     "feed-forward of dv_set/dt; about the spool's lag 2*zeta/omega", &P::lead_time_s},
    {"velocity_controller", "velocity_filter_hz", 25, 1, 200, "Hz", kTech,
     "bandwidth of the velocity estimate from the incremental encoder", &P::velocity_filter_hz},
    {"velocity_controller", "force_filter_hz", 20, 1, 250, "Hz", kTech,
     "low-pass on the measured force before eq. 10: strain-gauge noise would otherwise move "
     "the piston; at 20 Hz it costs < 3 deg of phase at the first mode",
     &P::force_filter_hz},
    {"velocity_controller", "opening_blend", 0.002, 0, 0.2, "", kTech,
     "|opening| below which the dead-band jump of the inverse curve is blended", &P::opening_blend},
    {"velocity_controller", "hysteresis_blend", 0.002, 1e-4, 0.1, "", kTech,
     "command travel after a reversal over which the hysteresis compensation changes side "
     "(above the command's noise, so that noise does not flip it)",
     &P::hysteresis_blend},
    {"velocity_controller", "pressure_side_B", 0, 0, 1, "", kTech,
     "0: feed-forward from p_A (eqs. 14/15), 1: from p_B (eqs. 16/17)", &P::pressure_side_B},
    {"valve_adaptation", "time_constant_s", 10, 0, 600, "s", kTech,
     "the valve's dead-band edges are learned online with this time constant of excited time "
     "(piston moving); 0 = off, the config's curve as it is",
     &P::valve_adapt_time_constant_s},
    {"valve_adaptation", "limit", 0.03, 0, 0.1, "", kTech,
     "bound of the learned shift of each dead-band edge (command units)", &P::valve_adapt_limit},
    {"valve_adaptation", "min_speed_m_s", 0.002, 1e-4, 0.1, "m/s", kTech,
     "piston speed below which nothing is learned (the estimate is frozen)",
     &P::valve_adapt_min_speed_m_s},
    {"valve_adaptation", "max_speed_m_s", 0.04, 1e-4, 1, "m/s", kTech,
     "piston speed above which nothing is learned: the fit near the dead band is a line, the "
     "valve's curve further out is not",
     &P::valve_adapt_max_speed_m_s},
    {"valve_adaptation", "apply", 0, 0, 1, "", kTech,
     "1: the learned dead-band edges replace the config curve's in the valve compensation; 0: "
     "they are learned, shown and proposed as a config only (see the config's comment for why "
     "0 ships)",
     &P::valve_adapt_apply},
    {"schedule", "enabled", 0, 0, 1, "", kTech,
     "1: c and d follow the pose through the [schedule] points while the inclinometers are "
     "heard (else the fixed c, d); 0: the fixed c, d always",
     &P::schedule_enabled},
    {"feed_forward", "line_couple_N_per_Pa", 0, -0.05, 0.05, "N/Pa", kTech,
     "rod force per Pa of concrete pressure (PUMP_STATE) that the element ignores: the delivery "
     "line's couple at C, measured at a pump start with damping off; 0 = off",
     &P::line_couple_N_per_Pa},
    {"commissioning", "suggest_d_min_Ns_per_m", 1.2e6, 0, 1e8, "N*s/m", kTech,
     "lowest d the commissioning suggests, above [limits] d_min (0: d_min itself): the linear "
     "optimum lies on d_min, where the real loop rings after a knock",
     &P::suggest_d_min_Ns_per_m},
}};

ControllerParams default_params() {
  ControllerParams p{};
  for (const ParamSpec& s : kParamSpecs) p.*(s.field) = s.default_value;
  // The bench curve of assets/config/boomdampd.toml (a dead band of 0.035 around +0.005, edge
  // gains 1.03 / 0.87): what a bench gives of the default plant's valve, not that valve's own
  // numbers (0.04, 0.01, 1.0, 0.9). The config test holds the two equal.
  const double cmd[] = {-1.0, -0.5, -0.03, 0.04, 0.5, 1.0};
  const double open[] = {-0.874508, -0.423731, 0.0, 0.0, 0.490984, 1.024663};
  p.valve_curve.size = 6;
  for (int i = 0; i < 6; ++i) p.valve_curve.command[i] = cmd[i], p.valve_curve.opening[i] = open[i];
  return p;
}

const ParamSpec* find_param(std::string_view name) {
  for (const ParamSpec& s : kParamSpecs) {
    if (name.size() == s.section.size() + 1 + s.key.size() && name.starts_with(s.section) &&
        name[s.section.size()] == '.' && name.ends_with(s.key)) {
      return &s;
    }
  }
  return nullptr;
}

const char* first_problem(const ControllerParams& p, const ParamSpec** out_of_range) noexcept {
  if (out_of_range != nullptr) *out_of_range = nullptr;
  for (const ParamSpec& s : kParamSpecs) {
    const double v = p.*(s.field);
    if (!std::isfinite(v) || v < s.min || v > s.max) {
      if (out_of_range != nullptr) *out_of_range = &s;
      return "a parameter is outside its range";
    }
  }
  if (p.c_min_N_per_m > p.c_max_N_per_m) return "limits.c_min_N_per_m is above c_max_N_per_m";
  if (p.d_min_Ns_per_m > p.d_max_Ns_per_m) return "limits.d_min_Ns_per_m is above d_max_Ns_per_m";
  if (p.c_N_per_m < p.c_min_N_per_m || p.c_N_per_m > p.c_max_N_per_m) {
    return "spring_damper.c_N_per_m must be within the limits";
  }
  if (p.d_Ns_per_m < p.d_min_Ns_per_m || p.d_Ns_per_m > p.d_max_Ns_per_m) {
    return "spring_damper.d_Ns_per_m must be within the limits";
  }
  const ValveCurve& c = p.valve_curve;
  if (c.size < 2) return "valve_curve needs at least 2 points";
  bool has_negative = false, has_positive = false;
  for (std::size_t i = 0; i < c.size; ++i) {
    if (!std::isfinite(c.command[i]) || !std::isfinite(c.opening[i])) {
      return "valve_curve values must be finite";
    }
    if (c.command[i] < -1 || c.command[i] > 1) return "valve_curve.command must be in [-1, 1]";
    if (i > 0 && !(c.command[i] > c.command[i - 1])) {
      return "valve_curve.command must be strictly increasing";
    }
    if (i > 0 && c.opening[i] < c.opening[i - 1]) {
      return "valve_curve.opening must not decrease";
    }
    has_negative |= c.opening[i] < 0;
    has_positive |= c.opening[i] > 0;
  }
  if (!has_negative || !has_positive) {
    return "valve_curve must reach negative and positive openings";
  }
  const Schedule& sc = p.schedule;
  if (sc.size > kMaxSchedulePoints) return "schedule has too many points";
  for (std::size_t i = 0; i < sc.size; ++i) {
    const SchedulePoint& q = sc.points[i];
    for (const double a : q.inclination_deg) {
      if (!std::isfinite(a) || a < -180 || a > 180) {
        return "schedule.point.inclination_deg must be in [-180, 180]";
      }
    }
    if (q.line_filled < -1 || q.line_filled > 1) return "schedule.point.line_filled is invalid";
    if (!(std::isfinite(q.c_N_per_m) && q.c_N_per_m > 0 && std::isfinite(q.d_Ns_per_m) &&
          q.d_Ns_per_m > 0)) {
      return "schedule.point c_N_per_m and d_Ns_per_m must be > 0";
    }
  }
  if (p.schedule_enabled >= 0.5 && sc.size == 0) {
    return "schedule.enabled needs at least one [[schedule.point]]";
  }
  return nullptr;
}

bool valid(const ControllerParams& p) noexcept { return first_problem(p, nullptr) == nullptr; }

std::string validate(const ControllerParams& p) {
  const ParamSpec* bad = nullptr;
  const char* problem = first_problem(p, &bad);
  if (problem == nullptr) return "";
  std::ostringstream e;
  if (bad != nullptr) {
    e << bad->section << "." << bad->key << " must be in [" << bad->min << ", " << bad->max << "] "
      << bad->unit << ", got " << p.*(bad->field);
  } else if (p.c_N_per_m < p.c_min_N_per_m || p.c_N_per_m > p.c_max_N_per_m) {
    e << problem << " [" << p.c_min_N_per_m << ", " << p.c_max_N_per_m << "] N/m, got "
      << p.c_N_per_m;
  } else if (p.c_min_N_per_m <= p.c_max_N_per_m && p.d_min_Ns_per_m <= p.d_max_Ns_per_m &&
             (p.d_Ns_per_m < p.d_min_Ns_per_m || p.d_Ns_per_m > p.d_max_Ns_per_m)) {
    e << problem << " [" << p.d_min_Ns_per_m << ", " << p.d_max_Ns_per_m << "] N*s/m, got "
      << p.d_Ns_per_m;
  } else {
    e << problem;
  }
  return e.str();
}

double valve_curve_opening(const ValveCurve& c, double command) {
  if (command <= c.command[0]) return c.opening[0];
  for (std::size_t i = 1; i < c.size; ++i) {
    if (command <= c.command[i]) {
      const double a = (command - c.command[i - 1]) / (c.command[i] - c.command[i - 1]);
      return c.opening[i - 1] + a * (c.opening[i] - c.opening[i - 1]);
    }
  }
  return c.opening[c.size - 1];
}

namespace {

// Command for a strictly positive (or strictly negative) opening: the first segment that reaches
// it, searched from the dead band outwards so that the dead band's edge is chosen.
double invert_strict(const ValveCurve& c, double o) {
  if (o > 0) {
    for (std::size_t i = 1; i < c.size; ++i) {
      if (c.opening[i] >= o && c.opening[i] > c.opening[i - 1]) {
        const double lo = std::max(c.opening[i - 1], 0.0);
        const double a = std::clamp((o - lo) / (c.opening[i] - lo), 0.0, 1.0);
        const double u_lo = c.opening[i - 1] >= 0
                                ? c.command[i - 1]
                                : c.command[i - 1] + (c.command[i] - c.command[i - 1]) *
                                                         (-c.opening[i - 1]) /
                                                         (c.opening[i] - c.opening[i - 1]);
        return u_lo + a * (c.command[i] - u_lo);
      }
    }
    return c.command[c.size - 1];
  }
  for (std::size_t i = c.size - 1; i > 0; --i) {
    if (c.opening[i - 1] <= o && c.opening[i] > c.opening[i - 1]) {
      const double hi = std::min(c.opening[i], 0.0);
      const double a = std::clamp((hi - o) / (hi - c.opening[i - 1]), 0.0, 1.0);
      const double u_hi = c.opening[i] <= 0
                              ? c.command[i]
                              : c.command[i - 1] + (c.command[i] - c.command[i - 1]) *
                                                       (-c.opening[i - 1]) /
                                                       (c.opening[i] - c.opening[i - 1]);
      return u_hi - a * (u_hi - c.command[i - 1]);
    }
  }
  return c.command[0];
}

}  // namespace

double invert_valve_curve(const ValveCurve& c, double opening, double blend) {
  if (!std::isfinite(opening)) return std::nan("");  // never turn a NaN into a valid command
  if (blend > 0 && std::abs(opening) < blend) {
    const double up = invert_strict(c, blend), down = invert_strict(c, -blend);
    const double a = (opening + blend) / (2 * blend);
    return down + a * (up - down);
  }
  if (opening == 0) return 0.5 * (invert_strict(c, 1e-12) + invert_strict(c, -1e-12));
  return invert_strict(c, opening);
}

}  // namespace boomdamp::control
