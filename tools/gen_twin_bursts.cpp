// Synthetic drive bursts made by the twin itself: the responsive attritor twin at known
// parameters, one burst per ball load, its 1 ms motor speed and torque (a reduced twin's
// scaled back: speed x s, torque / s^4) plus drive-like Gaussian noise, power = T·w as the
// drive computes it. Test data for `milltwin calibrate drive` (data/bursts/twin-synthetic-loads).
//   milltwin-gen-twin-bursts CONFIG OUTDIR DURATION_S SEED LOAD_KG... [-- KEY=VALUE...]
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "milltwin/twin/twin.hpp"

int main(int argc, char** argv) {
  using namespace milltwin;
  if (argc < 6) {
    std::fprintf(stderr, "usage: %s CONFIG OUTDIR DURATION_S SEED LOAD_KG... [-- KEY=VALUE...]\n", argv[0]);
    return 1;
  }
  const std::string config = argv[1], outdir = argv[2];
  const double duration = std::atof(argv[3]);
  const auto seed = std::strtoull(argv[4], nullptr, 10);
  std::vector<double> loads;
  std::vector<std::string> sets;
  int i = 5;
  for (; i < argc && std::string(argv[i]) != "--"; ++i) loads.push_back(std::atof(argv[i]));
  for (++i; i < argc; ++i) sets.push_back(argv[i]);
  std::filesystem::create_directories(outdir);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  // drive-like noise (1 sigma): the speed encoder's 0.5 rpm, the torque estimate's 0.05 N m
  const double rpm_noise = 0.5, torque_noise = 0.05;
  for (double load : loads) {
    std::vector<std::string> s = sets;
    char buf[64];
    std::snprintf(buf, sizeof buf, "balls.load_kg=%g", load);
    s.push_back(buf);
    auto c = twin::load_config(config, s);
    if (!c) {
      std::fprintf(stderr, "%s\n", c.error().c_str());
      return 1;
    }
    twin::RunOptions o;
    o.measuring_s = duration;
    auto r = twin::run(*c, o);
    if (!r) {
      std::fprintf(stderr, "%s\n", r.error().c_str());
      return 1;
    }
    const double sc = c->length_scale, s4 = sc * sc * sc * sc;
    std::snprintf(buf, sizeof buf, "twin_load%.2fkg.csv", load);
    const auto path = std::filesystem::path(outdir) / buf;
    std::ofstream out(path);
    out << "t_s,rpm,torque_Nm,power_W\n";
    const auto body = static_cast<std::size_t>(r->driven_body);
    for (std::size_t k = 0; k < r->series.size(); ++k) {
      const auto& smp = r->series[k];
      const double rpm = smp.speed_rad_s[body] * 60.0 / (2 * std::numbers::pi) * sc + rpm_noise * n01(rng);
      const double torque = smp.torque_Nm[body] / s4 + torque_noise * n01(rng);
      char line[128];
      std::snprintf(line, sizeof line, "%.3f,%.3f,%.4f,%.3f\n", static_cast<double>(k) * 1e-3, rpm, torque,
                    torque * rpm * 2 * std::numbers::pi / 60.0);
      out << line;
    }
    std::fprintf(stderr, "%s: %zu samples, %d balls, twin drive power %.3g W (reduced), %.1f s wall\n", path.c_str(),
                 r->series.size(), r->balls, r->drive_power_W.mean, r->wall_s);
  }
  return 0;
}
