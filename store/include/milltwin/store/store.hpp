// milltwin::store — the SQLite store that dashboards read (schema: docs/schema.md).
// WAL mode, prepared statements, one transaction per burst, schema versioned by
// PRAGMA user_version with forward migrations. Knows nothing of CSV or the signal
// maths: it stores plain records.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

struct sqlite3;

namespace milltwin::store {

// Every failure of the store: the message names the database file and what failed.
class StoreError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Schema version (PRAGMA user_version): v1 the burst tables of replay, v2 adds the
// live stream tables (stream_samples, stream_gaps; docs/schema.md). Every Store
// migrates a file forward to kSchemaVersion; a newer file is refused.
// v3 twin_comparisons; v4 batch_state, daemon_state and the new stream_gaps reasons;
// v5 the stream's 1 s rollup (stream_rollup_1s); v6 twin_comparisons' motor-power columns;
// v7 named channels (vial_temperature_C, ...): channel_indicators, channel_rolling,
// channel_samples for bursts, stream_channels, stream_channel_samples and
// stream_channel_rollup_1s for the live stream; v8 twin_tracks (the dynamic twin: one
// mill-file key fitted to each burst); v9 twin_comparisons.contact (the contact models and
// coefficients the twin ran with, JSON).
inline constexpr int kSchemaVersion = 9;

// Named channels a stream sample carries (milltwin::acquire::kMaxNamedChannels).
inline constexpr std::size_t kMaxNamedChannels = 8;

// A named channel of the stream: its name (vial_temperature_C) and unit ("C").
struct StreamChannel {
  std::string name, unit;
};

// One sample of the live stream (t_s: seconds since the Unix epoch). named[i] is the
// value of the i-th channel of the StreamChannel list given with it.
struct StreamSample {
  double t_s = 0;
  double rpm = 0, torque_Nm = 0, power_W = 0;
  std::array<double, kMaxNamedChannels> named{};
};

// Polls that gave no sample between two stored samples, or samples never stored.
struct StreamGap {
  double t_start_s = 0;  // last sample before the gap
  double t_end_s = 0;    // first sample after it
  std::int64_t missing_samples = 0;
  // "missed" (late polls), "fault" (peer/link), "queue_full" (dropped before the disk),
  // "write_failed" (kept through failed commits until more than a queue's worth waited),
  // "bad_answer" (answers failing the Modbus checks), "invalid" (a non-finite value),
  // "out_of_range" (outside registers.<ch>.valid_min/valid_max), "restart" (the daemon
  // was not running)
  std::string reason;
};

// One channel over one second of the stream. std is the sample standard deviation
// (n - 1), NaN (stored as NULL) when the second holds a single sample.
struct RollupStats {
  double mean = 0, min = 0, max = 0, std = 0;
};

// One second of the stream (schema v4, table stream_rollup_1s): the samples with
// second_s <= t_s < second_s + 1.
struct RollupRow {
  std::int64_t second_s = 0;  // Unix seconds, floor of the samples' t_s
  std::int64_t n = 0;         // samples in that second
  RollupStats rpm, torque_Nm, power_W;
  std::array<RollupStats, kMaxNamedChannels> named{};  // per StreamChannel given with it (v7)
};

// One second of a named channel (schema v7, table stream_channel_rollup_1s).
struct ChannelRollupRow {
  std::int64_t second_s = 0, n = 0;
  RollupStats stats;
};

struct StreamCounts {
  std::int64_t samples = 0, gaps = 0, missing_samples = 0;
  std::optional<double> first_t_s, last_t_s;
};

struct BatchInfo {
  std::string name;                      // unique
  std::optional<std::string> mill;       // e.g. "Union Process 01HD"
  std::optional<std::string> material;   // e.g. "Al-MgO"
  std::optional<double> powder_mass_g;
  std::optional<std::string> powder_vs_media;  // "softer" | "harder"
};

struct GapRecord {
  double t_start_s = 0;  // time of the last sample before the gap
  double t_end_s = 0;    // time of the first sample after it
  std::int64_t missing_samples = 0;
};

// The indicators of one channel over a burst: rpm, torque_Nm and power_W go to table
// indicators, any other (named) channel to channel_indicators (v7) with its unit.
struct ChannelRecord {
  std::string channel;  // "rpm", "torque_Nm", "power_W", or a named channel ("vial_temperature_C")
  std::int64_t n = 0;
  double mean = 0, std = 0, min = 0, max = 0;
  std::optional<double> period_s;
  std::string unit = "";  // a named channel's ("C"); the three's are in their names
};
bool is_drive_channel(const std::string& channel);  // rpm, torque_Nm or power_W

struct LawRecord {
  double slope_Nm_per_rpm = 0, intercept_Nm = 0, r2 = 0, torque_rpm_corr = 0;
  double revolution_period_s = 0;
  std::optional<double> main_period_s;
  bool period_matches_revolution = false;
};

struct RollingRecord {  // trailing-window indicators at time t_s (decimated)
  double t_s = 0;
  double rpm_mean = 0, rpm_std = 0, torque_mean_Nm = 0, torque_std_Nm = 0, power_mean_W = 0, power_std_W = 0;
};

// A named channel's trailing-window mean and std at t_s (v7, table channel_rolling).
struct ChannelRollingRecord {
  std::string channel;
  double t_s = 0, mean = 0, std = 0;
};

// A named channel's raw samples, one per t_s (v7, table channel_samples).
struct ChannelSamples {
  std::string channel;
  std::span<const double> values;
};

struct BurstRecord {
  std::string source_file;     // as given on the command line
  std::string content_sha256;  // hex digest of the file's bytes: identity of a burst
  std::optional<double> milling_time_h;
  std::int64_t samples = 0;          // rows present
  std::int64_t missing_samples = 0;  // sum over gaps
  double sample_period_s = 0;        // median time step
  double t0_s = 0, duration_s = 0;   // first time, last - first
  std::vector<GapRecord> gaps;
  std::vector<ChannelRecord> channels;
  LawRecord law;
  std::vector<RollingRecord> rolling;
  // Raw samples; left empty when raw storage is off. All four the same length.
  std::span<const double> t_s, rpm, torque_Nm, power_W;
  // Named channels (v7): their rolling rows, and their raw samples with t_s's.
  std::vector<ChannelRollingRecord> channel_rolling;
  std::vector<ChannelSamples> channel_samples;
};

struct InsertResult {
  std::int64_t burst_id = 0;
  bool already_stored = false;  // same content already in this batch: nothing written (not with replace)
  bool replaced = false;        // with replace: an earlier import of this content was replaced
};

// One burst as read back for trends.
struct StoredBurst {
  std::int64_t burst_id = 0;
  std::string source_file;
  std::optional<double> milling_time_h;
  std::int64_t samples = 0, gaps = 0;
  std::vector<ChannelRecord> channels;
  LawRecord law;
  double t0_s = 0, duration_s = 0;  // the burst's first time and its length
};

// The twin run compared with one stored burst (the daemon's twin coupling, schema v3).
struct TwinComparisonRecord {
  std::int64_t burst_id = 0;
  double measured_power_mean_W = 0, measured_power_std_W = 0;
  double twin_dissipated_mean_W = 0, twin_dissipated_std_W = 0;
  double ratio = 0;        // twin motor power mean / measured mean (v3 rows: twin dissipated / measured)
  bool diverged = false;   // |ratio - 1| above the configured tolerance
  std::string config;      // the mill file and its overrides
  double wall_s = 0;       // of the twin run
  std::string created_utc;
  // v4 (after the v3 fields, so that brace initialisers of v3 still fit): the twin's T w at the motor (like for like with the measured power), and the
  // standard errors of both means (block means over the twin's windows)
  double twin_motor_power_mean_W = 0, twin_motor_power_std_W = 0, twin_motor_power_sem_W = 0;
  double measured_power_sem_W = 0;
  // v9: the contact models and coefficients the twin ran with, as JSON (twin::contact_json,
  // dem run --json's `contact`); none: NULL
  std::optional<std::string> contact = std::nullopt;
};

// One burst's fit of the tracked mill-file key (the daemon's [twin.track], schema v8).
struct TwinTrackRecord {
  std::int64_t burst_id = 0;
  std::string key;                       // e.g. "contact.ball_ball.rolling_friction"
  std::optional<double> milling_time_h;  // the burst's
  double value = 0, sigma = 0;           // the fit's; NaN sigma: none (stored as NULL)
  double chi2 = 0;
  int dof = 0;
  double chi2_span = 0;                  // largest - smallest chi2 over the fit's evaluations
  bool identifiable = false;             // false: value and sigma say nothing (why)
  std::string why;
  double start = 0;                      // the optimiser's start (the previous identifiable value)
  double lo = 0, hi = 0;                 // the bounds
  int evaluations = 0;
  double wall_s = 0;
  std::string created_utc;
};

// What a batch has accumulated in the daemon, kept across restarts (schema v4).
struct BatchState {
  std::int64_t batch_id = 0;
  double started_t_s = 0;          // Unix s
  std::string started_by = "config";  // "config" or "api" (POST /api/batch)
  std::optional<std::string> material;
  std::optional<double> powder_mass_g, reference_Wh_per_g;
  double energy_J = 0, milling_s = 0, uncovered_s = 0, downtime_s = 0;
  std::int64_t restarts = 0;
  std::optional<double> last_t_s;  // the last sample accounted
  double updated_t_s = 0;
};

// One connection to the database. Not thread-safe: use one Store per thread
// (several Stores, in one process or many, may share a file).
class Store {
 public:
  // Opens or creates the database, sets WAL mode and a busy timeout, and migrates
  // the schema to kSchemaVersion. Throws StoreError (e.g. a newer schema than this
  // build knows, a file that is not a database).
  explicit Store(const std::string& path);
  ~Store();
  Store(const Store&) = delete;
  Store& operator=(const Store&) = delete;

