// PeriodFinder and median_time_step_s against signals of known period.
#include <gtest/gtest.h>

#include <milltwin/signal/signal.hpp>

#include <cmath>
#include <algorithm>
#include <functional>
#include <limits>
#include <numbers>
#include <random>
#include <stdexcept>
#include <vector>

using milltwin::signal::median_time_step_s;
using milltwin::signal::PeriodFinder;

namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDt = 1e-3;  // the drive's 1 ms samples

struct Series {
  std::vector<double> t, x;
};

// A 10 s burst at 1 kHz (10001 rows) of f(t).
Series burst(const std::function<double(double)>& f, double seconds = 10.0) {
  Series s;
  const int n = static_cast<int>(std::lround(seconds / kDt)) + 1;
  for (int i = 0; i < n; ++i) {
    const double t = i * kDt;
    s.t.push_back(t);
    s.x.push_back(f(t));
  }
  return s;
}

// Relative tolerance for recovered periods, as specified: 0.5 %.
constexpr double kRelTol = 0.005;

}  // namespace

TEST(PeriodFinder, PureSinesRecoveredWithinHalfPercent) {
  PeriodFinder pf;
  // 0.15 s is one revolution at 400 rpm; the others are off-bin on purpose.
  for (double period : {0.15, 0.1234, 0.0071, 0.5, 1.7}) {
    for (double phase : {0.0, 1.1}) {
      const Series s = burst([&](double t) { return 3.0 + 2.0 * std::sin(2 * kPi * t / period + phase); });
      const auto p = pf.dominant_period_s(s.t, s.x, kDt);
      ASSERT_TRUE(p.has_value()) << period;
      EXPECT_NEAR(*p, period, kRelTol * period) << "phase " << phase;
    }
  }
}

TEST(PeriodFinder, MainPeriodWinsOverWeakerHighFrequency) {
  PeriodFinder pf;
  // The weaker high-frequency oscillation the drive shows even with an empty mill.
  const Series s = burst([](double t) { return std::sin(2 * kPi * t / 0.15) + 0.3 * std::sin(2 * kPi * 43.0 * t); });
  const auto p = pf.dominant_period_s(s.t, s.x, kDt);
  ASSERT_TRUE(p.has_value());
  EXPECT_NEAR(*p, 0.15, kRelTol * 0.15);
  // And the weaker one is what remains when the main one is absent (the test can tell them apart).
  const Series hf = burst([](double t) { return 0.3 * std::sin(2 * kPi * 43.0 * t); });
  EXPECT_NEAR(*pf.dominant_period_s(hf.t, hf.x, kDt), 1.0 / 43.0, kRelTol / 43.0);
}

TEST(PeriodFinder, GapOfMissingRowsKeepsTheTimeBase) {
  PeriodFinder pf;
  const double period = 0.15;
  Series full = burst([&](double t) { return 5.0 + std::sin(2 * kPi * t / period); });
  Series gappy;
  for (std::size_t i = 0; i < full.t.size(); ++i) {
    if (i >= 4000 && i < 4200) continue;  // 200 consecutive rows lost
    gappy.t.push_back(full.t[i]);
    gappy.x.push_back(full.x[i]);
  }
  ASSERT_EQ(gappy.t.size(), full.t.size() - 200);
  const auto p = pf.dominant_period_s(gappy.t, gappy.x, kDt);
  ASSERT_TRUE(p.has_value());
  EXPECT_NEAR(*p, period, kRelTol * period);
  // Treating the rows as consecutive splices a phase jump into the signal and
  // moves the estimate out of tolerance (about 1 % here): the time base matters.
  std::vector<double> spliced_t(gappy.t.size());
  for (std::size_t i = 0; i < spliced_t.size(); ++i) spliced_t[i] = static_cast<double>(i) * kDt;
  const auto wrong = pf.dominant_period_s(spliced_t, gappy.x, kDt);
  ASSERT_TRUE(wrong.has_value());
  EXPECT_GT(std::abs(*wrong - period), kRelTol * period);
}

TEST(PeriodFinder, JitteredTimestampsSnapToTheGrid) {
  PeriodFinder pf;
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> jitter(-0.3e-3, 0.3e-3);
  Series s = burst([](double t) { return std::sin(2 * kPi * t / 0.15); });
  for (std::size_t i = 1; i < s.t.size(); ++i) s.t[i] += jitter(rng);
  const auto p = pf.dominant_period_s(s.t, s.x, kDt);
  ASSERT_TRUE(p.has_value());
  EXPECT_NEAR(*p, 0.15, kRelTol * 0.15);
}

