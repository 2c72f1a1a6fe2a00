#include "milltwin/pipeline/figures.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <stdexcept>

namespace milltwin::pipeline {

namespace {

std::string format(const char* f, double a) {
  char b[64];
  std::snprintf(b, sizeof b, f, a);
  return b;
}

std::string stem_of(const std::string& file) { return std::filesystem::path(file).stem().string(); }

// A NaN point inside each gap, which breaks a line series there.
void break_at_gaps(plot::Series& s, const std::vector<replay::Gap>& gaps) {
  for (const auto& g : gaps) {
    const auto i = std::lower_bound(s.x.begin(), s.x.end(), g.t_end_s) - s.x.begin();
    s.x.insert(s.x.begin() + i, 0.5 * (g.t_start_s + g.t_end_s));
    s.y.insert(s.y.begin() + i, std::nan(""));
  }
}

std::string title_of(const replay::Burst& b) { return std::filesystem::path(b.file).filename().string(); }

}  // namespace

plot::Figure channels_figure(const replay::Burst& b, const AnalysedBurst& a) {
  const double window_s = static_cast<double>(a.rolling_window_samples) * a.indicators.sample_period_s;
  struct Channel {
    const std::vector<double>* samples;
    std::string label;
    double store::RollingRecord::*mean;
  };
  const Channel channels[] = {
      {&b.rpm, "speed, rpm", &store::RollingRecord::rpm_mean},
      {&b.torque_Nm, "torque, N·m", &store::RollingRecord::torque_mean_Nm},
      {&b.power_W, b.power_computed ? "power (torque × angular speed), W" : "power, W", &store::RollingRecord::power_mean_W},
  };
  plot::Figure f;
  f.title = title_of(b) + ": the drive's channels";
  f.panel_height_px = 250;
  for (std::size_t c = 0; c < 3; ++c) {
    const bool first = c == 0;
    plot::Panel p;
    p.x.label = "time, s";
    p.y.label = channels[c].label;
    plot::Series raw{first ? format("samples (%.3g ms)", 1e3 * a.indicators.sample_period_s) : "", plot::Style::line,
                     b.t_s, *channels[c].samples, {}, "#56b4e9", 0.8, false, 0.9};
    plot::Series mean{first ? "rolling mean (" + format("%.3g", window_s) + " s)" : "", plot::Style::line, {}, {}, {},
                      "#d55e00", 2.0, false, 1.0};
    for (const auto& r : a.rolling) {
      mean.x.push_back(r.t_s);
      mean.y.push_back(r.*channels[c].mean);
    }
    // the lines break across each gap: no samples there
    break_at_gaps(raw, b.gaps);
    break_at_gaps(mean, b.gaps);
    p.series = {raw, mean};
    for (const auto& g : b.gaps) p.spans.push_back({g.t_start_s, g.t_end_s, first ? "gaps (no samples)" : "", "#d62728"});
    if (first) {
      char note[200];
      std::snprintf(note, sizeof note, "%zu samples over %.4g s; %zu gap(s), %lld samples missing", b.samples(),
                    b.duration_s(), b.gaps.size(), static_cast<long long>(b.missing_samples()));
      p.notes.push_back(note);
    }
    f.panels.push_back(std::move(p));
  }
  return f;
}

plot::Figure spectrum_figure(const replay::Burst& b, const AnalysedBurst& a, signal::PeriodFinder& finder) {
  const auto& ind = a.indicators;
  plot::Figure f;
  f.title = title_of(b) + ": amplitude spectra";
  f.panel_height_px = 300;
  struct Channel {
    const std::vector<double>* samples;
    std::string name, unit;
    const signal::ChannelStats* stats;
  };
  const Channel channels[] = {{&b.torque_Nm, "torque", "N·m", &ind.torque_Nm}, {&b.rpm, "speed", "rpm", &ind.rpm}};
  for (const auto& c : channels) {
    const auto s = finder.amplitude_spectrum(b.t_s, *c.samples, ind.sample_period_s);
    plot::Panel p;
    p.title = c.name;
    p.x = {"frequency, Hz", plot::Scale::log, std::nullopt, std::nullopt, false};
    p.y = {c.name + " amplitude, " + c.unit, plot::Scale::log, std::nullopt, std::nullopt, false};
    plot::Series line{"", plot::Style::line, s.frequency_Hz, s.amplitude, {}, "#0072b2", 1.0, false, 1.0};
    // the log axis starts a decade below the strongest peak's floor: deep notches of the
    // window's sidelobes would otherwise stretch it over many empty decades
    double peak = 0;
    for (double v : s.amplitude) peak = std::max(peak, v);
    if (peak > 0) p.y.min = std::pow(10.0, std::floor(std::log10(peak)) - 4);
    p.series = {line};
    if (c.stats->period_s)
      p.markers.push_back({true, 1.0 / *c.stats->period_s,
                           "detected period " + format("%.4g", *c.stats->period_s) + " s (" +
                               format("%.4g", 1.0 / *c.stats->period_s) + " Hz)",
                           "#d55e00"});
    if (std::isfinite(ind.revolution_period_s) && ind.revolution_period_s > 0)
      p.markers.push_back({true, 1.0 / ind.revolution_period_s,
                           "one revolution, 60 / mean rpm: " + format("%.4g", ind.revolution_period_s) + " s",
                           "#009e73"});
    f.panels.push_back(std::move(p));
  }
  return f;
}

plot::Figure torque_speed_figure(const replay::Burst& b, const AnalysedBurst& a) {
  const auto& law = a.indicators.law;
  plot::Panel p;
  p.x.label = "speed, rpm";
  p.y.label = "torque, N·m";
  plot::Series pts{"samples", plot::Style::points, b.rpm, b.torque_Nm, {}, "#0072b2", 1.3, false, 0.35};
  double lo = a.indicators.rpm.min, hi = a.indicators.rpm.max;
  char fit[200];
  std::snprintf(fit, sizeof fit, "least squares: torque = %.4g N·m/rpm × rpm %+.4g N·m (R² %.3f)", law.slope_Nm_per_rpm,
                law.intercept_Nm, law.r2);
  plot::Series line{fit, plot::Style::line, {lo, hi}, {law.slope_Nm_per_rpm * lo + law.intercept_Nm,
                                                       law.slope_Nm_per_rpm * hi + law.intercept_Nm},
                    {}, "#d55e00", 2.5, false, 1.0};
  p.series = {pts, line};
  p.notes.push_back(format("torque–speed correlation %.3f", law.torque_rpm_corr) +
                    (law.torque_rpm_corr < 0 ? ": opposite phase" : ""));
  plot::Figure f;
  f.title = title_of(b) + ": torque against speed";
  f.panels.push_back(std::move(p));
  return f;
}

std::vector<std::string> write_burst_figures(const replay::Burst& b, const AnalysedBurst& a, signal::PeriodFinder& finder,
                                             const std::string& dir) {
  const std::string stem = (std::filesystem::path(dir) / stem_of(b.file)).string();
  std::vector<std::string> files;
  const std::pair<std::string, plot::Figure> figs[] = {{stem + "_channels.svg", channels_figure(b, a)},
                                                       {stem + "_spectrum.svg", spectrum_figure(b, a, finder)},
                                                       {stem + "_torque_speed.svg", torque_speed_figure(b, a)}};
  for (const auto& [path, fig] : figs) {
    if (auto e = plot::write_svg(fig, path); !e.empty()) throw std::runtime_error(e);
    files.push_back(path);
  }
  return files;
}

double student_t_quantile(double alpha, double dof) {
  // P(|T| >= t) falls from 1 at t = 0: bisection on it
  double lo = 0, hi = 1;
  while (signal::student_t_two_sided_p(hi, dof) > alpha && hi < 1e12) hi *= 2;
  for (int i = 0; i < 200 && hi - lo > 1e-12 * hi; ++i) {
    const double mid = 0.5 * (lo + hi);
    (signal::student_t_two_sided_p(mid, dof) > alpha ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

plot::Figure trend_figure(const std::string& batch, const std::vector<TrendSeries>& indicators, double alpha) {
  plot::Figure f;
  f.title = "batch '" + batch + "': indicators against milling time";
  f.panel_height_px = 260;
  const std::string band_label = format("%.3g %% confidence band of the line", 100 * (1 - alpha));
  for (std::size_t k = 0; k < indicators.size(); ++k) {
    const TrendSeries& s = indicators[k];
    plot::Panel p;
    p.title = s.name;
    p.x.label = "milling time, h";
    p.y.label = s.label;
    plot::Series pts{k == 0 ? "bursts" : "", plot::Style::points, s.milling_time_h, s.value, {}, "#0072b2", 4, false,
                     1.0};
    const auto& t = s.trend;
    const std::size_t n = s.milling_time_h.size();
    if (n >= 2 && std::isfinite(t.slope_per_h)) {
      const auto [mn, mx] = std::minmax_element(s.milling_time_h.begin(), s.milling_time_h.end());
      const double x0 = *mn, x1 = *mx;
      double xm = 0, sxx = 0;
      for (double x : s.milling_time_h) xm += x / static_cast<double>(n);
      for (double x : s.milling_time_h) sxx += (x - xm) * (x - xm);
      plot::Series line{k == 0 ? "least-squares trend" : "", plot::Style::line, {}, {}, {}, "#d55e00", 2.0, false, 1.0};
      plot::Series band{k == 0 ? band_label : "", plot::Style::band, {}, {}, {}, "#d55e00", 1, false, 1.0};
      const bool with_band = n >= 3 && std::isfinite(t.slope_stderr);
      const double q = with_band ? student_t_quantile(alpha, static_cast<double>(n) - 2) : 0;
      for (int i = 0; i <= 60; ++i) {
        const double x = x0 + (x1 - x0) * i / 60.0, y = t.intercept + t.slope_per_h * x;
        line.x.push_back(x);
        line.y.push_back(y);
        if (with_band) {
          // s.e. of the line's mean at x: s sqrt(1/n + (x - xm)^2 / sxx), s = stderr(slope) sqrt(sxx)
          const double half = q * t.slope_stderr * std::sqrt(sxx / static_cast<double>(n) + (x - xm) * (x - xm));
          band.x.push_back(x);
          band.y.push_back(y - half);
          band.y_high.push_back(y + half);
        }
      }
      if (with_band) p.series.push_back(band);
      p.series.push_back(line);
      char note[240];
      std::snprintf(note, sizeof note, "slope %+.4g ± %.2g per h (standard error), p = %.3g", t.slope_per_h,
                    t.slope_stderr, t.p_value);
      p.notes.push_back(note);
      p.notes.push_back(s.verdict);
    } else {
      p.notes.push_back("fewer than 3 bursts with a milling time: no trend");
    }
    p.series.push_back(pts);
    f.panels.push_back(std::move(p));
  }
  return f;
}

}  // namespace milltwin::pipeline
