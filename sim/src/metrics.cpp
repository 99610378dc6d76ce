#include "boomdamp/sim/metrics.hpp"

#include <Eigen/Dense>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <complex>
#include <numbers>

namespace boomdamp::sim {

DecayMetrics decay_metrics(const std::vector<double>& t, const std::vector<double>& f,
                           double start_s, double end_s, double noise_sigma_N, bool load_stays) {
  DecayMetrics m;
  const size_t n = std::min(t.size(), f.size());
  m.noise_floor_N = 3.0 * noise_sigma_N;
  if (n < 3) return m;
  double sum = 0;
  int count = 0;
  for (size_t i = 0; i < n && t[i] < start_s; ++i) sum += f[i], ++count;
  m.static_force_N = count > 0 ? sum / count : f[0];
  m.settled_force_N = m.static_force_N;
  if (load_stays) {
    sum = 0, count = 0;
    for (size_t i = 0; i < n; ++i) {
      if (t[i] >= t[n - 1] - 1.0) sum += f[i], ++count;
    }
    m.settled_force_N = sum / count;
  }
  const double fs = m.settled_force_N;

  size_t i_end = n;
  for (size_t i = 0; i < n; ++i) {
    if (t[i] >= start_s) {
      m.force_amplitude_N = std::max(m.force_amplitude_N, std::abs(f[i] - m.static_force_N));
    }
    if (t[i] >= end_s - 1.0 && t[i] <= end_s) {
      m.amplitude_at_end_N = std::max(m.amplitude_at_end_N, std::abs(f[i] - fs));
    }
    if (i_end == n && t[i] >= end_s) i_end = i;
  }
  if (i_end >= n) return m;

  // From the first sample after the excitation, the time until |F - F_settled| stays within the
  // band: 0 if it never leaves it.
  const auto settle = [&](double band, bool& settled) {
    size_t last_out = i_end;
    bool any_out = false;
    for (size_t i = i_end; i < n; ++i) {
      if (std::abs(f[i] - fs) > band) last_out = i, any_out = true;
    }
    settled = last_out + 1 < n;
    return any_out ? t[std::min(last_out + 1, n - 1)] - end_s : 0.0;
  };
  // One band for off and on, so that the two settle times compare like with like (issue 14):
  // 5 % of the swing at the excitation's end, however small that swing is.
  m.settle_band_N = 0.05 * m.amplitude_at_end_N;
  m.settle_time_s = settle(m.settle_band_N, m.settled);
  // The old view, kept beside it: never inside the strain-gauge noise band (3 sigma), what the
  // machine's own force sensor can resolve. The decay and identification below stop there too:
  // fitted below it, they would fit noise.
  const double band = std::max(m.settle_band_N, m.noise_floor_N);
  m.settle_time_noise_floor_s = settle(band, m.settled_noise_floor);

  // Free-decay peaks: the largest value of each positive half-wave of F - F_static, the half-waves
  // cut at zero crossings with a hysteresis of the noise floor, so ripples on a lobe (a faster
  // mode riding on it, or noise) never count as peaks of their own.
  const double floor = std::max(m.noise_floor_N, 0.03 * m.amplitude_at_end_N);
  std::vector<double> pt, pv;
  {
    bool in_lobe = false;
    double best = 0, best_t = 0;
    for (size_t i = i_end; i < n; ++i) {
      const double v = f[i] - fs;
      if (!in_lobe && v > floor) in_lobe = true, best = v, best_t = t[i];
      if (in_lobe) {
        if (v > best) best = v, best_t = t[i];
        if (v < -floor * 0.5) {
          pt.push_back(best_t);
          pv.push_back(best);
          in_lobe = false;
        }
      }
    }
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

  // Decay rate of the envelope: RMS of F - F_static over 0.25 s windows, a straight line through
  // its logarithm from the excitation's end until it reaches the noise band. Unlike peaks it is
  // defined for any mix of modes and any damping.
  {
    const double win = 0.25;
    std::vector<double> wt, wl;
    size_t i = i_end;
    while (i < n) {
      double sq = 0;
      size_t k = i, cnt = 0;
      for (; k < n && t[k] < t[i] + win; ++k) sq += (f[k] - fs) * (f[k] - fs), ++cnt;
      if (k >= n || cnt == 0) break;
      const double rms = std::sqrt(sq / cnt);
      if (rms < band / 2) break;
      wt.push_back(0.5 * (t[i] + t[k - 1]));
      wl.push_back(std::log(rms));
      i = k;
    }
    if (wt.size() >= 3) {
      double mt = 0, ml = 0;
      for (size_t j = 0; j < wt.size(); ++j) mt += wt[j], ml += wl[j];
      mt /= wt.size(), ml /= wt.size();
      double num = 0, den = 0;
      for (size_t j = 0; j < wt.size(); ++j) {
        num += (wt[j] - mt) * (wl[j] - ml);
        den += (wt[j] - mt) * (wt[j] - mt);
      }
      m.decay_rate_1_s = den > 0 ? -num / den : 0;
    }
  }

  // Identification on the decay while it is above the noise: decimate to ~50 Hz by block means.
  const double dt = (t[n - 1] - t[0]) / static_cast<double>(n - 1);
  const int decim = std::max(1, static_cast<int>(std::lround(0.02 / dt)));
  const double t_stop =
      m.settled_noise_floor ? end_s + std::max(2.0, 1.5 * m.settle_time_noise_floor_s) : t[n - 1];
  std::vector<double> x;
  for (size_t i = i_end; i + decim <= n && t[i] <= t_stop; i += decim) {
    double s = 0;
    for (int k = 0; k < decim; ++k) s += f[i + k] - fs;
    x.push_back(s / decim);
  }
  const auto modes = identify_modes(x, dt * decim, 6);
  if (!modes.empty()) {
    m.identified = true;
    m.identified_frequency_hz = modes.front().frequency_hz;
    m.identified_damping_ratio = modes.front().damping_ratio;
  }
  return m;
}

TipMetrics tip_metrics(const std::vector<double>& t, const std::vector<double>& z,
                       double reference_s, double window_start_s, double window_end_s,
                       double limit_cycle_window_s) {
  TipMetrics m;
  const size_t n = std::min(t.size(), z.size());
  if (n == 0) return m;
  size_t i_ref = 0;
  for (size_t i = 0; i < n && t[i] < reference_s; ++i) i_ref = i;
  const double z_static = z[i_ref];
  m.rms_m = rms_about(t, z, z_static, window_start_s, window_end_s);
  {
    double sum_z = 0;
    size_t count_z = 0;
    for (size_t i = 0; i < n; ++i) {
      if (t[i] >= window_start_s && t[i] <= window_end_s) sum_z += z[i], ++count_z;
    }
    if (count_z > 0) {
      const double mean = sum_z / static_cast<double>(count_z);
      m.mean_offset_m = mean - z_static;
      m.vibration_rms_m = rms_about(t, z, mean, window_start_s, window_end_s);
    }
  }
  for (size_t i = 0; i < n; ++i) {
    if (t[i] >= window_start_s && t[i] <= window_end_s) {
      m.peak_m = std::max(m.peak_m, std::abs(z[i] - z_static));
    }
  }
  m.static_drift_m = z[n - 1] - z_static;
  double sum = 0;
  size_t count = 0;
  for (size_t i = 0; i < n; ++i) {
    if (std::abs(t[i] - (reference_s + 10.0)) <= 0.5) sum += z[i] - z_static, ++count;
  }
  m.offset_10s_m = count > 0 ? sum / static_cast<double>(count) : std::nan("");
  double lo = z[n - 1], hi = z[n - 1];
  for (size_t i = 0; i < n; ++i) {
    if (t[i] >= t[n - 1] - limit_cycle_window_s) lo = std::min(lo, z[i]), hi = std::max(hi, z[i]);
  }
  m.limit_cycle_m = 0.5 * (hi - lo);
  return m;
}

double rms_about(const std::vector<double>& t, const std::vector<double>& x, double reference,
                 double window_start_s, double window_end_s) {
  const size_t n = std::min(t.size(), x.size());
  double sq = 0;
  size_t count = 0;
  for (size_t i = 0; i < n; ++i) {
    if (t[i] < window_start_s || t[i] > window_end_s) continue;
    sq += (x[i] - reference) * (x[i] - reference);
    ++count;
  }
  return count > 0 ? std::sqrt(sq / static_cast<double>(count)) : 0.0;
}

ValveMetrics valve_metrics(const std::vector<double>& u, const std::vector<bool>& active,
                           double saturation_limit, double offset, double dead_band) {
  ValveMetrics m;
  const size_t n = std::min(u.size(), active.size());
  size_t on = 0, saturated = 0, in_band = 0;
  for (size_t i = 0; i < n; ++i) {
    if (!active[i]) continue;
    ++on;
    if (std::abs(u[i]) >= saturation_limit) ++saturated;
    if (std::abs(u[i] - offset) < dead_band) ++in_band;
  }
  if (on > 0) {
    m.saturated_fraction = static_cast<double>(saturated) / static_cast<double>(on);
    m.in_dead_band_fraction = static_cast<double>(in_band) / static_cast<double>(on);
  }
  return m;
}

std::vector<IdentifiedMode> identify_modes(const std::vector<double>& x, double dt, int order) {
  std::vector<IdentifiedMode> out;
  const int n = static_cast<int>(x.size());
  if (n < 4 * order) return out;
  Eigen::MatrixXd A(n - order, order);
  Eigen::VectorXd b(n - order);
  for (int k = order; k < n; ++k) {
    for (int i = 0; i < order; ++i) A(k - order, i) = x[k - 1 - i];
    b(k - order) = x[k];
  }
  const Eigen::VectorXd a = A.colPivHouseholderQr().solve(b);
  // Companion matrix of z^p - a1 z^(p-1) - ... - ap.
  Eigen::MatrixXd C = Eigen::MatrixXd::Zero(order, order);
  C.row(0) = a.transpose();
  for (int i = 1; i < order; ++i) C(i, i - 1) = 1;
  Eigen::EigenSolver<Eigen::MatrixXd> es(C, false);
  for (int i = 0; i < order; ++i) {
    const std::complex<double> z = es.eigenvalues()(i);
    if (z.imag() <= 1e-9 || std::abs(z) <= 0 || std::abs(z) >= 1) continue;
    const std::complex<double> s = std::log(z) / dt;
    const double wn = std::abs(s);
    const double f = wn / (2 * std::numbers::pi);
    // Modes near the decimated Nyquist band are noise fits.
    if (f > 0.4 / dt) continue;
    out.push_back({f, -s.real() / wn});
  }
  std::sort(out.begin(), out.end(), [](const IdentifiedMode& l, const IdentifiedMode& r) {
    return l.frequency_hz < r.frequency_hz;
  });
  return out;
}

}  // namespace boomdamp::sim
