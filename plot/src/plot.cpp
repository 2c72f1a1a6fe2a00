#include "milltwin/plot/plot.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <limits>
#include <sstream>
#include <unordered_set>

namespace milltwin::plot {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// Colour-blind-safe, distinct on white (Okabe–Ito, without yellow).
const char* const kPalette[] = {"#0072b2", "#d55e00", "#009e73", "#cc79a7", "#e69f00", "#56b4e9", "#000000"};

std::string esc(const std::string& s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '&': o += "&amp;"; break;
      case '"': o += "&quot;"; break;
      default: o += c;
    }
  }
  return o;
}

// Pixel coordinates: a tenth of a pixel is finer than any screen and keeps files small.
std::string px(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.1f", std::abs(v) < 0.05 ? 0.0 : v);
  return b;
}

std::string value_text(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.12g", v);
  return b;
}

std::string superscript(int n) {
  static const char* const digits[] = {"⁰", "¹", "²", "³", "⁴", "⁵", "⁶", "⁷", "⁸", "⁹"};
  std::string s = n < 0 ? "⁻" : "";
  const std::string d = std::to_string(n < 0 ? -n : n);
  for (char c : d) s += digits[c - '0'];
  return s;
}

// Text width estimate for layout (sans-serif at `size` px: digits and letters average
// just over half the size); only used to keep labels clear of each other.
double text_width(const std::string& s, double size) {
  std::size_t chars = 0;
  for (unsigned char c : s)
    if ((c & 0xC0) != 0x80) ++chars;  // count UTF-8 code points
  return 0.58 * size * static_cast<double>(chars);
}

// The font size (at most `size`) at which s fits in `room` pixels, not below 9.
double fitting(const std::string& s, double size, double room) {
  const double w = text_width(s, size);
  return w <= room ? size : std::max(9.0, size * room / w);
}

struct Range {
  double lo = 0, hi = 1;
  bool log = false;
  std::vector<double> ticks;
  std::vector<double> minor;  // log: 2..9 × 10^k gridlines
  double step = 1;            // linear: the tick step
  double t(double v) const { return log ? (v > 0 ? std::log10(v) : kNaN) : v; }
};

bool usable(double v, bool log) { return std::isfinite(v) && (!log || v > 0); }

Range resolve(const Axis& a, const std::vector<double>& values, bool pad = false) {
  Range r;
  bool all_positive = true;
  double mn = std::numeric_limits<double>::infinity(), mx = -mn, mn_pos = mn;
  for (double v : values) {
    if (!std::isfinite(v)) continue;
    if (v <= 0) all_positive = false;
    mn = std::min(mn, v);
    mx = std::max(mx, v);
    if (v > 0) mn_pos = std::min(mn_pos, v);
  }
  r.log = a.scale == Scale::log ||
          (a.scale == Scale::automatic && all_positive && std::isfinite(mn) && mn > 0 && mx / mn >= 1000);
  if (r.log) {
    double lo = a.min && *a.min > 0 ? *a.min : mn_pos, hi = a.max && *a.max > 0 ? *a.max : mx;
    if (!std::isfinite(lo) || !(lo > 0)) lo = 1;
    if (!std::isfinite(hi) || !(hi > lo)) hi = lo * 10;
    if (!a.min) lo = std::pow(10.0, std::floor(std::log10(lo) + 1e-9));
    if (!a.max) hi = std::pow(10.0, std::ceil(std::log10(hi) - 1e-9));
    if (!(hi > lo)) hi = lo * 10;
    r.lo = lo;
    r.hi = hi;
    r.ticks = log_ticks(lo, hi);
    const int d0 = static_cast<int>(std::floor(std::log10(lo))), d1 = static_cast<int>(std::ceil(std::log10(hi)));
    if (d1 - d0 <= 6)
      for (int d = d0; d <= d1; ++d)
        for (int m = 2; m <= 9; ++m) {
          const double v = m * std::pow(10.0, d);
          if (v > lo && v < hi) r.minor.push_back(v);
        }
    return r;
  }
  if (a.include_zero && std::isfinite(mn)) {
    mn = std::min(mn, 0.0);
    mx = std::max(mx, 0.0);
  }
  if (pad && std::isfinite(mn) && mx > mn) {  // dots stay clear of the frame
    const double d = 0.03 * (mx - mn);
    if (!(a.include_zero && mn == 0)) mn -= d;
    if (!(a.include_zero && mx == 0)) mx += d;
  }
  double lo = a.min.value_or(mn), hi = a.max.value_or(mx);
  if (!std::isfinite(lo) && !std::isfinite(hi)) lo = 0, hi = 1;
  if (!std::isfinite(lo)) lo = hi - 1;
  if (!std::isfinite(hi)) hi = lo + 1;
  if (!(hi > lo)) {  // one value: a range around it
    const double d = lo == 0 ? 1 : 0.1 * std::abs(lo);
    if (!a.min) lo -= d;
    if (!a.max || !(hi > lo)) hi = lo + 2 * d;
  }
  auto ticks = linear_ticks(lo, hi, 6);
  r.step = ticks.size() > 1 ? ticks[1] - ticks[0] : 1;
  if (!a.min) lo = ticks.front();
  if (!a.max) hi = ticks.back();
  r.lo = lo;
  r.hi = hi;
  for (double v : ticks)
    if (v >= lo - 1e-9 * r.step && v <= hi + 1e-9 * r.step) r.ticks.push_back(v);
  return r;
}

