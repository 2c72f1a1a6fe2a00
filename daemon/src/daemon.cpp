#include "milltwin/daemon/daemon.hpp"

#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <stdexcept>
#include <deque>
#include <mutex>
#include <stop_token>
#include <thread>

#include "instance.hpp"
#include "milltwin/replay/gaps.hpp"
#include "milltwin/pipeline/analyse.hpp"
#include "milltwin/signal/signal.hpp"
#include "milltwin/twin/twin.hpp"
#include "rollup.hpp"

namespace milltwin::daemon {

namespace {

using Clock = std::chrono::steady_clock;

struct BurstJob {
  std::int64_t batch_id = 0;
  std::vector<acquire::Sample> samples;
  double milling_time_h = 0;
  std::string trigger;  // "schedule" or "request"
};

// A burst handed to the twin worker: its stored id and its samples, by channel.
struct TwinJob {
  std::int64_t burst_id = 0;
  std::string name;
  std::vector<double> t_s, rpm, torque_Nm, power_W;
};

// Thrown from the twin run's progress callback to end it early when the daemon stops.

double now_unix_s() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

std::string iso_utc(double t_s) {
  const auto secs = static_cast<std::time_t>(std::floor(t_s));
  const int ms = static_cast<int>(std::floor((t_s - std::floor(t_s)) * 1000));
  std::tm tm{};
  gmtime_r(&secs, &tm);
  char buf[96];
  std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", tm.tm_year + 1900, tm.tm_mon + 1, tm.tm_mday,
                tm.tm_hour, tm.tm_min, tm.tm_sec, ms);
  return buf;
}

}  // namespace

struct Daemon::Impl final : acquire::SampleSink {
  Impl(DaemonSettings settings, acquire::Logger l) : s(std::move(settings)), log(std::move(l)) {
    lock = std::make_unique<InstanceLock>(s.pipeline.store.db);  // before the store: one writer per file
    store = std::make_unique<store::Store>(s.pipeline.store.db);
    db_identity = FileIdentity(s.pipeline.store.db);
    ring.resize(s.stream.queue_samples);
    period_s = s.acquire.period_s;
    bursts = s.bursts;
    dose = s.dose;
    powder_mass_g = s.pipeline.batch.powder_mass_g;
    open_batch();
    started = Clock::now();
  }

  // ---- the batch, persisted in batch_state (schema v4) ----
  // The daemon runs the batch named by batch.name (--batch), or the one started by
  // POST /api/batch since that name was last given. A batch with a stored state is
  // resumed: its dose energy, milling time and settings carry on.
  std::string batch_name;  // under live_mu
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
  std::optional<BatchSwitch> pending_switch;  // under live_mu; done by the writer
  std::atomic<bool> switch_requested{false};

  store::BatchState state_now() const {  // live_mu held
    store::BatchState b;
    b.batch_id = batch_id;
    b.started_t_s = batch_started_t_s;
    b.started_by = started_by;
    b.material = material;
    b.powder_mass_g = powder_mass_g;
    b.reference_Wh_per_g = dose.reference_Wh_per_g;
    b.energy_J = energy_J;
    b.milling_s = milling_s;
    b.uncovered_s = uncovered_s;
    b.downtime_s = downtime_s;
    b.restarts = restarts;
    if (last) b.last_t_s = last->t_s;
    b.updated_t_s = now_unix_s();
    return b;
  }
  void adopt(const store::BatchState& b) {  // live_mu held (or before start)
    batch_started_t_s = b.started_t_s;
    started_by = b.started_by;
    material = b.material;
    if (b.powder_mass_g) powder_mass_g = b.powder_mass_g;
    if (b.reference_Wh_per_g) dose.reference_Wh_per_g = b.reference_Wh_per_g;
    energy_J = b.energy_J;
    milling_s = b.milling_s;
    uncovered_s = b.uncovered_s;
    downtime_s = b.downtime_s;
    restarts = b.restarts;
  }

  void open_batch() {
    const std::string cfg = s.pipeline.batch.name;
    std::string name = cfg;
    if (store->daemon_value("config_batch") == cfg)
      if (auto a = store->daemon_value("active_batch")) name = *a;
    store::BatchInfo info = s.pipeline.batch;
    if (name != cfg) info = store::BatchInfo{name, {}, {}, {}, {}};
    batch_id = store->ensure_batch(info);
    batch_name = name;
    store->set_daemon_value("config_batch", cfg);
    store->set_daemon_value("active_batch", name);
    if (auto st = store->batch_state(batch_id)) {
      adopt(*st);
      ++restarts;
      const auto c = store->stream_counts(batch_id);
      restart_from_t = c.last_t_s ? c.last_t_s : st->last_t_s;
      char msg[320];
      std::snprintf(msg, sizeof msg,
                    "batch '%s' resumed: started %s, %.4g W·h integrated over %.1f s of milling, %.1f s of downtime "
                    "before this start",
                    name.c_str(), iso_utc(batch_started_t_s).c_str(), energy_J / 3600, milling_s, downtime_s);
      log(6, msg);
    } else {
      batch_started_t_s = now_unix_s();
      material = info.material;
      const auto c = store->stream_counts(batch_id);  // a stream stored before batch states existed
      restart_from_t = c.last_t_s;
      store->save_batch_state(state_now());
      log(6, "batch '" + name + "' started");
    }
  }

