#include "milltwin/contact/contact_keys.hpp"

#include <cstdio>
#include <stdexcept>

#include "milltwin/dem/contact_model.hpp"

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
  const bool thornton = i.normal_model == dem::NormalModel::thornton;
  const bool coated = r.root->at_path(p + ".coating_hardness_GPa") || r.root->at_path(p + ".coating_thickness_um");
  only_for(p + ".coating_hardness_GPa", thornton, p + ".normal_model = \"thornton\"");
  only_for(p + ".coating_thickness_um", thornton, p + ".normal_model = \"thornton\"");
  if (thornton && coated) {
    // coated media: the coating's hardness sets the limit (contact_model.hpp coating_yield_pressure_Pa)
    if (r.root->at_path(p + ".yield_pressure_GPa"))
      r.fail(p + ".yield_pressure_GPa", r.get(p + ".yield_pressure_GPa"),
             "and " + p + ".coating_hardness_GPa both set the limiting pressure: give one");
    i.coating_hardness_Pa = r.num(p + ".coating_hardness_GPa", 0, 0, 100, true, false, true) * 1e9;
    i.coating_thickness_m = r.num(p + ".coating_thickness_um", 0, 0, 1e4, true, false, true) * 1e-6;
    i.yield_pressure_Pa = dem::contact::coating_yield_pressure_Pa(i.coating_hardness_Pa);
  } else if (thornton) {
    i.yield_pressure_Pa = r.num(p + ".yield_pressure_GPa", 0, 0, 1000, true, false, true) * 1e9;
  }
  only_for(p + ".yield_pressure_GPa", thornton, p + ".normal_model = \"thornton\"");
  i.cohesion = dem::parse_cohesion(r.str(p + ".cohesion", "none", {"none", "jkr"})).value_or(dem::Cohesion::none);
  if (i.cohesion == dem::Cohesion::jkr)
    i.surface_energy_J_m2 = r.num(p + ".surface_energy_J_m2", 0, 0, 100, true, false, true);
  // the one exception to "an error, not ignored": a pair's gamma stays allowed with cohesion
  // "none", so that `--set <pair>.cohesion=none` switches a cohesive file's pair off (the
  // shipped hopper files are cohesive); it must still be a valid gamma
  if (i.cohesion == dem::Cohesion::none && r.root->at_path(p + ".surface_energy_J_m2"))
    (void)r.num(p + ".surface_energy_J_m2", 0, 0, 100, true, false, true);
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
  if (i.coating_hardness_Pa > 0) {
    j["coating_hardness_GPa"] = i.coating_hardness_Pa / 1e9;
    j["coating_thickness_um"] = i.coating_thickness_m * 1e6;
  }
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
  if (j.contains("coating_hardness_GPa")) i.coating_hardness_Pa = j.at("coating_hardness_GPa").get<double>() * 1e9;
  if (j.contains("coating_thickness_um")) i.coating_thickness_m = j.at("coating_thickness_um").get<double>() * 1e-6;
  i.cohesion = named(dem::parse_cohesion(co), "cohesion", co);
  if (j.contains("surface_energy_J_m2")) i.surface_energy_J_m2 = j.at("surface_energy_J_m2").get<double>();
  i.rolling_model = named(dem::parse_rolling_model(rm), "rolling_model", rm);
  if (j.contains("rolling_damping_ratio")) i.rolling_damping_ratio = j.at("rolling_damping_ratio").get<double>();
  i.restitution = j.at("restitution").get<double>();
  i.static_friction = j.at("static_friction").get<double>();
  i.rolling_friction = j.at("rolling_friction").get<double>();
  return i;
}

std::string coating_check(const dem::InteractionSettings& i, const std::string& pair, double youngs_eff_Pa,
                          double r_eff_m) {
  if (!(i.coating_hardness_Pa > 0)) return {};
  const double need = dem::contact::coating_min_thickness_m(youngs_eff_Pa, r_eff_m, i.yield_pressure_Pa);
  if (i.coating_thickness_m >= need) return {};
  char b[400];
  std::snprintf(b, sizeof b,
                "%s.coating_thickness_um = %.4g is thinner than the %.3g um the coated-media model needs at "
                "coating_hardness_GPa = %.4g (R* = %.4g mm): the yield would reach the steel below; give "
                "yield_pressure_GPa for the pair instead",
                pair.c_str(), i.coating_thickness_m * 1e6, need * 1e6, i.coating_hardness_Pa / 1e9, r_eff_m * 1e3);
  return b;
}

}  // namespace milltwin::contact
