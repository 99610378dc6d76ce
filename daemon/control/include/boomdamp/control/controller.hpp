// The damping controller: the virtual spring-damper of seed eq. 10 and the nonlinear valve
// velocity controller of eqs. 14-17 / Fig. 5. Pure: state, inputs, params and dt in, command out.
// No clock, no I/O, no allocation: the daemon's RT loop and the lockstep simulator call this very
// code.
#pragma once

#include <cstdint>

#include "boomdamp/control/params.hpp"

namespace boomdamp::control {

// Incremental-encoder position -> velocity: numerical differentiation through a critically damped
// second-order filter (a state-variable filter: the derivative comes out of the filter state, no
// raw difference is ever amplified).
class VelocityEstimator {
 public:
  void reset(double position_m);
  // Returns the velocity estimate (m/s).
  double update(double position_m, double dt_s, double bandwidth_hz);
  double velocity_m_s() const { return v_; }

 private:
  double x_ = 0, v_ = 0;
  bool init_ = false;
};

struct Measurements {
  double rod_force_N = 0;         // strain gauges, + pushing
  double piston_position_m = 0;   // incremental encoder
  double supply_pressure_Pa = 0;  // p0
  double pressure_A_Pa = 0;
  double pressure_B_Pa = 0;
};

// Operator intents for this cycle.
struct Commands {
  bool damping_on = false;
  double jog_rate_m_s = 0;  // spring-base rate the operator holds (0 = none)
  // A motion stop (the supervisor withdrew motion_allowed: HMI heartbeat lost): the spring base
  // stands still in this cycle, not at the end of the jog_accel_m_s2 ramp a released jog takes.
  // y0 stays continuous, so v_set does too; only its slope changes (by c/d * rate).
  bool stop_motion = false;
};

// Why a cycle's output was not the law's.
enum ControlEvent : uint32_t {
  kEventNone = 0,
  kEventNonFiniteOutput = 1u << 0,  // u or v_set came out NaN/inf: u = 0
  kEventNonFiniteInput = 1u << 1,   // a measurement was NaN/inf: hold
  kEventSpeedLimited = 1u << 2,     // |v_set| clipped to max_piston_speed_m_s
  kEventEndZone = 1u << 3,          // speed towards a stroke end reduced
  kEventValveSaturated = 1u << 4,   // |u| reached 1
  kEventJogLimited = 1u << 5,       // spring base reached its range
};

struct Output {
  double valve_command = 0;              // u in [-1, 1]
  bool valve_enable = false;             // false = spool to its neutral (hold)
  double v_set_m_s = 0;                  // piston velocity set-value (eq. 10, limited)
  double v_est_m_s = 0;                  // estimated piston velocity
  double spring_base_m = 0;              // y0
  double spring_force_N = 0;             // c * (y0 - y)
  double preload_N = 0;                  // the spring's preload: the static-force estimate
  double c_N_per_m = 0, d_Ns_per_m = 0;  // in effect this cycle (after slewing)
  bool active = false;
  uint32_t events = kEventNone;
};

class DampingController {
 public:
  explicit DampingController(const ControllerParams& params);

  // Swaps in new parameters at a cycle boundary. c and d blend in over parameter_slew_s, and the
  // spring base is re-based so that a change of c never changes the spring force.
  void set_params(const ControllerParams& params);
  const ControllerParams& params() const { return p_; }

  Output step(const Measurements& m, const Commands& cmd, double dt_s);
  // Drops to hold and forgets the spring base (fault or disengage from the supervisor).
  void disengage();
  bool active() const { return active_; }

 private:
  void engage(const Measurements& m);
  double limit_velocity(double v, double y, uint32_t& events) const;

  ControllerParams p_;
  VelocityEstimator vel_;
  bool active_ = false;
  double y0_ = 0;         // spring base
  double c_ = 0, d_ = 0;  // in effect (slewing towards p_)
  double jog_rate_ = 0;   // rate-limited spring-base rate
  double y_ref_ = 0;      // integral of v_set: its difference to y is the integrated error
  double v_set_prev_ = 0;
  double v_set_rate_ = 0;  // filtered dv_set/dt for the lead term
  double force_f_ = 0;     // low-passed rod force
  // Position hold: eq. 10 acts on F - preload_, preload_ a slow estimate of the static force
  // (time constant position_hold_s). Frozen, and 0 from an engage, while position_hold_s = 0.
  double preload_ = 0;
  bool hold_was_on_ = false;  // position_hold_s > 0 in the last active cycle
};

// DEGRADED sensing (issue 19): the rod force has two sources, and damping can go on with one.
enum class Sensing : std::uint8_t {
  kBoth,         // strain gauges and pressures
  kNoGauge,      // the gauges are lost: F = p_A*A_A - p_B*A_B - seal friction against the motion
  kNoPressures,  // the pressures are lost: p_A = (F + p_B*A_B) / A_A for eqs. 14-17, with the
                 // last trusted p0 and p_B (they follow the pump and the counterbalance valve,
                 // slowly); without a trusted one yet, p_B = the tank pressure and p0 = p_A + 2 *
                 // min_pressure_drop (a guess that keeps the inversion finite; the integral
                 // corrects the rest)
};

// The pressures last seen while they were trusted, for kNoPressures. A sample is trusted one
// cycle late - once the cycle after it is still kBoth - so that the frame whose content made the
// supervisor drop the pressures (out of range, a jump) is never the one kept.
struct TrustedPressures {
  double supply_pressure_Pa = 0;
  double pressure_B_Pa = 0;
  bool valid = false;
  double candidate_supply_Pa = 0, candidate_B_Pa = 0;
  bool candidate = false;
};

// What the controller is given in `sensing`. Pure. `v_est_m_s`: the controller's last velocity
// estimate (the friction's direction, smoothed over friction_smoothing_m_s). Updates `trusted`
// while sensing == kBoth.
Measurements degraded_measurements(const Measurements& m, Sensing sensing,
                                   const ControllerParams& p, double v_est_m_s,
                                   TrustedPressures& trusted) noexcept;
inline constexpr double kFrictionSmoothing_m_s = 2e-3;

// The static inverse of the cylinder (eqs. 14-17): valve opening for a piston velocity given p0,
// p_A, p_B (before the valve curve is compensated).
double opening_for_velocity(const ControllerParams& p, double v_m_s, const Measurements& m);

}  // namespace boomdamp::control
