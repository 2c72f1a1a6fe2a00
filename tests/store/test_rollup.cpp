// The stream's 1 s rollup (schema v4, stream_rollup_1s) against real SQLite files:
// the migration rolls up what a version-3 file holds, rows of one second written
// twice are pooled, retention keeps the rollup when raw rows go.
#include <gtest/gtest.h>
#include <sqlite3.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "milltwin/store/store.hpp"

namespace fs = std::filesystem;
using namespace milltwin::store;

namespace {

class RollupTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("milltwin-rollup-" + std::to_string(getpid()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    db_ = (dir_ / "r.db").string();
  }
  void TearDown() override { fs::remove_all(dir_); }
  void exec(const std::string& sql) {
    sqlite3* h = nullptr;
    ASSERT_EQ(sqlite3_open(db_.c_str(), &h), SQLITE_OK);
    char* err = nullptr;
    const int rc = sqlite3_exec(h, sql.c_str(), nullptr, nullptr, &err);
    EXPECT_EQ(rc, SQLITE_OK) << (err ? err : "");
    sqlite3_free(err);
    sqlite3_close(h);
  }
  fs::path dir_;
  std::string db_;
};

// Values a + i·d, i = 0..n-1: mean a + d(n-1)/2, sample std |d|·sqrt(n(n+1)/12).
double seq_mean(double a, double d, int n) { return a + d * (n - 1) / 2.0; }
double seq_std(double d, int n) { return std::abs(d) * std::sqrt(n * (n + 1) / 12.0); }

// n samples of second `sec` at 1 ms: rpm 400 + 0.01 i, torque 4 - 0.001 i, power 160 + 0.1 i.
std::vector<StreamSample> second_of(double sec, int first, int n) {
  std::vector<StreamSample> x;
  for (int i = first; i < first + n; ++i) x.push_back({sec + i * 0.001, 400 + 0.01 * i, 4 - 0.001 * i, 160 + 0.1 * i});
  return x;
}

RollupRow row_of(const std::vector<StreamSample>& x) {
  // The test's own two-pass statistics (not the store's code).
  RollupRow r;
  r.second_s = static_cast<std::int64_t>(std::floor(x.front().t_s));
  r.n = static_cast<std::int64_t>(x.size());
  auto stats = [&](auto get) {
    double s = 0, lo = INFINITY, hi = -INFINITY;
    for (const auto& v : x) {
      s += get(v);
      lo = std::min(lo, get(v));
      hi = std::max(hi, get(v));
    }
    const double m = s / static_cast<double>(x.size());
    double ss = 0;
    for (const auto& v : x) ss += (get(v) - m) * (get(v) - m);
    return RollupStats{m, lo, hi, x.size() > 1 ? std::sqrt(ss / static_cast<double>(x.size() - 1)) : NAN};
  };
  r.rpm = stats([](const StreamSample& v) { return v.rpm; });
  r.torque_Nm = stats([](const StreamSample& v) { return v.torque_Nm; });
  r.power_W = stats([](const StreamSample& v) { return v.power_W; });
  return r;
}

}  // namespace

TEST_F(RollupTest, VersionThreeStreamIsRolledUpByTheMigration) {
  std::int64_t batch = 0;
  {
    Store s(db_);
    batch = s.ensure_batch({"live", {}, {}, {}, {}});
    auto a = second_of(1000, 0, 1000), b = second_of(1001, 0, 400), c = second_of(1003, 0, 1);
    a.insert(a.end(), b.begin(), b.end());
    a.insert(a.end(), c.begin(), c.end());
    s.append_stream(batch, a, {});  // raw rows only: as a version-3 daemon wrote them
  }
  // back to version 3: what versions 4 to 9 added goes
  exec("ALTER TABLE twin_comparisons DROP COLUMN contact; "
       "DROP TABLE twin_tracks; DROP TABLE channel_indicators; DROP TABLE channel_rolling; DROP TABLE channel_samples; DROP TABLE stream_channels; "
       "DROP TABLE stream_channel_samples; DROP TABLE stream_channel_rollup_1s; "
       "DROP TABLE stream_rollup_1s; DROP TABLE batch_state; DROP TABLE daemon_state; "
       "ALTER TABLE twin_comparisons DROP COLUMN twin_motor_power_mean_W; "
       "ALTER TABLE twin_comparisons DROP COLUMN twin_motor_power_std_W; "
       "ALTER TABLE twin_comparisons DROP COLUMN twin_motor_power_sem_W; "
       "ALTER TABLE twin_comparisons DROP COLUMN measured_power_sem_W; PRAGMA user_version = 3;");
  Store s(db_);
  EXPECT_EQ(s.schema_version(), kSchemaVersion);
  const auto rows = s.rollup_window(batch, 0, 1e10);
  ASSERT_EQ(rows.size(), 3u);
  EXPECT_EQ(rows[0].second_s, 1000);
  EXPECT_EQ(rows[0].n, 1000);
  EXPECT_NEAR(rows[0].rpm.mean, seq_mean(400, 0.01, 1000), 1e-9);
  EXPECT_NEAR(rows[0].rpm.std, seq_std(0.01, 1000), 1e-7);  // one-pass sums: ~1e-9 relative here
  EXPECT_NEAR(rows[0].torque_Nm.std, seq_std(0.001, 1000), 1e-7);
  EXPECT_NEAR(rows[0].power_W.mean, seq_mean(160, 0.1, 1000), 1e-9);
  EXPECT_NEAR(rows[0].power_W.std, seq_std(0.1, 1000), 1e-6);
  EXPECT_DOUBLE_EQ(rows[0].power_W.min, 160);
  EXPECT_DOUBLE_EQ(rows[0].power_W.max, 160 + 0.1 * 999);
  EXPECT_EQ(rows[1].second_s, 1001);
  EXPECT_EQ(rows[1].n, 400);
  EXPECT_NEAR(rows[1].rpm.std, seq_std(0.01, 400), 1e-7);
  EXPECT_EQ(rows[2].second_s, 1003);  // a second with one sample: std undefined (NULL)
  EXPECT_EQ(rows[2].n, 1);
  EXPECT_TRUE(std::isnan(rows[2].rpm.std));
  EXPECT_EQ(s.rollup_newest(batch), 1003);
}

