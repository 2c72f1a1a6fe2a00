#include "rollup.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace milltwin::daemon {

void RollupAccumulator::Channel::add(double x, std::int64_t n) {
  // n: the count including x.
  if (n == 1) {
    mean = min = max = x;
    m2 = 0;
    return;
  }
  const double d = x - mean;
  mean += d / static_cast<double>(n);
  m2 += d * (x - mean);
  min = std::min(min, x);
  max = std::max(max, x);
}

store::RollupStats RollupAccumulator::Channel::stats(std::int64_t n) const {
  const double sd = n > 1 ? std::sqrt(m2 / static_cast<double>(n - 1)) : std::numeric_limits<double>::quiet_NaN();
  return {mean, min, max, sd};
}

void RollupAccumulator::close(std::vector<store::RollupRow>& done) {
  if (!second_ || n_ == 0) return;
  done.push_back({*second_, n_, rpm_.stats(n_), torque_.stats(n_), power_.stats(n_)});
  for (std::size_t c = 0; c < named_.size(); ++c) done.back().named[c] = named_[c].stats(n_);
  n_ = 0;
}

void RollupAccumulator::add(std::span<const store::StreamSample> samples, std::vector<store::RollupRow>& done) {
  for (const auto& x : samples) {
    const auto sec = static_cast<std::int64_t>(std::floor(x.t_s));
    if (!second_ || sec != *second_) {
      // A sample of an earlier second (it cannot happen on the slot grid) closes
      // the open one too; the store merges rows of one second.
      close(done);
      second_ = sec;
    }
    ++n_;
    rpm_.add(x.rpm, n_);
    torque_.add(x.torque_Nm, n_);
    power_.add(x.power_W, n_);
    for (std::size_t c = 0; c < named_.size(); ++c) named_[c].add(x.named[c], n_);
  }
}

void RollupAccumulator::finish(std::vector<store::RollupRow>& done) { close(done); }

}  // namespace milltwin::daemon
