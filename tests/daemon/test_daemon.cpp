// milltwind against `milltwin simulate`, both real processes on loopback ports.
// No timing assertions: waits are bounded polls of observable state.
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <signal.h>
#include <sqlite3.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <regex>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "milltwin/daemon/daemon.hpp"
#include "milltwin/daemon/http.hpp"
#include "milltwin/daemon/settings.hpp"
#include "milltwin/pipeline/analyse.hpp"
#include "milltwin/store/store.hpp"
#include "milltwin/twin/twin.hpp"

#include "harness.hpp"

namespace fs = std::filesystem;
using namespace std::chrono_literals;

namespace {

using namespace harness;
class DaemonTest : public DaemonHarness {};

}  // namespace

// Samples arrive; a live burst's indicators equal replaying the CSV within what
// timing allows (the simulator's clock and the daemon's are not locked: a poll may
// see a sample twice or miss one); the HTTP endpoints answer; SIGTERM commits all.
TEST_F(DaemonTest, LiveBurstMatchesReplayHttpAnswersAndSigtermCommitsEverything) {
  auto sim = simulator();
  auto d = daemon("[bursts]\nduration_s = 3\n");
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_bursts_stored_total") >= 1; })) << read_file(dir_ / "milltwind.log");

  int code = 0;
  EXPECT_EQ(http("/healthz", "GET", &code), "ok\n");
  EXPECT_EQ(code, 200);
  const std::string metrics = http("/metrics");
  EXPECT_GT(metric(metrics, "milltwin_samples_total"), 0);
  EXPECT_EQ(metric(metrics, "milltwin_up"), 1);
  EXPECT_NE(metrics.find("# TYPE milltwin_poll_jitter_p99_seconds gauge"), std::string::npos);
  const auto latest = nlohmann::json::parse(http("/api/latest"));
  EXPECT_TRUE(latest["rolling"].is_object());
  EXPECT_GT(latest["dose"]["dose_Wh_per_g"].get<double>(), 0);
  EXPECT_GT(latest["dose"]["time_left_s"].get<double>(), 0);
  ASSERT_TRUE(latest["last_burst"].is_object());
  http("/api/bursts", "POST", &code);
  EXPECT_EQ(code, 202);
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_bursts_stored_total") >= 2; }));
  const auto list = nlohmann::json::parse(http("/api/bursts"));
  ASSERT_GE(list.size(), 2u);
  http("/nowhere", "GET", &code);
  EXPECT_EQ(code, 404);

  // The replay of the same file, through the same analysis.
  const auto burst = milltwin::replay::read_csv_burst(kCsv);
  milltwin::signal::PeriodFinder finder;
  const auto ref = milltwin::pipeline::analyse_burst(burst, milltwin::pipeline::SignalSettings{}, finder).indicators;
  const auto& live = latest["last_burst"];
  const auto& ind = live["indicators"];
  // Means over 3 s of a stationary 10 s burst: within 1 %; standard deviations within 10 %.
  EXPECT_NEAR(ind["rpm"]["mean"].get<double>(), ref.rpm.mean, 0.01 * ref.rpm.mean);
  EXPECT_NEAR(ind["torque_Nm"]["mean"].get<double>(), ref.torque_Nm.mean, 0.01 * ref.torque_Nm.mean);
  EXPECT_NEAR(ind["power_W"]["mean"].get<double>(), ref.power_W.mean, 0.01 * ref.power_W.mean);
  EXPECT_NEAR(ind["rpm"]["std"].get<double>(), ref.rpm.std, 0.1 * ref.rpm.std);
  EXPECT_NEAR(ind["power_W"]["std"].get<double>(), ref.power_W.std, 0.1 * ref.power_W.std);
  EXPECT_NEAR(live["law"]["slope_Nm_per_rpm"].get<double>(), ref.law.slope_Nm_per_rpm,
              0.1 * std::abs(ref.law.slope_Nm_per_rpm));
  EXPECT_TRUE(live["law"]["period_matches_revolution"].get<bool>());

  d->signal(SIGTERM);
  EXPECT_EQ(d->wait(20s), 0);
  const std::string log = read_file(dir_ / "milltwind.log");
  const auto at = log.find("writer: flushed; ");
  ASSERT_NE(at, std::string::npos) << log;
  const long committed = std::stol(log.substr(at + 17));
  EXPECT_GT(committed, 0);
  EXPECT_EQ(query(db_, "SELECT count(*) FROM stream_samples"), static_cast<double>(committed));
  EXPECT_EQ(query(db_, "PRAGMA integrity_check"), 1.0);
  EXPECT_GE(query(db_, "SELECT count(*) FROM bursts"), static_cast<double>(list.size()));
}

// The peer killed and restarted mid-run: the daemon counts one fault episode,
// reconnects, stores the outage as a gap, and samples flow again.
TEST_F(DaemonTest, SimulatorKilledAndRestartedIsAFaultEpisodeAndAReconnect) {
  auto sim = simulator();
  auto d = daemon();
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_samples_total") > 200; })) << read_file(dir_ / "milltwind.log");
  sim.reset();  // SIGKILL
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_up") == 0; }));
  std::this_thread::sleep_for(500ms);
  sim = simulator();
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_reconnects_total") >= 1 && metric_now("milltwin_up") == 1; }))
      << read_file(dir_ / "milltwind.log");
  const double before = metric_now("milltwin_samples_total");
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_samples_total") > before + 100; }));
  const std::string m = http("/metrics");
  EXPECT_GE(metric(m, "milltwin_fault_episodes_total"), 1);
  EXPECT_GE(metric(m, "milltwin_faults_total"), 1);
  d->signal(SIGTERM);
  EXPECT_EQ(d->wait(20s), 0);
  EXPECT_GE(query(db_, "SELECT count(*) FROM stream_gaps WHERE reason = 'fault'"), 1);
  const std::string log = read_file(dir_ / "milltwind.log");
  EXPECT_NE(log.find("acquire: fault:"), std::string::npos) << log;
  EXPECT_NE(log.find("acquire: recovered"), std::string::npos) << log;
}

