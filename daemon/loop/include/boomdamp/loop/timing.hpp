// Loop timing statistics kept by the RT thread without allocating: a fixed histogram of wake-up
// latencies (how late the thread woke after its absolute deadline) and counters.
#pragma once

#include <array>
#include <cstdint>

namespace boomdamp::loop {

// Buckets: 1 us wide up to 200 us, 10 us wide up to 2 ms, 100 us wide up to 100 ms, then one
// overflow bucket. Percentiles are exact to the bucket width.
class LatencyHistogram {
 public:
  static constexpr int kFine = 200, kMid = 180, kCoarse = 980;
  static constexpr int kBuckets = kFine + kMid + kCoarse + 1;

  void add(std::uint64_t latency_ns) noexcept;
  // Upper edge of the bucket holding quantile q (0..1), in ns; 0 without samples.
  std::uint64_t percentile_ns(double q) const noexcept;
  std::uint64_t count() const noexcept { return count_; }
  std::uint64_t max_ns() const noexcept { return max_ns_; }
  double mean_ns() const noexcept { return count_ ? static_cast<double>(sum_ns_) / count_ : 0; }
  // The buckets themselves, so that runs can be pooled (scripts/bench): bucket b holds
  // count_in(b) samples up to upper_edge_ns(b) (the last one: up to max_ns()).
  std::uint64_t count_in(int bucket) const noexcept { return buckets_[bucket]; }
  static std::uint64_t upper_edge_ns(int bucket) noexcept;

 private:
  static int bucket_of(std::uint64_t ns) noexcept;
  std::array<std::uint64_t, kBuckets> buckets_{};
  std::uint64_t count_ = 0, max_ns_ = 0, sum_ns_ = 0;
};

struct LoopTiming {
  LatencyHistogram wake;   // wake-up latency after each deadline
  LatencyHistogram cycle;  // CPU time of one cycle (read .. write), wall clock
  std::uint64_t cycles = 0;
  std::uint64_t overruns = 0;  // deadlines missed entirely (the cycle ran past the next one)
  // The phase lock (phase_lock.hpp), as of the last cycle.
  bool phase_locked = false;
  std::uint64_t phase_locks = 0;    // times it locked (again)
  std::int64_t phase_error_ns = 0;  // frame -> wake less the lag wanted
};

}  // namespace boomdamp::loop
