// Worst-case CAN bus load of the DBC's traffic, to check a bitrate / loop-rate choice before it is
// made (the daemon refuses a configuration the bus cannot carry).
#pragma once

#include <cstdint>
#include <span>

#include "boomdamp/can/message_table.hpp"
#include "boomdamp/can/messages.gen.hpp"

namespace boomdamp::can {

// Bits on the wire for one classic CAN data frame with an 11-bit id and `data_bytes` (0..8) of
// payload, with worst-case bit stuffing. Source: Davis, Burns, Bril, Lukkien, "Controller Area
// Network (CAN) schedulability analysis: Refuted, revisited and revised", Real-Time Systems 35
// (2007), eq. (3), with g = 34:
//   stuffable region SOF..CRC = SOF 1 + id 11 + RTR 1 + IDE 1 + r0 1 + DLC 4 + 8N data + CRC 15
//                             = 34 + 8N bits;
//   a stuff bit follows every 5 equal bits, and a stuff bit itself starts the next run, so after
//   the first 5 bits every 4 more can force one: at most floor((34 + 8N - 1) / 4) stuff bits;
//   then 13 bits that are never stuffed: CRC delimiter 1, ACK slot + delimiter 2, EOF 7, and the
//   3-bit intermission (IFS) before the next frame can start.
// N = 8: 98 + 24 + 13 = 135 bits.
constexpr std::uint32_t worst_case_frame_bits(std::uint32_t data_bytes) {
  const std::uint32_t stuffable = 34 + 8 * data_bytes;
  return stuffable + (stuffable - 1) / 4 + 13;
}

struct BusLoadInput {
  std::uint32_t bitrate_bps = 500'000;
  // 0: every message at its DBC period. Otherwise the control-loop rate: messages whose DBC period
  // is kLoopPeriodMs (CYL_STATE, CYL_PRESSURES, VALVE_CMD, sent once per tick) are counted at this
  // rate instead; the slower ones keep their DBC period.
  double loop_rate_hz = 0.0;
  std::span<const MessageDesc* const> messages = kAllMessages;
};

struct BusLoad {
  double bits_per_s;
  double fraction;  // of bitrate_bps; > 1 means the bus cannot carry it even without errors
};

// An impossible input (bitrate 0, negative or non-finite loop rate) returns +inf for both, so that
// a `fraction > limit` check rejects it instead of a NaN slipping through every comparison.
BusLoad bus_load(const BusLoadInput& input) noexcept;

}  // namespace boomdamp::can
