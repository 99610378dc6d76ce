// Every fault condition the watchdog can report, declared once: stable numeric code, stable
// snake_case name, class (what the supervisor does about it) and one sentence telling the operator
// what to do. The code travels on CAN as DAEMON_FAULT_CODE (u8), and code and name go into SQLite
// and the HMI, so neither may ever be renumbered or renamed: add new faults with new codes.
//
// Codes are grouped in tens so that a code read off a bus trace says where to look:
//   1-5   CYL_STATE receive      11-15 CYL_PRESSURES receive   21-25 VALVE_STATUS receive
//   31-33 piston position        41-44 rod force               51-53 supply pressure p0
//   61-63 chamber pressure p_A   71-73 chamber pressure p_B    81-82 non-finite numbers
//   91-92 valve                  101-103 daemon                201+  not latched (see FaultClass):
//   201-202 operator link, stroke end     211-215 PUMP_STATE receive   221-225 BOOM_POSE receive
#pragma once

#include <array>
#include <bit>
#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <optional>

namespace boomdamp::safety {

enum class Fault : std::uint8_t {
  kNone = 0,

  // Per supervised message: silence longer than the DBC timeout, and error budgets (more than
  // WatchdogConfig::rx_errors_max / jitter_events_max events within their window).
  kCylStateTimeout = 1,
  kCylStateBadChecksum = 2,
  kCylStateBadCounter = 3,
  kCylStateWrongLength = 4,
  kCylStatePeriodJitter = 5,
  kCylPressuresTimeout = 11,
  kCylPressuresBadChecksum = 12,
  kCylPressuresBadCounter = 13,
  kCylPressuresWrongLength = 14,
  kCylPressuresPeriodJitter = 15,
  kValveStatusTimeout = 21,
  kValveStatusBadChecksum = 22,
  kValveStatusBadCounter = 23,
  kValveStatusWrongLength = 24,
  kValveStatusPeriodJitter = 25,

  // Per signal: outside its physical range, bit-identical for too long, implausible step.
  kPositionOutOfRange = 31,
  kPositionFrozen = 32,
  kPositionNoisy = 33,
  kForceOutOfRange = 41,
  kForceFrozen = 42,
  kForceNoisy = 43,
  kForceImplausible = 44,  // strain gauges vs p_A*A_A - p_B*A_B
  kSupplyPressureOutOfRange = 51,
  kSupplyPressureFrozen = 52,
  kSupplyPressureNoisy = 53,
  kPressureAOutOfRange = 61,
  kPressureAFrozen = 62,
  kPressureANoisy = 63,
  kPressureBOutOfRange = 71,
  kPressureBFrozen = 72,
  kPressureBNoisy = 73,

  kMeasurementNonFinite = 81,       // NaN/inf in a decoded value (or the controller saw one)
  kControllerOutputNonFinite = 82,  // NaN/inf in v_set or u

  kValveFault = 91,          // VALVE_STATUS: state fault (or undefined), or fault code != 0
  kValveNotResponding = 92,  // valve state disagrees with the enable we send

  kLoopOverrun = 101,      // overrun budget of the RT loop exceeded
  kConfigInvalid = 102,    // watchdog, supervisor or controller parameters invalid
  kLoopOscillation = 103,  // the valve loop oscillates faster than the boom's modes