// The batch's reference dose and powder mass can be set over HTTP while running.
TEST_F(DaemonTest, DoseReferenceAndPowderMassAreSetOverHttp) {
  auto sim = simulator();
  auto d = daemon();
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_samples_total") > 100; })) << read_file(dir_ / "milltwind.log");
  int code = 0;
  const auto body = http("/api/dose?reference_Wh_per_g=2&powder_mass_g=25", "POST", &code);
  ASSERT_EQ(code, 200) << body;
  const auto j = nlohmann::json::parse(body);
  EXPECT_EQ(j["dose"]["reference_Wh_per_g"].get<double>(), 2.0);
  EXPECT_EQ(j["dose"]["powder_mass_g"].get<double>(), 25.0);
  ASSERT_TRUE(eventually([&] {
    const auto l = nlohmann::json::parse(http("/api/latest"));
    return l["dose"]["progress"].is_number() &&
           std::abs(l["dose"]["progress"].get<double>() - l["dose"]["dose_Wh_per_g"].get<double>() / 2.0) < 1e-9;
  }));
  http("/api/dose?reference_Wh_per_g=-1", "POST", &code);
  EXPECT_EQ(code, 400);
  http("/api/dose?colour=blue", "POST", &code);
  EXPECT_EQ(code, 400);
  http("/api/dose", "POST", &code);
  EXPECT_EQ(code, 400);
  EXPECT_EQ(nlohmann::json::parse(http("/api/latest"))["dose"]["reference_Wh_per_g"].get<double>(), 2.0);
  d->signal(SIGTERM);
  EXPECT_EQ(d->wait(20s), 0);
}

// kill -9 of the daemon while it writes: the database is intact and holds every
// sample the daemon had reported committed.
TEST_F(DaemonTest, Kill9LeavesAnIntactDatabaseWithEveryCommittedSample) {
  auto sim = simulator();
  auto d = daemon();
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_samples_committed_total") > 1000; }))
      << read_file(dir_ / "milltwind.log");
  const double committed = metric_now("milltwin_samples_committed_total");
  d->signal(SIGKILL);
  EXPECT_EQ(d->wait(10s), 128 + SIGKILL);
  EXPECT_EQ(query(db_, "PRAGMA integrity_check"), 1.0);
  EXPECT_GE(query(db_, "SELECT count(*) FROM stream_samples"), committed);
}

// Disk full: the database on a small tmpfs that fills up. Failed commits are kept
// and retried; /healthz is unhealthy while they fail; once space returns everything
// acquired meanwhile is stored, and the bursts that could not be stored are cut again
// from the stored stream.
namespace {
struct SmallDisk {
  fs::path mnt;
  bool mounted = false;
  explicit SmallDisk(const fs::path& dir) : mnt(dir / "small") {
    fs::create_directories(mnt);
    mounted = std::system(("mount -t tmpfs -o size=3m tmpfs " + mnt.string() + " 2>/dev/null").c_str()) == 0;
    // Leave ~300 kB: a few seconds of samples at 47 B each.
    if (mounted) std::system(("dd if=/dev/zero of=" + (mnt / "filler").string() + " bs=100k count=27 2>/dev/null").c_str());
  }
  ~SmallDisk() {
    if (mounted) std::system(("umount -l " + mnt.string()).c_str());
  }
};
// "writer: ...; C samples committed, D dropped"
std::pair<double, double> committed_dropped(const std::string& log) {
  const auto at = log.find(" samples committed, ");
  if (at == std::string::npos) return {NAN, NAN};
  const auto from = log.rfind("; ", at) + 2;
  return {std::stod(log.substr(from)), std::stod(log.substr(at + std::string(" samples committed, ").size()))};
}
}  // namespace

TEST_F(DaemonTest, DiskFullKeepsSamplesAndWritesThemWhenSpaceReturns) {
  SmallDisk disk(dir_);
  if (!disk.mounted) GTEST_SKIP() << "cannot mount a tmpfs here (needs root)";
  db_ = disk.mnt / "live.db";
  auto sim = simulator();
  // A burst every 1.2 s: some fall due while commits fail.
  auto d = daemon("[bursts]\nduration_s = 0.5\nevery_min = 0.02\n");
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_writer_errors_total") >= 1; }, 60s))
      << read_file(dir_ / "milltwind.log");
  // Failing commits are unhealthy within a few flush intervals, and say why.
  int code = 0;
  std::string body;
  EXPECT_TRUE(eventually([&] {
    body = http("/healthz", "GET", &code);
    return code == 503 && body.find("writer: ") != std::string::npos;
  }, 5s)) << code << " " << body;
  EXPECT_NE(body.find("commits in a row failed"), std::string::npos) << body;
  EXPECT_EQ(metric_now("milltwin_writer_failing"), 1);
  EXPECT_GT(metric_now("milltwin_writer_failing_seconds"), 0);
  EXPECT_EQ(metric_now("milltwin_healthy"), 0);
  // Commits fail for 3 s: two or three bursts fall due meanwhile.
  ASSERT_TRUE(eventually([&] {
    return metric_now("milltwin_bursts_failed_total") >= 1 && metric_now("milltwin_writer_failing_seconds") >= 3;
  }, 30s)) << read_file(dir_ / "milltwind.log");
  const double queued_while_failing = metric_now("milltwin_samples_total") - metric_now("milltwin_samples_committed_total");
  fs::remove(disk.mnt / "filler");  // space returns
  ASSERT_TRUE(eventually([&] {
    return metric_now("milltwin_writer_failing") == 0 && metric_now("milltwin_queue_depth") < 500;
  }, 30s));
  EXPECT_TRUE(eventually([&] {
    http("/healthz", "GET", &code);
    return code == 200;
  }, 10s));
  // Every burst that failed was cut again from the stream and stored.
  EXPECT_TRUE(eventually([&] {
    return metric_now("milltwin_bursts_recut_total") == metric_now("milltwin_bursts_failed_total");
  }, 10s)) << read_file(dir_ / "milltwind.log");
  const double recut = metric_now("milltwin_bursts_recut_total");
  EXPECT_GE(recut, 1);
  std::fprintf(stderr, "disk full for 3 s: %.0f samples waiting, %.0f bursts failed and were cut again\n",
               queued_while_failing, recut);
  sim.reset();
  d->signal(SIGTERM);
  EXPECT_EQ(d->wait(20s), 0);
  const std::string log = read_file(dir_ / "milltwind.log");
  EXPECT_NE(log.find("retried at each flush"), std::string::npos) << log;
  EXPECT_NE(log.find("writer: writing again"), std::string::npos) << log;
  EXPECT_NE(log.find("cut again from the stored stream once writing works"), std::string::npos) << log;
  const auto [committed, dropped] = committed_dropped(log);
  EXPECT_EQ(query(db_, "PRAGMA integrity_check"), 1.0);
  EXPECT_EQ(query(db_, "SELECT count(*) FROM stream_samples"), committed);
  // Nothing was lost to the failed commits: no write_failed gap, no drops.
  EXPECT_EQ(query(db_, "SELECT count(*) FROM stream_gaps WHERE reason = 'write_failed'"), 0);
  EXPECT_EQ(dropped, 0) << log;
  // The bursts cut again are in the store, each of the samples stored for its window.
  EXPECT_GE(query(db_, "SELECT count(*) FROM bursts"), recut);
}

