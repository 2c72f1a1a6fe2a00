#include "milltwin/daemon/dashboard.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <nlohmann/json.hpp>
#include <string_view>
#include <vector>

#include "milltwin/calibrate/calibrate.hpp"
#include "milltwin/signal/signal.hpp"

namespace milltwin::daemon {

// The files of daemon/web/, generated at build time (cmake/embed_files.cmake).
extern const DashboardAsset kDashboardAssets[];
extern const unsigned long kDashboardAssetCount;

namespace {

using nlohmann::json;

json num(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

HttpResponse bad(const std::string& message) { return {400, "text/plain", message + "\n"}; }

int hex_digit(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

// %XX and '+' decoded; a malformed escape is kept as it is.
std::string decode(std::string_view s) {
  std::string out;
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '+') {
      out += ' ';
    } else if (s[i] == '%' && i + 2 < s.size() && hex_digit(s[i + 1]) >= 0 && hex_digit(s[i + 2]) >= 0) {
      out += static_cast<char>(hex_digit(s[i + 1]) * 16 + hex_digit(s[i + 2]));
      i += 2;
    } else {
      out += s[i];
    }
  }
  return out;
}

// "a=1&b=2" as key → value; a key given twice is an error (named in `error`).
std::map<std::string, std::string> parse_query(const std::string& target, std::string& error) {
  std::map<std::string, std::string> out;
  const auto q = target.find('?');
  if (q == std::string::npos) return out;
  const std::string_view query = std::string_view(target).substr(q + 1);
  std::size_t pos = 0;
  while (pos < query.size()) {
    const std::size_t amp = std::min(query.find('&', pos), query.size());
    const std::string_view kv = query.substr(pos, amp - pos);
    pos = amp + 1;
    if (kv.empty()) continue;
    const std::size_t eq = kv.find('=');
    const std::string key = decode(kv.substr(0, eq));
    const std::string value = eq == std::string_view::npos ? "" : decode(kv.substr(eq + 1));
    if (out.count(key)) {
      error = "parameter '" + key + "' is given twice";
      return {};
    }
    out[key] = value;
  }
  return out;
}

std::optional<double> to_number(const std::string& s) {
  if (s.empty()) return std::nullopt;
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (*end != '\0' || !std::isfinite(v)) return std::nullopt;
  return v;
}

constexpr std::size_t kMaxSeriesPoints = 20000;

struct Channel {
  const char* name;
  const char* unit;
  const store::RollupStats store::RollupRow::*stats;
};
constexpr Channel kChannels[] = {{"rpm", "rpm", &store::RollupRow::rpm},
                                 {"torque_Nm", "N·m", &store::RollupRow::torque_Nm},
                                 {"power_W", "W", &store::RollupRow::power_W}};

// GET /api/series?channel=rpm|torque_Nm|power_W|<named channel>&since=S&step_s=N
HttpResponse series(const Daemon& d, const std::string& target) {
  std::string error;
  const auto params = parse_query(target, error);
  if (!error.empty()) return bad("/api/series: " + error);
  for (const auto& [key, value] : params)
    if (key != "channel" && key != "since" && key != "step_s")
      return bad("/api/series: unknown parameter '" + key + "' (channel, since, step_s)");

  std::string known = "rpm, torque_Nm, power_W";
  for (const auto& ch : d.named_channels()) known += ", " + ch.name;
  const auto c = params.find("channel");
  if (c == params.end()) return bad("/api/series: channel is missing (" + known + ")");
  const Channel* channel = nullptr;
  for (const auto& ch : kChannels)
    if (c->second == ch.name) channel = &ch;
  const store::StreamChannel* named = nullptr;
  for (const auto& ch : d.named_channels())
    if (c->second == ch.name) named = &ch;
  if (!channel && !named) return bad("/api/series: channel '" + c->second + "' is not one of " + known);

  double since = -300;
  if (const auto s = params.find("since"); s != params.end()) {
    const auto v = to_number(s->second);
    if (!v) return bad("/api/series: since '" + s->second + "' is not a number (Unix seconds, or <= 0: seconds before the newest)");
    since = *v;
  }
  long step = 1;
  if (const auto s = params.find("step_s"); s != params.end()) {
    const auto v = to_number(s->second);
    if (!v || *v != std::floor(*v) || *v < 1 || *v > 86400)
      return bad("/api/series: step_s '" + s->second + "' must be a whole number of seconds from 1 to 86400");
    step = static_cast<long>(*v);
  }

  const auto newest = d.rollup_newest();
  json out;
  out["channel"] = channel ? channel->name : named->name;
  out["unit"] = channel ? channel->unit : named->unit;
  out["step_s"] = step;
  json t = json::array(), n = json::array(), mean = json::array(), mn = json::array(), mx = json::array(),
       sd = json::array();
  if (newest) {
    const double until = static_cast<double>(*newest + 1);
    const double from = since <= 0 ? until + since : since;
    if (from < until && (until - from) / static_cast<double>(step) > kMaxSeriesPoints) {
      char msg[256];
      std::snprintf(msg, sizeof msg,
                    "/api/series: since=%s with step_s=%ld spans %.0f points, more than %zu: raise step_s or "
                    "move since closer",
                    params.count("since") ? params.at("since").c_str() : "-300", step,
                    std::ceil((until - from) / static_cast<double>(step)), kMaxSeriesPoints);
      return bad(msg);
    }
    out["since_s"] = from;
    out["until_s"] = until;
    // One channel's seconds, drive channel or named alike.
    std::vector<store::ChannelRollupRow> rows;
    if (channel) {
      for (const auto& r : d.rollup(from, until)) rows.push_back({r.second_s, r.n, r.*(channel->stats)});
    } else {
      rows = d.channel_rollup(named->name, from, until);
    }
    // One point per step: the mean over its samples, its min and max, and the
    // mean of its 1 s standard deviations (the rolling indicator, not the spread
    // of the whole step).
    std::size_t i = 0;
    while (i < rows.size()) {
      const std::int64_t bucket = rows[i].second_s - ((rows[i].second_s % step) + step) % step;
      std::int64_t count = 0, std_count = 0;
      double sum = 0, std_sum = 0, lo = INFINITY, hi = -INFINITY;
      const std::size_t first = i;
      for (; i < rows.size() && rows[i].second_s < bucket + step; ++i) {
        const auto& st = rows[i].stats;
        const auto k = rows[i].n;
        count += k;
        sum += st.mean * static_cast<double>(k);
        lo = std::min(lo, st.min);
        hi = std::max(hi, st.max);
        if (std::isfinite(st.std)) {
          std_sum += st.std * static_cast<double>(k);
          std_count += k;
        }
      }
      t.push_back(bucket);
      n.push_back(count);
      if (i - first == 1) {  // one stored second: its values as stored (x*n/n need not round back to x)
        const auto& st = rows[first].stats;
        mean.push_back(num(count ? st.mean : NAN));
        sd.push_back(num(std::isfinite(st.std) ? st.std : NAN));
      } else {
        mean.push_back(num(count ? sum / static_cast<double>(count) : NAN));
        sd.push_back(num(std_count ? std_sum / static_cast<double>(std_count) : NAN));
      }
      mn.push_back(num(lo));
      mx.push_back(num(hi));
    }
  } else {
    out["since_s"] = nullptr;
    out["until_s"] = nullptr;
  }
  out["t_s"] = t;
  out["n"] = n;
  out["mean"] = mean;
  out["min"] = mn;
  out["max"] = mx;
  out["std"] = sd;
  return {200, "application/json", out.dump() + "\n"};
}

// The indicators whose trend against milling time the page plots (the same as
// `milltwin trend`).
struct Indicator {
  const char* name;
  const char* channel;
  bool std_dev;
};
constexpr Indicator kIndicators[] = {
    {"power_W.mean", "power_W", false},     {"power_W.std", "power_W", true},
    {"torque_Nm.mean", "torque_Nm", false}, {"torque_Nm.std", "torque_Nm", true},
    {"rpm.mean", "rpm", false},             {"rpm.std", "rpm", true},
};

// /api/trend's "twin_track": the dynamic twin's fits of this batch ([twin.track]), null when
// the tracking is off. Arrays by burst in milling-time order; value and sigma null where the
// burst did not identify the key (identifiable false, why says why); the trend is the
// weighted line through the identifiable values (calibrate::fit_coefficient_trend), and
// current the value the next comparison uses (the last identifiable one; null: the mill file's).
json twin_track_json(const Daemon& d) {
  const auto& tk = d.settings().twin.track;
  if (!d.settings().twin.enabled() || !tk.enabled()) return nullptr;
  const auto rows = d.twin_track();
  json ids = json::array(), t = json::array(), v = json::array(), sg = json::array(), c2 = json::array(),
       ok = json::array(), why = json::array();
  std::vector<calibrate::TrackStep> steps;
  std::optional<double> current;
  for (const auto& r : rows) {
    if (r.key != tk.key) continue;
    ids.push_back(r.burst_id);
    t.push_back(r.milling_time_h ? num(*r.milling_time_h) : json(nullptr));
    v.push_back(r.identifiable ? num(r.value) : json(nullptr));
    sg.push_back(r.identifiable ? num(r.sigma) : json(nullptr));
    c2.push_back(num(r.chi2));
    ok.push_back(r.identifiable);
    why.push_back(r.identifiable ? json(nullptr) : json(r.why));
    calibrate::TrackStep st;
    st.milling_time_h = r.milling_time_h;
    st.value = r.value;
    st.sigma = r.sigma;
    st.identifiable = r.identifiable;
    steps.push_back(st);
    if (r.identifiable && std::isfinite(r.value)) current = r.value;
  }
  const auto tr = calibrate::fit_coefficient_trend(steps);
  return {{"key", tk.key},
          {"bounds", {tk.lo, tk.hi}},
          {"burst_id", ids},
          {"milling_time_h", t},
          {"value", v},
          {"sigma", sg},
          {"chi2", c2},
          {"identifiable", ok},
          {"why", why},
          {"n", tr.n},
          {"slope_per_h", num(tr.slope_per_h)},
          {"slope_stderr", num(tr.slope_stderr)},
          {"intercept", num(tr.intercept)},
          {"p_value", num(tr.p_value)},
          {"trend_valid", tr.valid},
          {"current", current ? num(*current) : json(nullptr)}};
}

// GET /api/trend: per indicator, the bursts' values against milling time and the
// least-squares trend (signal::fit_trend at signal.trend_alpha). The named channels
// stored with the bursts are indicators too: <name>.mean and <name>.std.
HttpResponse trend(const Daemon& d) {
  const auto bursts = d.bursts();
  const double alpha = d.settings().pipeline.signal.trend_alpha;
  json out;
  out["batch"] = d.settings().pipeline.batch.name;
  out["alpha"] = alpha;
  json inds = json::object();
  std::vector<Indicator> all(std::begin(kIndicators), std::end(kIndicators));
  std::vector<std::string> names;  // the named channels' indicator names, kept alive for `all`
  std::map<std::string, std::string> unit_of;
  for (const auto& b : bursts)
    for (const auto& c : b.channels)
      if (!store::is_drive_channel(c.channel) && !unit_of.count(c.channel)) unit_of[c.channel] = c.unit;
  names.reserve(2 * unit_of.size());
  for (const auto& [channel, unit] : unit_of) {
    names.push_back(channel + ".mean");
    names.push_back(channel + ".std");
  }
  for (std::size_t i = 0; i < names.size(); ++i) {
    const auto& channel = names[i].substr(0, names[i].rfind('.'));
    all.push_back({names[i].c_str(), unit_of.find(channel)->first.c_str(), i % 2 == 1});
  }
  for (const auto& ind : all) {
    std::vector<double> t, v;
    json ids = json::array();
    for (const auto& b : bursts) {
      if (!b.milling_time_h) continue;
      for (const auto& c : b.channels)
        if (c.channel == ind.channel) {
          const double x = ind.std_dev ? c.std : c.mean;
          if (!std::isfinite(x)) break;
          t.push_back(*b.milling_time_h);
          v.push_back(x);
          ids.push_back(b.burst_id);
        }
    }
    const auto tr = signal::fit_trend(t, v, alpha);
    inds[ind.name] = {{"burst_id", ids},
                      {"milling_time_h", t},
                      {"value", v},
                      {"n", tr.n},
                      {"slope_per_h", num(tr.slope_per_h)},
                      {"intercept", num(tr.intercept)},
                      {"slope_stderr", num(tr.slope_stderr)},
                      {"p_value", num(tr.p_value)},
                      {"detectable", tr.detectable}};
    if (const auto u = unit_of.find(ind.channel); u != unit_of.end()) inds[ind.name]["unit"] = u->second;
  }
  out["indicators"] = inds;
  out["twin_track"] = twin_track_json(d);
  return {200, "application/json", out.dump() + "\n"};
}

}  // namespace

const DashboardAsset* dashboard_asset(const std::string& path) {
  const std::string p = path == "/" ? "/index.html" : path;
  for (unsigned long i = 0; i < kDashboardAssetCount; ++i)
    if (p == kDashboardAssets[i].path) return &kDashboardAssets[i];
  return nullptr;
}

std::optional<HttpResponse> dashboard_request(Daemon& d, const std::string& method, const std::string& target) {
  const std::string path = target.substr(0, target.find('?'));
  const bool get = method == "GET";
  if (path == "/api/series") {
    if (!get) return HttpResponse{405, "text/plain", "method not allowed\n"};
    return series(d, target);
  }
  if (path == "/api/trend") {
    if (!get) return HttpResponse{405, "text/plain", "method not allowed\n"};
    return trend(d);
  }
  if (const DashboardAsset* a = dashboard_asset(path)) {
    if (!get) return HttpResponse{405, "text/plain", "method not allowed\n"};
    return HttpResponse{200, a->content_type, std::string(reinterpret_cast<const char*>(a->data), a->size)};
  }
  return std::nullopt;
}

}  // namespace milltwin::daemon
