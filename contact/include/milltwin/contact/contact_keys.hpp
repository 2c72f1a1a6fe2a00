// milltwin::contact — one reader of the contact sub-models of an interaction, shared by every
// file that sets contacts (mill files: contact.ball_ball / contact.ball_wall; hopper files:
// contact.particle_particle / contact.particle_wall). docs/config.md, "Contact sub-models".
#pragma once

#include <nlohmann/json.hpp>

#include <string>
#include <vector>

#include "milltwin/config/config.hpp"
#include "milltwin/dem/material.hpp"

namespace milltwin::contact {

// Reads, below `pair` (e.g. "contact.ball_ball"), into `i` (its coefficients are read by
// the caller's own keys):
//   rolling_model          own | relative | epsd (absent: the file's default for every pair)
//   rolling_damping_ratio  epsd's eta_r, [0, 10], default 0.3 (Ai et al. 2011)
//   normal_model           hertz | thornton, default hertz
//   yield_pressure_GPa     thornton's limiting contact pressure p_y, required with thornton
//                          unless the media are coated:
//   coating_hardness_GPa,  thornton on coated media: the powder coating's hardness H (p_y =
//   coating_thickness_um   1.6 H / 3) and its thickness (checked by coating_check), together
//   cohesion               none | jkr, default none
//   surface_energy_J_m2    jkr's work of adhesion gamma, required with jkr
// A coefficient of a model the pair does not run is an error (not silently ignored), as is
// jkr with a normal model other than hertz. Errors go to the reader (FILE:LINE: key ...).
void read_sub_models(config::Reader& r, const std::string& pair, dem::InteractionSettings& i);

// The values a cache fingerprint (a settled fill's) must mix for the pair's sub-models:
// none for the defaults (hertz, no cohesion, the file's rolling model), so that fills made
// before the sub-models keep their fingerprints. `epsd_by_default`: the file's default
// rolling model is epsd (its damping ratio then matters too).
std::vector<double> fingerprint_terms(const dem::InteractionSettings& i, bool epsd_by_default);

// What a result records of a pair (the `contact` object of dem run's, dem compare's and hopper
// run's --json, docs/twins.md):
// {normal_model[, yield_pressure_GPa[, coating_hardness_GPa, coating_thickness_um]], cohesion[, surface_energy_J_m2], rolling_model
// [, rolling_damping_ratio], restitution, static_friction, rolling_friction}; the rolling
// model is the pair's own or `default_rolling`.
nlohmann::ordered_json pair_json(const dem::InteractionSettings& i, dem::RollingModel default_rolling);
// The coated-media model's check (dem::contact::coating_min_thickness_m) for a pair of
// effective modulus Y* and radius R*: "" when it applies (or the pair is not coated), else
// the error, naming `pair`'s key.
std::string coating_check(const dem::InteractionSettings& i, const std::string& pair, double youngs_eff_Pa,
                          double r_eff_m);
// pair_json's record read back (the rolling model as the pair's own); throws on a bad record.
dem::InteractionSettings pair_from_json(const nlohmann::json& j);

}  // namespace milltwin::contact
