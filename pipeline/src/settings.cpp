#include "milltwin/pipeline/settings.hpp"

#include <toml++/toml.h>

#include <functional>
#include <map>
#include <sstream>

namespace milltwin::pipeline {

namespace {

std::string where(const std::string& file, const toml::node& node) {
  return file + ":" + std::to_string(node.source().begin.line);
}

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

const std::map<std::string, Setter>& setters() {
  static const std::map<std::string, Setter> table = {
      {"csv.delimiter",
       [](Settings& s, const std::string& f, const toml::node& n, const std::string& k) {
         const std::string d = text(f, n, k);
         if (d == "," || d == ";") s.csv.delimiter = d[0];
         else if (d == "\t" || d == "tab") s.csv.delimiter = '\t';
         else bad(f, n, k, "must be \",\", \";\" or \"tab\"");
       }},
      {"csv.time_column", [](Settings& s, const std::string& f, const toml::node& n, const std::string& k) { s.csv.time_column = text(f, n, k); }},
      {"csv.rpm_column", [](Settings& s, const std::string& f, const toml::node& n, const std::string& k) { s.csv.rpm_column = text(f, n, k); }},
      {"csv.torque_column", [](Settings& s, const std::string& f, const toml::node& n, const std::string& k) { s.csv.torque_column = text(f, n, k); }},
      {"csv.power_column", [](Settings& s, const std::string& f, const toml::node& n, const std::string& k) { s.csv.power_column = text(f, n, k); }},
      {"csv.time_unit",
       [](Settings& s, const std::string& f, const toml::node& n, const std::string& k) {
         const std::string u = text(f, n, k);
         if (u == "s") s.csv.time_unit = replay::TimeUnit::seconds;
         else if (u == "ms") s.csv.time_unit = replay::TimeUnit::milliseconds;
         else if (u == "auto") s.csv.time_unit = replay::TimeUnit::auto_detect;
         else bad(f, n, k, "must be \"s\", \"ms\" or \"auto\"");
       }},
      {"csv.nominal_period_s",
       [](Settings& s, const std::string& f, const toml::node& n, const std::string& k) {
         const double v = number(f, n, k);
         if (!(v > 0)) bad(f, n, k, "must be > 0");
         s.csv.nominal_period_s = v;
       }},
      {"csv.gap_factor",
       [](Settings& s, const std::string& f, const toml::node& n, const std::string& k) {
         const double v = number(f, n, k);
         if (!(v > 1)) bad(f, n, k, "must be > 1");
         s.csv.gap_factor = v;
       }},
      {"csv.max_line_bytes",
       [](Settings& s, const std::string& f, const toml::node& n, const std::string& k) {
         const double v = number(f, n, k);
         if (!(v >= 16 && v <= 1e9)) bad(f, n, k, "must be between 16 and 1e9");
         s.csv.max_line_bytes = static_cast<std::size_t>(v);
       }},
      {"signal.rolling_window_s",
       [](Settings& s, const std::string& f, const toml::node& n, const std::string& k) {
         const double v = number(f, n, k);
         if (!(v > 0)) bad(f, n, k, "must be > 0");
         s.signal.rolling_window_s = v;
       }},
      {"signal.rolling_store_every_s",
       [](Settings& s, const std::string& f, const toml::node& n, const std::string& k) {
         const double v = number(f, n, k);
         if (!(v > 0)) bad(f, n, k, "must be > 0");
         s.signal.rolling_store_every_s = v;
       }},
      {"signal.min_frequency_Hz",
       [](Settings& s, const std::string& f, const toml::node& n, const std::string& k) {
         const double v = number(f, n, k);
         if (!(v >= 0)) bad(f, n, k, "must be >= 0");
         s.signal.min_frequency_Hz = v;
       }},
      {"signal.revolution_tolerance",
       [](Settings& s, const std::string& f, const toml::node& n, const std::string& k) {
         const double v = number(f, n, k);
         if (!(v > 0 && v < 1)) bad(f, n, k, "must be in (0, 1)");
         s.signal.revolution_tolerance = v;
       }},
      {"signal.trend_alpha",
       [](Settings& s, const std::string& f, const toml::node& n, const std::string& k) {
         const double v = number(f, n, k);
         if (!(v > 0 && v < 1)) bad(f, n, k, "must be in (0, 1)");
         s.signal.trend_alpha = v;
       }},
      {"store.db", [](Settings& s, const std::string& f, const toml::node& n, const std::string& k) { s.store.db = text(f, n, k); }},
      {"store.raw_samples", [](Settings& s, const std::string& f, const toml::node& n, const std::string& k) { s.store.raw_samples = boolean(f, n, k); }},
      {"batch.name",
       [](Settings& s, const std::string& f, const toml::node& n, const std::string& k) {
         s.batch.name = text(f, n, k);
         if (s.batch.name.empty()) bad(f, n, k, "must not be empty");
       }},
      {"batch.mill", [](Settings& s, const std::string& f, const toml::node& n, const std::string& k) { s.batch.mill = text(f, n, k); }},
      {"batch.material", [](Settings& s, const std::string& f, const toml::node& n, const std::string& k) { s.batch.material = text(f, n, k); }},
      {"batch.powder_mass_g",
       [](Settings& s, const std::string& f, const toml::node& n, const std::string& k) {
         const double v = number(f, n, k);
         if (!(v > 0)) bad(f, n, k, "must be > 0");
         s.batch.powder_mass_g = v;
       }},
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

Settings load_settings(const std::string& path, Settings s) {
  toml::table root;
  try {
    root = toml::parse_file(path);
  } catch (const toml::parse_error& e) {
    std::ostringstream msg;
    msg << path << ":" << e.source().begin.line << ": " << e.description();
    throw ConfigError(msg.str());
  }
  for (const auto& [section, node] : root) {
    const std::string sec(section.str());
    const auto* table = node.as_table();
    if (!table) throw ConfigError(where(path, node) + ": '" + sec + "' must be a table ([" + sec + "])");
    for (const auto& [key, value] : *table) {
      const std::string full = sec + "." + std::string(key.str());
      const auto it = setters().find(full);
      if (it == setters().end()) throw ConfigError(where(path, value) + ": unknown key '" + full + "' (see docs/config.md)");
      it->second(s, path, value, full);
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
