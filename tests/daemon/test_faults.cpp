// milltwind under hostile peers, a second instance, a replay beside it and its
// database file pulled away (docs/daemon.md "Faults and what the daemon does").
// Real processes on loopback ports; the peer is tests/daemon/raw_peer.py on a raw
// socket. No timing assertions: waits are bounded polls of observable state.
#include <cstdio>
#include <regex>

#include "harness.hpp"
#include "milltwin/acquire/modbus_tcp.hpp"

using namespace harness;
using namespace std::chrono_literals;

namespace {


class FaultTest : public DaemonHarness {
 protected:
  // The raw-socket peer; returns once it accepts connections.
  std::unique_ptr<Proc> peer(const std::string& mode, int every = 7) {
    stats_ = dir_ / "peer.stats";
    auto p = std::make_unique<Proc>(
        std::vector<std::string>{"/usr/bin/python3", std::string(MILLTWIN_SOURCE_DIR) + "/tests/daemon/raw_peer.py",
                                 std::to_string(modbus_port_), mode, std::to_string(every), stats_.string()},
        dir_ / "peer.log");
    EXPECT_TRUE(eventually([&] { return fs::exists(stats_); }, 20s)) << read_file(dir_ / "peer.log");
    return p;
  }
  // The peer's counts once the daemon's connection has closed (written at each close).
  std::pair<long, long> peer_counts() {
    std::string last;
    eventually([&] {
      const std::string now = read_file(stats_);
      const bool stable = !now.empty() && now == last;
      last = now;
      std::this_thread::sleep_for(200ms);
      return stable;
    }, 10s);
    long good = -1, bad = -1;
    std::sscanf(last.c_str(), "good %ld bad %ld", &good, &bad);
    return {good, bad};
  }
  fs::path stats_;
};

}  // namespace

// ---- the frame checks, without a peer ------------------------------------------------

TEST(ModbusTcpAnswer, EveryFieldIsChecked) {
  using milltwin::acquire::AnswerCheck;
  using milltwin::acquire::check_read_answer;
  // tid 7, proto 0, len 7, unit 1, fc 3, 4 bytes: two registers
  std::vector<std::uint8_t> ok = {0, 7, 0, 0, 0, 7, 1, 3, 4, 0x43, 0xC8, 0, 0};
  EXPECT_EQ(check_read_answer(ok, 7, 1, 3, 2).kind, AnswerCheck::ok);
  auto with = [&](int i, std::uint8_t v) {
    auto f = ok;
    f[static_cast<std::size_t>(i)] = v;
    return check_read_answer(f, 7, 1, 3, 2);
  };
  EXPECT_EQ(with(1, 8).kind, AnswerCheck::bad);   // transaction id
  EXPECT_EQ(with(3, 1).kind, AnswerCheck::bad);   // protocol id 1 (libmodbus 3.1.6 lets 0x0001 through)
  EXPECT_EQ(with(2, 1).kind, AnswerCheck::bad);   // protocol id 0x0100
  EXPECT_EQ(with(5, 9).kind, AnswerCheck::bad);   // MBAP length
  EXPECT_EQ(with(6, 2).kind, AnswerCheck::bad);   // unit id
  EXPECT_EQ(with(7, 4).kind, AnswerCheck::bad);   // function
  EXPECT_EQ(with(8, 2).kind, AnswerCheck::bad);   // byte count
  EXPECT_NE(with(6, 2).why.find("unit id 2, expected 1"), std::string::npos) << with(6, 2).why;
  EXPECT_EQ(check_read_answer(ok, 7, 1, 3, 3).kind, AnswerCheck::bad);  // fewer registers than asked
  const std::vector<std::uint8_t> exc = {0, 7, 0, 0, 0, 3, 1, 0x83, 2};
  const auto e = check_read_answer(exc, 7, 1, 3, 2);
  EXPECT_EQ(e.kind, AnswerCheck::exception);
  EXPECT_EQ(e.exception_code, 2);
  EXPECT_EQ(check_read_answer(std::vector<std::uint8_t>(ok.begin(), ok.begin() + 8), 7, 1, 3, 2).kind, AnswerCheck::bad);
}

// ---- the seven malformed answers: stored rows = good answers, every bad one counted ----

