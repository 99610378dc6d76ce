#include "boomdamp/sim/metrics.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace boomdamp::sim {

DecayMetrics decay_metrics(const std::vector<double>& t, const std::vector<double>& f,
                           double start_s, double end_s, double noise_floor_N) {
  DecayMetrics m;
  const size_t n = std::min(t.size(), f.size());
  if (n < 3) return m;
  double sum = 0;
  int count = 0;
  for (size_t i = 0; i < n && t[i] < start_s; ++i) sum += f[i], ++count;
  m.static_force_N = count > 0 ? sum / count : f[0];
  const double fs = m.static_force_N;

  size_t i_end = n;
  for (size_t i = 0; i < n; ++i) {
    const double dev = std::abs(f[i] - fs);
    if (t[i] >= start_s) m.force_amplitude_N = std::max(m.force_amplitude_N, dev);
    if (t[i] >= end_s - 1.0 && t[i] <= end_s) {
      m.amplitude_at_end_N = std::max(m.amplitude_at_end_N, dev);
    }
    if (i_end == n && t[i] >= end_s) i_end = i;
  }
  if (i_end >= n) return m;

  const double band = 0.05 * m.amplitude_at_end_N;
  size_t last_out = i_end;
  bool any_out = false;
  for (size_t i = i_end; i < n; ++i) {
    if (std::abs(f[i] - fs) > band) last_out = i, any_out = true;
  }
  m.settled = last_out + 1 < n;
  m.settle_time_s = any_out ? t[std::min(last_out + 1, n - 1)] - end_s : 0.0;

  // Free-decay peaks: local maxima of F - F_static above the noise and above 3 % of the end
  // amplitude, at least a few samples apart.
  const double floor = std::max(3.0 * noise_floor_N, 0.03 * m.amplitude_at_end_N);
  std::vector<double> pt, pv;
  const int half_window = 5;
  for (size_t i = i_end + half_window; i + half_window < n; ++i) {
    const double v = f[i] - fs;
    if (v < floor) continue;
    bool is_max = true;
    for (int k = -half_window; k <= half_window && is_max; ++k) {
      if (k != 0 && f[i + k] - fs > v) is_max = false;
    }
    if (!is_max) continue;
    if (!pt.empty() && t[i] - pt.back() < 0.05) continue;
    pt.push_back(t[i]);
    pv.push_back(v);
  }
  m.peaks_used = static_cast<int>(pt.size());
  if (pt.size() >= 2) {
    // Least-squares line through ln(peak) over time: slope = -sigma.
    double mt = 0, ml = 0;
    for (size_t i = 0; i < pt.size(); ++i) mt += pt[i], ml += std::log(pv[i]);
    mt /= pt.size(), ml /= pt.size();
    double num = 0, den = 0;
    for (size_t i = 0; i < pt.size(); ++i) {
      num += (pt[i] - mt) * (std::log(pv[i]) - ml);
      den += (pt[i] - mt) * (pt[i] - mt);
    }
    const double sigma = den > 0 ? -num / den : 0;
    const double period = (pt.back() - pt.front()) / (pt.size() - 1);
    const double wd = 2 * std::numbers::pi / period;
    m.decay_frequency_hz = 1.0 / period;
    m.damping_ratio = sigma / std::sqrt(sigma * sigma + wd * wd);
  }
  return m;
}

}  // namespace boomdamp::sim
