// `milltwin scaleup`: experiment files (milltwin::scaleup_experiment) -> milltwin::scaleup ->
// table or JSON; the twin runs experiments ask for, cached beside the settled states.
#include "command.hpp"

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
#include "queue_cmd.hpp"
#include "milltwin/scaleup/dose_models.hpp"
#include "milltwin/scaleup/experiment.hpp"
#include "milltwin/scaleup/scaleup.hpp"
#include "milltwin/base/fnv1a.hpp"

namespace milltwin::cli {

namespace {

using json = nlohmann::ordered_json;

// The flags of `milltwin scaleup`, and the twin runs of this invocation by config path,
// overrides and ensemble (a config shared by two experiments runs once).
struct ScaleupFlags {
  std::string reference;
  std::vector<std::string> targets;
  bool json = false;
  bool cross = false;
  int threads = 0;
  std::vector<std::string> dose_models;   // --dose-model (names or "all"); empty: screened and coating
  std::string normalisation = "per-jar";  // --normalisation
  std::vector<std::string> sets;          // --set, added to every twin's overrides
  int mc_draws = 2000;                    // --mc-draws: the leave-one-out's uncertainty
  QueueFlags queue;  // the twins as run-queue jobs (queue_cmd.hpp)
  std::map<std::string, scaleup::TwinFigures> twin_runs;
};

using scaleup::Experiment;
using scaleup::TwinFigures;

// A finished ensemble's figures are cached beside the settled states, by a fingerprint of
// the mill file's text, its overrides, the ensemble's settings and the settled state's
// fingerprint (which carries the engine revision): the same request reuses them.
std::string ensemble_cache_path(const twin::MillConfig& c, const std::vector<std::string>& sets, int seeds,
                                double target_sem, int max_seeds, bool target_screened) {
  std::ifstream in(c.source, std::ios::binary);
  std::string text((std::istreambuf_iterator<char>(in)), {});
  char head[160];
  std::snprintf(head, sizeof head, "\n%d\n%.17g\n%d\n%016llx\n", seeds, target_sem, max_seeds,
                static_cast<unsigned long long>(c.settle_fingerprint()));
  text += head;
  // the twin's own revision: bumped when a mill file's meaning changes without its text
  // (2: impeller.lateral_model defaults to free_clearance; the sideways mass follows the inertia label;
  // 3: target_sem is asked of the larger of the pooled and the between-seed standard error;
  // 4: the figures carry the plastic power, the event-energy spectrum and the jars;
  // 5: an ensemble with a target is the shortest run of seeds, at least two, that meets it)
  text += "twin-results 5\n";
  if (target_screened) text += "target screened_W\n";
  for (const auto& s : sets) text += s + "\n";
  Fnv1a h;
  h.text(text);
  char name[64];
  std::snprintf(name, sizeof name, "ensemble-%016llx.json", static_cast<unsigned long long>(h.value));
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

Result<TwinFigures> run_twin_for(ScaleupFlags& g, const scaleup::TwinRequest& q) {
  const std::string& exp_path = q.experiment_path;
  const twin::MillConfig& c = q.config;
  const std::vector<std::string>& sets = q.sets;
  const int seeds = q.seeds, max_seeds = q.max_seeds;
  const double target_sem = q.target_sem;
  std::string key = c.source;
  for (const auto& s : sets) key += "\n" + s;
  key += "\n" + std::to_string(seeds) + " " + std::to_string(target_sem) + " " + std::to_string(max_seeds) +
         (q.target_screened ? " screened" : "");
  auto it = g.twin_runs.find(key);
  if (it != g.twin_runs.end()) return it->second;
  const std::string cache = ensemble_cache_path(c, sets, seeds, target_sem, max_seeds, q.target_screened);
  TwinFigures f;
  bool cached = false;
  if (std::ifstream in(cache); in) {
    try {
      const auto j = nlohmann::json::parse(in);
      f.dissipated_W = stat_of(j.at("dissipated_W"));
      f.screened_W = stat_of(j.at("screened_W"));
      f.plastic_W = stat_of(j.at("plastic_W"));
      f.spectrum.edges_J = j.at("spectrum").at("edges_J").get<std::vector<double>>();
      f.spectrum.per_seed_W = j.at("spectrum").at("per_seed_W").get<std::vector<std::vector<double>>>();
      f.jars = j.at("jars").get<int>();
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
    eo.target_screened = q.target_screened;
    const auto bar = ensemble_progress("twin " + c.name, eo);
    std::fprintf(stderr, "scaleup: %s: running the twin %s (%d balls, %s)\n", exp_path.c_str(), c.source.c_str(),
                 c.ball_count(),
                 target_sem > 0 ? ("seeds until a relative sem of " + std::to_string(target_sem) +
                                   (q.target_screened ? " on the screened power" : " on E_d"))
                                      .c_str()
                                : (std::to_string(seeds) + " seed(s)").c_str());
    QueueFlags queue = g.queue;
    queue.settings_file = exp_path;  // the experiment file's [runqueue] table, under --queue-config and the flags
    auto e = run_ensemble_via(c.source, sets, c, eo, queue, "twin " + c.name);
    bar->finish();
    if (!e) return Error{exp_path + ": twin.config: " + e.error()};
    f.dissipated_W = e->dissipated_W;
    f.screened_W = e->screened_W;
    f.plastic_W = e->plastic_W;
    f.spectrum = scaleup::spectrum_of_runs(e->runs);
    f.jars = e->runs.front().jars;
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
                            {"plastic_W", stat_json(f.plastic_W)},
                            {"spectrum", {{"edges_J", f.spectrum.edges_J}, {"per_seed_W", f.spectrum.per_seed_W}}},
                            {"jars", f.jars}, {"target_power", q.target_screened ? "screened_W" : "dissipated_W"},
                            {"seeds", f.seeds}, {"balls", f.balls}, {"converged", f.converged},
                            {"target_sem", f.target_sem}, {"ended_by", f.ended_by}, {"wall_s", f.wall_s},
                            {"config", c.source}, {"set", sets}}
                 .dump(2)
          << '\n';
  }
  std::fprintf(stderr,
               "scaleup: %s: dissipated %.4g ± %.2g W, screened %.4g ± %.2g W (± standard error of the mean, the larger of the pooled one over %d "
               "windows and the between-seed one of %d seed(s); %s; %.1f s wall%s)\n",
               c.name.c_str(), f.dissipated_W.mean, f.dissipated_W.quoted_sem(), f.screened_W.mean, f.screened_W.quoted_sem(),
               f.dissipated_W.windows, f.seeds,
               f.target_sem > 0 ? (f.converged ? "converged" : "NOT converged") : "no target set", f.wall_s,
               cached ? ", cached result reused" : "");
  return g.twin_runs.emplace(key, f).first->second;
}


json uncertain(const scaleup::Uncertain& u) { return {{"value", u.value}, {"sigma", u.sigma}}; }
std::string pm(const scaleup::Uncertain& u) {
  char b[48];
  std::snprintf(b, sizeof b, "%.3g ± %.2g", u.value, u.sigma);
  return b;
}


// A recipe's steps: name, E_d, time (given, or predicted for a target's last step), share
// of the dose; and the step that dominates (1-based, with its name).
json steps_json(const Experiment& e, const std::vector<double>& share, std::size_t dominant,
                const std::optional<scaleup::Uncertain>& predicted_last_h) {
  json steps = json::array();
  for (std::size_t i = 0; i < e.mill.steps.size(); ++i) {
    const auto& st = e.mill.steps[i];
    const bool predicted = i + 1 == e.mill.steps.size() && predicted_last_h;
    steps.push_back({{"step", i + 1},
                     {"name", st.name},
                     {"dissipated_W", uncertain(st.dissipation_W)},
                     {"dissipated_from", e.step_e_d_from[i]},
                     {"time_h", predicted ? uncertain(*predicted_last_h)
                                          : st.time_h ? uncertain(*st.time_h) : json(nullptr)},
                     {"time_predicted", predicted},
                     {"dose_share", i < share.size() ? json(share[i]) : json(nullptr)}});
  }
  return {{"steps", steps},
          {"dominant_step", {{"step", dominant + 1}, {"name", e.mill.steps[dominant].name}, {"dose_share", share[dominant]}}}};
}

// "step 2 (attritor 400 rpm) dominates: 64.2 % of the dose"
std::string dominant_text(const Experiment& e, const std::vector<double>& share, std::size_t dominant) {
  char b[64];
  std::snprintf(b, sizeof b, " dominates: %.1f %% of the dose", 100 * share[dominant]);
  const std::string& name = e.mill.steps[dominant].name;
  return "step " + std::to_string(dominant + 1) + (name.empty() ? "" : " (" + name + ")") + b;
}

// The predicted times of one target, as both the reference table and the cross table give them.
// A target in steps: predicted_time_h is its last step's time (in that step's mill), with
// its total and the steps' shares beside it.
json predicted_json(const scaleup::Prediction& p, const Experiment& target) {
  json out = {{"predicted_time_h", uncertain(p.time_h)},
              {"predicted_time_coating_h", p.time_coating_h ? uncertain(*p.time_coating_h) : json(nullptr)}};
  if (p.recipe) {
    out["predicted_total_time_h"] = uncertain(p.recipe->total_time_h);
    out.update(steps_json(target, p.recipe->share, p.recipe->dominant, p.recipe->last_step_time_h));
  }
  return out;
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
          {"measured_time_h", e.measured_time_h ? uncertain(*e.measured_time_h) : json(nullptr)},
          {"powers",
           {{"dissipated_W", uncertain(e.powers.dissipated_W)},
            {"screened_W", uncertain(e.powers.screened_W)},
            {"plastic_W", e.powers.plastic_W ? uncertain(*e.powers.plastic_W) : json(nullptr)},
            {"plastic_twin_dissipated_W",
             e.powers.plastic_twin_dissipated_W ? uncertain(*e.powers.plastic_twin_dissipated_W) : json(nullptr)},
            {"plastic_twin_screened_W",
             e.powers.plastic_twin_screened_W ? uncertain(*e.powers.plastic_twin_screened_W) : json(nullptr)},
            {"plastic_seeds", e.powers.plastic_seeds},
            {"plastic_converged", e.powers.plastic_converged},
            {"jars", e.powers.jars}}},
          {"contact", e.powers.contact},
          {"plastic_contact", e.powers.plastic_contact},
          {"source_dissipated_W", e.source_dissipated_W ? json(*e.source_dissipated_W) : json(nullptr)},
          {"twin_over_source", e.source_dissipated_W && *e.source_dissipated_W > 0
                                   ? json(e.mill.dissipation_W.value / *e.source_dissipated_W)
                                   : json(nullptr)}};
}

// --dose-model: names (CLI11 splits a comma-separated list) or "all"; none given: screened and coating.
Result<std::vector<scaleup::DoseModel>> chosen_dose_models(const std::vector<std::string>& given) {
  std::vector<scaleup::DoseModel> out;
  auto add = [&](scaleup::DoseModel m) {
    if (std::find(out.begin(), out.end(), m) == out.end()) out.push_back(m);
  };
  for (const auto& name : given) {
    if (name == "all") {
      for (auto m : scaleup::all_dose_models()) add(m);
    } else if (const auto m = scaleup::parse_dose_model(name)) {
      add(*m);
    } else {
      return Error{"--dose-model: \"" + name + "\" is not a dose model (dissipated, screened, coating, plastic, spectrum, all)"};
    }
  }
  if (out.empty()) out = {scaleup::DoseModel::screened, scaleup::DoseModel::coating};
  return out;
}

// One dose model's leave-one-out, or why it could not be made.
struct DoseModelLoo {
  scaleup::DoseModel model;
  std::optional<scaleup::LooResult> result;
  std::string error;
  std::vector<std::string> left_out;
};
DoseModelLoo dose_model_loo(const std::vector<Experiment>& all, scaleup::DoseModel m, scaleup::Normalisation n,
                            int draws) {
  DoseModelLoo out{m, std::nullopt, "", {}};
  const auto cases = scaleup::dose_model_cases(all, m, n);
  out.left_out = cases.left_out;
  try {
    out.result = scaleup::leave_one_out(cases.input, draws);
  } catch (const std::invalid_argument& e) {
    out.error = e.what();
  }
  return out;
}

json loo_json(const DoseModelLoo& d) {
  json j = {{"name", scaleup::dose_model_name(d.model)}};
  if (!d.result) {
    j["error"] = d.error;
    j["left_out"] = d.left_out;
    return j;
  }
  const auto& r = *d.result;
  j["loo_worst_error"] = r.worst_error.value;
  j["loo_worst_error_sigma"] = r.worst_error.sigma;
  j["loo_rms_log_error"] = r.rms_log_error.value;
  j["loo_rms_log_error_sigma"] = r.rms_log_error.sigma;
  j["dose_Wh_per_g"] = uncertain(r.dose_Wh_per_g);
  if (d.model == scaleup::DoseModel::spectrum) j["threshold_J"] = r.threshold_J;
  json per = json::array();
  for (const auto& c : r.per_experiment) {
    json row = {{"name", c.name},         {"predicted_h", c.predicted_h.value}, {"predicted_h_sigma", c.predicted_h.sigma},
                {"measured_h", c.measured_h.value}, {"measured_h_sigma", c.measured_h.sigma}, {"ratio", c.ratio.value},
                {"ratio_sigma", c.ratio.sigma}};
    if (d.model == scaleup::DoseModel::spectrum) row["threshold_J"] = c.threshold_J;
    per.push_back(row);
  }
  j["per_experiment"] = per;
  j["left_out"] = d.left_out;
  return j;
}

void print_loo(const std::vector<DoseModelLoo>& loo, scaleup::Normalisation n) {
  std::printf("\ndose models, leave-one-out (each time predicted from the dose of the others; %s; ± over draws of "
              "the inputs)\n",
              n == scaleup::Normalisation::per_jar ? "planetary: one jar's power over one jar's powder"
                                                   : "planetary: the mill's power over one jar's powder");
  for (const auto& d : loo) {
    if (!d.result) {
      std::printf("  %-10s  not made: %s\n", scaleup::dose_model_name(d.model), d.error.c_str());
      for (const auto& w : d.left_out) std::printf("    left out: %s\n", w.c_str());
      continue;
    }
    const auto& r = *d.result;
    std::printf("  %-10s  worst error %3.0f ± %2.0f %%, RMS log error %.2f ± %.2f, dose %s W·h/g", scaleup::dose_model_name(d.model),
                100 * r.worst_error.value, 100 * r.worst_error.sigma, r.rms_log_error.value, r.rms_log_error.sigma,
                pm(r.dose_Wh_per_g).c_str());
    if (d.model == scaleup::DoseModel::spectrum) std::printf(", E_min %.3g J (fitted on all)", r.threshold_J);
    std::printf("\n");
    for (const auto& c : r.per_experiment) {
      std::printf("    %-26s predicted %s h, measured %s h, ratio %s", c.name.c_str(), pm(c.predicted_h).c_str(),
                  pm(c.measured_h).c_str(), pm(c.ratio).c_str());
      if (d.model == scaleup::DoseModel::spectrum) std::printf(", E_min %.3g J", c.threshold_J);
      std::printf("\n");
    }
    for (const auto& w : d.left_out) std::printf("    left out: %s\n", w.c_str());
  }
}

// Every experiment with a measured time as the reference in turn: the cross-mill table.
int run_cross(const ScaleupFlags& g, const std::vector<Experiment>& all, const std::vector<scaleup::DoseModel>& models,
              scaleup::Normalisation normalisation) {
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
  std::vector<DoseModelLoo> loo;
  for (const auto m : models) loo.push_back(dose_model_loo(all, m, normalisation, g.mc_draws));
  if (g.json) {
    json out;
    out["normalisation"] = scaleup::normalisation_name(normalisation);
    out["experiments"] = json::array();
    for (const auto& e : all) out["experiments"].push_back(experiment_json(e));
    out["references"] = json::array();
    for (std::size_t i = 0; i < refs.size(); ++i) {
      json preds = json::array();
      for (std::size_t k = 0; k < all.size(); ++k) {
        const auto& p = rows[i].predictions[k];
        json row = {{"name", p.target}};
        row.update(predicted_json(p, all[k]));
        preds.push_back(row);
      }
      out["references"].push_back(
          {{"name", refs[i]->mill.name},
           {"dose_Wh_per_g", uncertain(rows[i].dose_Wh_per_g)},
           {"dose_coating_Wh_per_g",
            rows[i].dose_coating_Wh_per_g ? uncertain(*rows[i].dose_coating_Wh_per_g) : json(nullptr)},
           {"predictions", preds}});
    }
    out["dose_models"] = json::array();
    for (const auto& m : loo) out["dose_models"].push_back(loo_json(m));
    std::cout << out.dump(2) << '\n';
    return kExitOk;
  }
  std::printf("normalisation: %s\n\n", normalisation == scaleup::Normalisation::per_jar
                                          ? "per-jar (a planetary mill's one jar's power over one jar's powder)"
                                          : "mill-over-jar (a planetary mill's power, all its jars, over one jar's powder)");
  std::printf("%-26s %16s %9s %16s %16s %16s %12s  %s\n", "experiment", "E_d W", "powder g", "D_m W·h/g", "D_m* W·h/g",
              "measured h", "twin/source", "E_d from");
  for (std::size_t i = 0; i < all.size(); ++i) {
    const Experiment& e = all[i];
    std::string d = "-", dc = "-";
    for (std::size_t k = 0; k < refs.size(); ++k)
      if (refs[k] == &e) {
        d = pm(rows[k].dose_Wh_per_g);
        if (rows[k].dose_coating_Wh_per_g) dc = pm(*rows[k].dose_coating_Wh_per_g);
      }
    char ratio[32] = "-";
    if (e.source_dissipated_W && *e.source_dissipated_W > 0)
      std::snprintf(ratio, sizeof ratio, "%.3g", e.mill.dissipation_W.value / *e.source_dissipated_W);
    std::printf("%-26s %16s %9.4g %16s %16s %16s %12s  %s\n", e.mill.name.c_str(), pm(e.mill.dissipation_W).c_str(),
                e.mill.powder_mass_g, d.c_str(), dc.c_str(), e.measured_time_h ? pm(*e.measured_time_h).c_str() : "-",
                ratio, e.e_d_from.c_str());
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
  print_loo(loo, normalisation);
  return kExitOk;
}

int run_scaleup(ScaleupFlags& g) {
  const scaleup::TwinRunner runner = [&g](const scaleup::TwinRequest& q) { return run_twin_for(g, q); };
  auto fail = [](const std::string& why) {
    std::fprintf(stderr, "milltwin scaleup: %s\n", why.c_str());
    return kExitUsage;
  };
  const auto models = chosen_dose_models(g.dose_models);
  if (!models) return fail(models.error());
  scaleup::LoadOptions load_options;
  load_options.sets = g.sets;
  load_options.plastic_twin = std::find(models->begin(), models->end(), scaleup::DoseModel::plastic) != models->end();
  const auto normalisation = scaleup::parse_normalisation(g.normalisation);
  if (!normalisation) return fail("--normalisation must be per-jar or mill-over-jar, not \"" + g.normalisation + "\"");
  auto load = [&](const std::string& file, std::vector<Experiment>& into) {
    // the file's [runqueue] table is checked whether or not its twin runs (file:line: runqueue.KEY)
    if (runqueue::Settings probe; const auto q = runqueue::load_settings(file, probe)) return fail(*q);
    auto e = scaleup::load_experiment(file, runner, load_options);
    if (!e) return fail(e.error());
    into.push_back(std::move(*e));
    return kExitOk;
  };
  if (g.reference.empty() && !g.cross) return fail("--reference is required (or --cross)");
  const auto target_files = scaleup::expand_experiment_paths(g.targets, g.cross ? std::string() : g.reference);
  if (!target_files) return fail(target_files.error());
  std::vector<Experiment> targets;
  if (g.cross) {
    std::vector<std::string> files = *target_files;
    if (!g.reference.empty()) files.insert(files.begin(), g.reference);
    if (files.empty()) return fail("--cross needs experiment files or folders");
    for (const auto& f : files)
      if (load(f, targets) != kExitOk) return kExitUsage;
    for (auto& e : targets) scaleup::normalise(e, *normalisation);
    try {
      return run_cross(g, targets, *models, *normalisation);
    } catch (const std::invalid_argument& e) {
      return fail(e.what());
    }
  }
  std::vector<Experiment> refs;
  if (load(g.reference, refs) != kExitOk) return kExitUsage;
  const Experiment& ref = refs.front();
  if (!ref.measured_time_h)
    return fail(g.reference + (ref.mill.steps.empty() ? ": the reference needs experiment.time_h (measured)"
                                                      : ": the reference's steps all need their step.time_h (measured); "
                                                        "the last one has none"));
  for (const auto& f : *target_files)
    if (load(f, targets) != kExitOk) return kExitUsage;
  scaleup::normalise(refs.front(), *normalisation);
  for (auto& e : targets) scaleup::normalise(e, *normalisation);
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
    if (result.reference_recipe)
      out["reference"].update(
          steps_json(ref, result.reference_recipe->share, result.reference_recipe->dominant, std::nullopt));
    out["normalisation"] = scaleup::normalisation_name(*normalisation);
    out["dose_Wh_per_g"] = uncertain(result.dose_Wh_per_g);
    out["dose_coating_Wh_per_g"] = result.dose_coating_Wh_per_g ? uncertain(*result.dose_coating_Wh_per_g) : json(nullptr);
    json preds = json::array();
    for (std::size_t i = 0; i < targets.size(); ++i) {
      const auto& p = result.predictions[i];
      json row = {{"name", p.target},
                  {"dissipated_W", uncertain(targets[i].mill.dissipation_W)},
                  {"dissipated_from", targets[i].e_d_from},
                  {"powder_mass_g", targets[i].mill.powder_mass_g}};
      row.update(predicted_json(p, targets[i]));
      row["measured_time_h"] = targets[i].measured_time_h ? uncertain(*targets[i].measured_time_h) : json(nullptr);
      preds.push_back(row);
    }
    out["targets"] = preds;
    std::cout << out.dump(2) << '\n';
    return kExitOk;
  }
  std::printf("normalisation: %s\n", scaleup::normalisation_name(*normalisation));
  std::printf("reference %s: E_d %.4g ± %.2g W, %.4g g powder, %.3g ± %.2g h\n", ref.mill.name.c_str(),
              ref.mill.dissipation_W.value, ref.mill.dissipation_W.sigma, ref.mill.powder_mass_g,
              ref.measured_time_h->value, ref.measured_time_h->sigma);
  if (result.reference_recipe) {
    for (std::size_t i = 0; i < ref.mill.steps.size(); ++i) {
      const auto& st = ref.mill.steps[i];
      std::printf("  step %zu %-24s E_d %.4g ± %.2g W for %.3g ± %.2g h: %4.1f %% of the dose\n", i + 1,
                  st.name.c_str(), st.dissipation_W.value, st.dissipation_W.sigma, st.time_h->value, st.time_h->sigma,
                  100 * result.reference_recipe->share[i]);
    }
    std::printf("  %s\n", dominant_text(ref, result.reference_recipe->share, result.reference_recipe->dominant).c_str());
  }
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
    if (p.recipe) {  // a recipe: the time above is its last step's, in that step's mill
      const auto& steps = targets[i].mill.steps;
      for (std::size_t k = 0; k < steps.size(); ++k) {
        const bool last = k + 1 == steps.size();
        const scaleup::Uncertain tk = last ? p.recipe->last_step_time_h : *steps[k].time_h;
        std::printf("    step %zu %-24s E_d %.4g ± %.2g W, %.3g ± %.2g h%s: %4.1f %% of the dose\n", k + 1,
                    steps[k].name.c_str(), steps[k].dissipation_W.value, steps[k].dissipation_W.sigma, tk.value,
                    tk.sigma, last ? " (predicted)" : "", 100 * p.recipe->share[k]);
      }
      std::printf("    total %.3g ± %.2g h; %s\n", p.recipe->total_time_h.value, p.recipe->total_time_h.sigma,
                  dominant_text(targets[i], p.recipe->share, p.recipe->dominant).c_str());
    }
  }
  return kExitOk;
}

struct ScaleupCommand final : Command {
  ScaleupFlags g;
  void declare(CLI::App& c) override {
    c.add_option("--reference", g.reference, "experiment file of the reference (with its measured time)")
        ->check(CLI::ExistingFile);
    c.add_option("--target,TARGET", g.targets, "experiment files of the targets, or folders of them (*.toml)")
        ->check(CLI::ExistingPath);
    c.add_flag("--cross", g.cross,
               "every experiment with a measured time as the reference in turn: the cross-mill table");
    c.add_option("--threads", g.threads, "OpenMP threads for twin runs (0: default)");
    c.add_option("--dose-model", g.dose_models,
                 "with --cross: the dose models to cross-validate (dissipated, screened, coating, plastic, spectrum, "
                 "all; repeat or comma-separate; default screened,coating)")
        ->delimiter(',');
    c.add_option("--normalisation", g.normalisation,
                 "a planetary mill's power: per-jar (one jar's over one jar's powder, default) or mill-over-jar (the "
                 "mill's over one jar's powder)")
        ->check(CLI::IsMember({"per-jar", "mill-over-jar"}));
    c.add_option("--set", g.sets, "KEY=VALUE added to every twin's overrides (after the file's twin.set)");
    c.add_option("--mc-draws", g.mc_draws, "Monte Carlo draws for the leave-one-out's uncertainties (default 2000)")
        ->check(CLI::Range(0, 1000000));
    c.add_flag("--json", g.json, "JSON on stdout");
    add_queue_flags(&c, g.queue);
  }
  int run() override { return run_scaleup(g); }
};

}  // namespace

void add_scaleup_command(Commands& commands) {
  commands.add<ScaleupCommand>(commands.app(), "scaleup",
                               "Milling dose of a reference experiment and predicted milling times for targets "
                               "(science.md §2; files: scaleup.md)");
}

}  // namespace milltwin::cli
