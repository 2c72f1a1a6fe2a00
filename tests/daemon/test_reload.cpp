// One writer per database file whatever its name (a symlink, a hard link), and SIGHUP:
// every changed key applied or named as needing a restart; a config that is not a
// regular file, or is empty, refused with the running settings kept
// (docs/daemon.md "Faults and what the daemon does", "SIGHUP"). Real processes on
// loopback ports against `milltwin simulate`.
#include <sys/stat.h>

#include <cstdio>

#include "harness.hpp"

using namespace harness;
using namespace std::chrono_literals;

namespace {

class ReloadTest : public DaemonHarness {
 protected:
  std::unique_ptr<Proc> daemon_via(const fs::path& db, const std::string& log_name) {
    return std::make_unique<Proc>(
        std::vector<std::string>{kBin + "milltwind", "--config", (dir_ / "milltwind.toml").string(), "--source",
                                 "modbus-tcp://127.0.0.1:" + std::to_string(modbus_port_), "--db", db.string(),
                                 "--http", "127.0.0.1:" + std::to_string(free_port())},
        dir_ / log_name);
  }
  int post(const std::string& path, const std::string& token) {
    const std::string out = run("curl -s -m 5 -o /dev/null -w '%{http_code}' -X POST -H 'Authorization: Bearer " +
                                token + "' 'http://127.0.0.1:" + std::to_string(http_port_) + path + "'");
    return std::atoi(out.c_str());
  }
  // Sends SIGHUP and waits for the reload's answer in the log (after `from` bytes).
  std::string hup(Proc& d, std::size_t from) {
    d.signal(SIGHUP);
    std::string tail;
    eventually([&] {
      const std::string log = read_file(dir_ / "milltwind.log");
      tail = log.size() > from ? log.substr(from) : "";
      return tail.find("SIGHUP: settings reloaded") != std::string::npos ||
             tail.find("SIGHUP: config error") != std::string::npos;
    }, 10s);
    return tail;
  }
  std::size_t log_size() { return read_file(dir_ / "milltwind.log").size(); }
  const std::string base_ = "[batch]\nname = \"live\"\npowder_mass_g = 50\n[dose]\nreference_Wh_per_g = 0.5\n"
                            "[source]\nreconnect_max_s = 0.4\n[stream]\nflush_every_s = 0.05\n";
};

double reference_dose(const std::string& latest_json) {
  const auto j = nlohmann::json::parse(latest_json, nullptr, false);
  if (j.is_discarded() || !j["dose"]["reference_Wh_per_g"].is_number()) return NAN;
  return j["dose"]["reference_Wh_per_g"].get<double>();
}

}  // namespace

// Through a symlink the second daemon finds the lock on the file itself.
TEST_F(ReloadTest, ASecondDaemonThroughASymlinkIsRefused) {
  auto sim = simulator();
  auto d = daemon();
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_samples_committed_total") > 100; }))
      << read_file(dir_ / "milltwind.log");
  fs::create_symlink(db_, dir_ / "alias.db");
  auto second = daemon_via(dir_ / "alias.db", "second.log");
  EXPECT_EQ(second->wait(20s), 1);
  const std::string log = read_file(dir_ / "second.log");
  EXPECT_NE(log.find("another milltwind (pid " + std::to_string(d->pid())), std::string::npos) << log;
  EXPECT_NE(log.find("holds the lock on the file itself"), std::string::npos) << log;
  d->signal(SIGTERM);
  EXPECT_EQ(d->wait(20s), 0);
  EXPECT_EQ(query(db_, "PRAGMA integrity_check"), 1.0);
}

// A database with a second hard link is refused, by either name, while the first daemon
// runs and after it stopped; the file is left as it was.
TEST_F(ReloadTest, ADatabaseWithAHardLinkIsRefused) {
  auto sim = simulator();
  auto d = daemon();
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_samples_committed_total") > 100; }))
      << read_file(dir_ / "milltwind.log");
  ASSERT_EQ(::link(db_.c_str(), (dir_ / "other-name.db").c_str()), 0);
  auto second = daemon_via(dir_ / "other-name.db", "second.log");
  EXPECT_EQ(second->wait(20s), 1);
  d->signal(SIGTERM);
  EXPECT_EQ(d->wait(20s), 0);
  const double rows = query(db_, "SELECT count(*) FROM stream_samples");
  auto third = daemon_via(db_, "third.log");
  EXPECT_EQ(third->wait(20s), 1);
  for (const char* name : {"second.log", "third.log"}) {
    const std::string log = read_file(dir_ / name);
    EXPECT_NE(log.find("the database file has 2 hard links"), std::string::npos) << name << ": " << log;
  }
  EXPECT_EQ(query(db_, "SELECT count(*) FROM stream_samples"), rows);
  fs::remove(dir_ / "other-name.db");  // one name again: it starts
  auto fourth = daemon_via(db_, "fourth.log");
  EXPECT_EQ(fourth->wait(3s), -1) << read_file(dir_ / "fourth.log");
}

