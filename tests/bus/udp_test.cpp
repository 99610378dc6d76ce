// udp: — the datagram format, frames between buses in one process and between processes, own-frame
// suppression, malformed datagrams, receive-queue overflow and the address policy.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <set>
#include <string>
#include <vector>

#include "boomdamp/bus/bus.hpp"
#include "boomdamp/bus/udp_datagram.hpp"
#include "test_util.hpp"

namespace boomdamp::bus {
namespace {

using test::make_frame;
using test::receive_within;
using test::same_frame;
using test::seq_frame;
using test::seq_of;

// ---- Wire format ----------------------------------------------------------------------------

TEST(UdpWire, EncodeMatchesTheDocumentedLayout) {
  const udp_wire::Datagram d{0x0102030405060708ULL, 0xA1B2C3D4U,
                             make_frame(0x1ABCDEF | kExtendedIdFlag, {0xDE, 0xAD, 0xBE}),
                             0x1122334455667788ULL};
  std::array<std::uint8_t, udp_wire::kDatagramSize> got{};
  udp_wire::encode(d, got);
  // Written out by hand from the table in udp_datagram.hpp.
  const std::array<std::uint8_t, 40> expected{
      'B',  'D',  'C',  'N',  1,    0,    3,    0,      // magic, version, flags, len, reserved
      0x08, 0x07, 0x06, 0x05, 0x04, 0x03, 0x02, 0x01,   // sender id LE
      0xD4, 0xC3, 0xB2, 0xA1,                           // sequence LE
      0xEF, 0xCD, 0xAB, 0x81,                           // id LE, bit 31 = extended
      0xDE, 0xAD, 0xBE, 0,    0,    0,    0,    0,      // data, zero past len
      0x88, 0x77, 0x66, 0x55, 0x44, 0x33, 0x22, 0x11};  // send time LE
  EXPECT_EQ(got, expected);
  EXPECT_EQ(udp_wire::kDatagramSize, 40U);
}

TEST(UdpWire, DecodeRoundTripsAndRejectsMalformed) {
  const udp_wire::Datagram d{42, 7, make_frame(0x7FF, {1, 2, 3, 4, 5, 6, 7, 8}), 123456789};
  std::array<std::uint8_t, udp_wire::kDatagramSize> buf{};
  udp_wire::encode(d, buf);
  const auto back = udp_wire::decode(buf);
  ASSERT_TRUE(back.has_value());
  EXPECT_EQ(back->sender_id, 42U);
  EXPECT_EQ(back->sequence, 7U);
  EXPECT_TRUE(same_frame(back->frame, d.frame));
  EXPECT_EQ(back->send_time_ns, 123456789U);

  auto mutated = [&](std::size_t at, std::uint8_t value) {
    auto copy = buf;
    copy[at] = value;
    return udp_wire::decode(copy);
  };
  EXPECT_FALSE(mutated(0, 'X'));                             // magic
  EXPECT_FALSE(mutated(4, 2));                               // version
  EXPECT_FALSE(mutated(6, 9));                               // length > 8
  EXPECT_FALSE(mutated(21, 0x08));                           // standard id 0x8FF
  EXPECT_FALSE(mutated(23, 0xA0));                           // bit 29 with extended
  EXPECT_TRUE(mutated(5, 0xFF));                             // flags: ignored
  EXPECT_TRUE(mutated(7, 0xFF));                             // reserved: ignored
  EXPECT_FALSE(udp_wire::decode(std::span(buf).first(39)));  // short
  std::vector<std::uint8_t> longer(buf.begin(), buf.end());
  longer.push_back(0);
  EXPECT_FALSE(udp_wire::decode(longer));                           // long
  EXPECT_FALSE(udp_wire::decode(std::span<const std::uint8_t>()));  // empty

  // Garbage past `len` must not reach the frame.
  auto dirty = buf;
  dirty[6] = 2;
  const auto short_frame = udp_wire::decode(dirty);
  ASSERT_TRUE(short_frame.has_value());
  EXPECT_EQ(short_frame->frame.data[2], 0);
}

// ---- Buses ----------------------------------------------------------------------------------

std::vector<can::Frame> assorted_frames() {
  std::vector<can::Frame> frames;
  for (std::uint8_t len = 0; len <= 8; ++len) {
    can::Frame f{static_cast<std::uint32_t>(0x100 + len), len, {}};
    for (std::uint8_t i = 0; i < len; ++i) f.data[i] = static_cast<std::uint8_t>(0xA0 + 17 * i);
    frames.push_back(f);
  }
  frames.push_back(make_frame(0x000, {0}));
  frames.push_back(make_frame(0x7FF, {0xFF, 0xFF}));
  frames.push_back(make_frame(kExtendedIdFlag | 0x0, {1}));
  frames.push_back(make_frame(kExtendedIdFlag | 0x123, {2, 3}));  // not the same as standard 0x123
  frames.push_back(make_frame(0x123, {2, 3}));
  frames.push_back(make_frame(kExtendedIdFlag | kExtendedIdMask, {9, 8, 7, 6, 5, 4, 3, 2}));
  return frames;
}

void expect_frames_pass(Bus& from, Bus& to) {
  const auto frames = assorted_frames();
  for (const can::Frame& f : frames) ASSERT_EQ(from.send(f), BusStatus::kOk);
  TimedFrame got{};
  for (const can::Frame& f : frames) {
    ASSERT_EQ(receive_within(to, got, 2000), BusStatus::kOk) << "missing " << test::describe(f);
    EXPECT_TRUE(same_frame(got.frame, f))
        << test::describe(got.frame) << " != " << test::describe(f);
  }
}

class UdpBothModes : public ::testing::TestWithParam<bool> {
 protected:
  std::string url() const {
    return GetParam() ? test::unique_multicast_url() : test::unique_unicast_url();
  }
};

TEST_P(UdpBothModes, FramesArriveIntactBothWays) {
  const std::string u = url();
  auto a = open_bus(u);
  auto b = open_bus(u);
  expect_frames_pass(*a, *b);
  expect_frames_pass(*b, *a);
  EXPECT_EQ(a->stats().tx, assorted_frames().size());
  EXPECT_EQ(b->stats().rx, assorted_frames().size());
  EXPECT_EQ(b->stats().rx_errors, 0U);
}

TEST_P(UdpBothModes, OwnFramesAreNotReceived) {
  const std::string u = url();
  auto a = open_bus(u);
  auto b = open_bus(u);
  ASSERT_EQ(a->send(make_frame(0x1, {1})), BusStatus::kOk);
  TimedFrame got{};
  ASSERT_EQ(receive_within(*b, got, 2000), BusStatus::kOk);  // so it has surely looped back to a
  EXPECT_EQ(receive_within(*a, got, 100), BusStatus::kWouldBlock);
  EXPECT_EQ(a->stats().rx, 0U);
  EXPECT_EQ(a->stats().rx_errors, 0U) << "own frames are not errors";
}

TEST_P(UdpBothModes, ThreeMembersFanOut) {
  const std::string u = url();
  auto a = open_bus(u);
  auto b = open_bus(u);
  auto c = open_bus(u);
  ASSERT_EQ(b->send(make_frame(0x22, {2})), BusStatus::kOk);
  TimedFrame got{};
  for (Bus* r : {a.get(), c.get()}) {
    ASSERT_EQ(receive_within(*r, got, 2000), BusStatus::kOk);
    EXPECT_EQ(got.frame.id, 0x22U);
    EXPECT_EQ(receive_within(*r, got, 50), BusStatus::kWouldBlock) << "duplicate";
  }
  EXPECT_EQ(receive_within(*b, got, 50), BusStatus::kWouldBlock);
}

TEST_P(UdpBothModes, TimestampIsBetweenSendAndReceive) {
  const std::string u = url();
  auto a = open_bus(u);
  auto b = open_bus(u);
  const std::uint64_t before = monotonic_now_ns();
  ASSERT_EQ(a->send(make_frame(0x5, {})), BusStatus::kOk);
  TimedFrame got{};
  ASSERT_EQ(receive_within(*b, got, 2000), BusStatus::kOk);
  const std::uint64_t after = monotonic_now_ns();
  // The realtime->monotonic conversion is good to a few µs; allow 1 ms of slack either side.
  EXPECT_GE(got.rx_time_ns + 1'000'000, before);
  EXPECT_LE(got.rx_time_ns, after + 1'000'000);
}

TEST_P(UdpBothModes, FiltersPassOnlyListedIds) {
  const std::string u = url();
  auto a = open_bus(u);
  auto b = open_bus(u);
  const std::uint32_t ids[] = {0x200};
  b->set_filters(ids);
  a->send(make_frame(0x201, {}));
  a->send(make_frame(0x200, {7}));
  TimedFrame got{};
  ASSERT_EQ(receive_within(*b, got, 2000), BusStatus::kOk);
  EXPECT_EQ(got.frame.id, 0x200U);
  EXPECT_EQ(receive_within(*b, got, 50), BusStatus::kWouldBlock);
}

INSTANTIATE_TEST_SUITE_P(Modes, UdpBothModes, ::testing::Values(true, false),
                         [](const auto& param_info) {
                           return param_info.param ? "Multicast" : "Unicast";
                         });

TEST(Udp, NameIsUdpAndPort) {
  auto a = open_bus("udp:239.255.77.1:42042");
  EXPECT_EQ(a->name(), "udp42042");
  EXPECT_GE(a->fd(), 0);
}

// A plain socket that plays by the same network rules (lo only, TTL 0) to send hand-made junk.
class RawSender {
 public:
  RawSender() : fd_(socket(AF_INET, SOCK_DGRAM, 0)) {
    const in_addr lo{htonl(INADDR_LOOPBACK)};
    const int ttl = 0;
    if (fd_ < 0 || setsockopt(fd_, IPPROTO_IP, IP_MULTICAST_IF, &lo, sizeof(lo)) != 0 ||
        setsockopt(fd_, IPPROTO_IP, IP_MULTICAST_TTL, &ttl, sizeof(ttl)) != 0) {
      ADD_FAILURE() << "raw socket setup failed";
    }
  }
  ~RawSender() { close(fd_); }
  void send_to(const std::string& url, std::span<const std::uint8_t> bytes) {
    // url is udp:A.B.C.D:PORT
    const std::string rest = url.substr(4);
    const auto colon = rest.rfind(':');
    sockaddr_in to{};
    to.sin_family = AF_INET;
    to.sin_port = htons(static_cast<std::uint16_t>(std::stoi(rest.substr(colon + 1))));
    ASSERT_EQ(inet_pton(AF_INET, rest.substr(0, colon).c_str(), &to.sin_addr), 1);
    ASSERT_EQ(
        sendto(fd_, bytes.data(), bytes.size(), 0, reinterpret_cast<sockaddr*>(&to), sizeof(to)),
        static_cast<ssize_t>(bytes.size()));
  }

