// The experiment reader of `milltwin scaleup` (experiment.hpp).
#include "milltwin/scaleup/experiment.hpp"

#include <toml++/toml.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

namespace milltwin::scaleup {

namespace {

// Every key of an experiment file; anything else is refused by name.
const std::vector<std::string> kKeys = {
    "experiment.name",       "experiment.powder_mass_g", "experiment.time_h",      "experiment.time_error_h",
    "twin.dissipated_W",     "twin.dissipated_std_W",    "twin.config",            "twin.set",
    "twin.result",           "twin.power",               "coating.per_ball_g",     "coating.per_ball_error_g",
    "coating.balls",         "coating.ball_diameter_mm", "coating.coated_vial_area_mm2",
    "twin.seeds",            "twin.target_sem",          "twin.max_seeds"};

}  // namespace

Experiment load_experiment(const std::string& path, const TwinRunner& run_twin) {
  toml::table t;
  try {
    t = toml::parse_file(path);
  } catch (const toml::parse_error& e) {
    throw ExperimentError(path + ":" + std::to_string(e.source().begin.line) + ": " + std::string(e.description()));
  }
  for (const auto& [section, node] : t) {
    const auto* table = node.as_table();
    if (!table) throw ExperimentError(path + ": '" + std::string(section.str()) + "' must be a table");
    for (const auto& [key, value] : *table) {
      const std::string full = std::string(section.str()) + "." + std::string(key.str());
      if (std::find(kKeys.begin(), kKeys.end(), full) == kKeys.end())
        throw ExperimentError(path + ":" + std::to_string(value.source().begin.line) + ": unknown key '" + full +
                              "' (see docs/scaleup.md)");
    }
  }
  auto line = [&](const char* key) { return std::to_string(t.at_path(key).node()->source().begin.line); };
  auto number = [&](const char* key, bool required) -> std::optional<double> {
    const auto node = t.at_path(key);
    if (!node) {
      if (required) throw ExperimentError(path + ": missing key '" + key + "'");
      return std::nullopt;
    }
    const auto v = node.value<double>();
    if (!v || !(node.is_integer() || node.is_floating_point()) || !std::isfinite(*v) || *v < 0)
      throw ExperimentError(path + ":" + line(key) + ": key '" + key + "' must be a number >= 0");
    return *v;
  };
  auto text = [&](const char* key) -> std::optional<std::string> {
    const auto node = t.at_path(key);
    if (!node) return std::nullopt;
    if (!node.is_string()) throw ExperimentError(path + ":" + line(key) + ": key '" + key + "' must be a string");
    return *node.value<std::string>();
  };
  const std::filesystem::path dir = std::filesystem::path(path).parent_path();
  auto relative = [&](const std::string& p) {
    const std::filesystem::path q(p);
    return (q.is_absolute() ? q : dir / q).lexically_normal().string();
  };

  Experiment e;
  e.path = path;
  e.mill.name = t.at_path("experiment.name").value_or(std::string(path));
  if (const auto th = number("experiment.time_h", false))
    e.measured_time_h = Uncertain{*th, number("experiment.time_error_h", false).value_or(0)};

  // E_d: given in the file, read from a `dem run --json` result, or from running the twin.
  const int sources = (t.at_path("twin.dissipated_W") ? 1 : 0) + (t.at_path("twin.config") ? 1 : 0) +
                      (t.at_path("twin.result") ? 1 : 0);
  if (sources != 1)
    throw ExperimentError(path + ": [twin] needs exactly one of dissipated_W (a value), config (a mill file to run) "
                                 "or result (a `milltwin dem run --json` output)");
  const std::string power = text("twin.power").value_or("dissipated");
  if (power != "dissipated" && power != "screened")
    throw ExperimentError(path + ":" + line("twin.power") + ": twin.power must be \"dissipated\" or \"screened\"");
  if (t.at_path("twin.set") && !t.at_path("twin.config"))
    throw ExperimentError(path + ":" + line("twin.set") + ": twin.set needs twin.config");
  std::optional<int> twin_balls;
  std::optional<double> twin_area_m2, twin_powder_g;
  if (t.at_path("twin.dissipated_W")) {
    e.mill.dissipation_W = {*number("twin.dissipated_W", true), number("twin.dissipated_std_W", false).value_or(0)};
    e.e_d_from = "file (± as given)";
  } else if (const auto cfg = text("twin.config")) {
    std::vector<std::string> sets;
    if (const auto node = t.at_path("twin.set")) {
      const toml::array* a = node.as_array();
      if (!a) throw ExperimentError(path + ":" + line("twin.set") + ": twin.set must be an array of \"key=value\"");
      for (const auto& x : *a) {
        if (!x.is_string())
          throw ExperimentError(path + ":" + line("twin.set") + ": twin.set must be an array of \"key=value\"");
        sets.push_back(*x.value<std::string>());
      }
    }
    auto c = twin::load_config(relative(*cfg), sets);
    if (!c) throw ExperimentError(path + ": twin.config: " + c.error());
    const int seeds = static_cast<int>(number("twin.seeds", false).value_or(1));
    const double target_sem = number("twin.target_sem", false).value_or(0);
    const int max_seeds = static_cast<int>(number("twin.max_seeds", false).value_or(16));
    if (seeds < 1 || max_seeds < 1)
      throw ExperimentError(path + ": twin.seeds and twin.max_seeds must be integers >= 1");
    if (target_sem > 1) throw ExperimentError(path + ":" + line("twin.target_sem") + ": twin.target_sem must be in [0, 1]");
    const TwinFigures r = run_twin(TwinRequest{path, *c, sets, seeds, target_sem, max_seeds});
    const twin::EnsembleStat& m = power == "screened" ? r.screened_W : r.dissipated_W;
    e.mill.dissipation_W = {m.mean, m.sem};  // the standard error of the mean, not the window std
    e.seeds = r.seeds;
    e.converged = r.converged;
    e.sigma_is = "sem";
    twin_balls = r.balls;
    twin_area_m2 = twin::coated_vial_area_m2(*c);
    twin_powder_g = c->powder_mass_g;
    e.e_d_from = "twin run " + c->source + (power == "screened" ? " (screened)" : "") + ", " +
                 std::to_string(r.seeds) + " seed(s), ± sem" +
                 (r.target_sem > 0 ? (r.converged ? ", converged" : ", NOT converged") : "");
  } else {
    const std::string res = relative(*text("twin.result"));
    std::ifstream in(res);
    if (!in) throw ExperimentError(path + ":" + line("twin.result") + ": twin.result: " + res + ": cannot open");
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(in);
      if (j.contains("ensemble")) {  // an ensemble's mean and its standard error
        const auto& en = j.at("ensemble");
        const auto& m = en.at(power == "screened" ? "screened_W" : "dissipated_W");
        e.mill.dissipation_W = {m.at("mean").get<double>(), m.at("sem").get<double>()};
        e.sigma_is = "sem";
        e.seeds = en.at("seeds").get<int>();
        e.converged = en.at("converged").get<bool>();
      } else {
        const auto& m = j.at(power == "screened" ? "screened_W" : "dissipated_W");
        e.mill.dissipation_W = {m.at("mean").get<double>(), m.at("std").get<double>()};
        e.sigma_is = "std";
        e.seeds = 1;
      }
      twin_balls = j.at("balls").get<int>();
      if (j.contains("powder_mass_g")) twin_powder_g = j.at("powder_mass_g").get<double>();
    } catch (const std::exception& x) {
      throw ExperimentError(path + ": twin.result: " + res + ": not a `milltwin dem run --json` output (" + x.what() +
                            ")");
    }
    e.e_d_from = "twin result " + res + (power == "screened" ? " (screened)" : "") +
                 (e.sigma_is == "sem" ? ", " + std::to_string(e.seeds) + " seed(s), ± sem" +
                                            (e.converged ? ", converged" : "")
                                      : ", one run, ± window std");
  }
  if (const auto m = number("experiment.powder_mass_g", !twin_powder_g.has_value())) e.mill.powder_mass_g = *m;
  else e.mill.powder_mass_g = *twin_powder_g;
  if (!(e.mill.powder_mass_g > 0)) throw ExperimentError(path + ": the powder mass must be > 0 (experiment.powder_mass_g)");