  DaemonSettings s;
  acquire::Logger log;
  std::unique_ptr<InstanceLock> lock;
  std::unique_ptr<store::Store> store;
  FileIdentity db_identity;
  Clock::time_point db_checked{};
  mutable std::mutex problem_mu;
  std::string db_problem;  // set once the database file is found deleted or replaced

  // The path must still name the file the store writes (checked once a second).
  void check_db_file() {
    const auto now = Clock::now();
    if (now - db_checked < std::chrono::seconds(1)) return;
    db_checked = now;
    const std::string what = db_identity.check();
    std::lock_guard lk(problem_mu);
    if (what.empty() || !db_problem.empty()) return;
    db_problem = "the database file " + s.pipeline.store.db + " was " + what + " while running";
    log(2, "writer: " + db_problem +
               ": what is committed from now on does not reach that path; unhealthy until milltwind is restarted");
  }
  std::int64_t batch_id = 0;
  std::unique_ptr<acquire::Acquisition> acq;
  std::thread writer;
  Clock::time_point started;
  bool running = false;

  // ---- the writer queue (acquisition pushes, the writer drains) ----
  mutable std::mutex qmu;
  std::condition_variable qcv, space_cv;
  std::vector<store::StreamSample> ring;  // circular, capacity stream.queue_samples
  std::size_t head = 0, count = 0;
  std::vector<store::StreamGap> gaps;
  std::deque<BurstJob> jobs;
  bool stopping = false;
  bool dropping = false;
  std::int64_t dropped_in_episode = 0;
  double last_queued_t = 0;
  std::atomic<std::uint64_t> queued{0}, dropped{0}, committed{0}, commits{0}, writer_errors{0};
  // Sample-to-stored-row latency of the last commit: its oldest and its newest sample.
  std::atomic<double> commit_latency_oldest_s{0}, commit_latency_newest_s{0};
  std::atomic<std::uint64_t> bursts_stored{0}, bursts_dropped{0}, bursts_failed{0};
  std::atomic<bool> ended{false};
  static constexpr std::size_t kMaxPendingGaps = 100000;
  static constexpr std::size_t kMaxPendingBursts = 2;

  // ---- live state (acquisition writes, HTTP reads) ----
  mutable std::mutex live_mu;
  double period_s = 0.001;
  std::unique_ptr<signal::RollingIndicators> rolling;
  std::optional<acquire::Sample> last;
  double energy_J = 0, uncovered_s = 0;
  std::optional<double> powder_mass_g;
  std::deque<acquire::Sample> window;  // the last bursts.duration_s of samples
  std::optional<double> first_t, next_burst_end_t;
  BurstSettings bursts;
  DoseSettings dose;
  std::atomic<bool> burst_requested{false};
  std::optional<std::int64_t> last_burst_id;
  std::optional<store::BurstRecord> last_burst;

  // ---- twin coupling (the writer hands bursts over, the twin worker compares) ----
  std::optional<twin::MillConfig> twin_cfg;  // loaded at start when [twin] config is set
  std::string twin_label;                     // the mill file and its overrides
  std::thread twin_worker;
  mutable std::mutex tmu;
  std::condition_variable tcv;
  std::optional<TwinJob> twin_pending;  // at most one: a newer burst replaces it (counted as skipped)
  bool twin_running = false, twin_stop = false;
  std::stop_source twin_cancel;  // requested at shutdown: the running twin stops within a simulated ms
  std::atomic<std::uint64_t> twin_runs{0}, twin_skipped{0}, twin_failed{0};
  std::optional<TwinSnapshot> last_twin;  // under live_mu

  // Writer thread: never waits for the twin (only for tmu, held briefly).
  void submit_twin(std::int64_t burst_id, const replay::Burst& b) {
    TwinJob job;
    job.burst_id = burst_id;
    job.name = b.file;
    job.t_s = b.t_s;
    job.rpm = b.rpm;
    job.torque_Nm = b.torque_Nm;
    job.power_W = b.power_W;
    std::lock_guard lk(tmu);
    if (twin_stop) return;
    if (twin_pending) {
      twin_skipped.fetch_add(1);
      log(4, "twin: burst " + std::to_string(twin_pending->burst_id) + " not compared (replaced by burst " +
                 std::to_string(burst_id) + " while a twin run was going; milltwin_twin_skipped_total)");
    }
    twin_pending = std::move(job);
    tcv.notify_one();
  }

