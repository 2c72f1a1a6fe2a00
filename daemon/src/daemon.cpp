// milltwind's core, its public face: Daemon's calls over the state of daemon_state.hpp
// (the roles: batch.cpp, live.cpp, writer.cpp, twin_worker.cpp).
#include "milltwin/daemon/daemon.hpp"

#include <cmath>
#include <map>
#include <set>
#include <stdexcept>

#include "daemon_state.hpp"

namespace milltwin::daemon {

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
    std::uint64_t out_of_range = a.out_of_range_polls[0] + a.out_of_range_polls[1] + a.out_of_range_polls[2];
    for (const auto n : a.named_out_of_range_polls) out_of_range += n;  // the named channels'
    m.log(6, "acquire: stopped: " + std::to_string(a.polls) + " polls, " + std::to_string(a.samples) + " samples, " +
                 std::to_string(a.faults) + " faults, " + std::to_string(a.bad_answers) + " bad answers, " +
                 std::to_string(a.invalid_polls) + " invalid, " +
                 std::to_string(out_of_range) + " out of range, " + std::to_string(a.reconnects) + " reconnects");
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
  const auto unwritten = m.unwritten_at_stop.load();
  m.log(unwritten ? 2 : 6, std::string(unwritten ? "writer: stopped with samples lost; " : "writer: flushed; ") +
                               std::to_string(m.committed.load()) + " samples committed, " +
                               std::to_string(m.dropped.load()) + " dropped" +
                               (unwritten ? " (" + std::to_string(unwritten) + " of them unwritten at stop)" : ""));
}

std::uint64_t Daemon::unwritten_at_stop() const { return impl_->unwritten_at_stop.load(); }

