// Ensembles of fill seeds: independent twin runs of fill.seed, fill.seed + 1, ..., run in
// parallel (each on its share of the threads), pooled into a mean with its standard error.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <exception>
#include <mutex>
#include <span>
#include <stop_token>
#include <thread>

#include "milltwin/twin/twin.hpp"

namespace milltwin::twin {

EnsembleStat pool_windows(std::span<const RunResult> runs, double Window::*field, const MeanStd RunResult::*run_mean) {
  EnsembleStat s;
  std::vector<double> x;
  for (const RunResult& r : runs) {
    s.per_seed.push_back((r.*run_mean).mean);
    for (const Window& w : r.windows) x.push_back(w.*field);
  }
  if (x.empty()) return s;
  double m = 0;
  for (double v : x) m += v;
  m /= static_cast<double>(x.size());
  s.mean = m;
  s.windows = static_cast<int>(x.size());
  if (x.size() > 1) {
    double ss = 0;
    for (double v : x) ss += (v - m) * (v - m);
    s.sem = std::sqrt(ss / static_cast<double>(x.size() - 1)) / std::sqrt(static_cast<double>(x.size()));
  }
  return s;
}


bool close_ensemble_batch(EnsembleResult& out, const EnsembleOptions& o, int& wanted, int planned_max, int threads,
                          bool wall_out) {
  // With a target: at least two seeds (a between-seed error needs two), and the ensemble is
  // the shortest run of seeds, in seed order, that meets it, whatever the batches were (a
  // batch's later seeds are dropped), so that the figures do not depend on the threads.
  const int fewest = o.target_sem > 0 ? std::min(std::max(o.seeds, 2), planned_max) : 0;
  const auto meets = [&](std::span<const RunResult> runs) {  // the first seeds, not a copy of them
    const EnsembleStat t = o.target_screened ? pool_windows(runs, &Window::screened_W, &RunResult::screened_W)
                                             : pool_windows(runs, &Window::dissipated_W, &RunResult::dissipated_W);
    return t.mean > 0 && t.relative_quoted_sem() <= o.target_sem;
  };
  if (o.target_sem > 0)
    for (std::size_t n = static_cast<std::size_t>(fewest); n < out.runs.size(); ++n)
      if (meets(std::span<const RunResult>(out.runs).first(n))) {
        out.runs.resize(n);
        if (out.seed_values.size() > n) out.seed_values.resize(n);
        out.seeds = static_cast<int>(n);
        break;
      }
  out.dissipated_W = pool_windows(out.runs, &Window::dissipated_W, &RunResult::dissipated_W);
  out.screened_W = pool_windows(out.runs, &Window::screened_W, &RunResult::screened_W);
  out.motor_power_W = pool_windows(out.runs, &Window::motor_power_W, &RunResult::motor_power_W);
  out.plastic_W = pool_windows(out.runs, &Window::plastic_W, &RunResult::plastic_W);
  out.target_screened = o.target_screened;
  const EnsembleStat& target = o.target_screened ? out.screened_W : out.dissipated_W;
  out.converged =
      o.target_sem > 0 && out.seeds >= fewest && target.mean > 0 && target.relative_quoted_sem() <= o.target_sem;
  if (o.target_sem <= 0) out.ended_by = out.seeds < wanted ? "max_wall" : "seeds";
  else if (out.converged) out.ended_by = "target_sem";
  else if (out.seeds >= planned_max) out.ended_by = "max_seeds";
  else if (wall_out) out.ended_by = "max_wall";
  else {
    wanted = std::min(planned_max, out.seeds + threads);
    return false;
  }
  return true;
}

double EnsembleStat::relative_sem() const { return mean != 0 ? sem / std::abs(mean) : 0.0; }
double EnsembleStat::seed_sem() const {
  const std::size_t n = per_seed.size();
  if (n < 2) return 0.0;
  double m = 0;
  for (double v : per_seed) m += v;
  m /= static_cast<double>(n);
  double ss = 0;
  for (double v : per_seed) ss += (v - m) * (v - m);
  return std::sqrt(ss / static_cast<double>(n - 1)) / std::sqrt(static_cast<double>(n));
}
double EnsembleStat::quoted_sem() const { return std::max(sem, seed_sem()); }
bool EnsembleStat::quoted_sem_is_seeds() const { return seed_sem() > sem; }
double EnsembleStat::relative_quoted_sem() const { return mean != 0 ? quoted_sem() / std::abs(mean) : 0.0; }

Result<EnsembleResult> run_ensemble(const MillConfig& c, const EnsembleOptions& o) {
  if (o.seeds < 1) return dem::Error{"--seeds must be >= 1"};
  if (o.max_seeds < 1) return dem::Error{"--max-seeds must be >= 1"};
  if (!(o.target_sem >= 0) || !std::isfinite(o.target_sem)) return dem::Error{"--target-sem must be >= 0"};
  if (!(o.max_wall_s >= 0) || !std::isfinite(o.max_wall_s)) return dem::Error{"--max-wall must be >= 0"};
  const int hw = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const int threads = o.run.threads > 0 ? o.run.threads : hw;
  const int planned_max = o.target_sem > 0 ? std::max(o.seeds, o.max_seeds) : o.seeds;
  EnsembleResult out;
  out.target_sem = o.target_sem;
  const auto wall0 = std::chrono::steady_clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count(); };
  // with a target, the first batch fills the threads
  int wanted = o.target_sem > 0 ? std::max(o.seeds, std::min(threads, planned_max)) : o.seeds;
  while (true) {
    // the next batch: as many seeds as threads, up to the number wanted
    const int first = static_cast<int>(out.runs.size());
    const int batch = std::min(wanted - first, threads);
    if (batch > 0) {
      const int per_seed_threads = std::max(1, threads / batch);
      std::vector<Result<RunResult>> results(static_cast<std::size_t>(batch), dem::Error{"not run"});
      std::vector<std::exception_ptr> errors(static_cast<std::size_t>(batch));
      std::vector<double> done(static_cast<std::size_t>(batch), 0.0), total(static_cast<std::size_t>(batch), 0.0);
      // Stops the batch's seeds: when one of them fails, or when the caller's token asks.
      std::stop_source seeds_stop;
      const std::stop_callback forward(o.run.stop, [&seeds_stop] { seeds_stop.request_stop(); });
      std::mutex mu;
      auto one = [&](int k) {
        const auto ks = static_cast<std::size_t>(k);
        try {
          MillConfig sc = c;
          sc.seed = c.seed + static_cast<std::uint64_t>(first + k);
          RunOptions ro = o.run;
          ro.threads = per_seed_threads;
          ro.restart_path = o.restart_path_for ? o.restart_path_for(sc) : std::string();
          ro.out_dir.clear();         // snapshots and event logs are one run's, not an ensemble's
          ro.event_log_path.clear();
          ro.stop = seeds_stop.get_token();
          ro.progress = [&, ks](double t, double tot) {
            std::lock_guard<std::mutex> lock(mu);
            done[ks] = t;
            total[ks] = tot;
            if (o.progress) {
              double d = 0, T = 0;
              for (std::size_t i = 0; i < done.size(); ++i) {
                d += done[i];
                T += total[i] > 0 ? total[i] : tot;
              }
              o.progress(first, std::max(wanted, first + batch), planned_max, T > 0 ? d / T : 0.0);
            }
            if (o.run.progress) o.run.progress(t, tot);
          };
          results[ks] = run(sc, ro);
        } catch (...) {
          errors[ks] = std::current_exception();
          seeds_stop.request_stop();  // the batch's other seeds stop at their next millisecond
        }
      };
      std::vector<std::thread> pool;
      for (int k = 1; k < batch; ++k) pool.emplace_back(one, k);
      one(0);
      for (auto& t : pool) t.join();
      for (auto& e : errors)
        if (e) std::rethrow_exception(e);
      for (int k = 0; k < batch; ++k) {
        auto& r = results[static_cast<std::size_t>(k)];
        if (!r) return dem::Error{"fill.seed " + std::to_string(c.seed + static_cast<std::uint64_t>(first + k)) + ": " +
                                  r.error()};
        out.seed_values.push_back(c.seed + static_cast<std::uint64_t>(first + k));
        out.runs.push_back(std::move(r).value());
      }
    }
    out.seeds = static_cast<int>(out.runs.size());
    const bool wall_out = o.max_wall_s > 0 && elapsed() >= o.max_wall_s;
    if (out.seeds < wanted && !wall_out) continue;  // the next batch of the seeds wanted
    if (close_ensemble_batch(out, o, wanted, planned_max, threads, wall_out)) break;
  }
  out.wall_s = elapsed();
  return out;
}

}  // namespace milltwin::twin
