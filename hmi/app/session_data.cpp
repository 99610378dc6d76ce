#include "session_data.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <limits>
#include <utility>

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

namespace {

struct Extremum {
  double t_s;
  double force_N;  // smoothed
};

// Extrema of the smoothed force, a reversal smaller than `h` being noise, not a peak.
std::vector<Extremum> FindExtrema(const std::vector<double>& t, const std::vector<double>& f,
                                  double h) {
  std::vector<Extremum> out;
  if (f.empty()) return out;
  int dir = 0;
  double hi = f[0], lo = f[0], t_hi = t[0], t_lo = t[0];
  for (std::size_t i = 1; i < f.size(); ++i) {
    if (f[i] > hi) hi = f[i], t_hi = t[i];
    if (f[i] < lo) lo = f[i], t_lo = t[i];
    if (dir >= 0 && f[i] < hi - h) {
      if (dir > 0 || out.empty()) out.push_back({t_hi, hi});
      dir = -1;
      lo = f[i], t_lo = t[i];
    } else if (dir <= 0 && f[i] > lo + h) {
      if (dir < 0 || out.empty()) out.push_back({t_lo, lo});
      dir = +1;
      hi = f[i], t_hi = t[i];
    }
  }
  return out;
}

// Least-squares slope of y over x.
double Slope(const std::vector<double>& x, const std::vector<double>& y) {
  const std::size_t n = x.size();
  double mx = 0, my = 0;
  for (std::size_t i = 0; i < n; ++i) mx += x[i], my += y[i];
  mx /= static_cast<double>(n), my /= static_cast<double>(n);
  double num = 0, den = 0;
  for (std::size_t i = 0; i < n; ++i)
    num += (x[i] - mx) * (y[i] - my), den += (x[i] - mx) * (x[i] - mx);
  return den > 0 ? num / den : std::numeric_limits<double>::quiet_NaN();
}

std::string Kn(double N) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f kN", N * 1e-3);
  return buf;
}

}  // namespace

