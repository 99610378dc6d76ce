// The damping controller: the virtual spring-damper of seed eq. 10 and the nonlinear valve
// velocity controller of eqs. 14-17 / Fig. 5. Pure: state, inputs, params and dt in, command out.
// No clock, no I/O, no allocation: the daemon's RT loop and the lockstep simulator call this very
// code.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <string_view>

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
  double filtered() const { return x_; }  // the input through the same filter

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

// The boom's pose this cycle (issue 18), for the schedule: from BOOM_POSE and PUMP_STATE.
struct PoseInput {
  bool valid = false;                               // inclinations heard and fresh
  std::array<double, kPoseArms> inclination_deg{};  // arms A-D to the horizontal
  int line_filled = -1;                             // 1 full, 0 empty, -1 unknown (no pump state)
};

// The schedule's (c, d) at `pose` (ControllerParams::schedule), clamped to the limits. Inverse
// distance weighting over the points, in log c and log d: distance = the arms' inclination
// differences (degrees, Euclidean) and, when the fill is known, kScheduleFillDistanceDeg to a
// point of the other fill. Continuous in the pose (so a moving boom changes c and d smoothly),
// exact at a point, never outside the points' range. false (c, d untouched) when the schedule
// is off or empty or the pose not valid.
inline constexpr double kScheduleFillDistanceDeg = 30.0;
bool schedule_gains(const ControllerParams& p, const PoseInput& pose, double& c_N_per_m,
                    double& d_Ns_per_m) noexcept;
// The same whether or not the schedule is enabled: what it would set at `pose` (the technician's
// screen shows it before the schedule is switched on).
bool schedule_values(const ControllerParams& p, const PoseInput& pose, double& c_N_per_m,
                     double& d_Ns_per_m) noexcept;
// Each point's share of those values at `pose` (w[0..size), sum 1; the rest 0): where the boom is
// in the schedule. false (w untouched) for an empty schedule or a pose not valid.
using ScheduleWeights = std::array<double, kMaxSchedulePoints>;
bool schedule_weights(const Schedule& sc, const PoseInput& pose, ScheduleWeights& w) noexcept;

// Operator intents for this cycle.
struct Commands {
  bool damping_on = false;
  double jog_rate_m_s = 0;  // spring-base rate the operator holds (0 = none)
  // A motion stop (the supervisor withdrew motion_allowed: HMI heartbeat lost): the spring base
  // stands still in this cycle, not at the end of the jog_accel_m_s2 ramp a released jog takes.
  // y0 stays continuous, so v_set does too; only its slope changes (by c/d * rate).
  bool stop_motion = false;
  PoseInput pose{};  // the schedule's input
  // The pump controller's concrete pressure (PUMP_STATE), for the line-couple feed-forward; not
  // valid: the pump is not heard, and the feed-forward fades out over parameter_slew_s.
  bool line_pressure_valid = false;
  double concrete_pressure_Pa = 0;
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

// Online valve adaptation (issue 16 SS3): where the real valve's dead-band edges lie against the
// config's curve, learned from the commands and the piston motion they gave while damping.
// Pure state; the controller owns one and keeps it across engagements (the valve does not change
// when damping goes off), bounded by valve_adapt_limit. Shifts are in command units, + = the
// edge lies at a larger command than the config says.
//
// Per edge, the residual r = (command applied) - (command the config's curve and eqs. 14-17 give
// for the measured velocity) is fitted as r = shift + slope * opening by least squares, the
// samples forgotten with valve_adapt_time_constant_s of excited time. The intercept is the
// edge's shift; the slope takes the edge's gain error (a gain 7 % off is a residual growing with
// the opening, which a plain mean would count as a shift of the edge).
struct EdgeFit {
  double w = 0, wo = 0, woo = 0, wr = 0, wor = 0;  // weighted sums (weights in seconds)
};
struct ValveAdaptation {
  double shift_positive = 0;                      // the P->A edge (opening > 0)
  double shift_negative = 0;                      // the A->T edge (opening < 0)
  double slope_positive = 0, slope_negative = 0;  // the fitted gain errors (not applied)
  EdgeFit fit_positive, fit_negative;
  double excited_positive_s = 0, excited_negative_s = 0;  // time each edge was learned from
  // The applied command through the lags the measured velocity has (spool: lead_time_s; the
  // velocity estimate: its second-order filter), so that command and motion are compared at the
  // same moment.
  double u_spool = 0;
  VelocityEstimator u_filter;
  // The metering chamber's pressure through the same filter: its rate, for the oil's compression.
  VelocityEstimator p_filter;
  bool u_init = false;

