// The run queue: cache, fingerprints, settings, and the dispatch to the two executors
// (local.cpp: processes on this machine; slurm.cpp: a Slurm job array).
#include "milltwin/runqueue/runqueue.hpp"

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <toml++/toml.h>

#include "executors.hpp"

namespace milltwin::runqueue {

namespace fs = std::filesystem;

std::string Job::fingerprint() const {
  std::uint64_t h = 1469598103934665603ull;  // FNV-1a over key_text, then each arg with a separator
  auto feed = [&](const std::string& s) {
    for (unsigned char c : s) h = (h ^ c) * 1099511628211ull;
    h = (h ^ 0x1fu) * 1099511628211ull;
  };
  feed(key_text);
  for (const auto& a : args) feed(a);
  char b[24];
  std::snprintf(b, sizeof b, "%016llx", static_cast<unsigned long long>(h));
  return b;
}

std::string self_executable() {
  std::error_code ec;
  const auto p = fs::read_symlink("/proc/self/exe", ec);
  return ec ? std::string() : p.string();
}

std::optional<std::string> load_settings(const std::string& path, Settings& s) {
  toml::table t;
  try {
    t = toml::parse_file(path);
  } catch (const toml::parse_error& e) {
    return path + ":" + std::to_string(e.source().begin.line) + ": " + std::string(e.description());
  }
  const auto* q = t["runqueue"].as_table();
  if (!q) return std::nullopt;
  for (const auto& [k, node] : *q) {
    const std::string key(k.str());
    const std::string where = path + ":" + std::to_string(node.source().begin.line) + ":runqueue." + key;
    auto str = [&](std::string& out) -> std::optional<std::string> {
      if (const auto v = node.value<std::string>()) {
        out = *v;
        return std::nullopt;
      }
      return where + ": must be a string";
    };
    auto integer = [&](int& out, int lo, int hi) -> std::optional<std::string> {
      const auto v = node.value<std::int64_t>();
      if (!v || *v < lo || *v > hi)
        return where + ": must be an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
      out = static_cast<int>(*v);
      return std::nullopt;
    };
    std::optional<std::string> err;
    if (key == "executor") err = str(s.executor);
    else if (key == "work_dir") err = str(s.work_dir);
    else if (key == "binary") err = str(s.binary);
    else if (key == "slurm_partition") err = str(s.slurm_partition);
    else if (key == "slurm_time") err = str(s.slurm_time);
    else if (key == "max_retries") err = integer(s.max_retries, 0, 100);
    else if (key == "local_jobs") err = integer(s.local_jobs, 0, 4096);
    else if (key == "poll_s") {
      const auto v = node.value<double>();
      if (!v || !(*v >= 0.05 && *v <= 600)) err = where + ": must be a number of seconds in [0.05, 600]";
      else s.poll_s = *v;
    } else {
      err = where + ": unknown key (see docs/config.md)";
    }
    if (err) return err;
    if (key == "executor" && s.executor != "local" && s.executor != "slurm")
      return where + ": must be \"local\" or \"slurm\", not \"" + s.executor + "\"";
  }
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
