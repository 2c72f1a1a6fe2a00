// The batch (docs/daemon.md "Batches across restarts"): its state in batch_state
// (schema v4), adopted from the store at start, saved by the writer after each flush.
// The switch to a batch started by POST /api/batch is the writer's (writer.cpp).
#include <cmath>
#include <cstdio>
#include <ctime>

#include "daemon_state.hpp"

namespace milltwin::daemon {

double Daemon::Impl::now_unix_s() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

std::string Daemon::Impl::iso_utc(double t_s) {
  const auto secs = static_cast<std::time_t>(std::floor(t_s));
  const int ms = static_cast<int>(std::floor((t_s - std::floor(t_s)) * 1000));
  std::tm tm{};
  gmtime_r(&secs, &tm);
  char buf[96];
  std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", tm.tm_year + 1900, tm.tm_mon + 1, tm.tm_mday,
                tm.tm_hour, tm.tm_min, tm.tm_sec, ms);
  return buf;
}

Daemon::Impl::Impl(DaemonSettings settings, acquire::Logger l) : s(std::move(settings)), log(std::move(l)) {
  lock = std::make_unique<InstanceLock>(s.pipeline.store.db);  // before the store: one writer per file
  store = std::make_unique<store::Store>(s.pipeline.store.db);
  db_identity = FileIdentity(s.pipeline.store.db);
  ring.resize(s.stream.queue_samples);
  for (const auto& ch : s.acquire.registers.named) named_channels.push_back({ch.name, ch.unit});
  period_s = s.acquire.period_s;
  bursts = s.bursts;
  dose = s.dose;
  powder_mass_g = s.pipeline.batch.powder_mass_g;
  twin_tolerance = s.twin.tolerance;
  open_batch();
  started = Clock::now();
}

store::BatchState Daemon::Impl::state_now() const {  // live_mu held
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

void Daemon::Impl::adopt(const store::BatchState& b) {  // live_mu held (or before start)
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

void Daemon::Impl::open_batch() {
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

void Daemon::Impl::save_batch_states(const std::optional<store::BatchState>& old_state) {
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

}  // namespace milltwin::daemon
