// Helpers of `milltwin dem run/compare` other commands share (scaleup, calibrate): the
// restart-file path, progress bars, ensemble options.
// The commands themselves register through add_dem_commands (command.hpp).
#pragma once

#include <CLI/CLI.hpp>

#include <memory>
#include <optional>
#include <string>

#include "milltwin/twin/twin.hpp"
#include "term.hpp"

namespace milltwin::cli {

// Where a twin's settled state is cached by default:
// $XDG_CACHE_HOME (or ~/.cache)/milltwin/settled-<fingerprint>.txt.
std::string default_restart_path(const twin::MillConfig& c);

// A progress bar on stderr (a terminal only) that a twin run of `c` with options `o`
// (spin-up + measuring time) advances; hooked into o.progress. Keep it alive for the run.
std::unique_ptr<Progress> twin_progress(const std::string& what, const twin::MillConfig& c, twin::RunOptions& o);

// Ensemble options from the run's (threads) and the ensemble flags; `restart`: each seed's
// settled state cached at its default_restart_path. And a progress bar for it.
twin::EnsembleOptions ensemble_options(const twin::RunOptions& run, int seeds, double target_sem, int max_seeds,
                                       double max_wall_s, bool restart);
std::unique_ptr<Progress> ensemble_progress(const std::string& what, twin::EnsembleOptions& eo);

}  // namespace milltwin::cli
