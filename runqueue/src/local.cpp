// The local executor: a pool of `milltwin` processes, as many at a time as the machine has
// cores (or Settings::local_jobs), each writing its stdout to WORK/results.
#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <map>
#include <thread>

#include "executors.hpp"

namespace milltwin::runqueue::detail {

namespace fs = std::filesystem;

namespace {

// Starts `binary args...` with stdout to out_path and stderr to err_path; -1 on failure.
pid_t spawn(const std::string& binary, const std::vector<std::string>& args, const std::string& out_path,
            const std::string& err_path) {
  std::vector<std::string> argv_s{binary};
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : argv_s) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t pid = ::fork();
  if (pid != 0) return pid;
  // child: only async-signal-safe calls until exec
  const int o = ::open(out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  const int e = ::open(err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  const int in = ::open("/dev/null", O_RDONLY);
  if (o < 0 || e < 0 || in < 0) ::_exit(127);
  ::dup2(in, 0);
  ::dup2(o, 1);
  ::dup2(e, 2);
  ::execv(binary.c_str(), argv.data());
  ::_exit(127);
}

}  // namespace

std::string run_local(std::vector<Task>& tasks, const Settings& s, Progress& p,
                      const std::function<void(const Progress&)>& progress) {
  const int slots = s.local_jobs > 0 ? s.local_jobs : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const fs::path work(s.work_dir);
  std::vector<std::size_t> queue;
  for (std::size_t k = 0; k < tasks.size(); ++k) queue.push_back(k);
  std::map<pid_t, std::size_t> running;
  std::string given_up;
  std::size_t next = 0;
  while (next < queue.size() || !running.empty()) {
    while (next < queue.size() && static_cast<int>(running.size()) < slots) {
      Task& t = tasks[queue[next++]];
      ++t.attempts;
      const std::string tmp = (work / "results" / ("." + t.fingerprint + ".local.tmp")).string();
      const std::string err = (work / "logs" / (t.fingerprint + ".local." + std::to_string(t.attempts) + ".err")).string();
      const pid_t pid = spawn(s.binary, t.job->args, tmp, err);
      if (pid < 0) return std::string("cannot start ") + s.binary + ": " + std::strerror(errno);
      running[pid] = static_cast<std::size_t>(&t - tasks.data());
      --p.pending;
      ++p.running;
      if (progress) progress(p);
    }
    int status = 0;
    const pid_t pid = ::waitpid(-1, &status, 0);
    if (pid < 0) {
      if (errno == EINTR) continue;
      return std::string("waitpid: ") + std::strerror(errno);
    }
    const auto it = running.find(pid);
    if (it == running.end()) continue;  // not one of ours
    const std::size_t ti = it->second;
    Task& t = tasks[ti];
    running.erase(it);
    --p.running;
    const std::string tmp = (work / "results" / ("." + t.fingerprint + ".local.tmp")).string();
    const std::string err = (work / "logs" / (t.fingerprint + ".local." + std::to_string(t.attempts) + ".err")).string();
    std::error_code ec;
    const bool ok = WIFEXITED(status) && WEXITSTATUS(status) == 0 && fs::file_size(tmp, ec) > 0 && !ec;
    if (ok) {
      fs::rename(tmp, work / "results" / (t.fingerprint + ".json"), ec);
      ++p.done;
    } else {
      t.last_error = WIFEXITED(status) ? "exit " + std::to_string(WEXITSTATUS(status))
                                       : "signal " + std::to_string(WTERMSIG(status));
      const std::string tail = tail_lines(err, 3);
      if (!tail.empty()) t.last_error += ": " + tail;
      if (t.attempts <= s.max_retries) {
        ++p.retries;
        ++p.pending;
        queue.push_back(ti);
      } else {
        ++p.failed;
        given_up += (given_up.empty() ? "" : "; ") + t.job->label + " (" + t.last_error + ")";
      }
    }
    if (progress) progress(p);
  }
  return given_up.empty() ? std::string() : "jobs failed after " + std::to_string(s.max_retries) + " retries: " + given_up;
}

}  // namespace milltwin::runqueue::detail
