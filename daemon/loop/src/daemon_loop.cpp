#include "boomdamp/loop/daemon_loop.hpp"

#include <algorithm>
#include <cmath>

#include "boomdamp/can/codec.hpp"
#include "boomdamp/can/message_table.hpp"

namespace boomdamp::loop {

DaemonLoop::DaemonLoop(const daemon::DaemonConfig& config, bus::Bus& bus, std::uint64_t start_ns)
    : bus_(bus),
      period_s_(1.0 / config.loop.rate_hz),
      period_ns_(static_cast<std::uint64_t>(1e9 / config.loop.rate_hz)),
      telemetry_every_(static_cast<std::uint64_t>(
          std::max(1.0, std::round(config.loop.rate_hz / config.telemetry.rate_hz)))),
      params_(config.controller),
      controller_(config.controller),
      watchdog_config_(config.watchdog),
      watchdog_(config.watchdog, start_ns),
      supervisor_(static_cast<std::uint64_t>(1e9 / config.loop.rate_hz), config.supervisor),
      heartbeat_every_(static_cast<std::uint64_t>(std::max(
          1.0, std::round(config.loop.rate_hz * can::kDaemonHeartbeatDesc.period_ms / 1000.0)))) {
  params_valid_ = control::valid(params_);
  const std::uint32_t ids[] = {can::kCylStateDesc.id, can::kCylPressuresDesc.id,
                               can::kValveStatusDesc.id, can::kPumpStateDesc.id,
                               can::kBoomPoseDesc.id};
  bus_.set_filters(ids);
}

void DaemonLoop::transmit(const can::Frame& f, std::uint64_t now_ns) noexcept {
  const bus::BusStatus s = bus_.send(f);
  if (s == bus::BusStatus::kOk) {
    status_.tx_frames.fetch_add(1, std::memory_order_relaxed);
  } else {
    status_.tx_errors.fetch_add(1, std::memory_order_relaxed);
  }
  if (log_frames_) frames_.push({now_ns, f, true});
}

void DaemonLoop::receive(std::uint64_t now_ns, int budget) noexcept {
  bus::TimedFrame tf;
  for (; budget > 0 && bus_.receive(tf) == bus::BusStatus::kOk; --budget) {
    status_.rx_frames.fetch_add(1, std::memory_order_relaxed);
    if (log_frames_) frames_.push({tf.rx_time_ns, tf.frame, false});
    const std::uint64_t rx =
        (tf.rx_time_ns != 0 && !stamp_with_cycle_time_) ? tf.rx_time_ns : now_ns;
    std::uint8_t counter = 0;
    switch (tf.frame.id) {
      case can::kCylStateDesc.id: {
        can::CylState v{};
        const can::DecodeStatus st = can::decode(tf.frame, v, &counter);
        if (watchdog_.on_cyl_state(st, counter, rx, v) == can::RxEvent::kAccepted) {
          newest_sensor_rx_ns_ = tf.rx_time_ns;
          meas_.rod_force_N = v.rod_force_N;
          meas_.piston_position_m = v.piston_position_m;
        }
        break;
      }
      case can::kCylPressuresDesc.id: {
        can::CylPressures v{};
        const can::DecodeStatus st = can::decode(tf.frame, v, &counter);
        if (watchdog_.on_cyl_pressures(st, counter, rx, v) == can::RxEvent::kAccepted) {
          meas_.supply_pressure_Pa = v.supply_pressure_Pa;
          meas_.pressure_A_Pa = v.pressure_a_Pa;
          meas_.pressure_B_Pa = v.pressure_b_Pa;
        }
        break;
      }
      case can::kValveStatusDesc.id: {
        can::ValveStatus v{};
        const can::DecodeStatus st = can::decode(tf.frame, v, &counter);
        if (watchdog_.on_valve_status(st, counter, rx, v) == can::RxEvent::kAccepted) {
          // What the valve says of itself, for the technician (its fault code names the cause).
          status_.valve_state.store(v.valve_state, std::memory_order_relaxed);
          status_.valve_fault_code.store(v.valve_fault_code, std::memory_order_relaxed);
        }
        break;
      }
      case can::kPumpStateDesc.id: {
        can::PumpState v{};
        const can::DecodeStatus st = can::decode(tf.frame, v, &counter);
        if (watchdog_.on_pump_state(st, counter, rx) == can::RxEvent::kAccepted) {
          machine_.pump = v;
          machine_.pump_heard = true;
        }
        break;
      }
      case can::kBoomPoseDesc.id: {
        can::BoomPose v{};
        const can::DecodeStatus st = can::decode(tf.frame, v, &counter);
        if (watchdog_.on_boom_pose(st, counter, rx) == can::RxEvent::kAccepted) {
          machine_.pose = v;
          machine_.pose_heard = true;
        }
        break;
      }
      default:
        break;  // not ours (kernel filters keep these away on socketcan)
    }
  }
}

void DaemonLoop::cycle(std::uint64_t now_ns, std::uint64_t wake_latency_ns, bool overrun) noexcept {
  // The receive timeouts count from the first cycle, not from construction: whatever the daemon
  // does between opening the bus and starting the loop (store, IPC) must not read as a silent
  // sensor.
  if (cycle_index_ == 0) watchdog_ = safety::Watchdog(watchdog_config_, now_ns);
  ++cycle_index_;
  // Parameters swap in at the cycle boundary only.
  if (requests_.params_pending.load(std::memory_order_acquire)) {
    params_ = requests_.params;
    params_valid_ = control::valid(params_);
    if (params_valid_) controller_.set_params(params_);
    requests_.params_pending.store(false, std::memory_order_release);
  }
  // The jog before the heartbeat: the server stores a jog's heartbeat before its rate (release),
  // so a rate seen here comes with its heartbeat. Read the other way round, a jog that arrived
  // between the two reads was taken without the heartbeat it came with: hmi_heartbeat_lost for a
  // cycle, and the motion stop that follows kills the jog until the panel releases it (seen once
  // in a full test run: faults.hmi_lost_jogging, the spring base never moved).
  const double jog = requests_.jog_rate_m_s.load(std::memory_order_acquire);
  if (requests_.heartbeat_seen.exchange(false, std::memory_order_acq_rel)) {
    watchdog_.on_hmi_heartbeat(requests_.heartbeat_ns.load(std::memory_order_relaxed));
  }

  newest_sensor_rx_ns_ = 0;
  // Bounded, so that a flooded bus cannot keep the cycle from finishing: kRxFramesPerPeriod for
  // every period since the last cycle (at most kRxCatchUpPeriods). Per cycle, not per period, a
  // stall of the loop longer than the budget's worth of frames (64 frames: ~30 ms on the UDP bus,
  // which echoes our own commands) left the newest sensor frames unread in the socket, and the
  // watchdog saw their age as a silent sensor (cyl_state_timeout raised and cleared one cycle
  // later). A CAN bus at 1 Mbit/s carries at most ~16 frames per 2 ms period.
  constexpr int kRxFramesPerPeriod = 64;
  constexpr std::uint64_t kRxCatchUpPeriods = 16;
  const std::uint64_t periods =
      last_cycle_ns_ == 0 || now_ns <= last_cycle_ns_
          ? 1
          : std::clamp<std::uint64_t>((now_ns - last_cycle_ns_ + period_ns_ / 2) / period_ns_, 1,
                                      kRxCatchUpPeriods);
  last_cycle_ns_ = now_ns;
  receive(now_ns, kRxFramesPerPeriod * static_cast<int>(periods));

  // Control: the law runs only while the supervisor is in DAMPING (as of the last cycle).
  const bool motion = supervisor_.output().motion_allowed;
  control::Commands cmd;
  const safety::State run = supervisor_.state();
  cmd.damping_on = run == safety::State::kDamping || run == safety::State::kDegraded;
  cmd.jog_rate_m_s = motion ? jog : 0.0;
  // Taken every cycle, so that a stop from a panel that left is not kept for a later jog.
  const bool panel_gone = requests_.jog_stop.exchange(false, std::memory_order_acq_rel);
  cmd.stop_motion = !motion || panel_gone;
  // DEGRADED: the controller gets the force (or p_A) from the source that is left.
  control::Sensing sensing = control::Sensing::kBoth;
  if (supervisor_.output().lost == safety::SensorGroup::kForceGauge) {
    sensing = control::Sensing::kNoGauge;
  } else if (supervisor_.output().lost == safety::SensorGroup::kPressures) {
    sensing = control::Sensing::kNoPressures;
  }
  // The schedule's input: the pose while the inclinometers are fresh (as of the last watchdog
  // update), the line's fill while the pump controller is.
  cmd.pose.valid = watchdog_.pose_fresh();
  cmd.pose.inclination_deg = {machine_.pose.inclination_a_deg, machine_.pose.inclination_b_deg,
                              machine_.pose.inclination_c_deg, machine_.pose.inclination_d_deg};
  cmd.pose.line_filled = watchdog_.pump_fresh() ? machine_.pump.line_filled : -1;
  cmd.line_pressure_valid = watchdog_.pump_fresh();
  cmd.concrete_pressure_Pa = machine_.pump.concrete_pressure_Pa;
  const control::Measurements used = control::degraded_measurements(
      meas_, sensing, params_, last_output_.v_est_m_s, trusted_pressures_);
  const control::Output out = controller_.step(used, cmd, period_s_);
  last_output_ = out;

  safety::CycleInputs ci;
  ci.loop_overrun = overrun;
  ci.controller = safety::ControllerSample::from(out);
  ci.valve_enable_sent = enable_sent_;
  ci.jog_requested = jog != 0.0;
  ci.controller_params_valid = params_valid_;
  const safety::FaultSet& faults = watchdog_.update(now_ns, ci);

  safety::SupervisorInputs si;
  si.conditions = faults;
  si.sensors_ready = watchdog_.sensors_ready();
  si.ready_without_pressures = watchdog_.ready_without_pressures();
  si.damping_on = requests_.damping_on.exchange(false, std::memory_order_acq_rel);
  si.damping_off = requests_.damping_off.exchange(false, std::memory_order_acq_rel);
  si.ack = requests_.ack.exchange(false, std::memory_order_acq_rel);
  std::size_t n_taken = 0;
  while (n_taken < taken_.size() && request_queue_.pop(taken_[n_taken])) {
    switch (taken_[n_taken].request) {
      case safety::Request::kDampingOn:
        si.damping_on = true;
        break;
      case safety::Request::kDampingOff:
        si.damping_off = true;
        break;
      case safety::Request::kAck:
        si.ack = true;
        break;
    }
    ++n_taken;
  }
  si.jog_requested = jog != 0.0;
  const safety::SupervisorOutput& so = supervisor_.step(si);

  // Commissioning test signals (daemon/commission): only from STANDBY with the sensors ready and
  // nothing active, and only while the technician holds the hold-to-run control. Anything else
  // ends the test in this very cycle, and the output check below holds the valve.
  // coverage: output-check begin
  commission::TestOutput test_out{};
  const bool test_stop = requests_.test_stop.exchange(false, std::memory_order_acq_rel);
  if (requests_.test_pending.load(std::memory_order_acquire)) {
    const bool blocking = so.active.without(safety::kScheduleInputFaults).any();
    if (so.state != safety::State::kStandby || !si.sensors_ready || blocking) {
      test_.refuse(requests_.test_plan.kind, commission::AbortReason::kNotReady);
    } else {
      test_.start(requests_.test_plan, meas_);
    }
    ++test_starts_;
    requests_.test_pending.store(false, std::memory_order_release);
  }
  if (test_.running()) {
    const std::uint64_t held = requests_.test_hold_ns.load(std::memory_order_acquire);
    // A stamp from the future is the panel's clock read after this cycle's: fresh.
    const bool hold_fresh = held != 0 && (held >= now_ns || now_ns - held <= kTestHoldTimeoutNs);
    commission::AbortReason why = commission::AbortReason::kNone;
    if (test_stop) {
      why = commission::AbortReason::kStopped;
    } else if (so.state != safety::State::kStandby) {
      why = commission::AbortReason::kNotStandby;
    } else if (so.active.without(safety::kScheduleInputFaults).any()) {
      why = commission::AbortReason::kCondition;
    } else if (!hold_fresh) {
      why = commission::AbortReason::kReleased;
    }
    if (why != commission::AbortReason::kNone) {
      test_.abort(why);
    } else {
      test_out = test_.step(meas_, period_s_);
    }
  }
  // coverage: output-check end

  // Output check: only the supervisor's kControl with a finite, in-range command drives the valve.
  // coverage: output-check begin (scripts/coverage holds these lines at 100 %)
  can::ValveCmd vc{};
  // A change of force source (DEGRADED begins or ends) holds the valve for this one cycle and
  // re-engages the controller in the next from the source now used: the command of this cycle
  // was computed from the sample that made the supervisor drop its sensor, and the controller's
  // filters hold it.
  const bool source_changed = so.lost != lost_used_;
  lost_used_ = so.lost;
  const bool drive = so.valve == safety::ValveAction::kControl && out.valve_enable &&
                     !source_changed && std::isfinite(out.valve_command) &&
                     std::abs(out.valve_command) <= 1.0;
  // A test signal drives the valve only while the test runs (STANDBY: the law does not).
  const bool test_drive = test_.running() && test_out.enable && std::isfinite(test_out.command) &&
                          std::abs(test_out.command) <= test_.plan().command_max;
  if (drive) {
    vc.valve_enable = 1;
    vc.valve_command = out.valve_command;
  } else if (test_drive) {
    vc.valve_enable = 1;
    vc.valve_command = test_out.command;
  } else if (controller_.active()) {
    controller_.disengage();
  }
  transmit(can::encode(vc, cmd_counter_++), now_ns);
  enable_sent_ = vc.valve_enable != 0;
  // coverage: output-check end
  if (newest_sensor_rx_ns_ != 0 && !stamp_with_cycle_time_) {
    const std::uint64_t sent = bus::monotonic_now_ns();
    if (sent > newest_sensor_rx_ns_) e2e_.add(sent - newest_sensor_rx_ns_);
  }

  if (cycle_index_ % heartbeat_every_ == 0) {
    can::DaemonHeartbeat hb{};
    hb.daemon_state = static_cast<std::uint8_t>(so.state);
    hb.daemon_fault_code = safety::fault_code(so.first_fault);
    hb.loop_overruns = static_cast<std::uint16_t>(
        std::min<std::uint64_t>(status_.overruns.load(std::memory_order_relaxed), 65535));
    transmit(can::encode(hb, hb_counter_++), now_ns);
  }

  // The supervisor's refusals of this step, by request: each request taken gets its answer.
  std::array<safety::Refusal, 3> refused{safety::Refusal::kNone, safety::Refusal::kNone,
                                         safety::Refusal::kNone};
  safety::Event e;
  while (supervisor_.events().pop(e)) {
    if (e.kind == safety::EventKind::kRequestRefused) {
      refused[static_cast<std::size_t>(e.request)] = e.reason;
    }
    events_.push({now_ns, e});
  }
  // After the events: whoever reads an outcome finds the events it caused already queued.
  for (std::size_t i = 0; i < n_taken; ++i) {
    RequestOutcome o;
    o.id = taken_[i].id;
    o.request = taken_[i].request;
    o.reason = refused[static_cast<std::size_t>(o.request)];
    o.accepted = o.reason == safety::Refusal::kNone;
    o.state = static_cast<std::uint8_t>(so.state);
    o.cycle = cycle_index_;
    o.t_ns = now_ns;
    request_outcomes_.push(o);
  }

  if (cycle_index_ % telemetry_every_ == 0) {
    TelemetrySample s;
    s.t_ns = now_ns;
    s.rod_force_N = used.rod_force_N;  // what damping acts on: from the pressures if DEGRADED
    s.piston_position_m = meas_.piston_position_m;
    s.piston_velocity_m_s = out.v_est_m_s;
    s.v_set_m_s = out.v_set_m_s;
    s.valve_command = vc.valve_command;
    s.valve_enable = vc.valve_enable != 0;
    s.spring_base_m = out.spring_base_m;
    s.supply_pressure_Pa = meas_.supply_pressure_Pa;
    s.pressure_A_Pa = meas_.pressure_A_Pa;
    s.pressure_B_Pa = meas_.pressure_B_Pa;
    s.c_N_per_m = out.active ? out.c_N_per_m : params_.c_N_per_m;
    s.d_Ns_per_m = out.active ? out.d_Ns_per_m : params_.d_Ns_per_m;
    s.wake_latency_ns = wake_latency_ns;
    s.state = static_cast<std::uint8_t>(so.state);
    s.first_fault = safety::fault_code(so.first_fault);
    s.hold_cause = safety::fault_code(so.hold_cause);
    s.sensor_lost = static_cast<std::uint8_t>(so.lost);
    s.valve_fault_code = status_.valve_fault_code.load(std::memory_order_relaxed);
    s.faults = so.active.words();
    s.machine = machine_;
    s.machine.pump_fresh = watchdog_.pump_fresh();
    s.machine.pose_fresh = watchdog_.pose_fresh();
    s.scheduled = out.scheduled;
    telemetry_.push(s);
  }

  publish_adaptation();
  status_.test_kind.store(static_cast<std::uint8_t>(test_.kind()), std::memory_order_relaxed);
  status_.test_abort.store(static_cast<std::uint8_t>(test_.abort_reason()),
                           std::memory_order_relaxed);
  status_.test_progress.store(test_.progress(), std::memory_order_relaxed);
  status_.test_state.store(static_cast<std::uint8_t>(test_.state()), std::memory_order_release);
  status_.test_starts_state.store(
      (std::uint64_t{test_starts_} << 8) | static_cast<std::uint8_t>(test_.state()),
      std::memory_order_release);
  status_.cycles.store(cycle_index_, std::memory_order_relaxed);
  if (overrun) status_.overruns.fetch_add(1, std::memory_order_relaxed);
  status_.state.store(static_cast<std::uint8_t>(so.state), std::memory_order_relaxed);
  status_.first_fault.store(safety::fault_code(so.first_fault), std::memory_order_relaxed);
  status_.hold_cause.store(safety::fault_code(so.hold_cause), std::memory_order_relaxed);
  status_.holds.store(so.holds, std::memory_order_relaxed);
  status_.sensor_lost.store(static_cast<std::uint8_t>(so.lost), std::memory_order_relaxed);
  status_.sensors_ready.store(si.sensors_ready, std::memory_order_relaxed);
  status_.last_cycle_ns.store(now_ns, std::memory_order_release);
}

void DaemonLoop::restore_valve_adaptation(const control::ValveAdaptation& learned) {
  controller_.set_adaptation(learned);
  publish_adaptation();
}

void DaemonLoop::publish_adaptation() noexcept {
  const control::ValveAdaptation& va = controller_.adaptation();
  status_.valve_shift_positive.store(va.shift_positive, std::memory_order_relaxed);
  status_.valve_shift_negative.store(va.shift_negative, std::memory_order_relaxed);
  status_.valve_excited_positive_s.store(va.excited_positive_s, std::memory_order_relaxed);
  status_.valve_excited_negative_s.store(va.excited_negative_s, std::memory_order_relaxed);
}

void DaemonLoop::send_hold() noexcept {
  can::ValveCmd vc{};
  transmit(can::encode(vc, cmd_counter_++), bus::monotonic_now_ns());
  controller_.disengage();
  test_.abort(commission::AbortReason::kStopped);
}

}  // namespace boomdamp::loop
