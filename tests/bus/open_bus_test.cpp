// open_bus() URL dispatch and the small helpers of bus.hpp.
#include <gtest/gtest.h>

#include <string>

#include "boomdamp/bus/bus.hpp"

namespace boomdamp::bus {
namespace {

TEST(OpenBus, UnknownSchemesAreRefusedWithTheAcceptedForms) {
  for (const char* url : {"", "can0", "can:vcan0", "Loopback", "loopbackx", "UDP:239.1.1.1:1",
                          "socketcan", "replay", "tcp:127.0.0.1:1"}) {
    try {
      open_bus(url);
      ADD_FAILURE() << "accepted '" << url << "'";
    } catch (const BusError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find("unknown bus URL"), std::string::npos) << what;
      EXPECT_NE(what.find("socketcan:IFACE"), std::string::npos) << what;
      EXPECT_EQ(what.find('\n'), std::string::npos);
    }
  }
}

TEST(OpenBus, BusErrorIsARuntimeError) { EXPECT_THROW(open_bus("nope"), std::runtime_error); }

TEST(OpenBus, EachSchemeReachesItsTransport) {
  EXPECT_EQ(open_bus("loopback:dispatch")->name(), "dispatch");
  EXPECT_EQ(open_bus("udp:239.255.99.7:42999")->name(), "udp42999");
  EXPECT_THROW(open_bus("replay:/nonexistent"), BusError);
  EXPECT_THROW(open_bus("socketcan:"), BusError);
}

TEST(FrameValidity, StandardExtendedAndLength) {
  EXPECT_TRUE(is_valid_frame({0x7FF, 8, {}}));
  EXPECT_FALSE(is_valid_frame({0x800, 0, {}}));
  EXPECT_FALSE(is_valid_frame({0x1, 9, {}}));
  EXPECT_TRUE(is_valid_frame({kExtendedIdFlag | kExtendedIdMask, 0, {}}));
  EXPECT_FALSE(is_valid_frame({kExtendedIdFlag | 0x2000'0000U, 0, {}}));
  EXPECT_FALSE(is_valid_frame({0x4000'0000U, 0, {}}));
}

TEST(BusStatusText, EveryStatusHasAName) {
  EXPECT_EQ(to_string(BusStatus::kOk), "ok");
  EXPECT_EQ(to_string(BusStatus::kWouldBlock), "would block");
  EXPECT_EQ(to_string(BusStatus::kError), "error");
  EXPECT_EQ(to_string(BusStatus::kBusOff), "bus off");
  EXPECT_EQ(to_string(BusStatus::kDown), "down");
}

TEST(MonotonicClock, AdvancesMonotonically) {
  const std::uint64_t a = monotonic_now_ns();
  const std::uint64_t b = monotonic_now_ns();
  EXPECT_GE(b, a);
  EXPECT_GT(a, 0U);
}

}  // namespace
}  // namespace boomdamp::bus
