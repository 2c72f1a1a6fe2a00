// The experiment reader of `milltwin scaleup` (experiment.hpp).
#include "milltwin/scaleup/experiment.hpp"


#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>

#include "milltwin/base/sample_stats.hpp"
#include "milltwin/config/config.hpp"
#include "milltwin/twin/result_json.hpp"

namespace milltwin::scaleup {


namespace {

// The E_d source of an experiment (or of one step), resolved: the figures and what the
// twin tells of the mill.
struct Dissipation {
  Uncertain dissipation_W;
  std::string from;                 // Experiment::e_d_from
  std::string sigma_is = "given";   // Experiment::sigma_is
  int seeds = 0;
  bool converged = false;
  std::optional<int> twin_balls;
  std::optional<double> twin_area_m2, twin_powder_g;
  DosePowers powers;
};

Uncertain quoted(const twin::EnsembleStat& s) { return {s.mean, s.quoted_sem()}; }

// <p>config (p: "twin." or "step[i]."): the mill file (relative to the experiment) run as
// an ensemble by run_twin, with <p>set (then the invocation's sets), <p>seeds,
// <p>target_sem (default 0.05: converged by default) and <p>max_seeds; with
// opts.plastic_twin, once more with twin.plastic_set added (the `plastic` dose model).
Result<Dissipation> from_twin_run(config::Reader& r, const std::string& p, const std::string& mill_file,
                                  const std::string& power, const TwinRunner& run_twin, const LoadOptions& opts) {
  std::vector<std::string> sets = r.opt_str_array(p + "set").value_or(std::vector<std::string>{});
  sets.insert(sets.end(), opts.sets.begin(), opts.sets.end());
  const int seeds = static_cast<int>(r.integer(p + "seeds", 1, 1, 1000));
  const double target_sem = r.num(p + "target_sem", 0.05, 0, 1, false, false);
  const int max_seeds = static_cast<int>(r.integer(p + "max_seeds", 16, 1, 1000));
  const std::vector<std::string> plastic_set =
      p == "twin." ? r.opt_str_array("twin.plastic_set").value_or(kDefaultPlasticSet) : std::vector<std::string>{};
  if (!r.ok()) return Error{r.joined()};
  auto c = twin::load_config(mill_file, sets);
  if (!c) return Error{r.file + ": " + p + "config: " + c.error()};
  const bool screened = power == "screened";
  auto f = run_twin(TwinRequest{r.file, *c, sets, seeds, target_sem, max_seeds, screened});
  if (!f) return Error{f.error()};
  const twin::EnsembleStat& m = screened ? f->screened_W : f->dissipated_W;
  Dissipation d{{m.mean, m.quoted_sem()}, "", "", f->seeds, f->converged, f->balls, twin::coated_vial_area_m2(*c),
                c->powder_mass_g, {}};
  d.powers.dissipated_W = quoted(f->dissipated_W);
  d.powers.screened_W = quoted(f->screened_W);
  d.powers.spectrum = f->spectrum;
  d.powers.jars = f->jars;
  d.powers.from_twin = true;
  d.powers.contact = twin::contact_json(twin::contact_record(*c));
  if (opts.plastic_twin && p == "twin.") {
    std::vector<std::string> psets = sets;
    psets.insert(psets.end(), plastic_set.begin(), plastic_set.end());
    auto pc = twin::load_config(mill_file, psets);
    if (!pc) return Error{r.file + ": twin.plastic_set: " + pc.error()};
    auto pf = run_twin(TwinRequest{r.file, *pc, psets, seeds, target_sem, max_seeds, screened});
    if (!pf) return Error{pf.error()};
    d.powers.plastic_W = quoted(pf->plastic_W);
    d.powers.plastic_twin_dissipated_W = quoted(pf->dissipated_W);
    d.powers.plastic_twin_screened_W = quoted(pf->screened_W);
    d.powers.plastic_seeds = pf->seeds;
    d.powers.plastic_converged = pf->converged;
    d.powers.plastic_contact = twin::contact_json(twin::contact_record(*pc));
  }
  // the standard error of the mean, not the window std: the between-seed one where larger
  d.sigma_is = m.quoted_sem_is_seeds() ? "seed_sem" : "sem";
  d.from = "twin run " + c->source + (screened ? " (screened)" : "") + ", " +
           std::to_string(f->seeds) + " seed(s), ± " + (d.sigma_is == "seed_sem" ? "sem between seeds" : "sem") +
           (f->target_sem > 0 ? (f->converged ? ", converged" : ", NOT converged") : "");
  return d;
}

// <p>result: a `milltwin dem run --json` output (one run or an ensemble).
Result<Dissipation> from_twin_result(config::Reader& r, const std::string& p, const std::string& res,
                                     const std::string& power) {
  std::ifstream in(res);
  if (!in) return Error{r.where(p + "result", r.get(p + "result")) + ": " + res + ": cannot open"};
  const std::string text((std::istreambuf_iterator<char>(in)), {});
  Dissipation d;
  try {
    const nlohmann::json j = nlohmann::json::parse(text);
    if (j.contains("ensemble")) {  // an ensemble's mean and its standard error
      const auto& en = j.at("ensemble");
      const auto of = [&](const char* key) {
        const auto& m = en.at(key);
        const bool seeds_sem = m.value("quoted_sem_is", std::string("windows")) == "seeds";
        return std::pair{Uncertain{m.at("mean").get<double>(), m.at(seeds_sem ? "quoted_sem" : "sem").get<double>()},
                         seeds_sem};
      };
      const auto [u, seeds_sem] = of(power == "screened" ? "screened_W" : "dissipated_W");
      d.dissipation_W = u;
      d.sigma_is = seeds_sem ? "seed_sem" : "sem";
      d.seeds = en.at("seeds").get<int>();
      d.converged = en.at("converged").get<bool>();
      d.powers.dissipated_W = of("dissipated_W").first;
      d.powers.screened_W = of("screened_W").first;
      if (en.contains("plastic_W")) d.powers.plastic_W = of("plastic_W").first;
    } else {
      const auto of = [&](const char* key) {
        const auto& m = j.at(key);
        return Uncertain{m.at("mean").get<double>(), m.at("std").get<double>()};
      };
      d.dissipation_W = of(power == "screened" ? "screened_W" : "dissipated_W");
      d.sigma_is = "std";
      d.seeds = 1;
      d.powers.dissipated_W = of("dissipated_W");
      d.powers.screened_W = of("screened_W");
      if (j.contains("plastic_W")) d.powers.plastic_W = of("plastic_W");
      // one run's spectrum, read by the one reader of a run's JSON
      if (const auto run = twin::run_result_from_json(text); run)
        if (auto es = spectrum_of_runs({*run}); !es.per_seed_W.empty()) d.powers.spectrum = std::move(es);
    }
    d.powers.from_twin = true;
    if (j.contains("contact")) d.powers.contact = j.at("contact");
    if (j.contains("planetary")) d.powers.jars = j.at("planetary").at("jars").get<int>();
    d.twin_balls = j.at("balls").get<int>();
    if (j.contains("powder_mass_g")) d.twin_powder_g = j.at("powder_mass_g").get<double>();
  } catch (const std::exception& x) {
    return Error{r.file + ": " + p + "result: " + res + ": not a `milltwin dem run --json` output (" + x.what() + ")"};
  }
  d.from = "twin result " + res + (power == "screened" ? " (screened)" : "") +
           (d.sigma_is != "std" ? ", " + std::to_string(d.seeds) + " seed(s), ± " + d.sigma_is +
                                      (d.converged ? ", converged" : ", NOT converged")
                                : ", one run, ± window std");
  return d;
}

// One step of a recipe as the file gives it ([[step]] i), before its E_d is resolved.
struct StepKeys {
  std::string prefix;  // "step[i]."
  std::optional<std::string> name, mill_file, result_file;
  std::optional<double> time_h, time_error_h, given_W, given_std_W;
  std::string power;
};

// The keys a [[step]] takes (docs/scaleup.md "Recipes in steps").
constexpr const char* kStepKeys[] = {"name", "time_h", "time_error_h", "dissipated_W", "dissipated_std_W", "config",
                                     "set", "seeds", "target_sem", "max_seeds", "result", "power"};
}  // namespace

const std::vector<std::string> kDefaultPlasticSet = {
    "contact.ball_ball.normal_model=thornton", "contact.ball_ball.yield_pressure_GPa=1.07",
    "contact.ball_wall.normal_model=thornton", "contact.ball_wall.yield_pressure_GPa=1.07"};

namespace {

// E_d from exactly one of <p>dissipated_W, <p>config, <p>result.
Result<Dissipation> resolve_dissipation(config::Reader& r, const std::string& p, const std::optional<double>& given_W,
                                        const std::optional<double>& given_std_W,
                                        const std::optional<std::string>& mill_file,
                                        const std::optional<std::string>& result_file, const std::string& power,
                                        const std::function<std::string(const std::string&)>& relative,
                                        const TwinRunner& run_twin, const LoadOptions& opts) {
  if (given_W) {
    Dissipation d;
    d.dissipation_W = {*given_W, given_std_W.value_or(0)};
    d.from = "file (± as given)";
    d.powers.dissipated_W = d.powers.screened_W = d.dissipation_W;
    return d;
  }
  return mill_file ? from_twin_run(r, p, relative(*mill_file), power, run_twin, opts)
                   : from_twin_result(r, p, relative(*result_file), power);
}

}  // namespace

Result<Experiment> load_experiment(const std::string& path, const TwinRunner& run_twin, const LoadOptions& opts) {
  auto parsed = config::parse_file(path);
  if (!parsed) return Error{parsed.error()};
  const toml::table& t = *parsed;
  config::Reader r(path, t);
  // Every value of an experiment file is a finite number >= 0.
  auto number = [&](const std::string& key, bool required = false) {
    return r.opt_num(key, 0, HUGE_VAL, false, true, required);
  };
  const std::filesystem::path dir = std::filesystem::path(path).parent_path();
  const std::function<std::string(const std::string&)> relative = [&](const std::string& p) {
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
  e.source_dissipated_W = number("experiment.source_dissipated_W");
  e.measurement = r.opt_str("experiment.measurement").value_or("");
  const bool coated = t.contains("coating");
  const auto per_ball_g = number("coating.per_ball_g", coated), per_ball_error_g = number("coating.per_ball_error_g");
  const auto coating_balls = number("coating.balls"), ball_diameter_mm = number("coating.ball_diameter_mm", coated);
  const auto coated_area_mm2 = number("coating.coated_vial_area_mm2");
  r.skipped.insert("runqueue");  // where the twin's seeds run: the caller's (runqueue::load_settings)

  // A recipe in steps ([[step]]), or one mill ([twin]).
  std::vector<StepKeys> steps;
  const toml::node* step_node = r.get("step");
  if (step_node) {
    r.skipped.insert("step");  // its keys are checked here, per step
    const toml::array* a = step_node->as_array();
    if (!a || a->empty() || !a->is_array_of_tables()) {
      r.fail("step", step_node, "must be one or more [[step]] tables");
    } else {
      for (std::size_t i = 0; i < a->size(); ++i) {
        const std::string p = "step[" + std::to_string(i) + "].";
        const toml::table& st = *a->get(i)->as_table();
        for (const auto& [k, v] : st)
          if (std::find(std::begin(kStepKeys), std::end(kStepKeys), std::string(k.str())) == std::end(kStepKeys))
            r.fail(p + std::string(k.str()), &v, "is an unknown key (a step takes name, time_h, time_error_h and its "
                                                 "mill's E_d: dissipated_W, config or result, as [twin] does)");
        StepKeys k{p, r.opt_str(p + "name"), r.opt_str(p + "config"), r.opt_str(p + "result"), number(p + "time_h"),
                   number(p + "time_error_h"), number(p + "dissipated_W"), number(p + "dissipated_std_W"),
                   r.str(p + "power", "dissipated", {"dissipated", "screened"})};
        r.known.insert({p + "set", p + "seeds", p + "target_sem", p + "max_seeds"});  // read with config, below
        if (r.get(p + "set") && !k.mill_file) r.fail(p + "set", r.get(p + "set"), "needs " + p + "config");
        const int sources = (k.given_W ? 1 : 0) + (k.mill_file ? 1 : 0) + (k.result_file ? 1 : 0);
        if (sources != 1)
          r.fail("step[" + std::to_string(i) + "]", &st,
                 "needs exactly one of dissipated_W (a value), config (a mill file to run) or result (a `milltwin dem "
                 "run --json` output): the E_d of that step's mill");
        if (k.time_error_h && !k.time_h) r.fail(p + "time_error_h", r.get(p + "time_error_h"), "needs " + p + "time_h");
        if (!k.time_h && i + 1 < a->size())
          r.fail("step[" + std::to_string(i) + "]", &st,
                 "needs time_h: only the last step's time can be left out (to be predicted in a target)");
        steps.push_back(std::move(k));
      }
      if (t.contains("twin"))
        r.fail("twin", t.get("twin"), "and [[step]] exclude each other: in a recipe each step names its mill's E_d");
      if (time_h)
        r.fail("experiment.time_h", r.get("experiment.time_h"),
               "is not for a recipe in steps: its time is its steps' (step.time_h)");
      if (coated)
        r.fail("coating", t.get("coating"), "is for one-mill experiments only: a recipe in steps has no coating dose");
    }
  }
  const std::string power = steps.empty() ? r.str("twin.power", "dissipated", {"dissipated", "screened"}) : "";
  const auto given_W = steps.empty() ? number("twin.dissipated_W") : std::nullopt;
  const auto given_std_W = steps.empty() ? number("twin.dissipated_std_W") : std::nullopt;
  const auto mill_file = steps.empty() ? r.opt_str("twin.config") : std::nullopt;
  const auto result_file = steps.empty() ? r.opt_str("twin.result") : std::nullopt;
  if (steps.empty()) {
    if (const toml::node* s = r.get("twin.set"); s && !t.at_path("twin.config")) r.fail("twin.set", s, "needs twin.config");
    r.known.insert({"twin.seeds", "twin.target_sem", "twin.max_seeds", "twin.plastic_set"});  // read with twin.config, below
    if (const toml::node* s = r.get("twin.plastic_set"); s && !t.at_path("twin.config"))
      r.fail("twin.plastic_set", s, "needs twin.config (the elastic–plastic twin is run from the mill file)");
  } else {
    r.skipped.insert("twin");  // reported above
  }
  r.check_unknown();
  if (steps.empty() && !step_node) {
    const int sources = (t.at_path("twin.dissipated_W") ? 1 : 0) + (t.at_path("twin.config") ? 1 : 0) +
                        (t.at_path("twin.result") ? 1 : 0);
    if (sources != 1)
      r.errors.push_back(path + ": [twin] needs exactly one of dissipated_W (a value), config (a mill file to run) "
                                "or result (a `milltwin dem run --json` output), or the file gives [[step]]s");
  }
  if (!r.ok()) return Error{r.joined()};

  // E_d: given in the file, read from a `dem run --json` result, or from running the twin.
  Dissipation d;
  if (steps.empty()) {
    auto got =
        resolve_dissipation(r, "twin.", given_W, given_std_W, mill_file, result_file, power, relative, run_twin, opts);
    if (!got) return Error{got.error()};
    d = *got;
    e.powers = d.powers;
    e.mill.dissipation_W = d.dissipation_W;
    e.e_d_from = d.from;
    e.sigma_is = d.sigma_is;
    e.seeds = d.seeds;
    e.converged = d.converged;
  } else {
    double total_h = 0, var_h = 0;
    bool all_timed = true;
    for (std::size_t i = 0; i < steps.size(); ++i) {
      const StepKeys& k = steps[i];
      auto got = resolve_dissipation(r, k.prefix, k.given_W, k.given_std_W, k.mill_file, k.result_file, k.power,
                                     relative, run_twin, opts);
      if (!got) return Error{got.error()};
      if (i == 0) d = *got;  // the first step's twin gives the powder mass when the file does not
      Step step{k.name.value_or(""), got->dissipation_W, std::nullopt};
      if (k.time_h) {
        step.time_h = Uncertain{*k.time_h, k.time_error_h.value_or(0)};
        total_h += *k.time_h;
        var_h += k.time_error_h.value_or(0) * k.time_error_h.value_or(0);
      } else {
        all_timed = false;  // the last step: its time is predicted
      }
      e.step_e_d_from.push_back(got->from);
      e.mill.steps.push_back(std::move(step));
    }
    e.mill.dissipation_W = e.mill.steps.back().dissipation_W;  // the last step's mill
    e.e_d_from = std::to_string(steps.size()) + " steps: " + e.step_e_d_from.front() +
                 (steps.size() > 1 ? "; ...; " + e.step_e_d_from.back() : "");
    if (all_timed) e.measured_time_h = Uncertain{total_h, std::sqrt(var_h)};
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

double normalisation_factor(const DosePowers& p, Normalisation n) {
  return n == Normalisation::mill_over_jar ? p.jars : 1;
}

void normalise(Experiment& e, Normalisation n) {
  if (!e.mill.steps.empty()) return;
  const double f = normalisation_factor(e.powers, n);
  e.mill.dissipation_W.value *= f;
  e.mill.dissipation_W.sigma *= f;
}

EnergySpectrum spectrum_of_runs(const std::vector<twin::RunResult>& runs) {
  EnergySpectrum s;
  for (const auto& r : runs) {
    double measured_s = 0;
    for (const auto& w : r.windows) measured_s += w.t1_s - w.t0_s;
    if (r.histograms.energy_kept_J.empty() || !(measured_s > 0)) return {};  // a run without one: no spectrum
    if (s.edges_J.empty()) s.edges_J = r.histograms.energy_edges_J;
    std::vector<double> w = r.histograms.energy_kept_J;
    for (double& x : w) x /= measured_s;
    s.per_seed_W.push_back(std::move(w));
  }
  return s;
}

DoseModelCases dose_model_cases(const std::vector<Experiment>& all, DoseModel model, Normalisation normalisation) {
  DoseModelCases out;
  out.input.model = model;
  const EnergySpectrum* first_spectrum = nullptr;
  if (model == DoseModel::spectrum) {
    for (const Experiment& e : all)
      if (e.powers.spectrum && !e.powers.spectrum->edges_J.empty()) {
        first_spectrum = &*e.powers.spectrum;
        break;
      }
    out.input.thresholds_J.clear();
    if (first_spectrum)  // the candidate E_min: every bin's lower edge
      out.input.thresholds_J.assign(first_spectrum->edges_J.begin(), first_spectrum->edges_J.end() - 1);
  }
  for (const Experiment& e : all) {
    const std::string& name = e.mill.name;
    if (!e.mill.steps.empty()) {
      out.left_out.push_back(name + ": a recipe in steps (the dose models compare one-mill experiments)");
      continue;
    }
    if (!e.measured_time_h) {
      out.left_out.push_back(name + ": no measured time (experiment.time_h)");
      continue;
    }
    const DosePowers& p = e.powers;
    const double scale = normalisation_factor(p, normalisation);
    const auto scaled = [&](Uncertain u) { return Uncertain{u.value * scale, u.sigma * scale}; };
    DoseCase c;
    c.name = name;
    c.measurement = e.measurement;
    c.mass_g = {e.mill.powder_mass_g, 0};
    c.measured_time_h = *e.measured_time_h;
    switch (model) {
      case DoseModel::dissipated: c.power_W = {scaled(p.dissipated_W)}; break;
      case DoseModel::screened: c.power_W = {scaled(p.screened_W)}; break;
      case DoseModel::coating:
        if (!e.mill.coating) {
          out.left_out.push_back(name + ": no [coating] (the coated mass)");
          continue;
        }
        c.power_W = {scaled(p.screened_W)};
        c.mass_g = coated_mass_g(*e.mill.coating);
        break;
      case DoseModel::plastic:
        if (!p.plastic_W) {
          out.left_out.push_back(name + (p.from_twin ? ": no elastic–plastic twin ran (--dose-model plastic or all runs it)"
                                                     : ": E_d given in the file: no plastic work"));
          continue;
        }
        c.power_W = {scaled(*p.plastic_W)};
        break;
      case DoseModel::spectrum: {
        const EnergySpectrum* s = p.spectrum ? &*p.spectrum : nullptr;
        if (!s || s->per_seed_W.empty() || !first_spectrum || s->edges_J != first_spectrum->edges_J) {
          out.left_out.push_back(name + (p.from_twin && s ? ": its event spectrum has other bins"
                                                          : ": no event spectrum (twin.config runs give one)"));
          continue;
        }
        // per threshold: the power of the events at or above it, mean over the seeds; its
        // error the seeds' sem, at least the screened power's relative error
        const std::size_t bins = s->edges_J.size() - 1;
        const double rel = p.screened_W.relative();
        for (std::size_t b = 0; b < bins; ++b) {
          std::vector<double> above;
          for (const auto& seed : s->per_seed_W) {
            double sum = 0;
            for (std::size_t k = b; k < bins && k < seed.size(); ++k) sum += seed[k];
            above.push_back(sum);
          }
          const double m = sample_mean(above);
          const double sem = sample_std(above) / std::sqrt(static_cast<double>(above.size()));
          c.power_W.push_back(scaled({m, std::max(sem, rel * m)}));
        }
        break;
      }
    }
    out.input.cases.push_back(std::move(c));
  }
  return out;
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