  void twin_loop() {
    // Lower priority than acquisition and the writer (threads it starts inherit it).
    errno = 0;
    if (setpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)), 10) != 0)
      log(5, std::string("twin: could not lower the worker's priority: ") + std::strerror(errno));
    std::unique_ptr<store::Store> db;
    for (;;) {
      TwinJob job;
      {
        std::unique_lock lk(tmu);
        tcv.wait(lk, [&] { return twin_stop || twin_pending; });
        if (twin_stop) return;  // a pending comparison is dropped at shutdown (its burst is stored)
        job = std::move(*twin_pending);
        twin_pending.reset();
        twin_running = true;
      }
      compare_one(job, db);
      std::lock_guard lk(tmu);
      twin_running = false;
    }
  }

  void compare_one(const TwinJob& job, std::unique_ptr<store::Store>& db) {
    twin::CompareOptions co;
    co.run.threads = s.twin.threads;
    co.run.restart_path = s.pipeline.store.db + ".twin-settled";
    co.seeds = s.twin.seeds;
    co.target_sem = s.twin.target_sem;
    co.max_seeds = s.twin.max_seeds;
    if (s.twin.seeds > 1 || s.twin.target_sem > 0) {  // each seed its own settled state
      const std::string base = co.run.restart_path;
      co.restart_path_for = [base](const twin::MillConfig& c) { return base + "-seed" + std::to_string(c.seed); };
    }
    co.run.stop = twin_cancel.get_token();
    log(6, "twin: comparing burst " + std::to_string(job.burst_id) + " (" + twin_label + ")");
    const auto wall0 = Clock::now();
    try {
      auto r = twin::compare(job.name, job.t_s, job.rpm, job.torque_Nm, job.power_W, *twin_cfg, co);
      if (!r && co.run.stop.stop_requested()) {
        log(6, "twin: the comparison of burst " + std::to_string(job.burst_id) + " was stopped (shutdown)");
        return;
      }
      if (!r) {
        twin_failed.fetch_add(1);
        log(3, "twin: burst " + std::to_string(job.burst_id) + ": " + r.error());
        return;
      }
      TwinSnapshot t;
      auto& rec = t.record;
      rec.burst_id = job.burst_id;
      rec.measured_power_mean_W = r->measured_power_W.mean;
      rec.measured_power_std_W = r->measured_power_W.std;
      rec.twin_dissipated_mean_W = r->twin_power_W.mean;
      rec.twin_dissipated_std_W = r->twin_power_W.std;
      rec.twin_motor_power_mean_W = r->twin_motor_power_W.mean;
      rec.twin_motor_power_std_W = r->twin_motor_power_W.std;
      rec.twin_motor_power_sem_W = r->twin_motor_power_sem_W;
      rec.measured_power_sem_W = r->measured_power_sem_W;
      rec.ratio = r->ratio;  // T w at the motor against the measured T w
      rec.diverged = !(std::fabs(r->ratio - 1.0) <= s.twin.tolerance);
      rec.config = twin_label;
      rec.wall_s = std::chrono::duration<double>(Clock::now() - wall0).count();
      rec.created_utc = iso_utc(now_unix_s());
      t.fitted_slope_Nm_per_rpm = r->fitted_slope_Nm_per_rpm;
      t.fitted_intercept_Nm = r->fitted_intercept_Nm;
      t.balls = r->twin.balls;
      t.window_s = r->window_s;
      if (!db) db = std::make_unique<store::Store>(s.pipeline.store.db);  // this thread's own connection
      db->insert_twin_comparison(rec);
      twin_runs.fetch_add(1);
      char msg[256];
      std::snprintf(msg, sizeof msg, "twin: burst %lld: measured %.4g W, twin motor %.4g W (E_d %.4g W), ratio %.3f%s (%.1f s)",
                    static_cast<long long>(job.burst_id), rec.measured_power_mean_W, rec.twin_motor_power_mean_W,
                    rec.twin_dissipated_mean_W,
                    rec.ratio, rec.diverged ? ", DIVERGED beyond twin.tolerance" : "", rec.wall_s);
      log(rec.diverged ? 4 : 6, msg);
      std::lock_guard lk(live_mu);
      last_twin = std::move(t);
    } catch (const std::exception& e) {
      twin_failed.fetch_add(1);
      log(3, "twin: burst " + std::to_string(job.burst_id) + ": " + e.what());
    }
  }

  // A separate connection for the HTTP thread's reads.
  mutable std::mutex read_mu;
  mutable std::unique_ptr<store::Store> reader;

  // ---- acquisition thread ----
  void enqueue(const acquire::Sample& x) {
    std::unique_lock lk(qmu);
    if (count == ring.size()) {
      if (s.acquire.as_fast_as_possible) {  // a CSV replay may wait for the disk; a live source never does
        space_cv.wait(lk, [&] { return count < ring.size() || stopping; });
        if (stopping) return;
      } else {
        dropped.fetch_add(1, std::memory_order_relaxed);
        if (!dropping) {
          dropping = true;
          log(4, "writer: queue full (" + std::to_string(ring.size()) +
                     " samples): dropping the newest samples, counted in milltwin_samples_dropped_total");
        }
        ++dropped_in_episode;
        return;
      }
    }
    if (dropping) {
      if (gaps.size() < kMaxPendingGaps)
        gaps.push_back({last_queued_t, x.t_s, dropped_in_episode, "queue_full"});
      log(5, "writer: queue has room again after dropping " + std::to_string(dropped_in_episode) + " samples");
      dropping = false;
      dropped_in_episode = 0;
    }
    ring[(head + count) % ring.size()] = {x.t_s, x.rpm, x.torque_Nm, x.power_W};
    ++count;
    last_queued_t = x.t_s;
    queued.fetch_add(1, std::memory_order_relaxed);
  }

  void cut_burst(const char* trigger) {  // live_mu held
    if (window.size() < 2) return;
    BurstJob job;
    job.samples.assign(window.begin(), window.end());
    job.trigger = trigger;
    job.batch_id = batch_id;
    last_burst_end_t = window.back().t_s;
    // The batch's milling time at the window's start (time with the mill running).
    const double span_s = window.back().t_s - window.front().t_s;
    job.milling_time_h = bursts.milling_time_at_start_h + std::max(0.0, milling_s - span_s) / 3600.0;
    std::lock_guard lk(qmu);
    if (jobs.size() >= kMaxPendingBursts) {
      bursts_dropped.fetch_add(1);
      log(4, "bursts: a burst was not analysed (the writer still has " + std::to_string(jobs.size()) + " pending)");
      return;
    }
    jobs.push_back(std::move(job));
    qcv.notify_one();
  }

  void on_sample(const acquire::Sample& x) override {
    enqueue(x);
    std::lock_guard lk(live_mu);
    if (!first_t) {
      first_t = x.t_s;
      next_burst_end_t = x.t_s + (bursts.at_start ? 0.0 : bursts.every_s) + bursts.duration_s - period_s / 2;
      rolling = std::make_unique<signal::RollingIndicators>(pipeline::samples_in(s.pipeline.signal.rolling_window_s, period_s));
    }
    if (restart_from_t) {  // the first sample after a restart: the time the daemon was away is a gap
      const double dt = x.t_s - *restart_from_t;
      if (dt > 0) {
        downtime_s += dt;
        std::lock_guard q(qmu);
        // Away for more than gap_factor periods: a gap by the rule replay uses.
        if (dt > s.pipeline.csv.gap_factor * period_s && gaps.size() < kMaxPendingGaps)
          gaps.push_back({*restart_from_t, x.t_s, replay::missing_samples_in(dt, period_s), "restart"});
      }
      restart_from_t.reset();
    }
    if (last) {
      const double dt = x.t_s - last->t_s;
      // A stopped mill does not mill: dose and milling time only while the speed is up.
      const bool running = std::fabs(0.5 * (x.rpm + last->rpm)) >= dose.milling_rpm_min;
      if (running) {
        if (dt <= s.pipeline.csv.gap_factor * period_s) {
          energy_J += 0.5 * (x.power_W + last->power_W) * dt;
          milling_s += dt;
        } else {
          uncovered_s += dt;
        }
      }
    }
    last = x;
    rolling->push(x.rpm, x.torque_Nm, x.power_W);
    window.push_back(x);
    while (!window.empty() && window.front().t_s <= x.t_s - bursts.duration_s + period_s / 2) window.pop_front();
    if (x.t_s >= *next_burst_end_t) {
      schedule_due = true;
      while (*next_burst_end_t <= x.t_s) *next_burst_end_t += bursts.every_s;
    }
    // A burst (scheduled or requested) waits until its window no longer overlaps the last one.
    if ((schedule_due || burst_requested.load()) && window_clear()) {
      const bool requested = burst_requested.exchange(false);
      cut_burst(schedule_due ? "schedule" : requested ? "request" : "schedule");
      schedule_due = false;
    }
  }

  bool window_clear() const {  // live_mu held
    return !last_burst_end_t || window.empty() || window.front().t_s > *last_burst_end_t + period_s / 2;
  }
  // Seconds until a burst cut now would clear the last one (0: now).
  double wait_for_clear_s() const {  // live_mu held
    if (!last_burst_end_t || !last) return 0;
    return std::max(0.0, *last_burst_end_t + bursts.duration_s - last->t_s);
  }

  void on_gap(double t_last, double t_next, std::int64_t missing, std::string_view reason) override {
    std::lock_guard lk(qmu);
    if (gaps.size() < kMaxPendingGaps) gaps.push_back({t_last, t_next, missing, std::string(reason)});
  }

  void on_end() override {
    ended = true;
    qcv.notify_one();
  }

  void init_period(double p) {
    std::lock_guard lk(live_mu);
    if (p > 0) period_s = p;
  }

  // ---- writer thread ----
  void process_burst(const BurstJob& job, signal::PeriodFinder& finder) {
    replay::Burst b;
    const std::size_t n = job.samples.size();
    b.t_s.resize(n);
    b.rpm.resize(n);
    b.torque_Nm.resize(n);
    b.power_W.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      const auto& x = job.samples[i];
      b.t_s[i] = x.t_s;
      b.rpm[i] = x.rpm;
      b.torque_Nm[i] = x.torque_Nm;
      b.power_W[i] = x.power_W;
    }
    double period;
    {
      std::lock_guard lk(live_mu);
      period = period_s;
    }
    b.sample_period_s = period;
    b.gaps = replay::find_gaps(b.t_s, period, s.pipeline.csv.gap_factor);  // the rule replay uses
    b.file = "live:" + s.acquire.source + "@" + iso_utc(b.t_s.front());
    b.content_sha256 = replay::sha256_hex(job.samples.data(), n * sizeof(acquire::Sample));
    try {
      const auto analysed = pipeline::analyse_burst(b, s.pipeline.signal, finder);
      const bool raw = !s.stream.raw && s.pipeline.store.raw_samples;  // the stream already holds them
      store::BurstRecord rec = pipeline::to_record(b, analysed, job.milling_time_h, raw);
      const auto res = store->insert_burst(job.batch_id, rec);
      bursts_stored.fetch_add(1);
      if (twin_cfg && !res.already_stored) submit_twin(res.burst_id, b);
      rec.rolling.clear();
      rec.t_s = rec.rpm = rec.torque_Nm = rec.power_W = {};
      log(6, "bursts: stored burst " + std::to_string(res.burst_id) + " (" + job.trigger + ", " +
                 std::to_string(n) + " samples, " + std::to_string(b.gaps.size()) + " gaps, power " +
                 std::to_string(rec.channels[2].mean) + " W)");
      std::lock_guard lk(live_mu);
      last_burst_id = res.burst_id;
      last_burst = std::move(rec);
    } catch (const std::exception& e) {
      bursts_failed.fetch_add(1);
      log(3, std::string("bursts: a burst could not be stored: ") + e.what());
    }
  }

  // A failed commit's rows wait for the next flush; beyond one queue's worth the
  // oldest go (counted as dropped, stored as a "write_failed" gap once writing works).
  std::vector<store::StreamSample> retry;
  std::vector<store::StreamGap> retry_gaps;
  void keep_for_retry(std::vector<store::StreamSample>& batch, std::vector<store::StreamGap>& g) {
    const std::size_t cap = ring.size();
    if (batch.size() > cap) {
      const std::size_t drop = batch.size() - cap;
      g.push_back({batch.front().t_s, batch[drop].t_s, static_cast<std::int64_t>(drop), "write_failed"});
      batch.erase(batch.begin(), batch.begin() + static_cast<std::ptrdiff_t>(drop));
      dropped.fetch_add(drop);
    }
    retry.swap(batch);
    retry_gaps.swap(g);
  }

  // The batch's state after each flush (and the old batch's at a switch). Its failure
  // is logged once; the next flush tries again.
  bool state_error_logged = false;
  void save_batch_states(const std::optional<store::BatchState>& old_state) {
    store::BatchState now;
    {
      std::lock_guard lk(live_mu);
      now = state_now();
    }
    try {
      if (old_state) store->save_batch_state(*old_state);
      store->save_batch_state(now);
      state_error_logged = false;
    } catch (const store::StoreError& e) {
      if (!state_error_logged) log(3, std::string("writer: batch state: ") + e.what());
      state_error_logged = true;
    }
  }
  // The 1 s rollup (writer thread): rows wait here until a commit stores them.
  RollupAccumulator rollup;
  std::vector<store::RollupRow> rollup_rows;

  void writer_loop() {
    signal::PeriodFinder finder;
    std::vector<store::StreamSample> batch;
    std::vector<store::StreamGap> g;
    std::deque<BurstJob> j;
    bool logged_error = false;
    auto last_retention = Clock::now();
    const auto flush = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s.stream.flush_every_s));
    for (;;) {
      bool stop = false;
      {
        std::unique_lock lk(qmu);
        qcv.wait_for(lk, flush, [&] { return stopping || !jobs.empty(); });
        batch.resize(count);
        for (std::size_t i = 0; i < count; ++i) batch[i] = ring[(head + i) % ring.size()];
        head = (head + count) % ring.size();
        count = 0;
        g.swap(gaps);
        j.swap(jobs);
        stop = stopping;
      }
      space_cv.notify_all();
      // A new batch (POST /api/batch): what is queued until now belongs to the old one.
      std::int64_t commit_id;
      std::optional<store::BatchState> old_state;
      {
        std::lock_guard l1(live_mu);
        commit_id = batch_id;
        if (switch_requested.exchange(false) && pending_switch) {
          std::lock_guard l2(qmu);
          for (std::size_t i = 0; i < count; ++i) batch.push_back(ring[(head + i) % ring.size()]);
          head = (head + count) % ring.size();
          count = 0;
          g.insert(g.end(), gaps.begin(), gaps.end());
          gaps.clear();
          old_state = state_now();
          const std::string old_name = batch_name;
          batch_id = pending_switch->id;
          batch_name = pending_switch->name;
          energy_J = milling_s = uncovered_s = downtime_s = 0;
          restarts = 0;
          adopt(pending_switch->state);
          window.clear();
          last_burst_end_t.reset();
          restart_from_t.reset();
          pending_switch.reset();
          log(6, "batch '" + batch_name + "' started (POST /api/batch); batch '" + old_name + "' ends here");
        }
      }
      // The rollup sees each sample once (before retried samples join the batch); a
      // batch's last partial second is closed at a switch, so it is stored with that batch.
      rollup.add(batch, rollup_rows);
      if (stop || old_state) rollup.finish(rollup_rows);
      // Samples of a failed commit (disk full, I/O error) are retried first.
      if (!retry.empty() || !retry_gaps.empty()) {
        batch.insert(batch.begin(), retry.begin(), retry.end());
        g.insert(g.begin(), retry_gaps.begin(), retry_gaps.end());
        retry.clear();
        retry_gaps.clear();
      }
      if (!batch.empty() || !g.empty() || !rollup_rows.empty()) {
        try {
          store->append_stream(commit_id, s.stream.raw ? std::span<const store::StreamSample>(batch)
                                                      : std::span<const store::StreamSample>(),
                               g, rollup_rows);
          rollup_rows.clear();
          if (s.stream.raw) committed.fetch_add(batch.size());
          commits.fetch_add(1);
          if (!batch.empty()) {
            const double now_s =
                std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
            commit_latency_oldest_s.store(now_s - batch.front().t_s);
            commit_latency_newest_s.store(now_s - batch.back().t_s);
          }
          if (logged_error) log(5, "writer: writing again");
          logged_error = false;
        } catch (const store::StoreError& e) {
          writer_errors.fetch_add(1);
          if (!logged_error) log(3, std::string("writer: ") + e.what() + " (kept in memory and retried at each flush)");
          logged_error = true;
          keep_for_retry(batch, g);
        }
      }
      batch.clear();
      g.clear();
      save_batch_states(old_state);
      check_db_file();
      for (const auto& job : j) process_burst(job, finder);
      j.clear();
      if ((s.stream.retention_h > 0 || s.stream.rollup_retention_h > 0) &&
          Clock::now() - last_retention > std::chrono::seconds(60)) {
        last_retention = Clock::now();
        const double now_s = std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
        try {
          if (s.stream.retention_h > 0) store->delete_stream_before(batch_id, now_s - s.stream.retention_h * 3600);
          if (s.stream.rollup_retention_h > 0)
            store->delete_rollup_before(batch_id, now_s - s.stream.rollup_retention_h * 3600);
        } catch (const store::StoreError& e) {
          log(3, std::string("writer: retention: ") + e.what());
        }
      }
      if (stop) {
        std::lock_guard lk(qmu);
        if (count == 0 && gaps.empty() && jobs.empty()) break;
      }
    }
  }
};

