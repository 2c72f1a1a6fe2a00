// The convergence of an ensemble's E_d: its running mean and standard error over the
// windows (seed after seed) and over the seeds, as CSV and SVG (docs/twins.md).
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "milltwin/plot/plot.hpp"
#include "milltwin/twin/twin.hpp"

namespace milltwin::twin {

namespace {

// Running mean and standard error of the mean (sample std / sqrt(n)) of a sequence, by
// Welford's update; sem is NaN for n = 1 (no spread yet).
struct Running {
  int n = 0;
  double mean = 0, m2 = 0;
  void add(double v) {
    ++n;
    const double d = v - mean;
    mean += d / n;
    m2 += d * (v - mean);
  }
  double sem() const { return n > 1 ? std::sqrt(m2 / (n - 1) / n) : std::nan(""); }
};

plot::Series band(const std::string& label, const std::string& colour) {
  return {label, plot::Style::band, {}, {}, {}, colour, 1.0, false, 0.25};
}

}  // namespace

Result<std::vector<std::string>> write_convergence(const EnsembleResult& e, const std::string& dir) {
  if (e.runs.empty()) return dem::Error{"write_convergence: the ensemble has no runs"};
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return dem::Error{dir + ": " + ec.message()};
  std::vector<std::string> files;

  // over the windows, seed after seed: x = measured time so far
  Running w;
  double t_so_far = 0;
  plot::Series wl{"running mean over the windows", plot::Style::line, {}, {}, {}, "#d55e00", 2.0, false, 1.0};
  plot::Series wb = band("± standard error (windows' std / √windows)", "#d55e00");
  plot::Series wp{"window means", plot::Style::points, {}, {}, {}, "#999999", 2.0, false, 0.8};
  std::string csv = "seed,window,t0_s,t1_s,dissipated_W,running_mean_W,running_sem_W\n";
  double per_seed_s = 0;
  for (std::size_t s = 0; s < e.runs.size(); ++s) {
    const RunResult& r = e.runs[s];
    double seed_s = 0;
    for (std::size_t k = 0; k < r.windows.size(); ++k) {
      const Window& win = r.windows[k];
      w.add(win.dissipated_W);
      t_so_far += win.t1_s - win.t0_s;
      seed_s += win.t1_s - win.t0_s;
      wl.x.push_back(t_so_far);
      wl.y.push_back(w.mean);
      wp.x.push_back(t_so_far);
      wp.y.push_back(win.dissipated_W);
      if (w.n > 1) {
        wb.x.push_back(t_so_far);
        wb.y.push_back(w.mean - w.sem());
        wb.y_high.push_back(w.mean + w.sem());
      }
      char row[256];
      std::snprintf(row, sizeof row, "%llu,%zu,%.9g,%.9g,%.9g,%.9g,%.9g\n",
                    static_cast<unsigned long long>(s < e.seed_values.size() ? e.seed_values[s] : s), k, win.t0_s,
                    win.t1_s, win.dissipated_W, w.mean, w.sem());
      csv += row;
    }
    per_seed_s = seed_s;
  }
  {
    const std::string path = dir + "/convergence.csv";
    std::ofstream f(path, std::ios::trunc);
    f << csv;
    if (!f) return dem::Error{path + ": cannot write"};
    files.push_back(path);
  }

  // over the seeds: each seed's mean, the running mean of the seed means and its standard
  // error from their spread (which counts the windows of one seed as the correlated lot
  // they are)
  Running sd;
  plot::Series sl{"running mean over the seeds", plot::Style::line, {}, {}, {}, "#0072b2", 2.0, false, 1.0};
  // error bars: one vertical segment per seed count (a band needs two seeds' worth of x)
  plot::Series sb{"± standard error (seed means' std / √seeds)", plot::Style::line, {}, {}, {}, "#0072b2", 1.2,
                  false, 0.7};
  plot::Series sp{"each seed's mean", plot::Style::points, {}, {}, {}, "#000000", 3.0, false, 1.0};
  for (std::size_t s = 0; s < e.runs.size(); ++s) {
    const double v = e.runs[s].dissipated_W.mean;
    sd.add(v);
    const double x = static_cast<double>(s + 1);
    sl.x.push_back(x);
    sl.y.push_back(sd.mean);
    sp.x.push_back(x);
    sp.y.push_back(v);
    if (sd.n > 1) {
      sb.x.insert(sb.x.end(), {x, x, x});
      sb.y.insert(sb.y.end(), {sd.mean - sd.sem(), sd.mean + sd.sem(), std::nan("")});
    }
  }

  plot::Panel p;
  p.title = "E_d over the windows, seed after seed";
  p.x.label = "measured time so far (all seeds), s";
  p.y.label = "dissipated power E_d, W";
  p.y.include_zero = true;
  p.series = {wb, wp, wl};
  char note[200];
  const EnsembleStat& d = e.dissipated_W;
  std::snprintf(note, sizeof note,
                "%d seeds x %.3g s measured (after %.3g s spin-up): %.4g W ± %.2g (%.1f %%, windows), ± %.2g (%.1f %%, "
                "seeds)",
                e.seeds, per_seed_s, e.runs.front().windows.empty() ? 0.0 : e.runs.front().windows.front().t0_s,
                d.mean, d.sem, 100 * d.relative_sem(), d.seed_sem(), d.mean != 0 ? 100 * d.seed_sem() / d.mean : 0.0);
  p.notes.push_back(note);
  std::snprintf(note, sizeof note, "ended by %s%s", e.ended_by.c_str(),
                e.target_sem > 0 ? (e.converged ? ", target met" : ", target NOT met") : "");
  p.notes.push_back(note);
  plot::Panel q;
  q.title = "E_d per seed and over the seeds";
  q.x.label = "seeds";
  q.x.min = 0.5;
  q.x.max = static_cast<double>(e.runs.size()) + 0.5;
  q.y.label = p.y.label;
  q.y.include_zero = true;
  q.series = {sb, sp, sl};
  if (e.target_sem > 0)
    for (double f : {1 - e.target_sem, 1 + e.target_sem})
      q.markers.push_back({false, e.dissipated_W.mean * f, f < 1 ? "target band" : "", "#009e73"});
  if (sd.n > 1) {
    std::snprintf(note, sizeof note, "over the seeds: %.4g ± %.2g W (%.1f %%)", sd.mean, sd.sem(),
                  100 * sd.sem() / sd.mean);
    q.notes.push_back(note);
  }
  plot::Figure f;
  f.title = e.runs.front().config + ": convergence of E_d";
  f.panels = {p, q};
  f.panel_height_px = 300;
  const std::string path = dir + "/convergence.svg";
  if (auto err = plot::write_svg(f, path); !err.empty()) return dem::Error{err};
  files.push_back(path);
  return files;
}

}  // namespace milltwin::twin
