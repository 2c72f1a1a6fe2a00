// milltwind's settings: the pipeline's sections ([csv] [signal] [store] [batch],
// docs/config.md) plus the daemon's own ([source] [registers.*] [bursts] [dose]
// [stream] [twin] [http], docs/daemon.md) in one TOML file. Flags override the file.
#pragma once

#include <cstddef>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "milltwin/acquire/acquisition.hpp"
#include "milltwin/pipeline/settings.hpp"

namespace milltwin::daemon {

struct BurstSettings {
  double duration_s = 10;          // length of a burst window
  double every_s = 1800;           // a burst every 30 min after the first
  bool at_start = true;            // the first burst: the first duration_s of the run
  double milling_time_at_start_h = 0;  // milling time when the daemon starts (bursts' milling_time_h)
};

struct DoseSettings {
  std::optional<double> reference_Wh_per_g;  // the dose that means "done" (scale-up result or typed in)
  double milling_rpm_min = 10;  // milling time and dose accumulate only while |rpm| is at least this
};

struct StreamSettings {
  bool raw = true;                    // store every sample in stream_samples
  double retention_h = 0;             // delete stream samples older than this; 0 keeps all
  double rollup_retention_h = 0;      // delete 1 s rollup rows older than this; 0 keeps all (≥ retention_h)
  std::size_t queue_samples = 262144; // writer queue bound (~4 min at 1 kHz); beyond: newest dropped, counted
  double flush_every_s = 0.25;        // one transaction per flush
  // At stop, failed commits (disk full) are retried this long before what is unwritten
  // is given up (counted as dropped, exit status 1); below the unit's TimeoutStopSec=30.
  double stop_retry_s = 20;
};

// Twin coupling (docs/daemon.md "Twin coupling"): after each stored burst, a twin run of
// this mill driven by the burst's fitted law, in a worker of lower priority.
// The dynamic twin (docs/daemon.md "The dynamic twin"): after each burst's comparison one
// numeric key of the mill file is fitted to that burst (milltwin::calibrate::track_step, the
// `calibrate drive --track` machinery), warm-started from the last identifiable value, within
// the bounds; the value is stored (twin_tracks) and used by the next comparison.
struct TwinTrackSettings {
  std::string key;                // e.g. "contact.ball_ball.rolling_friction"; empty: off
  double lo = 0, hi = 0;          // bounds = [lo, hi], required with key
  int max_evaluations = 8;        // optimiser evaluations per burst (besides 2 uncertainty probes)
  double measuring_s = 0;         // simulated per evaluation after spin-up; 0: run.windows x run.window_s of the mill file
  int seeds = 0;                  // fill seeds per evaluation; 0: as the live twin (twin.seeds)
  std::optional<double> start;    // the first fit's start (a prior within the bounds); none: the range's middle
  bool enabled() const { return !key.empty(); }
};

struct TwinSettings {
  std::string config;             // a mill file (configs/mills/*.toml, responsive drive); empty: off
  std::vector<std::string> set;   // "key=value" overrides, as `milltwin dem compare --set`
  double tolerance = 0.25;        // flagged as diverged when |twin/measured - 1| exceeds this
  int threads = 0;                // the twin run's threads (0: every core; the worker runs at nice +10)
  // an ensemble twin (seeds > 1 or target_sem > 0; as `milltwin dem compare --seeds/--target-sem`);
  // seeds 0: one fill seed per twin thread, run side by side, so the comparison has a
  // between-seed standard error for the cost of one run's wall time
  int seeds = 0, max_seeds = 16;
  double target_sem = 0;
  TwinTrackSettings track;        // [twin.track]
  bool enabled() const { return !config.empty(); }
  int resolved_threads() const;
  int resolved_seeds() const { return seeds > 0 ? seeds : resolved_threads(); }
};

struct DaemonSettings {
  pipeline::Settings pipeline;  // csv, signal, store (db), batch (name, powder_mass_g, ...)
  acquire::AcquireSettings acquire;
  BurstSettings bursts;
  DoseSettings dose;
  StreamSettings stream;
  TwinSettings twin;
  // "FILE:LINE" of each key read from a config file without error, so checks across
  // keys name where.
  std::map<std::string, std::string> key_origin;
  // Every value the config file sets, by dotted key, as TOML text (what SIGHUP compares).
  std::map<std::string, std::string> key_value;
  std::string http = "127.0.0.1:8080";  // HOST:PORT; "off" disables the HTTP server
  // /healthz says "degraded" while samples arrive at less than this fraction of the
  // poll rate (1 / source.period_s); 0 turns the check off.
  double min_rate_fraction = 0.5;
  // HTTP exposure (docs/daemon.md "HTTP"): listening beyond loopback needs
  // http.allow_remote; with http.token set, POST endpoints need "Authorization: Bearer
  // TOKEN"; remote without a token is read-only. At most http.max_sessions connections
  // are served at once (more are closed at accept).
  bool http_allow_remote = false;
  std::string http_token;
  int http_max_sessions = 64;
  // At most this many connections from one address; beyond it (or beyond
  // http.max_sessions) the oldest connection waiting for a request is closed.
  int http_max_sessions_per_client = 16;
};

// Reads FILE over `base` through milltwin::config, the pipeline's sections and the
// daemon's own in one pass. A FILE that is not a regular file, is over 1 MiB or holds
// no key is one error and nothing is read. Every problem is appended to `errors` ("FILE:LINE: key what",
// unknown keys "FILE:LINE: key is an unknown key"); none when the file is good. A TOML
// syntax error is one entry.
DaemonSettings load_daemon_settings(const std::string& path, DaemonSettings base, std::vector<std::string>& errors);

// Cross-field checks after flags: source URL, register map, ranges. Appends to errors.
void validate(const DaemonSettings& s, std::vector<std::string>& errors);

// True for 127.0.0.0/8, ::1 and localhost: nothing beyond this machine can connect.
bool listens_on_loopback_only(const std::string& listen);

}  // namespace milltwin::daemon
