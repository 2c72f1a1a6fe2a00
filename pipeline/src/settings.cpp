// The pipeline's settings read through milltwin::config (keys and ranges: docs/config.md).
#include "milltwin/pipeline/settings.hpp"

#include <limits>

#include "milltwin/config/config.hpp"

namespace milltwin::pipeline {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// A number > 0 (no upper bound).
std::optional<double> positive(config::Reader& r, const std::string& key) { return r.opt_num(key, 0, kInf, true, true); }

void read_csv(config::Reader& r, replay::CsvOptions& c) {
  if (const auto d = r.opt_str("csv.delimiter")) {
    if (*d == "," || *d == ";") c.delimiter = (*d)[0];
    else if (*d == "\t" || *d == "tab") c.delimiter = '\t';
    else r.fail("csv.delimiter", r.get("csv.delimiter"), "must be \",\", \";\" or \"tab\", got \"" + *d + "\"");
  }
  if (const auto v = r.opt_str("csv.time_column")) c.time_column = *v;
  if (const auto v = r.opt_str("csv.rpm_column")) c.rpm_column = *v;
  if (const auto v = r.opt_str("csv.torque_column")) c.torque_column = *v;
  if (const auto v = r.opt_str("csv.power_column")) c.power_column = *v;
  if (const auto v = r.opt_str_array("csv.channels")) c.channel_columns = *v;
  const std::string unit = r.str("csv.time_unit", "", {"s", "ms", "auto"});
  if (unit == "s") c.time_unit = replay::TimeUnit::seconds;
  else if (unit == "ms") c.time_unit = replay::TimeUnit::milliseconds;
  else if (unit == "auto") c.time_unit = replay::TimeUnit::auto_detect;
  if (const auto v = positive(r, "csv.nominal_period_s")) c.nominal_period_s = *v;
  if (const auto v = r.opt_num("csv.gap_factor", 1, kInf, true, true)) c.gap_factor = *v;
  if (const auto v = r.opt_num("csv.max_period_s", 0, 3600, true, false)) c.max_period_s = *v;
  if (const auto v = r.opt_num("csv.max_line_bytes", 16, 1e9, false, false))
    c.max_line_bytes = static_cast<std::size_t>(*v);
}

void read_signal(config::Reader& r, SignalSettings& s) {
  if (const auto v = positive(r, "signal.rolling_window_s")) s.rolling_window_s = *v;
  if (const auto v = positive(r, "signal.rolling_store_every_s")) s.rolling_store_every_s = *v;
  if (const auto v = r.opt_num("signal.min_frequency_Hz", 0, kInf, false, true)) s.min_frequency_Hz = *v;
  if (const auto v = r.opt_num("signal.revolution_tolerance", 0, 1, true, true)) s.revolution_tolerance = *v;
  if (const auto v = r.opt_num("signal.trend_alpha", 0, 1, true, true)) s.trend_alpha = *v;
}

void read_store_and_batch(config::Reader& r, StoreSettings& st, store::BatchInfo& b) {
  if (const auto v = r.opt_str("store.db")) st.db = *v;
  if (const auto v = r.opt_bool("store.raw_samples")) st.raw_samples = *v;
  if (const auto v = r.opt_str("batch.name")) {
    if (v->empty()) r.fail("batch.name", r.get("batch.name"), "must not be empty");
    else b.name = *v;
  }
  if (const auto v = r.opt_str("batch.mill")) b.mill = *v;
  if (const auto v = r.opt_str("batch.material")) b.material = *v;
  if (const auto v = positive(r, "batch.powder_mass_g")) b.powder_mass_g = *v;
  if (const std::string v = r.str("batch.powder_vs_media", "", {"softer", "harder"}); !v.empty())
    b.powder_vs_media = v;
}

}  // namespace

void read_settings(config::Reader& r, Settings& s) {
  read_csv(r, s.csv);
  read_signal(r, s.signal);
  read_store_and_batch(r, s.store, s.batch);
}

Result<Settings> load_settings(const std::string& path, Settings s) {
  auto parsed = config::parse_file(path);
  if (!parsed) return Error{parsed.error()};
  config::Reader r(path, *parsed);
  read_settings(r, s);
  r.check_unknown();
  if (!r.ok()) return Error{r.joined()};
  return s;
}

void validate(const Settings& s, std::vector<std::string>& errors) {
  auto positive = [&](double v, const char* key) {
    if (!(v > 0)) errors.push_back(std::string(key) + " must be > 0");
  };
  positive(s.signal.rolling_window_s, "signal.rolling_window_s (--window)");
  positive(s.signal.rolling_store_every_s, "signal.rolling_store_every_s");
  if (s.csv.nominal_period_s) positive(*s.csv.nominal_period_s, "csv.nominal_period_s (--period)");
  if (!(s.csv.gap_factor > 1)) errors.push_back("csv.gap_factor must be > 1");
  if (s.batch.name.empty()) errors.push_back("batch.name (--batch) must not be empty");
}

}  // namespace milltwin::pipeline
