// udp:ADDR:PORT: a virtual CAN bus shared by the processes of one host (sim, daemon, logger) on a
// machine without CAN. The wire format is in udp_datagram.hpp.
//
// Two modes, chosen by the address:
// - 224.0.0.0/4 (e.g. 239.255.42.1): multicast on lo. Every member joins the group on lo and sends
//   to it with IP_MULTICAST_LOOP on (that loop is what delivers to local sockets) and TTL 0, so
//   nothing is ever transmitted on a wire. SO_REUSEADDR + SO_REUSEPORT let any number of processes
//   bind the port; multicast is delivered to every one of them.
// - 127.0.0.0/8 (e.g. 127.0.0.1): for hosts where multicast on lo is unavailable. The bus is the
//   kUdpUnicastPorts ports PORT..PORT+7: a member binds the first free one and sends each frame to
//   all the others (7 sendto calls), so at most 8 members.
// Any other address is refused: the network policy allows traffic only to loopback or to multicast
// that cannot leave the host.
//
// Receiving is restricted to this host on three levels, because a valid datagram injected from the
// LAN would be a valve command: the socket is bound to the group (or loopback) address, not
// INADDR_ANY, so unicast to the port from eth0 is not delivered; IP_MULTICAST_ALL is off, so only
// the group joined on lo is; and every datagram whose source is not 127.0.0.0/8 is dropped and
// counted in rx_errors.
//
// Own frames (multicast loops them back) are recognised by the random 64-bit sender id and dropped
// silently. rx_time_ns is the kernel's SO_TIMESTAMPNS stamp on CLOCK_MONOTONIC (bus.cpp).
#include <arpa/inet.h>
#include <errno.h>
#include <netinet/in.h>
#include <sys/random.h>
#include <sys/socket.h>
#include <unistd.h>

#include <array>
#include <charconv>
#include <cstring>
#include <string>

#include "boomdamp/bus/udp_datagram.hpp"
#include "bus_internal.hpp"

namespace boomdamp::bus::detail {
namespace {

// At most this many datagrams (own, malformed or filtered) are read per receive() before it gives
// up with kWouldBlock, so a flood cannot hold the RT thread past its deadline.
constexpr int kMaxDatagramsPerReceive = 64;
// Asked of the kernel (capped by net.core.rmem_max): room for bursts while the receiver is busy.
constexpr int kReceiveBufferBytes = 1 << 20;

bool is_loopback(in_addr_t host_order) { return (host_order >> 24) == 127; }
bool is_multicast(in_addr_t host_order) { return (host_order >> 28) == 0xE; }

class Fd {
 public:
  explicit Fd(int fd) : fd_(fd) {}
  ~Fd() {
    if (fd_ >= 0) close(fd_);
  }
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  int get() const { return fd_; }
  int release() {
    const int fd = fd_;
    fd_ = -1;
    return fd;
  }

 private:
  int fd_;
};

class UdpBus final : public Bus {
 public:
  UdpBus(int fd, std::uint64_t sender_id, std::string name, std::array<sockaddr_in, 8> peers,
         std::size_t peer_count)
      : fd_(fd),
        sender_id_(sender_id),
        name_(std::move(name)),
        peers_(peers),
        peer_count_(peer_count) {}

  ~UdpBus() override { close(fd_); }

  BusStatus send(const can::Frame& frame) override {
    if (!is_valid_frame(frame)) {
      tx_dropped_.add();
      return BusStatus::kError;
    }
    std::array<std::uint8_t, udp_wire::kDatagramSize> buf;
    udp_wire::encode({sender_id_, sequence_, frame, monotonic_now_ns()}, buf);
    BusStatus status = BusStatus::kOk;
    for (std::size_t i = 0; i < peer_count_; ++i) {
      const ssize_t n = sendto(fd_, buf.data(), buf.size(), MSG_DONTWAIT | MSG_NOSIGNAL,
                               reinterpret_cast<const sockaddr*>(&peers_[i]), sizeof(peers_[i]));
      if (n == static_cast<ssize_t>(buf.size())) continue;
      if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == ENOBUFS)) {
        status = BusStatus::kWouldBlock;
      } else if (n < 0 && (errno == ENETDOWN || errno == ENETUNREACH || errno == ENODEV)) {
        status = BusStatus::kDown;
      } else {
        status = BusStatus::kError;
      }
    }
    if (status != BusStatus::kOk) {
      tx_dropped_.add();
      return status;
    }
    ++sequence_;
    tx_.add();
    return BusStatus::kOk;
  }

