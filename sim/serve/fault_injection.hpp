// Fault injection for `boomdamp-sim serve`: what a broken sensor, a broken valve or a broken bus
// would put on the wire, so that the daemon's receive supervision and watchdog can be tested
// against the real process.
//
// Two halves, both pure (no I/O, no clock: time is passed in):
// - parse_fault_spec() turns one text spec into a Fault. It allocates (error messages) and runs
//   off the real-time thread: on the command line before the loop starts, on the control-socket
//   thread for live commands.
// - FaultInjector holds the active faults in a fixed array and applies them to encoded frames on
//   the real-time thread: noexcept, no allocation after construction.
//
// Spec grammar:  KIND[:TARGET][=VALUE][@START_S][+DURATION_S]
//   START_S is simulation time (s since the sim started); without it the fault starts at 0 on the
//   command line and at once on the control socket. Without +DURATION_S it lasts until `clear`.
// Kinds (MSG = cyl_state | cyl_pressures | valve_status | pump_state | boom_pose; SIG = a signal,
// see kSignalTargets):
//   drop:MSG            the message is not sent (frames lost: its counter keeps counting)
//   freeze:SIG          the signal keeps the value it had when the fault began; counter and CRC
//                       stay live, so only a plausibility check can see it
//   nan:SIG             the sender puts NaN into the codec, which sends physical 0 (and says so)
//   raw:SIG=BITS        the signal's raw bits, bypassing scaling and saturation (0x.. or decimal;
//                       e.g. raw:pressure_a=0xFFFF is 65.535 MPa, beyond the DBC's 60 MPa)
//   value:SIG=X         physical X through the codec: saturates at the raw range (value:force=9e9)
//   range:SIG=X         physical X outside the DBC's [min, max] but representable, so the receiver
//                       sees exactly X (range:position=2.5); rejected if X would not show as such
//   noise:SIG=SIGMA     adds Gaussian noise of SIGMA (signal unit) to every frame
//   bad_counter:MSG     the rolling counter advances by 2 instead of 1: every frame out of sequence
//   bad_checksum:MSG    the CRC byte is inverted
//   wrong_length:MSG[=LEN]  the frame goes out with LEN bytes (default DLC - 1)
//   jitter:MSG=PERIODS  every frame is sent up to PERIODS of its own periods late (whole loop
//                       ticks); a nominal slot that finds the previous frame still queued is
//                       skipped
//   valve_fault[=CODE]  the valve reports VALVE_STATE = fault with VALVE_FAULT_CODE = CODE (default
//                       1) and drops its spool to neutral whatever it is commanded
//   valve_silent        the valve is dead: no VALVE_STATUS, spool to neutral
//   bus_silence         nothing at all is sent
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>
#include <random>
#include <span>
#include <string>
#include <string_view>

#include "boomdamp/can/codec.hpp"

namespace boomdamp::sim::serve {

// The messages the simulated machine sends (its sensors, its valve, and since issue 18 its pump
// controller and the arms' inclinometers).
enum class TxMessage : std::uint8_t {
  kCylState,
  kCylPressures,
  kValveStatus,
  kPumpState,
  kBoomPose
};
inline constexpr std::size_t kTxMessageCount = 5;

enum class FaultKind : std::uint8_t {
  kDrop,
  kFreeze,
  kNan,
  kRaw,
  kValue,
  kRange,
  kNoise,
  kBadCounter,
  kBadChecksum,
  kWrongLength,
  kJitter,
  kValveFault,
  kValveSilent,
  kBusSilence,
};

// A fault target that is one signal of one sent message.
struct SignalTarget {
  std::string_view name;  // as written in a spec
  TxMessage message;
  std::string_view dbc_name;  // the DBC signal it stands for
};

inline constexpr std::array<SignalTarget, 14> kSignalTargets{{
    {"position", TxMessage::kCylState, "PISTON_POSITION"},
    {"force", TxMessage::kCylState, "ROD_FORCE"},
    {"supply", TxMessage::kCylPressures, "SUPPLY_PRESSURE"},
    {"pressure_a", TxMessage::kCylPressures, "PRESSURE_A"},
    {"pressure_b", TxMessage::kCylPressures, "PRESSURE_B"},
    {"spool", TxMessage::kValveStatus, "SPOOL_POSITION"},
    {"valve_state", TxMessage::kValveStatus, "VALVE_STATE"},
    {"fault_code", TxMessage::kValveStatus, "VALVE_FAULT_CODE"},
    {"pumping", TxMessage::kPumpState, "PUMPING"},
    {"delivery_rate", TxMessage::kPumpState, "DELIVERY_RATE"},
    {"inclination_a", TxMessage::kBoomPose, "INCLINATION_A"},
    {"inclination_b", TxMessage::kBoomPose, "INCLINATION_B"},
    {"inclination_c", TxMessage::kBoomPose, "INCLINATION_C"},
    {"inclination_d", TxMessage::kBoomPose, "INCLINATION_D"},
}};

inline constexpr std::array<std::string_view, kTxMessageCount> kMessageTargetNames{
    "cyl_state", "cyl_pressures", "valve_status", "pump_state", "boom_pose"};

const can::MessageDesc& message_desc(TxMessage m) noexcept;
std::string_view kind_name(FaultKind k) noexcept;
// The kind a spec's first word names, if any.
std::optional<FaultKind> kind_from_name(std::string_view name) noexcept;

inline constexpr double kForever = std::numeric_limits<double>::infinity();

struct Fault {
  FaultKind kind = FaultKind::kDrop;
  TxMessage message = TxMessage::kCylState;  // for a signal fault: the signal's message
  std::uint8_t signal_index = 0;             // signal faults: index into the message's signals
  std::uint8_t target_index = 0;             // signal faults: index into kSignalTargets
  double value = 0;      // value/range: physical; noise: sigma; jitter: periods;
                         // wrong_length: bytes; valve_fault: code
  std::int64_t raw = 0;  // raw: the bits
  double start_s = 0;    // simulation time
  double duration_s = kForever;
  bool start_now = false;  // no @START on the control socket: starts when it is applied

