// Torque–speed law and per-burst indicators against hand and closed-form values.
#include <gtest/gtest.h>

#include <milltwin/signal/signal.hpp>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <stdexcept>
#include <vector>

using namespace milltwin::signal;

namespace {

constexpr double kPi = std::numbers::pi;

struct Burst {
  std::vector<double> t, rpm, torque, power;
};

// A 10 s, 1 kHz burst at mean_rpm: torque oscillates with torque_period_s, speed in
// opposite phase (the drive's signature), power = T * w.
Burst drive_burst(double mean_rpm, double torque_period_s) {
  Burst b;
  for (int i = 0; i <= 10000; ++i) {
    const double t = i * 1e-3;
    const double s = std::sin(2 * kPi * t / torque_period_s);
    const double rpm = mean_rpm - 2.0 * s;
    const double torque = 50.0 + 5.0 * s;
    b.t.push_back(t);
    b.rpm.push_back(rpm);
    b.torque.push_back(torque);
    b.power.push_back(torque * rpm * 2 * kPi / 60.0);
  }
  return b;
}

}  // namespace

TEST(TorqueSpeedLaw, ExactLineRecovered) {
  // The law fitted to the drive (docs/science.md §5): T = -0.2 w + 86.3, over speeds near 400 rpm with a
  // few rpm of variation (the badly conditioned case without centring).
  std::vector<double> rpm, torque;
  for (int i = 0; i < 5000; ++i) {
    const double w = 403.0 + 3.0 * std::sin(0.01 * i) + 0.5 * std::cos(0.37 * i);
    rpm.push_back(w);
    torque.push_back(-0.2 * w + 86.3);
  }
  const TorqueSpeedLaw law = fit_torque_speed_law(rpm, torque);
  EXPECT_NEAR(law.slope_Nm_per_rpm, -0.2, 1e-9);
  EXPECT_NEAR(law.intercept_Nm, 86.3, 1e-9);
  EXPECT_NEAR(law.r2, 1.0, 1e-12);
  EXPECT_NEAR(law.torque_rpm_corr, -1.0, 1e-12);
}

TEST(TorqueSpeedLaw, OppositePhaseSinesAnticorrelate) {
  std::vector<double> rpm, torque;
  for (int i = 0; i < 3000; ++i) {
    const double s = std::sin(2 * kPi * i / 150.0);
    rpm.push_back(400.0 - 3.0 * s);
    torque.push_back(10.0 + 2.0 * s);
  }
  const TorqueSpeedLaw law = fit_torque_speed_law(rpm, torque);
  EXPECT_NEAR(law.torque_rpm_corr, -1.0, 1e-12);
  EXPECT_LT(law.slope_Nm_per_rpm, 0.0);
  EXPECT_NEAR(law.slope_Nm_per_rpm, -2.0 / 3.0, 1e-12);  // dT/dw = 2 / -3
  EXPECT_NEAR(law.intercept_Nm, 10.0 + 400.0 * 2.0 / 3.0, 1e-9);
}

TEST(TorqueSpeedLaw, NoiseGivesPartialFit) {
  std::mt19937_64 rng(42);
  std::normal_distribution<double> noise(0.0, 0.5);
  std::vector<double> rpm, torque;
  for (int i = 0; i < 2000; ++i) {
    const double w = 400.0 + 4.0 * std::sin(0.05 * i);
    rpm.push_back(w);
    torque.push_back(-0.2 * w + 86.3 + noise(rng));
  }
  const TorqueSpeedLaw law = fit_torque_speed_law(rpm, torque);
  EXPECT_GT(law.r2, 0.0);
  EXPECT_LT(law.r2, 1.0);
  // Simple regression: R^2 is the squared Pearson correlation (closed form).
  EXPECT_NEAR(law.r2, law.torque_rpm_corr * law.torque_rpm_corr, 1e-12);
  EXPECT_LT(law.torque_rpm_corr, 0.0);
  // Signal variance 0.2^2 * 8 = 0.32 vs noise 0.25: expected R^2 ~ 0.32/0.57 = 0.56.
  EXPECT_NEAR(law.r2, 0.32 / 0.57, 0.05);
  EXPECT_NEAR(law.slope_Nm_per_rpm, -0.2, 0.02);
}

