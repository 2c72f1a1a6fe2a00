#include "milltwin/dem/material.hpp"

#include <cmath>
#include <string>

#include "milltwin/dem/contact_model.hpp"

namespace milltwin::dem {

namespace {
Error err(const std::string& field, const std::string& what) { return Error{field + " " + what}; }
bool finite_positive(double v) { return std::isfinite(v) && v > 0.0; }
}  // namespace

Status validate_material(const MaterialSettings& m, const std::string& f) {
  if (!finite_positive(m.density_kg_per_m3)) return err(f + ".density_kg_per_m3", "must be > 0");
  if (!finite_positive(m.youngs_modulus_Pa)) return err(f + ".youngs_modulus_Pa", "must be > 0");
  if (!finite_positive(m.shear_modulus_Pa)) return err(f + ".shear_modulus_Pa", "must be > 0");
  if (!(m.poisson_ratio > -1.0 && m.poisson_ratio < 0.5)) return err(f + ".poisson_ratio", "must be in (-1, 0.5)");
  return Ok{};
}

Status validate_interaction(const InteractionSettings& i, const std::string& f) {
  if (!(i.restitution > 0.0 && i.restitution <= 1.0)) return err(f + ".restitution", "must be in (0, 1]");
  if (!(std::isfinite(i.static_friction) && i.static_friction >= 0.0))
    return err(f + ".static_friction", "must be >= 0");
  if (!(std::isfinite(i.rolling_friction) && i.rolling_friction >= 0.0))
    return err(f + ".rolling_friction", "must be >= 0");
  if (!(i.rolling_damping_ratio >= 0.0 && i.rolling_damping_ratio <= 10.0))
    return err(f + ".rolling_damping_ratio", "must be in [0, 10]");
  if (i.normal_model == NormalModel::thornton && !(std::isfinite(i.yield_pressure_Pa) && i.yield_pressure_Pa > 0.0))
    return err(f + ".yield_pressure_Pa", "must be > 0 for the thornton normal model");
  if (i.cohesion == Cohesion::jkr) {
    if (!(std::isfinite(i.surface_energy_J_m2) && i.surface_energy_J_m2 > 0.0))
      return err(f + ".surface_energy_J_m2", "must be > 0 for jkr cohesion");
    if (i.normal_model != NormalModel::hertz)
      return err(f + ".cohesion", "jkr replaces the Hertz spring: it needs normal_model hertz");
  }
  return Ok{};
}

const char* rolling_model_name(RollingModel m) {
  switch (m) {
    case RollingModel::own: return "own";
    case RollingModel::relative: return "relative";
    case RollingModel::epsd: return "epsd";
  }
  return "own";
}

const char* normal_model_name(NormalModel m) { return m == NormalModel::thornton ? "thornton" : "hertz"; }

const char* cohesion_name(Cohesion c) { return c == Cohesion::jkr ? "jkr" : "none"; }

std::optional<Cohesion> parse_cohesion(const std::string& name) {
  for (Cohesion c : {Cohesion::none, Cohesion::jkr})
    if (name == cohesion_name(c)) return c;
  return std::nullopt;
}

std::optional<NormalModel> parse_normal_model(const std::string& name) {
  for (NormalModel m : {NormalModel::hertz, NormalModel::thornton})
    if (name == normal_model_name(m)) return m;
  return std::nullopt;
}

std::optional<RollingModel> parse_rolling_model(const std::string& name) {
  for (RollingModel m : {RollingModel::own, RollingModel::relative, RollingModel::epsd})
    if (name == rolling_model_name(m)) return m;
  return std::nullopt;
}

namespace contact {
double effective_youngs_Pa(const MaterialSettings& a, const MaterialSettings& b) {
  return 1.0 / ((1.0 - a.poisson_ratio * a.poisson_ratio) / a.youngs_modulus_Pa +
                (1.0 - b.poisson_ratio * b.poisson_ratio) / b.youngs_modulus_Pa);
}
double effective_shear_Pa(const MaterialSettings& a, const MaterialSettings& b) {
  return 1.0 / ((2.0 - a.poisson_ratio) / a.shear_modulus_Pa + (2.0 - b.poisson_ratio) / b.shear_modulus_Pa);
}
}  // namespace contact

Result<MaterialTable> MaterialTable::create(const MaterialTableSettings& s) {
  if (s.materials.empty()) return Error{"materials must not be empty"};
  MaterialTable t;
  t.materials_ = s.materials;
  for (std::size_t i = 0; i < s.materials.size(); ++i) {
    auto st = validate_material(s.materials[i], "materials[" + std::to_string(i) + "]");
    if (!st) return Error{st.error()};
  }
  const std::size_t n = s.materials.size();
  t.bb_.assign(n * n, {});
  t.bw_.assign(n * n, {});
  t.bb_set_.assign(n * n, false);
  t.bw_set_.assign(n * n, false);
  auto fill = [&](const std::vector<InteractionRow>& rows, const char* name, bool symmetric,
                  std::vector<PairConstants>& out, std::vector<bool>& set) -> Status {
    for (std::size_t r = 0; r < rows.size(); ++r) {
      const std::string f = std::string("interactions.") + name + "[" + std::to_string(r) + "]";
      const auto& row = rows[r];
      if (row.material_a < 0 || static_cast<std::size_t>(row.material_a) >= n)
        return err(f + ".material_a", "must name a material (0.." + std::to_string(n - 1) + ")");
      if (row.material_b < 0 || static_cast<std::size_t>(row.material_b) >= n)
        return err(f + ".material_b", "must name a material (0.." + std::to_string(n - 1) + ")");
      auto st = validate_interaction(row.interaction, f);
      if (!st) return st;
      const auto& ma = s.materials[static_cast<std::size_t>(row.material_a)];
      const auto& mb = s.materials[static_cast<std::size_t>(row.material_b)];
      PairConstants pc;
      pc.youngs_eff_Pa = contact::effective_youngs_Pa(ma, mb);
      pc.shear_eff_Pa = contact::effective_shear_Pa(ma, mb);
      pc.beta = contact::damping_beta(row.interaction.restitution);
      pc.static_friction = row.interaction.static_friction;
      pc.rolling_friction = row.interaction.rolling_friction;
      pc.has_rolling_model = row.interaction.rolling_model.has_value();
      pc.rolling_model = row.interaction.rolling_model.value_or(RollingModel::own);
      pc.rolling_damping_ratio = row.interaction.rolling_damping_ratio;
      pc.normal_model = row.interaction.normal_model;
      pc.yield_pressure_Pa = row.interaction.yield_pressure_Pa;
      pc.cohesion = row.interaction.cohesion;
      pc.surface_energy_J_m2 = row.interaction.surface_energy_J_m2;
      const std::size_t ab = t.index(row.material_a, row.material_b);
      const std::size_t ba = t.index(row.material_b, row.material_a);
      if (set[ab]) return err(f, "gives a pair of materials that an earlier row already gave");
      out[ab] = pc;
      set[ab] = true;
      if (symmetric) { out[ba] = pc; set[ba] = true; }
    }
    return Ok{};
  };
  if (auto st = fill(s.ball_ball, "ball_ball", true, t.bb_, t.bb_set_); !st) return Error{st.error()};
  if (auto st = fill(s.ball_wall, "ball_wall", false, t.bw_, t.bw_set_); !st) return Error{st.error()};
  return t;
}

}  // namespace milltwin::dem
