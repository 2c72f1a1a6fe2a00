// Trend fitting, Student t p-values and the interpretation line.
#include <gtest/gtest.h>

#include <milltwin/signal/signal.hpp>

#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <vector>

using namespace milltwin::signal;

namespace {

// Deterministic standard normal noise (Box–Muller on splitmix64), the same on
// every standard library, so the "flat data" verdict cannot change between builds.
struct Noise {
  std::uint64_t state;
  double uniform() {
    std::uint64_t z = (state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    z ^= z >> 31;
    return (static_cast<double>(z >> 11) + 0.5) * 0x1.0p-53;  // (0, 1)
  }
  double normal() {
    const double u1 = uniform(), u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
  }
};

Trend make_trend(double slope, double noise_sd, int n, std::uint64_t seed) {
  Noise g{seed};
  std::vector<double> t, v;
  for (int i = 0; i < n; ++i) {
    t.push_back(0.5 * i);  // a burst every 30 min
    v.push_back(1200.0 + slope * t.back() + noise_sd * g.normal());
  }
  return fit_trend(t, v);
}

}  // namespace

TEST(StudentT, KnownCriticalValues) {
  // Two-sided 5 % critical values from standard tables.
  EXPECT_NEAR(student_t_two_sided_p(2.228, 10), 0.05, 1e-3);
  EXPECT_NEAR(student_t_two_sided_p(1.96, 1e6), 0.05, 1e-3);
  EXPECT_NEAR(student_t_two_sided_p(12.706, 1), 0.05, 1e-3);
  EXPECT_NEAR(student_t_two_sided_p(2.576, 1e6), 0.01, 1e-3);
  EXPECT_NEAR(student_t_two_sided_p(-2.228, 10), 0.05, 1e-3);  // symmetric
  EXPECT_EQ(student_t_two_sided_p(0.0, 10), 1.0);
  EXPECT_EQ(student_t_two_sided_p(std::numeric_limits<double>::infinity(), 10), 0.0);
  EXPECT_TRUE(std::isnan(student_t_two_sided_p(1.0, 0.0)));
}

TEST(StudentT, ClosedFormsForOneAndTwoDof) {
  // dof 1 is Cauchy: p = 1 - (2/pi) atan|t|. dof 2: p = 1 - |t| / sqrt(2 + t^2).
  for (double t : {0.01, 0.3, 1.0, 2.5, 7.0, 40.0, 1e3}) {
    EXPECT_NEAR(student_t_two_sided_p(t, 1), 1.0 - 2.0 / std::numbers::pi * std::atan(t), 1e-12) << t;
    EXPECT_NEAR(student_t_two_sided_p(t, 2), 1.0 - t / std::sqrt(2.0 + t * t), 1e-12) << t;
  }
}

TEST(StudentT, LargeDofApproachesNormal) {
  for (double t : {0.1, 0.5, 1.0, 1.96, 3.0, 6.0}) {
    const double normal = std::erfc(t / std::numbers::sqrt2);
    // First-order expansion: p - normal = phi(t) (t^3 + t) / (2 dof) + O(dof^-2).
    const double phi = std::exp(-0.5 * t * t) / std::sqrt(2.0 * std::numbers::pi);
    EXPECT_NEAR(student_t_two_sided_p(t, 1e4), normal + phi * (t * t * t + t) / 2e4, 1e-8) << t;
    // Either side of the switch from the incomplete beta to the expansion at 1e7.
    EXPECT_NEAR(student_t_two_sided_p(t, 1e7), normal, 1e-7) << t;
    EXPECT_NEAR(student_t_two_sided_p(t, 1.0000001e7), normal, 1e-7) << t;
    // Huge dof, where lgamma differences would have no correct digit left.
    EXPECT_NEAR(student_t_two_sided_p(t, 1e15), normal, 1e-13) << t;
    EXPECT_EQ(student_t_two_sided_p(t, std::numeric_limits<double>::infinity()), normal) << t;
  }
}

TEST(Trend, ExactLinearDataIsDetectable) {
  std::vector<double> t, v;
  for (int i = 0; i < 12; ++i) {
    t.push_back(0.5 * i + 0.25);
    v.push_back(3.5 * t.back() + 2.0);
  }
  const Trend tr = fit_trend(t, v);
  EXPECT_EQ(tr.n, 12u);
  EXPECT_NEAR(tr.slope_per_h, 3.5, 1e-12);
  EXPECT_NEAR(tr.intercept, 2.0, 1e-12);
  EXPECT_LT(tr.slope_stderr, 1e-12);
  EXPECT_LT(tr.p_value, 1e-12);
  EXPECT_TRUE(tr.detectable);
  EXPECT_EQ(interpret_trend(tr, PowderVsMedia::softer),
            "rising: consistent with refinement (powder softer than the media work-hardens)");
}

TEST(Trend, PerfectFitsInExactArithmetic) {
  // Small integers: residuals are exactly zero, so se = 0.
  const std::vector<double> t = {0, 1, 2, 3}, falling = {7, 5, 3, 1}, flat = {4, 4, 4, 4};
  const Trend f = fit_trend(t, falling);
  EXPECT_EQ(f.slope_per_h, -2.0);
  EXPECT_EQ(f.intercept, 7.0);
  EXPECT_EQ(f.slope_stderr, 0.0);
  EXPECT_EQ(f.p_value, 0.0);
  EXPECT_TRUE(std::isinf(f.t_statistic) && f.t_statistic < 0);
  EXPECT_TRUE(f.detectable);
  const Trend z = fit_trend(t, flat);
  EXPECT_EQ(z.slope_per_h, 0.0);
  EXPECT_EQ(z.p_value, 1.0);
  EXPECT_FALSE(z.detectable);
}

TEST(Trend, HandComputedStatistics) {
  // t = 0..4, v = 1, 3, 2, 5, 4: Sxx = 10, Sxy = 8, slope 0.8, intercept 1.4,
  // residuals -0.4, 0.8, -1.0, 1.2, -0.6, SS_res = 3.6, se = sqrt(3.6/3/10).
  const std::vector<double> t = {0, 1, 2, 3, 4}, v = {1, 3, 2, 5, 4};
  const Trend tr = fit_trend(t, v);
  EXPECT_NEAR(tr.slope_per_h, 0.8, 1e-14);
  EXPECT_NEAR(tr.intercept, 1.4, 1e-14);
  const double se = std::sqrt(3.6 / 3.0 / 10.0);
  EXPECT_NEAR(tr.slope_stderr, se, 1e-14);
  EXPECT_NEAR(tr.t_statistic, 0.8 / se, 1e-12);
  EXPECT_NEAR(tr.p_value, student_t_two_sided_p(0.8 / se, 3), 1e-14);
  // t = 2.309 with 3 dof: p ~ 0.104 (tables: t_{0.05,3} = 3.182, t_{0.10,3} = 2.353).
  EXPECT_GT(tr.p_value, 0.10);
  EXPECT_LT(tr.p_value, 0.11);
  EXPECT_FALSE(tr.detectable);
  EXPECT_TRUE(fit_trend(t, v, 0.2).detectable);  // alpha is honoured
}

TEST(Trend, FlatNoisyDataIsNotDetectable) {
  // Like the cryogenic run: 24 h of flat indicators with noise, 49 bursts.
  const Trend tr = make_trend(0.0, 15.0, 49, 12345);
  EXPECT_FALSE(tr.detectable) << "p = " << tr.p_value;
  EXPECT_GE(tr.p_value, 0.05);
  EXPECT_EQ(interpret_trend(tr, PowderVsMedia::softer), "no trend detectable");
  EXPECT_EQ(interpret_trend(tr, PowderVsMedia::harder), "no trend detectable");
  // The same noise on a real slope is detected, so the test can tell the two apart.
  const Trend rising = make_trend(5.0, 15.0, 49, 12345);
  EXPECT_TRUE(rising.detectable) << "p = " << rising.p_value;
  EXPECT_NEAR(rising.slope_per_h, 5.0, 4.0 * rising.slope_stderr);
}

TEST(Trend, TooFewPointsOrNoSpreadIsNotDetectable) {
  const std::vector<double> t2 = {0.0, 1.0}, v2 = {1.0, 3.0};
  const Trend two = fit_trend(t2, v2);
  EXPECT_EQ(two.n, 2u);
  EXPECT_DOUBLE_EQ(two.slope_per_h, 2.0);  // still reported
  EXPECT_FALSE(two.detectable);
  EXPECT_EQ(interpret_trend(two, PowderVsMedia::harder), "no trend detectable");

  const std::vector<double> same_t = {2.0, 2.0, 2.0, 2.0}, v4 = {1.0, 5.0, 2.0, 8.0};
  const Trend nospread = fit_trend(same_t, v4);
  EXPECT_FALSE(nospread.detectable);
  EXPECT_EQ(nospread.slope_per_h, 0.0);

  const std::vector<double> none;
  EXPECT_FALSE(fit_trend(none, none).detectable);
  EXPECT_THROW(fit_trend(t2, v4), std::invalid_argument);
}

TEST(Trend, InterpretationFollowsPowderHardness) {
  Trend up;
  up.n = 10;
  up.slope_per_h = 1.0;
  up.p_value = 0.001;
  up.detectable = true;
  Trend down = up;
  down.slope_per_h = -1.0;
  EXPECT_EQ(interpret_trend(up, PowderVsMedia::softer),
            "rising: consistent with refinement (powder softer than the media work-hardens)");
  EXPECT_EQ(interpret_trend(down, PowderVsMedia::softer),
            "falling: opposite to the refinement expected for a powder softer than the media");
  EXPECT_EQ(interpret_trend(down, PowderVsMedia::harder),
            "falling: consistent with refinement (hard particles embedding in the matrix)");
  EXPECT_EQ(interpret_trend(up, PowderVsMedia::harder),
            "rising: opposite to the refinement expected for a component harder than the media");
  Trend none = up;
  none.detectable = false;
  EXPECT_EQ(interpret_trend(none, PowderVsMedia::softer), "no trend detectable");
}