 private:
  int fd_;
};

TEST(Udp, MalformedDatagramsAreDroppedAndCounted) {
  const std::string u = test::unique_multicast_url();
  auto b = open_bus(u);
  RawSender raw;
  std::array<std::uint8_t, udp_wire::kDatagramSize> good{};
  udp_wire::encode({0xFEEDU, 0, make_frame(0x321, {4, 5}), monotonic_now_ns()}, good);

  std::vector<std::vector<std::uint8_t>> junk;
  junk.emplace_back();                              // empty
  junk.emplace_back(good.begin(), good.end() - 1);  // 39 bytes
  junk.emplace_back(good.begin(), good.end());
  junk.back().push_back(0);       // 41 bytes
  junk.emplace_back(1000, 0x42);  // large
  for (const auto& [at, value] : std::vector<std::pair<std::size_t, std::uint8_t>>{{0, 'b'},
                                                                                   {3, 0},
                                                                                   {4, 0},
                                                                                   {4, 2},
                                                                                   {6, 9},
                                                                                   {6, 255},
                                                                                   {21, 0x08},
                                                                                   {23, 0x20},
                                                                                   {23, 0xC0}}) {
    junk.emplace_back(good.begin(), good.end());
    junk.back()[at] = value;
  }
  for (const auto& j : junk) raw.send_to(u, j);
  raw.send_to(u, good);

  TimedFrame got{};
  ASSERT_EQ(receive_within(*b, got, 2000), BusStatus::kOk);
  EXPECT_TRUE(same_frame(got.frame, make_frame(0x321, {4, 5})));
  EXPECT_EQ(b->stats().rx_errors, junk.size());
  EXPECT_EQ(b->stats().rx, 1U);
}

TEST(Udp, FullReceiveQueueIsCountedAsDropped) {
  const std::string u = test::unique_multicast_url();
  auto a = open_bus(u);
  auto b = open_bus(u);
  // Far more than a receive buffer holds (net.core.rmem_max caps SO_RCVBUF), without reading.
  constexpr std::uint32_t kSent = 50'000;
  std::uint32_t sent = 0;
  for (std::uint32_t i = 0; i < kSent; ++i) {
    if (a->send(seq_frame(0x77, i)) == BusStatus::kOk) ++sent;
  }
  ASSERT_GT(sent, kSent / 2);
  std::uint64_t received = 0;
  std::int64_t last = -1;
  TimedFrame got{};
  while (receive_within(*b, got, 200) == BusStatus::kOk) {
    const auto s = static_cast<std::int64_t>(seq_of(got.frame));
    EXPECT_GT(s, last);
    last = s;
    ++received;
  }
  const BusStats st = b->stats();
  EXPECT_GT(st.rx_dropped, 0U) << "the queue never overflowed: test did not test anything";
  EXPECT_EQ(received + st.rx_dropped, sent);
}

TEST(Udp, AddressPolicyRefusesEverythingThatCouldLeaveTheHost) {
  const std::vector<std::string> refused = {
      "udp:10.0.0.1:42000",  "udp:192.168.1.10:42000",    "udp:8.8.8.8:53",
      "udp:0.0.0.0:42000",   "udp:255.255.255.255:42000", "udp:169.254.1.1:42000",
      "udp:192.0.2.2:42000", "udp:240.0.0.1:42000",       "udp:223.255.255.255:42000",
      "udp:128.0.0.1:42000"};
  for (const auto& u : refused) {
    try {
      open_bus(u);
      ADD_FAILURE() << u << " was accepted";
    } catch (const BusError& e) {
      EXPECT_NE(std::string(e.what()).find("not allowed"), std::string::npos) << e.what();
      EXPECT_EQ(std::string(e.what()).rfind(u, 0), 0U) << "message should start with the URL";
    }
  }
  EXPECT_THROW(open_bus("udp:127.255.255.255:42000"), BusError);  // broadcast on lo
}

TEST(Udp, MalformedUrlsAreRefusedWithAClearLine) {
  for (const char* u :
       {"udp:", "udp:239.255.42.1", "udp:239.255.42.1:", "udp:239.255.42.1:0",
        "udp:239.255.42.1:65536", "udp:239.255.42.1:abc", "udp:239.255.42.1:42000x",
        "udp:localhost:42000", "udp:239.255.42:42000", "udp::42000", "udp:239.255.42.1:42000:1",
        "udp:127.0.0.1:65530", "udp:[::1]:42000", "udp:239.255.42.1:-1"}) {
    try {
      open_bus(u);
      ADD_FAILURE() << u << " was accepted";
    } catch (const BusError& e) {
      const std::string what = e.what();
      EXPECT_EQ(what.find('\n'), std::string::npos);
      EXPECT_EQ(what.rfind(u, 0), 0U) << what;
    }
  }
}

TEST(Udp, AllowedAddressesOpen) {
  EXPECT_NO_THROW(open_bus(test::unique_multicast_url()));
  EXPECT_NO_THROW(open_bus("udp:127.0.0.2:" + std::to_string(20000 + test::random_u64() % 40000)));
  EXPECT_NO_THROW(
      open_bus("udp:224.0.0.251:" + std::to_string(20000 + test::random_u64() % 40000)));
}

TEST(Udp, UnicastBusHoldsEightMembers) {
  const std::string u = test::unique_unicast_url();
  std::vector<std::unique_ptr<Bus>> members;
  for (int i = 0; i < kUdpUnicastPorts; ++i) members.push_back(open_bus(u));
  try {
    open_bus(u);
    FAIL() << "ninth member accepted";
  } catch (const BusError& e) {
    EXPECT_NE(std::string(e.what()).find("bus full"), std::string::npos) << e.what();
  }
  ASSERT_EQ(members[5]->send(make_frame(0x55, {5})), BusStatus::kOk);
  TimedFrame got{};
  for (int i = 0; i < kUdpUnicastPorts; ++i) {
    if (i == 5) continue;
    ASSERT_EQ(receive_within(*members[i], got, 2000), BusStatus::kOk) << i;
    EXPECT_EQ(got.frame.id, 0x55U);
  }
  members.resize(3);
  EXPECT_NO_THROW(open_bus(u)) << "ports of closed members are free again";
}

// ---- Two processes --------------------------------------------------------------------------

// The child echoes every 0x100 frame as 0x101 with the same data until it hears 0x1FF. The parent
// keeps sending until it has N distinct echoes, because the child joins the group at its own pace.
TEST(UdpProcesses, ForkedChildEchoesFrames) {
  const std::string u = test::unique_multicast_url();
  auto parent_bus = open_bus(u);
  constexpr std::uint32_t kEchoes = 20;
  constexpr std::uint32_t kStopId = 0x1FF;
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    int code = 3;
    try {
      auto bus = open_bus(u);
      std::uint32_t echoed = 0;
      TimedFrame tf{};
      const std::uint64_t deadline = monotonic_now_ns() + 10'000'000'000ULL;
      code = 4;  // timed out
      while (monotonic_now_ns() < deadline) {
        if (receive_within(*bus, tf, 100) != BusStatus::kOk) continue;
        if (tf.frame.id == kStopId) {
          code = echoed >= kEchoes ? 0 : 6;
          break;
        }
        if (tf.frame.id != 0x100) continue;
        tf.frame.id = 0x101;
        if (bus->send(tf.frame) == BusStatus::kOk) ++echoed;
      }
    } catch (...) {
      code = 5;
    }
    _exit(code);
  }
  std::set<std::uint32_t> echoes;
  bool corrupt = false;
  const std::uint64_t deadline = monotonic_now_ns() + 10'000'000'000ULL;
  std::uint32_t seq = 0;
  TimedFrame tf{};
  while (echoes.size() < kEchoes && monotonic_now_ns() < deadline) {
    parent_bus->send(seq_frame(0x100, seq++));
    while (receive_within(*parent_bus, tf, 5) == BusStatus::kOk) {
      if (tf.frame.id != 0x101 || tf.frame.len != 4 || seq_of(tf.frame) >= seq) corrupt = true;
      echoes.insert(seq_of(tf.frame));
    }
  }
  // Tell the child to stop, repeatedly (a datagram could be lost), for at most 2 s.
  int status = 0;
  pid_t done = 0;
  for (int i = 0; i < 200 && done == 0; ++i) {
    parent_bus->send(make_frame(kStopId, {}));
    usleep(10'000);
    done = waitpid(pid, &status, WNOHANG);
  }
  if (done == 0) {
    kill(pid, SIGKILL);
    waitpid(pid, &status, 0);
    FAIL() << "child did not finish";
  }
  EXPECT_FALSE(corrupt);
  EXPECT_GE(echoes.size(), kEchoes);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << "3: no bus, 4: timeout, 5: exception, 6: too few echoes";
}

}  // namespace
}  // namespace boomdamp::bus
