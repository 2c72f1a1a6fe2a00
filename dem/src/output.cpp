#include "milltwin/dem/output.hpp"

#include <cstdio>
#include <memory>
#include <string>

namespace milltwin::dem {

namespace {
struct FileCloser { void operator()(std::FILE* f) const { if (f) std::fclose(f); } };
using File = std::unique_ptr<std::FILE, FileCloser>;
Result<File> open_for_writing(const std::string& path) {
  File f(std::fopen(path.c_str(), "w"));
  if (!f) return Error{"cannot open " + path + " for writing"};
  return f;
}
Status finish(File& f, const std::string& path) {
  const bool bad = std::ferror(f.get()) != 0;
  const int rc = std::fclose(f.release());
  if (bad || rc != 0) return Error{"error writing " + path};
  return Ok{};
}
}  // namespace

Status write_series_csv(const Simulation& sim, const std::string& path) {
  auto opened = open_for_writing(path);
  if (!opened) return Error{opened.error()};
  File f = std::move(opened).value();
  std::FILE* o = f.get();
  std::fprintf(o, "t_end_s,dissipated_power_W");
  for (int b = 0; b < sim.body_count(); ++b) {
    const std::string& nm = sim.body_name(b);
    std::fprintf(o, ",%s.drive_power_W,%s.speed_rad_s,%s.torque_Nm", nm.c_str(), nm.c_str(), nm.c_str());
  }
  std::fprintf(o, "\n");
  for (const auto& s : sim.series()) {
    std::fprintf(o, "%.9g,%.9g", s.t_end_s, s.dissipated_power_W);
    for (std::size_t b = 0; b < s.drive_power_W.size(); ++b)
      std::fprintf(o, ",%.9g,%.9g,%.9g", s.drive_power_W[b], s.speed_rad_s[b], s.torque_Nm[b]);
    std::fprintf(o, "\n");
  }
  return finish(f, path);
}

const char* const kEventsCsvHeader =
    "ball,partner_kind,partner,start_s,duration_s,mean_normal_force_N,max_normal_force_N,dissipated_J,plastic_J\n";
const std::string kBallPartnerKind = "ball";

std::string event_csv_row(const ContactEvent& e, const std::string& partner_kind) {
  char tail[192];
  std::snprintf(tail, sizeof tail, ",%d,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g\n", e.partner, e.start_s, e.duration_s,
                e.mean_normal_force_N, e.max_normal_force_N, e.dissipated_J, e.plastic_J);
  return std::to_string(e.ball) + "," + partner_kind + tail;
}

Status write_events_csv(const Simulation& sim, const std::string& path) {
  auto opened = open_for_writing(path);
  if (!opened) return Error{opened.error()};
  File f = std::move(opened).value();
  std::FILE* o = f.get();
  std::fputs(kEventsCsvHeader, o);
  for (const auto& e : sim.events())
    std::fputs(event_csv_row(e, e.partner_kind == PartnerKind::ball ? kBallPartnerKind : sim.body_name(e.partner)).c_str(), o);
  return finish(f, path);
}

}  // namespace milltwin::dem
