#include "milltwin/daemon/settings.hpp"

#include <sys/stat.h>

#include "milltwin/config/config.hpp"
#include "milltwin/twin/twin.hpp"

#include <algorithm>
#include <filesystem>
#include <cmath>
#include <cstdio>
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
// A finite number in [lo, hi]: the error names the range.
double in_range(const toml::node& n, double lo, double hi) {
  const double v = number(n);
  if (lo > 0 && !(v > 0)) throw Bad{"must be > 0"};
  if (!(v >= lo && v <= hi)) {
    char buf[96];
    std::snprintf(buf, sizeof buf, "must be between %g and %g", lo, hi);
    throw Bad{buf};
  }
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
  t[p + "valid_min"] = [c](DaemonSettings& s, const toml::node& n) {
    const double v = number(n);
    if (!std::isfinite(v)) throw Bad{"must be a finite number"};
    s.acquire.registers.channel(c).valid_min = v;
  };
  t[p + "valid_max"] = [c](DaemonSettings& s, const toml::node& n) {
    const double v = number(n);
    if (!std::isfinite(v)) throw Bad{"must be a finite number"};
    s.acquire.registers.channel(c).valid_max = v;
  };
}

const std::map<std::string, Setter>& setters() {
  static const std::map<std::string, Setter> table = [] {
    std::map<std::string, Setter> t = {
        {"source.url", [](DaemonSettings& s, const toml::node& n) { s.acquire.source = text(n); }},
        {"source.period_s", [](DaemonSettings& s, const toml::node& n) { s.acquire.period_s = in_range(n, 1e-5, 60); }},
        {"source.timeout_s", [](DaemonSettings& s, const toml::node& n) { s.acquire.timeout_s = in_range(n, 1e-3, 60); }},
        {"source.reconnect_min_s",
         [](DaemonSettings& s, const toml::node& n) { s.acquire.reconnect_min_s = in_range(n, 1e-3, 3600); }},
        {"source.reconnect_max_s",
         [](DaemonSettings& s, const toml::node& n) { s.acquire.reconnect_max_s = in_range(n, 1e-3, 3600); }},
        {"source.min_rate_fraction",
         [](DaemonSettings& s, const toml::node& n) {
           const double v = number(n);
           if (!(v >= 0 && v <= 1)) throw Bad{"must be between 0 and 1"};
           s.min_rate_fraction = v;
         }},
        {"source.as_fast_as_possible",
         [](DaemonSettings& s, const toml::node& n) { s.acquire.as_fast_as_possible = boolean(n); }},
        {"bursts.duration_s", [](DaemonSettings& s, const toml::node& n) { s.bursts.duration_s = in_range(n, 0.01, 600); }},
        {"bursts.every_min", [](DaemonSettings& s, const toml::node& n) { s.bursts.every_s = in_range(n, 0.01, 525600) * 60; }},
        {"bursts.at_start", [](DaemonSettings& s, const toml::node& n) { s.bursts.at_start = boolean(n); }},
        {"bursts.milling_time_at_start_h",
         [](DaemonSettings& s, const toml::node& n) { s.bursts.milling_time_at_start_h = in_range(n, 0, 1e5); }},
        {"dose.reference_Wh_per_g",
         [](DaemonSettings& s, const toml::node& n) { s.dose.reference_Wh_per_g = in_range(n, 1e-6, 1e6); }},
        {"dose.milling_rpm_min",
         [](DaemonSettings& s, const toml::node& n) {
           const double v = number(n);
           if (!(v >= 0 && v <= 1e5)) throw Bad{"must be between 0 and 1e5 rpm"};
           s.dose.milling_rpm_min = v;
         }},
        {"stream.raw", [](DaemonSettings& s, const toml::node& n) { s.stream.raw = boolean(n); }},
        {"stream.retention_h",
         [](DaemonSettings& s, const toml::node& n) {
           const double v = number(n);
           if (!(v == 0 || (v >= 0.01 && v <= 876000))) throw Bad{"must be 0 (keep all) or between 0.01 and 876000 h"};
           s.stream.retention_h = v;
         }},
        {"stream.rollup_retention_h",
         [](DaemonSettings& s, const toml::node& n) {
           const double v = number(n);
           if (!(v == 0 || (v >= 0.01 && v <= 876000))) throw Bad{"must be 0 (keep all) or between 0.01 and 876000 h"};
           s.stream.rollup_retention_h = v;
         }},
        {"stream.queue_samples",
         [](DaemonSettings& s, const toml::node& n) {
           const double v = number(n);
           if (!(v >= 1024 && v <= 1e8)) throw Bad{"must be between 1024 and 1e8"};
           s.stream.queue_samples = static_cast<std::size_t>(v);
         }},
        {"stream.flush_every_s", [](DaemonSettings& s, const toml::node& n) { s.stream.flush_every_s = in_range(n, 0.001, 60); }},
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
        {"twin.tolerance", [](DaemonSettings& s, const toml::node& n) { s.twin.tolerance = in_range(n, 1e-6, 100); }},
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
        {"http.allow_remote", [](DaemonSettings& s, const toml::node& n) { s.http_allow_remote = boolean(n); }},
        {"http.token",
         [](DaemonSettings& s, const toml::node& n) {
           const std::string t = text(n);
           if (t.size() < 16) throw Bad{"must be at least 16 characters"};
           for (unsigned char c : t)
             if (c <= 0x20 || c >= 0x7f) throw Bad{"must be printable ASCII without spaces"};
           s.http_token = t;
         }},
        {"http.max_sessions",
         [](DaemonSettings& s, const toml::node& n) {
           const double v = number(n);
           if (!(v >= 1 && v <= 10000 && v == static_cast<int>(v))) throw Bad{"must be an integer in [1, 10000]"};
           s.http_max_sessions = static_cast<int>(v);
         }},
    };
    for (int c = 0; c < 3; ++c) add_channel(t, c);
    return t;
  }();
  return table;
}