class MalformedAnswerTest : public FaultTest, public ::testing::WithParamInterface<std::string> {};

TEST_P(MalformedAnswerTest, StoredRowsEqualGoodAnswersAndEveryBadAnswerIsCounted) {
  const std::string mode = GetParam();
  auto p = peer(mode);
  auto d = daemon();
  // length_long costs a timeout per bad answer: fewer of them.
  const double want = mode == "length_long" ? 120 : 700;
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_samples_total") > want; }, 40s))
      << read_file(dir_ / "milltwind.log");
  if (mode != "length_long") {  // a bad frame on an intact link costs no reconnect
    EXPECT_EQ(metric_now("milltwin_reconnects_total"), 0) << read_file(dir_ / "milltwind.log");
  }
  d->signal(SIGTERM);
  ASSERT_EQ(d->wait(20s), 0);
  const auto [good, bad] = peer_counts();
  const std::string log = read_file(dir_ / "milltwind.log");
  const StopCounts c = stop_counts(log);
  ASSERT_GE(c.polls, 0) << log;
  EXPECT_GT(bad, mode == "length_long" ? 10 : 50);
  EXPECT_EQ(query(db_, "SELECT count(*) FROM stream_samples"), static_cast<double>(good)) << log;
  EXPECT_EQ(c.samples, good);
  EXPECT_EQ(query(db_, "SELECT count(*) FROM stream_samples WHERE rpm <> 400"), 0);
  if (mode == "length_long") {  // the rest of the frame never comes: a timeout each, a fault and a reconnect
    EXPECT_EQ(c.faults, bad) << log;
    EXPECT_GE(c.reconnects, bad - 1) << log;  // the last one may end with the run
    EXPECT_LE(c.reconnects, bad) << log;
    EXPECT_GE(query(db_, "SELECT count(*) FROM stream_gaps WHERE reason = 'fault'"), 1);
  } else {
    EXPECT_EQ(c.bad, bad) << log;
    EXPECT_EQ(c.faults, bad) << log;
    EXPECT_EQ(c.reconnects, 0) << log;
    EXPECT_EQ(query(db_, "SELECT count(*) FROM stream_gaps WHERE reason = 'fault'"), 0);  // (late polls are 'missed')
    EXPECT_GE(query(db_, "SELECT count(*) FROM stream_gaps WHERE reason = 'bad_answer'"), 1);
  }
  // A fault line at most once per 10 s, not one pair per bad answer.
  std::size_t lines = 0;
  for (auto pos = log.find("acquire: fault:"); pos != std::string::npos; pos = log.find("acquire: fault:", pos + 1)) ++lines;
  EXPECT_LE(lines, 4u) << log;
  EXPECT_EQ(query(db_, "PRAGMA integrity_check"), 1.0);
}

INSTANTIATE_TEST_SUITE_P(SevenPeers, MalformedAnswerTest,
                         ::testing::Values("unit", "protocol", "length_short", "length_long", "tid", "bytecount",
                                           "function"));

// ---- non-finite and out-of-range values --------------------------------------------

class PoisonedValueTest : public FaultTest, public ::testing::WithParamInterface<std::string> {};

TEST_P(PoisonedValueTest, NonFiniteValuesAreInvalidPollsAndDoseAndBurstsSkipThem) {
  const std::string mode = GetParam();
  auto p = peer(mode);
  auto d = daemon("[bursts]\nduration_s = 1\nat_start = true\n");
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_bursts_stored_total") >= 1; }, 40s))
      << read_file(dir_ / "milltwind.log");
  EXPECT_GT(metric_now("milltwin_invalid_polls_total"), 0);
  const auto latest = nlohmann::json::parse(http("/api/latest"));
  ASSERT_TRUE(latest["dose"]["dose_Wh_per_g"].is_number()) << latest.dump();
  EXPECT_TRUE(std::isfinite(latest["dose"]["dose_Wh_per_g"].get<double>()));
  EXPECT_TRUE(latest["dose"]["energy_Wh"].is_number());
  EXPECT_EQ(latest["last_burst"]["indicators"]["rpm"]["mean"].get<double>(), 400.0) << latest.dump();
  EXPECT_EQ(metric_now("milltwin_bursts_failed_total") > 0, false);
  d->signal(SIGTERM);
  ASSERT_EQ(d->wait(20s), 0);
  const auto [good, bad] = peer_counts();
  const StopCounts c = stop_counts(read_file(dir_ / "milltwind.log"));
  EXPECT_EQ(c.invalid, bad);
  EXPECT_EQ(c.faults, 0);
  EXPECT_EQ(query(db_, "SELECT count(*) FROM stream_samples"), static_cast<double>(good));
  EXPECT_GE(query(db_, "SELECT count(*) FROM stream_gaps WHERE reason = 'invalid'"), 1);
  EXPECT_EQ(query(db_, "SELECT count(*) FROM stream_samples WHERE rpm <> 400"), 0);
}

