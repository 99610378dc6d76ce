// Commissioning test signals (issue 17): what the RT loop sends to the valve while a technician
// characterises the valve or excites the boom for its identification. Pure and RT-safe: the
// record is allocated at construction, step() takes the cycle's measurements and dt and returns
// the command; no clock, no I/O. The loop (daemon/loop) decides whether the signal may run at all
// (STANDBY, nothing active, the hold-to-run control held) and holds the valve the cycle it may
// not; the analysis (analysis.hpp) reads the record off the RT thread once the test has ended.
//
// Valve test: command steps through the dead band and beyond, on each side, rising and falling,
// each step held until the piston's speed is steady and measured (a straight line through the
// encoder's positions, the oil's compression taken out), the piston brought back to where it
// started before each sweep and at the end. Rising and falling on one side show the valve's
// hysteresis (+ rising, - rising, - falling, + falling).
//
// Boom test: the valve held while the boom is at rest, a short bounded velocity pulse, the valve
// held for the ringdown; the same the other way; the piston back to its start.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>

#include "boomdamp/control/controller.hpp"

namespace boomdamp::commission {

enum class TestKind : std::uint8_t { kNone = 0, kValve = 1, kBoom = 2 };
enum class TestState : std::uint8_t { kIdle = 0, kRunning = 1, kDone = 2, kAborted = 3 };
enum class AbortReason : std::uint8_t {
  kNone = 0,
  kNotAtRest = 1,   // the piston kept moving with the valve held (rest_timeout_s)
  kCondition = 2,   // a watchdog condition became active (valve held in that cycle)
  kReleased = 3,    // the technician let go of the hold-to-run control
  kStopped = 4,     // the technician (or the daemon stopping) asked for the stop
  kNotStandby = 5,  // the supervisor left STANDBY (damping requested, a fault latched)
  kTravel = 6,      // the piston left its travel bound
  kSpeed = 7,       // the piston moved faster than the speed bound
  kRecordFull = 8,  // the test ran longer than its record holds
  kBadPlan = 9,     // the plan's numbers are out of their bounds
  kNotReady = 10,   // refused at the start: not in STANDBY, sensors not ready, a condition
  kNoReturn = 11,   // the piston did not come back to its start in time
};
const char* abort_name(AbortReason r) noexcept;
const char* kind_name(TestKind k) noexcept;
const char* state_name(TestState s) noexcept;

// What the technician's screen shows before the start and the loop enforces throughout. The
// defaults are the bounds: piston travel <= 20 mm, speed <= 0.02 m/s.
struct TestPlan {
  TestKind kind = TestKind::kValve;
  double piston_travel_max_m = 0.02;  // |y - y_start| beyond this: abort (valve held)
  double piston_speed_max_m_s = 0.02;
  double rest_s = 1.0;  // valve held, the boom must be still, before the first step
  double rest_speed_max_m_s = 0.001;
  double rest_timeout_s = 15.0;  // no still window of rest_s by then: not_at_rest
  // Valve test.
  double command_step = 0.004;   // per step, through the dead band
  double command_max = 0.3;      // |u| no step exceeds (a valve that has not opened by then is
                                 // refused by the analysis)
  double step_settle_s = 0.10;   // spool, counterbalance valves and the speed settle...
  double step_measure_s = 0.15;  // ...then the speed is measured over this window
  double sweep_stop_speed_m_s = 0.006;  // a rising sweep ends at this speed (travel: ~4 mm)
  double moving_speed_m_s = 0.001;      // below: the valve is closed (a falling sweep ends)
  double sweep_pause_s = 1.0;           // valve held between the sweeps
  // A falling sweep begins with a kick: a ramp up to its side's rising top, which sets the
  // valve's play as the rising sweep left it.
  double kick_s = 0.4;
  // The oil's compression, so that a step's speed is the valve's flow and not the boom swinging
  // on the oil columns: the flow per area of the metering side is dy/dt + cA dp_A/dt + cB
  // dp_B/dt (m/Pa; its chamber's volume over bulk modulus x area, one of the two 0). 0: not
  // corrected. From the config's [cylinder] at the start position (set_compression()).
  double compression_A_m_per_Pa = 0, compression_B_m_per_Pa = 0;
  // Boom test: the pulses' peak commands (from the valve's curve, measured or the config's) per
  // side. A pulse is a half sine from the edge (return_edge_*) to the peak and back: a step
  // would ring the piston on its oil column (~2.4 Hz) to twice the speed.
  double pulse_command_positive = 0.1, pulse_command_negative = -0.1;
  double pulse_s = 0.25;
  double ringdown_s = 12.0;
  // Bringing the piston back: the least commands that move it (the edges, measured or the
  // config's), raised by return_ramp_per_s while it does not move; done within return_tolerance_m.
  double return_edge_positive = 0.05, return_edge_negative = -0.03;
  double return_ramp_per_s = 0.02;
  double return_speed_m_s = 0.004;
  double return_tolerance_m = 0.0005;
  double return_timeout_s = 10.0;
  double end_rest_s = 0.5;
};
// nullptr if the plan is within its bounds, else the first rule it breaks (a static text).
const char* plan_problem(const TestPlan& p) noexcept;
// The compression terms for a piston at stroke position y_m, on the side eqs. 14-17 meter by.
void set_compression(TestPlan& plan, const control::ControllerParams& p, double y_m) noexcept;

// Phases, also stamped on every recorded sample (the analysis cuts the record by them).
enum class Phase : std::uint8_t {
  kIdle = 0,
  kRest = 1,
  kSweep = 2,     // valve test: a command step
  kPulse = 3,     // boom test: the velocity pulse
  kRingdown = 4,  // boom test: valve held, the boom rings
  kReturn = 5,
  kEndRest = 6,
  kPause = 7,  // valve test: held between two sweeps
  kKick = 8,   // valve test: the + falling sweep's start at the + top (the play set rising)
};

struct RecordSample {
  double t_s = 0;  // since the start
  double command = 0;
  double position_m = 0, force_N = 0;
  double supply_pressure_Pa = 0, pressure_A_Pa = 0, pressure_B_Pa = 0;
  std::uint8_t phase = 0;
  std::uint8_t enable = 0;
};

// One measured valve-test step: the command held and the steady speed it gave, with the mean
// pressures over the measurement window. `sweep`: 0 + rising, 1 - rising, 2 - falling,
// 3 + falling.
struct StepResult {
  double command = 0;
  double velocity_m_s = 0;
  double supply_pressure_Pa = 0, pressure_A_Pa = 0, pressure_B_Pa = 0;
  std::uint8_t sweep = 0;
};

struct TestOutput {
  bool enable = false;  // false: hold (spool to neutral)
  double command = 0;
};

class TestSignal {
 public:
  static constexpr std::size_t kMaxSamples = 60'000;  // 120 s at 500 Hz
  static constexpr std::size_t kMaxSteps = 512;

