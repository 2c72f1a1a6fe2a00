// The HTTP endpoints of the batch (POST/GET /api/batch), the burst request that never
// overlaps (POST /api/bursts) and the strictly checked dose (POST /api/dose), kept out
// of http.cpp; routed by the one table of routes.cpp. A bad parameter is a 400 naming it.
#pragma once

#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "milltwin/daemon/http.hpp"

namespace milltwin::daemon {

// One route each (target: the request target, query included).
HttpResponse get_batch(Daemon& d, const std::string& target);
HttpResponse post_batch(Daemon& d, const std::string& target);
HttpResponse post_burst(Daemon& d, const std::string& target);
HttpResponse post_dose(Daemon& d, const std::string& target);
// GET /api/bursts (http.cpp): this batch's stored bursts.
HttpResponse get_bursts(Daemon& d, const std::string& target);

// "batch_state" of /api/latest: since when the batch runs, its milling time and downtime.
nlohmann::json batch_state_json(const Snapshot& s);

// A number from an HTTP parameter: plain decimal (no hex, inf or nan), finite and in
// [lo, hi]; the error names the parameter and the range.
double parameter_number(const std::string& name, const std::string& text, double lo, double hi);

// May this request change anything? POST needs "Authorization: Bearer <http.token>"
// when a token is set; without one, POST is refused when listening beyond loopback
// (read-only). nullopt: allowed; else the 401/403 answer.
std::optional<HttpResponse> check_mutation(const DaemonSettings& s, const std::string& method,
                                           const std::string& authorization);

// key=value pairs of a query string (percent-decoded); throws std::invalid_argument on
// a part without '=' or a repeated key.
std::map<std::string, std::string> parse_query(const std::string& target);

}  // namespace milltwin::daemon
