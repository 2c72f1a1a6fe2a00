#include "api_extra.hpp"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <stdexcept>

namespace milltwin::daemon {

using nlohmann::json;

namespace {

std::string percent_decode(const std::string& s) {
  std::string out;
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '+') {
      out += ' ';
    } else if (s[i] == '%' && i + 2 < s.size() && std::isxdigit(static_cast<unsigned char>(s[i + 1])) &&
               std::isxdigit(static_cast<unsigned char>(s[i + 2]))) {
      out += static_cast<char>(std::stoi(s.substr(i + 1, 2), nullptr, 16));
      i += 2;
    } else {
      out += s[i];
    }
  }
  return out;
}

HttpResponse bad_request(const std::string& why) { return {400, "text/plain", why + "\n"}; }

std::string iso_utc(double t_s) {
  const auto secs = static_cast<std::time_t>(std::floor(t_s));
  std::tm tm{};
  gmtime_r(&secs, &tm);
  char buf[64];
  std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02dZ", tm.tm_year + 1900, tm.tm_mon + 1, tm.tm_mday,
                tm.tm_hour, tm.tm_min, tm.tm_sec);
  return buf;
}

}  // namespace

std::map<std::string, std::string> parse_query(const std::string& target) {
  std::map<std::string, std::string> out;
  const auto q = target.find('?');
  if (q == std::string::npos) return out;
  const std::string query = target.substr(q + 1);
  std::size_t pos = 0;
  while (pos < query.size()) {
    const std::size_t amp = std::min(query.find('&', pos), query.size());
    const std::string kv = query.substr(pos, amp - pos);
    pos = amp + 1;
    if (kv.empty()) continue;
    const std::size_t eq = kv.find('=');
    if (eq == std::string::npos || eq == 0) throw std::invalid_argument("parameter '" + kv + "' is not key=value");
    const std::string key = percent_decode(kv.substr(0, eq));
    if (out.count(key)) throw std::invalid_argument("parameter '" + key + "' is given twice");
    out[key] = percent_decode(kv.substr(eq + 1));
  }
  return out;
}

double parameter_number(const std::string& name, const std::string& text, double lo, double hi) {
  auto fail = [&](const std::string& why) {
    char range[96];
    std::snprintf(range, sizeof range, "[%g, %g]", lo, hi);
    return std::invalid_argument("parameter '" + name + "' = '" + text + "': " + why + " (a decimal number in " +
                                 range + ")");
  };
  // Plain decimal only: digits, one sign, one point, an exponent; strtod alone would
  // also take hex, "inf" and "nan".
  bool digit = false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (std::isdigit(static_cast<unsigned char>(c))) digit = true;
    else if (!(c == '.' || c == 'e' || c == 'E' || c == '+' || c == '-')) throw fail("not a decimal number");
  }
  if (!digit) throw fail("not a number");
  errno = 0;
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (end != text.c_str() + text.size()) throw fail("not a number");
  if (errno == ERANGE || !std::isfinite(v)) throw fail("out of range");
  if (!(v >= lo && v <= hi)) throw fail("out of range");
  return v;
}

std::optional<HttpResponse> check_mutation(const DaemonSettings& s, const std::string& method,
                                           const std::string& authorization) {
  if (method != "POST") return std::nullopt;
  if (!s.http_token.empty()) {
    const std::string want = "Bearer " + s.http_token;
    // Compared over the whole length whatever differs first (no early exit to time).
    unsigned diff = authorization.size() == want.size() ? 0u : 1u;
    for (std::size_t i = 0; i < want.size(); ++i)
      diff |= static_cast<unsigned char>(want[i]) ^ static_cast<unsigned char>(i < authorization.size() ? authorization[i] : 0);
    if (diff == 0) return std::nullopt;
    return HttpResponse{401, "text/plain", "this endpoint needs 'Authorization: Bearer <http.token>'\n"};
  }
  if (s.http != "off" && !listens_on_loopback_only(s.http))
    return HttpResponse{403, "text/plain",
                        "read-only: milltwind listens beyond loopback without http.token, so POST endpoints are off\n"};
  return std::nullopt;
}

