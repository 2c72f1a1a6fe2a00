// `milltwin hopper run CONFIG [--set]... [--duration S] [--threads N] [--json] [--out DIR]`.
#include "hopper_cmd.hpp"

#include "command.hpp"

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "milltwin/contact/contact_keys.hpp"
#include "term.hpp"

namespace milltwin::cli {

namespace {

using json = nlohmann::ordered_json;

struct HopperArgs {
  std::string config, out_dir, export_fill, settled;
  std::vector<std::string> sets;
  double duration_s = 0;
  int threads = 0;
  bool json_out = false;
  bool profile = false;
};

json number(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

int run_hopper(const HopperArgs& a) {
  auto cfg = hopper::load_config(a.config, a.sets);
  if (!cfg) {
    std::fprintf(stderr, "%s\n", cfg.error().c_str());
    return 1;
  }
  hopper::RunOptions o;
  o.duration_s = a.duration_s;
  o.threads = a.threads;
  o.out_dir = a.out_dir;
  o.export_fill = a.export_fill;
  o.settled_path = a.settled;
  o.profile = a.profile;
  Progress bar("hopper", 1000, isatty(2) != 0);
  o.progress = [&bar](double f, const std::string& d) { bar.update(static_cast<std::size_t>(std::llround(f * 1000)), d); };
  auto r = hopper::run(cfg.value(), o);
  bar.finish();
  if (!r) {
    std::fprintf(stderr, "%s\n", r.error().c_str());
    return 1;
  }
  const hopper::RunResult& x = r.value();
  if (a.profile)
    std::fputs(dem::format_step_profile(x.step_profile, "hopper", x.particles, x.threads).c_str(), stderr);
  if (a.json_out) {
    std::printf("%s\n", hopper_json(x).dump(2).c_str());
  } else {
    std::printf("%s: %d beads, %.0f Hz at %.3f mm", x.name.c_str(), x.particles, x.frequency_Hz, x.amplitude_m * 1e3);
    if (x.amplitude2_m > 0) std::printf(" + %.0f Hz at %.3f mm", x.frequency2_Hz, x.amplitude2_m * 1e3);
    std::printf("\n  discharge rate %.0f +- %.0f beads/s (quasi-steady %.4f-%.4f s), discharged %.1f %%%s\n",
                x.discharge_rate_per_s.mean, x.discharge_rate_per_s.std, x.steady_t0_s, x.steady_t1_s,
                100 * x.discharged_fraction, x.jammed ? ", JAMMED" : "");
    std::printf("  spilled (left the hopper other than through the outlet) %d (%.1f %%), %d of them past the plane outside the outlet's footprint\n",
                x.spilled, 100 * x.spilled_fraction, x.spilled_at_plane);
    std::printf("  %.4f s simulated in %lld steps of %.3g s, wall %.1f s (%.3g particle-steps/s)\n", x.sim_time_s,
                static_cast<long long>(x.steps), x.time_step_s, x.wall_s, x.particle_steps_per_s);
    std::printf("  energy: work in %.4g J, dissipated %.4g J, left through the outlet %.4g J, residual %.3g J\n",
                x.work_in_J, x.dissipated_J, x.sink_energy_J, x.balance_residual_J);
    for (const auto& f : x.files)
      if (f.size() > 4 && f.substr(f.size() - 4) == ".svg") std::printf("  %s\n", f.c_str());
  }
  return 0;
}

}  // namespace

json hopper_contact_json(const dem::InteractionSettings& particle_particle, const dem::InteractionSettings& particle_wall) {
  return {{"particle_particle", contact::pair_json(particle_particle, dem::RollingModel::own)},
          {"particle_wall", contact::pair_json(particle_wall, dem::RollingModel::own)}};
}

json hopper_json(const hopper::RunResult& x) {
  json rate = json::array();
  for (std::size_t k = 0; k < x.rate_t_s.size(); ++k) rate.push_back({x.rate_t_s[k], x.rate_per_s[k]});
  return {{"config", x.config},
          {"name", x.name},
          {"contact", hopper_contact_json(x.particle_particle, x.particle_wall)},
          {"particles", x.particles},
          {"frequency_Hz", x.frequency_Hz},
          {"amplitude_mm", x.amplitude_m * 1e3},
          {"frequency2_Hz", x.frequency2_Hz},
          {"amplitude2_mm", x.amplitude2_m * 1e3},
          {"discharge_rate_per_s", {{"mean", number(x.discharge_rate_per_s.mean)}, {"std", number(x.discharge_rate_per_s.std)}}},
          {"steady_window_s", {x.steady_t0_s, x.steady_t1_s}},
          {"discharged_fraction", x.discharged_fraction},
          {"spilled", x.spilled},
          {"spilled_fraction", x.spilled_fraction},
          {"spilled_at_plane", x.spilled_at_plane},
          {"ramp_s", x.ramp_s},
          {"jammed", x.jammed},
          {"jammed_after_s", x.jammed ? number(x.jammed_at_s) : json(nullptr)},
          {"time_step_s", x.time_step_s},
          {"rayleigh_time_s", x.rayleigh_time_s},
          {"settle_s", x.settle_s},
          {"sim_time_s", x.sim_time_s},
          {"steps", x.steps},
          {"wall_s", x.wall_s},
          {"settle_wall_s", x.settle_wall_s},
          {"settled_reused", x.settled_reused},
          {"particle_steps_per_s", x.particle_steps_per_s},
          {"threads", x.threads},
          {"rate_series", rate},
          {"energy",
           {{"work_in_J", x.work_in_J},
            {"dissipated_J", x.dissipated_J},
            {"discharged_J", x.sink_energy_J},
            {"spilled_J", x.spilled_energy_J},
            {"mechanical_change_J", x.mechanical_change_J},
            {"balance_residual_J", x.balance_residual_J}}},
          {"files", x.files}};
}

namespace {

struct HopperRunCommand final : Command {
  HopperArgs a;
  void declare(CLI::App& run) override {
    run.add_option("CONFIG", a.config, "hopper file (configs/hopper/*.toml)")->required()->check(CLI::ExistingFile);
    run.add_option("--set", a.sets, "KEY=VALUE override of a hopper key (repeatable)");
    run.add_option("--duration", a.duration_s, "discharge time to simulate, s (default run.duration_s)")
        ->check(CLI::PositiveNumber);
    run.add_option("--threads", a.threads, "threads (default: OpenMP's)")->check(CLI::NonNegativeNumber);
    run.add_flag("--json", a.json_out, "the result as JSON on stdout");
    run.add_flag("--profile", a.profile,
                 "print where the discharge's steps spent their time (per stage and thread, us per step) to stderr");
    run.add_option("--out", a.out_dir, "write discharge_rate.csv, discharge_rate.svg and ParaView snapshots to DIR")
        ->option_text("DIR");
    run.add_option("--settled", a.settled,
                   "settled-fill cache: reuse the fill in FILE when its settle keys match, else settle and write it there")
        ->option_text("FILE");
    run.add_option("--export-fill", a.export_fill, "write the settled fill (x y z radius, m) to FILE (bench/hopper_liggghts.sh)")
        ->option_text("FILE");
  }
  int run() override { return run_hopper(a); }
};

}  // namespace

void add_hopper_commands(Commands& commands) {
  CLI::App& hopper = commands.group(commands.app(), "hopper", "The vibrating miniature hopper (hopper.md).");
  commands.add<HopperRunCommand>(hopper, "run", "Fill and settle the hopper, vibrate it, count the beads that fall out.");
}

}  // namespace milltwin::cli
