// milltwin::signal — milling-progress indicators from the drive's 1 ms samples.
// Knows nothing of files, SQLite or Modbus: it works on plain arrays.
// Physics and meaning of the indicators: docs/science.md §6.
#pragma once

#include <cstddef>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace milltwin::signal {

// Trailing rolling mean and sample standard deviation over the last N samples,
// O(1) per sample and numerically stable over 1e8+ samples: incremental
// add/remove updates with a periodic exact recomputation from the ring buffer,
// so rounding error cannot accumulate without bound.
class RollingStats {
 public:
  explicit RollingStats(std::size_t window_samples);  // window_samples >= 1
  void push(double x);
  std::size_t window() const { return window_; }
  std::size_t count() const { return count_; }       // min(pushed, window)
  double mean() const;                               // 0 when empty
  double stddev() const;                             // n-1; 0 when count < 2
  void reset();

 private:
  void recompute();
  std::size_t window_;
  double inv_window_;
  std::vector<double> ring_;
  std::size_t head_ = 0;
  std::size_t count_ = 0;
  std::size_t since_recompute_ = 0;
  double mean_ = 0.0;
  double m2_ = 0.0;  // sum of squared deviations from mean_ over the window
};

// The three drive channels, rolled together (one "sample" = one row).
struct RollingIndicatorsValue {
  double rpm_mean, rpm_std, torque_mean_Nm, torque_std_Nm, power_mean_W, power_std_W;
};
class RollingIndicators {
 public:
  explicit RollingIndicators(std::size_t window_samples)
      : rpm_(window_samples), torque_(window_samples), power_(window_samples) {}
  void push(double rpm, double torque_Nm, double power_W) {
    rpm_.push(rpm); torque_.push(torque_Nm); power_.push(power_W);
  }
  std::size_t count() const { return rpm_.count(); }
  RollingIndicatorsValue value() const {
    return {rpm_.mean(), rpm_.stddev(), torque_.mean(), torque_.stddev(), power_.mean(), power_.stddev()};
  }
 private:
  RollingStats rpm_, torque_, power_;
};

// Median of successive time differences; the nominal sample period. NaN if < 2 samples.
double median_time_step_s(std::span<const double> t_s);

struct Spectrum {
  std::vector<double> frequency_Hz, amplitude;
};

// Dominant oscillation period by FFTW. Holds the plans (one per length, made
// once and reused) and their aligned buffers; not thread-safe — one per thread.
class PeriodFinder {
 public:
  PeriodFinder();
  ~PeriodFinder();
  PeriodFinder(const PeriodFinder&) = delete;
  PeriodFinder& operator=(const PeriodFinder&) = delete;

  // Samples x[i] taken at t_s[i]; they are put on the grid
  // k = round((t_s[i] - t_s[0]) / sample_period_s), missing grid points being
  // zero after removing the mean of the present samples. The mean-removed signal
  // is multiplied by a symmetric Hann window w[k] = 0.5 (1 - cos(2 pi k / (n-1))),
  // transformed (r2c), bins below min_frequency_Hz (and DC) ignored, the peak
  // magnitude bin k refined by a parabola through ln|X| at k-1, k, k+1.
  // Returns 1/f_peak, or nullopt when there is no peak (constant signal, fewer
  // than 4 grid points, no bin at or above min_frequency_Hz).
  std::optional<double> dominant_period_s(std::span<const double> t_s, std::span<const double> x,
                                          double sample_period_s, double min_frequency_Hz = 0.5);
  // The one-sided amplitude spectrum the period is read from (the same grid, mean removal
  // and Hann window): bins k = 1 .. n/2 at k / (n sample_period_s), amplitude
  // 2 |X_k| / sum(w), so a sine of amplitude A on a bin reads A (in the signal's unit).
  // Empty when there are fewer than 4 grid points.
  Spectrum amplitude_spectrum(std::span<const double> t_s, std::span<const double> x, double sample_period_s);
  std::size_t plans_made() const;  // distinct lengths planned so far (for tests)

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

struct ChannelStats {
  std::size_t n = 0;
  double mean = 0, std = 0, min = 0, max = 0;  // std: sample standard deviation (n-1)
  std::optional<double> period_s;              // dominant oscillation period
};

// One channel's statistics over a burst (any channel: speed, torque, power, or a named
// one such as vial_temperature_C): mean, sample std, min, max, and its dominant period
// (PeriodFinder on the grid of sample_period_s; none when that is not > 0).
ChannelStats channel_stats(std::span<const double> t_s, std::span<const double> v, double sample_period_s,
                           PeriodFinder& finder, double min_frequency_Hz = 0.5);

// Least-squares torque = slope * rpm + intercept (Eigen), with R^2 and the
// Pearson torque–speed correlation (negative: torque and speed in opposite phase).
struct TorqueSpeedLaw {
  double slope_Nm_per_rpm = 0, intercept_Nm = 0, r2 = 0;
  double torque_rpm_corr = 0;
};
TorqueSpeedLaw fit_torque_speed_law(std::span<const double> rpm, std::span<const double> torque_Nm);

struct BurstIndicatorOptions {
  double min_frequency_Hz = 0.5;
  // The main period matches one impeller revolution when
  // |period - 60/mean_rpm| <= revolution_tolerance * 60/mean_rpm.
  double revolution_tolerance = 0.1;
};

struct BurstIndicators {
  double sample_period_s = 0;  // median time step
  ChannelStats rpm, torque_Nm, power_W;
  TorqueSpeedLaw law;
  double revolution_period_s = 0;              // 60 / mean rpm (NaN when mean rpm <= 0)
  std::optional<double> main_period_s;         // torque's dominant period
  bool period_matches_revolution = false;
};

// Per-burst indicators over present samples (gaps are just absent rows; t_s strictly increasing).
BurstIndicators compute_burst_indicators(std::span<const double> t_s, std::span<const double> rpm,
                                         std::span<const double> torque_Nm, std::span<const double> power_W,
                                         PeriodFinder& finder, const BurstIndicatorOptions& options = {});

// Trend of one indicator against milling time: ordinary least squares
// value = slope * t + intercept, slope's standard error, and a two-sided
// Student t test of slope = 0 at the given significance. detectable is false
// (say "no trend detectable") when n < 3, when x has no spread, or when p >= alpha.
struct Trend {
  std::size_t n = 0;
  double slope_per_h = 0, intercept = 0, slope_stderr = 0;
  double t_statistic = 0, p_value = 1;
  bool detectable = false;
};
Trend fit_trend(std::span<const double> milling_time_h, std::span<const double> value, double alpha = 0.05);

// Two-sided p-value of Student's t distribution with dof degrees of freedom:
// P(|T| >= |t|). Via the regularised incomplete beta function.
double student_t_two_sided_p(double t, double dof);

// Whether a powder is softer than the milling media (Al·MgO) or has a component
// harder than it (Al·B4C): sets the sign of the trend that means refinement.
enum class PowderVsMedia { softer, harder };
// One line of interpretation for a power/torque/speed-variation trend,
// following docs/science.md §6 (e.g. "rising: consistent with refinement ...",
// "no trend detectable").
std::string interpret_trend(const Trend& trend, PowderVsMedia powder);

}  // namespace milltwin::signal
