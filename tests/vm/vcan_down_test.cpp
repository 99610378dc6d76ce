// socketcan:vcan0 when the interface goes away under a running bus: taken down (`ip link set
// vcan0 down`, what a driver does on bus-off or an operator by hand) and deleted (`ip link del`,
// what unplugging a USB adapter looks like). The transport must report kDown, count the dropped
// frames, never crash or block, and carry frames again once the interface is back up.
//
// These need the kernel's CAN stack, a vcan0 and root: they run inside the QEMU VM of tests/vm
// (guest/session.sh), not on the host, and they FAIL rather than skip where vcan0 is missing, so
// that a VM that lost its CAN setup cannot pass by skipping.
#include <errno.h>
#include <gtest/gtest.h>
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstdlib>
#include <cstring>
#include <string>

#include "boomdamp/bus/bus.hpp"
#include "test_util.hpp"

namespace boomdamp::bus {
namespace {

using test::make_frame;
using test::receive_within;
using test::same_frame;

// Runs an `ip` command through /bin/sh (in the VM: busybox's ip applet).
void ip(const std::string& args) {
  const std::string cmd = "ip " + args;
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
}

class VcanDown : public ::testing::Test {
 protected:
  void SetUp() override {
    const int fd = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    ASSERT_GE(fd, 0) << "socket(PF_CAN): " << std::strerror(errno)
                     << " - this binary runs only in the VM of tests/vm";
    close(fd);
    ASSERT_NE(if_nametoindex("vcan0"), 0U) << "no vcan0 - this binary runs only in the VM";
  }
  // Whatever a test did, the next one (and the session after this binary) finds vcan0 up.
  void TearDown() override {
    if (if_nametoindex("vcan0") == 0) ip("link add dev vcan0 type vcan");
    ip("link set vcan0 up");
  }
};

// Reads until the bus says something other than kWouldBlock, for at most timeout_ms.
BusStatus next_status(Bus& bus, int timeout_ms) {
  TimedFrame tf{};
  return receive_within(bus, tf, timeout_ms);
}

TEST_F(VcanDown, DownIsReportedAndFramesFlowAgainWhenUp) {
  auto a = open_bus("socketcan:vcan0");
  auto b = open_bus("socketcan:vcan0");
  const can::Frame f = make_frame(0x123, {1, 2, 3});
  ASSERT_EQ(a->send(f), BusStatus::kOk);
  TimedFrame got{};
  ASSERT_EQ(receive_within(*b, got, 1000), BusStatus::kOk);

  ip("link set vcan0 down");
  const std::uint64_t dropped_before = a->stats().tx_dropped;
  EXPECT_EQ(a->send(f), BusStatus::kDown);
  EXPECT_EQ(a->send(f), BusStatus::kDown) << "down stays down, it is not a one-off error";
  EXPECT_EQ(a->stats().tx_dropped, dropped_before + 2);
  // The kernel reports ENETDOWN once per socket (sk_err); after that the socket is just quiet.
  EXPECT_EQ(next_status(*b, 200), BusStatus::kDown);
  EXPECT_EQ(receive_within(*b, got, 50), BusStatus::kWouldBlock);
  EXPECT_EQ(b->name(), "vcan0");

  ip("link set vcan0 up");
  const can::Frame g = make_frame(0x321, {4, 5});
  BusStatus s = BusStatus::kDown;
  // The first send after up may still see the queue being restarted: allow a few tries.
  for (int i = 0; i < 50 && s != BusStatus::kOk; ++i) {
    s = a->send(g);
    if (s != BusStatus::kOk) usleep(10'000);
  }
  ASSERT_EQ(s, BusStatus::kOk);
  // a may have reported its own ENETDOWN on receive; b gets the frame.
  ASSERT_EQ(receive_within(*b, got, 1000), BusStatus::kOk);
  EXPECT_TRUE(same_frame(got.frame, g)) << test::describe(got.frame);
}

TEST_F(VcanDown, OpeningWhileDownWorksAndReportsDown) {
  ip("link set vcan0 down");
  std::unique_ptr<Bus> a;
  ASSERT_NO_THROW(a = open_bus("socketcan:vcan0"));
  // bind() to a down interface succeeds and leaves ENETDOWN pending: the first read reports it.
  EXPECT_EQ(next_status(*a, 200), BusStatus::kDown);
  EXPECT_EQ(a->send(make_frame(0x10, {})), BusStatus::kDown);
  ip("link set vcan0 up");
  auto b = open_bus("socketcan:vcan0");
  BusStatus s = BusStatus::kDown;
  for (int i = 0; i < 50 && s != BusStatus::kOk; ++i) {
    s = a->send(make_frame(0x11, {7}));
    if (s != BusStatus::kOk) usleep(10'000);
  }
  ASSERT_EQ(s, BusStatus::kOk);
  TimedFrame got{};
  ASSERT_EQ(receive_within(*b, got, 1000), BusStatus::kOk);
  EXPECT_EQ(got.frame.id, 0x11U);
}

TEST_F(VcanDown, DeletedInterfaceIsDownAndNamedOnReopen) {
  auto a = open_bus("socketcan:vcan0");
  auto b = open_bus("socketcan:vcan0");
  ip("link del dev vcan0");
  EXPECT_EQ(a->send(make_frame(0x10, {})), BusStatus::kDown);  // ENXIO: no device any more
  EXPECT_EQ(next_status(*b, 200), BusStatus::kDown);           // ENODEV, once
  EXPECT_EQ(next_status(*b, 50), BusStatus::kWouldBlock);
  EXPECT_GE(a->stats().tx_dropped, 1U);
  try {
    open_bus("socketcan:vcan0");
    ADD_FAILURE() << "opening a deleted interface did not fail";
  } catch (const BusError& e) {
    EXPECT_NE(std::string(e.what()).find("no such interface 'vcan0'"), std::string::npos)
        << e.what();
  }
  // The old sockets are unbound for good: a new interface of the same name is a new device, and
  // the daemon has to reopen (it reports kDown until then instead of hearing a stranger).
  ip("link add dev vcan0 type vcan");
  ip("link set vcan0 up");
  EXPECT_NE(a->send(make_frame(0x12, {})), BusStatus::kOk);
  auto c = open_bus("socketcan:vcan0");
  auto d = open_bus("socketcan:vcan0");
  ASSERT_EQ(c->send(make_frame(0x13, {9})), BusStatus::kOk);
  TimedFrame got{};
  ASSERT_EQ(receive_within(*d, got, 1000), BusStatus::kOk);
  EXPECT_EQ(got.frame.id, 0x13U);
}

}  // namespace
}  // namespace boomdamp::bus
