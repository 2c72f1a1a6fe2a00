// milltwind's HTTP routes: one table of (method, path, handler), registered one way,
// Routes::add (as the CLI's Commands::add). A path in the table asked with another
// method is 405; the page's static files (dashboard_asset) come after; anything else
// is 404. Formats: docs/daemon.md "HTTP", docs/dashboard.md.
#include <optional>
#include <string>
#include <vector>

#include "api_extra.hpp"
#include "milltwin/daemon/dashboard.hpp"
#include "milltwin/daemon/health.hpp"
#include "milltwin/daemon/http.hpp"

namespace milltwin::daemon {

namespace {

using Handler = HttpResponse (*)(Daemon& d, const std::string& target);

class Routes {
 public:
  Routes& add(const char* method, const char* path, Handler handler) {
    routes_.push_back({method, path, handler});
    return *this;
  }
  // The answer of the route for (method, path); 405 when only the method differs;
  // nullopt when no route has the path.
  std::optional<HttpResponse> answer(Daemon& d, const std::string& method, const std::string& path,
                                     const std::string& target) const {
    bool path_known = false;
    for (const auto& r : routes_) {
      if (path != r.path) continue;
      if (method == r.method) return r.handler(d, target);
      path_known = true;
    }
    if (path_known) return HttpResponse{405, "text/plain", "method not allowed\n"};
    return std::nullopt;
  }

 private:
  struct Route {
    std::string method, path;
    Handler handler;
  };
  std::vector<Route> routes_;
};

HttpResponse get_healthz(Daemon& d, const std::string&) {
  const Health h = health_of(d.snapshot());
  return {h.status, "text/plain", h.body()};
}
HttpResponse get_metrics(Daemon& d, const std::string&) {
  return {200, "text/plain; version=0.0.4", metrics_text(d.snapshot())};
}
HttpResponse get_latest(Daemon& d, const std::string&) { return {200, "application/json", latest_json(d.snapshot())}; }
HttpResponse get_dashboard_api(Daemon& d, const std::string& target) {  // dashboard.cpp: /api/series, /api/trend
  return dashboard_request(d, "GET", target).value();
}

Routes make_routes() {
  Routes r;
  r.add("GET", "/healthz", get_healthz)
      .add("GET", "/metrics", get_metrics)
      .add("GET", "/api/latest", get_latest)
      .add("GET", "/api/bursts", get_bursts)     // http.cpp
      .add("POST", "/api/bursts", post_burst)    // api_extra.cpp from here on
      .add("POST", "/api/dose", post_dose)
      .add("GET", "/api/batch", get_batch)
      .add("POST", "/api/batch", post_batch)
      .add("GET", "/api/series", get_dashboard_api)
      .add("GET", "/api/trend", get_dashboard_api);
  return r;
}

}  // namespace

HttpResponse handle_request(Daemon& d, const std::string& method, const std::string& target) {
  static const Routes routes = make_routes();  // immutable once built
  const std::string path = target.substr(0, target.find('?'));
  try {
    if (auto r = routes.answer(d, method, path, target)) return *r;
    if (auto r = dashboard_request(d, method, target)) return *r;  // /, /static/*: the page's files
    return {404, "text/plain", "not found\n"};
  } catch (const std::exception& e) {
    return {500, "text/plain", std::string(e.what()) + "\n"};
  }
}

}  // namespace milltwin::daemon