  // Not latched: see FaultClass.
  kHmiHeartbeatLost = 201,  // while jogging: spring-base motion stops
  kStrokeEnd = 202,         // piston near a stroke end while the valve is driven
  // The pump controller's and the inclinometers' messages (issue 18): what they carry schedules
  // c and d, and damping does not need it (the fixed c, d), so each is a warning. Same five per
  // message as for the sensors; supervised once first heard (a machine without them is fine).
  kPumpStateTimeout = 211,
  kPumpStateBadChecksum = 212,
  kPumpStateBadCounter = 213,
  kPumpStateWrongLength = 214,
  kPumpStatePeriodJitter = 215,
  kBoomPoseTimeout = 221,
  kBoomPoseBadChecksum = 222,
  kBoomPoseBadCounter = 223,
  kBoomPoseWrongLength = 224,
  kBoomPosePeriodJitter = 225,
};

// What the supervisor does while a condition is active.
enum class FaultClass : std::uint8_t {
  // Valve to neutral in the same tick, state FAULT, latched until the cause is gone and the
  // operator acknowledges. Everything that means "we cannot trust what we measure or command".
  // A fault of a SensorGroup (below) latches the same way, but as DEGRADED: damping goes on with
  // the other force source, unless both are lost.
  kLatching,
  // Timing, not content: a message late or silent for a moment, frames arriving irregularly, the
  // loop missing deadlines. What did arrive can be trusted; there was just a gap. Valve to neutral
  // in the same tick as for a latching fault, but state HOLD, and damping resumes by itself once
  // everything has been healthy for a settle time (issue 19: a stalled sensor node or computer is
  // not a broken machine). It latches after all, as FAULT, when one hold lasts too long or holds
  // repeat too often (SupervisorConfig): then something is really broken.
  kTransient,
  // Spring-base motion (operator jog) stops and needs the jog control released before it may
  // resume; damping itself continues, because holding the boom through the spring is no less safe
  // than holding it with a closed valve, and nothing we measure is in doubt.
  kMotionStop,
  // Reported and logged, no action: the controller already handles the situation.
  kWarning,
};

// Which measurement a fault takes away, where damping can go on without it (issue 19, DEGRADED):
// the rod force has two sources, the strain gauges and the chamber pressures (p_A*A_A - p_B*A_B
// less seal friction), and the valve-flow inversion of eqs. 14-17 can run on p_A computed from
// the gauges with the last good p0 and p_B. The piston position has no second source, and a
// corrupt CYL_STATE frame takes position and force at once: those stay FAULT.
enum class SensorGroup : std::uint8_t {
  kNone,        // no second source: a latching fault of this kind is a FAULT
  kForceGauge,  // the strain gauges: damping goes on with the force from the pressures
  kPressures,   // CYL_PRESSURES (p0, p_A, p_B): damping goes on with the gauges alone
};

// "none", "strain_gauges", "pressures" (IPC's "sensor_lost").
constexpr const char* sensor_group_name(SensorGroup g) noexcept {
  switch (g) {
    case SensorGroup::kForceGauge:
      return "strain_gauges";
    case SensorGroup::kPressures:
      return "pressures";
    case SensorGroup::kNone:
      break;
  }
  return "none";
}

struct FaultInfo {
  Fault fault;
  FaultClass fault_class;
  const char* name;    // stable snake_case, for logs, SQLite and the HMI
  const char* action;  // one sentence for the operator: what to do
  SensorGroup group = SensorGroup::kNone;
};

// The table, in ascending code order.
inline constexpr auto kFaultTable = std::to_array<FaultInfo>({
    {Fault::kCylStateTimeout, FaultClass::kTransient, "cyl_state_timeout",
     "Position/force sensor silent: damping paused, resumes by itself; if it lasts or repeats, "
     "check the sensor cable and its power, then acknowledge."},
    {Fault::kCylStateBadChecksum, FaultClass::kLatching, "cyl_state_bad_checksum",
     "Position/force frames corrupted: check the sensor cable, connectors and bus termination, "
     "then acknowledge."},
    {Fault::kCylStateBadCounter, FaultClass::kLatching, "cyl_state_bad_counter",
     "Position/force frames lost or repeated: check the sensor node and the bus load, then "
     "acknowledge."},
    {Fault::kCylStateWrongLength, FaultClass::kLatching, "cyl_state_wrong_length",
     "Position/force frames have the wrong length: sensor firmware does not match, call service."},
    {Fault::kCylStatePeriodJitter, FaultClass::kTransient, "cyl_state_period_jitter",
     "Position/force frames arrive irregularly: damping paused, resumes by itself; if it "
     "repeats, check the sensor node and the bus load, then acknowledge."},
    {Fault::kCylPressuresTimeout, FaultClass::kTransient, "cyl_pressures_timeout",
     "Pressure sensors silent: damping paused, resumes by itself, and goes on without them if "
     "it lasts. Check the sensor cable and power, then acknowledge.",
     SensorGroup::kPressures},
    {Fault::kCylPressuresBadChecksum, FaultClass::kLatching, "cyl_pressures_bad_checksum",
     "Pressure frames corrupted: damping goes on without the pressures. Check the sensor "
     "cable, connectors and bus termination, then acknowledge.",
     SensorGroup::kPressures},
    {Fault::kCylPressuresBadCounter, FaultClass::kLatching, "cyl_pressures_bad_counter",
     "Pressure frames lost or repeated: damping goes on without the pressures. Check the "
     "sensor node and the bus load, then acknowledge.",
     SensorGroup::kPressures},
    {Fault::kCylPressuresWrongLength, FaultClass::kLatching, "cyl_pressures_wrong_length",
     "Pressure frames have the wrong length: damping goes on without the pressures; sensor "
     "firmware does not match, call service.",
     SensorGroup::kPressures},
    {Fault::kCylPressuresPeriodJitter, FaultClass::kTransient, "cyl_pressures_period_jitter",
     "Pressure frames arrive irregularly: damping paused, resumes by itself; if it repeats, "
     "check the sensor node and the bus load, then acknowledge.",
     SensorGroup::kPressures},
    {Fault::kValveStatusTimeout, FaultClass::kTransient, "valve_status_timeout",
     "Valve silent: damping paused, resumes by itself; if it lasts or repeats, check the valve "
     "cable and its power, then acknowledge."},
    {Fault::kValveStatusBadChecksum, FaultClass::kLatching, "valve_status_bad_checksum",
     "Valve frames corrupted: check the valve cable, connectors and bus termination, then "
     "acknowledge."},
    {Fault::kValveStatusBadCounter, FaultClass::kLatching, "valve_status_bad_counter",
     "Valve frames lost or repeated: check the valve electronics and the bus load, then "
     "acknowledge."},
    {Fault::kValveStatusWrongLength, FaultClass::kLatching, "valve_status_wrong_length",
     "Valve frames have the wrong length: valve firmware does not match, call service."},
    {Fault::kValveStatusPeriodJitter, FaultClass::kTransient, "valve_status_period_jitter",
     "Valve frames arrive irregularly: damping paused, resumes by itself; if it repeats, check "
     "the valve electronics and the bus load, then acknowledge."},
    {Fault::kPositionOutOfRange, FaultClass::kLatching, "position_out_of_range",
     "Piston position outside the stroke: check the encoder and its reference, then "
     "acknowledge."},
    {Fault::kPositionFrozen, FaultClass::kLatching, "position_frozen",
     "Encoder shows no motion although the valve drives the piston: check the encoder, the valve "
     "and the supply pressure, then acknowledge."},
    {Fault::kPositionNoisy, FaultClass::kLatching, "position_noisy",
     "Piston position jumped: check the encoder cable and its shielding, then acknowledge."},
    {Fault::kForceOutOfRange, FaultClass::kLatching, "force_out_of_range",
     "Rod force at the sensor's limit: damping goes on with the force from the pressures. Check "
     "the strain-gauge cable and bridge, then acknowledge.",
     SensorGroup::kForceGauge},
    {Fault::kForceFrozen, FaultClass::kLatching, "force_frozen",
     "Rod force reading stuck: damping goes on with the force from the pressures. Check the "
     "strain-gauge amplifier, then acknowledge.",
     SensorGroup::kForceGauge},
    {Fault::kForceNoisy, FaultClass::kLatching, "force_noisy",
     "Rod force reading jumps: damping goes on with the force from the pressures. Check the "
     "strain-gauge cable and its shielding, then acknowledge.",
     SensorGroup::kForceGauge},
    {Fault::kForceImplausible, FaultClass::kLatching, "force_implausible",
     "Rod force and cylinder pressures disagree: damping goes on with the force from the "
     "pressures. Check the strain gauges and pressure sensors, then acknowledge.",
     SensorGroup::kForceGauge},
    {Fault::kSupplyPressureOutOfRange, FaultClass::kLatching, "supply_pressure_out_of_range",
     "Supply pressure reading out of range: damping goes on without the pressures. Check the "
     "p0 sensor, then acknowledge.",
     SensorGroup::kPressures},
    {Fault::kSupplyPressureFrozen, FaultClass::kLatching, "supply_pressure_frozen",
     "Supply pressure reading stuck: damping goes on without the pressures. Check the p0 "
     "sensor, then acknowledge.",
     SensorGroup::kPressures},
    {Fault::kSupplyPressureNoisy, FaultClass::kLatching, "supply_pressure_noisy",
     "Supply pressure reading jumps: damping goes on without the pressures. Check the p0 "
     "sensor cable, then acknowledge.",
     SensorGroup::kPressures},
    {Fault::kPressureAOutOfRange, FaultClass::kLatching, "pressure_a_out_of_range",
     "Piston-side pressure reading out of range: damping goes on without the pressures. Check "
     "the pA sensor, then acknowledge.",
     SensorGroup::kPressures},
    {Fault::kPressureAFrozen, FaultClass::kLatching, "pressure_a_frozen",
     "Piston-side pressure reading stuck: damping goes on without the pressures. Check the pA "
     "sensor, then acknowledge.",
     SensorGroup::kPressures},
    {Fault::kPressureANoisy, FaultClass::kLatching, "pressure_a_noisy",
     "Piston-side pressure reading jumps: damping goes on without the pressures. Check the pA "
     "sensor cable, then acknowledge.",
     SensorGroup::kPressures},
    {Fault::kPressureBOutOfRange, FaultClass::kLatching, "pressure_b_out_of_range",
     "Rod-side pressure reading out of range: damping goes on without the pressures. Check the "
     "pB sensor, then acknowledge.",
     SensorGroup::kPressures},
    {Fault::kPressureBFrozen, FaultClass::kLatching, "pressure_b_frozen",
     "Rod-side pressure reading stuck: damping goes on without the pressures. Check the pB "
     "sensor, then acknowledge.",
     SensorGroup::kPressures},
    {Fault::kPressureBNoisy, FaultClass::kLatching, "pressure_b_noisy",
     "Rod-side pressure reading jumps: damping goes on without the pressures. Check the pB "
     "sensor cable, then acknowledge.",
     SensorGroup::kPressures},
    {Fault::kMeasurementNonFinite, FaultClass::kLatching, "measurement_non_finite",
     "A sensor value is not a number: check the sensor node firmware, then acknowledge."},
    {Fault::kControllerOutputNonFinite, FaultClass::kLatching, "controller_output_non_finite",
     "The controller computed an invalid command: acknowledge, and report the parameter set to "
     "service if it repeats."},
    {Fault::kValveFault, FaultClass::kLatching, "valve_fault",
     "Valve reports a fault: read the valve's fault code, check its supply and cable, then "
     "acknowledge."},
    {Fault::kValveNotResponding, FaultClass::kLatching, "valve_not_responding",
     "Valve does not follow the enable command: check the valve's power and cable, then "
     "acknowledge."},
    {Fault::kLoopOverrun, FaultClass::kTransient, "loop_overrun",
     "Control computer missed its deadlines: damping paused, resumes by itself; acknowledge and "
     "call service if it repeats."},
    {Fault::kConfigInvalid, FaultClass::kLatching, "config_invalid",
     "Parameters invalid: load a valid configuration, then acknowledge."},
    {Fault::kLoopOscillation, FaultClass::kLatching, "loop_oscillation",
     "Damping loop oscillating, valve held: acknowledge with a higher d (or lower c); call "
     "service if it repeats."},
    {Fault::kHmiHeartbeatLost, FaultClass::kMotionStop, "hmi_heartbeat_lost",
     "Operator panel link lost, spring-base motion stopped: release the jog control once the "
     "panel is back."},
    {Fault::kStrokeEnd, FaultClass::kWarning, "stroke_end",
     "Piston near a stroke end, damping range limited: move the boom away from the cylinder's "
     "end."},
    {Fault::kPumpStateTimeout, FaultClass::kWarning, "pump_state_timeout",
     "Pump controller silent: damping goes on with the fixed c and d. Check its bus cable."},
    {Fault::kPumpStateBadChecksum, FaultClass::kWarning, "pump_state_bad_checksum",
     "Pump controller frames corrupted: damping goes on with the fixed c and d. Check the bus."},
    {Fault::kPumpStateBadCounter, FaultClass::kWarning, "pump_state_bad_counter",
     "Pump controller frames lost or repeated: damping goes on with the fixed c and d."},
    {Fault::kPumpStateWrongLength, FaultClass::kWarning, "pump_state_wrong_length",
     "Pump controller frames have the wrong length: its firmware does not match, call service."},
    {Fault::kPumpStatePeriodJitter, FaultClass::kWarning, "pump_state_period_jitter",
     "Pump controller frames arrive irregularly: damping goes on with the fixed c and d."},
    {Fault::kBoomPoseTimeout, FaultClass::kWarning, "boom_pose_timeout",
     "Inclination sensors silent: damping goes on with the fixed c and d. Check their cable."},
    {Fault::kBoomPoseBadChecksum, FaultClass::kWarning, "boom_pose_bad_checksum",
     "Inclination frames corrupted: damping goes on with the fixed c and d. Check the bus."},
    {Fault::kBoomPoseBadCounter, FaultClass::kWarning, "boom_pose_bad_counter",
     "Inclination frames lost or repeated: damping goes on with the fixed c and d."},
    {Fault::kBoomPoseWrongLength, FaultClass::kWarning, "boom_pose_wrong_length",
     "Inclination frames have the wrong length: sensor firmware does not match, call service."},
    {Fault::kBoomPosePeriodJitter, FaultClass::kWarning, "boom_pose_period_jitter",
     "Inclination frames arrive irregularly: damping goes on with the fixed c and d."},
});

constexpr std::uint8_t fault_code(Fault f) noexcept { return static_cast<std::uint8_t>(f); }

namespace detail {
inline constexpr std::uint8_t kNoEntry = 0xFF;
// code -> index into kFaultTable, kNoEntry for codes that name no fault.
inline constexpr std::array<std::uint8_t, 256> kFaultIndex = [] {
  std::array<std::uint8_t, 256> index{};
  index.fill(kNoEntry);
  for (std::size_t i = 0; i < kFaultTable.size(); ++i) {
    index[fault_code(kFaultTable[i].fault)] = static_cast<std::uint8_t>(i);
  }
  return index;
}();
}  // namespace detail

// nullptr for kNone and for a value that is not in the table.
constexpr const FaultInfo* fault_info(Fault f) noexcept {
  const std::uint8_t i = detail::kFaultIndex[fault_code(f)];
  return i == detail::kNoEntry ? nullptr : &kFaultTable[i];
}

// The fault with this code, if there is one (for codes read back from CAN or SQLite).
constexpr std::optional<Fault> fault_from_code(std::uint8_t code) noexcept {
  const std::uint8_t i = detail::kFaultIndex[code];
  if (i == detail::kNoEntry) return std::nullopt;
  return kFaultTable[i].fault;
}

// "none" for kNone, "unknown" for a value outside the table: never nullptr, so a log line can
// always be printed.
const char* fault_name(Fault f) noexcept;
// "" for kNone and unknown values.
const char* fault_action(Fault f) noexcept;
// kLatching for values outside the table: an unknown condition is treated as the worst kind.
constexpr FaultClass fault_class(Fault f) noexcept {
  const FaultInfo* info = fault_info(f);
  return info == nullptr ? FaultClass::kLatching : info->fault_class;
}

// A set of faults, one bit per code. Only faults of the table can be members (set() ignores
// anything else), so iterating a set always yields printable faults. Trivially copyable, no
// allocation: it is passed around by value on the RT thread.
class FaultSet {
 public:
  constexpr FaultSet() = default;
  constexpr FaultSet(std::initializer_list<Fault> faults) noexcept {
    for (const Fault f : faults) set(f);
  }

