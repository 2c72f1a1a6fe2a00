// `milltwin trend` and `milltwin replay` with clumsy input: overlapping bursts, time
// columns in the wrong unit, huge gaps, one-row files, unreadable paths.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

const std::string kMilltwin = std::string(MILLTWIN_BINARY_DIR) + "/bin/milltwin";
const std::string kBursts = std::string(MILLTWIN_SOURCE_DIR) + "/data/bursts/almgo-400rpm/";

struct Outcome {
  int status = -1;
  std::string out;  // stdout and stderr together
};
Outcome sh(const std::string& cmd) {
  Outcome o;
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  char buf[4096];
  std::size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) o.out.append(buf, n);
  const int st = pclose(p);
  o.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return o;
}

class CliInputTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("milltwin-input-" + std::to_string(getpid()) + "-" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    db_ = (dir_ / "t.db").string();
  }
  void TearDown() override {
    if (!HasFailure()) fs::remove_all(dir_);
  }
  fs::path dir_;
  std::string db_;
};

}  // namespace

TEST_F(CliInputTest, TrendLeavesOutOverlappingBurstsAndRefusesTooShortASpan) {
  const std::string files = kBursts + "almgo_400rpm_t0.25h.csv " + kBursts + "almgo_400rpm_t0.50h.csv " + kBursts +
                            "almgo_400rpm_t1.00h.csv " + kBursts + "almgo_400rpm_t1.50h.csv";
  // 10 s bursts 3.6 s of milling apart: what two POST /api/bursts a second apart gave.
  auto r = sh(kMilltwin + " replay -q --db " + db_ +
              " --batch close --milling-time 1.000 --milling-time 1.001 --milling-time 1.002 --milling-time 1.003 " + files);
  ASSERT_EQ(r.status, 0) << r.out;
  r = sh(kMilltwin + " trend --json --db " + db_ + " --batch close");
  ASSERT_EQ(r.status, 0) << r.out;
  const json j = json::parse(r.out);
  ASSERT_EQ(j["bursts_overlapping"].size(), 2u) << j.dump(2);
  EXPECT_EQ(j["bursts_overlapping"][0]["overlaps_burst_id"], j["bursts"][0]["burst_id"]);
  EXPECT_EQ(j["bursts"].size(), 2u);
  EXPECT_TRUE(j["too_close_for_a_trend"].get<bool>());
  for (const auto& [name, t] : j["trends"].items()) {
    EXPECT_FALSE(t["detectable"].get<bool>()) << name;
    EXPECT_EQ(t["verdict"], "no trend: the bursts span too little milling time") << name;
  }
  r = sh(kMilltwin + " trend --db " + db_ + " --batch close");
  EXPECT_NE(r.out.find("overlaps burst"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("too close to carry a trend"), std::string::npos) << r.out;

  // The same files half an hour apart: nothing left out.
  r = sh(kMilltwin + " replay -q --db " + db_ +
         " --batch apart --milling-time 0.5 --milling-time 1.0 --milling-time 1.5 --milling-time 2.0 " + files);
  ASSERT_EQ(r.status, 0) << r.out;
  const json k = json::parse(sh(kMilltwin + " trend --json --db " + db_ + " --batch apart").out);
  EXPECT_EQ(k["bursts_overlapping"].size(), 0u);
  EXPECT_FALSE(k["too_close_for_a_trend"].get<bool>());
  EXPECT_EQ(k["bursts"].size(), 4u);
}

// A time column named `time` holding epoch milliseconds: refused with the suggestion,
// then stored right with --time-unit ms; a millisecond count read as seconds (1 s steps)
// is refused the same way.
TEST_F(CliInputTest, ImplausibleTimeUnitsAreRefusedWithASuggestion) {
  const fs::path epoch = dir_ / "epoch_ms.csv", count = dir_ / "count_ms.csv";
  {
    std::ofstream a(epoch), b(count);
    a << "time,rpm,torque_Nm,power_W\n";
    b << "time,rpm,torque_Nm,power_W\n";
    for (int i = 0; i < 1000; ++i) {
      const double rpm = 400 + 2 * std::sin(i * 0.04), torque = 4 + 0.3 * std::sin(i * 0.04 + 1);
      a << 1797000000000 + i << ',' << rpm << ',' << torque << ',' << torque * rpm * 0.10472 << '\n';
      b << i << ',' << rpm << ',' << torque << ',' << torque * rpm * 0.10472 << '\n';
    }
  }
  auto r = sh(kMilltwin + " replay --db " + db_ + " " + epoch.string());
  EXPECT_EQ(r.status, 2) << r.out;
  EXPECT_NE(r.out.find(epoch.string() + ":2: time 1.797e+12 s lies beyond any date"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("use --time-unit ms"), std::string::npos) << r.out;
  r = sh(kMilltwin + " replay --db " + db_ + " " + count.string());
  EXPECT_EQ(r.status, 2) << r.out;
  EXPECT_NE(r.out.find("median time step 1 s is longer than csv.max_period_s (0.5 s)"), std::string::npos) << r.out;
  r = sh(kMilltwin + " replay --json --db " + db_ + " --time-unit ms " + count.string());
  ASSERT_EQ(r.status, 0) << r.out;
  const auto at = r.out.find('{');
  const json j = json::parse(r.out.substr(at, r.out.find('\n', at) - at));
  EXPECT_NEAR(j["sample_period_s"].get<double>(), 0.001, 1e-12) << r.out;
}

// A burst stored with wrong settings is re-imported with --replace: one transaction,
// the old rows gone, the new figures stored.
TEST_F(CliInputTest, ReplaceReimportsAStoredBurstWithNewSettings) {
  const fs::path f = dir_ / "slow_ms.csv";
  {
    std::ofstream a(f);
    a << "time_s,rpm,torque_Nm,power_W\n";  // says seconds, holds milliseconds at 0.2 "s" steps
    for (int i = 0; i < 500; ++i) a << i * 0.2 << ",400," << 4 + 0.1 * (i % 7) << ",170\n";
  }
  auto r = sh(kMilltwin + " replay -q --db " + db_ + " --batch b " + f.string());  // 0.2 s: plausible, stored as such
  ASSERT_EQ(r.status, 0) << r.out;
  r = sh(kMilltwin + " replay -q --db " + db_ + " --batch b --time-unit ms " + f.string());
  EXPECT_NE(r.out.find("already stored as burst 1 (--replace re-imports it)"), std::string::npos) << r.out;
  r = sh(kMilltwin + " replay -q --replace --db " + db_ + " --batch b --time-unit ms " + f.string());
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("replaced the earlier import"), std::string::npos) << r.out;
  r = sh("sqlite3 -readonly " + db_ + " 'SELECT count(*), min(sample_period_s), max(duration_s) FROM bursts; "
         "SELECT count(*) FROM samples; SELECT count(*) FROM indicators'");
  EXPECT_EQ(r.out, "1|0.0002|0.0998\n500\n3\n") << r.out;
}

TEST_F(CliInputTest, HugeGapsOneRowFilesAndUnreadablePathsAreRejectionsNamingTheLine) {
  const fs::path gap = dir_ / "gap.csv", one = dir_ / "one.csv", good = dir_ / "good.csv";
  {
    std::ofstream a(gap), b(one), c(good);
    a << "time_s,rpm,torque_Nm\n";
    for (int i = 0; i < 100; ++i) a << i * 0.001 << ",400,4\n";
    a << "1e300,400,4\n";  // a corrupt time: 1e303 sample periods later
    b << "time_s,rpm,torque_Nm\n0,400,4\n";
    c << "time_s,rpm,torque_Nm\n";
    for (int i = 0; i < 100; ++i) c << i * 0.001 << ",400," << 4 + 0.01 * (i % 5) << "\n";
  }
  const std::string unreadable = (dir_ / "no_such.csv").string();
  auto r = sh(kMilltwin + " replay -q --db " + db_ + " " + gap.string() + " " + one.string() + " " + unreadable + " " +
              dir_.string() + " /dev/zero " + good.string());
  EXPECT_EQ(r.status, 2) << r.out;  // rejections, and the good file stored
  EXPECT_NE(r.out.find(gap.string() + ":102: time jumps by 1e+300 s after t = 0.099 s: more than 1e15 sample periods"),
            std::string::npos)
      << r.out;
  EXPECT_NE(r.out.find(one.string() + ":2: only one data row"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("rejected: " + unreadable + ": cannot open: No such file or directory"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("rejected: " + dir_.string() + ": is a directory"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("rejected: /dev/zero: is a device or socket, not a CSV file"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find(":0:"), std::string::npos) << r.out;  // no "line 0"
  EXPECT_EQ(r.out.find("std::"), std::string::npos) << r.out;
  EXPECT_EQ(sh("sqlite3 -readonly " + db_ + " 'SELECT count(*) FROM bursts'").out, "1\n");
}

TEST_F(CliInputTest, DemRunRefusesNonRegularOrHugeConfigsAndBadDurations) {
  auto r = sh(kMilltwin + " dem run /dev/zero");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.out.find("/dev/zero: not a regular file"), std::string::npos) << r.out;
  const fs::path big = dir_ / "big.toml";
  {
    std::ofstream f(big);
    f << "# " << std::string(2 << 20, 'x') << "\n";
  }
  r = sh(kMilltwin + " dem run " + big.string());
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.out.find("a mill file is at most 1048576 bytes"), std::string::npos) << r.out;
  const std::string shaker = std::string(MILLTWIN_SOURCE_DIR) + "/configs/mills/shaker-1054rpm.toml";
  for (const char* d : {"nan", "0", "-1", "inf"}) {
    r = sh(kMilltwin + " dem run " + shaker + " --duration " + d);
    EXPECT_EQ(r.status, 1) << d << ": " << r.out;
    EXPECT_NE(r.out.find("must be a number of seconds in (0, 1e4]"), std::string::npos) << d << ": " << r.out;
  }
  std::ofstream(dir_ / "twin.toml") << "[twin]\nconfig = \"/dev/full\"\n";
  r = sh(std::string(MILLTWIN_BINARY_DIR) + "/bin/milltwind --check-config --config " + (dir_ / "twin.toml").string());
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.out.find("twin.config: /dev/full: not a regular file"), std::string::npos) << r.out;
}