  const std::string& path() const { return path_; }
  int schema_version() const;

  // Inserts the batch or fills in the fields given that are not yet stored; returns its id.
  std::int64_t ensure_batch(const BatchInfo& batch);
  std::optional<BatchInfo> batch(const std::string& name) const;

  // Writes the burst with its gaps, indicators, law, rolling rows and raw samples
  // in one transaction: either all of it is stored or none. A burst whose
  // content hash is already in the batch is not written again.
  // With replace, a burst of the same content already in the batch is deleted (with its
  // rows and twin comparison) and written anew, in the same transaction.
  InsertResult insert_burst(std::int64_t batch_id, const BurstRecord& burst, bool replace = false);

  // Bursts of a batch ordered by milling time (NULL last), then id.
  std::vector<StoredBurst> batch_bursts(const std::string& batch_name) const;

  // ---- the live stream (the daemon's raw samples) ----
  // Appends samples and gaps in one transaction. A sample whose time is already stored
  // for the batch is skipped (a restart cannot duplicate rows); returns the rows written.
  std::int64_t append_stream(std::int64_t batch_id, std::span<const StreamSample> samples,
                             std::span<const StreamGap> gaps);
  // The same, with rollup rows in the same transaction. A row for a second already
  // stored (a restart within that second) is merged into it: counts add, means and
  // standard deviations are pooled, min and max widen.
  std::int64_t append_stream(std::int64_t batch_id, std::span<const StreamSample> samples,
                             std::span<const StreamGap> gaps, std::span<const RollupRow> rollup);
  // The same with named channels (v7): channels[i] names StreamSample::named[i] and
  // RollupRow::named[i]; the channels are recorded for the batch (stream_channels).
  std::int64_t append_stream(std::int64_t batch_id, std::span<const StreamSample> samples,
                             std::span<const StreamGap> gaps, std::span<const RollupRow> rollup,
                             std::span<const StreamChannel> channels);
  // The named channels the batch's stream has carried, by name.
  std::vector<StreamChannel> stream_channels(std::int64_t batch_id) const;
  // One named channel's rollup rows with t_from_s <= second_s < t_to_s, in time order.
  std::vector<ChannelRollupRow> channel_rollup_window(std::int64_t batch_id, const std::string& channel,
                                                      double t_from_s, double t_to_s) const;
  // Deletes the stream's samples and gaps older than t_s (retention); returns the samples deleted.
  // The rollup is kept (delete_rollup_before has its own retention).
  std::int64_t delete_stream_before(std::int64_t batch_id, double t_s);
  // Deletes the rollup rows of seconds before t_s; returns the rows deleted.
  std::int64_t delete_rollup_before(std::int64_t batch_id, double t_s);
  // Rollup rows with t_from_s <= second_s < t_to_s, in time order.
  std::vector<RollupRow> rollup_window(std::int64_t batch_id, double t_from_s, double t_to_s) const;
  // The newest second in the rollup of the batch, if any.
  std::optional<std::int64_t> rollup_newest(std::int64_t batch_id) const;
  // Stores one twin comparison (replacing one already stored for that burst).
  void insert_twin_comparison(const TwinComparisonRecord& r);
  // Stores one burst's fit of the tracked key (replacing one stored for that burst and key).
  void insert_twin_track(const TwinTrackRecord& r);
  // The batch's twin-track rows by milling time (NULL last), then burst id and key.
  std::vector<TwinTrackRecord> twin_track(const std::string& batch_name) const;

  // The daemon's batch state (one row per batch) and its key/value state.
  std::optional<BatchState> batch_state(std::int64_t batch_id) const;
  void save_batch_state(const BatchState& b);  // inserts or replaces
  std::optional<std::string> daemon_value(const std::string& key) const;
  void set_daemon_value(const std::string& key, const std::string& value);

  StreamCounts stream_counts(std::int64_t batch_id) const;
  // Samples with t_from_s <= t_s < t_to_s, in time order.
  std::vector<StreamSample> stream_window(std::int64_t batch_id, double t_from_s, double t_to_s) const;
  // The same with the named channels' values filled in (named[i] of channels[i]; NaN where
  // a sample has no value of that channel).
  std::vector<StreamSample> stream_window(std::int64_t batch_id, double t_from_s, double t_to_s,
                                          std::span<const StreamChannel> channels) const;

 private:
  struct Statements;  // the prepared statements, made once per Store (store.cpp)
  sqlite3* db_ = nullptr;
  std::string path_;
  std::unique_ptr<Statements> stmts_;
  struct StreamStatements;
  std::unique_ptr<StreamStatements> stream_;
};

}  // namespace milltwin::store
