// Runs a shell command for the tests that drive milltwin as a user would (its stdout back,
// its exit status through `status`).
#pragma once

#include <sys/wait.h>

#include <cstdio>
#include <string>

namespace testshell {

inline std::string run(const std::string& cmd, int* status = nullptr) {
  std::string out;
  FILE* p = popen(cmd.c_str(), "r");
  char buf[4096];
  std::size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  const int st = pclose(p);
  if (status) *status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return out;
}

}  // namespace testshell
