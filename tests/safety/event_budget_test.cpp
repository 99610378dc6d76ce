// EventBudget: "more than N within any window of W", checked at both edges of N and of W.
#include "boomdamp/safety/event_budget.hpp"

#include <gtest/gtest.h>

namespace boomdamp::safety {
namespace {

TEST(EventBudget, NEventsAreWithinBudgetTheNextOneIsNot) {
  EventBudget<8> b(3, 100);
  EXPECT_FALSE(b.record(10));
  EXPECT_FALSE(b.record(20));
  EXPECT_FALSE(b.record(30));
  EXPECT_FALSE(b.exceeded(30));
  EXPECT_TRUE(b.record(40));  // the 4th within 100
  EXPECT_TRUE(b.exceeded(40));
}

TEST(EventBudget, WindowEdge) {
  EventBudget<8> b(1, 100);
  b.record(1000);
  // Two events exactly one window apart are not inside one window...
  EXPECT_FALSE(b.record(1100));
  // ... one unit closer, they are.
  EventBudget<8> c(1, 100);
  c.record(1000);
  EXPECT_TRUE(c.record(1099));
}

TEST(EventBudget, ClearsWhenTheOldestAgesOut) {
  EventBudget<8> b(2, 100);
  b.record(0);
  b.record(50);
  EXPECT_TRUE(b.record(60));
  EXPECT_TRUE(b.exceeded(99));
  EXPECT_FALSE(b.exceeded(100));  // the event at 0 has left the window
  // Slides: 50, 60 and a new one at 120 are within 100 of each other? 120 - 50 = 70 < 100.
  EXPECT_TRUE(b.record(120));
  EXPECT_TRUE(b.exceeded(149));
  EXPECT_FALSE(b.exceeded(150));
}

TEST(EventBudget, ZeroMeansAnyEventIsTooMany) {
  EventBudget<4> b(0, 10);
  EXPECT_FALSE(b.exceeded(0));
  EXPECT_TRUE(b.record(5));
  EXPECT_TRUE(b.exceeded(14));
  EXPECT_FALSE(b.exceeded(15));
}

TEST(EventBudget, MaxIsClampedToCapacity) {
  EventBudget<4> b(100, 1000);
  EXPECT_EQ(b.max_events(), 3U);
  EXPECT_EQ(b.window(), 1000U);
  for (std::uint64_t t = 0; t < 3; ++t) EXPECT_FALSE(b.record(t));
  EXPECT_TRUE(b.record(3));
}

TEST(EventBudget, ClockHiccupCountsAsInside) {
  EventBudget<4> b(0, 10);
  b.record(100);
  EXPECT_TRUE(b.exceeded(50));  // "now" before the event: in doubt, the budget is spent
}

TEST(EventBudget, ClearForgetsEverything) {
  EventBudget<4> b(1, 100);
  b.record(1);
  b.record(2);
  EXPECT_TRUE(b.exceeded(2));
  b.clear();
  EXPECT_FALSE(b.exceeded(2));
  EXPECT_FALSE(b.record(3));
  EXPECT_TRUE(b.record(4));
}

}  // namespace
}  // namespace boomdamp::safety
