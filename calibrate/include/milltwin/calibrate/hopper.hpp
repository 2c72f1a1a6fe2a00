// milltwin::calibrate — the vibrating hopper: measured discharge rates at several
// frequencies -> the six interaction coefficients (restitution, static and rolling
// friction, particle–particle and particle–wall) of milltwin::hopper. docs/calibration.md
// and docs/hopper.md: the experiment file, the method, what it can identify.
//
// Method: the fill is settled once (the start's coefficients) and every evaluation runs
// the discharge of that fill at each measurement's vibration. At the start, the rates'
// sensitivities to each coefficient over its range (forward differences) pick the
// identifiable coefficients: a QR with column pivoting of the Jacobian scaled by the
// ranges and the rates' uncertainties keeps those whose independent part moves the
// rates by more than `identify_sigma` standard uncertainties over the range (at most one
// per measurement). NLopt's BOBYQA fits those by least squares within the bounds, the
// rest stay at the start; at the optimum the full Jacobian gives the table of
// d rate / d coefficient and the fitted ones' standard uncertainties, (J^T W J)^-1.
//
// The model's own noise: one discharge's rate is one draw of a chaotic flow (any change of
// a coefficient, however small, sends the beads on other paths), so a forward difference
// of one fill's rates measures that scatter as much as the coefficient. With `seeds` >= 2
// every rate is the mean over that many fills (run.seed, run.seed + 1, ...), the start's
// spread over them gives the model's standard error per measurement, a coefficient is
// identifiable only if its step moves some rate by `identify_sigma` of that difference's
// noise, and the model's error joins each rate's uncertainty in chi2 and (J^T W J)^-1.
#pragma once

#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "milltwin/dem/material.hpp"
#include "milltwin/dem/result.hpp"

namespace milltwin::calibrate {

struct HopperMeasurement {
  double frequency_Hz = 0, amplitude_m = 0;
  double frequency2_Hz = 0, amplitude2_m = 0;  // the modulating sine (0: none)
  double rate_per_s = 0, rate_std_per_s = 0;   // measured, and its standard uncertainty
};

// The six coefficients by name: particle_particle.{restitution, static_friction,
// rolling_friction}, particle_wall.{...}.
struct HopperCoefficient {
  std::string key;
  double min = 0, max = 1, start = 0.5;
  bool vary = true;  // false: held at start (no sensitivity run, not fitted)
};

struct HopperExperiment {
  std::string source, name;
  std::string hopper_path;                 // resolved against the experiment file's folder
  std::vector<std::string> hopper_sets;    // hopper-file overrides (KEY=VALUE)
  std::string note;                        // e.g. "synthetic: rates made by the twin at ..."
  std::vector<HopperMeasurement> measurements;
  std::vector<HopperCoefficient> coefficients;  // all six, in the order above
  double sensitivity_step = 0.1;           // forward step, of each coefficient's range
  double identify_sigma = 2.0;
  int max_evaluations = 40;                // of the model (one evaluation: every measurement)
  double max_wall_s = 3600;
  int threads = 0;
  int seeds = 1;                           // fills per rate (run.seed, run.seed + 1, ...): the mean
  // fit.identify_only (--identify-only): the start and its steps only (the sensitivities
  // and the identification, no fit): what an experiment can identify, at 1 + (varied)
  // evaluations; ended_by "identify_only"
  bool identify_only = false;
};

dem::Result<HopperExperiment> load_hopper_experiment(const std::string& path);

struct HopperCoefficientFit {
  std::string key;
  double start = 0, value = 0, min = 0, max = 0;
  bool identifiable = false;
  double std = 0;                          // standard uncertainty (fitted ones; NaN otherwise)
  std::vector<double> d_rate_d_coefficient;  // per measurement, at the optimum (beads/s per unit)
  double independent_sigma = 0;            // the identification's figure (see above)
  // at the start, max over the measurements of |rate change over the step| / its noise
  // (sqrt 2 x the model's standard error); NaN with one seed (no noise estimate)
  double step_change_sigma = std::numeric_limits<double>::quiet_NaN();
  // at the start: the step taken (of the coefficient's range, signed: backward at the upper
  // bound), and per measurement the rate's change over it (beads/s) and that change over
  // its noise (signed; NaN with one seed). Empty for a held coefficient.
  double step = std::numeric_limits<double>::quiet_NaN();
  std::vector<double> step_rate_change_per_s, step_rate_change_sigma;
};

struct HopperFitResult {
  std::vector<HopperCoefficientFit> coefficients;
  std::vector<double> rate_at_start_per_s, rate_fitted_per_s;
  // per measurement, the standard error of the model's mean rate over the seeds at the
  // start (std over the fills / sqrt(seeds)); NaN with one seed
  std::vector<double> model_std_per_s;
  int seeds = 1;
  double chi2_start = 0, chi2 = 0;
  int evaluations = 0, runs = 0;
  double wall_s = 0;
  std::string ended_by;  // "converged", "max_evaluations", "max_wall_s", "identify_only"
  int particles = 0;
  // the hopper's two pairs at the fitted values (its file and the experiment's overrides
  // otherwise): what `calibrate hopper --json` records as `contact`
  dem::InteractionSettings particle_particle, particle_wall;
};

// progress(done, total_estimate, detail)
dem::Result<HopperFitResult> fit_hopper(const HopperExperiment& e,
                                        const std::function<void(int, int, const std::string&)>& progress = {});

}  // namespace milltwin::calibrate
