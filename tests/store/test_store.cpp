// Tests of milltwin::store against real SQLite files (no mocks).

#include "milltwin/store/store.hpp"

#include <gtest/gtest.h>
#include <sqlite3.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <future>
#include <limits>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <unistd.h>

namespace fs = std::filesystem;
using namespace milltwin::store;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// A raw SQLite connection for checking what the store wrote.
class RawDb {
 public:
  explicit RawDb(const fs::path& path, int flags = SQLITE_OPEN_READONLY) {
    if (sqlite3_open_v2(path.c_str(), &db_, flags, nullptr) != SQLITE_OK)
      throw std::runtime_error(std::string("open: ") + sqlite3_errmsg(db_));
    sqlite3_busy_timeout(db_, 5000);
  }
  ~RawDb() { sqlite3_close_v2(db_); }
  RawDb(const RawDb&) = delete;
  RawDb& operator=(const RawDb&) = delete;
  sqlite3* get() const { return db_; }

  void exec(const std::string& sql) {
    char* err = nullptr;
    if (sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, &err) != SQLITE_OK) {
      std::string msg = err ? err : "?";
      sqlite3_free(err);
      throw std::runtime_error(sql + ": " + msg);
    }
  }
  // Calls f for each row of the query.
  void each(const std::string& sql, const std::function<void(sqlite3_stmt*)>& f) {
    sqlite3_stmt* st = nullptr;
    if (sqlite3_prepare_v2(db_, sql.c_str(), -1, &st, nullptr) != SQLITE_OK)
      throw std::runtime_error(sql + ": " + sqlite3_errmsg(db_));
    int rc;
    while ((rc = sqlite3_step(st)) == SQLITE_ROW) f(st);
    std::string msg = sqlite3_errmsg(db_);
    sqlite3_finalize(st);
    if (rc != SQLITE_DONE) throw std::runtime_error(sql + ": " + msg);
  }
  std::int64_t i64(const std::string& sql) {
    std::int64_t v = -1;
    each(sql, [&](sqlite3_stmt* st) { v = sqlite3_column_int64(st, 0); });
    return v;
  }
  std::string text(const std::string& sql) {
    std::string v;
    each(sql, [&](sqlite3_stmt* st) {
      const auto* p = sqlite3_column_text(st, 0);
      v = p ? reinterpret_cast<const char*>(p) : "<NULL>";
    });
    return v;
  }

 private:
  sqlite3* db_ = nullptr;
};

// A burst with its raw samples owned alongside the record that views them.
struct OwnedBurst {
  std::vector<double> t, rpm, tq, pw;
  BurstRecord rec;

  OwnedBurst() = default;
  OwnedBurst(const OwnedBurst&) = delete;
  OwnedBurst& operator=(const OwnedBurst&) = delete;
  void bind_spans() {
    rec.t_s = t;
    rec.rpm = rpm;
    rec.torque_Nm = tq;
    rec.power_W = pw;
  }
};

// A deterministic, fully populated burst: n raw samples (0: no raw storage),
// two gaps, three channels, a law and a few rolling rows.
std::unique_ptr<OwnedBurst> make_burst(const std::string& sha, std::size_t n, std::uint64_t seed = 1,
                                       std::optional<double> milling_time_h = 1.5) {
  auto b = std::make_unique<OwnedBurst>();
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (std::size_t i = 0; i < n; ++i) {
    b->t.push_back(12.0 + 0.001 * static_cast<double>(i) + (i > n / 2 ? 0.005 : 0.0));
    b->rpm.push_back(300.0 + 5.0 * u(rng));
    b->tq.push_back(40.0 + 2.0 * u(rng));
    b->pw.push_back(1250.0 + 30.0 * u(rng));
  }
  BurstRecord& r = b->rec;
  r.source_file = "bursts/burst_" + sha + ".csv";
  r.content_sha256 = sha;
  r.milling_time_h = milling_time_h;
  r.samples = static_cast<std::int64_t>(n ? n : 1234);
  r.missing_samples = 7;
  r.sample_period_s = 0.001;
  r.t0_s = 12.0;
  r.duration_s = n ? b->t.back() - b->t.front() : 1.25;
  r.gaps = {{12.1, 12.103, 2}, {12.5, 12.506, 5}};
  r.channels = {
      {"rpm", r.samples, 300.25, 2.875, 295.0, 305.0, std::nullopt},
      {"torque_Nm", r.samples, 40.125, 1.0625, 38.0, 42.0, 0.2001},
      {"power_W", r.samples, 1250.5, 17.25, 1220.0, 1280.0, 0.4},
  };
  r.law = {-0.0312, 49.5, 0.81, -0.9, 0.2, 0.2001, true};
  for (int k = 0; k < 5; ++k)
    r.rolling.push_back({12.0 + 0.1 * k, 300.0 + k, 1.0 + 0.5 * k, 40.0 - k, 0.25 * k, 1250.0 + k, 3.0 + k});
  b->bind_spans();
  return b;
}

struct Counts {
  std::int64_t bursts, samples, gaps, indicators, law, rolling;
  bool operator==(const Counts&) const = default;
};
Counts counts(const fs::path& db) {
  RawDb raw(db);
  return {raw.i64("SELECT count(*) FROM bursts"),     raw.i64("SELECT count(*) FROM samples"),
          raw.i64("SELECT count(*) FROM gaps"),       raw.i64("SELECT count(*) FROM indicators"),
          raw.i64("SELECT count(*) FROM torque_speed_law"), raw.i64("SELECT count(*) FROM rolling")};
}

BatchInfo named(const std::string& name) {
  BatchInfo b;
  b.name = name;
  return b;
}
BatchInfo with_media(const std::string& name, const std::string& vs) {
  BatchInfo b = named(name);
  b.powder_vs_media = vs;
  return b;
}

class StoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    std::random_device rd;
    dir_ = fs::temp_directory_path() / ("milltwin_store_" + std::string(info->name()) + "_" +
                                        std::to_string(::getpid()) + "_" + std::to_string(rd()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    db_ = dir_ / "milltwin.db";
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  fs::path dir_, db_;
};

// ---------------------------------------------------------------------------
// Opening, versioning, refusal
// ---------------------------------------------------------------------------

TEST_F(StoreTest, FreshDatabaseHasVersionWalAndSchema) {
  {
    Store s(db_.string());
    EXPECT_EQ(s.path(), db_.string());
    EXPECT_EQ(s.schema_version(), kSchemaVersion);
    EXPECT_EQ(kSchemaVersion, 9);
  }
  RawDb raw(db_);
  EXPECT_EQ(raw.i64("PRAGMA user_version"), kSchemaVersion);
  EXPECT_EQ(raw.i64("SELECT count(*) FROM pragma_table_info('twin_comparisons') WHERE name = 'contact'"), 1);
  EXPECT_EQ(raw.text("PRAGMA journal_mode"), "wal");
  std::set<std::string> names;
  raw.each("SELECT name FROM sqlite_schema WHERE type IN ('table', 'view')", [&](sqlite3_stmt* st) {
    names.insert(reinterpret_cast<const char*>(sqlite3_column_text(st, 0)));
  });
  for (const char* want :
       {"batches", "bursts", "gaps", "samples", "indicators", "torque_speed_law", "rolling", "burst_summary",
        "stream_samples", "stream_gaps", "twin_comparisons", "batch_state", "daemon_state", "stream_rollup_1s",
        "channel_indicators", "channel_rolling", "channel_samples", "stream_channels", "stream_channel_samples",
        "stream_channel_rollup_1s", "twin_tracks"})
    EXPECT_TRUE(names.count(want)) << want;
  // The two big tables are clustered on their primary key.
  EXPECT_NE(raw.text("SELECT sql FROM sqlite_schema WHERE name = 'samples'").find("WITHOUT ROWID"),
            std::string::npos);
  EXPECT_NE(raw.text("SELECT sql FROM sqlite_schema WHERE name = 'rolling'").find("WITHOUT ROWID"),
            std::string::npos);
}

TEST_F(StoreTest, ReopeningKeepsDataAndVersion) {
  std::int64_t batch_id = 0, burst_id = 0;
  {
    Store s(db_.string());
    batch_id = s.ensure_batch({"B1", "Union Process 01HD", "Al-MgO", 250.0, "softer"});
    auto b = make_burst("aaa", 100);
    burst_id = s.insert_burst(batch_id, b->rec).burst_id;
  }
  Store s(db_.string());
  EXPECT_EQ(s.schema_version(), kSchemaVersion);
  EXPECT_EQ(s.ensure_batch(named("B1")), batch_id);
  auto bursts = s.batch_bursts("B1");
  ASSERT_EQ(bursts.size(), 1u);
  EXPECT_EQ(bursts[0].burst_id, burst_id);
  EXPECT_EQ(counts(db_).samples, 100);
}

TEST_F(StoreTest, VersionOneFileMigratesToVersionTwoKeepingItsBursts) {
  std::int64_t batch_id = 0;
  {
    Store s(db_.string());
    batch_id = s.ensure_batch(named("B1"));
    auto b = make_burst("v1", 50);
    s.insert_burst(batch_id, b->rec);
  }
  {
    // Put the file back as version 1 wrote it: no stream tables, no twin comparisons, no named channels.
    RawDb raw(db_, SQLITE_OPEN_READWRITE);
    raw.exec(
        "DROP TABLE twin_tracks; "
        "DROP TABLE channel_indicators; DROP TABLE channel_rolling; DROP TABLE channel_samples; DROP TABLE stream_channels; "
        "DROP TABLE stream_channel_samples; DROP TABLE stream_channel_rollup_1s; "
        "DROP TABLE stream_rollup_1s; DROP TABLE batch_state; DROP TABLE daemon_state; DROP TABLE twin_comparisons; "
        "DROP TABLE stream_samples; DROP TABLE stream_gaps; PRAGMA user_version = 1;");
  }
  Store s(db_.string());
  EXPECT_EQ(s.schema_version(), kSchemaVersion);
  EXPECT_EQ(s.batch_bursts("B1").size(), 1u);
  EXPECT_EQ(counts(db_).samples, 50);
  const StreamSample x{1.0, 400, 4, 167};
  EXPECT_EQ(s.append_stream(batch_id, std::span<const StreamSample>(&x, 1), {}), 1);
}

TEST_F(StoreTest, TwinComparisonIsStoredOncePerBurst) {
  Store s(db_.string());
  const auto batch_id = s.ensure_batch(named("B1"));
  auto b = make_burst("tw", 20);
  const auto burst_id = s.insert_burst(batch_id, b->rec).burst_id;
  TwinComparisonRecord r{burst_id, 160, 17, 150, 40, 150.0 / 160, false, "mill.toml balls.count=30", 1.5,
                         "2026-01-01T00:00:00.000Z"};
  r.twin_motor_power_mean_W = 158;  // v4
  r.measured_power_sem_W = 3.5;
  s.insert_twin_comparison(r);
  {
    RawDb raw(db_);
    EXPECT_EQ(raw.i64("SELECT twin_motor_power_mean_W FROM twin_comparisons"), 158);
    EXPECT_EQ(raw.text("SELECT measured_power_sem_W FROM twin_comparisons"), "3.5");
  }
  r.ratio = 2;
  r.diverged = true;
  s.insert_twin_comparison(r);  // replaces
  RawDb raw(db_);
  EXPECT_EQ(raw.i64("SELECT count(*) FROM twin_comparisons"), 1);
  EXPECT_EQ(raw.i64("SELECT diverged FROM twin_comparisons"), 1);
  EXPECT_EQ(raw.text("SELECT config FROM twin_comparisons"), "mill.toml balls.count=30");
  r.burst_id = burst_id + 100;  // no such burst
  EXPECT_THROW(s.insert_twin_comparison(r), StoreError);
}

TEST_F(StoreTest, NewerSchemaIsRefusedNamingTheVersion) {
  {
    RawDb raw(db_, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE);
    raw.exec("CREATE TABLE future (x); PRAGMA user_version = 99;");
  }
  try {
    Store s(db_.string());
    FAIL() << "opened a database of schema version 99";
  } catch (const StoreError& e) {
    EXPECT_EQ(std::string(e.what()),
              db_.string() + ": schema version 99 is newer than this milltwin supports (" +
                  std::to_string(kSchemaVersion) + ")");
  }
  // Refused before anything was changed: still version 99, still a rollback journal.
  RawDb raw(db_);
  EXPECT_EQ(raw.i64("PRAGMA user_version"), 99);
  EXPECT_EQ(raw.text("PRAGMA journal_mode"), "delete");
}

TEST_F(StoreTest, NonDatabaseFileIsRefusedNamingThePath) {
  {
    std::ofstream f(db_);
    for (int i = 0; i < 100; ++i) f << "time_s,speed_rpm,torque_Nm,power_W\n";
  }
  const auto size_before = fs::file_size(db_);
  try {
    Store s(db_.string());
    FAIL() << "opened a CSV file as a database";
  } catch (const StoreError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(db_.string()), std::string::npos) << msg;
    EXPECT_NE(msg.find("file is not a database"), std::string::npos) << msg;
    EXPECT_EQ(msg, db_.string() + ": file is not a database");
  }
  EXPECT_EQ(fs::file_size(db_), size_before);
}

TEST_F(StoreTest, UnopenablePathIsRefusedNamingThePath) {
  const fs::path bad = dir_ / "no_such_dir" / "milltwin.db";
  try {
    Store s(bad.string());
    FAIL();
  } catch (const StoreError& e) {
    EXPECT_EQ(std::string(e.what()).rfind(bad.string() + ": ", 0), 0u) << e.what();
  }
}

TEST_F(StoreTest, TwoProcessesOpeningANewFileAtOnceBothMigrateSafely) {
  std::vector<std::thread> threads;
  std::atomic<int> ok{0};
  std::vector<std::string> errors(4);
  for (int i = 0; i < 4; ++i)
    threads.emplace_back([&, i] {
      try {
        Store s(db_.string());
        if (s.schema_version() == kSchemaVersion) ++ok;
      } catch (const std::exception& e) {
        errors[static_cast<std::size_t>(i)] = e.what();
      }
    });
  for (auto& t : threads) t.join();
  for (const auto& e : errors) EXPECT_EQ(e, "");
  EXPECT_EQ(ok.load(), 4);
}

// ---------------------------------------------------------------------------
// Batches
// ---------------------------------------------------------------------------

TEST_F(StoreTest, EnsureBatchInsertsThenFillsOnlyMissingFields) {
  Store s(db_.string());
  EXPECT_FALSE(s.batch("B1").has_value());
  const auto id = s.ensure_batch({"B1", std::nullopt, "Al-MgO", std::nullopt, std::nullopt});
  auto b = s.batch("B1");
  ASSERT_TRUE(b);
  EXPECT_EQ(b->name, "B1");
  EXPECT_FALSE(b->mill);
  EXPECT_EQ(b->material, "Al-MgO");
  EXPECT_FALSE(b->powder_mass_g);
  EXPECT_FALSE(b->powder_vs_media);

  // Fills what is missing; does not overwrite what is stored.
  EXPECT_EQ(s.ensure_batch({"B1", "Union Process 01HD", "Al-B4C", 250.5, "harder"}), id);
  b = s.batch("B1");
  ASSERT_TRUE(b);
  EXPECT_EQ(b->mill, "Union Process 01HD");
  EXPECT_EQ(b->material, "Al-MgO");
  EXPECT_EQ(b->powder_mass_g, 250.5);
  EXPECT_EQ(b->powder_vs_media, "harder");

  // Name only: nothing changes.
  EXPECT_EQ(s.ensure_batch(named("B1")), id);
  EXPECT_EQ(s.batch("B1")->mill, "Union Process 01HD");

  const auto id2 = s.ensure_batch(named("B2"));
  EXPECT_NE(id2, id);
  RawDb raw(db_);
  EXPECT_EQ(raw.i64("SELECT count(*) FROM batches"), 2);
  // created_utc is ISO-8601 UTC.
  const std::string created = raw.text("SELECT created_utc FROM batches WHERE name = 'B1'");
  EXPECT_EQ(created.size(), 24u) << created;
  EXPECT_EQ(created[10], 'T');
  EXPECT_EQ(created.back(), 'Z');
}

