// LIGGGHTS's outputs of an exported deck read back (liggghts.hpp): the 1 ms series written
// by `fix ave/time` (step, power, torque, kinetic and rotational energy) cut into the twin's
// windows, and the wall time and rank count from log.liggghts.
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>

#include "milltwin/liggghts/liggghts.hpp"

namespace milltwin::liggghts {

using twin::mean_std;  // the twin's figures and the imported ones, computed alike

Result<ImportedRun> import_run(const std::string& dir) {
  const std::string mpath = dir + "/milltwin-export.json";
  nlohmann::json meta;
  try {
    std::ifstream f(mpath);
    if (!f) return dem::Error{mpath + ": not found (is " + dir + " a folder written by milltwin dem export --liggghts?)"};
    meta = nlohmann::json::parse(f);
  } catch (const std::exception& e) {
    return dem::Error{mpath + ": " + e.what()};
  }
  ImportedRun r;
  std::int64_t per = 0, spin = 0, measuring = 0, window_samples = 0;
  int windows = 0;
  double dt = 0;
  try {
    r.config = meta.at("config").get<std::string>();
    r.source = meta.at("source").get<std::string>();
    r.kind = meta.at("kind").get<std::string>();
    r.balls = meta.at("balls").get<int>();
    r.speed_rpm = meta.at("speed_rpm").get<double>();
    dt = meta.at("time_step_s").get<double>();
    per = meta.at("steps_per_sample").get<std::int64_t>();
    spin = meta.at("spinup_steps").get<std::int64_t>();
    measuring = meta.at("measuring_steps").get<std::int64_t>();
    windows = meta.at("windows").get<int>();
    window_samples = meta.at("window_samples").get<std::int64_t>();
  } catch (const std::exception& e) {
    return dem::Error{mpath + ": " + e.what()};
  }
  r.time_step_s = dt;
  r.spinup_s = static_cast<double>(spin) * dt;
  r.steps = spin + measuring;
  r.sim_time_s = static_cast<double>(r.steps) * dt;

  // the series: "# ..." comments, then "step power torque ke erot"
  const std::string spath = dir + "/series_1ms.txt";
  std::ifstream sf(spath);
  if (!sf) return dem::Error{spath + ": not found (has LIGGGHTS run the deck in " + dir + "?)"};
  std::vector<std::int64_t> step;
  std::vector<double> power, torque, ke, erot;
  int line_no = 0;
  for (std::string line; std::getline(sf, line);) {
    ++line_no;
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ls(line);
    double st = 0, p = 0, t = 0, k = 0, e = 0;
    if (!(ls >> st >> p >> t >> k >> e) || !std::isfinite(p) || !std::isfinite(k))
      return dem::Error{spath + ":" + std::to_string(line_no) + ": expected 'step power torque ke erot'"};
    step.push_back(std::llround(st));
    power.push_back(p);
    torque.push_back(t);
    ke.push_back(k);
    erot.push_back(e);
  }
  // the measuring time's samples: those ending after the spin-up
  std::vector<std::size_t> idx;
  for (std::size_t i = 0; i < step.size(); ++i)
    if (step[i] > spin && step[i] <= spin + measuring) idx.push_back(i);
  const auto want = static_cast<std::size_t>(windows * window_samples);
  if (idx.size() != want)
    return dem::Error{spath + ": " + std::to_string(idx.size()) + " samples in the measuring time, expected " +
                      std::to_string(want) + " (did the run finish? see log.liggghts)"};
  std::vector<double> wp, wt, p1;
  double ks = 0, es = 0;
  for (int w = 0; w < windows; ++w) {
    ImportedWindow win;
    win.t0_s = static_cast<double>(spin + w * window_samples * per) * dt;
    win.t1_s = static_cast<double>(spin + (w + 1) * window_samples * per) * dt;
    for (std::int64_t k = 0; k < window_samples; ++k) {
      const std::size_t i = idx[static_cast<std::size_t>(w * window_samples + k)];
      win.drive_power_W += power[i];
      win.torque_Nm += torque[i];
      win.kinetic_J += ke[i];
      win.rotational_J += erot[i];
      p1.push_back(power[i]);
      ks += ke[i];
      es += erot[i];
    }
    const double n = static_cast<double>(window_samples);
    win.drive_power_W /= n;
    win.torque_Nm = -win.torque_Nm / n;  // the impeller's torque on the balls (LIGGGHTS books theirs on it)
    win.kinetic_J /= n;
    win.rotational_J /= n;
    wp.push_back(win.drive_power_W);
    wt.push_back(win.torque_Nm);
    r.windows.push_back(win);
  }
  r.drive_power_W = mean_std(wp);
  r.torque_Nm = mean_std(wt);
  r.drive_power_sem_W = windows > 0 ? r.drive_power_W.std / std::sqrt(static_cast<double>(windows)) : 0;
  r.power_1ms_std_W = mean_std(p1).std;
  r.kinetic_mean_J = ks / static_cast<double>(p1.size());
  r.rotational_mean_J = es / static_cast<double>(p1.size());

  // wall time and ranks: every "Loop time of T on N procs for S steps" of log.liggghts
  const std::string lpath = dir + "/log.liggghts";
  std::ifstream lf(lpath);
  if (lf) {
    const std::regex loop(R"(^Loop time of ([0-9.eE+-]+) on ([0-9]+) procs)");
    for (std::string line; std::getline(lf, line);) {
      std::smatch m;
      if (std::regex_search(line, m, loop)) {
        r.wall_s += std::stod(m[1]);
        r.ranks = std::stoi(m[2]);
      }
    }
  }
  return r;
}

}  // namespace milltwin::liggghts