// SIGTERM while the disk is still full: the writer retries for stream.stop_retry_s, then
// counts what it could not write as dropped and exits 1; acquired = committed + dropped.
TEST_F(DaemonTest, StopWhileTheDiskIsFullCountsTheUnwrittenSamplesAndExitsOne) {
  SmallDisk disk(dir_);
  if (!disk.mounted) GTEST_SKIP() << "cannot mount a tmpfs here (needs root)";
  db_ = disk.mnt / "live.db";
  auto sim = simulator();
  auto d = daemon("stop_retry_s = 1.5\n");  // [stream] is the harness's last table
  // Commits fail for 2 s before the stop: ~2000 samples wait.
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_writer_failing_seconds") >= 2; }, 60s))
      << read_file(dir_ / "milltwind.log");
  const double depth_before_stop = metric_now("milltwin_samples_committed_total");
  const auto t0 = std::chrono::steady_clock::now();
  d->signal(SIGTERM);
  EXPECT_EQ(d->wait(20s), 1);
  const double stop_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_GE(stop_s, 1.5);  // it tried for stream.stop_retry_s
  const std::string log = read_file(dir_ / "milltwind.log");
  EXPECT_NE(log.find("retrying for up to 1.5"), std::string::npos) << log;
  EXPECT_NE(log.find("could not be written before stopping, counted as dropped"), std::string::npos) << log;
  EXPECT_NE(log.find("writer: stopped with samples lost; "), std::string::npos) << log;
  EXPECT_NE(log.find("exit status 1: "), std::string::npos) << log;
  EXPECT_EQ(log.find("flushed;"), std::string::npos) << log;
  static const std::regex acquired_re(R"(acquire: stopped: \d+ polls, (\d+) samples)");
  std::smatch m;
  ASSERT_TRUE(std::regex_search(log, m, acquired_re)) << log;
  const double acquired = std::stod(m[1]);
  const auto [committed, dropped] = committed_dropped(log);
  std::fprintf(stderr, "disk full at stop: %.0f acquired, %.0f committed, %.0f dropped (%.2f s to stop)\n", acquired,
               committed, dropped, stop_s);
  EXPECT_GT(dropped, 0);
  EXPECT_GE(committed, depth_before_stop);
  EXPECT_EQ(committed + dropped, acquired) << log;
  EXPECT_EQ(query(db_, "SELECT count(*) FROM stream_samples"), committed);
  EXPECT_EQ(query(db_, "PRAGMA integrity_check"), 1.0);
}

// Wire compatibility with a client nobody here wrote: mbpoll (Debian) reads the
// simulator's default map (float32, big-endian words, holding registers 0..5).
TEST_F(DaemonTest, MbpollReadsTheSimulator) {
  if (!fs::exists("/usr/bin/mbpoll")) GTEST_SKIP() << "mbpoll is not installed (apt-get install mbpoll)";
  auto sim = simulator();
  std::string out;
  ASSERT_TRUE(eventually([&] {
    int st = 0;
    out = run("/usr/bin/mbpoll -m tcp -p " + std::to_string(modbus_port_) +
                  " -0 -r 0 -c 3 -t 4:float -B -1 -o 1 127.0.0.1 2>&1",
              &st);
    return st == 0 && out.find("[4]:") != std::string::npos;
  }, 10s)) << out;
  auto value = [&](const std::string& tag) { return std::stod(out.substr(out.find(tag) + tag.size())); };
  EXPECT_NEAR(value("[0]:"), 400, 20);   // rpm
  EXPECT_NEAR(value("[2]:"), 3.8, 2.5);  // torque, N·m
  EXPECT_NEAR(value("[4]:"), 160, 110);  // power, W
}

// Modbus RTU end to end over a pty pair (socat): the simulator as the RTU slave on
// one end, the daemon as master on the other. A pty does not pace bytes at the baud
// rate, so this checks framing, CRC, unit addressing and the line-rate warning, not
// timing.
TEST_F(DaemonTest, RtuOverAPtyPairDeliversSamplesAndWarnsAboutTheLineRate) {
  if (!fs::exists("/usr/bin/socat")) GTEST_SKIP() << "socat is not installed (scripts/deps.sh installs it)";
  const std::string a = (dir_ / "pty-a").string(), b = (dir_ / "pty-b").string();
  Proc pair({"/usr/bin/socat", "pty,raw,echo=0,link=" + a, "pty,raw,echo=0,link=" + b}, dir_ / "socat.log");
  ASSERT_TRUE(eventually([&] { return fs::exists(a) && fs::exists(b); }, 10s)) << read_file(dir_ / "socat.log");
  Proc sim({kBin + "milltwin", "simulate", "--modbus-rtu", a + "?baud=115200&unit=7", "--from", kCsv}, dir_ / "simulate.log");
  std::ofstream(dir_ / "milltwind.toml") << "[stream]\nflush_every_s = 0.05\n";
  Proc d({kBin + "milltwind", "--config", (dir_ / "milltwind.toml").string(), "--source",
          "modbus-rtu://" + b + "?baud=115200&unit=7", "--db", db_.string(), "--http",
          "127.0.0.1:" + std::to_string(http_port_)},
         dir_ / "milltwind.log");
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_samples_total") > 200; })) << read_file(dir_ / "milltwind.log");
  const auto j = nlohmann::json::parse(http("/api/latest"));
  EXPECT_NEAR(j["last_sample"]["rpm"].get<double>(), 400, 20);
  d.signal(SIGTERM);
  EXPECT_EQ(d.wait(20s), 0);
  const std::string log = read_file(dir_ / "milltwind.log");
  EXPECT_NE(log.find("is below what the line allows (25 bytes per poll at 115200 baud"), std::string::npos) << log;
  EXPECT_GT(query(db_, "SELECT count(*) FROM stream_samples"), 200);
}

