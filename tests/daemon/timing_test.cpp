// The loop's latency histogram: percentiles exact to the bucket width, and its buckets as the
// status JSON lists them for scripts/bench to pool runs (count_in, upper_edge_ns).
#include "boomdamp/loop/timing.hpp"

#include <gtest/gtest.h>

#include <cstdint>

namespace boomdamp::loop {
namespace {

TEST(LatencyHistogram, PercentilesAreExactToTheBucketWidth) {
  LatencyHistogram h;
  for (int i = 0; i < 998; ++i) h.add(30'400);  // 30.4 us: the 30..31 us bucket
  h.add(950'000);                               // 950 us: the 950..960 us bucket
  h.add(12'340'000);                            // 12.34 ms: the 12.3..12.4 ms bucket
  EXPECT_EQ(h.count(), 1000u);
  EXPECT_EQ(h.percentile_ns(0.5), 31'000u);
  EXPECT_EQ(h.percentile_ns(0.998), 31'000u);
  EXPECT_EQ(h.percentile_ns(0.999), 960'000u);
  EXPECT_EQ(h.percentile_ns(1.0), 12'340'000u);  // never above the largest sample
  EXPECT_EQ(h.max_ns(), 12'340'000u);
}

TEST(LatencyHistogram, ItsBucketsAddUpToItsSamples) {
  LatencyHistogram h;
  const std::uint64_t samples[] = {0,         999,       1'000,      199'999,     200'000,
                                   1'999'999, 2'000'000, 99'999'999, 100'000'000, 5'000'000'000};
  for (const std::uint64_t ns : samples) h.add(ns);
  std::uint64_t total = 0, previous_edge = 0;
  for (int b = 0; b < LatencyHistogram::kBuckets; ++b) {
    total += h.count_in(b);
    const std::uint64_t edge = LatencyHistogram::upper_edge_ns(b);
    EXPECT_GT(edge, previous_edge) << "bucket " << b;
    previous_edge = edge;
  }
  EXPECT_EQ(total, h.count());
  // Each sample lies below its bucket's upper edge and at or above the one before.
  EXPECT_EQ(h.count_in(0), 2u);                               // 0 and 999 ns
  EXPECT_EQ(h.count_in(1), 1u);                               // 1 us
  EXPECT_EQ(h.count_in(LatencyHistogram::kFine - 1), 1u);     // 199.999 us
  EXPECT_EQ(h.count_in(LatencyHistogram::kFine), 1u);         // 200 us
  EXPECT_EQ(h.count_in(LatencyHistogram::kBuckets - 1), 2u);  // 100 ms and 5 s: the overflow
}

}  // namespace
}  // namespace boomdamp::loop
