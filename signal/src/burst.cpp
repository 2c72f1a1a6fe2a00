#include "milltwin/signal/signal.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace milltwin::signal {

namespace {

// Four interleaved accumulators: the sums below run once per channel per burst
// on the replay's hot path, and a single accumulator is bound by add latency.
double mean_of(std::span<const double> v) {
  if (v.empty()) return 0.0;
  // Shifted by the first value so a large common offset costs no precision.
  const double shift = v[0];
  double s[4] = {0, 0, 0, 0};
  std::size_t i = 0;
  for (; i + 4 <= v.size(); i += 4)
    for (std::size_t j = 0; j < 4; ++j) s[j] += v[i + j] - shift;
  for (; i < v.size(); ++i) s[0] += v[i] - shift;
  return shift + ((s[0] + s[1]) + (s[2] + s[3])) / static_cast<double>(v.size());
}

struct Spread {
  double ss = 0, s = 0, min = 0, max = 0;  // sum of squared and of plain deviations from the mean
};

Spread spread_about(std::span<const double> v, double mean) {
  double ss[4] = {0, 0, 0, 0}, sd[4] = {0, 0, 0, 0};
  double lo[4] = {v[0], v[0], v[0], v[0]}, hi[4] = {v[0], v[0], v[0], v[0]};
  std::size_t i = 0;
  for (; i + 4 <= v.size(); i += 4)
    for (std::size_t j = 0; j < 4; ++j) {
      const double x = v[i + j], d = x - mean;
      ss[j] += d * d;
      sd[j] += d;
      lo[j] = x < lo[j] ? x : lo[j];
      hi[j] = x > hi[j] ? x : hi[j];
    }
  for (; i < v.size(); ++i) {
    const double x = v[i], d = x - mean;
    ss[0] += d * d;
    sd[0] += d;
    lo[0] = x < lo[0] ? x : lo[0];
    hi[0] = x > hi[0] ? x : hi[0];
  }
  return {(ss[0] + ss[1]) + (ss[2] + ss[3]), (sd[0] + sd[1]) + (sd[2] + sd[3]),
          std::min(std::min(lo[0], lo[1]), std::min(lo[2], lo[3])), std::max(std::max(hi[0], hi[1]), std::max(hi[2], hi[3]))};
}

}  // namespace

ChannelStats channel_stats(std::span<const double> t_s, std::span<const double> v, double dt,
                           PeriodFinder& finder, double min_frequency_Hz) {
  ChannelStats c;
  c.n = v.size();
  if (v.empty()) return c;
  c.mean = mean_of(v);
  // Two-pass variance with the correction term for the mean's rounding error.
  const Spread sp = spread_about(v, c.mean);
  const double n = static_cast<double>(v.size());
  c.std = v.size() < 2 ? 0.0 : std::sqrt(std::max(0.0, sp.ss - sp.s * sp.s / n) / (n - 1.0));
  c.min = sp.min;
  c.max = sp.max;
  if (std::isfinite(dt) && dt > 0.0) c.period_s = finder.dominant_period_s(t_s, v, dt, min_frequency_Hz);
  return c;
}

TorqueSpeedLaw fit_torque_speed_law(std::span<const double> rpm, std::span<const double> torque_Nm) {
  if (rpm.size() != torque_Nm.size())
    throw std::invalid_argument("fit_torque_speed_law: rpm and torque_Nm differ in length");
  TorqueSpeedLaw law;
  const Eigen::Index n = static_cast<Eigen::Index>(rpm.size());
  if (n == 0) return law;

  // Centring first: rpm sits near 400 with a few rpm of variation, so an
  // uncentred [rpm, 1] design would be badly conditioned.
  const double xm = mean_of(rpm), ym = mean_of(torque_Nm);
  Eigen::VectorXd xc(n), yc(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    xc[i] = rpm[static_cast<std::size_t>(i)] - xm;
    yc[i] = torque_Nm[static_cast<std::size_t>(i)] - ym;
  }
  const double sxx = xc.squaredNorm(), syy = yc.squaredNorm(), sxy = xc.dot(yc);

  if (sxx > 0.0 && n >= 2) {
    // Least squares on [x - xm, 1] through its 2x2 normal equations: centring
    // makes them well conditioned (cond ~ max(sxx, n) / min(sxx, n)), and it is
    // one pass over the data instead of a Householder QR of an n x 2 matrix.
    // The intercept column picks up the tiny residual mean left by rounding.
    Eigen::Matrix2d normal;
    normal << sxx, xc.sum(), xc.sum(), static_cast<double>(n);
    const Eigen::Vector2d rhs(sxy, yc.sum());
    const Eigen::Vector2d beta = normal.ldlt().solve(rhs);
    law.slope_Nm_per_rpm = beta[0];
    law.intercept_Nm = ym + beta[1] - beta[0] * xm;
    const double ss_res = (yc.array() - beta[0] * xc.array() - beta[1]).square().sum();
    law.r2 = syy > 0.0 ? 1.0 - ss_res / syy : 0.0;
  } else {
    // No speed variation: no slope can be fitted; the best constant is the mean.
    law.intercept_Nm = ym;
  }
  if (sxx > 0.0 && syy > 0.0) law.torque_rpm_corr = std::clamp(sxy / std::sqrt(sxx * syy), -1.0, 1.0);
  return law;
}

BurstIndicators compute_burst_indicators(std::span<const double> t_s, std::span<const double> rpm,
                                         std::span<const double> torque_Nm, std::span<const double> power_W,
                                         PeriodFinder& finder, const BurstIndicatorOptions& options) {
  const std::size_t m = t_s.size();
  if (rpm.size() != m || torque_Nm.size() != m || power_W.size() != m)
    throw std::invalid_argument("compute_burst_indicators: t_s, rpm, torque_Nm and power_W differ in length");
  for (std::size_t i = 1; i < m; ++i)
    if (!(t_s[i] > t_s[i - 1]))
      throw std::invalid_argument("compute_burst_indicators: t_s must be strictly increasing (index " +
                                  std::to_string(i) + ")");

  BurstIndicators b;
  b.sample_period_s = median_time_step_s(t_s);
  b.rpm = channel_stats(t_s, rpm, b.sample_period_s, finder, options.min_frequency_Hz);
  b.torque_Nm = channel_stats(t_s, torque_Nm, b.sample_period_s, finder, options.min_frequency_Hz);
  b.power_W = channel_stats(t_s, power_W, b.sample_period_s, finder, options.min_frequency_Hz);
  b.law = fit_torque_speed_law(rpm, torque_Nm);
  b.revolution_period_s = b.rpm.mean > 0.0 ? 60.0 / b.rpm.mean : std::numeric_limits<double>::quiet_NaN();
  b.main_period_s = b.torque_Nm.period_s;
  b.period_matches_revolution =
      b.main_period_s.has_value() && std::isfinite(b.revolution_period_s) &&
      std::abs(*b.main_period_s - b.revolution_period_s) <= options.revolution_tolerance * b.revolution_period_s;
  return b;
}

}  // namespace milltwin::signal
