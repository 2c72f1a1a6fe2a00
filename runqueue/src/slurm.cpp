// The Slurm executor: the tasks as one job array (`sbatch --array`), each array task running
// the same milltwin binary from a shared path with its job's arguments and writing its
// stdout to WORK/results/FP.json. Polls `squeue` until no task of the array is queued or
// running; a task that left the queue without a result (failed, cancelled by `scancel`,
// killed by its time limit, node lost) is resubmitted, in a new array of only those tasks,
// up to max_retries times. `sacct`, where accounting is on, names the state it ended in.
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>
#include <set>
#include <sstream>
#include <thread>

#include "executors.hpp"

namespace milltwin::runqueue::detail {

namespace fs = std::filesystem;

namespace {

// Runs argv (PATH searched), stdout (and stderr) captured; returns the exit status, or -1.
int capture(const std::vector<std::string>& args, std::string& out) {
  int fds[2];
  if (::pipe(fds) != 0) return -1;
  std::vector<std::string> a = args;
  std::vector<char*> argv;
  for (auto& x : a) argv.push_back(x.data());
  argv.push_back(nullptr);
  const pid_t pid = ::fork();
  if (pid < 0) return -1;
  if (pid == 0) {
    ::close(fds[0]);
    ::dup2(fds[1], 1);
    ::dup2(fds[1], 2);
    ::execvp(argv[0], argv.data());
    ::_exit(127);
  }
  ::close(fds[1]);
  out.clear();
  char buf[4096];
  for (ssize_t n; (n = ::read(fds[0], buf, sizeof buf)) != 0;) {
    if (n < 0) {
      if (errno == EINTR) continue;
      break;
    }
    out.append(buf, static_cast<std::size_t>(n));
  }
  ::close(fds[0]);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string trim(std::string s) {
  while (!s.empty() && (s.back() == '\n' || s.back() == ' ' || s.back() == '\r')) s.pop_back();
  return s;
}

// The batch script: task i of the array reads line i+1 of the list it is given (a job's
// fingerprint) and runs the binary with that job's arguments (WORK/tasks/FP.args, one per
// line). The result appears only complete (written aside, then renamed).
std::string batch_script(const Settings& s) {
  const std::string w = fs::absolute(s.work_dir).string();
  std::ostringstream o;
  o << "#!/bin/bash\n"
       "# Written by milltwin's run queue (runqueue/src/slurm.cpp): one array task = one milltwin job.\n"
       "set -u\n"
       "list=\"$1\"\n"
       "fp=$(sed -n \"$((SLURM_ARRAY_TASK_ID + 1))p\" \"$list\")\n"
       "[ -n \"$fp\" ] || { echo \"milltwin: no job for task $SLURM_ARRAY_TASK_ID in $list\" >&2; exit 2; }\n"
       "work='" << w << "'\n"
       "mapfile -t args < \"$work/tasks/$fp.args\"\n"
       "tmp=\"$work/results/.$fp.$SLURM_ARRAY_JOB_ID.$SLURM_ARRAY_TASK_ID.tmp\"\n"
       "'" << s.binary << "' \"${args[@]}\" > \"$tmp\" 2> \"$work/logs/$fp.$SLURM_ARRAY_JOB_ID.err\"\n"
       "rc=$?\n"
       "if [ $rc -eq 0 ] && [ -s \"$tmp\" ]; then mv -f \"$tmp\" \"$work/results/$fp.json\"; exit 0; fi\n"
       "rm -f \"$tmp\"\n"
       "[ $rc -eq 0 ] && rc=3\n"
       "exit $rc\n";
  return o.str();
}

}  // namespace

std::string run_slurm(std::vector<Task>& tasks, const Settings& s, Progress& p,
                      const std::function<void(const Progress&)>& progress) {
  const fs::path work = fs::absolute(s.work_dir);
  for (const auto& t : tasks)
    for (const auto& a : t.job->args)
      if (a.find('\n') != std::string::npos) return "job " + t.job->label + ": an argument holds a newline";
  const std::string script = (work / "milltwin-array.sh").string();
  if (!write_file_atomically(script, batch_script(s))) return "cannot write " + script;
  fs::permissions(script, fs::perms::owner_all | fs::perms::group_read | fs::perms::others_read);
  for (const auto& t : tasks) {
    std::string args;
    for (const auto& a : t.job->args) args += a + "\n";
    if (!write_file_atomically((work / "tasks" / (t.fingerprint + ".args")).string(), args))
      return "cannot write the job file of " + t.job->label + " in " + (work / "tasks").string();
  }
  std::vector<std::size_t> to_submit;
  for (std::size_t k = 0; k < tasks.size(); ++k) to_submit.push_back(k);
  std::string given_up;
  int round = 0;
  while (!to_submit.empty()) {
    ++round;
    // the list of this submission: array task i runs line i+1
    std::string list_text;
    for (std::size_t k : to_submit) {
      list_text += tasks[k].fingerprint + "\n";
      ++tasks[k].attempts;
    }
    const std::string list = (work / ("array-" + std::to_string(::getpid()) + "-" + std::to_string(round) + ".list")).string();
    if (!write_file_atomically(list, list_text)) return "cannot write " + list;
    std::vector<std::string> cmd{"sbatch", "--parsable", "--job-name=milltwin",
                                 "--array=0-" + std::to_string(to_submit.size() - 1),
                                 "--output=" + (work / "logs" / "slurm-%A_%a.out").string(),
                                 "--chdir=" + work.string(), "--cpus-per-task=1"};
    if (!s.slurm_partition.empty()) cmd.push_back("--partition=" + s.slurm_partition);
    if (!s.slurm_time.empty()) cmd.push_back("--time=" + s.slurm_time);
    cmd.insert(cmd.end(), s.sbatch_extra.begin(), s.sbatch_extra.end());
    cmd.push_back(script);
    cmd.push_back(list);
    std::string out;
    const int rc = capture(cmd, out);
    if (rc != 0) return "sbatch failed (exit " + std::to_string(rc) + "): " + trim(out);
    std::string job_id = trim(out);
    if (const auto semi = job_id.find(';'); semi != std::string::npos) job_id.resize(semi);
    if (job_id.empty() || job_id.find_first_not_of("0123456789") != std::string::npos)
      return "sbatch printed no job id: " + trim(out);
    std::fprintf(stderr, "runqueue: submitted %zu task(s) as Slurm job array %s%s\n", to_submit.size(), job_id.c_str(),
                 round > 1 ? " (resubmission)" : "");
    // poll until none of the array is queued or running
    std::set<std::size_t> finished;  // array indices seen finished
    while (true) {
      std::string q;
      const int qrc = capture({"squeue", "-h", "-r", "-j", job_id, "-o", "%K %t"}, q);
      std::map<std::size_t, std::string> state;  // array index -> squeue state
      if (qrc == 0) {
        std::istringstream in(q);
        std::string idx, st;
        while (in >> idx >> st) {
          if (idx.find_first_not_of("0123456789") != std::string::npos) continue;  // not expanded yet
          state[std::stoul(idx)] = st;
        }
      }
      int running = 0, pending = 0;
      for (const auto& [i, st] : state) (st == "R" || st == "CG" ? running : pending)++;
      // tasks out of the queue are done or failed
      for (std::size_t i = 0; i < to_submit.size(); ++i)
        if (!state.count(i) && !finished.count(i)) {
          finished.insert(i);
          Task& t = tasks[to_submit[i]];
          std::error_code ec;
          if (fs::file_size(work / "results" / (t.fingerprint + ".json"), ec) > 0 && !ec) {
            ++p.done;
            continue;
          }
          std::string acct;
          const std::string tid = job_id + "_" + std::to_string(i);
          t.last_error = "task " + tid + " ended without a result";
          if (capture({"sacct", "-n", "-X", "-P", "-j", tid, "-o", "State,ExitCode"}, acct) == 0 && !trim(acct).empty())
            t.last_error += " (sacct: " + trim(acct) + ")";
          const std::string tail = tail_lines((work / "logs" / (t.fingerprint + "." + job_id + ".err")).string(), 3);
          if (!tail.empty()) t.last_error += ": " + tail;
          std::fprintf(stderr, "runqueue: %s: %s\n", t.job->label.c_str(), t.last_error.c_str());
        }
      p.running = running;
      int resubmit_later = 0;
      for (std::size_t i : finished) {
        const Task& t = tasks[to_submit[i]];
        std::error_code ec;
        if (!(fs::file_size(work / "results" / (t.fingerprint + ".json"), ec) > 0 && !ec)) ++resubmit_later;
      }
      p.pending = pending + resubmit_later;
      if (progress) progress(p);
      if (state.empty() && finished.size() == to_submit.size()) break;
      std::this_thread::sleep_for(std::chrono::duration<double>(s.poll_s));
    }
    std::vector<std::size_t> again;
    for (std::size_t k : to_submit) {
      Task& t = tasks[k];
      std::error_code ec;
      if (fs::file_size(work / "results" / (t.fingerprint + ".json"), ec) > 0 && !ec) continue;
      if (t.attempts <= s.max_retries) {
        again.push_back(k);
        ++p.retries;
        std::fprintf(stderr, "runqueue: resubmitting %s (attempt %d of %d)\n", t.job->label.c_str(), t.attempts + 1,
                     s.max_retries + 1);
      } else {
        ++p.failed;
        --p.pending;
        given_up += (given_up.empty() ? "" : "; ") + t.job->label + " (" + t.last_error + ")";
      }
    }
    if (progress) progress(p);
    to_submit = std::move(again);
  }
  return given_up.empty() ? std::string() : "jobs failed after " + std::to_string(s.max_retries) + " retries: " + given_up;
}

}  // namespace milltwin::runqueue::detail
