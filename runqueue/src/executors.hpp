// The executors behind run_jobs (private to the module).
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "milltwin/runqueue/runqueue.hpp"

namespace milltwin::runqueue::detail {

// One distinct job (jobs with the same fingerprint share it).
struct Task {
  std::string fingerprint;
  const Job* job = nullptr;
  std::vector<std::size_t> indices;  // the jobs it stands for
  int attempts = 0;
  std::string last_error;
};

// Each runs every task to a result in WORK/results/FP.json (or gives up on it after
// max_retries resubmissions) and returns an error naming the tasks given up on, or "".
std::string run_local(std::vector<Task>& tasks, const Settings& s, Progress& p,
                      const std::function<void(const Progress&)>& progress);
std::string run_slurm(std::vector<Task>& tasks, const Settings& s, Progress& p,
                      const std::function<void(const Progress&)>& progress);

bool read_file(const std::string& path, std::string& out);
bool write_file_atomically(const std::string& path, const std::string& text);
std::string tail_lines(const std::string& path, int n);

}  // namespace milltwin::runqueue::detail
