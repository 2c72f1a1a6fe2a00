// The run queue as the commands that run several twins see it (dem run --seeds, scaleup,
// calibrate): the executor flags, and an ensemble whose seeds run as queued jobs
// (`milltwin dem run CONFIG --set ... --set fill.seed=K --json`) instead of in this process.
#pragma once

#include <CLI/CLI.hpp>

#include <string>
#include <vector>

#include "milltwin/runqueue/runqueue.hpp"
#include "milltwin/twin/twin.hpp"

namespace milltwin::cli {

struct QueueFlags {
  std::string executor;       // --executor local|slurm (empty: runqueue.executor, else in this process)
  std::string partition;      // --slurm-partition
  std::string time;           // --slurm-time
  std::string work_dir;       // --work-dir
  std::string queue_config;   // --queue-config FILE: its [runqueue] table
  int max_retries = -1;       // --max-retries (-1: runqueue.max_retries)
  // A file the command reads anyway (the mill file of dem run and calibrate drive, each
  // experiment file of scaleup) whose [runqueue] table applies under --queue-config and the flags.
  std::string settings_file;
};

// Adds --executor, --slurm-partition, --slurm-time, --work-dir, --max-retries, --queue-config.
void add_queue_flags(CLI::App* cmd, QueueFlags& f);

// The queue's settings from settings_file's [runqueue] table, then --queue-config's, then the flags; `use` is false when neither names an
// executor (the twins then run in this process, as before the queue existed). Returns an
// error message or "".
std::string queue_settings(const QueueFlags& f, runqueue::Settings& s, bool& use);

// An ensemble (EnsembleOptions' seeds, target_sem, max_seeds; batches of run.threads or the
// machine's cores, as twin::run_ensemble) whose seeds are run-queue jobs when the flags ask
// for one, else twin::run_ensemble itself. `config_path` and `sets` are what the mill was
// loaded from; each seed's figures are bit-identical either way.
twin::Result<twin::EnsembleResult> run_ensemble_via(const std::string& config_path, const std::vector<std::string>& sets,
                                                    const twin::MillConfig& c, const twin::EnsembleOptions& eo,
                                                    const QueueFlags& f, const std::string& what);

// What a queued twin job's result depends on besides its arguments: the mill file's text
// (less a [runqueue] table: where the jobs run does not change their results), the settled
// state's fingerprint (which carries the engine revision) and milltwin's version.
std::string queue_key_text(const std::string& config_path, std::uint64_t settle_fingerprint);


}  // namespace milltwin::cli
