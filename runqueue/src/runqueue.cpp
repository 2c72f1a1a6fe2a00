// The run queue: cache, fingerprints, settings, and the dispatch to the two executors
// (local.cpp: processes on this machine; slurm.cpp: a Slurm job array).
#include "milltwin/runqueue/runqueue.hpp"

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include "milltwin/config/config.hpp"

#include "executors.hpp"
#include "milltwin/base/fnv1a.hpp"

namespace milltwin::runqueue {

namespace fs = std::filesystem;

std::string Job::fingerprint() const {
  Fnv1a h;  // over key_text, then each arg, each followed by a separator
  auto feed = [&h](const std::string& s) {
    h.text(s);
    h.byte(0x1fu);
  };
  feed(key_text);
  for (const auto& a : args) feed(a);
  char b[24];
  std::snprintf(b, sizeof b, "%016llx", static_cast<unsigned long long>(h.value));
  return b;
}

std::string self_executable() {
  std::error_code ec;
  const auto p = fs::read_symlink("/proc/self/exe", ec);
  return ec ? std::string() : p.string();
}

std::optional<std::string> load_settings(const std::string& path, Settings& s) {
  auto t = config::parse_file(path);
  if (!t) return t.error();
  const auto* q = (*t)["runqueue"].as_table();
  if (!q) return std::nullopt;  // a settings file without a queue table: nothing to change
  config::Reader r(path, *t);
  if (const auto v = r.opt_str("runqueue.executor")) {
    if (*v != "local" && *v != "slurm") r.fail("runqueue.executor", r.get("runqueue.executor"), "must be \"local\" or \"slurm\", not \"" + *v + "\"");
    else s.executor = *v;
  }
  if (const auto v = r.opt_str("runqueue.work_dir")) s.work_dir = *v;
  if (const auto v = r.opt_str("runqueue.binary")) s.binary = *v;
  if (const auto v = r.opt_str("runqueue.slurm_partition")) s.slurm_partition = *v;
  if (const auto v = r.opt_str("runqueue.slurm_time")) s.slurm_time = *v;
  if (const auto v = r.opt_integer("runqueue.max_retries", 0, 100)) s.max_retries = static_cast<int>(*v);
  if (const auto v = r.opt_integer("runqueue.local_jobs", 0, 4096)) s.local_jobs = static_cast<int>(*v);
  if (const auto v = r.opt_num("runqueue.poll_s", 0.05, 600, false, false)) s.poll_s = *v;
  // unknown keys of the queue's own table (the file's other tables belong to other readers)
  for (const auto& [k, node] : *q) {
    const std::string key = "runqueue." + std::string(k.str());
    if (!r.known.count(key)) r.fail(key, &node, "is an unknown key (see docs/config.md)");
  }
  if (!r.ok()) return r.joined();
  return std::nullopt;
}

std::optional<std::string> validate(const Settings& s) {
  if (s.executor != "local" && s.executor != "slurm")
    return "runqueue.executor (--executor) must be local or slurm, not '" + s.executor + "'";
  if (s.executor == "slurm" && s.work_dir.empty())
    return "runqueue.work_dir (--work-dir) is required with the slurm executor: a folder every node sees";
  if (s.max_retries < 0) return "runqueue.max_retries must be >= 0";
  if (!s.slurm_time.empty() && s.slurm_time.find_first_not_of("0123456789:-") != std::string::npos)
    return "runqueue.slurm_time (--slurm-time) '" + s.slurm_time + "' must be a Slurm time such as 00:30:00";
  return std::nullopt;
}

namespace detail {

bool read_file(const std::string& path, std::string& out) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  std::ostringstream ss;
  ss << in.rdbuf();
  out = ss.str();
  return true;
}

bool write_file_atomically(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp" + std::to_string(::getpid());
  {
    std::ofstream out(tmp, std::ios::binary);
    if (!out) return false;
    out << text;
    if (!out.flush()) return false;
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  return !ec;
}

std::string tail_lines(const std::string& path, int n) {
  std::string text;
  if (!read_file(path, text)) return {};
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);)
    if (!l.empty()) lines.push_back(l);
  std::string t;
  for (std::size_t k = lines.size() > static_cast<std::size_t>(n) ? lines.size() - n : 0; k < lines.size(); ++k)
    t += (t.empty() ? "" : "\n") + lines[k];
  return t;
}

}  // namespace detail

