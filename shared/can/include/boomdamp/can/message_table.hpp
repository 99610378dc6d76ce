// The shape of the CAN message table. The entries themselves are generated from
// assets/can/boomdamp.dbc into boomdamp/can/messages.gen.hpp (see gen_can_messages.py); this file
// holds only the types, so that the table can be read without the codec and checked at compile
// time against the conventions the codec relies on.
#pragma once

#include <concepts>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>

namespace boomdamp::can {

// One DBC signal (SG_), Intel byte order: start_bit is the LSB, bits grow upwards through
// data[0] bit 0 .. data[7] bit 7. physical = raw * factor + offset.
struct SignalDesc {
  std::string_view name;  // DBC name, for logs and the canmatrix cross-check
  std::uint8_t start_bit;
  std::uint8_t bit_length;  // 1..32, so a raw value is always exact in int64 and double
  bool is_signed;           // two's complement over bit_length bits
  double factor;            // physical unit per raw bit
  double offset;            // physical unit
  double min;               // physical unit; advisory, the watchdog judges ranges, not the codec
  double max;               // physical unit; advisory
  std::string_view unit;
};

// One DBC message (BO_) with the attributes the daemon needs to supervise it.
struct MessageDesc {
  std::string_view name;
  std::uint32_t id;             // standard 11-bit
  std::uint8_t dlc;             // bytes; a frame of any other length is rejected
  std::uint32_t period_ms;      // GenMsgCycleTime: how often the sender transmits it
  std::uint32_t timeout_ms;     // BoomdampTimeoutMs: silence longer than this is a fault
  std::uint8_t counter_signal;  // index into signals of <NAME>_COUNTER
  std::uint8_t crc_signal;      // index into signals of <NAME>_CRC
  std::span<const SignalDesc> signals;
};

// Binds one field of a generated struct to the signal it travels in.
template <class Msg, class T>
struct FieldRef {
  T Msg::*member;
  std::uint8_t signal_index;
};

// Specialised by the generator for every message struct: kDesc (the table entry) and kFields (a
// tuple of FieldRef, in signal order).
template <class Msg>
struct MessageTraits;

template <class Msg>
concept Message = requires {
  { MessageTraits<Msg>::kDesc } -> std::convertible_to<const MessageDesc&>;
  MessageTraits<Msg>::kFields;
};

// What the codec assumes about every table entry. The generator checks the same rules with
// readable messages; this repeats them in C++ so a hand-edited or mis-generated table cannot
// compile (each generated entry is static_assert'ed).
constexpr bool is_valid_message(const MessageDesc& m) {
  if (m.id > 0x7FF || m.dlc < 1 || m.dlc > 8) return false;
  if (m.period_ms == 0 || m.timeout_ms < m.period_ms) return false;
  if (m.counter_signal >= m.signals.size() || m.crc_signal >= m.signals.size()) return false;
  std::uint64_t used = 0;
  for (const SignalDesc& s : m.signals) {
    if (s.bit_length < 1 || s.bit_length > 32) return false;
    if (s.start_bit + s.bit_length > 8 * m.dlc) return false;
    if (s.factor == 0.0) return false;
    const std::uint64_t mask = ((std::uint64_t{1} << s.bit_length) - 1) << s.start_bit;
    if ((used & mask) != 0) return false;
    used |= mask;
  }
  // The CRC covers the id and bytes 1..dlc-1, so it must be exactly byte 0.
  const SignalDesc& crc = m.signals[m.crc_signal];
  if (crc.start_bit != 0 || crc.bit_length != 8 || crc.is_signed || crc.factor != 1.0 ||
      crc.offset != 0.0) {
    return false;
  }
  const SignalDesc& counter = m.signals[m.counter_signal];
  return counter.bit_length == 4 && !counter.is_signed && counter.factor == 1.0 &&
         counter.offset == 0.0;
}

}  // namespace boomdamp::can