  bool active_at(double t_s) const noexcept { return t_s >= start_s && t_s < start_s + duration_s; }
  bool ended_at(double t_s) const noexcept { return t_s >= start_s + duration_s; }
};

bool is_signal_fault(FaultKind k) noexcept;

struct ParsedFault {
  Fault fault;
  std::string error;  // empty on success; else one line saying what is wrong and what is allowed
  bool ok() const { return error.empty(); }
};

// Parses one spec (grammar at the top of this file). Not for the real-time thread.
ParsedFault parse_fault_spec(std::string_view spec);

// The spec that parse_fault_spec() turns back into `f` (start resolved, numbers with %.9g).
std::string to_spec(const Fault& f);

// The grammar and the kinds, for --help.
std::string_view fault_spec_help() noexcept;

// What the sender does with one frame after the faults.
enum class TxVerdict : std::uint8_t { kSend, kSuppress };

// Counts of what the faults did, for the status.
struct FaultStats {
  std::uint64_t suppressed = 0;  // frames not sent (drop, bus_silence)
  std::uint64_t not_finite = 0;  // codec reported a NaN it sent as 0 (nan faults)
  std::uint64_t saturated = 0;   // codec clipped a value to the raw range (value faults)
};

// The active faults and their per-fault state. Real-time side: everything below but add()'s
// caller's parsing is noexcept and allocation-free.
class FaultInjector {
 public:
  static constexpr std::size_t kMaxFaults = 32;

  explicit FaultInjector(std::uint64_t seed) noexcept;

  // Adds a parsed fault; a start_now fault starts at now_s. False when all slots are taken (no
  // fault is ever replaced silently).
  bool add(const Fault& f, double now_s) noexcept;
  void clear() noexcept;
  // Frees the slots of faults whose window has passed.
  void expire(double now_s) noexcept;

  bool bus_silent(double t_s) const noexcept;
  bool valve_silent(double t_s) const noexcept;
  // The VALVE_FAULT_CODE of an active valve_fault, 0 without one.
  std::uint8_t valve_fault_code(double t_s) const noexcept;
  // The largest active jitter of the message in its periods, 0 without one.
  double jitter_periods(TxMessage m, double t_s) const noexcept;
  // A uniform draw in [0, 1) from the injector's generator (jitter delays).
  double uniform() noexcept;

  // Applies every active fault of message `m` to its freshly encoded frame (live counter and CRC):
  // signal faults in the order they were added (the last one on a signal wins), then the CRC is
  // recomputed so that the signal faults look like a healthy sender's, then bad_counter,
  // bad_checksum and wrong_length; drop and bus_silence decide the verdict.
  TxVerdict apply(TxMessage m, can::Frame& frame, double t_s) noexcept;

  std::span<const Fault> faults() const noexcept { return {faults_.data(), count_}; }
  const FaultStats& stats() const noexcept { return stats_; }

 private:
  struct SlotState {
    bool captured = false;          // freeze: held_raw is valid
    std::int64_t held_raw = 0;      // freeze: the signal's raw value when the fault began
    std::uint8_t counter_skew = 0;  // bad_counter: added to the live counter, +1 per frame
  };

  std::array<Fault, kMaxFaults> faults_{};
  std::array<SlotState, kMaxFaults> state_{};
  std::size_t count_ = 0;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
  std::uniform_real_distribution<double> uniform_{0.0, 1.0};
  FaultStats stats_;
};

}  // namespace boomdamp::sim::serve
