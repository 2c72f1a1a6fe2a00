// `milltwin dem ...`: the DEM engine's commands: verify, run (a mill twin), compare (twin vs burst).
#pragma once

#include <CLI/CLI.hpp>

#include <optional>
#include <string>

#include "milltwin/twin/twin.hpp"

namespace milltwin::cli {

// Registers the subcommand `dem` (with `dem verify [--json]`) on app.
void add_dem_commands(CLI::App& app);

// After app.parse(): the exit status of the dem command that was parsed, or nullopt when
// none was. `dem verify`: 0 when every case passes, 1 when any fails.
std::optional<int> run_dem_commands_if_parsed();

// Where a twin's settled state is cached by default:
// $XDG_CACHE_HOME (or ~/.cache)/milltwin/settled-<fingerprint>.txt.
std::string default_restart_path(const twin::MillConfig& c);

}  // namespace milltwin::cli
