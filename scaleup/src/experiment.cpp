// The experiment reader of `milltwin scaleup` (experiment.hpp).
#include "milltwin/scaleup/experiment.hpp"


#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "milltwin/config/config.hpp"

namespace milltwin::scaleup {


namespace {

// The E_d source of an experiment, resolved: the figures and what the twin tells of the mill.
struct Dissipation {
  std::optional<int> twin_balls;
  std::optional<double> twin_area_m2, twin_powder_g;
};

// twin.config: the mill file (relative to the experiment) run as an ensemble by run_twin.
Result<Dissipation> from_twin_run(config::Reader& r, Experiment& e, const std::string& mill_file,
                                  const std::string& power, const TwinRunner& run_twin) {
  const std::vector<std::string> sets = r.opt_str_array("twin.set").value_or(std::vector<std::string>{});
  const int seeds = static_cast<int>(r.integer("twin.seeds", 1, 1, 1000));
  const double target_sem = r.num("twin.target_sem", 0, 0, 1, false, false);
  const int max_seeds = static_cast<int>(r.integer("twin.max_seeds", 16, 1, 1000));
  if (!r.ok()) return Error{r.joined()};
  auto c = twin::load_config(mill_file, sets);
  if (!c) return Error{r.file + ": twin.config: " + c.error()};
  auto f = run_twin(TwinRequest{r.file, *c, sets, seeds, target_sem, max_seeds});
  if (!f) return Error{f.error()};
  const twin::EnsembleStat& m = power == "screened" ? f->screened_W : f->dissipated_W;
  // the standard error of the mean, not the window std: the between-seed one where larger
  e.mill.dissipation_W = {m.mean, m.quoted_sem()};
  e.seeds = f->seeds;
  e.converged = f->converged;
  e.sigma_is = m.quoted_sem_is_seeds() ? "seed_sem" : "sem";
  e.e_d_from = "twin run " + c->source + (power == "screened" ? " (screened)" : "") + ", " +
               std::to_string(f->seeds) + " seed(s), ± " + (e.sigma_is == "seed_sem" ? "sem between seeds" : "sem") +
               (f->target_sem > 0 ? (f->converged ? ", converged" : ", NOT converged") : "");
  return Dissipation{f->balls, twin::coated_vial_area_m2(*c), c->powder_mass_g};
}

// twin.result: a `milltwin dem run --json` output (one run or an ensemble).
Result<Dissipation> from_twin_result(config::Reader& r, Experiment& e, const std::string& res, const std::string& power) {
  std::ifstream in(res);
  if (!in) return Error{r.where("twin.result", r.get("twin.result")) + ": " + res + ": cannot open"};
  Dissipation d;
  try {
    const nlohmann::json j = nlohmann::json::parse(in);
    if (j.contains("ensemble")) {  // an ensemble's mean and its standard error
      const auto& en = j.at("ensemble");
      const auto& m = en.at(power == "screened" ? "screened_W" : "dissipated_W");
      const bool seeds_sem = m.value("quoted_sem_is", std::string("windows")) == "seeds";
      e.mill.dissipation_W = {m.at("mean").get<double>(), m.at(seeds_sem ? "quoted_sem" : "sem").get<double>()};
      e.sigma_is = seeds_sem ? "seed_sem" : "sem";
      e.seeds = en.at("seeds").get<int>();
      e.converged = en.at("converged").get<bool>();
    } else {
      const auto& m = j.at(power == "screened" ? "screened_W" : "dissipated_W");
      e.mill.dissipation_W = {m.at("mean").get<double>(), m.at("std").get<double>()};
      e.sigma_is = "std";
      e.seeds = 1;
    }
    d.twin_balls = j.at("balls").get<int>();
    if (j.contains("powder_mass_g")) d.twin_powder_g = j.at("powder_mass_g").get<double>();
  } catch (const std::exception& x) {
    return Error{r.file + ": twin.result: " + res + ": not a `milltwin dem run --json` output (" + x.what() + ")"};
  }
  e.e_d_from = "twin result " + res + (power == "screened" ? " (screened)" : "") +
               (e.sigma_is != "std" ? ", " + std::to_string(e.seeds) + " seed(s), ± " + e.sigma_is +
                                          (e.converged ? ", converged" : ", NOT converged")
                                    : ", one run, ± window std");
  return d;
}

}  // namespace

Result<Experiment> load_experiment(const std::string& path, const TwinRunner& run_twin) {
  auto parsed = config::parse_file(path);
  if (!parsed) return Error{parsed.error()};
  const toml::table& t = *parsed;
  config::Reader r(path, t);
  // Every value of an experiment file is a finite number >= 0.
  auto number = [&](const char* key, bool required = false) {
    return r.opt_num(key, 0, HUGE_VAL, false, true, required);
  };
  const std::filesystem::path dir = std::filesystem::path(path).parent_path();
  auto relative = [&](const std::string& p) {
    const std::filesystem::path q(p);
    return (q.is_absolute() ? q : dir / q).lexically_normal().string();
  };

  // Everything but the twin first, so that a bad file is refused before a twin runs.
  Experiment e;
  e.path = path;
  e.mill.name = r.opt_str("experiment.name").value_or(path);
  const auto time_h = number("experiment.time_h");
  const auto time_error_h = number("experiment.time_error_h");
  if (time_h) e.measured_time_h = Uncertain{*time_h, time_error_h.value_or(0)};
  const auto powder_mass_g = number("experiment.powder_mass_g");
  const std::string power = r.str("twin.power", "dissipated", {"dissipated", "screened"});
  const auto given_W = number("twin.dissipated_W"), given_std_W = number("twin.dissipated_std_W");
  const auto mill_file = r.opt_str("twin.config"), result_file = r.opt_str("twin.result");
  if (const toml::node* s = r.get("twin.set"); s && !t.at_path("twin.config")) r.fail("twin.set", s, "needs twin.config");
  const bool coated = t.contains("coating");
  const auto per_ball_g = number("coating.per_ball_g", coated), per_ball_error_g = number("coating.per_ball_error_g");
  const auto coating_balls = number("coating.balls"), ball_diameter_mm = number("coating.ball_diameter_mm", coated);
  const auto coated_area_mm2 = number("coating.coated_vial_area_mm2");
  r.known.insert({"twin.seeds", "twin.target_sem", "twin.max_seeds"});  // read with twin.config, below
  r.skipped.insert("runqueue");  // where the twin's seeds run: the caller's (runqueue::load_settings)
  r.check_unknown();
  const int sources = (t.at_path("twin.dissipated_W") ? 1 : 0) + (t.at_path("twin.config") ? 1 : 0) +
                      (t.at_path("twin.result") ? 1 : 0);
  if (sources != 1)
    r.errors.push_back(path + ": [twin] needs exactly one of dissipated_W (a value), config (a mill file to run) "
                              "or result (a `milltwin dem run --json` output)");
  if (!r.ok()) return Error{r.joined()};

  // E_d: given in the file, read from a `dem run --json` result, or from running the twin.
  Dissipation d;
  if (given_W) {
    e.mill.dissipation_W = {*given_W, given_std_W.value_or(0)};
    e.e_d_from = "file (± as given)";
  } else {
    auto got = mill_file ? from_twin_run(r, e, relative(*mill_file), power, run_twin)
                         : from_twin_result(r, e, relative(*result_file), power);
    if (!got) return Error{got.error()};
    d = *got;
  }
  if (powder_mass_g) e.mill.powder_mass_g = *powder_mass_g;
  else if (d.twin_powder_g) e.mill.powder_mass_g = *d.twin_powder_g;
  else r.missing("experiment.powder_mass_g");
  if (r.ok() && !(e.mill.powder_mass_g > 0))
    r.errors.push_back(path + ": the powder mass must be > 0 (experiment.powder_mass_g)");
  if (coated) {
    Coating c;
    c.per_ball_g = {per_ball_g.value_or(0), per_ball_error_g.value_or(0)};
    if (coating_balls) c.balls = static_cast<int>(*coating_balls);
    else if (d.twin_balls) c.balls = *d.twin_balls;
    else r.missing("coating.balls");
    c.ball_diameter_m = ball_diameter_mm.value_or(0) * 1e-3;
    if (coated_area_mm2) c.coated_vial_area_m2 = *coated_area_mm2 * 1e-6;
    else if (d.twin_area_m2) c.coated_vial_area_m2 = *d.twin_area_m2;
    else r.missing("coating.coated_vial_area_mm2");
    e.mill.coating = c;
  }
  if (!r.ok()) return Error{r.joined()};
  return e;
}

Result<std::vector<std::string>> expand_experiment_paths(const std::vector<std::string>& args,
                                                         const std::string& reference) {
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
      if (files.empty()) return Error{a + ": no experiment files (*.toml) in this folder"};
      for (const auto& f : files)
        if (!same(f)) out.push_back(f);
    } else if (!same(a)) {
      out.push_back(a);
    }
  }
  return out;
}

}  // namespace milltwin::scaleup
