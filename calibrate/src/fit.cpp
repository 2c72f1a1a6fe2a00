// The rolling-ball fit: least squares of the seen peak heights over (static friction,
// rolling friction[, restitution]) by NLopt's BOBYQA within bounds, from several starts;
// standard uncertainties from the Jacobian at the optimum: cov = s^2 (J^T J)^-1 with
// s^2 = SSR / (n - p) (the residuals' own scatter, not the stated noise).
#include <nlopt.h>

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>

#include "milltwin/calibrate/calibrate.hpp"

namespace milltwin::calibrate {

namespace {

struct Problem {
  Problem(const RollingBallExperiment& exp, std::vector<double> l, std::vector<double> h)
      : e(exp), lo(std::move(l)), hi(std::move(h)) {}
  const RollingBallExperiment& e;
  std::vector<double> lo, hi;
  int evaluations = 0, budget = 0;
  double best_ssr = INFINITY;
  std::vector<double> best_p;
  const FitProgress* progress = nullptr;
  std::string error;

  dem::InteractionSettings contact(const std::vector<double>& p) const {
    dem::InteractionSettings c = e.ball_wall;
    c.static_friction = p[0];
    c.rolling_friction = p[1];
    if (p.size() > 2) c.restitution = p[2];
    return c;
  }
  // Residuals (model - measured, mm); a peak the model does not reach is seen at 0 mm
  // (the ball already at rest at the bottom).
  std::vector<double> residuals(const std::vector<double>& p, RockingPrediction* keep = nullptr) {
    const std::size_t n = e.track.height_mm.size();
    auto pred = predict_rocking(e, contact(p), n);
    ++evaluations;
    std::vector<double> r(n, 0.0);
    if (!pred) {
      error = pred.error();
      return std::vector<double>(n, 1e6);
    }
    for (std::size_t i = 0; i < n; ++i) {
      const double model = i < pred->seen_height_mm.size() ? pred->seen_height_mm[i] : 0.0;
      r[i] = model - e.track.height_mm[i];
    }
    double ssr = 0;
    for (double v : r) ssr += v * v;
    if (ssr < best_ssr) {
      best_ssr = ssr;
      best_p = p;
    }
    if (progress && *progress) (*progress)(evaluations, budget, std::sqrt(best_ssr / static_cast<double>(n)));
    if (keep) *keep = std::move(pred).value();
    return r;
  }
  std::vector<double> physical(const std::vector<double>& x) const {
    std::vector<double> p(x.size());
    for (std::size_t i = 0; i < x.size(); ++i) p[i] = lo[i] + x[i] * (hi[i] - lo[i]);
    return p;
  }
};

double objective(unsigned n, const double* x, double* grad, void* data) {
  (void)grad;  // BOBYQA is derivative-free
  auto* pr = static_cast<Problem*>(data);
  const auto r = pr->residuals(pr->physical(std::vector<double>(x, x + n)));
  double ssr = 0;
  for (double v : r) ssr += v * v;
  return ssr;
}

// Deterministic, well spread starts in the unit box: the radical inverse in bases 2, 3, 5.
double radical_inverse(int i, int base) {
  double f = 1, r = 0;
  for (; i > 0; i /= base) {
    f /= base;
    r += f * (i % base);
  }
  return r;
}

}  // namespace

Result<RollingBallFit> fit_rolling_ball(const RollingBallExperiment& e, const FitProgress& progress) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::size_t np = e.fit_restitution ? 3 : 2, n = e.track.height_mm.size();
  if (n < np + 1)
    return dem::Error{e.track.file + ":" + std::to_string(e.track.line.empty() ? 1 : e.track.line.back()) + ": the track has " +
                      std::to_string(n) + (n == 1 ? " peak" : " peaks") + "; fitting " + std::to_string(np) +
                      " parameters needs at least " + std::to_string(np + 1) + " successive peaks"};
  Problem pr(e, {e.static_friction_min, e.rolling_friction_min}, {e.static_friction_max, e.rolling_friction_max});
  if (e.fit_restitution) {
    pr.lo.push_back(e.restitution_min);
    pr.hi.push_back(e.restitution_max);
  }
  pr.progress = &progress;
  pr.budget = e.max_evaluations + 2 * static_cast<int>(np);

  // Starts: the file's contact values (clamped into the bounds), then spread points.
  std::vector<std::vector<double>> starts;
  {
    std::vector<double> x0{e.ball_wall.static_friction, e.ball_wall.rolling_friction, e.ball_wall.restitution};
    x0.resize(np);
    for (std::size_t i = 0; i < np; ++i) x0[i] = std::clamp((x0[i] - pr.lo[i]) / (pr.hi[i] - pr.lo[i]), 0.02, 0.98);
    starts.push_back(x0);
  }
  for (int s = 1; s < e.starts; ++s) {
    std::vector<double> x(np);
    const int bases[3] = {2, 3, 5};
    for (std::size_t i = 0; i < np; ++i) x[i] = 0.1 + 0.8 * radical_inverse(s, bases[i]);
    starts.push_back(x);
  }
  const int per_start = std::max(10, e.max_evaluations / static_cast<int>(starts.size()));
  for (const auto& x0 : starts) {
    if (pr.evaluations >= e.max_evaluations) break;
    nlopt_opt opt = nlopt_create(NLOPT_LN_BOBYQA, static_cast<unsigned>(np));
    struct Free {
      nlopt_opt o;
      ~Free() { nlopt_destroy(o); }
    } free_opt{opt};
    const std::vector<double> zero(np, 0.0), one(np, 1.0), step(np, 0.1);
    nlopt_set_lower_bounds(opt, zero.data());
    nlopt_set_upper_bounds(opt, one.data());
    nlopt_set_min_objective(opt, objective, &pr);
    nlopt_set_xtol_rel(opt, e.xtol_rel);
    nlopt_set_ftol_rel(opt, 1e-8);
    nlopt_set_maxeval(opt, std::min(per_start, e.max_evaluations - pr.evaluations));
    nlopt_set_initial_step(opt, step.data());
    std::vector<double> x = x0;
    double f = 0;
    const nlopt_result rc = nlopt_optimize(opt, x.data(), &f);
    if (!pr.error.empty()) return dem::Error{pr.error};
    // roundoff-limited and the stop rules keep the best point so far; others are failures
    if (rc < 0 && rc != NLOPT_ROUNDOFF_LIMITED) return dem::Error{std::string("optimiser: ") + nlopt_result_to_string(rc)};
    if (!pr.error.empty()) return dem::Error{pr.error};
  }