struct Frame {
  double left, right, top, bottom;
  Range x, y;
  double X(double v) const {
    const double tv = x.t(v), t0 = x.t(x.lo), t1 = x.t(x.hi);
    return left + (tv - t0) / (t1 - t0) * (right - left);
  }
  double Y(double v) const {
    const double tv = y.t(v), t0 = y.t(y.lo), t1 = y.t(y.hi);
    return bottom - (tv - t0) / (t1 - t0) * (bottom - top);
  }
};

std::vector<std::string> tick_labels(const Range& r) {
  std::vector<std::string> out;
  // a log axis reaching very small or large values writes every tick as a power of ten,
  // not "0.001" beside "10⁻⁴"
  bool powers = false;
  for (double v : r.ticks) powers = powers || (r.log && (v < 1e-3 || v >= 1e5));
  for (double v : r.ticks) {
    if (!powers) {
      out.push_back(tick_label(v, r.log ? v : r.step));
      continue;
    }
    const int k = static_cast<int>(std::floor(std::log10(v) + 1e-9));
    const long m = std::lround(v / std::pow(10.0, k));
    out.push_back((m == 1 ? "" : std::to_string(m) + "×") + "10" + superscript(k));
  }
  return out;
}

struct LegendEntry {
  std::string label, colour;
  Style style;
  bool dashed, span;
};

// A polyline through pixel points, thinned when there are many more points than pixel
// columns: per column the first, lowest, highest and last points (in their order), which
// draws the same picture as every point would.
void polylines(std::ostringstream& o, const std::vector<std::pair<double, double>>& pts, const std::string& attrs,
               double width_px) {
  std::vector<std::vector<std::pair<double, double>>> runs(1);
  for (const auto& p : pts) {
    if (!std::isfinite(p.first) || !std::isfinite(p.second)) {
      if (!runs.back().empty()) runs.emplace_back();
      continue;
    }
    runs.back().push_back(p);
  }
  for (auto& run : runs) {
    if (run.empty()) continue;
    std::vector<std::pair<double, double>> keep;
    if (run.size() > 4 * static_cast<std::size_t>(width_px)) {
      std::size_t i = 0;
      while (i < run.size()) {
        const long col = std::lround(std::floor(run[i].first));
        std::size_t j = i, lo = i, hi = i;
        while (j < run.size() && std::lround(std::floor(run[j].first)) == col) {
          if (run[j].second < run[lo].second) lo = j;
          if (run[j].second > run[hi].second) hi = j;
          ++j;
        }
        std::vector<std::size_t> idx{i, lo, hi, j - 1};
        std::sort(idx.begin(), idx.end());
        idx.erase(std::unique(idx.begin(), idx.end()), idx.end());
        for (std::size_t k : idx) keep.push_back(run[k]);
        i = j;
      }
    } else {
      keep = run;
    }
    o << "<polyline fill=\"none\" " << attrs << " points=\"";
    for (const auto& p : keep) o << px(p.first) << ',' << px(p.second) << ' ';
    o << "\"/>\n";
  }
}

