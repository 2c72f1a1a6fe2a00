// milltwin::hopper — the vibrating miniature hopper (docs/hopper.md): a cylinder over a cone
// over an outlet tube, filled with beads, shaken vertically by a loudspeaker,
// z(t) = A1 sin(2 pi f t) + A2 sin(2 pi f2 t); the beads that fall out of the outlet are
// counted at a plane below it. Its discharge rate is what the experiment measures.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "milltwin/dem/ball_state_file.hpp"
#include "milltwin/dem/material.hpp"
#include "milltwin/dem/result.hpp"
#include "milltwin/dem/step_profile.hpp"
#include "milltwin/dem/vec3.hpp"

namespace milltwin::hopper {

struct SizeBin {
  double diameter_m = 0;
  double number_fraction = 0;
};

struct HopperConfig {
  std::string path;  // the file it was read from
  std::string name;
  // geometry (z = 0 at the outlet's top, where the cone ends)
  double cylinder_diameter_m = 1.6e-3;
  double cylinder_height_m = 4e-3;
  double cone_half_angle_deg = 30;   // from the vertical
  double outlet_diameter_m = 0.3e-3;
  double outlet_length_m = 0.5e-3;
  double sink_below_outlet_m = 0.6e-3;  // the counting plane, below the outlet at its lowest
  // discharge phase only (not settle keys): the counting plane's footprint (0: the
  // cylinder's radius, the hopper's shadow) and a lid on the cylinder's top
  double count_radius_m = 0;
  bool lid = false;
  // beads
  int particles = 20000;
  std::vector<SizeBin> size_bins;    // one bin of 50 um: mono-disperse
  dem::MaterialSettings bead, wall;  // as given (unsoftened)
  // contact
  double youngs_modulus_scale = 1e-4;  // softening of both moduli (E and G), see docs/hopper.md
  dem::InteractionSettings particle_particle{0.9, 0.7, 0.001};
  dem::InteractionSettings particle_wall{0.9, 0.01, 0.001};
  // vibration
  double frequency_Hz = 120, amplitude_m = 0.31e-3;
  double frequency2_Hz = 0, amplitude2_m = 0;  // the modulating second sine (0: none)
  double ramp_periods = 5;  // the amplitude rises from 0 over this many periods of frequency_Hz (0: full at t = 0)
  // run
  double time_step_s = 0;            // 0: time_step_fraction of the softened Rayleigh time
  double time_step_fraction = 0.2;
  double skin_fraction = 0.2;        // Verlet skin, of the smallest bead's diameter
  double settle_s = 0.03;            // settling with the outlet shut, no vibration
  double duration_s = 0.3;           // discharge, at most
  double rate_bin_s = 0.005;         // bins of the discharge-rate series
  double steady_from_fraction = 0.1, steady_to_fraction = 0.9;  // of the discharged count
  double jam_time_s = 0.03;          // no discharge for this long: jammed
  double snapshot_interval_s = 0.01; // ParaView snapshots with --out (0: none)
  int seed = 1;

