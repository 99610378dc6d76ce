// The fault table: codes and names are an interface (CAN, SQLite, HMI), so they are pinned here
// against a list written out by hand. Renumbering or renaming a fault must fail this test.
#include "boomdamp/safety/fault.hpp"

#include <gtest/gtest.h>

#include <cctype>
#include <cstring>
#include <set>
#include <string>
#include <utility>
#include <vector>

namespace boomdamp::safety {
namespace {

const std::vector<std::pair<int, std::string>> kGolden = {
    {1, "cyl_state_timeout"},
    {2, "cyl_state_bad_checksum"},
    {3, "cyl_state_bad_counter"},
    {4, "cyl_state_wrong_length"},
    {5, "cyl_state_period_jitter"},
    {11, "cyl_pressures_timeout"},
    {12, "cyl_pressures_bad_checksum"},
    {13, "cyl_pressures_bad_counter"},
    {14, "cyl_pressures_wrong_length"},
    {15, "cyl_pressures_period_jitter"},
    {21, "valve_status_timeout"},
    {22, "valve_status_bad_checksum"},
    {23, "valve_status_bad_counter"},
    {24, "valve_status_wrong_length"},
    {25, "valve_status_period_jitter"},
    {31, "position_out_of_range"},
    {32, "position_frozen"},
    {33, "position_noisy"},
    {41, "force_out_of_range"},
    {42, "force_frozen"},
    {43, "force_noisy"},
    {44, "force_implausible"},
    {51, "supply_pressure_out_of_range"},
    {52, "supply_pressure_frozen"},
    {53, "supply_pressure_noisy"},
    {61, "pressure_a_out_of_range"},
    {62, "pressure_a_frozen"},
    {63, "pressure_a_noisy"},
    {71, "pressure_b_out_of_range"},
    {72, "pressure_b_frozen"},
    {73, "pressure_b_noisy"},
    {81, "measurement_non_finite"},
    {82, "controller_output_non_finite"},
    {91, "valve_fault"},
    {92, "valve_not_responding"},
    {101, "loop_overrun"},
    {102, "config_invalid"},
    {103, "loop_oscillation"},
    {201, "hmi_heartbeat_lost"},
    {202, "stroke_end"},
    {211, "pump_state_timeout"},
    {212, "pump_state_bad_checksum"},
    {213, "pump_state_bad_counter"},
    {214, "pump_state_wrong_length"},
    {215, "pump_state_period_jitter"},
    {221, "boom_pose_timeout"},
    {222, "boom_pose_bad_checksum"},
    {223, "boom_pose_bad_counter"},
    {224, "boom_pose_wrong_length"},
    {225, "boom_pose_period_jitter"},
};

TEST(FaultTable, CodesAndNamesAreStable) {
  ASSERT_EQ(kFaultTable.size(), kGolden.size());
  for (std::size_t i = 0; i < kGolden.size(); ++i) {
    EXPECT_EQ(fault_code(kFaultTable[i].fault), kGolden[i].first) << kGolden[i].second;
    EXPECT_STREQ(kFaultTable[i].name, kGolden[i].second.c_str());
    EXPECT_STREQ(fault_name(static_cast<Fault>(kGolden[i].first)), kGolden[i].second.c_str());
  }
}

TEST(FaultTable, AscendingUniqueNonZeroCodes) {
  int previous = 0;
  for (const FaultInfo& info : kFaultTable) {
    EXPECT_GT(fault_code(info.fault), previous) << info.name;
    previous = fault_code(info.fault);
  }
}

TEST(FaultTable, NamesAreUniqueSnakeCase) {
  std::set<std::string> seen;
  for (const FaultInfo& info : kFaultTable) {
    const std::string name = info.name;
    EXPECT_TRUE(seen.insert(name).second) << name;
    ASSERT_FALSE(name.empty());
    EXPECT_TRUE(std::islower(static_cast<unsigned char>(name.front()))) << name;
    EXPECT_NE(name.back(), '_') << name;
    for (const char c : name) {
      EXPECT_TRUE(std::islower(static_cast<unsigned char>(c)) || c == '_') << name;
    }
    EXPECT_EQ(name.find("__"), std::string::npos) << name;
  }
}

TEST(FaultTable, EveryFaultTellsTheOperatorWhatToDo) {
  for (const FaultInfo& info : kFaultTable) {
    const std::string action = fault_action(info.fault);
    EXPECT_GT(action.size(), 20U) << info.name;
    EXPECT_LT(action.size(), 160U) << info.name << ": one short sentence";
    EXPECT_EQ(action.back(), '.') << info.name;
    EXPECT_TRUE(std::isupper(static_cast<unsigned char>(action.front()))) << info.name;
  }
}

TEST(FaultTable, OnlyTimingHeartbeatStrokeEndAndTheScheduleInputsAreNotLatching) {
  // Transient (issue 19): a message late or irregular, the loop missing deadlines - timing, not
  // content. Everything about what a frame says (CRC, counter, length, range, freeze, steps,
  // plausibility) and the valve latch at once.
  const FaultSet transient{Fault::kCylStateTimeout,     Fault::kCylStatePeriodJitter,
                           Fault::kCylPressuresTimeout, Fault::kCylPressuresPeriodJitter,
                           Fault::kValveStatusTimeout,  Fault::kValveStatusPeriodJitter,
                           Fault::kLoopOverrun};
  for (const FaultInfo& info : kFaultTable) {
    FaultClass expected = FaultClass::kLatching;
    if (transient.test(info.fault)) expected = FaultClass::kTransient;
    if (info.fault == Fault::kHmiHeartbeatLost) expected = FaultClass::kMotionStop;
    if (info.fault == Fault::kStrokeEnd) expected = FaultClass::kWarning;
    // Issue 18: the pump's and the inclinometers' messages only schedule c and d.
    if (fault_code(info.fault) >= 211) expected = FaultClass::kWarning;
    EXPECT_EQ(fault_class(info.fault), expected) << info.name;
    // 201 and up: nothing stops damping (the code's first digit says so on a bus trace).
    if (fault_code(info.fault) > 200) {
      EXPECT_TRUE(expected == FaultClass::kWarning || expected == FaultClass::kMotionStop);
    }
  }
}

TEST(FaultTable, UnknownCodes) {
  EXPECT_STREQ(fault_name(Fault::kNone), "none");
  EXPECT_STREQ(fault_action(Fault::kNone), "");
  EXPECT_STREQ(fault_name(static_cast<Fault>(99)), "unknown");
  EXPECT_STREQ(fault_action(static_cast<Fault>(99)), "");
  // An unknown condition must never be mistaken for a harmless one.
  EXPECT_EQ(fault_class(static_cast<Fault>(99)), FaultClass::kLatching);
  EXPECT_FALSE(fault_from_code(0).has_value());
  EXPECT_FALSE(fault_from_code(6).has_value());
  EXPECT_FALSE(fault_from_code(255).has_value());
  for (const FaultInfo& info : kFaultTable) {
    ASSERT_TRUE(fault_from_code(fault_code(info.fault)).has_value());
    EXPECT_EQ(*fault_from_code(fault_code(info.fault)), info.fault);
  }
}

TEST(FaultSet, SetTestResetCount) {
  FaultSet s;
  EXPECT_TRUE(s.none());
  EXPECT_FALSE(s.any());
  EXPECT_EQ(s.count(), 0);
  EXPECT_EQ(s.first(), Fault::kNone);
  s.set(Fault::kStrokeEnd);    // code 202: the last word
  s.set(Fault::kLoopOverrun);  // 101: the second word
  s.set(Fault::kForceNoisy);
  EXPECT_TRUE(s.any());
  EXPECT_EQ(s.count(), 3);
  EXPECT_TRUE(s.test(Fault::kStrokeEnd));
  EXPECT_TRUE(s.test(Fault::kLoopOverrun));
  EXPECT_FALSE(s.test(Fault::kForceFrozen));
  EXPECT_EQ(s.first(), Fault::kForceNoisy);
  s.reset(Fault::kForceNoisy);
  EXPECT_EQ(s.first(), Fault::kLoopOverrun);
  s.set(Fault::kLoopOverrun, false);
  EXPECT_EQ(s.first(), Fault::kStrokeEnd);
  s.clear();
  EXPECT_TRUE(s.none());
}

TEST(FaultSet, IgnoresCodesOutsideTheTable) {
  FaultSet s;
  s.set(Fault::kNone);
  s.set(static_cast<Fault>(99));
  s.set(static_cast<Fault>(255));
  EXPECT_TRUE(s.none());
  EXPECT_FALSE(s.test(Fault::kNone));
}

TEST(FaultSet, Algebra) {
  const FaultSet a{Fault::kCylStateTimeout, Fault::kHmiHeartbeatLost, Fault::kStrokeEnd};
  const FaultSet b{Fault::kCylStateTimeout, Fault::kValveFault};
  EXPECT_EQ(a | b, (FaultSet{Fault::kCylStateTimeout, Fault::kHmiHeartbeatLost, Fault::kStrokeEnd,
                             Fault::kValveFault}));
  EXPECT_EQ(a & b, FaultSet{Fault::kCylStateTimeout});
  EXPECT_EQ(a.without(b), (FaultSet{Fault::kHmiHeartbeatLost, Fault::kStrokeEnd}));
  EXPECT_EQ(a.of_class(FaultClass::kTransient), FaultSet{Fault::kCylStateTimeout});
  EXPECT_EQ(b.of_class(FaultClass::kLatching), FaultSet{Fault::kValveFault});
  EXPECT_EQ(a.of_class(FaultClass::kMotionStop), FaultSet{Fault::kHmiHeartbeatLost});
  EXPECT_EQ(a.of_class(FaultClass::kWarning), FaultSet{Fault::kStrokeEnd});
  EXPECT_NE(a, b);
  // Bit c of word c / 64 is code c.
  EXPECT_EQ(b.words()[0], (std::uint64_t{1} << 1));
  EXPECT_EQ(b.words()[1], (std::uint64_t{1} << (91 - 64)));
  EXPECT_EQ(a.words()[3], (std::uint64_t{1} << (201 - 192)) | (std::uint64_t{1} << (202 - 192)));
}

TEST(FaultSet, EveryFaultRoundTrips) {
  FaultSet all;
  for (const FaultInfo& info : kFaultTable) all.set(info.fault);
  EXPECT_EQ(all.count(), static_cast<int>(kFaultTable.size()));
  EXPECT_EQ(all.first(), Fault::kCylStateTimeout);
  FaultSet drained = all;
  std::size_t i = 0;
  while (drained.any()) {
    ASSERT_LT(i, kFaultTable.size());
    EXPECT_EQ(drained.first(), kFaultTable[i].fault);
    drained.reset(drained.first());
    ++i;
  }
  EXPECT_EQ(i, kFaultTable.size());
}

}  // namespace
}  // namespace boomdamp::safety