Daemon::Daemon(DaemonSettings settings, acquire::Logger log)
    : impl_(std::make_unique<Impl>(std::move(settings), std::move(log))) {}

Daemon::~Daemon() { stop(); }

void Daemon::start() {
  Impl& m = *impl_;
  if (m.running) return;
  if (m.s.twin.enabled() && !m.twin_cfg) {
    auto c = twin::load_config(m.s.twin.config, m.s.twin.set);
    if (!c) throw std::runtime_error("twin.config: " + c.error());
    if (c->drive != twin::Drive::responsive)
      throw std::runtime_error("twin.config: " + m.s.twin.config + ": impeller.drive must be \"responsive\"");
    m.twin_cfg = std::move(c).value();
    m.twin_label = m.s.twin.config;
    for (const auto& kv : m.s.twin.set) m.twin_label += " " + kv;
  }
  m.acq = std::make_unique<acquire::Acquisition>(m.s.acquire, m, m.log);
  if (m.twin_cfg) {
    {
      std::lock_guard lk(m.tmu);
      m.twin_stop = false;
    }
    m.twin_cancel = std::stop_source();  // before the worker starts: no other thread reads it yet
    m.twin_worker = std::thread([&m] { m.twin_loop(); });
  }
  m.writer = std::thread([&m] { m.writer_loop(); });
  m.running = true;
  try {
    m.acq->start();
  } catch (...) {
    stop();
    throw;
  }
  m.init_period(m.acq->stats().period_s);
}