void draw_panel(std::ostringstream& o, const Panel& p, const Frame& f, double y0, double width, int index,
                const std::vector<std::string>& colours) {
  const double cx = (f.left + f.right) / 2;
  if (!p.title.empty())
    o << "<text x=\"" << px(cx) << "\" y=\"" << px(y0 + 18) << "\" text-anchor=\"middle\" font-size=\""
      << px(fitting(p.title, 14, (f.right - f.left) / 1.12)) << "\" "
      << "font-weight=\"bold\">" << esc(p.title) << "</text>\n";
  // grid: minor, then major
  o << "<g stroke=\"#e8e8e8\" stroke-width=\"0.8\">\n";
  for (double v : f.x.minor)
    o << "<line x1=\"" << px(f.X(v)) << "\" y1=\"" << px(f.top) << "\" x2=\"" << px(f.X(v)) << "\" y2=\"" << px(f.bottom)
      << "\"/>";
  for (double v : f.y.minor)
    o << "<line x1=\"" << px(f.left) << "\" y1=\"" << px(f.Y(v)) << "\" x2=\"" << px(f.right) << "\" y2=\"" << px(f.Y(v))
      << "\"/>";
  o << "</g>\n<g stroke=\"#c8c8c8\" stroke-width=\"1\">\n";
  for (double v : f.x.ticks)
    o << "<line x1=\"" << px(f.X(v)) << "\" y1=\"" << px(f.top) << "\" x2=\"" << px(f.X(v)) << "\" y2=\"" << px(f.bottom)
      << "\"/>";
  for (double v : f.y.ticks)
    o << "<line x1=\"" << px(f.left) << "\" y1=\"" << px(f.Y(v)) << "\" x2=\"" << px(f.right) << "\" y2=\"" << px(f.Y(v))
      << "\"/>";
  o << "</g>\n";
  // data, clipped to the plot area
  o << "<clipPath id=\"plot" << index << "\"><rect x=\"" << px(f.left) << "\" y=\"" << px(f.top) << "\" width=\""
    << px(f.right - f.left) << "\" height=\"" << px(f.bottom - f.top) << "\"/></clipPath>\n<g clip-path=\"url(#plot"
    << index << ")\">\n";
  for (const Span& s : p.spans) {
    const double a = f.X(s.x0), b = f.X(s.x1);
    if (!std::isfinite(a) || !std::isfinite(b)) continue;
    o << "<rect class=\"span\" x=\"" << px(std::min(a, b)) << "\" y=\"" << px(f.top) << "\" width=\""
      << px(std::max(1.5, std::abs(b - a))) << "\" height=\"" << px(f.bottom - f.top) << "\" fill=\"" << esc(s.colour)
      << "\" fill-opacity=\"0.18\"/>\n";
  }
  const double ybase = f.y.log ? f.y.lo : std::clamp(0.0, f.y.lo, f.y.hi);
  auto order = [](Style s) { return s == Style::band ? 0 : s == Style::bars ? 1 : s == Style::line ? 2 : 3; };
  for (int pass = 0; pass < 4; ++pass)
    for (std::size_t si = 0; si < p.series.size(); ++si) {
      const Series& s = p.series[si];
      if (order(s.style) != pass) continue;
      const std::string& c = colours[si];
      const std::string dash = s.dashed ? " stroke-dasharray=\"6 4\"" : "";
      switch (s.style) {
        case Style::band: {
          std::vector<std::pair<double, double>> up, down;
          auto flush = [&] {
            if (up.size() >= 2) {
              o << "<polygon class=\"band\" fill=\"" << c << "\" fill-opacity=\"" << 0.2 * s.opacity
                << "\" stroke=\"none\" points=\"";
              for (const auto& q : up) o << px(q.first) << ',' << px(q.second) << ' ';
              for (auto it = down.rbegin(); it != down.rend(); ++it) o << px(it->first) << ',' << px(it->second) << ' ';
              o << "\"/>\n";
            }
            up.clear();
            down.clear();
          };
          for (std::size_t i = 0; i < s.x.size() && i < s.y.size() && i < s.y_high.size(); ++i) {
            const double X = f.X(s.x[i]), lo = f.Y(s.y[i]), hi = f.Y(s.y_high[i]);
            if (!std::isfinite(X) || !std::isfinite(lo) || !std::isfinite(hi)) {
              flush();
              continue;
            }
            up.push_back({X, hi});
            down.push_back({X, lo});
          }
          flush();
          break;
        }
        case Style::bars:
          for (std::size_t i = 0; i < s.y.size() && i + 1 < s.x.size(); ++i) {
            if (!usable(s.y[i], f.y.log) || s.y[i] == 0) continue;
            const double a = f.X(s.x[i]), b = f.X(s.x[i + 1]), top = f.Y(s.y[i]), base = f.Y(ybase);
            if (!std::isfinite(a) || !std::isfinite(b) || !std::isfinite(top)) continue;
            o << "<rect class=\"bar\" x=\"" << px(std::min(a, b)) << "\" y=\"" << px(std::min(top, base)) << "\" width=\""
              << px(std::max(0.8, std::abs(b - a))) << "\" height=\"" << px(std::abs(base - top)) << "\" fill=\"" << c
              << "\" fill-opacity=\"" << 0.85 * s.opacity << "\" stroke=\"white\" stroke-width=\"0.6\"/>\n";
          }
          break;
        case Style::line: {
          std::vector<std::pair<double, double>> pts;
          for (std::size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) pts.push_back({f.X(s.x[i]), f.Y(s.y[i])});
          std::ostringstream attrs;
          attrs << "stroke=\"" << c << "\" stroke-width=\"" << s.width << "\" stroke-opacity=\"" << s.opacity
                << "\" stroke-linejoin=\"round\"" << dash;
          polylines(o, pts, attrs.str(), f.right - f.left);
          break;
        }
        case Style::points: {
          // one dot per occupied pixel: many thousand samples draw as what they cover
          std::unordered_set<std::int64_t> seen;
          o << "<g fill=\"" << c << "\" fill-opacity=\"" << s.opacity << "\">";
          for (std::size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
            const double X = f.X(s.x[i]), Y = f.Y(s.y[i]);
            if (!std::isfinite(X) || !std::isfinite(Y)) continue;
            const std::int64_t key = (std::llround(X) << 24) ^ std::llround(Y);
            if (!seen.insert(key).second) continue;
            o << "<circle cx=\"" << px(X) << "\" cy=\"" << px(Y) << "\" r=\"" << s.width << "\"/>";
          }
          o << "</g>\n";
          break;
        }
      }
    }
  for (const Marker& m : p.markers) {
    if (m.vertical) {
      const double X = f.X(m.at);
      if (!std::isfinite(X) || X < f.left - 0.5 || X > f.right + 0.5) continue;
      o << "<line class=\"marker\" x1=\"" << px(X) << "\" y1=\"" << px(f.top) << "\" x2=\"" << px(X) << "\" y2=\""
        << px(f.bottom) << "\" stroke=\"" << esc(m.colour) << "\" stroke-width=\"1.5\" stroke-dasharray=\"5 3\"/>\n";
    } else {
      const double Y = f.Y(m.at);
      if (!std::isfinite(Y) || Y < f.top - 0.5 || Y > f.bottom + 0.5) continue;
      o << "<line class=\"marker\" x1=\"" << px(f.left) << "\" y1=\"" << px(Y) << "\" x2=\"" << px(f.right) << "\" y2=\""
        << px(Y) << "\" stroke=\"" << esc(m.colour) << "\" stroke-width=\"1.5\" stroke-dasharray=\"5 3\"/>\n";
    }
  }
  o << "</g>\n";
  // marker labels (outside the clip: they may reach past the frame)
  int stacked = 0;  // vertical markers' labels one below the other: close lines stay readable
  for (const Marker& m : p.markers) {
    if (m.label.empty()) continue;
    const double w = text_width(m.label, 11) + 6;
    if (m.vertical) {
      const double dy = 17.0 * stacked++;
      const double X = f.X(m.at);
      if (!std::isfinite(X) || X < f.left - 0.5 || X > f.right + 0.5) continue;
      const bool right_side = X + 4 + w <= f.right;  // the label beside the line, inside the frame
      const double tx = right_side ? X + 4 : X - 4 - w;
      o << "<rect x=\"" << px(tx) << "\" y=\"" << px(f.top + 3 + dy) << "\" width=\"" << px(w) << "\" height=\"15\" "
        << "fill=\"white\" fill-opacity=\"0.85\"/><text x=\"" << px(tx + 3) << "\" y=\"" << px(f.top + 14 + dy)
        << "\" font-size=\"11\" fill=\"" << esc(m.colour) << "\">" << esc(m.label) << "</text>\n";
    } else {
      const double Y = f.Y(m.at);
      if (!std::isfinite(Y) || Y < f.top - 0.5 || Y > f.bottom + 0.5) continue;
      const double ty = Y - 18 >= f.top ? Y - 17 : Y + 2;
      o << "<rect x=\"" << px(f.right - w - 4) << "\" y=\"" << px(ty) << "\" width=\"" << px(w) << "\" height=\"15\" "
        << "fill=\"white\" fill-opacity=\"0.85\"/><text x=\"" << px(f.right - w - 1) << "\" y=\"" << px(ty + 11)
        << "\" font-size=\"11\" fill=\"" << esc(m.colour) << "\">" << esc(m.label) << "</text>\n";
    }
  }
  // frame, ticks and their labels (each tick carries its exact value for readers)
  o << "<rect x=\"" << px(f.left) << "\" y=\"" << px(f.top) << "\" width=\"" << px(f.right - f.left) << "\" height=\""
    << px(f.bottom - f.top) << "\" fill=\"none\" stroke=\"#333\" stroke-width=\"1\"/>\n";
  const auto xl = tick_labels(f.x), yl = tick_labels(f.y);
  o << "<g font-size=\"12\" fill=\"#222\">\n";
  for (std::size_t i = 0; i < f.x.ticks.size(); ++i) {
    const double X = f.X(f.x.ticks[i]);
    o << "<line x1=\"" << px(X) << "\" y1=\"" << px(f.bottom) << "\" x2=\"" << px(X) << "\" y2=\"" << px(f.bottom + 5)
      << "\" stroke=\"#333\"/><text class=\"tick x\" data-value=\"" << value_text(f.x.ticks[i]) << "\" x=\"" << px(X)
      << "\" y=\"" << px(f.bottom + 19) << "\" text-anchor=\"middle\">" << esc(xl[i]) << "</text>\n";
  }
  for (std::size_t i = 0; i < f.y.ticks.size(); ++i) {
    const double Y = f.Y(f.y.ticks[i]);
    o << "<line x1=\"" << px(f.left - 5) << "\" y1=\"" << px(Y) << "\" x2=\"" << px(f.left) << "\" y2=\"" << px(Y)
      << "\" stroke=\"#333\"/><text class=\"tick y\" data-value=\"" << value_text(f.y.ticks[i]) << "\" x=\""
      << px(f.left - 8) << "\" y=\"" << px(Y + 4) << "\" text-anchor=\"end\">" << esc(yl[i]) << "</text>\n";
  }
  o << "</g>\n";
  o << "<text class=\"axis-label x\" x=\"" << px(cx) << "\" y=\"" << px(f.bottom + 38)
    << "\" text-anchor=\"middle\" font-size=\"" << px(fitting(p.x.label, 13, f.right - f.left)) << "\">"
    << esc(p.x.label) << "</text>\n";
  const double ly = (f.top + f.bottom) / 2;
  o << "<text class=\"axis-label y\" x=\"16\" y=\"" << px(ly) << "\" text-anchor=\"middle\" font-size=\""
    << px(fitting(p.y.label, 13, f.bottom - f.top + 30)) << "\" "
    << "transform=\"rotate(-90 16 " << px(ly) << ")\">" << esc(p.y.label) << "</text>\n";
  // notes, in the lines just above the frame (never over the data or a marker's label)
  for (std::size_t i = 0; i < p.notes.size(); ++i) {
    const double ty = f.top - 15 * static_cast<double>(p.notes.size() - i) + 7;
    o << "<text class=\"note\" x=\"" << px(f.left + 2) << "\" y=\"" << px(ty) << "\" font-size=\""
      << px(fitting(p.notes[i], 11.5, f.right - f.left)) << "\" fill=\"#333\">" << esc(p.notes[i]) << "</text>\n";
  }
  (void)width;
}

