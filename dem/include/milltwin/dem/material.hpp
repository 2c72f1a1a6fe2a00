// milltwin::dem — materials and the per-pair interaction table.
// Physics: docs/science.md §3 (values for steel and coated balls there).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "milltwin/dem/result.hpp"

namespace milltwin::dem {

// The rolling-resistance sub-model of an interaction (docs/dem.md, Rolling resistance).
// For a ball and a wall own and relative coincide (the ball's spin relative to the wall,
// the ball's radius: R* of a flat wall).
// own:      each ball's torque from its own angular velocity and radius,
//           tau_i = -mu_r F_n R_i w_i/|w_i| (a constant directional torque on each
//           ball's own spin: EDEM's standard form; it also resists two balls that turn
//           together without rolling on each other);
// relative: from the relative rotation and the effective radius, tau_i = -tau_j =
//           -mu_r F_n R* (w_i - w_j)/|w_i - w_j| (LIGGGHTS's cdt form);
// epsd:     the elastic-plastic spring-dashpot ("type C", Ai, Chen, Rotter & Ooi, Powder
//           Technol. 206 (2011) 269-282): a rolling spring k_r = 2.25 k_n mu_r^2 R*^2 on the
//           relative rolling rotation (the twist about the normal excluded), its torque capped
//           at mu_r R* F_n, and a viscous torque -C_r w_roll while below the cap (the
//           sum capped too),
//           C_r = eta_r 2 sqrt(I_r k_r) (k_n = F_n / d_n, the Hertz secant stiffness).
enum class RollingModel { own, relative, epsd };

// The normal spring of an interaction: hertz (elastic), or thornton: elastic-perfectly
// plastic above a limiting contact pressure (Thornton 1997; contact_model.hpp
// thornton_normal), whose plastic work is booked as its own mechanism (Dissipation::plastic_J).
enum class NormalModel { hertz, thornton };
const char* normal_model_name(NormalModel m);

// Cohesion of an interaction: none, or jkr: Johnson-Kendall-Roberts adhesion (Proc. R. Soc.
// A 324 (1971) 301) with the work of adhesion gamma (InteractionSettings::surface_energy_J_m2,
// as EDEM's "surface energy": pull-off force 3/2 pi gamma R*); the contact forms at zero
// overlap and holds to the negative overlap d_c where it snaps off (contact_model.hpp jkr_normal).
enum class Cohesion { none, jkr };
const char* cohesion_name(Cohesion c);
std::optional<Cohesion> parse_cohesion(const std::string& name);
std::optional<NormalModel> parse_normal_model(const std::string& name);
const char* rolling_model_name(RollingModel m);
// "own", "relative" or "epsd"; nullopt for anything else.
std::optional<RollingModel> parse_rolling_model(const std::string& name);

// Elastic solid. Validated by validate_material(): all moduli and the density > 0,
// Poisson ratio in (-1, 0.5).
struct MaterialSettings {
  std::string name = "steel";
  double density_kg_per_m3 = 7800.0;
  double youngs_modulus_Pa = 200e9;
  double shear_modulus_Pa = 80e9;
  double poisson_ratio = 0.28;

  static MaterialSettings steel() { return {}; }
};

// What happens when two surfaces meet. Validated once: restitution in (0, 1],
// static and rolling friction >= 0, rolling damping ratio in [0, 10].
struct InteractionSettings {
  double restitution = 0.9;      // not given by the source for coated balls: every run states it
  double static_friction = 0.25; // steel, no powder (docs/science.md §3 table)
  double rolling_friction = 0.01;
  // The rolling sub-model of this pair; unset: the simulation's (SimulationSettings::rolling_model).
  std::optional<RollingModel> rolling_model = std::nullopt;
  // epsd only: eta_r, the rolling dashpot's fraction of critical damping (Ai et al. 2011 use 0.3).
  double rolling_damping_ratio = 0.3;
  NormalModel normal_model = NormalModel::hertz;
  // thornton: the limiting contact pressure p_y (Pa), > 0 (p_y ~ 1.6 sigma_y, docs/dem.md)
  double yield_pressure_Pa = 0;
  Cohesion cohesion = Cohesion::none;
  double surface_energy_J_m2 = 0;  // jkr: gamma > 0 (the work of adhesion of the pair)
  // thornton on coated media (contact_model.hpp coating_yield_pressure_Pa): the coating's
  // hardness (its yield_pressure_Pa is then derived from it) and thickness; 0: no coating
  double coating_hardness_Pa = 0;
  double coating_thickness_m = 0;
};

// One row of the interaction table. For ball–ball rows, material_a/material_b are the
// two ball materials (order irrelevant); for ball–wall rows, material_a is the ball's
// material and material_b the wall's.
struct InteractionRow {
  int material_a = 0;
  int material_b = 0;
  InteractionSettings interaction;
};

struct MaterialTableSettings {
  std::vector<MaterialSettings> materials{MaterialSettings::steel()};
  std::vector<InteractionRow> ball_ball{InteractionRow{}};
  std::vector<InteractionRow> ball_wall{InteractionRow{}};
};

// Checks one material; `field` prefixes the message ("materials[1]").
Status validate_material(const MaterialSettings& m, const std::string& field);
Status validate_interaction(const InteractionSettings& i, const std::string& field);

// The pair constants the contact model needs, precomputed once per pair type.
struct PairConstants {
  double youngs_eff_Pa = 0;   // Y*: 1/Y* = (1-v1^2)/E1 + (1-v2^2)/E2
  double shear_eff_Pa = 0;    // G*: 1/G* = (2-v1)/G1 + (2-v2)/G2
  double beta = 0;            // ln e / sqrt(ln^2 e + pi^2), <= 0
  double static_friction = 0;
  double rolling_friction = 0;
  bool has_rolling_model = false;  // false: the simulation's rolling model
  RollingModel rolling_model = RollingModel::own;
  double rolling_damping_ratio = 0;
  NormalModel normal_model = NormalModel::hertz;
  double yield_pressure_Pa = 0;
  Cohesion cohesion = Cohesion::none;
  double surface_energy_J_m2 = 0;
};

// Dense lookup tables built from MaterialTableSettings (validated: every row's values and
// material indices, no pair given twice). A pair without a row is reported when a ball or
// body that needs it is added.
class MaterialTable {
 public:
  static Result<MaterialTable> create(const MaterialTableSettings& s);

  int material_count() const { return static_cast<int>(materials_.size()); }
  const MaterialSettings& material(int i) const { return materials_[static_cast<std::size_t>(i)]; }
  bool has_ball_ball(int a, int b) const { return bb_set_[index(a, b)]; }
  bool has_ball_wall(int ball, int wall) const { return bw_set_[index(ball, wall)]; }
  const PairConstants& ball_ball(int a, int b) const { return bb_[index(a, b)]; }
  const PairConstants& ball_wall(int ball, int wall) const { return bw_[index(ball, wall)]; }

 private:
  std::size_t index(int a, int b) const {
    return static_cast<std::size_t>(a) * materials_.size() + static_cast<std::size_t>(b);
  }
  std::vector<MaterialSettings> materials_;
  std::vector<PairConstants> bb_, bw_;
  std::vector<bool> bb_set_, bw_set_;
};

}  // namespace milltwin::dem
