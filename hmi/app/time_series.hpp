// A fixed-capacity ring of (t, value) samples in the HMI's clock: the plots' data. Allocates once;
// the oldest sample is overwritten when full.
#pragma once

#include <cstddef>
#include <vector>

namespace boomdamp::hmi {

struct Sample {
  double t_s;
  double value;
};

class TimeSeries {
 public:
  explicit TimeSeries(std::size_t capacity) : ring_(capacity) {}

  void Push(double t_s, double value) {
    ring_[(start_ + size_) % ring_.size()] = {t_s, value};
    if (size_ < ring_.size()) {
      ++size_;
    } else {
      start_ = (start_ + 1) % ring_.size();
    }
  }
  void Clear() { start_ = size_ = 0; }
  std::size_t size() const { return size_; }
  bool empty() const { return size_ == 0; }
  // 0 is the oldest sample.
  const Sample& operator[](std::size_t i) const { return ring_[(start_ + i) % ring_.size()]; }
  const Sample& back() const { return (*this)[size_ - 1]; }

  // Mean of the samples with t >= t_from_s; false if there are none.
  bool MeanSince(double t_from_s, double* mean) const {
    double sum = 0;
    std::size_t n = 0;
    for (std::size_t i = size_; i-- > 0;) {
      const Sample& s = (*this)[i];
      if (s.t_s < t_from_s) break;
      sum += s.value;
      ++n;
    }
    if (n == 0) return false;
    *mean = sum / static_cast<double>(n);
    return true;
  }
  // Min and max of the samples with t >= t_from_s; false if there are none.
  bool RangeSince(double t_from_s, double* lo, double* hi) const {
    bool any = false;
    for (std::size_t i = size_; i-- > 0;) {
      const Sample& s = (*this)[i];
      if (s.t_s < t_from_s) break;
      if (!any || s.value < *lo) *lo = s.value;
      if (!any || s.value > *hi) *hi = s.value;
      any = true;
    }
    return any;
  }

 private:
  std::vector<Sample> ring_;
  std::size_t start_ = 0;
  std::size_t size_ = 0;
};

}  // namespace boomdamp::hmi
