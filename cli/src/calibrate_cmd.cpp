// `milltwin calibrate rolling-ball EXPERIMENT.toml`: the ball–wall friction from a rocking
// ball's track (milltwin::calibrate; docs/calibration.md). Thin: read, fit, report, write.
#include "calibrate_cmd.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "commands.hpp"
#include "milltwin/calibrate/calibrate.hpp"
#include "term.hpp"

namespace milltwin::cli {

namespace {

using json = nlohmann::ordered_json;

struct Args {
  CLI::App* calibrate = nullptr;
  CLI::App* rolling = nullptr;
  std::string experiment, svg, toml_out;
  bool json_out = false, quiet = false;
};
Args& args() {
  static Args a;
  return a;
}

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

int run_rolling_ball() {
  const Args& a = args();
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
  const std::string svg = a.svg.empty() ? std::filesystem::path(a.experiment).stem().string() + "-fit.svg" : a.svg;
  const std::string fragment = calibrate::rolling_ball_toml_fragment(*e, *fit);
  if (!write_file(svg, calibrate::rolling_ball_svg(*e, *fit))) return kExitUsage;
  if (!a.toml_out.empty() && !write_file(a.toml_out, fragment)) return kExitUsage;
  if (a.json_out) {
    json f{{"static_friction", fitted(fit->static_friction)}, {"rolling_friction", fitted(fit->rolling_friction)}};
    if (fit->restitution) f["restitution"] = fitted(*fit->restitution);
    json out{{"fitted", f},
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
  std::printf("  wrote %s%s%s\n\n%s", svg.c_str(), a.toml_out.empty() ? "" : ", ", a.toml_out.c_str(), fragment.c_str());
  return kExitOk;
}

}  // namespace

void add_calibrate_commands(CLI::App& app) {
  Args& a = args();
  a.calibrate = app.add_subcommand("calibrate", "Fit the twin's interaction parameters to experiments (docs/calibration.md).");
  a.calibrate->require_subcommand(1);
  a.rolling = a.calibrate->add_subcommand(
      "rolling-ball", "Ball–wall static and rolling friction from the track of a ball rocking to rest in a horizontal vial.");
  a.rolling->add_option("EXPERIMENT", a.experiment, "experiment TOML (keys: docs/calibration.md)")->required();
  a.rolling->add_flag("--json", a.json_out, "the fit as JSON on stdout");
  a.rolling->add_option("--svg", a.svg, "picture of measured vs fitted peaks (default: <EXPERIMENT stem>-fit.svg)");
  a.rolling->add_option("--toml", a.toml_out, "also write the TOML fragment for a mill file here");
  a.rolling->add_flag("--quiet,-q", a.quiet, "no progress bar");
}

std::optional<int> run_calibrate_if_parsed() {
  const Args& a = args();
  if (!a.calibrate || !a.calibrate->parsed()) return std::nullopt;
  if (a.rolling->parsed()) return run_rolling_ball();
  return kExitUsage;
}

}  // namespace milltwin::cli
