#include "milltwin/dem/ball_state_file.hpp"

#include <cinttypes>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>

namespace milltwin::dem {

namespace {

std::string hex_float(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%a", v);
  return b;
}

// Reads one whitespace-separated token; empty at the end of the file.
std::string token(std::FILE* f) {
  char b[128] = {0};
  return std::fscanf(f, "%127s", b) == 1 ? std::string(b) : std::string();
}

}  // namespace

Status write_ball_state_file(const std::string& path, const BallStateFileKind& kind, const BallStateFile& file) {
  if (file.values.size() != kind.value_names.size())
    return Error{path + ": " + std::to_string(file.values.size()) + " header values for " +
                 std::to_string(kind.value_names.size()) + " names"};
  const std::string tmp = path + ".tmp";
  {
    std::ofstream o(tmp, std::ios::trunc);
    if (!o) return Error{path + ": cannot write"};
    char fp[32];
    std::snprintf(fp, sizeof fp, "%016" PRIx64, file.fingerprint);
    o << kind.first_line << "\nfingerprint " << fp << "\n";
    for (std::size_t k = 0; k < kind.value_names.size(); ++k)
      o << kind.value_names[k] << ' ' << hex_float(file.values[k]) << '\n';
    o << kind.count_name << ' ' << file.balls.size() << "\n";
    for (const BallState& b : file.balls)
      o << hex_float(b.x_m.x) << ' ' << hex_float(b.x_m.y) << ' ' << hex_float(b.x_m.z) << ' '
        << hex_float(b.v_m_per_s.x) << ' ' << hex_float(b.v_m_per_s.y) << ' ' << hex_float(b.v_m_per_s.z) << ' '
        << hex_float(b.w_rad_s.x) << ' ' << hex_float(b.w_rad_s.y) << ' ' << hex_float(b.w_rad_s.z) << ' '
        << hex_float(b.radius_m) << '\n';
    if (!o) return Error{path + ": write failed"};
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) return Error{path + ": " + ec.message()};
  return Ok{};
}

Result<BallStateFile> read_ball_state_file(const std::string& path, const BallStateFileKind& kind) {
  std::FILE* f = std::fopen(path.c_str(), "r");
  if (!f) return Error{path + ": cannot open"};
  BallStateFile file;
  bool ok = true;
  // the first line, word by word (the kind's name and its version)
  for (std::size_t at = 0; ok && at < kind.first_line.size();) {
    const std::size_t end = std::min(kind.first_line.find(' ', at), kind.first_line.size());
    ok = token(f) == kind.first_line.substr(at, end - at);
    at = end + 1;
  }
  ok = ok && token(f) == "fingerprint" && std::fscanf(f, "%" SCNx64, &file.fingerprint) == 1;
  for (std::size_t k = 0; ok && k < kind.value_names.size(); ++k) {
    ok = token(f) == kind.value_names[k];
    const std::string v = ok ? token(f) : std::string();
    char* end = nullptr;
    const double x = std::strtod(v.c_str(), &end);
    ok = ok && !v.empty() && end && *end == '\0';
    file.values.push_back(x);
  }
  std::size_t n = 0;
  ok = ok && token(f) == kind.count_name && std::fscanf(f, "%zu", &n) == 1;
  for (std::size_t i = 0; ok && i < n; ++i) {
    BallState b;
    ok = std::fscanf(f, "%la %la %la %la %la %la %la %la %la %la", &b.x_m.x, &b.x_m.y, &b.x_m.z, &b.v_m_per_s.x,
                     &b.v_m_per_s.y, &b.v_m_per_s.z, &b.w_rad_s.x, &b.w_rad_s.y, &b.w_rad_s.z, &b.radius_m) == 10;
    if (ok) file.balls.push_back(b);
  }
  std::fclose(f);
  if (!ok) return Error{path + ": not a " + kind.description + " (or truncated)"};
  return file;
}

}  // namespace milltwin::dem
