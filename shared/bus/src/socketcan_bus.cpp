// socketcan:IFACE: a raw CAN socket (PF_CAN, SOCK_RAW, CAN_RAW), as on the machine.
//
// - Non-blocking; send() is one send(2), receive() one recvmsg(2) into preallocated buffers.
// - A full transmit queue shows up as ENOBUFS (the CAN qdisc's answer) or EAGAIN: kWouldBlock,
//   or kBusOff while the last error frame said bus-off (the queue is stopped then).
// - ENETDOWN / ENXIO / ENODEV (interface down, or the USB adapter unplugged): kDown.
// - set_filters() becomes CAN_RAW_FILTER: the kernel drops unwanted ids before they cost a wakeup.
// - Error frames are enabled with CAN_RAW_ERR_FILTER for everything but lost arbitration, which is
//   normal operation on a shared bus, not a fault. Each is counted; bus-off and controller
//   problems (error passive, overflows) are counted and recorded in BusStats, and receive() reports
//   them as kBusOff / kError. CAN_ERR_RESTARTED (or any data frame) clears the bus-off state.
// - Receive timestamps: SO_TIMESTAMPNS, the kernel's stamp at reception, which is CLOCK_REALTIME;
//   converted to CLOCK_MONOTONIC by kernel_realtime_to_monotonic_ns() (bus.cpp). SO_TIMESTAMPING
//   would offer hardware stamps, but those are on the adapter's clock, still not monotonic.
// - rx_dropped: the kernel's count of frames dropped because our socket queue was full (SO_MEMINFO
//   in stats(), SO_RXQ_OVFL on received frames as a fallback).
#include <errno.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <sys/socket.h>
#include <unistd.h>

#include <array>
#include <cstring>
#include <string>

#include "bus_internal.hpp"

namespace boomdamp::bus::detail {
namespace {

constexpr can_err_mask_t kErrorMask = CAN_ERR_MASK & ~static_cast<can_err_mask_t>(CAN_ERR_LOSTARB);

bool is_down_errno(int err) { return err == ENETDOWN || err == ENXIO || err == ENODEV; }

class SocketCanBus final : public Bus {
 public:
  SocketCanBus(int fd, std::string iface) : fd_(fd), iface_(std::move(iface)) {}
  ~SocketCanBus() override { close(fd_); }

  BusStatus send(const can::Frame& frame) override {
    if (!is_valid_frame(frame)) {
      tx_dropped_.add();
      return BusStatus::kError;
    }
    can_frame cf{};
    // kExtendedIdFlag == CAN_EFF_FLAG, so the id goes through unchanged.
    cf.can_id = frame.id;
    cf.len = frame.len;
    std::memcpy(cf.data, frame.data.data(), frame.len);
    const ssize_t n = ::send(fd_, &cf, sizeof(cf), MSG_DONTWAIT | MSG_NOSIGNAL);
    if (n == static_cast<ssize_t>(sizeof(cf))) {
      tx_.add();
      return BusStatus::kOk;
    }
    tx_dropped_.add();
    if (n < 0 && (errno == ENOBUFS || errno == EAGAIN || errno == EWOULDBLOCK)) {
      return bus_off_.load(std::memory_order_relaxed) ? BusStatus::kBusOff : BusStatus::kWouldBlock;
    }
    if (n < 0 && is_down_errno(errno)) return BusStatus::kDown;
    return BusStatus::kError;
  }