  TestSignal();

  // Begins a test from the cycle's measurements; false (and state kAborted with kBadPlan) if the
  // plan breaks its bounds. Resets the record.
  bool start(const TestPlan& plan, const control::Measurements& m) noexcept;
  // The command of this cycle (the loop sends it only while running() and allowed).
  TestOutput step(const control::Measurements& m, double dt_s) noexcept;
  // Ends a running test at once (the loop holds the valve in the same cycle).
  void abort(AbortReason why) noexcept;
  // A start the loop refused: the state says so without a record.
  void refuse(TestKind kind, AbortReason why) noexcept;

  bool running() const noexcept { return state_ == TestState::kRunning; }
  TestState state() const noexcept { return state_; }
  TestKind kind() const noexcept { return plan_.kind; }
  AbortReason abort_reason() const noexcept { return abort_; }
  Phase phase() const noexcept { return phase_; }
  const TestPlan& plan() const noexcept { return plan_; }
  double elapsed_s() const noexcept { return t_; }
  double start_position_m() const noexcept { return y_start_; }
  // 0..1, for the technician's progress bar (by phase and time).
  double progress() const noexcept;

  // The record: valid once the test has ended (state kDone or kAborted), until the next start.
  std::size_t sample_count() const noexcept { return n_samples_; }
  const RecordSample& sample(std::size_t i) const noexcept { return (*samples_)[i]; }
  std::size_t step_count() const noexcept { return n_steps_; }
  const StepResult& step_result(std::size_t i) const noexcept { return steps_[i]; }
  double max_travel_m() const noexcept { return max_travel_m_; }
  double max_speed_m_s() const noexcept { return max_speed_m_s_; }

 private:
  void enter(Phase p) noexcept;
  void begin_step(double command) noexcept;
  void finish_step() noexcept;
  bool next_sweep() noexcept;  // false: the sweeps are done
  void begin_sweep() noexcept;
  TestOutput valve_step(const control::Measurements& m, double dt_s) noexcept;
  TestOutput boom_step(double dt_s) noexcept;
  TestOutput return_step(double dt_s) noexcept;
  void finish(TestState s, AbortReason why) noexcept;

  TestPlan plan_{};
  TestState state_ = TestState::kIdle;
  AbortReason abort_ = AbortReason::kNone;
  Phase phase_ = Phase::kIdle;
  double t_ = 0, phase_t_ = 0;
  double y_start_ = 0, y_ = 0, v_ = 0;
  double rest_min_ = 0, rest_max_ = 0;
  double max_travel_m_ = 0, max_speed_m_s_ = 0;
  control::VelocityEstimator velocity_;

  // Valve test: the sweep, the step's command and its measurement sums (a line through the
  // positions over the window: the slope is the speed).
  int sweep_ = 0;
  double magnitude_ = 0, command_ = 0;
  double top_magnitude_[2] = {0, 0};  // per side (0 +, 1 -): where its rising sweep ended
  double first_motion_[2] = {0, 0};   // per side: the least command that moved the piston
  int still_steps_ = 0;
  double st_ = 0, s1_ = 0, sx_ = 0, sy_ = 0, sxx_ = 0, sxy_ = 0, sps_ = 0, spa_ = 0, spb_ = 0;

  // Boom test: 0 pulse +, 1 ringdown, 2 pulse -, 3 ringdown.
  int boom_part_ = 0;
  // Return: the extra command that a stuck piston gets.
  double return_extra_ = 0;
  int return_side_ = -1;  // the side of the start at the return's first cycle (-1: not yet)

  std::unique_ptr<std::array<RecordSample, kMaxSamples>> samples_;
  std::size_t n_samples_ = 0;
  std::array<StepResult, kMaxSteps> steps_{};
  std::size_t n_steps_ = 0;
};

}  // namespace boomdamp::commission
