#include "milltwin/daemon/settings.hpp"

#include <thread>

#include <sys/stat.h>

#include "milltwin/acquire/register_config.hpp"
#include "milltwin/config/config.hpp"
#include "milltwin/twin/twin.hpp"

#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <functional>
#include <limits>
#include <sstream>

namespace milltwin::daemon {

int TwinSettings::resolved_threads() const {
  if (threads > 0) return threads;
  const unsigned cores = std::thread::hardware_concurrency();
  return cores > 0 ? static_cast<int>(cores) : 1;
}

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

void read_source(config::Reader& r, DaemonSettings& s) {
  auto& a = s.acquire;
  if (const auto v = r.opt_str("source.url")) a.source = *v;
  if (const auto v = r.opt_num("source.period_s", 1e-5, 60, false, false)) a.period_s = *v;
  if (const auto v = r.opt_num("source.timeout_s", 1e-3, 60, false, false)) a.timeout_s = *v;
  if (const auto v = r.opt_num("source.reconnect_min_s", 1e-3, 3600, false, false)) a.reconnect_min_s = *v;
  if (const auto v = r.opt_num("source.reconnect_max_s", 1e-3, 3600, false, false)) a.reconnect_max_s = *v;
  if (const auto v = r.opt_num("source.min_rate_fraction", 0, 1, false, false)) s.min_rate_fraction = *v;
  if (const auto v = r.opt_bool("source.as_fast_as_possible")) a.as_fast_as_possible = *v;
  acquire::read_register_map(r, a.registers);
}

void read_bursts_dose_stream(config::Reader& r, DaemonSettings& s) {
  if (const auto v = r.opt_num("bursts.duration_s", 0.01, 600, false, false)) s.bursts.duration_s = *v;
  if (const auto v = r.opt_num("bursts.every_min", 0.01, 525600, false, false)) s.bursts.every_s = *v * 60;
  if (const auto v = r.opt_bool("bursts.at_start")) s.bursts.at_start = *v;
  if (const auto v = r.opt_num("bursts.milling_time_at_start_h", 0, 1e5, false, false))
    s.bursts.milling_time_at_start_h = *v;
  if (const auto v = r.opt_num("dose.reference_Wh_per_g", 1e-6, 1e6, false, false)) s.dose.reference_Wh_per_g = *v;
  if (const auto v = r.opt_num("dose.milling_rpm_min", 0, 1e5, false, false)) s.dose.milling_rpm_min = *v;
  if (const auto v = r.opt_bool("stream.raw")) s.stream.raw = *v;
  if (const auto v = r.opt_zero_or_num("stream.retention_h", 0.01, 876000)) s.stream.retention_h = *v;
  if (const auto v = r.opt_zero_or_num("stream.rollup_retention_h", 0.01, 876000)) s.stream.rollup_retention_h = *v;
  if (const auto v = r.opt_num("stream.queue_samples", 1024, 1e8, false, false))
    s.stream.queue_samples = static_cast<std::size_t>(*v);
  if (const auto v = r.opt_num("stream.flush_every_s", 0.001, 60, false, false)) s.stream.flush_every_s = *v;
  if (const auto v = r.opt_num("stream.stop_retry_s", 0, 600, false, false)) s.stream.stop_retry_s = *v;
}

void read_twin(config::Reader& r, TwinSettings& t) {
  if (const auto v = r.opt_str("twin.config")) t.config = *v;
  if (const auto v = r.opt_str_array("twin.set")) {
    bool pairs = true;
    for (const auto& e : *v) pairs = pairs && e.find('=') != std::string::npos;
    if (pairs) t.set = *v;
    else r.fail("twin.set", r.get("twin.set"), "must be an array of \"key=value\" strings");
  }
  if (const auto v = r.opt_num("twin.tolerance", 1e-6, 100, false, false)) t.tolerance = *v;
  if (const auto v = r.opt_integer("twin.threads", 0, 256)) t.threads = static_cast<int>(*v);
  if (const auto v = r.opt_integer("twin.seeds", 0, 1000)) t.seeds = static_cast<int>(*v);
  if (const auto v = r.opt_num("twin.target_sem", 0, 1, false, false)) t.target_sem = *v;
  if (const auto v = r.opt_integer("twin.max_seeds", 1, 1000)) t.max_seeds = static_cast<int>(*v);
  // [twin.track]: the key and its bounds together, or neither
  const bool has_key = r.get("twin.track.key") != nullptr, has_bounds = r.get("twin.track.bounds") != nullptr;
  if (const auto v = r.opt_str("twin.track.key")) {
    if (v->empty() || v->find('=') != std::string::npos || v->find(' ') != std::string::npos)
      r.fail("twin.track.key", r.get("twin.track.key"), "must be one dotted key of the mill file (e.g. contact.ball_ball.rolling_friction)");
    else
      t.track.key = *v;
  }
  if (has_bounds) {
    const toml::node* n = r.get("twin.track.bounds");
    const toml::array* a = n->as_array();
    std::optional<double> lo, hi;
    if (a && a->size() == 2) {
      lo = (*a)[0].value<double>();
      hi = (*a)[1].value<double>();
    }
    if (!lo || !hi || !std::isfinite(*lo) || !std::isfinite(*hi) || !(*lo < *hi)) {
      r.fail("twin.track.bounds", n, "must be [LO, HI], two finite numbers with LO < HI");
      t.track.key.clear();  // the tracking stays off
    } else {
      t.track.lo = *lo;
      t.track.hi = *hi;
    }
  }
  if (has_key && !has_bounds && !t.track.key.empty()) {
    r.fail("twin.track.key", r.get("twin.track.key"), "needs twin.track.bounds = [LO, HI] (the range the fit may search)");
    t.track.key.clear();
  }
  if (has_bounds && !has_key) r.fail("twin.track.bounds", r.get("twin.track.bounds"), "is given but twin.track.key is not");
  if (const auto v = r.opt_integer("twin.track.max_evaluations", 2, 1000)) t.track.max_evaluations = static_cast<int>(*v);
  if (const auto v = r.opt_zero_or_num("twin.track.measuring_s", 0.001, 600)) t.track.measuring_s = *v;
  if (const auto v = r.opt_integer("twin.track.seeds", 0, 1000)) t.track.seeds = static_cast<int>(*v);
  if (const auto v = r.opt_num("twin.track.start", -1e300, 1e300, false, false)) {
    if (!t.track.key.empty() && !(*v >= t.track.lo && *v <= t.track.hi))
      r.fail("twin.track.start", r.get("twin.track.start"), "must lie within twin.track.bounds");
    else
      t.track.start = *v;
  }
}

void read_http(config::Reader& r, DaemonSettings& s) {
  if (const auto v = r.opt_str("http.listen")) s.http = *v;
  if (const auto v = r.opt_bool("http.allow_remote")) s.http_allow_remote = *v;
  if (const auto v = r.opt_str("http.token")) {
    bool printable = true;
    for (unsigned char c : *v) printable = printable && c > 0x20 && c < 0x7f;
    if (v->size() < 16) r.fail("http.token", r.get("http.token"), "must be at least 16 characters");
    else if (!printable) r.fail("http.token", r.get("http.token"), "must be printable ASCII without spaces");
    else s.http_token = *v;
  }
  if (const auto v = r.opt_integer("http.max_sessions", 1, 10000)) s.http_max_sessions = static_cast<int>(*v);
  if (const auto v = r.opt_integer("http.max_sessions_per_client", 1, 10000))
    s.http_max_sessions_per_client = static_cast<int>(*v);
}

// Every value of the file by its dotted key, as TOML text: what a reload compares.
std::map<std::string, std::string> flatten(const toml::table& root) {
  std::map<std::string, std::string> out;
  std::function<void(const toml::table&, const std::string&)> walk = [&](const toml::table& t, const std::string& prefix) {
    for (const auto& [k, v] : t) {
      const std::string key = prefix + std::string(k.str());
      if (const auto* sub = v.as_table()) {
        walk(*sub, key + ".");
        continue;
      }
      std::ostringstream o;
      v.visit([&](const auto& x) { o << x; });
      out[key] = o.str();
    }
  };
  walk(root, "");
  return out;
}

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
  // Looked at before it is read: a FIFO blocks the reader, a device never ends.
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    errors.push_back(path + ": cannot read the config file: " + std::strerror(errno));
    return s;
  }
  if (!S_ISREG(st.st_mode)) {
    errors.push_back(path + ": not a regular file (" +
                     (S_ISDIR(st.st_mode)    ? "a directory"
                      : S_ISFIFO(st.st_mode) ? "a FIFO"
                      : S_ISCHR(st.st_mode) || S_ISBLK(st.st_mode) ? "a device"
                                                                   : "a socket or the like") +
                     "); the config is a TOML text file");
    return s;
  }
  if (st.st_size > (1 << 20)) {
    errors.push_back(path + ": larger than 1 MiB; the config is a TOML text file");
    return s;
  }
  auto parsed = config::parse_file(path);
  if (!parsed) {  // syntax: nothing more can be read
    errors.push_back(parsed.error());
    return s;
  }
  const toml::table& root = *parsed;
  if (root.empty()) {  // every key would fall back to its default (the reference dose, the batch, the token)
    errors.push_back(path + ": the config file holds no settings (empty or only comments)");
    return s;
  }
  s.key_value = flatten(root);
  // one reader for the whole file: the pipeline's sections, then the daemon's own, then
  // every key neither asked for
  config::Reader r(path, root);
  pipeline::read_settings(r, s.pipeline);
  read_source(r, s);
  read_bursts_dose_stream(r, s);
  read_twin(r, s.twin);
  read_http(r, s);
  r.check_unknown();
  errors.insert(errors.end(), r.errors.begin(), r.errors.end());
  for (const auto& [key, where_set] : r.origins()) s.key_origin[key] = where_set;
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
  pipeline::validate(s.pipeline, errors);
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
  {
    std::vector<std::string> range_errors;
    acquire::check_valid_ranges(s.acquire.registers, range_errors);
    for (const auto& e : range_errors) {
      const std::string ch = e.substr(0, e.find(".valid_min"));  // "registers.<ch>"
      errors.push_back(at({(ch + ".valid_min").c_str(), (ch + ".valid_max").c_str()}) + e);
    }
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
  if (s.twin.track.enabled() && !s.twin.enabled()) {
    errors.push_back(at({"twin.track.key"}) + "twin.track.key is given but twin.config is not (the coupling is off)");
  } else if (s.twin.track.enabled() && ::stat(s.twin.config.c_str(), &twin_st) == 0 && S_ISREG(twin_st.st_mode)) {
    // the key must be a numeric key the mill file takes at both bounds (as `calibrate drive --track` checks)
    for (const double v : {s.twin.track.lo, s.twin.track.hi}) {
      std::vector<std::string> sets = s.twin.set;
      sets.push_back(s.twin.track.key + "=" + config::format_number(v));
      if (auto c = twin::load_config(s.twin.config, sets); !c) {
        errors.push_back(at({"twin.track.key", "twin.track.bounds"}) + "twin.track: " + s.twin.track.key + " = " +
                         config::format_number(v) + " (a bound): " + c.error());
        break;
      }
    }
  }
  if (s.http != "off") {
    const auto c = s.http.rfind(':');
    const std::string port = c == std::string::npos ? "" : s.http.substr(c + 1);
    const bool digits = !port.empty() && port.size() <= 5 && port.find_first_not_of("0123456789") == std::string::npos;
    if (c == std::string::npos || c == 0 || c + 1 == s.http.size())
      errors.push_back(at({"http.listen"}) + "http.listen (--http) '" + s.http + "' must be HOST:PORT or \"off\"");
    else if (!digits || std::stoi(port) > 65535)  // a resolver would take 70000 as 70000 mod 65536
      errors.push_back(at({"http.listen"}) + "http.listen (--http) '" + s.http + "': the port must be a number from 0 to "
                       "65535, got '" + port + "'");
    else if (!listens_on_loopback_only(s.http) && !s.http_allow_remote)
      errors.push_back(at({"http.listen", "http.allow_remote"}) + "http.listen (--http) '" + s.http +
                       "' listens beyond this machine: set http.allow_remote = true (and http.token, which POST "
                       "endpoints then require as 'Authorization: Bearer TOKEN'; without a token they are refused)");
  }
}

}  // namespace milltwin::daemon