TEST(TorqueSpeedLaw, DegenerateInputs) {
  const std::vector<double> flat_rpm = {400, 400, 400}, torque = {1, 2, 3};
  const TorqueSpeedLaw law = fit_torque_speed_law(flat_rpm, torque);
  EXPECT_EQ(law.slope_Nm_per_rpm, 0.0);
  EXPECT_DOUBLE_EQ(law.intercept_Nm, 2.0);
  EXPECT_EQ(law.r2, 0.0);
  EXPECT_EQ(law.torque_rpm_corr, 0.0);
  // Flat torque: perfectly explained by slope 0, but SS_tot = 0 gives R^2 = 0 by definition.
  const std::vector<double> rpm = {399, 400, 401}, flat_torque = {5, 5, 5};
  const TorqueSpeedLaw flat = fit_torque_speed_law(rpm, flat_torque);
  EXPECT_NEAR(flat.slope_Nm_per_rpm, 0.0, 1e-15);
  EXPECT_NEAR(flat.intercept_Nm, 5.0, 1e-12);
  EXPECT_EQ(flat.r2, 0.0);
  EXPECT_EQ(flat.torque_rpm_corr, 0.0);
  const std::vector<double> two = {1, 2};
  EXPECT_THROW(fit_torque_speed_law(rpm, two), std::invalid_argument);
}

TEST(BurstIndicators, HandValuesOnSmallArray) {
  PeriodFinder pf;
  const std::vector<double> t = {0.000, 0.001, 0.002, 0.003, 0.004};
  const std::vector<double> rpm = {400, 402, 398, 401, 399};   // mean 400, SS 10
  const std::vector<double> torque = {10, 12, 11, 13, 14};     // mean 12, SS 10
  const std::vector<double> power = {100, 100, 100, 100, 100};  // constant
  const BurstIndicators b = compute_burst_indicators(t, rpm, torque, power, pf);
  EXPECT_DOUBLE_EQ(b.sample_period_s, 1e-3);
  EXPECT_EQ(b.rpm.n, 5u);
  EXPECT_DOUBLE_EQ(b.rpm.mean, 400.0);
  EXPECT_DOUBLE_EQ(b.rpm.std, std::sqrt(10.0 / 4.0));
  EXPECT_EQ(b.rpm.min, 398.0);
  EXPECT_EQ(b.rpm.max, 402.0);
  EXPECT_DOUBLE_EQ(b.torque_Nm.mean, 12.0);
  EXPECT_DOUBLE_EQ(b.torque_Nm.std, std::sqrt(10.0 / 4.0));
  EXPECT_EQ(b.torque_Nm.min, 10.0);
  EXPECT_EQ(b.torque_Nm.max, 14.0);
  EXPECT_EQ(b.power_W.mean, 100.0);
  EXPECT_EQ(b.power_W.std, 0.0);
  EXPECT_FALSE(b.power_W.period_s.has_value());  // constant
  EXPECT_DOUBLE_EQ(b.revolution_period_s, 60.0 / 400.0);
  // Law by hand: Sxx = 10, Sxy = 0*(-2) + 2*0 + (-2)(-1) + 1*1 + (-1)*2 = 1.
  EXPECT_NEAR(b.law.slope_Nm_per_rpm, 0.1, 1e-12);
  EXPECT_NEAR(b.law.intercept_Nm, 12.0 - 0.1 * 400.0, 1e-9);
  EXPECT_NEAR(b.law.torque_rpm_corr, 1.0 / std::sqrt(10.0 * 10.0), 1e-12);
  EXPECT_NEAR(b.law.r2, 0.01, 1e-12);
  // Five 1 ms grid points: the only bins are 200 and 400 Hz, so whatever period is
  // found is a few ms, nowhere near one revolution.
  ASSERT_TRUE(b.torque_Nm.period_s.has_value());
  EXPECT_LT(*b.torque_Nm.period_s, 0.01);
  EXPECT_FALSE(b.period_matches_revolution);
}

