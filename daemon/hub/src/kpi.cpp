#include "boomdamp/hub/kpi.hpp"

#include <algorithm>
#include <numbers>

namespace boomdamp::hub {

void KpiEstimator::reset() { *this = KpiEstimator(cfg_); }

const char* kpi_reason_name(KpiReason r) {
  switch (r) {
    case KpiReason::kValid:
      return "valid";
    case KpiReason::kWaiting:
      return "waiting";
    case KpiReason::kCalm:
      return "calm";
    case KpiReason::kNotDecaying:
      return "not_decaying";
    case KpiReason::kIrregular:
      return "irregular";
  }
  return "waiting";
}

double KpiEstimator::half_period_s() const {
  if (n_ < 2) return NAN;
  const std::size_t k = std::min<std::size_t>(n_ - 1, cfg_.swings);
  const Extremum& last = ext_[(n_ - 1) % ext_.size()];
  const Extremum& first = ext_[(n_ - 1 - k) % ext_.size()];
  return (last.t_s - first.t_s) / static_cast<double>(k);
}

void KpiEstimator::on_extremum(double t_s, double force_N) {
  ext_[n_ % ext_.size()] = {t_s, std::abs(force_N - mean_)};
  ++n_;
  win_start_ = t_s;
  win_max_ = win_min_ = y_;
  auto at = [&](std::size_t back) -> const Extremum& {
    return ext_[(n_ - 1 - back) % ext_.size()];
  };
  kpi_.amplitude_N = at(0).amplitude_N;
  // Extrema available besides the newest (bounded by the history); the decrement needs one.
  const std::size_t history = std::min<std::size_t>(n_ - 1, ext_.size() - 1);
  const std::size_t avail = std::min(history, cfg_.swings);
  if (avail < 1) return;
  std::size_t run = 0;  // how far back the amplitudes keep growing (going back in time)
  while (run < std::min(history, cfg_.swings) &&
         at(run).amplitude_N < (1 - cfg_.min_decrease) * at(run + 1).amplitude_N) {
    ++run;
  }
  const bool decaying = run >= 1;
  // The run's oldest peak is usually the last forced one (or the first after a knock) and sits off
  // the free decay's envelope: left out as soon as the run has free peaks enough without it.
  const std::size_t back = decaying ? (run >= 2 ? run - 1 : run) : avail;
  const double a_first = at(back).amplitude_N, a_last = at(0).amplitude_N;
  const double dt = at(0).t_s - at(back).t_s;
  if (dt <= 0 || a_first <= 0 || a_last <= 0) return;
  const double sigma = std::log(a_first / a_last) / dt;
  const double half = dt / static_cast<double>(back);
  const double delta = sigma * 2 * half;
  kpi_.decaying = decaying;
  kpi_.sigma_1_per_s = sigma;
  kpi_.damping_ratio = delta / std::sqrt(4 * std::numbers::pi * std::numbers::pi + delta * delta);
  kpi_.decay_time_s = sigma > 0 ? std::log(20.0) / sigma : NAN;
  kpi_.new_estimate = true;
  ++kpi_.estimates;
  // Valid only as a free decay of one mode (kpi.hpp).
  bool even = true;
  for (std::size_t i = 0; i < back; ++i) {
    const double h = at(i).t_s - at(i + 1).t_s;
    even = even && h >= 0.65 * half && h <= 1.35 * half;
  }
  const double period = 2 * half;
  // A lightly damped boom (zeta 0.01) loses 3 % a half period, under min_decrease: its decay shows
  // over the run instead - no swing growing, and down 8 % from the first.
  bool free_decay = decaying;
  if (!free_decay && a_last < 0.92 * a_first) {
    free_decay = true;
    for (std::size_t i = 0; i < back; ++i) {
      free_decay = free_decay && at(i).amplitude_N <= 1.02 * at(i + 1).amplitude_N;
    }
  }
  if (a_first < cfg_.min_amplitude_N) {
    kpi_.reason = KpiReason::kCalm;
  } else if (!free_decay || !(kpi_.decay_time_s <= cfg_.max_decay_time_s)) {
    kpi_.reason = KpiReason::kNotDecaying;
  } else if (!even || period < cfg_.min_period_s || period > cfg_.max_period_s) {
    kpi_.reason = KpiReason::kIrregular;
  } else {
    kpi_.reason = KpiReason::kValid;
  }
  kpi_.valid = kpi_.reason == KpiReason::kValid;
}

const Kpi& KpiEstimator::update(double t_s, double force_N, bool damping_acts) {
  kpi_.new_estimate = false;
  if (!std::isfinite(force_N) || !std::isfinite(t_s)) return kpi_;
  if (damping_acts != damping_acts_) {
    // The peaks so far belong to the other state.
    damping_acts_ = damping_acts;
    n_ = 0;
    kpi_.valid = false;
    kpi_.reason = KpiReason::kWaiting;
  }
  if (!started_) {
    started_ = true;
    y_ = mean_ = mean1_ = force_N;
    samples_ = 1;
    last_t_ = t_s;
    run_max_ = run_min_ = y_;
    run_max_t_ = run_min_t_ = t_s;
    win_start_ = t_s;
    win_max_ = win_min_ = y_;
    return kpi_;
  }
  const double dt = t_s - last_t_;
  last_t_ = t_s;
  if (dt > 0) {
    const double a = 1.0 - std::exp(-2 * std::numbers::pi * cfg_.filter_hz * dt);
    y_ += a * (force_N - y_);
    // A plain average until mean_tau_s worth of samples have come, then a moving one: the start
    // (often on a peak) must not bias the mean for long.
    // Two sections: the oscillation's ripple on the mean is (1 / (omega tau))^2 of its
    // amplitude, 0.15 % at the first mode, where one section would leave 4 %.
    ++samples_;
    const double b = std::max(dt / cfg_.mean_tau_s, 1.0 / static_cast<double>(samples_));
    mean1_ += b * (y_ - mean1_);
    mean_ += b * (mean1_ - mean_);
  }
  const double h = cfg_.hysteresis_N;
  if (dir_ == 0) {
    if (y_ > run_max_) run_max_ = y_, run_max_t_ = t_s;
    if (y_ < run_min_) run_min_ = y_, run_min_t_ = t_s;
    if (y_ < run_max_ - h) {
      on_extremum(run_max_t_, run_max_);
      dir_ = -1;
      run_ext_ = y_, run_t_ = t_s;
    } else if (y_ > run_min_ + h) {
      on_extremum(run_min_t_, run_min_);
      dir_ = +1;
      run_ext_ = y_, run_t_ = t_s;
    }
  } else if (dir_ > 0) {
    if (y_ > run_ext_) {
      run_ext_ = y_, run_t_ = t_s;
    } else if (y_ < run_ext_ - h) {
      on_extremum(run_t_, run_ext_);
      dir_ = -1;
      run_ext_ = y_, run_t_ = t_s;
    }
  } else {
    if (y_ < run_ext_) {
      run_ext_ = y_, run_t_ = t_s;
    } else if (y_ > run_ext_ + h) {
      on_extremum(run_t_, run_ext_);
      dir_ = +1;
      run_ext_ = y_, run_t_ = t_s;
    }
  }

  // Died down? Then the amplitude is what is left: half the range over the last window.
  win_max_ = std::max(win_max_, y_);
  win_min_ = std::min(win_min_, y_);
  const double half = half_period_s();
  const double window = std::isfinite(half)
                            ? std::min(cfg_.stale_half_periods * half, cfg_.max_window_s)
                            : cfg_.max_window_s;
  const double since = n_ > 0 ? t_s - ext_[(n_ - 1) % ext_.size()].t_s : t_s - win_start_;
  if (since > window && t_s - win_start_ >= window) {
    kpi_.amplitude_N = 0.5 * (win_max_ - win_min_);
    // Died down: the last valid decay stays (it just happened); anything else is a calm boom.
    if (!kpi_.valid) kpi_.reason = KpiReason::kCalm;
    win_start_ = t_s;
    win_max_ = win_min_ = y_;
  }
  return kpi_;
}

namespace {
double median(std::array<double, 64> v, std::size_t n) {
  if (n == 0) return NAN;
  std::sort(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(n));
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}
}  // namespace

store::KpiRow EpisodeTracker::close(std::uint64_t t_ns) {
  store::KpiRow r = row_;
  r.end_ns = t_ns;
  r.amplitude_end_N = last_amplitude_;
  r.estimates = static_cast<std::uint32_t>(count_);
  std::array<double, 64> finite{};
  std::size_t n = 0;
  for (std::size_t i = 0; i < count_; ++i) {
    if (std::isfinite(decay_[i])) finite[n++] = decay_[i];
  }
  r.decay_time_s = median(finite, n);
  r.damping_ratio = median(zeta_, count_);
  active_ = false;
  return r;
}

std::optional<store::KpiRow> EpisodeTracker::update(std::uint64_t t_ns, bool damping,
                                                    const Kpi& kpi) {
  if (damping && !active_) {
    active_ = true;
    row_ = {};
    row_.start_ns = t_ns;
    row_.amplitude_start_N = kpi.amplitude_N;
    row_.amplitude_max_N = kpi.amplitude_N;
    count_ = 0;
  }
  if (!active_) return std::nullopt;
  if (!damping) return close(t_ns);
  row_.amplitude_max_N = std::max(row_.amplitude_max_N, kpi.amplitude_N);
  last_amplitude_ = kpi.amplitude_N;
  if (kpi.new_estimate && kpi.valid && count_ < kMaxEstimates) {
    decay_[count_] = kpi.decay_time_s;
    zeta_[count_] = kpi.damping_ratio;
    ++count_;
  }
  return std::nullopt;
}

std::optional<store::KpiRow> EpisodeTracker::finish(std::uint64_t t_ns) {
  if (!active_) return std::nullopt;
  return close(t_ns);
}

}  // namespace boomdamp::hub