  BusStatus receive(TimedFrame& out) override {
    // A frame the kernel filter passed but we cannot use (remote request) is skipped, boundedly.
    for (int attempt = 0; attempt < 64; ++attempt) {
      can_frame cf{};
      iovec iov{&cf, sizeof(cf)};
      msghdr msg{};
      msg.msg_iov = &iov;
      msg.msg_iovlen = 1;
      msg.msg_control = control_.data();
      msg.msg_controllen = sizeof(control_);
      const ssize_t n = recvmsg(fd_, &msg, MSG_DONTWAIT);
      if (n < 0) {
        if (errno == EAGAIN || errno == EWOULDBLOCK) return BusStatus::kWouldBlock;
        if (errno == EINTR) continue;
        if (is_down_errno(errno)) return BusStatus::kDown;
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
          std::uint32_t drops = 0;
          std::memcpy(&drops, CMSG_DATA(c), sizeof(drops));
          rx_dropped_.store(drops, std::memory_order_relaxed);
        }
      }
      // CAN FD frames cannot arrive (CAN_RAW_FD_FRAMES is off); anything but a whole can_frame is
      // a broken read.
      if (n != static_cast<ssize_t>(sizeof(cf)) || (msg.msg_flags & MSG_TRUNC) != 0 ||
          cf.len > CAN_MAX_DLEN) {
        rx_errors_.add();
        return BusStatus::kError;
      }
      if ((cf.can_id & CAN_ERR_FLAG) != 0) return on_error_frame(cf);
      if ((cf.can_id & CAN_RTR_FLAG) != 0) continue;
      bus_off_.store(false, std::memory_order_relaxed);  // we hear the bus, so we are on it
      out.frame.id = (cf.can_id & CAN_EFF_FLAG) != 0 ? (cf.can_id & (CAN_EFF_FLAG | CAN_EFF_MASK))
                                                     : (cf.can_id & CAN_SFF_MASK);
      out.frame.len = cf.len;
      out.frame.data = {};
      std::memcpy(out.frame.data.data(), cf.data, cf.len);
      out.rx_time_ns = have_stamp ? kernel_realtime_to_monotonic_ns(stamp) : monotonic_now_ns();
      rx_.add();
      return BusStatus::kOk;
    }
    return BusStatus::kWouldBlock;
  }

  int fd() const override { return fd_; }
  bool wait_readable(int timeout_ms) override { return poll_readable(fd_, timeout_ms); }
  std::string_view name() const override { return iface_; }

  BusStats stats() const override {
    BusStats s;
    s.tx = tx_.get();
    s.rx = rx_.get();
    s.tx_dropped = tx_dropped_.get();
    s.rx_dropped = socket_rx_drops(fd_, rx_dropped_.load(std::memory_order_relaxed));
    s.rx_errors = rx_errors_.get();
    s.error_frames = error_frames_.get();
    s.bus_off = bus_off_count_.get();
    s.controller_problems = controller_problems_.get();
    s.last_error_class = last_error_class_.load(std::memory_order_relaxed);
    s.last_controller_status = last_controller_status_.load(std::memory_order_relaxed);
    return s;
  }

