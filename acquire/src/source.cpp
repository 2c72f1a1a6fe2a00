#include "milltwin/acquire/source.hpp"

#include <charconv>
#include <map>
#include <sstream>

namespace milltwin::acquire {

namespace {

int to_int(const std::string& url, const std::string& what, const std::string& v, int lo, int hi) {
  int out = 0;
  const auto* end = v.data() + v.size();
  auto [p, ec] = std::from_chars(v.data(), end, out);
  if (ec != std::errc() || p != end || out < lo || out > hi)
    throw SourceError(url + ": " + what + " '" + v + "' must be an integer in [" + std::to_string(lo) + ", " +
                      std::to_string(hi) + "]");
  return out;
}

std::map<std::string, std::string> query(const std::string& url, const std::string& q) {
  std::map<std::string, std::string> out;
  std::stringstream ss(q);
  std::string kv;
  while (std::getline(ss, kv, '&')) {
    if (kv.empty()) continue;
    const auto eq = kv.find('=');
    if (eq == std::string::npos || eq == 0) throw SourceError(url + ": query part '" + kv + "' is not key=value");
    out[kv.substr(0, eq)] = kv.substr(eq + 1);
  }
  return out;
}

void reject_unknown(const std::string& url, const std::map<std::string, std::string>& q,
                    std::initializer_list<const char*> known) {
  for (const auto& [k, v] : q) {
    bool ok = false;
    for (const char* n : known) ok = ok || k == n;
    if (!ok) throw SourceError(url + ": unknown parameter '" + k + "'");
  }
}

}  // namespace

Source parse_source(const std::string& url) {
  auto starts = [&](const char* p) { return url.rfind(p, 0) == 0; };
  if (starts("modbus-tcp://")) {
    std::string rest = url.substr(13), q;
    if (auto qm = rest.find('?'); qm != std::string::npos) {
      q = rest.substr(qm + 1);
      rest = rest.substr(0, qm);
    }
    TcpSource s;
    std::string host = rest, port;
    if (!rest.empty() && rest[0] == '[') {  // [::1]:502
      const auto close = rest.find(']');
      if (close == std::string::npos) throw SourceError(url + ": unterminated '[' in host");
      host = rest.substr(1, close - 1);
      if (close + 1 < rest.size()) {
        if (rest[close + 1] != ':') throw SourceError(url + ": expected ':' after ']'");
        port = rest.substr(close + 2);
      }
    } else if (auto c = rest.rfind(':'); c != std::string::npos) {
      host = rest.substr(0, c);
      port = rest.substr(c + 1);
    }
    if (host.empty()) throw SourceError(url + ": no host (modbus-tcp://HOST:PORT)");
    s.host = host;
    if (!port.empty()) s.port = to_int(url, "port", port, 1, 65535);
    const auto params = query(url, q);
    reject_unknown(url, params, {"unit"});
    if (auto it = params.find("unit"); it != params.end()) s.unit = to_int(url, "unit", it->second, 0, 255);
    return s;
  }
  if (starts("modbus-rtu://")) {
    std::string rest = url.substr(13), q;
    if (auto qm = rest.find('?'); qm != std::string::npos) {
      q = rest.substr(qm + 1);
      rest = rest.substr(0, qm);
    }
    if (rest.empty() || rest[0] != '/')
      throw SourceError(url + ": the device must be an absolute path (modbus-rtu:///dev/ttyUSB0?baud=...)");
    RtuSource s;
    s.device = rest;
    const auto params = query(url, q);
    reject_unknown(url, params, {"baud", "parity", "unit", "data_bits", "stop_bits"});
    if (auto it = params.find("baud"); it != params.end()) s.baud = to_int(url, "baud", it->second, 300, 4000000);
    if (auto it = params.find("parity"); it != params.end()) {
      if (it->second != "N" && it->second != "E" && it->second != "O")
        throw SourceError(url + ": parity '" + it->second + "' must be N, E or O");
      s.parity = it->second[0];
    }
    if (auto it = params.find("unit"); it != params.end()) s.unit = to_int(url, "unit", it->second, 1, 247);
    if (auto it = params.find("data_bits"); it != params.end()) s.data_bits = to_int(url, "data_bits", it->second, 5, 8);
    if (auto it = params.find("stop_bits"); it != params.end()) s.stop_bits = to_int(url, "stop_bits", it->second, 1, 2);
    return s;
  }
  if (starts("csv://")) {
    CsvSource s;
    std::stringstream ss(url.substr(6));
    std::string f;
    while (std::getline(ss, f, ','))
      if (!f.empty()) s.files.push_back(f);
    if (s.files.empty()) throw SourceError(url + ": no file (csv://FILE[,FILE...])");
    return s;
  }
  throw SourceError(url + ": unknown source (modbus-tcp://HOST:PORT, modbus-rtu:///dev/DEVICE?baud=..., csv://FILE)");
}

std::string to_string(const Source& src) {
  if (const auto* t = std::get_if<TcpSource>(&src))
    return "modbus-tcp://" + t->host + ":" + std::to_string(t->port) + "?unit=" + std::to_string(t->unit);
  if (const auto* r = std::get_if<RtuSource>(&src))
    return "modbus-rtu://" + r->device + "?baud=" + std::to_string(r->baud) + "&parity=" + std::string(1, r->parity) +
           "&unit=" + std::to_string(r->unit);
  std::string out = "csv://";
  const auto& c = std::get<CsvSource>(src);
  for (std::size_t i = 0; i < c.files.size(); ++i) out += (i ? "," : "") + c.files[i];
  return out;
}

int bits_per_byte(const RtuSource& s) { return 1 + s.data_bits + (s.parity == 'N' ? 0 : 1) + s.stop_bits; }

int rtu_poll_bytes(const ReadPlan& plan) {
  int bytes = 0;
  for (const ReadRequest& r : plan.requests) bytes += 8 + 5 + 2 * r.count;
  return bytes;
}

double rtu_min_period_s(const RtuSource& s, const ReadPlan& plan) {
  return static_cast<double>(rtu_poll_bytes(plan)) * bits_per_byte(s) / s.baud;
}

double rtu_frame_silence_s(const RtuSource& s) {
  // 3.5 character times; the spec fixes it at 1.75 ms above 19200 baud.
  return s.baud > 19200 ? 1.75e-3 : 3.5 * bits_per_byte(s) / s.baud;
}

}  // namespace milltwin::acquire