// Peers nobody here wrote: Debian's pymodbus serving the default map, answering
// normally, late, or with exception responses (tests/daemon/pymodbus_peer.py).
class PymodbusPeerTest : public DaemonTest {
 protected:
  void SetUp() override {
    DaemonTest::SetUp();
    if (std::system("/usr/bin/python3 -c 'import pymodbus.server' >/dev/null 2>&1") != 0)
      GTEST_SKIP() << "python3-pymodbus is not installed (scripts/deps.sh installs it)";
  }
  // Starts the peer and waits until it accepts connections, so the daemon's
  // first connect is not a fault of the test's making.
  std::unique_ptr<Proc> peer(const std::string& mode) {
    auto p = std::make_unique<Proc>(
        std::vector<std::string>{"/usr/bin/python3", std::string(MILLTWIN_SOURCE_DIR) + "/tests/daemon/pymodbus_peer.py",
                                 std::to_string(modbus_port_), mode},
        dir_ / "peer.log");
    const bool listening = eventually([&] { return accepts_on_loopback(modbus_port_); }, 20s);
    EXPECT_TRUE(listening) << read_file(dir_ / "peer.log");
    return p;
  }
  nlohmann::json latest() {
    try {
      return nlohmann::json::parse(http("/api/latest"));
    } catch (const std::exception&) {
      return {};
    }
  }
};

TEST_F(PymodbusPeerTest, DaemonReadsThePeersRegisters) {
  auto p = peer("normal");
  auto d = daemon();
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_samples_total") > 200; })) << read_file(dir_ / "milltwind.log");
  const auto j = latest();
  ASSERT_TRUE(j.contains("last_sample")) << j.dump();
  // float32 values decode exactly: 400, 4 and 167.5 are representable.
  EXPECT_EQ(j["last_sample"]["rpm"].get<double>(), 400.0);
  EXPECT_EQ(j["last_sample"]["torque_Nm"].get<double>(), 4.0);
  EXPECT_EQ(j["last_sample"]["power_W"].get<double>(), 167.5);
  d->signal(SIGTERM);
  EXPECT_EQ(d->wait(20s), 0);
  EXPECT_GT(query(db_, "SELECT count(*) FROM stream_samples WHERE rpm = 400 AND torque_Nm = 4"), 200);
}

TEST_F(PymodbusPeerTest, SlowPeerGivesMissedPollsAndGapsNotFaultsOrInventedSamples) {
  auto p = peer("slow");  // 50 ms per answer: within the 200 ms timeout, far beyond the 1 ms period
  auto d = daemon();
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_samples_total") > 20; })) << read_file(dir_ / "milltwind.log");
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_missed_polls_total") > 500; }));
  EXPECT_EQ(metric_now("milltwin_faults_total"), 0);
  EXPECT_EQ(metric_now("milltwin_up"), 1);
  d->signal(SIGTERM);
  EXPECT_EQ(d->wait(20s), 0);
  // Each stored sample is one answer; what the slow answers could not give is a gap.
  const double samples = query(db_, "SELECT count(*) FROM stream_samples");
  const double missing = query(db_, "SELECT sum(missing_samples) FROM stream_gaps WHERE reason = 'missed'");
  EXPECT_GT(samples, 20);
  EXPECT_GT(missing, 10 * samples);
}

TEST_F(PymodbusPeerTest, AnswersPastTheTimeoutAreFaultsAndTheDaemonKeepsGoing) {
  auto p = peer("timeout");  // 500 ms per answer; the daemon gives up after 200 ms
  auto d = daemon();
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_faults_total") >= 3; })) << read_file(dir_ / "milltwind.log");
  EXPECT_GE(metric_now("milltwin_reconnects_total") + metric_now("milltwin_fault_episodes_total"), 1);
  d->signal(SIGTERM);
  EXPECT_EQ(d->wait(20s), 0);  // still alive and answering signals
  EXPECT_EQ(query(db_, "PRAGMA integrity_check"), 1.0);
}

TEST_F(PymodbusPeerTest, ExceptionResponsesAreCountedAndLoggedOncePerEpisode) {
  auto p = peer("exception");
  auto d = daemon();
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_modbus_exceptions_total") >= 3; }))
      << read_file(dir_ / "milltwind.log");
  EXPECT_EQ(metric_now("milltwin_samples_total"), 0);  // no answer, no sample
  d->signal(SIGTERM);
  EXPECT_EQ(d->wait(20s), 0);
  const std::string log = read_file(dir_ / "milltwind.log");
  std::size_t faults = 0;
  for (auto pos = log.find("acquire: fault:"); pos != std::string::npos; pos = log.find("acquire: fault:", pos + 1)) ++faults;
  EXPECT_EQ(faults, 1u) << log;
  EXPECT_EQ(query(db_, "SELECT count(*) FROM stream_samples"), 0);
}

TEST_F(DaemonTest, CheckConfigNamesEveryBadKey) {
  std::ofstream(dir_ / "bad.toml") << "[source]\nperiod_s = -1\nurl = \"http://x\"\n"
                                   << "[registers.rpm]\ntype = \"float16\"\n"
                                   << "[signal]\nrolling_window = 2\n"
                                   << "[bursts]\nevery_hours = 1\n";
  int st = 0;
  const std::string out =
      run(kBin + "milltwind --check-config --config " + (dir_ / "bad.toml").string() + " 2>&1", &st);
  EXPECT_EQ(st, 1);
  const std::string f = (dir_ / "bad.toml").string();
  // one style for the pipeline's sections and the daemon's own: "FILE:LINE: key what"
  for (const std::string& want : {f + ":2: source.period_s must be in [1e-05, 60], got -1",
                                  f + ":5: registers.rpm.type must be one of int16, uint16, int32, uint32, float32, int64, uint64, float64, got \"float16\"",
                                  f + ":7: signal.rolling_window is an unknown key", f + ":9: bursts.every_hours is an unknown key",
                                  std::string("source.url (--source): http://x: unknown source")})
    EXPECT_NE(out.find(want), std::string::npos) << want << "\n" << out;
  EXPECT_EQ(out.find("key '"), std::string::npos) << out;
  std::ofstream(dir_ / "good.toml") << "[registers.torque_Nm]\naddress = 10\ntype = \"int16\"\nscale = 0.01\n";
  run(kBin + "milltwind --check-config --config " + (dir_ / "good.toml").string() + " 2>&1", &st);
  EXPECT_EQ(st, 0);
}

