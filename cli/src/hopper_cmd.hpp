// `milltwin hopper run`: the vibrating miniature hopper (milltwin::hopper), thin.
#pragma once

#include <CLI/CLI.hpp>

#include <optional>

#include "milltwin/hopper/hopper.hpp"
#include "nlohmann/json.hpp"

namespace milltwin::cli {

// The JSON of a hopper run (docs/cli.md): particles, discharge_rate_per_s {mean, std}, ...
nlohmann::ordered_json hopper_json(const hopper::RunResult& r);
// The `contact` object of a hopper run's JSON (and calibrate hopper's): both pairs' records.
nlohmann::ordered_json hopper_contact_json(const dem::InteractionSettings& particle_particle,
                                           const dem::InteractionSettings& particle_wall);

}  // namespace milltwin::cli
