// milltwin::twin — mill twins on the DEM engine: a mill described by a TOML file
// (configs/mills/*.toml, keys in docs/twins.md), validated once at load, with `--set
// key=value` overrides checked the same way; the scene it builds (vial, impeller, balls
// filled by seeded random insertion and settled under gravity); a measuring run (spin-up,
// then windows) with the figures of docs/science.md §3 and §5; the settled state as a restart
// file; and the twin-against-measurement comparison the daemon calls after a burst.
//
// Errors are values (milltwin::Result, milltwin/base/result.hpp); a config error names the place
// ("mill.toml:12: impeller.speed_rpm must be in (0, 2000]", "--set balls.load_kg: ...").
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <stop_token>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "milltwin/dem/ball_state_file.hpp"
#include "milltwin/dem/dem.hpp"

namespace milltwin::twin {

using milltwin::Result;
using dem::Status;

// The friction rows of docs/science.md §3 (rolling-ball experiments), by coating name:
// "steel" (no powder) 0.25/0.01, "AlMgO" 0.30/0.05, "AlB4C" 0.34/0.07, "sand" 0.60/0.09.
struct FrictionRow {
  const char* name;
  double static_friction;
  double rolling_friction;
};
const std::vector<FrictionRow>& friction_table();

enum class Drive { constant, responsive };

// Everything a twin run needs, in SI units (the TOML file is in mm, rpm, kg; see
// load_config for the keys). Lengths are the full-size mill's; `length_scale` < 1 makes a
// reduced twin (see reduced_*).
// mill.kind: which machine the twin is. Its name in files and JSON is mill_kind_name().
enum class MillKind { attritor, planetary, shaker };
inline constexpr MillKind kMillKinds[] = {MillKind::attritor, MillKind::planetary, MillKind::shaker};
constexpr std::string_view mill_kind_name(MillKind k) {
  switch (k) {
    case MillKind::attritor: return "attritor";
    case MillKind::planetary: return "planetary";
    case MillKind::shaker: return "shaker";
  }
  return "attritor";
}
constexpr std::optional<MillKind> parse_mill_kind(std::string_view name) {
  for (MillKind k : kMillKinds)
    if (mill_kind_name(k) == name) return k;
  return std::nullopt;
}

struct MillConfig {
  std::string source;            // the file it came from
  std::string name;              // mill.name
  MillKind kind = MillKind::attritor;  // mill.kind
  bool is_attritor() const { return kind == MillKind::attritor; }

