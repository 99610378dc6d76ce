// The fault-spec parser: every kind with its target, value and timing, the canonical form
// round-trips, and every malformed spec is refused with one line that names the problem.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "serve/fault_injection.hpp"

namespace boomdamp::sim::serve {
namespace {

Fault parse_ok(const std::string& spec) {
  const ParsedFault p = parse_fault_spec(spec);
  EXPECT_TRUE(p.ok()) << spec << ": " << p.error;
  return p.fault;
}

std::string parse_error(const std::string& spec) {
  const ParsedFault p = parse_fault_spec(spec);
  EXPECT_FALSE(p.ok()) << spec << " was accepted";
  return p.error;
}

TEST(FaultSpec, DropWithStartAndDuration) {
  const Fault f = parse_ok("drop:cyl_state@5+2");
  EXPECT_EQ(f.kind, FaultKind::kDrop);
  EXPECT_EQ(f.message, TxMessage::kCylState);
  EXPECT_FALSE(f.start_now);
  EXPECT_DOUBLE_EQ(f.start_s, 5);
  EXPECT_DOUBLE_EQ(f.duration_s, 2);
  EXPECT_FALSE(f.active_at(4.999));
  EXPECT_TRUE(f.active_at(5));
  EXPECT_TRUE(f.active_at(6.999));
  EXPECT_FALSE(f.active_at(7));
  EXPECT_TRUE(f.ended_at(7));
}

TEST(FaultSpec, NoTimingMeansNowAndForever) {
  const Fault f = parse_ok("bad_checksum:cyl_pressures");
  EXPECT_EQ(f.kind, FaultKind::kBadChecksum);
  EXPECT_EQ(f.message, TxMessage::kCylPressures);
  EXPECT_TRUE(f.start_now);
  EXPECT_TRUE(std::isinf(f.duration_s));
}

TEST(FaultSpec, DurationWithoutStart) {
  const Fault f = parse_ok("jitter:valve_status=2+0.5");
  EXPECT_EQ(f.kind, FaultKind::kJitter);
  EXPECT_EQ(f.message, TxMessage::kValveStatus);
  EXPECT_DOUBLE_EQ(f.value, 2);
  EXPECT_TRUE(f.start_now);
  EXPECT_DOUBLE_EQ(f.duration_s, 0.5);
}

TEST(FaultSpec, SignalKindsResolveTheirSignal) {
  struct Case {
    std::string spec;
    FaultKind kind;
    TxMessage message;
    std::string dbc_signal;
  };
  const std::vector<Case> cases = {
      {"freeze:force@3", FaultKind::kFreeze, TxMessage::kCylState, "ROD_FORCE"},
      {"nan:pressure_a@4", FaultKind::kNan, TxMessage::kCylPressures, "PRESSURE_A"},
      {"raw:pressure_a=0xFFFF", FaultKind::kRaw, TxMessage::kCylPressures, "PRESSURE_A"},
      {"value:force=9e9", FaultKind::kValue, TxMessage::kCylState, "ROD_FORCE"},
      {"range:position=2.5", FaultKind::kRange, TxMessage::kCylState, "PISTON_POSITION"},
      {"noise:force=50000@2+1", FaultKind::kNoise, TxMessage::kCylState, "ROD_FORCE"},
      {"freeze:supply", FaultKind::kFreeze, TxMessage::kCylPressures, "SUPPLY_PRESSURE"},
      {"freeze:pressure_b", FaultKind::kFreeze, TxMessage::kCylPressures, "PRESSURE_B"},
      {"value:spool=0.5", FaultKind::kValue, TxMessage::kValveStatus, "SPOOL_POSITION"},
      {"raw:valve_state=5", FaultKind::kRaw, TxMessage::kValveStatus, "VALVE_STATE"},
      {"raw:fault_code=0x7F", FaultKind::kRaw, TxMessage::kValveStatus, "VALVE_FAULT_CODE"},
      {"value:pumping=0", FaultKind::kValue, TxMessage::kPumpState, "PUMPING"},
      {"freeze:delivery_rate", FaultKind::kFreeze, TxMessage::kPumpState, "DELIVERY_RATE"},
      {"value:inclination_a=30", FaultKind::kValue, TxMessage::kBoomPose, "INCLINATION_A"},
      {"noise:inclination_d=0.5", FaultKind::kNoise, TxMessage::kBoomPose, "INCLINATION_D"},
  };
  for (const Case& c : cases) {
    const Fault f = parse_ok(c.spec);
    EXPECT_EQ(f.kind, c.kind) << c.spec;
    EXPECT_EQ(f.message, c.message) << c.spec;
    EXPECT_EQ(message_desc(f.message).signals[f.signal_index].name, c.dbc_signal) << c.spec;
    EXPECT_TRUE(is_signal_fault(f.kind)) << c.spec;
  }
}

TEST(FaultSpec, Values) {
  EXPECT_EQ(parse_ok("raw:pressure_a=0xFFFF").raw, 0xFFFF);
  EXPECT_EQ(parse_ok("raw:pressure_a=65535").raw, 0xFFFF);
  EXPECT_EQ(parse_ok("raw:force=-524288").raw, -524288);  // signed raw minimum
  EXPECT_EQ(parse_ok("raw:force=0xFFFFF").raw, 0xFFFFF);  // the same range as a bit pattern
  EXPECT_DOUBLE_EQ(parse_ok("value:force=9e9").value, 9e9);
  EXPECT_DOUBLE_EQ(parse_ok("value:force=-1.5").value, -1.5);
  EXPECT_DOUBLE_EQ(parse_ok("range:position=2.5").value, 2.5);
  EXPECT_DOUBLE_EQ(parse_ok("range:force=-520000").value, -520000);
  EXPECT_DOUBLE_EQ(parse_ok("noise:force=50000@2+1").value, 50000);
  EXPECT_DOUBLE_EQ(parse_ok("jitter:cyl_state=1.5").value, 1.5);
}

TEST(FaultSpec, ExponentSignsDoNotSplitTheDuration) {
  const Fault f = parse_ok("value:force=1e+5@1e+0+2e+0");
  EXPECT_DOUBLE_EQ(f.value, 1e5);
  EXPECT_DOUBLE_EQ(f.start_s, 1);
  EXPECT_DOUBLE_EQ(f.duration_s, 2);
}

TEST(FaultSpec, FrameKinds) {
  const Fault bc = parse_ok("bad_counter:cyl_state");
  EXPECT_EQ(bc.kind, FaultKind::kBadCounter);
  EXPECT_EQ(bc.message, TxMessage::kCylState);
  const Fault wl = parse_ok("wrong_length:cyl_state");
  EXPECT_EQ(wl.kind, FaultKind::kWrongLength);
  EXPECT_DOUBLE_EQ(wl.value, 7);  // DLC - 1
  EXPECT_DOUBLE_EQ(parse_ok("wrong_length:valve_status=0").value, 0);
  EXPECT_DOUBLE_EQ(parse_ok("wrong_length:cyl_pressures=3").value, 3);
}

TEST(FaultSpec, ValveAndBusKinds) {
  const Fault vf = parse_ok("valve_fault@6");
  EXPECT_EQ(vf.kind, FaultKind::kValveFault);
  EXPECT_DOUBLE_EQ(vf.value, 1);
  EXPECT_DOUBLE_EQ(vf.start_s, 6);
  EXPECT_DOUBLE_EQ(parse_ok("valve_fault=42").value, 42);
  EXPECT_EQ(parse_ok("valve_silent@6").kind, FaultKind::kValveSilent);
  const Fault bs = parse_ok("bus_silence@5+1");
  EXPECT_EQ(bs.kind, FaultKind::kBusSilence);
  EXPECT_DOUBLE_EQ(bs.start_s, 5);
  EXPECT_DOUBLE_EQ(bs.duration_s, 1);
}

TEST(FaultSpec, CanonicalFormRoundTrips) {
  for (const std::string spec :
       {"drop:cyl_state@5+2", "freeze:force@3", "nan:pressure_a@4", "raw:pressure_a=0xFFFF",
        "value:force=9e9", "range:position=2.5", "noise:force=50000@2+1", "bad_counter:cyl_state",
        "bad_checksum:cyl_pressures", "wrong_length:cyl_state", "valve_fault@6", "valve_silent@6",
        "bus_silence@5+1", "jitter:cyl_state=1.5", "raw:force=-1", "jitter:valve_status=2+0.5"}) {
    const Fault a = parse_ok(spec);
    const std::string canon = to_spec(a);
    const Fault b = parse_ok(canon);
    EXPECT_EQ(a.kind, b.kind) << spec << " -> " << canon;
    EXPECT_EQ(a.message, b.message) << canon;
    EXPECT_EQ(a.signal_index, b.signal_index) << canon;
    EXPECT_DOUBLE_EQ(a.value, b.value) << canon;
    // raw: the same bits (a negative raw comes back as its bit pattern).
    EXPECT_EQ(a.raw & 0xFFFFF, b.raw & 0xFFFFF) << canon;
    EXPECT_EQ(a.start_now, b.start_now) << canon;
    EXPECT_DOUBLE_EQ(a.start_s, b.start_s) << canon;
    EXPECT_EQ(a.duration_s, b.duration_s) << canon;
  }
  EXPECT_EQ(to_spec(parse_ok("drop:cyl_state@5+2")), "drop:cyl_state@5+2");
  EXPECT_EQ(to_spec(parse_ok("raw:pressure_a=65535")), "raw:pressure_a=0xFFFF");
  EXPECT_EQ(to_spec(parse_ok("valve_fault")), "valve_fault=1");
}

struct BadCase {
  std::string spec;
  std::string must_contain;
};

TEST(FaultSpec, BadSpecsAreRejectedWithAClearMessage) {
  const std::vector<BadCase> cases = {
      {"", "expected KIND"},
      {"frobnicate:cyl_state", "unknown kind 'frobnicate'"},
      {"frobnicate", "kinds: drop, freeze"},
      {"DROP:cyl_state", "expected KIND"},
      {"clear", "control-socket command"},
      {"drop", "drop needs a message"},
      {"drop:", "empty target"},
      {"drop:nope", "'nope' is not one of cyl_state, cyl_pressures, valve_status"},
      {"drop:force", "'force' is a signal"},
      {"freeze", "freeze needs a signal"},
      {"freeze:cyl_state", "'cyl_state' is a message"},
      {"freeze:frc", "'frc' is not one of position, force"},
      {"freeze:force=1", "freeze takes no value"},
      {"bad_counter:cyl_state=2", "bad_counter takes no value"},
      {"valve_fault:cyl_state", "valve_fault takes no target"},
      {"bus_silence:cyl_state", "bus_silence takes no target"},
      {"noise:force", "noise needs =SIGMA"},
      {"noise:force=0", "SIGMA must be > 0"},
      {"noise:force=-5", "SIGMA must be > 0"},
      {"noise:force=abc", "expected a number"},
      {"raw:pressure_a", "raw needs =BITS"},
      {"raw:pressure_a=0x10000", "does not fit the 16-bit PRESSURE_A"},
      {"raw:force=-524289", "does not fit the 20-bit ROD_FORCE"},
      {"raw:pressure_a=1.5", "unexpected '.5'"},
      {"raw:pressure_a=zz", "BITS must be an integer"},
      {"value:force", "value needs =X"},
      {"value:force=nan", "must be finite"},
      {"value:force=inf", "must be finite"},
      {"range:position=1", "inside the DBC range [0, 2]"},
      {"range:position=20", "beyond the raw range"},
      {"range:spool=1.5", "beyond the raw range"},
      {"jitter:cyl_state", "jitter needs =PERIODS"},
      {"jitter:cyl_state=0", "PERIODS must be in (0, 100]"},
      {"jitter:cyl_state=101", "PERIODS must be in (0, 100]"},
      {"wrong_length:cyl_state=8", "other than the DLC 8"},
      {"wrong_length:cyl_state=9", "0..8"},
      {"wrong_length:cyl_state=2.5", "whole number"},
      {"valve_fault=0", "1..255"},
      {"valve_fault=256", "1..255"},
      {"drop:cyl_state@-1", "@START_S must be a time >= 0"},
      {"drop:cyl_state@x", "@START_S must be a time >= 0"},
      {"drop:cyl_state@inf", "@START_S must be a time >= 0"},
      {"drop:cyl_state+0", "+DURATION_S must be a time > 0"},
      {"drop:cyl_state+-1", "+DURATION_S must be a time > 0"},
      {"drop:cyl_state@1+2junk", "unexpected 'junk'"},
      {"drop:cyl_state extra", "unexpected ' extra'"},
      {"drop:cyl_state@1@2", "unexpected '@2'"},
  };
  for (const BadCase& c : cases) {
    const std::string e = parse_error(c.spec);
    EXPECT_NE(e.find(c.must_contain), std::string::npos)
        << "spec '" << c.spec << "' gave: " << e << "\n  expected to contain: " << c.must_contain;
    EXPECT_EQ(e.rfind("fault '" + c.spec + "': ", 0), 0U) << e;
    EXPECT_EQ(e.find('\n'), std::string::npos) << e;
  }
}

TEST(FaultSpec, HelpNamesEveryKind) {
  const std::string help(fault_spec_help());
  for (const std::string kind :
       {"drop", "freeze", "nan", "raw", "value", "range", "noise", "bad_counter", "bad_checksum",
        "wrong_length", "jitter", "valve_fault", "valve_silent", "bus_silence"}) {
    EXPECT_NE(help.find("  " + kind), std::string::npos) << kind;
    EXPECT_TRUE(kind_from_name(kind).has_value()) << kind;
  }
  EXPECT_FALSE(kind_from_name("clear").has_value());
}

}  // namespace
}  // namespace boomdamp::sim::serve