std::string where(const std::string& file, const toml::node& node) { return config::place(file, node); }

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
      s.key_origin[full] = where(file, value);
    } catch (const Bad& b) {
      errors.push_back(where(file, value) + ": key '" + full + "' " + b.why);
    }
  }
}

const std::vector<std::string> kOwnSections = {"source", "registers", "bursts", "dose", "stream", "twin", "http"};

// A relative path written in a config file means "next to this file", whatever the
// working directory (systemd runs the daemon in /var/lib/milltwin): the file's own
// values of store.db and twin.config are made relative to its folder. Paths from flags
// and defaults stay relative to the working directory.
void resolve_paths_from(const std::string& config_path, const toml::table& root, DaemonSettings& s) {
  const std::filesystem::path dir = std::filesystem::path(config_path).parent_path();
  auto resolve = [&](const char* key, std::string& value) {
    if (!root.at_path(key).is_string() || value.empty() || value == ":memory:") return;
    const std::filesystem::path p(value);
    if (p.is_relative()) value = (dir / p).lexically_normal().string();
  };
  resolve("store.db", s.pipeline.store.db);
  resolve("twin.config", s.twin.config);
}

}  // namespace

DaemonSettings load_daemon_settings(const std::string& path, DaemonSettings s, std::vector<std::string>& errors) {
  try {
    s.pipeline = pipeline::load_settings(path, s.pipeline, kOwnSections, &errors);
  } catch (const pipeline::ConfigError& e) {  // syntax: nothing more can be read
    errors.push_back(e.what());
    return s;
  }
  auto parsed = config::parse_file(path);  // parsed fine just above, unless it changed since
  if (!parsed) {
    errors.push_back(parsed.error());
    return s;
  }
  const toml::table& root = *parsed;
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
  resolve_paths_from(path, root, s);
  return s;
}

bool listens_on_loopback_only(const std::string& listen) {
  std::string host = listen.substr(0, listen.rfind(':'));
  if (host.size() > 2 && host.front() == '[') host = host.substr(1, host.size() - 2);
  return host == "localhost" || host == "::1" || host.rfind("127.", 0) == 0;
}