json batch_state_json(const Snapshot& s) {
  return {{"name", s.batch},
          {"since_t_s", s.batch_since_t_s},
          {"since_utc", iso_utc(s.batch_since_t_s)},
          {"started_by", s.batch_started_by},
          {"material", s.material ? json(*s.material) : json(nullptr)},
          {"milling_time_s", s.milling_s},
          {"downtime_s", s.downtime_s},
          {"restarts", s.restarts}};
}

namespace {

// std::invalid_argument (a bad parameter) is a 400 naming it.
template <class F>
HttpResponse checked(F f) {
  try {
    return f();
  } catch (const std::invalid_argument& e) {
    return bad_request(e.what());
  }
}

}  // namespace

HttpResponse get_batch(Daemon& d, const std::string&) {
  const auto s = d.snapshot();
  json j = batch_state_json(s);
  j["powder_mass_g"] = s.powder_mass_g ? json(*s.powder_mass_g) : json(nullptr);
  j["reference_Wh_per_g"] = s.reference_Wh_per_g ? json(*s.reference_Wh_per_g) : json(nullptr);
  j["dose_Wh_per_g"] = s.dose_Wh_per_g && std::isfinite(*s.dose_Wh_per_g) ? json(*s.dose_Wh_per_g) : json(nullptr);
  return HttpResponse{200, "application/json", j.dump() + "\n"};
}

HttpResponse post_batch(Daemon& d, const std::string& target) {
  return checked([&] {
    // name (required), material, powder_mass_g, reference_Wh_per_g
    const auto q = parse_query(target);
    Daemon::NewBatch b;
    for (const auto& [k, v] : q) {
      if (k == "name") b.name = v;
      else if (k == "material") b.material = v;
      else if (k == "powder_mass_g") b.powder_mass_g = parameter_number(k, v, 1e-3, 1e7);
      else if (k == "reference_Wh_per_g") b.reference_Wh_per_g = parameter_number(k, v, 1e-6, 1e6);
      else return bad_request("unknown parameter '" + k + "' (name, material, powder_mass_g, reference_Wh_per_g)");
    }
    if (b.name.empty()) return bad_request("give the new batch's name (POST /api/batch?name=...)");
    try {
      d.start_batch(b);
    } catch (const std::invalid_argument& e) {
      const std::string why = e.what();
      const bool conflict = why.find("already exists") != std::string::npos || why.find("still being") != std::string::npos;
      return HttpResponse{conflict ? 409 : 400, "text/plain", why + "\n"};
    }
    return HttpResponse{202, "application/json",
                        json{{"started", b.name}, {"note", "takes effect at the writer's next flush"}}.dump() + "\n"};
  });
}

HttpResponse post_burst(Daemon& d, const std::string&) {
  return checked([&] {
    const double wait = d.snapshot().burst_wait_s;
    if (!d.request_burst())
      return HttpResponse{409, "application/json",
                          json{{"requested", false},
                               {"already_pending", true},
                               {"reason", "a burst request is already waiting (bursts never overlap)"},
                               {"retry_after_s", wait}}
                                  .dump() +
                              "\n"};
    return HttpResponse{202, "application/json",
                        json{{"requested", true},
                             {"already_pending", false},
                             {"duration_s", d.settings().bursts.duration_s},
                             {"starts_after_s", wait}}
                                .dump() +
                            "\n"};
  });
}

HttpResponse post_dose(Daemon& d, const std::string& target) {
  return checked([&] {
    const auto q = parse_query(target);
    std::optional<double> reference, mass;
    for (const auto& [k, v] : q) {
      if (k == "reference_Wh_per_g") reference = parameter_number(k, v, 1e-6, 1e6);
      else if (k == "powder_mass_g") mass = parameter_number(k, v, 1e-3, 1e7);
      else return bad_request("unknown parameter '" + k + "' (reference_Wh_per_g, powder_mass_g)");
    }
    if (!reference && !mass) return bad_request("give reference_Wh_per_g and/or powder_mass_g");
    d.set_dose(reference, mass);
    return HttpResponse{200, "application/json", latest_json(d.snapshot())};
  });
}

}  // namespace milltwin::daemon