  // the moduli the engine uses (softened)
  dem::MaterialSettings bead_softened() const;
  dem::MaterialSettings wall_softened() const;
  double smallest_diameter_m() const;
  double largest_diameter_m() const;
  double rayleigh_time_s() const;    // of the smallest bead, softened moduli
  double time_step() const;          // the step used
  double ramp_s() const;             // ramp_periods / frequency_Hz (0 without a ramp)
  double footprint_radius_m() const; // count_radius_m, or the cylinder's radius
};

// Reads a hopper file. `sets`: "key=value" overrides (TOML values) applied before checking.
// Errors name the place: "FILE:LINE: key ..." or "--set key ...".
dem::Result<HopperConfig> load_config(const std::string& path, const std::vector<std::string>& sets = {});

// A settled fill: the beads where settling left them (outlet shut, speaker still).
using SettledBead = dem::BallState;
// Seeded insertion (run.seed) on a jittered lattice from the shut outlet up, settled for
// run.settle_s under gravity.
dem::Result<std::vector<SettledBead>> settle(const HopperConfig& c, int threads = 0, double* wall_s = nullptr,
                                            const std::function<void(double fraction)>& progress = {});

// The settled-fill cache (`hopper run --settled FILE`): settling depends only on the scene,
// the beads, the contact, the step and the settle keys (not on the vibration or the run
// length), so one fill serves every frequency. settle_fingerprint hashes those keys;
// settled_fill reuses the fill in `path` when its fingerprint and bead count match, else
// settles (as `settle`) and writes it there (hex floats: a reused fill is bit-identical).
// The thread count is not keyed: the engine settles the same on any count.
std::uint64_t settle_fingerprint(const HopperConfig& c);
dem::Status save_settled(const std::vector<SettledBead>& beads, std::uint64_t fingerprint, const std::string& path);
dem::Result<std::vector<SettledBead>> load_settled(const std::string& path, std::uint64_t* fingerprint = nullptr);
dem::Result<std::vector<SettledBead>> settled_fill(const HopperConfig& c, const std::string& path, int threads = 0,
                                                  bool* reused = nullptr, double* settle_wall_s = nullptr,
                                                  const std::function<void(double fraction)>& progress = {});

struct RunOptions {
  // non-null: discharge from this fill instead of settling one (calibrate hopper settles
  // once and varies the coefficients of the discharge only)
  const std::vector<SettledBead>* settled = nullptr;
  double duration_s = 0;   // > 0: replaces run.duration_s
  int threads = 0;         // 0: OpenMP's default
  std::string out_dir;     // non-empty: rate CSV, SVG, ParaView snapshots here
  std::string settled_path; // non-empty (and `settled` null): the settled-fill cache file (settled_fill)
  std::string export_fill; // non-empty: the settled fill as text, one bead a line "x_m y_m z_m radius_m" (bench/hopper_liggghts.sh)
  bool profile = false;    // the discharge's step profile into RunResult::step_profile (the same bits)
  // called with the fraction of the work done (settling, then discharge)
  std::function<void(double fraction, const std::string& detail)> progress;
};

struct MeanStd {
  double mean = 0, std = 0;
};

struct RunResult {
  std::string config, name;
  dem::InteractionSettings particle_particle, particle_wall;  // the contacts it ran with (recorded in --json)
  int particles = 0;
  double frequency_Hz = 0, amplitude_m = 0, frequency2_Hz = 0, amplitude2_m = 0;
  double time_step_s = 0, rayleigh_time_s = 0;
  double settle_s = 0, sim_time_s = 0;  // discharge part simulated
  std::int64_t steps = 0;
  double wall_s = 0, settle_wall_s = 0;
  bool settled_reused = false;          // the fill came from the settled-fill cache
  double particle_steps_per_s = 0;      // discharge part
  int threads = 1;                      // the simulation's team size (RunOptions::threads resolved)
  dem::StepProfile step_profile;        // the discharge's, with RunOptions::profile (else empty)
  std::vector<double> discharge_times_s;
  std::vector<double> rate_t_s, rate_per_s;  // bins: centre, rate
  MeanStd discharge_rate_per_s;             // quasi-steady part
  double steady_t0_s = 0, steady_t1_s = 0;
  double discharged_fraction = 0;
  int spilled = 0, spilled_at_plane = 0;    // left the hopper other than through the outlet (at_plane: past the plane outside the footprint)
  double spilled_fraction = 0, spilled_energy_J = 0;
  std::vector<double> spilled_times_s;
  double ramp_s = 0;
  bool jammed = false;
  double jammed_at_s = -1;                  // time of the last discharge before the jam
  // energy books of the discharge part (sink_energy_J: all that left, the spilled included)
  double work_in_J = 0, dissipated_J = 0, sink_energy_J = 0, mechanical_change_J = 0, balance_residual_J = 0;
  std::vector<std::string> files;
};

dem::Result<RunResult> run(const HopperConfig& c, const RunOptions& o = {});

// The discharge rate's quasi-steady part from the discharge times: between the times the
// count reaches from and to of its final value; mean = count / span, std over the bins
// inside it. Exposed for the tests.
MeanStd steady_rate(const std::vector<double>& times_s, double bin_s, double from, double to, double* t0 = nullptr,
                    double* t1 = nullptr);

}  // namespace milltwin::hopper
