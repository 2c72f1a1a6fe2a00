#include "milltwin/pipeline/analyse.hpp"

#include <algorithm>
#include <cmath>

namespace milltwin::pipeline {

std::size_t samples_in(double seconds, double period_s) {
  if (!(period_s > 0)) return 1;
  return std::max<std::size_t>(1, static_cast<std::size_t>(std::llround(seconds / period_s)));
}

AnalysedBurst analyse_burst(const replay::Burst& burst, const SignalSettings& settings, signal::PeriodFinder& finder) {
  AnalysedBurst out;
  signal::BurstIndicatorOptions opt;
  opt.min_frequency_Hz = settings.min_frequency_Hz;
  opt.revolution_tolerance = settings.revolution_tolerance;
  out.indicators = signal::compute_burst_indicators(burst.t_s, burst.rpm, burst.torque_Nm, burst.power_W, finder, opt);

  // Rolling windows count rows (the last N rows), at the burst's nominal period.
  const double period = burst.sample_period_s > 0 ? burst.sample_period_s : out.indicators.sample_period_s;
  out.rolling_window_samples = samples_in(settings.rolling_window_s, period);
  const std::size_t every = samples_in(settings.rolling_store_every_s, period);
  signal::RollingIndicators rolling(out.rolling_window_samples);
  std::vector<signal::RollingStats> named(burst.channels.size(), signal::RollingStats(out.rolling_window_samples));
  const std::size_t n = burst.samples();
  out.rolling.reserve(n / every + 1);
  for (const auto& c : burst.channels)
    out.channels.push_back(signal::channel_stats(burst.t_s, c.values, out.indicators.sample_period_s, finder,
                                                 settings.min_frequency_Hz));
  for (std::size_t i = 0; i < n; ++i) {
    rolling.push(burst.rpm[i], burst.torque_Nm[i], burst.power_W[i]);
    for (std::size_t c = 0; c < named.size(); ++c) named[c].push(burst.channels[c].values[i]);
    const bool full = rolling.count() == out.rolling_window_samples;
    if (full && ((i + 1) % every == 0 || i + 1 == n)) {
      const auto v = rolling.value();
      out.rolling.push_back({burst.t_s[i], v.rpm_mean, v.rpm_std, v.torque_mean_Nm, v.torque_std_Nm, v.power_mean_W,
                             v.power_std_W});
      for (std::size_t c = 0; c < named.size(); ++c)
        out.channel_rolling.push_back({burst.channels[c].name, burst.t_s[i], named[c].mean(), named[c].stddev()});
    }
  }
  return out;
}

store::BurstRecord to_record(const replay::Burst& burst, const AnalysedBurst& analysed,
                             std::optional<double> milling_time_h, bool with_raw_samples) {
  const auto& ind = analysed.indicators;
  store::BurstRecord r;
  r.source_file = burst.file;
  r.content_sha256 = burst.content_sha256;
  r.milling_time_h = milling_time_h;
  r.samples = static_cast<std::int64_t>(burst.samples());
  r.missing_samples = burst.missing_samples();
  r.sample_period_s = burst.sample_period_s;
  r.t0_s = burst.t_s.empty() ? 0.0 : burst.t_s.front();
  r.duration_s = burst.duration_s();
  for (const auto& g : burst.gaps) r.gaps.push_back({g.t_start_s, g.t_end_s, g.missing_samples});
  auto channel = [](const char* name, const signal::ChannelStats& c) {
    return store::ChannelRecord{name, static_cast<std::int64_t>(c.n), c.mean, c.std, c.min, c.max, c.period_s, ""};
  };
  r.channels = {channel("rpm", ind.rpm), channel("torque_Nm", ind.torque_Nm), channel("power_W", ind.power_W)};
  for (std::size_t c = 0; c < burst.channels.size() && c < analysed.channels.size(); ++c) {
    r.channels.push_back(channel(burst.channels[c].name.c_str(), analysed.channels[c]));
    r.channels.back().unit = burst.channels[c].unit;
  }
  r.channel_rolling = analysed.channel_rolling;
  r.law = {ind.law.slope_Nm_per_rpm, ind.law.intercept_Nm, ind.law.r2, ind.law.torque_rpm_corr,
           ind.revolution_period_s, ind.main_period_s, ind.period_matches_revolution};
  r.rolling = analysed.rolling;
  if (with_raw_samples) {
    r.t_s = burst.t_s;
    r.rpm = burst.rpm;
    r.torque_Nm = burst.torque_Nm;
    r.power_W = burst.power_W;
    for (const auto& c : burst.channels) r.channel_samples.push_back({c.name, c.values});
  }
  return r;
}

}  // namespace milltwin::pipeline