TEST_F(StoreTest, EnsureBatchRejectsBadValuesWithoutWritingAnything) {
  Store s(db_.string());
  EXPECT_THROW(s.ensure_batch(with_media("B1", "medium")), StoreError);
  EXPECT_FALSE(s.batch("B1"));
  EXPECT_THROW(s.ensure_batch(named("")), StoreError);
  RawDb raw(db_);
  EXPECT_EQ(raw.i64("SELECT count(*) FROM batches"), 0);
  // The store is still usable.
  EXPECT_GT(s.ensure_batch(with_media("B1", "softer")), 0);
}

// ---------------------------------------------------------------------------
// Bursts
// ---------------------------------------------------------------------------

TEST_F(StoreTest, InsertBurstRoundTripsEveryField) {
  Store s(db_.string());
  const auto batch_id = s.ensure_batch({"B1", "Union Process 01HD", "Al-MgO", 250.0, "softer"});
  auto b = make_burst("0123abcd", 2000, 42, 3.25);
  const auto res = s.insert_burst(batch_id, b->rec);
  EXPECT_FALSE(res.already_stored);
  EXPECT_GT(res.burst_id, 0);

  // Through the API.
  const auto stored = s.batch_bursts("B1");
  ASSERT_EQ(stored.size(), 1u);
  const StoredBurst& sb = stored[0];
  EXPECT_EQ(sb.burst_id, res.burst_id);
  EXPECT_EQ(sb.source_file, b->rec.source_file);
  EXPECT_EQ(sb.milling_time_h, 3.25);
  EXPECT_EQ(sb.samples, 2000);
  EXPECT_EQ(sb.gaps, 2);
  ASSERT_EQ(sb.channels.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    const auto& want = b->rec.channels[i];
    const auto& got = sb.channels[i];
    EXPECT_EQ(got.channel, want.channel);
    EXPECT_EQ(got.n, want.n);
    EXPECT_EQ(got.mean, want.mean);
    EXPECT_EQ(got.std, want.std);
    EXPECT_EQ(got.min, want.min);
    EXPECT_EQ(got.max, want.max);
    EXPECT_EQ(got.period_s, want.period_s);
  }
  EXPECT_EQ(sb.law.slope_Nm_per_rpm, b->rec.law.slope_Nm_per_rpm);
  EXPECT_EQ(sb.law.intercept_Nm, b->rec.law.intercept_Nm);
  EXPECT_EQ(sb.law.r2, b->rec.law.r2);
  EXPECT_EQ(sb.law.torque_rpm_corr, b->rec.law.torque_rpm_corr);
  EXPECT_EQ(sb.law.revolution_period_s, b->rec.law.revolution_period_s);
  EXPECT_EQ(sb.law.main_period_s, b->rec.law.main_period_s);
  EXPECT_EQ(sb.law.period_matches_revolution, true);

  // Through raw SQL.
  RawDb raw(db_);
  const std::string id = std::to_string(res.burst_id);
  raw.each("SELECT batch_id, source_file, content_sha256, milling_time_h, samples, gaps, missing_samples, "
           "sample_period_s, t0_s, duration_s, raw_samples_stored, imported_utc FROM bursts WHERE id = " + id,
           [&](sqlite3_stmt* st) {
             EXPECT_EQ(sqlite3_column_int64(st, 0), batch_id);
             EXPECT_EQ(std::string(reinterpret_cast<const char*>(sqlite3_column_text(st, 1))), b->rec.source_file);
             EXPECT_EQ(std::string(reinterpret_cast<const char*>(sqlite3_column_text(st, 2))), "0123abcd");
             EXPECT_EQ(sqlite3_column_double(st, 3), 3.25);
             EXPECT_EQ(sqlite3_column_int64(st, 4), 2000);
             EXPECT_EQ(sqlite3_column_int64(st, 5), 2);
             EXPECT_EQ(sqlite3_column_int64(st, 6), 7);
             EXPECT_EQ(sqlite3_column_double(st, 7), 0.001);
             EXPECT_EQ(sqlite3_column_double(st, 8), 12.0);
             EXPECT_EQ(sqlite3_column_double(st, 9), b->rec.duration_s);
             EXPECT_EQ(sqlite3_column_int64(st, 10), 1);
             const std::string imported = reinterpret_cast<const char*>(sqlite3_column_text(st, 11));
             EXPECT_EQ(imported.size(), 24u) << imported;
             EXPECT_EQ(imported.back(), 'Z');
           });

  std::size_t rows = 0;
  raw.each("SELECT idx, t_s, rpm, torque_Nm, power_W FROM samples WHERE burst_id = " + id + " ORDER BY idx",
           [&](sqlite3_stmt* st) {
             const auto i = static_cast<std::size_t>(sqlite3_column_int64(st, 0));
             ASSERT_EQ(i, rows);
             ASSERT_EQ(sqlite3_column_double(st, 1), b->t[i]);  // bit-exact
             ASSERT_EQ(sqlite3_column_double(st, 2), b->rpm[i]);
             ASSERT_EQ(sqlite3_column_double(st, 3), b->tq[i]);
             ASSERT_EQ(sqlite3_column_double(st, 4), b->pw[i]);
             ++rows;
           });
  EXPECT_EQ(rows, 2000u);

  std::vector<GapRecord> gaps;
  raw.each("SELECT t_start_s, t_end_s, missing_samples FROM gaps WHERE burst_id = " + id + " ORDER BY t_start_s",
           [&](sqlite3_stmt* st) {
             gaps.push_back({sqlite3_column_double(st, 0), sqlite3_column_double(st, 1),
                             sqlite3_column_int64(st, 2)});
           });
  ASSERT_EQ(gaps.size(), 2u);
  for (std::size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(gaps[i].t_start_s, b->rec.gaps[i].t_start_s);
    EXPECT_EQ(gaps[i].t_end_s, b->rec.gaps[i].t_end_s);
    EXPECT_EQ(gaps[i].missing_samples, b->rec.gaps[i].missing_samples);
  }

  std::size_t k = 0;
  raw.each("SELECT t_s, rpm_mean, rpm_std, torque_mean_Nm, torque_std_Nm, power_mean_W, power_std_W "
           "FROM rolling WHERE burst_id = " + id + " ORDER BY t_s",
           [&](sqlite3_stmt* st) {
             ASSERT_LT(k, b->rec.rolling.size());
             const RollingRecord& w = b->rec.rolling[k++];
             EXPECT_EQ(sqlite3_column_double(st, 0), w.t_s);
             EXPECT_EQ(sqlite3_column_double(st, 1), w.rpm_mean);
             EXPECT_EQ(sqlite3_column_double(st, 2), w.rpm_std);
             EXPECT_EQ(sqlite3_column_double(st, 3), w.torque_mean_Nm);
             EXPECT_EQ(sqlite3_column_double(st, 4), w.torque_std_Nm);
             EXPECT_EQ(sqlite3_column_double(st, 5), w.power_mean_W);
             EXPECT_EQ(sqlite3_column_double(st, 6), w.power_std_W);
           });
  EXPECT_EQ(k, 5u);

  std::size_t summary_rows = 0;
  raw.each("SELECT batch, mill, material, powder_mass_g, powder_vs_media, milling_time_h, samples, gaps, "
           "missing_samples, rpm_mean, rpm_std, rpm_period_s, torque_mean_Nm, torque_std_Nm, torque_period_s, "
           "power_mean_W, power_std_W, power_min_W, power_max_W, slope_Nm_per_rpm, intercept_Nm, r2, "
           "torque_rpm_corr, revolution_period_s, main_period_s, period_matches_revolution, source_file "
           "FROM burst_summary WHERE burst_id = " + id,
           [&](sqlite3_stmt* st) {
             ++summary_rows;
             auto txt = [&](int c) { return std::string(reinterpret_cast<const char*>(sqlite3_column_text(st, c))); };
             auto dbl = [&](int c) { return sqlite3_column_double(st, c); };
             EXPECT_EQ(txt(0), "B1");
             EXPECT_EQ(txt(1), "Union Process 01HD");
             EXPECT_EQ(txt(2), "Al-MgO");
             EXPECT_EQ(dbl(3), 250.0);
             EXPECT_EQ(txt(4), "softer");
             EXPECT_EQ(dbl(5), 3.25);
             EXPECT_EQ(sqlite3_column_int64(st, 6), 2000);
             EXPECT_EQ(sqlite3_column_int64(st, 7), 2);
             EXPECT_EQ(sqlite3_column_int64(st, 8), 7);
             EXPECT_EQ(dbl(9), 300.25);
             EXPECT_EQ(dbl(10), 2.875);
             EXPECT_EQ(sqlite3_column_type(st, 11), SQLITE_NULL);  // rpm had no period
             EXPECT_EQ(dbl(12), 40.125);
             EXPECT_EQ(dbl(13), 1.0625);
             EXPECT_EQ(dbl(14), 0.2001);
             EXPECT_EQ(dbl(15), 1250.5);
             EXPECT_EQ(dbl(16), 17.25);
             EXPECT_EQ(dbl(17), 1220.0);
             EXPECT_EQ(dbl(18), 1280.0);
             EXPECT_EQ(dbl(19), -0.0312);
             EXPECT_EQ(dbl(20), 49.5);
             EXPECT_EQ(dbl(21), 0.81);
             EXPECT_EQ(dbl(22), -0.9);
             EXPECT_EQ(dbl(23), 0.2);
             EXPECT_EQ(dbl(24), 0.2001);
             EXPECT_EQ(sqlite3_column_int64(st, 25), 1);
             EXPECT_EQ(txt(26), b->rec.source_file);
           });
  EXPECT_EQ(summary_rows, 1u);
}

