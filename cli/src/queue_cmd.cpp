// The run queue's side of the commands: flags, settings, and ensembles of queued seeds.
#include "queue_cmd.hpp"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cinttypes>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <thread>

#include "dem_cmd.hpp"
#include "milltwin/twin/result_json.hpp"
#include "term.hpp"

namespace milltwin::cli {

namespace fs = std::filesystem;

void add_queue_flags(CLI::App* cmd, QueueFlags& f) {
  cmd->add_option("--executor", f.executor,
                  "run the twins as queued jobs: 'local' (milltwin processes on this machine's cores) or 'slurm' "
                  "(one Slurm job array); default: runqueue.executor, else in this process")
      ->check(CLI::IsMember({"local", "slurm"}));
  cmd->add_option("--slurm-partition", f.partition, "Slurm partition of the job array (runqueue.slurm_partition)");
  cmd->add_option("--slurm-time", f.time, "time limit of each array task, e.g. 00:30:00 (runqueue.slurm_time)");
  cmd->add_option("--work-dir", f.work_dir,
                  "shared folder for the queue's job files, logs and results (runqueue.work_dir; required for slurm)");
  cmd->add_option("--max-retries", f.max_retries, "resubmit a failed job up to N times (runqueue.max_retries, 2)")
      ->check(CLI::Range(0, 100));
  cmd->add_option("--queue-config", f.queue_config, "TOML file whose [runqueue] table sets the keys above")
      ->check(CLI::ExistingFile);
}

std::string queue_settings(const QueueFlags& f, runqueue::Settings& s, bool& use) {
  use = false;
  bool file_names_executor = false;
  // the command's own file first, then --queue-config over it
  for (const std::string* file : {&f.settings_file, &f.queue_config}) {
    if (file->empty()) continue;
    runqueue::Settings probe = s;
    probe.executor.clear();  // stays empty unless the file's [runqueue] table names one
    if (const auto e = runqueue::load_settings(*file, probe)) return *e;
    if (!probe.executor.empty()) file_names_executor = true;
    else probe.executor = s.executor;
    s = probe;
  }
  if (!f.executor.empty()) s.executor = f.executor;
  if (!f.partition.empty()) s.slurm_partition = f.partition;
  if (!f.time.empty()) s.slurm_time = f.time;
  if (!f.work_dir.empty()) s.work_dir = f.work_dir;
  if (f.max_retries >= 0) s.max_retries = f.max_retries;
  use = !f.executor.empty() || file_names_executor;
  if (!use) return "";
  if (!s.work_dir.empty()) s.work_dir = fs::absolute(s.work_dir).string();
  if (const auto e = runqueue::validate(s)) return *e;
  return "";
}

namespace {

using json = nlohmann::json;

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), {});
}

}  // namespace

std::string queue_key_text(const std::string& config_path, std::uint64_t settle_fingerprint) {
  std::string text = slurp(config_path);
  // Drop a [runqueue] table: from its header to the next table's. (A file without one keeps
  // its text as it is, and so its jobs' fingerprints.)
  std::string kept;
  kept.reserve(text.size());
  bool in_queue = false;
  std::size_t at = 0;
  while (at < text.size()) {
    const std::size_t nl = text.find('\n', at);
    const std::size_t end = nl == std::string::npos ? text.size() : nl + 1;
    const std::string line = text.substr(at, end - at);
    const std::size_t first = line.find_first_not_of(" \t");
    if (first != std::string::npos && line[first] == '[') {
      const std::size_t close = line.find(']', first);
      std::string name = close == std::string::npos ? std::string() : line.substr(first + 1, close - first - 1);
      name.erase(0, name.find_first_not_of(" \t"));
      name.erase(name.find_last_not_of(" \t") + 1);
      in_queue = name == "runqueue";
    }
    if (!in_queue) kept += line;
    at = end;
  }
  // (result 2: a job's result carries events.energy_spectrum; older cached results are not reused)
  char fp[80];
  std::snprintf(fp, sizeof fp, "\nsettle %016" PRIx64 "\nmilltwin " MILLTWIN_VERSION "\nresult 2\n", settle_fingerprint);
  return kept + fp;
}

