// dem export --liggghts / dem import --liggghts: thin over milltwin::liggghts.
#include "liggghts_cmd.hpp"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "dem_cmd.hpp"
#include "dem_stability.hpp"
#include "milltwin/liggghts/liggghts.hpp"

namespace milltwin::cli {

namespace {

using json = nlohmann::ordered_json;

struct Args {
  std::string dir, config, restart, rolling_form;
  std::vector<std::string> sets;
  int threads = 0, sides = 24, rings = 6;
  bool no_restart = false, json_out = false;
};

json number(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

int run_export(const Args& g) {
  auto cfg = load_mill_file(g.config, g.sets, TimeStepCheck::skip);
  if (!cfg) return 1;
  // refuse before settling: what cannot be exported is known from the config alone
  if (const std::string why = liggghts::export_refusal(*cfg); !why.empty()) {
    std::fprintf(stderr, "milltwin dem export: %s\n", why.c_str());
    return 1;
  }
  const std::string restart = g.no_restart ? std::string() : (g.restart.empty() ? default_restart_path(*cfg) : g.restart);
  bool reused = false;
  auto st = twin::settled_state(*cfg, restart, g.threads, &reused);
  if (!st) {
    std::fprintf(stderr, "%s\n", st.error().c_str());
    return 1;
  }
  liggghts::ExportOptions o;
  o.stl_sides = g.sides;
  o.stl_cap_rings = g.rings;
  o.rolling_form = g.rolling_form;
  {
    std::ifstream in(g.config);
    std::ostringstream ss;
    ss << in.rdbuf();
    o.config_text = ss.str();
    for (const auto& s : g.sets) o.config_text += "# --set " + s + "\n";
  }
  auto r = liggghts::export_deck(*cfg, *st, g.dir, o);
  if (!r) {
    std::fprintf(stderr, "%s\n", r.error().c_str());
    return 1;
  }
  std::fprintf(stderr,
               "%s: %d balls (settled state %s), impeller %d triangles (facets within %.3g mm of the capsules); run "
               "`cd %s && mpirun -np N liggghts -in in.milltwin`, then `milltwin dem import --liggghts %s`\n",
               cfg->name.c_str(), r->balls, reused ? "reused" : "settled now", r->stl_triangles,
               r->stl_max_radius_error_m * 1e3, g.dir.c_str(), g.dir.c_str());
  for (const auto& [name, p] : {std::pair{"ball_ball", &cfg->ball_ball}, std::pair{"ball_wall", &cfg->ball_wall}}) {
    const std::string model = liggghts::twin_rolling_model(*p, cfg->rolling_model);
    const std::string form = liggghts::liggghts_rolling_form(*p, cfg->rolling_model, g.rolling_form);
    if ((model == "relative" && form == "cdt") || (model == "epsd" && form == "epsd")) continue;
    std::fprintf(stderr,
                 "note: contact.%s: LIGGGHTS runs rolling friction %s, which is not this twin's \"%s\" (cdt is "
                 "\"relative\", epsd is \"epsd\"): compare with `milltwin dem run ... --set "
                 "contact.rolling_model=%s`\n",
                 name, form.c_str(), model.c_str(), form == "epsd" || form == "epsd2" ? "epsd" : "relative");
  }
  for (const auto& f : r->files) std::printf("wrote %s\n", f.c_str());
  return 0;
}

int run_import(const Args& g) {
  auto r = liggghts::import_run(g.dir);
  if (!r) {
    std::fprintf(stderr, "%s\n", r.error().c_str());
    return 1;
  }
  if (g.json_out) {
    json w = json::array();
    for (const auto& x : r->windows)
      w.push_back({{"t0_s", x.t0_s},
                   {"t1_s", x.t1_s},
                   {"dissipated_W", nullptr},
                   {"screened_W", nullptr},
                   {"drive_power_W", number(x.drive_power_W)},
                   {"motor_power_W", number(x.drive_power_W)},
                   {"kinetic_J", number(x.kinetic_J)},
                   {"rotational_J", number(x.rotational_J)}});
    const json none = {{"mean", nullptr}, {"std", nullptr}};
    const json drive = {{"mean", number(r->drive_power_W.mean)},
                        {"std", number(r->drive_power_W.std)},
                        {"sem", number(r->drive_power_sem_W)}};
    json out = {
        {"config", r->config},
        {"source", r->source},
        {"kind", r->kind},
        {"engine", "liggghts"},
        {"ranks", r->ranks},
        {"balls", r->balls},
        {"settle_time_s", nullptr},
        {"sim_time_s", r->sim_time_s},
        {"wall_s", r->wall_s},
        {"wall_s_per_sim_s", r->sim_time_s > 0 ? number(r->wall_s / r->sim_time_s) : json(nullptr)},
        {"steps", r->steps},
        {"windows", w},
        {"dissipated_W", none},
        {"screened_W", none},
        {"drive_power_W", drive},
        {"motor_power_W", drive},
        {"drive_power_1ms_std_W", number(r->power_1ms_std_W)},
        {"impeller",
         {{"rpm_mean", r->speed_rpm},
          {"rpm_std", 0.0},
          {"torque_mean_Nm", number(r->torque_Nm.mean)},
          {"torque_std_Nm", number(r->torque_Nm.std)}}},
        {"kinetic_energy", {{"translational_mean_J", number(r->kinetic_mean_J)},
                            {"rotational_mean_J", number(r->rotational_mean_J)}}},
        {"energy", nullptr},
        {"events", nullptr},
        {"not_available",
         {{"dissipated_W", "LIGGGHTS does not book the energy dissipated in contacts (damping, sliding, rolling)"},
          {"screened_W", "needs the dissipation by contact event, which LIGGGHTS does not book"},
          {"energy", "no energy balance: LIGGGHTS books no dissipation by mechanism"},
          {"events", "LIGGGHTS keeps no contact events with their peak force and dissipated energy"}}}};
    std::printf("%s\n", out.dump(2).c_str());
    return 0;
  }
  std::printf("%s  (%s), LIGGGHTS on %d rank(s)\n", r->config.c_str(), r->source.c_str(), r->ranks);
  std::printf("balls %d, driven %.4f s in %.1f s wall (%.3g s wall per simulated s), %lld steps\n", r->balls,
              r->sim_time_s, r->wall_s, r->sim_time_s > 0 ? r->wall_s / r->sim_time_s : 0.0,
              static_cast<long long>(r->steps));
  std::printf("%10s %10s %14s %12s %12s\n", "t0_s", "t1_s", "drive_power_W", "kinetic_J", "rotational_J");
  for (const auto& w : r->windows)
    std::printf("%10.3f %10.3f %14.4g %12.4g %12.4g\n", w.t0_s, w.t1_s, w.drive_power_W, w.kinetic_J, w.rotational_J);
  std::printf("drive %.4g ± %.2g W (standard error over %zu windows; window std %.4g W); impeller torque %.4g N m\n",
              r->drive_power_W.mean, r->drive_power_sem_W, r->windows.size(), r->drive_power_W.std, r->torque_Nm.mean);
  std::printf("not available from LIGGGHTS: dissipated and screened power, energy books, contact events\n");
  return 0;
}

struct DemExportCommand final : Command {
  Args g;
  void declare(CLI::App& c) override {
    c.add_option("--liggghts", g.dir, "the folder to write the deck into")->required()->option_text("DIR");
    c.add_option("CONFIG", g.config, "mill file (configs/mills/*.toml)")->required();
    c.add_option("--set", g.sets, "override a config key, KEY=VALUE (repeatable)")->take_all()->allow_extra_args(false);
    c.add_option("--threads", g.threads, "threads for settling (0: default)");
    c.add_option("--restart", g.restart, "settled-state file (default: ~/.cache/milltwin/settled-<fingerprint>.txt)");
    c.add_flag("--no-restart", g.no_restart, "settle now; write no restart file");
    c.add_option("--stl-sides", g.sides, "facets around each impeller capsule (default 24)")->check(CLI::Range(6, 720));
    c.add_option("--stl-rings", g.rings, "latitude rings of each capsule end (default 6)")->check(CLI::Range(1, 180));
    c.add_option("--liggghts-rolling", g.rolling_form,
                 "LIGGGHTS's rolling friction for both pairs (default: each pair's counterpart, relative -> cdt, "
                 "epsd -> epsd; own -> cdt)")
        ->check(CLI::IsMember({"cdt", "epsd", "epsd2"}))
        ->option_text("cdt|epsd|epsd2");
  }
  int run() override { return run_export(g); }
};

struct DemImportCommand final : Command {
  Args g;
  void declare(CLI::App& c) override {
    c.add_option("--liggghts", g.dir, "the folder the deck ran in")->required()->option_text("DIR");
    c.add_flag("--json", g.json_out, "JSON on stdout (dem run's fields; those LIGGGHTS cannot fill are null)");
  }
  int run() override { return run_import(g); }
};

}  // namespace

void add_liggghts_commands(Commands& commands, CLI::App& dem) {
  commands.add<DemExportCommand>(dem, "export",
                                 "Write a LIGGGHTS input deck of a constant-speed attritor twin (DIR/in.milltwin)");
  commands.add<DemImportCommand>(dem, "import", "Read a LIGGGHTS run of an exported deck back into dem run's summary");
}

}  // namespace milltwin::cli