  BusStatus receive(TimedFrame& out) override {
    for (int i = 0; i < kMaxDatagramsPerReceive; ++i) {
      // One byte more than a datagram, so an oversized one is seen as such even without MSG_TRUNC.
      std::array<std::uint8_t, udp_wire::kDatagramSize + 1> buf;
      iovec iov{buf.data(), buf.size()};
      sockaddr_in from{};
      msghdr msg{};
      msg.msg_name = &from;
      msg.msg_namelen = sizeof(from);
      msg.msg_iov = &iov;
      msg.msg_iovlen = 1;
      msg.msg_control = control_.data();
      msg.msg_controllen = sizeof(control_);
      const ssize_t n = recvmsg(fd_, &msg, MSG_DONTWAIT);
      if (n < 0) {
        if (errno == EAGAIN || errno == EWOULDBLOCK) return BusStatus::kWouldBlock;
        if (errno == EINTR) continue;
        rx_errors_.add();
        return BusStatus::kError;
      }
      timespec stamp{};
      bool have_stamp = false;
      for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c != nullptr; c = CMSG_NXTHDR(&msg, c)) {
        if (c->cmsg_level != SOL_SOCKET) continue;
        if (c->cmsg_type == SCM_TIMESTAMPNS && c->cmsg_len >= CMSG_LEN(sizeof(stamp))) {
          std::memcpy(&stamp, CMSG_DATA(c), sizeof(stamp));
          have_stamp = true;
        } else if (c->cmsg_type == SO_RXQ_OVFL && c->cmsg_len >= CMSG_LEN(sizeof(std::uint32_t))) {
          std::uint32_t drops = 0;  // the socket's total since creation
          std::memcpy(&drops, CMSG_DATA(c), sizeof(drops));
          rx_dropped_.store(drops, std::memory_order_relaxed);
        }
      }
      if (from.sin_family != AF_INET || !is_loopback(ntohl(from.sin_addr.s_addr)) ||
          (msg.msg_flags & MSG_TRUNC) != 0) {
        rx_errors_.add();
        continue;
      }
      const auto d = udp_wire::decode(std::span<const std::uint8_t>(buf.data(), n));
      if (!d) {
        rx_errors_.add();
        continue;
      }
      if (d->sender_id == sender_id_) continue;  // our own, looped back
      if (!filter_.accepts(d->frame.id)) continue;
      out.frame = d->frame;
      out.rx_time_ns = have_stamp ? kernel_realtime_to_monotonic_ns(stamp) : monotonic_now_ns();
      rx_.add();
      return BusStatus::kOk;
    }
    return BusStatus::kWouldBlock;
  }

  int fd() const override { return fd_; }
  bool wait_readable(int timeout_ms) override { return poll_readable(fd_, timeout_ms); }
  std::string_view name() const override { return name_; }

  BusStats stats() const override {
    BusStats s;
    s.tx = tx_.get();
    s.rx = rx_.get();
    s.tx_dropped = tx_dropped_.get();
    s.rx_dropped = socket_rx_drops(fd_, rx_dropped_.load(std::memory_order_relaxed));
    s.rx_errors = rx_errors_.get();
    return s;
  }

  void set_filters(std::span<const std::uint32_t> ids) override { filter_.set(ids); }

 private:
  int fd_;
  std::uint64_t sender_id_;
  std::string name_;
  std::array<sockaddr_in, 8> peers_;
  std::size_t peer_count_;
  std::uint32_t sequence_ = 0;
  IdFilter filter_;
  Counter tx_, rx_, tx_dropped_, rx_errors_;
  std::atomic<std::uint64_t> rx_dropped_{0};
  // Preallocated ancillary buffer: timestamp + drop counter, aligned as cmsghdr requires.
  alignas(cmsghdr) std::array<char, CMSG_SPACE(sizeof(timespec)) +
                                        CMSG_SPACE(sizeof(std::uint32_t)) + 64> control_{};
};
static_assert(kUdpUnicastPorts <= 8);

void set_int_option(int fd, int level, int option, int value, std::string_view url,
                    const char* what) {
  if (setsockopt(fd, level, option, &value, sizeof(value)) != 0) {
    throw BusError(std::string(url) + ": " +
                   errno_text(std::string("setsockopt(") + what + ")", errno));
  }
}

sockaddr_in make_addr(in_addr_t host_order, std::uint16_t port) {
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(host_order);
  a.sin_port = htons(port);
  return a;
}

}  // namespace