// SIGHUP with a new token and a new register scale: the old token is refused at once,
// the new one works, the next samples carry the new scale; a key that needs a restart
// is named and keeps its running value.
TEST_F(ReloadTest, SighupAppliesTheNewTokenAndNamesKeysThatNeedARestart) {
  auto sim = simulator();
  const std::string t1 = "first-token-0123456789", t2 = "second-token-0123456789";
  auto d = daemon("[http]\ntoken = \"" + t1 + "\"\n");
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_samples_total") > 50; }))
      << read_file(dir_ / "milltwind.log");
  EXPECT_EQ(post("/api/dose?powder_mass_g=50", t1), 200);
  EXPECT_EQ(post("/api/dose?powder_mass_g=50", t2), 401);
  std::ofstream(dir_ / "milltwind.toml") << base_ << "[http]\ntoken = \"" << t2 << "\"\n"
                                         << "[registers.rpm]\naddress = 40\n[source]\n";
  // (a second [source] table is a TOML error: the reload must refuse it and keep t1)
  std::string tail = hup(*d, log_size());
  EXPECT_NE(tail.find("SIGHUP: config error, settings kept"), std::string::npos) << tail;
  EXPECT_EQ(post("/api/dose?powder_mass_g=50", t1), 200);
  std::ofstream(dir_ / "milltwind.toml") << "[batch]\nname = \"live\"\npowder_mass_g = 50\n[dose]\n"
                                         << "reference_Wh_per_g = 0.7\n[source]\nreconnect_max_s = 0.4\n"
                                         << "min_rate_fraction = 0.25\ntimeout_s = 0.7\n[stream]\nflush_every_s = 0.05\n"
                                         << "[http]\ntoken = \"" << t2 << "\"\n[registers.rpm]\nscale = 2\n";
  tail = hup(*d, log_size());
  EXPECT_NE(tail.find("SIGHUP: settings reloaded; applied dose.reference_Wh_per_g, http.token, "
                      "registers.rpm.scale, source.min_rate_fraction"),
            std::string::npos)
      << tail;
  EXPECT_NE(tail.find("SIGHUP: source.timeout_s changed; kept as running until a restart"), std::string::npos)
      << tail;
  // The simulator's ~400 rpm, scaled by 2 from the next poll on.
  EXPECT_TRUE(eventually([&] {
    const auto j = nlohmann::json::parse(http("/api/latest"), nullptr, false);
    return !j.is_discarded() && j["last_sample"].is_object() && j["last_sample"]["rpm"].get<double>() > 700;
  }, 10s)) << http("/api/latest");
  EXPECT_EQ(post("/api/dose?powder_mass_g=50", t1), 401);
  EXPECT_EQ(post("/api/dose?powder_mass_g=50", t2), 200);
  EXPECT_EQ(reference_dose(http("/api/latest")), 0.7);
  // Samples go on under the new map.
  const double before = metric_now("milltwin_samples_total");
  EXPECT_TRUE(eventually([&] { return metric_now("milltwin_samples_total") > before + 50; }));
  // The same file again: the restart key is named again (it still differs from what runs).
  tail = hup(*d, log_size());
  EXPECT_NE(tail.find("SIGHUP: source.timeout_s changed"), std::string::npos) << tail;
  EXPECT_NE(tail.find("no key that applies live changed"), std::string::npos) << tail;
  d->signal(SIGTERM);
  EXPECT_EQ(d->wait(20s), 0);
}

// An empty config, a FIFO and a device in place of the config: refused at SIGHUP with
// the running settings kept (the reference dose stays), and by --check-config at once.
TEST_F(ReloadTest, AnEmptyOrNonRegularConfigIsRefusedAndTheRunningSettingsKept) {
  auto sim = simulator();
  auto d = daemon();
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_samples_total") > 50; }))
      << read_file(dir_ / "milltwind.log");
  EXPECT_EQ(reference_dose(http("/api/latest")), 0.5);
  const fs::path cfg = dir_ / "milltwind.toml";
  std::ofstream(cfg, std::ios::trunc) << "";
  std::string tail = hup(*d, log_size());
  EXPECT_NE(tail.find("SIGHUP: config error, settings kept: " + cfg.string() +
                      ": the config file holds no settings (empty or only comments)"),
            std::string::npos)
      << tail;
  std::ofstream(cfg, std::ios::trunc) << "# only a comment\n";
  tail = hup(*d, log_size());
  EXPECT_NE(tail.find("holds no settings"), std::string::npos) << tail;
  EXPECT_EQ(reference_dose(http("/api/latest")), 0.5);
  fs::remove(cfg);
  ASSERT_EQ(::mkfifo(cfg.c_str(), 0644), 0);
  tail = hup(*d, log_size());
  EXPECT_NE(tail.find(cfg.string() + ": not a regular file (a FIFO)"), std::string::npos) << tail;
  int code = 0;
  http("/healthz", "GET", &code);  // still serving
  EXPECT_EQ(code, 200);
  EXPECT_EQ(reference_dose(http("/api/latest")), 0.5);
  d->signal(SIGTERM);
  EXPECT_EQ(d->wait(20s), 0);  // not stuck in a reader of the FIFO
  for (const std::string& path : {std::string("/dev/zero"), cfg.string()}) {
    int st = 0;
    const auto t0 = std::chrono::steady_clock::now();
    const std::string out = run(kBin + "milltwind --check-config --config " + path + " 2>&1", &st);
    EXPECT_LT(std::chrono::steady_clock::now() - t0, 5s);
    EXPECT_NE(st, 0) << out;
    EXPECT_NE(out.find("milltwind: config error: " + path + ": not a regular file"), std::string::npos) << out;
    EXPECT_EQ(out.find("bad_alloc"), std::string::npos) << out;
  }
  std::ofstream(dir_ / "empty.toml") << "\n";
  int st = 0;
  const std::string out = run(kBin + "milltwind --check-config --config " + (dir_ / "empty.toml").string() + " 2>&1", &st);
  EXPECT_NE(st, 0) << out;
  EXPECT_NE(out.find("holds no settings"), std::string::npos) << out;
}
