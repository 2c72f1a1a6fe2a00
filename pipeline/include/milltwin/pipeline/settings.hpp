// milltwin's settings: defaults, overridden by a TOML file (keys: docs/config.md),
// overridden by flags. Validated once, at load, by milltwin::config: every problem is
// named at once as "FILE:LINE: key what".
#pragma once

#include <string>
#include <vector>

#include "milltwin/base/result.hpp"
#include "milltwin/replay/csv_burst.hpp"
#include "milltwin/store/store.hpp"

namespace milltwin::config {
class Reader;
}

namespace milltwin::pipeline {

struct SignalSettings {
  double rolling_window_s = 1.0;       // trailing window of the rolling mean/std
  double rolling_store_every_s = 0.1;  // rolling rows stored at this interval
  double min_frequency_Hz = 0.5;       // FFT bins below are ignored
  double revolution_tolerance = 0.1;   // period matches a revolution within this fraction
  double trend_alpha = 0.05;           // significance for "trend detectable"
};

struct StoreSettings {
  std::string db = "milltwin.db";
  bool raw_samples = true;
};

struct Settings {
  replay::CsvOptions csv;
  SignalSettings signal;
  StoreSettings store;
  store::BatchInfo batch{"default", {}, {}, {}, {}};
};

// Reads a TOML file over `base`. Unknown keys and tables, wrong types and values out of
// range are all named, one a line ("FILE:LINE: csv.gap_factor must be > 1, got 0.5").
Result<Settings> load_settings(const std::string& path, Settings base = {});

// The pipeline's keys ([csv] [signal] [store] [batch]) read through `r` into `s`, its
// problems added to r.errors; for a file shared with another component (the daemon's),
// whose reader reads its own sections and then checks for unknown keys.
void read_settings(config::Reader& r, Settings& s);

// Checks the ranges of settings changed by flags; each problem appended to `errors`,
// naming the key and its flag.
void validate(const Settings& s, std::vector<std::string>& errors);

}  // namespace milltwin::pipeline
