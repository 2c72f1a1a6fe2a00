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

namespace milltwin::daemon {

// Writer thread: never waits for the twin (only for tmu, held briefly).
void Daemon::Impl::submit_twin(std::int64_t burst_id, const replay::Burst& b) {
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
    rec.diverged = !(std::fabs(r->ratio - 1.0) <= twin_tolerance.load());
    rec.config = twin_label;
    rec.wall_s = std::chrono::duration<double>(Clock::now() - wall0).count();
    rec.created_utc = iso_utc(now_unix_s());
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

}  // namespace milltwin::daemon
