// Tracking one mill-file key through a batch's bursts (docs/calibration.md "Tracking a
// coefficient"): fit_drive per burst, warm-started from the previous identifiable value,
// the identifiability verdict per burst, and the weighted trend against milling time.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "milltwin/calibrate/calibrate.hpp"
#include "milltwin/plot/plot.hpp"
#include "milltwin/signal/signal.hpp"

namespace milltwin::calibrate {

namespace {

std::string fmt(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.4g", v);
  return b;
}

}  // namespace

std::string not_identifiable_because(double sigma, double chi2_span, const FitKey& key) {
  const double span = key.hi - key.lo;
  if (!std::isfinite(sigma))
    return "no uncertainty: the burst does not determine " + key.key + " (singular Jacobian or no probes)";
  if (sigma > span)
    return "sigma " + fmt(sigma) + " exceeds the bounds' span " + fmt(span) + ": the burst cannot tell " + key.key +
           " within " + fmt(key.lo) + ":" + fmt(key.hi);
  if (chi2_span < 1.0)
    return "chi2 flat over the range (it changes by " + fmt(chi2_span) + " < 1 across every evaluation): " + key.key +
           " does not change what the twin shows of this burst";
  return {};
}

Result<TrackStep> track_step(DriveOptions o, std::optional<double> start) {
  if (o.keys.size() != 1) return dem::Error{"tracking fits exactly one key"};
  if (o.bursts.size() != 1) return dem::Error{"tracking fits one burst at a time"};
  const FitKey& key = o.keys[0];
  TrackStep st;
  st.file = o.bursts[0].file;
  st.start = start ? std::clamp(*start, key.lo, key.hi) : 0.5 * (key.lo + key.hi);
  o.start = {st.start};
  const auto t0 = std::chrono::steady_clock::now();
  auto fit = fit_drive(o);
  if (!fit) return dem::Error{st.file + ": " + fit.error()};
  st.value = fit->fitted[0].value;
  st.sigma = fit->fitted[0].sigma;
  st.chi2 = fit->chi2;
  st.dof = fit->dof;
  st.evaluations = fit->evaluations;
  st.chi2_span = fit->chi2_span;
  st.notes = fit->notes;
  if (!fit->bursts.empty()) st.burst = fit->bursts[0];
  const double tol = 1e-3 * (key.hi - key.lo);
  st.on_bound = st.value - key.lo < tol || key.hi - st.value < tol;
  st.why = not_identifiable_because(st.sigma, st.chi2_span, key);
  st.identifiable = st.why.empty();
  st.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return st;
}

CoefficientTrend fit_coefficient_trend(const std::vector<TrackStep>& steps) {
  CoefficientTrend tr;
  std::vector<double> t, v, w;
  for (const auto& s : steps)
    if (s.identifiable && s.milling_time_h && std::isfinite(*s.milling_time_h) && s.sigma > 0) {
      t.push_back(*s.milling_time_h);
      v.push_back(s.value);
      w.push_back(1.0 / (s.sigma * s.sigma));
    }
  tr.n = t.size();
  if (t.size() < 2) {
    tr.why = "fewer than two identifiable bursts with a milling time";
    return tr;
  }
  // weighted normal equations about the weighted mean time (well conditioned)
  double sw = 0, st = 0, sv = 0;
  for (std::size_t i = 0; i < t.size(); ++i) {
    sw += w[i];
    st += w[i] * t[i];
    sv += w[i] * v[i];
  }
  const double tm = st / sw, vm = sv / sw;
  double stt = 0, stv = 0;
  for (std::size_t i = 0; i < t.size(); ++i) {
    stt += w[i] * (t[i] - tm) * (t[i] - tm);
    stv += w[i] * (t[i] - tm) * (v[i] - vm);
  }
  if (!(stt > 0)) {
    tr.why = "every identifiable burst has the same milling time";
    return tr;
  }
  tr.valid = true;
  tr.slope_per_h = stv / stt;
  tr.intercept = vm - tr.slope_per_h * tm;
  double chi2 = 0;
  for (std::size_t i = 0; i < t.size(); ++i) {
    const double r = v[i] - (tr.intercept + tr.slope_per_h * t[i]);
    chi2 += w[i] * r * r;
  }
  tr.chi2 = chi2;
  tr.dof = static_cast<int>(t.size()) - 2;
  const double scale = tr.dof > 0 ? std::max(1.0, chi2 / tr.dof) : 1.0;
  tr.slope_stderr = std::sqrt(scale / stt);
  tr.intercept_stderr = std::sqrt(scale * (1.0 / sw + tm * tm / stt));
  // with no degrees of freedom left the sigmas alone judge the slope: a normal tail
  const double z = tr.slope_per_h / tr.slope_stderr;
  tr.p_value = tr.dof > 0 ? signal::student_t_two_sided_p(z, tr.dof) : std::erfc(std::abs(z) / std::sqrt(2.0));
  return tr;
}

Result<TrackResult> track_drive(const TrackOptions& o) {
  if (o.drive.keys.size() != 1) return dem::Error{"--track follows exactly one key"};
  if (o.drive.bursts.empty()) return dem::Error{"give at least one burst"};
  if (!o.milling_time_h.empty() && o.milling_time_h.size() != o.drive.bursts.size())
    return dem::Error{"give one milling time per burst"};
  const auto t0 = std::chrono::steady_clock::now();
  TrackResult out;
  out.key = o.drive.keys[0];
  std::optional<double> start = o.start;
  for (std::size_t i = 0; i < o.drive.bursts.size(); ++i) {
    DriveOptions d = o.drive;
    d.bursts = {o.drive.bursts[i]};
    if (o.progress) {
      const std::size_t n = o.drive.bursts.size();
      d.progress = [&o, i, n](int done, int total, double, double, double) { o.progress(i, n, done, total); };
    }
    auto st = track_step(d, start);
    if (!st) return dem::Error{st.error()};
    if (!o.milling_time_h.empty()) st->milling_time_h = o.milling_time_h[i];
    if (st->identifiable) start = st->value;  // the next burst starts where this one ended
    out.steps.push_back(std::move(st).value());
  }
  out.trend = fit_coefficient_trend(out.steps);
  out.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

std::string track_svg(const TrackResult& r) {
  bool timed = true;
  for (const auto& s : r.steps)
    if (!s.milling_time_h) timed = false;
  auto x_of = [&](std::size_t i) { return timed ? *r.steps[i].milling_time_h : static_cast<double>(i + 1); };
  plot::Panel p;
  p.title = r.key.key + " fitted to each burst";
  p.x.label = timed ? "milling time, h" : "burst (batch order; no milling times given)";
  p.y.label = r.key.key;
  p.y.min = r.key.lo;
  p.y.max = r.key.hi;
  plot::Series pts{"fitted value (±1 σ)", plot::Style::points, {}, {}, {}, "#1f77b4", 4.0};
  for (std::size_t i = 0; i < r.steps.size(); ++i) {
    const auto& s = r.steps[i];
    if (!s.identifiable) {
      p.markers.push_back({true, x_of(i), "not identifiable", "#999999"});
      continue;
    }
    pts.x.push_back(x_of(i));
    pts.y.push_back(s.value);
    plot::Series bar{"", plot::Style::line, {x_of(i), x_of(i)},
                     {std::max(r.key.lo, s.value - s.sigma), std::min(r.key.hi, s.value + s.sigma)}, {}, "#1f77b4", 1.5};
    p.series.push_back(std::move(bar));
  }
  p.series.push_back(std::move(pts));
  const auto& tr = r.trend;
  if (tr.valid && timed) {
    double a = INFINITY, b = -INFINITY;
    for (std::size_t i = 0; i < r.steps.size(); ++i) {
      a = std::min(a, x_of(i));
      b = std::max(b, x_of(i));
    }
    char label[160];
    std::snprintf(label, sizeof label, "trend: %.3g ± %.2g per h (p = %.2g)", tr.slope_per_h, tr.slope_stderr, tr.p_value);
    p.series.push_back({label, plot::Style::line, {a, b}, {tr.intercept + tr.slope_per_h * a, tr.intercept + tr.slope_per_h * b},
                        {}, "#d62728", 1.5, true});
    p.notes.push_back(label);
  } else {
    p.notes.push_back(std::string("no trend: ") + (timed ? tr.why : "the bursts have no milling times"));
  }
  std::size_t unidentified = 0;
  for (const auto& s : r.steps) unidentified += s.identifiable ? 0 : 1;
  if (unidentified)
    p.notes.push_back(std::to_string(unidentified) + " of " + std::to_string(r.steps.size()) +
                      " bursts do not identify the value (grey lines): left out");
  plot::Figure f;
  f.title = "calibrate drive --track " + r.key.key;
  f.panels.push_back(std::move(p));
  return plot::to_svg(f);
}

}  // namespace milltwin::calibrate
