// milltwin::dem — files for people: ParaView snapshots (VTK XML, binary) and CSV
// time series / event logs. Errors as values: nothing here throws.
#pragma once

#include <string>
#include <vector>

#include "milltwin/dem/result.hpp"
#include "milltwin/dem/simulation.hpp"

namespace milltwin::dem {

enum class SnapshotFormat {
  vtp,         // VTK XML PolyData, binary (appended raw), balls and walls, with a .pvd time collection
  legacy_vtk,  // VTK legacy ASCII, the balls only (for tools that read nothing newer)
};

// Writes numbered ParaView snapshots. As vtp (the default), snapshot n is two files:
// `<prefix>_<n>.vtp`, the balls as points (ball_id, radius_m, speed_m_per_s,
// dissipated_power_W since the previous snapshot, velocity_m_per_s), and
// `<prefix>_walls_<n>.vtp`, every body's walls where they are at that time as polygons
// (body_id per polygon, the surface's velocity_m_per_s per point; unbounded planes as a
// square as wide as the scene); `<prefix>.pvd` lists them all by time (open that one).
// As legacy_vtk: `<prefix>_<n>.vtk`, the balls only.
class SnapshotWriter {
 public:
  explicit SnapshotWriter(std::string path_prefix, SnapshotFormat format = SnapshotFormat::vtp);
  // Returns the balls' file written.
  Result<std::string> write(const Simulation& sim);
  // Every file the last write() wrote (the .pvd with the first snapshot only).
  const std::vector<std::string>& last_written() const { return last_written_; }

 private:
  Result<std::string> write_xml(const Simulation& sim);
  Result<std::string> write_legacy(const Simulation& sim);
  std::vector<double> ball_power_W(const Simulation& sim);
  std::string prefix_;
  SnapshotFormat format_;
  int count_ = 0;
  double last_t_s_ = 0;
  std::vector<double> last_dissipated_J_;
  std::vector<std::string> last_written_;
  std::string collection_;  // the .pvd's entries so far
};

// The time series (one row per sample): t_end_s, dissipated_power_W, then for every body
// <name>.drive_power_W, <name>.speed_rad_s, <name>.torque_Nm.
Status write_series_csv(const Simulation& sim, const std::string& path);

// The event log (SimulationSettings::keep_events): one row per closed contact event.
Status write_events_csv(const Simulation& sim, const std::string& path);

// The event log's format, shared by write_events_csv and Simulation::open_event_log's
// streamed log: the header line, and one event's row (partner_kind: "ball" or the body's
// name), both ending in a newline.
extern const char* const kEventsCsvHeader;
extern const std::string kBallPartnerKind;
std::string event_csv_row(const ContactEvent& e, const std::string& partner_kind);

}  // namespace milltwin::dem
