// milltwin::calibrate — fits a twin's interaction parameters to experiments.
//
// Rolling ball: one ball released at rest inside a horizontal vial rocks to rest; the
// heights of its successive topmost positions (a video track) fix the ball–wall static and
// rolling friction. A one-ball DEM of the experiment (milltwin::dem, gravity across the
// vial's axis) predicts those heights; NLopt's BOBYQA fits them by least squares within
// bounds from several starts; standard uncertainties come from the Jacobian at the optimum.
// Model, objective and uncertainties: docs/calibration.md.
//
// Errors are values (dem::Result); file errors name "file:line: key".
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <stop_token>
#include <string>
#include <vector>

#include "milltwin/dem/dem.hpp"

namespace milltwin::calibrate {

using dem::Result;
using dem::Status;

// The measured track: one row per topmost position (peak), in order, from the release.
struct Track {
  std::string file;
  std::vector<double> t_s, height_mm;
  std::vector<std::size_t> line;  // the file line of each row
};

// Reads `t_s,height_mm` rows (extra columns ignored) with the burst reader's rules: the
// delimiter (',' ';' tab) from the header, time in seconds or milliseconds from the time
// column's name (time_s, t_s, time, t_ms, time_ms), height column height_mm (or height_m,
// height), a UTF-8 BOM and CRLF accepted, times strictly increasing. Errors: "FILE:LINE: reason".
Result<Track> read_track(const std::string& path);

struct RollingBallExperiment {
  std::string source;                  // the experiment file
  std::string name;
  double vial_radius_m = 0.0257;       // inner
  double vial_length_m = 0.1;
  dem::MaterialSettings vial_material, ball_material;
  std::string coating = "steel";       // descriptive (the powder on ball and vial)
  double ball_radius_m = 4.75e-3;
  double release_angle_rad = 1.5707963267948966;  // from the bottom, about the vial's axis
  double gravity_m_per_s2 = 9.81;
  // the assumed (or starting) contact values; restitution is fitted only when asked
  dem::InteractionSettings ball_wall{0.5, 0.3, 0.05};
  // track
  Track track;
  double frame_rate_fps = 30;          // 0: the track holds exact peaks
  double height_noise_mm = 0.5;        // the track's stated reading uncertainty (1 sigma)
  // fit
  bool fit_restitution = false;
  double static_friction_min = 0.01, static_friction_max = 1.0;
  double rolling_friction_min = 0.001, rolling_friction_max = 0.2;
  double restitution_min = 0.1, restitution_max = 0.95;
  int starts = 3;
  int max_evaluations = 200;           // all starts together
  double xtol_rel = 1e-3;              // stop rule: relative step in every parameter
  double max_misfit = 3.0;             // residual RMS above this x height_noise_mm: no fit
  // model
  double time_step_s = 2e-6;
  double max_time_s = 5.0;
};

// Reads an experiment file (keys: docs/calibration.md) and its track (track.file, relative
// to the experiment file; not read when `with_track` is false: the generator's case).
// Every bad key is reported as "file:line: key ...".
Result<RollingBallExperiment> load_rolling_ball(const std::string& path, bool with_track = true);

// A DEM run of the experiment.
struct RockingPrediction {
  std::vector<double> peak_t_s, peak_height_mm;  // exact turning points (one per swing)
  std::vector<double> seen_height_mm;            // what a camera at frame_rate_fps sees on average
  double simulated_s = 0;
  std::int64_t steps = 0;
};
// Runs the one-ball DEM until `peaks` peaks (or rest, or max_time_s). Heights are the
// ball centre's above its lowest position.
Result<RockingPrediction> predict_rocking(const RollingBallExperiment& e, const dem::InteractionSettings& ball_wall,
                                          std::size_t peaks);

struct Fitted {
  double value = 0, sigma = 0;
};
struct RollingBallFit {
  Fitted static_friction, rolling_friction;
  std::optional<Fitted> restitution;
  double correlation = 0;        // between static and rolling friction
  double residual_rms_mm = 0;
  int evaluations = 0;
  double wall_s = 0;
  bool fits = false;             // false: no parameters in the bounds fit the track
  std::string verdict;           // why not, naming the worst row (FILE:LINE)
  std::vector<std::string> at_bound;  // fitted parameters that ended on a bound
  RockingPrediction prediction;  // at the optimum
  std::vector<double> residual_mm;
};
// Progress: (evaluations done, evaluations at most, best RMS so far in mm).
using FitProgress = std::function<void(int, int, double)>;
// Needs at least parameters + 1 peaks.
Result<RollingBallFit> fit_rolling_ball(const RollingBallExperiment& e, const FitProgress& progress = {});

// A synthetic track from the model (the test data and the shipped example): the camera sees
// the ball at frames 1/fps apart with a random phase and the height read with Gaussian
// noise of noise_mm; each peak's row is its highest frame. Seeded, deterministic.
Result<Track> synthesize_track(const RollingBallExperiment& e, const dem::InteractionSettings& ball_wall,
                               std::size_t peaks, double noise_mm, std::uint64_t seed);
// Writes a track as CSV (t_s,height_mm).
Status write_track_csv(const Track& t, const std::string& path);

// A measured-vs-fitted picture of the peaks (SVG).
std::string rolling_ball_svg(const RollingBallExperiment& e, const RollingBallFit& f);
// The lines to paste into a mill file.
std::string rolling_ball_toml_fragment(const RollingBallExperiment& e, const RollingBallFit& f);

}  // namespace milltwin::calibrate