TEST_F(StoreTest, BurstWithoutRawSamplesStoresIndicatorsOnly) {
  Store s(db_.string());
  const auto batch_id = s.ensure_batch(named("B1"));
  auto b = make_burst("noraw", 0);
  const auto res = s.insert_burst(batch_id, b->rec);
  RawDb raw(db_);
  EXPECT_EQ(raw.i64("SELECT raw_samples_stored FROM bursts WHERE id = " + std::to_string(res.burst_id)), 0);
  EXPECT_EQ(raw.i64("SELECT samples FROM bursts"), 1234);
  EXPECT_EQ(raw.i64("SELECT count(*) FROM samples"), 0);
  EXPECT_EQ(raw.i64("SELECT count(*) FROM indicators"), 3);
  EXPECT_EQ(raw.i64("SELECT count(*) FROM burst_summary WHERE power_mean_W = 1250.5"), 1);
}

TEST_F(StoreTest, UndefinedIndicatorsAreStoredAsNullAndReadBackAsNaN) {
  Store s(db_.string());
  const auto batch_id = s.ensure_batch(named("B1"));
  auto b = make_burst("nan", 10);
  b->rec.channels[0].std = kNaN;
  b->rec.law.revolution_period_s = kNaN;  // mean rpm <= 0
  b->rec.law.main_period_s = std::nullopt;
  b->rec.law.period_matches_revolution = false;
  b->rec.milling_time_h = std::nullopt;
  s.insert_burst(batch_id, b->rec);
  const auto stored = s.batch_bursts("B1");
  ASSERT_EQ(stored.size(), 1u);
  EXPECT_TRUE(std::isnan(stored[0].channels[0].std));
  EXPECT_TRUE(std::isnan(stored[0].law.revolution_period_s));
  EXPECT_FALSE(stored[0].law.main_period_s);
  EXPECT_FALSE(stored[0].law.period_matches_revolution);
  EXPECT_FALSE(stored[0].milling_time_h);
  RawDb raw(db_);
  EXPECT_EQ(raw.i64("SELECT count(*) FROM burst_summary WHERE rpm_std IS NULL AND revolution_period_s IS NULL "
                    "AND main_period_s IS NULL AND milling_time_h IS NULL"),
            1);
}

TEST_F(StoreTest, BatchBurstsOrderedByMillingTimeNullsLastThenId) {
  Store s(db_.string());
  const auto b1 = s.ensure_batch(named("B1"));
  const auto b2 = s.ensure_batch(named("B2"));
  std::vector<std::int64_t> ids;
  const std::vector<std::optional<double>> times = {2.0, std::nullopt, 1.0, 2.0, std::nullopt, 0.5};
  for (std::size_t i = 0; i < times.size(); ++i) {
    auto b = make_burst("sha" + std::to_string(i), 5, i, times[i]);
    ids.push_back(s.insert_burst(b1, b->rec).burst_id);
  }
  auto other = make_burst("other", 5, 99, 0.1);
  s.insert_burst(b2, other->rec);

  const auto got = s.batch_bursts("B1");
  ASSERT_EQ(got.size(), 6u);
  const std::vector<std::int64_t> want = {ids[5], ids[2], ids[0], ids[3], ids[1], ids[4]};
  for (std::size_t i = 0; i < want.size(); ++i) EXPECT_EQ(got[i].burst_id, want[i]) << i;
  for (const auto& b : got) EXPECT_EQ(b.channels.size(), 3u);
  EXPECT_EQ(s.batch_bursts("B2").size(), 1u);
  EXPECT_TRUE(s.batch_bursts("nope").empty());
}

TEST_F(StoreTest, DuplicateContentInSameBatchIsNotStoredTwice) {
  Store s(db_.string());
  const auto b1 = s.ensure_batch(named("B1"));
  const auto b2 = s.ensure_batch(named("B2"));
  auto b = make_burst("same-hash", 500);
  const auto first = s.insert_burst(b1, b->rec);
  EXPECT_FALSE(first.already_stored);
  const Counts before = counts(db_);

  b->rec.source_file = "renamed_copy.csv";  // same bytes under another name
  const auto again = s.insert_burst(b1, b->rec);
  EXPECT_TRUE(again.already_stored);
  EXPECT_EQ(again.burst_id, first.burst_id);
  EXPECT_EQ(counts(db_), before);

  const auto elsewhere = s.insert_burst(b2, b->rec);
  EXPECT_FALSE(elsewhere.already_stored);
  EXPECT_NE(elsewhere.burst_id, first.burst_id);
  const Counts after = counts(db_);
  EXPECT_EQ(after.bursts, before.bursts + 1);
  EXPECT_EQ(after.samples, before.samples + 500);
  EXPECT_EQ(after.indicators, before.indicators + 3);
}

// ---------------------------------------------------------------------------
// Atomicity
// ---------------------------------------------------------------------------

class StoreAtomicityTest : public StoreTest {
 protected:
  void SetUp() override {
    StoreTest::SetUp();
    store_ = std::make_unique<Store>(db_.string());
    batch_ = store_->ensure_batch(named("B1"));
    good_ = make_burst("good", 300);
    good_id_ = store_->insert_burst(batch_, good_->rec).burst_id;
    before_ = counts(db_);
  }
  // Nothing of the failed burst is visible, the earlier one is intact, and the
  // store still works afterwards.
  void expect_untouched(const std::string& failed_sha) {
    EXPECT_EQ(counts(db_), before_);
    RawDb raw(db_);
    EXPECT_EQ(raw.i64("SELECT count(*) FROM bursts WHERE content_sha256 = '" + failed_sha + "'"), 0);
    EXPECT_EQ(raw.i64("SELECT count(*) FROM samples WHERE burst_id = " + std::to_string(good_id_)), 300);
    EXPECT_EQ(raw.i64("SELECT count(*) FROM indicators WHERE burst_id = " + std::to_string(good_id_)), 3);
    auto later = make_burst("later-" + failed_sha, 50, 7);
    const auto res = store_->insert_burst(batch_, later->rec);
    EXPECT_FALSE(res.already_stored);
    EXPECT_EQ(counts(db_).samples, before_.samples + 50);
  }
  std::unique_ptr<Store> store_;
  std::int64_t batch_ = 0, good_id_ = 0;
  std::unique_ptr<OwnedBurst> good_;
  Counts before_{};
};

