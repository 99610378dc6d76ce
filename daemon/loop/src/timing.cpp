#include "boomdamp/loop/timing.hpp"

#include <algorithm>
#include <cmath>

namespace boomdamp::loop {

int LatencyHistogram::bucket_of(std::uint64_t ns) noexcept {
  const std::uint64_t us = ns / 1000;
  if (us < kFine) return static_cast<int>(us);
  if (us < 2000) return kFine + static_cast<int>((us - kFine) / 10);
  if (us < 100000) return kFine + kMid + static_cast<int>((us - 2000) / 100);
  return kBuckets - 1;
}

std::uint64_t LatencyHistogram::upper_edge_ns(int b) noexcept {
  if (b < kFine) return (b + 1) * 1000ULL;
  if (b < kFine + kMid) return (kFine + (b - kFine + 1) * 10ULL) * 1000ULL;
  if (b < kBuckets - 1) return (2000 + (b - kFine - kMid + 1) * 100ULL) * 1000ULL;
  return UINT64_MAX;
}

void LatencyHistogram::add(std::uint64_t ns) noexcept {
  ++buckets_[bucket_of(ns)];
  ++count_;
  sum_ns_ += ns;
  max_ns_ = std::max(max_ns_, ns);
}

std::uint64_t LatencyHistogram::percentile_ns(double q) const noexcept {
  if (count_ == 0) return 0;
  const auto rank = static_cast<std::uint64_t>(std::ceil(std::clamp(q, 0.0, 1.0) * count_));
  std::uint64_t seen = 0;
  for (int b = 0; b < kBuckets; ++b) {
    seen += buckets_[b];
    if (seen >= std::max<std::uint64_t>(rank, 1)) return std::min(upper_edge_ns(b), max_ns_);
  }
  return max_ns_;
}

}  // namespace boomdamp::loop