TEST(PeriodFinder, ConstantSignalHasNoPeriod) {
  PeriodFinder pf;
  for (double level : {0.0, 3.7, 1e6 + 0.1}) {
    const Series s = burst([&](double) { return level; });
    EXPECT_FALSE(pf.dominant_period_s(s.t, s.x, kDt).has_value()) << level;
  }
}

TEST(PeriodFinder, ComponentBelowMinFrequencyIsIgnored) {
  PeriodFinder pf;
  // A 0.2 Hz drift twice as strong as the revolution oscillation.
  const Series s = burst([](double t) { return 2.0 * std::sin(2 * kPi * 0.2 * t) + std::sin(2 * kPi * t / 0.15); });
  const auto p = pf.dominant_period_s(s.t, s.x, kDt, 0.5);
  ASSERT_TRUE(p.has_value());
  EXPECT_NEAR(*p, 0.15, kRelTol * 0.15);
  // With the floor lowered the drift wins: 5 s is only two bins of a 10 s burst,
  // so the interpolation is coarse there; 5 % is enough to tell it from 0.15 s.
  const auto slow = pf.dominant_period_s(s.t, s.x, kDt, 0.1);
  ASSERT_TRUE(slow.has_value());
  EXPECT_NEAR(*slow, 5.0, 0.05 * 5.0);
}

TEST(PeriodFinder, NoPeakCases) {
  PeriodFinder pf;
  // Fewer than 4 grid points.
  const std::vector<double> t3 = {0.0, 1e-3, 2e-3}, x3 = {1.0, -1.0, 1.0};
  EXPECT_FALSE(pf.dominant_period_s(t3, x3, kDt).has_value());
  const std::vector<double> none;
  EXPECT_FALSE(pf.dominant_period_s(none, none, kDt).has_value());
  // No bin at or above the floor: the Nyquist frequency is 500 Hz.
  const Series s = burst([](double t) { return std::sin(2 * kPi * t / 0.15); });
  EXPECT_FALSE(pf.dominant_period_s(s.t, s.x, kDt, 600.0).has_value());
}

TEST(PeriodFinder, PlansAreMadeOncePerLength) {
  PeriodFinder pf;
  EXPECT_EQ(pf.plans_made(), 0u);
  const Series a = burst([](double t) { return std::sin(2 * kPi * t / 0.15); }, 10.0);
  const Series b = burst([](double t) { return std::sin(2 * kPi * t / 0.15); }, 1.0);
  for (int i = 0; i < 5; ++i) ASSERT_TRUE(pf.dominant_period_s(a.t, a.x, kDt).has_value());
  EXPECT_EQ(pf.plans_made(), 1u);
  const auto pb = pf.dominant_period_s(b.t, b.x, kDt);
  ASSERT_TRUE(pb.has_value());
  EXPECT_NEAR(*pb, 0.15, 0.02 * 0.15);  // 1 s burst: bins 1 Hz wide, coarser
  EXPECT_EQ(pf.plans_made(), 2u);
  // Reusing both lengths makes no new plan, and reused buffers give the same answer.
  const auto again = pf.dominant_period_s(a.t, a.x, kDt);
  EXPECT_EQ(*again, *pf.dominant_period_s(a.t, a.x, kDt));
  EXPECT_EQ(*pb, *pf.dominant_period_s(b.t, b.x, kDt));
  EXPECT_EQ(pf.plans_made(), 2u);
}

TEST(PeriodFinder, PlanCacheIsBoundedLeastRecentlyUsed) {
  // The finder keeps at most 32 lengths; the least recently used one goes first.
  PeriodFinder pf;
  auto run = [&](std::size_t n) {
    std::vector<double> t(n), x(n);
    for (std::size_t i = 0; i < n; ++i) {
      t[i] = static_cast<double>(i) * kDt;
      x[i] = std::sin(2 * kPi * t[i] / 0.01);
    }
    return pf.dominant_period_s(t, x, kDt);
  };
  for (std::size_t n = 100; n < 132; ++n) ASSERT_TRUE(run(n).has_value());
  EXPECT_EQ(pf.plans_made(), 32u);
  ASSERT_TRUE(run(100).has_value());  // refreshes 100; 101 is now the oldest
  EXPECT_EQ(pf.plans_made(), 32u);
  ASSERT_TRUE(run(200).has_value());  // evicts 101
  EXPECT_EQ(pf.plans_made(), 33u);
  ASSERT_TRUE(run(100).has_value());  // still cached
  EXPECT_EQ(pf.plans_made(), 33u);
  ASSERT_TRUE(run(101).has_value());  // was evicted: planned again
  EXPECT_EQ(pf.plans_made(), 34u);
}

