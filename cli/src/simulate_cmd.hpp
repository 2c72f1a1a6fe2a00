// `milltwin simulate`: a Modbus TCP server (libmodbus) that serves a recorded burst as
// registers in real time, looping — the daemon's default register map.
#pragma once

#include <CLI/CLI.hpp>

#include <optional>

namespace milltwin::cli {

void add_simulate_command(CLI::App& app);
// The exit status when `simulate` was the subcommand parsed (it then ran), else nullopt.
std::optional<int> run_simulate_if_parsed();

}  // namespace milltwin::cli
