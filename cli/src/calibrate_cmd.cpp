// `milltwin calibrate rolling-ball EXPERIMENT.toml`: the ball–wall friction from a rocking
// ball's track; `milltwin calibrate drive BURSTS... --config MILL.toml --fit KEY[=LO:HI]...`:
// mill keys from the drive's bursts (milltwin::calibrate; docs/calibration.md). Thin: read,
// fit, report, write.
#include "command.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "calibrate_queue.hpp"
#include "commands.hpp"
#include "milling_time.hpp"
#include "queue_cmd.hpp"
#include "milltwin/calibrate/calibrate.hpp"
#include "milltwin/contact/contact_keys.hpp"
#include "milltwin/twin/result_json.hpp"
#include "milltwin/replay/csv_burst.hpp"
#include "term.hpp"

namespace milltwin::cli {

namespace {

using json = nlohmann::ordered_json;

// The flags of `calibrate rolling-ball` and `calibrate drive` (each command owns one).
struct Args {
  // drive
  std::vector<std::string> bursts, fits, sets;
  std::vector<double> load_kg;
  std::string config, out, no_load_burst;
  double no_load_power_W = NAN, max_wall_s = 0, measuring_s = 1.0;
  int max_evaluations = 30, threads = 0, seeds = 1;
  bool quick = false;
  std::string experiment, svg, toml_out;
  bool json_out = false, quiet = false;
  bool measuring_given = false, max_evaluations_given = false, seeds_given = false;  // --measuring, --max-evaluations, --seeds given
  QueueFlags queue;  // drive: each evaluation's twins as run-queue jobs (calibrate_queue.hpp)
  // drive --track: one key followed burst by burst; the bursts' milling times (h)
  std::string track;
  std::vector<double> milling_time_h;
  double track_start = NAN;  // --start: the first burst's start (default the range's middle)
};
json number(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }
json fitted(const calibrate::Fitted& f) { return {{"value", number(f.value)}, {"sigma", number(f.sigma)}}; }

bool write_file(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
  out.close();
  if (!out) {
    std::fprintf(stderr, "milltwin calibrate: cannot write %s\n", path.c_str());
    return false;
  }
  return true;
}

int run_rolling_ball(const Args& a) {
  auto e = calibrate::load_rolling_ball(a.experiment);
  if (!e) {
    std::fprintf(stderr, "milltwin calibrate rolling-ball: %s\n", e.error().c_str());
    return kExitUsage;
  }
  const std::size_t np = e->fit_restitution ? 3 : 2;
  Progress bar("rolling-ball fit", static_cast<std::size_t>(e->max_evaluations + 2 * static_cast<int>(np)), !a.quiet);
  auto fit = calibrate::fit_rolling_ball(*e, [&](int done, int total, double best_rms) {
    (void)total;
    char d[64];
    std::snprintf(d, sizeof d, "best RMS %.3g mm", best_rms);
    bar.update(static_cast<std::size_t>(done), d);
  });
  bar.finish();
  if (!fit) {
    std::fprintf(stderr, "milltwin calibrate rolling-ball: %s\n", fit.error().c_str());
    return kExitUsage;
  }
  if (!fit->fits) {
    std::fprintf(stderr, "milltwin calibrate rolling-ball: %s: %s (nothing written)\n", a.experiment.c_str(),
                 fit->verdict.c_str());
    return kExitUsage;
  }
  if (fit->restitution && fit->restitution->sigma > e->restitution_max - e->restitution_min)
    std::fprintf(stderr,
                 "milltwin calibrate rolling-ball: warning: the track does not determine the restitution (sigma %.3g "
                 "exceeds its range): the ball never leaves the wall, so restitution barely acts; keep an assumed value\n",
                 fit->restitution->sigma);
  // Files only where asked for: nothing lands in the working directory unasked.
  const std::string& svg = a.svg;
  const std::string fragment = calibrate::rolling_ball_toml_fragment(*e, *fit);
  if (!svg.empty() && !write_file(svg, calibrate::rolling_ball_svg(*e, *fit))) return kExitUsage;
  if (!a.toml_out.empty() && !write_file(a.toml_out, fragment)) return kExitUsage;
  if (a.json_out) {
    json f{{"static_friction", fitted(fit->static_friction)}, {"rolling_friction", fitted(fit->rolling_friction)}};
    if (fit->restitution) f["restitution"] = fitted(*fit->restitution);
    // the ball-wall pair as fitted (its sub-models from the file, the fitted coefficients)
    dem::InteractionSettings pair = e->ball_wall;
    pair.static_friction = fit->static_friction.value;
    pair.rolling_friction = fit->rolling_friction.value;
    if (fit->restitution) pair.restitution = fit->restitution->value;
    json out{{"fitted", f},
             {"contact", {{"ball_wall", contact::pair_json(pair, pair.rolling_model.value_or(dem::RollingModel::relative))}}},
             {"correlation", number(fit->correlation)},
             {"residual_rms_mm", number(fit->residual_rms_mm)},
             {"evaluations", fit->evaluations},
             {"wall_s", fit->wall_s}};
    std::printf("%s\n", out.dump(2).c_str());
    return kExitOk;
  }
  std::printf("rolling-ball fit of %s (%s): %zu peaks, %d evaluations, %.1f s wall\n", e->name.c_str(),
              a.experiment.c_str(), e->track.height_mm.size(), fit->evaluations, fit->wall_s);
  std::printf("  static_friction  %.4f ± %.4f\n  rolling_friction %.4f ± %.4f\n", fit->static_friction.value,
              fit->static_friction.sigma, fit->rolling_friction.value, fit->rolling_friction.sigma);
  if (fit->restitution) std::printf("  restitution      %.3f ± %.3f\n", fit->restitution->value, fit->restitution->sigma);
  std::printf("  correlation (static, rolling) %.2f; residual RMS %.3f mm (track noise %.2g mm)\n", fit->correlation,
              fit->residual_rms_mm, e->height_noise_mm);
  std::printf("  peak   t_s   measured_mm  fitted_mm\n");
  for (std::size_t i = 0; i < e->track.height_mm.size(); ++i)
    std::printf("  %4zu %6.3f %10.2f %10.2f\n", i + 1, e->track.t_s[i], e->track.height_mm[i],
                e->track.height_mm[i] + fit->residual_mm[i]);
  std::string wrote = svg;
  if (!a.toml_out.empty()) wrote += (wrote.empty() ? "" : ", ") + a.toml_out;
  if (!wrote.empty()) std::printf("  wrote %s\n", wrote.c_str());
  std::printf("\n%s", fragment.c_str());
  return kExitOk;
}

// The fit's options from the flags, shared by --fit and --track: the mill file, fixed sets,
// the keys (`keys`: the --fit specs or the one --track spec), the bursts and their loads,
// the no-load power. Returns kExitOk or kExitUsage (the reason printed).
int drive_options(const Args& a, const std::vector<std::string>& keys, calibrate::DriveOptions& o) {
  o.config = a.config;
  o.sets = a.sets;
  o.threads = a.threads;
  o.max_wall_s = a.max_wall_s;
  o.measuring_s = a.measuring_s;
  o.max_evaluations = a.max_evaluations;
  o.seeds = a.seeds;
  if (a.quick) {
    // CI: one key, short runs, few evaluations (give it bursts of a light load: a small bed)
    if (keys.size() != 1) {
      std::fprintf(stderr, "milltwin calibrate drive: --quick fits exactly one --fit KEY\n");
      return kExitUsage;
    }
    o.spinup_s = 0.1;
    if (!a.measuring_given) o.measuring_s = 0.3;
    if (!a.max_evaluations_given) o.max_evaluations = 4;
    if (!a.seeds_given) o.seeds = 2;
  }
  for (const auto& f : keys) {
    auto k = calibrate::parse_fit_key(f, a.config);
    if (!k) {
      std::fprintf(stderr, "milltwin calibrate drive: %s\n", k.error().c_str());
      return kExitUsage;
    }
    o.keys.push_back(*k);
  }
  if (!a.load_kg.empty() && a.load_kg.size() != 1 && a.load_kg.size() != a.bursts.size()) {
    std::fprintf(stderr, "milltwin calibrate drive: give --load-kg once for all bursts or once per burst\n");
    return kExitUsage;
  }
  for (std::size_t i = 0; i < a.bursts.size(); ++i) {
    calibrate::DriveBurst b;
    b.file = a.bursts[i];
    std::optional<double> powder;
    if (!a.load_kg.empty()) {
      b.load_kg = a.load_kg.size() == 1 ? a.load_kg[0] : a.load_kg[i];
    } else if (auto l = calibrate::batch_load_kg(b.file, &powder)) {
      b.load_kg = *l;
      b.powder_mass_g = powder;
    } else {
      std::fprintf(stderr,
                   "milltwin calibrate drive: %s: no ball load: give --load-kg or batch.ball_load_kg in the batch.toml "
                   "beside it\n",
                   b.file.c_str());
      return kExitUsage;
    }
    o.bursts.push_back(b);
  }
  if (!std::isnan(a.no_load_power_W)) o.no_load_power_W = a.no_load_power_W;
  if (!a.no_load_burst.empty()) {
    try {
      const auto nb = replay::read_csv_burst(a.no_load_burst);
      double m = 0;
      for (double p : nb.power_W) m += p;
      o.no_load_power_W = m / static_cast<double>(nb.power_W.size());
    } catch (const std::exception& e) {
      std::fprintf(stderr, "milltwin calibrate drive: --no-load: %s\n", e.what());
      return kExitUsage;
    }
  }
  return kExitOk;
}

// The run queue of a drive fit: the mill file's [runqueue] table, --queue-config's, the
// flags; none of them naming an executor: the twins run in this process.
int drive_queue(const Args& a, runqueue::Settings& qs, bool& queued) {
  QueueFlags qf = a.queue;
  qf.settings_file = a.config;
  if (const auto e = queue_settings(qf, qs, queued); !e.empty()) {
    std::fprintf(stderr, "milltwin calibrate drive: %s\n", e.c_str());
    return kExitUsage;
  }
  return kExitOk;
}

int run_drive(Args& a) {
  calibrate::DriveOptions o;
  if (const int rc = drive_options(a, a.fits, o); rc != kExitOk) return rc;
  runqueue::Settings qs;
  bool queued = false;
  if (const int rc = drive_queue(a, qs, queued); rc != kExitOk) return rc;
  // hundredths of an evaluation, so that the bar moves (and "time left" is estimated) within one
  Progress bar("drive fit" + (queued ? " (" + qs.executor + ")" : std::string()),
               100 * static_cast<std::size_t>(o.max_evaluations + 2 * static_cast<int>(o.keys.size())), !a.quiet);
  int evaluations_done = 0;
  double best_chi2 = INFINITY;
  o.progress = [&](int done, int total, double best, double wall, double running) {
    (void)total;
    (void)wall;
    evaluations_done = done;
    best_chi2 = best;
    char d[96];
    std::snprintf(d, sizeof d, "evaluations %d, best chi2 %.3g", done, best);
    bar.update(static_cast<std::size_t>(100 * done + std::lround(100 * std::clamp(running, 0.0, 0.99))), d);
  };
  QueueTally tally;
  if (queued)
    o.run_twins = drive_twin_runner(qs, [&](const runqueue::Progress& p) {
      // the running evaluation's jobs: done / running / pending / failed, as dem run and scaleup show them
      char d[160];
      std::snprintf(d, sizeof d, "evaluations %d, best chi2 %.3g; jobs done %d (cached %d), running %d, pending %d, failed %d%s",
                    evaluations_done, best_chi2, p.done, p.cached, p.running, p.pending, p.failed,
                    p.retries ? (", retries " + std::to_string(p.retries)).c_str() : "");
      const double frac = p.total > 0 ? static_cast<double>(p.done) / p.total : 0.0;
      bar.update(static_cast<std::size_t>(100 * evaluations_done + std::lround(100 * std::clamp(frac, 0.0, 0.99))), d);
    }, tally);
  auto fit = calibrate::fit_drive(o);
  bar.finish();
  if (!fit) {
    std::fprintf(stderr, "milltwin calibrate drive: %s\n", fit.error().c_str());
    return kExitUsage;
  }
  std::string queue_line;
  if (queued) {
    char q[256];
    std::snprintf(q, sizeof q, "run queue (%s): %d jobs over %d evaluation(s), %d from the result cache (%s), %d resubmitted",
                  qs.executor.c_str(), tally.jobs, tally.submissions, tally.cached,
                  tally.cached == tally.jobs ? "a re-run: nothing ran" : tally.cached > 0 ? "reused" : "none cached yet",
                  tally.retries);
    queue_line = q;
    std::fprintf(stderr, "milltwin calibrate drive: %s\n", q);
  }
  std::string toml;
  if (!a.out.empty()) {
    auto t = calibrate::calibrated_mill_toml(o, *fit);
    if (!t) {
      std::fprintf(stderr, "milltwin calibrate drive: %s\n", t.error().c_str());
      return kExitUsage;
    }
    toml = *t;
  }
  const std::string& svg = a.svg;  // only when asked for (--svg)
  if (!svg.empty() && !write_file(svg, calibrate::drive_svg(*fit))) return kExitUsage;
  if (!a.out.empty() && !write_file(a.out, toml)) return kExitUsage;
  const std::string fragment = calibrate::drive_toml_fragment(*fit);
  if (!a.toml_out.empty() && !write_file(a.toml_out, fragment)) return kExitUsage;
  if (a.json_out) {
    json f = json::object();
    for (std::size_t k = 0; k < fit->keys.size(); ++k) f[fit->keys[k].key] = fitted(fit->fitted[k]);
    json rows = json::array();
    auto target = [](const calibrate::Target& t) {
      return json{{"measured", number(t.measured)}, {"measured_se", number(t.measured_se)}, {"twin", number(t.twin)},
                  {"twin_se", number(t.twin_se)}};
    };
    for (const auto& r : fit->bursts)
      rows.push_back({{"burst", r.file}, {"load_kg", r.load_kg}, {"power_mean_W", target(r.power_mean_W)},
                      {"power_std_W", target(r.power_std_W)}, {"rpm_mean", target(r.rpm_mean)},
                      {"law", {{"slope_Nm_per_rpm", number(r.law_slope_Nm_per_rpm)}, {"intercept_Nm", number(r.law_intercept_Nm)}}}});
    // the contacts of the fitted twin: the mill file, its fixed overrides and the fitted values
    const auto fitted_cfg = twin::load_config(o.config, calibrate::fitted_sets(o, *fit));
    json out{{"fitted", f},           {"chi2", number(fit->chi2)},      {"dof", fit->dof},
             {"contact", fitted_cfg ? twin::contact_json(twin::contact_record(*fitted_cfg)) : json(nullptr)},
             {"bursts", rows},        {"evaluations", fit->evaluations}, {"seeds", fit->seeds}, {"wall_s", fit->wall_s},
             {"stopped_by_max_wall", fit->stopped_by_wall}, {"no_load_subtracted", fit->no_load_subtracted},
             {"notes", fit->notes}};
    if (queued)
      out["queue"] = {{"executor", qs.executor}, {"jobs", tally.jobs}, {"submissions", tally.submissions},
                      {"from_cache", tally.cached}, {"retries", tally.retries}};
    std::printf("%s\n", out.dump(2).c_str());
    return kExitOk;
  }
  std::printf("drive calibration of %s against %zu burst(s): %d evaluations of %d seed(s) per burst, %.1f s wall%s\n",
              a.config.c_str(), o.bursts.size(), fit->evaluations, fit->seeds, fit->wall_s, fit->stopped_by_wall ? " (stopped by --max-wall)" : "");
  for (std::size_t k = 0; k < fit->keys.size(); ++k)
    std::printf("  %s = %.6g ± %.3g   (range %g:%g)\n", fit->keys[k].key.c_str(), fit->fitted[k].value, fit->fitted[k].sigma,
                fit->keys[k].lo, fit->keys[k].hi);
  std::printf("  chi2 %.3g for %d degrees of freedom\n", fit->chi2, fit->dof);
  std::printf("  %-40s %7s %21s %21s %21s\n", "burst", "load_kg", "power_W meas/twin", "std_1ms_W meas/twin",
              "rpm meas/twin");
  for (const auto& r : fit->bursts)
    std::printf("  %-40s %7.2f %10.3g %10.3g %10.3g %10.3g %10.4g %10.4g\n",
                std::filesystem::path(r.file).filename().string().c_str(), r.load_kg, r.power_mean_W.measured,
                r.power_mean_W.twin, r.power_std_W.measured, r.power_std_W.twin, r.rpm_mean.measured, r.rpm_mean.twin);
  for (const auto& n : fit->notes) std::printf("  note: %s\n", n.c_str());
  if (queued) std::printf("  %s\n", queue_line.c_str());
  std::string wrote = svg;
  for (const std::string* f : {&a.out, &a.toml_out})
    if (!f->empty()) wrote += (wrote.empty() ? "" : ", ") + *f;
  if (!wrote.empty()) std::printf("  wrote %s\n", wrote.c_str());
  std::printf("\n%s", fragment.c_str());
  return kExitOk;
}

// `calibrate drive --track KEY[=LO:HI] BURSTS...`: the key fitted to each burst in turn,
// warm-started from the previous burst's value; a table (or --json) of burst, milling time,
// value, sigma, chi2 and the trend against milling time; --svg draws it.
int run_track(Args& a) {
  if (!a.out.empty() || !a.toml_out.empty()) {
    std::fprintf(stderr, "milltwin calibrate drive: --out and --toml write one calibrated value: use them with --fit, not --track\n");
    return kExitUsage;
  }
  calibrate::TrackOptions t;
  if (const int rc = drive_options(a, {a.track}, t.drive); rc != kExitOk) return rc;
  if (!a.milling_time_h.empty() && a.milling_time_h.size() != a.bursts.size()) {
    std::fprintf(stderr, "milltwin calibrate drive: give --milling-time once per burst (%zu bursts, %zu times)\n", a.bursts.size(),
                 a.milling_time_h.size());
    return kExitUsage;
  }
  // each burst's milling time: --milling-time, else its file name ("..._t1.5h.csv"), else none
  // (then the bursts are plotted in batch order and no trend is fitted)
  for (std::size_t i = 0; i < a.bursts.size(); ++i)
    t.milling_time_h.push_back(a.milling_time_h.empty() ? milling_time_from_name(a.bursts[i])
                                                        : std::optional<double>(a.milling_time_h[i]));
  if (!std::isnan(a.track_start)) {
    const auto& k = t.drive.keys[0];
    if (!(a.track_start >= k.lo && a.track_start <= k.hi)) {
      std::fprintf(stderr, "milltwin calibrate drive: --start %g lies outside %s's range %g:%g\n", a.track_start, k.key.c_str(),
                   k.lo, k.hi);
      return kExitUsage;
    }
    t.start = a.track_start;
  }
  runqueue::Settings qs;
  bool queued = false;
  if (const int rc = drive_queue(a, qs, queued); rc != kExitOk) return rc;
  const std::size_t per_burst = static_cast<std::size_t>(t.drive.max_evaluations + 2);
  Progress bar("drive track" + (queued ? " (" + qs.executor + ")" : std::string()), per_burst * a.bursts.size(), !a.quiet);
  t.progress = [&](std::size_t burst, std::size_t bursts, int done, int total) {
    (void)total;
    char d[96];
    std::snprintf(d, sizeof d, "burst %zu of %zu, evaluation %d", burst + 1, bursts, done);
    bar.update(burst * per_burst + static_cast<std::size_t>(std::max(0, done)), d);
  };
  QueueTally tally;
  if (queued) t.drive.run_twins = drive_twin_runner(qs, [](const runqueue::Progress&) {}, tally);
  auto r = calibrate::track_drive(t);
  bar.finish();
  if (!r) {
    std::fprintf(stderr, "milltwin calibrate drive: %s\n", r.error().c_str());
    return kExitUsage;
  }
  if (!a.svg.empty() && !write_file(a.svg, calibrate::track_svg(*r))) return kExitUsage;
  const auto& key = r->key;
  const auto& tr = r->trend;
  if (a.json_out) {
    json rows = json::array();
    for (const auto& st : r->steps) {
      json row{{"burst", st.file},
               {"milling_time_h", st.milling_time_h ? number(*st.milling_time_h) : json(nullptr)},
               {"value", st.identifiable ? number(st.value) : json(nullptr)},
               {"sigma", st.identifiable ? number(st.sigma) : json(nullptr)},
               {"chi2", number(st.chi2)},
               {"dof", st.dof},
               {"identifiable", st.identifiable},
               {"why", st.identifiable ? json(nullptr) : json(st.why)},
               {"on_bound", st.on_bound},
               {"start", number(st.start)},
               {"chi2_span", number(st.chi2_span)},
               {"evaluations", st.evaluations},
               {"power_mean_W", {{"measured", number(st.burst.power_mean_W.measured)}, {"twin", number(st.burst.power_mean_W.twin)}}},
               {"wall_s", st.wall_s},
               {"notes", st.notes}};
      rows.push_back(row);
    }
    json out{{"key", key.key},
             {"bounds", {key.lo, key.hi}},
             {"bursts", rows},
             {"trend",
              {{"n", tr.n},
               {"slope_per_h", number(tr.slope_per_h)},
               {"slope_stderr", number(tr.slope_stderr)},
               {"intercept", number(tr.intercept)},
               {"intercept_stderr", number(tr.intercept_stderr)},
               {"chi2", number(tr.chi2)},
               {"dof", tr.dof},
               {"p_value", number(tr.p_value)},
               {"valid", tr.valid},
               {"why", tr.valid ? json(nullptr) : json(tr.why)}}},
             {"seeds", std::max(1, t.drive.seeds)},
             {"wall_s", r->wall_s}};
    if (queued)
      out["queue"] = {{"executor", qs.executor}, {"jobs", tally.jobs}, {"submissions", tally.submissions},
                      {"from_cache", tally.cached}, {"retries", tally.retries}};
    std::printf("%s\n", out.dump(2).c_str());
    return kExitOk;
  }
  std::printf("drive tracking of %s (range %g:%g) over %zu burst(s) of %s: %.1f s wall\n", key.key.c_str(), key.lo, key.hi,
              r->steps.size(), a.config.c_str(), r->wall_s);
  std::printf("  %-36s %14s %12s %10s %9s %4s %5s\n", "burst", "milling_time_h", "value", "sigma", "chi2", "dof", "evals");
  for (const auto& st : r->steps) {
    const std::string name = std::filesystem::path(st.file).filename().string();
    char when[32] = "-";
    if (st.milling_time_h) std::snprintf(when, sizeof when, "%.4g", *st.milling_time_h);
    if (st.identifiable)
      std::printf("  %-36s %14s %12.5g %10.3g %9.3g %4d %5d%s\n", name.c_str(), when, st.value, st.sigma, st.chi2, st.dof,
                  st.evaluations, st.on_bound ? "  on a bound: the burst may want a value beyond it" : "");
    else
      std::printf("  %-36s %14s   not identifiable: %s\n", name.c_str(), when, st.why.c_str());
  }
  if (tr.valid)
    std::printf("  trend: %.4g ± %.2g per h (p = %.2g, %zu bursts; intercept %.5g ± %.2g)\n", tr.slope_per_h, tr.slope_stderr,
                tr.p_value, tr.n, tr.intercept, tr.intercept_stderr);
  else
    std::printf("  no trend: %s\n", tr.why.c_str());
  if (!a.svg.empty()) std::printf("  wrote %s\n", a.svg.c_str());
  return kExitOk;
}

struct RollingBallCommand final : Command {
  Args a;
  void declare(CLI::App& c) override {
    c.add_option("EXPERIMENT", a.experiment, "experiment TOML (keys: calibration.md)")->required();
    c.add_flag("--json", a.json_out, "the fit as JSON on stdout");
    c.add_option("--svg", a.svg, "write a picture of measured vs fitted peaks to FILE (none without it)");
    c.add_option("--toml", a.toml_out, "also write the TOML fragment for a mill file here");
    c.add_flag("--quiet,-q", a.quiet, "no progress bar");
  }
  int run() override { return run_rolling_ball(a); }
};

struct DriveCommand final : Command {
  Args a;
  CLI::App* cmd = nullptr;
  void declare(CLI::App& c) override {
    cmd = &c;
    c.add_option("BURSTS", a.bursts, "drive bursts (CSV, csv-format.md)")->required()->check(CLI::ExistingFile);
    c.add_option("--config", a.config, "the mill file (impeller.drive = \"responsive\")")->required()->check(CLI::ExistingFile);
    c.add_option("--fit", a.fits, "KEY or KEY=LO:HI: a numeric key of the mill file to fit (repeatable)");
    c.add_option("--track", a.track,
                 "KEY or KEY=LO:HI: fit this one key to each burst in turn, warm-started from the previous burst's value, "
                 "and its trend against milling time (instead of --fit)");
    c.add_option("--start", a.track_start,
                 "--track: the first burst's start value (a prior, e.g. the coating's table value; default the range's middle)");
    c.add_option("--milling-time", a.milling_time_h,
                 "--track: each burst's milling time in hours, once per burst (default: from the file name, ..._t1.5h.csv)");
    c.add_option("--set", a.sets, "KEY=VALUE: a fixed override of the mill file (repeatable)");
    c.add_option("--load-kg", a.load_kg, "ball load per burst (once for all, or once per burst; default: batch.toml)");
    c.add_option("--no-load-power-W", a.no_load_power_W, "the empty mill's power, subtracted from the measured");
    c.add_option("--no-load", a.no_load_burst, "a burst of the empty mill: its mean power is subtracted")->check(CLI::ExistingFile);
    c.add_option("--measuring", a.measuring_s, "simulated seconds per burst and evaluation (default 1)")->check(CLI::PositiveNumber);
    c.add_option("--seeds", a.seeds, "fill seeds per burst and evaluation, the same at every evaluation (default 1; --quick: 2)")
        ->check(CLI::Range(1, 64));
    c.add_option("--max-evaluations", a.max_evaluations, "optimiser evaluations at most (default 30)")->check(CLI::PositiveNumber);
    c.add_option("--max-wall", a.max_wall_s, "stop after S seconds of wall time with the best point so far")->check(CLI::PositiveNumber);
    c.add_option("--out", a.out, "write the calibrated mill TOML here");
    c.add_option("--svg", a.svg, "write measured vs twin power against load to FILE (none without it)");
    c.add_option("--toml", a.toml_out, "also write the fitted keys as a TOML fragment for a mill file here");
    c.add_option("--threads", a.threads, "DEM threads (default: OpenMP's)");
    c.add_flag("--quick", a.quick, "CI mode: one key, 0.1 s spin-up, 0.3 s runs, 2 seeds, 4 evaluations (+ 2 probes)");
    c.add_flag("--json", a.json_out, "the fit as JSON on stdout");
    c.add_flag("--quiet,-q", a.quiet, "no progress bar");
    add_queue_flags(&c, a.queue);  // each evaluation's bursts x seeds as run-queue jobs (docs/calibration.md)
  }
  int run() override {
    a.measuring_given = cmd->count("--measuring") > 0;
    a.max_evaluations_given = cmd->count("--max-evaluations") > 0;
    a.seeds_given = cmd->count("--seeds") > 0;
    if (a.fits.empty() == a.track.empty()) {
      std::fprintf(stderr, "milltwin calibrate drive: give --fit KEY (one fit over every burst) or --track KEY (one fit per burst), "
                           "one of the two\n");
      return kExitUsage;
    }
    if (!a.track.empty()) return run_track(a);
    if (!a.milling_time_h.empty() || !std::isnan(a.track_start)) {
      std::fprintf(stderr, "milltwin calibrate drive: --milling-time and --start go with --track\n");
      return kExitUsage;
    }
    return run_drive(a);
  }
};

}  // namespace

void add_calibrate_commands(Commands& commands) {
  CLI::App& calibrate = commands.group(commands.app(), "calibrate",
                                       "Fit the twin's interaction parameters to experiments (calibration.md).");
  commands.add<RollingBallCommand>(
      calibrate, "rolling-ball",
      "Ball–wall static and rolling friction from the track of a ball rocking to rest in a horizontal vial.");
  commands.add<DriveCommand>(
      calibrate, "drive", "Fit numeric mill-file keys so that the responsive twin reproduces the bursts' power and speed.");
  add_calibrate_hopper(commands, calibrate);
}

}  // namespace milltwin::cli