void Daemon::stop() {
  Impl& m = *impl_;
  if (!m.running) return;
  m.running = false;
  if (m.acq) {
    m.acq->stop();  // no more samples after this
    const auto a = m.acq->stats();
    m.log(6, "acquire: stopped: " + std::to_string(a.polls) + " polls, " + std::to_string(a.samples) + " samples, " +
                 std::to_string(a.faults) + " faults, " + std::to_string(a.bad_answers) + " bad answers, " +
                 std::to_string(a.invalid_polls) + " invalid, " +
                 std::to_string(a.out_of_range_polls[0] + a.out_of_range_polls[1] + a.out_of_range_polls[2]) +
                 " out of range, " + std::to_string(a.reconnects) + " reconnects");
  }
  {
    std::lock_guard lk(m.qmu);
    m.stopping = true;
  }
  m.qcv.notify_all();
  m.space_cv.notify_all();
  if (m.writer.joinable()) m.writer.join();
  // The twin last: a run still going is stopped at its next simulated millisecond (its
  // burst is stored; the comparison is not), a pending one is dropped.
  {
    std::lock_guard lk(m.tmu);
    m.twin_stop = true;
    m.twin_pending.reset();
  }
  m.twin_cancel.request_stop();
  m.tcv.notify_all();
  if (m.twin_worker.joinable()) m.twin_worker.join();
  m.log(6, "writer: flushed; " + std::to_string(m.committed.load()) + " samples committed, " +
               std::to_string(m.dropped.load()) + " dropped");
}

