// The colour of a damping ratio off/on on the pumping envelope's heatmap (issue 18 §3), shared by
// `boomdamp-sim envelope --png` and `boomdamp-hmi report --envelope`, so that a technician reads
// the same colour for the same figure on both: red at and below 1x (damping does not help),
// orange at 3x (the worst-point goal), yellow on the way, green from 10x (the resonant goal).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>

namespace boomdamp {

// 0xRRGGBB.
inline unsigned ratio_colour_rgb(double ratio) {
  struct Stop {
    double log_ratio, r, g, b;
  };
  static constexpr Stop kStops[] = {
      {0.0, 190, 40, 40}, {0.477, 235, 150, 40}, {0.75, 225, 210, 70}, {1.0, 50, 160, 80}};
  constexpr std::size_t kN = sizeof kStops / sizeof kStops[0];
  if (!(ratio > 0)) return 0xBE2828;
  const double x = std::clamp(std::log10(ratio), 0.0, 1.0);
  std::size_t k = 1;
  while (k + 1 < kN && x > kStops[k].log_ratio) ++k;
  const Stop& a = kStops[k - 1];
  const Stop& b = kStops[k];
  const double t = std::clamp((x - a.log_ratio) / (b.log_ratio - a.log_ratio), 0.0, 1.0);
  const auto mix = [&](double u, double v) {
    return static_cast<unsigned>(std::lround(u + (v - u) * t));
  };
  return (mix(a.r, b.r) << 16) | (mix(a.g, b.g) << 8) | mix(a.b, b.b);
}

}  // namespace boomdamp