// Twin coupling: a short burst at start is handed to a small responsive-attritor twin;
// the comparison lands in twin_comparisons and in /api/latest and /metrics, with the contact
// models and coefficients it ran with (schema v9).
TEST_F(DaemonTest, TwinComparisonIsStoredAndShown) {
  const std::string mill = std::string(MILLTWIN_SOURCE_DIR) + "/configs/mills/attritor-responsive-400rpm.toml";
  const std::vector<std::string> sets = {"balls.count=30", "run.spinup_s=0.01", "run.window_s=0.01", "fill.height_mm=100",
                                         "fill.settle_min_s=0.05"};
  std::string set_toml;
  for (const auto& kv : sets) set_toml += (set_toml.empty() ? "\"" : ", \"") + kv + "\"";
  auto sim = simulator();
  auto d = daemon("[bursts]\nduration_s = 2\nat_start = true\n[twin]\nconfig = \"" + mill + "\"\nset = [" + set_toml +
                  "]\ntolerance = 0.25\n");
#if defined(__SANITIZE_ADDRESS__)
  const auto limit = 180s;
#else
  const auto limit = 60s;
#endif
  const bool stored =
      eventually([&] { return query(db_, "SELECT count(*) FROM twin_comparisons") >= 1; }, limit);
#if defined(__SANITIZE_ADDRESS__)
  if (!stored) GTEST_SKIP() << "the twin run is too slow under ASan";
#endif
  ASSERT_TRUE(stored) << read_file(dir_ / "milltwind.log");
  EXPECT_GT(query(db_, "SELECT ratio FROM twin_comparisons ORDER BY burst_id LIMIT 1"), 0);
  EXPECT_GT(query(db_, "SELECT measured_power_mean_W FROM twin_comparisons ORDER BY burst_id LIMIT 1"), 0);
  // like for like (schema v4): the twin's T w at the motor, and the ratio on it
  EXPECT_GT(query(db_, "SELECT twin_motor_power_mean_W FROM twin_comparisons ORDER BY burst_id LIMIT 1"), 0);
  EXPECT_GT(query(db_, "SELECT twin_motor_power_sem_W FROM twin_comparisons ORDER BY burst_id LIMIT 1"), 0);
  EXPECT_GT(query(db_, "SELECT count(*) FROM twin_comparisons WHERE abs(ratio * measured_power_mean_W - "
                       "twin_motor_power_mean_W) <= 1e-9 * twin_motor_power_mean_W"), 0);
  EXPECT_EQ(query(db_, "SELECT count(*) FROM twin_comparisons c JOIN bursts b ON b.id = c.burst_id"),
            query(db_, "SELECT count(*) FROM twin_comparisons"));
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_twin_runs_total") >= 1; }));
  const std::string metrics = http("/metrics");
  EXPECT_GT(metric(metrics, "milltwin_twin_ratio"), 0);
  EXPECT_GE(metric(metrics, "milltwin_twin_skipped_total"), 0);
  const double diverged = metric(metrics, "milltwin_twin_diverged");
  EXPECT_TRUE(diverged == 0 || diverged == 1);
  const auto latest = nlohmann::json::parse(http("/api/latest"));
  ASSERT_TRUE(latest["twin"].is_object()) << latest.dump();
  const auto& t = latest["twin"];
  EXPECT_GE(t["burst_id"].get<std::int64_t>(), 1);
  EXPECT_GT(t["ratio"].get<double>(), 0);
  EXPECT_GT(t["measured_power_mean_W"].get<double>(), 0);
  EXPECT_TRUE(t["twin_dissipated_mean_W"].is_number());
  EXPECT_TRUE(t["twin_dissipated_std_W"].is_number());
  EXPECT_TRUE(t["measured_power_std_W"].is_number());
  EXPECT_EQ(t["diverged"].get<bool>(), std::abs(t["ratio"].get<double>() - 1) > 0.25);
  EXPECT_EQ(t["balls"].get<int>(), 30);
  // twin.seeds unset: one fill seed per twin thread (twin.threads unset: every core), and
  // the ratio's standard error from both means' (> 0: the twin's windows scatter)
  const unsigned cores = std::thread::hardware_concurrency();
  EXPECT_EQ(t["seeds"].get<int>(), cores > 0 ? static_cast<int>(cores) : 1);
  EXPECT_GT(t["ratio_sem"].get<double>(), 0);
  EXPECT_LT(t["ratio_sem"].get<double>(), t["ratio"].get<double>());
  EXPECT_DOUBLE_EQ(metric(metrics, "milltwin_twin_ratio_sem"), t["ratio_sem"].get<double>());
  // The contact models and coefficients the twin ran with (twin_comparisons.contact, v9):
  // the mill file's (read here by the mill-file reader, with the same overrides), as
  // `dem run --json` records them; /api/latest's twin has the same object.
  const auto cfg = milltwin::twin::load_config(mill, sets);
  ASSERT_TRUE(static_cast<bool>(cfg)) << cfg.error();
  const auto row = query_text(db_, "SELECT contact FROM twin_comparisons ORDER BY burst_id LIMIT 1");
  ASSERT_TRUE(row) << "twin_comparisons.contact is NULL";
  const auto contact = nlohmann::json::parse(*row);
  ASSERT_TRUE(contact.is_object()) << *row;
  EXPECT_EQ(contact.size(), 3u) << *row;  // coating, ball_ball, ball_wall
  EXPECT_EQ(contact.at("coating"), cfg->coating) << *row;
  for (const auto& [name, pair] : {std::pair{"ball_ball", &cfg->ball_ball}, std::pair{"ball_wall", &cfg->ball_wall}}) {
    SCOPED_TRACE(name);
    ASSERT_TRUE(contact.contains(name)) << *row;
    const auto& p = contact.at(name);
    EXPECT_EQ(p.at("rolling_model"), pair->rolling_model ? milltwin::dem::rolling_model_name(*pair->rolling_model)
                                                          : cfg->rolling_model)
        << *row;  // the file's contact.rolling_model ("own")
    EXPECT_EQ(p.at("normal_model"), milltwin::dem::normal_model_name(pair->normal_model)) << *row;
    EXPECT_EQ(p.at("cohesion"), milltwin::dem::cohesion_name(pair->cohesion)) << *row;
    EXPECT_DOUBLE_EQ(p.at("restitution").get<double>(), pair->restitution) << *row;
    EXPECT_DOUBLE_EQ(p.at("static_friction").get<double>(), pair->static_friction) << *row;
    EXPECT_DOUBLE_EQ(p.at("rolling_friction").get<double>(), pair->rolling_friction) << *row;
  }
  EXPECT_EQ(t["contact"], contact) << t.dump();

  d->signal(SIGTERM);
  EXPECT_EQ(d->wait(30s), 0) << read_file(dir_ / "milltwind.log");
  EXPECT_EQ(query(db_, "PRAGMA integrity_check"), 1.0);
}

