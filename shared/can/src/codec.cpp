#include "boomdamp/can/codec.hpp"

#include <cmath>

namespace boomdamp::can {

RawValue physical_to_raw(const SignalDesc& s, double physical) noexcept {
  PackStatus status = PackStatus::kOk;
  if (!std::isfinite(physical)) {
    physical = 0.0;
    status = PackStatus::kNotFinite;
  }
  // Finite in, so this is finite or +-inf (huge value over a tiny factor), never NaN; both ends are
  // caught by the range comparison below before any cast to an integer.
  const double steps = std::round((physical - s.offset) / s.factor);
  const std::int64_t lo = raw_min(s);
  const std::int64_t hi = raw_max(s);
  const PackStatus clipped = status == PackStatus::kOk ? PackStatus::kSaturated : status;
  if (steps > static_cast<double>(hi)) return {hi, clipped};
  if (steps < static_cast<double>(lo)) return {lo, clipped};
  return {static_cast<std::int64_t>(steps), status};
}

PackStatus pack_signal(std::array<std::uint8_t, 8>& data, const SignalDesc& s,
                       double physical) noexcept {
  const RawValue value = physical_to_raw(s, physical);
  pack_raw(data, s, value.raw);  // already in range: cannot saturate again
  return value.status;
}

}  // namespace boomdamp::can
