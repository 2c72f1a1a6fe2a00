#include "milltwin/daemon/health.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <sstream>

namespace milltwin::daemon {

std::string Health::body() const {
  if (reasons.empty()) return state + "\n";
  std::string out = state + ":";
  for (const auto& r : reasons) out += " " + r + ";";
  out.back() = '\n';
  return out;
}

// Samples arrive, but too few: below source.min_rate_fraction of the poll rate, once the
// rate has had two seconds to settle (a replay at its own pace is not judged).
bool rate_degraded(const Snapshot& s) {
  if (s.min_rate_fraction <= 0 || s.csv_source || s.acquire.ended || !(s.acquire.period_s > 0)) return false;
  if (s.uptime_s < 2.5) return false;
  return s.acquire.rate_Hz < s.min_rate_fraction / s.acquire.period_s;
}

Health health_of(const Snapshot& s) {
  Health h;
  auto unhealthy = [&](std::string why) {
    h.state = "unhealthy";
    h.status = 503;
    h.reasons.push_back(std::move(why));
  };
  if (!s.db_problem.empty()) unhealthy(s.db_problem);
  if (s.failed_commits_in_row >= 2) {  // one failure may be a moment's lock; two in a row is a fault
    char why[96];
    std::snprintf(why, sizeof why, "writer: %llu commits in a row failed over %.1f s: ",
                  static_cast<unsigned long long>(s.failed_commits_in_row), s.writer_failing_s);
    unhealthy(why + s.write_error + " (samples kept in memory, retried at each flush)");
  }
  if (!s.acquire.connected && !s.acquire.ended) unhealthy("source not connected");
  if (h.status == 200 && rate_degraded(s)) {
    char why[160];
    std::snprintf(why, sizeof why, "sample rate %.3g Hz is below %.0f %% of the poll rate %.4g Hz",
                  s.acquire.rate_Hz, 100 * s.min_rate_fraction, 1 / s.acquire.period_s);
    h.state = "degraded";
    h.status = 503;
    h.reasons.push_back(why);
  }
  return h;
}

double wall_now_s() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

double stale_after_s(const Snapshot& s) { return std::max(2.0, 5 * s.acquire.period_s); }

// A CSV replayed faster than real time has slot times ahead of the clock: a negative age,
// still acquiring until the file ends.
bool acquiring(const Snapshot& s, double now_s) {
  if (!s.acquire.connected || s.acquire.ended || !s.last_sample) return false;
  return now_s - s.last_sample->t_s <= stale_after_s(s);
}

HttpCounters& http_counters() {
  static HttpCounters c;
  return c;
}

std::string robustness_metrics_text(const Snapshot& s) {
  std::ostringstream o;
  o.precision(10);
  auto metric = [&](const char* name, const char* type, const char* help, double v) {
    o << "# HELP " << name << ' ' << help << "\n# TYPE " << name << ' ' << type << '\n' << name << ' ' << v << '\n';
  };
  const auto& a = s.acquire;
  metric("milltwin_bad_answers_total", "counter",
         "Modbus answers failing the checks of transaction id, protocol id, length, unit id, function or byte count",
         static_cast<double>(a.bad_answers));
  metric("milltwin_invalid_polls_total", "counter", "answers with a non-finite value (no sample stored)",
         static_cast<double>(a.invalid_polls));
  o << "# HELP milltwin_out_of_range_polls_total answers with a value outside registers.<channel>.valid_min/valid_max\n"
       "# TYPE milltwin_out_of_range_polls_total counter\n";
  for (int c = 0; c < 3; ++c)
    o << "milltwin_out_of_range_polls_total{channel=\"" << acquire::kChannelNames[c] << "\"} "
      << a.out_of_range_polls[c] << '\n';
  for (std::size_t c = 0; c < s.channels.size() && c < acquire::kMaxNamedChannels; ++c)
    o << "milltwin_out_of_range_polls_total{channel=\"" << s.channels[c].name << "\"} "
      << a.named_out_of_range_polls[c] << '\n';
  metric("milltwin_resync_discarded_bytes_total", "counter", "bytes discarded to resynchronise after bad frames",
         static_cast<double>(a.discarded_bytes));
  metric("milltwin_db_file_ok", "gauge", "0 once the database file was deleted or replaced while running",
         s.db_problem.empty() ? 1 : 0);
  metric("milltwin_writer_failing", "gauge", "1 while commits fail (two or more in a row: disk full, I/O error)",
         s.failed_commits_in_row >= 2 ? 1 : 0);
  metric("milltwin_writer_failing_seconds", "gauge", "how long commits have been failing (0 when the last worked)",
         s.writer_failing_s);
  metric("milltwin_bursts_recut_total", "counter",
         "bursts stored after a failed store, cut again from stream_samples once writing worked",
         static_cast<double>(s.bursts_recut));
  auto& hc = http_counters();
  metric("milltwin_http_sessions", "gauge", "HTTP connections being served", hc.sessions.load());
  metric("milltwin_http_sessions_refused_total", "counter", "HTTP connections closed at accept (http.max_sessions)",
         static_cast<double>(hc.refused.load()));
  metric("milltwin_http_sessions_evicted_total", "counter",
         "idle HTTP connections closed to make room (http.max_sessions, http.max_sessions_per_client)",
         static_cast<double>(hc.evicted.load()));
  metric("milltwin_http_accept_errors_total", "counter", "failed accepts (each followed by a growing pause)",
         static_cast<double>(hc.accept_errors.load()));
  metric("milltwin_http_unauthorised_total", "counter", "POST requests refused for want of the bearer token",
         static_cast<double>(hc.unauthorised.load()));
  const Health h = health_of(s);
  metric("milltwin_healthy", "gauge", "1 when /healthz answers 200", h.status == 200 ? 1 : 0);
  metric("milltwin_degraded", "gauge",
         "1 while samples arrive below source.min_rate_fraction of the poll rate (the reason: milltwin_health_reason)",
         h.state == "degraded" ? 1 : 0);
  o << "# HELP milltwin_health_reason why /healthz is not ok (one series per reason, value 1)\n"
       "# TYPE milltwin_health_reason gauge\n";
  for (const auto& r : h.reasons) {
    std::string label;
    for (char c : r) label += c == '"' || c == '\\' ? ' ' : c;
    o << "milltwin_health_reason{state=\"" << h.state << "\",reason=\"" << label << "\"} 1\n";
  }
  return o.str();
}

}  // namespace milltwin::daemon