// The episode's force is smoothed (a centred moving mean over smooth_s) and cut into half swings
// between its extrema: a swing is half the distance between two successive extrema, which needs
// no static level and so holds on a boom still ringing when the episode ends. The swings form
// pushes, separated by calm (no extremum for a while); the largest push of the episode is the one
// measured, from the end of its forcing (found from the swings, below) to the next push or the
// episode's end.
EpisodeKpis AnalyseEpisode(const std::vector<SessionSample>& samples, const Episode& ep,
                           const DecayAnalysis& a) {
  EpisodeKpis k;
  const std::size_t n = ep.last + 1 - ep.first;
  if (n < 8) {
    k.reason = "too short to measure";
    return k;
  }
  // Centred moving means of the force over `window_s`.
  std::vector<double> t(n);
  for (std::size_t i = 0; i < n; ++i) t[i] = samples[ep.first + i].t_s;
  const double dt = (t[n - 1] - t[0]) / static_cast<double>(n - 1);
  const auto smoothed = [&](double window_s) {
    const std::size_t half =
        dt > 0 ? static_cast<std::size_t>(std::lround(0.5 * window_s / dt)) : 0;
    std::vector<double> prefix(n + 1, 0.0), out(n);
    for (std::size_t i = 0; i < n; ++i) prefix[i + 1] = prefix[i] + samples[ep.first + i].force_N;
    for (std::size_t i = 0; i < n; ++i) {
      const std::size_t lo = i >= half ? i - half : 0, hi = std::min(n - 1, i + half);
      out[i] = (prefix[hi + 1] - prefix[lo]) / static_cast<double>(hi - lo + 1);
    }
    return out;
  };
  const std::vector<double> f = smoothed(a.smooth_s);
  // The hysteresis: well above the smoothed noise, well below the smallest swing measured.
  const double h = std::min(a.noise_band_N, 0.5 * a.min_swing_N);
  const std::vector<Extremum> ext = FindExtrema(t, f, h);
  if (ext.size() < 2) {
    double lo = f[0], hi = f[0];
    for (double x : f) lo = std::min(lo, x), hi = std::max(hi, x);
    k.reason = "no swing (the force moved " + Kn(hi - lo) + " in all, without swinging)";
    return k;
  }
  // Half swings: swing[i] between ext[i] and ext[i + 1], dated at ext[i + 1].
  const std::size_t ns = ext.size() - 1;
  std::vector<double> swing(ns), half_period(ns);
  for (std::size_t i = 0; i < ns; ++i) {
    swing[i] = 0.5 * std::abs(ext[i + 1].force_N - ext[i].force_N);
    half_period[i] = ext[i + 1].t_s - ext[i].t_s;
  }
  std::vector<double> sorted = half_period;
  std::sort(sorted.begin(), sorted.end());
  const double typical_half = sorted[sorted.size() / 2];
  // Pushes: [begin, end) ranges of swings, split where the boom was calm for a while.
  const double calm_s = std::max(2.0, 3 * typical_half);
  std::vector<std::pair<std::size_t, std::size_t>> pushes;
  {
    std::size_t begin = 0;
    for (std::size_t i = 1; i < ns; ++i) {
      if (half_period[i] > calm_s) pushes.push_back({begin, i}), begin = i;
    }
    pushes.push_back({begin, ns});
  }
  std::size_t best = 0;
  double best_swing = -1;
  for (std::size_t p = 0; p < pushes.size(); ++p) {
    for (std::size_t i = pushes[p].first; i < pushes[p].second; ++i) {
      if (swing[i] > best_swing) best_swing = swing[i], best = p;
    }
  }
  const auto [b, e] = pushes[best];
  k.swing_N = best_swing;
  if (best_swing < a.min_swing_N) {
    k.reason =
        "calm: largest swing \xC2\xB1" + Kn(best_swing) + ", under \xC2\xB1" + Kn(a.min_swing_N);
    return k;
  }
  // The free decay: going back from the push's last swing, as long as each swing is larger than
  // every one after it. Where the forcing ended, the swing was growing (a shake at resonance) or
  // steady (held down by the damping), and the run of ever larger swings stops there. Ripples of
  // a higher mode and the noise near the end (swings under a fifth of the largest) take no part.
  std::vector<std::size_t> big;
  for (std::size_t i = b; i < e; ++i) {
    if (swing[i] >= 0.2 * best_swing) big.push_back(i);
  }
  std::size_t d0 = big.back();
  for (std::size_t j = big.size() - 1; j-- > 0;) {
    if (swing[big[j]] <= swing[d0]) break;
    d0 = big[j];
  }
  k.decay_t0_s = ext[d0 + 1].t_s;
  k.swing_N = swing[d0];
  // The decay runs until the next push's first extremum (less the half period that led to it)
  // or the episode's end.
  // A "push" of swings under the smallest measured is the decay's own tail near the noise.
  k.decay_t1_s = t[n - 1];
  for (std::size_t p = best + 1; p < pushes.size(); ++p) {
    const auto [pb, pe] = pushes[p];
    if (*std::max_element(swing.begin() + static_cast<std::ptrdiff_t>(pb),
                          swing.begin() + static_cast<std::ptrdiff_t>(pe)) < a.min_swing_N) {
      continue;
    }
    k.decay_t1_s = std::max(ext[pb].t_s, ext[pb + 1].t_s - typical_half);
    break;
  }
  std::size_t i1 = n - 1;
  while (i1 > 0 && t[i1] > k.decay_t1_s) --i1;
  // Its static force: the mean of a quiet tail after the last extremum, or (the boom still
  // ringing at the end) the middle of the last two extrema.
  const double t_last_ext = ext[e].t_s;
  const double tail0 = std::max(t_last_ext, k.decay_t1_s - 5.0);
  if (k.decay_t1_s - tail0 >= 1.0) {
    double sum = 0;
    std::size_t cnt = 0;
    for (std::size_t i = 0; i <= i1; ++i) {
      if (t[i] >= tail0) sum += f[i], ++cnt;
    }
    k.static_force_N = sum / static_cast<double>(cnt);
  } else {
    k.static_force_N = 0.5 * (ext[e].force_N + ext[e - 1].force_N);
  }
  // Damping switched while the boom swung: the force is off its static level from the episode's
  // first half period on. The decay is then the one the episode before left, with no push of its
  // own; and where the records above reached back to the episode's start, its first "extremum"
  // is its first sample and the swing from it a part of one: the decay starts at the first true
  // peak, where the episode's own damping has acted from.
  {
    double start_dev = 0;
    for (std::size_t i = 0; i < n && t[i] <= t[0] + typical_half; ++i) {
      start_dev = std::max(start_dev, std::abs(f[i] - k.static_force_N));
    }
    k.from_episode_start =
        b == 0 && d0 <= 1 && start_dev > std::max(0.25 * k.swing_N, a.noise_band_N);
    if (k.from_episode_start && d0 == 1 && ext[0].t_s <= t[0]) k.decay_t0_s = ext[1].t_s;
  }
  std::size_t i0 = 0;
  while (i0 < i1 && t[i0] < k.decay_t0_s) ++i0;
  // Its amplitude, from the push's first extremum on, less smoothed: a faster mode riding on the
  // swing is part of the force the boom takes.
  {
    const std::vector<double> fa = smoothed(a.amplitude_smooth_s);
    k.amplitude_N = 0;
    for (std::size_t i = 0; i <= i1; ++i) {
      if (t[i] >= ext[b].t_s) {
        k.amplitude_N = std::max(k.amplitude_N, std::abs(fa[i] - k.static_force_N));
      }
    }
  }
  // The decay rate: a straight line through ln(swing) over the decay's swings, from its first
  // down to a tenth of it or the gauges' noise band (below, the noise is fitted, not the boom).
  double decay_half = typical_half;
  {
    std::vector<double> xs, ys;
    double half_sum = 0;
    for (std::size_t i = d0; i < e; ++i) {
      if (swing[i] < std::max(0.1 * k.swing_N, a.noise_band_N)) break;
      xs.push_back(ext[i + 1].t_s);
      ys.push_back(std::log(swing[i]));
      half_sum += half_period[i];
    }
    k.swings = static_cast<int>(xs.size());
    if (xs.size() >= 3) decay_half = half_sum / static_cast<double>(xs.size());
    if (xs.size() >= 2) {
      k.sigma_1_per_s = -Slope(xs, ys);
      // The period from the decay's own half swings where it has three, else the episode's.
      const double w = M_PI / decay_half;
      k.frequency_hz = 0.5 / decay_half;
      if (k.sigma_1_per_s > 0) {
        k.damping_ratio = k.sigma_1_per_s / std::sqrt(k.sigma_1_per_s * k.sigma_1_per_s + w * w);
      }
    }
  }
  // Settling: until |F - F_static| stays within the band; it must stay there for the rest of the
  // decay, at least a second and two half periods, to count.
  k.band_N = std::max(0.05 * k.swing_N, a.noise_band_N);
  k.band_is_noise = a.noise_band_N > 0.05 * k.swing_N;
  std::size_t last_out = i0;
  bool any_out = false;
  for (std::size_t i = i0; i <= i1; ++i) {
    if (std::abs(f[i] - k.static_force_N) > k.band_N) last_out = i, any_out = true;
  }
  const double t_in = any_out ? t[std::min(last_out + 1, i1)] : k.decay_t0_s;
  k.settled = k.decay_t1_s - t_in >= std::max(1.0, 2 * decay_half);
  if (k.settled) k.settle_time_s = t_in - k.decay_t0_s;
  if (k.sigma_1_per_s > 0) {
    k.settle_estimate_s = std::log(std::max(k.swing_N / k.band_N, 1.0)) / k.sigma_1_per_s;
  }
  // Unsettled, the decay must show itself: its swings down to at most 80 % of the first over
  // three or more of them, else it is a steady push or one the episode cut short.
  if (!k.settled) {
    if (k.swings < 3) {
      k.reason = "the episode ends before the swing decays";
      return k;
    }
    if (!(k.sigma_1_per_s > 0) ||
        swing[d0 + static_cast<std::size_t>(k.swings) - 1] > 0.8 * k.swing_N) {
      k.reason = "the swing does not decay (a steady push)";
      return k;
    }
  }
  k.valid = true;
  return k;
}

