// milltwind's core: acquisition → (bounded queue) → writer thread → SQLite, with live
// rolling indicators, the milling dose and bursts cut from the stream on a schedule or
// on demand. The HTTP server and the process (signals, systemd) sit on top (http.hpp,
// main.cpp).
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "milltwin/acquire/acquisition.hpp"
#include "milltwin/daemon/settings.hpp"
#include "milltwin/store/store.hpp"

namespace milltwin::daemon {

// The last twin comparison (docs/daemon.md "Twin coupling"; the row of twin_comparisons).
struct TwinSnapshot {
  store::TwinComparisonRecord record;
  double fitted_slope_Nm_per_rpm = 0, fitted_intercept_Nm = 0;
  int balls = 0;
  double window_s = 0;  // the twin's measuring time (and the measured window's length)
  double ratio_sem = 0;  // the ratio's standard error (both means' standard errors)
  int seeds = 1;         // the fill seeds the twin ran
};

// Everything /metrics and /api/latest show, copied out under the daemon's locks.
struct Snapshot {
  acquire::AcquireStats acquire;
  // writer
  std::size_t queue_depth = 0, queue_capacity = 0;
  std::uint64_t samples_queued = 0, samples_dropped = 0, samples_committed = 0, commits = 0;
  std::uint64_t writer_errors = 0;
  // Commits failing now: how many in a row, for how long, and the last error ("" when
  // the last commit worked). /healthz is unhealthy from the second failure in a row.
  std::uint64_t failed_commits_in_row = 0;
  double writer_failing_s = 0;
  std::string write_error;
  std::uint64_t bursts_recut = 0;  // bursts stored after a failed store, cut again from the stream
  double commit_latency_oldest_s = 0, commit_latency_newest_s = 0;  // sample time to committed row, last commit
  std::uint64_t bursts_stored = 0, bursts_dropped = 0, bursts_failed = 0;
  // live
  std::optional<acquire::Sample> last_sample;
  std::optional<store::RollingRecord> rolling;  // trailing window (signal.rolling_window_s)
  // The named channels ([registers.<name>]): the last value and the same trailing window.
  struct NamedChannelLive {
    std::string name, unit;
    std::optional<double> value, rolling_mean, rolling_std;
  };
  std::vector<NamedChannelLive> channels;
  double energy_Wh = 0;
  std::optional<double> dose_Wh_per_g, reference_Wh_per_g, progress, time_left_s;
  double uncovered_s = 0;  // time in gaps, not integrated into the dose
  std::optional<double> powder_mass_g;
  // the last stored burst
  std::optional<std::int64_t> last_burst_id;
  std::optional<store::BurstRecord> last_burst;  // indicators and law (no rolling rows, no samples)
  // twin coupling
  bool twin_enabled = false, twin_running = false, twin_pending = false;
  std::uint64_t twin_runs = 0, twin_skipped = 0, twin_failed = 0;
  std::optional<TwinSnapshot> twin;  // the last comparison stored
  // the dynamic twin ([twin.track]): fits stored, of them not identifiable, fits that failed
  bool track_enabled = false;
  std::uint64_t track_fits = 0, track_unidentified = 0, track_failed = 0;
  std::string batch, source, db;
  std::optional<std::string> mill;  // batch.mill: the `mill` label of /metrics
  double uptime_s = 0;
  std::string db_problem;
  // the batch's state (persisted; resumed after a restart)
  double batch_since_t_s = 0;        // when the batch started (Unix s)
  std::string batch_started_by;      // "config" or "api"
  std::optional<std::string> material;
  double milling_s = 0;              // time with |rpm| >= dose.milling_rpm_min
  double downtime_s = 0;             // time the daemon was not running during the batch
  std::int64_t restarts = 0;
  double min_rate_fraction = 0;      // settings' min_rate_fraction (health)
  double milling_rpm_min = 10;       // dose.milling_rpm_min: below it the page says STOPPED
  bool csv_source = false;
  double burst_wait_s = 0;           // a burst requested now would start after this (no overlap)  // non-empty once the database file was deleted or replaced (unhealthy)
};

class Daemon {
 public:
  explicit Daemon(DaemonSettings settings, acquire::Logger log);  // opens the store (StoreError)
  ~Daemon();  // stops and flushes
  Daemon(const Daemon&) = delete;
  Daemon& operator=(const Daemon&) = delete;

  void start();  // the writer thread, then acquisition
  // Stops acquisition, then writes everything queued and joins the writer. Idempotent.
  // While commits fail it retries for stream.stop_retry_s, then gives up: what is still
  // unwritten is counted as dropped and returned by unwritten_at_stop() (main exits 1).
  void stop();
  std::uint64_t unwritten_at_stop() const;
  // SIGHUP: compares the config file's keys (DaemonSettings::key_value) with what runs
  // and applies each changed key that can change without a restart (bursts.*, dose.*,
  // batch.powder_mass_g, http.token, http.max_sessions[_per_client],
  // source.min_rate_fraction, twin.tolerance, registers.* — the map is taken by the
  // acquisition thread between two polls); every other changed key is named in `restart`
  // and keeps its running value. Call it on the thread that serves HTTP.
  struct ReloadReport {
    std::vector<std::string> applied, restart;
  };
  ReloadReport reload(const DaemonSettings& s);
  // Sets the reference dose (W·h/g) and/or the powder mass (g) of the running batch,
  // as `POST /api/dose` does; values must be > 0 (std::invalid_argument otherwise).
  void set_dose(std::optional<double> reference_Wh_per_g, std::optional<double> powder_mass_g);
  // Asks for a burst of the last bursts.duration_s now; false if one is already pending.
  // A burst never overlaps the one before: it is cut once its window clears it.
  bool request_burst();
  // Starts a new batch (POST /api/batch): the stream, dose, milling time and bursts from
  // the next flush on belong to it. std::invalid_argument for a bad or existing name or
  // a value not > 0; the batch is persisted and survives restarts.
  struct NewBatch {
    std::string name;
    std::optional<std::string> material;
    std::optional<double> powder_mass_g, reference_Wh_per_g;
  };
  void start_batch(const NewBatch& b);
  // True once a CSV source is exhausted.
  bool source_ended() const;

  Snapshot snapshot() const;
  std::vector<store::StoredBurst> bursts() const;  // this batch's stored bursts (own read connection)
  // This batch's dynamic-twin fits ([twin.track], table twin_tracks), by milling time.
  std::vector<store::TwinTrackRecord> twin_track() const;
  // This batch's 1 s rollup rows with since_s <= second < until_s, and its newest second.
  std::vector<store::RollupRow> rollup(double since_s, double until_s) const;
  std::optional<std::int64_t> rollup_newest() const;
  // The 1 s rollup of one named channel (the register map's name), since_s <= second < until_s.
  std::vector<store::ChannelRollupRow> channel_rollup(const std::string& channel, double since_s, double until_s) const;
  // The named channels of the register map, in the order of Sample::named.
  const std::vector<store::StreamChannel>& named_channels() const;
  const DaemonSettings& settings() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace milltwin::daemon
