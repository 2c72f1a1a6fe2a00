#include "milltwin/daemon/health.hpp"

#include <sstream>

namespace milltwin::daemon {

std::string Health::body() const {
  if (reasons.empty()) return state + "\n";
  std::string out = state + ":";
  for (const auto& r : reasons) out += " " + r + ";";
  out.back() = '\n';
  return out;
}

Health health_of(const Snapshot& s) {
  Health h;
  auto unhealthy = [&](std::string why) {
    h.state = "unhealthy";
    h.status = 503;
    h.reasons.push_back(std::move(why));
  };
  if (!s.db_problem.empty()) unhealthy(s.db_problem);
  if (!s.acquire.connected && !s.acquire.ended) unhealthy("source not connected");
  return h;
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
  metric("milltwin_resync_discarded_bytes_total", "counter", "bytes discarded to resynchronise after bad frames",
         static_cast<double>(a.discarded_bytes));
  metric("milltwin_db_file_ok", "gauge", "0 once the database file was deleted or replaced while running",
         s.db_problem.empty() ? 1 : 0);
  const Health h = health_of(s);
  metric("milltwin_healthy", "gauge", "1 when /healthz answers 200", h.status == 200 ? 1 : 0);
  return o.str();
}

}  // namespace milltwin::daemon
