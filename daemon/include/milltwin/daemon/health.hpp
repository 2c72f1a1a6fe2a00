// milltwind's health (/healthz) and the metrics of rejected data and faults, kept
// apart from http.cpp: what makes the daemon unhealthy or degraded, and why.
#pragma once

#include <atomic>
#include <cstdint>
#include <string>
#include <vector>

#include "milltwin/daemon/daemon.hpp"

namespace milltwin::daemon {

struct Health {
  int status = 200;           // 200 ok, 503 unhealthy or degraded
  std::string state = "ok";   // "ok", "degraded" (data arrives, too little of it), "unhealthy"
  std::vector<std::string> reasons;
  std::string body() const;   // "ok\n", or the state and one reason per line
};

Health health_of(const Snapshot& s);

// Whether the daemon is acquiring at wall time now_s (Unix s): the source connected and
// not ended, and its last sample at most stale_after_s(s) old. While it is not, the live
// gauges of /metrics are absent and the poll rate is 0 (docs/daemon.md "Prometheus
// metrics"); /api/latest says so in `acquiring` and the page greys its live values.
bool acquiring(const Snapshot& s, double now_s);
// Five poll periods, and never under 2 s: the page polls every second, Prometheus every 5 s.
double stale_after_s(const Snapshot& s);
double wall_now_s();  // the system clock, Unix s

// The HTTP server's own counters (one server per process).
struct HttpCounters {
  std::atomic<int> sessions{0};                 // connections being served now
  std::atomic<std::uint64_t> refused{0};        // closed at accept: every session busy answering
  std::atomic<std::uint64_t> evicted{0};        // waiting sessions closed to make room (per client or in all)
  std::atomic<std::uint64_t> accept_errors{0};  // failed accepts (out of file descriptors, ...)
  std::atomic<std::uint64_t> unauthorised{0};   // POSTs refused (no or wrong token, read-only)
};
HttpCounters& http_counters();

// Prometheus text of the counters and gauges added for faults and rejected data.
std::string robustness_metrics_text(const Snapshot& s);

}  // namespace milltwin::daemon
