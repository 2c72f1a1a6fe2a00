// `milltwin dem export --liggghts DIR CONFIG` and `milltwin dem import --liggghts DIR`:
// a constant-speed attritor twin as a LIGGGHTS deck, and LIGGGHTS's outputs read back
// (milltwin::liggghts).
#pragma once

#include <CLI/CLI.hpp>

#include <optional>

namespace milltwin::cli {

// Adds `export` and `import` under the `dem` subcommand (call after add_dem_commands).
void add_liggghts_commands(CLI::App& app);
// After app.parse(): the exit status of dem export/import when one was parsed.
std::optional<int> run_liggghts_if_parsed();

}  // namespace milltwin::cli
