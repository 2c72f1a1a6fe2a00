// milltwin::store — SQLite implementation. All SQL of the store lives in this file;
// the schema is documented for users in docs/schema.md (keep the two in step).

#include "milltwin/store/store.hpp"

#include <sqlite3.h>

#include <cctype>
#include <cmath>
#include <iterator>
#include <limits>
#include <string_view>
#include <utility>

namespace milltwin::store {

bool is_drive_channel(const std::string& channel) {
  return channel == "rpm" || channel == "torque_Nm" || channel == "power_W";
}

namespace {

// ---------------------------------------------------------------------------
// Schema. Migration i (1-based) brings user_version i-1 to i; each one runs in
// its own transaction together with the user_version update. Never edit a
// migration that has been released: add a new one and bump kSchemaVersion.
// ---------------------------------------------------------------------------

constexpr const char* kMigrations[] = {
    // ---- v1 ---------------------------------------------------------------
    R"sql(
CREATE TABLE batches (
  id              INTEGER PRIMARY KEY,
  name            TEXT    NOT NULL UNIQUE,
  mill            TEXT,
  material        TEXT,
  powder_mass_g   REAL,
  powder_vs_media TEXT    CHECK (powder_vs_media IN ('softer', 'harder')),
  created_utc     TEXT    NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);

CREATE TABLE bursts (
  id                 INTEGER PRIMARY KEY,
  batch_id           INTEGER NOT NULL REFERENCES batches(id),
  source_file        TEXT    NOT NULL,
  content_sha256     TEXT    NOT NULL,
  milling_time_h     REAL,
  samples            INTEGER NOT NULL,
  gaps               INTEGER NOT NULL,
  missing_samples    INTEGER NOT NULL,
  sample_period_s    REAL    NOT NULL,
  t0_s               REAL    NOT NULL,
  duration_s         REAL    NOT NULL,
  raw_samples_stored INTEGER NOT NULL CHECK (raw_samples_stored IN (0, 1)),
  imported_utc       TEXT    NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
  UNIQUE (batch_id, content_sha256)
);
CREATE INDEX bursts_by_batch_time ON bursts (batch_id, milling_time_h);

CREATE TABLE gaps (
  burst_id        INTEGER NOT NULL REFERENCES bursts(id) ON DELETE CASCADE,
  t_start_s       REAL    NOT NULL,
  t_end_s         REAL    NOT NULL,
  missing_samples INTEGER NOT NULL
);
CREATE INDEX gaps_by_burst ON gaps (burst_id, t_start_s);

CREATE TABLE samples (
  burst_id  INTEGER NOT NULL,  -- bursts.id; no REFERENCES: a per-row check costs ~10% of the insert rate
  idx       INTEGER NOT NULL,
  t_s       REAL    NOT NULL,
  rpm       REAL    NOT NULL,
  torque_Nm REAL    NOT NULL,
  power_W   REAL    NOT NULL,
  PRIMARY KEY (burst_id, idx)
) WITHOUT ROWID;

CREATE TABLE indicators (
  burst_id INTEGER NOT NULL REFERENCES bursts(id) ON DELETE CASCADE,
  channel  TEXT    NOT NULL CHECK (channel IN ('rpm', 'torque_Nm', 'power_W')),
  n        INTEGER NOT NULL,
  mean     REAL,
  std      REAL,
  min      REAL,
  max      REAL,
  period_s REAL,
  PRIMARY KEY (burst_id, channel)
);

CREATE TABLE torque_speed_law (
  burst_id                  INTEGER PRIMARY KEY REFERENCES bursts(id) ON DELETE CASCADE,
  slope_Nm_per_rpm          REAL,
  intercept_Nm              REAL,
  r2                        REAL,
  torque_rpm_corr           REAL,
  revolution_period_s       REAL,
  main_period_s             REAL,
  period_matches_revolution INTEGER NOT NULL CHECK (period_matches_revolution IN (0, 1))
);

CREATE TABLE rolling (
  burst_id       INTEGER NOT NULL REFERENCES bursts(id) ON DELETE CASCADE,
  t_s            REAL    NOT NULL,
  rpm_mean       REAL,
  rpm_std        REAL,
  torque_mean_Nm REAL,
  torque_std_Nm  REAL,
  power_mean_W   REAL,
  power_std_W    REAL,
  PRIMARY KEY (burst_id, t_s)
) WITHOUT ROWID;

CREATE VIEW burst_summary AS
SELECT
  b.id                  AS burst_id,
  a.id                  AS batch_id,
  a.name                AS batch,
  a.mill                AS mill,
  a.material            AS material,
  a.powder_mass_g       AS powder_mass_g,
  a.powder_vs_media     AS powder_vs_media,
  b.source_file         AS source_file,
  b.content_sha256      AS content_sha256,
  b.milling_time_h      AS milling_time_h,
  b.samples             AS samples,
  b.gaps                AS gaps,
  b.missing_samples     AS missing_samples,
  b.sample_period_s     AS sample_period_s,
  b.t0_s                AS t0_s,
  b.duration_s          AS duration_s,
  b.raw_samples_stored  AS raw_samples_stored,
  b.imported_utc        AS imported_utc,
  r.mean                AS rpm_mean,
  r.std                 AS rpm_std,
  r.min                 AS rpm_min,
  r.max                 AS rpm_max,
  r.period_s            AS rpm_period_s,
  q.mean                AS torque_mean_Nm,
  q.std                 AS torque_std_Nm,
  q.min                 AS torque_min_Nm,
  q.max                 AS torque_max_Nm,
  q.period_s            AS torque_period_s,
  p.mean                AS power_mean_W,
  p.std                 AS power_std_W,
  p.min                 AS power_min_W,
  p.max                 AS power_max_W,
  p.period_s            AS power_period_s,
  l.slope_Nm_per_rpm    AS slope_Nm_per_rpm,
  l.intercept_Nm        AS intercept_Nm,
  l.r2                  AS r2,
  l.torque_rpm_corr     AS torque_rpm_corr,
  l.revolution_period_s AS revolution_period_s,
  l.main_period_s       AS main_period_s,
  l.period_matches_revolution AS period_matches_revolution
FROM bursts b
JOIN batches a               ON a.id = b.batch_id
LEFT JOIN indicators r       ON r.burst_id = b.id AND r.channel = 'rpm'
LEFT JOIN indicators q       ON q.burst_id = b.id AND q.channel = 'torque_Nm'
LEFT JOIN indicators p       ON p.burst_id = b.id AND p.channel = 'power_W'
LEFT JOIN torque_speed_law l ON l.burst_id = b.id;
)sql",
    // ---- v2: the daemon's live stream ----------------------------------------
    R"sql(
CREATE TABLE stream_samples (
  batch_id  INTEGER NOT NULL,  -- batches.id; no REFERENCES, as for samples (insert rate)
  t_s       REAL    NOT NULL,  -- seconds since the Unix epoch (the poll's slot time)
  rpm       REAL    NOT NULL,
  torque_Nm REAL    NOT NULL,
  power_W   REAL    NOT NULL,
  PRIMARY KEY (batch_id, t_s)
) WITHOUT ROWID;

CREATE TABLE stream_gaps (
  batch_id        INTEGER NOT NULL REFERENCES batches(id),
  t_start_s       REAL    NOT NULL,
  t_end_s         REAL    NOT NULL,
  missing_samples INTEGER NOT NULL,
  reason          TEXT    NOT NULL CHECK (reason IN ('missed', 'fault', 'queue_full', 'write_failed'))
);
CREATE INDEX stream_gaps_by_batch_time ON stream_gaps (batch_id, t_start_s);
)sql",
    // ---- v3: the daemon's twin comparisons (one per burst compared) ------------
    R"sql(
CREATE TABLE twin_comparisons (
  burst_id               INTEGER PRIMARY KEY REFERENCES bursts(id),
  measured_power_mean_W  REAL,     -- the burst's measured power over the twin's measuring time
  measured_power_std_W   REAL,
  twin_dissipated_mean_W REAL,     -- the twin's dissipated power (1 ms samples)
  twin_dissipated_std_W  REAL,
  ratio                  REAL,     -- twin mean / measured mean
  diverged               INTEGER NOT NULL CHECK (diverged IN (0, 1)),  -- |ratio - 1| > twin.tolerance
  config                 TEXT    NOT NULL,  -- the mill file and its overrides
  wall_s                 REAL,     -- wall time of the twin run
  created_utc            TEXT    NOT NULL
);
)sql",
    // ---- v4: the daemon's batch state and more gap reasons ---------------------
    // stream_gaps is rebuilt (SQLite cannot change a CHECK in place) to take the
    // reasons of rejected answers and of restarts. batch_state keeps what a batch has
    // accumulated (dose energy, milling time, downtime) and its settings across
    // restarts; daemon_state names the batch the daemon is running.
    R"sql(
CREATE TABLE stream_gaps_v4 (
  batch_id        INTEGER NOT NULL REFERENCES batches(id),
  t_start_s       REAL    NOT NULL,
  t_end_s         REAL    NOT NULL,
  missing_samples INTEGER NOT NULL,
  reason          TEXT    NOT NULL CHECK (reason IN ('missed', 'fault', 'queue_full', 'write_failed',
                                                     'bad_answer', 'invalid', 'out_of_range', 'restart'))
);
INSERT INTO stream_gaps_v4 (batch_id, t_start_s, t_end_s, missing_samples, reason)
  SELECT batch_id, t_start_s, t_end_s, missing_samples, reason FROM stream_gaps;
DROP TABLE stream_gaps;
ALTER TABLE stream_gaps_v4 RENAME TO stream_gaps;
CREATE INDEX stream_gaps_by_batch_time ON stream_gaps (batch_id, t_start_s);

CREATE TABLE batch_state (
  batch_id           INTEGER PRIMARY KEY REFERENCES batches(id),
  started_t_s        REAL    NOT NULL,  -- when the batch started (Unix s)
  started_by         TEXT    NOT NULL CHECK (started_by IN ('config', 'api')),
  material           TEXT,
  powder_mass_g      REAL,
  reference_Wh_per_g REAL,
  energy_J           REAL    NOT NULL DEFAULT 0,  -- integrated while the mill runs
  milling_s          REAL    NOT NULL DEFAULT 0,  -- time with the speed above the threshold
  uncovered_s        REAL    NOT NULL DEFAULT 0,  -- time in gaps while running (not integrated)
  downtime_s         REAL    NOT NULL DEFAULT 0,  -- time the daemon was not running
  restarts           INTEGER NOT NULL DEFAULT 0,
  last_t_s           REAL,                        -- the last sample accounted
  updated_t_s        REAL    NOT NULL
);
CREATE TABLE daemon_state (
  key   TEXT PRIMARY KEY,
  value TEXT NOT NULL
) WITHOUT ROWID;
)sql",
    // ---- v5: the stream's 1 s rollup (dashboards read it; kept longer than the raw rows) ----
    // Existing stream rows are rolled up here, once (sqrt: SQLite's math functions).
    R"sql(
