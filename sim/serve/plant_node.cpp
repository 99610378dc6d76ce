#include "serve/plant_node.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

namespace boomdamp::sim::serve {
namespace {

constexpr std::size_t idx(TxMessage m) { return static_cast<std::size_t>(m); }

can::MessageDesc with_timeout(can::MessageDesc desc, std::uint32_t timeout_ms) {
  desc.timeout_ms = timeout_ms;
  return desc;
}

}  // namespace

const char* to_string(NeutralReason r) noexcept {
  switch (r) {
    case NeutralReason::kNone:
      return "none";
    case NeutralReason::kStartup:
      return "startup";
    case NeutralReason::kDisabled:
      return "disabled";
    case NeutralReason::kTimeout:
      return "timeout";
    case NeutralReason::kValveFault:
      return "valve_fault";
    case NeutralReason::kValveSilent:
      return "valve_silent";
  }
  return "?";
}

PlantNode::PlantNode(const PlantConfig& config, const NodeOptions& options)
    : opt_(options),
      cmd_desc_(with_timeout(can::kValveCmdDesc, options.valve_timeout_ms)),
      plant_(config),
      sensors_(config.sensors),
      cmd_rx_(cmd_desc_, 0),
      faults_(options.fault_seed) {
  if (!config.cylinder) throw std::invalid_argument(config.file + ": serve needs a [cylinder]");
  if (opt_.period_ns == 0) throw std::invalid_argument("serve: the loop period must be > 0");
  // Sensor messages go out every period (the sensors' own rate); the valve at its DBC period.
  every_[idx(TxMessage::kCylState)] = 1;
  every_[idx(TxMessage::kCylPressures)] = 1;
  const double status_ticks = static_cast<double>(can::kValveStatusDesc.period_ms) * 1e6 /
                              static_cast<double>(opt_.period_ns);
  every_[idx(TxMessage::kValveStatus)] =
      static_cast<std::uint32_t>(std::max(1.0, std::round(status_ticks)));
  for (const TxMessage m : {TxMessage::kPumpState, TxMessage::kBoomPose}) {
    const double ticks =
        static_cast<double>(message_desc(m).period_ms) * 1e6 / static_cast<double>(opt_.period_ns);
    every_[idx(m)] = static_cast<std::uint32_t>(std::max(1.0, std::round(ticks)));
  }
  last_stroke_.assign(opt_.excitations.size(), -1);
  truth_ = plant_.truth(/*with_oil_energy=*/false);
  // Plant::step's own split of a period, and its sub-step as it computes it (dt / n): the plant
  // moves by exactly the same steps whether or not a command arrives in between.
  const double dt = period_s();
  substeps_ =
      static_cast<std::uint64_t>(std::max(1.0, std::ceil(dt / plant_.config().time_step_s - 1e-9)));
  substep_s_ = dt / static_cast<double>(substeps_);
}

void PlantNode::on_frame(const can::Frame& frame, std::uint64_t rx_sim_ns,
                         std::uint64_t rx_mono_ns) noexcept {
  ++rx_.frames;
  if (frame.id != can::kValveCmdDesc.id) {
    ++rx_.other_ids;
    return;
  }
  can::ValveCmd cmd{};
  std::uint8_t counter = 0;
  const can::DecodeStatus status = can::decode(frame, cmd, &counter);
  if (cmd_rx_.on_frame(status, counter, rx_sim_ns) != can::RxEvent::kAccepted) return;
  last_cmd_ = cmd;
  have_cmd_ = true;
  ++rx_.applied;
  valve_.command = std::clamp(cmd.valve_command, -1.0, 1.0);
  valve_.command_enable = cmd.valve_enable;
  valve_.last_valid_cmd_s = static_cast<double>(rx_sim_ns) / 1e9;
  valve_.last_valid_cmd_mono_ns = rx_mono_ns;
  // The command acts from its arrival (the class comment): up to there the one before.
  advance_to(rx_sim_ns);
  const bool enable = valve_.enable && cmd.valve_enable != 0;
  inputs_.valve_enable = enable;
  inputs_.valve_command = enable ? valve_.command : 0.0;
}

void PlantNode::advance_to(std::uint64_t t_ns) noexcept {
  // The period that ends at now_ns() began at the last tick (0 before the first: nothing to do).
  if (k_ == 0) return;
  const std::uint64_t start_ns = (k_ - 1) * opt_.period_ns;
  const std::uint64_t want = t_ns <= start_ns ? 0 : substeps_before(t_ns - start_ns);
  if (want <= substeps_done_) return;
  if (plant_.integrator() == Integrator::kMultirate) {
    // Its steps span the whole stretch up to the command (its own split of it, fast_step_s).
    plant_.step(static_cast<double>(want - substeps_done_) * substep_s_, inputs_);
    substeps_done_ = want;
    return;
  }
  for (; substeps_done_ < want; ++substeps_done_) plant_.step(substep_s_, inputs_);
}

CommandResult PlantNode::apply(const NodeCommand& cmd) noexcept {
  const double t = now_s();
  switch (cmd.type) {
    case NodeCommand::Type::kAddFault:
      return faults_.add(cmd.fault, t) ? CommandResult::kOk : CommandResult::kTooManyFaults;
    case NodeCommand::Type::kClearFaults:
      faults_.clear();
      break;
    case NodeCommand::Type::kTip:
      exc_.manual_tip_N = cmd.force_N;
      tip_until_s_ = t + cmd.duration_s;
      break;
    case NodeCommand::Type::kShake:
      exc_.shake_amplitude_N = cmd.force_N;
      exc_.shake_frequency_hz = cmd.frequency_hz > 0 ? cmd.frequency_hz : opt_.first_mode_hz;
      shake_start_s_ = t;
      shake_until_s_ = t + cmd.duration_s;
      break;
  }
  return CommandResult::kOk;
}

void PlantNode::update_valve(double t_s, std::uint64_t now_mono_ns) noexcept {
  const std::uint64_t now = now_ns();
  cmd_rx_.poll_timeout(now);  // counts the timeout episodes
  const bool fresh = have_cmd_ && cmd_rx_.health(now) == can::RxHealth::kFresh;
  const bool silent = faults_.valve_silent(t_s);
  const std::uint8_t code = faults_.valve_fault_code(t_s);
  // Precedence: a dead valve, then a faulted one, then the command's own state.
  NeutralReason reason = NeutralReason::kNone;
  if (silent) {
    reason = NeutralReason::kValveSilent;
  } else if (code != 0) {
    reason = NeutralReason::kValveFault;
  } else if (!have_cmd_) {
    reason = NeutralReason::kStartup;
  } else if (!fresh) {
    reason = NeutralReason::kTimeout;
  } else if (last_cmd_.valve_enable == 0) {
    reason = NeutralReason::kDisabled;
  }
  const bool enable = reason == NeutralReason::kNone;
  if (k_ == 0) valve_.neutral_since_mono_ns = now_mono_ns;
  if (enable && !valve_.enable) {
    ++valve_.activations;
    valve_.active_since_s = t_s;
    valve_.neutral_since_s = kNever;
  } else if (!enable && valve_.enable) {
    valve_.active_since_s = kNever;
    valve_.neutral_since_s = t_s;
    valve_.neutral_since_mono_ns = now_mono_ns;
    if (reason == NeutralReason::kTimeout) {
      valve_.timeout_neutral_s = t_s;
      valve_.timeout_neutral_mono_ns = now_mono_ns;
      ++valve_.timeout_neutral_count;
    }
  }
  valve_.enable = enable;
  valve_.neutral_reason = reason;
  valve_.silent = silent;
  valve_.fault_code = code;
  valve_.state = code != 0 ? can::ValveStatus::kValveStateFault
                 : enable  ? can::ValveStatus::kValveStateActive
                           : can::ValveStatus::kValveStateNeutral;
}

double PlantNode::tip_force_at(double t_s) noexcept {
  double f = tip_force_N(opt_.excitations, t_s, opt_.first_mode_hz);
  if (t_s < tip_until_s_) {
    f += exc_.manual_tip_N;
  } else {
    exc_.manual_tip_N = 0;
  }
  if (t_s < shake_until_s_) {
    f += exc_.shake_amplitude_N *
         std::sin(2 * std::numbers::pi * exc_.shake_frequency_hz * (t_s - shake_start_s_));
  } else {
    exc_.shake_amplitude_N = 0;
    exc_.shake_frequency_hz = 0;
  }
  exc_.tip_force_N = f;
  return f;
}

can::Frame PlantNode::build(TxMessage m) noexcept {
  const SensorReadings& r = sensors_.readings();
  std::uint8_t& counter = counter_[idx(m)];
  can::EncodeReport report;
  can::Frame frame{};
  switch (m) {
    case TxMessage::kCylState:
      frame = can::encode(can::CylState{r.piston_position_m, r.rod_force_N}, counter++, &report);
      break;
    case TxMessage::kCylPressures:
      frame = can::encode(can::CylPressures{r.supply_pressure_Pa, r.pressure_A_Pa, r.pressure_B_Pa},
                          counter++, &report);
      break;
    case TxMessage::kValveStatus:
      frame = can::encode(can::ValveStatus{valve_.state, truth_.spool, valve_.fault_code},
                          counter++, &report);
      break;
    case TxMessage::kPumpState:
      frame = can::encode(pump_, counter++, &report);
      break;
    case TxMessage::kBoomPose:
      frame = can::encode(pose_, counter++, &report);
      break;
  }
  if (!report.ok()) ++tx_.encode_saturated;
  return frame;
}

void PlantNode::emit(TxMessage m, double t_s, TxBatch& out) noexcept {
  const std::size_t i = idx(m);
  if (m == TxMessage::kValveStatus && valve_.silent) {
    // A dead valve sends nothing and its counter stands still.
    if (k_ % every_[i] == 0) ++tx_.suppressed[i];
    pending_[i] = false;
    return;
  }
  const bool nominal = k_ % every_[i] == 0;
  const double jitter = faults_.jitter_periods(m, t_s);
  bool send_now = false;
  if (nominal) {
    if (jitter > 0) {
      if (pending_[i]) {
        ++tx_.jitter_skipped[i];  // the late frame is still queued: this slot is lost
      } else {
        pending_[i] = true;
        due_tick_[i] =
            k_ + static_cast<std::uint64_t>(std::llround(faults_.uniform() * jitter * every_[i]));
      }
    } else {
      send_now = true;
    }
  }
  const int sends = (pending_[i] && k_ >= due_tick_[i] ? 1 : 0) + (send_now ? 1 : 0);
  if (pending_[i] && k_ >= due_tick_[i]) pending_[i] = false;
  for (int s = 0; s < sends; ++s) {
    can::Frame frame = build(m);
    if (faults_.apply(m, frame, t_s) == TxVerdict::kSuppress) {
      ++tx_.suppressed[i];
      continue;
    }
    out.frames[out.count] = frame;
    out.messages[out.count] = m;
    ++out.count;
    ++tx_.sent[i];
  }
}

void PlantNode::update_pump_and_pose(double t_s, double concrete_pressure_Pa) noexcept {
  // The pump controller knows what it does: pumping while a stroke runs, each change-over one
  // switch, the rate it delivers at (strokes x volume), the pressure at its outlet.
  bool pumping = false;
  double rate_m3_h = 0;
  for (std::size_t i = 0; i < opt_.excitations.size(); ++i) {
    const Excitation& e = opt_.excitations[i];
    if (e.kind != ExcitationKind::kPumping) continue;
    const PumpFlow pf = pump_flow(e, t_s, opt_.first_mode_hz);
    if (pf.stroke < 0) continue;
    pumping = true;
    if (pf.stroke > last_stroke_[i]) {
      strokes_ += static_cast<std::uint32_t>(pf.stroke - last_stroke_[i]);
      last_stroke_[i] = pf.stroke;
    }
    if (pf.stroke_period_s > 0) rate_m3_h += e.stroke_volume_m3 / pf.stroke_period_s * 3600.0;
  }
  const PlantConfig& cfg = plant_.config();
  pump_.pumping = pumping ? 1 : 0;
  pump_.line_filled = cfg.pipeline && cfg.pipeline->filled ? 1 : 0;
  pump_.stroke_count = static_cast<std::uint8_t>(strokes_ & 0xFF);
  pump_.delivery_rate_m3_per_h = rate_m3_h;
  pump_.concrete_pressure_Pa = std::max(0.0, concrete_pressure_Pa);
  // The inclinometers: each arm's rigid-body angle to the horizontal, the C-joint at its current
  // hinge angle. Not the elastic rotation at the sensor's mount (a real one sees that too, a few
  // hundredths of a degree at the amplitudes the watchdog allows).
  const std::array<double, 4> a = arm_inclinations_deg(cfg, truth_.hinge_angle_rad);
  pose_.inclination_a_deg = a[0];
  pose_.inclination_b_deg = a[1];
  pose_.inclination_c_deg = a[2];
  pose_.inclination_d_deg = a[3];
}

void PlantNode::tick(std::uint64_t now_mono_ns, TxBatch& out) noexcept {
  out.count = 0;
  advance_to(now_ns());
  substeps_done_ = 0;
  const double t = now_s();
  faults_.expire(t);
  update_valve(t, now_mono_ns);
  truth_ = plant_.truth(/*with_oil_energy=*/false);
  sensors_.update(t, truth_);
  const LineLoad line = line_load(opt_.excitations, t, opt_.first_mode_hz, plant_.config());
  update_pump_and_pose(t, line.pressure_Pa);
  emit(TxMessage::kCylState, t, out);
  emit(TxMessage::kCylPressures, t, out);
  emit(TxMessage::kValveStatus, t, out);
  emit(TxMessage::kPumpState, t, out);
  emit(TxMessage::kBoomPose, t, out);
  inputs_.valve_enable = valve_.enable;
  inputs_.valve_command = valve_.enable ? valve_.command : 0.0;
  inputs_.tip_force_N = tip_force_at(t);
  inputs_.line_pressure_Pa = line.pressure_Pa;
  inputs_.line_inertial_pressure_Pa = line.inertial_pressure_Pa;
  inputs_.line_momentum_flux_Pa = line.momentum_flux_Pa;
  ++k_;
}

}  // namespace boomdamp::sim::serve
