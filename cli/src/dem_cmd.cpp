// `milltwin dem verify`: the engine's verification cases (milltwin::dem::run_verification),
// the same ones the test suite runs, as a self-check after installing.
// `milltwin dem run` and `milltwin dem compare`: the mill twins (milltwin::twin), thin.
#include "dem_cmd.hpp"
#include "dem_stability.hpp"
#include "command.hpp"
#include "liggghts_cmd.hpp"
#include "queue_cmd.hpp"

#include <unistd.h>

#include <cinttypes>
#include <cstdlib>
#include <filesystem>
#include <memory>

#include "milltwin/twin/twin.hpp"
#include "term.hpp"

#include <nlohmann/json.hpp>

#include "milltwin/twin/result_json.hpp"

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "milltwin/dem/verification.hpp"

namespace milltwin::cli {

namespace {

using json = nlohmann::ordered_json;

// The flags of `dem run` and `dem compare` (each command owns its own).
struct DemArgs {
  bool json_out = false;
  // run / compare
  std::string config, burst;
  std::vector<std::string> sets;
  double duration_s = 0;
  int threads = 0;
  std::string out_dir, restart, events;
  std::string convergence_dir;  // ensembles: convergence.csv / .svg here
  bool no_restart = false;
  double burst_start_s = 0;
  // ensembles
  int seeds = 1, max_seeds = 16;
  double target_sem = 0, max_wall_s = 0;
  std::string target_power = "dissipated";  // --target-power: the power --target-sem is asked of
  bool ensemble() const { return seeds > 1 || target_sem > 0; }
  QueueFlags queue;  // an ensemble's seeds as run-queue jobs (queue_cmd.hpp)
  bool series = false;  // --series: the driven body's 1 ms series in the JSON (calibrate drive's jobs)
};
json number(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

int run_verify(bool as_json) {
  const std::vector<dem::VerificationCase> cases = dem::run_verification();
  int failed = 0;
  for (const auto& c : cases) failed += c.pass ? 0 : 1;
  if (as_json) {
    json out = json::array();
    for (const auto& c : cases)
      out.push_back({{"name", c.name},
                     {"quantity", c.quantity},
                     {"expected", number(c.expected)},
                     {"obtained", number(c.obtained)},
                     {"tolerance", c.tolerance},
                     {"error", number(c.error)},
                     {"relative", c.relative},
                     {"pass", c.pass}});
    std::printf("%s\n", out.dump(2).c_str());
  } else {
    std::size_t wn = 4, wq = 8;
    for (const auto& c : cases) {
      wn = std::max(wn, c.name.size());
      wq = std::max(wq, c.quantity.size());
    }
    const int iwn = static_cast<int>(wn), iwq = static_cast<int>(wq);
    std::printf("%-*s  %-*s  %14s  %14s  %10s  %10s  %s\n", iwn, "case", iwq, "quantity", "expected", "obtained",
                "error", "tolerance", "pass");
    for (const auto& c : cases)
      std::printf("%-*s  %-*s  %14.7g  %14.7g  %10.3g  %10.3g%s  %s\n", iwn, c.name.c_str(), iwq, c.quantity.c_str(),
                  c.expected, c.obtained, c.error, c.tolerance, c.relative ? "r" : "a", c.pass ? "yes" : "NO");
    std::printf("%zu cases, %d failed (tolerance r: relative, a: absolute)\n", cases.size(), failed);
  }
  return failed == 0 ? 0 : 1;
}

// The driven body's 1 ms series of the measuring time (motor-side T w and mean speed), each
// double as JSON prints it: the shortest text that reads back to the same bits.
json series_json(const twin::RunResult& r) {
  const auto body = static_cast<std::size_t>(r.driven_body);
  json p = json::array(), w = json::array();
  for (const auto& smp : r.series) {
    p.push_back(number(body < smp.motor_power_W.size() ? smp.motor_power_W[body] : 0.0));
    w.push_back(number(body < smp.speed_rad_s.size() ? smp.speed_rad_s[body] : 0.0));
  }
  return {{"driven_body", r.driven_body}, {"interval_s", 1e-3}, {"motor_power_W", p}, {"speed_rad_s", w}};
}

json ensemble_stat(const twin::EnsembleStat& s) {
  json per = json::array();
  for (double v : s.per_seed) per.push_back(number(v));
  return {{"mean", number(s.mean)},
          {"sem", number(s.sem)},
          {"relative_sem", number(s.relative_sem())},
          {"seed_sem", number(s.seed_sem())},
          {"quoted_sem", number(s.quoted_sem())},
          {"quoted_sem_is", s.quoted_sem_is_seeds() ? "seeds" : "windows"},
          {"relative_quoted_sem", number(s.relative_quoted_sem())},
          {"windows", s.windows},
          {"per_seed", per}};
}

}  // namespace

json ensemble_json(const twin::EnsembleResult& e) {
  return {{"seeds", e.seeds},
          {"seed_values", e.seed_values},
          {"converged", e.converged},
          {"target_sem", e.target_sem > 0 ? number(e.target_sem) : json(nullptr)},
          {"ended_by", e.ended_by},
          {"wall_s", e.wall_s},
          {"dissipated_W", ensemble_stat(e.dissipated_W)},
          {"screened_W", ensemble_stat(e.screened_W)},
          {"motor_power_W", ensemble_stat(e.motor_power_W)},
          {"plastic_W", ensemble_stat(e.plastic_W)},
          {"target_power", e.target_screened ? "screened_W" : "dissipated_W"}};
}

twin::EnsembleOptions ensemble_options(const twin::RunOptions& run, int seeds, double target_sem, int max_seeds,
                                       double max_wall_s, bool restart) {
  twin::EnsembleOptions eo;
  eo.seeds = seeds;
  eo.target_sem = target_sem;
  eo.max_seeds = max_seeds;
  eo.max_wall_s = max_wall_s;
  eo.run = run;
  eo.run.progress = nullptr;
  if (restart) eo.restart_path_for = [](const twin::MillConfig& c) { return default_restart_path(c); };
  return eo;
}

std::unique_ptr<Progress> ensemble_progress(const std::string& what, twin::EnsembleOptions& eo) {
  auto bar = std::make_unique<Progress>(what, 1000, isatty(2) != 0);
  Progress* p = bar.get();
  eo.progress = [p](int done, int wanted, int most, double frac) {
    char d[96];
    std::snprintf(d, sizeof d, "seeds %d/%d (at most %d), batch %.0f %%", done, wanted, most, 100 * frac);
    p->update(static_cast<std::size_t>(std::llround(1000.0 * frac)), d);
  };
  return bar;
}

std::unique_ptr<Progress> twin_progress(const std::string& what, const twin::MillConfig& c, twin::RunOptions& o) {
  const double total = c.spinup_s + o.measuring_s.value_or(c.windows * c.window_s);
  auto bar = std::make_unique<Progress>(what, static_cast<std::size_t>(std::llround(total * 1000)), isatty(2) != 0);
  Progress* p = bar.get();
  o.progress = [p](double t, double tot) {
    char d[64];
    std::snprintf(d, sizeof d, "sim %.3f/%.3f s", t, tot);
    p->update(static_cast<std::size_t>(std::llround(t * 1000)), d);
  };
  return bar;
}

std::string default_restart_path(const twin::MillConfig& c) {
  std::filesystem::path base;
  if (const char* x = std::getenv("XDG_CACHE_HOME"); x && *x) base = x;
  else if (const char* h = std::getenv("HOME"); h && *h) base = std::filesystem::path(h) / ".cache";
  else base = std::filesystem::temp_directory_path();
  char b[64];
  std::snprintf(b, sizeof b, "settled-%016" PRIx64 ".txt", c.settle_fingerprint());
  return (base / "milltwin" / b).string();
}

namespace {

// Fills the run options shared by run and compare; returns false (message printed) on error.
bool run_options(const DemArgs& a, const twin::MillConfig& c, twin::RunOptions& o, std::unique_ptr<Progress>& bar) {
  o.threads = a.threads;
  if (a.duration_s < 0) {
    std::fprintf(stderr, "error: --duration must be > 0\n");
    return false;
  }
  if (a.duration_s > 0) o.measuring_s = a.duration_s;
  o.restart_path = a.no_restart ? std::string() : (a.restart.empty() ? default_restart_path(c) : a.restart);
  o.out_dir = a.out_dir;
  o.event_log_path = a.events;
  bar = twin_progress("twin", c, o);
  return true;
}

int run_twin(const DemArgs& a) {
  auto cfg = load_mill_file(a.config, a.sets, TimeStepCheck::check);
  if (!cfg) return 1;
  twin::RunOptions o;
  std::unique_ptr<Progress> bar;
  if (!run_options(a, *cfg, o, bar)) return 1;
  if (!a.json_out) std::fprintf(stderr, "%s: %d balls, settling%s\n", cfg->name.c_str(), cfg->ball_count(),
                                o.restart_path.empty() ? "" : (" (restart file " + o.restart_path + ")").c_str());
  std::optional<twin::EnsembleResult> ens;
  twin::Result<twin::RunResult> r = dem::Error{"not run"};
  if (!a.convergence_dir.empty() && !a.ensemble()) {
    bar->finish();
    std::fprintf(stderr, "error: --convergence is an ensemble's; give --seeds N (N > 1) or --target-sem\n");
    return 1;
  }
  if (a.ensemble()) {
    bar->finish();
    if (!a.out_dir.empty() || !a.events.empty() || a.series) {
      std::fprintf(stderr, "error: --out, --events and --series are one run's; not with --seeds or --target-sem\n");
      return 1;
    }
    auto eo = ensemble_options(o, a.seeds, a.target_sem, a.max_seeds, a.max_wall_s, !a.no_restart && a.restart.empty());
    eo.target_screened = a.target_power == "screened";
    auto ebar = ensemble_progress("ensemble", eo);
    QueueFlags queue = a.queue;
    queue.settings_file = a.config;  // the mill file's own [runqueue] table, under --queue-config and the flags
    auto e = run_ensemble_via(a.config, a.sets, *cfg, eo, queue, "ensemble");
    ebar->finish();
    if (!e) {
      std::fprintf(stderr, "%s\n", e.error().c_str());
      return 1;
    }
    ens = std::move(e).value();
    r = ens->runs.front();
    if (!a.convergence_dir.empty()) {
      auto f = twin::write_convergence(*ens, a.convergence_dir);
      if (!f) {
        std::fprintf(stderr, "%s\n", f.error().c_str());
        return 1;
      }
      r->files.insert(r->files.end(), f->begin(), f->end());
    }
  } else {
    r = twin::run(*cfg, o);
    bar->finish();
  }
  if (!r) {
    std::fprintf(stderr, "%s\n", r.error().c_str());
    return 1;
  }
  if (const auto p = result_problem(*r)) {
    std::fprintf(stderr, "%s: %s\n", a.config.c_str(), p->c_str());
    return 1;
  }
  if (!a.out_dir.empty()) {
    auto f = twin::write_outputs(*r, a.out_dir);
    if (!f) {
      std::fprintf(stderr, "%s\n", f.error().c_str());
      return 1;
    }
    r->files.insert(r->files.end(), f->begin(), f->end());
  }
  if (a.json_out) {
    json out = twin::result_json(*r);
    if (ens) out["ensemble"] = ensemble_json(*ens);
    if (a.series) out["series"] = series_json(*r);
    std::printf("%s\n", out.dump(2).c_str());
    return 0;
  }
  if (ens) {
    const auto& e = *ens;
    std::printf("%s  (%s)\n", r->config.c_str(), r->source.c_str());
    std::printf("ensemble of %d seeds (fill.seed %llu..%llu), %d windows in all, %.1f s wall; ended by %s%s\n", e.seeds,
                static_cast<unsigned long long>(e.seed_values.front()),
                static_cast<unsigned long long>(e.seed_values.back()), e.dissipated_W.windows, e.wall_s,
                e.ended_by.c_str(),
                e.target_sem > 0 ? (e.converged ? " (converged)" : " (NOT converged)") : "");
    auto line = [](const char* what, const twin::EnsembleStat& s) {
      std::printf("%-12s %.4g ± %.2g W (%.1f %% of the mean; sem over the windows %.2g, between the seeds %.2g); "
                  "per seed:",
                  what, s.mean, s.quoted_sem(), 100 * s.relative_quoted_sem(), s.sem, s.seed_sem());
      for (double v : s.per_seed) std::printf(" %.4g", v);
      std::printf("\n");
    };
    line("dissipated", e.dissipated_W);
    line("screened", e.screened_W);
    line("motor power", e.motor_power_W);
    if (r->powder_mass_g > 0)
      std::printf("per gram of powder (%.4g g): dissipated %.4g ± %.2g W/g\n", r->powder_mass_g,
                  e.dissipated_W.mean / r->powder_mass_g, e.dissipated_W.quoted_sem() / r->powder_mass_g);
    std::printf("first seed's run (fill.seed %llu):\n", static_cast<unsigned long long>(e.seed_values.front()));
  }
  std::printf("%s  (%s)\n", r->config.c_str(), r->source.c_str());
  std::printf("balls %d, settling %s (%.3f s), driven %.3f s in %.1f s wall, %" PRId64 " steps\n", r->balls,
              r->settled_reused ? "reused" : "done", r->settle_time_s, r->sim_time_s, r->wall_s, r->steps);
  std::printf("%10s %10s %14s %12s %14s\n", "t0_s", "t1_s", "dissipated_W", "screened_W", "drive_power_W");
  for (const auto& w : r->windows)
    std::printf("%10.3f %10.3f %14.4g %12.4g %14.4g\n", w.t0_s, w.t1_s, w.dissipated_W, w.screened_W, w.drive_power_W);
  std::printf("dissipated %.4g ± %.4g W, screened %.4g ± %.4g W, drive %.4g ± %.4g W\n", r->dissipated_W.mean,
              r->dissipated_W.std, r->screened_W.mean, r->screened_W.std, r->drive_power_W.mean, r->drive_power_W.std);
  std::printf("screened at 0.5x / 2x the threshold: %.4g / %.4g W\n", r->screening_half_threshold_W,
              r->screening_double_threshold_W);
  std::printf("motor %.4g ± %.4g W (T w at the motor); work %.5g J = balls %.5g J + bodies' kinetic %.3g J + lateral "
              "elastic %.3g J + damper %.4g J + drag %.3g J (residual %.2g %% of the dissipation)\n",
              r->motor_power_W.mean, r->motor_power_W.std, r->motor_work_J, r->work_on_balls_J,
              r->body_kinetic_change_J, r->lateral_elastic_change_J, r->damper_dissipated_J, r->drag_dissipated_J,
              100 * twin::balance_relative(*r));
  if (r->powder_mass_g > 0)
    std::printf("per gram of powder (%.4g g): dissipated %.4g W/g, screened %.4g W/g\n", r->powder_mass_g,
                r->dissipated_W.mean / r->powder_mass_g, r->screened_W.mean / r->powder_mass_g);
  if (r->kind == twin::MillKind::attritor)
    std::printf("impeller %.2f ± %.2f rpm, torque %.4g ± %.4g N m\n", r->rpm_mean, r->rpm_std, r->torque_mean_Nm,
                r->torque_std_Nm);
  std::printf("dissipated power over 1 ms bins: std %.4g W, coefficient of variation %.3g\n", r->dissipated_1ms_std_W,
              r->dissipated_W.mean > 0 ? r->dissipated_1ms_std_W / r->dissipated_W.mean : 0.0);
  std::printf("events %" PRId64 ", above threshold %" PRId64 " (%.2f %% of their dissipated energy)\n", r->events,
              r->events_above_threshold, 100 * r->dissipated_above_threshold_fraction);
  for (const auto& f : r->files) std::printf("wrote %s\n", f.c_str());
  return 0;
}

int run_compare(const DemArgs& a) {
  auto cfg = load_mill_file(a.config, a.sets, TimeStepCheck::check);
  if (!cfg) return 1;
  twin::CompareOptions co;
  std::unique_ptr<Progress> bar;
  if (!run_options(a, *cfg, co.run, bar)) return 1;
  co.burst_start_s = a.burst_start_s;
  co.seeds = a.seeds;
  co.target_sem = a.target_sem;
  co.max_seeds = a.max_seeds;
  co.max_wall_s = a.max_wall_s;
  if (a.ensemble()) {
    co.run.progress = nullptr;  // one bar per run does not fit seeds running side by side
    if (!a.no_restart && a.restart.empty())
      co.restart_path_for = [](const twin::MillConfig& c) { return default_restart_path(c); };
  }
  auto r = twin::compare(a.burst, *cfg, co);
  bar->finish();
  if (!r) {
    std::fprintf(stderr, "%s\n", r.error().c_str());
    return 1;
  }
  if (const auto p = result_problem(r->twin)) {
    std::fprintf(stderr, "%s: %s\n", a.config.c_str(), p->c_str());
    return 1;
  }
  if (!a.out_dir.empty()) {
    auto f = twin::write_outputs(r->twin, a.out_dir);
    if (!f) {
      std::fprintf(stderr, "%s\n", f.error().c_str());
      return 1;
    }
    r->twin.files.insert(r->twin.files.end(), f->begin(), f->end());
  }
  const double k = 60.0 / (2.0 * 3.14159265358979323846);
  if (a.json_out) {
    json out = {{"burst", r->burst},
                {"config", r->twin.config},
                {"fit", {{"slope_Nm_per_rpm", number(r->fitted_slope_Nm_per_rpm)},
                         {"intercept_Nm", number(r->fitted_intercept_Nm)},
                         {"r2", number(r->fitted_r2)}}},
                {"torque_law", {{"saturation_torque_Nm", r->law.saturation_torque_Nm},
                                {"speed_bound_rpm", r->law.speed_bound_rad_s * k},
                                {"intercept_Nm", r->law.intercept_Nm},
                                {"slope_Nm_per_rpm", r->law.slope_Nm_s_per_rad / k}}},
                {"window_s", r->window_s},
                {"measured", {{"samples", r->measured_samples},
                              {"power_W", {{"mean", number(r->measured_power_W.mean)},
                                           {"std", number(r->measured_power_W.std)},
                                           {"sem", number(r->measured_power_sem_W)}}},
                              {"rpm", {{"min", r->measured_rpm.min}, {"max", r->measured_rpm.max}}},
                              {"torque_Nm", {{"min", r->measured_torque_Nm.min}, {"max", r->measured_torque_Nm.max}}}}},
                {"twin", {{"seeds", r->twin_seeds},
                          {"converged", r->twin_converged},
                          {"ended_by", r->twin_ended_by},
                          {"power_W", json{{"mean", number(r->twin_power_W.mean)}, {"std", number(r->twin_power_W.std)}}},
                          {"motor_power_W", {{"mean", number(r->twin_motor_power_W.mean)},
                                             {"std", number(r->twin_motor_power_W.std)},
                                             {"sem", number(r->twin_motor_power_sem_W)}}},
                          {"dissipated_W", {{"mean", number(r->twin_power_W.mean)},
                                            {"std", number(r->twin_power_W.std)},
                                            {"sem", number(r->twin_dissipated_sem_W)}}},
                          {"rpm", {{"min", number(r->twin_rpm.min)}, {"max", number(r->twin_rpm.max)}}},
                          {"torque_Nm", {{"min", number(r->twin_torque_Nm.min)}, {"max", number(r->twin_torque_Nm.max)}}}}},
                {"ratio", number(r->ratio)},
                {"ratio_sem", number(r->ratio_sem)},
                {"ratio_dissipated", number(r->ratio_dissipated)},
                {"run", twin::result_json(r->twin)}};
    std::printf("%s\n", out.dump(2).c_str());
    return 0;
  }
  std::printf("burst %s: fitted T = %.4g * rpm + %.4g N m (R^2 %.3f)\n", r->burst.c_str(), r->fitted_slope_Nm_per_rpm,
              r->fitted_intercept_Nm, r->fitted_r2);
  std::printf("window %.3f s (%d measured samples; the twin at 1 ms)\n", r->window_s, r->measured_samples);
  std::printf("T w at the motor, mean ± standard error of the mean (%zu blocks%s), 1 ms std; E_d beside it\n",
              r->twin.windows.size(), r->twin_seeds > 1 ? " per seed, all seeds' windows for the twin" : "");
  if (r->twin_seeds > 1 || a.target_sem > 0)
    std::printf("twin: ensemble of %d seeds, ended by %s%s\n", r->twin_seeds, r->twin_ended_by.c_str(),
                a.target_sem > 0 ? (r->twin_converged ? " (converged)" : " (NOT converged)") : "");
  std::printf("%-10s %22s %12s %22s %20s %22s\n", "", "T*w W", "std_W", "E_d W", "rpm range", "torque range N m");
  char pa[64], pb[64];
  std::snprintf(pa, sizeof pa, "%.4g ± %.2g", r->measured_power_W.mean, r->measured_power_sem_W);
  std::printf("%-10s %22s %12.4g %22s %9.2f..%-9.2f %10.4g..%-10.4g\n", "measured", pa, r->measured_power_W.std, "-",
              r->measured_rpm.min, r->measured_rpm.max, r->measured_torque_Nm.min, r->measured_torque_Nm.max);
  std::snprintf(pa, sizeof pa, "%.4g ± %.2g", r->twin_motor_power_W.mean, r->twin_motor_power_sem_W);
  std::snprintf(pb, sizeof pb, "%.4g ± %.2g", r->twin_power_W.mean, r->twin_dissipated_sem_W);
  std::printf("%-10s %22s %12.4g %22s %9.2f..%-9.2f %10.4g..%-10.4g\n", "twin", pa, r->twin_motor_power_W.std, pb,
              r->twin_rpm.min, r->twin_rpm.max, r->twin_torque_Nm.min, r->twin_torque_Nm.max);
  const double comb = std::hypot(r->measured_power_sem_W, r->twin_motor_power_sem_W);
  std::printf("ratio twin motor power / measured %.4g ± %.2g (difference %.4g ± %.2g W); twin E_d / measured %.4g\n",
              r->ratio, r->ratio_sem, r->twin_motor_power_W.mean - r->measured_power_W.mean, comb, r->ratio_dissipated);
  return 0;
}

// The flags run and compare share.
void declare_twin_flags(CLI::App& c, DemArgs& a) {
  c.add_option("--set", a.sets, "override a config key, KEY=VALUE (repeatable)")->take_all()->allow_extra_args(false);
  c.add_option("--duration", a.duration_s, "measuring time in s (default: run.windows x run.window_s)")
      ->check(CLI::Validator(
          [](std::string& v) -> std::string {
            char* end = nullptr;
            const double d = std::strtod(v.c_str(), &end);
            if (v.empty() || *end != '\0' || !std::isfinite(d) || !(d > 0) || d > 1e4)
              return "--duration '" + v + "' must be a number of seconds in (0, 1e4]";
            return {};
          },
          "SECONDS"));
  c.add_option("--threads", a.threads, "OpenMP threads (0: default)");
  c.add_option("--out", a.out_dir, "write series, histograms, plots (SVG) and VTK snapshots here");
  c.add_option("--restart", a.restart, "settled-state file (default: ~/.cache/milltwin/settled-<fingerprint>.txt)");
  c.add_option("--events", a.events,
               "write every contact event of the measuring time to this CSV (ball, partner kind, start, duration, "
               "mean and max normal force, dissipated energy)");
  c.add_flag("--no-restart", a.no_restart, "settle every time; write no restart file");
  c.add_flag("--json", a.json_out, "JSON on stdout");
  c.add_option("--seeds", a.seeds, "run an ensemble of N fill seeds (fill.seed, fill.seed+1, ...)")
      ->check(CLI::Range(1, 1000));
  c.add_option("--target-sem", a.target_sem,
               "add seeds until the standard error of the mean of E_d, relative to the mean, is at most F")
      ->check(CLI::Range(0.0, 1.0));
  c.add_option("--max-seeds", a.max_seeds, "at most this many seeds with --target-sem (default 16)")
      ->check(CLI::Range(1, 1000));
  c.add_option("--target-power", a.target_power,
               "the power --target-sem is asked of: dissipated (E_d, default) or screened")
      ->check(CLI::IsMember({"dissipated", "screened"}));
  c.add_option("--max-wall", a.max_wall_s, "with --target-sem: start no seeds after S seconds of wall time")
      ->check(CLI::NonNegativeNumber);
}

struct DemVerifyCommand final : Command {
  bool json_out = false;
  void declare(CLI::App& c) override { c.add_flag("--json", json_out, "a JSON array of the cases on stdout"); }
  int run() override { return run_verify(json_out); }
};

struct DemRunCommand final : Command {
  DemArgs a;
  void declare(CLI::App& c) override {
    c.add_option("CONFIG", a.config, "mill file (configs/mills/*.toml)")->required();
    declare_twin_flags(c, a);
    add_queue_flags(&c, a.queue);
    c.add_option("--convergence", a.convergence_dir,
                 "ensembles: write convergence.csv and convergence.svg (running mean of E_d ± its standard error "
                 "over the windows and the seeds) into DIR");
    c.add_flag("--series", a.series,
               "with --json: add the driven body's 1 ms series (motor_power_W, speed_rad_s) of the measuring "
               "time, each value exact (the jobs of calibrate drive)");
  }
  int run() override { return run_twin(a); }
};

struct DemCompareCommand final : Command {
  DemArgs a;
  void declare(CLI::App& c) override {
    c.add_option("BURST", a.burst, "measured burst CSV")->required();
    c.add_option("CONFIG", a.config, "responsive-attritor mill file")->required();
    c.add_option("--burst-start", a.burst_start_s, "start of the measured window in the burst, s (default 0)");
    declare_twin_flags(c, a);
  }
  int run() override { return run_compare(a); }
};

}  // namespace

void add_dem_commands(Commands& commands) {
  CLI::App& dem = commands.group(commands.app(), "dem", "The discrete element engine of the twin.");
  commands.add<DemVerifyCommand>(
      dem, "verify", "Run the engine's verification cases (closed forms, conservation, determinism); exit 1 if any fails.");
  commands.add<DemRunCommand>(dem, "run", "Run a mill twin: settle (or reuse), spin up, measure over windows.");
  commands.add<DemCompareCommand>(dem, "compare",
                                  "Fit a burst's torque-speed law, run the responsive twin with it, compare powers.");
  add_liggghts_commands(commands, dem);  // dem export / dem import (liggghts_cmd.cpp)
}

}  // namespace milltwin::cli
