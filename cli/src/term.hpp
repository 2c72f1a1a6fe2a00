// Terminal helpers: a progress bar on stderr only when it is a terminal.
#pragma once

#include <chrono>
#include <cstddef>
#include <string>

namespace milltwin::cli {

class Progress {
 public:
  // Shown only when stderr is a terminal and `enabled`.
  Progress(std::string what, std::size_t total, bool enabled);
  ~Progress();
  void update(std::size_t done, const std::string& detail = {});
  void finish();

 private:
  std::string what_;
  std::size_t total_;
  bool shown_;
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_;
};

}  // namespace milltwin::cli