std::unique_ptr<Bus> open_udp(std::string_view url, std::string_view address) {
  const std::string u(url);
  const auto colon = address.rfind(':');
  if (colon == std::string_view::npos) {
    throw BusError(u + ": expected udp:ADDR:PORT, e.g. udp:239.255.42.1:42000");
  }
  const std::string host(address.substr(0, colon));
  const std::string_view port_text = address.substr(colon + 1);
  unsigned port = 0;
  const auto [end, ec] =
      std::from_chars(port_text.data(), port_text.data() + port_text.size(), port);
  if (port_text.empty() || ec != std::errc{} || end != port_text.data() + port_text.size() ||
      port == 0 || port > 65535) {
    throw BusError(u + ": bad port '" + std::string(port_text) + "' (expected 1..65535)");
  }
  in_addr addr{};
  if (inet_pton(AF_INET, host.c_str(), &addr) != 1) {
    throw BusError(u + ": bad IPv4 address '" + host +
                   "' (expected dotted quad, e.g. 239.255.42.1)");
  }
  const in_addr_t ip = ntohl(addr.s_addr);
  const bool multicast = is_multicast(ip);
  if (!multicast && !is_loopback(ip)) {
    throw BusError(u + ": address " + host +
                   " not allowed: only 127.0.0.0/8 (loopback) or 224.0.0.0/4 (multicast, sent with "
                   "TTL 0 on lo) keep the bus on this host");
  }
  if (!multicast && (ip & 0xFF'FFFFU) == 0xFF'FFFFU) {
    throw BusError(u + ": " + host +
                   " is the loopback broadcast address; use a unicast one such as "
                   "127.0.0.1");
  }
  if (!multicast && port + kUdpUnicastPorts - 1 > 65535) {
    throw BusError(u + ": port too high: a loopback bus uses ports PORT..PORT+" +
                   std::to_string(kUdpUnicastPorts - 1));
  }

  Fd fd(socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0));
  if (fd.get() < 0) throw BusError(u + ": " + errno_text("socket(AF_INET, SOCK_DGRAM)", errno));

  std::array<sockaddr_in, 8> peers{};
  std::size_t peer_count = 0;
  const in_addr_t lo = INADDR_LOOPBACK;
  if (multicast) {
    set_int_option(fd.get(), SOL_SOCKET, SO_REUSEADDR, 1, url, "SO_REUSEADDR");
    set_int_option(fd.get(), SOL_SOCKET, SO_REUSEPORT, 1, url, "SO_REUSEPORT");
    const sockaddr_in bind_addr = make_addr(ip, static_cast<std::uint16_t>(port));
    if (bind(fd.get(), reinterpret_cast<const sockaddr*>(&bind_addr), sizeof(bind_addr)) != 0) {
      throw BusError(u + ": " + errno_text("bind", errno));
    }
    const in_addr lo_addr{htonl(lo)};
    if (setsockopt(fd.get(), IPPROTO_IP, IP_MULTICAST_IF, &lo_addr, sizeof(lo_addr)) != 0) {
      throw BusError(u + ": " + errno_text("setsockopt(IP_MULTICAST_IF 127.0.0.1)", errno));
    }
    set_int_option(fd.get(), IPPROTO_IP, IP_MULTICAST_TTL, 0, url, "IP_MULTICAST_TTL 0");
    set_int_option(fd.get(), IPPROTO_IP, IP_MULTICAST_LOOP, 1, url, "IP_MULTICAST_LOOP");
    set_int_option(fd.get(), IPPROTO_IP, IP_MULTICAST_ALL, 0, url, "IP_MULTICAST_ALL");
    ip_mreq mreq{};
    mreq.imr_multiaddr = addr;
    mreq.imr_interface = lo_addr;
    if (setsockopt(fd.get(), IPPROTO_IP, IP_ADD_MEMBERSHIP, &mreq, sizeof(mreq)) != 0) {
      throw BusError(u + ": " + errno_text("joining the group on lo (IP_ADD_MEMBERSHIP)", errno) +
                     "; without multicast on lo use udp:127.0.0.1:PORT");
    }
    peers[0] = make_addr(ip, static_cast<std::uint16_t>(port));
    peer_count = 1;
  } else {
    // No SO_REUSEADDR: EADDRINUSE is how a member finds the ports already taken.
    std::size_t mine = kUdpUnicastPorts;
    for (std::size_t i = 0; i < kUdpUnicastPorts && mine == kUdpUnicastPorts; ++i) {
      const sockaddr_in a = make_addr(ip, static_cast<std::uint16_t>(port + i));
      if (bind(fd.get(), reinterpret_cast<const sockaddr*>(&a), sizeof(a)) == 0) {
        mine = i;
      } else if (errno != EADDRINUSE) {
        throw BusError(u + ": " + errno_text("bind", errno));
      }
    }
    if (mine == kUdpUnicastPorts) {
      throw BusError(u + ": bus full: ports " + std::to_string(port) + ".." +
                     std::to_string(port + kUdpUnicastPorts - 1) + " are all taken");
    }
    for (std::size_t i = 0; i < kUdpUnicastPorts; ++i) {
      if (i != mine) peers[peer_count++] = make_addr(ip, static_cast<std::uint16_t>(port + i));
    }
  }
  set_int_option(fd.get(), SOL_SOCKET, SO_RCVBUF, kReceiveBufferBytes, url, "SO_RCVBUF");
  set_int_option(fd.get(), SOL_SOCKET, SO_TIMESTAMPNS, 1, url, "SO_TIMESTAMPNS");
  set_int_option(fd.get(), SOL_SOCKET, SO_RXQ_OVFL, 1, url, "SO_RXQ_OVFL");

  std::uint64_t sender_id = 0;
  if (getrandom(&sender_id, sizeof(sender_id), 0) != static_cast<ssize_t>(sizeof(sender_id))) {
    throw BusError(u + ": " + errno_text("getrandom", errno));
  }
  return std::make_unique<UdpBus>(fd.release(), sender_id, "udp" + std::to_string(port), peers,
                                  peer_count);
}

}  // namespace boomdamp::bus::detail
