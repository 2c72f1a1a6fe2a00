#include "share.hpp"

#include <cstdlib>
#include <system_error>

#ifndef MILLTWIN_INSTALL_DATA_DIR
#define MILLTWIN_INSTALL_DATA_DIR "/usr/share/milltwin/data"
#endif

namespace milltwin::cli {

namespace fs = std::filesystem;

std::vector<fs::path> data_dir_candidates() {
  std::vector<fs::path> out;
  if (const char* env = std::getenv("MILLTWIN_DATA_DIR"); env && *env) out.emplace_back(env);
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const fs::path bin = exe.parent_path();
    out.push_back(bin.parent_path() / "share" / "milltwin" / "data");
    out.push_back(bin.parent_path().parent_path() / "data");
  }
  out.emplace_back(MILLTWIN_INSTALL_DATA_DIR);
  return out;
}

fs::path find_data_dir() {
  for (const auto& d : data_dir_candidates()) {
    std::error_code ec;
    if (fs::is_directory(d / "bursts", ec)) return d.lexically_normal();
  }
  return {};
}

}  // namespace milltwin::cli
