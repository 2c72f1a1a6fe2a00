// Experiment files (TOML, docs/scaleup.md) -> milltwin::scaleup -> table or JSON.
#include "scaleup_cmd.hpp"

#include <toml++/toml.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "milltwin/scaleup/scaleup.hpp"

namespace milltwin::cli {

namespace {

using json = nlohmann::ordered_json;

struct Options {
  CLI::App* cmd = nullptr;
  std::string reference;
  std::vector<std::string> targets;
  bool json = false;
} g;

class ExperimentError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct Experiment {
  scaleup::Mill mill;
  std::optional<scaleup::Uncertain> measured_time_h;
};

// Every key of an experiment file; anything else is refused by name.
const std::vector<std::string> kKeys = {
    "experiment.name",       "experiment.powder_mass_g", "experiment.time_h",      "experiment.time_error_h",
    "twin.dissipated_W",     "twin.dissipated_std_W",    "coating.per_ball_g",     "coating.per_ball_error_g",
    "coating.balls",         "coating.ball_diameter_mm", "coating.coated_vial_area_mm2"};

Experiment load_experiment(const std::string& path) {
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
  auto number = [&](const char* key, bool required) -> std::optional<double> {
    const auto node = t.at_path(key);
    if (!node) {
      if (required) throw ExperimentError(path + ": missing key '" + key + "'");
      return std::nullopt;
    }
    const auto v = node.value<double>();
    if (!v || !(node.is_integer() || node.is_floating_point()) || !std::isfinite(*v) || *v < 0)
      throw ExperimentError(path + ":" + std::to_string(node.node()->source().begin.line) + ": key '" + key +
                            "' must be a number >= 0");
    return *v;
  };
  Experiment e;
  e.mill.name = t.at_path("experiment.name").value_or(std::string(path));
  e.mill.powder_mass_g = *number("experiment.powder_mass_g", true);
  e.mill.dissipation_W = {*number("twin.dissipated_W", true), number("twin.dissipated_std_W", false).value_or(0)};
  if (const auto th = number("experiment.time_h", false))
    e.measured_time_h = scaleup::Uncertain{*th, number("experiment.time_error_h", false).value_or(0)};
  if (t.contains("coating")) {
    scaleup::Coating c;
    c.per_ball_g = {*number("coating.per_ball_g", true), number("coating.per_ball_error_g", false).value_or(0)};
    c.balls = static_cast<int>(*number("coating.balls", true));
    c.ball_diameter_m = *number("coating.ball_diameter_mm", true) * 1e-3;
    c.coated_vial_area_m2 = *number("coating.coated_vial_area_mm2", true) * 1e-6;
    e.mill.coating = c;
  }
  return e;
}

json uncertain(const scaleup::Uncertain& u) { return {{"value", u.value}, {"sigma", u.sigma}}; }

int run() {
  std::vector<Experiment> targets;
  Experiment ref;
  try {
    ref = load_experiment(g.reference);
    if (!ref.measured_time_h) throw ExperimentError(g.reference + ": the reference needs experiment.time_h (measured)");
    for (const auto& f : g.targets) targets.push_back(load_experiment(f));
  } catch (const ExperimentError& e) {
    std::fprintf(stderr, "milltwin scaleup: %s\n", e.what());
    return kExitUsage;
  }
  std::vector<scaleup::Mill> mills;
  for (const auto& t : targets) mills.push_back(t.mill);
  scaleup::ScaleUp result;
  try {
    result = scaleup::scale_up(ref.mill, *ref.measured_time_h, mills);
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "milltwin scaleup: %s\n", e.what());
    return kExitUsage;
  }

  if (g.json) {
    json out;
    out["reference"] = {{"name", ref.mill.name},
                        {"dissipated_W", uncertain(ref.mill.dissipation_W)},
                        {"powder_mass_g", ref.mill.powder_mass_g},
                        {"time_h", uncertain(*ref.measured_time_h)}};
    out["dose_Wh_per_g"] = uncertain(result.dose_Wh_per_g);
    out["dose_coating_Wh_per_g"] = result.dose_coating_Wh_per_g ? uncertain(*result.dose_coating_Wh_per_g) : json(nullptr);
    json preds = json::array();
    for (std::size_t i = 0; i < targets.size(); ++i) {
      const auto& p = result.predictions[i];
      preds.push_back({{"name", p.target},
                       {"dissipated_W", uncertain(targets[i].mill.dissipation_W)},
                       {"powder_mass_g", targets[i].mill.powder_mass_g},
                       {"predicted_time_h", uncertain(p.time_h)},
                       {"predicted_time_coating_h", p.time_coating_h ? uncertain(*p.time_coating_h) : json(nullptr)},
                       {"measured_time_h", targets[i].measured_time_h ? uncertain(*targets[i].measured_time_h) : json(nullptr)}});
    }
    out["targets"] = preds;
    std::cout << out.dump(2) << '\n';
    return kExitOk;
  }
  std::printf("reference %s: E_d %.4g ± %.2g W, %.4g g powder, %.3g ± %.2g h\n", ref.mill.name.c_str(),
              ref.mill.dissipation_W.value, ref.mill.dissipation_W.sigma, ref.mill.powder_mass_g,
              ref.measured_time_h->value, ref.measured_time_h->sigma);
  std::printf("  milling dose D_m  = %.4g ± %.2g W·h/g\n", result.dose_Wh_per_g.value, result.dose_Wh_per_g.sigma);
  if (result.dose_coating_Wh_per_g)
    std::printf("  coating dose D_m* = %.4g ± %.2g W·h/g (coated powder)\n", result.dose_coating_Wh_per_g->value,
                result.dose_coating_Wh_per_g->sigma);
  if (targets.empty()) return kExitOk;
  std::printf("\n%-28s %10s %10s %18s %18s %16s\n", "target", "E_d W", "powder g", "predicted h (D_m)",
              "predicted h (D_m*)", "measured h");
  for (std::size_t i = 0; i < targets.size(); ++i) {
    const auto& p = result.predictions[i];
    char pc[40] = "-", meas[40] = "-";
    if (p.time_coating_h) std::snprintf(pc, sizeof pc, "%.3g ± %.2g", p.time_coating_h->value, p.time_coating_h->sigma);
    if (targets[i].measured_time_h)
      std::snprintf(meas, sizeof meas, "%.3g ± %.2g", targets[i].measured_time_h->value, targets[i].measured_time_h->sigma);
    char pt[40];
    std::snprintf(pt, sizeof pt, "%.3g ± %.2g", p.time_h.value, p.time_h.sigma);
    std::printf("%-28s %10.4g %10.4g %18s %18s %16s\n", p.target.c_str(), targets[i].mill.dissipation_W.value,
                targets[i].mill.powder_mass_g, pt, pc, meas);
  }
  return kExitOk;
}

}  // namespace

void add_scaleup_command(CLI::App& app) {
  g.cmd = app.add_subcommand("scaleup",
                             "Milling dose of a reference experiment and predicted milling times for targets "
                             "(brief section 2; files: docs/scaleup.md)");
  g.cmd->add_option("--reference", g.reference, "experiment file of the reference (with its measured time)")
      ->required()
      ->check(CLI::ExistingFile);
  g.cmd->add_option("--target,TARGET", g.targets, "experiment files of the targets")->check(CLI::ExistingFile);
  g.cmd->add_flag("--json", g.json, "JSON on stdout");
}

std::optional<int> run_scaleup_if_parsed() {
  if (!g.cmd || !g.cmd->parsed()) return std::nullopt;
  return run();
}

}  // namespace milltwin::cli
