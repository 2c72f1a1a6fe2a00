#include "milltwin/pipeline/settings.hpp"

#include "milltwin/config/config.hpp"

#include <algorithm>
#include <functional>
#include <map>
#include <sstream>

namespace milltwin::pipeline {

namespace {

std::string where(const std::string& file, const toml::node& node) { return config::place(file, node); }

[[noreturn]] void bad(const std::string& file, const toml::node& node, const std::string& key, const std::string& why) {
  throw ConfigError(where(file, node) + ": key '" + key + "' " + why);
}

double number(const std::string& file, const toml::node& node, const std::string& key) {
  if (auto v = node.value<double>(); v && (node.is_floating_point() || node.is_integer())) return *v;
  bad(file, node, key, "must be a number");
}

std::string text(const std::string& file, const toml::node& node, const std::string& key) {
  if (auto v = node.value<std::string>(); v && node.is_string()) return *v;
  bad(file, node, key, "must be a string");
}

bool boolean(const std::string& file, const toml::node& node, const std::string& key) {
  if (auto v = node.value<bool>(); v && node.is_boolean()) return *v;
  bad(file, node, key, "must be true or false");
}

using Setter = std::function<void(Settings&, const std::string& file, const toml::node&, const std::string& key)>;

// A numeric key whose value must pass `ok`; `range` says so in the error.
// `field` picks the member (a double or an optional<double>) out of Settings.
template <class Field>
Setter number_key(Field field, bool (*ok)(double), const char* range) {
  return [field, ok, range](Settings& s, const std::string& f, const toml::node& n, const std::string& k) {
    const double v = number(f, n, k);
    if (!ok(v)) bad(f, n, k, std::string("must be ") + range);
    field(s) = v;
  };
}

template <class Field>
Setter text_key(Field field) {
  return [field](Settings& s, const std::string& f, const toml::node& n, const std::string& k) { field(s) = text(f, n, k); };
}

bool positive(double v) { return v > 0; }
bool non_negative(double v) { return v >= 0; }
bool above_one(double v) { return v > 1; }
bool open_unit(double v) { return v > 0 && v < 1; }

const std::map<std::string, Setter>& setters() {
  static const std::map<std::string, Setter> table = {
      {"csv.delimiter",
       [](Settings& s, const std::string& f, const toml::node& n, const std::string& k) {
         const std::string d = text(f, n, k);
         if (d == "," || d == ";") s.csv.delimiter = d[0];
         else if (d == "\t" || d == "tab") s.csv.delimiter = '\t';
         else bad(f, n, k, "must be \",\", \";\" or \"tab\"");
       }},
      {"csv.time_column", text_key([](Settings& s) -> auto& { return s.csv.time_column; })},
      {"csv.rpm_column", text_key([](Settings& s) -> auto& { return s.csv.rpm_column; })},
      {"csv.torque_column", text_key([](Settings& s) -> auto& { return s.csv.torque_column; })},
      {"csv.power_column", text_key([](Settings& s) -> auto& { return s.csv.power_column; })},
      {"csv.time_unit",
       [](Settings& s, const std::string& f, const toml::node& n, const std::string& k) {
         const std::string u = text(f, n, k);
         if (u == "s") s.csv.time_unit = replay::TimeUnit::seconds;
         else if (u == "ms") s.csv.time_unit = replay::TimeUnit::milliseconds;
         else if (u == "auto") s.csv.time_unit = replay::TimeUnit::auto_detect;
         else bad(f, n, k, "must be \"s\", \"ms\" or \"auto\"");
       }},
      {"csv.nominal_period_s", number_key([](Settings& s) -> auto& { return s.csv.nominal_period_s; }, positive, "> 0")},
      {"csv.gap_factor", number_key([](Settings& s) -> auto& { return s.csv.gap_factor; }, above_one, "> 1")},
      {"csv.max_period_s",
       number_key([](Settings& s) -> auto& { return s.csv.max_period_s; },
                  [](double v) { return v > 0 && v <= 3600; }, "in (0, 3600]")},
      {"csv.max_line_bytes",
       [](Settings& s, const std::string& f, const toml::node& n, const std::string& k) {
         const double v = number(f, n, k);
         if (!(v >= 16 && v <= 1e9)) bad(f, n, k, "must be between 16 and 1e9");
         s.csv.max_line_bytes = static_cast<std::size_t>(v);
       }},
      {"signal.rolling_window_s", number_key([](Settings& s) -> auto& { return s.signal.rolling_window_s; }, positive, "> 0")},
      {"signal.rolling_store_every_s",
       number_key([](Settings& s) -> auto& { return s.signal.rolling_store_every_s; }, positive, "> 0")},
      {"signal.min_frequency_Hz",
       number_key([](Settings& s) -> auto& { return s.signal.min_frequency_Hz; }, non_negative, ">= 0")},
      {"signal.revolution_tolerance",
       number_key([](Settings& s) -> auto& { return s.signal.revolution_tolerance; }, open_unit, "in (0, 1)")},
      {"signal.trend_alpha", number_key([](Settings& s) -> auto& { return s.signal.trend_alpha; }, open_unit, "in (0, 1)")},
      {"store.db", text_key([](Settings& s) -> auto& { return s.store.db; })},
      {"store.raw_samples",
       [](Settings& s, const std::string& f, const toml::node& n, const std::string& k) { s.store.raw_samples = boolean(f, n, k); }},
      {"batch.name",
       [](Settings& s, const std::string& f, const toml::node& n, const std::string& k) {
         s.batch.name = text(f, n, k);
         if (s.batch.name.empty()) bad(f, n, k, "must not be empty");
       }},
      {"batch.mill", text_key([](Settings& s) -> auto& { return s.batch.mill; })},
      {"batch.material", text_key([](Settings& s) -> auto& { return s.batch.material; })},
      {"batch.powder_mass_g", number_key([](Settings& s) -> auto& { return s.batch.powder_mass_g; }, positive, "> 0")},
      {"batch.powder_vs_media",
       [](Settings& s, const std::string& f, const toml::node& n, const std::string& k) {
         const std::string v = text(f, n, k);
         if (v != "softer" && v != "harder") bad(f, n, k, "must be \"softer\" or \"harder\"");
         s.batch.powder_vs_media = v;
       }},
  };
  return table;
}

}  // namespace

Settings load_settings(const std::string& path, Settings s) { return load_settings(path, std::move(s), {}, nullptr); }

Settings load_settings(const std::string& path, Settings s, const std::vector<std::string>& foreign_sections,
                       std::vector<std::string>* errors) {
  auto parsed = config::parse_file(path);
  if (!parsed) throw ConfigError(parsed.error());
  const toml::table& root = *parsed;
  auto fail = [&](const std::string& msg) {
    if (!errors) throw ConfigError(msg);
    errors->push_back(msg);
  };
  for (const auto& [section, node] : root) {
    const std::string sec(section.str());
    if (std::find(foreign_sections.begin(), foreign_sections.end(), sec) != foreign_sections.end()) continue;
    const auto* table = node.as_table();
    if (!table) {
      fail(where(path, node) + ": '" + sec + "' must be a table ([" + sec + "])");
      continue;
    }
    for (const auto& [key, value] : *table) {
      const std::string full = sec + "." + std::string(key.str());
      const auto it = setters().find(full);
      if (it == setters().end()) {
        fail(where(path, value) + ": unknown key '" + full + "' (see docs/config.md)");
        continue;
      }
      try {
        it->second(s, path, value, full);
      } catch (const ConfigError& e) {
        fail(e.what());
      }
    }
  }
  return s;
}

void validate(const Settings& s) {
  auto positive = [](double v, const char* key) {
    if (!(v > 0)) throw ConfigError(std::string(key) + " must be > 0");
  };
  positive(s.signal.rolling_window_s, "signal.rolling_window_s (--window)");
  positive(s.signal.rolling_store_every_s, "signal.rolling_store_every_s");
  if (s.csv.nominal_period_s) positive(*s.csv.nominal_period_s, "csv.nominal_period_s (--period)");
  if (!(s.csv.gap_factor > 1)) throw ConfigError("csv.gap_factor must be > 1");
  if (s.batch.name.empty()) throw ConfigError("batch.name (--batch) must not be empty");
}

}  // namespace milltwin::pipeline
