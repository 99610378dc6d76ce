// Receive supervision of one CAN message, after opendbc's parser: every frame is checked for
// length, CRC and counter continuity, and silence longer than the DBC timeout is an event the
// watchdog acts on. Pure: time is passed in, so tests step it by hand and the daemon and the
// lockstep simulator see identical behaviour.
#pragma once

#include <cstdint>

#include "boomdamp/can/codec.hpp"
#include "boomdamp/can/message_table.hpp"

namespace boomdamp::can {

enum class RxEvent : std::uint8_t {
  kAccepted,      // valid and in sequence: the data may be used
  kCounterError,  // valid CRC but counter != last + 1 (lost, repeated or stale frame)
  kBadChecksum,
  kWrongLength,
  kWrongId,  // not this message: ignored, counted nowhere (the dispatcher routes by id)
};

enum class RxHealth : std::uint8_t {
  kNeverReceived,  // armed less than timeout_ms ago and nothing accepted yet: not usable, not late
  kFresh,          // last accepted frame at most timeout_ms ago
  kTimedOut,       // more than timeout_ms since the last accepted frame (or since arming)
};

struct RxCounts {
  std::uint32_t received = 0;  // every frame of this id, whatever its fate
  std::uint32_t accepted = 0;
  std::uint32_t bad_crc = 0;
  std::uint32_t bad_counter = 0;
  std::uint32_t wrong_length = 0;
  std::uint32_t timeouts = 0;  // timeout episodes reported by poll_timeout()
};

class RxMonitor {
 public:
  // start_ns arms the timeout: a message that never arrives times out timeout_ms after it.
  RxMonitor(const MessageDesc& desc, std::uint64_t start_ns) noexcept;

  // Feed every frame of this id with the status decode() gave it and its receive time. The first
  // frame after construction or reset() is accepted whatever its counter. A counter error
  // re-synchronises to the frame's counter (one lost frame costs one error, not a cascade) but does
  // not refresh the timeout: a sender stuck on one counter value is stale and must time out.
  RxEvent on_frame(DecodeStatus status, std::uint8_t counter, std::uint64_t rx_time_ns) noexcept;

  RxHealth health(std::uint64_t now_ns) const noexcept;

  // True exactly once per timeout episode (the transition into kTimedOut); counts it. A later
  // accepted frame ends the episode.
  bool poll_timeout(std::uint64_t now_ns) noexcept;

  // Forget the counter and re-arm the timeout at now_ns (e.g. after a bus-off recovery). Counts
  // are kept: they are a lifetime statistic.
  void reset(std::uint64_t now_ns) noexcept;

  const RxCounts& counts() const noexcept { return counts_; }
  std::uint64_t timeout_ns() const noexcept { return timeout_ns_; }

 private:
  // Time since the last accepted frame (or arming); 0 if now_ns lies before it, so a caller's
  // clock hiccup cannot fake a timeout through unsigned wrap-around.
  std::uint64_t elapsed_ns(std::uint64_t now_ns) const noexcept;

  std::uint64_t timeout_ns_;
  std::uint8_t counter_modulus_;
  std::uint64_t reference_ns_;
  bool accepted_any_ = false;
  bool have_counter_ = false;
  std::uint8_t last_counter_ = 0;
  bool timeout_reported_ = false;
  RxCounts counts_{};
};

}  // namespace boomdamp::can