// Each key the file changed is applied here, or named as needing a restart. Runs on the
// thread that serves HTTP (main's io thread): the fields of `s` it changes (http_token,
// http_max_sessions, min_rate_fraction, bursts, dose) are read by that thread only; the
// live state goes under live_mu, the twin's tolerance is atomic.
Daemon::ReloadReport Daemon::reload(const DaemonSettings& n) {
  Impl& m = *impl_;
  DaemonSettings& o = m.s;
  ReloadReport out;
  std::set<std::string> keys;
  for (const auto& kv : o.key_value) keys.insert(kv.first);
  for (const auto& kv : n.key_value) keys.insert(kv.first);
  auto value = [](const std::map<std::string, std::string>& kv, const std::string& k) -> std::optional<std::string> {
    const auto it = kv.find(k);
    return it == kv.end() ? std::nullopt : std::optional<std::string>(it->second);
  };
  // Keys a flag overrides (--source, --db, --http, --batch) change nothing from the file.
  auto overridden = [&](const std::string& k) {
    return (k == "source.url" && n.acquire.source == o.acquire.source) ||
           (k == "store.db" && n.pipeline.store.db == o.pipeline.store.db) ||
           (k == "http.listen" && n.http == o.http) || (k == "batch.name" && n.pipeline.batch.name == o.pipeline.batch.name);
  };
  bool registers_changed = false;
  std::lock_guard lk(m.live_mu);
  for (const auto& k : keys) {
    const auto was = value(o.key_value, k), now = value(n.key_value, k);
    if (was == now || overridden(k)) continue;
    bool applied = true;
    if (k == "bursts.every_min") {
      if (n.bursts.every_s != m.bursts.every_s && m.next_burst_end_t && m.last)
        m.next_burst_end_t = m.last->t_s + n.bursts.every_s;
      m.bursts.every_s = o.bursts.every_s = n.bursts.every_s;
    } else if (k == "bursts.duration_s") {
      m.bursts.duration_s = o.bursts.duration_s = n.bursts.duration_s;
    } else if (k == "bursts.at_start") {
      m.bursts.at_start = o.bursts.at_start = n.bursts.at_start;
    } else if (k == "bursts.milling_time_at_start_h") {
      m.bursts.milling_time_at_start_h = o.bursts.milling_time_at_start_h = n.bursts.milling_time_at_start_h;
    } else if (k == "dose.reference_Wh_per_g") {
      m.dose.reference_Wh_per_g = o.dose.reference_Wh_per_g = n.dose.reference_Wh_per_g;
    } else if (k == "dose.milling_rpm_min") {
      m.dose.milling_rpm_min = o.dose.milling_rpm_min = n.dose.milling_rpm_min;
    } else if (k == "batch.powder_mass_g") {
      if (n.pipeline.batch.powder_mass_g) m.powder_mass_g = n.pipeline.batch.powder_mass_g;
      o.pipeline.batch.powder_mass_g = n.pipeline.batch.powder_mass_g;
    } else if (k == "http.token") {
      o.http_token = n.http_token;
    } else if (k == "http.max_sessions") {
      o.http_max_sessions = n.http_max_sessions;
    } else if (k == "http.max_sessions_per_client") {
      o.http_max_sessions_per_client = n.http_max_sessions_per_client;
    } else if (k == "source.min_rate_fraction") {
      o.min_rate_fraction = n.min_rate_fraction;
    } else if (k.rfind("registers.", 0) == 0) {
      registers_changed = true;  // the whole map, once, below (validate() checked it)
    } else if (k == "twin.tolerance") {
      o.twin.tolerance = n.twin.tolerance;
      m.twin_tolerance.store(n.twin.tolerance);
    } else {
      applied = false;
    }
    (applied ? out.applied : out.restart).push_back(k);
    // What runs is what the next reload compares against: a key that needs a restart
    // keeps its running value (and is named again until the restart).
    if (applied) {
      if (now) o.key_value[k] = *now;
      else o.key_value.erase(k);
    }
  }
  if (registers_changed) {  // the acquisition thread takes it between two polls
    try {
      if (m.acq) m.acq->set_registers(n.acquire.registers);
      o.acquire.registers = n.acquire.registers;
    } catch (const std::exception& e) {  // validate() passed it: not expected
      out.restart.push_back(std::string("registers.* (") + e.what() + ")");
    }
  }
  return out;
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
  store::Store& st = m.read_store();
  if (st.batch(b.name)) throw std::invalid_argument("batch '" + b.name + "' already exists");
  Impl::BatchSwitch sw;
  sw.name = b.name;
  sw.id = st.ensure_batch({b.name, {}, b.material, b.powder_mass_g, {}});
  sw.state.batch_id = sw.id;
  sw.state.started_t_s = Impl::now_unix_s();
  sw.state.started_by = "api";
  sw.state.material = b.material;
  sw.state.powder_mass_g = b.powder_mass_g;
  sw.state.reference_Wh_per_g = b.reference_Wh_per_g;
  sw.state.updated_t_s = sw.state.started_t_s;
  st.save_batch_state(sw.state);
  st.set_daemon_value("active_batch", b.name);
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
  out.failed_commits_in_row = m.failed_commits_in_row;
  if (out.failed_commits_in_row)
    out.writer_failing_s = std::chrono::duration<double>(Clock::now().time_since_epoch() -
                                                         Clock::duration(m.failing_since.load()))
                               .count();
  out.bursts_recut = m.bursts_recut;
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
  out.track_enabled = m.twin_cfg.has_value() && m.s.twin.track.enabled();
  out.track_fits = m.track_fits;
  out.track_unidentified = m.track_unidentified;
  out.track_failed = m.track_failed;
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
    if (out.failed_commits_in_row) out.write_error = m.last_write_error;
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
  for (std::size_t c = 0; c < m.named_channels.size(); ++c) {
    Snapshot::NamedChannelLive live{m.named_channels[c].name, m.named_channels[c].unit, {}, {}, {}};
    if (m.last) live.value = m.last->named[c];
    if (c < m.named_rolling.size() && m.named_rolling[c].count() > 0) {
      live.rolling_mean = m.named_rolling[c].mean();
      live.rolling_std = m.named_rolling[c].stddev();
    }
    out.channels.push_back(std::move(live));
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
  return m.read_store().rollup_window(m.batch_id, since_s, until_s);
}

std::vector<store::ChannelRollupRow> Daemon::channel_rollup(const std::string& channel, double since_s,
                                                            double until_s) const {
  const Impl& m = *impl_;
  std::lock_guard lk(m.read_mu);
  return m.read_store().channel_rollup_window(m.batch_id, channel, since_s, until_s);
}

const std::vector<store::StreamChannel>& Daemon::named_channels() const { return impl_->named_channels; }

std::optional<std::int64_t> Daemon::rollup_newest() const {
  const Impl& m = *impl_;
  std::lock_guard lk(m.read_mu);
  return m.read_store().rollup_newest(m.batch_id);
}

std::string Daemon::Impl::current_batch_name() const {
  std::lock_guard lk(live_mu);
  return batch_name;
}

std::vector<store::StoredBurst> Daemon::bursts() const {
  const Impl& m = *impl_;
  const std::string name = m.current_batch_name();
  std::lock_guard lk(m.read_mu);
  return m.read_store().batch_bursts(name);
}

std::vector<store::TwinTrackRecord> Daemon::twin_track() const {
  const Impl& m = *impl_;
  const std::string name = m.current_batch_name();
  std::lock_guard lk(m.read_mu);
  return m.read_store().twin_track(name);
}

}  // namespace milltwin::daemon