CREATE TABLE stream_rollup_1s (
  batch_id       INTEGER NOT NULL,  -- batches.id; no REFERENCES, as for stream_samples
  t_s            INTEGER NOT NULL,  -- the second: samples with t_s <= sample time < t_s + 1 (Unix seconds)
  n              INTEGER NOT NULL,  -- samples in it
  rpm_mean       REAL, rpm_min       REAL, rpm_max       REAL, rpm_std       REAL,
  torque_mean_Nm REAL, torque_min_Nm REAL, torque_max_Nm REAL, torque_std_Nm REAL,
  power_mean_W   REAL, power_min_W   REAL, power_max_W   REAL, power_std_W   REAL,
  PRIMARY KEY (batch_id, t_s)
) WITHOUT ROWID;
INSERT INTO stream_rollup_1s
SELECT batch_id, CAST(t_s AS INTEGER) AS sec, count(*),
  avg(rpm), min(rpm), max(rpm),
  CASE WHEN count(*) > 1 THEN sqrt(max(0.0, (sum(rpm * rpm) - count(*) * avg(rpm) * avg(rpm)) / (count(*) - 1))) END,
  avg(torque_Nm), min(torque_Nm), max(torque_Nm),
  CASE WHEN count(*) > 1 THEN sqrt(max(0.0, (sum(torque_Nm * torque_Nm) - count(*) * avg(torque_Nm) * avg(torque_Nm)) / (count(*) - 1))) END,
  avg(power_W), min(power_W), max(power_W),
  CASE WHEN count(*) > 1 THEN sqrt(max(0.0, (sum(power_W * power_W) - count(*) * avg(power_W) * avg(power_W)) / (count(*) - 1))) END
FROM stream_samples GROUP BY batch_id, sec;
)sql",
    // ---- v6: twin comparisons like for like: the twin's T w at the motor ---------
    // (ratio is twin motor power / measured from v6 on; older rows keep theirs: twin
    // dissipated / measured, and NULL in these columns)
    R"sql(
ALTER TABLE twin_comparisons ADD COLUMN twin_motor_power_mean_W REAL;  -- the twin's T w at the motor (1 ms samples)
ALTER TABLE twin_comparisons ADD COLUMN twin_motor_power_std_W  REAL;
ALTER TABLE twin_comparisons ADD COLUMN twin_motor_power_sem_W  REAL;  -- standard error of its mean (window means)
ALTER TABLE twin_comparisons ADD COLUMN measured_power_sem_W    REAL;  -- the same for the measured mean (blocks)
)sql",
    // ---- v7: named channels beside rpm, torque and power (vial_temperature_C, ...) ----
    // A burst's named channels get the indicators, rolling rows and raw samples the three
    // have, in tables keyed by the channel's name; the stream keeps them the same way.
    R"sql(
CREATE TABLE channel_indicators (
  burst_id INTEGER NOT NULL REFERENCES bursts(id) ON DELETE CASCADE,
  channel  TEXT    NOT NULL CHECK (channel <> '' AND channel NOT IN ('rpm', 'torque_Nm', 'power_W')),  -- e.g. vial_temperature_C
  unit     TEXT    NOT NULL,  -- e.g. C
  n        INTEGER NOT NULL,
  mean     REAL,
  std      REAL,
  min      REAL,
  max      REAL,
  period_s REAL,
  PRIMARY KEY (burst_id, channel)
);
CREATE TABLE channel_rolling (
  burst_id INTEGER NOT NULL REFERENCES bursts(id) ON DELETE CASCADE,
  channel  TEXT    NOT NULL,
  t_s      REAL    NOT NULL,
  mean     REAL,
  std      REAL,
  PRIMARY KEY (burst_id, channel, t_s)
) WITHOUT ROWID;
CREATE TABLE channel_samples (
  burst_id INTEGER NOT NULL,  -- bursts.id; no REFERENCES, as for samples (insert rate)
  channel  TEXT    NOT NULL,
  idx      INTEGER NOT NULL,  -- samples.idx of the same row
  value    REAL    NOT NULL,
  PRIMARY KEY (burst_id, channel, idx)
) WITHOUT ROWID;
CREATE TABLE stream_channels (
  batch_id INTEGER NOT NULL REFERENCES batches(id),
  channel  TEXT    NOT NULL,
  unit     TEXT    NOT NULL,
  PRIMARY KEY (batch_id, channel)
) WITHOUT ROWID;
CREATE TABLE stream_channel_samples (
  batch_id INTEGER NOT NULL,  -- batches.id; no REFERENCES, as for stream_samples
  channel  TEXT    NOT NULL,
  t_s      REAL    NOT NULL,  -- stream_samples.t_s of the same poll
  value    REAL    NOT NULL,
  PRIMARY KEY (batch_id, channel, t_s)
) WITHOUT ROWID;
CREATE TABLE stream_channel_rollup_1s (
  batch_id INTEGER NOT NULL,
  channel  TEXT    NOT NULL,
  t_s      INTEGER NOT NULL,  -- the second, as in stream_rollup_1s
  n        INTEGER NOT NULL,
  mean     REAL, min REAL, max REAL, std REAL,
  PRIMARY KEY (batch_id, channel, t_s)
) WITHOUT ROWID;
)sql",
    // ---- v8: the dynamic twin: one mill-file key fitted to each burst ([twin.track]) ----
    // One row per burst and key: the fit of `key` to that burst, warm-started from the row
    // before (docs/daemon.md "The dynamic twin"). value and sigma are what the fit gave;
    // identifiable = 0 says they mean nothing (why says why) and the daemon kept its last value.
    R"sql(