INSTANTIATE_TEST_SUITE_P(NanAndInf, PoisonedValueTest, ::testing::Values("nan", "inf"));

TEST_F(FaultTest, ValuesOutsideTheValidRangeAreCountedAndStoredAsGaps) {
  auto p = peer("value");  // every 7th answer: rpm -777 in a well-formed frame
  auto d = daemon("[registers.rpm]\nvalid_min = 0\nvalid_max = 2000\n");
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_samples_total") > 700; }, 40s))
      << read_file(dir_ / "milltwind.log");
  EXPECT_GT(metric_now("milltwin_out_of_range_polls_total{channel=\"rpm\"}"), 0);
  EXPECT_EQ(metric_now("milltwin_out_of_range_polls_total{channel=\"power_W\"}"), 0);
  d->signal(SIGTERM);
  ASSERT_EQ(d->wait(20s), 0);
  const auto [good, bad] = peer_counts();
  const StopCounts c = stop_counts(read_file(dir_ / "milltwind.log"));
  EXPECT_EQ(c.out_of_range, bad);
  EXPECT_EQ(query(db_, "SELECT count(*) FROM stream_samples"), static_cast<double>(good));
  EXPECT_EQ(query(db_, "SELECT count(*) FROM stream_samples WHERE rpm = -777"), 0);
  EXPECT_GE(query(db_, "SELECT count(*) FROM stream_gaps WHERE reason = 'out_of_range'"), 1);
}

TEST(DaemonSettingsRanges, ValidMinMaxKeysAreReadAndChecked) {
  const auto dir = fs::temp_directory_path() / ("milltwind-valid-" + std::to_string(getpid()));
  fs::create_directories(dir);
  std::ofstream(dir / "c.toml") << "[registers.torque_Nm]\nvalid_min = 5\nvalid_max = -5\n[registers.rpm]\nvalid_max = inf\n";
  int st = 0;
  const std::string out = run(kBin + "milltwind --check-config --config " + (dir / "c.toml").string() + " 2>&1", &st);
  EXPECT_EQ(st, 1);
  EXPECT_NE(out.find("registers.torque_Nm.valid_min must be below registers.torque_Nm.valid_max"), std::string::npos)
      << out;
  EXPECT_NE(out.find((dir / "c.toml").string() + ":5: registers.rpm.valid_max must be a finite number, got inf"),
            std::string::npos)
      << out;
  fs::remove_all(dir);
}

// ---- one writer per database --------------------------------------------------------

TEST_F(FaultTest, ASecondDaemonOnTheSameDatabaseIsRefused) {
  auto sim = simulator();
  auto d = daemon();
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_samples_committed_total") > 200; }))
      << read_file(dir_ / "milltwind.log");
  Proc second({kBin + "milltwind", "--config", (dir_ / "milltwind.toml").string(), "--source",
               "modbus-tcp://127.0.0.1:" + std::to_string(modbus_port_), "--db", db_.string(), "--http",
               "127.0.0.1:" + std::to_string(free_port())},
              dir_ / "second.log");
  EXPECT_EQ(second.wait(20s), 1);
  const std::string log = read_file(dir_ / "second.log");
  EXPECT_NE(log.find("another milltwind (pid "), std::string::npos) << log;
  EXPECT_NE(log.find(db_.string() + ".lock"), std::string::npos) << log;
  // The first one goes on.
  const double before = metric_now("milltwin_samples_committed_total");
  EXPECT_TRUE(eventually([&] { return metric_now("milltwin_samples_committed_total") > before + 100; }));
  d->signal(SIGTERM);
  EXPECT_EQ(d->wait(20s), 0);
  // Once it has stopped, the lock is free again.
  auto again = daemon();
  EXPECT_TRUE(eventually([&] { return metric_now("milltwin_samples_total") > 10; })) << read_file(dir_ / "milltwind.log");
}

