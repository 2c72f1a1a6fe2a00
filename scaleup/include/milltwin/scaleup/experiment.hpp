// milltwin::scaleup_experiment — the experiment files of `milltwin scaleup`
// (docs/scaleup.md): a mill's powder, measured milling time and coating, and where its
// dissipated power E_d comes from: a value, a `milltwin dem run --json` result, or a twin
// run of a mill file. Running the twin is the caller's (a TwinRunner): the reader only
// says what to run.
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "milltwin/base/result.hpp"
#include "milltwin/scaleup/scaleup.hpp"
#include "milltwin/twin/twin.hpp"

namespace milltwin::scaleup {

struct Experiment {
  std::string path;
  Mill mill;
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
};
// Runs (or reuses) the ensemble; the error when it cannot.
using TwinRunner = std::function<Result<TwinFigures>(const TwinRequest&)>;

// Reads one experiment file (milltwin::config): unknown keys, wrong types, values out of
// range and missing keys are all reported at once, each naming FILE:LINE and the key. The
// twin runs only once the rest of the file is sound.
Result<Experiment> load_experiment(const std::string& path, const TwinRunner& run_twin);

// The experiment files named by args: files as given, folders as their *.toml files
// (sorted), the reference's own file left out. An empty folder is an error.
Result<std::vector<std::string>> expand_experiment_paths(const std::vector<std::string>& args,
                                                         const std::string& reference);

}  // namespace milltwin::scaleup