twin::Result<twin::EnsembleResult> run_ensemble_via(const std::string& config_path, const std::vector<std::string>& sets,
                                                    const twin::MillConfig& c, const twin::EnsembleOptions& eo,
                                                    const QueueFlags& f, const std::string& what) {
  runqueue::Settings s;
  bool use = false;
  if (const auto e = queue_settings(f, s, use); !e.empty()) return dem::Error{e};
  if (!use) return twin::run_ensemble(c, eo);
  // results by fingerprint beside the settled states
  s.cache_dir = (fs::path(default_restart_path(c)).parent_path() / "runs").string();
  const std::string abs_config = fs::absolute(config_path).string();
  const std::string key_text = queue_key_text(config_path, c.settle_fingerprint());
  // batches as twin::run_ensemble cuts them, so a target_sem ensemble stops at the same seed
  const int hw = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const int threads = eo.run.threads > 0 ? eo.run.threads : hw;
  const int planned_max = eo.target_sem > 0 ? std::max(eo.seeds, eo.max_seeds) : eo.seeds;
  int wanted = eo.target_sem > 0 ? std::max(eo.seeds, std::min(threads, planned_max)) : eo.seeds;
  twin::EnsembleResult out;
  out.target_sem = eo.target_sem;
  const auto wall0 = std::chrono::steady_clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count(); };
  while (true) {
    const int first = static_cast<int>(out.runs.size());
    // the queue takes the whole remainder at once when there is no target to stop at
    const int batch = eo.target_sem > 0 ? std::min(wanted - first, threads) : wanted - first;
    if (batch > 0) {
      std::vector<runqueue::Job> jobs;
      for (int k = 0; k < batch; ++k) {
        const std::uint64_t seed = c.seed + static_cast<std::uint64_t>(first + k);
        runqueue::Job j;
        j.args = {"dem", "run", abs_config};
        for (const auto& x : sets) j.args.insert(j.args.end(), {"--set", x});
        j.args.insert(j.args.end(), {"--set", "fill.seed=" + std::to_string(seed), "--json", "--threads", "1"});
        if (!eo.restart_path_for) j.args.push_back("--no-restart");
        if (eo.run.measuring_s) {
          char d[40];
          std::snprintf(d, sizeof d, "%.17g", *eo.run.measuring_s);
          j.args.insert(j.args.end(), {"--duration", d});
        }
        j.key_text = key_text;
        j.label = c.name + " fill.seed=" + std::to_string(seed);
        jobs.push_back(std::move(j));
      }
      Progress bar(what + " (" + s.executor + ")", jobs.size(), isatty(2) != 0);
      const auto o = runqueue::run_jobs(jobs, s, [&](const runqueue::Progress& p) {
        char d[128];
        std::snprintf(d, sizeof d, "done %d, running %d, pending %d, failed %d%s", p.done, p.running, p.pending,
                      p.failed, p.retries ? (", retries " + std::to_string(p.retries)).c_str() : "");
        bar.update(static_cast<std::size_t>(p.done), d);
      });
      bar.finish();
      if (!o.ok()) return dem::Error{o.error};
      for (int k = 0; k < batch; ++k) {
        auto r = twin::run_result_from_json(o.results[static_cast<std::size_t>(k)]);
        if (!r) return dem::Error{jobs[static_cast<std::size_t>(k)].label + ": " + r.error()};
        r->source = c.source;  // the job ran on the absolute path; report the mill file as given
        out.seed_values.push_back(c.seed + static_cast<std::uint64_t>(first + k));
        out.runs.push_back(std::move(r).value());
      }
    }
    out.seeds = static_cast<int>(out.runs.size());
    const bool wall_out = eo.max_wall_s > 0 && elapsed() >= eo.max_wall_s;
    if (out.seeds < wanted && !wall_out) continue;
    if (twin::close_ensemble_batch(out, eo, wanted, planned_max, threads, wall_out)) break;
  }
  out.wall_s = elapsed();
  return out;
}

}  // namespace milltwin::cli
