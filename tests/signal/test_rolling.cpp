// RollingStats against brute-force window statistics.
#include <gtest/gtest.h>

#include <milltwin/signal/signal.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <deque>
#include <numbers>
#include <random>
#include <stdexcept>
#include <vector>

using milltwin::signal::RollingIndicators;
using milltwin::signal::RollingStats;

namespace {

struct WindowStats {
  double mean, std;
};

// Reference: two passes in long double over the values, shifted by the first one.
template <class It>
WindowStats brute_force(It first, It last) {
  const auto n = static_cast<long double>(std::distance(first, last));
  if (n == 0) return {0.0, 0.0};
  const long double shift = *first;
  long double s = 0;
  for (It it = first; it != last; ++it) s += static_cast<long double>(*it) - shift;
  const long double m = s / n;
  long double ss = 0;
  for (It it = first; it != last; ++it) {
    const long double d = (static_cast<long double>(*it) - shift) - m;
    ss += d * d;
  }
  return {static_cast<double>(shift + m), n < 2 ? 0.0 : static_cast<double>(std::sqrt(ss / (n - 1)))};
}

// Counter-based noise in [-1, 1): a pure function of i, so the stability test can
// regenerate any window without storing 1e8 samples.
double hash_noise(std::uint64_t i) {
  std::uint64_t z = i + 0x9E3779B97F4A7C15ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  z ^= z >> 31;
  return static_cast<double>(z >> 11) * 0x1.0p-52 - 1.0;
}

}  // namespace

TEST(RollingStats, MatchesBruteForceWindowAtEveryPush) {
  std::mt19937_64 rng(20240611);
  std::uniform_real_distribution<double> u(-3.0, 7.0);
  for (std::size_t window : {1u, 2u, 3u, 7u, 64u, 1000u}) {
    RollingStats rs(window);
    std::deque<double> ref;
    // 3000 pushes: covers warm-up (count < N) and several recomputation cycles.
    for (int i = 0; i < 3000; ++i) {
      const double x = 100.0 + u(rng);
      rs.push(x);
      ref.push_back(x);
      if (ref.size() > window) ref.pop_front();
      const WindowStats b = brute_force(ref.begin(), ref.end());
      ASSERT_EQ(rs.count(), std::min<std::size_t>(static_cast<std::size_t>(i) + 1, window));
      // Values ~100 with spread ~3. Rounding in the updates is relative to the
      // data's magnitude, not to the std (a window of two close values can have a
      // tiny std), so both tolerances carry a 1e-12 * |mean| term (~1e4 ulps).
      const double scale = 1e-12 * std::abs(b.mean);
      ASSERT_NEAR(rs.mean(), b.mean, scale) << "window " << window << " push " << i;
      ASSERT_NEAR(rs.stddev(), b.std, 1e-10 * b.std + scale) << "window " << window << " push " << i;
    }
  }
}

TEST(RollingStats, WindowOfOneIsTheLastSample) {
  RollingStats rs(1);
  for (double x : {3.0, -2.5, 1e6, 0.125}) {
    rs.push(x);
    EXPECT_EQ(rs.count(), 1u);
    EXPECT_DOUBLE_EQ(rs.mean(), x);
    EXPECT_EQ(rs.stddev(), 0.0);
  }
}

TEST(RollingStats, EmptyAndWarmUpAndReset) {
  RollingStats rs(10);
  EXPECT_EQ(rs.window(), 10u);
  EXPECT_EQ(rs.count(), 0u);
  EXPECT_EQ(rs.mean(), 0.0);
  EXPECT_EQ(rs.stddev(), 0.0);
  rs.push(4.0);
  EXPECT_EQ(rs.mean(), 4.0);
  EXPECT_EQ(rs.stddev(), 0.0);  // count < 2
  rs.push(6.0);
  EXPECT_DOUBLE_EQ(rs.mean(), 5.0);
  EXPECT_DOUBLE_EQ(rs.stddev(), std::sqrt(2.0));  // n-1: ((1 + 1) / 1)^0.5
  rs.reset();
  EXPECT_EQ(rs.count(), 0u);
  EXPECT_EQ(rs.mean(), 0.0);
  rs.push(-1.0);
  EXPECT_EQ(rs.mean(), -1.0);
  EXPECT_EQ(rs.count(), 1u);
}

TEST(RollingStats, ConstantSignalHasZeroStd) {
  RollingStats rs(100);
  for (int i = 0; i < 1000; ++i) rs.push(1e6 + 0.1);
  EXPECT_DOUBLE_EQ(rs.mean(), 1e6 + 0.1);
  EXPECT_LE(rs.stddev(), 1e-9);
}

