// One cycle of boomdampd: read bus -> check -> control -> check output -> supervise -> write bus.
// Everything the cycle touches is allocated at construction; the cycle itself never allocates,
// locks or blocks (the bus is non-blocking). Operator requests come in through atomics; telemetry,
// events and frames go out through SPSC rings that drop (and count) rather than wait.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>

#include "boomdamp/bus/bus.hpp"
#include "boomdamp/commission/test_signal.hpp"
#include "boomdamp/control/controller.hpp"
#include "boomdamp/daemon/config.hpp"
#include "boomdamp/loop/timing.hpp"
#include "boomdamp/rt/spsc_ring.hpp"
#include "boomdamp/safety/supervisor.hpp"
#include "boomdamp/safety/watchdog.hpp"

namespace boomdamp::loop {

// An operator's request with an id, from the IPC thread (the one producer of the queue), and the
// supervisor's answer to that very request, back out of the cycle that took it (PX4's
// vehicle_command -> vehicle_command_ack). The id is the IPC server's, unique per daemon run.
struct LoopRequest {
  std::uint64_t id = 0;
  safety::Request request = safety::Request::kDampingOn;
};

struct RequestOutcome {
  std::uint64_t id = 0;
  safety::Request request = safety::Request::kDampingOn;
  bool accepted = false;  // false: refused, `reason` says why
  safety::Refusal reason = safety::Refusal::kNone;
  std::uint8_t state = 0;  // safety::State after the cycle that took it
  std::uint64_t cycle = 0, t_ns = 0;
};

// Written by non-RT threads (signals, IPC), read once per cycle by the RT thread. The flags carry
// requests that need no answer (signals); the IPC server's go through DaemonLoop::request_queue().
struct Requests {
  std::atomic<bool> damping_on{false};
  std::atomic<bool> damping_off{false};
  std::atomic<bool> ack{false};
  std::atomic<double> jog_rate_m_s{0.0};
  // The jogging panel is gone (disconnected): the spring base stops in the next cycle, as for a
  // lost heartbeat, rather than ramping down from the last rate.
  std::atomic<bool> jog_stop{false};
  std::atomic<std::uint64_t> heartbeat_ns{0};  // last operator-panel heartbeat, CLOCK_MONOTONIC
  std::atomic<bool> heartbeat_seen{false};
  // A new parameter set for the next cycle boundary (written whole before `params_pending`).
  control::ControllerParams params{};
  std::atomic<bool> params_pending{false};
  // Commissioning (issue 17): a test plan for the next cycle (written whole before
  // `test_pending`), a stop, and the technician's hold-to-run control: the time it was last seen
  // held (CLOCK_MONOTONIC). A test runs only while that is younger than kTestHoldTimeoutNs.
  commission::TestPlan test_plan{};
  std::atomic<bool> test_pending{false};
  std::atomic<bool> test_stop{false};
  std::atomic<std::uint64_t> test_hold_ns{0};
};

// The hold-to-run control's heartbeat: the panel repeats it every 100 ms while held, so 3 lost in
// a row, or the control released, end a test.
inline constexpr std::uint64_t kTestHoldTimeoutNs = 300'000'000;

// What the machine around the C-joint says of its work (issue 18 §1): the pump controller's and
// the inclinometers' last accepted frames. `*_heard`: one was ever accepted (a machine without
// them never hears one); `*_fresh`: the watchdog finds them usable now (the schedule's input).
struct MachineState {
  can::PumpState pump{};
  can::BoomPose pose{};
  bool pump_heard = false, pump_fresh = false;
  bool pose_heard = false, pose_fresh = false;
};

struct TelemetrySample {
  std::uint64_t t_ns = 0;
  double rod_force_N = 0, piston_position_m = 0, piston_velocity_m_s = 0;
  double v_set_m_s = 0, valve_command = 0, spring_base_m = 0;
  double supply_pressure_Pa = 0, pressure_A_Pa = 0, pressure_B_Pa = 0;
  double c_N_per_m = 0, d_Ns_per_m = 0;
  std::uint64_t wake_latency_ns = 0;
  std::uint8_t state = 0, first_fault = 0;
  std::uint8_t hold_cause = 0;        // in HOLD: the transient that paused damping
  std::uint8_t sensor_lost = 0;       // safety::SensorGroup damping does without (DEGRADED)
  std::uint8_t valve_fault_code = 0;  // the valve's own code from its last VALVE_STATUS
  bool valve_enable = false;
  // Every active condition of this cycle (safety::FaultSet::words()): carried in each sample, so a
  // raised or cleared event lost from a ring cannot leave a client's fault list wrong.
  std::array<std::uint64_t, 4> faults{};
  MachineState machine;
  bool scheduled = false;  // c, d follow the pose schedule (else the fixed c, d)
};

struct LoggedEvent {
  std::uint64_t t_ns = 0;
  safety::Event event;
};

struct LoggedFrame {
  std::uint64_t t_ns = 0;
  can::Frame frame{};
  bool tx = false;
};

// Snapshot for the non-RT side (health for sd_notify, status). Written by the RT thread only.
struct LoopStatus {
  std::atomic<std::uint64_t> cycles{0};
  std::atomic<std::uint64_t> overruns{0};
  std::atomic<std::uint8_t> state{0};
  std::atomic<std::uint8_t> first_fault{0};
  std::atomic<std::uint8_t> hold_cause{0};   // in HOLD: the transient that paused damping
  std::atomic<std::uint8_t> sensor_lost{0};  // safety::SensorGroup damping does without
  std::atomic<std::uint32_t> holds{0};       // holds since start (state HOLD entered)
  std::atomic<bool> sensors_ready{false};
  std::atomic<std::uint64_t> last_cycle_ns{0};
  std::atomic<std::uint64_t> tx_frames{0}, tx_errors{0}, rx_frames{0};
  // The valve's last accepted VALVE_STATUS: its state (0 neutral, 1 active, 2 fault) and its own
  // fault code (0: none; the valve maker's table says what each means).
  std::atomic<std::uint8_t> valve_state{0}, valve_fault_code{0};
  // The valve adaptation's estimate (control::ValveAdaptation), written every cycle.
  std::atomic<double> valve_shift_positive{0}, valve_shift_negative{0};
  std::atomic<double> valve_excited_positive_s{0}, valve_excited_negative_s{0};
  // The commissioning test (commission::TestKind, TestState, AbortReason, 0..1). `test_state`
  // is stored with release after the cycle's test step: once it reads done or aborted
  // (acquire), DaemonLoop::test_signal()'s record is complete and stays until the next start.
  std::atomic<std::uint8_t> test_kind{0}, test_state{0}, test_abort{0};
  std::atomic<double> test_progress{0};
  // The plans taken (started or refused) << 8 | the test's state, in one word: which test a
  // state belongs to, read at once.
  std::atomic<std::uint64_t> test_starts_state{0};
};
static_assert(std::atomic<double>::is_always_lock_free, "the RT thread publishes doubles");

class DaemonLoop {
 public:
  DaemonLoop(const daemon::DaemonConfig& config, bus::Bus& bus, std::uint64_t start_ns);