TEST_F(RollupTest, TwoWritesOfOneSecondArePooledLikeOne) {
  Store s(db_);
  const auto batch = s.ensure_batch({"live", {}, {}, {}, {}});
  const auto first = second_of(2000, 0, 300), rest = second_of(2000, 300, 700), all = second_of(2000, 0, 1000);
  const RollupRow a = row_of(first), b = row_of(rest), whole = row_of(all);
  s.append_stream(batch, first, {}, std::span<const RollupRow>(&a, 1));
  s.append_stream(batch, rest, {}, std::span<const RollupRow>(&b, 1));  // the daemon restarted within 2000
  const auto rows = s.rollup_window(batch, 2000, 2001);
  ASSERT_EQ(rows.size(), 1u);
  EXPECT_EQ(rows[0].n, 1000);
  EXPECT_NEAR(rows[0].rpm.mean, whole.rpm.mean, 1e-10);
  EXPECT_NEAR(rows[0].rpm.std, whole.rpm.std, 1e-10);
  EXPECT_NEAR(rows[0].torque_Nm.std, whole.torque_Nm.std, 1e-11);
  EXPECT_NEAR(rows[0].power_W.mean, whole.power_W.mean, 1e-9);
  EXPECT_NEAR(rows[0].power_W.std, whole.power_W.std, 1e-9);
  EXPECT_DOUBLE_EQ(rows[0].power_W.min, whole.power_W.min);
  EXPECT_DOUBLE_EQ(rows[0].power_W.max, whole.power_W.max);
  // Pooling with a one-sample second (std undefined on one side).
  const auto one = second_of(2001, 0, 1), more = second_of(2001, 1, 9), ten = second_of(2001, 0, 10);
  const RollupRow c = row_of(one), d = row_of(more);
  s.append_stream(batch, {}, {}, std::span<const RollupRow>(&c, 1));
  s.append_stream(batch, {}, {}, std::span<const RollupRow>(&d, 1));
  const auto r2 = s.rollup_window(batch, 2001, 2002);
  ASSERT_EQ(r2.size(), 1u);
  EXPECT_EQ(r2[0].n, 10);
  EXPECT_NEAR(r2[0].rpm.std, row_of(ten).rpm.std, 1e-12);
}

TEST_F(RollupTest, RawRetentionKeepsTheRollupWhichHasItsOwn) {
  Store s(db_);
  const auto batch = s.ensure_batch({"live", {}, {}, {}, {}});
  for (int sec = 0; sec < 5; ++sec) {
    const auto x = second_of(3000 + sec, 0, 10);
    const RollupRow r = row_of(x);
    s.append_stream(batch, x, {}, std::span<const RollupRow>(&r, 1));
  }
  EXPECT_EQ(s.delete_stream_before(batch, 3003), 30);
  EXPECT_EQ(s.stream_counts(batch).samples, 20);
  EXPECT_EQ(s.rollup_window(batch, 0, 1e10).size(), 5u);  // the rollup outlives the raw rows
  EXPECT_EQ(s.delete_rollup_before(batch, 3002), 2);
  const auto rows = s.rollup_window(batch, 0, 1e10);
  ASSERT_EQ(rows.size(), 3u);
  EXPECT_EQ(rows.front().second_s, 3002);
  EXPECT_EQ(s.rollup_window(batch, 3003, 3004).size(), 1u);  // half-open window
}