std::vector<std::string> Daemon::reload(const DaemonSettings& n) {
  Impl& m = *impl_;
  std::vector<std::string> restart;
  const DaemonSettings& o = m.s;
  if (n.acquire.source != o.acquire.source) restart.push_back("source.url");
  if (n.acquire.period_s != o.acquire.period_s) restart.push_back("source.period_s");
  if (n.pipeline.store.db != o.pipeline.store.db) restart.push_back("store.db");
  if (n.pipeline.batch.name != o.pipeline.batch.name) restart.push_back("batch.name");
  if (n.http != o.http) restart.push_back("http.listen");
  std::lock_guard lk(m.live_mu);
  if (n.bursts.every_s != m.bursts.every_s && m.next_burst_end_t && m.last)
    m.next_burst_end_t = m.last->t_s + n.bursts.every_s;
  m.bursts = n.bursts;
  m.dose = n.dose;
  if (n.pipeline.batch.powder_mass_g) m.powder_mass_g = n.pipeline.batch.powder_mass_g;
  return restart;
}

void Daemon::set_dose(std::optional<double> reference_Wh_per_g, std::optional<double> powder_mass_g) {
  auto positive = [](const std::optional<double>& v, const char* name) {
    if (v && !(*v > 0 && std::isfinite(*v))) throw std::invalid_argument(std::string(name) + " must be a number > 0");
  };
  positive(reference_Wh_per_g, "reference_Wh_per_g");
  positive(powder_mass_g, "powder_mass_g");
  Impl& m = *impl_;
  std::lock_guard lk(m.live_mu);
  if (reference_Wh_per_g) m.dose.reference_Wh_per_g = reference_Wh_per_g;
  if (powder_mass_g) m.powder_mass_g = powder_mass_g;
}

