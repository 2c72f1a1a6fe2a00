// The run's files for people: CSV tables and hand-written SVG plots (polylines and bars
// with axes and labels; no plotting library).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "milltwin/twin/twin.hpp"

namespace milltwin::twin {

namespace {

struct Plot {
  std::string title, xlabel, ylabel;
  bool log_x = false;
  bool bars = false;               // histogram: xs are bin edges (n+1), ys the n heights
  std::vector<double> xs, ys;
};

std::string num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.4g", v);
  return b;
}

std::string esc(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '<') o += "&lt;";
    else if (c == '>') o += "&gt;";
    else if (c == '&') o += "&amp;";
    else o += c;
  }
  return o;
}

std::string svg(const Plot& p) {
  const double W = 640, H = 400, L = 88, R = 20, T = 40, B = 55;
  auto tx = [&](double x) { return p.log_x ? std::log10(std::max(x, 1e-300)) : x; };
  double x0 = 1e300, x1 = -1e300, y0 = 0, y1 = -1e300;
  for (double x : p.xs) {
    x0 = std::min(x0, tx(x));
    x1 = std::max(x1, tx(x));
  }
  for (double y : p.ys) {
    y0 = std::min(y0, y);
    y1 = std::max(y1, y);
  }
  if (!(x1 > x0)) x1 = x0 + 1;
  if (!(y1 > y0)) y1 = y0 + 1;
  y1 += 0.05 * (y1 - y0);
  auto X = [&](double x) { return L + (tx(x) - x0) / (x1 - x0) * (W - L - R); };
  auto Y = [&](double y) { return H - B - (y - y0) / (y1 - y0) * (H - T - B); };
  std::ostringstream o;
  o << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << W << "\" height=\"" << H << "\" font-family=\"sans-serif\" font-size=\"12\">\n";
  o << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  o << "<text x=\"" << W / 2 << "\" y=\"22\" text-anchor=\"middle\" font-size=\"15\">" << esc(p.title) << "</text>\n";
  // axes
  o << "<line x1=\"" << L << "\" y1=\"" << H - B << "\" x2=\"" << W - R << "\" y2=\"" << H - B << "\" stroke=\"black\"/>\n";
  o << "<line x1=\"" << L << "\" y1=\"" << T << "\" x2=\"" << L << "\" y2=\"" << H - B << "\" stroke=\"black\"/>\n";
  // ticks: 5 on each axis (log x: at the decades)
  if (p.log_x) {
    for (int d = static_cast<int>(std::ceil(x0)); d <= static_cast<int>(std::floor(x1)); ++d) {
      const double px = L + (d - x0) / (x1 - x0) * (W - L - R);
      o << "<line x1=\"" << px << "\" y1=\"" << H - B << "\" x2=\"" << px << "\" y2=\"" << H - B + 5 << "\" stroke=\"black\"/>";
      o << "<text x=\"" << px << "\" y=\"" << H - B + 18 << "\" text-anchor=\"middle\">1e" << d << "</text>\n";
    }
  } else {
    for (int k = 0; k <= 5; ++k) {
      const double v = x0 + (x1 - x0) * k / 5.0, px = L + (v - x0) / (x1 - x0) * (W - L - R);
      o << "<line x1=\"" << px << "\" y1=\"" << H - B << "\" x2=\"" << px << "\" y2=\"" << H - B + 5 << "\" stroke=\"black\"/>";
      o << "<text x=\"" << px << "\" y=\"" << H - B + 18 << "\" text-anchor=\"middle\">" << num(v) << "</text>\n";
    }
  }
  for (int k = 0; k <= 5; ++k) {
    const double v = y0 + (y1 - y0) * k / 5.0, py = Y(v);
    o << "<line x1=\"" << L - 5 << "\" y1=\"" << py << "\" x2=\"" << L << "\" y2=\"" << py << "\" stroke=\"black\"/>";
    o << "<text x=\"" << L - 8 << "\" y=\"" << py + 4 << "\" text-anchor=\"end\">" << num(v) << "</text>\n";
  }
  o << "<text x=\"" << (L + W - R) / 2 << "\" y=\"" << H - 12 << "\" text-anchor=\"middle\">" << esc(p.xlabel) << "</text>\n";
  o << "<text x=\"16\" y=\"" << (T + H - B) / 2 << "\" text-anchor=\"middle\" transform=\"rotate(-90 16 " << (T + H - B) / 2
    << ")\">" << esc(p.ylabel) << "</text>\n";
  if (p.bars) {
    for (std::size_t i = 0; i < p.ys.size() && i + 1 < p.xs.size(); ++i) {
      if (p.ys[i] == 0) continue;
      const double a = X(p.xs[i]), b = X(p.xs[i + 1]);
      o << "<rect x=\"" << a << "\" y=\"" << Y(p.ys[i]) << "\" width=\"" << std::max(0.5, b - a) << "\" height=\""
        << Y(y0) - Y(p.ys[i]) << "\" fill=\"steelblue\" stroke=\"white\" stroke-width=\"0.5\"/>\n";
    }
  } else {
    o << "<polyline fill=\"none\" stroke=\"steelblue\" stroke-width=\"1.2\" points=\"";
    for (std::size_t i = 0; i < p.xs.size() && i < p.ys.size(); ++i) o << X(p.xs[i]) << ',' << Y(p.ys[i]) << ' ';
    o << "\"/>\n";
  }
  o << "</svg>\n";
  return o.str();
}

