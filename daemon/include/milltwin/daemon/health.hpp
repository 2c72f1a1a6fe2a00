// milltwind's health (/healthz) and the metrics of rejected data and faults, kept
// apart from http.cpp: what makes the daemon unhealthy or degraded, and why.
#pragma once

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

// Prometheus text of the counters and gauges added for faults and rejected data.
std::string robustness_metrics_text(const Snapshot& s);

}  // namespace milltwin::daemon