// The legend's entries of a panel, in series order, spans once per label.
std::vector<LegendEntry> legend_of(const Panel& p, const std::vector<std::string>& colours) {
  std::vector<LegendEntry> out;
  for (std::size_t i = 0; i < p.series.size(); ++i)
    if (!p.series[i].label.empty())
      out.push_back({p.series[i].label, colours[i], p.series[i].style, p.series[i].dashed, false});
  for (const Span& s : p.spans) {
    if (s.label.empty()) continue;
    bool dup = false;
    for (const auto& e : out) dup = dup || (e.span && e.label == s.label);
    if (!dup) out.push_back({s.label, s.colour, Style::bars, false, true});
  }
  return out;
}

// Lays the legend out in rows between `left` and `right`; returns the rows' y offsets
// (relative to the first row) and x of each entry.
struct LegendLayout {
  std::vector<std::pair<double, int>> pos;  // x, row
  int rows = 0;
};
LegendLayout layout_legend(const std::vector<LegendEntry>& entries, double left, double right) {
  LegendLayout l;
  double x = left;
  int row = 0;
  for (const auto& e : entries) {
    const double w = 26 + text_width(e.label, 12) + 16;
    if (x + w > right && x > left) {
      ++row;
      x = left;
    }
    l.pos.push_back({x, row});
    x += w;
  }
  l.rows = entries.empty() ? 0 : row + 1;
  return l;
}

