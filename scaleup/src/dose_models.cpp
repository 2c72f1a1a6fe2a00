// Dose models and their leave-one-out check (dose_models.hpp).
#include "milltwin/scaleup/dose_models.hpp"

#include "milltwin/base/sample_stats.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>

namespace milltwin::scaleup {

namespace {

constexpr std::pair<DoseModel, const char*> kModels[] = {{DoseModel::dissipated, "dissipated"},
                                                         {DoseModel::screened, "screened"},
                                                         {DoseModel::coating, "coating"},
                                                         {DoseModel::plastic, "plastic"},
                                                         {DoseModel::spectrum, "spectrum"}};


// The point figures of one leave-one-out pass over `in`: per case the predicted time and
// the threshold fitted without it, then the worst error and the RMS log error.
struct Pass {
  std::vector<double> predicted_h, ratio, threshold_J;
  double worst = 0, rms_log = 0;
};
Pass one_pass(const DoseModelInput& in) {
  Pass p;
  const std::size_t n = in.cases.size();
  double ss = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const auto fit = fit_dose(in, static_cast<int>(k));
    if (!fit)
      throw std::invalid_argument(std::string(dose_model_name(in.model)) + ": no admissible fit without " +
                                  in.cases[k].name);
    const DoseCase& c = in.cases[k];
    const double t = fit->dose_Wh_per_g * c.mass_g.value / c.power_W[fit->threshold].value;
    const double r = t / c.measured_time_h.value;
    p.predicted_h.push_back(t);
    p.ratio.push_back(r);
    p.threshold_J.push_back(in.thresholds_J[fit->threshold]);
    p.worst = std::max(p.worst, std::abs(r - 1));
    ss += std::log(r) * std::log(r);
  }
  p.rms_log = std::sqrt(ss / static_cast<double>(n));
  return p;
}

// Case i is left out with case k: it is k, or shares k's measurement.
bool same_measurement(const DoseModelInput& in, std::size_t i, int k) {
  if (k < 0) return false;
  const auto ku = static_cast<std::size_t>(k);
  if (i == ku) return true;
  const std::string& a = in.cases[i].measurement;
  return !a.empty() && a == in.cases[ku].measurement;
}

}  // namespace

const char* dose_model_name(DoseModel m) {
  for (const auto& [k, v] : kModels)
    if (k == m) return v;
  return "?";
}
std::optional<DoseModel> parse_dose_model(const std::string& name) {
  for (const auto& [k, v] : kModels)
    if (name == v) return k;
  return std::nullopt;
}
const std::vector<DoseModel>& all_dose_models() {
  static const std::vector<DoseModel> all = {DoseModel::dissipated, DoseModel::screened, DoseModel::coating,
                                             DoseModel::plastic, DoseModel::spectrum};
  return all;
}

const char* normalisation_name(Normalisation n) { return n == Normalisation::per_jar ? "per-jar" : "mill-over-jar"; }
std::optional<Normalisation> parse_normalisation(const std::string& name) {
  if (name == "per-jar") return Normalisation::per_jar;
  if (name == "mill-over-jar") return Normalisation::mill_over_jar;
  return std::nullopt;
}

std::optional<DoseFit> fit_dose(const DoseModelInput& in, int left_out) {
  std::optional<DoseFit> best;
  const std::size_t n = in.cases.size();
  for (std::size_t j = 0; j < in.thresholds_J.size(); ++j) {
    bool admissible = true;
    std::vector<double> logs;
    for (std::size_t i = 0; i < n && admissible; ++i) {
      const DoseCase& c = in.cases[i];
      if (j >= c.power_W.size() || !(c.power_W[j].value > 0)) admissible = false;
      else if (!same_measurement(in, i, left_out))
        logs.push_back(std::log(c.power_W[j].value * c.measured_time_h.value / c.mass_g.value));
    }
    if (!admissible || logs.empty()) continue;
    const double spread = sample_std(logs);
    // the least spread; ties (a model without a threshold has one candidate) to the lower threshold
    if (!best || spread < best->log_spread * (1 - 1e-12)) best = DoseFit{j, std::exp(sample_mean(logs)), spread};
  }
  return best;
}

LooResult leave_one_out(const DoseModelInput& in, int mc_draws, std::uint64_t seed) {
  const std::size_t n = in.cases.size();
  if (n < 2) throw std::invalid_argument("leave-one-out needs at least two experiments with measured times");
  for (const DoseCase& c : in.cases) {
    if (c.power_W.size() != in.thresholds_J.size())
      throw std::invalid_argument(c.name + ": one power per threshold of the dose model");
    if (!(c.mass_g.value > 0) || !(c.measured_time_h.value > 0))
      throw std::invalid_argument(c.name + ": the mass and the measured time must be > 0");
  }
  const Pass central = one_pass(in);
  LooResult out;
  out.model = in.model;
  const auto all = fit_dose(in, -1);
  if (!all) throw std::invalid_argument(std::string(dose_model_name(in.model)) + ": no admissible fit");
  out.threshold_J = in.thresholds_J[all->threshold];
  out.dose_Wh_per_g = {all->dose_Wh_per_g, 0};

  // Monte Carlo over the inputs: each case's power (one factor for all its thresholds: the
  // same runs), mass and measured time, log-normal about the central value.
  std::vector<std::vector<double>> pred(n), ratio(n);
  std::vector<double> worst, rms, dose;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> z(0.0, 1.0);
  const auto rel = [](const Uncertain& u) { return u.value != 0 ? std::abs(u.sigma / u.value) : 0.0; };
  for (int d = 0; d < mc_draws; ++d) {
    DoseModelInput drawn = in;
    for (DoseCase& c : drawn.cases) {
      const double fp = std::exp(z(rng) * rel(c.power_W[all->threshold]));
      for (Uncertain& p : c.power_W) p.value *= fp;
      c.mass_g.value *= std::exp(z(rng) * rel(c.mass_g));
      c.measured_time_h.value *= std::exp(z(rng) * rel(c.measured_time_h));
    }
    Pass p;
    try {
      p = one_pass(drawn);
    } catch (const std::invalid_argument&) {
      continue;  // a draw that leaves no admissible fit adds nothing
    }
    for (std::size_t k = 0; k < n; ++k) {
      pred[k].push_back(p.predicted_h[k]);
      ratio[k].push_back(p.ratio[k]);  // against the drawn measured time: its own error counts
    }
    worst.push_back(p.worst);
    rms.push_back(p.rms_log);
    if (const auto f = fit_dose(drawn, -1)) dose.push_back(f->dose_Wh_per_g);
  }
  out.worst_error = {central.worst, sample_std(worst)};
  out.rms_log_error = {central.rms_log, sample_std(rms)};
  out.dose_Wh_per_g.sigma = sample_std(dose);
  for (std::size_t k = 0; k < n; ++k) {
    const DoseCase& c = in.cases[k];
    LooCase lc;
    lc.name = c.name;
    lc.predicted_h = {central.predicted_h[k], sample_std(pred[k])};
    lc.measured_h = c.measured_time_h;
    lc.ratio = {central.ratio[k], sample_std(ratio[k])};
    lc.threshold_J = central.threshold_J[k];
    out.per_experiment.push_back(lc);
  }
  return out;
}

}  // namespace milltwin::scaleup
