// The simulated machine as a CAN node: the plant, its sensors and its valve, seen from the bus.
// Pure: no bus, no clock, no thread. serve.cpp feeds it received frames and calls tick() once per
// period; tests do the same by hand with exact times.
//
// The valve behaves like a real CAN proportional valve: a VALVE_CMD is used only if its length,
// CRC and rolling counter are right (RxMonitor); with no valid command for timeout (the DBC's
// BoomdampTimeoutMs for VALVE_CMD unless overridden) it drops its enable and the spool springs
// back to neutral, and VALVE_STATUS says neutral.
//
// A valid command acts when it arrives, not at the node's next tick: the plant is advanced to the
// frame's arrival with the command before it, and on from there with the new one (a real valve's
// driver takes a command as it comes; a loop locked to the sensor frames answers 0.2-0.5 ms after
// the sample, and a node that only looked at its ticks would make that a whole period). So the
// plant stands at the last tick's time between ticks and each tick first brings it up to its own.
// The plant moves in its integration sub-steps of the period (0.2 ms for the default plant), the
// same ones as without a command in between: a command acts at the first sub-step boundary at or
// after its arrival. (With the high-friction corners' stick-slip, a trajectory integrated on other
// sub-steps is another trajectory; damping off, nothing may change but the valve's timing.)
// Taking the valve out of enable (a held command) acts on arrival too; going into enable waits for
// the tick that decides it (update_valve), as the timeout and the valve's faults do.
//
// Real-time contract: after construction on_frame(), apply() and tick() are noexcept and do not
// allocate in this code. (Plant::truth() itself still allocates one Eigen vector per call, and
// Plant::step() re-reduces the model when the C-joint turns far: see the report in tests/serve.)
#pragma once

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>
#include <vector>

#include "boomdamp/can/codec.hpp"
#include "boomdamp/can/rx_monitor.hpp"
#include "boomdamp/sim/plant.hpp"
#include "boomdamp/sim/scenario.hpp"
#include "boomdamp/sim/sensors.hpp"
#include "serve/fault_injection.hpp"

namespace boomdamp::sim::serve {

struct NodeOptions {
  std::uint64_t period_ns = 2'000'000;  // loop period on the sim clock: the sensor rate
  std::uint32_t valve_timeout_ms = can::kValveCmdDesc.timeout_ms;
  std::vector<Excitation> excitations;  // the scenario's tip excitations, on the sim clock
  double first_mode_hz = 0;             // resolves shake frequency 0 (scenario and `shake`)
  std::uint64_t fault_seed = 2;
};

// Why the valve is not active.
enum class NeutralReason : std::uint8_t {
  kNone,         // active
  kStartup,      // nothing valid received yet
  kDisabled,     // valid commands with VALVE_ENABLE = 0
  kTimeout,      // no valid command within the timeout
  kValveFault,   // valve_fault injected
  kValveSilent,  // valve_silent injected
};

const char* to_string(NeutralReason r) noexcept;

// A live command for the node, parsed off the real-time thread.
struct NodeCommand {
  enum class Type : std::uint8_t { kAddFault, kClearFaults, kTip, kShake };
  Type type = Type::kAddFault;
  Fault fault;
  double force_N = 0;       // tip: force; shake: amplitude
  double frequency_hz = 0;  // shake: 0 = the first mode
  double duration_s = 0;
};

enum class CommandResult : std::uint8_t { kOk, kTooManyFaults };

inline constexpr double kNever = std::numeric_limits<double>::quiet_NaN();

struct ValveView {
  std::uint8_t state = can::ValveStatus::kValveStateNeutral;
  bool enable = false;              // what the plant's valve gets
  double command = 0;               // last accepted VALVE_COMMAND
  std::uint8_t command_enable = 0;  // last accepted VALVE_ENABLE
  std::uint8_t fault_code = 0;
  bool silent = false;
  NeutralReason neutral_reason = NeutralReason::kStartup;
  // NaN until it happens. Sim times in s, the caller's monotonic clock in ns.
  double last_valid_cmd_s = kNever;
  std::uint64_t last_valid_cmd_mono_ns = 0;
  double neutral_since_s = 0;  // start of the current neutral/fault episode; NaN while active
  std::uint64_t neutral_since_mono_ns = 0;
  double timeout_neutral_s = kNever;  // last time a command timeout took an active valve to neutral
  std::uint64_t timeout_neutral_mono_ns = 0;
  double active_since_s = kNever;  // start of the current active episode; NaN while neutral
  std::uint32_t timeout_neutral_count = 0;
  std::uint32_t activations = 0;
};

struct TxCounts {
  std::array<std::uint64_t, kTxMessageCount> sent{};            // handed to the bus
  std::array<std::uint64_t, kTxMessageCount> suppressed{};      // withheld by a fault
  std::array<std::uint64_t, kTxMessageCount> jitter_skipped{};  // nominal slots lost to jitter
  std::uint64_t encode_saturated = 0;  // healthy sensor values the codec had to clip
};

struct RxStats {
  std::uint64_t frames = 0;     // every frame fed to on_frame()
  std::uint64_t other_ids = 0;  // not VALVE_CMD: ignored
  std::uint64_t applied = 0;    // VALVE_CMD frames whose values the valve took
};

// The frames of one tick: at most one of each message plus one queued jittered frame each.
struct TxBatch {
  std::array<can::Frame, 2 * kTxMessageCount> frames{};
  std::array<TxMessage, 2 * kTxMessageCount> messages{};
  std::size_t count = 0;
};

struct ExcitationView {
  double tip_force_N = 0;   // total force on the end hose at the last tick
  double manual_tip_N = 0;  // `tip` command
  double shake_amplitude_N = 0, shake_frequency_hz = 0;  // `shake` command, 0 when none
};

class PlantNode {
 public:
  PlantNode(const PlantConfig& config, const NodeOptions& options);

