// The pictures of a burst and of a batch's trends, as milltwin::plot figures.
#pragma once

#include <string>
#include <vector>

#include "milltwin/pipeline/analyse.hpp"
#include "milltwin/plot/plot.hpp"
#include "milltwin/replay/csv_burst.hpp"
#include "milltwin/signal/signal.hpp"

namespace milltwin::pipeline {

// The three channels against time (1 ms samples and the rolling mean), the gaps shaded.
plot::Figure channels_figure(const replay::Burst& burst, const AnalysedBurst& analysed);
// The amplitude spectra of torque and speed (log axes) with each one's detected period and
// the period of one revolution (60 / mean rpm) marked.
plot::Figure spectrum_figure(const replay::Burst& burst, const AnalysedBurst& analysed, signal::PeriodFinder& finder);
// Torque against speed, every sample, with the fitted law torque = slope × rpm + intercept.
plot::Figure torque_speed_figure(const replay::Burst& burst, const AnalysedBurst& analysed);

// Writes the three into dir as <stem>_channels.svg, <stem>_spectrum.svg and
// <stem>_torque_speed.svg (stem: the burst file's name without its extension). Returns the
// files written; throws std::runtime_error("PATH: cannot write") on a write error.
std::vector<std::string> write_burst_figures(const replay::Burst& burst, const AnalysedBurst& analysed,
                                             signal::PeriodFinder& finder, const std::string& dir);

// One indicator of a batch against milling time, with its fitted trend.
struct TrendSeries {
  std::string name;   // "power_W.mean"
  std::string label;  // axis label with the unit: "mean power, W"
  std::vector<double> milling_time_h, value;
  signal::Trend trend;
  std::string verdict;
};
// A panel per indicator: the bursts, the least-squares line and its confidence band
// (1 − alpha, two-sided: the line's mean at each time, Student t with n − 2 degrees of freedom).
plot::Figure trend_figure(const std::string& batch, const std::vector<TrendSeries>& indicators, double alpha);

// Half-width factor of the band: the t quantile with P(|T| > q) = alpha for dof degrees of freedom.
double student_t_quantile(double alpha, double dof);

}  // namespace milltwin::pipeline
