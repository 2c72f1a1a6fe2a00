// Drive calibration (docs/calibration.md): the responsive twin against the drive's bursts.
#include <nlopt.h>
#include <toml++/toml.h>

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <numbers>
#include <sstream>

#include "milltwin/base/sample_stats.hpp"
#include "milltwin/calibrate/calibrate.hpp"
#include "milltwin/config/config.hpp"
#include "milltwin/replay/csv_burst.hpp"
#include "milltwin/signal/signal.hpp"
#include "milltwin/twin/twin.hpp"

namespace milltwin::calibrate {

namespace {

constexpr double kRpmPerRadS = 60.0 / (2.0 * std::numbers::pi);

std::string fmt(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.6g", v);
  return b;
}
// Seventeen significant digits: the text reads back to the same double.
std::string exact(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

// Mean, 1 ms std and their standard errors from the scatter of block means and block stds
// (blocks of `block` samples: consecutive 1 ms samples are correlated, blocks nearly not).
struct Stats {
  double mean = 0, mean_se = 0, std = 0, std_se = 0;
};
Stats block_stats(const std::vector<double>& x, std::size_t block) {
  Stats s;
  const std::size_t n = x.size();
  if (n == 0) return s;
  double m = 0;
  for (double v : x) m += v;
  m /= static_cast<double>(n);
  double q = 0;
  for (double v : x) q += (v - m) * (v - m);
  s.mean = m;
  s.std = n > 1 ? std::sqrt(q / static_cast<double>(n - 1)) : 0;
  block = std::max<std::size_t>(2, std::min(block, n / 4 > 1 ? n / 4 : 2));
  std::vector<double> bm, bs;
  for (std::size_t i = 0; i + block <= n; i += block) {
    double a = 0, b = 0;
    for (std::size_t k = i; k < i + block; ++k) a += x[k];
    a /= static_cast<double>(block);
    for (std::size_t k = i; k < i + block; ++k) b += (x[k] - a) * (x[k] - a);
    bm.push_back(a);
    bs.push_back(std::sqrt(b / static_cast<double>(block - 1)));
  }
  auto se = [](const std::vector<double>& v) -> double {
    if (v.size() < 2) return INFINITY;
    double a = 0;
    for (double e : v) a += e;
    a /= static_cast<double>(v.size());
    double q2 = 0;
    for (double e : v) q2 += (e - a) * (e - a);
    return std::sqrt(q2 / static_cast<double>(v.size() - 1) / static_cast<double>(v.size()));
  };
  s.mean_se = se(bm);
  s.std_se = se(bs);
  return s;
}

// The drive's torque–speed law from a burst, by least squares trimmed of outliers: fit, drop
// the samples whose torque lies more than 3 robust deviations (1.4826 MAD) from the line,
// refit, ten rounds. A 1 ms interval in which a jam drove the speed below the law's bound
// holds saturated torque, so its mean lies far above the line; the plain fit (dem compare's)
// lets those few samples double the slope (measured on the bundled series: -0.39 N m/rpm
// plain, -0.194 trimmed, against the generator's -0.2).
signal::TorqueSpeedLaw trimmed_law(const std::vector<double>& rpm, const std::vector<double>& torque_Nm) {
  signal::TorqueSpeedLaw law = signal::fit_torque_speed_law(rpm, torque_Nm);
  for (int round = 0; round < 10; ++round) {
    std::vector<double> res(rpm.size());
    for (std::size_t i = 0; i < rpm.size(); ++i) res[i] = torque_Nm[i] - (law.intercept_Nm + law.slope_Nm_per_rpm * rpm[i]);
    auto median = [](std::vector<double> v) {
      std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
      return v[v.size() / 2];
    };
    const double med = median(res);
    std::vector<double> dev(res.size());
    for (std::size_t i = 0; i < res.size(); ++i) dev[i] = std::abs(res[i] - med);
    const double mad = 1.4826 * median(dev);
    if (!(mad > 0)) break;
    std::vector<double> r2, t2;
    for (std::size_t i = 0; i < res.size(); ++i)
      if (std::abs(res[i] - med) < 3 * mad) {
        r2.push_back(rpm[i]);
        t2.push_back(torque_Nm[i]);
      }
    if (r2.size() < std::max<std::size_t>(3, rpm.size() / 2)) break;  // not a line with outliers: keep the last fit
    law = signal::fit_torque_speed_law(r2, t2);
  }
  return law;
}

struct Measured {
  Stats power, rpm;
  double duration_s = 0;  // the burst's length
  signal::TorqueSpeedLaw law;
};

struct Problem {
  const DriveOptions& o;
  std::vector<Measured> measured;
  std::chrono::steady_clock::time_point t0;
  int evaluations = 0, budget = 0;
  double best_chi2 = INFINITY;
  std::vector<double> best_p;
  std::vector<DriveBurstResult> best_bursts;
  std::vector<std::pair<std::vector<double>, std::vector<double>>> history;  // (p, residuals) of every evaluation
  std::vector<double> sigma;  // each target's sigma, fixed at the first evaluation
  bool wall_hit = false;
  std::string error;
  nlopt_opt opt = nullptr;

  explicit Problem(const DriveOptions& opts) : o(opts), t0(std::chrono::steady_clock::now()) {}
  double elapsed() const { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); }
  double longest_evaluation_s = 0;
  // Whether n more evaluations end within --max-wall, judged by the longest one so far (the
  // first always runs).
  bool time_for(int n) const {
    return o.max_wall_s <= 0 || evaluations == 0 || elapsed() + n * longest_evaluation_s <= o.max_wall_s;
  }

  // The mill file's overrides for burst b at parameters p. The burst's law replaces the
  // responsive impeller's linear branch (saturation and speed bound stay the config's), as
  // twin::compare does; written with 17 digits (and the slope in N m s/rad) it reads back to
  // the very doubles, so a queued `dem run` with these sets is this process's run.
  std::vector<std::string> overrides(const std::vector<double>& p, const DriveBurst& b, const Measured& m) const {
    std::vector<std::string> s = o.sets;
    if (b.load_kg > 0) s.push_back("balls.load_kg=" + fmt(b.load_kg));
    if (b.powder_mass_g) s.push_back("powder.mass_g=" + fmt(*b.powder_mass_g));
    if (o.spinup_s) s.push_back("run.spinup_s=" + fmt(*o.spinup_s));
    for (std::size_t k = 0; k < p.size(); ++k) s.push_back(o.keys[k].key + "=" + fmt(p[k]));
    s.push_back("impeller.torque_law.intercept_Nm=" + exact(m.law.intercept_Nm));
    s.push_back("impeller.torque_law.slope_Nm_s_per_rad=" + exact(m.law.slope_Nm_per_rpm * kRpmPerRadS));
    return s;
  }

  static std::string cache_path(const twin::MillConfig& c) {
    const char* xdg = std::getenv("XDG_CACHE_HOME");
    const char* home = std::getenv("HOME");
    const std::filesystem::path dir =
        xdg && *xdg ? std::filesystem::path(xdg) / "milltwin" : std::filesystem::path(home ? home : "/tmp") / ".cache/milltwin";
    std::error_code ec;
    std::filesystem::create_directories(dir, ec);
    char name[64];
    std::snprintf(name, sizeof name, "settled-%016llx.txt", static_cast<unsigned long long>(c.settle_fingerprint()));
    return (dir / name).string();
  }

  // Weighted residuals (twin - measured) / sigma, three per burst (mean power, 1 ms std,
  // mean speed). Each burst's twin is an ensemble of o.seeds fill seeds, the same seeds at
  // every evaluation (common random numbers), driven by the burst's trimmed law: run here
  // (twin::run_ensemble, burst by burst) or, with o.run_twins, every burst's seeds at once as
  // queued jobs.
  std::vector<double> residuals(const std::vector<double>& p, std::vector<DriveBurstResult>* out = nullptr) {
    std::vector<double> r;
    std::vector<DriveBurstResult> rows;
    const double started = elapsed();
    ++evaluations;
    const std::size_t nb = o.bursts.size();
    const int seeds = std::max(1, o.seeds);
    std::vector<twin::MillConfig> configs;
    std::vector<std::vector<std::string>> sets_of;
    for (std::size_t i = 0; i < nb; ++i) {
      sets_of.push_back(overrides(p, o.bursts[i], measured[i]));
      auto c = twin::load_config(o.config, sets_of.back());
      if (!c) {
        error = c.error();
        return {};
      }
      configs.push_back(std::move(c).value());
    }
    std::vector<std::vector<DriveTwinSeries>> series(nb);  // per burst, per seed
    if (o.run_twins) {
      std::vector<DriveTwinJob> jobs;
      for (std::size_t i = 0; i < nb; ++i)
        for (int k = 0; k < seeds; ++k) {
          DriveTwinJob j;
          j.config = o.config;
          j.sets = sets_of[i];
          const std::uint64_t seed = configs[i].seed + static_cast<std::uint64_t>(k);  // as run_ensemble numbers them
          j.sets.push_back("fill.seed=" + std::to_string(seed));
          j.measuring_s = o.measuring_s;
          j.restart_cache = o.restart_cache;
          j.label = std::filesystem::path(o.bursts[i].file).filename().string() + " fill.seed=" + std::to_string(seed);
          jobs.push_back(std::move(j));
        }
      auto got = o.run_twins(jobs);
      if (!got) {
        error = got.error();
        return {};
      }
      if (got->size() != jobs.size()) {
        error = "the run queue returned " + std::to_string(got->size()) + " results for " + std::to_string(jobs.size()) + " jobs";
        return {};
      }
      for (std::size_t i = 0; i < nb; ++i)
        for (int k = 0; k < seeds; ++k) series[i].push_back(std::move((*got)[i * static_cast<std::size_t>(seeds) + static_cast<std::size_t>(k)]));
    } else {
      for (std::size_t i = 0; i < nb; ++i) {
        twin::EnsembleOptions eo;
        eo.seeds = seeds;
        eo.run.threads = o.threads;
        eo.run.measuring_s = o.measuring_s;
        eo.run.stop = o.stop;
        if (o.restart_cache) eo.restart_path_for = [](const twin::MillConfig& sc) { return cache_path(sc); };
        if (o.progress) {
          const double per_burst = 1.0 / static_cast<double>(nb);
          eo.progress = [&, i, per_burst](int done, int wanted, int, double frac) {
            const double within = (static_cast<double>(done) + frac * std::max(1, wanted - done)) / std::max(1, wanted);
            o.progress(evaluations - 1, budget, best_chi2, elapsed(), (static_cast<double>(i) + within) * per_burst);
          };
        }
        auto e = twin::run_ensemble(configs[i], eo);
        if (!e) {
          error = e.error();
          return {};
        }
        for (const twin::RunResult& run : e->runs) {
          const auto body = static_cast<std::size_t>(run.driven_body);
          DriveTwinSeries ts;
          for (const auto& smp : run.series) {
            ts.motor_power_W.push_back(body < smp.motor_power_W.size() ? smp.motor_power_W[body] : 0.0);
            ts.speed_rad_s.push_back(smp.speed_rad_s[body]);
          }
          series[i].push_back(std::move(ts));
        }
      }
    }
    for (std::size_t i = 0; i < nb; ++i) {
      const DriveBurst& b = o.bursts[i];
      const Measured& m = measured[i];
      const twin::MillConfig* c = &configs[i];
      // The twin's motor power T·w per 1 ms (its own book: what the drive measures) and its
      // speed, pooled over the seeds; a reduced twin's figures scaled back (speed x s, power / s^3).
      const double s = c->length_scale;
      std::vector<double> pw, rpm, seed_mean, seed_std, seed_rpm;
      for (const DriveTwinSeries& run : series[i]) {
        std::vector<double> spw, srpm;
        for (std::size_t t = 0; t < run.motor_power_W.size() && t < run.speed_rad_s.size(); ++t) {
          spw.push_back(run.motor_power_W[t] / (s * s * s));
          srpm.push_back(run.speed_rad_s[t] * kRpmPerRadS * s);
        }
        seed_mean.push_back(sample_mean(spw));
        seed_std.push_back(sample_std(spw));
        seed_rpm.push_back(sample_mean(srpm));
        pw.insert(pw.end(), spw.begin(), spw.end());
        rpm.insert(rpm.end(), srpm.begin(), srpm.end());
      }
      const Stats tp = block_stats(pw, 50), tr = block_stats(rpm, 50);
      const double no_load = o.no_load_power_W.value_or(0.0);
      DriveBurstResult row{b.file, b.load_kg, {m.power.mean - no_load, m.power.mean_se, tp.mean, tp.mean_se},
                           {m.power.std, m.power.std_se, tp.std, tp.std_se},
                           {m.rpm.mean, m.rpm.mean_se, tr.mean, tr.mean_se},
                           m.law.slope_Nm_per_rpm, m.law.intercept_Nm};
      const std::size_t k = series[i].size();
      if (k >= 2) {
        // Seed-to-seed scatter: the twin's standard errors, and what one burst of the
        // measured length scatters by (rare jams make a burst's own block errors optimistic).
        const double to_burst = std::sqrt(o.measuring_s / std::max(m.duration_s, 1e-9));
        const double rk = std::sqrt(static_cast<double>(k));
        Target* t3[] = {&row.power_mean_W, &row.power_std_W, &row.rpm_mean};
        const std::vector<double>* sv[] = {&seed_mean, &seed_std, &seed_rpm};
        for (int j = 0; j < 3; ++j) {
          const double sd = sample_std(*sv[j]);
          t3[j]->twin_se = sd / rk;
          t3[j]->measured_se = std::max(t3[j]->measured_se, sd * to_burst);
        }
      }
      for (const Target* t : {&row.power_mean_W, &row.power_std_W, &row.rpm_mean}) {
        const double se = std::sqrt(t->measured_se * t->measured_se + t->twin_se * t->twin_se);
        r.push_back(t->twin - t->measured);
        if (sigma.size() < 3 * o.bursts.size()) sigma.push_back(std::max(se, 1e-9));
      }
      rows.push_back(row);
    }
    longest_evaluation_s = std::max(longest_evaluation_s, elapsed() - started);
    for (std::size_t j = 0; j < r.size(); ++j) r[j] /= sigma[j];
    double chi2 = 0;
    for (double v : r) chi2 += v * v;
    history.emplace_back(p, r);
    if (chi2 < best_chi2) {
      best_chi2 = chi2;
      best_p = p;
      best_bursts = rows;
    }
    if (out) *out = rows;
    if (o.progress) o.progress(evaluations, budget, best_chi2, elapsed(), 0.0);
    return r;
  }
};

double objective(unsigned n, const double* x, double* grad, void* data) {
  (void)grad;
  auto* pr = static_cast<Problem*>(data);
  // the search stops while the uncertainty probes still fit in --max-wall
  if (pr->o.max_wall_s > 0 && !pr->time_for(1 + 2 * static_cast<int>(n))) {
    pr->wall_hit = true;
    nlopt_force_stop(pr->opt);
    return pr->best_chi2;
  }
  std::vector<double> p(n);
  for (unsigned k = 0; k < n; ++k) p[k] = pr->o.keys[k].lo + x[k] * (pr->o.keys[k].hi - pr->o.keys[k].lo);
  const auto r = pr->residuals(p);
  if (!pr->error.empty()) {
    nlopt_force_stop(pr->opt);
    return HUGE_VAL;
  }
  double chi2 = 0;
  for (double v : r) chi2 += v * v;
  return chi2;
}

const toml::node* find_key(const toml::table& t, const std::string& key) { return t.at_path(key).node(); }

}  // namespace

Result<FitKey> parse_fit_key(const std::string& spec, const std::string& config_path) {
  FitKey k;
  const auto eq = spec.find('=');
  k.key = spec.substr(0, eq);
  if (k.key.empty()) return dem::Error{"--fit " + spec + ": expected KEY or KEY=LO:HI"};
  if (eq != std::string::npos) {
    const std::string range = spec.substr(eq + 1);
    const auto colon = range.find(':');
    char* end = nullptr;
    if (colon == std::string::npos) return dem::Error{"--fit " + spec + ": expected KEY=LO:HI"};
    const std::string a = range.substr(0, colon), b = range.substr(colon + 1);
    k.lo = std::strtod(a.c_str(), &end);
    const bool ok_a = !a.empty() && end && *end == '\0';
    k.hi = std::strtod(b.c_str(), &end);
    const bool ok_b = !b.empty() && end && *end == '\0';
    if (!ok_a || !ok_b || !std::isfinite(k.lo) || !std::isfinite(k.hi) || !(k.lo < k.hi))
      return dem::Error{"--fit " + spec + ": LO:HI must be two numbers with LO < HI"};
  } else {
    auto t = config::parse_file(config_path);
    if (!t) return dem::Error{t.error()};
    const toml::node* n = find_key(*t, k.key);
    const auto v = n ? n->value<double>() : std::nullopt;
    if (!v || !(*v > 0))
      return dem::Error{"--fit " + spec + ": " + config_path + " has no positive numeric " + k.key +
                        " to take a default range from; give KEY=LO:HI"};
    k.lo = *v / 2;
    k.hi = *v * 2;
  }
  // the key must be a numeric key the mill file accepts at both bounds
  for (double v : {k.lo, k.hi}) {
    auto c = twin::load_config(config_path, {k.key + "=" + fmt(v)});
    if (!c) return dem::Error{"--fit " + spec + ": " + c.error()};
  }
  return k;
}

std::optional<double> batch_load_kg(const std::string& burst_path, std::optional<double>* powder_mass_g) {
  const auto p = std::filesystem::path(burst_path).parent_path() / "batch.toml";
  if (!std::filesystem::exists(p)) return std::nullopt;
  try {
    const toml::table t = toml::parse_file(p.string());
    if (powder_mass_g) *powder_mass_g = t.at_path("batch.powder_mass_g").value<double>();
    return t.at_path("batch.ball_load_kg").value<double>();
  } catch (const toml::parse_error&) {
    return std::nullopt;
  }
}

Result<DriveFit> fit_drive(const DriveOptions& o) {
  if (o.keys.empty()) return dem::Error{"give at least one --fit KEY"};
  if (o.bursts.empty()) return dem::Error{"give at least one burst"};
  {
    auto c = twin::load_config(o.config, o.sets);
    if (!c) return dem::Error{c.error()};
    if (c->drive != twin::Drive::responsive)
      return dem::Error{o.config + ": impeller.drive must be \"responsive\" (the drive's law turns the twin)"};
  }
  Problem pr(o);
  for (const auto& b : o.bursts) {
    replay::Burst burst;
    if (!b.t_s.empty()) {  // held in memory (the daemon's burst)
      if (b.rpm.size() != b.t_s.size() || b.torque_Nm.size() != b.t_s.size() || b.power_W.size() != b.t_s.size())
        return dem::Error{b.file + ": the burst's time, speed, torque and power rows differ in number"};
      burst.t_s = b.t_s;
      burst.rpm = b.rpm;
      burst.torque_Nm = b.torque_Nm;
      burst.power_W = b.power_W;
    } else {
      try {
        burst = replay::read_csv_burst(b.file);
      } catch (const std::exception& e) {
        return dem::Error{e.what()};
      }
    }
    if (burst.t_s.size() < 3) return dem::Error{b.file + ": too few samples to fit a torque-speed law"};
    pr.measured.push_back({block_stats(burst.power_W, 100), block_stats(burst.rpm, 100),
                           burst.t_s.back() - burst.t_s.front() + (burst.t_s[1] - burst.t_s[0]),
                           trimmed_law(burst.rpm, burst.torque_Nm)});
  }
  const std::size_t np = o.keys.size();
  pr.budget = o.max_evaluations + 2 * static_cast<int>(np) + 1;
  DriveFit fit;
  fit.keys = o.keys;
  fit.no_load_subtracted = o.no_load_power_W.has_value();

  nlopt_opt opt = nlopt_create(NLOPT_LN_SBPLX, static_cast<unsigned>(np));
  struct Free {
    nlopt_opt o;
    ~Free() { nlopt_destroy(o); }
  } free_opt{opt};
  pr.opt = opt;
  const std::vector<double> zero(np, 0.0), one(np, 1.0), step(np, 0.25);
  nlopt_set_lower_bounds(opt, zero.data());
  nlopt_set_upper_bounds(opt, one.data());
  nlopt_set_min_objective(opt, objective, &pr);
  nlopt_set_xtol_abs1(opt, o.xtol_rel);  // in units of each key's range
  nlopt_set_maxeval(opt, o.max_evaluations);
  nlopt_set_initial_step(opt, step.data());
  std::vector<double> x(np, 0.5);
  if (!o.start.empty()) {  // a warm start, in units of each key's range
    if (o.start.size() != np) return dem::Error{"give one start value per fitted key"};
    for (std::size_t k = 0; k < np; ++k) {
      if (!std::isfinite(o.start[k]) || o.start[k] < o.keys[k].lo || o.start[k] > o.keys[k].hi)
        return dem::Error{o.keys[k].key + ": the start " + fmt(o.start[k]) + " lies outside its range " + fmt(o.keys[k].lo) +
                          ":" + fmt(o.keys[k].hi)};
      x[k] = (o.start[k] - o.keys[k].lo) / (o.keys[k].hi - o.keys[k].lo);
    }
  }
  double f = 0;
  const nlopt_result rc = nlopt_optimize(opt, x.data(), &f);
  if (!pr.error.empty()) return dem::Error{pr.error};
  if (rc < 0 && rc != NLOPT_ROUNDOFF_LIMITED && rc != NLOPT_FORCED_STOP)
    return dem::Error{std::string("optimiser: ") + nlopt_result_to_string(rc)};
  if (pr.best_p.empty()) return dem::Error{"--max-wall: no evaluation finished in the time given"};
  const std::vector<double> best = pr.best_p;
  fit.bursts = pr.best_bursts;
  fit.chi2 = pr.best_chi2;
  fit.dof = static_cast<int>(3 * o.bursts.size()) - static_cast<int>(np);
  fit.stopped_by_wall = pr.wall_hit;

  // Uncertainties: the Jacobian of the weighted residuals. A chaotic twin's figures scatter
  // from one parameter value to the next, so a two-point difference would be mostly that
  // scatter; instead each residual is regressed linearly on the parameters over every
  // evaluation (the optimiser's and two probes at ±25 % of each range), and J is the slopes.
  std::vector<Fitted> out(np);
  for (std::size_t k = 0; k < np; ++k) out[k] = {best[k], NAN};
  const bool time_left = pr.time_for(2 * static_cast<int>(np));
  if (time_left) {
    const std::size_t nr = 3 * o.bursts.size();
    for (std::size_t k = 0; k < np; ++k) {
      const double h = 0.25 * (o.keys[k].hi - o.keys[k].lo);
      std::vector<double> a = best, b = best;
      a[k] = std::min(best[k] + h, o.keys[k].hi);
      b[k] = std::max(best[k] - h, o.keys[k].lo);
      pr.residuals(a);
      pr.residuals(b);
      if (!pr.error.empty()) return dem::Error{pr.error};
    }
    const auto m = static_cast<Eigen::Index>(pr.history.size());
    Eigen::MatrixXd X(m, static_cast<Eigen::Index>(np + 1)), R(m, static_cast<Eigen::Index>(nr));
    for (Eigen::Index i = 0; i < m; ++i) {
      X(i, 0) = 1.0;
      for (std::size_t k = 0; k < np; ++k) X(i, static_cast<Eigen::Index>(k + 1)) = pr.history[static_cast<std::size_t>(i)].first[k] - best[k];
      for (std::size_t j = 0; j < nr; ++j) R(i, static_cast<Eigen::Index>(j)) = pr.history[static_cast<std::size_t>(i)].second[j];
    }
    const Eigen::MatrixXd coef = X.colPivHouseholderQr().solve(R);  // (np+1) x nr
    const bool ok = m > static_cast<Eigen::Index>(np + 1);
    const Eigen::MatrixXd J = coef.bottomRows(static_cast<Eigen::Index>(np)).transpose();  // nr x np
    Eigen::FullPivLU<Eigen::MatrixXd> lu(J.transpose() * J);
    if (ok && lu.isInvertible()) {
      const double scale = fit.dof > 0 ? std::max(1.0, fit.chi2 / fit.dof) : 1.0;
      const Eigen::MatrixXd cov = scale * lu.inverse();
      for (std::size_t k = 0; k < np; ++k)
        out[k].sigma = std::sqrt(std::max(0.0, cov(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(k))));
      if (scale > 1) fit.notes.push_back("sigmas scaled by sqrt(chi2/dof) = " + fmt(std::sqrt(scale)));
    } else {
      fit.notes.push_back("the bursts do not determine the keys (singular Jacobian): no sigmas");
    }
  } else {
    fit.notes.push_back("--max-wall leaves no time for the uncertainty probes: the best point so far, no uncertainties");
  }
  fit.fitted = out;
  {
    double lo = INFINITY, hi = -INFINITY;
    for (const auto& h : pr.history) {
      double c = 0;
      for (double v : h.second) c += v * v;
      lo = std::min(lo, c);
      hi = std::max(hi, c);
    }
    fit.chi2_span = pr.history.empty() ? 0.0 : hi - lo;
  }
  if (pr.wall_hit) fit.notes.push_back("--max-wall reached before the stop rule: the best point so far");
  for (std::size_t k = 0; k < np; ++k) {
    const double tol = 1e-3 * (o.keys[k].hi - o.keys[k].lo);
    if (best[k] - o.keys[k].lo < tol || o.keys[k].hi - best[k] < tol)
      fit.notes.push_back(o.keys[k].key + " ended on a bound: widen its range");
  }
  if (!fit.no_load_subtracted)
    fit.notes.push_back("no no-load power given: the measured power includes the drive's own losses");
  fit.evaluations = pr.evaluations;
  fit.seeds = std::max(1, o.seeds);
  fit.wall_s = pr.elapsed();
  return fit;
}

std::vector<std::string> fitted_sets(const DriveOptions& o, const DriveFit& f) {
  std::vector<std::string> sets = o.sets;
  for (std::size_t k = 0; k < f.keys.size(); ++k) sets.push_back(f.keys[k].key + "=" + fmt(f.fitted[k].value));
  return sets;
}

Result<std::string> calibrated_mill_toml(const DriveOptions& o, const DriveFit& f) {
  // the mill file with the run's --sets and then the fitted values applied, as the twin read them
  auto t = config::parse_file(o.config);
  if (!t) return dem::Error{t.error()};
  if (auto applied = config::apply_overrides(*t, fitted_sets(o, f)); !applied) return dem::Error{applied.error()};
  std::ostringstream out;
  out << "# Calibrated by `milltwin calibrate drive` from " << o.config << " against " << o.bursts.size()
      << " burst(s):\n";
  for (std::size_t k = 0; k < f.keys.size(); ++k)
    out << "#   " << f.keys[k].key << " = " << fmt(f.fitted[k].value) << " +- " << fmt(f.fitted[k].sigma) << "\n";
  out << "# chi2 " << fmt(f.chi2) << " for " << f.dof << " degrees of freedom. (The original file's comments are not kept.)\n\n";
  out << *t << "\n";
  // the result must load as a mill file
  auto check = twin::parse_config("(calibrated)", out.str());
  if (!check) return dem::Error{"the calibrated file does not load: " + check.error()};
  return out.str();
}

std::string drive_toml_fragment(const DriveFit& f) {
  std::string s;
  for (std::size_t k = 0; k < f.keys.size(); ++k)
    s += f.keys[k].key + " = " + fmt(f.fitted[k].value) + "  # ± " + fmt(f.fitted[k].sigma) +
         " (milltwin calibrate drive)\n";
  return s;
}

std::string drive_svg(const DriveFit& f) {
  const double W = 640, H = 400, ml = 70, mr = 20, mt = 50, mb = 50;
  double lmax = 0, pmax = 0;
  for (const auto& b : f.bursts) {
    lmax = std::max(lmax, b.load_kg);
    pmax = std::max({pmax, b.power_mean_W.measured + b.power_std_W.measured, b.power_mean_W.twin + b.power_std_W.twin});
  }
  lmax = lmax > 0 ? lmax * 1.15 : 1;
  pmax = pmax > 0 ? pmax * 1.1 : 1;
  auto X = [&](double l) { return ml + (W - ml - mr) * l / lmax; };
  auto Y = [&](double p) { return H - mb - (H - mt - mb) * std::max(0.0, p) / pmax; };
  char b[512];
  std::string s = "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"640\" height=\"400\" font-family=\"sans-serif\" "
                  "font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  std::string title = "drive calibration:";
  for (std::size_t k = 0; k < f.keys.size(); ++k)
  {
    char v[96];
    std::snprintf(v, sizeof v, " %s = %.4g ± %.2g", f.keys[k].key.c_str(), f.fitted[k].value, f.fitted[k].sigma);
    title += v;
  }
  s += "<text x=\"70\" y=\"18\">" + title + "</text>\n<text x=\"70\" y=\"34\">power (mean ± 1 ms std) against the ball load" +
       std::string(f.no_load_subtracted ? ", no-load power subtracted" : ", including the drive's losses") + "</text>\n";
  std::snprintf(b, sizeof b, "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"black\"/>\n", ml, H - mb, W - mr, H - mb);
  s += b;
  std::snprintf(b, sizeof b, "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"black\"/>\n", ml, mt, ml, H - mb);
  s += b;
  const double lstep = lmax > 1.5 ? 0.5 : 0.2;
  for (double l = 0; l <= lmax; l += lstep) {
    std::snprintf(b, sizeof b, "<text x=\"%.1f\" y=\"%.1f\" text-anchor=\"middle\">%g</text>\n", X(l), H - mb + 16, l);
    s += b;
  }
  const double pstep = std::pow(10.0, std::floor(std::log10(pmax))) * (pmax / std::pow(10.0, std::floor(std::log10(pmax))) > 4 ? 1 : 0.5);
  for (double p = 0; p <= pmax; p += pstep) {
    std::snprintf(b, sizeof b,
                  "<text x=\"%.1f\" y=\"%.1f\" text-anchor=\"end\">%g</text><line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" "
                  "y2=\"%.1f\" stroke=\"#eee\"/>\n",
                  ml - 6, Y(p) + 4, p, ml, Y(p), W - mr, Y(p));
    s += b;
  }
  std::snprintf(b, sizeof b, "<text x=\"%.1f\" y=\"%.1f\" text-anchor=\"middle\">ball load (kg)</text>\n", (W + ml) / 2, H - 12);
  s += b;
  std::snprintf(b, sizeof b,
                "<text transform=\"translate(16,%.1f) rotate(-90)\" text-anchor=\"middle\">motor power (W)</text>\n",
                (H - mb + mt) / 2);
  s += b;
  for (const auto& r : f.bursts) {
    const double xm = X(r.load_kg) - 5, xt = X(r.load_kg) + 5;
    std::snprintf(b, sizeof b,
                  "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"#1f77b4\"/><circle cx=\"%.1f\" cy=\"%.1f\" "
                  "r=\"4\" fill=\"#1f77b4\"/>\n",
                  xm, Y(r.power_mean_W.measured - r.power_std_W.measured), xm, Y(r.power_mean_W.measured + r.power_std_W.measured),
                  xm, Y(r.power_mean_W.measured));
    s += b;
    std::snprintf(b, sizeof b,
                  "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"#d62728\"/><rect x=\"%.1f\" y=\"%.1f\" "
                  "width=\"8\" height=\"8\" fill=\"#d62728\"/>\n",
                  xt, Y(r.power_mean_W.twin - r.power_std_W.twin), xt, Y(r.power_mean_W.twin + r.power_std_W.twin), xt - 4,
                  Y(r.power_mean_W.twin) - 4);
    s += b;
  }
  s += "<circle cx=\"445\" cy=\"62\" r=\"4\" fill=\"#1f77b4\"/><text x=\"455\" y=\"66\">measured</text>\n"
       "<rect x=\"441\" y=\"76\" width=\"8\" height=\"8\" fill=\"#d62728\"/><text x=\"455\" y=\"84\">calibrated twin</text>\n</svg>\n";
  return s;
}

}  // namespace milltwin::calibrate
