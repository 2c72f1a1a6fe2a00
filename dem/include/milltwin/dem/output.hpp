// milltwin::dem — files for people: ParaView snapshots (VTK legacy, ASCII) and CSV
// time series / event logs. Errors as values: nothing here throws.
#pragma once

#include <string>
#include <vector>

#include "milltwin/dem/result.hpp"
#include "milltwin/dem/simulation.hpp"

namespace milltwin::dem {

// Writes numbered snapshots `<prefix>_<n>.vtk`: ball positions as points with radius,
// velocity, speed and the dissipated power per ball since the previous snapshot.
class SnapshotWriter {
 public:
  explicit SnapshotWriter(std::string path_prefix) : prefix_(std::move(path_prefix)) {}
  // Returns the file written.
  Result<std::string> write(const Simulation& sim);

 private:
  std::string prefix_;
  int count_ = 0;
  double last_t_s_ = 0;
  std::vector<double> last_dissipated_J_;
};

// The time series (one row per sample): t_end_s, dissipated_power_W, then for every body
// <name>.drive_power_W, <name>.speed_rad_s, <name>.torque_Nm.
Status write_series_csv(const Simulation& sim, const std::string& path);

// The event log (SimulationSettings::keep_events): one row per closed contact event.
Status write_events_csv(const Simulation& sim, const std::string& path);

}  // namespace milltwin::dem