EpisodeComparison CompareEpisodes(const std::vector<SessionSample>& samples,
                                  const std::vector<Episode>& episodes, const DecayAnalysis& a) {
  EpisodeComparison c;
  for (bool on : {false, true}) {
    const Episode*& pick = on ? c.on : c.off;
    EpisodeKpis& kpis = on ? c.on_kpis : c.off_kpis;
    for (const Episode& e : episodes) {
      if (e.damping_on != on) continue;
      EpisodeKpis k = AnalyseEpisode(samples, e, a);
      const bool better = pick == nullptr || (k.valid && !kpis.valid) ||
                          (k.valid == kpis.valid && k.valid && k.swing_N > kpis.swing_N) ||
                          (!k.valid && !kpis.valid && e.Duration_s() > pick->Duration_s());
      if (better) pick = &e, kpis = std::move(k);
    }
  }
  const EpisodeKpis& off = c.off_kpis;
  const EpisodeKpis& on = c.on_kpis;
  if (off.valid && on.valid) {
    const bool same_swing = off.from_episode_start || on.from_episode_start;
    if (on.amplitude_N > 0 && !same_swing) c.amplitude_off_on = off.amplitude_N / on.amplitude_N;
    const double s_off = off.SettleOrEstimate_s(), s_on = on.SettleOrEstimate_s();
    if (s_on > 0 && std::isfinite(s_off)) c.settle_off_on = s_off / s_on;
    c.settle_estimated = !off.settled || !on.settled;
    c.why =
        "Compared: the largest free decay of each kind (the swing after a push), from its last "
        "peak until it stays within the band (5 % of its swing, or the gauges' noise \xC2\xB1" +
        Kn(a.noise_band_N) + " where wider), one rule for off and on. " +
        (same_swing ? std::string("Damping changed while the boom swung, so one swing runs through "
                                  "both: only the settle times compare.")
                    : std::string("Amplitudes compare only if the pushes were alike."));
  } else {
    const auto missing = [&](bool is_on, const Episode* e, const EpisodeKpis& k) {
      const std::string kind = is_on ? "on" : "off";
      if (e == nullptr) return "no episode with damping " + kind + ". ";
      if (k.valid) return std::string();
      return "no free decay with damping " + kind + " (" + k.reason + "). ";
    };
    c.why = "Not compared: " + missing(false, c.off, off) + missing(true, c.on, on) +
            "A comparison needs a free decay of each kind: push the boom with damping off, let it "
            "ring, then again with damping on.";
  }
  return c;
}

}  // namespace boomdamp::hmi