void validate(const DaemonSettings& s, std::vector<std::string>& errors) {
  // A check across keys names where the last of its keys (in the list given) was set.
  auto at = [&](std::initializer_list<const char*> keys) {
    std::string where_set;
    for (const char* k : keys)
      if (auto it = s.key_origin.find(k); it != s.key_origin.end()) where_set = it->second + ": ";
    return where_set;
  };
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
  for (int c = 0; c < 3; ++c) {
    const auto& ch = s.acquire.registers.channel(c);
    if (ch.valid_min && ch.valid_max && !(*ch.valid_min < *ch.valid_max))
      errors.push_back(at({(std::string("registers.") + acquire::kChannelNames[c] + ".valid_min").c_str(),
                           (std::string("registers.") + acquire::kChannelNames[c] + ".valid_max").c_str()}) +
                       std::string("registers.") + acquire::kChannelNames[c] + ".valid_min must be below registers." +
                       acquire::kChannelNames[c] + ".valid_max");
  }
  if (s.acquire.reconnect_max_s < s.acquire.reconnect_min_s)
    errors.push_back(at({"source.reconnect_min_s", "source.reconnect_max_s"}) +
                     "source.reconnect_max_s must be >= source.reconnect_min_s");
  if (s.bursts.duration_s > s.bursts.every_s)
    errors.push_back(at({"bursts.every_min", "bursts.duration_s"}) + "bursts.duration_s must not exceed bursts.every_min");
  if (s.bursts.duration_s > 600)
    errors.push_back(at({"bursts.duration_s"}) + "bursts.duration_s must be <= 600 (the window is held in memory)");
  if (s.stream.rollup_retention_h > 0 &&
      (s.stream.retention_h <= 0 || s.stream.rollup_retention_h < s.stream.retention_h))
    errors.push_back(at({"stream.retention_h", "stream.rollup_retention_h"}) + "stream.rollup_retention_h must be 0 (keep all) or at least stream.retention_h (> 0): "
                     "the 1 s rollup outlives the raw samples it summarises");
  struct stat twin_st {};
  if (s.twin.enabled() && ::stat(s.twin.config.c_str(), &twin_st) == 0 &&
      (!S_ISREG(twin_st.st_mode) || twin_st.st_size > (1 << 20))) {
    errors.push_back(at({"twin.config"}) + "twin.config: " + s.twin.config + ": " +
                     (S_ISREG(twin_st.st_mode) ? std::string("larger than 1 MiB") : std::string("not a regular file")) +
                     " (a mill file is a TOML text file)");
  } else if (s.twin.enabled()) {  // the mill file and its overrides, checked as the twin will read them
    auto c = twin::load_config(s.twin.config, s.twin.set);
    if (!c) errors.push_back(at({"twin.config"}) + "twin.config: " + c.error());
    else if (c->drive != twin::Drive::responsive)
      errors.push_back(at({"twin.config"}) + "twin.config: " + s.twin.config +
                       ": impeller.drive must be \"responsive\" (the twin is driven by the burst's fitted law)");
  } else if (!s.twin.set.empty()) {
    errors.push_back(at({"twin.set"}) + "twin.set is given but twin.config is not (the coupling is off)");
  }
  if (s.http != "off") {
    const auto c = s.http.rfind(':');
    if (c == std::string::npos || c == 0 || c + 1 == s.http.size())
      errors.push_back(at({"http.listen"}) + "http.listen (--http) '" + s.http + "' must be HOST:PORT or \"off\"");
    else if (!listens_on_loopback_only(s.http) && !s.http_allow_remote)
      errors.push_back(at({"http.listen", "http.allow_remote"}) + "http.listen (--http) '" + s.http +
                       "' listens beyond this machine: set http.allow_remote = true (and http.token, which POST "
                       "endpoints then require as 'Authorization: Bearer TOKEN'; without a token they are refused)");
  }
}

}  // namespace milltwin::daemon
