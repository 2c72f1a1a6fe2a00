// GET /metrics: the Prometheus text exposition (format 0.0.4). Names follow the
// Prometheus naming guide (base units in the name, `_total` on counters, a histogram
// for a distribution, `_info` for build facts); the full list and the names kept one
// release as deprecated: docs/daemon.md "Prometheus metrics".
#include <charconv>
#include <chrono>
#include <cmath>
#include <string>

#include "milltwin/daemon/health.hpp"
#include "milltwin/daemon/http.hpp"

#ifndef MILLTWIN_VERSION
#define MILLTWIN_VERSION "unknown"
#endif

namespace milltwin::daemon {

namespace {

// Taken when the daemon's library is loaded, i.e. at process start (before main).
const double kProcessStartWall_s =
    std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();

constexpr double kJoulesPerWh = 3600.0;

// Label values are escaped as the text format requires: backslash, quote, newline.
std::string escape_label(const std::string& v) {
  std::string out;
  for (char c : v) {
    if (c == '\\') out += "\\\\";
    else if (c == '"') out += "\\\"";
    else if (c == '\n') out += "\\n";
    else out += c;
  }
  return out;
}

// Shortest text that reads back to the same double; NaN and infinities as Prometheus spells them.
std::string value_text(double v) {
  if (std::isnan(v)) return "NaN";
  if (std::isinf(v)) return v > 0 ? "+Inf" : "-Inf";
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

class Exposition {
 public:
  explicit Exposition(std::string mill_label) : mill_(std::move(mill_label)) {}

  void gauge(const char* name, const char* help, double v) { one(name, "gauge", help, v); }
  void counter(const char* name, const char* help, double v) { one(name, "counter", help, v); }
  // A metric kept for one release under its old name: its HELP says what replaces it.
  void deprecated(const char* name, const char* type, const char* replacement, double v) {
    const std::string help = std::string("DEPRECATED, removed in the next release: use ") + replacement;
    one(name, type, help.c_str(), v);
  }

  void header(const char* name, const char* type, const char* help) {
    out_ += "# HELP ";
    out_ += name;
    out_ += ' ';
    out_ += help;
    out_ += "\n# TYPE ";
    out_ += name;
    out_ += ' ';
    out_ += type;
    out_ += '\n';
  }
  // One sample line; `labels` is "" or `k="v"` pairs without braces; the mill label is added.
  void sample(const std::string& name, const std::string& labels, double v) {
    out_ += name;
    std::string all = mill_.empty() ? labels : (labels.empty() ? mill_ : mill_ + "," + labels);
    if (!all.empty()) out_ += "{" + all + "}";
    out_ += ' ';
    out_ += value_text(v);
    out_ += '\n';
  }
  std::string& text() { return out_; }

 private:
  void one(const char* name, const char* type, const char* help, double v) {
    header(name, type, help);
    sample(name, "", v);
  }
  std::string mill_;  // `mill="…"` or empty
  std::string out_;
};

}  // namespace

std::string metrics_text(const Snapshot& s) {
  Exposition e(s.mill && !s.mill->empty() ? "mill=\"" + escape_label(*s.mill) + "\"" : std::string());
  const auto& a = s.acquire;
  auto u = [](std::uint64_t v) { return static_cast<double>(v); };

  // The process
  e.header("milltwin_build_info", "gauge", "always 1; the daemon's version in the label");
  e.sample("milltwin_build_info", "version=\"" + escape_label(MILLTWIN_VERSION) + "\"", 1);
  e.gauge("process_start_time_seconds", "start time of the process since the Unix epoch in seconds",
          kProcessStartWall_s);

  // Acquisition
  e.gauge("milltwin_up", "1 while the source is connected", a.connected ? 1 : 0);
  e.gauge("milltwin_poll_period_seconds", "configured poll period", a.period_s);
  const bool live = acquiring(s, wall_now_s());
  e.gauge("milltwin_poll_rate_hertz", "samples per second over the last second (0 while not acquiring)",
          live ? a.rate_Hz : 0);
  e.header("milltwin_poll_jitter_seconds", "histogram", "lateness of each poll after its slot, since start");
  for (const auto& b : a.jitter_buckets)
    e.sample("milltwin_poll_jitter_seconds_bucket", "le=\"" + value_text(b.upper_s) + "\"", u(b.count));
  e.sample("milltwin_poll_jitter_seconds_bucket", "le=\"+Inf\"", u(a.jitter_count));
  e.sample("milltwin_poll_jitter_seconds_sum", "", a.jitter_sum_s);
  e.sample("milltwin_poll_jitter_seconds_count", "", u(a.jitter_count));
  e.gauge("milltwin_poll_jitter_max_seconds", "largest lateness of a poll since start", a.jitter_max_s);
  e.counter("milltwin_polls_total", "slots polled", u(a.polls));
  e.counter("milltwin_samples_total", "samples acquired", u(a.samples));
  e.counter("milltwin_missed_polls_total", "slots skipped (late or disconnected)", u(a.missed_polls));
  e.counter("milltwin_faults_total", "failed Modbus operations", u(a.faults));
  e.counter("milltwin_fault_episodes_total", "runs of consecutive faults", u(a.fault_episodes));
  e.counter("milltwin_modbus_exceptions_total", "Modbus exception responses", u(a.modbus_exceptions));
  e.counter("milltwin_reconnects_total", "reconnections after a fault", u(a.reconnects));

  // Writer
  e.gauge("milltwin_queue_depth", "samples waiting for the writer", u(s.queue_depth));
  e.gauge("milltwin_queue_capacity", "writer queue bound", u(s.queue_capacity));
  e.counter("milltwin_samples_dropped_total", "samples dropped because the queue was full", u(s.samples_dropped));
  e.counter("milltwin_samples_committed_total", "stream samples committed to SQLite", u(s.samples_committed));
  e.counter("milltwin_commits_total", "writer transactions", u(s.commits));
  e.gauge("milltwin_commit_latency_oldest_seconds", "last commit: time from its oldest sample to the committed row",
          s.commit_latency_oldest_s);
  e.gauge("milltwin_commit_latency_newest_seconds", "last commit: time from its newest sample to the committed row",
          s.commit_latency_newest_s);
  e.counter("milltwin_writer_errors_total", "failed writer transactions", u(s.writer_errors));

  // Bursts
  e.counter("milltwin_bursts_stored_total", "bursts analysed and stored", u(s.bursts_stored));
  e.counter("milltwin_bursts_dropped_total", "bursts skipped (writer busy)", u(s.bursts_dropped));
  e.counter("milltwin_bursts_failed_total", "bursts whose analysis or storage failed", u(s.bursts_failed));
  // 0 until a burst is stored: alert on `time() - this` together with the process's age.
  const double last_burst_end_s = s.last_burst ? s.last_burst->t0_s + s.last_burst->duration_s : 0.0;
  e.gauge("milltwin_last_burst_timestamp_seconds",
          "end of the last stored burst's window since the Unix epoch in seconds (0: none yet)", last_burst_end_s);

  // The live channels: the last sample and the trailing window (signal.rolling_window_s).
  // Speed stays in rpm, the unit of the drive, its setpoint and its torque law. While not
  // acquiring (source gone, or no sample for stale_after_s) the three live gauges are
  // absent, not NaN and not the last value: Prometheus marks the series stale, so no query
  // and no Grafana "Now" panel shows a value that is not there (docs/daemon.md).
  if (s.last_sample && live) {
    e.gauge("milltwin_speed_rpm", "last sample: impeller speed in rpm (absent while not acquiring)", s.last_sample->rpm);
    e.gauge("milltwin_torque_newton_metres", "last sample: drive torque (absent while not acquiring)",
            s.last_sample->torque_Nm);
    e.gauge("milltwin_power_watts", "last sample: drive power (absent while not acquiring)", s.last_sample->power_W);
  }
  e.gauge("milltwin_last_sample_timestamp_seconds",
          "slot time of the last sample since the Unix epoch in seconds (0: none yet)",
          s.last_sample ? s.last_sample->t_s : 0.0);
  e.gauge("milltwin_acquiring", "1 while samples arrive (source connected, last sample younger than the stale limit)",
          live ? 1 : 0);
  if (s.rolling) {
    const auto& r = *s.rolling;
    e.gauge("milltwin_rolling_speed_mean_rpm", "trailing-window mean speed", r.rpm_mean);
    e.gauge("milltwin_rolling_speed_std_rpm", "trailing-window speed standard deviation (a refinement indicator)",
            r.rpm_std);
    e.gauge("milltwin_rolling_torque_mean_newton_metres", "trailing-window mean torque", r.torque_mean_Nm);
    e.gauge("milltwin_rolling_torque_std_newton_metres",
            "trailing-window torque standard deviation (a refinement indicator)", r.torque_std_Nm);
    e.gauge("milltwin_rolling_power_mean_watts", "trailing-window mean power", r.power_mean_W);
    e.gauge("milltwin_rolling_power_std_watts", "trailing-window power standard deviation (a refinement indicator)",
            r.power_std_W);
    e.deprecated("milltwin_rolling_rpm_std", "gauge", "milltwin_rolling_speed_std_rpm", r.rpm_std);
  }
  // The named channels ([registers.<name>]), one series per channel, labelled with its
  // name and unit: the last value (absent while not acquiring, like the three) and the
  // same trailing window.
  if (!s.channels.empty()) {
    auto labels = [](const Snapshot::NamedChannelLive& c) {
      return "channel=\"" + escape_label(c.name) + "\",unit=\"" + escape_label(c.unit) + "\"";
    };
    e.header("milltwin_channel_value", "gauge", "last sample of a named channel, in its unit (absent while not acquiring)");
    for (const auto& c : s.channels)
      if (c.value && live) e.sample("milltwin_channel_value", labels(c), *c.value);
    e.header("milltwin_rolling_channel_mean", "gauge", "trailing-window mean of a named channel, in its unit");
    for (const auto& c : s.channels)
      if (c.rolling_mean) e.sample("milltwin_rolling_channel_mean", labels(c), *c.rolling_mean);
    e.header("milltwin_rolling_channel_std", "gauge", "trailing-window standard deviation of a named channel");
    for (const auto& c : s.channels)
      if (c.rolling_std) e.sample("milltwin_rolling_channel_std", labels(c), *c.rolling_std);
  }

  // Twin
  if (s.twin_enabled) {
    e.counter("milltwin_twin_runs_total", "twin comparisons stored", u(s.twin_runs));
    e.counter("milltwin_twin_skipped_total", "bursts not compared (replaced by a newer burst while a twin run was going)",
              u(s.twin_skipped));
    e.counter("milltwin_twin_failed_total", "twin comparisons that failed", u(s.twin_failed));
    e.gauge("milltwin_twin_running", "1 while a twin run is going", s.twin_running ? 1 : 0);
    if (s.track_enabled) {
      e.counter("milltwin_twin_track_fits_total", "twin.track fits stored (twin_tracks rows)", u(s.track_fits));
      e.counter("milltwin_twin_track_unidentified_total", "twin.track fits that did not identify the key (stored, value kept)",
                u(s.track_unidentified));
      e.counter("milltwin_twin_track_failed_total", "twin.track fits that failed (no row)", u(s.track_failed));
    }
    if (s.twin) {
      e.gauge("milltwin_twin_ratio", "last comparison: twin motor power / measured mean power", s.twin->record.ratio);
      e.gauge("milltwin_twin_ratio_sem", "last comparison: the ratio's standard error", s.twin->ratio_sem);
      e.gauge("milltwin_twin_diverged", "1 when the last comparison is beyond twin.tolerance",
              s.twin->record.diverged ? 1 : 0);
    }
  }

  // Energy and dose (docs/science.md §2), in joules and grams
  e.counter("milltwin_energy_joules_total", "energy integrated from measured power since start", s.energy_Wh * kJoulesPerWh);
  if (s.powder_mass_g) e.gauge("milltwin_powder_mass_grams", "the batch's powder mass", *s.powder_mass_g);
  if (s.dose_Wh_per_g)
    e.gauge("milltwin_dose_joules_per_gram", "milling dose delivered so far", *s.dose_Wh_per_g * kJoulesPerWh);
  if (s.reference_Wh_per_g)
    e.gauge("milltwin_dose_reference_joules_per_gram", "the dose that means done", *s.reference_Wh_per_g * kJoulesPerWh);
  if (s.progress) e.gauge("milltwin_dose_progress_ratio", "dose / reference dose", *s.progress);
  if (s.time_left_s && live)  // no current power while not acquiring: paused, absent
    e.gauge("milltwin_dose_time_left_seconds", "time to the reference dose at the current power (absent while not acquiring)",
            *s.time_left_s);
  e.gauge("milltwin_dose_uncovered_seconds", "time inside gaps, not integrated into the dose", s.uncovered_s);

  // Old names, one release more (docs/daemon.md)
  // a gauge now: a counter must end in _total (promtool check metrics)
  e.deprecated("milltwin_energy_wh", "gauge", "milltwin_energy_joules_total", s.energy_Wh);
  if (s.dose_Wh_per_g) e.deprecated("milltwin_dose_wh_per_g", "gauge", "milltwin_dose_joules_per_gram", *s.dose_Wh_per_g);
  e.deprecated("milltwin_poll_jitter_p50_seconds", "gauge", "histogram_quantile(0.5, milltwin_poll_jitter_seconds_bucket)",
               a.jitter_p50_s);
  e.deprecated("milltwin_poll_jitter_p99_seconds", "gauge",
               "histogram_quantile(0.99, milltwin_poll_jitter_seconds_bucket)", a.jitter_p99_s);
  // Answers refused, HTTP limits and health (health.cpp)
  e.text() += robustness_metrics_text(s);
  return std::move(e.text());
}

}  // namespace milltwin::daemon