TEST_F(StoreAtomicityTest, SpansOfDifferentLengthsThrowBeforeWriting) {
  auto b = make_burst("short-power", 100);
  b->pw.pop_back();
  b->bind_spans();
  EXPECT_THROW(store_->insert_burst(batch_, b->rec), StoreError);
  expect_untouched("short-power");
}

TEST_F(StoreAtomicityTest, RawSampleCountDisagreeingWithSamplesThrows) {
  auto b = make_burst("miscount", 100);
  b->rec.samples = 99;
  EXPECT_THROW(store_->insert_burst(batch_, b->rec), StoreError);
  expect_untouched("miscount");
}

TEST_F(StoreAtomicityTest, DuplicateChannelFailsMidwayAndRollsBack) {
  auto b = make_burst("dup-channel", 100);
  b->rec.channels[2].channel = "rpm";
  try {
    store_->insert_burst(batch_, b->rec);
    FAIL();
  } catch (const StoreError& e) {
    const std::string msg = e.what();
    EXPECT_EQ(msg.rfind(db_.string() + ": ", 0), 0u) << msg;
    EXPECT_NE(msg.find("UNIQUE constraint failed"), std::string::npos) << msg;
    EXPECT_NE(msg.find(b->rec.source_file), std::string::npos) << msg;
  }
  expect_untouched("dup-channel");
}

// A named channel (v7) is stored in channel_indicators; one without a name is refused there.
TEST_F(StoreAtomicityTest, UnnamedChannelFailsMidwayAndRollsBack) {
  auto b = make_burst("bad-channel", 100);
  b->rec.channels[1].channel = "";
  EXPECT_THROW(store_->insert_burst(batch_, b->rec), StoreError);
  expect_untouched("bad-channel");
}

TEST_F(StoreAtomicityTest, DuplicateRollingTimeFailsMidwayAndRollsBack) {
  auto b = make_burst("dup-rolling", 100);
  b->rec.rolling.back().t_s = b->rec.rolling.front().t_s;
  EXPECT_THROW(store_->insert_burst(batch_, b->rec), StoreError);
  expect_untouched("dup-rolling");
}

TEST_F(StoreAtomicityTest, FailureInTheLastRawSampleRollsBackAllSamples) {
  auto b = make_burst("nan-sample", 5000);
  b->pw.back() = kNaN;  // binds as NULL: NOT NULL constraint, after 4999 rows were written
  try {
    store_->insert_burst(batch_, b->rec);
    FAIL();
  } catch (const StoreError& e) {
    EXPECT_NE(std::string(e.what()).find("NOT NULL constraint failed: samples.power_W"), std::string::npos)
        << e.what();
  }
  expect_untouched("nan-sample");
}

TEST_F(StoreAtomicityTest, FailureInsideAMultiRowSampleChunkRollsBack) {
  auto b = make_burst("nan-mid", 5000);
  b->rpm[2500] = kNaN;  // inside a chunk of the many-rows-per-statement insert
  try {
    store_->insert_burst(batch_, b->rec);
    FAIL();
  } catch (const StoreError& e) {
    EXPECT_NE(std::string(e.what()).find("NOT NULL constraint failed: samples.rpm"), std::string::npos) << e.what();
  }
  expect_untouched("nan-mid");
}

TEST_F(StoreAtomicityTest, UnknownBatchIsAForeignKeyError) {
  auto b = make_burst("orphan", 10);
  try {
    store_->insert_burst(batch_ + 1000, b->rec);
    FAIL();
  } catch (const StoreError& e) {
    EXPECT_NE(std::string(e.what()).find("FOREIGN KEY"), std::string::npos) << e.what();
  }
  expect_untouched("orphan");
}

TEST_F(StoreAtomicityTest, WaitsForAnotherWriterThenSucceeds) {
  std::promise<void> locked;
  std::thread other([&] {
    RawDb w(db_, SQLITE_OPEN_READWRITE);
    w.exec("BEGIN IMMEDIATE");
    locked.set_value();
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    w.exec("COMMIT");
  });
  locked.get_future().wait();
  auto b = make_burst("after-wait", 100);
  const auto t0 = std::chrono::steady_clock::now();
  const auto res = store_->insert_burst(batch_, b->rec);
  const auto waited = std::chrono::steady_clock::now() - t0;
  other.join();
  EXPECT_FALSE(res.already_stored);
  EXPECT_GE(waited, std::chrono::milliseconds(200));
  EXPECT_EQ(counts(db_).samples, before_.samples + 100);
}

TEST_F(StoreAtomicityTest, AnotherWriterHoldingTheLockPastTheBusyTimeoutFailsCleanly) {
  RawDb w(db_, SQLITE_OPEN_READWRITE);
  w.exec("BEGIN IMMEDIATE");
  w.exec("INSERT INTO batches (name) VALUES ('uncommitted')");
  auto b = make_burst("locked-out", 100);
  const auto t0 = std::chrono::steady_clock::now();
  try {
    store_->insert_burst(batch_, b->rec);
    FAIL();
  } catch (const StoreError& e) {
    EXPECT_NE(std::string(e.what()).find("database is locked"), std::string::npos) << e.what();
  }
  EXPECT_GE(std::chrono::steady_clock::now() - t0, std::chrono::milliseconds(4500));  // busy_timeout 5000 ms
  w.exec("ROLLBACK");
  expect_untouched("locked-out");
}

// ---------------------------------------------------------------------------
// Readers through the sqlite3 shell while a writer inserts
// ---------------------------------------------------------------------------

std::string shell_quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

bool run_capture(const std::string& cmd, std::string& out) {
  FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) return false;
  char buf[4096];
  out.clear();
  while (std::size_t got = std::fread(buf, 1, sizeof buf, p)) out.append(buf, got);
  return ::pclose(p) == 0;
}