CREATE TABLE twin_tracks (
  burst_id       INTEGER NOT NULL REFERENCES bursts(id),
  key            TEXT    NOT NULL CHECK (key <> ''),  -- the mill-file key (twin.track.key), e.g. contact.ball_ball.rolling_friction
  milling_time_h REAL,              -- the burst's milling time (bursts.milling_time_h)
  value          REAL,              -- fitted, in the key's own unit
  sigma          REAL,              -- its standard uncertainty; NULL when the fit gave none
  chi2           REAL,              -- at the fitted value (3 targets: mean power, 1 ms std, mean speed)
  dof            INTEGER,
  chi2_span      REAL,              -- chi2 over the fit's evaluations, largest - smallest (< 1: flat)
  identifiable   INTEGER NOT NULL CHECK (identifiable IN (0, 1)),
  why            TEXT,              -- when not identifiable: the reason
  start          REAL,              -- the optimiser's start (the previous identifiable value)
  lo             REAL    NOT NULL,  -- twin.track.bounds
  hi             REAL    NOT NULL,
  evaluations    INTEGER,
  wall_s         REAL,              -- of the fit
  created_utc    TEXT    NOT NULL,
  PRIMARY KEY (burst_id, key)
);
)sql",
    // ---- v9: the contact models and coefficients each twin comparison ran with ----
    // (twin::contact_json's object, as dem run --json's `contact`; NULL in older rows)
    R"sql(
ALTER TABLE twin_comparisons ADD COLUMN contact TEXT;  -- JSON: {coating, ball_ball, ball_wall}
)sql",
};
static_assert(std::size(kMigrations) == static_cast<std::size_t>(kSchemaVersion),
              "one migration per schema version");

constexpr int kBusyTimeoutMs = 5000;

// Raw samples are inserted kSampleRowsPerInsert rows per statement execution:
// the per-execution overhead of sqlite3_step/sqlite3_reset is then shared by
// many rows (measured ~+40% rows/s over one row per statement; docs/schema.md).
constexpr int kSampleRowsPerInsert = 32;

// "INSERT INTO samples ... VALUES (?1, ?2, ..., ?6), (?1, ?7, ..., ?11), ...":
// ?1 is the burst id, shared by all rows; row r binds ?(2+5r) .. ?(6+5r).
std::string sample_insert_sql(int rows) {
  std::string sql = "INSERT INTO samples (burst_id, idx, t_s, rpm, torque_Nm, power_W) VALUES ";
  int p = 2;
  for (int r = 0; r < rows; ++r) {
    if (r) sql += ", ";
    sql += "(?1";
    for (int c = 0; c < 5; ++c) sql += ", ?" + std::to_string(p++);
    sql += ")";
  }
  return sql;
}

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// A failure inside the store, before the public entry point has added the
// database path and what it was doing.
class SqlFailure : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

[[noreturn]] void throw_sqlite(sqlite3* db) { throw SqlFailure(sqlite3_errmsg(db)); }

// Runs SQL text (possibly several statements) that returns no rows of interest.
void exec(sqlite3* db, const char* sql) {
  char* err = nullptr;
  if (sqlite3_exec(db, sql, nullptr, nullptr, &err) != SQLITE_OK) {
    std::string msg = err ? err : sqlite3_errmsg(db);
    sqlite3_free(err);
    throw SqlFailure(msg);
  }
}

// Owns one prepared statement.
class Stmt {
 public:
  Stmt(sqlite3* db, std::string_view sql) {
    if (sqlite3_prepare_v3(db, sql.data(), static_cast<int>(sql.size()), SQLITE_PREPARE_PERSISTENT, &s_,
                           nullptr) != SQLITE_OK)
      throw_sqlite(db);
  }
  ~Stmt() { sqlite3_finalize(s_); }
  Stmt(const Stmt&) = delete;
  Stmt& operator=(const Stmt&) = delete;
  sqlite3_stmt* get() const { return s_; }

 private:
  sqlite3_stmt* s_ = nullptr;
};

// One use of a statement: reset on the way in and on the way out, so that no
// statement is ever left holding a read snapshot or stale bindings.
class Use {
 public:
  explicit Use(const Stmt& stmt) : s_(stmt.get()) {
    sqlite3_reset(s_);
    sqlite3_clear_bindings(s_);
  }
  ~Use() { sqlite3_reset(s_); }
  Use(const Use&) = delete;
  Use& operator=(const Use&) = delete;

  Use& bind(int i, double v) { return check(sqlite3_bind_double(s_, i, v)); }  // NaN binds as NULL
  Use& bind(int i, std::int64_t v) { return check(sqlite3_bind_int64(s_, i, v)); }
  Use& bind(int i, bool v) { return check(sqlite3_bind_int(s_, i, v ? 1 : 0)); }
  Use& bind(int i, std::string_view v) {
    return check(sqlite3_bind_text(s_, i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT));
  }
  Use& bind(int i, const std::string& v) { return bind(i, std::string_view(v)); }
  Use& bind(int i, const std::optional<double>& v) { return v ? bind(i, *v) : null(i); }
  Use& bind(int i, const std::optional<std::string>& v) { return v ? bind(i, std::string_view(*v)) : null(i); }
  Use& null(int i) { return check(sqlite3_bind_null(s_, i)); }

  // True when a row is available, false when done; throws on failure.
  bool step() {
    const int rc = sqlite3_step(s_);
    if (rc == SQLITE_ROW) return true;
    if (rc == SQLITE_DONE) return false;
    throw_sqlite(sqlite3_db_handle(s_));
  }
  void run() {  // a statement that returns no row
    while (step()) {
    }
  }
  // Runs a statement that returns no row and resets it, ready for new bindings
  // (a statement can only be re-bound after sqlite3_reset).
  void run_and_reset() {
    run();
    sqlite3_reset(s_);
  }

  bool is_null(int col) const { return sqlite3_column_type(s_, col) == SQLITE_NULL; }
  std::int64_t int64(int col) const { return sqlite3_column_int64(s_, col); }
  double real(int col) const { return is_null(col) ? kNaN : sqlite3_column_double(s_, col); }  // NULL -> NaN
  std::optional<double> opt_real(int col) const {
    if (is_null(col)) return std::nullopt;
    return sqlite3_column_double(s_, col);
  }
  std::string text(int col) const {
    const auto* p = reinterpret_cast<const char*>(sqlite3_column_text(s_, col));
    return p ? std::string(p, static_cast<std::size_t>(sqlite3_column_bytes(s_, col))) : std::string();
  }
  std::optional<std::string> opt_text(int col) const {
    if (is_null(col)) return std::nullopt;
    return text(col);
  }

 private:
  Use& check(int rc) {
    if (rc != SQLITE_OK) throw_sqlite(sqlite3_db_handle(s_));
    return *this;
  }
  sqlite3_stmt* s_;
};

int read_user_version(sqlite3* db) {
  Stmt st(db, "PRAGMA user_version");
  Use q(st);
  return q.step() ? static_cast<int>(q.int64(0)) : 0;
}

std::string newer_schema_message(const std::string& path, int version) {
  return path + ": schema version " + std::to_string(version) + " is newer than this milltwin supports (" +
         std::to_string(kSchemaVersion) + ")";
}

// The message of every StoreError: "<db path>: [<what>: ]<reason>".
StoreError store_error(const std::string& path, std::string_view what, std::string_view reason) {
  std::string msg = path;
  msg += ": ";
  if (!what.empty()) {
    msg += what;
    msg += ": ";
  }
  msg += reason;
  return StoreError(msg);
}

}  // namespace

