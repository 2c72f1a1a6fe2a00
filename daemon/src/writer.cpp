// The writer thread: drains the queue every stream.flush_every_s into one transaction,
// retries failed commits (and gives up at a stop after stream.stop_retry_s), switches
// batches, applies retention, checks the database file, and analyses and stores bursts
// (again from the stored stream when a store failed). docs/daemon.md "Storage".
#include <cmath>
#include <cstdio>

#include "daemon_state.hpp"
#include "milltwin/pipeline/analyse.hpp"
#include "milltwin/replay/gaps.hpp"

namespace milltwin::daemon {

// The path must still name the file the store writes (checked once a second).
void Daemon::Impl::check_db_file() {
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

void Daemon::Impl::process_burst(const BurstJob& job, signal::PeriodFinder& finder) {
  replay::Burst b;
  const std::size_t n = job.samples.size();
  b.t_s.resize(n);
  b.rpm.resize(n);
  b.torque_Nm.resize(n);
  b.power_W.resize(n);
  for (const auto& ch : named_channels) b.channels.push_back({ch.name, ch.unit, std::vector<double>(n)});
  for (std::size_t i = 0; i < n; ++i) {
    const auto& x = job.samples[i];
    b.t_s[i] = x.t_s;
    b.rpm[i] = x.rpm;
    b.torque_Nm[i] = x.torque_Nm;
    b.power_W[i] = x.power_W;
    for (std::size_t c = 0; c < b.channels.size(); ++c) b.channels[c].values[i] = x.named[c];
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
    if (twin_cfg && !res.already_stored) submit_twin(res.burst_id, b, rec.milling_time_h);
    rec.rolling.clear();
    rec.t_s = rec.rpm = rec.torque_Nm = rec.power_W = {};
    rec.channel_rolling.clear();
    rec.channel_samples.clear();
    log(6, "bursts: stored burst " + std::to_string(res.burst_id) + " (" + job.trigger + ", " +
               std::to_string(n) + " samples, " + std::to_string(b.gaps.size()) + " gaps, power " +
               std::to_string(rec.channels[2].mean) + " W)");
    std::lock_guard lk(live_mu);
    last_burst_id = res.burst_id;
    last_burst = std::move(rec);
  } catch (const std::exception& e) {
    bursts_failed.fetch_add(1);
    const bool write_failed = dynamic_cast<const store::StoreError*>(&e) != nullptr;
    if (write_failed && recut.size() < kMaxRecutBursts) {
      // Cut again from stream_samples once commits work (the window's samples are in
      // the retry list, stored before the burst is tried again).
      BurstJob again = job;
      again.t0_s = job.samples.front().t_s;
      again.t1_s = job.samples.back().t_s;
      if (s.stream.raw) again.samples.clear();  // read back from the stored stream
      recut.push_back(std::move(again));
      log(3, std::string("bursts: a burst could not be stored: ") + e.what() +
                 " (cut again from the stored stream once writing works)");
    } else {
      log(3, std::string("bursts: a burst could not be stored: ") + e.what());
    }
  }
}

void Daemon::Impl::recut_bursts(signal::PeriodFinder& finder) {
  if (recut.empty() || !retry.empty()) return;
  std::deque<BurstJob> todo;
  todo.swap(recut);
  for (auto& job : todo) {
    if (s.stream.raw) {
      std::vector<store::StreamSample> rows;
      try {
        rows = store->stream_window(job.batch_id, job.t0_s, std::nextafter(job.t1_s, 1e300), named_channels);
      } catch (const store::StoreError& e) {
        log(3, std::string("bursts: cannot read the stream back to cut a burst again: ") + e.what());
        recut.push_back(std::move(job));
        continue;
      }
      if (rows.size() < 2) {
        log(3, "bursts: a burst could not be cut again: its samples are not in the stream");
        continue;
      }
      job.samples.clear();
      for (const auto& r : rows) job.samples.push_back({r.t_s, r.rpm, r.torque_Nm, r.power_W, r.named});
    }
    const auto stored_before = bursts_stored.load();
    process_burst(job, finder);
    if (bursts_stored.load() > stored_before) bursts_recut.fetch_add(1);
  }
}

void Daemon::Impl::keep_for_retry(std::vector<store::StreamSample>& batch, std::vector<store::StreamGap>& g) {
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

void Daemon::Impl::writer_loop() {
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
                             g, rollup_rows, named_channels);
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
        failed_commits_in_row.store(0);
      } catch (const store::StoreError& e) {
        writer_errors.fetch_add(1);
        if (failed_commits_in_row.load() == 0) failing_since.store(Clock::now().time_since_epoch().count());
        failed_commits_in_row.fetch_add(1);  // after failing_since: a snapshot never sees a count without it
        {
          std::lock_guard lk(problem_mu);
          last_write_error = e.what();
        }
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
    recut_bursts(finder);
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
      {
        std::lock_guard lk(qmu);
        if (count != 0 || !gaps.empty() || !jobs.empty()) continue;
      }
      if (retry.empty() && retry_gaps.empty() && rollup_rows.empty()) break;
      // Commits fail at stop (disk full): retry for stream.stop_retry_s, a flush apart,
      // then give up, counting what is still unwritten as dropped.
      const std::size_t left = s.stream.raw ? retry.size() : 0;
      const auto now = Clock::now();
      if (!stop_deadline) {
        stop_deadline = now + std::chrono::duration_cast<Clock::duration>(
                                  std::chrono::duration<double>(s.stream.stop_retry_s));
        log(4, "writer: stopping with " + std::to_string(left) + " samples not yet written; retrying for up to " +
                   std::to_string(s.stream.stop_retry_s) + " s (stream.stop_retry_s)");
      }
      if (now >= *stop_deadline) {
        std::string why;
        {
          std::lock_guard lk(problem_mu);
          why = last_write_error;
        }
        dropped.fetch_add(left);
        unwritten_at_stop.store(left);
        char span[96] = "";
        if (left) std::snprintf(span, sizeof span, " (%s to %s)", iso_utc(retry.front().t_s).c_str(),
                                iso_utc(retry.back().t_s).c_str());
        if (left || !retry_gaps.empty())
          log(2, "writer: " + std::to_string(left) + " samples" + span +
                     (retry_gaps.empty() ? "" : " and " + std::to_string(retry_gaps.size()) + " gap rows") +
                     " could not be written before stopping, counted as dropped: " + why);
        else  // stream.raw = false: only the 1 s rollup was waiting
          log(3, "writer: " + std::to_string(rollup_rows.size()) +
                     " rows of the 1 s rollup could not be written before stopping: " + why);
        retry.clear();
        retry_gaps.clear();
        break;
      }
      std::this_thread::sleep_for(flush);
    }
  }
}

}  // namespace milltwin::daemon