  // One cycle at wake time now_ns; `overrun` = the previous deadline was missed.
  void cycle(std::uint64_t now_ns, std::uint64_t wake_latency_ns, bool overrun) noexcept;
  // The last command: enable 0 (hold). Called once when the daemon stops cleanly.
  void send_hold() noexcept;

  Requests& requests() { return requests_; }
  // IPC thread -> RT thread; taken whole at the supervisor step of the next cycle. Full: the
  // producer refuses the command (the loop is not taking requests).
  rt::SpscRing<LoopRequest, 64>& request_queue() { return request_queue_; }
  // RT thread -> hub: one outcome per request taken, pushed after that cycle's events.
  rt::SpscRing<RequestOutcome, 64>& request_outcomes() { return request_outcomes_; }
  const LoopStatus& status() const { return status_; }
  // What the valve adaptation learned before (the store's last estimate for this config's
  // curve): called before the RT thread starts.
  void restore_valve_adaptation(const control::ValveAdaptation& learned);
  rt::SpscRing<TelemetrySample, 4096>& telemetry() { return telemetry_; }
  rt::SpscRing<LoggedEvent, 1024>& events() { return events_; }
  rt::SpscRing<LoggedFrame, 16384>& frames() { return frames_; }
  void set_frame_logging(bool on) { log_frames_ = on; }
  // Lockstep use (tests, simulated time): stamp received frames with the cycle's time instead of
  // the bus's receive time, which runs on the real clock.
  void set_stamp_with_cycle_time(bool on) { stamp_with_cycle_time_ = on; }
  const safety::Watchdog& watchdog() const { return watchdog_; }
  // Sensor frame received (its bus timestamp) -> the valve command of that cycle handed to the
  // bus: the daemon's end-to-end latency. Read by the non-RT side only after the loop stopped.
  const LatencyHistogram& end_to_end() const { return e2e_; }
  // The bus receive stamp of the newest CYL_STATE the last cycle took (0: none, or a bus without
  // real stamps): what the phase lock steers by.
  std::uint64_t cyl_state_rx_ns() const noexcept {
    return stamp_with_cycle_time_ ? 0 : newest_sensor_rx_ns_;
  }
  const safety::Supervisor& supervisor() const { return supervisor_; }
  // The pump and the pose as last accepted (RT thread, or a caller that owns the loop).
  const MachineState& machine() const { return machine_; }
  // The control law's output of the last cycle (before the output check): for the lockstep and
  // tests, which look at every cycle where telemetry carries every fifth.
  const control::Output& last_output() const { return last_output_; }
  double period_s() const { return period_s_; }
  // The commissioning test and its record: read by the non-RT side only while
  // status().test_state is not running (see LoopStatus).
  const commission::TestSignal& test_signal() const { return test_; }

