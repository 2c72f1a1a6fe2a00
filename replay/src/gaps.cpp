// The gap rule (gaps.hpp).
#include "milltwin/replay/gaps.hpp"

#include <algorithm>
#include <cmath>

namespace milltwin::replay {

std::int64_t missing_samples_in(double step_s, double period_s) {
  const double periods = step_s / period_s;
  if (!(periods < kMaxGapPeriods)) return static_cast<std::int64_t>(kMaxGapPeriods);
  return std::max<std::int64_t>(1, std::llround(periods) - 1);
}

std::vector<Gap> find_gaps(std::span<const double> t_s, double period_s, double gap_factor) {
  std::vector<Gap> gaps;
  for (std::size_t i = 1; i < t_s.size(); ++i) {
    const double step = t_s[i] - t_s[i - 1];
    if (step > gap_factor * period_s) gaps.push_back({t_s[i - 1], t_s[i], missing_samples_in(step, period_s), i});
  }
  return gaps;
}

}  // namespace milltwin::replay
