// The daemon's state (private): its data grouped by the thread that owns it, each group
// beside the mutex that guards what other threads see, and the lock order written once.
// The roles, one file each, include only this:
//   batch.cpp        the batch: state, adopt, open, save (the switch is the writer's)
//   live.cpp         the acquisition thread's sink: queue, dose, windows, burst cut
//   writer.cpp       the writer thread: drain, commit, retry, retention, DB-file check, bursts
//   twin_worker.cpp  the twin worker: one comparison at a time, below the others' priority
//   daemon.cpp       the public face (Daemon: start, stop, reload, snapshot, the API's calls)
//
// Threads: acquisition (on_sample, on_gap, on_end), writer (writer_loop), twin worker
// (twin_loop), and main's io thread (HTTP, signals: Daemon's public calls).
//
// Lock order — a thread holding one may take only those to its right:
//     read_mu  ->  live_mu  ->  qmu
// problem_mu and tmu are leaves: held alone, never while taking another (the logger's own
// mutex, taken by log(), is the innermost of all). Acquisition's own stats mutex is never
// held while calling the sink.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <stop_token>
#include <string>
#include <thread>
#include <vector>

#include "instance.hpp"
#include "milltwin/daemon/daemon.hpp"
#include "milltwin/replay/csv_burst.hpp"
#include "milltwin/signal/signal.hpp"
#include "milltwin/twin/twin.hpp"
#include "rollup.hpp"

namespace milltwin::daemon {

using Clock = std::chrono::steady_clock;

// A burst cut from the live window, handed to the writer for analysis.
struct BurstJob {
  std::int64_t batch_id = 0;
  std::vector<acquire::Sample> samples;
  double t0_s = 0, t1_s = 0;  // a burst to cut again: its window (samples read back from the stream)
  double milling_time_h = 0;
  std::string trigger;  // "schedule" or "request"
};

// A burst handed to the twin worker: its stored id and its samples, by channel.
struct TwinJob {
  std::int64_t burst_id = 0;
  std::optional<double> milling_time_h;  // the burst's (the dynamic twin stores it with its fit)
  std::string batch;                     // the batch's name when the burst was stored
  std::string name;
  std::vector<double> t_s, rpm, torque_Nm, power_W;
};

struct Daemon::Impl final : acquire::SampleSink {
  Impl(DaemonSettings settings, acquire::Logger l);  // batch.cpp
  static double now_unix_s();
  static std::string iso_utc(double t_s);  // "2026-01-02T03:04:05.678Z"

  // ---- fixed at construction (read by every thread) ----
  DaemonSettings s;  // main's io thread may change the few fields only it reads (Daemon::reload)
  std::vector<store::StreamChannel> named_channels;  // registers.<name>: Sample::named's order (fixed)
  acquire::Logger log;
  std::unique_ptr<InstanceLock> lock;  // before the stores: outlives them (its descriptor holds the flock)

  // ---- main's io thread: lifecycle ----
  std::unique_ptr<acquire::Acquisition> acq;
  std::thread writer, twin_worker;
  Clock::time_point started;
  bool running = false;

  // ---- the HTTP thread's own connection, under read_mu ----
  mutable std::mutex read_mu;
  mutable std::unique_ptr<store::Store> reader;
  // The HTTP thread's connection, opened on first use; the caller holds read_mu.
  store::Store& read_store() const {
    if (!reader) reader = std::make_unique<store::Store>(s.pipeline.store.db);
    return *reader;
  }
  // The running batch's name (under live_mu).
  std::string current_batch_name() const;

  // ---- live state: the acquisition thread writes, others read; under live_mu ----
  // (the batch's identity and totals too: the writer switches batches under it)
  mutable std::mutex live_mu;
  std::int64_t batch_id = 0;
  // The daemon runs the batch named by batch.name (--batch), or the one started by
  // POST /api/batch since that name was last given. A batch with a stored state is
  // resumed: its dose energy, milling time and settings carry on.
  std::string batch_name;
  double milling_s = 0, downtime_s = 0, batch_started_t_s = 0;
  std::int64_t restarts = 0;
  std::string started_by = "config";
  std::optional<std::string> material;
  std::optional<double> restart_from_t;  // last stored sample before this start: a "restart" gap to the first new one
  std::optional<double> last_burst_end_t;  // the last cut burst's last sample (bursts never overlap)
  bool schedule_due = false;             // a scheduled burst waits for its window to clear the last one
  struct BatchSwitch {
    std::int64_t id = 0;
    std::string name;
    store::BatchState state;
  };
  std::optional<BatchSwitch> pending_switch;  // set by POST /api/batch, done by the writer
  std::atomic<bool> switch_requested{false};
  double period_s = 0.001;
  std::unique_ptr<signal::RollingIndicators> rolling;
  std::vector<signal::RollingStats> named_rolling;  // one per named channel, the same window
  std::optional<acquire::Sample> last;
  double energy_J = 0, uncovered_s = 0;
  std::optional<double> powder_mass_g;
  std::deque<acquire::Sample> window;  // the last bursts.duration_s of samples
  std::optional<double> first_t, next_burst_end_t;
  BurstSettings bursts;
  DoseSettings dose;
  std::atomic<bool> burst_requested{false};
  std::optional<std::int64_t> last_burst_id;  // the writer sets these two
  std::optional<store::BurstRecord> last_burst;
  std::optional<TwinSnapshot> last_twin;  // the twin worker sets it