 private:
  // The controller's valve adaptation into status_ (the IPC thread reads it).
  void publish_adaptation() noexcept;
  void receive(std::uint64_t now_ns, int budget) noexcept;
  void transmit(const can::Frame& f, std::uint64_t now_ns) noexcept;

  bus::Bus& bus_;
  double period_s_;
  std::uint64_t period_ns_;
  std::uint64_t telemetry_every_;
  control::ControllerParams params_;
  bool params_valid_ = true;
  control::DampingController controller_;
  commission::TestSignal test_;
  std::uint32_t test_starts_ = 0;
  safety::WatchdogConfig watchdog_config_;
  safety::Watchdog watchdog_;
  safety::Supervisor supervisor_;
  Requests requests_;
  rt::SpscRing<LoopRequest, 64> request_queue_;
  rt::SpscRing<RequestOutcome, 64> request_outcomes_;
  std::array<LoopRequest, 64> taken_{};  // this cycle's requests from the queue
  LoopStatus status_;
  rt::SpscRing<TelemetrySample, 4096> telemetry_;
  rt::SpscRing<LoggedEvent, 1024> events_;
  rt::SpscRing<LoggedFrame, 16384> frames_;
  bool log_frames_ = false;
  bool stamp_with_cycle_time_ = false;
  std::uint64_t last_cycle_ns_ = 0;  // the previous cycle's wake time: the receive budget

  control::Measurements meas_{};
  control::TrustedPressures trusted_pressures_{};
  safety::SensorGroup lost_used_ = safety::SensorGroup::kNone;  // the supervisor's last `lost`
  control::Output last_output_{};
  LatencyHistogram e2e_;
  std::uint64_t newest_sensor_rx_ns_ = 0;  // bus stamp of this cycle's newest CYL_STATE
  MachineState machine_;                   // pump and pose, as last accepted
  bool enable_sent_ = false;
  std::uint8_t cmd_counter_ = 0, hb_counter_ = 0;
  std::uint64_t cycle_index_ = 0;
  std::uint64_t heartbeat_every_;
};

}  // namespace boomdamp::loop