  double null_shift() const noexcept { return 0.5 * (shift_positive + shift_negative); }
  // + = the real dead band is wider than the config's (per side).
  double dead_band_shift() const noexcept { return 0.5 * (shift_positive - shift_negative); }
};

// The command shift for an opening: shift_positive above +blend, shift_negative below -blend,
// linear in between (u stays continuous through the dead band).
double adaptation_shift(const ValveAdaptation& a, double opening, double blend) noexcept;

// One cycle of learning. `u_applied`: the command sent last cycle (0 when the valve was held),
// `enabled`: it was sent with the valve enabled and unsaturated. Learns only while
// valve_adapt_min_speed_m_s <= |v_est| <= valve_adapt_max_speed_m_s, the command beyond the
// edge it moves by, and valve_adapt_time_constant_s > 0; an edge's shift moves only once its fit
// has seen 1 s of it: frozen when not excited.
void adapt_valve(ValveAdaptation& a, const ControllerParams& p, const Measurements& m,
                 double u_applied, bool enabled, double v_est_m_s, double dt_s) noexcept;

// The config's curve with its dead-band edges where the adaptation found them: what the
// technician may write into [valve_curve]. The zero-opening points at the edges move by their
// edge's shift, the opening points between the edge and the last point by the same, and the
// outermost points (full command) stay; the result is increasing in command.
ValveCurve proposed_valve_curve(const ValveCurve& config, const ValveAdaptation& learned) noexcept;

// The estimate as the store keeps it (an event's detail, at most 95 characters) and back: the
// two shifts, the excited times and the hash of the config curve they were learned against
// (a new curve starts from nothing). Not for the RT thread.
std::uint32_t valve_curve_hash(const ValveCurve& curve) noexcept;
std::string format_valve_adaptation(const ValveAdaptation& a, std::uint32_t curve_hash);
// false if `text` is not such a detail.
bool parse_valve_adaptation(std::string_view text, ValveAdaptation& a, std::uint32_t& curve_hash);

struct Output {
  double valve_command = 0;              // u in [-1, 1]
  bool valve_enable = false;             // false = spool to its neutral (hold)
  double v_set_m_s = 0;                  // piston velocity set-value (eq. 10, limited)
  double v_est_m_s = 0;                  // estimated piston velocity
  double spring_base_m = 0;              // y0
  double spring_force_N = 0;             // c * (y0 - y)
  double preload_N = 0;                  // the spring's preload: the static-force estimate
  double c_N_per_m = 0, d_Ns_per_m = 0;  // in effect this cycle (after slewing)
  bool scheduled = false;                // c, d slew towards the schedule's (not the fixed)
  bool active = false;
  uint32_t events = kEventNone;
  double valve_null_shift = 0;       // the adaptation's estimate (command units)
  double valve_dead_band_shift = 0;  // + = wider than the config's, per side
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
  const ValveAdaptation& adaptation() const { return adapt_; }
  // Forgets what was learned (a new valve, a new config curve).
  void reset_adaptation() { adapt_ = ValveAdaptation{}; }
  // Starts from what was learned before (the daemon restores it from its store at start): the
  // shifts, bounded by the present limit; the fits start empty and the filters settle anew.
  void set_adaptation(const ValveAdaptation& learned);

 private:
  void engage(const Measurements& m, double c_N_per_m, double d_Ns_per_m);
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
  double force_f_ = 0;     // low-passed rod force, the line's couple taken out
  double ff_N_ = 0;        // the line-couple feed-forward in effect
  double ff_blend_ = 0;    // 0..1: fades the feed-forward in and out as the pressure comes and goes
  double ff_pressure_Pa_ = 0;  // the last valid concrete pressure
  // Position hold: eq. 10 acts on F - preload_, preload_ a slow estimate of the static force
  // (time constant position_hold_s). Frozen, and 0 from an engage, while position_hold_s = 0.
  double preload_ = 0;
  double hold_rate_N_s_ = 0;  // order 2: the second integrator (the static force's rate)
  bool hold_was_on_ = false;  // position_hold_s > 0 in the last active cycle
  ValveAdaptation adapt_;
  // Hysteresis compensation: a play of width hysteresis_blend on the curve's command; where the
  // command sits in it says which way it moves (-1..1), and the valve's play is led by that.
  double play_ = 0;
  bool play_init_ = false;
  double u_last_ = 0;  // the command sent last cycle (0 = held)
  bool u_last_enabled_ = false;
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
