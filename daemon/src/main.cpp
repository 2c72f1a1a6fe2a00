// milltwind: the live daemon. Thin: flags and settings, signals, systemd; the work is
// in milltwin::daemon (daemon.hpp, http.hpp). Usage and keys: docs/daemon.md.
#include <CLI/CLI.hpp>

#include <boost/asio/io_context.hpp>
#include <boost/asio/signal_set.hpp>
#include <boost/asio/steady_timer.hpp>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <mutex>

#include "milltwin/daemon/daemon.hpp"
#include "milltwin/daemon/http.hpp"

#ifdef MILLTWIN_HAVE_SYSTEMD
#include <systemd/sd-daemon.h>
#endif

using namespace milltwin;

namespace {

void notify(const char* state) {
#ifdef MILLTWIN_HAVE_SYSTEMD
  sd_notify(0, state);
#else
  (void)state;
#endif
}

// journald-friendly: "<N>" syslog priority prefixes when stderr is the journal.
acquire::Logger make_logger() {
  const bool journal = std::getenv("JOURNAL_STREAM") != nullptr;
  return [journal](int priority, const std::string& msg) {
    static std::mutex mu;
    std::lock_guard lk(mu);
    if (journal) std::fprintf(stderr, "<%d>%s\n", priority, msg.c_str());
    else std::fprintf(stderr, "milltwind: %s\n", msg.c_str());
  };
}

struct Flags {
  std::string config, source, db, http, batch;
  bool check_config = false, fast = false;
};

// Defaults, then the config file, then the flags given.
daemon::DaemonSettings settings_from(const Flags& f, std::vector<std::string>& errors) {
  daemon::DaemonSettings s;
  if (!f.config.empty()) s = daemon::load_daemon_settings(f.config, s, errors);
  if (!f.source.empty()) s.acquire.source = f.source;
  if (!f.db.empty()) s.pipeline.store.db = f.db;
  if (!f.http.empty()) {
    s.http = f.http;
    s.key_origin.erase("http.listen");  // from the flag, not the file
  }
  if (!f.batch.empty()) s.pipeline.batch.name = f.batch;
  if (f.fast) s.acquire.as_fast_as_possible = true;
  daemon::validate(s, errors);
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"milltwind: live acquisition of a mill drive over Modbus, stored in SQLite, served over HTTP.\n"
               "Documentation: man milltwind; /usr/share/doc/milltwin/daemon.md and config.md (the package)."};
  Flags f;
  app.add_option("--config", f.config, "TOML settings file (keys: daemon.md, config.md)")
      ->check(CLI::ExistingFile);
  app.add_option("--source", f.source,
                 "modbus-tcp://HOST:PORT, modbus-rtu:///dev/ttyUSB0?baud=115200&parity=N&unit=1 or csv://FILE[,FILE]");
  app.add_option("--db", f.db, "SQLite database file (store.db)");
  app.add_option("--http", f.http, "HOST:PORT of the HTTP server, or 'off' (http.listen; default 127.0.0.1:8080)");
  app.add_option("--batch", f.batch, "batch name (batch.name)");
  app.add_flag("--as-fast-as-possible", f.fast, "csv:// sources: no real-time pacing");
  app.add_flag("--check-config", f.check_config, "validate the settings, name every bad key, and exit");
  app.set_version_flag("--version", std::string("milltwind ") + MILLTWIN_VERSION);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 1;
  }
  auto log = make_logger();

  std::vector<std::string> errors;
  daemon::DaemonSettings settings = settings_from(f, errors);
  if (!errors.empty()) {
    for (const auto& e : errors) std::fprintf(stderr, "milltwind: config error: %s\n", e.c_str());
    return 1;
  }
  if (f.check_config) {
    std::printf("milltwind: settings are valid (source %s, db %s, http %s)\n", settings.acquire.source.c_str(),
                settings.pipeline.store.db.c_str(), settings.http.c_str());
    return 0;
  }

  try {
    boost::asio::io_context io;
    daemon::Daemon d(settings, log);
    std::unique_ptr<daemon::HttpServer> http;
    if (settings.http != "off") http = std::make_unique<daemon::HttpServer>(io, settings.http, d);
    if (http && !daemon::listens_on_loopback_only(settings.http))
      log(4, "http: listening on " + settings.http + " beyond this machine (http.allow_remote); POST endpoints " +
                 (settings.http_token.empty() ? std::string("are refused (read-only: no http.token)")
                                              : std::string("need 'Authorization: Bearer <http.token>'")));
    d.start();
    log(6, "started: source " + settings.acquire.source + ", db " + settings.pipeline.store.db + ", batch " +
               settings.pipeline.batch.name + (http ? ", http " + settings.http : std::string(", no http")));
    notify("READY=1");

    auto shutdown = [&] {
      notify("STOPPING=1");
      if (http) http->close();
      d.stop();
      io.stop();
    };
    boost::asio::signal_set signals(io, SIGINT, SIGTERM, SIGHUP);
    std::function<void(const boost::system::error_code&, int)> on_signal = [&](const boost::system::error_code& ec,
                                                                               int sig) {
      if (ec) return;
      if (sig == SIGHUP) {
        if (f.config.empty()) {
          log(5, "SIGHUP: no --config file to reload");
        } else {
          notify("RELOADING=1");
          std::vector<std::string> errs;
          const auto n = settings_from(f, errs);
          if (!errs.empty()) {
            for (const auto& e : errs) log(3, "SIGHUP: config error, settings kept: " + e);
          } else {
            const auto r = d.reload(n);
            auto joined = [](const std::vector<std::string>& v) {
              std::string out;
              for (const auto& k : v) out += (out.empty() ? "" : ", ") + k;
              return out;
            };
            if (!r.restart.empty())
              log(4, "SIGHUP: " + joined(r.restart) + " changed; kept as running until a restart (milltwind applies "
                     "these at start only)");
            log(6, r.applied.empty() ? std::string("SIGHUP: settings reloaded; no key that applies live changed")
                                     : "SIGHUP: settings reloaded; applied " + joined(r.applied));
          }
          notify("READY=1");
        }
        signals.async_wait(on_signal);
        return;
      }
      log(6, std::string("signal ") + (sig == SIGTERM ? "SIGTERM" : "SIGINT") + ": flushing and stopping");
      shutdown();
    };
    signals.async_wait(on_signal);

    // A CSV source that ends stops the daemon; the systemd watchdog is fed from here,
    // but only while the acquisition thread shows progress (a poll, a missed slot or a
    // fault counted) within the longest quiet time a healthy one can have — a
    // reconnect backoff plus two timeouts — so a hung acquisition gets restarted.
    boost::asio::steady_timer tick(io);
    const auto& acq = d.settings().acquire;
    const auto stall_after = std::chrono::duration<double>(acq.reconnect_max_s + 2 * acq.timeout_s + 1.0);
    std::uint64_t last_progress = 0;
    auto last_progress_at = std::chrono::steady_clock::now();
    bool stall_logged = false;
    std::function<void(const boost::system::error_code&)> on_tick = [&](const boost::system::error_code& ec) {
      if (ec) return;
      if (d.source_ended()) {
        log(6, "source ended: flushing and stopping");
        shutdown();
        return;
      }
      const auto st = d.snapshot().acquire;
      const std::uint64_t progress = st.polls + st.missed_polls + st.faults;
      const auto now = std::chrono::steady_clock::now();
      if (progress != last_progress) {
        last_progress = progress;
        last_progress_at = now;
        if (stall_logged) log(5, "acquire: making progress again");
        stall_logged = false;
      }
      if (now - last_progress_at <= stall_after) {
        notify("WATCHDOG=1");
      } else if (!stall_logged) {
        log(3, "acquire: no progress for " + std::to_string(stall_after.count()) +
                   " s: not feeding the systemd watchdog");
        stall_logged = true;
      }
      tick.expires_after(std::chrono::milliseconds(200));
      tick.async_wait(on_tick);
    };
    tick.expires_after(std::chrono::milliseconds(200));
    tick.async_wait(on_tick);

    io.run();
    d.stop();
    if (const auto lost = d.unwritten_at_stop()) {
      log(2, "exit status 1: " + std::to_string(lost) + " samples could not be written (see above)");
      return 1;
    }
    return 0;
  } catch (const std::exception& e) {
    log(3, std::string("fatal: ") + e.what());
    return 1;
  }
}