TEST(RollingStats, ZeroWindowThrows) { EXPECT_THROW(RollingStats(0), std::invalid_argument); }

TEST(RollingIndicators, RollsThreeChannelsTogether) {
  RollingIndicators ri(3);
  ri.push(400, 10, 400);
  ri.push(402, 12, 500);
  ri.push(404, 14, 600);
  ri.push(406, 16, 700);  // window now {402..406}
  EXPECT_EQ(ri.count(), 3u);
  const auto v = ri.value();
  EXPECT_DOUBLE_EQ(v.rpm_mean, 404.0);
  EXPECT_DOUBLE_EQ(v.rpm_std, 2.0);
  EXPECT_DOUBLE_EQ(v.torque_mean_Nm, 14.0);
  EXPECT_DOUBLE_EQ(v.torque_std_Nm, 2.0);
  EXPECT_DOUBLE_EQ(v.power_mean_W, 600.0);
  EXPECT_DOUBLE_EQ(v.power_std_W, 100.0);
}

// 1e8 samples of 1e6 + sin + 1e-3 noise (a 1 ms drive signal over ~28 h): the
// rolling values must agree with an exact two-pass over the same window at
// checkpoints spread over the run, to 1e-8 relative on std (the true std is ~0.7,
// the offset 1e6 times larger) and 5e-8 absolute on the mean (5e-14 relative).
// These are tight enough that add/remove updates alone, without the periodic
// recomputation, fail them over 1e8 samples (measured: std 5e-8, mean 4e-7 off),
// while the implementation stays ~100x inside them. Under AddressSanitizer the run is cut to 1e7 samples to stay well
// inside a minute; the checks are the same.
TEST(RollingStats, StableOver1e8SamplesWithLargeOffset) {
#if defined(__SANITIZE_ADDRESS__)
  constexpr std::uint64_t kSamples = 10'000'000;
#else
  constexpr std::uint64_t kSamples = 100'000'000;
#endif
  // A sine period of 150 samples (one revolution at 400 rpm); a table keeps the
  // generator cheap so the test times the statistics, not std::sin.
  constexpr std::size_t kPeriod = 150;
  std::vector<double> sine(kPeriod);
  for (std::size_t k = 0; k < kPeriod; ++k) sine[k] = std::sin(2.0 * std::numbers::pi * static_cast<double>(k) / kPeriod);
  auto sample = [&](std::uint64_t i) { return 1e6 + sine[i % kPeriod] + 1e-3 * hash_noise(i); };

  const std::size_t windows[] = {1000, 10007};
  RollingStats a(windows[0]), b(windows[1]);
  RollingStats* rs[] = {&a, &b};

  std::vector<std::uint64_t> checkpoints = {windows[1] - 1, 1'234'567};
  for (std::uint64_t c = kSamples / 10; c <= kSamples; c += kSamples / 10) checkpoints.push_back(c - 1);
  checkpoints.push_back(kSamples / 3 + 17);
  std::sort(checkpoints.begin(), checkpoints.end());

  double worst_std_rel = 0.0, worst_mean_abs = 0.0;
  std::vector<double> buf;
  const auto t0 = std::chrono::steady_clock::now();
  std::size_t next = 0;
  for (std::uint64_t i = 0; i < kSamples; ++i) {
    const double x = sample(i);
    a.push(x);
    b.push(x);
    if (next < checkpoints.size() && i == checkpoints[next]) {
      ++next;
      for (int w = 0; w < 2; ++w) {
        const std::size_t n = windows[w];
        buf.clear();
        for (std::uint64_t j = i + 1 - n; j <= i; ++j) buf.push_back(sample(j));
        const WindowStats ref = brute_force(buf.begin(), buf.end());
        const double rel = std::abs(rs[w]->stddev() - ref.std) / ref.std;
        const double abs_mean = std::abs(rs[w]->mean() - ref.mean);
        worst_std_rel = std::max(worst_std_rel, rel);
        worst_mean_abs = std::max(worst_mean_abs, abs_mean);
        EXPECT_LT(rel, 1e-8) << "window " << n << " at sample " << i;
        EXPECT_LT(abs_mean, 5e-8) << "window " << n << " at sample " << i;
      }
    }
  }
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_EQ(next, checkpoints.size());
  RecordProperty("samples", std::to_string(kSamples));
  RecordProperty("seconds", std::to_string(secs));
  std::printf("[          ] %llu samples x 2 windows in %.2f s; worst std rel err %.3g, worst mean abs err %.3g\n",
              static_cast<unsigned long long>(kSamples), secs, worst_std_rel, worst_mean_abs);
}
