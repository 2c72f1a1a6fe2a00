// The twin worker (docs/daemon.md "Twin coupling"): one comparison at a time, at a lower
// priority than acquisition and the writer; a newer burst replaces a pending one.
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "daemon_state.hpp"
#include "milltwin/calibrate/calibrate.hpp"
#include "milltwin/twin/result_json.hpp"

namespace milltwin::daemon {

// Writer thread: never waits for the twin (only for tmu, held briefly).
void Daemon::Impl::submit_twin(std::int64_t burst_id, const replay::Burst& b, std::optional<double> milling_time_h) {
  TwinJob job;
  job.burst_id = burst_id;
  job.milling_time_h = milling_time_h;
  {
    std::lock_guard lk(live_mu);  // released before tmu (a leaf)
    job.batch = batch_name;
  }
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

void Daemon::Impl::twin_loop() {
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
    if (s.twin.track.enabled() && !twin_cancel.get_token().stop_requested()) {
      try {
        if (!db) db = std::make_unique<store::Store>(s.pipeline.store.db);  // this thread's own connection
        track_one(job, *db);
      } catch (const std::exception& e) {
        track_failed.fetch_add(1);
        log(3, "twin.track: burst " + std::to_string(job.burst_id) + ": " + e.what());
      }
    }
    std::lock_guard lk(tmu);
    twin_running = false;
  }
}

void Daemon::Impl::compare_one(const TwinJob& job, std::unique_ptr<store::Store>& db) {
  twin::CompareOptions co;
  co.run.threads = s.twin.resolved_threads();  // the same count the seeds are planned by
  co.run.restart_path = s.pipeline.store.db + ".twin-settled";
  co.seeds = s.twin.resolved_seeds();
  co.target_sem = s.twin.target_sem;
  co.max_seeds = s.twin.max_seeds;
  if (co.seeds > 1 || s.twin.target_sem > 0) {  // each seed its own settled state
    const std::string base = co.run.restart_path;
    co.restart_path_for = [base](const twin::MillConfig& c) { return base + "-seed" + std::to_string(c.seed); };
  }
  co.run.stop = twin_cancel.get_token();
  // The dynamic twin: the tracked key at its latest identifiable value (none yet: the mill file's)
  const twin::MillConfig* cfg = &*twin_cfg;
  std::optional<twin::MillConfig> tracked;
  std::string label = twin_label;
  if (s.twin.track.enabled()) {
    try {
      if (!db) db = std::make_unique<store::Store>(s.pipeline.store.db);
      load_track_value(job.batch, *db);
    } catch (const std::exception& e) {
      log(3, std::string("twin.track: cannot read the batch's last value: ") + e.what());
    }
    if (track_value) {
      char kv[160];
      std::snprintf(kv, sizeof kv, "%s=%.17g", s.twin.track.key.c_str(), *track_value);
      std::vector<std::string> sets = s.twin.set;
      sets.push_back(kv);
      if (auto c = twin::load_config(s.twin.config, sets)) {
        tracked = std::move(c).value();
        cfg = &*tracked;
        label += std::string(" ") + kv;
      } else {
        log(3, "twin.track: the comparison keeps the mill file's value: " + c.error());
      }
    }
  }
  log(6, "twin: comparing burst " + std::to_string(job.burst_id) + " (" + label + ")");
  const auto wall0 = Clock::now();
  try {
    auto r = twin::compare(job.name, job.t_s, job.rpm, job.torque_Nm, job.power_W, *cfg, co);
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
    rec.diverged = !(std::fabs(r->ratio - 1.0) <= twin_tolerance.load());
    rec.config = label;
    rec.wall_s = std::chrono::duration<double>(Clock::now() - wall0).count();
    rec.created_utc = iso_utc(now_unix_s());
    rec.contact = twin::contact_json(r->twin.contact).dump();  // what the twin ran with (dem run --json's `contact`)
    t.fitted_slope_Nm_per_rpm = r->fitted_slope_Nm_per_rpm;
    t.fitted_intercept_Nm = r->fitted_intercept_Nm;
    t.balls = r->twin.balls;
    t.window_s = r->window_s;
    t.ratio_sem = r->ratio_sem;
    t.seeds = r->twin_seeds;
    if (!db) db = std::make_unique<store::Store>(s.pipeline.store.db);  // this thread's own connection
    db->insert_twin_comparison(rec);
    twin_runs.fetch_add(1);
    char msg[256];
    std::snprintf(msg, sizeof msg,
                  "twin: burst %lld: measured %.4g W, twin motor %.4g W (E_d %.4g W), ratio %.3f ± %.3f (%d seed%s)%s (%.1f s)",
                  static_cast<long long>(job.burst_id), rec.measured_power_mean_W, rec.twin_motor_power_mean_W,
                  rec.twin_dissipated_mean_W, rec.ratio, r->ratio_sem, r->twin_seeds, r->twin_seeds == 1 ? "" : "s",
                  rec.diverged ? ", DIVERGED beyond twin.tolerance" : "", rec.wall_s);
    log(rec.diverged ? 4 : 6, msg);
    std::lock_guard lk(live_mu);
    last_twin = std::move(t);
  } catch (const std::exception& e) {
    twin_failed.fetch_add(1);
    log(3, "twin: burst " + std::to_string(job.burst_id) + ": " + e.what());
  }
}

void Daemon::Impl::load_track_value(const std::string& batch, store::Store& db) {
  if (track_batch && *track_batch == batch) return;
  track_value.reset();
  for (const auto& r : db.twin_track(batch))  // by milling time: the last identifiable one wins
    if (r.key == s.twin.track.key && r.identifiable && std::isfinite(r.value) && r.value >= s.twin.track.lo &&
        r.value <= s.twin.track.hi)
      track_value = r.value;
  track_batch = batch;
  if (track_value) log(6, "twin.track: " + s.twin.track.key + " resumes at " + std::to_string(*track_value) + " (batch " + batch + ")");
}

void Daemon::Impl::track_one(const TwinJob& job, store::Store& db) {
  const TwinTrackSettings& tk = s.twin.track;
  load_track_value(job.batch, db);
  calibrate::DriveOptions o;
  o.config = s.twin.config;
  o.sets = s.twin.set;
  o.keys = {{tk.key, tk.lo, tk.hi}};
  calibrate::DriveBurst b;
  b.file = job.name;  // the mill file's load (load_kg 0: not overridden), the burst's samples
  b.t_s = job.t_s;
  b.rpm = job.rpm;
  b.torque_Nm = job.torque_Nm;
  b.power_W = job.power_W;
  o.bursts = {std::move(b)};
  o.measuring_s = tk.measuring_s > 0 ? tk.measuring_s : twin_cfg->windows * twin_cfg->window_s;
  o.seeds = tk.seeds > 0 ? tk.seeds : s.twin.resolved_seeds();
  o.max_evaluations = tk.max_evaluations;
  o.threads = s.twin.resolved_threads();
  o.restart_cache = false;  // nothing in the service user's home; each evaluation settles its own bed
  o.stop = twin_cancel.get_token();
  log(6, "twin.track: fitting " + tk.key + " to burst " + std::to_string(job.burst_id) +
             (track_value ? " from " + std::to_string(*track_value)
                          : tk.start ? " from twin.track.start " + std::to_string(*tk.start) : std::string(" from the range's middle")));
  auto st = calibrate::track_step(o, track_value ? track_value : tk.start);
  if (!st) {
    if (o.stop.stop_requested()) {
      log(6, "twin.track: the fit of burst " + std::to_string(job.burst_id) + " was stopped (shutdown)");
      return;
    }
    track_failed.fetch_add(1);
    log(3, "twin.track: burst " + std::to_string(job.burst_id) + ": " + st.error());
    return;
  }
  store::TwinTrackRecord r;
  r.burst_id = job.burst_id;
  r.key = tk.key;
  r.milling_time_h = job.milling_time_h;
  r.value = st->value;
  r.sigma = st->sigma;
  r.chi2 = st->chi2;
  r.dof = st->dof;
  r.chi2_span = st->chi2_span;
  r.identifiable = st->identifiable;
  r.why = st->why;
  r.start = st->start;
  r.lo = tk.lo;
  r.hi = tk.hi;
  r.evaluations = st->evaluations;
  r.wall_s = st->wall_s;
  r.created_utc = iso_utc(now_unix_s());
  db.insert_twin_track(r);
  track_fits.fetch_add(1);
  char msg[512];
  if (st->identifiable) {
    track_value = st->value;  // the next comparison's, and the next fit's start
    std::snprintf(msg, sizeof msg, "twin.track: burst %lld: %s = %.5g ± %.2g (chi2 %.3g, %d evaluations, %.1f s)",
                  static_cast<long long>(job.burst_id), tk.key.c_str(), st->value, st->sigma, st->chi2, st->evaluations,
                  st->wall_s);
    log(6, msg);
  } else {
    track_unidentified.fetch_add(1);
    std::snprintf(msg, sizeof msg, "twin.track: burst %lld: %s not identifiable (%s); kept %s",
                  static_cast<long long>(job.burst_id), tk.key.c_str(), st->why.c_str(),
                  track_value ? std::to_string(*track_value).c_str() : "the mill file's value");
    log(5, msg);
  }
}

}  // namespace milltwin::daemon
