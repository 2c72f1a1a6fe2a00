// Modbus RTU on a noisy line: a slave on one end of a socat pty pair
// (tests/daemon/rtu_peer.py) that appends junk after a good frame, or spoils the CRC,
// the slave id or the function of every 7th answer. A bad frame is a bad answer on an
// intact line: counted, the input flushed, the port kept, the next poll on schedule
// (docs/daemon.md "Faults and what the daemon does"). Stored rows equal good answers.
#include <cstdio>
#include <regex>

#include "harness.hpp"

using namespace harness;
using namespace std::chrono_literals;

namespace {

class RtuNoiseTest : public DaemonHarness, public ::testing::WithParamInterface<std::string> {
 protected:
  void SetUp() override {
    DaemonHarness::SetUp();
    if (!fs::exists("/usr/bin/socat")) GTEST_SKIP() << "socat is not installed (scripts/deps.sh installs it)";
    if (std::system("/usr/bin/python3 -c 'import serial' >/dev/null 2>&1") != 0)
      GTEST_SKIP() << "python3-serial is not installed (scripts/deps.sh installs it)";
  }
};


}  // namespace

TEST_P(RtuNoiseTest, StoredRowsEqualGoodAnswersAndTheRateKeepsSixSevenths) {
  const std::string mode = GetParam();
  const std::string a = (dir_ / "pty-a").string(), b = (dir_ / "pty-b").string();
  Proc pair({"/usr/bin/socat", "pty,raw,echo=0,link=" + a, "pty,raw,echo=0,link=" + b}, dir_ / "socat.log");
  ASSERT_TRUE(eventually([&] { return fs::exists(a) && fs::exists(b); }, 10s)) << read_file(dir_ / "socat.log");
  const fs::path stats = dir_ / "peer.stats";
  Proc peer({"/usr/bin/python3", std::string(MILLTWIN_SOURCE_DIR) + "/tests/daemon/rtu_peer.py", a, "7", mode, "7",
             stats.string()},
            dir_ / "peer.log");
  ASSERT_TRUE(eventually([&] { return fs::exists(stats); }, 20s)) << read_file(dir_ / "peer.log");
  // 100 Hz: a pty does not pace bytes, python answers well within the period.
  std::ofstream(dir_ / "milltwind.toml") << "[source]\nperiod_s = 0.01\ntimeout_s = 0.5\n[stream]\nflush_every_s = 0.05\n";
  Proc d({kBin + "milltwind", "--config", (dir_ / "milltwind.toml").string(), "--source",
          "modbus-rtu://" + b + "?baud=115200&unit=7", "--db", db_.string(), "--http",
          "127.0.0.1:" + std::to_string(http_port_)},
         dir_ / "milltwind.log");
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_samples_total") > 700; }, 60s))
      << read_file(dir_ / "milltwind.log") << read_file(dir_ / "peer.log");
  EXPECT_EQ(metric_now("milltwin_reconnects_total"), 0) << read_file(dir_ / "milltwind.log");
  if (mode == "junk") {
    EXPECT_GT(metric_now("milltwin_resync_discarded_bytes_total"), 0);
  } else {
    EXPECT_GT(metric_now("milltwin_bad_answers_total"), 50);
  }
  d.signal(SIGTERM);
  ASSERT_EQ(d.wait(20s), 0);
  std::this_thread::sleep_for(200ms);
  long good = -1, bad = -1;
  std::sscanf(read_file(stats).c_str(), "good %ld bad %ld", &good, &bad);
  const std::string log = read_file(dir_ / "milltwind.log");
  const StopCounts c = stop_counts(log);
  ASSERT_GE(c.polls, 0) << log;
  const long polls = c.polls, samples = c.samples, bad_answers = c.bad, reconnects = c.reconnects;
  std::fprintf(stderr, "rtu %s: %ld polls, %ld samples (%.4f of the polls), %ld bad answers, %ld reconnects; peer: %ld good, %ld bad\n",
               mode.c_str(), polls, samples, static_cast<double>(samples) / static_cast<double>(polls), bad_answers,
               reconnects, good, bad);
  EXPECT_EQ(query(db_, "SELECT count(*) FROM stream_samples"), static_cast<double>(good)) << log;
  EXPECT_EQ(samples, good);
  EXPECT_EQ(bad_answers, bad);
  EXPECT_EQ(reconnects, 0);
  // Every poll was answered: a bad one costs its own poll only.
  EXPECT_EQ(polls, good + bad);
  EXPECT_GE(static_cast<double>(samples), std::floor(static_cast<double>(polls) * 6 / 7) - 1);
  if (mode == "junk") {
    EXPECT_EQ(bad, 0);
  }
}

INSTANTIATE_TEST_SUITE_P(NoisyLine, RtuNoiseTest, ::testing::Values("junk", "crc", "slave", "function"));
