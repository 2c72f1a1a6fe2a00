#include "milltwin/dem/accounting.hpp"

#include <algorithm>
#include <cmath>

namespace milltwin::dem {

namespace {
int decades_bins(double lo, double hi, int per_decade) {
  return std::max(1, static_cast<int>(std::ceil(std::log10(hi / lo) * per_decade - 1e-9)));
}
int log_bin(double v, double lo, int per_decade, int bins) {
  if (!(v > lo)) return 0;
  const int b = static_cast<int>(std::floor(std::log10(v / lo) * per_decade));
  return std::clamp(b, 0, bins - 1);
}
std::vector<double> cumulative(const std::vector<double>& e) {
  std::vector<double> out(e.size(), 0.0);
  double total = 0;
  for (double x : e) total += x;
  double run = 0;
  for (std::size_t i = 0; i < e.size(); ++i) {
    run += e[i];
    out[i] = total != 0.0 ? run / total : 0.0;
  }
  return out;
}
}  // namespace

EventStatistics::EventStatistics(const EventStatisticsSettings& s) : s_(s) {
  const int fb = decades_bins(s.force_min_N, s.force_max_N, s.bins_per_decade);
  const int db = decades_bins(s.duration_min_s, s.duration_max_s, s.bins_per_decade);
  force_count_.assign(static_cast<std::size_t>(fb), 0);
  force_energy_.assign(static_cast<std::size_t>(fb), 0.0);
  force_plastic_.assign(static_cast<std::size_t>(fb), 0.0);
  duration_count_.assign(static_cast<std::size_t>(db), 0);
  duration_energy_.assign(static_cast<std::size_t>(db), 0.0);
  const int eb = decades_bins(s.energy_min_J, s.energy_max_J, s.bins_per_decade);
  energy_count_.assign(static_cast<std::size_t>(eb), 0);
  energy_all_.assign(static_cast<std::size_t>(eb), 0.0);
  energy_kept_.assign(static_cast<std::size_t>(eb), 0.0);
}

void EventStatistics::add(const ContactEvent& e) {
  ++count_;
  dissipated_J_ += e.dissipated_J;
  plastic_J_ += e.plastic_J;
  const bool screened_out = e.mean_normal_force_N > s_.screening_force_N;
  if (screened_out) {
    screened_out_J_ += e.dissipated_J;
    screened_out_plastic_J_ += e.plastic_J;
  }
  const auto eb = static_cast<std::size_t>(log_bin(e.dissipated_J, s_.energy_min_J, s_.bins_per_decade, energy_bins()));
  ++energy_count_[eb];
  energy_all_[eb] += e.dissipated_J;
  if (!screened_out) energy_kept_[eb] += e.dissipated_J;
  const auto fb = static_cast<std::size_t>(log_bin(e.mean_normal_force_N, s_.force_min_N, s_.bins_per_decade, force_bins()));
  const auto db = static_cast<std::size_t>(log_bin(e.duration_s, s_.duration_min_s, s_.bins_per_decade, duration_bins()));
  ++force_count_[fb];
  force_energy_[fb] += e.dissipated_J;
  force_plastic_[fb] += e.plastic_J;
  ++duration_count_[db];
  duration_energy_[db] += e.dissipated_J;
}

double EventStatistics::force_edge_N(int b) const {
  return s_.force_min_N * std::pow(10.0, static_cast<double>(b) / s_.bins_per_decade);
}
double EventStatistics::energy_edge_J(int b) const {
  return s_.energy_min_J * std::pow(10.0, static_cast<double>(b) / s_.bins_per_decade);
}
double EventStatistics::duration_edge_s(int b) const {
  return s_.duration_min_s * std::pow(10.0, static_cast<double>(b) / s_.bins_per_decade);
}
std::vector<double> EventStatistics::cumulative_energy_fraction_by_force() const { return cumulative(force_energy_); }
std::vector<double> EventStatistics::cumulative_energy_fraction_by_duration() const {
  return cumulative(duration_energy_);
}

}  // namespace milltwin::dem