Status write_text(const std::string& path, const std::string& text, std::vector<std::string>& files) {
  std::ofstream f(path, std::ios::trunc);
  f << text;
  if (!f) return dem::Error{path + ": cannot write"};
  files.push_back(path);
  return dem::Ok{};
}

// The mill's geometry with its settled balls, orthographic: side view (x right, z up) and
// top view (x right, y up), side by side at one scale. Primitives project simply: a
// capsule is its segment drawn with a round cap as wide as the capsule; a cylinder seen
// along its axis is a circle, otherwise a rectangle; a disk is a circle or a line.
std::string geometry_svg(const RunResult& r) {
  using dem::Vec3;
  struct View {
    int u, v, w;  // world axes shown right, up, and the one looked along
  };
  const View views[2] = {{0, 2, 1}, {0, 1, 2}};
  auto comp = [](const Vec3& p, int k) { return k == 0 ? p.x : k == 1 ? p.y : p.z; };
  // bounds over both views: balls and every primitive's reach
  double lo[3] = {1e300, 1e300, 1e300}, hi[3] = {-1e300, -1e300, -1e300};
  auto grow = [&](const Vec3& p, double rad) {
    for (int k = 0; k < 3; ++k) {
      lo[k] = std::min(lo[k], comp(p, k) - rad);
      hi[k] = std::max(hi[k], comp(p, k) + rad);
    }
  };
  for (const auto& b : r.settled_balls) grow(b.x, b.radius_m);
  for (const auto& body : r.bodies)
    for (const auto& q : body.primitives) {
      switch (q.kind) {
        case dem::PrimitiveKind::cylinder_inside:
          grow(q.point_m, q.radius_m);
          grow(q.point_m + q.direction * q.length_m, q.radius_m);
          break;
        default: break;  // the vial holds the rest; what sticks out of it (the shaft) is clipped
      }
    }
  const bool planetary = r.kind == "planetary";
  if (planetary) grow({0, 0, 0}, 0.01);  // show the sun wheel's axis
  const double panel = 360, margin = 30;
  double span = 0;
  for (int k = 0; k < 3; ++k) span = std::max(span, hi[k] - lo[k]);
  const double scale = (panel - 2 * margin) / std::max(span, 1e-9);
  std::ostringstream o;
  const double W = 2 * panel, H = panel + 40;
  o << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << W << "\" height=\"" << H
    << "\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  o << "<text x=\"" << W / 2 << "\" y=\"20\" text-anchor=\"middle\" font-size=\"15\">" << esc(r.config) << ": "
    << r.settled_balls.size() << " balls as settled (" << esc(r.kind) << ")</text>\n";
  for (int vi = 0; vi < 2; ++vi) {
    const View& v = views[vi];
    const double ox = vi * panel;
    auto X = [&](const Vec3& p) { return ox + margin + (comp(p, v.u) - lo[v.u]) * scale; };
    auto Y = [&](const Vec3& p) { return 40 + panel - margin - (comp(p, v.v) - lo[v.v]) * scale; };
    o << "<text x=\"" << ox + panel / 2 << "\" y=\"" << H - 8 << "\" text-anchor=\"middle\">"
      << (vi == 0 ? "side view (x right, z up)" : "top view (x right, y up)") << "; 10 mm bar below</text>\n";
    o << "<line x1=\"" << ox + margin << "\" y1=\"" << H - 24 << "\" x2=\"" << ox + margin + 0.01 * scale << "\" y2=\""
      << H - 24 << "\" stroke=\"black\" stroke-width=\"2\"/>\n";
    auto along_view = [&](const Vec3& d) { return std::abs(comp(d, v.w)) > 0.999 * dem::norm(d); };
    o << "<clipPath id=\"panel" << vi << "\"><rect x=\"" << ox << "\" y=\"30\" width=\"" << panel << "\" height=\""
      << panel << "\"/></clipPath>\n<g clip-path=\"url(#panel" << vi << ")\">\n";
    // the vial, the balls (far ones first), then the impeller over them
    auto draw_body = [&](const dem::BodySettings& body) {
      const std::string colour = body.name == "impeller" ? "#b04020" : "#404040";
      for (const auto& q : body.primitives) {
        switch (q.kind) {
          case dem::PrimitiveKind::cylinder_inside:
          case dem::PrimitiveKind::disk:
          case dem::PrimitiveKind::annulus: {
            const Vec3 a = q.point_m;
            const Vec3 b = q.kind == dem::PrimitiveKind::cylinder_inside ? q.point_m + q.direction * q.length_m : q.point_m;
            if (along_view(q.direction)) {
              o << "<circle cx=\"" << X(a) << "\" cy=\"" << Y(a) << "\" r=\"" << q.radius_m * scale
                << "\" fill=\"none\" stroke=\"" << colour << "\" stroke-width=\"2\"/>\n";
              break;
            }
            // the axis projects to a segment; the walls lie +-R across it
            double du = comp(q.direction, v.u), dv = comp(q.direction, v.v);
            const double n = std::hypot(du, dv);
            du /= n;
            dv /= n;
            const double pu = -dv * q.radius_m, pv = du * q.radius_m;
            auto P = [&](const Vec3& c, double su, double sv) {
              Vec3 p = c;
              (v.u == 0 ? p.x : v.u == 1 ? p.y : p.z) += su;
              (v.v == 0 ? p.x : v.v == 1 ? p.y : p.z) += sv;
              return std::to_string(X(p)) + "," + std::to_string(Y(p));
            };
            if (q.kind == dem::PrimitiveKind::cylinder_inside)
              o << "<polygon points=\"" << P(a, pu, pv) << ' ' << P(b, pu, pv) << ' ' << P(b, -pu, -pv) << ' '
                << P(a, -pu, -pv) << "\" fill=\"none\" stroke=\"" << colour << "\" stroke-width=\"2\"/>\n";
            else
              o << "<polyline points=\"" << P(a, pu, pv) << ' ' << P(a, -pu, -pv) << "\" stroke=\"" << colour
                << "\" stroke-width=\"3\"/>\n";
            break;
          }
          case dem::PrimitiveKind::capsule:
            o << "<line x1=\"" << X(q.point_m) << "\" y1=\"" << Y(q.point_m) << "\" x2=\"" << X(q.point_b_m) << "\" y2=\""
              << Y(q.point_b_m) << "\" stroke=\"" << colour << "\" stroke-opacity=\"0.6\" stroke-linecap=\"round\" stroke-width=\""
              << 2 * q.radius_m * scale << "\"/>\n";
            break;
          case dem::PrimitiveKind::sphere:
            o << "<circle cx=\"" << X(q.point_m) << "\" cy=\"" << Y(q.point_m) << "\" r=\"" << q.radius_m * scale
              << "\" fill=\"" << colour << "\"/>\n";
            break;
          case dem::PrimitiveKind::plane: break;  // the attritor's floor and lid: the cylinder's rectangle shows them
        }
      }
      // prescribed motion: the sun wheel's axis, the shaker clamp's path around the vial's centre
      if (body.motion == dem::BodyMotion::prescribed) {
        const dem::PrescribedMotion& m = body.prescribed;
        if (m.carrier_speed_rad_s != 0) {
          const Vec3 c = m.carrier_point_m;
          o << "<circle cx=\"" << X(c) << "\" cy=\"" << Y(c) << "\" r=\"4\" fill=\"black\"/>";
          o << "<text x=\"" << X(c) + 6 << "\" y=\"" << Y(c) - 6 << "\">sun wheel axis</text>\n";
        }
        if (!m.path_sin_m.empty() || !m.path_cos_m.empty()) {
          const dem::Primitive& wall = body.primitives.front();  // the vial's cylinder
          const Vec3 centre = wall.point_m + wall.direction * (0.5 * wall.length_m);
          o << "<polyline fill=\"none\" stroke=\"#2060c0\" stroke-dasharray=\"4 3\" points=\"";
          for (int k = 0; k <= 100; ++k) {
            const double ph = 2 * 3.14159265358979323846 * k / 100.0;
            Vec3 p = centre;
            for (std::size_t h = 0; h < m.path_cos_m.size(); ++h) p = p + m.path_cos_m[h] * (std::cos((h + 1) * ph) - 1);
            for (std::size_t h = 0; h < m.path_sin_m.size(); ++h) p = p + m.path_sin_m[h] * std::sin((h + 1) * ph);
            o << X(p) << ',' << Y(p) << ' ';
          }
          o << "\"/>\n<text x=\"" << ox + margin << "\" y=\"52\" fill=\"#2060c0\">dashed: the clamp's path of the vial's centre</text>\n";
        }
      }
    };
    for (const auto& body : r.bodies)
      if (body.name != "impeller") draw_body(body);
    std::vector<const BallState*> order;
    for (const auto& b : r.settled_balls) order.push_back(&b);
    std::sort(order.begin(), order.end(), [&](const BallState* a, const BallState* b) {
      return vi == 0 ? comp(a->x, v.w) > comp(b->x, v.w) : comp(a->x, v.w) < comp(b->x, v.w);
    });
    for (const BallState* b : order)
      o << "<circle cx=\"" << X(b->x) << "\" cy=\"" << Y(b->x) << "\" r=\"" << b->radius_m * scale
        << "\" fill=\"steelblue\" fill-opacity=\"0.85\" stroke=\"white\" stroke-width=\"0.6\"/>\n";
    for (const auto& body : r.bodies)
      if (body.name == "impeller") draw_body(body);
    o << "</g>\n";
  }
  o << "</svg>\n";
  return o.str();
}

}  // namespace

