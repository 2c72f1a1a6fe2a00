// calibrate hopper: the experiment file, the identification and the fit (hopper.hpp).
#include <nlopt.h>
#include <toml++/toml.h>

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <limits>
#include <sstream>

#include "milltwin/calibrate/hopper.hpp"
#include "milltwin/config/config.hpp"
#include "milltwin/hopper/hopper.hpp"

namespace milltwin::calibrate {

namespace {

// The experiment's values for zirconia in brass (the start) and the bounds of the search.
std::vector<HopperCoefficient> default_coefficients() {
  return {{"particle_particle.restitution", 0.5, 0.99, 0.9},   {"particle_particle.static_friction", 0.1, 1.0, 0.7},
          {"particle_particle.rolling_friction", 1e-4, 1e-2, 1e-3}, {"particle_wall.restitution", 0.5, 0.99, 0.9},
          {"particle_wall.static_friction", 0.005, 0.5, 0.01}, {"particle_wall.rolling_friction", 1e-4, 1e-2, 1e-3}};
}

double& coefficient_of(hopper::HopperConfig& c, const std::string& key) {
  dem::InteractionSettings& i = key.rfind("particle_particle.", 0) == 0 ? c.particle_particle : c.particle_wall;
  const std::string what = key.substr(key.find('.') + 1);
  if (what == "restitution") return i.restitution;
  if (what == "static_friction") return i.static_friction;
  return i.rolling_friction;
}

}  // namespace

// Read by milltwin::config as every other TOML file: each problem named FILE:LINE: key,
// unknown keys and tables included, all of them in one message.
dem::Result<HopperExperiment> load_hopper_experiment(const std::string& path) {
  auto root = config::parse_file(path);
  if (!root) return dem::Error{root.error()};
  config::Reader r(path, *root);
  HopperExperiment e;
  e.source = path;
  e.coefficients = default_coefficients();
  // its discharges run here from one fill settled in memory: nothing goes to the run queue
  if (const toml::node* q = r.root->get("runqueue")) {
    r.fail("runqueue", q, "is not read by calibrate hopper: its discharges start from one fill settled in this "
                          "process and run here, not as queued jobs (docs/calibration.md)");
    r.skipped.insert("runqueue");
  }
  e.name = r.str("name", std::filesystem::path(path).stem().string(), {});
  e.note = r.str("note", "", {});
  if (const auto h = r.opt_str("hopper", true)) {
    std::filesystem::path p(*h);
    if (p.is_relative()) p = std::filesystem::path(path).parent_path() / p;
    e.hopper_path = p.lexically_normal().string();
  }
  e.sensitivity_step = r.num("fit.sensitivity_step", e.sensitivity_step, 1e-4, 0.5, false, false);
  e.identify_sigma = r.num("fit.identify_sigma", e.identify_sigma, 0, 1e6, false, false);
  e.max_evaluations = static_cast<int>(r.integer("fit.max_evaluations", e.max_evaluations, 1, 100000));
  e.max_wall_s = r.num("fit.max_wall_s", e.max_wall_s, 1, 1e7, false, false);
  e.threads = static_cast<int>(r.integer("fit.threads", 0, 0, 1024));
  e.seeds = static_cast<int>(r.integer("fit.seeds", e.seeds, 1, 1000));
  if (const auto only = r.opt_bool("fit.identify_only")) e.identify_only = *only;
  if (const auto sets = r.opt_str_array("fit.set")) e.hopper_sets = *sets;
  if (const toml::node* n = r.get("measurement")) {
    const toml::array* a = n->as_array();
    if (!a || !a->is_array_of_tables()) {
      r.fail("measurement", n, "must be [[measurement]] tables");
    } else {
      static const std::vector<std::string> keys = {"frequency_Hz", "amplitude_mm", "frequency2_Hz",
                                                    "amplitude2_mm", "rate_per_s",   "rate_std_per_s"};
      for (std::size_t k = 0; k < a->size(); ++k) {
        const std::string p = "measurement[" + std::to_string(k) + "].";
        for (const auto& [key, v] : *a->get(k)->as_table())
          if (std::find(keys.begin(), keys.end(), std::string(key.str())) == keys.end())
            r.fail(p + std::string(key.str()), &v, "is an unknown key");
        HopperMeasurement m;
        m.frequency_Hz = r.num(p + "frequency_Hz", 0, 1e-3, 1e5, false, false, true);
        m.amplitude_m = r.num(p + "amplitude_mm", 0, 0, 100, false, false, true) * 1e-3;
        m.frequency2_Hz = r.num(p + "frequency2_Hz", 0, 0, 1e5, false, false);
        m.amplitude2_m = r.num(p + "amplitude2_mm", 0, 0, 100, false, false) * 1e-3;
        m.rate_per_s = r.num(p + "rate_per_s", 0, 0, 1e12, false, false, true);
        m.rate_std_per_s = r.num(p + "rate_std_per_s", 0, 1e-9, 1e12, false, false, true);
        e.measurements.push_back(m);
      }
    }
  }
  if (e.measurements.empty() && r.ok()) r.errors.push_back(path + ": at least one [[measurement]] is required");
  // [coefficients.<pair>.<coefficient>] {min, max, start, vary}: each of the six may be bounded anew
  for (HopperCoefficient& c : e.coefficients) {
    const std::string base = "coefficients." + c.key;
    const toml::node* t = r.get(base);
    if (!t) continue;
    const double hi = c.key.find("restitution") != std::string::npos ? 1.0 : 10.0;
    c.min = r.num(base + ".min", c.min, 0, hi, false, false);
    c.max = r.num(base + ".max", c.max, 0, hi, false, false);
    c.start = r.num(base + ".start", c.start, 0, hi, false, false);
    if (const auto vary = r.opt_bool(base + ".vary")) c.vary = *vary;
    if (!(c.min < c.max) || c.start < c.min || c.start > c.max) r.fail(base, t, "needs min < max and start within them");
  }
  r.check_unknown();
  if (!r.ok()) return dem::Error{r.joined()};
  return e;
}

dem::Result<HopperFitResult> fit_hopper(const HopperExperiment& e,
                                        const std::function<void(int, int, const std::string&)>& progress) {
  const auto wall0 = std::chrono::steady_clock::now();
  auto wall = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count(); };
  auto base = hopper::load_config(e.hopper_path, e.hopper_sets);
  if (!base) return dem::Error{base.error()};
  hopper::HopperConfig start_cfg = base.value();
  const std::size_t np = e.coefficients.size(), nm = e.measurements.size();
  for (const auto& c : e.coefficients) coefficient_of(start_cfg, c.key) = c.start;
  // one fill per seed, settled once at the start's coefficients
  const int seed0 = start_cfg.seed;
  std::vector<std::vector<hopper::SettledBead>> fills;
  for (int k = 0; k < e.seeds; ++k) {
    hopper::HopperConfig c = start_cfg;
    c.seed = seed0 + k;
    if (progress) progress(0, 0, "settling fill " + std::to_string(k + 1) + "/" + std::to_string(e.seeds));
    auto settled = hopper::settle(c, e.threads);
    if (!settled) return dem::Error{settled.error()};
    fills.push_back(std::move(settled.value()));
  }
  HopperFitResult r;
  r.seeds = e.seeds;
  r.particles = static_cast<int>(fills.front().size());
  std::size_t nvary = 0;
  for (const auto& c : e.coefficients) nvary += c.vary ? 1 : 0;
  const int estimate = static_cast<int>(e.identify_only ? 1 + nvary : (1 + nvary) + std::min<std::size_t>(nvary, nm) * 4 + nvary);
  std::string failure;
  // the rates at coefficients theta (in their units): per measurement the mean over the fills; the
  // standard error of that mean into *model_std when asked (NaN with one fill)
  auto model = [&](const std::vector<double>& theta, std::vector<double>* model_std = nullptr) {
    std::vector<double> rates(nm, std::numeric_limits<double>::quiet_NaN());
    if (model_std) model_std->assign(nm, std::numeric_limits<double>::quiet_NaN());
    for (std::size_t m = 0; m < nm; ++m) {
      double sum = 0, sum2 = 0;
      for (int k = 0; k < e.seeds; ++k) {
        hopper::HopperConfig c = start_cfg;
        c.seed = seed0 + k;
        for (std::size_t j = 0; j < np; ++j) coefficient_of(c, e.coefficients[j].key) = theta[j];
        const HopperMeasurement& ms = e.measurements[m];
        c.frequency_Hz = ms.frequency_Hz;
        c.amplitude_m = ms.amplitude_m;
        c.frequency2_Hz = ms.frequency2_Hz;
        c.amplitude2_m = ms.amplitude2_m;
        hopper::RunOptions o;
        o.settled = &fills[static_cast<std::size_t>(k)];
        o.threads = e.threads;
        auto run = hopper::run(c, o);
        ++r.runs;
        if (!run) {
          failure = run.error();
          return rates;
        }
        const double q = run.value().discharge_rate_per_s.mean;
        sum += q;
        sum2 += q * q;
      }
      const double n = e.seeds, mean = sum / n;
      rates[m] = mean;
      if (model_std && e.seeds >= 2) (*model_std)[m] = std::sqrt(std::max(0.0, (sum2 - n * mean * mean) / (n - 1)) / n);
    }
    ++r.evaluations;
    if (progress) progress(r.evaluations, estimate, "");
    return rates;
  };
  // each rate's uncertainty: the measurement's, and the model's standard error (once known)
  std::vector<double> sigma(nm);
  for (std::size_t m = 0; m < nm; ++m) sigma[m] = e.measurements[m].rate_std_per_s;
  auto chi2_of = [&](const std::vector<double>& rates) {
    double s = 0;
    for (std::size_t m = 0; m < nm; ++m) {
      const double z = (rates[m] - e.measurements[m].rate_per_s) / sigma[m];
      s += std::isfinite(z) ? z * z : 1e12;
    }
    return s;
  };
  // a coefficient's forward step over its range (backward at the upper bound)
  auto step_of = [&](const std::vector<double>& theta, std::size_t j) {
    const auto& c = e.coefficients[j];
    const double h = e.sensitivity_step * (c.max - c.min);
    return theta[j] + h > c.max ? -h : h;
  };
  // forward differences over each coefficient's step
  auto jacobian = [&](const std::vector<double>& theta, const std::vector<double>& at) {
    Eigen::MatrixXd J(static_cast<Eigen::Index>(nm), static_cast<Eigen::Index>(np));
    for (std::size_t j = 0; j < np; ++j) {
      if (!e.coefficients[j].vary) {
        J.col(static_cast<Eigen::Index>(j)).setConstant(std::nan(""));
        continue;
      }
      const double h = step_of(theta, j);
      std::vector<double> t = theta;
      t[j] += h;
      const std::vector<double> q = model(t);
      for (std::size_t m = 0; m < nm; ++m) J(static_cast<Eigen::Index>(m), static_cast<Eigen::Index>(j)) = (q[m] - at[m]) / h;
    }
    return J;
  };
  std::vector<double> theta0(np);
  for (std::size_t j = 0; j < np; ++j) theta0[j] = e.coefficients[j].start;
  r.rate_at_start_per_s = model(theta0, &r.model_std_per_s);
  if (!failure.empty()) return dem::Error{failure};
  if (e.seeds >= 2)
    for (std::size_t m = 0; m < nm; ++m) sigma[m] = std::hypot(sigma[m], r.model_std_per_s[m]);
  r.chi2_start = chi2_of(r.rate_at_start_per_s);
  const Eigen::MatrixXd J0 = jacobian(theta0, r.rate_at_start_per_s);
  if (!failure.empty()) return dem::Error{failure};
  // each step's rate change per measurement, and against its noise (the difference of two
  // means: sqrt 2 standard errors; NaN with one seed); the largest of the latter is the
  // step's figure: below identify_sigma a coefficient's sensitivity is the flow's scatter
  std::vector<double> step(np, std::nan("")), step_sigma(np, std::nan(""));
  std::vector<std::vector<double>> step_change(np), step_change_sigma(np);
  for (std::size_t j = 0; j < np; ++j) {
    if (!e.coefficients[j].vary) continue;
    step[j] = step_of(theta0, j);
    double best = 0;
    for (std::size_t m = 0; m < nm; ++m) {
      const double change = J0(static_cast<Eigen::Index>(m), static_cast<Eigen::Index>(j)) * step[j];
      const double noise = std::sqrt(2.0) * r.model_std_per_s[m];
      step_change[j].push_back(change);
      step_change_sigma[j].push_back(e.seeds >= 2 && noise > 0 ? change / noise : std::nan(""));
      best = std::max(best, noise > 0 ? std::abs(change) / noise : std::numeric_limits<double>::infinity());
    }
    if (e.seeds >= 2) step_sigma[j] = best;
  }
  auto above_noise = [&](std::size_t j) { return e.seeds < 2 || step_sigma[j] >= e.identify_sigma; };
  // identification: the Jacobian scaled to "standard uncertainties over the range"
  Eigen::MatrixXd S = J0;
  for (std::size_t j = 0; j < np; ++j)
    if (!e.coefficients[j].vary) S.col(static_cast<Eigen::Index>(j)).setZero();
  for (std::size_t m = 0; m < nm; ++m)
    for (std::size_t j = 0; j < np; ++j)
      S(static_cast<Eigen::Index>(m), static_cast<Eigen::Index>(j)) *=
          (e.coefficients[j].max - e.coefficients[j].min) / sigma[m];
  std::vector<int> chosen;
  std::vector<double> independent(np, 0.0);
  Eigen::MatrixXd R = S;
  for (std::size_t pick = 0; pick < std::min(np, nm); ++pick) {
    int best = -1;
    double best_norm = 0;
    for (std::size_t j = 0; j < np; ++j) {
      if (std::find(chosen.begin(), chosen.end(), static_cast<int>(j)) != chosen.end()) continue;
      const double nn = R.col(static_cast<Eigen::Index>(j)).norm();
      if (pick == 0 || independent[j] == 0.0) independent[j] = nn;
      else independent[j] = std::min(independent[j], nn);
      if (nn > best_norm && above_noise(j)) { best_norm = nn; best = static_cast<int>(j); }
    }
    if (best < 0 || best_norm < e.identify_sigma) break;
    chosen.push_back(best);
    independent[static_cast<std::size_t>(best)] = best_norm;
    const Eigen::VectorXd u = R.col(best) / best_norm;
    for (std::size_t j = 0; j < np; ++j) R.col(static_cast<Eigen::Index>(j)) -= u * u.dot(R.col(static_cast<Eigen::Index>(j)));
  }
  for (std::size_t j = 0; j < np; ++j)
    if (std::find(chosen.begin(), chosen.end(), static_cast<int>(j)) == chosen.end())
      independent[j] = e.coefficients[j].vary ? R.col(static_cast<Eigen::Index>(j)).norm() : std::nan("");
  // the fit of the identifiable ones (BOBYQA on [0, 1] per coefficient)
  std::vector<double> best_theta = theta0;
  double best_chi2 = r.chi2_start;
  std::vector<double> best_rates = r.rate_at_start_per_s;
  r.ended_by = e.identify_only ? "identify_only" : "converged";
  if (!chosen.empty() && best_chi2 > 0 && !e.identify_only) {
    struct Ctx {
      std::function<double(const double*)> f;
    } ctx;
    ctx.f = [&](const double* u) {
      std::vector<double> t = theta0;
      for (std::size_t k = 0; k < chosen.size(); ++k) {
        const auto& c = e.coefficients[static_cast<std::size_t>(chosen[k])];
        t[static_cast<std::size_t>(chosen[k])] = c.min + u[k] * (c.max - c.min);
      }
      const std::vector<double> q = model(t);
      const double x2 = failure.empty() ? chi2_of(q) : 1e300;
      if (x2 < best_chi2) { best_chi2 = x2; best_theta = t; best_rates = q; }
      return x2;
    };
    nlopt_opt opt = nlopt_create(chosen.size() == 1 ? NLOPT_LN_COBYLA : NLOPT_LN_BOBYQA, static_cast<unsigned>(chosen.size()));
    std::vector<double> lo(chosen.size(), 0.0), hi(chosen.size(), 1.0), u(chosen.size());
    for (std::size_t k = 0; k < chosen.size(); ++k) {
      const auto& c = e.coefficients[static_cast<std::size_t>(chosen[k])];
      u[k] = (c.start - c.min) / (c.max - c.min);
    }
    nlopt_set_lower_bounds(opt, lo.data());
    nlopt_set_upper_bounds(opt, hi.data());
    struct Stop {
      Ctx* ctx;
      std::function<double()> wall;
      double max_wall;
      int max_eval;
      int* evals;
      nlopt_opt opt;
      bool wall_hit = false;
    } stop{&ctx, wall, e.max_wall_s, e.max_evaluations, &r.evaluations, opt};
    nlopt_set_min_objective(
        opt,
        [](unsigned, const double* x, double*, void* data) -> double {
          auto* s = static_cast<Stop*>(data);
          const double v = s->ctx->f(x);
          if (s->wall() > s->max_wall) { s->wall_hit = true; nlopt_force_stop(s->opt); }
          return v;
        },
        &stop);
    nlopt_set_initial_step1(opt, 0.15);
    nlopt_set_xtol_abs1(opt, 0.01);
    nlopt_set_ftol_abs(opt, 0.05);
    nlopt_set_stopval(opt, 1e-3);
    nlopt_set_maxeval(opt, std::max(1, e.max_evaluations - r.evaluations - static_cast<int>(nvary)));
    double fmin = 0;
    const nlopt_result res = nlopt_optimize(opt, u.data(), &fmin);
    nlopt_destroy(opt);
    if (stop.wall_hit) r.ended_by = "max_wall_s";
    else if (res == NLOPT_MAXEVAL_REACHED) r.ended_by = "max_evaluations";
    if (!failure.empty()) return dem::Error{failure};
  }
  r.chi2 = best_chi2;
  r.rate_fitted_per_s = best_rates;
  // sensitivities at the optimum, uncertainties of the fitted ones
  // (the start's when the fit never left it: no second set of steps)
  const Eigen::MatrixXd J = best_theta == theta0 ? J0 : jacobian(best_theta, best_rates);
  if (!failure.empty()) return dem::Error{failure};
  Eigen::VectorXd std_fit = Eigen::VectorXd::Constant(static_cast<Eigen::Index>(chosen.size()), std::nan(""));
  if (!chosen.empty()) {
    Eigen::MatrixXd A(static_cast<Eigen::Index>(nm), static_cast<Eigen::Index>(chosen.size()));
    for (std::size_t m = 0; m < nm; ++m)
      for (std::size_t k = 0; k < chosen.size(); ++k)
        A(static_cast<Eigen::Index>(m), static_cast<Eigen::Index>(k)) =
            J(static_cast<Eigen::Index>(m), chosen[k]) / sigma[m];
    const Eigen::MatrixXd F = A.transpose() * A;
    Eigen::FullPivLU<Eigen::MatrixXd> lu(F);
    if (lu.isInvertible()) {
      const Eigen::MatrixXd C = lu.inverse();
      for (std::size_t k = 0; k < chosen.size(); ++k)
        std_fit(static_cast<Eigen::Index>(k)) = std::sqrt(std::max(0.0, C(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(k))));
    }
  }
  for (std::size_t j = 0; j < np; ++j) {
    HopperCoefficientFit f;
    const auto& c = e.coefficients[j];
    f.key = c.key;
    f.start = c.start;
    f.value = best_theta[j];
    f.min = c.min;
    f.max = c.max;
    const auto it = std::find(chosen.begin(), chosen.end(), static_cast<int>(j));
    f.identifiable = it != chosen.end();
    f.std = f.identifiable ? std_fit(it - chosen.begin()) : std::nan("");
    for (std::size_t m = 0; m < nm; ++m) f.d_rate_d_coefficient.push_back(J(static_cast<Eigen::Index>(m), static_cast<Eigen::Index>(j)));
    f.independent_sigma = independent[j];
    f.step_change_sigma = step_sigma[j];
    f.step = step[j];
    f.step_rate_change_per_s = step_change[j];
    f.step_rate_change_sigma = step_change_sigma[j];
    r.coefficients.push_back(f);
  }
  hopper::HopperConfig fitted = start_cfg;
  for (std::size_t j = 0; j < np; ++j) coefficient_of(fitted, e.coefficients[j].key) = best_theta[j];
  r.particle_particle = fitted.particle_particle;
  r.particle_wall = fitted.particle_wall;
  r.wall_s = wall();
  if (r.ended_by == "converged" && r.wall_s > e.max_wall_s) r.ended_by = "max_wall_s";
  return r;
}

}  // namespace milltwin::calibrate
