// The acquisition thread's sink: each sample into the writer queue, the live
// indicators, the dose, the burst window and the cut of a burst (docs/daemon.md
// "Storage", "Dose", "Bursts").
#include <cmath>

#include "daemon_state.hpp"
#include "milltwin/pipeline/analyse.hpp"
#include "milltwin/replay/gaps.hpp"

namespace milltwin::daemon {

void Daemon::Impl::enqueue(const acquire::Sample& x) {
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
  static_assert(acquire::kMaxNamedChannels == store::kMaxNamedChannels);
  ring[(head + count) % ring.size()] = {x.t_s, x.rpm, x.torque_Nm, x.power_W, x.named};
  ++count;
  last_queued_t = x.t_s;
  queued.fetch_add(1, std::memory_order_relaxed);
}

void Daemon::Impl::cut_burst(const char* trigger) {  // live_mu held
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

void Daemon::Impl::on_sample(const acquire::Sample& x) {
  enqueue(x);
  std::lock_guard lk(live_mu);
  if (!first_t) {
    first_t = x.t_s;
    next_burst_end_t = x.t_s + (bursts.at_start ? 0.0 : bursts.every_s) + bursts.duration_s - period_s / 2;
    const std::size_t w = pipeline::samples_in(s.pipeline.signal.rolling_window_s, period_s);
    rolling = std::make_unique<signal::RollingIndicators>(w);
    named_rolling.assign(named_channels.size(), signal::RollingStats(w));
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
  for (std::size_t c = 0; c < named_rolling.size(); ++c) named_rolling[c].push(x.named[c]);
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

bool Daemon::Impl::window_clear() const {  // live_mu held
  return !last_burst_end_t || window.empty() || window.front().t_s > *last_burst_end_t + period_s / 2;
}

// Seconds until a burst cut now would clear the last one (0: now).
double Daemon::Impl::wait_for_clear_s() const {  // live_mu held
  if (!last_burst_end_t || !last) return 0;
  return std::max(0.0, *last_burst_end_t + bursts.duration_s - last->t_s);
}

void Daemon::Impl::on_gap(double t_last, double t_next, std::int64_t missing, std::string_view reason) {
  std::lock_guard lk(qmu);
  if (gaps.size() < kMaxPendingGaps) gaps.push_back({t_last, t_next, missing, std::string(reason)});
}

void Daemon::Impl::on_end() {
  ended = true;
  qcv.notify_one();
}

void Daemon::Impl::init_period(double p) {
  std::lock_guard lk(live_mu);
  if (p > 0) period_s = p;
}

}  // namespace milltwin::daemon
