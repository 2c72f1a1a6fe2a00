// Pictures and paste-ready text of a rolling-ball fit.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "milltwin/calibrate/calibrate.hpp"

namespace milltwin::calibrate {

namespace {
std::string f(const char* spec, double v) {
  char b[64];
  std::snprintf(b, sizeof b, spec, v);
  return b;
}
}  // namespace

std::string rolling_ball_toml_fragment(const RollingBallExperiment& e, const RollingBallFit& fit) {
  std::string s = "# rolling-ball fit of " + e.source + " (" + e.name + "), coating " + e.coating + "\n";
  s += "# static " + f("%.4f", fit.static_friction.value) + " +- " + f("%.2g", fit.static_friction.sigma) +
       ", rolling " + f("%.4f", fit.rolling_friction.value) + " +- " + f("%.2g", fit.rolling_friction.sigma) +
       ", correlation " + f("%.2f", fit.correlation) + ", residual RMS " + f("%.3g", fit.residual_rms_mm) + " mm\n";
  s += "contact.ball_wall.static_friction = " + f("%.4f", fit.static_friction.value) + "\n";
  s += "contact.ball_wall.rolling_friction = " + f("%.4f", fit.rolling_friction.value) + "\n";
  if (fit.restitution) s += "contact.ball_wall.restitution = " + f("%.3f", fit.restitution->value) + "\n";
  return s;
}

std::string rolling_ball_svg(const RollingBallExperiment& e, const RollingBallFit& fit) {
  const double W = 640, H = 400, ml = 60, mr = 20, mt = 40, mb = 50;
  double tmax = 0, hmax = 0;
  for (std::size_t i = 0; i < e.track.t_s.size(); ++i) {
    tmax = std::max(tmax, e.track.t_s[i]);
    hmax = std::max(hmax, e.track.height_mm[i] + e.height_noise_mm);
  }
  for (std::size_t i = 0; i < fit.prediction.peak_t_s.size(); ++i) {
    tmax = std::max(tmax, fit.prediction.peak_t_s[i]);
    hmax = std::max(hmax, fit.prediction.peak_height_mm[i]);
  }
  tmax = tmax > 0 ? tmax * 1.05 : 1;
  hmax = hmax > 0 ? std::ceil(hmax * 1.1) : 1;
  auto X = [&](double t) { return ml + (W - ml - mr) * t / tmax; };
  auto Y = [&](double h) { return H - mb - (H - mt - mb) * std::max(0.0, h) / hmax; };
  std::string s = "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" + f("%.0f", W) + "\" height=\"" + f("%.0f", H) +
                  "\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  s += "<text x=\"" + f("%.0f", ml) + "\" y=\"16\">" + e.name + ": topmost positions</text>\n";
  s += "<text x=\"" + f("%.0f", ml) + "\" y=\"32\">measured (±" +
       f("%g", e.height_noise_mm) + " mm) and fitted (μs " + f("%.3f", fit.static_friction.value) + " ± " +
       f("%.2g", fit.static_friction.sigma) + ", μr " + f("%.4f", fit.rolling_friction.value) + " ± " +
       f("%.2g", fit.rolling_friction.sigma) + ")</text>\n";
  // axes and ticks
  s += "<line x1=\"" + f("%.1f", ml) + "\" y1=\"" + f("%.1f", H - mb) + "\" x2=\"" + f("%.1f", W - mr) + "\" y2=\"" +
       f("%.1f", H - mb) + "\" stroke=\"black\"/>\n";
  s += "<line x1=\"" + f("%.1f", ml) + "\" y1=\"" + f("%.1f", mt) + "\" x2=\"" + f("%.1f", ml) + "\" y2=\"" +
       f("%.1f", H - mb) + "\" stroke=\"black\"/>\n";
  const double tstep = tmax > 2 ? 0.5 : tmax > 1 ? 0.2 : 0.1, hstep = hmax > 10 ? 5 : hmax > 4 ? 1 : 0.5;
  for (double t = 0; t <= tmax; t += tstep)
    s += "<text x=\"" + f("%.1f", X(t)) + "\" y=\"" + f("%.1f", H - mb + 16) + "\" text-anchor=\"middle\">" +
         f("%g", std::round(t * 100) / 100) + "</text>\n";
  for (double h = 0; h <= hmax; h += hstep)
    s += "<text x=\"" + f("%.1f", ml - 6) + "\" y=\"" + f("%.1f", Y(h) + 4) + "\" text-anchor=\"end\">" + f("%g", h) +
         "</text>\n<line x1=\"" + f("%.1f", ml) + "\" y1=\"" + f("%.1f", Y(h)) + "\" x2=\"" + f("%.1f", W - mr) +
         "\" y2=\"" + f("%.1f", Y(h)) + "\" stroke=\"#eee\"/>\n";
  s += "<text x=\"" + f("%.1f", (W + ml) / 2) + "\" y=\"" + f("%.1f", H - 12) +
       "\" text-anchor=\"middle\">time since release (s)</text>\n";
  s += "<text transform=\"translate(16," + f("%.1f", (H - mb + mt) / 2) +
       ") rotate(-90)\" text-anchor=\"middle\">height of the ball centre above its lowest position (mm)</text>\n";
  // fitted: the seen heights at the model's peak times, joined
  std::string pts;
  for (std::size_t i = 0; i < fit.prediction.peak_t_s.size(); ++i)
    pts += f("%.1f", X(fit.prediction.peak_t_s[i])) + "," + f("%.1f", Y(fit.prediction.seen_height_mm[i])) + " ";
  s += "<polyline points=\"" + pts + "\" fill=\"none\" stroke=\"#d62728\" stroke-width=\"1.5\"/>\n";
  for (std::size_t i = 0; i < fit.prediction.peak_t_s.size(); ++i)
    s += "<rect x=\"" + f("%.1f", X(fit.prediction.peak_t_s[i]) - 3) + "\" y=\"" +
         f("%.1f", Y(fit.prediction.seen_height_mm[i]) - 3) + "\" width=\"6\" height=\"6\" fill=\"#d62728\"/>\n";
  for (std::size_t i = 0; i < e.track.t_s.size(); ++i) {
    const double x = X(e.track.t_s[i]), y = Y(e.track.height_mm[i]);
    s += "<line x1=\"" + f("%.1f", x) + "\" y1=\"" + f("%.1f", Y(e.track.height_mm[i] - e.height_noise_mm)) + "\" x2=\"" +
         f("%.1f", x) + "\" y2=\"" + f("%.1f", Y(e.track.height_mm[i] + e.height_noise_mm)) + "\" stroke=\"#1f77b4\"/>\n";
    s += "<circle cx=\"" + f("%.1f", x) + "\" cy=\"" + f("%.1f", y) + "\" r=\"3.5\" fill=\"#1f77b4\"/>\n";
  }
  s += "<rect x=\"" + f("%.0f", W - 250) + "\" y=\"48\" width=\"10\" height=\"10\" fill=\"#1f77b4\"/><text x=\"" +
       f("%.0f", W - 235) + "\" y=\"57\">measured track</text>\n";
  s += "<rect x=\"" + f("%.0f", W - 250) + "\" y=\"66\" width=\"10\" height=\"10\" fill=\"#d62728\"/><text x=\"" +
       f("%.0f", W - 235) + "\" y=\"75\">fitted DEM (as the camera sees it)</text>\n";
  s += "</svg>\n";
  return s;
}

}  // namespace milltwin::calibrate
