// `milltwin calibrate ...`: fits a twin's parameters to experiments (milltwin::calibrate).
#pragma once

#include <CLI/CLI.hpp>

#include <optional>

namespace milltwin::cli {

void add_calibrate_commands(CLI::App& app);
std::optional<int> run_calibrate_if_parsed();  // the exit status when `calibrate` was given

}  // namespace milltwin::cli