TEST_F(StoreTest, ShellReadersSeeConsistentDataWhileAWriterInserts) {
  if (std::system("command -v sqlite3 >/dev/null 2>&1") != 0) GTEST_SKIP() << "sqlite3 shell not on PATH";

  { Store init(db_.string()); }  // schema in place before the first reader
  std::atomic<bool> stop{false};
  std::atomic<int> written{0};
  std::string writer_error;
  std::thread writer([&] {
    try {
      Store s(db_.string());
      const auto batch = s.ensure_batch(named("B1"));
      // Bounded: at most 1000 bursts of 500..800 samples, paced a little so that
      // the readers' full-table counts stay cheap.
      for (int i = 0; !stop && i < 1000; ++i) {
        std::string sha = "w";
        sha += std::to_string(i);
        auto b = make_burst(sha, 500 + static_cast<std::size_t>(i % 7) * 50, static_cast<std::uint64_t>(i), 0.1 * i);
        s.insert_burst(batch, b->rec);
        ++written;
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
      }
    } catch (const std::exception& e) {
      writer_error = e.what();
    }
  });

  // One SELECT is one read transaction: a snapshot. Columns: bursts, bursts that
  // are inconsistent, sample rows minus the sample count the bursts announce.
  const std::string query =
      "SELECT (SELECT count(*) FROM bursts),"
      " (SELECT count(*) FROM bursts b WHERE"
      "   (b.raw_samples_stored = 1 AND (SELECT count(*) FROM samples s WHERE s.burst_id = b.id) <> b.samples)"
      "   OR (SELECT count(*) FROM indicators i WHERE i.burst_id = b.id) <> 3"
      "   OR (SELECT count(*) FROM torque_speed_law l WHERE l.burst_id = b.id) <> 1"
      "   OR (SELECT count(*) FROM gaps g WHERE g.burst_id = b.id) <> b.gaps),"
      " (SELECT count(*) FROM samples) - (SELECT coalesce(sum(samples), 0) FROM bursts WHERE raw_samples_stored = 1),"
      " (SELECT count(*) FROM burst_summary WHERE power_mean_W IS NULL OR torque_std_Nm IS NULL);";
  const std::string cmd =
      "sqlite3 -readonly -cmd '.timeout 5000' " + shell_quote(db_.string()) + " " + shell_quote(query) + " 2>&1";

  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  std::set<long long> totals_seen;
  long long last_total = -1;
  int reads = 0;
  for (; reads < 40 && std::chrono::steady_clock::now() < deadline && writer_error.empty(); ++reads) {
    std::string out;
    ASSERT_TRUE(run_capture(cmd, out)) << out;
    long long total = -1, bad = -1, extra_samples = -1, incomplete = -1;
    char sep1 = 0, sep2 = 0, sep3 = 0;
    std::istringstream in(out);
    in >> total >> sep1 >> bad >> sep2 >> extra_samples >> sep3 >> incomplete;
    ASSERT_TRUE(in && sep1 == '|' && sep2 == '|' && sep3 == '|') << out;
    EXPECT_EQ(bad, 0) << "inconsistent bursts seen: " << out;
    EXPECT_EQ(extra_samples, 0) << out;
    EXPECT_EQ(incomplete, 0) << out;
    EXPECT_GE(total, last_total) << "a reader saw bursts disappear";
    last_total = total;
    totals_seen.insert(total);
  }
  const int written_while_reading = written.load();
  stop = true;
  writer.join();
  std::printf("%d shell reads, %zu distinct burst counts seen, %d bursts written meanwhile\n", reads,
              totals_seen.size(), written_while_reading);
  EXPECT_EQ(writer_error, "");
  EXPECT_GE(reads, 10);
  EXPECT_GE(totals_seen.size(), 2u) << "the readers never overlapped the writer";
  EXPECT_GT(written.load(), 0);

  // Final state, through the store itself.
  Store s(db_.string());
  const auto all = s.batch_bursts("B1");
  EXPECT_EQ(static_cast<int>(all.size()), written.load());
  for (const auto& b : all) EXPECT_EQ(b.channels.size(), 3u);
}

}  // namespace

// Schema v4: a v3 file's stream gaps survive the rebuild of stream_gaps, which then
// takes the new reasons; a batch state and the daemon's keys round-trip.
TEST_F(StoreTest, VersionThreeFileMigratesToFourKeepingGapsAndTakingNewReasons) {
  {
    Store s(db_.string());
    const auto b = s.ensure_batch({"live", {}, {}, {}, {}});
    const StreamGap g{10.0, 10.5, 499, "fault"};
    s.append_stream(b, {}, std::span<const StreamGap>(&g, 1));
  }
  {
    RawDb raw(db_, SQLITE_OPEN_READWRITE);
    // back to version 3: what versions 4 to 9 added goes
    raw.exec("ALTER TABLE twin_comparisons DROP COLUMN contact; "
        "DROP TABLE twin_tracks; DROP TABLE channel_indicators; DROP TABLE channel_rolling; DROP TABLE channel_samples; DROP TABLE stream_channels; "
        "DROP TABLE stream_channel_samples; DROP TABLE stream_channel_rollup_1s; "
        "DROP TABLE stream_rollup_1s; DROP TABLE batch_state; DROP TABLE daemon_state; "
        "ALTER TABLE twin_comparisons DROP COLUMN twin_motor_power_mean_W; "
        "ALTER TABLE twin_comparisons DROP COLUMN twin_motor_power_std_W; "
        "ALTER TABLE twin_comparisons DROP COLUMN twin_motor_power_sem_W; "
        "ALTER TABLE twin_comparisons DROP COLUMN measured_power_sem_W; PRAGMA user_version = 3;");
  }
  Store s(db_.string());
  EXPECT_EQ(s.schema_version(), kSchemaVersion);
  const auto b = s.ensure_batch({"live", {}, {}, {}, {}});
  EXPECT_EQ(s.stream_counts(b).gaps, 1);
  EXPECT_EQ(s.stream_counts(b).missing_samples, 499);
  for (const char* reason : {"bad_answer", "invalid", "out_of_range", "restart"}) {
    const StreamGap g{11.0, 11.5, 1, reason};
    EXPECT_NO_THROW(s.append_stream(b, {}, std::span<const StreamGap>(&g, 1))) << reason;
  }
  const StreamGap unknown{12.0, 12.5, 1, "gremlins"};
  EXPECT_THROW(s.append_stream(b, {}, std::span<const StreamGap>(&unknown, 1)), StoreError);
  EXPECT_FALSE(s.batch_state(b));
  BatchState st;
  st.batch_id = b;
  st.started_t_s = 1000;
  st.started_by = "api";
  st.material = "Al-MgO";
  st.powder_mass_g = 50;
  st.energy_J = 3600;
  st.milling_s = 12.5;
  st.downtime_s = 0.25;
  st.restarts = 2;
  st.last_t_s = 1012.5;
  st.updated_t_s = 1013;
  s.save_batch_state(st);
  const auto back = s.batch_state(b);
  ASSERT_TRUE(back);
  EXPECT_EQ(back->started_by, "api");
  EXPECT_EQ(*back->material, "Al-MgO");
  EXPECT_DOUBLE_EQ(back->energy_J, 3600);
  EXPECT_DOUBLE_EQ(back->milling_s, 12.5);
  EXPECT_EQ(back->restarts, 2);
  EXPECT_FALSE(back->reference_Wh_per_g);
  EXPECT_FALSE(s.daemon_value("active_batch"));
  s.set_daemon_value("active_batch", "live");
  s.set_daemon_value("active_batch", "next");
  EXPECT_EQ(*s.daemon_value("active_batch"), "next");
}

// ---------------------------------------------------------------------------
// Named channels (schema v7)
// ---------------------------------------------------------------------------

// A burst's named channel goes where the three's go, in its own tables: indicators with
// its unit, rolling rows, raw samples; read back after the three; replaced with the burst.
TEST_F(StoreTest, NamedChannelsOfABurstAreStoredReadBackAndReplaced) {
  Store s(db_.string());
  const auto batch = s.ensure_batch(named("B1"));
  auto b = make_burst("named", 40);
  std::vector<double> temp;
  for (std::size_t i = 0; i < 40; ++i) temp.push_back(25.0 + 0.01 * static_cast<double>(i));
  ChannelRecord t{"vial_temperature_C", 40, 25.195, 0.117, 25.0, 25.39, std::nullopt};
  t.unit = "C";
  b->rec.channels.push_back(t);
  b->rec.channel_rolling = {{"vial_temperature_C", 12.01, 25.1, 0.03}, {"vial_temperature_C", 12.02, 25.2, 0.03}};
  b->rec.channel_samples = {{"vial_temperature_C", temp}};
  const auto id = s.insert_burst(batch, b->rec).burst_id;

  RawDb raw(db_);
  EXPECT_EQ(raw.i64("SELECT count(*) FROM indicators WHERE burst_id = " + std::to_string(id)), 3);
  EXPECT_EQ(raw.i64("SELECT count(*) FROM channel_indicators WHERE unit = 'C'"), 1);
  EXPECT_EQ(raw.i64("SELECT count(*) FROM channel_rolling"), 2);
  EXPECT_EQ(raw.i64("SELECT count(*) FROM channel_samples"), 40);
  EXPECT_EQ(raw.i64("SELECT count(*) FROM channel_samples c JOIN samples s ON s.burst_id = c.burst_id AND s.idx = c.idx "
                    "WHERE c.value = 25.0 + 0.01 * s.idx"),
            40);
  const auto back = s.batch_bursts("B1");
  ASSERT_EQ(back.size(), 1u);
  ASSERT_EQ(back[0].channels.size(), 4u);
  EXPECT_EQ(back[0].channels[0].channel, "rpm");  // the three first, in their order
  EXPECT_EQ(back[0].channels[3].channel, "vial_temperature_C");
  EXPECT_EQ(back[0].channels[3].unit, "C");
  EXPECT_DOUBLE_EQ(back[0].channels[3].mean, 25.195);
  EXPECT_EQ(back[0].channels[0].unit, "");

  // Raw samples of another length than t_s: refused before anything is written.
  b->rec.channel_samples = {{"vial_temperature_C", std::span<const double>(temp).first(39)}};
  EXPECT_THROW(s.insert_burst(batch, b->rec, true), StoreError);
  // Replaced with the burst: the old rows go.
  b->rec.channel_samples = {{"vial_temperature_C", temp}};
  EXPECT_TRUE(s.insert_burst(batch, b->rec, true).replaced);
  EXPECT_EQ(raw.i64("SELECT count(*) FROM channel_samples"), 40);
  EXPECT_EQ(raw.i64("SELECT count(*) FROM channel_indicators"), 1);
  EXPECT_EQ(raw.i64("SELECT count(*) FROM channel_rolling"), 2);
}