// ---------------------------------------------------------------------------
// Prepared statements, made once per Store after the schema is in place.
// ---------------------------------------------------------------------------
struct Store::Statements {
  explicit Statements(sqlite3* db)
      : begin_read(db, "BEGIN"),
        begin_write(db, "BEGIN IMMEDIATE"),
        commit(db, "COMMIT"),
        rollback(db, "ROLLBACK"),
        user_version(db, "PRAGMA user_version"),
        batch_insert(db, "INSERT INTO batches (name) VALUES (?1) ON CONFLICT (name) DO NOTHING"),
        batch_fill(db,
                   "UPDATE batches SET mill = coalesce(mill, ?2), material = coalesce(material, ?3), "
                   "powder_mass_g = coalesce(powder_mass_g, ?4), "
                   "powder_vs_media = coalesce(powder_vs_media, ?5) WHERE name = ?1"),
        batch_id(db, "SELECT id FROM batches WHERE name = ?1"),
        batch_get(db, "SELECT name, mill, material, powder_mass_g, powder_vs_media FROM batches WHERE name = ?1"),
        burst_find(db, "SELECT id FROM bursts WHERE batch_id = ?1 AND content_sha256 = ?2"),
        burst_insert(db,
                     "INSERT INTO bursts (batch_id, source_file, content_sha256, milling_time_h, samples, gaps, "
                     "missing_samples, sample_period_s, t0_s, duration_s, raw_samples_stored) "
                     "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11)"),
        gap_insert(db, "INSERT INTO gaps (burst_id, t_start_s, t_end_s, missing_samples) VALUES (?1, ?2, ?3, ?4)"),
        indicator_insert(db,
                         "INSERT INTO indicators (burst_id, channel, n, mean, std, min, max, period_s) "
                         "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)"),
        law_insert(db,
                   "INSERT INTO torque_speed_law (burst_id, slope_Nm_per_rpm, intercept_Nm, r2, torque_rpm_corr, "
                   "revolution_period_s, main_period_s, period_matches_revolution) "
                   "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)"),
        rolling_insert(db,
                       "INSERT INTO rolling (burst_id, t_s, rpm_mean, rpm_std, torque_mean_Nm, torque_std_Nm, "
                       "power_mean_W, power_std_W) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)"),
        sample_insert(db, sample_insert_sql(1)),
        sample_insert_many(db, sample_insert_sql(kSampleRowsPerInsert)),
        bursts_of_batch(db,
                        "SELECT b.id, b.source_file, b.milling_time_h, b.samples, b.gaps, "
                        "l.slope_Nm_per_rpm, l.intercept_Nm, l.r2, l.torque_rpm_corr, l.revolution_period_s, "
                        "l.main_period_s, l.period_matches_revolution, b.t0_s, b.duration_s "
                        "FROM bursts b JOIN batches a ON a.id = b.batch_id "
                        "LEFT JOIN torque_speed_law l ON l.burst_id = b.id "
                        "WHERE a.name = ?1 "
                        "ORDER BY b.milling_time_h IS NULL, b.milling_time_h, b.id"),
        channels_of_burst(db,
                          "SELECT * FROM (SELECT channel, n, mean, std, min, max, period_s, '' AS unit "
                          "FROM indicators WHERE burst_id = ?1 "
                          "UNION ALL SELECT channel, n, mean, std, min, max, period_s, unit FROM channel_indicators "
                          "WHERE burst_id = ?1) "
                          "ORDER BY CASE channel WHEN 'rpm' THEN 0 WHEN 'torque_Nm' THEN 1 "
                          "WHEN 'power_W' THEN 2 ELSE 3 END, channel"),
        channel_indicator_insert(db,
                                 "INSERT INTO channel_indicators (burst_id, channel, unit, n, mean, std, min, max, "
                                 "period_s) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9)"),
        channel_rolling_insert(db,
                               "INSERT INTO channel_rolling (burst_id, channel, t_s, mean, std) "
                               "VALUES (?1, ?2, ?3, ?4, ?5)"),
        channel_sample_insert(db,
                              "INSERT INTO channel_samples (burst_id, channel, idx, value) VALUES (?1, ?2, ?3, ?4)") {}

  Stmt begin_read, begin_write, commit, rollback, user_version;
  Stmt batch_insert, batch_fill, batch_id, batch_get;
  Stmt burst_find, burst_insert, gap_insert, indicator_insert, law_insert, rolling_insert;
  Stmt sample_insert, sample_insert_many;  // 1 and kSampleRowsPerInsert rows per execution
  Stmt bursts_of_batch, channels_of_burst;
  Stmt channel_indicator_insert, channel_rolling_insert, channel_sample_insert;  // v7
};

struct Store::StreamStatements {
  explicit StreamStatements(sqlite3* db)
      : sample_insert(db,
                      "INSERT OR IGNORE INTO stream_samples (batch_id, t_s, rpm, torque_Nm, power_W) "
                      "VALUES (?1, ?2, ?3, ?4, ?5)"),
        gap_insert(db,
                   "INSERT INTO stream_gaps (batch_id, t_start_s, t_end_s, missing_samples, reason) "
                   "VALUES (?1, ?2, ?3, ?4, ?5)"),
        delete_samples(db, "DELETE FROM stream_samples WHERE batch_id = ?1 AND t_s < ?2"),
        delete_gaps(db, "DELETE FROM stream_gaps WHERE batch_id = ?1 AND t_end_s < ?2"),
        count_samples(db, "SELECT count(*), min(t_s), max(t_s) FROM stream_samples WHERE batch_id = ?1"),
        count_gaps(db, "SELECT count(*), coalesce(sum(missing_samples), 0) FROM stream_gaps WHERE batch_id = ?1"),
        window(db,
               "SELECT t_s, rpm, torque_Nm, power_W FROM stream_samples WHERE batch_id = ?1 AND t_s >= ?2 "
               "AND t_s < ?3 ORDER BY t_s"),
        rollup_insert(db,
                      "INSERT INTO stream_rollup_1s (batch_id, t_s, n, rpm_mean, rpm_min, rpm_max, rpm_std, "
                      "torque_mean_Nm, torque_min_Nm, torque_max_Nm, torque_std_Nm, power_mean_W, power_min_W, "
                      "power_max_W, power_std_W) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, "
                      "?14, ?15) ON CONFLICT (batch_id, t_s) DO NOTHING"),
        rollup_replace(db,
                       "INSERT OR REPLACE INTO stream_rollup_1s (batch_id, t_s, n, rpm_mean, rpm_min, rpm_max, "
                       "rpm_std, torque_mean_Nm, torque_min_Nm, torque_max_Nm, torque_std_Nm, power_mean_W, "
                       "power_min_W, power_max_W, power_std_W) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, "
                       "?11, ?12, ?13, ?14, ?15)"),
        rollup_window(db,
                      "SELECT t_s, n, rpm_mean, rpm_min, rpm_max, rpm_std, torque_mean_Nm, torque_min_Nm, "
                      "torque_max_Nm, torque_std_Nm, power_mean_W, power_min_W, power_max_W, power_std_W "
                      "FROM stream_rollup_1s WHERE batch_id = ?1 AND t_s >= ?2 AND t_s < ?3 ORDER BY t_s"),
        rollup_newest(db, "SELECT max(t_s) FROM stream_rollup_1s WHERE batch_id = ?1"),
        rollup_delete(db, "DELETE FROM stream_rollup_1s WHERE batch_id = ?1 AND t_s < ?2"),
        channel_insert(db, "INSERT OR IGNORE INTO stream_channels (batch_id, channel, unit) VALUES (?1, ?2, ?3)"),
        channels_of_batch(db, "SELECT channel, unit FROM stream_channels WHERE batch_id = ?1 ORDER BY channel"),
        channel_sample_insert(db,
                              "INSERT OR IGNORE INTO stream_channel_samples (batch_id, channel, t_s, value) "
                              "VALUES (?1, ?2, ?3, ?4)"),
        channel_window(db,
                       "SELECT t_s, value FROM stream_channel_samples WHERE batch_id = ?1 AND channel = ?2 "
                       "AND t_s >= ?3 AND t_s < ?4 ORDER BY t_s"),
        channel_delete_samples(db, "DELETE FROM stream_channel_samples WHERE batch_id = ?1 AND t_s < ?2"),
        channel_rollup_insert(db,
                              "INSERT INTO stream_channel_rollup_1s (batch_id, channel, t_s, n, mean, min, max, std) "
                              "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8) ON CONFLICT (batch_id, channel, t_s) DO NOTHING"),
        channel_rollup_replace(db,
                               "INSERT OR REPLACE INTO stream_channel_rollup_1s (batch_id, channel, t_s, n, mean, "
                               "min, max, std) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)"),
        channel_rollup_window(db,
                              "SELECT t_s, n, mean, min, max, std FROM stream_channel_rollup_1s WHERE batch_id = ?1 "
                              "AND channel = ?2 AND t_s >= ?3 AND t_s < ?4 ORDER BY t_s"),
        channel_rollup_delete(db, "DELETE FROM stream_channel_rollup_1s WHERE batch_id = ?1 AND t_s < ?2") {}
  Stmt sample_insert, gap_insert, delete_samples, delete_gaps, count_samples, count_gaps, window;
  Stmt rollup_insert, rollup_replace, rollup_window, rollup_newest, rollup_delete;
  Stmt channel_insert, channels_of_batch, channel_sample_insert, channel_window, channel_delete_samples;  // v7
  Stmt channel_rollup_insert, channel_rollup_replace, channel_rollup_window, channel_rollup_delete;
};

namespace {

// An explicit transaction that rolls back unless committed.
class Transaction {
 public:
  Transaction(sqlite3* db, const Stmt& begin, const Stmt& commit, const Stmt& rollback)
      : db_(db), commit_(commit), rollback_(rollback) {
    Use(begin).run();
  }
  ~Transaction() {
    if (!sqlite3_get_autocommit(db_)) {  // still open: failure or early exit
      sqlite3_stmt* s = rollback_.get();
      sqlite3_reset(s);
      sqlite3_step(s);
      sqlite3_reset(s);
    }
  }
  Transaction(const Transaction&) = delete;
  Transaction& operator=(const Transaction&) = delete;
  void commit() { Use(commit_).run(); }
  void rollback() { Use(rollback_).run(); }

 private:
  sqlite3* db_;
  const Stmt& commit_;
  const Stmt& rollback_;
};

}  // namespace

