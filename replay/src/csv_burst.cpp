// CSV burst reader: streaming, validating, auto-detecting. Rules: docs/csv-format.md.
#include "milltwin/replay/csv_burst.hpp"
#include "milltwin/replay/gaps.hpp"

#include <openssl/evp.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fcntl.h>
#include <memory>
#include <new>
#include <stdexcept>
#include <optional>
#include <string_view>
#include <sys/stat.h>
#include <unistd.h>

namespace milltwin::replay {

CsvError::CsvError(std::string file, std::size_t line, std::string reason)
    : std::runtime_error(line ? file + ":" + std::to_string(line) + ": " + reason : file + ": " + reason),
      file_(std::move(file)),
      line_(line),
      reason_(std::move(reason)) {}

std::int64_t Burst::missing_samples() const {
  std::int64_t n = 0;
  for (const auto& g : gaps) n += g.missing_samples;
  return n;
}

namespace {

constexpr double kRadPerSecPerRpm = 2.0 * 3.14159265358979323846 / 60.0;

std::string lower(std::string_view s) {
  std::string out(s);
  std::transform(out.begin(), out.end(), out.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return out;
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

std::string_view unquote(std::string_view s) {
  s = trim(s);
  if (s.size() >= 2 && s.front() == '"' && s.back() == '"') s = s.substr(1, s.size() - 2);
  return trim(s);
}

// The drive's numbers are short plain decimals ("-12.3456"). For those, m / 10^k
// with m < 2^53 and k <= 22 is one correctly rounded division of two exact
// doubles (Clinger's fast path): the same double std::from_chars gives, at a
// fraction of the cost. Anything else (exponents, long mantissas, spaces, inf,
// nan, junk) returns nullopt and takes the general path with its checks.
// Scans a plain decimal from p up to the delimiter (or the end); on success p is
// left on the delimiter/end. On failure p is unspecified and the caller rescans.
bool scan_plain_decimal(const char*& p, const char* const end, const char delim, double& out) {
  static constexpr double kPow10[] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,  1e8,  1e9,  1e10, 1e11,
                                      1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};
  bool negative = false;
  if (p != end && (*p == '-' || *p == '+')) negative = *p++ == '-';
  std::uint64_t m = 0;
  int digits = 0, frac = 0;
  const char* const int_start = p;
  for (; p != end && static_cast<unsigned>(*p - '0') < 10; ++p, ++digits) m = m * 10 + static_cast<unsigned>(*p - '0');
  const bool had_int = p != int_start;
  if (p != end && *p == '.') {
    ++p;
    const char* const frac_start = p;
    for (; p != end && static_cast<unsigned>(*p - '0') < 10; ++p, ++digits) m = m * 10 + static_cast<unsigned>(*p - '0');
    frac = static_cast<int>(p - frac_start);
    if (!had_int && frac == 0) return false;
  } else if (!had_int) {
    return false;
  }
  if ((p != end && *p != delim) || digits > 15 || frac > 22) return false;  // 15 digits < 2^53
  const double v = static_cast<double>(m) / kPow10[frac];
  out = negative ? -v : v;
  return true;
}

// A field shown in a message: short, with unprintable bytes escaped.
std::string shown(std::string_view s) {
  std::string out;
  for (std::size_t i = 0; i < s.size() && i < 40; ++i) {
    const auto c = static_cast<unsigned char>(s[i]);
    if (c >= 0x20 && c < 0x7f) {
      out += static_cast<char>(c);
    } else {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02x", c);
      out += buf;
    }
  }
  if (s.size() > 40) out += "...";
  return "'" + out + "'";
}

std::string fmt_g(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}

class Sha256 {
 public:
  Sha256() : ctx_(EVP_MD_CTX_new(), EVP_MD_CTX_free) { EVP_DigestInit_ex(ctx_.get(), EVP_sha256(), nullptr); }
  void update(const char* data, std::size_t n) { EVP_DigestUpdate(ctx_.get(), data, n); }
  std::string hex() {
    std::array<unsigned char, EVP_MAX_MD_SIZE> md{};
    unsigned int len = 0;
    EVP_DigestFinal_ex(ctx_.get(), md.data(), &len);
    static const char* digits = "0123456789abcdef";
    std::string out;
    for (unsigned int i = 0; i < len; ++i) {
      out += digits[md[i] >> 4];
      out += digits[md[i] & 15];
    }
    return out;
  }

 private:
  std::unique_ptr<EVP_MD_CTX, decltype(&EVP_MD_CTX_free)> ctx_;
};

enum class Role { time, rpm, torque, power, unknown, channel };

struct ColumnNames {
  // Accepted header names, lower case, in order of preference.
  static constexpr std::array<std::string_view, 3> time_s{"time_s", "t_s", "time"};
  static constexpr std::array<std::string_view, 2> time_ms{"t_ms", "time_ms"};
  static constexpr std::array<std::string_view, 3> rpm{"rpm", "speed_rpm", "speed"};
  static constexpr std::array<std::string_view, 2> torque{"torque_nm", "torque"};
  static constexpr std::array<std::string_view, 2> power{"power_w", "power"};
};

template <std::size_t N>
bool one_of(const std::string& name, const std::array<std::string_view, N>& names) {
  return std::find(names.begin(), names.end(), name) != names.end();
}

// Parses and validates rows one line at a time; keeps only the four columns.
// A step between two times as written: their difference in binary carries the rounding of
// the larger one (ulp u), e.g. 99.8 - 99.6 = 0.20000000000000284. A step many times u is
// rounded to the decimal grid just above 4 u (1e-13 for times below 100; 1e-3 for epoch
// milliseconds, 1e-6 for epoch seconds), which restores the decimal step the file wrote.
double decimal_step(double step, const std::vector<double>& raw) {
  double top = 0;
  for (double v : raw) top = std::max(top, std::abs(v));
  const double ulp = std::nextafter(top, INFINITY) - top;
  if (!(step > 0) || !(ulp > 0) || !std::isfinite(step)) return step;
  const int e = static_cast<int>(std::ceil(std::log10(4.0 * ulp)));
  if (e < -300 || step < 100.0 * std::pow(10.0, e)) return step;
  if (e < 0 && e >= -22) {
    const double inv = std::pow(10.0, -e);  // an exact integer
    return std::round(step * inv) / inv;
  }
  const double q = std::pow(10.0, e);
  return e >= 0 && e <= 22 ? std::round(step / q) * q : step;
}

class Parser {
 public:
  Parser(std::string name, const CsvOptions& options) : name_(std::move(name)), opt_(options) {}

  void line(std::string_view text, std::size_t lineno) {
    if (!text.empty() && text.back() == '\r') text.remove_suffix(1);
    if (lineno == 1 && text.size() >= 3 && static_cast<unsigned char>(text[0]) == 0xEF &&
        static_cast<unsigned char>(text[1]) == 0xBB && static_cast<unsigned char>(text[2]) == 0xBF)
      text.remove_prefix(3);
    if (!have_header_) {
      check_text(text, lineno);
      if (trim(text).empty()) fail(lineno, "empty header line");
      check_utf8(text, lineno);
      header(text, lineno);
      return;
    }
    if (trim(text).empty()) {
      ++blank_lines_;
      return;
    }
    row(text, lineno);
  }

  Burst finish(std::size_t last_line, std::string sha) {
    if (!have_header_) fail(last_line == 0 ? 1 : last_line, "empty file: no header and no data");
    if (b_.t_s.empty()) fail(last_line + 1, "no data rows after the header");
    if (b_.t_s.size() < 2)
      fail(line_of_row_[0], "only one data row: a burst needs at least two (a single row has no sample period)");
    b_.file = name_;
    b_.content_sha256 = std::move(sha);
    find_gaps();
    if (!unknown_.empty()) {
      std::string list;
      for (const auto& u : unknown_) list += (list.empty() ? "" : ", ") + u;
      b_.notices.push_back(name_ + ": ignoring unknown columns: " + list);
    }
    if (b_.power_computed) b_.notices.push_back(name_ + ": no power column: power computed as torque x angular speed");
    if (blank_lines_ > 0) b_.notices.push_back(name_ + ": skipped " + std::to_string(blank_lines_) + " blank lines");
    if (negative_speed_rows_ > 0)
      b_.warnings.push_back(name_ + ":" + std::to_string(first_negative_line_) + ": negative speed " +
                            fmt_g(first_negative_rpm_) + " rpm (" + std::to_string(negative_speed_rows_) +
                            " rows with negative speed; physically impossible for this drive)");
    return std::move(b_);
  }

  void reserve(std::size_t rows) {
    b_.t_s.reserve(rows);
    b_.rpm.reserve(rows);
    b_.torque_Nm.reserve(rows);
    b_.power_W.reserve(rows);
    reserve_rows_ = rows;
  }

  [[noreturn]] void fail(std::size_t lineno, const std::string& reason) const { throw CsvError(name_, lineno, reason); }

 private:
  // Control bytes other than tab mean binary data. Branch-free over the line so
  // the check vectorises; the slow search runs only on a hit.
  void check_text(std::string_view text, std::size_t lineno, std::size_t offset = 0) const {
    unsigned bad = 0;
    for (const char ch : text) {
      const auto c = static_cast<unsigned char>(ch);
      bad |= static_cast<unsigned>(c < 0x20) & static_cast<unsigned>(c != '\t');
    }
    if (!bad) return;
    for (std::size_t i = 0; i < text.size(); ++i) {
      const auto c = static_cast<unsigned char>(text[i]);
      if (c < 0x20 && c != '\t')
        fail(lineno, "binary data (byte " + shown(text.substr(i, 1)) + " at column " + std::to_string(offset + i + 1) +
                         "): not a text CSV file");
    }
  }

  // The header must be UTF-8 text; binary files often start with bytes >= 0x80.
  void check_utf8(std::string_view text, std::size_t lineno) const {
    for (std::size_t i = 0; i < text.size();) {
      const auto c = static_cast<unsigned char>(text[i]);
      const std::size_t len = c < 0x80 ? 1 : (c >> 5) == 6 ? 2 : (c >> 4) == 14 ? 3 : (c >> 3) == 30 ? 4 : 0;
      bool ok = len != 0 && i + len <= text.size();
      for (std::size_t k = 1; ok && k < len; ++k) ok = (static_cast<unsigned char>(text[i + k]) >> 6) == 2;
      if (!ok)
        fail(lineno, "binary data (byte " + shown(text.substr(i, 1)) + " at column " + std::to_string(i + 1) +
                         " is not UTF-8 text): not a text CSV file");
      i += len;
    }
  }

  void header(std::string_view text, std::size_t lineno) {
    if (opt_.delimiter) {
      delim_ = *opt_.delimiter;
    } else {
      const auto commas = std::count(text.begin(), text.end(), ',');
      const auto semis = std::count(text.begin(), text.end(), ';');
      const auto tabs = std::count(text.begin(), text.end(), '\t');
      delim_ = tabs > commas && tabs > semis ? '\t' : semis > commas ? ';' : ',';
    }
    std::vector<std::string> names;
    for (std::size_t pos = 0;;) {
      const auto end = text.find(delim_, pos);
      names.push_back(std::string(unquote(text.substr(pos, end == std::string_view::npos ? end : end - pos))));
      if (end == std::string_view::npos) break;
      pos = end + 1;
    }
    fields_ = names.size();
    roles_.assign(fields_, Role::unknown);
    auto assign = [&](Role role, const std::optional<std::string>& override_name, auto&& matches,
                      const char* what) -> int {
      int found = -1;
      for (std::size_t i = 0; i < names.size(); ++i) {
        const std::string l = lower(names[i]);
        const bool hit = override_name ? l == lower(*override_name) : matches(l);
        if (!hit || roles_[i] != Role::unknown) continue;
        if (found >= 0)
          fail(lineno, std::string("ambiguous ") + what + " columns '" + names[static_cast<std::size_t>(found)] +
                           "' and '" + names[i] + "': choose one in the config (csv." + what + "_column)");
        found = static_cast<int>(i);
      }
      if (found >= 0) roles_[static_cast<std::size_t>(found)] = role;
      return found;
    };
    const int t = assign(Role::time, opt_.time_column, [](const std::string& l) {
      return one_of(l, ColumnNames::time_s) || one_of(l, ColumnNames::time_ms);
    }, "time");
    const int r = assign(Role::rpm, opt_.rpm_column, [](const std::string& l) { return one_of(l, ColumnNames::rpm); }, "rpm");
    const int q = assign(Role::torque, opt_.torque_column,
                         [](const std::string& l) { return one_of(l, ColumnNames::torque); }, "torque");
    const int p = assign(Role::power, opt_.power_column,
                         [](const std::string& l) { return one_of(l, ColumnNames::power); }, "power");
    auto missing = [&](const char* what, const std::optional<std::string>& override_name, const char* accepted) {
      std::string reason = std::string("missing required ") + what + " column";
      reason += override_name ? " '" + *override_name + "' (set in config or flags)" : std::string(" (accepted: ") + accepted + ")";
      std::string seen;
      for (const auto& n : names) seen += (seen.empty() ? "" : ", ") + shown(n);
      fail(lineno, reason + "; header has " + seen + (delim_ == '\t' ? " split on tab" : std::string(" split on '") + delim_ + "'"));
    };
    if (t < 0) missing("time", opt_.time_column, "time_s, t_s, time, t_ms, time_ms");
    if (r < 0) missing("speed", opt_.rpm_column, "rpm, speed_rpm, speed");
    if (q < 0) missing("torque", opt_.torque_column, "torque_Nm, torque");
    if (p < 0 && opt_.power_column) missing("power", opt_.power_column, "");
    channel_of_col_.assign(fields_, -1);
    for (std::size_t k = 0; k < opt_.channel_columns.size(); ++k) {
      const std::string& want = opt_.channel_columns[k];
      int found = -1;
      for (std::size_t i = 0; i < names.size() && found < 0; ++i)
        if (names[i] == want) found = static_cast<int>(i);
      for (std::size_t i = 0; i < names.size() && found < 0; ++i)
        if (lower(names[i]) == lower(want)) found = static_cast<int>(i);
      if (found < 0) {
        std::string seen;
        for (const auto& n : names) seen += (seen.empty() ? "" : ", ") + shown(n);
        fail(lineno, "missing channel column '" + want + "' (asked for by csv.channels, --channel or a named register); header has " + seen);
      }
      const auto col = static_cast<std::size_t>(found);
      if (roles_[col] != Role::unknown)
        fail(lineno, "column '" + names[col] + "' is both a drive column and the channel '" + want + "'");
      roles_[col] = Role::channel;
      channel_of_col_[col] = static_cast<int>(k);
      const auto u = want.rfind('_');
      b_.channels.push_back({want, u == std::string::npos ? "" : want.substr(u + 1), {}});
      b_.channels.back().values.reserve(reserve_rows_);
    }
    b_.power_computed = p < 0;
    if (opt_.time_unit != TimeUnit::auto_detect) {
      time_scale_ = opt_.time_unit == TimeUnit::milliseconds ? 1e-3 : 1.0;
    } else {
      const std::string l = lower(names[static_cast<std::size_t>(t)]);
      time_scale_ = one_of(l, ColumnNames::time_ms) || (l.size() > 3 && l.ends_with("_ms")) ? 1e-3 : 1.0;
    }
    for (std::size_t i = 0; i < names.size(); ++i)
      if (roles_[i] == Role::unknown) unknown_.push_back(names[i].empty() ? "(unnamed column " + std::to_string(i + 1) + ")" : names[i]);
    col_name_ = names;
    have_header_ = true;
  }

  // The general path for a field the fast scan refused: from_chars, and a reason when it fails.
  double number(std::string_view field, std::size_t col, std::size_t lineno, std::size_t offset) const {
    check_text(field, lineno, offset);
    std::string_view f = trim(field);
    if (f.empty()) fail(lineno, "empty field in column '" + col_name_[col] + "'");
    if (f.front() == '+') f.remove_prefix(1);
    double v = 0;
    const auto [end, ec] = std::from_chars(f.data(), f.data() + f.size(), v);
    if (ec == std::errc::result_out_of_range) fail(lineno, "number out of range " + shown(field) + " in column '" + col_name_[col] + "'");
    if (ec != std::errc() || end != f.data() + f.size())
      fail(lineno, "not a number: " + shown(field) + " in column '" + col_name_[col] + "'");
    if (!std::isfinite(v)) fail(lineno, "not a finite number: " + shown(field) + " in column '" + col_name_[col] + "'");
    return v;
  }

  // Data rows: fields of the four columns go through the fast scan; the general
  // path (and the binary check of ignored columns) runs only where needed.
  void row(std::string_view text, std::size_t lineno) {
    double value[6] = {0, 0, 0, 0, 0, 0};  // indexed by Role (channel: the values go to b_.channels)
    const char* const begin = text.data();
    const char* const end = begin + text.size();
    const char* p = begin;
    std::size_t col = 0;
    for (;; ++col) {
      const Role role = col < fields_ ? roles_[col] : Role::unknown;
      const char* const start = p;
      double v = 0;
      if (role == Role::unknown || !scan_plain_decimal(p, end, delim_, v)) {
        p = start;
        while (p != end && *p != delim_) ++p;
        const std::string_view field(start, static_cast<std::size_t>(p - start));
        const auto offset = static_cast<std::size_t>(start - begin);
        if (role == Role::unknown) check_text(field, lineno, offset);
        else v = number(field, col, lineno, offset);
      }
      if (role == Role::channel) b_.channels[static_cast<std::size_t>(channel_of_col_[col])].values.push_back(v);
      value[static_cast<int>(role)] = v;
      if (p == end) break;
      ++p;
    }
    const double t = value[static_cast<int>(Role::time)] * time_scale_;
    const double rpm = value[static_cast<int>(Role::rpm)];
    const double torque = value[static_cast<int>(Role::torque)];
    double power = value[static_cast<int>(Role::power)];
    if (col + 1 != fields_)
      fail(lineno, "row has " + std::to_string(col + 1) + " fields, header has " + std::to_string(fields_));
    if (!b_.t_s.empty()) {
      const double prev = b_.t_s.back();
      if (t == prev) fail(lineno, "time " + fmt_g(t) + " s repeats the previous row's");
      if (t < prev) fail(lineno, "time goes backwards: " + fmt_g(t) + " s after " + fmt_g(prev) + " s");
    }
    if (rpm < 0) {
      if (negative_speed_rows_++ == 0) {
        first_negative_line_ = lineno;
        first_negative_rpm_ = rpm;
      }
    }
    if (b_.power_computed) power = torque * rpm * kRadPerSecPerRpm;
    b_.t_s.push_back(t);
    raw_t_.push_back(value[static_cast<int>(Role::time)]);
    b_.rpm.push_back(rpm);
    b_.torque_Nm.push_back(torque);
    b_.power_W.push_back(power);
    line_of_row_.push_back(static_cast<std::uint32_t>(lineno));
  }

  void find_gaps() {
    const auto& t = b_.t_s;
    double period = 0;
    if (opt_.nominal_period_s) {
      period = *opt_.nominal_period_s;
    } else if (t.size() >= 2) {
      // Steps in the file's own unit, scaled after: epoch milliseconds (~1.7e12, whole
      // numbers) step exactly, while their seconds (~1.7e9, a 2.4e-7 s ulp) would
      // quantise a 1 ms step to 4194 ulps, 72 ppm short.
      const auto& raw = raw_t_.size() == t.size() ? raw_t_ : t;
      const double scale = raw_t_.size() == t.size() ? time_scale_ : 1.0;
      std::vector<double> steps(t.size() - 1);
      for (std::size_t i = 1; i < t.size(); ++i) steps[i - 1] = raw[i] - raw[i - 1];
      auto mid = steps.begin() + static_cast<std::ptrdiff_t>(steps.size() / 2);
      std::nth_element(steps.begin(), mid, steps.end());
      period = decimal_step(*mid, raw) * scale;
    }
    raw_t_ = {};
    b_.sample_period_s = period;
    if (period <= 0) return;
    // Times read in the wrong unit: epoch milliseconds taken for seconds lie beyond any
    // date (1e11 s is the year 5138); a millisecond count read as seconds steps by ~1 s.
    const bool read_as_seconds = time_scale_ == 1.0;
    const bool ms_hint = read_as_seconds && opt_.time_unit != TimeUnit::seconds;
    if (read_as_seconds && std::fabs(t.front()) > 1e11)
      fail(line_of_row_[0], "time " + fmt_g(t.front()) + " s lies beyond any date (year 5000 and later)" +
                                (ms_hint ? ": epoch milliseconds? use --time-unit ms (csv.time_unit = \"ms\")" : ""));
    if (!opt_.nominal_period_s && period > opt_.max_period_s)
      fail(line_of_row_[1], "median time step " + fmt_g(period) + " s is longer than csv.max_period_s (" +
                                fmt_g(opt_.max_period_s) + " s)" +
                                (ms_hint ? ": if the time column holds milliseconds, use --time-unit ms "
                                           "(csv.time_unit = \"ms\"); a slower recording needs a larger csv.max_period_s"
                                         : ": a slower recording needs a larger csv.max_period_s"));
    b_.gaps = replay::find_gaps(t, period, opt_.gap_factor);
    for (Gap& g : b_.gaps) {
      const std::size_t row = g.line;
      g.line = line_of_row_[row];
      // Such a jump is a corrupt row or a wrong unit, not a gap.
      if (!((g.t_end_s - g.t_start_s) / period < kMaxGapPeriods))
        fail(g.line, "time jumps by " + fmt_g(g.t_end_s - g.t_start_s) + " s after t = " + fmt_g(g.t_start_s) +
                         " s: more than 1e15 sample periods (a corrupt time or the wrong time unit)");
    }
    if (!b_.gaps.empty())
      b_.notices.push_back(name_ + ": " + std::to_string(b_.gaps.size()) + " gap(s), " +
                           std::to_string(b_.missing_samples()) + " missing samples (first at line " +
                           std::to_string(b_.gaps.front().line) + ", after t = " + fmt_g(b_.gaps.front().t_start_s) +
                           " s); stored as gaps");
  }

  std::string name_;
  CsvOptions opt_;
  bool have_header_ = false;
  char delim_ = ',';
  std::size_t fields_ = 0;
  std::vector<Role> roles_;
  std::vector<int> channel_of_col_;  // per column: index into b_.channels, -1 for none
  std::size_t reserve_rows_ = 0;
  std::vector<std::string> col_name_;
  std::vector<double> raw_t_;  // the time column as written (before time_scale_), for the period
  std::vector<std::string> unknown_;
  double time_scale_ = 1.0;
  std::size_t blank_lines_ = 0;
  std::size_t negative_speed_rows_ = 0;
  std::size_t first_negative_line_ = 0;
  double first_negative_rpm_ = 0;
  std::vector<std::uint32_t> line_of_row_;
  Burst b_;
};

// Splits a stream of chunks into lines, never holding more than one line
// (capped at max_line_bytes) plus one chunk.
class LineSplitter {
 public:
  LineSplitter(Parser& parser, std::size_t max_line) : parser_(parser), max_line_(max_line) {}

  void feed(std::string_view chunk) {
    while (!chunk.empty()) {
      const auto nl = chunk.find('\n');
      const std::string_view piece = chunk.substr(0, nl);
      if (carry_.size() + piece.size() > max_line_)
        parser_.fail(lineno_ + 1, "line longer than " + std::to_string(max_line_) + " bytes (csv.max_line_bytes)");
      if (nl == std::string_view::npos) {
        carry_.append(piece);
        return;
      }
      ++lineno_;
      if (carry_.empty()) {
        parser_.line(piece, lineno_);
      } else {
        carry_.append(piece);
        parser_.line(carry_, lineno_);
        carry_.clear();
      }
      chunk.remove_prefix(nl + 1);
    }
  }

  // A last row without a final newline is still a row.
  std::size_t finish() {
    if (!carry_.empty()) {
      ++lineno_;
      parser_.line(carry_, lineno_);
      carry_.clear();
    }
    return lineno_;
  }

 private:
  Parser& parser_;
  std::size_t max_line_;
  std::string carry_;
  std::size_t lineno_ = 0;
};

void check_options(const std::string& name, const CsvOptions& o) {
  if (o.delimiter && *o.delimiter != ',' && *o.delimiter != ';' && *o.delimiter != '\t')
    throw CsvError(name, 0, "csv.delimiter must be ',', ';' or tab");
  if (o.nominal_period_s && !(*o.nominal_period_s > 0)) throw CsvError(name, 0, "csv.nominal_period_s must be > 0");
  if (!(o.gap_factor > 1)) throw CsvError(name, 0, "csv.gap_factor must be > 1");
  if (o.max_line_bytes < 16) throw CsvError(name, 0, "csv.max_line_bytes must be >= 16");
  for (std::size_t a = 0; a < o.channel_columns.size(); ++a) {
    if (o.channel_columns[a].empty()) throw CsvError(name, 0, "csv.channels: a channel name is empty");
    for (std::size_t b = 0; b < a; ++b)
      if (o.channel_columns[a] == o.channel_columns[b])
        throw CsvError(name, 0, "csv.channels: '" + o.channel_columns[a] + "' is given twice");
  }
}

}  // namespace

std::string sha256_hex(const void* data, std::size_t bytes) {
  Sha256 sha;
  sha.update(static_cast<const char*>(data), bytes);
  return sha.hex();
}

Burst parse_csv_burst(const std::string& name, const std::string& text, const CsvOptions& options) {
  check_options(name, options);
  Parser parser(name, options);
  parser.reserve(text.size() / 24);
  LineSplitter lines(parser, options.max_line_bytes);
  lines.feed(text);
  return parser.finish(lines.finish(), sha256_hex(text.data(), text.size()));
}

static Burst read_open_file(const std::string& path, int fd, const struct stat& st, const CsvOptions& options);

Burst read_csv_burst(const std::string& path, const CsvOptions& options) {
  check_options(path, options);
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw CsvError(path, 0, std::string("cannot open: ") + std::strerror(errno));
  struct FdCloser {
    int fd;
    ~FdCloser() { ::close(fd); }
  } closer{fd};
  struct stat st {};
  if (::fstat(fd, &st) == 0 && S_ISDIR(st.st_mode)) throw CsvError(path, 0, "is a directory, not a CSV file");
  if (S_ISCHR(st.st_mode) || S_ISBLK(st.st_mode) || S_ISSOCK(st.st_mode))
    throw CsvError(path, 0, "is a device or socket, not a CSV file");
  try {
    return read_open_file(path, fd, st, options);
  } catch (const std::bad_alloc&) {
    throw CsvError(path, 0, "too large to hold in memory");
  } catch (const std::length_error&) {
    throw CsvError(path, 0, "too large to hold in memory");
  }
}

static Burst read_open_file(const std::string& path, int fd, const struct stat& st, const CsvOptions& options) {

  Parser parser(path, options);
  // Rows are ~25-40 bytes; reserving from the size avoids regrowth on the hot path.
  if (st.st_size > 0) parser.reserve(static_cast<std::size_t>(st.st_size) / 24);
  LineSplitter lines(parser, options.max_line_bytes);
  Sha256 sha;
  std::vector<char> buf(1 << 20);
  for (;;) {
    const ssize_t n = ::read(fd, buf.data(), buf.size());
    if (n < 0) {
      if (errno == EINTR) continue;
      throw CsvError(path, 0, std::string("read error: ") + std::strerror(errno));
    }
    if (n == 0) break;
    sha.update(buf.data(), static_cast<std::size_t>(n));
    lines.feed(std::string_view(buf.data(), static_cast<std::size_t>(n)));
  }
  return parser.finish(lines.finish(), sha.hex());
}

}  // namespace milltwin::replay
