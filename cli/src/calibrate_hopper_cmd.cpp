// `milltwin calibrate hopper EXPERIMENT.toml [--json] [--max-wall S] [--threads N] [--seeds N] [--identify-only] [-q]`:
// the six interaction coefficients from measured discharge rates (milltwin::calibrate,
// hopper.hpp). Thin: read, fit, report.
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>

#include "hopper_cmd.hpp"

#include "command.hpp"
#include "milltwin/calibrate/hopper.hpp"
#include "term.hpp"

namespace milltwin::cli {

namespace {

using json = nlohmann::ordered_json;

struct HopperFitArgs {
  std::string experiment;
  double max_wall_s = 0;
  int threads = -1, max_evaluations = 0, seeds = 0;
  bool json_out = false, quiet = false, identify_only = false;
};
json number(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }
json numbers(const std::vector<double>& v) {
  json a = json::array();
  for (double x : v) a.push_back(number(x));
  return a;
}

int run_calibrate_hopper(const HopperFitArgs& a) {
  auto e = calibrate::load_hopper_experiment(a.experiment);
  if (!e) {
    std::fprintf(stderr, "%s\n", e.error().c_str());
    return 1;
  }
  calibrate::HopperExperiment ex = e.value();
  if (a.max_wall_s > 0) ex.max_wall_s = a.max_wall_s;
  if (a.threads >= 0) ex.threads = a.threads;
  if (a.max_evaluations > 0) ex.max_evaluations = a.max_evaluations;
  if (a.seeds > 0) ex.seeds = a.seeds;
  if (a.identify_only) ex.identify_only = true;
  Progress bar("calibrate hopper", 100, !a.quiet && isatty(2) != 0);
  auto r = calibrate::fit_hopper(ex, [&](int done, int total, const std::string& detail) {
    bar.update(static_cast<std::size_t>(std::min(100, 100 * done / std::max(1, total))),
               detail.empty() ? std::to_string(done) + " evaluations" : detail);
  });
  bar.finish();
  if (!r) {
    std::fprintf(stderr, "%s\n", r.error().c_str());
    return 1;
  }
  const auto& f = r.value();
  if (a.json_out) {
    json cs = json::array();
    for (const auto& c : f.coefficients) {
      const json d = numbers(c.d_rate_d_coefficient);
      cs.push_back({{"key", c.key}, {"start", c.start}, {"value", c.value}, {"min", c.min}, {"max", c.max},
                    {"identifiable", c.identifiable}, {"std", number(c.std)}, {"independent_sigma", number(c.independent_sigma)},
                    {"step_change_sigma", number(c.step_change_sigma)},
                    {"above_noise", std::isfinite(c.step_change_sigma) ? json(c.step_change_sigma >= ex.identify_sigma) : json(nullptr)},
                    {"d_rate_d_coefficient", d}, {"step", number(c.step)},
                    {"step_rate_change_per_s", numbers(c.step_rate_change_per_s)},
                    {"step_rate_change_sigma", numbers(c.step_rate_change_sigma)}});
    }
    json ms = json::array();
    for (std::size_t m = 0; m < ex.measurements.size(); ++m)
      ms.push_back({{"frequency_Hz", ex.measurements[m].frequency_Hz}, {"rate_per_s", ex.measurements[m].rate_per_s},
                    {"rate_std_per_s", ex.measurements[m].rate_std_per_s}, {"start_rate_per_s", number(f.rate_at_start_per_s[m])},
                    {"fitted_rate_per_s", number(f.rate_fitted_per_s[m])}, {"model_std_per_s", number(f.model_std_per_s[m])}});
    const json out = {{"experiment", ex.source}, {"hopper", ex.hopper_path}, {"note", ex.note}, {"particles", f.particles},
                      {"contact", hopper_contact_json(f.particle_particle, f.particle_wall)},
                      {"seeds", f.seeds}, {"coefficients", cs}, {"measurements", ms}, {"chi2_start", f.chi2_start}, {"chi2", f.chi2},
                      {"evaluations", f.evaluations}, {"runs", f.runs}, {"ended_by", f.ended_by}, {"wall_s", f.wall_s}};
    std::printf("%s\n", out.dump(2).c_str());
    return 0;
  }
  std::printf("%s: %d beads, %zu measurements%s%s\n", ex.name.c_str(), f.particles, ex.measurements.size(),
              ex.note.empty() ? "" : "; ", ex.note.c_str());
  std::printf("%-36s %9s %9s %9s %6s %7s  %s\n", "coefficient", "start", "fitted", "std", "ident", "step/sd",
              "d rate / d coefficient per measurement (beads/s per unit)");
  for (const auto& c : f.coefficients) {
    std::printf("%-36s %9.4g %9.4g %9.3g %6s %7.3g ", c.key.c_str(), c.start, c.value, c.std, c.identifiable ? "yes" : "no",
                c.step_change_sigma);
    for (double v : c.d_rate_d_coefficient) std::printf(" %10.4g", v);
    std::printf("\n");
  }
  for (std::size_t m = 0; m < ex.measurements.size(); ++m) {
    char model_error[64] = "";
    if (std::isfinite(f.model_std_per_s[m]))
      std::snprintf(model_error, sizeof model_error, " (model's standard error %.0f)", f.model_std_per_s[m]);
    std::printf("  %6.0f Hz: measured %.0f +- %.0f, start %.0f%s, fitted %.0f beads/s\n", ex.measurements[m].frequency_Hz,
                ex.measurements[m].rate_per_s, ex.measurements[m].rate_std_per_s, f.rate_at_start_per_s[m], model_error,
                f.rate_fitted_per_s[m]);
  }
  if (f.seeds >= 2) {
    std::printf("each step's rate change at the start, beads/s (in units of its noise, sqrt 2 standard errors):\n");
    for (const auto& c : f.coefficients) {
      if (c.step_rate_change_per_s.empty()) continue;
      std::printf("  %-36s step %+8.4g:", c.key.c_str(), c.step);
      for (std::size_t m = 0; m < c.step_rate_change_per_s.size(); ++m)
        std::printf("  %+8.0f (%+.1f)", c.step_rate_change_per_s[m], c.step_rate_change_sigma[m]);
      std::printf("\n");
    }
  }
  if (std::none_of(f.coefficients.begin(), f.coefficients.end(), [](const auto& c) { return c.identifiable; }))
    std::printf("no coefficient identifiable: all held at their start (nothing was fitted)\n");
  if (f.seeds < 2)
    std::printf("one fill per rate (fit.seeds = 1): the model's own scatter is not measured, and a sensitivity may be "
                "that scatter (--seeds 2 or more; calibration.md)\n");
  else
    std::printf("%d fills per rate; step/sd: a step's largest rate change over its noise (identifiable needs >= %g)\n",
                f.seeds, ex.identify_sigma);
  std::printf("chi2 %.3g -> %.3g; %d evaluations (%d runs), %s, wall %.1f s\n", f.chi2_start, f.chi2, f.evaluations, f.runs,
              f.ended_by.c_str(), f.wall_s);
  return 0;
}

}  // namespace

namespace {

struct CalibrateHopperCommand final : Command {
  HopperFitArgs a;
  void declare(CLI::App& cmd) override {
    cmd.add_option("EXPERIMENT", a.experiment, "experiment TOML (keys: calibration.md)")->required()->check(CLI::ExistingFile);
    cmd.add_flag("--json", a.json_out, "the fit as JSON on stdout");
    cmd.add_option("--max-wall", a.max_wall_s, "wall budget, s (default fit.max_wall_s)")->check(CLI::PositiveNumber);
    cmd.add_option("--max-evaluations", a.max_evaluations, "model evaluations at most (default fit.max_evaluations)")
        ->check(CLI::PositiveNumber);
    cmd.add_option("--threads", a.threads, "DEM threads (default fit.threads, 0: OpenMP's)")->check(CLI::NonNegativeNumber);
    cmd.add_option("--seeds", a.seeds, "fills per rate, the model's scatter measured over them (default fit.seeds)")
        ->check(CLI::Range(1, 1000));
    cmd.add_flag("--identify-only", a.identify_only,
                 "the start and its sensitivity steps only: what the rates identify, no fit (fit.identify_only)");
    cmd.add_flag("--quiet,-q", a.quiet, "no progress bar");
  }
  int run() override { return run_calibrate_hopper(a); }
};

}  // namespace

void add_calibrate_hopper(Commands& commands, CLI::App& calibrate) {
  commands.add<CalibrateHopperCommand>(calibrate, "hopper",
                                       "The six interaction coefficients from a vibrating hopper's discharge rates.");
}

}  // namespace milltwin::cli
