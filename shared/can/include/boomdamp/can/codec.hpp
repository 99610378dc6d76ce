// Table-driven CAN codec for the boomdamp bus: frames <-> the typed structs generated from the DBC.
//
// encode() and decode() run on the real-time thread, so everything here is noexcept and
// allocation-free, and nothing judges physical ranges: a decoded value is what the sender said, and
// the watchdog decides whether to believe it.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <tuple>
#include <type_traits>

#include "boomdamp/can/message_table.hpp"
#include "boomdamp/can/messages.gen.hpp"

namespace boomdamp::can {

// A classic CAN data frame with a standard id, as SocketCAN's struct can_frame carries it.
struct Frame {
  std::uint32_t id;
  std::uint8_t len;
  std::array<std::uint8_t, 8> data;
};

enum class DecodeStatus : std::uint8_t { kOk, kWrongId, kWrongLength, kBadChecksum };

// Outcome of putting one physical value into a signal.
enum class PackStatus : std::uint8_t {
  kOk,
  kSaturated,  // outside the raw range: the nearest end of the range was sent
  kNotFinite,  // NaN or +-inf: physical 0 was sent (see physical_to_raw)
};

// Which signals of one encode() did not go out as asked; bit i is signal index i of the message.
struct EncodeReport {
  std::uint64_t saturated_mask = 0;
  std::uint64_t non_finite_mask = 0;
  constexpr bool ok() const { return saturated_mask == 0 && non_finite_mask == 0; }
};

// ---- Bit layout (DBC @1, Intel) ------------------------------------------------------------

// The frame payload as one little-endian 64-bit word: frame bit b is bit b of the word, which is
// exactly the DBC's Intel numbering, so a signal is a plain shift and mask.
constexpr std::uint64_t load_le64(const std::array<std::uint8_t, 8>& data) {
  std::uint64_t word = 0;
  for (std::size_t i = 0; i < data.size(); ++i) word |= std::uint64_t{data[i]} << (8 * i);
  return word;
}

constexpr void store_le64(std::array<std::uint8_t, 8>& data, std::uint64_t word) {
  for (std::size_t i = 0; i < data.size(); ++i) {
    data[i] = static_cast<std::uint8_t>(word >> (8 * i));
  }
}

constexpr std::uint64_t bit_mask(unsigned bit_length) {
  return bit_length >= 64 ? ~std::uint64_t{0} : (std::uint64_t{1} << bit_length) - 1;
}

// Requires 1 <= bit_length and start_bit + bit_length <= 64 (the table guarantees it).
constexpr std::uint64_t extract_bits(const std::array<std::uint8_t, 8>& data, unsigned start_bit,
                                     unsigned bit_length) {
  return (load_le64(data) >> start_bit) & bit_mask(bit_length);
}

// Overwrites exactly the signal's bits; bits of `bits` above bit_length are ignored.
constexpr void insert_bits(std::array<std::uint8_t, 8>& data, unsigned start_bit,
                           unsigned bit_length, std::uint64_t bits) {
  const std::uint64_t mask = bit_mask(bit_length) << start_bit;
  store_le64(data, (load_le64(data) & ~mask) | ((bits << start_bit) & mask));
}

// ---- Raw <-> physical -----------------------------------------------------------------------

constexpr std::int64_t raw_min(const SignalDesc& s) {
  return s.is_signed ? -(std::int64_t{1} << (s.bit_length - 1)) : 0;
}

constexpr std::int64_t raw_max(const SignalDesc& s) {
  return s.is_signed ? (std::int64_t{1} << (s.bit_length - 1)) - 1
                     : (std::int64_t{1} << s.bit_length) - 1;
}

constexpr double raw_to_physical(const SignalDesc& s, std::int64_t raw) {
  return static_cast<double>(raw) * s.factor + s.offset;
}

struct RawValue {
  std::int64_t raw;
  PackStatus status;
};

// Rounds to the nearest raw step (halves away from zero, so +x and -x quantise symmetrically) and
// saturates to the raw range, because a clipped value is a smaller error than a wrapped one. A
// non-finite value is a fault upstream, not a request for full scale, so it is sent as physical 0
// (raw 0 on this bus, where every offset is 0): for the valve that is neutral, never full flow.
RawValue physical_to_raw(const SignalDesc& s, double physical) noexcept;

// ---- Signal access ---------------------------------------------------------------------------

// Clamps raw to the signal's raw range (kSaturated if it had to).
constexpr PackStatus pack_raw(std::array<std::uint8_t, 8>& data, const SignalDesc& s,
                              std::int64_t raw) {
  PackStatus status = PackStatus::kOk;
  if (raw > raw_max(s)) {
    raw = raw_max(s);
    status = PackStatus::kSaturated;
  } else if (raw < raw_min(s)) {
    raw = raw_min(s);
    status = PackStatus::kSaturated;
  }
  insert_bits(data, s.start_bit, s.bit_length, static_cast<std::uint64_t>(raw));
  return status;
}

// Sign-extends signed signals.
constexpr std::int64_t unpack_raw(const std::array<std::uint8_t, 8>& data, const SignalDesc& s) {
  const std::uint64_t bits = extract_bits(data, s.start_bit, s.bit_length);
  if (s.is_signed && ((bits >> (s.bit_length - 1)) & 1U) != 0) {
    return static_cast<std::int64_t>(bits | ~bit_mask(s.bit_length));
  }
  return static_cast<std::int64_t>(bits);
}

PackStatus pack_signal(std::array<std::uint8_t, 8>& data, const SignalDesc& s,
                       double physical) noexcept;

constexpr double unpack_signal(const std::array<std::uint8_t, 8>& data, const SignalDesc& s) {
  return raw_to_physical(s, unpack_raw(data, s));
}

// ---- CRC-8 SAE J1850 -------------------------------------------------------------------------

// Polynomial x^8 + x^4 + x^3 + x^2 + 1 (0x1D), MSB first, no reflection, init 0xFF, xor-out 0xFF
// (CRC-8/SAE-J1850 in the CRC catalogue; check value over "123456789" is 0x4B). Bitwise, not a
// table: at 9 bytes per frame speed does not matter, and the loop reads like the definition.
inline constexpr std::uint8_t kCrc8J1850Init = 0xFF;
inline constexpr std::uint8_t kCrc8J1850XorOut = 0xFF;

// Feeds bytes into a running register (no final xor), so id and payload need no common buffer.
constexpr std::uint8_t crc8_j1850_update(std::uint8_t reg, std::span<const std::uint8_t> bytes) {
  for (const std::uint8_t byte : bytes) {
    reg = static_cast<std::uint8_t>(reg ^ byte);
    for (int bit = 0; bit < 8; ++bit) {
      reg = static_cast<std::uint8_t>((reg & 0x80U) != 0 ? (reg << 1) ^ 0x1DU : reg << 1);
    }
  }
  return reg;
}

constexpr std::uint8_t crc8_j1850(std::span<const std::uint8_t> bytes) {
  return static_cast<std::uint8_t>(crc8_j1850_update(kCrc8J1850Init, bytes) ^ kCrc8J1850XorOut);
}

// The bus CRC (DBC bus comment): over the id as 2 bytes little endian, then data bytes 1..len-1
// (1..7 on this bus). Including the id means a frame copied to the wrong id fails the check.
constexpr std::uint8_t frame_crc(const Frame& frame) {
  const std::array<std::uint8_t, 2> id_le{static_cast<std::uint8_t>(frame.id & 0xFFU),
                                          static_cast<std::uint8_t>((frame.id >> 8) & 0xFFU)};
  const std::size_t len = frame.len > 8 ? 8 : frame.len;
  std::uint8_t reg = crc8_j1850_update(kCrc8J1850Init, id_le);
  if (len > 1) reg = crc8_j1850_update(reg, std::span(frame.data).subspan(1, len - 1));
  return static_cast<std::uint8_t>(reg ^ kCrc8J1850XorOut);
}

// ---- Messages --------------------------------------------------------------------------------

// Id, length and CRC, in that order: the cheapest rejection first, and the CRC only over a frame
// whose length is known to be right.
constexpr DecodeStatus check_frame(const Frame& frame, const MessageDesc& desc) {
  if (frame.id != desc.id) return DecodeStatus::kWrongId;
  if (frame.len != desc.dlc) return DecodeStatus::kWrongLength;
  const auto sent =
      static_cast<std::uint8_t>(unpack_raw(frame.data, desc.signals[desc.crc_signal]));
  return sent == frame_crc(frame) ? DecodeStatus::kOk : DecodeStatus::kBadChecksum;
}

namespace detail {

template <class T>
PackStatus pack_field(std::array<std::uint8_t, 8>& data, const SignalDesc& s, T value) noexcept {
  if constexpr (std::is_floating_point_v<T>) {
    return pack_signal(data, s, static_cast<double>(value));
  } else {
    return pack_raw(data, s, static_cast<std::int64_t>(value));
  }
}

template <class T>
T unpack_field(const std::array<std::uint8_t, 8>& data, const SignalDesc& s) noexcept {
  if constexpr (std::is_floating_point_v<T>) {
    return static_cast<T>(unpack_signal(data, s));
  } else {
    // The generator only types a field as an integer when the raw range fits T.
    return static_cast<T>(unpack_raw(data, s));
  }
}

template <class Msg, class T>
void encode_field(Frame& frame, const MessageDesc& desc, const Msg& msg,
                  const FieldRef<Msg, T>& field, EncodeReport& report) noexcept {
  const PackStatus status =
      pack_field(frame.data, desc.signals[field.signal_index], msg.*field.member);
  const std::uint64_t bit = std::uint64_t{1} << field.signal_index;
  if (status == PackStatus::kSaturated) report.saturated_mask |= bit;
  if (status == PackStatus::kNotFinite) report.non_finite_mask |= bit;
}

template <class Msg, class T>
void decode_field(const Frame& frame, const MessageDesc& desc, Msg& out,
                  const FieldRef<Msg, T>& field) noexcept {
  out.*field.member = unpack_field<T>(frame.data, desc.signals[field.signal_index]);
}

}  // namespace detail

// Builds the frame of `msg`: every field at its signal, the counter (taken modulo 16, so a caller
// may keep a free-running uint8_t) and the CRC last. Unused bits are 0. If `report` is given it
// learns which fields saturated or were non-finite; the frame is sent-able either way.
template <Message Msg>
Frame encode(const Msg& msg, std::uint8_t counter, EncodeReport* report = nullptr) noexcept {
  const MessageDesc& desc = MessageTraits<Msg>::kDesc;
  Frame frame{desc.id, desc.dlc, {}};
  EncodeReport local;
  std::apply(
      [&](const auto&... field) { (detail::encode_field(frame, desc, msg, field, local), ...); },
      MessageTraits<Msg>::kFields);
  const SignalDesc& counter_sig = desc.signals[desc.counter_signal];
  pack_raw(frame.data, counter_sig,
           static_cast<std::int64_t>(counter & bit_mask(counter_sig.bit_length)));
  pack_raw(frame.data, desc.signals[desc.crc_signal], frame_crc(frame));
  if (report != nullptr) *report = local;
  return frame;
}

// Checks id, length and CRC (check_frame) and only then writes `out` and `*counter_out`; on any
// other status neither is touched, so a rejected frame can never leak half a message.
template <Message Msg>
DecodeStatus decode(const Frame& frame, Msg& out, std::uint8_t* counter_out = nullptr) noexcept {
  const MessageDesc& desc = MessageTraits<Msg>::kDesc;
  const DecodeStatus status = check_frame(frame, desc);
  if (status != DecodeStatus::kOk) return status;
  std::apply([&](const auto&... field) { (detail::decode_field(frame, desc, out, field), ...); },
             MessageTraits<Msg>::kFields);
  if (counter_out != nullptr) {
    *counter_out =
        static_cast<std::uint8_t>(unpack_raw(frame.data, desc.signals[desc.counter_signal]));
  }
  return DecodeStatus::kOk;
}

// The table entry for an id, or nullptr: what a receive dispatcher routes on.
constexpr const MessageDesc* find_message(std::uint32_t id) {
  for (const MessageDesc* desc : kAllMessages) {
    if (desc->id == id) return desc;
  }
  return nullptr;
}

}  // namespace boomdamp::can