bool Daemon::request_burst() { return !impl_->burst_requested.exchange(true); }

void Daemon::start_batch(const NewBatch& b) {
  if (b.name.empty() || b.name.size() > 200) throw std::invalid_argument("name must be 1 to 200 characters");
  for (unsigned char c : b.name)
    if (c < 0x20 || c == 0x7f) throw std::invalid_argument("name must not hold control characters");
  auto positive = [](const std::optional<double>& v, const char* name, double max) {
    if (v && !(*v >= 1e-9 && *v <= max))
      throw std::invalid_argument(std::string(name) + " must be a number in [1e-9, " + std::to_string(max) + "]");
  };
  positive(b.powder_mass_g, "powder_mass_g", 1e7);
  positive(b.reference_Wh_per_g, "reference_Wh_per_g", 1e6);
  Impl& m = *impl_;
  {
    std::lock_guard lk(m.live_mu);
    if (m.pending_switch) throw std::invalid_argument("batch '" + m.pending_switch->name + "' is still being started");
  }
  std::lock_guard rl(m.read_mu);  // the HTTP thread's own connection
  if (!m.reader) m.reader = std::make_unique<store::Store>(m.s.pipeline.store.db);
  if (m.reader->batch(b.name)) throw std::invalid_argument("batch '" + b.name + "' already exists");
  Impl::BatchSwitch sw;
  sw.name = b.name;
  sw.id = m.reader->ensure_batch({b.name, {}, b.material, b.powder_mass_g, {}});
  sw.state.batch_id = sw.id;
  sw.state.started_t_s = now_unix_s();
  sw.state.started_by = "api";
  sw.state.material = b.material;
  sw.state.powder_mass_g = b.powder_mass_g;
  sw.state.reference_Wh_per_g = b.reference_Wh_per_g;
  sw.state.updated_t_s = sw.state.started_t_s;
  m.reader->save_batch_state(sw.state);
  m.reader->set_daemon_value("active_batch", b.name);
  std::lock_guard lk(m.live_mu);
  if (!b.powder_mass_g) sw.state.powder_mass_g = m.powder_mass_g;  // carried over unless given
  if (!b.reference_Wh_per_g) sw.state.reference_Wh_per_g = m.dose.reference_Wh_per_g;
  m.pending_switch = std::move(sw);
  m.switch_requested = true;
}
bool Daemon::source_ended() const { return impl_->ended.load(); }
const DaemonSettings& Daemon::settings() const { return impl_->s; }