// ---------------------------------------------------------------------------

Store::Store(const std::string& path) : path_(path) {
  const int target = kSchemaVersion;
  const int rc = sqlite3_open_v2(path.c_str(), &db_, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE, nullptr);
  try {
    if (rc != SQLITE_OK) {
      if (!db_) throw SqlFailure("cannot allocate an SQLite connection");
      throw_sqlite(db_);
    }
    sqlite3_extended_result_codes(db_, 1);
    sqlite3_busy_timeout(db_, kBusyTimeoutMs);

    // Refuse a newer schema before changing anything in the file. This also
    // reads the header, so a file that is not a database fails here.
    if (int v = read_user_version(db_); v > kSchemaVersion) throw StoreError(newer_schema_message(path_, v));
    if (sqlite3_db_readonly(db_, "main") == 1) throw SqlFailure("the database file is read-only");

    {
      Stmt st(db_, "PRAGMA journal_mode = WAL");
      Use q(st);
      std::string mode = q.step() ? q.text(0) : std::string();
      for (char& c : mode) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
      if (mode != "wal")
        throw SqlFailure("could not switch to WAL journal mode (journal_mode is '" + mode + "')");
    }
    exec(db_, "PRAGMA synchronous = NORMAL");
    exec(db_, "PRAGMA foreign_keys = ON");
    exec(db_, "PRAGMA cache_size = -32768");  // 32 MiB: a whole burst's pages stay in memory until COMMIT
    exec(db_, "PRAGMA journal_size_limit = 67108864");  // after a checkpoint, truncate a WAL over 64 MiB

    // Forward migrations, one transaction each. The version is read again under
    // the write lock, so two processes opening a new file at once cannot both
    // apply the same migration.
    for (;;) {
      int v = read_user_version(db_);
      if (v > kSchemaVersion) throw StoreError(newer_schema_message(path_, v));
      if (v >= target) break;
      exec(db_, "BEGIN IMMEDIATE");
      try {
        v = read_user_version(db_);
        if (v > kSchemaVersion) throw StoreError(newer_schema_message(path_, v));
        if (v < target) {
          exec(db_, kMigrations[v]);
          exec(db_, ("PRAGMA user_version = " + std::to_string(v + 1)).c_str());
        }
        exec(db_, "COMMIT");
      } catch (...) {
        if (!sqlite3_get_autocommit(db_)) sqlite3_exec(db_, "ROLLBACK", nullptr, nullptr, nullptr);
        throw;
      }
    }

    stmts_ = std::make_unique<Statements>(db_);
    stream_ = std::make_unique<StreamStatements>(db_);
  } catch (...) {
    // The destructor will not run: release the connection here.
    stream_.reset();
    stmts_.reset();
    sqlite3_close_v2(db_);
    db_ = nullptr;
    try {
      throw;
    } catch (const SqlFailure& e) {
      throw store_error(path_, "", e.what());  // "<path>: <sqlite message>"
    }
  }
}

Store::~Store() {
  stream_.reset();
  stmts_.reset();  // finalize every statement before closing
  sqlite3_close_v2(db_);
}

int Store::schema_version() const {
  try {
    Use q(stmts_->user_version);
    return q.step() ? static_cast<int>(q.int64(0)) : 0;
  } catch (const SqlFailure& e) {
    throw store_error(path_, "reading the schema version", e.what());
  }
}

std::int64_t Store::ensure_batch(const BatchInfo& batch) {
  if (batch.name.empty()) throw store_error(path_, "storing a batch", "the batch name is empty");
  try {
    auto& s = *stmts_;
    Transaction tx(db_, s.begin_write, s.commit, s.rollback);
    Use(s.batch_insert).bind(1, batch.name).run();
    Use(s.batch_fill)
        .bind(1, batch.name)
        .bind(2, batch.mill)
        .bind(3, batch.material)
        .bind(4, batch.powder_mass_g)
        .bind(5, batch.powder_vs_media)
        .run();
    std::int64_t id = 0;
    {
      Use q(s.batch_id);
      q.bind(1, batch.name);
      if (!q.step()) throw SqlFailure("batch row not found after insert");
      id = q.int64(0);
    }
    tx.commit();
    return id;
  } catch (const SqlFailure& e) {
    throw store_error(path_, "storing batch '" + batch.name + "'", e.what());
  }
}

std::optional<BatchInfo> Store::batch(const std::string& name) const {
  try {
    Use q(stmts_->batch_get);
    q.bind(1, name);
    if (!q.step()) return std::nullopt;
    BatchInfo b;
    b.name = q.text(0);
    b.mill = q.opt_text(1);
    b.material = q.opt_text(2);
    b.powder_mass_g = q.opt_real(3);
    b.powder_vs_media = q.opt_text(4);
    return b;
  } catch (const SqlFailure& e) {
    throw store_error(path_, "reading batch '" + name + "'", e.what());
  }
}

