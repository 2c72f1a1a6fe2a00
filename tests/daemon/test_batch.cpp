// The batch survives the service: its state is persisted and resumed after a restart
// (also after kill -9), POST /api/batch starts a new one, a stopped mill does not
// mill, and bursts never overlap.
#include "harness.hpp"

using namespace harness;
using namespace std::chrono_literals;

namespace {

class BatchTest : public DaemonHarness {
 protected:
  std::unique_ptr<Proc> peer(const std::string& mode) {
    const fs::path stats = dir_ / "peer.stats";
    fs::remove(stats);
    auto p = std::make_unique<Proc>(
        std::vector<std::string>{"/usr/bin/python3", std::string(MILLTWIN_SOURCE_DIR) + "/tests/daemon/raw_peer.py",
                                 std::to_string(modbus_port_), mode, "0", stats.string()},
        dir_ / "peer.log");
    EXPECT_TRUE(eventually([&] { return fs::exists(stats); }, 20s)) << read_file(dir_ / "peer.log");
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

}  // namespace

TEST_F(BatchTest, ARestartResumesTheBatchAndRecordsTheDowntimeAsAGap) {
  auto sim = simulator();
  auto d = daemon();
  ASSERT_TRUE(eventually([&] {
    const auto j = latest();
    return j.contains("batch_state") && j["batch_state"]["milling_time_s"].get<double>() > 1.0;
  })) << read_file(dir_ / "milltwind.log");
  int code = 0;
  http("/api/dose?reference_Wh_per_g=2&powder_mass_g=25", "POST", &code);  // the batch's own values
  ASSERT_EQ(code, 200);
  std::this_thread::sleep_for(300ms);  // a few flushes: the state is saved at each
  const auto before = latest();
  const double since = before["batch_state"]["since_t_s"].get<double>();
  d->signal(SIGKILL);  // as a watchdog restart would: no orderly shutdown
  ASSERT_EQ(d->wait(10s), 128 + SIGKILL);
  std::this_thread::sleep_for(500ms);
  d = daemon();
  ASSERT_TRUE(eventually([&] {
    const auto j = latest();
    return j.contains("batch_state") && j["batch_state"]["restarts"] == 1 && j["last_sample"].is_object();
  })) << read_file(dir_ / "milltwind.log");
  const auto after = latest();
  EXPECT_EQ(after["batch"], "live");
  EXPECT_DOUBLE_EQ(after["batch_state"]["since_t_s"].get<double>(), since);
  EXPECT_GE(after["batch_state"]["milling_time_s"].get<double>(),
            before["batch_state"]["milling_time_s"].get<double>() - 0.3);  // at most a flush lost to kill -9
  EXPECT_GT(after["batch_state"]["downtime_s"].get<double>(), 0.4);
  EXPECT_LT(after["batch_state"]["downtime_s"].get<double>(), 30);
  EXPECT_GE(after["dose"]["energy_Wh"].get<double>(), 0.8 * before["dose"]["energy_Wh"].get<double>());
  EXPECT_EQ(after["dose"]["powder_mass_g"].get<double>(), 25.0);  // not the config's 50
  EXPECT_EQ(after["dose"]["reference_Wh_per_g"].get<double>(), 2.0);
  d->signal(SIGTERM);
  ASSERT_EQ(d->wait(20s), 0);
  EXPECT_EQ(query(db_, "SELECT count(*) FROM stream_gaps WHERE reason = 'restart'"), 1);
  // The gap runs from the last sample stored before the kill to the first one after it.
  const double gap_start = query(db_, "SELECT t_start_s FROM stream_gaps WHERE reason = 'restart'");
  const double gap_end = query(db_, "SELECT t_end_s FROM stream_gaps WHERE reason = 'restart'");
  EXPECT_EQ(query(db_, "SELECT count(*) FROM stream_samples WHERE t_s > " + std::to_string(gap_start + 1e-4) +
                           " AND t_s < " + std::to_string(gap_end - 1e-4)),
            0);
  EXPECT_GT(gap_end - gap_start, 0.4);
  EXPECT_EQ(query(db_, "SELECT restarts FROM batch_state"), 1);
}

TEST_F(BatchTest, PostBatchStartsANewBatchThatSurvivesARestart) {
  auto sim = simulator();
  auto d = daemon();
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_samples_committed_total") > 500; }))
      << read_file(dir_ / "milltwind.log");
  int code = 0;
  http("/api/batch?name=second&material=Al-MgO&powder_mass_g=30&reference_Wh_per_g=1.5", "POST", &code);
  ASSERT_EQ(code, 202);
  ASSERT_TRUE(eventually([&] { return latest()["batch"] == "second"; })) << read_file(dir_ / "milltwind.log");
  auto j = latest();
  EXPECT_EQ(j["batch_state"]["started_by"], "api");
  EXPECT_EQ(j["batch_state"]["material"], "Al-MgO");
  EXPECT_EQ(j["dose"]["powder_mass_g"].get<double>(), 30.0);
  EXPECT_EQ(j["dose"]["reference_Wh_per_g"].get<double>(), 1.5);
  http("/api/batch?name=second", "POST", &code);
  EXPECT_EQ(code, 409);  // exists
  http("/api/batch?name=third&powder_mass_g=1e-300", "POST", &code);
  EXPECT_EQ(code, 400);
  http("/api/batch", "POST", &code);
  EXPECT_EQ(code, 400);
  ASSERT_TRUE(eventually([&] { return query(db_, "SELECT count(*) FROM stream_samples s JOIN batches b ON b.id = s.batch_id WHERE b.name = 'second'") > 200; }));
  d->signal(SIGTERM);
  ASSERT_EQ(d->wait(20s), 0);
  d = daemon();  // the config still names "live": the batch started over HTTP goes on
  ASSERT_TRUE(eventually([&] {
    const auto l = latest();
    return l.contains("batch_state") && l["batch_state"]["restarts"] == 1;
  })) << read_file(dir_ / "milltwind.log");
  j = latest();
  EXPECT_EQ(j["batch"], "second");
  EXPECT_EQ(j["dose"]["powder_mass_g"].get<double>(), 30.0);
  d->signal(SIGTERM);
  ASSERT_EQ(d->wait(20s), 0);
  EXPECT_GT(query(db_, "SELECT count(*) FROM stream_samples s JOIN batches b ON b.id = s.batch_id WHERE b.name = 'live'"), 400);
  // A new --batch (or batch.name) on the command line starts that batch instead.
  Proc third({kBin + "milltwind", "--config", (dir_ / "milltwind.toml").string(), "--source",
              "modbus-tcp://127.0.0.1:" + std::to_string(modbus_port_), "--db", db_.string(), "--http",
              "127.0.0.1:" + std::to_string(http_port_), "--batch", "third"},
             dir_ / "third.log");
  ASSERT_TRUE(eventually([&] { return latest()["batch"] == "third"; })) << read_file(dir_ / "third.log");
}

TEST_F(BatchTest, AStoppedMillDoesNotMill) {
  auto p = peer("stopped");  // rpm 0, 20 W of idle losses
  auto d = daemon();
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_samples_total") > 1000; })) << read_file(dir_ / "milltwind.log");
  const auto j = latest();
  EXPECT_EQ(j["batch_state"]["milling_time_s"].get<double>(), 0.0) << j.dump();
  EXPECT_EQ(j["dose"]["energy_Wh"].get<double>(), 0.0);
  d->signal(SIGTERM);
  ASSERT_EQ(d->wait(20s), 0);
  // The same peer with the threshold at 0: it "mills".
  p.reset();
  p = peer("stopped");
  std::ofstream(dir_ / "zero.toml") << "[dose]\nmilling_rpm_min = 0\n[stream]\nflush_every_s = 0.05\n";
  d = std::make_unique<Proc>(std::vector<std::string>{kBin + "milltwind", "--config", (dir_ / "zero.toml").string(),
                                                      "--source", "modbus-tcp://127.0.0.1:" + std::to_string(modbus_port_),
                                                      "--db", db_.string(), "--http",
                                                      "127.0.0.1:" + std::to_string(http_port_), "--batch", "zero"},
                             dir_ / "zero.log");
  ASSERT_TRUE(eventually([&] {
    const auto l = latest();
    return l.contains("batch_state") && l["batch_state"]["milling_time_s"].get<double>() > 0.5;
  }))
      << read_file(dir_ / "zero.log");
}

TEST_F(BatchTest, BurstRequestsNeverOverlap) {
  auto sim = simulator();
  auto d = daemon("[bursts]\nduration_s = 2\nat_start = false\nevery_min = 600\n");
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_samples_total") > 2500; })) << read_file(dir_ / "milltwind.log");
  int code = 0;
  http("/api/bursts", "POST", &code);
  EXPECT_EQ(code, 202);
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_bursts_stored_total") >= 1; }));
  std::string body = http("/api/bursts", "POST", &code);  // a second later, as in the issue
  EXPECT_EQ(code, 202) << body;
  EXPECT_GT(nlohmann::json::parse(body)["starts_after_s"].get<double>(), 0) << body;
  body = http("/api/bursts", "POST", &code);  // one is already waiting
  EXPECT_EQ(code, 409) << body;
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_bursts_stored_total") >= 2; }));
  d->signal(SIGTERM);
  ASSERT_EQ(d->wait(20s), 0);
  // Stored windows are disjoint.
  EXPECT_EQ(query(db_, "SELECT count(*) FROM bursts a JOIN bursts b ON a.id < b.id "
                       "WHERE b.t0_s < a.t0_s + a.duration_s"),
            0);
  EXPECT_EQ(query(db_, "SELECT count(*) FROM bursts"), 2);
}
