#include "boomdamp/can/bus_load.hpp"

#include <cmath>
#include <limits>

namespace boomdamp::can {

BusLoad bus_load(const BusLoadInput& input) noexcept {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  if (input.bitrate_bps == 0 || !std::isfinite(input.loop_rate_hz) || input.loop_rate_hz < 0.0) {
    return {kInf, kInf};
  }
  double bits_per_s = 0.0;
  for (const MessageDesc* desc : input.messages) {
    const bool at_loop_rate = input.loop_rate_hz > 0.0 && desc->period_ms == kLoopPeriodMs;
    const double rate_hz = at_loop_rate ? input.loop_rate_hz : 1000.0 / desc->period_ms;
    bits_per_s += rate_hz * worst_case_frame_bits(desc->dlc);
  }
  return {bits_per_s, bits_per_s / input.bitrate_bps};
}

}  // namespace boomdamp::can