void draw_legend(std::ostringstream& o, const std::vector<LegendEntry>& entries, const LegendLayout& l, double y0) {
  o << "<g class=\"legend\" font-size=\"12\" fill=\"#222\">\n";
  for (std::size_t i = 0; i < entries.size(); ++i) {
    const auto& e = entries[i];
    const double x = l.pos[i].first, y = y0 + 16 * l.pos[i].second;
    if (e.span || e.style == Style::bars || e.style == Style::band)
      o << "<rect x=\"" << px(x) << "\" y=\"" << px(y - 9) << "\" width=\"20\" height=\"10\" fill=\"" << esc(e.colour)
        << "\" fill-opacity=\"" << (e.span ? 0.25 : e.style == Style::band ? 0.3 : 0.85) << "\"/>";
    else if (e.style == Style::points)
      o << "<circle cx=\"" << px(x + 10) << "\" cy=\"" << px(y - 4) << "\" r=\"3\" fill=\"" << esc(e.colour) << "\"/>";
    else
      o << "<line x1=\"" << px(x) << "\" y1=\"" << px(y - 4) << "\" x2=\"" << px(x + 20) << "\" y2=\"" << px(y - 4)
        << "\" stroke=\"" << esc(e.colour) << "\" stroke-width=\"2.5\"" << (e.dashed ? " stroke-dasharray=\"6 4\"" : "")
        << "/>";
    o << "<text x=\"" << px(x + 26) << "\" y=\"" << px(y) << "\">" << esc(e.label) << "</text>\n";
  }
  o << "</g>\n";
}

}  // namespace