Snapshot Daemon::snapshot() const {
  const Impl& m = *impl_;
  Snapshot out;
  if (m.acq) out.acquire = m.acq->stats();
  {
    std::lock_guard lk(m.qmu);
    out.queue_depth = m.count;
    out.queue_capacity = m.ring.size();
  }
  out.samples_queued = m.queued;
  out.samples_dropped = m.dropped;
  out.samples_committed = m.committed;
  out.commits = m.commits;
  out.commit_latency_oldest_s = m.commit_latency_oldest_s;
  out.commit_latency_newest_s = m.commit_latency_newest_s;
  out.writer_errors = m.writer_errors;
  out.bursts_stored = m.bursts_stored;
  out.bursts_dropped = m.bursts_dropped;
  out.bursts_failed = m.bursts_failed;
  out.twin_enabled = m.twin_cfg.has_value();
  {
    std::lock_guard lk(m.tmu);
    out.twin_running = m.twin_running;
    out.twin_pending = m.twin_pending.has_value();
  }
  out.twin_runs = m.twin_runs;
  out.twin_skipped = m.twin_skipped;
  out.twin_failed = m.twin_failed;
  out.mill = m.s.pipeline.batch.mill;
  out.source = m.s.acquire.source;
  out.db = m.s.pipeline.store.db;
  out.uptime_s = std::chrono::duration<double>(Clock::now() - m.started).count();
  out.min_rate_fraction = m.s.min_rate_fraction;
  out.milling_rpm_min = m.s.dose.milling_rpm_min;
  out.csv_source = m.s.acquire.source.rfind("csv://", 0) == 0;
  {
    std::lock_guard lk(m.problem_mu);
    out.db_problem = m.db_problem;
  }
  std::lock_guard lk(m.live_mu);
  out.batch = m.batch_name;
  out.batch_since_t_s = m.batch_started_t_s;
  out.batch_started_by = m.started_by;
  out.material = m.material;
  out.milling_s = m.milling_s;
  out.downtime_s = m.downtime_s;
  out.restarts = m.restarts;
  out.burst_wait_s = m.wait_for_clear_s();
  out.last_sample = m.last;
  if (m.rolling && m.rolling->count() > 0 && m.last) {
    const auto v = m.rolling->value();
    out.rolling = store::RollingRecord{m.last->t_s, v.rpm_mean, v.rpm_std, v.torque_mean_Nm, v.torque_std_Nm,
                                       v.power_mean_W, v.power_std_W};
  }
  out.energy_Wh = m.energy_J / 3600.0;
  out.uncovered_s = m.uncovered_s;
  out.powder_mass_g = m.powder_mass_g;
  out.reference_Wh_per_g = m.dose.reference_Wh_per_g;
  if (m.powder_mass_g) {
    out.dose_Wh_per_g = out.energy_Wh / *m.powder_mass_g;
    if (m.dose.reference_Wh_per_g) {
      out.progress = *out.dose_Wh_per_g / *m.dose.reference_Wh_per_g;
      if (out.rolling && out.rolling->power_mean_W > 0) {
        const double left_Wh = std::max(0.0, *m.dose.reference_Wh_per_g - *out.dose_Wh_per_g) * *m.powder_mass_g;
        out.time_left_s = left_Wh * 3600.0 / out.rolling->power_mean_W;
      }
    }
  }
  out.last_burst_id = m.last_burst_id;
  out.last_burst = m.last_burst;
  out.twin = m.last_twin;
  return out;
}

std::vector<store::RollupRow> Daemon::rollup(double since_s, double until_s) const {
  const Impl& m = *impl_;
  std::lock_guard lk(m.read_mu);
  if (!m.reader) m.reader = std::make_unique<store::Store>(m.s.pipeline.store.db);
  return m.reader->rollup_window(m.batch_id, since_s, until_s);
}

std::optional<std::int64_t> Daemon::rollup_newest() const {
  const Impl& m = *impl_;
  std::lock_guard lk(m.read_mu);
  if (!m.reader) m.reader = std::make_unique<store::Store>(m.s.pipeline.store.db);
  return m.reader->rollup_newest(m.batch_id);
}

std::vector<store::StoredBurst> Daemon::bursts() const {
  const Impl& m = *impl_;
  std::lock_guard lk(m.read_mu);
  if (!m.reader) m.reader = std::make_unique<store::Store>(m.s.pipeline.store.db);
  std::string name;
  {
    std::lock_guard lk(m.live_mu);
    name = m.batch_name;
  }
  return m.reader->batch_bursts(name);
}

}  // namespace milltwin::daemon
