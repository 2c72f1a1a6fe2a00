// `milltwin calibrate ...`: fits a twin's parameters to experiments (milltwin::calibrate).
#pragma once

#include <CLI/CLI.hpp>

#include <optional>

namespace milltwin::cli {

void add_calibrate_commands(CLI::App& app);
std::optional<int> run_calibrate_if_parsed();  // the exit status when `calibrate` was given
// `calibrate hopper` (calibrate_hopper_cmd.cpp), registered by add_calibrate_commands.
void add_calibrate_hopper(CLI::App* calibrate);
std::optional<int> run_calibrate_hopper_if_parsed();

}  // namespace milltwin::cli
