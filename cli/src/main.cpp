// milltwin: the command-line entry point. Parses flags; the work is in the subcommands.
#include <CLI/CLI.hpp>

#include <cstdio>

#include "calibrate_cmd.hpp"
#include "commands.hpp"
#include "dem_cmd.hpp"
#include "hopper_cmd.hpp"
#include "scaleup_cmd.hpp"
#include "simulate_cmd.hpp"

using namespace milltwin;

namespace {

// Settings = defaults, then the --config file, then flags (only those given).
pipeline::Settings settings_from(const std::string& config_path) {
  pipeline::Settings s;
  if (!config_path.empty()) s = pipeline::load_settings(config_path, s);
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"milltwin: milling-progress indicators and physics twin of a ball mill's drive signals.\n"
               "Docs: docs/cli.md, docs/config.md, docs/csv-format.md, docs/schema.md"};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string("milltwin ") + MILLTWIN_VERSION);

  // replay
  auto* replay = app.add_subcommand("replay", "Replay recorded CSV bursts: indicators, stored in SQLite, reported.\n"
                                              "Without FILE, replays the bundled sample bursts (one batch per folder).");
  std::string r_config, r_db, r_batch, r_delim, r_time_col, r_time_unit, r_rpm_col, r_torque_col, r_power_col;
  double r_window = 0, r_period = 0, r_gap = 0;
  cli::ReplayArgs rargs;
  replay->add_option("--db", r_db, "SQLite database file (default: store.db of the config, milltwin.db)");
  replay->add_option("--config", r_config, "TOML settings file (keys: docs/config.md)")->check(CLI::ExistingFile);
  replay->add_option("--batch", r_batch, "batch the bursts belong to (default: batch.name, 'default')");
  replay->add_option("--milling-time", rargs.milling_time_h,
                     "milling time in hours: once for all files or once per file in order "
                     "(default: from a '_t<H>h' token in the file name)")
      ->check(CLI::NonNegativeNumber)
      ->allow_extra_args(false);  // one value per --milling-time; FILEs are not numbers
  replay->add_flag("--json", rargs.json, "one JSON object per burst on stdout");
  replay->add_flag("--quiet,-q", rargs.quiet, "no notices or progress on stderr (warnings and errors still shown)");
  bool r_no_raw = false;
  replay->add_flag("--no-raw-samples", r_no_raw, "do not store the raw samples (indicators only)");
  replay->add_option("--window", r_window, "rolling window, seconds (signal.rolling_window_s; default 1)");
  replay->add_option("--delimiter", r_delim, "field delimiter: ',' ';' or 'tab' (default: auto-detected)");
  replay->add_option("--time-column", r_time_col, "name of the time column (default: auto-detected)");
  replay->add_option("--time-unit", r_time_unit, "unit of the time column: s or ms (default: from its name)")
      ->check(CLI::IsMember({"s", "ms", "auto"}));
  replay->add_option("--rpm-column", r_rpm_col, "name of the speed column (rpm)");
  replay->add_option("--torque-column", r_torque_col, "name of the torque column (N·m)");
  replay->add_option("--power-column", r_power_col, "name of the power column (W)");
  replay->add_option("--period", r_period, "nominal sample period in seconds (default: the median time step)");
  replay->add_option("--gap-factor", r_gap, "a time step above this many periods is a gap (default 1.5)");
  replay->add_option("--plot", rargs.plot_dir,
                     "write SVG pictures of each burst into DIR: channels over time, spectra, torque against speed")
      ->option_text("DIR");
  replay->add_option("FILE", rargs.files, "CSV bursts (one that cannot be read is a rejection; the others go on)");
  replay->add_flag("--replace", rargs.replace,
                   "re-import a burst already stored in the batch with these settings (its rows replaced in one transaction)");

  // trend
  auto* trend = app.add_subcommand("trend", "A batch's indicators against milling time, with their trends.");
  std::string t_config, t_db, t_batch;
  cli::TrendArgs targs;
  trend->add_option("--db", t_db, "SQLite database file (default: milltwin.db)");
  trend->add_option("--batch", t_batch, "batch name")->required();
  trend->add_option("--config", t_config, "TOML settings file")->check(CLI::ExistingFile);
  trend->add_flag("--json", targs.json, "JSON on stdout");
  trend->add_option("--plot", targs.plot_file, "write the indicators against milling time, with trends, to FILE.svg")
      ->option_text("FILE.svg");
  trend->add_option("--min-span-h", targs.min_span_h,
                    "bursts spanning less milling time than this (h) carry no trend (default 0.1)")
      ->check(CLI::Range(0.0, 1e4));

  cli::add_simulate_command(app);
  cli::add_dem_commands(app);
  cli::add_hopper_commands(app);
  cli::add_scaleup_command(app);
  cli::add_calibrate_commands(app);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? cli::kExitOk : cli::kExitUsage;
  }

  try {
    if (replay->parsed()) {
      rargs.settings = settings_from(r_config);
      auto& s = rargs.settings;
      rargs.batch_given = !r_batch.empty() || s.batch.name != "default";
      if (!r_db.empty()) s.store.db = r_db;
      if (!r_batch.empty()) s.batch.name = r_batch;
      if (r_no_raw) s.store.raw_samples = false;
      if (replay->count("--window")) s.signal.rolling_window_s = r_window;
      if (!r_delim.empty()) {
        if (r_delim == "," || r_delim == ";") s.csv.delimiter = r_delim[0];
        else if (r_delim == "tab" || r_delim == "\t") s.csv.delimiter = '\t';
        else throw pipeline::ConfigError("--delimiter must be ',', ';' or 'tab'");
      }
      if (!r_time_col.empty()) s.csv.time_column = r_time_col;
      if (!r_rpm_col.empty()) s.csv.rpm_column = r_rpm_col;
      if (!r_torque_col.empty()) s.csv.torque_column = r_torque_col;
      if (!r_power_col.empty()) s.csv.power_column = r_power_col;
      if (r_time_unit == "s") s.csv.time_unit = replay::TimeUnit::seconds;
      if (r_time_unit == "ms") s.csv.time_unit = replay::TimeUnit::milliseconds;
      if (r_time_unit == "auto") s.csv.time_unit = replay::TimeUnit::auto_detect;
      if (replay->count("--period")) s.csv.nominal_period_s = r_period;
      if (replay->count("--gap-factor")) s.csv.gap_factor = r_gap;
      pipeline::validate(s);
      return cli::run_replay(rargs);
    }
    if (trend->parsed()) {
      targs.settings = settings_from(t_config);
      if (!t_db.empty()) targs.settings.store.db = t_db;
      targs.settings.batch.name = t_batch;
      return cli::run_trend(targs);
    }
  } catch (const pipeline::ConfigError& e) {
    std::fprintf(stderr, "milltwin: config error: %s\n", e.what());
    return cli::kExitUsage;
  }
  if (auto rc = cli::run_simulate_if_parsed()) return *rc;
  if (auto rc = cli::run_dem_commands_if_parsed()) return *rc;
  if (auto rc = cli::run_hopper_if_parsed()) return *rc;
  if (auto rc = cli::run_scaleup_if_parsed()) return *rc;
  if (auto rc = cli::run_calibrate_if_parsed()) return *rc;
  return cli::kExitUsage;
}