  constexpr void set(Fault f, bool on = true) noexcept {
    // By the index, not fault_info() == nullptr: comparing a table entry's address is no
    // constant expression under -fsanitize=address, and kScheduleInputFaults is constexpr.
    if (detail::kFaultIndex[fault_code(f)] == detail::kNoEntry) return;
    const std::uint8_t c = fault_code(f);
    const std::uint64_t bit = std::uint64_t{1} << (c % 64);
    if (on) {
      words_[c / 64] |= bit;
    } else {
      words_[c / 64] &= ~bit;
    }
  }
  constexpr void reset(Fault f) noexcept { set(f, false); }
  constexpr void clear() noexcept { words_ = {}; }

  constexpr bool test(Fault f) const noexcept {
    const std::uint8_t c = fault_code(f);
    return ((words_[c / 64] >> (c % 64)) & 1U) != 0;
  }
  constexpr bool any() const noexcept {
    return (words_[0] | words_[1] | words_[2] | words_[3]) != 0;
  }
  constexpr bool none() const noexcept { return !any(); }
  constexpr int count() const noexcept {
    int n = 0;
    for (const std::uint64_t w : words_) n += std::popcount(w);
    return n;
  }
  // The member with the lowest code, kNone if empty. Receive faults have the lowest codes, and
  // when several faults start in one cycle the silent or corrupt message is usually the cause of
  // the rest, so "lowest code" is the most useful "first fault" for the operator.
  constexpr Fault first() const noexcept {
    for (std::size_t i = 0; i < words_.size(); ++i) {
      if (words_[i] != 0) {
        return static_cast<Fault>(i * 64 + static_cast<std::size_t>(std::countr_zero(words_[i])));
      }
    }
    return Fault::kNone;
  }
  constexpr FaultSet of_class(FaultClass c) const noexcept {
    FaultSet out;
    for (const FaultInfo& info : kFaultTable) {
      if (info.fault_class == c && test(info.fault)) out.set(info.fault);
    }
    return out;
  }

