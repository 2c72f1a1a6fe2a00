// milltwin::liggghts — a constant-speed attritor twin handed to LIGGGHTS (an MPI DEM code)
// and its outputs read back: for mills too big for one node, run by `mpirun -np N liggghts`.
//
// export_deck writes, into one folder, a LIGGGHTS input deck (in.milltwin) with the same
// contact model as the twin (Hertz normal force with the same restitution damping, tangential
// history with Coulomb's limit, rolling friction `cdt`), the vial as LIGGGHTS primitive walls,
// the impeller as an STL surface generated from the twin's capsules, the settled state as
// the initial positions (bed.data), the impeller turned by `fix move/mesh`, and a 1 ms series
// of the impeller's torque (drive power) and the balls' kinetic energies. import_run reads
// that series back into the twin's per-window drive power.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "milltwin/twin/twin.hpp"

namespace milltwin::liggghts {

using dem::Result;

struct ExportOptions {
  int stl_sides = 24;   // facets around each capsule (impeller shaft and bars)
  int stl_cap_rings = 6;  // latitude rings of each capsule's hemispherical end
  double skin_m = 0.0005;  // LIGGGHTS neighbor skin
  std::string config_text;  // the mill file's text with its --set lines, kept in the deck's header
  // LIGGGHTS's rolling friction for both pairs: "" (each pair's counterpart: the twin's
  // "relative" -> cdt, "epsd" -> epsd, the same law with the rolling dashpot
  // coefficientRollingViscousDamping = eta_r; "own" has none, -> cdt with a note), or "cdt",
  // "epsd", "epsd2" (Ai et al.'s spring with k_r = k_t R*^2 and no dashpot) for both pairs.
  std::string rolling_form;
};

// The twin's rolling model of a pair ("own", "relative", "epsd"): its own, else the file's.
std::string twin_rolling_model(const dem::InteractionSettings& pair, const std::string& file_default);
// The LIGGGHTS rolling form a pair of the twin runs as (the rule of ExportOptions::rolling_form);
// `file_default` is the mill file's contact.rolling_model.
std::string liggghts_rolling_form(const dem::InteractionSettings& pair, const std::string& file_default,
                                  const std::string& forced = "");

// What export wrote besides the files: the run's spans, for import (DIR/milltwin-export.json).
struct ExportSummary {
  std::vector<std::string> files;
  int balls = 0, stl_triangles = 0;
  double stl_max_radius_error_m = 0;  // how far inside the true capsule the facets lie, at most
  std::int64_t spinup_steps = 0, measuring_steps = 0, steps_per_sample = 0;
};

// Refuses what LIGGGHTS cannot run the twin's way: a responsive impeller (its speed follows a
// torque law and its axis may move; LIGGGHTS's move/mesh only prescribes motion), a vial that
// moves (planetary, shaker), a reduced twin's scaled speeds are fine.
// What of the config alone keeps it from LIGGGHTS (export_deck's refusals that need no
// state): the reason, naming the file and key, or "" when it exports.
std::string export_refusal(const twin::MillConfig& c);
Result<ExportSummary> export_deck(const twin::MillConfig& c, const twin::SettledState& state, const std::string& dir,
                                  const ExportOptions& o = {});

struct ImportedWindow {
  double t0_s = 0, t1_s = 0, drive_power_W = 0, torque_Nm = 0, kinetic_J = 0, rotational_J = 0;
};
struct ImportedRun {
  std::string config, source, kind;
  int balls = 0, ranks = 0;
  double speed_rpm = 0, spinup_s = 0, sim_time_s = 0, wall_s = 0, time_step_s = 0;
  std::int64_t steps = 0;
  std::vector<ImportedWindow> windows;
  twin::MeanStd drive_power_W, torque_Nm;  // over the window means
  double drive_power_sem_W = 0;             // std / sqrt(windows)
  double power_1ms_std_W = 0;               // over the 1 ms samples of the measuring time
  double kinetic_mean_J = 0, rotational_mean_J = 0;  // over the measuring time's samples
};
// Reads DIR/milltwin-export.json, DIR/series_1ms.txt and DIR/log.liggghts (wall time,
// ranks). Errors name the file and line.
Result<ImportedRun> import_run(const std::string& dir);

}  // namespace milltwin::liggghts