  void set_filters(std::span<const std::uint32_t> ids) override {
    std::array<can_filter, kMaxFilterIds> filters{};
    if (ids.size() > kMaxFilterIds) {
      // Accept everything (bus.hpp): one filter that matches any id.
      filters[0] = {0, 0};
      setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_FILTER, filters.data(), sizeof(can_filter));
      return;
    }
    for (std::size_t i = 0; i < ids.size(); ++i) {
      const bool ext = (ids[i] & kExtendedIdFlag) != 0;
      // The mask includes EFF and RTR so that 0x123 does not also match extended 0x00000123 or a
      // remote request for 0x123.
      filters[i].can_id = ids[i];
      filters[i].can_mask = CAN_EFF_FLAG | CAN_RTR_FLAG | (ext ? CAN_EFF_MASK : CAN_SFF_MASK);
    }
    // Zero filters is valid and means "no frames" (error frames still come, by their own filter).
    // This cannot fail for a well-formed array on an open CAN_RAW socket; there is nobody to tell
    // on the RT side, and rx then shows what the filter did.
    setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_FILTER, ids.empty() ? nullptr : filters.data(),
               static_cast<socklen_t>(ids.size() * sizeof(can_filter)));
  }

 private:
  BusStatus on_error_frame(const can_frame& cf) {
    const std::uint32_t cls = cf.can_id & CAN_ERR_MASK;
    error_frames_.add();
    last_error_class_.store(cls, std::memory_order_relaxed);
    if ((cls & CAN_ERR_CRTL) != 0) {
      controller_problems_.add();
      last_controller_status_.store(cf.data[1], std::memory_order_relaxed);
    }
    if ((cls & CAN_ERR_RESTARTED) != 0) bus_off_.store(false, std::memory_order_relaxed);
    if ((cls & CAN_ERR_BUSOFF) != 0) {
      bus_off_count_.add();
      bus_off_.store(true, std::memory_order_relaxed);
      return BusStatus::kBusOff;
    }
    return BusStatus::kError;
  }

  int fd_;
  std::string iface_;
  Counter tx_, rx_, tx_dropped_, rx_errors_, error_frames_, bus_off_count_, controller_problems_;
  std::atomic<std::uint64_t> rx_dropped_{0};
  std::atomic<std::uint32_t> last_error_class_{0};
  std::atomic<std::uint8_t> last_controller_status_{0};
  std::atomic<bool> bus_off_{false};  // written by receive(), read by send()
  alignas(cmsghdr) std::array<char, CMSG_SPACE(sizeof(timespec)) +
                                        CMSG_SPACE(sizeof(std::uint32_t)) + 64> control_{};
};

void set_option(int fd, int level, int option, const void* value, socklen_t len,
                const std::string& url, const char* what) {
  if (setsockopt(fd, level, option, value, len) != 0) {
    const int err = errno;
    close(fd);
    throw BusError(url + ": " + errno_text(std::string("setsockopt(") + what + ")", err));
  }
}

}  // namespace

std::unique_ptr<Bus> open_socketcan(std::string_view url, std::string_view iface) {
  const std::string u(url);
  if (iface.empty() || iface.size() >= IFNAMSIZ || iface.find('/') != std::string_view::npos) {
    throw BusError(u + ": bad interface name (expected socketcan:IFACE, e.g. socketcan:can0)");
  }
  const std::string name(iface);
  const int fd = socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
  if (fd < 0) {
    const int err = errno;
    if (err == EAFNOSUPPORT) {
      throw BusError(u + ": this kernel has no CAN support (" + errno_text("socket(PF_CAN)", err) +
                     ")");
    }
    if (err == EPROTONOSUPPORT) {
      throw BusError(u + ": this kernel has no CAN_RAW support, load module can-raw (" +
                     errno_text("socket(PF_CAN, CAN_RAW)", err) + ")");
    }
    throw BusError(u + ": " + errno_text("socket(PF_CAN)", err));
  }
  const unsigned index = if_nametoindex(name.c_str());
  if (index == 0) {
    const int err = errno;
    close(fd);
    throw BusError(u + ": no such interface '" + name + "' (" + errno_text("if_nametoindex", err) +
                   ")");
  }
  const can_err_mask_t err_mask = kErrorMask;
  set_option(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &err_mask, sizeof(err_mask), u,
             "CAN_RAW_ERR_FILTER");
  const int on = 1;
  set_option(fd, SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof(on), u, "SO_TIMESTAMPNS");
  set_option(fd, SOL_SOCKET, SO_RXQ_OVFL, &on, sizeof(on), u, "SO_RXQ_OVFL");
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = static_cast<int>(index);
  if (bind(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) != 0) {
    const int err = errno;
    close(fd);
    // ENODEV: the interface exists but is not a CAN device (e.g. socketcan:lo).
    throw BusError(u + ": cannot bind to '" + name + "'" +
                   (err == ENODEV ? " (not a CAN interface)" : "") + " (" +
                   errno_text("bind", err) + ")");
  }
  return std::make_unique<SocketCanBus>(fd, name);
}

}  // namespace boomdamp::bus::detail
