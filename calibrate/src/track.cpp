// The rolling-ball track (CSV), read with the drive-burst reader's rules (docs/csv-format.md):
// header names pick the columns, the delimiter is the header's most frequent of , ; tab,
// a *_ms time column is milliseconds, other columns are ignored, errors are FILE:LINE.
#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <sstream>
#include <string_view>

#include "milltwin/calibrate/calibrate.hpp"

namespace milltwin::calibrate {

namespace {

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

std::string lower_unquoted(std::string_view s) {
  s = trim(s);
  if (s.size() >= 2 && s.front() == '"' && s.back() == '"') s = trim(s.substr(1, s.size() - 2));
  std::string out(s);
  for (auto& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

std::vector<std::string_view> split(std::string_view line, char d) {
  std::vector<std::string_view> out;
  for (std::size_t pos = 0;;) {
    const auto end = line.find(d, pos);
    out.push_back(line.substr(pos, end == std::string_view::npos ? std::string_view::npos : end - pos));
    if (end == std::string_view::npos) break;
    pos = end + 1;
  }
  return out;
}

}  // namespace

Result<Track> read_track(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return dem::Error{path + ":0: cannot open"};
  auto fail = [&](std::size_t line, const std::string& why) { return dem::Error{path + ":" + std::to_string(line) + ": " + why}; };
  Track t;
  t.file = path;
  std::string raw;
  std::size_t lineno = 0;
  char delim = ',';
  int tcol = -1, hcol = -1;
  std::size_t fields = 0;
  double tscale = 1.0, hscale = 1.0;
  bool header = false;
  while (std::getline(in, raw)) {
    ++lineno;
    std::string_view line(raw);
    if (lineno == 1 && line.size() >= 3 && line.substr(0, 3) == "\xEF\xBB\xBF") line.remove_prefix(3);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    for (const char ch : line)
      if (static_cast<unsigned char>(ch) < 0x20 && ch != '\t') return fail(lineno, "binary data: not a text CSV file");
    if (trim(line).empty()) {
      if (!header) return fail(lineno, "empty header line");
      continue;
    }
    if (!header) {
      const auto commas = std::count(line.begin(), line.end(), ',');
      const auto semis = std::count(line.begin(), line.end(), ';');
      const auto tabs = std::count(line.begin(), line.end(), '\t');
      delim = tabs > commas && tabs > semis ? '\t' : semis > commas ? ';' : ',';
      const auto names = split(line, delim);
      fields = names.size();
      for (std::size_t i = 0; i < names.size(); ++i) {
        const std::string n = lower_unquoted(names[i]);
        const bool is_t = n == "time_s" || n == "t_s" || n == "time" || n == "t_ms" || n == "time_ms";
        const bool is_h = n == "height_mm" || n == "height_m" || n == "height";
        if (is_t) {
          if (tcol >= 0) return fail(lineno, "ambiguous time columns");
          tcol = static_cast<int>(i);
          tscale = n.ends_with("_ms") ? 1e-3 : 1.0;
        }
        if (is_h) {
          if (hcol >= 0) return fail(lineno, "ambiguous height columns");
          hcol = static_cast<int>(i);
          hscale = n == "height_m" ? 1e3 : 1.0;
        }
      }
      if (tcol < 0) return fail(lineno, "missing required time column (accepted: time_s, t_s, time, t_ms, time_ms)");
      if (hcol < 0) return fail(lineno, "missing required height column (accepted: height_mm, height, height_m)");
      header = true;
      continue;
    }
    const auto f = split(line, delim);
    if (f.size() != fields)
      return fail(lineno, "row has " + std::to_string(f.size()) + " fields, header has " + std::to_string(fields));
    double v[2];
    const int cols[2] = {tcol, hcol};
    for (int k = 0; k < 2; ++k) {
      std::string_view s = trim(f[static_cast<std::size_t>(cols[k])]);
      if (!s.empty() && s.front() == '+') s.remove_prefix(1);
      const char* what = k == 0 ? "time" : "height";
      if (s.empty()) return fail(lineno, std::string("empty ") + what + " field");
      const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v[k]);
      if (ec != std::errc() || end != s.data() + s.size() || !std::isfinite(v[k]))
        return fail(lineno, std::string("not a number in the ") + what + " column: '" + std::string(s.substr(0, 40)) + "'");
    }
    const double ts = v[0] * tscale, h = v[1] * hscale;
    if (!t.t_s.empty() && !(ts > t.t_s.back()))
      return fail(lineno, "time must increase from row to row (" + std::to_string(ts) + " s after " +
                              std::to_string(t.t_s.back()) + " s)");
    t.t_s.push_back(ts);
    t.height_mm.push_back(h);
    t.line.push_back(lineno);
  }
  if (!header) return fail(lineno == 0 ? 1 : lineno, "empty file: no header and no data");
  if (t.t_s.empty()) return fail(lineno + 1, "no data rows after the header");
  return t;
}

Status write_track_csv(const Track& t, const std::string& path) {
  std::ofstream out(path, std::ios::binary);
  if (!out) return dem::Error{path + ": cannot write"};
  out << "t_s,height_mm\n";
  char buf[64];
  for (std::size_t i = 0; i < t.t_s.size(); ++i) {
    std::snprintf(buf, sizeof buf, "%.4f,%.3f\n", t.t_s[i], t.height_mm[i]);
    out << buf;
  }
  out.close();
  if (!out) return dem::Error{path + ": write failed"};
  return dem::Ok{};
}

}  // namespace milltwin::calibrate