TEST(DaemonSettings, TwinKeys) {
  const auto dir = fs::temp_directory_path() / ("milltwind-twin-settings-" + std::to_string(getpid()));
  fs::create_directories(dir);
  const std::string mill = std::string(MILLTWIN_SOURCE_DIR) + "/configs/mills/attritor-responsive-400rpm.toml";
  std::ofstream(dir / "c.toml") << "[twin]\nconfig = \"" << mill << "\"\nset = [\"balls.count=60\"]\ntolerance = 0.1\n";
  std::vector<std::string> errors;
  auto s = milltwin::daemon::load_daemon_settings((dir / "c.toml").string(), {}, errors);
  EXPECT_TRUE(errors.empty());
  EXPECT_EQ(s.twin.config, mill);
  EXPECT_EQ(s.twin.set, std::vector<std::string>{"balls.count=60"});
  EXPECT_DOUBLE_EQ(s.twin.tolerance, 0.1);
  milltwin::daemon::validate(s, errors);
  EXPECT_TRUE(errors.empty()) << errors.front();
  // Off by default; bad values and a constant-speed mill are named.
  EXPECT_FALSE(milltwin::daemon::DaemonSettings{}.twin.enabled());
  std::ofstream(dir / "bad.toml") << "[twin]\nconfig = \"" << std::string(MILLTWIN_SOURCE_DIR)
                                  << "/configs/mills/attritor-400rpm.toml\"\nset = [1]\ntolerance = -1\n";
  errors.clear();
  s = milltwin::daemon::load_daemon_settings((dir / "bad.toml").string(), {}, errors);
  milltwin::daemon::validate(s, errors);
  std::string all;
  for (const auto& e : errors) all += e + "\n";
  EXPECT_NE(all.find("bad.toml:3: twin.set must be an array"), std::string::npos) << all;
  EXPECT_NE(all.find("bad.toml:4: twin.tolerance must be in [1e-06, 100], got -1"), std::string::npos) << all;
  EXPECT_NE(all.find("impeller.drive must be \"responsive\""), std::string::npos) << all;
  s.twin.set = {"balls.nope=1"};
  errors.clear();
  milltwin::daemon::validate(s, errors);
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_NE(errors[0].find("twin.config: "), std::string::npos) << errors[0];
  fs::remove_all(dir);
}

TEST(DaemonSettings, RegisterKeysAndOverrides) {
  const auto dir = fs::temp_directory_path() / ("milltwind-settings-" + std::to_string(getpid()));
  fs::create_directories(dir);
  std::ofstream(dir / "c.toml") << "[registers.power_W]\naddress = 20\nfunction = \"input\"\ntype = \"uint32\"\n"
                                   "word_order = \"CDAB\"\nscale = 0.1\noffset = -5\n[bursts]\nevery_min = 60\n";
  std::vector<std::string> errors;
  const auto s = milltwin::daemon::load_daemon_settings((dir / "c.toml").string(), {}, errors);
  EXPECT_TRUE(errors.empty());
  const auto& p = s.acquire.registers.power_W;
  EXPECT_EQ(p.address, 20);
  EXPECT_EQ(p.function, milltwin::acquire::Function::input);
  EXPECT_EQ(p.type, milltwin::acquire::ValueType::uint32);
  EXPECT_EQ(p.order, milltwin::acquire::WordOrder::CDAB);
  EXPECT_DOUBLE_EQ(p.scale, 0.1);
  EXPECT_DOUBLE_EQ(p.offset, -5);
  EXPECT_DOUBLE_EQ(s.bursts.every_s, 3600);
  fs::remove_all(dir);
}

// Any other [registers.<name>] table is a named channel: its unit from the name or `unit`,
// its own Modbus unit id; what is wrong is named with FILE:LINE and the key.
TEST(DaemonSettings, NamedRegisterChannels) {
  const auto dir = fs::temp_directory_path() / ("milltwind-named-" + std::to_string(getpid()));
  fs::create_directories(dir);
  std::ofstream(dir / "ok.toml") << "[registers.vial_temperature_C]\naddress = 10\ntype = \"int16\"\nscale = 0.01\n"
                                    "unit_id = 2\nvalid_max = 200\n"
                                    "[registers.motor_current_A]\naddress = 20\ntype = \"uint64\"\nunit = \"mA\"\n";
  std::vector<std::string> errors;
  const auto s = milltwin::daemon::load_daemon_settings((dir / "ok.toml").string(), {}, errors);
  EXPECT_TRUE(errors.empty()) << errors.front();
  const auto& named = s.acquire.registers.named;
  ASSERT_EQ(named.size(), 2u);
  EXPECT_EQ(named[0].name, "motor_current_A");  // by name
  EXPECT_EQ(named[0].unit, "mA");               // as given
  EXPECT_EQ(named[0].map.type, milltwin::acquire::ValueType::uint64);
  EXPECT_EQ(named[1].unit, "C");  // from the name
  EXPECT_EQ(named[1].map.unit_id, 2);
  EXPECT_DOUBLE_EQ(named[1].map.scale, 0.01);
  EXPECT_EQ(*named[1].map.valid_max, 200);

  const std::string bad = (dir / "bad.toml").string();
  std::ofstream(bad) << "[registers.Vial]\naddress = 1\n"      // 1-2
                        "[registers.current_A]\ntype = \"int16\"\n"  // 3-4: no address
                        "[registers.volts_V]\naddress = 30\nunit_id = 300\n"  // 5-7
                        "[registers]\nlevel_mm = 3\n";  // 8-9: not a table
  errors.clear();
  milltwin::daemon::load_daemon_settings(bad, {}, errors);
  std::string all;
  for (const auto& e : errors) all += e + "\n";
  for (const std::string& want :
       {bad + ":1: registers.Vial a channel name starts with a lower-case letter",
        bad + ":3: registers.current_A needs an address (a named channel has no default register)",
        bad + ":7: registers.volts_V.unit_id must be in [0, 255], got 300",
        bad + ":9: registers.level_mm must be a table (a named channel: [registers.level_mm] with address, type, ...)"})
    EXPECT_NE(all.find(want), std::string::npos) << want << "\n" << all;
  EXPECT_EQ(errors.size(), 4u) << all;
  // A named channel on the drive's registers (same unit): the checks across keys refuse it.
  std::ofstream(dir / "overlap.toml") << "[registers.speed_rpm]\naddress = 1\n";
  errors.clear();
  const auto overlapping = milltwin::daemon::load_daemon_settings((dir / "overlap.toml").string(), {}, errors);
  EXPECT_TRUE(errors.empty());
  milltwin::daemon::validate(overlapping, errors);
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors[0], "registers.rpm and registers.speed_rpm overlap");
  fs::remove_all(dir);
}