TEST(BurstIndicators, TorqueAtOneRevolutionMatches) {
  PeriodFinder pf;
  const Burst d = drive_burst(400.0, 60.0 / 400.0);
  const BurstIndicators b = compute_burst_indicators(d.t, d.rpm, d.torque, d.power, pf);
  EXPECT_NEAR(b.sample_period_s, 1e-3, 1e-15);
  EXPECT_NEAR(b.rpm.mean, 400.0, 0.01);
  EXPECT_NEAR(b.revolution_period_s, 0.15, 0.15 * 1e-4);
  ASSERT_TRUE(b.main_period_s.has_value());
  EXPECT_NEAR(*b.main_period_s, 0.15, 0.005 * 0.15);
  EXPECT_TRUE(b.period_matches_revolution);
  ASSERT_TRUE(b.rpm.period_s.has_value());
  EXPECT_NEAR(*b.rpm.period_s, 0.15, 0.005 * 0.15);
  ASSERT_TRUE(b.power_W.period_s.has_value());
  EXPECT_NEAR(*b.power_W.period_s, 0.15, 0.005 * 0.15);
  // Speed in opposite phase with torque: T = 50 + 5 s, w = 400 - 2 s, slope -2.5.
  EXPECT_NEAR(b.law.torque_rpm_corr, -1.0, 1e-9);
  EXPECT_NEAR(b.law.slope_Nm_per_rpm, -2.5, 1e-9);
  // Torque std of 5 sin over whole periods-ish: 5/sqrt(2) within 0.5 %.
  EXPECT_NEAR(b.torque_Nm.std, 5.0 / std::sqrt(2.0), 0.005 * 5.0 / std::sqrt(2.0));
  EXPECT_EQ(pf.plans_made(), 1u);  // three channels, one length
}

TEST(BurstIndicators, TorqueAtOtherPeriodDoesNotMatch) {
  PeriodFinder pf;
  for (double period : {0.3, 0.1, 0.17}) {  // 0.17 s is 13 % off one revolution
    const Burst d = drive_burst(400.0, period);
    const BurstIndicators b = compute_burst_indicators(d.t, d.rpm, d.torque, d.power, pf);
    ASSERT_TRUE(b.main_period_s.has_value());
    EXPECT_NEAR(*b.main_period_s, period, 0.005 * period);
    EXPECT_FALSE(b.period_matches_revolution) << period;
  }
  // Widening the tolerance to 15 % admits 0.17 s.
  const Burst d = drive_burst(400.0, 0.17);
  BurstIndicatorOptions wide;
  wide.revolution_tolerance = 0.15;
  EXPECT_TRUE(compute_burst_indicators(d.t, d.rpm, d.torque, d.power, pf, wide).period_matches_revolution);
}

TEST(BurstIndicators, GappyBurstStillMatches) {
  PeriodFinder pf;
  const Burst full = drive_burst(400.0, 0.15);
  Burst g;
  for (std::size_t i = 0; i < full.t.size(); ++i) {
    if (i >= 6000 && i < 6200) continue;
    g.t.push_back(full.t[i]);
    g.rpm.push_back(full.rpm[i]);
    g.torque.push_back(full.torque[i]);
    g.power.push_back(full.power[i]);
  }
  const BurstIndicators b = compute_burst_indicators(g.t, g.rpm, g.torque, g.power, pf);
  EXPECT_EQ(b.torque_Nm.n, full.t.size() - 200);
  EXPECT_NEAR(b.sample_period_s, 1e-3, 1e-15);
  ASSERT_TRUE(b.main_period_s.has_value());
  EXPECT_NEAR(*b.main_period_s, 0.15, 0.005 * 0.15);
  EXPECT_TRUE(b.period_matches_revolution);
}

TEST(BurstIndicators, EmptyAndStoppedAndBadInput) {
  PeriodFinder pf;
  const std::vector<double> none;
  const BurstIndicators e = compute_burst_indicators(none, none, none, none, pf);
  EXPECT_TRUE(std::isnan(e.sample_period_s));
  EXPECT_EQ(e.rpm.n, 0u);
  EXPECT_TRUE(std::isnan(e.revolution_period_s));
  EXPECT_FALSE(e.main_period_s.has_value());
  EXPECT_FALSE(e.period_matches_revolution);

  // Mill stopped: mean rpm exactly 0, no revolution period.
  Burst d = drive_burst(400.0, 0.15);
  std::fill(d.rpm.begin(), d.rpm.end(), 0.0);
  const BurstIndicators s = compute_burst_indicators(d.t, d.rpm, d.torque, d.power, pf);
  EXPECT_TRUE(std::isnan(s.revolution_period_s));
  EXPECT_FALSE(s.period_matches_revolution);

  const std::vector<double> t = {0, 1e-3, 2e-3}, v = {1, 2, 3}, v2 = {1, 2};
  EXPECT_THROW(compute_burst_indicators(t, v, v, v2, pf), std::invalid_argument);
  const std::vector<double> repeated = {0, 1e-3, 1e-3};
  EXPECT_THROW(compute_burst_indicators(repeated, v, v, v, pf), std::invalid_argument);
}