std::vector<double> linear_ticks(double lo, double hi, int target) {
  if (!std::isfinite(lo) || !std::isfinite(hi)) return {};
  if (hi < lo) std::swap(lo, hi);
  if (hi == lo) return {lo};
  target = std::max(target, 2);
  const double raw = (hi - lo) / (target - 1);
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  const double r = raw / mag;
  // the nearest of 1, 2, 5, 10 (geometric midpoints), so the axis ends close to the data
  const double m = r < 1.42 ? 1 : r < 3.17 ? 2 : r < 7.08 ? 5 : 10;
  const double step = m * mag;
  // ticks as integer multiples of the step: no accumulated rounding
  const double first = std::floor(lo / step + 1e-9), last = std::ceil(hi / step - 1e-9);
  std::vector<double> out;
  for (double k = first; k <= last; k += 1) {
    double v = k * step;
    if (std::abs(v) < 1e-9 * step) v = 0;
    out.push_back(v);
  }
  return out;
}

std::vector<double> log_ticks(double lo, double hi) {
  if (!(lo > 0) || !(hi > lo) || !std::isfinite(hi)) return {};
  const int d0 = static_cast<int>(std::floor(std::log10(lo) + 1e-9));
  const int d1 = static_cast<int>(std::ceil(std::log10(hi) - 1e-9));
  const int decades = d1 - d0;
  std::vector<double> out;
  const double tol = 1e-9;
  for (int d = d0; d <= d1; ++d) {
    const double dec = std::pow(10.0, d);
    if (decades > 10 && (d - d0) % 2 != 0) continue;
    for (double m : decades < 3 ? std::vector<double>{1, 2, 5} : std::vector<double>{1}) {
      const double v = m * dec;
      if (v >= lo * (1 - tol) && v <= hi * (1 + tol)) out.push_back(v);
    }
  }
  return out;
}