// ---------------------------------------------------------------------------------------
// Drive calibration: named numeric keys of a mill file fitted so that the responsive twin,
// driven by each burst's own fitted torque–speed law (as twin::compare does), reproduces
// the burst's mean motor power (less the no-load power), its 1 ms standard deviation and
// the mean speed. Each evaluation runs, per burst, an ensemble of `seeds` fill seeds, the
// same seeds at every evaluation (common random numbers). Objective: chi-square, each target
// weighed by its standard error (the measurement's and the twin's: block means, and with two
// or more seeds their seed-to-seed scatter), the weights fixed at the first evaluation.
// Optimiser: NLopt's Sbplx within bounds. Uncertainties: cov = (J^T J)^-1 of the weighted
// residuals (J regressed over every evaluation), scaled by chi2/dof when > 1. The twin's
// power is its own motor-power book (motor-side T·w per 1 ms), like for like with the
// drive's T·w; the law is fitted to each burst trimmed of saturated intervals.
namespace milltwin::calibrate {

struct DriveBurst {
  std::string file;
  double load_kg = 0;                 // balls.load_kg of this burst (<= 0: the mill file's, not overridden)
  std::optional<double> powder_mass_g;
  // The burst's samples when it is not read from `file` (the daemon's bursts, held in
  // memory): 1 ms rows of time, speed, torque and power; empty: read_csv_burst(file).
  std::vector<double> t_s, rpm, torque_Nm, power_W;
};
struct FitKey {
  std::string key;                    // a numeric key of the mill file ("impeller.inertia_kg_m2")
  double lo = 0, hi = 0;
};
// Parses "KEY" or "KEY=LO:HI"; without bounds, [value / 2, value * 2] of the key's value in
// the mill file (which must then have it).
Result<FitKey> parse_fit_key(const std::string& spec, const std::string& config_path);
// A burst's load from the batch.toml beside it (batch.ball_load_kg, batch.powder_mass_g).
std::optional<double> batch_load_kg(const std::string& burst_path, std::optional<double>* powder_mass_g = nullptr);

// One twin run of a drive evaluation as a job of the run queue: the command line
// `milltwin dem run CONFIG --set SETS... --json --series --duration MEASURING_S` (with
// --no-restart when restart_cache is false) makes exactly the run fit_drive makes in this
// process (the burst's law and the fill seed are among the sets, each number written so
// that it reads back to the same bits).
struct DriveTwinJob {
  std::string config;               // the mill file
  std::vector<std::string> sets;    // every override: o.sets, the burst's load, law, fitted keys, fill.seed
  double measuring_s = 0;
  bool restart_cache = true;
  std::string label;                // for messages: "twin_load1.80kg.csv fill.seed=2"
};
// What the fit reads of a twin run: the driven body's 1 ms series of the measuring time.
struct DriveTwinSeries {
  std::vector<double> motor_power_W, speed_rad_s;
};
// Runs an evaluation's jobs (every burst's seeds at once) and returns their series in job order.
using DriveTwinRunner = std::function<Result<std::vector<DriveTwinSeries>>(const std::vector<DriveTwinJob>&)>;

struct DriveOptions {
  std::string config;                 // the mill file (impeller.drive = "responsive")
  std::vector<std::string> sets;      // fixed overrides, as --set
  std::vector<FitKey> keys;
  // The optimiser's start, one value per key within its bounds (a warm start: the value
  // fitted to the previous burst); empty: the middle of each range.
  std::vector<double> start;
  std::vector<DriveBurst> bursts;
  std::optional<double> no_load_power_W;  // subtracted from each burst's mean power
  double measuring_s = 1.0;           // simulated per burst, seed and evaluation (after spin-up)
  int seeds = 1;                      // fill seeds per burst and evaluation: fill.seed, fill.seed + 1, ...
  std::optional<double> spinup_s;     // replaces run.spinup_s
  int max_evaluations = 30;
  double max_wall_s = 0;              // > 0: stop there, report the best point so far
  double xtol_rel = 0.01;
  int threads = 0;
  bool restart_cache = true;          // settled states cached (~/.cache/milltwin) when the fitted keys leave them unchanged
  // Empty: the twins run in this process (twin::run_ensemble per burst). Else each
  // evaluation's bursts x seeds go to it as jobs (the CLI's run queue); the figures are the same.
  DriveTwinRunner run_twins;
  // In-process twins check it every simulated millisecond: once requested the fit ends with
  // an error (the daemon's shutdown).
  std::stop_token stop;
  // (evaluations done, at most, best chi2 so far, wall s so far, fraction of the running
  // evaluation done)
  std::function<void(int, int, double, double, double)> progress;
};
struct Target {
  double measured = 0, measured_se = 0, twin = 0, twin_se = 0;
};
struct DriveBurstResult {
  std::string file;
  double load_kg = 0;
  Target power_mean_W, power_std_W, rpm_mean;
  double law_slope_Nm_per_rpm = 0, law_intercept_Nm = 0;  // the burst's trimmed torque–speed law
};
struct DriveFit {
  std::vector<FitKey> keys;
  std::vector<Fitted> fitted;         // per key
  double chi2 = 0;
  int dof = 0;
  int evaluations = 0;
  int seeds = 1;                      // per burst and evaluation
  double wall_s = 0;
  bool stopped_by_wall = false;       // --max-wall hit: best point so far, sigmas may be NaN
  bool no_load_subtracted = false;
  std::vector<DriveBurstResult> bursts;  // at the fitted point
  std::vector<std::string> notes;
  // The spread of chi2 over every evaluation (largest - smallest, the uncertainty probes at
  // +-25 % of each range among them): below 1 the bursts cannot tell the keys' values apart.
  double chi2_span = 0;
};
Result<DriveFit> fit_drive(const DriveOptions& o);
// The mill file with the fitted values set (comments are not kept; a header says what was fitted).
Result<std::string> calibrated_mill_toml(const DriveOptions& o, const DriveFit& f);
// The fitted twin's overrides: the run's fixed --sets, then each fitted key at its value
// (to 6 significant digits, as the calibrated file writes them), as calibrated_mill_toml applies them.
std::vector<std::string> fitted_sets(const DriveOptions& o, const DriveFit& f);
// Measured vs twin power (mean ± 1 ms std) against the load.
std::string drive_svg(const DriveFit& f);
// The fitted keys as lines to paste into a mill file (dotted keys, each with its sigma).
std::string drive_toml_fragment(const DriveFit& f);

}  // namespace milltwin::calibrate