Result<std::vector<std::string>> write_outputs(const RunResult& r, const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return dem::Error{dir + ": " + ec.message()};
  std::vector<std::string> files;
  const int imp = r.driven_body;
  {
    std::ostringstream o;
    const std::string& b = r.driven_name;
    o << "t_end_s,dissipated_power_W," << b << ".drive_power_W," << b << ".rpm," << b << ".torque_Nm," << b << ".motor_power_W\n";
    for (const auto& s : r.series) {
      const auto i = static_cast<std::size_t>(imp);
      o << num(s.t_end_s) << ',' << s.dissipated_power_W << ',' << (i < s.drive_power_W.size() ? s.drive_power_W[i] : 0.0)
        << ',' << (i < s.speed_rad_s.size() ? s.speed_rad_s[i] * 60.0 / (2.0 * 3.14159265358979323846) : 0.0) << ','
        << (i < s.torque_Nm.size() ? s.torque_Nm[i] : 0.0) << ','
        << (i < s.motor_power_W.size() ? s.motor_power_W[i] : 0.0) << '\n';
    }
    if (auto st = write_text(dir + "/series.csv", o.str(), files); !st) return dem::Error{st.error()};
  }
  if (!r.bodies.empty())
    if (auto st = write_text(dir + "/geometry.svg", geometry_svg(r), files); !st) return dem::Error{st.error()};
  const Histograms& h = r.histograms;
  const auto cf = h.cumulative_fraction_by_force(), cd = h.cumulative_fraction_by_duration();
  {
    std::ostringstream o;
    o << "force_lo_N,force_hi_N,events,dissipated_J,cumulative_energy_fraction\n";
    for (std::size_t b = 0; b < h.force_counts.size(); ++b)
      o << h.force_edges_N[b] << ',' << h.force_edges_N[b + 1] << ',' << h.force_counts[b] << ',' << h.force_energy_J[b]
        << ',' << cf[b] << '\n';
    if (auto st = write_text(dir + "/events_by_force.csv", o.str(), files); !st) return dem::Error{st.error()};
  }
  {
    std::ostringstream o;
    o << "duration_lo_s,duration_hi_s,events,dissipated_J,cumulative_energy_fraction\n";
    for (std::size_t b = 0; b < h.duration_counts.size(); ++b)
      o << h.duration_edges_s[b] << ',' << h.duration_edges_s[b + 1] << ',' << h.duration_counts[b] << ','
        << h.duration_energy_J[b] << ',' << cd[b] << '\n';
    if (auto st = write_text(dir + "/events_by_duration.csv", o.str(), files); !st) return dem::Error{st.error()};
  }
  // Plots. Histograms and cumulative curves are trimmed to the bins that hold events.
  auto span = [](const std::vector<std::int64_t>& c) {
    std::size_t a = 0, b = c.size();
    while (a < b && c[a] == 0) ++a;
    while (b > a && c[b - 1] == 0) --b;
    return std::pair<std::size_t, std::size_t>{a, b};
  };
  {
    Plot p{r.config + ": dissipated power (1 ms)", "time since the drive started, s", "dissipated power, W", false, false, {}, {}};
    for (const auto& s : r.series) {
      p.xs.push_back(s.t_end_s);
      p.ys.push_back(s.dissipated_power_W);
    }
    if (auto st = write_text(dir + "/dissipated_power.svg", svg(p), files); !st) return dem::Error{st.error()};
  }
  auto hist = [&](const std::string& file, const std::string& title, const std::string& xl,
                  const std::vector<double>& edges, const std::vector<std::int64_t>& counts) -> Status {
    auto [a, b] = span(counts);
    Plot p{r.config + ": " + title, xl, "events", true, true, {}, {}};
    if (a == b) b = std::min(counts.size(), a + 1);
    for (std::size_t i = a; i <= b && i < edges.size(); ++i) p.xs.push_back(edges[i]);
    for (std::size_t i = a; i < b; ++i) p.ys.push_back(static_cast<double>(counts[i]));
    return write_text(dir + "/" + file, svg(p), files);
  };
  auto cumul = [&](const std::string& file, const std::string& title, const std::string& xl,
                   const std::vector<double>& edges, const std::vector<std::int64_t>& counts,
                   const std::vector<double>& frac) -> Status {
    auto [a, b] = span(counts);
    Plot p{r.config + ": " + title, xl, "fraction of dissipated energy", true, false, {}, {}};
    if (a < b) {
      p.xs.push_back(edges[a]);
      p.ys.push_back(a > 0 ? frac[a - 1] : 0.0);
    }
    for (std::size_t i = a; i < b; ++i) {
      p.xs.push_back(edges[i + 1]);
      p.ys.push_back(frac[i]);
    }
    return write_text(dir + "/" + file, svg(p), files);
  };
  for (Status st : {hist("events_by_force.svg", "events by average normal force", "average normal force, N",
                         h.force_edges_N, h.force_counts),
                    hist("events_by_duration.svg", "events by duration", "contact duration, s", h.duration_edges_s,
                         h.duration_counts),
                    cumul("cumulative_energy_by_force.svg", "cumulative dissipated energy vs force",
                          "average normal force, N", h.force_edges_N, h.force_counts, cf),
                    cumul("cumulative_energy_by_duration.svg", "cumulative dissipated energy vs duration",
                          "contact duration, s", h.duration_edges_s, h.duration_counts, cd)})
    if (!st) return dem::Error{st.error()};
  return files;
}

}  // namespace milltwin::twin