  if (t.contains("coating")) {
    Coating c;
    c.per_ball_g = {*number("coating.per_ball_g", true), number("coating.per_ball_error_g", false).value_or(0)};
    if (const auto b = number("coating.balls", !twin_balls.has_value())) c.balls = static_cast<int>(*b);
    else c.balls = *twin_balls;
    c.ball_diameter_m = *number("coating.ball_diameter_mm", true) * 1e-3;
    if (const auto a = number("coating.coated_vial_area_mm2", !twin_area_m2.has_value())) c.coated_vial_area_m2 = *a * 1e-6;
    else c.coated_vial_area_m2 = *twin_area_m2;
    e.mill.coating = c;
  }
  return e;
}

std::vector<std::string> expand_experiment_paths(const std::vector<std::string>& args, const std::string& reference) {
  std::vector<std::string> out;
  std::error_code ec;
  const auto same = [&](const std::string& a) {
    return !reference.empty() && std::filesystem::equivalent(a, reference, ec);
  };
  for (const auto& a : args) {
    if (std::filesystem::is_directory(a)) {
      std::vector<std::string> files;
      for (const auto& f : std::filesystem::directory_iterator(a))
        if (f.is_regular_file() && f.path().extension() == ".toml") files.push_back(f.path().string());
      std::sort(files.begin(), files.end());
      if (files.empty()) throw ExperimentError(a + ": no experiment files (*.toml) in this folder");
      for (const auto& f : files)
        if (!same(f)) out.push_back(f);
    } else if (!same(a)) {
      out.push_back(a);
    }
  }
  return out;
}

}  // namespace milltwin::scaleup
