// milltwin::scaleup_experiment — the experiment files of `milltwin scaleup`
// (docs/scaleup.md): a mill's powder, measured milling time and coating, and where its
// dissipated power E_d comes from: a value, a `milltwin dem run --json` result, or a twin
// run of a mill file. Running the twin is the caller's (a TwinRunner): the reader only
// says what to run.
#pragma once

#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "milltwin/base/result.hpp"
#include "milltwin/scaleup/dose_models.hpp"
#include "milltwin/scaleup/scaleup.hpp"
#include "milltwin/twin/twin.hpp"

namespace milltwin::scaleup {

// The events' dissipated power by the event's own energy (the `spectrum` dose model): bin
// b covers [edges_J[b], edges_J[b+1]); per seed, each bin's energy over the measuring time,
// of the events the screening keeps.
struct EnergySpectrum {
  std::vector<double> edges_J;
  std::vector<std::vector<double>> per_seed_W;
};

// The runs' kept events' power by event energy, one row per run (each bin's energy over the
// run's measuring time); empty when a run has no spectrum.
EnergySpectrum spectrum_of_runs(const std::vector<twin::RunResult>& runs);

// What the dose models read of one experiment's twin (docs/scaleup.md "Dose models"): E_d,
// the screened power, the plastic work per second of the elastic–plastic twin, and the
// spectrum. Each power is one jar's for a planetary mill (jars: how many the mill carries).
struct DosePowers {
  Uncertain dissipated_W, screened_W;
  std::optional<Uncertain> plastic_W;   // from the twin run with twin.plastic_set (thornton contacts)
  std::optional<Uncertain> plastic_twin_dissipated_W, plastic_twin_screened_W;  // that twin's E_d and screened power
  int plastic_seeds = 0;
  bool plastic_converged = false;
  std::optional<EnergySpectrum> spectrum;  // from the twin's events (twin runs only)
  int jars = 1;
  bool from_twin = false;  // false: the file's own E_d (dissipated_W): screened = dissipated, no plastic or spectrum
  // the contact models and coefficients the twin ran with (twin::contact_json; a result
  // file's own `contact`), and the elastic–plastic twin's; null when not known
  nlohmann::ordered_json contact, plastic_contact;
};

struct Experiment {
  std::string path;
  Mill mill;
  DosePowers powers;  // one-mill experiments
  // The source's own E_d for this mill, where it gives one (experiment.source_dissipated_W;
  // for a planetary mill the source's figure is the whole mill's), to set beside the twin's.
  std::optional<double> source_dissipated_W;
  // experiment.measurement: the measured run behind the time, shared by two twins of it
  // (leave-one-out leaves them out together); empty: the file's own.
  std::string measurement;
  std::optional<Uncertain> measured_time_h;
  std::string e_d_from;  // where E_d came from: "file", "twin result FILE" or "twin run CONFIG"
  // what E_d's ± is: "sem" (standard error of the mean: twin runs, ensemble results),
  // "std" (a run's window std: a one-seed result file), "given" (the file's value)
  std::string sigma_is = "given";
  int seeds = 0;           // twin seeds behind E_d (0: not known)
  bool converged = false;  // the ensemble met its target_sem
  // A recipe in steps ([[step]]; mill.steps): where each step's E_d came from. Its
  // measured_time_h is the steps' total when every step has a time.
  std::vector<std::string> step_e_d_from;
};

// What scaleup needs of a twin ensemble: E_d and screened E_d (mean, sem over all windows
// of all seeds), the seeds and whether the target was met, the ball count.
struct TwinFigures {
  twin::EnsembleStat dissipated_W, screened_W;
  twin::EnsembleStat plastic_W;  // of dissipated_W, the plastic work's (thornton contacts)
  EnergySpectrum spectrum;       // the kept events' power by event energy, per seed
  int jars = 1;                  // planetary.jars (1 for the other kinds)
  int seeds = 0, balls = 0;
  bool converged = false;
  double target_sem = 0, wall_s = 0;
  std::string ended_by;
};

// A twin ensemble an experiment asks for (twin.config, twin.set, twin.seeds, ...).
struct TwinRequest {
  const std::string& experiment_path;
  const twin::MillConfig& config;
  const std::vector<std::string>& sets;
  int seeds = 1;
  double target_sem = 0;
  int max_seeds = 16;
  bool target_screened = false;  // target_sem asked of the screened power (twin.power = "screened")
};
// Runs (or reuses) the ensemble; the error when it cannot.
using TwinRunner = std::function<Result<TwinFigures>(const TwinRequest&)>;

// How the twins of this invocation run: overrides added to every twin's (after the file's
// own twin.set), and whether the elastic–plastic twin of the `plastic` dose model runs too.
struct LoadOptions {
  std::vector<std::string> sets;
  bool plastic_twin = false;
};
// The elastic–plastic contact the `plastic` dose model's twin runs with when the file gives
// no twin.plastic_set: Thornton on both pairs at p_y = 1.07 GPa (hardened steel of Vickers
// hardness 2.0 GPa: p_y = 1.6 sigma_y, sigma_y = H/3; docs/dem.md).
extern const std::vector<std::string> kDefaultPlasticSet;

// Reads one experiment file (milltwin::config): unknown keys, wrong types, values out of
// range and missing keys are all reported at once, each naming FILE:LINE and the key. The
// twin runs only once the rest of the file is sound.
Result<Experiment> load_experiment(const std::string& path, const TwinRunner& run_twin, const LoadOptions& opts = {});

// How many times one jar's power a normalisation reads a mill's as: the jars under
// mill_over_jar (a planetary mill's), else 1.
double normalisation_factor(const DosePowers& p, Normalisation n);
// The experiment's E_d (mill.dissipation_W) read under n (one-mill experiments; a recipe is
// left as it is). The dose models apply the same factor to their powers themselves.
void normalise(Experiment& e, Normalisation n);

// The experiments as one dose model reads them (docs/scaleup.md "Dose models"): every
// one-mill experiment with a measured time and what the model needs; the others in
// left_out, each "NAME: why". Powers are one jar's, or the mill's under mill_over_jar.
struct DoseModelCases {
  DoseModelInput input;
  std::vector<std::string> left_out;
};
DoseModelCases dose_model_cases(const std::vector<Experiment>& all, DoseModel model, Normalisation normalisation);

// The experiment files named by args: files as given, folders as their *.toml files
// (sorted), the reference's own file left out. An empty folder is an error.
Result<std::vector<std::string>> expand_experiment_paths(const std::vector<std::string>& args,
                                                         const std::string& reference);

}  // namespace milltwin::scaleup
