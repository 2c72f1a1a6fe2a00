// The run's files for people: CSV tables, the plots (milltwin::plot) and the picture of
// the mill's geometry.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "milltwin/plot/plot.hpp"
#include "milltwin/twin/twin.hpp"

namespace milltwin::twin {

namespace {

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
  for (const auto& b : r.settled_balls) grow(b.x_m, b.radius_m);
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
  const bool planetary = r.kind == MillKind::planetary;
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
    << r.settled_balls.size() << " balls as settled (" << esc(std::string(mill_kind_name(r.kind))) << ")</text>\n";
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
          case dem::PrimitiveKind::frustum: break;  // no mill has one (the hopper draws its own)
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
      return vi == 0 ? comp(a->x_m, v.w) > comp(b->x_m, v.w) : comp(a->x_m, v.w) < comp(b->x_m, v.w);
    });
    for (const BallState* b : order)
      o << "<circle cx=\"" << X(b->x_m) << "\" cy=\"" << Y(b->x_m) << "\" r=\"" << b->radius_m * scale
        << "\" fill=\"steelblue\" fill-opacity=\"0.85\" stroke=\"white\" stroke-width=\"0.6\"/>\n";
    for (const auto& body : r.bodies)
      if (body.name == "impeller") draw_body(body);
    o << "</g>\n";
  }
  o << "</svg>\n";
  return o.str();
}

// The bins that hold events, [a, b).
std::pair<std::size_t, std::size_t> occupied(const std::vector<std::int64_t>& c) {
  std::size_t a = 0, b = c.size();
  while (a < b && c[a] == 0) ++a;
  while (b > a && c[b - 1] == 0) --b;
  if (a == b) b = std::min(c.size(), a + 1);
  return {a, b};
}

std::string percent(double fraction) {
  char b[32];
  std::snprintf(b, sizeof b, "%.3g %%", 100 * fraction);
  return b;
}

// The 1 ms dissipated power with the window means (and their screened part) over it.
plot::Figure power_figure(const RunResult& r) {
  plot::Panel p;
  p.x.label = "time since the drive started, s";
  p.y.label = "dissipated power, W";
  p.y.include_zero = true;
  plot::Series ms{"1 ms samples", plot::Style::line, {}, {}, {}, "#56b4e9", 1.0, false, 0.9};
  for (const auto& s : r.series) {
    ms.x.push_back(s.t_end_s);
    ms.y.push_back(s.dissipated_power_W);
  }
  plot::Series wm{"window means", plot::Style::line, {}, {}, {}, "#d55e00", 3.0, false, 1.0};
  plot::Series sm{"screened", plot::Style::line, {}, {}, {},
                  "#000000", 1.8, true, 1.0};
  for (const Window& w : r.windows) {
    // one segment per window, broken between windows (NaN)
    wm.x.insert(wm.x.end(), {w.t0_s, w.t1_s, w.t1_s});
    wm.y.insert(wm.y.end(), {w.dissipated_W, w.dissipated_W, std::nan("")});
    sm.x.insert(sm.x.end(), {w.t0_s, w.t1_s, w.t1_s});
    sm.y.insert(sm.y.end(), {w.screened_W, w.screened_W, std::nan("")});
  }
  p.title = "1 ms samples and the window means";
  p.series = {ms, wm};
  // the means alone, on their own scale: the 1 ms peaks would flatten them
  plot::Panel q;
  q.title = "window means";
  q.x = p.x;
  q.y = p.y;
  wm.label = "dissipated";
  sm.label = "screened (events up to the threshold)";
  q.series = {wm, sm};
  // with lateral play the motor's T w and the lateral damper's share show beside E_d
  // (motor = balls + damper + the impeller's own energy changes)
  if (r.damper_dissipated_J > 0) {
    plot::Series mm{"motor T·ω", plot::Style::line, {}, {}, {}, "#009e73", 1.8, false, 1.0};
    plot::Series dm{"lateral damper and stop", plot::Style::line, {}, {}, {}, "#cc79a7", 1.8, true, 1.0};
    for (const Window& w : r.windows) {
      mm.x.insert(mm.x.end(), {w.t0_s, w.t1_s, w.t1_s});
      mm.y.insert(mm.y.end(), {w.motor_power_W, w.motor_power_W, std::nan("")});
      dm.x.insert(dm.x.end(), {w.t0_s, w.t1_s, w.t1_s});
      dm.y.insert(dm.y.end(), {w.damper_W, w.damper_W, std::nan("")});
    }
    q.series.push_back(mm);
    q.series.push_back(dm);
    q.y.label = "power, W";
    char dn[160];
    std::snprintf(dn, sizeof dn, "motor %.4g W = balls %.4g W + lateral damper %.4g W + the impeller's own changes",
                  r.motor_power_W.mean, r.drive_power_W.mean, r.damper_W.mean);
    q.notes.push_back(dn);
  }
  q.markers.push_back({false, r.dissipated_W.mean, "mean of the windows", "#d55e00"});
  char note[160];
  std::snprintf(note, sizeof note, "%zu windows: %.4g ± %.2g W (mean ± std of the window means); screened %.4g W",
                r.windows.size(), r.dissipated_W.mean, r.dissipated_W.std, r.screened_W.mean);
  q.notes.push_back(note);
  plot::Figure f;
  f.title = r.config + ": dissipated power";
  f.panels = {p, q};
  f.panel_height_px = 300;
  return f;
}

