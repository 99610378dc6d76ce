// Pose-scheduled c and d (issue 18 §2): the interpolation between the [schedule] points, and the
// controller following it bumplessly, falling back to the fixed c, d without a pose.
#include <gtest/gtest.h>

#include <cmath>

#include "boomdamp/control/controller.hpp"

namespace boomdamp::control {
namespace {

constexpr double kDt = 0.002;

SchedulePoint point(std::array<double, 4> incl, int filled, double c, double d) {
  SchedulePoint q;
  q.inclination_deg = incl;
  q.line_filled = filled;
  q.c_N_per_m = c;
  q.d_Ns_per_m = d;
  return q;
}

// Two poses (horizontal and a 45 deg boom), the line empty and full at the first.
ControllerParams scheduled() {
  ControllerParams p = default_params();
  p.schedule_enabled = 1;
  p.schedule.points[0] = point({0, 0, 0, 0}, 0, 1.2e6, 1.2e6);
  p.schedule.points[1] = point({0, 0, 0, 0}, 1, 1.0e6, 1.3e6);
  p.schedule.points[2] = point({45, 15, 0, -30}, -1, 2.0e6, 1.5e6);
  p.schedule.size = 3;
  return p;
}

PoseInput pose(std::array<double, 4> incl, int filled = -1) {
  PoseInput in;
  in.valid = true;
  in.inclination_deg = incl;
  in.line_filled = filled;
  return in;
}

TEST(Schedule, ExactAtAPointAndTheFillPicksBetweenTwoAtOnePose) {
  const ControllerParams p = scheduled();
  double c = 0, d = 0;
  ASSERT_TRUE(schedule_gains(p, pose({0, 0, 0, 0}, 1), c, d));
  EXPECT_DOUBLE_EQ(c, 1.0e6);
  EXPECT_DOUBLE_EQ(d, 1.3e6);
  ASSERT_TRUE(schedule_gains(p, pose({0, 0, 0, 0}, 0), c, d));
  EXPECT_DOUBLE_EQ(c, 1.2e6);
  // The fill unknown: both points at this pose count alike (geometric mean).
  ASSERT_TRUE(schedule_gains(p, pose({0, 0, 0, 0}, -1), c, d));
  EXPECT_NEAR(c, std::sqrt(1.2e6 * 1.0e6), 1.0);
  EXPECT_NEAR(d, std::sqrt(1.2e6 * 1.3e6), 1.0);
  ASSERT_TRUE(schedule_gains(p, pose({45, 15, 0, -30}, 1), c, d));
  EXPECT_DOUBLE_EQ(c, 2.0e6);
}

TEST(Schedule, BetweenPointsItIsContinuousAndInsideTheirRange) {
  const ControllerParams p = scheduled();
  double last_c = 0;
  for (int i = 0; i <= 100; ++i) {
    const double s = i / 100.0;  // horizontal -> 45 deg, the line empty
    double c = 0, d = 0;
    ASSERT_TRUE(schedule_gains(p, pose({45 * s, 15 * s, 0, -30 * s}, 0), c, d));
    EXPECT_GE(c, 1.0e6 - 1);
    EXPECT_LE(c, 2.0e6 + 1);
    if (i > 0) {
      EXPECT_LT(std::abs(c - last_c), 0.1e6) << s;  // no jump on the way
    }
    last_c = c;
  }
  EXPECT_DOUBLE_EQ(last_c, 2.0e6);
}

TEST(Schedule, OffEmptyOrWithoutAPoseGivesNothing) {
  ControllerParams p = scheduled();
  double c = 7, d = 8;
  PoseInput lost = pose({0, 0, 0, 0});
  lost.valid = false;
  EXPECT_FALSE(schedule_gains(p, lost, c, d));
  PoseInput nan = pose({NAN, 0, 0, 0});
  EXPECT_FALSE(schedule_gains(p, nan, c, d));
  p.schedule_enabled = 0;
  EXPECT_FALSE(schedule_gains(p, pose({0, 0, 0, 0}), c, d));
  p.schedule_enabled = 1;
  p.schedule.size = 0;
  EXPECT_FALSE(schedule_gains(p, pose({0, 0, 0, 0}), c, d));
  EXPECT_EQ(c, 7);
  EXPECT_EQ(d, 8);
}

TEST(Schedule, AlwaysInsideTheLimits) {
  ControllerParams p = scheduled();
  p.c_max_N_per_m = 1.5e6;  // a technician narrowed the box after the schedule was made
  p.d_min_Ns_per_m = 1.4e6;
  double c = 0, d = 0;
  ASSERT_TRUE(schedule_gains(p, pose({45, 15, 0, -30}), c, d));
  EXPECT_DOUBLE_EQ(c, 1.5e6);
  ASSERT_TRUE(schedule_gains(p, pose({0, 0, 0, 0}, 0), c, d));
  EXPECT_DOUBLE_EQ(d, 1.4e6);
}

TEST(Schedule, ValidateNamesABadPoint) {
  ControllerParams p = scheduled();
  EXPECT_EQ(validate(p), "");
  p.schedule.points[1].inclination_deg[2] = 200;
  EXPECT_NE(validate(p).find("inclination_deg"), std::string::npos);
  p = scheduled();
  p.schedule.points[0].d_Ns_per_m = 0;
  EXPECT_NE(validate(p).find("schedule.point"), std::string::npos);
  p = scheduled();
  p.schedule.size = 0;
  EXPECT_NE(validate(p).find("schedule.enabled"), std::string::npos);
  p.schedule_enabled = 0;
  EXPECT_EQ(validate(p), "");
}

// The controller slews to the schedule's c, d while the pose is known and back to the fixed ones
// when it is lost; the boom at rest is never jolted on the way.
TEST(Schedule, TheControllerFollowsItBumplessly) {
  ControllerParams p = scheduled();
  p.parameter_slew_s = 0.5;
  DampingController ctl(p);
  const Measurements rest{170e3, 0.75, 30e6, 10e6, 3e6};
  Commands cmd;
  cmd.damping_on = true;
  cmd.pose = pose({45, 15, 0, -30}, 0);
  Output o = ctl.step(rest, cmd, kDt);
  EXPECT_TRUE(o.scheduled);
  EXPECT_DOUBLE_EQ(o.c_N_per_m, 2.0e6) << "engaged at the schedule's values";
  double worst_v = 0;
  cmd.pose = pose({0, 0, 0, 0}, 1);  // the boom unfolded to horizontal, the line full
  for (int i = 0; i < 2000; ++i) {
    o = ctl.step(rest, cmd, kDt);
    worst_v = std::max(worst_v, std::abs(o.v_set_m_s));
  }
  EXPECT_NEAR(o.c_N_per_m, 1.0e6, 0.01e6);
  EXPECT_NEAR(o.d_Ns_per_m, 1.3e6, 0.01e6);
  cmd.pose.valid = false;  // the inclinometers lost: the fixed c, d
  for (int i = 0; i < 2000; ++i) {
    o = ctl.step(rest, cmd, kDt);
    worst_v = std::max(worst_v, std::abs(o.v_set_m_s));
  }
  EXPECT_FALSE(o.scheduled);
  EXPECT_NEAR(o.c_N_per_m, p.c_N_per_m, 0.01 * p.c_N_per_m);
  EXPECT_NEAR(o.d_Ns_per_m, p.d_Ns_per_m, 0.01 * p.d_Ns_per_m);
  EXPECT_LT(worst_v, 1e-6);
}

}  // namespace
}  // namespace boomdamp::control