// ---------------------------------------------------------------------------------------
// Tracking a coefficient through a batch (the dynamic twin, docs/calibration.md "Tracking a
// coefficient"): one key of the mill file fitted to each burst in turn with fit_drive, the
// optimiser warm-started from the previous burst's value, within the key's bounds; then a
// weighted least-squares line of the values against milling time. A burst whose fit cannot
// tell the value apart (sigma larger than the bounds' span, no sigma, or chi2 flat over the
// range) is reported as not identifiable, its value left out of the trend and of the warm
// start, rather than printed as if it meant something.
namespace milltwin::calibrate {

struct TrackStep {
  std::string file;
  std::optional<double> milling_time_h;  // from the caller (flag, file name or the daemon's burst)
  double value = 0, sigma = 0, chi2 = 0;  // where the fit ended; sigma NaN when it gave none
  int dof = 0, evaluations = 0;
  double start = 0;                       // where the optimiser started (warm start)
  double chi2_span = 0;                   // chi2 over the evaluations: largest - smallest
  bool identifiable = false;
  std::string why;                        // when not identifiable: the reason in words
  bool on_bound = false;                  // the fit ended within 0.1 % of the range of a bound: the burst may want a value beyond it
  DriveBurstResult burst;                 // measured vs twin at the fitted value
  std::vector<std::string> notes;
  double wall_s = 0;
};

// The fit of one burst, as the daemon runs it after each burst: o.keys holds the one key,
// o.bursts the one burst; `start` (within the bounds) warm-starts the optimiser, none: the
// range's middle. The identifiability verdict is filled in.
Result<TrackStep> track_step(DriveOptions o, std::optional<double> start);
// Whether a fit says something about its key, and why not: sigma not finite (a singular
// Jacobian, no probes), sigma wider than the bounds' span, or chi2 changing by less than 1
// over every evaluation (the data cannot tell the values apart). Empty: identifiable.
std::string not_identifiable_because(double sigma, double chi2_span, const FitKey& key);

// A weighted straight line value = intercept + slope * milling_time_h, weights 1/sigma^2,
// over the identifiable steps with a milling time; slope_stderr from the weighted normal
// equations, scaled by sqrt(chi2/dof) when that is above 1 (scatter beyond the sigmas).
struct CoefficientTrend {
  std::size_t n = 0;
  double slope_per_h = NAN, slope_stderr = NAN, intercept = NAN, intercept_stderr = NAN;
  double chi2 = NAN;        // of the points about the line
  int dof = 0;
  double p_value = NAN;     // two-sided, slope = 0 (Student's t with dof degrees of freedom)
  bool valid = false;       // at least two points at different milling times
  std::string why;          // when not valid
};
CoefficientTrend fit_coefficient_trend(const std::vector<TrackStep>& steps);

struct TrackOptions {
  DriveOptions drive;       // the mill file, its sets, the one key (bounds) and the bursts in batch order
  std::vector<std::optional<double>> milling_time_h;  // per burst (empty or one per burst)
  std::optional<double> start;  // the first burst's start; none: the range's middle
  // (burst index, bursts, the running fit's evaluations done, at most)
  std::function<void(std::size_t, std::size_t, int, int)> progress;
};
struct TrackResult {
  FitKey key;
  std::vector<TrackStep> steps;  // one per burst, in order
  CoefficientTrend trend;
  double wall_s = 0;
};
Result<TrackResult> track_drive(const TrackOptions& o);
// The coefficient against milling time (or burst number without times): each identifiable
// value with its ±1 sigma bar, the trend line and its slope ± standard error; the bursts not
// identifiable marked along the axis (SVG, milltwin::plot).
std::string track_svg(const TrackResult& r);

}  // namespace milltwin::calibrate
