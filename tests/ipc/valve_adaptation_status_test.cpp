// The valve adaptation as the daemon publishes it (issue 16 SS3): the status object's keys and
// the proposed curve, when an estimate is worth an event, and the store's text of it, both ways.
#include <gtest/gtest.h>

#include <cmath>

#include "boomdamp/control/controller.hpp"
#include "boomdamp/control/params.hpp"
#include "boomdamp/server/status.hpp"

namespace boomdamp::server {
namespace {

TEST(ValveAdaptationStatus, EveryKeyAndTheProposedCurve) {
  loop::LoopStatus st;
  st.valve_shift_positive.store(0.012);
  st.valve_shift_negative.store(-0.004);
  st.valve_excited_positive_s.store(30.5);
  st.valve_excited_negative_s.store(12.0);
  control::ControllerParams p = control::default_params();
  const nlohmann::json j = valve_adaptation_json(st, p);
  EXPECT_TRUE(j.at("enabled").get<bool>());
  EXPECT_EQ(j.at("applied").get<bool>(), p.valve_adapt_apply >= 0.5);
  EXPECT_NEAR(j.at("null_shift").get<double>(), 0.004, 1e-12);
  EXPECT_NEAR(j.at("dead_band_shift").get<double>(), 0.008, 1e-12);
  EXPECT_EQ(j.at("shift_positive").get<double>(), 0.012);
  EXPECT_EQ(j.at("shift_negative").get<double>(), -0.004);
  EXPECT_EQ(j.at("excited_positive_s").get<double>(), 30.5);
  EXPECT_EQ(j.at("excited_negative_s").get<double>(), 12.0);
  const auto& cmd = j.at("proposed_valve_curve").at("command");
  const auto& open = j.at("proposed_valve_curve").at("opening");
  ASSERT_EQ(cmd.size(), p.valve_curve.size);
  ASSERT_EQ(open.size(), p.valve_curve.size);
  // The shipped curve's edges (-0.03, 0.04) moved; its ends stay.
  EXPECT_NEAR(cmd[2].get<double>(), -0.034, 1e-12);
  EXPECT_NEAR(cmd[3].get<double>(), 0.052, 1e-12);
  EXPECT_EQ(cmd[0].get<double>(), -1.0);
  EXPECT_EQ(cmd[5].get<double>(), 1.0);
  p.valve_adapt_time_constant_s = 0;
  EXPECT_FALSE(valve_adaptation_json(st, p).at("enabled").get<bool>());
  EXPECT_FALSE(valve_adaptation_json(st, p).at("applied").get<bool>());
}

TEST(ValveAdaptationStatus, WorthAnEventOnlyWhenMovedAndNotTooOften) {
  control::ValveAdaptation logged, now;
  now.shift_positive = kAdaptationLogStep * 0.9;
  EXPECT_FALSE(adaptation_worth_logging(logged, now, kAdaptationLogInterval_ns));
  now.shift_negative = -kAdaptationLogStep * 1.1;
  EXPECT_TRUE(adaptation_worth_logging(logged, now, kAdaptationLogInterval_ns));
  EXPECT_FALSE(adaptation_worth_logging(logged, now, kAdaptationLogInterval_ns - 1));
}

TEST(ValveAdaptationStatus, TheStoresTextRoundTrips) {
  control::ValveAdaptation a;
  a.shift_positive = 0.0114;
  a.shift_negative = -0.000812;
  a.excited_positive_s = 123.4;
  a.excited_negative_s = 56.7;
  const std::uint32_t h = control::valve_curve_hash(control::default_params().valve_curve);
  const std::string text = control::format_valve_adaptation(a, h);
  EXPECT_LT(text.size(), 96u);  // the events table's detail column
  control::ValveAdaptation b;
  std::uint32_t hb = 0;
  ASSERT_TRUE(control::parse_valve_adaptation(text, b, hb)) << text;
  EXPECT_NEAR(b.shift_positive, a.shift_positive, 1e-6);
  EXPECT_NEAR(b.shift_negative, a.shift_negative, 1e-6);
  EXPECT_NEAR(b.excited_positive_s, a.excited_positive_s, 0.05);
  EXPECT_EQ(hb, h);
  // Another curve, another hash.
  control::ValveCurve other = control::default_params().valve_curve;
  other.command[3] += 0.005;
  EXPECT_NE(control::valve_curve_hash(other), h);
  // Not such a text: refused, the estimate untouched.
  control::ValveAdaptation c;
  c.shift_positive = 0.5;
  for (const char* bad : {"", "pos 0.01", "pos nan neg 0 excited 1 1 curve 00000000",
                          "pos 0.01 neg 0.0 excited 1 1 curve 0000000g", "garbage"}) {
    EXPECT_FALSE(control::parse_valve_adaptation(bad, c, hb)) << bad;
    EXPECT_EQ(c.shift_positive, 0.5);
  }
}

}  // namespace
}  // namespace boomdamp::server