std::string tick_label(double v, double step) {
  if (v == 0) return "0";
  const double a = std::abs(v);
  step = std::abs(step);
  if (!(step > 0)) step = a;
  char b[48];
  if (a >= 1e-3 && a < 1e5) {
    const int dec = std::max(0, static_cast<int>(std::ceil(-std::log10(step) - 1e-9)));
    std::snprintf(b, sizeof b, "%.*f", dec, v);
    return b;
  }
  const int k = static_cast<int>(std::floor(std::log10(a) + 1e-9));
  const double scale = std::pow(10.0, k), m = v / scale;
  const int dec = std::clamp(static_cast<int>(std::ceil(-std::log10(step / scale) - 1e-9)), 0, 4);
  std::snprintf(b, sizeof b, "%.*f", dec, m);
  const std::string ms = b;
  if (ms == "1") return "10" + superscript(k);
  if (ms == "-1") return "-10" + superscript(k);
  return ms + "×10" + superscript(k);
}

std::string to_svg(const Figure& fig) {
  const double W = fig.width_px, PH = fig.panel_height_px;
  const double title_h = fig.title.empty() ? 8 : 34;
  // Resolve every panel's axes first: the left margin fits the widest y tick label of
  // all panels, so stacked panels share their x positions.
  struct Resolved {
    Range x, y;
    std::vector<std::string> colours;
    std::vector<LegendEntry> legend;
  };
  std::vector<Resolved> res;
  double ylabel_w = 0;
  for (const Panel& p : fig.panels) {
    Resolved r;
    std::vector<double> xs, ys;
    const bool xlog = p.x.scale == Scale::log;
    for (const Series& s : p.series) {
      for (double v : s.x) xs.push_back(v);
      for (double v : s.y) ys.push_back(v);
      for (double v : s.y_high) ys.push_back(v);
      if (s.style == Style::bars && p.y.scale != Scale::log) ys.push_back(0);
    }
    for (const Span& s : p.spans) xs.insert(xs.end(), {s.x0, s.x1});
    for (const Marker& m : p.markers) (m.vertical ? xs : ys).push_back(m.at);
    if (xlog) std::erase_if(xs, [](double v) { return !(v > 0); });
    if (p.y.scale == Scale::log) std::erase_if(ys, [](double v) { return !(v > 0); });
    bool dots = false;
    for (const Series& s : p.series) dots = dots || s.style == Style::points;
    r.x = resolve(p.x, xs, dots);
    r.y = resolve(p.y, ys, dots);
    for (const auto& l : tick_labels(r.y)) ylabel_w = std::max(ylabel_w, text_width(l, 12));
    std::size_t next = 0;
    for (const Series& s : p.series)
      r.colours.push_back(s.colour.empty() ? kPalette[next++ % (sizeof kPalette / sizeof *kPalette)] : s.colour);
    r.legend = legend_of(p, r.colours);
    res.push_back(std::move(r));
  }
  const double left = 34 + ylabel_w + 12, right = W - 22;
  std::ostringstream o;
  std::ostringstream body;
  double y0 = title_h;
  for (std::size_t i = 0; i < fig.panels.size(); ++i) {
    const Panel& p = fig.panels[i];
    const double head = p.title.empty() ? 8 : 28;
    const LegendLayout ll = layout_legend(res[i].legend, left, right);
    const double notes = static_cast<double>(p.notes.size());
    Frame f{left, right, y0 + head + 16.0 * ll.rows + (ll.rows ? 6 : 0) + 15 * notes + (notes > 0 ? 4 : 0), y0 + PH - 48,
            res[i].x, res[i].y};
    if (f.bottom - f.top < 80) f.bottom = f.top + 80;
    draw_panel(body, p, f, y0, W, static_cast<int>(i), res[i].colours);
    if (ll.rows) draw_legend(body, res[i].legend, ll, y0 + head + 10);
    y0 = f.bottom + 48;
  }
  const double H = y0 + 4;
  o << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << px(W)
    << "\" height=\"" << px(H) << "\" viewBox=\"0 0 " << px(W) << ' ' << px(H)
    << "\" font-family=\"DejaVu Sans, Verdana, sans-serif\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  if (!fig.title.empty())
    o << "<text x=\"" << px(W / 2) << "\" y=\"23\" text-anchor=\"middle\" font-size=\""
      << px(fitting(fig.title, 16, (W - 24) / 1.12)) << "\" font-weight=\"bold\">"
      << esc(fig.title) << "</text>\n";
  o << body.str() << "</svg>\n";
  return o.str();
}

std::string write_svg(const Figure& figure, const std::string& path) {
  std::ofstream f(path, std::ios::trunc | std::ios::binary);
  f << to_svg(figure);
  f.close();
  if (!f) return path + ": cannot write";
  return "";
}

}  // namespace milltwin::plot
