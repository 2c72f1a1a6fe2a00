#include "milltwin/daemon/settings.hpp"

#include <toml++/toml.h>

#include "milltwin/twin/twin.hpp"

#include <algorithm>
#include <functional>
#include <map>
#include <sstream>

namespace milltwin::daemon {

namespace {

struct Bad {
  std::string why;
};

double number(const toml::node& n) {
  if (auto v = n.value<double>(); v && (n.is_floating_point() || n.is_integer())) return *v;
  throw Bad{"must be a number"};
}
std::string text(const toml::node& n) {
  if (auto v = n.value<std::string>(); v && n.is_string()) return *v;
  throw Bad{"must be a string"};
}
bool boolean(const toml::node& n) {
  if (auto v = n.value<bool>(); v && n.is_boolean()) return *v;
  throw Bad{"must be true or false"};
}
double positive(const toml::node& n) {
  const double v = number(n);
  if (!(v > 0)) throw Bad{"must be > 0"};
  return v;
}
double non_negative(const toml::node& n) {
  const double v = number(n);
  if (!(v >= 0)) throw Bad{"must be >= 0"};
  return v;
}

using Setter = std::function<void(DaemonSettings&, const toml::node&)>;

void add_channel(std::map<std::string, Setter>& t, int c) {
  const std::string p = std::string("registers.") + acquire::kChannelNames[c] + ".";
  t[p + "address"] = [c](DaemonSettings& s, const toml::node& n) {
    const double v = number(n);
    if (!(v >= 0 && v <= 65535 && v == static_cast<int>(v))) throw Bad{"must be an integer in [0, 65535]"};
    s.acquire.registers.channel(c).address = static_cast<std::uint16_t>(v);
  };
  auto parsed = [](auto parse) {
    return [parse](const toml::node& n) {
      try {
        return parse(text(n));
      } catch (const acquire::RegisterMapError& e) {
        throw Bad{e.what()};
      }
    };
  };
  t[p + "function"] = [c, f = parsed(acquire::parse_function)](DaemonSettings& s, const toml::node& n) {
    s.acquire.registers.channel(c).function = f(n);
  };
  t[p + "type"] = [c, f = parsed(acquire::parse_value_type)](DaemonSettings& s, const toml::node& n) {
    s.acquire.registers.channel(c).type = f(n);
  };
  t[p + "word_order"] = [c, f = parsed(acquire::parse_word_order)](DaemonSettings& s, const toml::node& n) {
    s.acquire.registers.channel(c).order = f(n);
  };
  t[p + "scale"] = [c](DaemonSettings& s, const toml::node& n) {
    const double v = number(n);
    if (v == 0) throw Bad{"must not be 0"};
    s.acquire.registers.channel(c).scale = v;
  };
  t[p + "offset"] = [c](DaemonSettings& s, const toml::node& n) { s.acquire.registers.channel(c).offset = number(n); };
}

const std::map<std::string, Setter>& setters() {
  static const std::map<std::string, Setter> table = [] {
    std::map<std::string, Setter> t = {
        {"source.url", [](DaemonSettings& s, const toml::node& n) { s.acquire.source = text(n); }},
        {"source.period_s", [](DaemonSettings& s, const toml::node& n) { s.acquire.period_s = positive(n); }},
        {"source.timeout_s", [](DaemonSettings& s, const toml::node& n) { s.acquire.timeout_s = positive(n); }},
        {"source.reconnect_min_s",
         [](DaemonSettings& s, const toml::node& n) { s.acquire.reconnect_min_s = positive(n); }},
        {"source.reconnect_max_s",
         [](DaemonSettings& s, const toml::node& n) { s.acquire.reconnect_max_s = positive(n); }},
        {"source.as_fast_as_possible",
         [](DaemonSettings& s, const toml::node& n) { s.acquire.as_fast_as_possible = boolean(n); }},
        {"bursts.duration_s", [](DaemonSettings& s, const toml::node& n) { s.bursts.duration_s = positive(n); }},
        {"bursts.every_min", [](DaemonSettings& s, const toml::node& n) { s.bursts.every_s = positive(n) * 60; }},
        {"bursts.at_start", [](DaemonSettings& s, const toml::node& n) { s.bursts.at_start = boolean(n); }},
        {"bursts.milling_time_at_start_h",
         [](DaemonSettings& s, const toml::node& n) { s.bursts.milling_time_at_start_h = non_negative(n); }},
        {"dose.reference_Wh_per_g",
         [](DaemonSettings& s, const toml::node& n) { s.dose.reference_Wh_per_g = positive(n); }},
        {"stream.raw", [](DaemonSettings& s, const toml::node& n) { s.stream.raw = boolean(n); }},
        {"stream.retention_h", [](DaemonSettings& s, const toml::node& n) { s.stream.retention_h = non_negative(n); }},
        {"stream.queue_samples",
         [](DaemonSettings& s, const toml::node& n) {
           const double v = number(n);
           if (!(v >= 1024 && v <= 1e8)) throw Bad{"must be between 1024 and 1e8"};
           s.stream.queue_samples = static_cast<std::size_t>(v);
         }},
        {"stream.flush_every_s", [](DaemonSettings& s, const toml::node& n) { s.stream.flush_every_s = positive(n); }},
        {"twin.config", [](DaemonSettings& s, const toml::node& n) { s.twin.config = text(n); }},
        {"twin.set",
         [](DaemonSettings& s, const toml::node& n) {
           const auto* a = n.as_array();
           if (!a) throw Bad{"must be an array of \"key=value\" strings"};
           std::vector<std::string> v;
           for (const auto& e : *a) {
             const auto str = e.value<std::string>();
             if (!e.is_string() || !str || str->find('=') == std::string::npos)
               throw Bad{"must be an array of \"key=value\" strings"};
             v.push_back(*str);
           }
           s.twin.set = std::move(v);
         }},
        {"twin.tolerance", [](DaemonSettings& s, const toml::node& n) { s.twin.tolerance = positive(n); }},
        {"twin.threads",
         [](DaemonSettings& s, const toml::node& n) {
           const double v = number(n);
           if (!(v >= 0 && v <= 256 && v == static_cast<int>(v))) throw Bad{"must be an integer in [0, 256]"};
           s.twin.threads = static_cast<int>(v);
         }},
        {"twin.seeds",
         [](DaemonSettings& s, const toml::node& n) {
           const double v = number(n);
           if (!(v >= 1 && v <= 1000 && v == static_cast<int>(v))) throw Bad{"must be an integer in [1, 1000]"};
           s.twin.seeds = static_cast<int>(v);
         }},
        {"twin.target_sem",
         [](DaemonSettings& s, const toml::node& n) {
           const double v = number(n);
           if (!(v >= 0 && v <= 1)) throw Bad{"must be in [0, 1]"};
           s.twin.target_sem = v;
         }},
        {"twin.max_seeds",
         [](DaemonSettings& s, const toml::node& n) {
           const double v = number(n);
           if (!(v >= 1 && v <= 1000 && v == static_cast<int>(v))) throw Bad{"must be an integer in [1, 1000]"};
           s.twin.max_seeds = static_cast<int>(v);
         }},
        {"http.listen", [](DaemonSettings& s, const toml::node& n) { s.http = text(n); }},
    };
    for (int c = 0; c < 3; ++c) add_channel(t, c);
    return t;
  }();
  return table;
}

std::string where(const std::string& file, const toml::node& node) {
  return file + ":" + std::to_string(node.source().begin.line);
}

// Walks a table; leaves are looked up as "a.b[.c]".
void walk(const std::string& file, const std::string& prefix, const toml::table& table, DaemonSettings& s,
          std::vector<std::string>& errors) {
  for (const auto& [key, value] : table) {
    const std::string full = prefix + std::string(key.str());
    if (const auto* sub = value.as_table(); sub && full.rfind("registers", 0) == 0 && prefix == "registers.") {
      walk(file, full + ".", *sub, s, errors);
      continue;
    }
    const auto it = setters().find(full);
    if (it == setters().end()) {
      errors.push_back(where(file, value) + ": unknown key '" + full + "' (see docs/daemon.md)");
      continue;
    }
    try {
      it->second(s, value);
    } catch (const Bad& b) {
      errors.push_back(where(file, value) + ": key '" + full + "' " + b.why);
    }
  }
}

const std::vector<std::string> kOwnSections = {"source", "registers", "bursts", "dose", "stream", "twin", "http"};

}  // namespace

DaemonSettings load_daemon_settings(const std::string& path, DaemonSettings s, std::vector<std::string>& errors) {
  try {
    s.pipeline = pipeline::load_settings(path, s.pipeline, kOwnSections, &errors);
  } catch (const pipeline::ConfigError& e) {  // syntax: nothing more can be read
    errors.push_back(e.what());
    return s;
  }
  toml::table root = toml::parse_file(path);  // parsed fine just above
  for (const auto& [section, node] : root) {
    const std::string sec(section.str());
    if (std::find(kOwnSections.begin(), kOwnSections.end(), sec) == kOwnSections.end()) continue;
    const auto* table = node.as_table();
    if (!table) {
      errors.push_back(where(path, node) + ": '" + sec + "' must be a table ([" + sec + "])");
      continue;
    }
    walk(path, sec + ".", *table, s, errors);
  }
  return s;
}

void validate(const DaemonSettings& s, std::vector<std::string>& errors) {
  try {
    pipeline::validate(s.pipeline);
  } catch (const pipeline::ConfigError& e) {
    errors.push_back(e.what());
  }
  try {
    acquire::parse_source(s.acquire.source);
  } catch (const acquire::SourceError& e) {
    errors.push_back(std::string("source.url (--source): ") + e.what());
  }
  try {
    acquire::plan_reads(s.acquire.registers);
  } catch (const acquire::RegisterMapError& e) {
    errors.push_back(e.what());
  }
  if (s.acquire.reconnect_max_s < s.acquire.reconnect_min_s)
    errors.push_back("source.reconnect_max_s must be >= source.reconnect_min_s");
  if (s.bursts.duration_s > s.bursts.every_s) errors.push_back("bursts.duration_s must not exceed bursts.every_min");
  if (s.bursts.duration_s > 600) errors.push_back("bursts.duration_s must be <= 600 (the window is held in memory)");
  if (s.twin.enabled()) {  // the mill file and its overrides, checked as the twin will read them
    auto c = twin::load_config(s.twin.config, s.twin.set);
    if (!c) errors.push_back("twin.config: " + c.error());
    else if (c->drive != twin::Drive::responsive)
      errors.push_back("twin.config: " + s.twin.config +
                       ": impeller.drive must be \"responsive\" (the twin is driven by the burst's fitted law)");
  } else if (!s.twin.set.empty()) {
    errors.push_back("twin.set is given but twin.config is not (the coupling is off)");
  }
  if (s.http != "off") {
    const auto c = s.http.rfind(':');
    if (c == std::string::npos || c == 0 || c + 1 == s.http.size())
      errors.push_back("http.listen (--http) '" + s.http + "' must be HOST:PORT or \"off\"");
  }
}

}  // namespace milltwin::daemon
