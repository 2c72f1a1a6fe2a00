// `milltwin trend` and `milltwin replay` with clumsy input: overlapping bursts, time
// columns in the wrong unit, huge gaps, one-row files, unreadable paths.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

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