// The stream's named channels: samples beside stream_samples, the 1 s rollup (pooled when
// a second is stored twice, as after a restart), read back in windows, and retention.
TEST_F(StoreTest, NamedChannelsOfTheStreamAreStoredRolledUpAndKept) {
  Store s(db_.string());
  const auto b = s.ensure_batch(named("live"));
  const std::vector<StreamChannel> channels{{"vial_temperature_C", "C"}, {"motor_current_A", "A"}};
  std::vector<StreamSample> x;
  for (int i = 0; i < 10; ++i) {
    StreamSample v{1000.0 + i * 0.1, 400.0, 3.5, 150.0};
    v.named[0] = 30.0 + i;
    v.named[1] = 12.0;
    x.push_back(v);
  }
  RollupRow first{1000, 6, {}, {}, {}};
  first.named[0] = {32.5, 30.0, 35.0, 1.8708286933869707};  // samples 30..35
  first.named[1] = {12.0, 12.0, 12.0, 0.0};
  EXPECT_EQ(s.append_stream(b, x, {}, std::span<const RollupRow>(&first, 1), channels), 10);
  // The rest of that second, stored as a second row of it: pooled into one.
  RollupRow rest{1000, 4, {}, {}, {}};
  rest.named[0] = {37.5, 36.0, 39.0, 1.2909944487358056};  // samples 36..39
  rest.named[1] = {12.0, 12.0, 12.0, 0.0};
  s.append_stream(b, {}, {}, std::span<const RollupRow>(&rest, 1), channels);

  const auto stored = s.stream_channels(b);
  ASSERT_EQ(stored.size(), 2u);
  EXPECT_EQ(stored[0].name, "motor_current_A");  // by name
  EXPECT_EQ(stored[1].unit, "C");
  const auto r = s.channel_rollup_window(b, "vial_temperature_C", 999, 1001);
  ASSERT_EQ(r.size(), 1u);
  EXPECT_EQ(r[0].n, 10);
  EXPECT_DOUBLE_EQ(r[0].stats.mean, 34.5);
  EXPECT_DOUBLE_EQ(r[0].stats.min, 30.0);
  EXPECT_DOUBLE_EQ(r[0].stats.max, 39.0);
  EXPECT_NEAR(r[0].stats.std, 3.0276503540974917, 1e-12);  // the std of 30..39
  const auto w = s.stream_window(b, 1000.25, 1000.55, channels);
  ASSERT_EQ(w.size(), 3u);
  EXPECT_DOUBLE_EQ(w[0].named[0], 33.0);
  EXPECT_DOUBLE_EQ(w[2].named[1], 12.0);
  EXPECT_DOUBLE_EQ(s.stream_window(b, 1000.25, 1000.55)[0].named[0], 0.0);  // not asked for
  EXPECT_EQ(s.delete_stream_before(b, 1000.45), 5);
  RawDb raw(db_);
  EXPECT_EQ(raw.i64("SELECT count(*) FROM stream_channel_samples"), 10);  // 5 left of each
  EXPECT_EQ(s.delete_rollup_before(b, 1001), 1);
  EXPECT_EQ(raw.i64("SELECT count(*) FROM stream_channel_rollup_1s"), 0);
  // More channels than a sample carries: refused, naming the limit.
  std::vector<StreamChannel> many(kMaxNamedChannels + 1, {"x_V", "V"});
  EXPECT_THROW(s.append_stream(b, x, {}, {}, many), StoreError);
}

// ---------------------------------------------------------------------------
// The dynamic twin's fits (schema v8)
// ---------------------------------------------------------------------------

namespace {

TwinTrackRecord track_row(std::int64_t burst_id, std::optional<double> t_h, double value, double sigma) {
  TwinTrackRecord r;
  r.burst_id = burst_id;
  r.key = "contact.ball_ball.rolling_friction";
  r.milling_time_h = t_h;
  r.value = value;
  r.sigma = sigma;
  r.chi2 = 1.5;
  r.dof = 2;
  r.chi2_span = 40;
  r.identifiable = true;
  r.start = 0.05;
  r.lo = 0.01;
  r.hi = 0.2;
  r.evaluations = 8;
  r.wall_s = 3.5;
  r.created_utc = "2026-01-01T00:00:00.000Z";
  return r;
}

}  // namespace

// A v7 file (the last before twin_tracks) with bursts, their samples and a twin comparison
// upgrades to v8 keeping every row; the new table then takes a burst's fit, read back by
// batch in milling-time order; replacing a burst takes its rows with it.
TEST_F(StoreTest, VersionSevenFileMigratesToEightKeepingEveryRowAndTakesTwinTracks) {
  std::int64_t batch = 0, first = 0, second = 0;
  {
    Store s(db_.string());
    batch = s.ensure_batch(named("B1"));
    auto a = make_burst("v7a", 30);
    a->rec.milling_time_h = 2.0;
    auto b = make_burst("v7b", 40, 2);
    b->rec.milling_time_h = 1.0;
    first = s.insert_burst(batch, a->rec).burst_id;
    second = s.insert_burst(batch, b->rec).burst_id;
    TwinComparisonRecord r{first, 160, 17, 150, 40, 150.0 / 160, false, "mill.toml", 1.5, "2026-01-01T00:00:00.000Z"};
    s.insert_twin_comparison(r);
  }
  const auto before = counts(db_);
  {
    RawDb raw(db_, SQLITE_OPEN_READWRITE);
    raw.exec("ALTER TABLE twin_comparisons DROP COLUMN contact; DROP TABLE twin_tracks; "
             "PRAGMA user_version = 7;");  // as version 7 left it
  }
  {
    RawDb raw(db_);
    EXPECT_EQ(raw.i64("SELECT count(*) FROM sqlite_schema WHERE name = 'twin_tracks'"), 0);
  }
  Store s(db_.string());
  EXPECT_EQ(s.schema_version(), kSchemaVersion);  // through 8 to the newest
  const auto after = counts(db_);
  EXPECT_EQ(after.bursts, before.bursts);
  EXPECT_EQ(after.samples, before.samples);
  EXPECT_EQ(s.batch_bursts("B1").size(), 2u);
  {
    RawDb raw(db_);
    EXPECT_EQ(raw.i64("SELECT count(*) FROM twin_comparisons"), 1);
    EXPECT_EQ(raw.i64("SELECT count(*) FROM twin_tracks"), 0);
  }
  EXPECT_TRUE(s.twin_track("B1").empty());
  s.insert_twin_track(track_row(first, 2.0, 0.07, 0.004));
  auto flat = track_row(second, 1.0, 0.11, kNaN);
  flat.identifiable = false;
  flat.why = "no uncertainty";
  s.insert_twin_track(flat);
  s.insert_twin_track(track_row(first, 2.0, 0.072, 0.004));  // replaces the burst's row for that key
  const auto rows = s.twin_track("B1");
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0].burst_id, second);  // by milling time
  EXPECT_FALSE(rows[0].identifiable);
  EXPECT_TRUE(std::isnan(rows[0].sigma));
  EXPECT_EQ(rows[0].why, "no uncertainty");
  EXPECT_EQ(rows[1].burst_id, first);
  EXPECT_DOUBLE_EQ(rows[1].value, 0.072);
  EXPECT_DOUBLE_EQ(rows[1].sigma, 0.004);
  EXPECT_DOUBLE_EQ(*rows[1].milling_time_h, 2.0);
  EXPECT_EQ(rows[1].key, "contact.ball_ball.rolling_friction");
  EXPECT_EQ(rows[1].why, "");
  EXPECT_TRUE(s.twin_track("other").empty());
  // a row for no burst is refused; a burst replaced takes its row along
  EXPECT_THROW(s.insert_twin_track(track_row(second + 100, 3.0, 0.1, 0.01)), StoreError);
  auto again = make_burst("v7a", 30);
  again->rec.milling_time_h = 2.0;
  EXPECT_TRUE(s.insert_burst(batch, again->rec, true).replaced);
  EXPECT_EQ(s.twin_track("B1").size(), 1u);
}