TEST_F(FaultTest, ReplayIntoTheDatabaseTheDaemonWritesIsSafe) {
  auto sim = simulator();
  auto d = daemon();
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_samples_committed_total") > 200; }))
      << read_file(dir_ / "milltwind.log");
  for (int i = 0; i < 3; ++i) {
    int st = 0;
    const std::string out = run(kBin + "milltwin replay --db " + db_.string() + " --batch replayed-" +
                                    std::to_string(i) + " " + kCsv + " 2>&1",
                                &st);
    EXPECT_EQ(st, 0) << out;
  }
  const double before = metric_now("milltwin_samples_committed_total");
  EXPECT_TRUE(eventually([&] { return metric_now("milltwin_samples_committed_total") > before + 100; }));
  EXPECT_EQ(metric_now("milltwin_writer_errors_total"), 0);
  d->signal(SIGTERM);
  EXPECT_EQ(d->wait(20s), 0);
  EXPECT_EQ(query(db_, "PRAGMA integrity_check"), 1.0);
  EXPECT_EQ(query(db_, "SELECT count(*) FROM bursts b JOIN batches a ON a.id = b.batch_id WHERE a.name LIKE 'replayed-%'"),
            3);
  EXPECT_GT(query(db_, "SELECT count(*) FROM stream_samples"), before);
}

// ---- the database file pulled away ---------------------------------------------------

TEST_F(FaultTest, DatabaseFileDeletedOrReplacedMakesTheDaemonUnhealthy) {
  auto sim = simulator();
  auto d = daemon();
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_samples_committed_total") > 200; }))
      << read_file(dir_ / "milltwind.log");
  int code = 0;
  EXPECT_EQ(http("/healthz", "GET", &code), "ok\n");
  EXPECT_EQ(code, 200);
  fs::remove(db_);
  std::string body;
  ASSERT_TRUE(eventually([&] {
    body = http("/healthz", "GET", &code);
    return code == 503;
  })) << body;
  EXPECT_NE(body.find("was deleted while running"), std::string::npos) << body;
  EXPECT_EQ(metric_now("milltwin_db_file_ok"), 0);
  EXPECT_NE(read_file(dir_ / "milltwind.log").find("writer: the database file " + db_.string() + " was deleted"),
            std::string::npos);
  d->signal(SIGTERM);
  EXPECT_EQ(d->wait(20s), 0);

  // Replaced: another file renamed over it.
  fs::remove(db_);
  auto d2 = daemon();
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_samples_committed_total") > 200; }))
      << read_file(dir_ / "milltwind.log");
  std::ofstream(dir_ / "other.db") << "not the daemon's";
  fs::rename(dir_ / "other.db", db_);
  ASSERT_TRUE(eventually([&] {
    body = http("/healthz", "GET", &code);
    return code == 503;
  })) << body;
  EXPECT_NE(body.find("was replaced by another file while running"), std::string::npos) << body;
}

// ---- peers that misbehave slowly -------------------------------------------------------

// A peer that accepts and never answers: a connect is not a recovery, so the backoff
// grows to reconnect_max_s, and the whole thing is one fault episode, logged once.
TEST_F(FaultTest, APeerThatNeverAnswersGetsAGrowingBackoffAndOneLogLine) {
  auto p = peer("silent");
  std::ofstream(dir_ / "silent.toml") << "[source]\nreconnect_min_s = 0.1\nreconnect_max_s = 2\ntimeout_s = 0.2\n"
                                      << "[stream]\nflush_every_s = 0.05\n";
  Proc d({kBin + "milltwind", "--config", (dir_ / "silent.toml").string(), "--source",
          "modbus-tcp://127.0.0.1:" + std::to_string(modbus_port_), "--db", db_.string(), "--http",
          "127.0.0.1:" + std::to_string(http_port_)},
         dir_ / "milltwind.log");
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_faults_total") >= 1; })) << read_file(dir_ / "milltwind.log");
  std::this_thread::sleep_for(5s);
  // Backoff 0.1, 0.2, 0.4, 0.8, 1.6, 2 s after 0.2 s timeouts: about 5 reconnects in 5 s;
  // a backoff reset at each connect would make ~16.
  const double reconnects = metric_now("milltwin_reconnects_total");
  EXPECT_GE(reconnects, 3);
  EXPECT_LE(reconnects, 7);
  EXPECT_EQ(metric_now("milltwin_samples_total"), 0);
  EXPECT_EQ(metric_now("milltwin_fault_episodes_total"), 1);
  d.signal(SIGTERM);
  EXPECT_EQ(d.wait(20s), 0);
  const std::string log = read_file(dir_ / "milltwind.log");
  std::size_t faults = 0;
  for (auto pos = log.find("acquire: fault:"); pos != std::string::npos; pos = log.find("acquire: fault:", pos + 1)) ++faults;
  EXPECT_EQ(faults, 1u) << log;
  EXPECT_EQ(log.find("acquire: recovered"), std::string::npos) << log;
}

