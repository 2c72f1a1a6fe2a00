// Experiment files (TOML, docs/scaleup.md) -> milltwin::scaleup -> table or JSON.
#include "scaleup_cmd.hpp"

#include <toml++/toml.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <map>

#include "commands.hpp"
#include "dem_cmd.hpp"
#include "milltwin/scaleup/scaleup.hpp"

namespace milltwin::cli {

namespace {

using json = nlohmann::ordered_json;

struct Options {
  CLI::App* cmd = nullptr;
  std::string reference;
  std::vector<std::string> targets;
  bool json = false;
  bool cross = false;
  int threads = 0;
} g;

class ExperimentError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct Experiment {
  std::string path;
  scaleup::Mill mill;
  std::optional<scaleup::Uncertain> measured_time_h;
  std::string e_d_from;  // where E_d came from: "file", "twin result FILE" or "twin run CONFIG"
  // what E_d's ± is: "sem" (standard error of the mean: twin runs, ensemble results),
  // "std" (a run's window std: a one-seed result file), "given" (the file's value)
  std::string sigma_is = "given";
  int seeds = 0;           // twin seeds behind E_d (0: not known)
  bool converged = false;  // the ensemble met its target_sem
};

// Every key of an experiment file; anything else is refused by name.
const std::vector<std::string> kKeys = {
    "experiment.name",       "experiment.powder_mass_g", "experiment.time_h",      "experiment.time_error_h",
    "twin.dissipated_W",     "twin.dissipated_std_W",    "twin.config",            "twin.set",
    "twin.result",           "twin.power",               "coating.per_ball_g",     "coating.per_ball_error_g",
    "coating.balls",         "coating.ball_diameter_mm", "coating.coated_vial_area_mm2",
    "twin.seeds",            "twin.target_sem",          "twin.max_seeds"};

// What scaleup needs of a twin ensemble: E_d and screened E_d (mean, sem over all windows
// of all seeds), the seeds and whether the target was met, the ball count.
struct TwinFigures {
  twin::EnsembleStat dissipated_W, screened_W;
  int seeds = 0, balls = 0;
  bool converged = false;
  double target_sem = 0, wall_s = 0;
  std::string ended_by;
};

// The twin runs of this invocation, by config path, overrides and ensemble (a config
// shared by two experiments runs once).
std::map<std::string, TwinFigures>& twin_runs() {
  static std::map<std::string, TwinFigures> runs;
  return runs;
}

// A finished ensemble's figures are cached beside the settled states, by a fingerprint of
// the mill file's text, its overrides, the ensemble's settings and the settled state's
// fingerprint (which carries the engine revision): the same request reuses them.
std::string ensemble_cache_path(const twin::MillConfig& c, const std::vector<std::string>& sets, int seeds,
                                double target_sem, int max_seeds) {
  std::ifstream in(c.source, std::ios::binary);
  std::string text((std::istreambuf_iterator<char>(in)), {});
  char head[160];
  std::snprintf(head, sizeof head, "\n%d\n%.17g\n%d\n%016llx\n", seeds, target_sem, max_seeds,
                static_cast<unsigned long long>(c.settle_fingerprint()));
  text += head;
  // the twin's own revision: bumped when a mill file's meaning changes without its text
  // (2: impeller.lateral_model defaults to free_clearance; the sideways mass follows the inertia label)
  text += "twin-results 2\n";
  for (const auto& s : sets) text += s + "\n";
  std::uint64_t h = 1469598103934665603ull;  // FNV-1a
  for (unsigned char ch : text) h = (h ^ ch) * 1099511628211ull;
  char name[64];
  std::snprintf(name, sizeof name, "ensemble-%016llx.json", static_cast<unsigned long long>(h));
  return (std::filesystem::path(default_restart_path(c)).parent_path() / name).string();
}

nlohmann::json stat_json(const twin::EnsembleStat& s) {
  return {{"mean", s.mean}, {"sem", s.sem}, {"windows", s.windows}, {"per_seed", s.per_seed}};
}
twin::EnsembleStat stat_of(const nlohmann::json& j) {
  twin::EnsembleStat s;
  s.mean = j.at("mean").get<double>();
  s.sem = j.at("sem").get<double>();
  s.windows = j.at("windows").get<int>();
  s.per_seed = j.at("per_seed").get<std::vector<double>>();
  return s;
}

const TwinFigures& run_twin_for(const std::string& exp_path, const twin::MillConfig& c,
                                const std::vector<std::string>& sets, int seeds, double target_sem, int max_seeds) {
  std::string key = c.source;
  for (const auto& s : sets) key += "\n" + s;
  key += "\n" + std::to_string(seeds) + " " + std::to_string(target_sem) + " " + std::to_string(max_seeds);
  auto it = twin_runs().find(key);
  if (it != twin_runs().end()) return it->second;
  const std::string cache = ensemble_cache_path(c, sets, seeds, target_sem, max_seeds);
  TwinFigures f;
  bool cached = false;
  if (std::ifstream in(cache); in) {
    try {
      const auto j = nlohmann::json::parse(in);
      f.dissipated_W = stat_of(j.at("dissipated_W"));
      f.screened_W = stat_of(j.at("screened_W"));
      f.seeds = j.at("seeds").get<int>();
      f.balls = j.at("balls").get<int>();
      f.converged = j.at("converged").get<bool>();
      f.target_sem = j.at("target_sem").get<double>();
      f.ended_by = j.at("ended_by").get<std::string>();
      f.wall_s = j.at("wall_s").get<double>();
      cached = true;
    } catch (const std::exception&) {
      cached = false;  // not ours or truncated: run again
    }
  }
  if (!cached) {
    twin::RunOptions o;
    o.threads = g.threads;
    auto eo = ensemble_options(o, seeds, target_sem, max_seeds, 0, true);
    const auto bar = ensemble_progress("twin " + c.name, eo);
    std::fprintf(stderr, "scaleup: %s: running the twin %s (%d balls, %s)\n", exp_path.c_str(), c.source.c_str(),
                 c.ball_count(),
                 target_sem > 0 ? ("seeds until a relative sem of " + std::to_string(target_sem)).c_str()
                                : (std::to_string(seeds) + " seed(s)").c_str());
    auto e = twin::run_ensemble(c, eo);
    bar->finish();
    if (!e) throw ExperimentError(exp_path + ": twin.config: " + e.error());
    f.dissipated_W = e->dissipated_W;
    f.screened_W = e->screened_W;
    f.seeds = e->seeds;
    f.balls = e->runs.front().balls;
    f.converged = e->converged;
    f.target_sem = e->target_sem;
    f.ended_by = e->ended_by;
    f.wall_s = e->wall_s;
    std::error_code ec;
    std::filesystem::create_directories(std::filesystem::path(cache).parent_path(), ec);
    if (std::ofstream out(cache); out)
      out << nlohmann::json{{"dissipated_W", stat_json(f.dissipated_W)}, {"screened_W", stat_json(f.screened_W)},
                            {"seeds", f.seeds}, {"balls", f.balls}, {"converged", f.converged},
                            {"target_sem", f.target_sem}, {"ended_by", f.ended_by}, {"wall_s", f.wall_s},
                            {"config", c.source}, {"set", sets}}
                 .dump(2)
          << '\n';
  }
  std::fprintf(stderr,
               "scaleup: %s: dissipated %.4g ± %.2g W, screened %.4g ± %.2g W (± standard error of the mean over %d "
               "windows of %d seed(s); %s; %.1f s wall%s)\n",
               c.name.c_str(), f.dissipated_W.mean, f.dissipated_W.sem, f.screened_W.mean, f.screened_W.sem,
               f.dissipated_W.windows, f.seeds,
               f.target_sem > 0 ? (f.converged ? "converged" : "NOT converged") : "no target set", f.wall_s,
               cached ? ", cached result reused" : "");
  return twin_runs().emplace(key, f).first->second;
}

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
    e.measured_time_h = scaleup::Uncertain{*th, number("experiment.time_error_h", false).value_or(0)};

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
    const TwinFigures& r = run_twin_for(path, *c, sets, seeds, target_sem, max_seeds);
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
    scaleup::Coating c;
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

json uncertain(const scaleup::Uncertain& u) { return {{"value", u.value}, {"sigma", u.sigma}}; }
std::string pm(const scaleup::Uncertain& u) {
  char b[48];
  std::snprintf(b, sizeof b, "%.3g ± %.2g", u.value, u.sigma);
  return b;
}

// Targets may name folders: their *.toml files, sorted, the reference's own file left out.
std::vector<std::string> expand(const std::vector<std::string>& args, const std::string& reference) {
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

// The predicted times of one target, as both the reference table and the cross table give them.
json predicted_json(const scaleup::Prediction& p) {
  return {{"predicted_time_h", uncertain(p.time_h)},
          {"predicted_time_coating_h", p.time_coating_h ? uncertain(*p.time_coating_h) : json(nullptr)}};
}

json experiment_json(const Experiment& e) {
  return {{"name", e.mill.name},
          {"file", e.path},
          {"dissipated_W", uncertain(e.mill.dissipation_W)},
          {"dissipated_from", e.e_d_from},
          {"dissipated_sigma_is", e.sigma_is},
          {"seeds", e.seeds},
          {"converged", e.converged},
          {"powder_mass_g", e.mill.powder_mass_g},
          {"coated_mass_g", e.mill.coating ? uncertain(scaleup::coated_mass_g(*e.mill.coating)) : json(nullptr)},
          {"measured_time_h", e.measured_time_h ? uncertain(*e.measured_time_h) : json(nullptr)}};
}

// Every experiment with a measured time as the reference in turn: the cross-mill table.
int run_cross(const std::vector<Experiment>& all) {
  std::vector<const Experiment*> refs;
  for (const auto& e : all)
    if (e.measured_time_h) refs.push_back(&e);
  if (refs.empty()) {
    std::fprintf(stderr, "milltwin scaleup: --cross needs experiments with experiment.time_h\n");
    return kExitUsage;
  }
  std::vector<scaleup::Mill> mills;
  for (const auto& e : all) mills.push_back(e.mill);
  std::vector<scaleup::ScaleUp> rows;
  for (const Experiment* r : refs) rows.push_back(scaleup::scale_up(r->mill, *r->measured_time_h, mills));
  if (g.json) {
    json out;
    out["experiments"] = json::array();
    for (const auto& e : all) out["experiments"].push_back(experiment_json(e));
    out["references"] = json::array();
    for (std::size_t i = 0; i < refs.size(); ++i) {
      json preds = json::array();
      for (std::size_t k = 0; k < all.size(); ++k) {
        const auto& p = rows[i].predictions[k];
        json row = {{"name", p.target}};
        row.update(predicted_json(p));
        preds.push_back(row);
      }
      out["references"].push_back(
          {{"name", refs[i]->mill.name},
           {"dose_Wh_per_g", uncertain(rows[i].dose_Wh_per_g)},
           {"dose_coating_Wh_per_g",
            rows[i].dose_coating_Wh_per_g ? uncertain(*rows[i].dose_coating_Wh_per_g) : json(nullptr)},
           {"predictions", preds}});
    }
    std::cout << out.dump(2) << '\n';
    return kExitOk;
  }
  std::printf("%-26s %16s %9s %16s %16s %16s  %s\n", "experiment", "E_d W", "powder g", "D_m W·h/g", "D_m* W·h/g",
              "measured h", "E_d from");
  for (std::size_t i = 0; i < all.size(); ++i) {
    const Experiment& e = all[i];
    std::string d = "-", dc = "-";
    for (std::size_t k = 0; k < refs.size(); ++k)
      if (refs[k] == &e) {
        d = pm(rows[k].dose_Wh_per_g);
        if (rows[k].dose_coating_Wh_per_g) dc = pm(*rows[k].dose_coating_Wh_per_g);
      }
    std::printf("%-26s %16s %9.4g %16s %16s %16s  %s\n", e.mill.name.c_str(), pm(e.mill.dissipation_W).c_str(),
                e.mill.powder_mass_g, d.c_str(), dc.c_str(), e.measured_time_h ? pm(*e.measured_time_h).c_str() : "-",
                e.e_d_from.c_str());
  }
  for (int variant = 0; variant < 2; ++variant) {
    if (variant == 1 && !rows[0].dose_coating_Wh_per_g) break;
    std::printf("\npredicted time, h, by %s (row: reference; column: target)\n",
                variant == 0 ? "the milling dose D_m" : "the coating dose D_m*");
    std::printf("%-26s", "reference \\ target");
    for (const auto& e : all) std::printf(" %18.18s", std::filesystem::path(e.path).stem().string().c_str());
    std::printf("\n");
    for (std::size_t i = 0; i < refs.size(); ++i) {
      std::printf("%-26s", refs[i]->mill.name.c_str());
      for (std::size_t k = 0; k < all.size(); ++k) {
        const auto& p = rows[i].predictions[k];
        const std::string cell =
            variant == 0 ? pm(p.time_h) : (p.time_coating_h ? pm(*p.time_coating_h) : std::string("-"));
        std::printf(" %18s", cell.c_str());
      }
      std::printf("\n");
    }
    std::printf("%-26s", "measured");
    for (const auto& e : all) std::printf(" %18s", e.measured_time_h ? pm(*e.measured_time_h).c_str() : "-");
    std::printf("\n");
  }
  return kExitOk;
}

int run() {
  std::vector<Experiment> targets;
  Experiment ref;
  try {
    if (g.reference.empty() && !g.cross) throw ExperimentError("--reference is required (or --cross)");
    const std::vector<std::string> target_files = expand(g.targets, g.cross ? std::string() : g.reference);
    if (g.cross) {
      std::vector<std::string> files = target_files;
      if (!g.reference.empty()) files.insert(files.begin(), g.reference);
      if (files.empty()) throw ExperimentError("--cross needs experiment files or folders");
      std::vector<Experiment> all;
      for (const auto& f : files) all.push_back(load_experiment(f));
      return run_cross(all);
    }
    ref = load_experiment(g.reference);
    if (!ref.measured_time_h) throw ExperimentError(g.reference + ": the reference needs experiment.time_h (measured)");
    for (const auto& f : target_files) targets.push_back(load_experiment(f));
  } catch (const ExperimentError& e) {
    std::fprintf(stderr, "milltwin scaleup: %s\n", e.what());
    return kExitUsage;
  } catch (const std::invalid_argument& e) {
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
                        {"dissipated_from", ref.e_d_from},
                        {"powder_mass_g", ref.mill.powder_mass_g},
                        {"time_h", uncertain(*ref.measured_time_h)}};
    out["dose_Wh_per_g"] = uncertain(result.dose_Wh_per_g);
    out["dose_coating_Wh_per_g"] = result.dose_coating_Wh_per_g ? uncertain(*result.dose_coating_Wh_per_g) : json(nullptr);
    json preds = json::array();
    for (std::size_t i = 0; i < targets.size(); ++i) {
      const auto& p = result.predictions[i];
      json row = {{"name", p.target},
                  {"dissipated_W", uncertain(targets[i].mill.dissipation_W)},
                  {"dissipated_from", targets[i].e_d_from},
                  {"powder_mass_g", targets[i].mill.powder_mass_g}};
      row.update(predicted_json(p));
      row["measured_time_h"] = targets[i].measured_time_h ? uncertain(*targets[i].measured_time_h) : json(nullptr);
      preds.push_back(row);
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
                             "(docs/science.md §2; files: docs/scaleup.md)");
  g.cmd->add_option("--reference", g.reference, "experiment file of the reference (with its measured time)")
      ->check(CLI::ExistingFile);
  g.cmd->add_option("--target,TARGET", g.targets, "experiment files of the targets, or folders of them (*.toml)")
      ->check(CLI::ExistingPath);
  g.cmd->add_flag("--cross", g.cross,
                  "every experiment with a measured time as the reference in turn: the cross-mill table");
  g.cmd->add_option("--threads", g.threads, "OpenMP threads for twin runs (0: default)");
  g.cmd->add_flag("--json", g.json, "JSON on stdout");
}

std::optional<int> run_scaleup_if_parsed() {
  if (!g.cmd || !g.cmd->parsed()) return std::nullopt;
  return run();
}

}  // namespace milltwin::cli