  RollingBallFit fit;
  const std::vector<double> best = pr.best_p;
  fit.residual_mm = pr.residuals(best, &fit.prediction);
  double ssr = 0;
  for (double v : fit.residual_mm) ssr += v * v;
  fit.residual_rms_mm = std::sqrt(ssr / static_cast<double>(n));

  // Jacobian by central differences (one-sided at a bound), steps 2 % of the value.
  Eigen::MatrixXd J(static_cast<Eigen::Index>(n), static_cast<Eigen::Index>(np));
  for (std::size_t k = 0; k < np; ++k) {
    const double h = std::max(0.02 * std::abs(best[k]), 1e-3 * (pr.hi[k] - pr.lo[k]));
    std::vector<double> a = best, b = best;
    a[k] = std::min(best[k] + h, pr.hi[k]);
    b[k] = std::max(best[k] - h, pr.lo[k]);
    const auto ra = pr.residuals(a), rb = pr.residuals(b);
    for (std::size_t i = 0; i < n; ++i)
      J(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(k)) = (ra[i] - rb[i]) / (a[k] - b[k]);
  }
  const double s2 = n > np ? ssr / static_cast<double>(n - np) : INFINITY;
  const Eigen::MatrixXd JtJ = J.transpose() * J;
  Eigen::FullPivLU<Eigen::MatrixXd> lu(JtJ);
  Eigen::MatrixXd cov = Eigen::MatrixXd::Constant(static_cast<Eigen::Index>(np), static_cast<Eigen::Index>(np), INFINITY);
  if (lu.isInvertible()) cov = s2 * lu.inverse();
  auto fitted = [&](std::size_t k) {
    return Fitted{best[k], std::sqrt(std::max(0.0, cov(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(k))))};
  };
  fit.static_friction = fitted(0);
  fit.rolling_friction = fitted(1);
  if (e.fit_restitution) fit.restitution = fitted(2);
  fit.correlation = lu.isInvertible() ? cov(0, 1) / std::sqrt(cov(0, 0) * cov(1, 1)) : NAN;
  const char* names[3] = {"static_friction", "rolling_friction", "restitution"};
  for (std::size_t k = 0; k < np; ++k) {
    const double tol = 1e-3 * (pr.hi[k] - pr.lo[k]);
    if (best[k] - pr.lo[k] < tol || pr.hi[k] - best[k] < tol) fit.at_bound.push_back(names[k]);
  }

  // The verdict: a fit whose residuals are far above the track's stated noise, or that
  // ends on a bound, is no fit.
  std::size_t worst = 0;
  for (std::size_t i = 1; i < n; ++i)
    if (std::abs(fit.residual_mm[i]) > std::abs(fit.residual_mm[worst])) worst = i;
  auto at = [&](std::size_t i) { return e.track.file + ":" + std::to_string(e.track.line[i]); };
  char buf[512];
  fit.fits = true;
  if (fit.residual_rms_mm > e.max_misfit * e.height_noise_mm) {
    fit.fits = false;
    std::snprintf(buf, sizeof buf,
                  "no friction within the bounds fits this track: residual RMS %.3g mm is %.1f x the track's stated "
                  "noise (track.height_noise_mm = %g); worst at %s: measured %.3g mm, model %.3g mm",
                  fit.residual_rms_mm, fit.residual_rms_mm / e.height_noise_mm, e.height_noise_mm, at(worst).c_str(),
                  e.track.height_mm[worst], e.track.height_mm[worst] + fit.residual_mm[worst]);
    fit.verdict = buf;
    for (std::size_t i = 1; i < n; ++i)
      if (e.track.height_mm[i] > e.track.height_mm[i - 1] + 2 * e.height_noise_mm) {
        std::snprintf(buf, sizeof buf,
                      "; the peaks rise at %s (%.3g mm after %.3g mm): a ball rocking to rest loses height every swing",
                      at(i).c_str(), e.track.height_mm[i], e.track.height_mm[i - 1]);
        fit.verdict += buf;
        break;
      }
  } else if (!fit.at_bound.empty()) {
    fit.fits = false;
    fit.verdict = "the best fit lies on the bound of";
    for (const auto& b : fit.at_bound) fit.verdict += " " + b;
    fit.verdict += ": widen fit.*_range or check the track";
  } else if (!(std::isfinite(fit.static_friction.sigma) && std::isfinite(fit.rolling_friction.sigma))) {
    fit.fits = false;
    fit.verdict = "the track does not determine the parameters (singular Jacobian)";
  }
  fit.evaluations = pr.evaluations;
  fit.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return fit;
}

}  // namespace milltwin::calibrate