// A peer answering one byte per 150 ms: each answer misses the 200 ms response timeout
// (a fault, never a sample half-read), and /healthz is not 200.
TEST_F(FaultTest, ADribblingPeerIsAFaultAndNotHealthy) {
  auto p = peer("dribble");
  auto d = daemon();
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_faults_total") >= 2; })) << read_file(dir_ / "milltwind.log");
  int code = 0;
  std::string body;
  EXPECT_TRUE(eventually([&] {
    body = http("/healthz", "GET", &code);
    return code == 503;
  })) << body;
  EXPECT_EQ(metric_now("milltwin_samples_total"), 0);
  EXPECT_EQ(metric_now("milltwin_healthy"), 0);
}

class SlowPymodbusTest : public FaultTest {
 protected:
  void SetUp() override {
    FaultTest::SetUp();
    if (std::system("/usr/bin/python3 -c 'import pymodbus.server' >/dev/null 2>&1") != 0)
      GTEST_SKIP() << "python3-pymodbus is not installed (scripts/deps.sh installs it)";
  }
  std::unique_ptr<Proc> slow_peer() {
    auto p = std::make_unique<Proc>(
        std::vector<std::string>{"/usr/bin/python3", std::string(MILLTWIN_SOURCE_DIR) + "/tests/daemon/pymodbus_peer.py",
                                 std::to_string(modbus_port_), "slow"},
        dir_ / "peer.log");
    std::this_thread::sleep_for(1500ms);  // pymodbus starts slowly; the daemon retries anyway
    return p;
  }
};

// 50 ms per answer: ~20 Hz against a 1 kHz schedule, no fault ever: "degraded".
TEST_F(SlowPymodbusTest, ASlowPeerMakesHealthDegradedWithTheRate) {
  auto p = slow_peer();
  auto d = daemon();
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_samples_total") > 20; }, 30s))
      << read_file(dir_ / "milltwind.log");
  int code = 0;
  std::string body;
  ASSERT_TRUE(eventually([&] {
    body = http("/healthz", "GET", &code);
    return code == 503;
  })) << body;
  EXPECT_EQ(body.rfind("degraded: sample rate ", 0), 0u) << body;
  EXPECT_NE(body.find("is below 50 % of the poll rate 1000 Hz"), std::string::npos) << body;
  const std::string m = http("/metrics");
  EXPECT_EQ(metric(m, "milltwin_degraded"), 1);
  EXPECT_NE(m.find("milltwin_health_reason{state=\"degraded\",reason=\"sample rate "), std::string::npos) << m;
  EXPECT_EQ(metric(m, "milltwin_up"), 1);
  d->signal(SIGTERM);
  EXPECT_EQ(d->wait(20s), 0);
  // The check can be turned off.
  std::ofstream(dir_ / "off.toml") << "[source]\nmin_rate_fraction = 0\n";
  Proc d2({kBin + "milltwind", "--config", (dir_ / "off.toml").string(), "--source",
           "modbus-tcp://127.0.0.1:" + std::to_string(modbus_port_), "--db", db_.string(), "--http",
           "127.0.0.1:" + std::to_string(http_port_)},
          dir_ / "off.log");
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_samples_total") > 20; }, 30s));
  std::this_thread::sleep_for(3s);
  EXPECT_EQ(http("/healthz", "GET", &code), "ok\n");
}
