// socketcan:IFACE. This machine's kernel has no CAN, so here the tests check the clear error; in
// the QEMU VM with vcan0 (tests/vm) the same binary runs real send/receive/filter tests.
#include <errno.h>
#include <gtest/gtest.h>
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstring>
#include <string>

#include "boomdamp/bus/bus.hpp"
#include "test_util.hpp"

namespace boomdamp::bus {
namespace {

using test::make_frame;
using test::receive_within;
using test::same_frame;

// errno of socket(PF_CAN, SOCK_RAW, CAN_RAW), or 0 if it works.
int can_socket_errno() {
  const int fd = socket(PF_CAN, SOCK_RAW, CAN_RAW);
  if (fd < 0) return errno;
  close(fd);
  return 0;
}

std::string open_error(const std::string& url) {
  try {
    open_bus(url);
  } catch (const BusError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(SocketCan, ClearErrorWithoutKernelCanSupport) {
  const int err = can_socket_errno();
  if (err == 0) GTEST_SKIP() << "this kernel has CAN support; the real tests below run instead";
  if (err == EAFNOSUPPORT) {
    EXPECT_EQ(open_error("socketcan:vcan0"),
              "socketcan:vcan0: this kernel has no CAN support (socket(PF_CAN): " +
                  std::string(std::strerror(EAFNOSUPPORT)) + ")");
  } else {
    const std::string e = open_error("socketcan:vcan0");
    EXPECT_EQ(e.rfind("socketcan:vcan0: ", 0), 0U) << e;
    EXPECT_NE(e.find(std::strerror(err)), std::string::npos) << e;
  }
}

TEST(SocketCan, BadInterfaceNamesAreRefusedBeforeAnySocket) {
  for (const char* url : {"socketcan:", "socketcan:abcdefghijklmnop", "socketcan:a/b"}) {
    const std::string e = open_error(url);
    EXPECT_NE(e.find("bad interface name"), std::string::npos) << url << ": " << e;
  }
}

class SocketCanKernel : public ::testing::Test {
 protected:
  void SetUp() override {
    const int err = can_socket_errno();
    if (err != 0) GTEST_SKIP() << "no CAN in this kernel: socket(PF_CAN): " << std::strerror(err);
  }
};

TEST_F(SocketCanKernel, MissingInterfaceIsNamed) {
  const std::string e = open_error("socketcan:bdnone0");
  EXPECT_NE(e.find("no such interface 'bdnone0'"), std::string::npos) << e;
}

TEST_F(SocketCanKernel, NonCanInterfaceIsRefused) {
  const std::string e = open_error("socketcan:lo");
  EXPECT_NE(e.find("cannot bind to 'lo'"), std::string::npos) << e;
}

class Vcan : public ::testing::Test {
 protected:
  void SetUp() override {
    const int err = can_socket_errno();
    if (err != 0) GTEST_SKIP() << "no CAN in this kernel: socket(PF_CAN): " << std::strerror(err);
    if (if_nametoindex("vcan0") == 0) {
      GTEST_SKIP() << "no vcan0 (ip link add dev vcan0 type vcan && ip link set up vcan0)";
    }
    a_ = open_bus("socketcan:vcan0");
    b_ = open_bus("socketcan:vcan0");
    if (a_->send(make_frame(0x7FF, {})) == BusStatus::kDown) GTEST_SKIP() << "vcan0 is down";
    test::drain(*b_, 50);
  }
  std::unique_ptr<Bus> a_, b_;
};

TEST_F(Vcan, FramesArriveIntact) {
  const can::Frame frames[] = {make_frame(0x123, {1, 2, 3}), make_frame(0x000, {}),
                               make_frame(0x7FF, {1, 2, 3, 4, 5, 6, 7, 8}),
                               make_frame(0x123 | kExtendedIdFlag, {9}),
                               make_frame(kExtendedIdMask | kExtendedIdFlag, {0xFF, 0})};
  for (const auto& f : frames) ASSERT_EQ(a_->send(f), BusStatus::kOk);
  TimedFrame got{};
  for (const auto& f : frames) {
    ASSERT_EQ(receive_within(*b_, got, 1000), BusStatus::kOk) << test::describe(f);
    EXPECT_TRUE(same_frame(got.frame, f)) << test::describe(got.frame);
  }
  // CAN_RAW_RECV_OWN_MSGS is off: the sender does not hear itself.
  EXPECT_EQ(receive_within(*a_, got, 50), BusStatus::kWouldBlock);
  EXPECT_EQ(a_->name(), "vcan0");
  EXPECT_GE(a_->fd(), 0);
}

TEST_F(Vcan, KernelTimestampIsOnTheMonotonicClock) {
  const std::uint64_t before = monotonic_now_ns();
  ASSERT_EQ(a_->send(make_frame(0x10, {})), BusStatus::kOk);
  TimedFrame got{};
  ASSERT_EQ(receive_within(*b_, got, 1000), BusStatus::kOk);
  const std::uint64_t after = monotonic_now_ns();
  EXPECT_GE(got.rx_time_ns + 1'000'000, before);
  EXPECT_LE(got.rx_time_ns, after + 1'000'000);
}

TEST_F(Vcan, KernelFilterPassesOnlyListedIds) {
  const std::uint32_t ids[] = {0x100, 0x100 | kExtendedIdFlag};
  b_->set_filters(ids);
  a_->send(make_frame(0x101, {}));
  a_->send(make_frame(0x100, {1}));
  a_->send(make_frame(0x101 | kExtendedIdFlag, {}));
  a_->send(make_frame(0x100 | kExtendedIdFlag, {2}));
  TimedFrame got{};
  ASSERT_EQ(receive_within(*b_, got, 1000), BusStatus::kOk);
  EXPECT_EQ(got.frame.id, 0x100U);
  ASSERT_EQ(receive_within(*b_, got, 1000), BusStatus::kOk);
  EXPECT_EQ(got.frame.id, 0x100U | kExtendedIdFlag);
  EXPECT_EQ(receive_within(*b_, got, 50), BusStatus::kWouldBlock);

  b_->set_filters({});
  a_->send(make_frame(0x100, {}));
  EXPECT_EQ(receive_within(*b_, got, 50), BusStatus::kWouldBlock);
}

TEST_F(Vcan, InvalidFramesAreRefused) {
  can::Frame f = make_frame(0x900, {});
  EXPECT_EQ(a_->send(f), BusStatus::kError);
  EXPECT_EQ(a_->stats().tx_dropped, 1U);
}

}  // namespace
}  // namespace boomdamp::bus
