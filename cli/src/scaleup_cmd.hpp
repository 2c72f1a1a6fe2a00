// milltwin scaleup: milling dose of a reference and predicted times for targets.
#pragma once

#include <CLI/CLI.hpp>

#include <optional>

namespace milltwin::cli {

void add_scaleup_command(CLI::App& app);
std::optional<int> run_scaleup_if_parsed();  // the exit status when `scaleup` was given

}  // namespace milltwin::cli