// Two panels over the same log axis: the dissipated energy per bin (where the energy
// goes, so rare strong events show) and the event count per bin (log, so one event shows).
plot::Figure histogram_figure(const RunResult& r, const std::string& what, const std::string& xlabel,
                              const std::vector<double>& edges, const std::vector<std::int64_t>& counts,
                              const std::vector<double>& energy_J, bool threshold) {
  const auto [a, b] = occupied(counts);
  double total_J = 0;
  for (double e : energy_J) total_J += e;
  plot::Series es{"share of the dissipated energy", plot::Style::bars, {}, {}, {}, "#d55e00", 1.5, false, 1.0};
  plot::Series cs{"events", plot::Style::bars, {}, {}, {}, "#0072b2", 1.5, false, 1.0};
  for (std::size_t i = a; i <= b && i < edges.size(); ++i) {
    es.x.push_back(edges[i]);
    cs.x.push_back(edges[i]);
  }
  for (std::size_t i = a; i < b; ++i) {
    es.y.push_back(total_J > 0 ? 100 * energy_J[i] / total_J : 0.0);
    cs.y.push_back(static_cast<double>(counts[i]));
  }
  plot::Panel pe, pc;
  pe.title = "dissipated energy by " + what + " (energy-weighted)";
  pe.x = {xlabel, plot::Scale::log, std::nullopt, std::nullopt, false};
  pe.y = {"energy share per bin, %", plot::Scale::automatic, std::nullopt, std::nullopt, true};
  pe.series = {es};
  pc.title = "events by " + what;
  pc.x = pe.x;
  pc.y = {"events per bin (count)", plot::Scale::log, std::nullopt, std::nullopt, false};
  pc.series = {cs};
  if (threshold) {
    const std::string label = "screening threshold " + plot::tick_label(r.screening_force_N, r.screening_force_N) + " N";
    pe.markers.push_back({true, r.screening_force_N, label, "#000000"});
    pc.markers.push_back({true, r.screening_force_N, label, "#000000"});
    char note[160];
    std::snprintf(note, sizeof note, "above the threshold: %lld of %lld events, %s of the dissipated energy",
                  static_cast<long long>(r.events_above_threshold), static_cast<long long>(r.events),
                  percent(r.dissipated_above_threshold_fraction).c_str());
    pe.notes.push_back(note);
  }
  plot::Figure f;
  f.title = r.config + ": contact events by " + what + " (measuring time)";
  f.panels = {pe, pc};
  f.panel_height_px = 300;
  return f;
}

plot::Figure cumulative_figure(const RunResult& r, const std::string& what, const std::string& xlabel,
                               const std::vector<double>& edges, const std::vector<std::int64_t>& counts,
                               const std::vector<double>& frac, bool threshold) {
  const auto [a, b] = occupied(counts);
  plot::Series s{"", plot::Style::line, {}, {}, {}, "#0072b2", 2.0, false, 1.0};
  if (a < b) {
    s.x.push_back(edges[a]);
    s.y.push_back(a > 0 ? frac[a - 1] : 0.0);
  }
  for (std::size_t i = a; i < b; ++i) {
    s.x.push_back(edges[i + 1]);
    s.y.push_back(frac[i]);
  }
  plot::Panel p;
  p.x = {xlabel, plot::Scale::log, std::nullopt, std::nullopt, false};
  p.y = {"fraction of the dissipated energy in events below (0 to 1)", plot::Scale::linear, 0.0, 1.04, false};
  p.series = {s};
  if (threshold) {
    p.markers.push_back({true, r.screening_force_N,
                         "screening threshold " + plot::tick_label(r.screening_force_N, r.screening_force_N) + " N",
                         "#000000"});
    p.notes.push_back("above the threshold: " + percent(r.dissipated_above_threshold_fraction) +
                      " of the dissipated energy");
  }
  plot::Figure f;
  f.title = r.config + ": cumulative dissipated energy by " + what;
  f.panels.push_back(std::move(p));
  return f;
}

Status write_plot(const plot::Figure& f, const std::string& path, std::vector<std::string>& files) {
  if (auto e = plot::write_svg(f, path); !e.empty()) return dem::Error{e};
  files.push_back(path);
  return dem::Ok{};
}

Status write_plots(const RunResult& r, const std::string& dir, std::vector<std::string>& files) {
  const Histograms& h = r.histograms;
  const auto cf = h.cumulative_fraction_by_force(), cd = h.cumulative_fraction_by_duration();
  const std::string force = "average normal force, N", duration = "contact duration, s";
  for (Status st :
       {write_plot(power_figure(r), dir + "/dissipated_power.svg", files),
        write_plot(histogram_figure(r, "force", force, h.force_edges_N, h.force_counts, h.force_energy_J, true),
                   dir + "/events_by_force.svg", files),
        write_plot(histogram_figure(r, "duration", duration, h.duration_edges_s, h.duration_counts,
                                    h.duration_energy_J, false),
                   dir + "/events_by_duration.svg", files),
        write_plot(cumulative_figure(r, "force", force, h.force_edges_N, h.force_counts, cf, true),
                   dir + "/cumulative_energy_by_force.svg", files),
        write_plot(cumulative_figure(r, "duration", duration, h.duration_edges_s, h.duration_counts, cd, false),
                   dir + "/cumulative_energy_by_duration.svg", files)})
    if (!st) return st;
  return dem::Ok{};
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
    o << "force_lo_N,force_hi_N,events,dissipated_J,cumulative_energy_fraction,plastic_J\n";
    for (std::size_t b = 0; b < h.force_counts.size(); ++b)
      o << h.force_edges_N[b] << ',' << h.force_edges_N[b + 1] << ',' << h.force_counts[b] << ',' << h.force_energy_J[b]
        << ',' << cf[b] << ',' << (b < h.force_plastic_J.size() ? h.force_plastic_J[b] : 0.0) << '\n';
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
  if (auto st = write_plots(r, dir, files); !st) return dem::Error{st.error()};
  return files;
}

}  // namespace milltwin::twin
