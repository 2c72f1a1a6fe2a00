// milltwind's dashboard: the page at / (static files compiled into the binary,
// daemon/web/), GET /api/series (the 1 s rollup, aggregated) and GET /api/trend
// (the batch's indicators against milling time with their fitted trends).
// Formats: docs/dashboard.md.
#pragma once

#include <optional>
#include <string>

#include "milltwin/daemon/daemon.hpp"
#include "milltwin/daemon/http.hpp"

namespace milltwin::daemon {

// The answer when `target` is one of the dashboard's paths; std::nullopt otherwise.
std::optional<HttpResponse> dashboard_request(Daemon& daemon, const std::string& method, const std::string& target);

// One static file of the page ("/" is "/index.html"); nullptr when there is none.
struct DashboardAsset {
  const char* path;          // e.g. "/static/dashboard.js"
  const char* content_type;  // e.g. "text/javascript; charset=utf-8"
  const unsigned char* data;
  unsigned long size;
};
const DashboardAsset* dashboard_asset(const std::string& path);

}  // namespace milltwin::daemon
