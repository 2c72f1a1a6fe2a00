#include "dem_stability.hpp"

#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <cmath>
#include <cstdio>

namespace milltwin::cli {

double hertz_contact_time_s(const twin::MillConfig& c, double v) {
  const auto& m = c.ball_material;
  const double R = c.ball_radius_m;
  const double mass = m.density_kg_per_m3 * 4.0 / 3.0 * M_PI * R * R * R;
  const double m_eff = mass / 2, R_eff = R / 2;
  const double E_eff = m.youngs_modulus_Pa / (2 * (1 - m.poisson_ratio * m.poisson_ratio));
  return 2.868 * std::pow(m_eff * m_eff / (R_eff * E_eff * E_eff * v), 0.2);
}

std::optional<std::string> time_step_problem(const twin::MillConfig& c) {
  const double tc = hertz_contact_time_s(c, kStabilityImpactSpeed_m_per_s);
  const double max_dt = tc / kStepsPerContact;
  if (c.time_step_s <= max_dt) return std::nullopt;
  char msg[512];
  std::snprintf(msg, sizeof msg,
                "run.time_step_s = %.3g s is too long for a stable integration: a Hertz contact of two %.2f mm "
                "balls at %.0f m/s lasts %.3g s, and a contact needs at least %.0f steps (run.time_step_s <= %.3g s)",
                c.time_step_s, 2e3 * c.ball_radius_m, kStabilityImpactSpeed_m_per_s, tc, kStepsPerContact, max_dt);
  return std::string(msg);
}

std::optional<std::string> result_problem(const twin::RunResult& r) {
  const double terms[] = {r.dissipated_W.mean, r.screened_W.mean, r.drive_power_W.mean, r.work_in_J,
                          r.kinetic_change_J, r.potential_change_J, r.elastic_change_J, r.dissipated_J};
  for (double t : terms)
    if (!std::isfinite(t))
      return std::string("the run's state became non-finite (NaN or infinite powers or energies): the integration "
                         "was unstable; shorten run.time_step_s");
  const double residual = r.work_in_J - (r.kinetic_change_J + r.potential_change_J + r.elastic_change_J + r.dissipated_J);
  const double scale = std::max({std::fabs(r.work_in_J), std::fabs(r.dissipated_J), std::fabs(r.kinetic_change_J),
                                 std::fabs(r.potential_change_J), std::fabs(r.elastic_change_J)});
  if (scale > 0 && std::fabs(residual) > 0.25 * scale) {
    char msg[384];
    std::snprintf(msg, sizeof msg,
                  "the run's energy books do not balance (work in %.4g J, kinetic %+.4g J, potential %+.4g J, elastic "
                  "%+.4g J, dissipated %.4g J: residual %.3g J): the integration was unstable; shorten "
                  "run.time_step_s",
                  r.work_in_J, r.kinetic_change_J, r.potential_change_J, r.elastic_change_J, r.dissipated_J, residual);
    return std::string(msg);
  }
  return std::nullopt;
}

std::optional<std::string> config_file_problem(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return std::string("cannot open: ") + std::strerror(errno);
  if (!S_ISREG(st.st_mode)) return std::string("not a regular file (a mill file is a TOML text file)");
  if (st.st_size > kMaxConfigBytes)
    return "is " + std::to_string(st.st_size) + " bytes; a mill file is at most " + std::to_string(kMaxConfigBytes) +
           " bytes";
  return std::nullopt;
}

std::optional<twin::MillConfig> load_mill_file(const std::string& path, const std::vector<std::string>& sets,
                                               TimeStepCheck step) {
  if (const auto p = config_file_problem(path)) {
    std::fprintf(stderr, "%s: %s\n", path.c_str(), p->c_str());
    return std::nullopt;
  }
  auto cfg = twin::load_config(path, sets);
  if (!cfg) {
    std::fprintf(stderr, "%s\n", cfg.error().c_str());
    return std::nullopt;
  }
  if (step == TimeStepCheck::check)
    if (const auto p = time_step_problem(*cfg)) {
      std::fprintf(stderr, "%s: %s\n", path.c_str(), p->c_str());
      return std::nullopt;
    }
  return std::move(cfg).value();
}

}  // namespace milltwin::cli
