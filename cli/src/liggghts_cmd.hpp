// `milltwin dem export --liggghts DIR CONFIG` and `milltwin dem import --liggghts DIR`:
// a constant-speed attritor twin as a LIGGGHTS deck, and LIGGGHTS's outputs read back
// (milltwin::liggghts).
#pragma once

#include <CLI/CLI.hpp>

#include "command.hpp"

namespace milltwin::cli {

// Registers `export` and `import` in the `dem` group.
void add_liggghts_commands(Commands& commands, CLI::App& dem);

}  // namespace milltwin::cli
