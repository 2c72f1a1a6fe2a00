// Synthetic bursts that imitate the attritor's drive (docs/science.md §6): the main
// oscillation at one impeller revolution, torque and power in phase and speed in
// opposite phase (the drive's torque–speed law), a weaker high-frequency line,
// noise, and jams — a torque spike with a speed dip lasting tens of ms.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace milltwin::synth {

struct DriveBurstParams {
  double setpoint_rpm = 400;
  double duration_s = 10;
  double sample_period_s = 1e-3;
  double t0_s = 0;
  double mean_torque_Nm = 4.0;
  double revolution_torque_amplitude_Nm = 0.6;  // at 1 / revolution period
  double law_slope_Nm_per_rpm = -0.2;           // torque change per rpm of speed change
  double hf_frequency_Hz = 83;                  // the empty-mill line the DEM does not show
  double hf_torque_amplitude_Nm = 0.1;
  double torque_noise_Nm = 0.05;
  double rpm_noise = 0.1;
  double jams_per_s = 0.3;
  double jam_torque_Nm = 2.0;
  double jam_duration_s = 0.03;
  std::uint64_t seed = 1;
};

struct DriveBurst {
  std::vector<double> t_s, rpm, torque_Nm, power_W;
};

DriveBurst synthesize_drive_burst(const DriveBurstParams& p);

// Indicator drift with milling time for a batch (docs/science.md §6): a powder softer
// than the media raises mean torque and oscillation as it refines; a harder
// component starts higher and falls.
DriveBurstParams batch_burst_params(bool softer_than_media, double milling_time_h, std::uint64_t seed);

// Writes "time_s,rpm,torque_Nm,power_W" rows (or another delimiter/header).
struct CsvStyle {
  char delimiter = ',';
  bool bom = false, crlf = false, time_in_ms = false, with_power = true, extra_column = false;
  bool final_newline = true;
};
void write_csv(const std::string& path, const DriveBurst& burst, const CsvStyle& style = {});
std::string to_csv(const DriveBurst& burst, const CsvStyle& style = {});

}  // namespace milltwin::synth
