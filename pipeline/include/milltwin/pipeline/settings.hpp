// milltwin's settings: defaults, overridden by a TOML file (keys: docs/config.md),
// overridden by flags. Validated once, at load; errors name the file, line and key.
#pragma once

#include <stdexcept>
#include <string>
#include <vector>

#include "milltwin/replay/csv_burst.hpp"
#include "milltwin/store/store.hpp"

namespace milltwin::pipeline {

class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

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

// Reads a TOML file over the defaults. Unknown keys, wrong types and values out
// of range are ConfigError "FILE:LINE: key 'a.b' ...".
Settings load_settings(const std::string& path, Settings base = {});

// The same, for a file shared with another component: sections named in
// `foreign_sections` are skipped (that component reads them), and when `errors` is
// given every bad key is appended to it as "FILE:LINE: ..." instead of the first
// being thrown (a TOML syntax error is still thrown: nothing else can be read).
Settings load_settings(const std::string& path, Settings base, const std::vector<std::string>& foreign_sections,
                       std::vector<std::string>* errors);

// Checks the ranges of settings changed by flags; ConfigError naming the flag/key.
void validate(const Settings& s);

}  // namespace milltwin::pipeline
