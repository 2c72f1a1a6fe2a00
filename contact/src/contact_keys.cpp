#include "milltwin/contact/contact_keys.hpp"

#include <stdexcept>

namespace milltwin::contact {

void read_sub_models(config::Reader& r, const std::string& p, dem::InteractionSettings& i) {
  // the pair's own rolling model; absent: the file's default (SimulationSettings::rolling_model)
  if (r.root->at_path(p + ".rolling_model"))
    i.rolling_model = dem::parse_rolling_model(r.str(p + ".rolling_model", "own", {"own", "relative", "epsd"}));
  // epsd's dashpot (used only by epsd, which the file's default may choose for this pair)
  i.rolling_damping_ratio = r.num(p + ".rolling_damping_ratio", 0.3, 0, 10, false, false);
  // the normal spring: hertz (elastic) or thornton (elastic-perfectly plastic above p_y)
  i.normal_model = dem::parse_normal_model(r.str(p + ".normal_model", "hertz", {"hertz", "thornton"}))
                       .value_or(dem::NormalModel::hertz);
  // a key that only applies to a model the pair does not run is an error, not ignored
  auto only_for = [&](const std::string& key, bool applies, const std::string& needs) {
    if (!applies && r.root->at_path(key)) r.fail(key, r.get(key), "applies only with " + needs);
  };
  if (i.normal_model == dem::NormalModel::thornton)
    i.yield_pressure_Pa = r.num(p + ".yield_pressure_GPa", 0, 0, 1000, true, false, true) * 1e9;
  only_for(p + ".yield_pressure_GPa", i.normal_model == dem::NormalModel::thornton, p + ".normal_model = \"thornton\"");
  i.cohesion = dem::parse_cohesion(r.str(p + ".cohesion", "none", {"none", "jkr"})).value_or(dem::Cohesion::none);
  if (i.cohesion == dem::Cohesion::jkr)
    i.surface_energy_J_m2 = r.num(p + ".surface_energy_J_m2", 0, 0, 100, true, false, true);
  only_for(p + ".surface_energy_J_m2", i.cohesion == dem::Cohesion::jkr, p + ".cohesion = \"jkr\"");
  if (i.cohesion == dem::Cohesion::jkr && i.normal_model != dem::NormalModel::hertz)
    r.fail(p + ".cohesion", r.get(p + ".cohesion"), "jkr needs " + p + ".normal_model = \"hertz\"");
}

std::vector<double> fingerprint_terms(const dem::InteractionSettings& i, bool epsd_by_default) {
  std::vector<double> t;
  if (i.rolling_model) t.push_back(20.0 + static_cast<double>(*i.rolling_model));
  if (epsd_by_default || i.rolling_model == dem::RollingModel::epsd) t.push_back(i.rolling_damping_ratio);
  if (i.normal_model == dem::NormalModel::thornton) {
    t.push_back(30.0);
    t.push_back(i.yield_pressure_Pa);
  }
  if (i.cohesion == dem::Cohesion::jkr) {
    t.push_back(40.0);
    t.push_back(i.surface_energy_J_m2);
  }
  return t;
}

nlohmann::ordered_json pair_json(const dem::InteractionSettings& i, dem::RollingModel default_rolling) {
  nlohmann::ordered_json j;
  j["normal_model"] = dem::normal_model_name(i.normal_model);
  if (i.normal_model == dem::NormalModel::thornton) j["yield_pressure_GPa"] = i.yield_pressure_Pa / 1e9;  // reads back exactly (x 1e9)
  j["cohesion"] = dem::cohesion_name(i.cohesion);
  if (i.cohesion == dem::Cohesion::jkr) j["surface_energy_J_m2"] = i.surface_energy_J_m2;
  const dem::RollingModel rm = i.rolling_model.value_or(default_rolling);
  j["rolling_model"] = dem::rolling_model_name(rm);
  if (rm == dem::RollingModel::epsd) j["rolling_damping_ratio"] = i.rolling_damping_ratio;
  j["restitution"] = i.restitution;
  j["static_friction"] = i.static_friction;
  j["rolling_friction"] = i.rolling_friction;
  return j;
}

dem::InteractionSettings pair_from_json(const nlohmann::json& j) {
  dem::InteractionSettings i;
  auto named = [](auto parsed, const std::string& what, const std::string& v) {
    if (!parsed) throw std::invalid_argument(what + " \"" + v + "\" is not one of the engine's");
    return *parsed;
  };
  const std::string nm = j.at("normal_model").get<std::string>(), co = j.at("cohesion").get<std::string>(),
                    rm = j.at("rolling_model").get<std::string>();
  i.normal_model = named(dem::parse_normal_model(nm), "normal_model", nm);
  if (j.contains("yield_pressure_GPa")) i.yield_pressure_Pa = j.at("yield_pressure_GPa").get<double>() * 1e9;
  i.cohesion = named(dem::parse_cohesion(co), "cohesion", co);
  if (j.contains("surface_energy_J_m2")) i.surface_energy_J_m2 = j.at("surface_energy_J_m2").get<double>();
  i.rolling_model = named(dem::parse_rolling_model(rm), "rolling_model", rm);
  if (j.contains("rolling_damping_ratio")) i.rolling_damping_ratio = j.at("rolling_damping_ratio").get<double>();
  i.restitution = j.at("restitution").get<double>();
  i.static_friction = j.at("static_friction").get<double>();
  i.rolling_friction = j.at("rolling_friction").get<double>();
  return i;
}

}  // namespace milltwin::contact
