#include "boomdamp/loop/phase_lock.hpp"

#include <algorithm>
#include <cmath>

namespace boomdamp::loop {

void PhaseLock::let_go() noexcept {
  locked_ = false;
  have_error_ = false;
  agreeing_ = 0;
}

std::int64_t PhaseLock::update(std::uint64_t woke_ns, std::uint64_t frame_rx_ns) noexcept {
  if (frame_rx_ns == 0 || frame_rx_ns == last_rx_ns_) {
    if (++missing_ > cfg_.lost_cycles) let_go();
    return 0;
  }
  last_rx_ns_ = frame_rx_ns;
  // How long the frame waited for this cycle, less the lag wanted, wrapped into one period: a
  // frame that came just after the previous wake waited almost a period, which means "wake a
  // little later", not "wake a period earlier".
  const auto period = static_cast<std::int64_t>(cfg_.period_ns);
  std::int64_t err = static_cast<std::int64_t>(woke_ns) - static_cast<std::int64_t>(frame_rx_ns) -
                     static_cast<std::int64_t>(cfg_.lag_ns);
  err %= period;
  if (err > period / 2) err -= period;
  if (err <= -period / 2) err += period;

  if (!have_error_) {
    error_f_ = static_cast<double>(err);
    have_error_ = true;
    agreeing_ = 1;
    missing_ = 0;
    return 0;
  }
  if (std::abs(static_cast<double>(err) - error_f_) > static_cast<double>(cfg_.jitter_max_ns)) {
    // An outlier: a frame late on the bus, or this cycle late. It moves nothing; a run of them
    // (the phase really jumped: the node restarted) lets go and acquires anew.
    if (++missing_ > cfg_.lost_cycles) let_go();
    return 0;
  }
  missing_ = 0;
  error_f_ += 0.25 * (static_cast<double>(err) - error_f_);
  if (!locked_ && ++agreeing_ >= cfg_.lock_frames) {
    locked_ = true;
    ++locks_;
  }
  if (!locked_) return 0;
  // Steer on the filtered error; the deadline's move also moves the next frames' error by as
  // much, so take it out of the filter at once.
  const double max = static_cast<double>(cfg_.max_step_ns);
  const double step = std::clamp(-cfg_.gain * error_f_, -max, max);
  error_f_ += step;
  return static_cast<std::int64_t>(std::lround(step));
}

}  // namespace boomdamp::loop