  // ---- the writer queue: acquisition pushes, the writer drains; under qmu ----
  mutable std::mutex qmu;
  std::condition_variable qcv, space_cv;
  std::vector<store::StreamSample> ring;  // circular, capacity stream.queue_samples
  std::size_t head = 0, count = 0;
  std::vector<store::StreamGap> gaps;
  std::deque<BurstJob> jobs;
  bool stopping = false;
  bool dropping = false;  // the acquisition thread's episode of a full queue
  std::int64_t dropped_in_episode = 0;
  double last_queued_t = 0;
  static constexpr std::size_t kMaxPendingGaps = 100000;
  static constexpr std::size_t kMaxPendingBursts = 2;

  // ---- counters (atomic: written by one thread, read by /metrics) ----
  std::atomic<std::uint64_t> queued{0}, dropped{0}, committed{0}, commits{0}, writer_errors{0};
  // Commits failing in a row (disk full, I/O error) and since when (steady clock);
  // samples that could still not be written when the stop's retry time ran out.
  std::atomic<std::uint64_t> failed_commits_in_row{0};
  std::atomic<Clock::rep> failing_since{0};
  std::atomic<std::uint64_t> unwritten_at_stop{0}, bursts_recut{0};
  // Sample-to-stored-row latency of the last commit: its oldest and its newest sample.
  std::atomic<double> commit_latency_oldest_s{0}, commit_latency_newest_s{0};
  std::atomic<std::uint64_t> bursts_stored{0}, bursts_dropped{0}, bursts_failed{0};
  std::atomic<bool> ended{false};

  // ---- what the writer found wrong, for /healthz; under problem_mu ----
  mutable std::mutex problem_mu;
  std::string db_problem;        // set once the database file is found deleted or replaced
  std::string last_write_error;  // the last failed commit's error

  // ---- the writer thread's own (no lock) ----
  std::unique_ptr<store::Store> store;  // the writer's connection (also used before start)
  FileIdentity db_identity;
  Clock::time_point db_checked{};
  // A failed commit's rows wait for the next flush; beyond one queue's worth the
  // oldest go (counted as dropped, stored as a "write_failed" gap once writing works).
  std::vector<store::StreamSample> retry;
  std::vector<store::StreamGap> retry_gaps;
  // Bursts whose store failed, cut again from stream_samples once nothing waits for a
  // retry (the writer's own connection, so the rows just committed are seen).
  std::deque<BurstJob> recut;
  static constexpr std::size_t kMaxRecutBursts = 16;
  // The batch's state after each flush (and the old batch's at a switch). Its failure
  // is logged once; the next flush tries again.
  bool state_error_logged = false;
  // The 1 s rollup: rows wait here until a commit stores them.
  RollupAccumulator rollup;
  std::vector<store::RollupRow> rollup_rows;
  std::optional<Clock::time_point> stop_deadline;  // a stop with unwritten samples gives up then

  // ---- twin coupling: the writer hands bursts over, the twin worker compares ----
  std::optional<twin::MillConfig> twin_cfg;  // loaded at start when [twin] config is set
  std::string twin_label;                     // the mill file and its overrides
  std::stop_source twin_cancel;  // requested at shutdown: the running twin stops within a simulated ms
  std::atomic<double> twin_tolerance{0};  // twin.tolerance (SIGHUP changes it)
  std::atomic<std::uint64_t> twin_runs{0}, twin_skipped{0}, twin_failed{0};
  // under tmu:
  mutable std::mutex tmu;
  std::condition_variable tcv;
  std::optional<TwinJob> twin_pending;  // at most one: a newer burst replaces it (counted as skipped)
  bool twin_running = false, twin_stop = false;
  // The dynamic twin ([twin.track]), the worker's own: the last identifiable value of the
  // tracked key (read back from twin_tracks at the first burst after a start), used by the
  // next comparison and as the next fit's start.
  std::optional<double> track_value;
  std::optional<std::string> track_batch;  // the batch track_value belongs to (read back when it changes)
  std::atomic<std::uint64_t> track_fits{0}, track_unidentified{0}, track_failed{0};

  // ---- batch.cpp ----
  store::BatchState state_now() const;     // live_mu held
  void adopt(const store::BatchState& b);  // live_mu held (or before start)
  void open_batch();                       // at construction
  void save_batch_states(const std::optional<store::BatchState>& old_state);  // writer

  // ---- live.cpp: the acquisition thread ----
  void enqueue(const acquire::Sample& x);
  void cut_burst(const char* trigger);  // live_mu held
  void on_sample(const acquire::Sample& x) override;
  bool window_clear() const;  // live_mu held
  // Seconds until a burst cut now would clear the last one (0: now).
  double wait_for_clear_s() const;  // live_mu held
  void on_gap(double t_last, double t_next, std::int64_t missing, std::string_view reason) override;
  void on_end() override;
  void init_period(double p);

  // ---- writer.cpp: the writer thread ----
  void writer_loop();
  void check_db_file();  // the path must still name the file the store writes (once a second)
  void process_burst(const BurstJob& job, signal::PeriodFinder& finder);
  void recut_bursts(signal::PeriodFinder& finder);
  void keep_for_retry(std::vector<store::StreamSample>& batch, std::vector<store::StreamGap>& g);

  // ---- twin_worker.cpp ----
  // Writer thread: never waits for the twin (only for tmu, held briefly).
  void submit_twin(std::int64_t burst_id, const replay::Burst& b, std::optional<double> milling_time_h);
  void twin_loop();
  void compare_one(const TwinJob& job, std::unique_ptr<store::Store>& db);
  // [twin.track]: the key fitted to the job's burst, stored, and kept for the next comparison.
  void track_one(const TwinJob& job, store::Store& db);
  void load_track_value(const std::string& batch, store::Store& db);  // the batch's last identifiable row
};

}  // namespace milltwin::daemon