  constexpr FaultSet& operator|=(const FaultSet& o) noexcept {
    for (std::size_t i = 0; i < words_.size(); ++i) words_[i] |= o.words_[i];
    return *this;
  }
  constexpr FaultSet& operator&=(const FaultSet& o) noexcept {
    for (std::size_t i = 0; i < words_.size(); ++i) words_[i] &= o.words_[i];
    return *this;
  }
  // Members of this set that are not in `o`.
  constexpr FaultSet without(const FaultSet& o) const noexcept {
    FaultSet out = *this;
    for (std::size_t i = 0; i < words_.size(); ++i) out.words_[i] &= ~o.words_[i];
    return out;
  }
  friend constexpr FaultSet operator|(FaultSet a, const FaultSet& b) noexcept { return a |= b; }
  friend constexpr FaultSet operator&(FaultSet a, const FaultSet& b) noexcept { return a &= b; }
  friend constexpr bool operator==(const FaultSet&, const FaultSet&) = default;

  // Bit c of word c/64 is code c: for telemetry and the IPC snapshot.
  constexpr const std::array<std::uint64_t, 4>& words() const noexcept { return words_; }

 private:
  std::array<std::uint64_t, 4> words_{};
};

// The conditions of the schedule's inputs (PUMP_STATE, BOOM_POSE): they take away nothing the
// valve loop or a commissioning test uses, so neither stops for them.
inline constexpr FaultSet kScheduleInputFaults{
    Fault::kPumpStateTimeout,     Fault::kPumpStateBadChecksum,  Fault::kPumpStateBadCounter,
    Fault::kPumpStateWrongLength, Fault::kPumpStatePeriodJitter, Fault::kBoomPoseTimeout,
    Fault::kBoomPoseBadChecksum,  Fault::kBoomPoseBadCounter,    Fault::kBoomPoseWrongLength,
    Fault::kBoomPosePeriodJitter};

}  // namespace boomdamp::safety
