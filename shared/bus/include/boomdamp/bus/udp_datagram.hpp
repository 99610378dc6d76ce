// The wire format of the udp: bus: one CAN frame per UDP datagram, always 40 bytes.
//
//   offset size  field
//        0    4  magic "BDCN" (0x42 0x44 0x43 0x4E)
//        4    1  version, = 1
//        5    1  flags: none defined in version 1; senders write 0, receivers ignore them
//        6    1  length = DLC, 0..8
//        7    1  reserved, senders write 0, receivers ignore it
//        8    8  sender id, u64 LE: random per Bus object, so a member drops its own frames
//       16    4  sequence, u32 LE: per sender, from 0, +1 per frame sent (wraps)
//       20    4  CAN id, u32 LE: bit 31 = extended id (kExtendedIdFlag); then <= 0x1FFFFFFF,
//                else <= 0x7FF; bits 29..30 must be 0
//       24    8  data bytes; those past `length` are sent as 0 and ignored
//       32    8  send time, u64 LE: the sender's CLOCK_MONOTONIC in ns (same host)
//   total 40
//
// All multi-byte fields are little endian, packed by hand (no struct casts), so the format does not
// depend on the compiler's layout. A datagram of any other size, or that fails a check above, is
// dropped and counted as rx_errors.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>

#include "boomdamp/can/codec.hpp"

namespace boomdamp::bus::udp_wire {

inline constexpr std::size_t kDatagramSize = 40;
inline constexpr std::array<std::uint8_t, 4> kMagic{'B', 'D', 'C', 'N'};
inline constexpr std::uint8_t kVersion = 1;

struct Datagram {
  std::uint64_t sender_id;
  std::uint32_t sequence;
  can::Frame frame;
  std::uint64_t send_time_ns;
};

// Writes the 40 bytes; the frame must satisfy is_valid_frame() (the caller checks).
void encode(const Datagram& d, std::span<std::uint8_t, kDatagramSize> out) noexcept;

// nullopt for anything but a well-formed version-1 datagram of exactly kDatagramSize bytes.
std::optional<Datagram> decode(std::span<const std::uint8_t> bytes) noexcept;

}  // namespace boomdamp::bus::udp_wire