// ---------------------------------------------------------------------------
// The contact models a twin comparison ran with (schema v9)
// ---------------------------------------------------------------------------

namespace {

// Every v8 column of every twin_comparisons row, quoted (NULLs too), in burst order.
std::string v8_comparison_rows(const fs::path& db) {
  RawDb raw(db);
  return raw.text(
      "SELECT group_concat(row, ' | ') FROM (SELECT quote(burst_id) || ',' || quote(measured_power_mean_W) || ',' || "
      "quote(measured_power_std_W) || ',' || quote(twin_dissipated_mean_W) || ',' || quote(twin_dissipated_std_W) || ',' || "
      "quote(ratio) || ',' || quote(diverged) || ',' || quote(config) || ',' || quote(wall_s) || ',' || "
      "quote(created_utc) || ',' || quote(twin_motor_power_mean_W) || ',' || quote(twin_motor_power_std_W) || ',' || "
      "quote(twin_motor_power_sem_W) || ',' || quote(measured_power_sem_W) AS row FROM twin_comparisons ORDER BY burst_id)");
}

}  // namespace

// A v8 file (the last before twin_comparisons.contact) with bursts, two twin comparisons and
// a twin track upgrades to v9 keeping every row and value; the old rows' contact is NULL.
// A new comparison then stores its contact JSON; one without stores NULL.
TEST_F(StoreTest, VersionEightFileMigratesToNineKeepingEveryRowWithContactNull) {
  std::int64_t batch = 0, first = 0, second = 0;
  {
    Store s(db_.string());
    batch = s.ensure_batch(named("B1"));
    auto a = make_burst("v8a", 30);
    auto b = make_burst("v8b", 40, 2, 2.5);
    first = s.insert_burst(batch, a->rec).burst_id;
    second = s.insert_burst(batch, b->rec).burst_id;
    TwinComparisonRecord r{first, 160, 17, 150, 40, 158.0 / 160, false, "mill.toml", 1.5, "2026-01-01T00:00:00.000Z"};
    r.twin_motor_power_mean_W = 158;
    r.twin_motor_power_std_W = 30;
    r.twin_motor_power_sem_W = 4.25;
    r.measured_power_sem_W = 3.5;
    s.insert_twin_comparison(r);
    TwinComparisonRecord old{second, 170, 18, 140, 41, kNaN, true, "mill.toml balls.count=30", 2.5,
                             "2026-01-02T00:00:00.000Z"};  // NaN ratio: NULL
    s.insert_twin_comparison(old);
    s.insert_twin_track(track_row(first, 1.5, 0.07, 0.004));
  }
  {
    RawDb raw(db_, SQLITE_OPEN_READWRITE);
    raw.exec("ALTER TABLE twin_comparisons DROP COLUMN contact; PRAGMA user_version = 8;");  // as version 8 left it
  }
  const auto before = counts(db_);
  const std::string rows_before = v8_comparison_rows(db_);
  {
    RawDb raw(db_);
    EXPECT_EQ(raw.i64("PRAGMA user_version"), 8);
    EXPECT_EQ(raw.i64("SELECT count(*) FROM pragma_table_info('twin_comparisons') WHERE name = 'contact'"), 0);
    EXPECT_EQ(raw.i64("SELECT count(*) FROM twin_comparisons"), 2);
  }
  ASSERT_NE(rows_before.find("'mill.toml balls.count=30'"), std::string::npos) << rows_before;
  ASSERT_NE(rows_before.find("NULL"), std::string::npos) << rows_before;  // the NaN ratio

  Store s(db_.string());
  EXPECT_EQ(s.schema_version(), 9);
  EXPECT_EQ(kSchemaVersion, 9);
  EXPECT_EQ(counts(db_), before);
  EXPECT_EQ(v8_comparison_rows(db_), rows_before);
  {
    RawDb raw(db_);
    EXPECT_EQ(raw.i64("PRAGMA user_version"), 9);
    EXPECT_EQ(raw.text("SELECT type FROM pragma_table_info('twin_comparisons') WHERE name = 'contact'"), "TEXT");
    EXPECT_EQ(raw.i64("SELECT count(*) FROM twin_comparisons"), 2);
    EXPECT_EQ(raw.i64("SELECT count(*) FROM twin_comparisons WHERE contact IS NULL"), 2);
    EXPECT_EQ(raw.i64("SELECT count(*) FROM twin_tracks"), 1);
    EXPECT_EQ(raw.text("PRAGMA integrity_check"), "ok");
  }
  EXPECT_EQ(s.twin_track("B1").size(), 1u);

  // A v9 comparison stores its contact object as given; a record without one stores NULL.
  const std::string contact =
      R"({"coating":"AlMgO","ball_ball":{"normal_model":"hertz","cohesion":"none","rolling_model":"own",)"
      R"("restitution":0.6,"static_friction":0.3,"rolling_friction":0.05},"ball_wall":{"normal_model":"hertz",)"
      R"("cohesion":"none","rolling_model":"own","restitution":0.6,"static_friction":0.3,"rolling_friction":0.05}})";
  TwinComparisonRecord r{second, 171, 18, 141, 41, 1.0, false, "mill.toml", 2.5, "2026-01-03T00:00:00.000Z"};
  r.contact = contact;
  s.insert_twin_comparison(r);  // replaces the second burst's row
  auto c = make_burst("v9c", 20, 3, 3.5);
  const auto third = s.insert_burst(batch, c->rec).burst_id;
  TwinComparisonRecord none{third, 150, 10, 140, 20, 1.0, false, "mill.toml", 1.0, "2026-01-04T00:00:00.000Z"};
  s.insert_twin_comparison(none);
  RawDb raw(db_);
  EXPECT_EQ(raw.text("SELECT contact FROM twin_comparisons WHERE burst_id = " + std::to_string(second)), contact);
  EXPECT_EQ(raw.text("SELECT json_extract(contact, '$.ball_wall.restitution') FROM twin_comparisons WHERE burst_id = " +
                     std::to_string(second)),
            "0.6");
  EXPECT_EQ(raw.text("SELECT contact FROM twin_comparisons WHERE burst_id = " + std::to_string(first)), "<NULL>");
  EXPECT_EQ(raw.text("SELECT contact FROM twin_comparisons WHERE burst_id = " + std::to_string(third)), "<NULL>");
}