namespace {
bool on_path(const std::string& program) {
  const char* path = std::getenv("PATH");
  std::stringstream dirs(path ? path : "");
  std::string dir;
  while (std::getline(dirs, dir, ':'))
    if (!dir.empty() && ::access((fs::path(dir) / program).c_str(), X_OK) == 0) return true;
  return false;
}
}  // namespace

Outcome run_jobs(const std::vector<Job>& jobs, const Settings& s_in, const std::function<void(const Progress&)>& progress) {
  Outcome out;
  out.results.assign(jobs.size(), std::string());
  out.from_cache.assign(jobs.size(), false);
  if (const auto e = validate(s_in)) {
    out.error = *e;
    return out;
  }
  Settings s = s_in;
  if (s.binary.empty()) s.binary = self_executable();
  std::error_code ec;
  // Without a cluster, say so before anything is written (a --work-dir such as /shared/mt
  // must not appear on a machine that cannot submit).
  if (s.executor == "slurm" && !on_path("sbatch")) {
    out.error = "runqueue.executor = slurm needs a Slurm cluster: sbatch is not on PATH (nothing written)";
    return out;
  }
  if (!s.cache_dir.empty()) fs::create_directories(s.cache_dir, ec);
  const bool own_work_dir = s.work_dir.empty();  // ours to remove once the results are in
  if (own_work_dir) {
    const fs::path base = s.cache_dir.empty() ? fs::temp_directory_path() : fs::path(s.cache_dir);
    s.work_dir = (base / ("queue-" + std::to_string(::getpid()))).string();
  }
  for (const char* sub : {"tasks", "results", "logs"}) {
    fs::create_directories(fs::path(s.work_dir) / sub, ec);
    if (ec) {
      out.error = "runqueue.work_dir: cannot create " + (fs::path(s.work_dir) / sub).string() + ": " + ec.message();
      return out;
    }
  }
  Progress p;
  p.total = static_cast<int>(jobs.size());
  // The cache first, then the rest: a job asked for twice in one call runs once.
  std::vector<detail::Task> tasks;
  for (std::size_t i = 0; i < jobs.size(); ++i) {
    const std::string fp = jobs[i].fingerprint();
    if (!s.cache_dir.empty()) {
      std::string text;
      if (detail::read_file((fs::path(s.cache_dir) / (fp + ".json")).string(), text) && !text.empty()) {
        out.results[i] = std::move(text);
        out.from_cache[i] = true;
        ++p.done;
        ++p.cached;
        continue;
      }
    }
    bool dup = false;
    for (auto& t : tasks)
      if (t.fingerprint == fp) {
        t.indices.push_back(i);
        dup = true;
      }
    if (!dup) tasks.push_back({fp, &jobs[i], {i}, 0, {}});
  }
  p.pending = static_cast<int>(tasks.size());
  if (progress) progress(p);
  if (!tasks.empty()) {
    const std::string err = s.executor == "slurm" ? detail::run_slurm(tasks, s, p, progress)
                                                  : detail::run_local(tasks, s, p, progress);
    if (!err.empty()) out.error = err;
  }
  for (const auto& t : tasks) {
    std::string text;
    const std::string res = (fs::path(s.work_dir) / "results" / (t.fingerprint + ".json")).string();
    if (!detail::read_file(res, text) || text.empty()) {
      if (out.error.empty()) out.error = "job " + t.job->label + " produced no result";
      continue;
    }
    if (!s.cache_dir.empty()) detail::write_file_atomically((fs::path(s.cache_dir) / (t.fingerprint + ".json")).string(), text);
    for (std::size_t i : t.indices) out.results[i] = text;
  }
  if (own_work_dir && out.ok()) fs::remove_all(s.work_dir, ec);
  return out;
}

}  // namespace milltwin::runqueue
