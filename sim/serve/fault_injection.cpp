#include "serve/fault_injection.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>

namespace boomdamp::sim::serve {
namespace {

struct KindInfo {
  std::string_view name;
  FaultKind kind;
};

constexpr std::array<KindInfo, 14> kKinds{{
    {"drop", FaultKind::kDrop},
    {"freeze", FaultKind::kFreeze},
    {"nan", FaultKind::kNan},
    {"raw", FaultKind::kRaw},
    {"value", FaultKind::kValue},
    {"range", FaultKind::kRange},
    {"noise", FaultKind::kNoise},
    {"bad_counter", FaultKind::kBadCounter},
    {"bad_checksum", FaultKind::kBadChecksum},
    {"wrong_length", FaultKind::kWrongLength},
    {"jitter", FaultKind::kJitter},
    {"valve_fault", FaultKind::kValveFault},
    {"valve_silent", FaultKind::kValveSilent},
    {"bus_silence", FaultKind::kBusSilence},
}};

constexpr std::string_view kKindList =
    "drop, freeze, nan, raw, value, range, noise, bad_counter, bad_checksum, wrong_length, "
    "jitter, valve_fault, valve_silent, bus_silence";
constexpr std::string_view kMessageList = "cyl_state, cyl_pressures, valve_status";
constexpr std::string_view kSignalList =
    "position, force, supply, pressure_a, pressure_b, spool, valve_state, fault_code";

// A jitter beyond this many periods is a dead sender, which drop says more clearly.
constexpr double kMaxJitterPeriods = 100;

enum class TargetNeed : std::uint8_t { kNone, kMessage, kSignal };
enum class ValueNeed : std::uint8_t { kNone, kOptional, kRequired };

TargetNeed target_need(FaultKind k) {
  switch (k) {
    case FaultKind::kDrop:
    case FaultKind::kBadCounter:
    case FaultKind::kBadChecksum:
    case FaultKind::kWrongLength:
    case FaultKind::kJitter:
      return TargetNeed::kMessage;
    case FaultKind::kFreeze:
    case FaultKind::kNan:
    case FaultKind::kRaw:
    case FaultKind::kValue:
    case FaultKind::kRange:
    case FaultKind::kNoise:
      return TargetNeed::kSignal;
    case FaultKind::kValveFault:
    case FaultKind::kValveSilent:
    case FaultKind::kBusSilence:
      break;
  }
  return TargetNeed::kNone;
}

ValueNeed value_need(FaultKind k) {
  switch (k) {
    case FaultKind::kRaw:
    case FaultKind::kValue:
    case FaultKind::kRange:
    case FaultKind::kNoise:
    case FaultKind::kJitter:
      return ValueNeed::kRequired;
    case FaultKind::kWrongLength:
    case FaultKind::kValveFault:
      return ValueNeed::kOptional;
    default:
      return ValueNeed::kNone;
  }
}

std::string_view value_hint(FaultKind k) {
  switch (k) {
    case FaultKind::kRaw:
      return "=BITS (e.g. raw:pressure_a=0xFFFF)";
    case FaultKind::kValue:
      return "=X (physical, e.g. value:force=9e9)";
    case FaultKind::kRange:
      return "=X (physical, outside the DBC range, e.g. range:position=2.5)";
    case FaultKind::kNoise:
      return "=SIGMA (e.g. noise:force=50000)";
    case FaultKind::kJitter:
      return "=PERIODS (e.g. jitter:cyl_state=1.5)";
    case FaultKind::kWrongLength:
      return "=LEN (0..8, not the DLC)";
    case FaultKind::kValveFault:
      return "=CODE (1..255)";
    default:
      return "";
  }
}

bool is_name_char(char c) { return (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_'; }

std::string_view take_name(std::string_view s, std::size_t& pos) {
  const std::size_t begin = pos;
  while (pos < s.size() && is_name_char(s[pos])) ++pos;
  return s.substr(begin, pos - begin);
}

// A decimal floating-point number starting at pos (from_chars: the longest match, so "1e+2+3"
// reads 1e+2 and leaves "+3" for the duration). A leading '+' is taken as a sign here.
std::optional<double> take_double(std::string_view s, std::size_t& pos) {
  std::size_t p = pos;
  if (p < s.size() && s[p] == '+') ++p;
  double v = 0;
  const auto [end, ec] = std::from_chars(s.data() + p, s.data() + s.size(), v);
  if (ec != std::errc() || end == s.data() + p) return std::nullopt;
  pos = static_cast<std::size_t>(end - s.data());
  return v;
}

// An integer, decimal or 0x-hex, with an optional '-'.
std::optional<std::int64_t> take_integer(std::string_view s, std::size_t& pos) {
  std::size_t p = pos;
  bool negative = false;
  if (p < s.size() && s[p] == '-') {
    negative = true;
    ++p;
  }
  int base = 10;
  if (p + 1 < s.size() && s[p] == '0' && (s[p + 1] == 'x' || s[p + 1] == 'X')) {
    base = 16;
    p += 2;
  }
  std::uint64_t v = 0;
  const auto [end, ec] = std::from_chars(s.data() + p, s.data() + s.size(), v, base);
  if (ec != std::errc() || end == s.data() + p) return std::nullopt;
  if (v > (std::uint64_t{1} << 40)) return std::nullopt;  // far beyond any 32-bit signal
  pos = static_cast<std::size_t>(end - s.data());
  const auto iv = static_cast<std::int64_t>(v);
  return negative ? -iv : iv;
}

std::string fmt(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.9g", v);
  return buf;
}

std::string quoted(std::string_view s) { return "'" + std::string(s) + "'"; }

const can::SignalDesc& signal_of(const Fault& f) {
  return message_desc(f.message).signals[f.signal_index];
}

// Resolves a signal target: its message and its index in that message's table.
bool resolve_signal(std::string_view name, Fault& f) {
  for (std::size_t i = 0; i < kSignalTargets.size(); ++i) {
    const SignalTarget& t = kSignalTargets[i];
    if (t.name != name) continue;
    const can::MessageDesc& desc = message_desc(t.message);
    for (std::size_t s = 0; s < desc.signals.size(); ++s) {
      if (desc.signals[s].name == t.dbc_name) {
        f.message = t.message;
        f.signal_index = static_cast<std::uint8_t>(s);
        f.target_index = static_cast<std::uint8_t>(i);
        return true;
      }
    }
  }
  return false;
}

std::optional<TxMessage> resolve_message(std::string_view name) {
  for (std::size_t i = 0; i < kMessageTargetNames.size(); ++i) {
    if (kMessageTargetNames[i] == name) return static_cast<TxMessage>(i);
  }
  return std::nullopt;
}

// Checks the value against what the kind and the signal allow; empty if fine.
std::string check_value(const Fault& f, std::string_view kind, bool have_value) {
  const std::string k(kind);
  switch (f.kind) {
    case FaultKind::kRaw: {
      const can::SignalDesc& s = signal_of(f);
      // The bit pattern (0 .. 2^n - 1) or, for a signed signal, the signed raw value.
      const std::int64_t lo = can::raw_min(s);
      const std::int64_t hi = static_cast<std::int64_t>(can::bit_mask(s.bit_length));
      if (f.raw < lo || f.raw > hi) {
        return k + ": " + std::to_string(f.raw) + " does not fit the " +
               std::to_string(s.bit_length) + "-bit " + std::string(s.name) + " (" +
               std::to_string(lo) + " .. " + std::to_string(hi) + ")";
      }
      return {};
    }
    case FaultKind::kValue:
      if (!std::isfinite(f.value)) return k + ": the value must be finite (nan:SIGNAL sends NaN)";
      return {};
    case FaultKind::kRange: {
      const can::SignalDesc& s = signal_of(f);
      if (!std::isfinite(f.value)) return k + ": the value must be finite (nan:SIGNAL sends NaN)";
      if (f.value >= s.min && f.value <= s.max) {
        return k + ": " + fmt(f.value) + " is inside the DBC range [" + fmt(s.min) + ", " +
               fmt(s.max) + "] of " + std::string(s.name) + " (value:SIGNAL=X sends any value)";
      }
      if (can::physical_to_raw(s, f.value).status != can::PackStatus::kOk) {
        return k + ": " + fmt(f.value) + " is beyond the raw range [" +
               fmt(can::raw_to_physical(s, can::raw_min(s))) + ", " +
               fmt(can::raw_to_physical(s, can::raw_max(s))) + "] of " + std::string(s.name) +
               " and would saturate (value:SIGNAL=X sends it saturated)";
      }
      return {};
    }
    case FaultKind::kNoise:
      if (!(f.value > 0) || !std::isfinite(f.value)) return k + ": SIGMA must be > 0";
      return {};
    case FaultKind::kJitter:
      if (!(f.value > 0) || f.value > kMaxJitterPeriods) {
        return k + ": PERIODS must be in (0, " + fmt(kMaxJitterPeriods) + "]";
      }
      return {};
    case FaultKind::kWrongLength: {
      const double dlc = message_desc(f.message).dlc;
      if (!have_value) return {};
      if (f.value != std::floor(f.value) || f.value < 0 || f.value > 8 || f.value == dlc) {
        return k + ": LEN must be a whole number of bytes in 0..8 other than the DLC " + fmt(dlc);
      }
      return {};
    }
    case FaultKind::kValveFault:
      if (have_value && (f.value != std::floor(f.value) || f.value < 1 || f.value > 255)) {
        return k + ": CODE must be a whole number in 1..255 (0 means no fault)";
      }
      return {};
    default:
      return {};
  }
}

}  // namespace

const can::MessageDesc& message_desc(TxMessage m) noexcept {
  switch (m) {
    case TxMessage::kCylState:
      return can::kCylStateDesc;
    case TxMessage::kCylPressures:
      return can::kCylPressuresDesc;
    case TxMessage::kPumpState:
      return can::kPumpStateDesc;
    case TxMessage::kBoomPose:
      return can::kBoomPoseDesc;
    case TxMessage::kValveStatus:
      break;
  }
  return can::kValveStatusDesc;
}

std::string_view kind_name(FaultKind k) noexcept {
  for (const KindInfo& info : kKinds) {
    if (info.kind == k) return info.name;
  }
  return "?";
}

std::optional<FaultKind> kind_from_name(std::string_view name) noexcept {
  for (const KindInfo& info : kKinds) {
    if (info.name == name) return info.kind;
  }
  return std::nullopt;
}

bool is_signal_fault(FaultKind k) noexcept { return target_need(k) == TargetNeed::kSignal; }

ParsedFault parse_fault_spec(std::string_view spec) {
  ParsedFault out;
  Fault& f = out.fault;
  const std::string where = "fault " + quoted(spec) + ": ";
  auto fail = [&](const std::string& why) {
    out.error = where + why;
    return out;
  };

  std::size_t pos = 0;
  const std::string_view kind = take_name(spec, pos);
  if (kind.empty()) {
    return fail("expected KIND[:TARGET][=VALUE][@START_S][+DURATION_S] (kinds: " +
                std::string(kKindList) + ")");
  }
  const std::optional<FaultKind> known = kind_from_name(kind);
  if (known) f.kind = *known;
  if (!known) {
    if (kind == "clear") return fail("clear is a control-socket command, not a fault");
    return fail("unknown kind " + quoted(kind) + " (kinds: " + std::string(kKindList) + ")");
  }
  const std::string k(kind);

  // Target.
  const TargetNeed need = target_need(f.kind);
  if (pos < spec.size() && spec[pos] == ':') {
    ++pos;
    const std::string_view target = take_name(spec, pos);
    if (need == TargetNeed::kNone) return fail(k + " takes no target");
    if (target.empty()) return fail(k + ": empty target after ':'");
    if (need == TargetNeed::kMessage) {
      const std::optional<TxMessage> m = resolve_message(target);
      if (!m) {
        Fault probe;
        const std::string hint =
            resolve_signal(target, probe)
                ? " (" + quoted(target) + " is a signal; " + k + " acts on a whole message)"
                : "";
        return fail(k + " needs a message: " + quoted(target) + " is not one of " +
                    std::string(kMessageList) + hint);
      }
      f.message = *m;
    } else if (!resolve_signal(target, f)) {
      const std::string hint = resolve_message(target) ? " (" + quoted(target) + " is a message; " +
                                                             k + " acts on one signal)"
                                                       : "";
      return fail(k + " needs a signal: " + quoted(target) + " is not one of " +
                  std::string(kSignalList) + hint);
    }
  } else if (need == TargetNeed::kMessage) {
    return fail(k + " needs a message: " + k + ":MSG with MSG one of " + std::string(kMessageList));
  } else if (need == TargetNeed::kSignal) {
    return fail(k + " needs a signal: " + k + ":SIG with SIG one of " + std::string(kSignalList));
  }

  // Value.
  const ValueNeed vneed = value_need(f.kind);
  bool have_value = false;
  if (pos < spec.size() && spec[pos] == '=') {
    ++pos;
    if (vneed == ValueNeed::kNone) return fail(k + " takes no value");
    if (f.kind == FaultKind::kRaw) {
      const std::optional<std::int64_t> raw = take_integer(spec, pos);
      if (!raw) return fail(k + ": BITS must be an integer, decimal or 0x-hex");
      f.raw = *raw;
    } else {
      const std::optional<double> v = take_double(spec, pos);
      if (!v) return fail(k + ": expected a number after '='");
      f.value = *v;
    }
    have_value = true;
  } else if (vneed == ValueNeed::kRequired) {
    return fail(k + " needs " + std::string(value_hint(f.kind)));
  }
  if (f.kind == FaultKind::kWrongLength && !have_value) f.value = message_desc(f.message).dlc - 1;
  if (f.kind == FaultKind::kValveFault && !have_value) f.value = 1;
  if (std::string e = check_value(f, kind, have_value); !e.empty()) return fail(e);

  // Timing.
  f.start_now = true;
  if (pos < spec.size() && spec[pos] == '@') {
    ++pos;
    const std::optional<double> start = take_double(spec, pos);
    if (!start || !std::isfinite(*start) || *start < 0) {
      return fail("@START_S must be a time >= 0 in seconds of simulation time");
    }
    f.start_s = *start;
    f.start_now = false;
  }
  if (pos < spec.size() && spec[pos] == '+') {
    ++pos;
    const std::optional<double> d = take_double(spec, pos);
    if (!d || !std::isfinite(*d) || *d <= 0) return fail("+DURATION_S must be a time > 0 in s");
    f.duration_s = *d;
  }
  if (pos != spec.size()) {
    return fail("unexpected " + quoted(spec.substr(pos)) +
                " (syntax: KIND[:TARGET][=VALUE][@START_S][+DURATION_S])");
  }
  return out;
}

std::string to_spec(const Fault& f) {
  std::string s(kind_name(f.kind));
  switch (target_need(f.kind)) {
    case TargetNeed::kMessage:
      s += ":" + std::string(kMessageTargetNames[static_cast<std::size_t>(f.message)]);
      break;
    case TargetNeed::kSignal:
      s += ":" + std::string(kSignalTargets[f.target_index].name);
      break;
    case TargetNeed::kNone:
      break;
  }
  if (f.kind == FaultKind::kRaw) {
    char buf[32];
    std::snprintf(buf, sizeof(buf), "0x%llX",
                  static_cast<unsigned long long>(f.raw) &
                      static_cast<unsigned long long>(can::bit_mask(signal_of(f).bit_length)));
    s += "=" + std::string(buf);
  } else if (value_need(f.kind) != ValueNeed::kNone) {
    s += "=" + fmt(f.value);
  }
  if (!f.start_now) s += "@" + fmt(f.start_s);
  if (std::isfinite(f.duration_s)) s += "+" + fmt(f.duration_s);
  return s;
}

std::string_view fault_spec_help() noexcept {
  return R"(Fault SPEC: KIND[:TARGET][=VALUE][@START_S][+DURATION_S]
  START_S: simulation time in s (default: 0 on the command line, at once on the control socket);
  DURATION_S: how long (default: until 'clear').
  MSG = cyl_state | cyl_pressures | valve_status | pump_state | boom_pose
  SIG = position | force (CYL_STATE), supply | pressure_a | pressure_b (CYL_PRESSURES),
        spool | valve_state | fault_code (VALVE_STATUS), pumping | delivery_rate (PUMP_STATE),
        inclination_a | inclination_b | inclination_c | inclination_d (BOOM_POSE)
  drop:MSG               stop sending MSG (its counter keeps counting, as for lost frames)
  freeze:SIG             keep sending the value SIG had when the fault began (live counter, CRC)
  nan:SIG                encode NaN: the codec sends physical 0 and reports it
  raw:SIG=BITS           put raw bits into SIG, unscaled and unsaturated (raw:pressure_a=0xFFFF)
  value:SIG=X            physical X through the codec, saturating (value:force=9e9)
  range:SIG=X            physical X outside the DBC range but representable (range:position=2.5)
  noise:SIG=SIGMA        add Gaussian noise, SIGMA in the signal's unit (noise:force=50000@2+1)
  bad_counter:MSG        rolling counter advances by 2: every frame out of sequence
  bad_checksum:MSG       CRC byte inverted
  wrong_length:MSG[=LEN] frame sent with LEN bytes (default DLC - 1)
  jitter:MSG=PERIODS     each frame up to PERIODS of its periods late (jitter:cyl_state=1.5)
  valve_fault[=CODE]     VALVE_STATE = fault, VALVE_FAULT_CODE = CODE (default 1), spool neutral
  valve_silent           valve dead: no VALVE_STATUS, spool neutral
  bus_silence            nothing sent at all (bus_silence@5+1)
)";
}

// ---- FaultInjector ----------------------------------------------------------------------------

FaultInjector::FaultInjector(std::uint64_t seed) noexcept : rng_(seed) {}

bool FaultInjector::add(const Fault& f, double now_s) noexcept {
  if (count_ == kMaxFaults) return false;
  faults_[count_] = f;
  if (f.start_now) {
    // Resolved once: from here on the fault has an absolute window, and to_spec() shows it.
    faults_[count_].start_s = now_s;
    faults_[count_].start_now = false;
  }
  state_[count_] = SlotState{};
  ++count_;
  return true;
}

void FaultInjector::clear() noexcept { count_ = 0; }

void FaultInjector::expire(double now_s) noexcept {
  std::size_t kept = 0;
  for (std::size_t i = 0; i < count_; ++i) {
    if (faults_[i].ended_at(now_s)) continue;
    // Order is kept: "the last one on a signal wins" must survive an earlier one expiring.
    faults_[kept] = faults_[i];
    state_[kept] = state_[i];
    ++kept;
  }
  count_ = kept;
}

bool FaultInjector::bus_silent(double t_s) const noexcept {
  for (std::size_t i = 0; i < count_; ++i) {
    if (faults_[i].kind == FaultKind::kBusSilence && faults_[i].active_at(t_s)) return true;
  }
  return false;
}

bool FaultInjector::valve_silent(double t_s) const noexcept {
  for (std::size_t i = 0; i < count_; ++i) {
    if (faults_[i].kind == FaultKind::kValveSilent && faults_[i].active_at(t_s)) return true;
  }
  return false;
}

std::uint8_t FaultInjector::valve_fault_code(double t_s) const noexcept {
  std::uint8_t code = 0;
  for (std::size_t i = 0; i < count_; ++i) {
    if (faults_[i].kind == FaultKind::kValveFault && faults_[i].active_at(t_s)) {
      code = static_cast<std::uint8_t>(faults_[i].value);
    }
  }
  return code;
}

double FaultInjector::jitter_periods(TxMessage m, double t_s) const noexcept {
  double j = 0;
  for (std::size_t i = 0; i < count_; ++i) {
    const Fault& f = faults_[i];
    if (f.kind == FaultKind::kJitter && f.message == m && f.active_at(t_s))
      j = std::max(j, f.value);
  }
  return j;
}

double FaultInjector::uniform() noexcept { return uniform_(rng_); }

TxVerdict FaultInjector::apply(TxMessage m, can::Frame& frame, double t_s) noexcept {
  const can::MessageDesc& desc = message_desc(m);
  bool signals_changed = false, drop = false, bad_crc = false;
  int skew_slot = -1;
  int length = -1;
  for (std::size_t i = 0; i < count_; ++i) {
    const Fault& f = faults_[i];
    SlotState& st = state_[i];
    if (!f.active_at(t_s)) continue;
    if (f.kind == FaultKind::kBusSilence) drop = true;
    if (f.message != m) continue;
    const can::SignalDesc* sig = is_signal_fault(f.kind) ? &desc.signals[f.signal_index] : nullptr;
    switch (f.kind) {
      case FaultKind::kDrop:
        drop = true;
        break;
      case FaultKind::kFreeze:
        if (!st.captured) {
          st.held_raw = can::unpack_raw(frame.data, *sig);
          st.captured = true;
        }
        can::pack_raw(frame.data, *sig, st.held_raw);
        signals_changed = true;
        break;
      case FaultKind::kNan:
        if (can::pack_signal(frame.data, *sig, std::numeric_limits<double>::quiet_NaN()) ==
            can::PackStatus::kNotFinite) {
          ++stats_.not_finite;
        }
        signals_changed = true;
        break;
      case FaultKind::kRaw:
        // Straight into the bits: the point is a pattern the codec would never produce.
        can::insert_bits(frame.data, sig->start_bit, sig->bit_length,
                         static_cast<std::uint64_t>(f.raw));
        signals_changed = true;
        break;
      case FaultKind::kValue:
      case FaultKind::kRange:
        if (can::pack_signal(frame.data, *sig, f.value) == can::PackStatus::kSaturated) {
          ++stats_.saturated;
        }
        signals_changed = true;
        break;
      case FaultKind::kNoise: {
        const double noisy = can::unpack_signal(frame.data, *sig) + f.value * normal_(rng_);
        if (can::pack_signal(frame.data, *sig, noisy) == can::PackStatus::kSaturated) {
          ++stats_.saturated;
        }
        signals_changed = true;
        break;
      }
      case FaultKind::kBadCounter:
        skew_slot = static_cast<int>(i);
        break;
      case FaultKind::kBadChecksum:
        bad_crc = true;
        break;
      case FaultKind::kWrongLength:
        length = static_cast<int>(f.value);
        break;
      case FaultKind::kJitter:  // scheduling, done by the sender
      case FaultKind::kValveFault:
      case FaultKind::kValveSilent:
      case FaultKind::kBusSilence:
        break;
    }
  }
  const can::SignalDesc& crc = desc.signals[desc.crc_signal];
  if (signals_changed) can::pack_raw(frame.data, crc, can::frame_crc(frame));
  if (skew_slot >= 0) {
    SlotState& st = state_[static_cast<std::size_t>(skew_slot)];
    st.counter_skew = static_cast<std::uint8_t>(st.counter_skew + 1);
    const can::SignalDesc& ctr = desc.signals[desc.counter_signal];
    const std::int64_t live = can::unpack_raw(frame.data, ctr);
    can::pack_raw(
        frame.data, ctr,
        static_cast<std::int64_t>((live + st.counter_skew) & can::bit_mask(ctr.bit_length)));
    // A correct CRC over the wrong counter: only the sequence check can catch it.
    can::pack_raw(frame.data, crc, can::frame_crc(frame));
  }
  if (bad_crc) frame.data[0] = static_cast<std::uint8_t>(~frame.data[0]);
  if (length >= 0) frame.len = static_cast<std::uint8_t>(length);
  if (drop) {
    ++stats_.suppressed;
    return TxVerdict::kSuppress;
  }
  return TxVerdict::kSend;
}

}  // namespace boomdamp::sim::serve