InsertResult Store::insert_burst(std::int64_t batch_id, const BurstRecord& burst, bool replace) {
  const std::string what = "storing burst '" + burst.source_file + "'";

  // Checks that need no database: fail before anything is written.
  const std::size_t n = burst.t_s.size();
  if (burst.rpm.size() != n || burst.torque_Nm.size() != n || burst.power_W.size() != n)
    throw store_error(path_, what,
                      "raw sample spans differ in length (t_s " + std::to_string(n) + ", rpm " +
                          std::to_string(burst.rpm.size()) + ", torque_Nm " + std::to_string(burst.torque_Nm.size()) +
                          ", power_W " + std::to_string(burst.power_W.size()) + ")");
  const bool raw = n > 0;
  for (const ChannelSamples& c : burst.channel_samples)
    if (c.values.size() != n)
      throw store_error(path_, what,
                        "raw samples of channel " + c.channel + " (" + std::to_string(c.values.size()) +
                            ") differ in length from t_s (" + std::to_string(n) + ")");
  if (raw && static_cast<std::int64_t>(n) != burst.samples)
    throw store_error(path_, what,
                      "burst has " + std::to_string(burst.samples) + " samples but " + std::to_string(n) +
                          " raw samples were given");

  try {
    auto& s = *stmts_;
    Transaction tx(db_, s.begin_write, s.commit, s.rollback);

    std::optional<std::int64_t> existing;
    {
      Use q(s.burst_find);
      q.bind(1, batch_id).bind(2, burst.content_sha256);
      if (q.step()) existing = q.int64(0);
    }
    if (existing && !replace) {  // same content already in this batch: write nothing
      tx.rollback();
      return {*existing, true};
    }
    if (existing) {  // replace: the old rows go in this same transaction
      // Every child table by name: samples has no foreign key (insert rate), so no cascade.
      for (const char* table : {"twin_comparisons", "twin_tracks", "samples", "rolling", "gaps", "indicators", "torque_speed_law",
                                "channel_indicators", "channel_rolling", "channel_samples"}) {
        Stmt del(db_, std::string("DELETE FROM ") + table + " WHERE burst_id = ?1");
        Use(del).bind(1, *existing).run();
      }
      Stmt del(db_, "DELETE FROM bursts WHERE id = ?1");
      Use(del).bind(1, *existing).run();
    }

    Use(s.burst_insert)
        .bind(1, batch_id)
        .bind(2, burst.source_file)
        .bind(3, burst.content_sha256)
        .bind(4, burst.milling_time_h)
        .bind(5, burst.samples)
        .bind(6, static_cast<std::int64_t>(burst.gaps.size()))
        .bind(7, burst.missing_samples)
        .bind(8, burst.sample_period_s)
        .bind(9, burst.t0_s)
        .bind(10, burst.duration_s)
        .bind(11, raw)
        .run();
    const std::int64_t id = sqlite3_last_insert_rowid(db_);

    if (!burst.gaps.empty()) {
      Use q(s.gap_insert);
      q.bind(1, id);
      for (const GapRecord& g : burst.gaps) {
        q.bind(2, g.t_start_s).bind(3, g.t_end_s).bind(4, g.missing_samples);
        q.run_and_reset();
      }
    }
    if (!burst.channels.empty()) {
      Use q(s.indicator_insert);
      q.bind(1, id);
      for (const ChannelRecord& c : burst.channels) {
        if (!is_drive_channel(c.channel)) continue;
        q.bind(2, c.channel).bind(3, c.n).bind(4, c.mean).bind(5, c.std).bind(6, c.min).bind(7, c.max).bind(
            8, c.period_s);
        q.run_and_reset();
      }
      Use named(s.channel_indicator_insert);
      named.bind(1, id);
      for (const ChannelRecord& c : burst.channels) {
        if (is_drive_channel(c.channel)) continue;
        named.bind(2, c.channel).bind(3, c.unit).bind(4, c.n).bind(5, c.mean).bind(6, c.std).bind(7, c.min).bind(
            8, c.max).bind(9, c.period_s);
        named.run_and_reset();
      }
    }
    if (!burst.channel_rolling.empty()) {
      Use q(s.channel_rolling_insert);
      q.bind(1, id);
      for (const ChannelRollingRecord& r : burst.channel_rolling) {
        q.bind(2, r.channel).bind(3, r.t_s).bind(4, r.mean).bind(5, r.std);
        q.run_and_reset();
      }
    }
    if (raw && !burst.channel_samples.empty()) {
      Use q(s.channel_sample_insert);
      q.bind(1, id);
      for (const ChannelSamples& c : burst.channel_samples) {
        q.bind(2, c.channel);
        for (std::size_t i = 0; i < n; ++i) {
          q.bind(3, static_cast<std::int64_t>(i)).bind(4, c.values[i]);
          q.run_and_reset();
        }
      }
    }
    {
      const LawRecord& l = burst.law;
      Use(s.law_insert)
          .bind(1, id)
          .bind(2, l.slope_Nm_per_rpm)
          .bind(3, l.intercept_Nm)
          .bind(4, l.r2)
          .bind(5, l.torque_rpm_corr)
          .bind(6, l.revolution_period_s)
          .bind(7, l.main_period_s)
          .bind(8, l.period_matches_revolution)
          .run();
    }
    if (!burst.rolling.empty()) {
      Use q(s.rolling_insert);
      q.bind(1, id);
      for (const RollingRecord& r : burst.rolling) {
        q.bind(2, r.t_s)
            .bind(3, r.rpm_mean)
            .bind(4, r.rpm_std)
            .bind(5, r.torque_mean_Nm)
            .bind(6, r.torque_std_Nm)
            .bind(7, r.power_mean_W)
            .bind(8, r.power_std_W);
        q.run_and_reset();
      }
    }
    if (raw) {
      // The hot loop: reused statements, doubles bound directly, the burst id
      // bound once (bindings survive sqlite3_reset).
      const double* t = burst.t_s.data();
      const double* w = burst.rpm.data();
      const double* m = burst.torque_Nm.data();
      const double* p = burst.power_W.data();
      auto insert_rows = [&](const Stmt& stmt, std::size_t first, int rows) {
        sqlite3_stmt* st = stmt.get();
        for (int r = 0; r < rows; ++r) {
          const std::size_t i = first + static_cast<std::size_t>(r);
          const int b = 2 + 5 * r;
          sqlite3_bind_int64(st, b, static_cast<sqlite3_int64>(i));
          sqlite3_bind_double(st, b + 1, t[i]);
          sqlite3_bind_double(st, b + 2, w[i]);
          sqlite3_bind_double(st, b + 3, m[i]);
          sqlite3_bind_double(st, b + 4, p[i]);
        }
        if (sqlite3_step(st) != SQLITE_DONE) {
          const std::string msg = sqlite3_errmsg(db_);
          throw SqlFailure("raw samples " + std::to_string(first) + ".." + std::to_string(first + rows - 1) +
                           ": " + msg);
        }
        sqlite3_reset(st);
      };
      std::size_t i = 0;
      constexpr auto kMany = static_cast<std::size_t>(kSampleRowsPerInsert);
      if (n >= kMany) {
        Use q(s.sample_insert_many);
        q.bind(1, id);
        for (; i + kMany <= n; i += kMany) insert_rows(s.sample_insert_many, i, kSampleRowsPerInsert);
      }
      if (i < n) {
        Use q(s.sample_insert);
        q.bind(1, id);
        for (; i < n; ++i) insert_rows(s.sample_insert, i, 1);
      }
    }

    tx.commit();
    return {id, false, existing.has_value()};
  } catch (const SqlFailure& e) {
    throw store_error(path_, what, e.what());
  }
}

std::vector<StoredBurst> Store::batch_bursts(const std::string& batch_name) const {
  try {
    auto& s = *stmts_;
    // One read transaction: a consistent snapshot even while another process writes.
    Transaction tx(db_, s.begin_read, s.commit, s.rollback);
    std::vector<StoredBurst> out;
    {
      Use q(s.bursts_of_batch);
      q.bind(1, batch_name);
      while (q.step()) {
        StoredBurst b;
        b.burst_id = q.int64(0);
        b.source_file = q.text(1);
        b.milling_time_h = q.opt_real(2);
        b.samples = q.int64(3);
        b.gaps = q.int64(4);
        b.law.slope_Nm_per_rpm = q.real(5);
        b.law.intercept_Nm = q.real(6);
        b.law.r2 = q.real(7);
        b.law.torque_rpm_corr = q.real(8);
        b.law.revolution_period_s = q.real(9);
        b.law.main_period_s = q.opt_real(10);
        b.law.period_matches_revolution = q.int64(11) != 0;
        b.t0_s = q.real(12);
        b.duration_s = q.real(13);
        out.push_back(std::move(b));
      }
    }
    for (StoredBurst& b : out) {
      Use q(s.channels_of_burst);
      q.bind(1, b.burst_id);
      while (q.step()) {
        ChannelRecord c;
        c.channel = q.text(0);
        c.n = q.int64(1);
        c.mean = q.real(2);
        c.std = q.real(3);
        c.min = q.real(4);
        c.max = q.real(5);
        c.period_s = q.opt_real(6);
        c.unit = q.text(7);
        b.channels.push_back(std::move(c));
      }
    }
    tx.commit();
    return out;
  } catch (const SqlFailure& e) {
    throw store_error(path_, "reading the bursts of batch '" + batch_name + "'", e.what());
  }
}

// ---------------------------------------------------------------------------
// The live stream (schema v2)
// ---------------------------------------------------------------------------

std::int64_t Store::append_stream(std::int64_t batch_id, std::span<const StreamSample> samples,
                                  std::span<const StreamGap> gaps) {
  return append_stream(batch_id, samples, gaps, {});
}

namespace {

// Two summaries of disjoint sample sets, pooled (Chan et al.'s parallel variance).
RollupStats pool(const RollupStats& a, std::int64_t na, const RollupStats& b, std::int64_t nb) {
  const double n1 = static_cast<double>(na), n2 = static_cast<double>(nb), n = n1 + n2;
  const double d = b.mean - a.mean;
  const double m2a = na > 1 ? a.std * a.std * (n1 - 1) : 0.0, m2b = nb > 1 ? b.std * b.std * (n2 - 1) : 0.0;
  RollupStats out;
  out.mean = a.mean + d * n2 / n;
  out.min = std::min(a.min, b.min);
  out.max = std::max(a.max, b.max);
  out.std = n > 1 ? std::sqrt((m2a + m2b + d * d * n1 * n2 / n) / (n - 1)) : kNaN;
  return out;
}

RollupRow read_rollup_row(const Use& q) {
  RollupRow r;
  r.second_s = q.int64(0);
  r.n = q.int64(1);
  RollupStats* ch[] = {&r.rpm, &r.torque_Nm, &r.power_W};
  for (int c = 0; c < 3; ++c) *ch[c] = {q.real(2 + 4 * c), q.real(3 + 4 * c), q.real(4 + 4 * c), q.real(5 + 4 * c)};
  return r;
}

void bind_rollup_row(Use& q, std::int64_t batch_id, const RollupRow& r) {
  q.bind(1, batch_id).bind(2, r.second_s).bind(3, r.n);
  const RollupStats* ch[] = {&r.rpm, &r.torque_Nm, &r.power_W};
  for (int c = 0; c < 3; ++c)
    q.bind(4 + 4 * c, ch[c]->mean).bind(5 + 4 * c, ch[c]->min).bind(6 + 4 * c, ch[c]->max).bind(7 + 4 * c, ch[c]->std);
}

}  // namespace

std::int64_t Store::append_stream(std::int64_t batch_id, std::span<const StreamSample> samples,
                                  std::span<const StreamGap> gaps, std::span<const RollupRow> rollup) {
  return append_stream(batch_id, samples, gaps, rollup, {});
}