  // vial (docs/science.md §4); height is the length along the vial's axis (the shaker's lies
  // horizontal)
  double vial_radius_m = 0.0508;
  double vial_height_m = 0.0925;
  // planetary (mill.kind = "planetary"): the vial stands on the sun wheel at sun_radius_m
  // from its axis, both axes vertical; the sun wheel turns at sun_speed_rpm and the vial
  // turns vial_speed_ratio times as fast relative to it (negative: counter-rotating).
  struct Planetary {
    double sun_speed_rpm = 300;
    double sun_radius_m = 0.15;
    double vial_speed_ratio = -2;
    // planetary.jars: how many jars the mill carries (the PM 400: four). The twin models
    // one jar; E_d of the mill would be jars x one jar's (an open assumption: the doses
    // quote one jar's E_d with one jar's powder). Reported beside, never folded in.
    int jars = 1;
  } planetary;
  // shaker (mill.kind = "shaker"): the vial's axis horizontal (world x), the clamp moving
  // on a periodic three-dimensional figure-eight at frequency_rpm cycles per minute:
  // x = axial sin(w t), y = lateral (cos(w t) - 1), z = vertical sin(2 w t).
  struct Shaker {
    double frequency_rpm = 1054;
    double axial_amplitude_m = 0.025;
    double lateral_amplitude_m = 0.006;
    double vertical_amplitude_m = 0.006;
  } shaker;
  // impeller (docs/science.md §4; heights are assumptions)
  Drive drive = Drive::constant;
  double speed_rpm = 400;
  double shaft_radius_m = 0.0126;
  double shaft_bottom_m = 0.0063;
  double bar_half_length_m = 0.02595;  // axis to tip
  double bar_radius_m = 0.0052;
  std::vector<double> bar_heights_m{0.012, 0.024, 0.036, 0.048};
  double bar_angle_step_deg = 90;
  double impeller_density_kg_per_m3 = 7800;
  std::string inertia_label = "B";     // A, B, C: own inertia x1, x2, x3 (docs/science.md §5)
  double inertia_kg_m2_override = 0;   // > 0: used instead of the label
  dem::TorqueLaw torque_law;           // responsive (SI, rad/s)
  double drag_Nm_s_per_rad = 0;
  // Lateral play of the responsive impeller's shaft (docs/science.md §5): a spring–damper on
  // the axis's sideways offset, stiff enough that lateral_play_force_N moves it by the play.
  double lateral_play_m = 0;           // 0: no play
  double lateral_play_force_N = 1000;
  double lateral_damping_ratio = 1.0;
  // impeller.lateral_model: "free_clearance" (default: the shaft moves freely within the
  // play and meets the opening's edge, a stiff stop with restitution) or "spring" (the
  // centring spring–damper above).
  std::string lateral_model = "free_clearance";
  double lateral_stop_stiffness_N_per_m = 1e8;
  double lateral_stop_restitution = 0.6;
  // impeller.shaft_length_mm: the whole shaft (through the lid to the coupling), for the
  // impeller's own mass and inertia; 0: from shaft_bottom to the lid.
  double shaft_length_m = 0;
  // balls
  double ball_load_kg = 1.8;
  double ball_radius_m = 4.75e-3;
  int ball_count_override = 0;         // balls.count > 0: used instead of load_kg
  dem::MaterialSettings ball_material;  // steel
  dem::MaterialSettings wall_material;  // steel
  std::string coating = "steel";
  // contact.rolling_model: "relative" (relative rotation and R*, LIGGGHTS's cdt; the
  // default, docs/dem.md), "own" (each ball's own w and radius) or "epsd" (Ai et al.'s
  // rolling spring-dashpot); see dem::RollingModel. contact.<pair>.rolling_model overrides
  // it per pair (InteractionSettings::rolling_model).
  std::string rolling_model = "relative";
  dem::InteractionSettings ball_ball, ball_wall;
  // powder (per gram figures; no powder in the DEM)
  double powder_mass_g = 50;
  // fill and settling
  std::uint64_t seed = 1;
  double fill_height_m = 0.2;          // top of the insertion region (the settling lid)
  double settle_min_s = 0.15, settle_max_s = 1.0;
  double settle_speed_m_per_s = 0.02;  // settled when the balls' RMS speed is below
  // run
  double time_step_s = 1e-6;
  double spinup_s = 0.2;
  int windows = 5;
  double window_s = 0.1;
  double screening_force_N = 1000;
  // reduced twin: lengths x s, ball count x s^3, speeds / s, torque law (see reduced_law)
  double length_scale = 1.0;

