// milltwin::base sample statistics: the mean and the sample standard deviation (n - 1) of a
// set of values, the two every module that pools runs or draws needs.
#pragma once

#include <cmath>
#include <vector>

namespace milltwin {

// The mean; 0 for no values.
inline double sample_mean(const std::vector<double>& v) {
  double a = 0;
  for (double x : v) a += x;
  return v.empty() ? 0.0 : a / static_cast<double>(v.size());
}
// The sample standard deviation (n - 1); 0 for fewer than two values.
inline double sample_std(const std::vector<double>& v) {
  if (v.size() < 2) return 0.0;
  const double m = sample_mean(v);
  double q = 0;
  for (double x : v) q += (x - m) * (x - m);
  return std::sqrt(q / static_cast<double>(v.size() - 1));
}

}  // namespace milltwin
