// milltwin::runqueue — many independent twin runs handed to an executor: the machine's
// own cores (`local`) or a Slurm cluster (`slurm`, one job array). A job is one
// `milltwin ARGS...` command line (in practice `dem run CONFIG --set ... --json`) whose
// stdout is its result (the JSON the command prints); results are cached by the job's
// fingerprint, so the same job asked for again is not run again.
//
// The queue knows nothing of mills or the engine: callers build the jobs (cli/) and read
// the JSON back. Both executors run the same `milltwin` binary with the same arguments, so
// a job's result is the same bytes whichever ran it (the engine is deterministic).
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace milltwin::runqueue {

struct Job {
  std::vector<std::string> args;  // the command line after the binary
  // What the result depends on besides args (e.g. the config file's text and the engine
  // revision): part of the fingerprint, never passed to the command.
  std::string key_text;
  std::string label;  // for messages ("seed 3", "experiment attritor-400rpm")
  // 16 hex digits: FNV-1a of key_text and args.
  std::string fingerprint() const;
};

struct Settings {
  std::string executor = "local";  // "local" or "slurm"
  // The milltwin binary the jobs run (for slurm: a path every node sees). Empty: this
  // process's own executable (/proc/self/exe).
  std::string binary;
  // Shared folder: job files, batch script, logs, results. Empty: a folder under the
  // cache (local only; slurm requires one).
  std::string work_dir;
  std::string cache_dir;           // results by fingerprint; empty: no cache
  int local_jobs = 0;              // local: processes at a time (0: the machine's cores)
  std::string slurm_partition;     // empty: the cluster's default
  std::string slurm_time;          // --time of each task, e.g. "00:30:00"; empty: the partition's
  int max_retries = 2;             // a failed task is resubmitted up to this many times
  double poll_s = 2.0;             // slurm: seconds between squeue polls
  std::vector<std::string> sbatch_extra;  // more sbatch options, verbatim
};

// Reads the [runqueue] table of a TOML file (configs/milltwin.toml): executor,
// work_dir, slurm_partition, slurm_time, max_retries, local_jobs, poll_s. Missing keys
// keep `base`'s values; unknown keys and bad values are errors naming file:line:key.
// Returns an error message, or nullopt.
std::optional<std::string> load_settings(const std::string& path, Settings& s);
// Checks a filled Settings (after flags): "runqueue.executor must be local or slurm", ...
std::optional<std::string> validate(const Settings& s);

// What the progress callback is told, after every change.
struct Progress {
  int total = 0, done = 0, running = 0, pending = 0, failed = 0;  // failed: given up
  int cached = 0;    // of done: taken from the cache
  int retries = 0;   // resubmissions so far
};

struct Outcome {
  std::vector<std::string> results;  // job order; the command's stdout
  std::vector<bool> from_cache;
  std::string error;                 // empty: every job succeeded
  bool ok() const { return error.empty(); }
};

// Runs every job (cache hits excepted) on the executor and waits for all. A job fails when
// its command exits non-zero, prints nothing, or (slurm) its task vanishes without a
// result (cancelled, node lost); failed jobs run again up to max_retries times, then the
// outcome's error names them with the last lines of their stderr.
Outcome run_jobs(const std::vector<Job>& jobs, const Settings& s,
                 const std::function<void(const Progress&)>& progress = {});

// The path of this process's executable (for Settings::binary).
std::string self_executable();

}  // namespace milltwin::runqueue