std::int64_t Store::append_stream(std::int64_t batch_id, std::span<const StreamSample> samples,
                                  std::span<const StreamGap> gaps, std::span<const RollupRow> rollup,
                                  std::span<const StreamChannel> channels) {
  if (channels.size() > kMaxNamedChannels)
    throw store_error(path_, "appending to the stream",
                      std::to_string(channels.size()) + " named channels, at most " + std::to_string(kMaxNamedChannels));
  try {
    auto& s = *stmts_;
    Transaction tx(db_, s.begin_write, s.commit, s.rollback);
    std::int64_t written = 0;
    if (!samples.empty()) {
      Use q(stream_->sample_insert);
      q.bind(1, batch_id);
      sqlite3_stmt* st = stream_->sample_insert.get();
      for (const StreamSample& x : samples) {
        sqlite3_bind_double(st, 2, x.t_s);
        sqlite3_bind_double(st, 3, x.rpm);
        sqlite3_bind_double(st, 4, x.torque_Nm);
        sqlite3_bind_double(st, 5, x.power_W);
        if (sqlite3_step(st) != SQLITE_DONE) throw_sqlite(db_);
        written += sqlite3_changes(db_);
        sqlite3_reset(st);
      }
    }
    if (!channels.empty()) {
      {
        Use q(stream_->channel_insert);
        q.bind(1, batch_id);
        for (const StreamChannel& c : channels) {
          q.bind(2, c.name).bind(3, c.unit);
          q.run_and_reset();
        }
      }
      Use q(stream_->channel_sample_insert);
      q.bind(1, batch_id);
      for (std::size_t c = 0; c < channels.size(); ++c) {
        q.bind(2, channels[c].name);
        for (const StreamSample& x : samples) {
          q.bind(3, x.t_s).bind(4, x.named[c]);
          q.run_and_reset();
        }
      }
    }
    if (!gaps.empty()) {
      Use q(stream_->gap_insert);
      q.bind(1, batch_id);
      for (const StreamGap& g : gaps) {
        q.bind(2, g.t_start_s).bind(3, g.t_end_s).bind(4, g.missing_samples).bind(5, g.reason);
        q.run_and_reset();
      }
    }
    for (const RollupRow& r : rollup) {
      if (r.n <= 0) continue;
      {
        Use q(stream_->rollup_insert);
        bind_rollup_row(q, batch_id, r);
        q.run();
      }
      if (sqlite3_changes(db_) > 0) continue;
      // The second is already stored (the daemon restarted within it): pool the two.
      RollupRow old;
      {
        Use q(stream_->rollup_window);
        q.bind(1, batch_id).bind(2, r.second_s).bind(3, r.second_s + 1);
        if (!q.step()) throw SqlFailure("rollup row " + std::to_string(r.second_s) + " vanished");
        old = read_rollup_row(q);
      }
      RollupRow merged = r;
      merged.n = old.n + r.n;
      merged.rpm = pool(old.rpm, old.n, r.rpm, r.n);
      merged.torque_Nm = pool(old.torque_Nm, old.n, r.torque_Nm, r.n);
      merged.power_W = pool(old.power_W, old.n, r.power_W, r.n);
      Use q(stream_->rollup_replace);
      bind_rollup_row(q, batch_id, merged);
      q.run();
    }
    for (std::size_t c = 0; c < channels.size(); ++c)
      for (const RollupRow& r : rollup) {
        if (r.n <= 0) continue;
        auto bind = [&](Use& q, std::int64_t n, const RollupStats& st) {
          q.bind(1, batch_id).bind(2, channels[c].name).bind(3, r.second_s).bind(4, n);
          q.bind(5, st.mean).bind(6, st.min).bind(7, st.max).bind(8, st.std);
        };
        {
          Use q(stream_->channel_rollup_insert);
          bind(q, r.n, r.named[c]);
          q.run();
        }
        if (sqlite3_changes(db_) > 0) continue;
        ChannelRollupRow old;  // a restart within the second: pooled, as above
        {
          Use q(stream_->channel_rollup_window);
          q.bind(1, batch_id).bind(2, channels[c].name).bind(3, r.second_s).bind(4, r.second_s + 1);
          if (!q.step()) throw SqlFailure("rollup row " + std::to_string(r.second_s) + " vanished");
          old = {q.int64(0), q.int64(1), {q.real(2), q.real(3), q.real(4), q.real(5)}};
        }
        Use q(stream_->channel_rollup_replace);
        bind(q, old.n + r.n, pool(old.stats, old.n, r.named[c], r.n));
        q.run();
      }
    tx.commit();
    return written;
  } catch (const SqlFailure& e) {
    throw store_error(path_, "appending to the stream", e.what());
  }
}

// ---------------------------------------------------------------------------
// Twin comparisons (schema v3)
// ---------------------------------------------------------------------------

void Store::insert_twin_comparison(const TwinComparisonRecord& r) {
  try {
    Stmt st(db_,
            "INSERT OR REPLACE INTO twin_comparisons (burst_id, measured_power_mean_W, measured_power_std_W, "
            "twin_dissipated_mean_W, twin_dissipated_std_W, ratio, diverged, config, wall_s, created_utc, "
            "twin_motor_power_mean_W, twin_motor_power_std_W, twin_motor_power_sem_W, measured_power_sem_W, contact) "
            "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15)");
    Use(st)
        .bind(1, r.burst_id)
        .bind(2, r.measured_power_mean_W)
        .bind(3, r.measured_power_std_W)
        .bind(4, r.twin_dissipated_mean_W)
        .bind(5, r.twin_dissipated_std_W)
        .bind(6, r.ratio)
        .bind(7, r.diverged)
        .bind(8, r.config)
        .bind(9, r.wall_s)
        .bind(10, r.created_utc)
        .bind(11, r.twin_motor_power_mean_W)
        .bind(12, r.twin_motor_power_std_W)
        .bind(13, r.twin_motor_power_sem_W)
        .bind(14, r.measured_power_sem_W)
        .bind(15, r.contact)
        .run();
  } catch (const SqlFailure& e) {
    throw store_error(path_, "storing a twin comparison", e.what());
  }
}

// ---------------------------------------------------------------------------
// The dynamic twin's fits (schema v8)
// ---------------------------------------------------------------------------

void Store::insert_twin_track(const TwinTrackRecord& r) {
  try {
    Stmt st(db_,
            "INSERT OR REPLACE INTO twin_tracks (burst_id, key, milling_time_h, value, sigma, chi2, dof, chi2_span, "
            "identifiable, why, start, lo, hi, evaluations, wall_s, created_utc) "
            "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15, ?16)");
    Use(st)
        .bind(1, r.burst_id)
        .bind(2, r.key)
        .bind(3, r.milling_time_h)
        .bind(4, r.value)
        .bind(5, r.sigma)
        .bind(6, r.chi2)
        .bind(7, static_cast<std::int64_t>(r.dof))
        .bind(8, r.chi2_span)
        .bind(9, r.identifiable)
        .bind(10, r.why.empty() ? std::optional<std::string>() : std::optional<std::string>(r.why))
        .bind(11, r.start)
        .bind(12, r.lo)
        .bind(13, r.hi)
        .bind(14, static_cast<std::int64_t>(r.evaluations))
        .bind(15, r.wall_s)
        .bind(16, r.created_utc)
        .run();
  } catch (const SqlFailure& e) {
    throw store_error(path_, "storing a twin track row", e.what());
  }
}

std::vector<TwinTrackRecord> Store::twin_track(const std::string& batch_name) const {
  try {
    Stmt st(db_,
            "SELECT t.burst_id, t.key, t.milling_time_h, t.value, t.sigma, t.chi2, t.dof, t.chi2_span, t.identifiable, "
            "t.why, t.start, t.lo, t.hi, t.evaluations, t.wall_s, t.created_utc "
            "FROM twin_tracks t JOIN bursts b ON b.id = t.burst_id JOIN batches a ON a.id = b.batch_id "
            "WHERE a.name = ?1 ORDER BY t.milling_time_h IS NULL, t.milling_time_h, t.burst_id, t.key");
    Use q(st);
    q.bind(1, batch_name);
    std::vector<TwinTrackRecord> out;
    while (q.step()) {
      TwinTrackRecord r;
      r.burst_id = q.int64(0);
      r.key = q.text(1);
      r.milling_time_h = q.opt_real(2);
      r.value = q.real(3);
      r.sigma = q.real(4);
      r.chi2 = q.real(5);
      r.dof = static_cast<int>(q.int64(6));
      r.chi2_span = q.real(7);
      r.identifiable = q.int64(8) != 0;
      r.why = q.opt_text(9).value_or("");
      r.start = q.real(10);
      r.lo = q.real(11);
      r.hi = q.real(12);
      r.evaluations = static_cast<int>(q.int64(13));
      r.wall_s = q.real(14);
      r.created_utc = q.text(15);
      out.push_back(std::move(r));
    }
    return out;
  } catch (const SqlFailure& e) {
    throw store_error(path_, "reading the twin track", e.what());
  }
}