// One reader for the whole file: the pipeline's sections and the daemon's own report in
// one style, all at once; key_origin holds where each good key was set.
TEST(DaemonSettings, OneReaderNamesEveryProblemAndWhereEachKeyWasSet) {
  const auto dir = fs::temp_directory_path() / ("milltwind-one-reader-" + std::to_string(getpid()));
  fs::create_directories(dir);
  const std::string f = (dir / "c.toml").string();
  std::ofstream(f) << "bursts = 3\n[csv]\ngap_factor = 0.5\n[source]\nreconnect_min_s = 2\ntimeout_s = 100\n"
                      "[stream]\nqueue_samples = 1e5\nretention_h = 0\n[twin]\nthreads = 1.5\n"
                      "[registers.rpm]\naddress = 70000\n[extra]\nx = 1\n";
  std::vector<std::string> errors;
  const auto s = milltwin::daemon::load_daemon_settings(f, {}, errors);
  const std::vector<std::string> want = {f + ":1: bursts must be a table ([bursts])",
                                         f + ":3: csv.gap_factor must be > 1, got 0.5",
                                         f + ":6: source.timeout_s must be in [0.001, 60], got 100",
                                         f + ":11: twin.threads must be an integer",
                                         f + ":13: registers.rpm.address must be in [0, 65535], got 70000",
                                         f + ":14: extra is an unknown table"};
  std::string all;
  for (const auto& e : errors) all += e + "\n";
  for (const auto& w : want) EXPECT_NE(std::find(errors.begin(), errors.end(), w), errors.end()) << w << "\n" << all;
  EXPECT_EQ(errors.size(), want.size()) << all;
  EXPECT_EQ(s.stream.queue_samples, 100000u);  // a float where a count belongs, as before
  EXPECT_DOUBLE_EQ(s.acquire.reconnect_min_s, 2);
  EXPECT_EQ(s.key_origin.at("source.reconnect_min_s"), f + ":5");
  EXPECT_EQ(s.key_origin.at("stream.queue_samples"), f + ":8");
  EXPECT_EQ(s.key_origin.count("source.timeout_s"), 0u);  // refused: not set
  EXPECT_EQ(s.key_origin.count("csv.gap_factor"), 0u);
  fs::remove_all(dir);
}

