#include "boomdamp/can/rx_monitor.hpp"

namespace boomdamp::can {

namespace {
constexpr std::uint64_t kNsPerMs = 1'000'000;
}  // namespace

RxMonitor::RxMonitor(const MessageDesc& desc, std::uint64_t start_ns) noexcept
    : timeout_ns_(std::uint64_t{desc.timeout_ms} * kNsPerMs),
      counter_modulus_(
          static_cast<std::uint8_t>(1U << desc.signals[desc.counter_signal].bit_length)),
      reference_ns_(start_ns) {}

RxEvent RxMonitor::on_frame(DecodeStatus status, std::uint8_t counter,
                            std::uint64_t rx_time_ns) noexcept {
  switch (status) {
    case DecodeStatus::kWrongId:
      return RxEvent::kWrongId;
    case DecodeStatus::kWrongLength:
      ++counts_.received;
      ++counts_.wrong_length;
      return RxEvent::kWrongLength;
    case DecodeStatus::kBadChecksum:
      // The counter of a corrupted frame means nothing; the next good frame shows the gap.
      ++counts_.received;
      ++counts_.bad_crc;
      return RxEvent::kBadChecksum;
    case DecodeStatus::kOk:
      break;
  }
  ++counts_.received;
  const auto expected = static_cast<std::uint8_t>((last_counter_ + 1) % counter_modulus_);
  const bool in_sequence = !have_counter_ || counter == expected;
  have_counter_ = true;
  last_counter_ = static_cast<std::uint8_t>(counter % counter_modulus_);
  if (!in_sequence) {
    ++counts_.bad_counter;
    return RxEvent::kCounterError;
  }
  ++counts_.accepted;
  accepted_any_ = true;
  timeout_reported_ = false;
  if (rx_time_ns > reference_ns_) reference_ns_ = rx_time_ns;
  return RxEvent::kAccepted;
}

std::uint64_t RxMonitor::elapsed_ns(std::uint64_t now_ns) const noexcept {
  return now_ns > reference_ns_ ? now_ns - reference_ns_ : 0;
}

RxHealth RxMonitor::health(std::uint64_t now_ns) const noexcept {
  if (elapsed_ns(now_ns) > timeout_ns_) return RxHealth::kTimedOut;
  return accepted_any_ ? RxHealth::kFresh : RxHealth::kNeverReceived;
}

bool RxMonitor::poll_timeout(std::uint64_t now_ns) noexcept {
  if (timeout_reported_ || health(now_ns) != RxHealth::kTimedOut) return false;
  timeout_reported_ = true;
  ++counts_.timeouts;
  return true;
}

void RxMonitor::reset(std::uint64_t now_ns) noexcept {
  reference_ns_ = now_ns;
  accepted_any_ = false;
  have_counter_ = false;
  timeout_reported_ = false;
}

}  // namespace boomdamp::can
