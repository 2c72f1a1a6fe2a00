// `milltwin replay` and `milltwin trend`: their flags, folded into pipeline::Settings
// (defaults, then the --config file, then the flags given); the work is run_replay/run_trend.
#include <algorithm>
#include <cstdio>

#include "command.hpp"
#include "commands.hpp"

namespace milltwin::cli {

namespace {

// Settings = defaults, then the --config file, then flags (only those given).
Result<pipeline::Settings> settings_from(const std::string& config_path) {
  if (config_path.empty()) return pipeline::Settings{};
  return pipeline::load_settings(config_path);
}

// Every problem, one a line: "milltwin: config error: FILE:LINE: key what".
int config_error(const std::string& errors) {
  std::size_t start = 0;
  while (start <= errors.size()) {
    const std::size_t nl = errors.find('\n', start);
    const std::string line = errors.substr(start, nl == std::string::npos ? std::string::npos : nl - start);
    if (!line.empty()) std::fprintf(stderr, "milltwin: config error: %s\n", line.c_str());
    if (nl == std::string::npos) break;
    start = nl + 1;
  }
  return kExitUsage;
}

struct ReplayCommand final : Command {
  CLI::App* cmd = nullptr;
  std::string config, db, batch, delim, time_col, time_unit, rpm_col, torque_col, power_col;
  double window = 0, period = 0, gap = 0;
  bool no_raw = false;
  std::vector<std::string> channels;
  ReplayArgs args;

  void declare(CLI::App& c) override {
    cmd = &c;
    c.add_option("--db", db, "SQLite database file (default: store.db of the config, milltwin.db)");
    c.add_option("--config", config, "TOML settings file (keys: config.md)")->check(CLI::ExistingFile);
    c.add_option("--batch", batch, "batch the bursts belong to (default: batch.name, 'default')");
    c.add_option("--milling-time", args.milling_time_h,
                 "milling time in hours: once for all files or once per file in order "
                 "(default: from a '_t<H>h' token in the file name)")
        ->check(CLI::NonNegativeNumber)
        ->allow_extra_args(false);  // one value per --milling-time; FILEs are not numbers
    c.add_flag("--json", args.json, "one JSON object per burst on stdout");
    c.add_flag("--quiet,-q", args.quiet, "no notices or progress on stderr (warnings and errors still shown)");
    c.add_flag("--no-raw-samples", no_raw, "do not store the raw samples (indicators only)");
    c.add_option("--window", window, "rolling window, seconds (signal.rolling_window_s; default 1)");
    c.add_option("--delimiter", delim, "field delimiter: ',' ';' or 'tab' (default: auto-detected)");
    c.add_option("--time-column", time_col, "name of the time column (default: auto-detected)");
    c.add_option("--time-unit", time_unit, "unit of the time column: s or ms (default: from its name)")
        ->check(CLI::IsMember({"s", "ms", "auto"}));
    c.add_option("--rpm-column", rpm_col, "name of the speed column (rpm)");
    c.add_option("--torque-column", torque_col, "name of the torque column (N·m)");
    c.add_option("--power-column", power_col, "name of the power column (W)");
    c.add_option("--channel", channels,
                 "a named channel to read beside speed, torque and power: the CSV column NAME, its unit the "
                 "name's last part (vial_temperature_C: C); repeatable; adds to csv.channels")
        ->option_text("NAME")
        ->allow_extra_args(false);
    c.add_option("--period", period, "nominal sample period in seconds (default: the median time step)");
    c.add_option("--gap-factor", gap, "a time step above this many periods is a gap (default 1.5)");
    c.add_option("--plot", args.plot_dir,
                 "write SVG pictures of each burst into DIR: channels over time, spectra, torque against speed")
        ->option_text("DIR");
    c.add_option("FILE", args.files, "CSV bursts (one that cannot be read is a rejection; the others go on)");
    c.add_flag("--replace", args.replace,
               "re-import a burst already stored in the batch with these settings (its rows replaced in one "
               "transaction)");
  }

  int run() override {
    auto loaded = settings_from(config);
    if (!loaded) return config_error(loaded.error());
    args.settings = std::move(*loaded);
    auto& s = args.settings;
    args.batch_given = !batch.empty() || s.batch.name != "default";
    if (!db.empty()) s.store.db = db;
    if (!batch.empty()) s.batch.name = batch;
    if (no_raw) s.store.raw_samples = false;
    if (cmd->count("--window")) s.signal.rolling_window_s = window;
    if (!delim.empty()) {
      if (delim == "," || delim == ";") s.csv.delimiter = delim[0];
      else if (delim == "tab" || delim == "\t") s.csv.delimiter = '\t';
      else return config_error("--delimiter must be ',', ';' or 'tab'");
    }
    if (!time_col.empty()) s.csv.time_column = time_col;
    if (!rpm_col.empty()) s.csv.rpm_column = rpm_col;
    if (!torque_col.empty()) s.csv.torque_column = torque_col;
    if (!power_col.empty()) s.csv.power_column = power_col;
    for (const auto& ch : channels)
      if (std::find(s.csv.channel_columns.begin(), s.csv.channel_columns.end(), ch) == s.csv.channel_columns.end())
        s.csv.channel_columns.push_back(ch);
    if (time_unit == "s") s.csv.time_unit = replay::TimeUnit::seconds;
    if (time_unit == "ms") s.csv.time_unit = replay::TimeUnit::milliseconds;
    if (time_unit == "auto") s.csv.time_unit = replay::TimeUnit::auto_detect;
    if (cmd->count("--period")) s.csv.nominal_period_s = period;
    if (cmd->count("--gap-factor")) s.csv.gap_factor = gap;
    std::vector<std::string> errors;
    pipeline::validate(s, errors);
    if (!errors.empty()) {
      std::string all;
      for (const auto& e : errors) all += e + "\n";
      return config_error(all);
    }
    return run_replay(args);
  }
};

struct TrendCommand final : Command {
  std::string config, db, batch;
  TrendArgs args;

  void declare(CLI::App& c) override {
    c.add_option("--db", db, "SQLite database file (default: milltwin.db)");
    c.add_option("--batch", batch, "batch name")->required();
    c.add_option("--config", config, "TOML settings file")->check(CLI::ExistingFile);
    c.add_flag("--json", args.json, "JSON on stdout");
    c.add_option("--plot", args.plot_file, "write the indicators against milling time, with trends, to FILE.svg")
        ->option_text("FILE.svg");
    c.add_option("--min-span-h", args.min_span_h,
                 "bursts spanning less milling time than this (h) carry no trend (default 0.1)")
        ->check(CLI::Range(0.0, 1e4));
  }

  int run() override {
    auto loaded = settings_from(config);
    if (!loaded) return config_error(loaded.error());
    args.settings = std::move(*loaded);
    if (!db.empty()) args.settings.store.db = db;
    args.settings.batch.name = batch;
    return run_trend(args);
  }
};

}  // namespace

void add_replay_commands(Commands& commands) {
  CLI::App& app = commands.app();
  commands.add<ReplayCommand>(app, "replay",
                              "Replay recorded CSV bursts: indicators, stored in SQLite, reported.\n"
                              "Without FILE, replays the bundled sample bursts (one batch per folder).");
  commands.add<TrendCommand>(app, "trend", "A batch's indicators against milling time, with their trends.");
}

}  // namespace milltwin::cli
