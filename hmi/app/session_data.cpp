#include "session_data.hpp"

#include <algorithm>
#include <cmath>
#include <ctime>

namespace boomdamp::hmi {

std::string FormatUnixTime(double unix_s) {
  if (!std::isfinite(unix_s)) return "?";
  const std::time_t t = static_cast<std::time_t>(unix_s);
  std::tm tm{};
  localtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%d %H:%M", &tm);
  return buf;
}

std::vector<Episode> FindEpisodes(const std::vector<SessionSample>& samples) {
  std::vector<Episode> out;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const bool on = DampingActs(samples[i].state);
    if (out.empty() || out.back().damping_on != on) {
      out.push_back({samples[i].t_s, samples[i].t_s, on, i, i});
    } else {
      out.back().t1_s = samples[i].t_s;
      out.back().last = i;
    }
  }
  return out;
}

EpisodeKpis AnalyseEpisode(const std::vector<SessionSample>& samples, const Episode& ep,
                           double noise_band_N) {
  EpisodeKpis k;
  const std::size_t n = ep.last + 1 - ep.first;
  if (n < 4) return k;
  // Static force: the mean of the episode's last fifth, where an oscillation has settled most.
  const std::size_t tail = std::max<std::size_t>(n / 5, 1);
  double sum = 0;
  for (std::size_t i = ep.last + 1 - tail; i <= ep.last; ++i) sum += samples[i].force_N;
  k.static_force_N = sum / static_cast<double>(tail);

  std::size_t i_peak = ep.first;
  double amp = 0;
  for (std::size_t i = ep.first; i <= ep.last; ++i) {
    const double e = std::abs(samples[i].force_N - k.static_force_N);
    if (e > amp) amp = e, i_peak = i;
  }
  k.amplitude_N = amp;

  const double band = std::max(0.05 * amp, noise_band_N);
  std::size_t i_last_out = i_peak;
  for (std::size_t i = i_peak; i <= ep.last; ++i) {
    if (std::abs(samples[i].force_N - k.static_force_N) > band) i_last_out = i;
  }
  k.settle_time_s = samples[i_last_out].t_s - samples[i_peak].t_s;

  // Damping ratio from the logarithmic decrement of successive positive lobes, averaged:
  // delta = ln(p_k / p_k+1), zeta = delta / sqrt(4 pi^2 + delta^2). A lobe opens above +band and
  // closes below -band: the hysteresis keeps sensor noise from splitting one lobe into several.
  std::vector<double> peaks;
  bool in_lobe = false;
  double lobe_max = 0;
  for (std::size_t i = i_peak; i <= ep.last; ++i) {
    const double e = samples[i].force_N - k.static_force_N;
    if (!in_lobe && e > band) in_lobe = true, lobe_max = e;
    if (in_lobe) {
      lobe_max = std::max(lobe_max, e);
      if (e < -band) {
        peaks.push_back(lobe_max);
        in_lobe = false;
      }
    }
  }
  if (peaks.size() >= 2) {
    double delta_sum = 0;
    for (std::size_t i = 0; i + 1 < peaks.size(); ++i)
      delta_sum += std::log(peaks[i] / peaks[i + 1]);
    const double delta = delta_sum / static_cast<double>(peaks.size() - 1);
    k.damping_ratio = delta / std::sqrt(4 * M_PI * M_PI + delta * delta);
  }
  return k;
}

const Episode* LongestEpisode(const std::vector<Episode>& episodes, bool damping_on) {
  const Episode* best = nullptr;
  for (const Episode& e : episodes) {
    if (e.damping_on == damping_on && (best == nullptr || e.Duration_s() > best->Duration_s())) {
      best = &e;
    }
  }
  return best;
}

EpisodeComparison CompareLongestEpisodes(const std::vector<SessionSample>& samples,
                                         const std::vector<Episode>& episodes) {
  EpisodeComparison c;
  c.off = LongestEpisode(episodes, false);
  c.on = LongestEpisode(episodes, true);
  if (c.off) c.off_kpis = AnalyseEpisode(samples, *c.off);
  if (c.on) c.on_kpis = AnalyseEpisode(samples, *c.on);
  if (c.off && c.on) {
    if (c.on_kpis.amplitude_N > 0)
      c.amplitude_off_on = c.off_kpis.amplitude_N / c.on_kpis.amplitude_N;
    if (c.on_kpis.settle_time_s > 0)
      c.settle_off_on = c.off_kpis.settle_time_s / c.on_kpis.settle_time_s;
  }
  return c;
}

}  // namespace boomdamp::hmi