  int ball_count() const;          // at this length scale
  double own_inertia_kg_m2() const;  // of the impeller (steel shaft and bars), at this scale
  double own_mass_kg() const;        // of the impeller, at this scale
  double inertia_kg_m2() const;      // label x own, or the override
  // The mass that moves sideways with lateral play: own mass x the same factor as the
  // rotational inertia (label A/B/C: x1/x2/x3; an override: override / own inertia).
  double lateral_mass_kg() const;
  double ball_mass_kg() const;
  // Hash of what the settled state depends on (geometry, balls, materials, fill, time step).
  std::uint64_t settle_fingerprint() const;
};

// The vial surface that powder coats (docs/science.md §2), m²: attritor wall and bottom;
// planetary wall; shaker wall, top and bottom.
double coated_vial_area_m2(const MillConfig& c);

// Reads and validates a mill file, then applies the overrides ("key=value", the value
// parsed as TOML, else taken as a string) and validates again. Unknown keys, wrong types
// and out-of-range values are errors naming file:line (or "--set") and the key.
Result<MillConfig> load_config(const std::string& path, const std::vector<std::string>& overrides = {});
// The same from TOML text already in memory (`name` stands for the file in messages).
Result<MillConfig> parse_config(const std::string& name, const std::string& text,
                                const std::vector<std::string>& overrides = {});

// A ball's state, enough to restart it.
using BallState = dem::BallState;
struct SettledState {
  std::uint64_t fingerprint = 0;
  double settle_time_s = 0;  // how long settling took (simulated)
  std::vector<BallState> balls;
};
// Fills the vial by seeded random insertion (no overlaps, balls at rest) up to
// fill.height_mm and lets the balls settle under gravity with the impeller at rest.
Result<SettledState> settle(const MillConfig& c, int threads = 0);
// Restart files: text, every double as a C99 hex float, so a reload is exact.
Status save_settled(const SettledState& s, const std::string& path);
Result<SettledState> load_settled(const std::string& path);
// Loads `path` when it exists and matches the config's fingerprint; otherwise settles and,
// when `path` is non-empty, saves it there. `reused` says which happened.
Result<SettledState> settled_state(const MillConfig& c, const std::string& path, int threads, bool* reused = nullptr);

// The driven scene: vial (body 0: fixed in the attritor, prescribed motion in the
// planetary and the shaker), impeller (body 1, attritor only; -1 otherwise), balls from
// `state`.
// The driven scene's bodies as build_scene adds them: the vial, then (attritor) the impeller.
std::vector<dem::BodySettings> mill_bodies(const MillConfig& c);

struct Scene {
  dem::Simulation sim;
  int vial = 0, impeller = 1;
  int driven() const { return impeller >= 0 ? impeller : vial; }  // the body the drive turns
};
Result<Scene> build_scene(const MillConfig& c, const SettledState& state, int threads = 0);

struct RunOptions {
  int threads = 0;
  std::optional<double> measuring_s;  // replaces windows x window_s (windows kept, each shorter)
  std::string restart_path;           // settled-state cache; empty: settle every time
  std::string out_dir;                // non-empty: VTK snapshots written during the run
  std::string event_log_path;         // non-empty: every event closed in the measuring time, as CSV
  // Called every simulated millisecond: (simulated s done, simulated s total).
  std::function<void(double, double)> progress;
  // Checked every simulated millisecond: once stop is requested, run (and ensembles and
  // comparisons built on it) returns the error kStoppedMessage instead of a result.
  std::stop_token stop;
};
inline constexpr const char* kStoppedMessage = "stopped (the run's stop token was requested)";

struct MeanStd {
  double mean = 0, std = 0;
};
// Mean and sample standard deviation (n - 1); {0, 0} for no values, std 0 for one.
MeanStd mean_std(const std::vector<double>& v);
struct Window {
  double t0_s = 0, t1_s = 0, dissipated_W = 0, screened_W = 0, drive_power_W = 0;
  double motor_power_W = 0;  // the motors' T w (all driven bodies)
  double damper_W = 0;       // the lateral damper's (and stop's) dissipation per second
  double plastic_W = 0;      // of dissipated_W, the plastic work's (thornton contacts; 0 otherwise)
};
// Event histograms (log bins of the engine's EventStatistics), differenced to the
// measuring time. Bin b covers [edges[b], edges[b+1]).
struct Histograms {
  std::vector<double> force_edges_N, duration_edges_s;  // bins + 1 edges
  std::vector<std::int64_t> force_counts, duration_counts;
  std::vector<double> force_energy_J, duration_energy_J;
  std::vector<double> force_plastic_J;  // of force_energy_J, the plastic work (thornton contacts)
  // By the event's own dissipated energy (the spectrum): bins + 1 edges, counts, the energy
  // of all events in each bin, and of those the screening keeps (mean force at most
  // run.screening_force_N).
  std::vector<double> energy_edges_J;
  std::vector<std::int64_t> energy_counts;
  std::vector<double> energy_dissipated_J, energy_kept_J;
  // fraction of the dissipated energy in events below edges[b+1]
  std::vector<double> cumulative_fraction_by_force() const;
  std::vector<double> cumulative_fraction_by_duration() const;
};

// The contact models and coefficients a run ran with (`contact` in the JSON of dem run and
// dem compare, result_json.hpp).
struct ContactRecord {
  std::string coating;  // contact.coating (the friction table's row)
  dem::RollingModel rolling_model = dem::RollingModel::own;  // contact.rolling_model (pairs without their own)
  dem::InteractionSettings ball_ball, ball_wall;
};
ContactRecord contact_record(const MillConfig& c);

struct RunResult {
  std::string config;          // mill.name
  ContactRecord contact;
  std::string source;
  MillKind kind = MillKind::attritor;  // mill.kind
  int driven_body = 1;         // index of the driven body in the series (impeller; vial without one)
  std::string driven_name = "impeller";
  int balls = 0;
  double ball_load_kg = 0, powder_mass_g = 0, length_scale = 1;
  int jars = 1;                // planetary.jars (1 for the other kinds)
  bool settled_reused = false;
  double settle_time_s = 0;
  double sim_time_s = 0;       // driven time (spin-up + measuring)
  double wall_s = 0;           // of the driven part
  std::int64_t steps = 0;
  std::vector<Window> windows;
  MeanStd dissipated_W, screened_W, drive_power_W;  // over the window means
  MeanStd plastic_W;      // of dissipated_W, the plastic work's (0 without thornton contacts)
  double plastic_J = 0;   // the plastic work over the measuring time
  MeanStd motor_power_W;  // T w at the motor(s), over the window means
  MeanStd damper_W;       // the lateral damper's power, over the window means (0 without play)
  // screened power (mean over the windows) at 0.5x and 2x run.screening_force_N, same run
  double screening_half_threshold_W = 0, screening_double_threshold_W = 0;
  // over the 1 ms samples of the measuring time (the impeller's; attritor only)
  double rpm_mean = 0, rpm_std = 0, rpm_min = 0, rpm_max = 0;
  double torque_mean_Nm = 0, torque_std_Nm = 0, torque_min_Nm = 0, torque_max_Nm = 0;
  double dissipated_1ms_std_W = 0;
  // energy books over the measuring time
  double work_in_J = 0, kinetic_change_J = 0, potential_change_J = 0, elastic_change_J = 0, dissipated_J = 0;
  // the driven bodies' side: the motors' work (integral of T w dt), what it went into
  // besides the balls (the bodies' kinetic energy, the lateral spring/stop's energy, the
  // lateral damper and the bearing drag), and the balance that closes on the motor's work:
  // motor_work - (work_on_balls + body changes + damper + drag)
  double motor_work_J = 0, work_on_balls_J = 0, body_kinetic_change_J = 0, lateral_elastic_change_J = 0;
  double damper_dissipated_J = 0, drag_dissipated_J = 0;
  double balance_residual_J = 0;  // motor work - every book (balls' and bodies')
  // events closed during the measuring time
  std::int64_t events = 0, events_above_threshold = 0;
  double screening_force_N = 1000;  // the threshold of events_above_threshold (run.screening_force_N)
  double dissipated_above_threshold_fraction = 0;
  Histograms histograms;           // events closed during the measuring time
  std::vector<dem::SeriesSample> series;  // measuring time only, 1 ms
  std::vector<dem::BodySettings> bodies;  // the mill's walls (mill_bodies), for the geometry picture
  std::vector<BallState> settled_balls;   // where the drive started from
  std::uint64_t state_hash = 0;
  std::vector<std::string> files;  // written (snapshots)
};

// Settles (or reuses the restart), builds the scene, runs spin-up and the measuring time.
Result<RunResult> run(const MillConfig& c, const RunOptions& o = {});

// Ensembles: the same mill filled with seeds fill.seed, fill.seed + 1, ..., each settled and
// run as run() does, several at a time (run.threads in all, shared among the seeds of a
// batch; each seed's result is bit-identical to a one-seed run of that seed, whatever the
// threads). With target_sem > 0 seeds are added, a batch at a time, up to max_seeds, until
// the standard error of the mean of E_d, relative to the mean, is at most target_sem, or
// max_wall_s has passed (no batch starts after it). That standard error is the larger of the
// pooled one (over all windows of all seeds) and the between-seed one (EnsembleStat).
struct EnsembleOptions {
  int seeds = 1;
  double target_sem = 0;   // 0: exactly `seeds` seeds
  int max_seeds = 16;
  double max_wall_s = 0;   // 0: no limit
  // The power target_sem is asked of: E_d (dissipated_W), or the screened power (screened_W;
  // what the scale-up of a constant-speed attritor uses).
  bool target_screened = false;
  RunOptions run;          // threads: all the ensemble's; restart_path, out_dir, event_log_path: not used
  std::function<std::string(const MillConfig&)> restart_path_for;  // each seed's restart file; empty: none
  // (seeds done, seeds wanted now, at most, fraction of the running batch done)
  std::function<void(int, int, int, double)> progress;
};
struct EnsembleStat {
  double mean = 0, sem = 0;  // over all windows of all seeds: mean, std / sqrt(windows)
  int windows = 0;
  std::vector<double> per_seed;  // each seed's mean over its windows
  double relative_sem() const;
  // The between-seed standard error: the seed means' sample std / sqrt(seeds) (0 for one
  // seed). It counts one seed's windows as the correlated lot they are, so where it is the
  // larger it is the honest one: quoted_sem() is the larger of the two, and the stopping
  // rule (converged) asks it of the target.
  double seed_sem() const;
  double quoted_sem() const;
  bool quoted_sem_is_seeds() const;  // true where seed_sem() > sem
  double relative_quoted_sem() const;
};
struct EnsembleResult {
  int seeds = 0;
  bool converged = false;  // target_sem > 0 and met by dissipated_W.quoted_sem() (screened_W's with target_screened)
  double target_sem = 0;
  bool target_screened = false;
  std::string ended_by;    // "seeds" (no target), "target_sem", "max_seeds", "max_wall"
  EnsembleStat dissipated_W, screened_W, motor_power_W;
  EnsembleStat plastic_W;  // of dissipated_W, the plastic work's (0 without thornton contacts)
  double wall_s = 0;
  std::vector<std::uint64_t> seed_values;
  std::vector<RunResult> runs;  // in seed order
};
Result<EnsembleResult> run_ensemble(const MillConfig& c, const EnsembleOptions& o);
// The pooling run_ensemble does: `field` over all windows of all runs (mean, sem), and each
// run's `run_mean`. For ensembles whose seeds ran elsewhere (the run queue, cli/).
EnsembleStat pool_windows(std::span<const RunResult> runs, double Window::*field, const MeanStd RunResult::*run_mean);
// After a batch of seeds (out.runs, out.seeds filled): pools the windows into out's figures
// and decides whether the ensemble ends (true, out.converged and out.ended_by set) or runs
// `wanted` seeds next. The one stopping rule of run_ensemble and of the run queue's ensembles.
bool close_ensemble_batch(EnsembleResult& out, const EnsembleOptions& o, int& wanted, int planned_max, int threads,
                          bool wall_out);

// The ensemble's convergence into dir: convergence.csv (seed, window, t0_s, t1_s,
// dissipated_W, running_mean_W, running_sem_W: every window of every seed in seed order,
// with the running mean and standard error of E_d so far) and convergence.svg (that
// running mean ± its standard error against the measured time; each seed's mean and the
// running mean over the seeds ± the seed means' std / sqrt(seeds)). Returns the files.
Result<std::vector<std::string>> write_convergence(const EnsembleResult& e, const std::string& dir);

// Writes the series, histograms, cumulative fractions (CSV), plots (SVG) and a picture of
// the mill's geometry with its settled balls (geometry.svg: side and top views) into dir.
// Returns the files written.
Result<std::vector<std::string>> write_outputs(const RunResult& r, const std::string& dir);

// Twin against a measured burst (docs/science.md §5).
struct EnsembleResult;
struct CompareOptions {
  RunOptions run;
  double burst_start_s = 0;  // measured window starts here (burst's own time), lasts the twin's measuring time
  // An ensemble twin (seeds > 1 or target_sem > 0; as EnsembleOptions): the twin's means
  // and standard errors are the ensemble's; `twin` is its first seed's run.
  int seeds = 1, max_seeds = 16;
  double target_sem = 0, max_wall_s = 0;
  std::function<std::string(const MillConfig&)> restart_path_for;  // the seeds' restart files (ensembles)
};
struct Range {
  double min = 0, max = 0;
};
struct CompareResult {
  std::string burst;
  double fitted_slope_Nm_per_rpm = 0, fitted_intercept_Nm = 0, fitted_r2 = 0;
  dem::TorqueLaw law;  // as given to the twin
  double window_s = 0;
  int measured_samples = 0;
  MeanStd measured_power_W, twin_power_W;  // twin: dissipated power, 1 ms samples
  // Like for like: the twin's T w at the motor (1 ms samples) against the measured T w.
  MeanStd twin_motor_power_W;
  // Standard errors of the means: of the block means over run.windows equal blocks of the
  // measuring time (the twin's windows; the measured window cut the same way).
  double measured_power_sem_W = 0, twin_motor_power_sem_W = 0, twin_dissipated_sem_W = 0;
  double ratio = 0;                        // twin motor power mean / measured mean
  double ratio_sem = 0;                    // its standard error (ratio_sem(): both means' standard errors)
  double ratio_dissipated = 0;             // twin dissipated mean / measured mean
  Range measured_rpm, measured_torque_Nm, twin_rpm, twin_torque_Nm;
  RunResult twin;
  // ensembles: the seeds and whether the target was met (1 seed, false without one)
  int twin_seeds = 1;
  bool twin_converged = false;
  std::string twin_ended_by = "seeds";
};
// The standard error of a ratio of two independent means a / b from theirs, to first
// order: |a/b| sqrt((sem_a/a)^2 + (sem_b/b)^2); 0 where a or b is 0.
double ratio_sem(double a, double sem_a, double b, double sem_b);

// The fitted law T = slope * rpm + intercept replaces the responsive impeller's linear
// branch (intercept and slope, converted to rad/s); the saturation torque and the speed
// bound stay the config's. The config must have impeller.drive = "responsive".
Result<CompareResult> compare(const std::string& burst_csv, const MillConfig& c, const CompareOptions& o = {});
// The same for a burst already in memory (the daemon's): equal-length channels, time in
// seconds; `burst_name` stands for the file in messages and in CompareResult::burst.
Result<CompareResult> compare(const std::string& burst_name, const std::vector<double>& t_s,
                              const std::vector<double>& rpm, const std::vector<double>& torque_Nm,
                              const std::vector<double>& power_W, const MillConfig& c, const CompareOptions& o = {});

// The torque law a reduced twin uses: speeds / s, torques x s^4 (the bed's mass x lever).
dem::TorqueLaw reduced_law(const dem::TorqueLaw& law, double length_scale);

}  // namespace milltwin::twin
