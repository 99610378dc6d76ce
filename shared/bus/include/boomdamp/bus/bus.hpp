// One CAN bus interface for the real-time daemon, the simulator and the tools, whatever carries the
// frames: a SocketCAN interface, UDP multicast on loopback, an in-process loopback, or a candump
// log.
//
// The transport is picked by a URL at open_bus(), so the same binary runs on the machine
// (socketcan), on a laptop without CAN (udp), in unit tests (loopback) and against a recording
// (replay):
//   socketcan:IFACE               raw AF_CAN socket bound to IFACE (e.g. socketcan:can0)
//   udp:GROUP:PORT                CAN over UDP multicast on lo, TTL 0 (e.g. udp:239.255.42.1:42000)
//   udp:127.X.Y.Z:PORT            the same without multicast: members on ports PORT..PORT+7
//   loopback, loopback:NAME       in-process bus shared by every Bus opened with the same NAME
//   replay:FILE[?speed=N]         receive() yields a candump -L log in its own rhythm
//
// Real-time contract (STYLE.md 4): open_bus() may allocate, lock and throw; after it returns,
// send(), receive(), fd(), name() and stats() never allocate, never lock, never throw and never
// block. Each Bus object has at most one thread calling send() and at most one calling receive()
// (they may differ); stats() may be called from any thread. set_filters() and wait_readable() are
// for setup code and non-RT users: call set_filters() from the receiving thread or before it
// starts.
//
// CAN ids: can::Frame::id holds the 11-bit id of a standard frame, or the 29-bit id of an extended
// frame with kExtendedIdFlag (bit 31, SocketCAN's CAN_EFF_FLAG) set. Remote and error frames are
// not data and never come out of receive() as frames: error frames are counted and reported through
// the BusStatus, remote requests are discarded.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>

#include "boomdamp/can/codec.hpp"

namespace boomdamp::bus {

// Bit 31 of can::Frame::id marks a 29-bit extended id; the value equals CAN_EFF_FLAG on purpose so
// that the id goes to and from struct can_frame without translation.
inline constexpr std::uint32_t kExtendedIdFlag = 0x8000'0000U;
inline constexpr std::uint32_t kStandardIdMask = 0x7FFU;
inline constexpr std::uint32_t kExtendedIdMask = 0x1FFF'FFFFU;

// A data frame that a Bus may carry: standard id <= 0x7FF, or an extended id (flag set) <= 29 bits,
// and len <= 8. send() refuses anything else with kError.
constexpr bool is_valid_frame(const can::Frame& f) {
  if (f.len > 8) return false;
  if ((f.id & kExtendedIdFlag) != 0) return (f.id & ~(kExtendedIdFlag | kExtendedIdMask)) == 0;
  return f.id <= kStandardIdMask;
}

struct TimedFrame {
  can::Frame frame;
  // CLOCK_MONOTONIC, ns. The kernel's receive timestamp where there is one (socketcan, udp),
  // SO_TIMESTAMPNS is CLOCK_REALTIME, converted by kernel_realtime_to_monotonic_ns() in bus.cpp;
  // the sender's send time on loopback; the scheduled time on replay.
  std::uint64_t rx_time_ns;
};

enum class BusStatus : std::uint8_t {
  kOk,          // a frame was sent / received
  kWouldBlock,  // send: the transmit queue is full (frame dropped); receive: nothing to read now
  kError,       // send: refused or failed (frame dropped); receive: an error frame or a failed read
                // was consumed, `out` untouched, call again
  kBusOff,      // the controller is bus-off (receive: the bus-off error frame was consumed)
  kDown,        // interface down or gone (socketcan), or the replay log is exhausted
};

std::string_view to_string(BusStatus status);

// Counters since open. All are monotonic; a snapshot from stats() is consistent per counter only.
struct BusStats {
  std::uint64_t tx = 0;                     // frames handed to the transport
  std::uint64_t rx = 0;                     // frames returned by receive()
  std::uint64_t tx_dropped = 0;             // send() calls that did not send (any non-kOk status)
  std::uint64_t rx_dropped = 0;             // frames lost because our receive queue was full
                                            // (loopback ring full; the socket's SO_MEMINFO
                                            // drop count on udp and socketcan)
  std::uint64_t rx_errors = 0;              // malformed input: bad datagrams, failed/short reads
  std::uint64_t error_frames = 0;           // CAN error frames received (socketcan)
  std::uint64_t bus_off = 0;                // CAN_ERR_BUSOFF error frames (socketcan)
  std::uint64_t controller_problems = 0;    // CAN_ERR_CRTL error frames (socketcan)
  std::uint32_t last_error_class = 0;       // can_id & CAN_ERR_MASK of the last error frame
  std::uint8_t last_controller_status = 0;  // data[1] (CAN_ERR_CRTL_*) of the last CRTL frame
};

// Setup failures from open_bus(): one line, starting with the URL, saying what went wrong.
class BusError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// How many ids set_filters() keeps. A longer list disables filtering (everything is received):
// a dispatcher checks ids anyway, so too many frames is safe where silently missing ones is not.
inline constexpr std::size_t kMaxFilterIds = 64;

class Bus {
 public:
  virtual ~Bus() = default;
  Bus() = default;
  Bus(const Bus&) = delete;
  Bus& operator=(const Bus&) = delete;

  // Never blocks: a full transmit queue is kWouldBlock and the frame is dropped (and counted).
  virtual BusStatus send(const can::Frame& frame) = 0;
  // Never blocks: kWouldBlock when there is nothing to read.
  virtual BusStatus receive(TimedFrame& out) = 0;
  // A pollable fd (POLLIN when receive() may have something), or -1 (loopback, replay).
  virtual int fd() const = 0;
  // Blocks up to timeout_ms (< 0: forever) until receive() may have a frame; true if so. For non-RT
  // users only. Spurious true is possible (e.g. an own or malformed datagram).
  virtual bool wait_readable(int timeout_ms) = 0;
  // The interface name written in candump logs: IFACE, the loopback NAME, "udp<PORT>", or for
  // replay the interface of the log's first line.
  virtual std::string_view name() const = 0;
  virtual BusStats stats() const = 0;
  // Receive only frames whose id (including kExtendedIdFlag) is in `ids`; an empty list receives no
  // frames (as CAN_RAW_FILTER with no filters). Error frames are not filtered.
  virtual void set_filters(std::span<const std::uint32_t> ids) = 0;
};

// Opens the transport named by `url` (see the top of this file). Throws BusError with one clear
// line on a malformed or refused URL or when the transport cannot be opened.
std::unique_ptr<Bus> open_bus(std::string_view url);

// CLOCK_MONOTONIC in ns: the time base of TimedFrame::rx_time_ns.
std::uint64_t monotonic_now_ns() noexcept;

// Frames per receiver ring on a loopback bus, and how many Bus objects may share one NAME.
inline constexpr std::size_t kLoopbackRingCapacity = 1024;
inline constexpr std::size_t kLoopbackMaxMembers = 16;

// Members of one udp:127.X.Y.Z:PORT bus: ports PORT .. PORT + kUdpUnicastPorts - 1.
inline constexpr std::uint16_t kUdpUnicastPorts = 8;

}  // namespace boomdamp::bus