  // Feed every received frame. rx_sim_ns: its arrival on the sim clock (not after the tick that
  // will use it); rx_mono_ns: the same on the caller's clock, only recorded.
  void on_frame(const can::Frame& frame, std::uint64_t rx_sim_ns,
                std::uint64_t rx_mono_ns) noexcept;

  CommandResult apply(const NodeCommand& cmd) noexcept;

  // One period at sim time now_ns(): the plant brought up to now_ns() (from the last tick or the
  // last command's arrival), the valve decision, sensors, the frames due (into out). now_mono_ns
  // only stamps the valve's transitions.
  void tick(std::uint64_t now_mono_ns, TxBatch& out) noexcept;

  std::uint64_t ticks() const noexcept { return k_; }
  std::uint64_t now_ns() const noexcept { return k_ * opt_.period_ns; }
  // Divided, not multiplied by 1e-9: k * 2 ms is then the double nearest to it, the same as a
  // literal in a spec (0.01 + 0.01 == 0.02 holds on both sides of a fault window).
  double now_s() const noexcept { return static_cast<double>(now_ns()) / 1e9; }
  double period_s() const noexcept { return static_cast<double>(opt_.period_ns) * 1e-9; }
  // The plant's integration sub-step within a period: when a command mid-period can act.
  std::uint64_t substep_ns() const noexcept { return opt_.period_ns / substeps_; }
  // How many of a period's sub-steps lie before a command that arrives offset_ns into it acts:
  // the first boundary at or after the arrival, at most the whole period.
  std::uint64_t substeps_before(std::uint64_t offset_ns) const noexcept {
    return std::min<std::uint64_t>(substeps_, (offset_ns + substep_ns() - 1) / substep_ns());
  }
  // Sim time of the last tick, the time truth() and valve() refer to (0 before the first).
  double last_tick_s() const noexcept {
    return k_ == 0 ? 0.0 : static_cast<double>((k_ - 1) * opt_.period_ns) / 1e9;
  }
  std::uint32_t valve_status_every() const noexcept { return every_[2]; }
  // What the pump controller and the inclinometers sent (or would have) at the last tick.
  const can::PumpState& pump_state() const noexcept { return pump_; }
  const can::BoomPose& boom_pose() const noexcept { return pose_; }

  // As of the last tick (before its plant step): what the sensors and the valve saw. Without the
  // oil's energy (NaN): plant().oil_energy_J() of its pressures and position gives it.
  const Truth& truth() const noexcept { return truth_; }
  const PlantInputs& inputs() const noexcept { return inputs_; }
  const ValveView& valve() const noexcept { return valve_; }
  const can::RxCounts& valve_cmd_counts() const noexcept { return cmd_rx_.counts(); }
  const RxStats& rx_stats() const noexcept { return rx_; }
  const TxCounts& tx_counts() const noexcept { return tx_; }
  const FaultInjector& faults() const noexcept { return faults_; }
  const ExcitationView& excitation() const noexcept { return exc_; }
  const Plant& plant() const noexcept { return plant_; }
  const Sensors& sensors() const noexcept { return sensors_; }

 private:
  void update_valve(double t_s, std::uint64_t now_mono_ns) noexcept;
  double tip_force_at(double t_s) noexcept;
  can::Frame build(TxMessage m) noexcept;
  // PUMP_STATE and BOOM_POSE of time t_s from the excitations, the line and the plant's pose.
  void update_pump_and_pose(double t_s, double concrete_pressure_Pa) noexcept;
  void emit(TxMessage m, double t_s, TxBatch& out) noexcept;
  // The plant on to the first sub-step boundary at or after t_ns (sim time, at most this period's
  // end) with the inputs it has; nothing when it is there already.
  void advance_to(std::uint64_t t_ns) noexcept;

  NodeOptions opt_;
  can::MessageDesc cmd_desc_;  // VALVE_CMD with the valve's own timeout
  Plant plant_;
  Sensors sensors_;
  can::RxMonitor cmd_rx_;
  FaultInjector faults_;
  std::uint64_t k_ = 0;
  std::uint64_t substeps_ = 1;       // the plant's sub-steps per period (Plant::step's own split)
  double substep_s_ = 0;             // their length, computed as Plant::step computes it
  std::uint64_t substeps_done_ = 0;  // of the period since the last tick
  std::array<std::uint32_t, kTxMessageCount> every_{};  // period of each message in ticks
  std::array<std::uint8_t, kTxMessageCount> counter_{};
  std::array<bool, kTxMessageCount> pending_{};  // jitter: a frame is queued
  std::array<std::uint64_t, kTxMessageCount> due_tick_{};
  Truth truth_;
  PlantInputs inputs_;
  ValveView valve_;
  can::ValveCmd last_cmd_{};
  bool have_cmd_ = false;
  RxStats rx_;
  TxCounts tx_;
  ExcitationView exc_;
  double tip_until_s_ = 0;
  double shake_start_s_ = 0, shake_until_s_ = 0;
  can::PumpState pump_{};
  can::BoomPose pose_{};
  std::vector<long> last_stroke_;  // per excitation: the stroke index last seen (-1: none yet)
  std::uint32_t strokes_ = 0;      // stroke switches since start
};

}  // namespace boomdamp::sim::serve
