#include "milltwin/signal/signal.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

namespace milltwin::signal {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Continued fraction for the regularised incomplete beta (modified Lentz), in the
// form that converges fast for x < (a+1)/(a+b+2). Iterations grow at most like
// sqrt(max(a, b)); the cap is far above what dof <= 1e7 (the range used) needs.
double beta_continued_fraction(double a, double b, double x) {
  constexpr int kMaxIter = 200000;
  constexpr double kEps = 1e-15;
  constexpr double kTiny = 1e-300;
  const double qab = a + b, qap = a + 1.0, qam = a - 1.0;
  double c = 1.0;
  double d = 1.0 - qab * x / qap;
  if (std::abs(d) < kTiny) d = kTiny;
  d = 1.0 / d;
  double h = d;
  for (int m = 1; m <= kMaxIter; ++m) {
    const double md = m, m2 = 2.0 * md;
    // Even step: d_{2m} = m (b - m) x / ((a + 2m - 1)(a + 2m)).
    double aa = md * (b - md) * x / ((qam + m2) * (a + m2));
    d = 1.0 + aa * d;
    if (std::abs(d) < kTiny) d = kTiny;
    c = 1.0 + aa / c;
    if (std::abs(c) < kTiny) c = kTiny;
    d = 1.0 / d;
    h *= d * c;
    // Odd step: d_{2m+1} = -(a + m)(a + b + m) x / ((a + 2m)(a + 2m + 1)).
    aa = -(a + md) * (qab + md) * x / ((a + m2) * (qap + m2));
    d = 1.0 + aa * d;
    if (std::abs(d) < kTiny) d = kTiny;
    c = 1.0 + aa / c;
    if (std::abs(c) < kTiny) c = kTiny;
    d = 1.0 / d;
    const double del = d * c;
    h *= del;
    if (std::abs(del - 1.0) < kEps) break;
  }
  return h;
}

// I_x(a, b) with y = 1 - x passed separately, so that x near 1 (large dof, small
// t) keeps its precision in ln(1 - x).
double regularised_incomplete_beta(double a, double b, double x, double y) {
  if (x <= 0.0) return 0.0;
  if (y <= 0.0) return 1.0;
  const double ln_front =
      std::lgamma(a + b) - std::lgamma(a) - std::lgamma(b) + a * std::log(x) + b * std::log(y);
  const double front = std::exp(ln_front);
  if (x < (a + 1.0) / (a + b + 2.0)) return front * beta_continued_fraction(a, b, x) / a;
  return 1.0 - front * beta_continued_fraction(b, a, y) / b;
}

double mean_of(std::span<const double> v) {
  const double shift = v[0];
  double s = 0.0;
  for (double x : v) s += x - shift;
  return shift + s / static_cast<double>(v.size());
}

}  // namespace

double student_t_two_sided_p(double t, double dof) {
  if (std::isnan(t) || !(dof > 0.0)) return kNaN;
  if (t == 0.0) return 1.0;
  if (std::isinf(t)) return 0.0;
  const double t2 = t * t;
  if (dof > 1e7) {
    // lgamma(dof/2 + 1/2) - lgamma(dof/2) cancels catastrophically for huge dof
    // (at 1e15 no digit survives), so use the normal tail with its first-order
    // correction, P = erfc(|t|/sqrt2) + phi(t) (|t|^3 + |t|) / (2 dof); the
    // neglected term is relatively O(t^8 / dof^2), negligible at this dof.
    const double at = std::abs(t);
    const double phi = std::exp(-0.5 * t2) / std::sqrt(2.0 * std::numbers::pi);
    return std::clamp(std::erfc(at / std::numbers::sqrt2) + phi * (at * t2 + at) / (2.0 * dof), 0.0, 1.0);
  }
  // P(|T| >= |t|) = I_{dof/(dof+t^2)}(dof/2, 1/2).
  const double x = dof / (dof + t2);
  const double y = t2 / (dof + t2);
  const double p = regularised_incomplete_beta(0.5 * dof, 0.5, x, y);
  return std::clamp(p, 0.0, 1.0);
}

Trend fit_trend(std::span<const double> milling_time_h, std::span<const double> value, double alpha) {
  if (milling_time_h.size() != value.size())
    throw std::invalid_argument("fit_trend: milling_time_h and value differ in length");
  Trend tr;
  tr.n = value.size();
  if (tr.n == 0) {
    tr.slope_stderr = kNaN;
    return tr;
  }
  // Centred sums: milling time may be tens of hours with small spacing.
  const double xm = mean_of(milling_time_h), ym = mean_of(value);
  double sxx = 0.0, sxy = 0.0;
  for (std::size_t i = 0; i < tr.n; ++i) {
    const double dx = milling_time_h[i] - xm;
    sxx += dx * dx;
    sxy += dx * (value[i] - ym);
  }
  if (tr.n < 2 || !(sxx > 0.0)) {
    // No spread in time: the slope is undefined; report the level only.
    tr.intercept = ym;
    tr.slope_stderr = kNaN;
    return tr;
  }
  tr.slope_per_h = sxy / sxx;
  tr.intercept = ym - tr.slope_per_h * xm;
  if (tr.n < 3) {
    // Two points always fit exactly: no residual degrees of freedom to test with.
    tr.slope_stderr = kNaN;
    return tr;
  }
  double ss_res = 0.0;
  for (std::size_t i = 0; i < tr.n; ++i) {
    const double r = (value[i] - ym) - tr.slope_per_h * (milling_time_h[i] - xm);
    ss_res += r * r;
  }
  const double dof = static_cast<double>(tr.n - 2);
  tr.slope_stderr = std::sqrt(ss_res / dof / sxx);
  if (tr.slope_per_h == 0.0) {
    tr.t_statistic = 0.0;
    tr.p_value = 1.0;
  } else if (tr.slope_stderr == 0.0) {
    // Perfect fit with a non-zero slope: the trend is certain.
    tr.t_statistic = std::copysign(std::numeric_limits<double>::infinity(), tr.slope_per_h);
    tr.p_value = 0.0;
  } else {
    tr.t_statistic = tr.slope_per_h / tr.slope_stderr;
    tr.p_value = student_t_two_sided_p(tr.t_statistic, dof);
  }
  tr.detectable = tr.p_value < alpha;
  return tr;
}

std::string interpret_trend(const Trend& trend, PowderVsMedia powder) {
  if (!trend.detectable) return "no trend detectable";
  const bool rising = trend.slope_per_h > 0.0;
  const char* text = nullptr;
  if (powder == PowderVsMedia::softer)
    text = rising ? "consistent with refinement (powder softer than the media work-hardens)"
                  : "opposite to the refinement expected for a powder softer than the media";
  else
    text = rising ? "opposite to the refinement expected for a component harder than the media"
                  : "consistent with refinement (hard particles embedding in the matrix)";
  return std::string(rising ? "rising: " : "falling: ") + text;
}

}  // namespace milltwin::signal
