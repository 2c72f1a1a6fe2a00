// calibrate drive's twins as run-queue jobs (calibrate_queue.hpp).
#include "calibrate_queue.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>

#include "dem_cmd.hpp"
#include "queue_cmd.hpp"

namespace milltwin::cli {

namespace fs = std::filesystem;

namespace {

std::string exact(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

// A JSON array of numbers (null: not finite) back into doubles, bit for bit.
std::vector<double> doubles(const nlohmann::json& a) {
  std::vector<double> v;
  v.reserve(a.size());
  for (const auto& x : a) v.push_back(x.is_null() ? std::nan("") : x.get<double>());
  return v;
}

}  // namespace

calibrate::DriveTwinRunner drive_twin_runner(runqueue::Settings s, std::function<void(const runqueue::Progress&)> progress,
                                             QueueTally& tally) {
  return [s, progress, &tally](const std::vector<calibrate::DriveTwinJob>& in)
             -> calibrate::Result<std::vector<calibrate::DriveTwinSeries>> {
    runqueue::Settings qs = s;
    std::vector<runqueue::Job> jobs;
    for (const auto& dj : in) {
      auto c = twin::load_config(dj.config, dj.sets);
      if (!c) return dem::Error{c.error()};
      // results by fingerprint beside the settled states, as dem run's ensembles keep them
      if (qs.cache_dir.empty()) qs.cache_dir = (fs::path(default_restart_path(*c)).parent_path() / "runs").string();
      runqueue::Job j;
      j.args = {"dem", "run", fs::absolute(dj.config).string()};
      for (const auto& x : dj.sets) j.args.insert(j.args.end(), {"--set", x});
      j.args.insert(j.args.end(), {"--json", "--series", "--threads", "1", "--duration", exact(dj.measuring_s)});
      if (!dj.restart_cache) j.args.push_back("--no-restart");
      j.key_text = queue_key_text(dj.config, c->settle_fingerprint());
      j.label = dj.label;
      jobs.push_back(std::move(j));
    }
    auto last = std::make_shared<runqueue::Progress>();
    const auto o = runqueue::run_jobs(jobs, qs, [&](const runqueue::Progress& p) {
      *last = p;
      if (progress) progress(p);
    });
    ++tally.submissions;
    tally.jobs += static_cast<int>(jobs.size());
    tally.retries += last->retries;
    for (bool c : o.from_cache) tally.cached += c ? 1 : 0;
    if (!o.ok()) return dem::Error{"run queue (" + qs.executor + "): " + o.error};
    std::vector<calibrate::DriveTwinSeries> out;
    for (std::size_t k = 0; k < jobs.size(); ++k) {
      try {
        const auto j = nlohmann::json::parse(o.results[k]);
        const auto& sr = j.at("series");
        calibrate::DriveTwinSeries ts{doubles(sr.at("motor_power_W")), doubles(sr.at("speed_rad_s"))};
        if (ts.motor_power_W.size() != ts.speed_rad_s.size())
          return dem::Error{jobs[k].label + ": the job's series differ in length"};
        out.push_back(std::move(ts));
      } catch (const std::exception& e) {
        return dem::Error{jobs[k].label + ": not a `dem run --json --series` result: " + e.what()};
      }
    }
    return out;
  };
}

}  // namespace milltwin::cli