// The one route table (daemon/src/routes.cpp): each endpoint under its method, another
// method on a known path 405, an unknown path 404, a bad parameter 400. A Daemon on a
// real store file, not started (no source needed to answer).
TEST(DaemonRoutes, OneTableAnswersEachPathItsMethodsAnd405Or404Otherwise) {
  const fs::path dir = fs::temp_directory_path() / ("milltwind-routes-" + std::to_string(getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  milltwin::daemon::DaemonSettings st;
  st.pipeline.store.db = (dir / "routes.db").string();
  st.acquire.source = "csv://" + kCsv;
  milltwin::daemon::Daemon d(st, [](int, const std::string&) {});
  using milltwin::daemon::handle_request;
  const std::vector<std::pair<std::string, std::string>> get200 = {
      {"GET", "/metrics"}, {"GET", "/api/latest"}, {"GET", "/api/bursts"}, {"GET", "/api/batch"},
      {"GET", "/api/trend"}, {"GET", "/"}, {"POST", "/api/dose?powder_mass_g=20"}};
  for (const auto& [method, target] : get200) EXPECT_EQ(handle_request(d, method, target).status, 200) << method << " " << target;
  EXPECT_EQ(handle_request(d, "GET", "/healthz").status, 503);  // not started: source not connected
  EXPECT_EQ(handle_request(d, "POST", "/api/bursts").status, 202);
  for (const auto& [method, target] :
       std::vector<std::pair<std::string, std::string>>{{"DELETE", "/healthz"}, {"POST", "/metrics"},
                                                         {"PUT", "/api/batch"}, {"GET", "/api/dose"},
                                                         {"POST", "/api/series"}, {"POST", "/"}, {"HEAD", "/api/latest"}})
    EXPECT_EQ(handle_request(d, method, target).status, 405) << method << " " << target;
  EXPECT_EQ(handle_request(d, "GET", "/nothing").status, 404);
  EXPECT_EQ(handle_request(d, "GET", "/api/latest/x").status, 404);
  const auto bad = handle_request(d, "POST", "/api/dose?powder_mass_g=abc");
  EXPECT_EQ(bad.status, 400);
  EXPECT_NE(bad.body.find("parameter 'powder_mass_g'"), std::string::npos) << bad.body;
  EXPECT_EQ(handle_request(d, "POST", "/api/batch").status, 400);  // no name
  fs::remove_all(dir);
}

// A csv:// source reads the register map's named channels from the columns of their names:
// every row's value lands in the stream beside its speed, torque and power, and a burst
// gets the channel's indicators.
TEST(DaemonCsvSource, NamedChannelsComeFromTheColumnsOfTheirNames) {
  const fs::path dir = fs::temp_directory_path() / ("milltwind-csv-named-" + std::to_string(getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::ofstream csv(dir / "warm.csv");
  csv << "time_s,rpm,torque_Nm,power_W,vial_temperature_C\n";
  for (int i = 0; i < 2000; ++i) csv << i * 0.001 << ",400,4,167.5," << 25 + 0.001 * i << "\n";
  csv.close();
  milltwin::daemon::DaemonSettings st;
  st.pipeline.store.db = (dir / "d.db").string();
  st.acquire.source = "csv://" + (dir / "warm.csv").string();
  st.acquire.as_fast_as_possible = true;
  milltwin::acquire::NamedChannel temp;
  temp.name = "vial_temperature_C";
  temp.unit = "C";
  temp.map.address = 10;  // a Modbus address, unused by a CSV source
  st.acquire.registers.named = {temp};
  st.bursts.duration_s = 1;
  std::vector<std::string> errors;
  milltwin::daemon::validate(st, errors);
  ASSERT_TRUE(errors.empty()) << errors.front();
  {
    milltwin::daemon::Daemon d(st, [](int, const std::string&) {});
    d.start();
    ASSERT_TRUE(eventually([&] { return d.source_ended(); }, 30s));
    d.stop();
    const auto snap = d.snapshot();
    ASSERT_EQ(snap.channels.size(), 1u);
    EXPECT_DOUBLE_EQ(*snap.channels[0].value, 25 + 0.001 * 1999);
  }
  milltwin::store::Store s(st.pipeline.store.db);
  const auto batch = s.ensure_batch({"default", {}, {}, {}, {}});
  const std::vector<milltwin::store::StreamChannel> channels{{"vial_temperature_C", "C"}};
  const auto rows = s.stream_window(batch, 0, 1e12, channels);
  ASSERT_EQ(rows.size(), 2000u);
  for (std::size_t i = 0; i < rows.size(); ++i) ASSERT_DOUBLE_EQ(rows[i].named[0], 25 + 0.001 * static_cast<double>(i)) << i;
  const auto bursts = s.batch_bursts("default");
  ASSERT_GE(bursts.size(), 1u);
  ASSERT_EQ(bursts[0].channels.size(), 4u);
  EXPECT_EQ(bursts[0].channels[3].channel, "vial_temperature_C");
  EXPECT_EQ(bursts[0].channels[3].unit, "C");
  EXPECT_GT(bursts[0].channels[3].mean, 25);
  EXPECT_LT(bursts[0].channels[3].mean, 27);
  fs::remove_all(dir);
}

// Schema v2: the stream tables.
TEST(StoreStream, AppendSkipsDuplicatesCountsWindowsAndRetention) {
  using namespace milltwin::store;
  const auto dir = fs::temp_directory_path() / ("milltwind-store-" + std::to_string(getpid()));
  fs::create_directories(dir);
  const std::string db = (dir / "s.db").string();
  Store s(db);
  EXPECT_EQ(s.schema_version(), kSchemaVersion);
  const auto b = s.ensure_batch({"live", {}, {}, {}, {}});
  std::vector<StreamSample> x;
  for (int i = 0; i < 10; ++i) x.push_back({1000.0 + i * 0.001, 400.0 + i, 3.5, 150.0});
  const StreamGap g{1000.009, 1000.012, 2, "missed"};
  EXPECT_EQ(s.append_stream(b, x, std::span<const StreamGap>(&g, 1)), 10);
  EXPECT_EQ(s.append_stream(b, std::span<const StreamSample>(x).subspan(5), {}), 0);  // already stored
  auto c = s.stream_counts(b);
  EXPECT_EQ(c.samples, 10);
  EXPECT_EQ(c.gaps, 1);
  EXPECT_EQ(c.missing_samples, 2);
  EXPECT_DOUBLE_EQ(*c.first_t_s, 1000.0);
  const auto w = s.stream_window(b, 1000.0025, 1000.0065);
  ASSERT_EQ(w.size(), 4u);
  EXPECT_DOUBLE_EQ(w[0].rpm, 403.0);
  EXPECT_EQ(s.delete_stream_before(b, 1000.005), 5);
  EXPECT_EQ(s.stream_counts(b).samples, 5);
  Store again(db);  // reopening keeps the stream
  EXPECT_EQ(again.schema_version(), kSchemaVersion);
  EXPECT_EQ(again.stream_counts(b).samples, 5);
  fs::remove_all(dir);
}

// The stored live burst (the first) and the replay of its samples as a CSV, at each
// gap_factor (below and above 1.5): the same gaps and missing samples, since both take them
// from replay::find_gaps. The simulator is stopped for 60 ms mid-burst so that there is a
// gap to count.
TEST_F(DaemonTest, LiveBurstAndItsReplayCountTheSameGapsAtEveryGapFactor) {
  for (const double factor : {1.1, 1.3, 1.5, 2.5}) {
    SCOPED_TRACE("gap_factor " + std::to_string(factor));
    fs::remove(db_);
    fs::remove(fs::path(db_.string() + "-wal"));
    fs::remove(fs::path(db_.string() + "-shm"));
    auto sim = simulator();
    char extra[128];
    std::snprintf(extra, sizeof extra, "[csv]\ngap_factor = %g\n[bursts]\nduration_s = 2\n", factor);
    auto d = daemon(extra);
    ASSERT_TRUE(eventually([&] { return metric_now("milltwin_samples_total") > 300; })) << read_file(dir_ / "milltwind.log");
    sim->signal(SIGSTOP);  // a pause in the peer: missed polls, a gap in the live burst
    std::this_thread::sleep_for(60ms);
    sim->signal(SIGCONT);
    ASSERT_TRUE(eventually([&] { return metric_now("milltwin_bursts_stored_total") >= 1; })) << read_file(dir_ / "milltwind.log");
    d->signal(SIGTERM);
    ASSERT_EQ(d->wait(20s), 0);

    const double id = query(db_, "SELECT min(id) FROM bursts");
    const std::string where = " FROM bursts WHERE id = " + std::to_string(static_cast<long long>(id));
    const double live_gaps = query(db_, "SELECT gaps" + where), live_missing = query(db_, "SELECT missing_samples" + where);
    const double period = query(db_, "SELECT sample_period_s" + where), t0 = query(db_, "SELECT t0_s" + where);
    const double duration = query(db_, "SELECT duration_s" + where);
    EXPECT_GE(live_gaps, 1) << "no gap to compare";

    // The burst's samples out of the stream, as a CSV.
    sqlite3* h = nullptr;
    ASSERT_EQ(sqlite3_open_v2(db_.c_str(), &h, SQLITE_OPEN_READONLY, nullptr), SQLITE_OK);
    sqlite3_stmt* st = nullptr;
    ASSERT_EQ(sqlite3_prepare_v2(h, "SELECT t_s, rpm, torque_Nm, power_W FROM stream_samples WHERE t_s >= ? AND "
                                    "t_s <= ? ORDER BY t_s", -1, &st, nullptr), SQLITE_OK);
    sqlite3_bind_double(st, 1, t0 - period / 2);
    sqlite3_bind_double(st, 2, t0 + duration + period / 2);
    std::ostringstream csv;
    csv.precision(17);
    csv << "time_s,rpm,torque_Nm,power_W\n";
    int rows = 0;
    while (sqlite3_step(st) == SQLITE_ROW) {
      for (int c = 0; c < 4; ++c) csv << (c ? "," : "") << sqlite3_column_double(st, c);
      csv << "\n";
      ++rows;
    }
    sqlite3_finalize(st);
    sqlite3_close(h);
    EXPECT_EQ(rows, static_cast<int>(query(db_, "SELECT samples" + where)));
    milltwin::replay::CsvOptions o;
    o.nominal_period_s = period;
    o.gap_factor = factor;
    const auto replayed = milltwin::replay::parse_csv_burst("live.csv", csv.str(), o);
    EXPECT_EQ(static_cast<double>(replayed.gaps.size()), live_gaps);
    EXPECT_EQ(static_cast<double>(replayed.missing_samples()), live_missing);
  }
}
