#include "milltwin/signal/signal.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace milltwin::signal {

RollingStats::RollingStats(std::size_t window_samples)
    : window_(window_samples), inv_window_(1.0 / static_cast<double>(window_samples)) {
  if (window_samples < 1) throw std::invalid_argument("RollingStats: window_samples must be >= 1");
  ring_.assign(window_, 0.0);
}

void RollingStats::push(double x) {
  if (count_ < window_) {
    // Warm-up: plain Welford insertion.
    ++count_;
    const double delta = x - mean_;
    mean_ += delta / static_cast<double>(count_);
    m2_ += delta * (x - mean_);
  } else {
    // Full window: replace the oldest value y by x in one step.
    // M2' - M2 = (x - y) * ((x - mean') + (y - mean)), exact in real arithmetic.
    const double y = ring_[head_];
    const double old_mean = mean_;
    mean_ += (x - y) * inv_window_;  // a multiply: push sits on the per-sample path
    m2_ += (x - y) * ((x - mean_) + (y - old_mean));
  }
  ring_[head_] = x;
  head_ = (head_ + 1 == window_) ? 0 : head_ + 1;

  // Rounding error of the updates performs a random walk; resetting it from the
  // buffer every window_ pushes bounds it at O(window_) updates' worth, for an
  // amortised cost of two extra passes per window, i.e. O(1) per sample.
  if (++since_recompute_ >= window_) recompute();
}

void RollingStats::recompute() {
  since_recompute_ = 0;
  if (count_ == 0) {
    mean_ = m2_ = 0.0;
    return;
  }
  // The valid values are ring_[0, count_): the whole ring once full, and during
  // warm-up head_ has not wrapped yet. Their order does not matter for the sums.
  const std::size_t n = count_;
  const double* first = ring_.data();
  // Shifting by one sample keeps the sums small when the signal rides on a large
  // offset (the 1e6 + small-variation case), so the mean loses no digits.
  const double shift = first[0];
  // Four interleaved accumulators: breaks the add latency chain (this loop is half
  // the per-sample cost) and shortens each partial sum.
  double s4[4] = {0, 0, 0, 0};
  std::size_t i = 0;
  for (; i + 4 <= n; i += 4)
    for (std::size_t j = 0; j < 4; ++j) s4[j] += first[i + j] - shift;
  for (; i < n; ++i) s4[0] += first[i] - shift;
  const double mean_d = ((s4[0] + s4[1]) + (s4[2] + s4[3])) / static_cast<double>(n);
  // Second pass, with the standard correction term for the residual error of mean_d.
  double q4[4] = {0, 0, 0, 0}, r4[4] = {0, 0, 0, 0};
  for (i = 0; i + 4 <= n; i += 4)
    for (std::size_t j = 0; j < 4; ++j) {
      const double d = (first[i + j] - shift) - mean_d;
      q4[j] += d * d;
      r4[j] += d;
    }
  for (; i < n; ++i) {
    const double d = (first[i] - shift) - mean_d;
    q4[0] += d * d;
    r4[0] += d;
  }
  const double ss = (q4[0] + q4[1]) + (q4[2] + q4[3]);
  const double s = (r4[0] + r4[1]) + (r4[2] + r4[3]);
  mean_ = shift + mean_d;
  m2_ = std::max(0.0, ss - s * s / static_cast<double>(n));
}

double RollingStats::mean() const { return count_ == 0 ? 0.0 : mean_; }

double RollingStats::stddev() const {
  if (count_ < 2) return 0.0;
  // m2_ may round a hair below zero between recomputations on a constant signal.
  return std::sqrt(std::max(0.0, m2_) / static_cast<double>(count_ - 1));
}

void RollingStats::reset() {
  std::fill(ring_.begin(), ring_.end(), 0.0);
  head_ = 0;
  count_ = 0;
  since_recompute_ = 0;
  mean_ = 0.0;
  m2_ = 0.0;
}

}  // namespace milltwin::signal