std::int64_t Store::delete_stream_before(std::int64_t batch_id, double t_s) {
  try {
    auto& s = *stmts_;
    Transaction tx(db_, s.begin_write, s.commit, s.rollback);
    Use(stream_->delete_samples).bind(1, batch_id).bind(2, t_s).run();
    const std::int64_t n = sqlite3_changes(db_);
    Use(stream_->channel_delete_samples).bind(1, batch_id).bind(2, t_s).run();
    Use(stream_->delete_gaps).bind(1, batch_id).bind(2, t_s).run();
    tx.commit();
    return n;
  } catch (const SqlFailure& e) {
    throw store_error(path_, "deleting old stream samples", e.what());
  }
}

StreamCounts Store::stream_counts(std::int64_t batch_id) const {
  try {
    auto& s = *stmts_;
    Transaction tx(db_, s.begin_read, s.commit, s.rollback);
    StreamCounts c;
    {
      Use q(stream_->count_samples);
      q.bind(1, batch_id);
      if (q.step()) {
        c.samples = q.int64(0);
        c.first_t_s = q.opt_real(1);
        c.last_t_s = q.opt_real(2);
      }
    }
    {
      Use q(stream_->count_gaps);
      q.bind(1, batch_id);
      if (q.step()) {
        c.gaps = q.int64(0);
        c.missing_samples = q.int64(1);
      }
    }
    tx.commit();
    return c;
  } catch (const SqlFailure& e) {
    throw store_error(path_, "counting the stream", e.what());
  }
}

std::vector<StreamSample> Store::stream_window(std::int64_t batch_id, double t_from_s, double t_to_s) const {
  return stream_window(batch_id, t_from_s, t_to_s, {});
}

std::vector<StreamSample> Store::stream_window(std::int64_t batch_id, double t_from_s, double t_to_s,
                                               std::span<const StreamChannel> channels) const {
  try {
    auto& s = *stmts_;
    Transaction tx(db_, s.begin_read, s.commit, s.rollback);
    std::vector<StreamSample> out;
    {
      Use q(stream_->window);
      q.bind(1, batch_id).bind(2, t_from_s).bind(3, t_to_s);
      while (q.step()) out.push_back({q.real(0), q.real(1), q.real(2), q.real(3)});
    }
    for (std::size_t c = 0; c < channels.size() && c < kMaxNamedChannels; ++c) {
      for (StreamSample& x : out) x.named[c] = kNaN;
      Use q(stream_->channel_window);
      q.bind(1, batch_id).bind(2, channels[c].name).bind(3, t_from_s).bind(4, t_to_s);
      std::size_t i = 0;  // both in time order: a merge
      while (q.step()) {
        const double t = q.real(0);
        while (i < out.size() && out[i].t_s < t) ++i;
        if (i < out.size() && out[i].t_s == t) out[i].named[c] = q.real(1);
      }
    }
    tx.commit();
    return out;
  } catch (const SqlFailure& e) {
    throw store_error(path_, "reading the stream", e.what());
  }
}

// ---------------------------------------------------------------------------
// The stream's 1 s rollup (schema v4)
// ---------------------------------------------------------------------------

std::int64_t Store::delete_rollup_before(std::int64_t batch_id, double t_s) {
  try {
    auto& s = *stmts_;
    Transaction tx(db_, s.begin_write, s.commit, s.rollback);
    Use(stream_->rollup_delete).bind(1, batch_id).bind(2, t_s).run();
    const std::int64_t n = sqlite3_changes(db_);
    Use(stream_->channel_rollup_delete).bind(1, batch_id).bind(2, t_s).run();
    tx.commit();
    return n;
  } catch (const SqlFailure& e) {
    throw store_error(path_, "deleting old rollup rows", e.what());
  }
}

std::vector<RollupRow> Store::rollup_window(std::int64_t batch_id, double t_from_s, double t_to_s) const {
  try {
    std::vector<RollupRow> out;
    Use q(stream_->rollup_window);
    q.bind(1, batch_id).bind(2, t_from_s).bind(3, t_to_s);
    while (q.step()) out.push_back(read_rollup_row(q));
    return out;
  } catch (const SqlFailure& e) {
    throw store_error(path_, "reading the rollup", e.what());
  }
}

std::vector<StreamChannel> Store::stream_channels(std::int64_t batch_id) const {
  try {
    std::vector<StreamChannel> out;
    Use q(stream_->channels_of_batch);
    q.bind(1, batch_id);
    while (q.step()) out.push_back({q.text(0), q.text(1)});
    return out;
  } catch (const SqlFailure& e) {
    throw store_error(path_, "reading the stream's channels", e.what());
  }
}

std::vector<ChannelRollupRow> Store::channel_rollup_window(std::int64_t batch_id, const std::string& channel,
                                                           double t_from_s, double t_to_s) const {
  try {
    std::vector<ChannelRollupRow> out;
    Use q(stream_->channel_rollup_window);
    q.bind(1, batch_id).bind(2, channel).bind(3, t_from_s).bind(4, t_to_s);
    while (q.step()) out.push_back({q.int64(0), q.int64(1), {q.real(2), q.real(3), q.real(4), q.real(5)}});
    return out;
  } catch (const SqlFailure& e) {
    throw store_error(path_, "reading the rollup of channel " + channel, e.what());
  }
}

std::optional<std::int64_t> Store::rollup_newest(std::int64_t batch_id) const {
  try {
    Use q(stream_->rollup_newest);
    q.bind(1, batch_id);
    if (!q.step() || q.is_null(0)) return std::nullopt;
    return q.int64(0);
  } catch (const SqlFailure& e) {
    throw store_error(path_, "reading the rollup", e.what());
  }
}

}  // namespace milltwin::store

// ---------------------------------------------------------------------------
// The daemon's batch state (schema v4)
// ---------------------------------------------------------------------------

namespace milltwin::store {

std::optional<BatchState> Store::batch_state(std::int64_t batch_id) const {
  try {
    Stmt st(db_,
            "SELECT started_t_s, started_by, material, powder_mass_g, reference_Wh_per_g, energy_J, milling_s, "
            "uncovered_s, downtime_s, restarts, last_t_s, updated_t_s FROM batch_state WHERE batch_id = ?1");
    Use q(st);
    q.bind(1, batch_id);
    if (!q.step()) return std::nullopt;
    BatchState b;
    b.batch_id = batch_id;
    b.started_t_s = q.real(0);
    b.started_by = q.text(1);
    b.material = q.opt_text(2);
    b.powder_mass_g = q.opt_real(3);
    b.reference_Wh_per_g = q.opt_real(4);
    b.energy_J = q.real(5);
    b.milling_s = q.real(6);
    b.uncovered_s = q.real(7);
    b.downtime_s = q.real(8);
    b.restarts = q.int64(9);
    b.last_t_s = q.opt_real(10);
    b.updated_t_s = q.real(11);
    return b;
  } catch (const SqlFailure& e) {
    throw store_error(path_, "reading the batch state", e.what());
  }
}

void Store::save_batch_state(const BatchState& b) {
  try {
    Stmt st(db_,
            "INSERT OR REPLACE INTO batch_state (batch_id, started_t_s, started_by, material, powder_mass_g, "
            "reference_Wh_per_g, energy_J, milling_s, uncovered_s, downtime_s, restarts, last_t_s, updated_t_s) "
            "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13)");
    Use(st)
        .bind(1, b.batch_id)
        .bind(2, b.started_t_s)
        .bind(3, b.started_by)
        .bind(4, b.material)
        .bind(5, b.powder_mass_g)
        .bind(6, b.reference_Wh_per_g)
        .bind(7, b.energy_J)
        .bind(8, b.milling_s)
        .bind(9, b.uncovered_s)
        .bind(10, b.downtime_s)
        .bind(11, b.restarts)
        .bind(12, b.last_t_s)
        .bind(13, b.updated_t_s)
        .run();
  } catch (const SqlFailure& e) {
    throw store_error(path_, "saving the batch state", e.what());
  }
}

std::optional<std::string> Store::daemon_value(const std::string& key) const {
  try {
    Stmt st(db_, "SELECT value FROM daemon_state WHERE key = ?1");
    Use q(st);
    q.bind(1, key);
    if (!q.step()) return std::nullopt;
    return q.text(0);
  } catch (const SqlFailure& e) {
    throw store_error(path_, "reading daemon_state '" + key + "'", e.what());
  }
}

void Store::set_daemon_value(const std::string& key, const std::string& value) {
  try {
    Stmt st(db_, "INSERT OR REPLACE INTO daemon_state (key, value) VALUES (?1, ?2)");
    Use(st).bind(1, key).bind(2, value).run();
  } catch (const SqlFailure& e) {
    throw store_error(path_, "writing daemon_state '" + key + "'", e.what());
  }
}

}  // namespace milltwin::store