TEST(PeriodFinder, RejectsBadInput) {
  PeriodFinder pf;
  const std::vector<double> t = {0.0, 1e-3, 2e-3, 3e-3, 4e-3}, x = {0, 1, 0, -1, 0};
  const std::vector<double> short_x = {0, 1};
  EXPECT_THROW(pf.dominant_period_s(t, short_x, kDt), std::invalid_argument);
  EXPECT_THROW(pf.dominant_period_s(t, x, 0.0), std::invalid_argument);
  EXPECT_THROW(pf.dominant_period_s(t, x, -1e-3), std::invalid_argument);
  EXPECT_THROW(pf.dominant_period_s(t, x, std::numeric_limits<double>::quiet_NaN()), std::invalid_argument);
  const std::vector<double> backwards = {0.0, 2e-3, 1e-3, 3e-3, 4e-3};
  EXPECT_THROW(pf.dominant_period_s(backwards, x, kDt), std::invalid_argument);
  const std::vector<double> nan_x = {0, 1, std::numeric_limits<double>::quiet_NaN(), -1, 0};
  EXPECT_THROW(pf.dominant_period_s(t, nan_x, kDt), std::invalid_argument);
  // A stray timestamp 1000 s away would need a 1e6-point grid for 5 samples.
  const std::vector<double> absurd = {0.0, 1e-3, 2e-3, 3e-3, 1000.0};
  EXPECT_THROW(pf.dominant_period_s(absurd, x, kDt), std::invalid_argument);
  // Nothing was planned for any rejected call.
  EXPECT_EQ(pf.plans_made(), 0u);
}

TEST(MedianTimeStep, MedianOfDifferences) {
  const std::vector<double> odd = {0.0, 1.0, 3.0, 4.0};  // diffs 1, 2, 1
  EXPECT_DOUBLE_EQ(median_time_step_s(odd), 1.0);
  const std::vector<double> even = {0.0, 1.0, 3.0, 6.0, 16.0};  // diffs 1, 2, 3, 10
  EXPECT_DOUBLE_EQ(median_time_step_s(even), 2.5);
  // A gap does not move the median of a 1 ms series.
  std::vector<double> t;
  for (int i = 0; i < 1000; ++i) t.push_back((i < 500 ? i : i + 200) * 1e-3);
  EXPECT_NEAR(median_time_step_s(t), 1e-3, 1e-15);
  EXPECT_TRUE(std::isnan(median_time_step_s(std::vector<double>{1.0})));
  EXPECT_TRUE(std::isnan(median_time_step_s(std::vector<double>{})));
}

// The spectrum behind the period: a sine of amplitude A on a bin reads A there (the Hann
// window's amplitude correction), and its peak is the dominant period's frequency.
TEST(AmplitudeSpectrum, ReadsASineAmplitudeAtItsFrequency) {
  const double dt = 1e-3, f0 = 25.0, A = 3.0;  // 10 s: bins every 0.1 Hz, 25 Hz on one
  std::vector<double> t, x;
  for (int i = 0; i <= 10000; ++i) {
    t.push_back(i * dt);
    x.push_back(7.0 + A * std::sin(2 * std::numbers::pi * f0 * i * dt));
  }
  milltwin::signal::PeriodFinder finder;
  const auto s = finder.amplitude_spectrum(t, x, dt);
  ASSERT_EQ(s.frequency_Hz.size(), s.amplitude.size());
  ASSERT_EQ(s.frequency_Hz.size(), 10001u / 2);
  const auto peak = std::max_element(s.amplitude.begin(), s.amplitude.end()) - s.amplitude.begin();
  EXPECT_NEAR(s.frequency_Hz[static_cast<std::size_t>(peak)], f0, 0.1);
  EXPECT_NEAR(s.amplitude[static_cast<std::size_t>(peak)], A, 0.01 * A);
  EXPECT_NEAR(1.0 / *finder.dominant_period_s(t, x, dt), f0, 0.05);
  EXPECT_TRUE(finder.amplitude_spectrum(std::vector<double>{0, 1e-3}, std::vector<double>{1, 2}, dt).amplitude.empty());
}
