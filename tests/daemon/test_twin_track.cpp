// The dynamic twin in the daemon ([twin.track]): a batch replayed through a csv:// source
// whose bursts the twin itself made with a known, rising ball-ball rolling friction; after
// each burst milltwind fits the key to it, stores the fit in twin_tracks (a real SQLite
// file), serves the trajectory in /api/trend (real HTTP) and compares the next burst at
// the latest value. And the config's [twin.track] errors, FILE:LINE, as the rest of the file.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "cdp.hpp"
#include "harness.hpp"
#include "milltwin/twin/twin.hpp"
#include "../common/sanitizers.hpp"

namespace {

using namespace harness;
using json = nlohmann::json;

const std::string kMill = std::string(MILLTWIN_SOURCE_DIR) + "/configs/mills/attritor-responsive-400rpm.toml";
// A small twin whose drive power follows the ball-ball rolling friction (129 balls reach the
// arms; 30 do not: docs/science.md §8), short settling and spin-up, a 2 us step; the data
// and the daemon's twin alike.
// The small twin under `own` rolling (each ball's own spin: the form whose power answers
// ball-ball rolling friction most strongly; under the shipped `relative` a 0.1 s burst of
// 129 balls hardly tells 0.06 from 0.24, so the tracked key would not be identified).
const std::vector<std::string> kSets = {"balls.count=129", "run.spinup_s=0.05", "fill.height_mm=100", "fill.settle_min_s=0.05",
                                        "run.time_step_s=2e-6", "run.window_s=0.02", "contact.rolling_model=own"};
constexpr const char* kKey = "contact.ball_ball.rolling_friction";
// the known trajectory, one value per stage of the batch (a coating that grips more and more)
const std::vector<double> kTruth = {0.06, 0.15, 0.24};
// Each stage's length in the replayed stream (a burst at its start): longer than a fit takes
// at the worker's nice +10 on a busy 2-core machine (~10-30 s), so that no stage's burst is
// replaced in the twin's slot by the next one.
constexpr double kStage_s = 15.0;
constexpr double kBed_s = 0.1;       // the twin on each of three beds ...
constexpr double kBurst_s = 0.3;     // ... the burst, tiled to fill the stage
constexpr double kRefit = 0.04;      // the fit-to-fit scatter of one stage's value (below)
constexpr int kTailStages = 30;      // the last stage again: the daemon keeps running until the test stops it

// The twin's 1 ms motor speed and torque at `sets` with drive-like noise, power = T w: one
// stretch of measuring_s per fill seed in `beds`, end to end (a real burst spans many
// arrangements of the bed, as the fit's standard errors assume).
struct Series {
  std::vector<double> rpm, torque_Nm;
};
Series twin_burst(const std::vector<std::string>& sets, double measuring_s, std::uint64_t noise_seed,
                  const std::vector<int>& beds) {
  Series s;
  std::mt19937_64 rng(noise_seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  for (const int bed : beds) {
    auto with_bed = sets;
    with_bed.push_back("fill.seed=" + std::to_string(bed));
    auto c = milltwin::twin::load_config(kMill, with_bed);
    EXPECT_TRUE(c) << c.error();
    if (!c) return {};
    milltwin::twin::RunOptions o;
    o.measuring_s = measuring_s;
    o.threads = 1;
    auto r = milltwin::twin::run(*c, o);
    EXPECT_TRUE(r) << r.error();
    if (!r) return {};
    const auto body = static_cast<std::size_t>(r->driven_body);
    for (const auto& smp : r->series) {
      s.rpm.push_back(smp.speed_rad_s[body] * 60.0 / (2 * M_PI) + 0.5 * n01(rng));
      s.torque_Nm.push_back(smp.torque_Nm[body] + 0.05 * n01(rng));
    }
  }
  return s;
}

// A stage of the replayed stream: the burst repeated for `seconds` (every window of the
// burst's length holds the same samples, shifted).
void write_stage(const fs::path& path, const Series& s, double seconds) {
  std::ofstream out(path);
  out << "t_s,rpm,torque_Nm,power_W\n";
  const auto n = static_cast<std::size_t>(std::lround(seconds * 1000));
  for (std::size_t k = 0; k < n && !s.rpm.empty(); ++k) {
    const std::size_t i = k % s.rpm.size();
    char line[128];
    std::snprintf(line, sizeof line, "%.3f,%.4f,%.5f,%.4f\n", static_cast<double>(k) * 1e-3, s.rpm[i], s.torque_Nm[i],
                  s.torque_Nm[i] * s.rpm[i] * 2 * M_PI / 60.0);
    out << line;
  }
}

std::string toml_array(const std::vector<std::string>& v) {
  std::string s = "[";
  for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", \"" : "\"") + v[i] + "\"";
  return s + "]";
}

class TwinTrack : public DaemonHarness {
 protected:
  std::string http_get(const std::string& path) {
    return run("curl -s -m 10 'http://127.0.0.1:" + std::to_string(http_port_) + path + "'");
  }
  int check_config(const std::string& toml, std::string* err) {
    std::ofstream(dir_ / "check.toml") << toml;
    const std::string out = run(kBin + "milltwind --check-config --config " + (dir_ / "check.toml").string() +
                                " --source csv://" + harness::kCsv + " 2>&1; echo rc=$?");
    *err = out;
    const auto p = out.rfind("rc=");
    return p == std::string::npos ? -1 : std::atoi(out.c_str() + p + 3);
  }
};

TEST_F(TwinTrack, ReplayedBatchGivesBackTheTwinsOwnRisingCoefficient) {
  MILLTWIN_SKIP_UNDER_SANITIZERS("a fit per burst");
  const auto t0 = std::chrono::steady_clock::now();
  std::string files;
  for (std::size_t k = 0; k < kTruth.size(); ++k) {
    auto sets = kSets;
    char kv[96];
    std::snprintf(kv, sizeof kv, "%s=%.17g", kKey, kTruth[k]);
    sets.push_back(kv);
    // three beds the daemon's twin never fills (its seeds are 1 and 2): their statistics only
    const Series s = twin_burst(sets, kBed_s, 40 + k, {5, 6, 7});
    ASSERT_FALSE(s.rpm.empty());
    // Stage 0 lasts half a stage, the others a whole one: the burst at k stages in lies in
    // the middle of stage k, so that a replay running late (rows are not dropped while the
    // worker loads the machine) still cuts it from that stage, not from its boundary.
    const fs::path stage = dir_ / ("stage" + std::to_string(k) + ".csv");
    write_stage(stage, s, k == 0 ? kStage_s / 2 : kStage_s);
    for (int t = 0; t < (k + 1 == kTruth.size() ? 1 + kTailStages : 1); ++t) {
      if (!files.empty()) files.push_back(',');
      files.append(stage.string());
    }
  }
  const double gen_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  char every[32];
  std::snprintf(every, sizeof every, "%.17g", kStage_s / 60.0);
  std::ofstream(dir_ / "milltwind.toml") << "[batch]\nname = \"tracked\"\npowder_mass_g = 50\n"
                                         << "[stream]\nflush_every_s = 0.05\n"
                                         << "[bursts]\nduration_s = " << kBurst_s << "\nevery_min = " << every
                                         << "\nat_start = true\nmilling_time_at_start_h = 0.5\n"
                                         << "[twin]\nconfig = \"" << kMill << "\"\nset = " << toml_array(kSets)
                                         << "\nseeds = 1\nthreads = 1\n"
                                         << "[twin.track]\nkey = \"" << kKey << "\"\nbounds = [0.02, 0.35]\n"
                                         << "start = 0.05\nseeds = 2\nmax_evaluations = 5\nmeasuring_s = 0.1\n";
  Proc d({kBin + "milltwind", "--config", (dir_ / "milltwind.toml").string(), "--source", "csv://" + files, "--db",
          db_.string(), "--http", "127.0.0.1:" + std::to_string(http_port_)},
         dir_ / "milltwind.log");
  const auto rows_now = [&] { return query(db_, "SELECT count(*) FROM twin_tracks"); };
  // a row of the last stage's burst (or one after it): every stage has had its burst
  const std::string last_stage = "(SELECT min(t0_s) FROM bursts) + " + std::to_string((kTruth.size() - 1) * kStage_s - 1.0);
  const auto done = [&] {
    return rows_now() >= 3 && query(db_, "SELECT count(*) FROM twin_tracks t JOIN bursts b ON b.id = t.burst_id WHERE b.t0_s >= " +
                                             last_stage) >= 1;
  };
  ASSERT_TRUE(eventually(done, 240s))
      << read_file(dir_ / "milltwind.log");
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const json trend = json::parse(http_get("/api/trend"));
  // The page: the Twin coefficient section shows, its chart has the identifiable fits and its
  // table a row per fitted burst (headless Chromium, as tests/daemon/test_dashboard.cpp).
  if (fs::exists(milltwin::test::Chromium::kBinary)) {
    milltwin::test::Chromium browser(dir_ / "chromium-profile", dir_ / "chromium.log");
    const json targets = json::parse(run("curl -s -m 10 http://127.0.0.1:" + browser.port() + "/json/list"));
    std::string ws;
    for (const auto& t : targets)
      if (t["type"] == "page") ws = t["webSocketDebuggerUrl"];
    ASSERT_FALSE(ws.empty()) << targets.dump();
    milltwin::test::Cdp cdp("127.0.0.1", browser.port(), ws.substr(ws.find('/', std::string("ws://").size())));
    cdp.call("Runtime.enable");
    cdp.call("Page.enable");
    cdp.call("Page.navigate", {{"url", "http://127.0.0.1:" + std::to_string(http_port_) + "/"}});
    ASSERT_TRUE(cdp.pump_until(
        [&] {
          return cdp.eval("!!(window.milltwin && milltwin.burstUpdates >= 1 && !document.getElementById('twin-track').hidden)")
              .get<bool>();
        },
        60s));
    EXPECT_EQ(cdp.eval("milltwin.errors").get<int>(), 0);
    EXPECT_EQ(cdp.eval("document.getElementById('twin-track-key').textContent"), kKey);
    EXPECT_GE(cdp.eval("milltwin.charts.twinTrack.data[1].length").get<int>(), static_cast<int>(kTruth.size()));
    EXPECT_GE(cdp.eval("document.querySelectorAll('#twin-track-body tr').length").get<int>(), static_cast<int>(kTruth.size()));
    EXPECT_NE(cdp.eval("document.getElementById('trend-note-twin_track').textContent").get<std::string>().find("per h"),
              std::string::npos);
  } else {
    std::printf("  (no /usr/bin/chromium: the page's check skipped)\n");
  }
  const std::string metrics = http_get("/metrics");
  EXPECT_GE(metric(metrics, "milltwin_twin_track_fits_total"), static_cast<double>(kTruth.size())) << metrics;
  EXPECT_EQ(metric(metrics, "milltwin_twin_track_failed_total"), 0) << metrics;
  d.signal(SIGTERM);
  EXPECT_EQ(d.wait(30s), 0) << read_file(dir_ / "milltwind.log");
  const std::string log = read_file(dir_ / "milltwind.log");

  // The stored rows, by milling time; each burst lies in the stage its first sample's time
  // says (the first burst starts the stream, the k-th is k stages later, mid-stage; the tail
  // repeats the last stage). A burst that
  // came while the worker was busy with two others was replaced in its slot (not fitted).
  ASSERT_TRUE(trend.contains("twin_track")) << trend.dump();
  const json& tt = trend["twin_track"];
  ASSERT_TRUE(tt.is_object()) << trend.dump();
  EXPECT_EQ(tt["key"], kKey);
  EXPECT_EQ(tt["bounds"], json::array({0.02, 0.35}));
  ASSERT_GE(tt["burst_id"].size(), kTruth.size()) << tt.dump();
  EXPECT_TRUE(trend["indicators"].contains("power_W.mean"));  // the existing fields stay
  std::printf("daemon track recovery (%s; generation %.1f s, %.1f s to %zu rows):\n", kKey, gen_s, wall_s, kTruth.size());
  std::vector<double> t_h, v, s, truth;
  std::size_t informative = 0;
  for (std::size_t k = 0; k < tt["burst_id"].size(); ++k) {
    ASSERT_TRUE(tt["identifiable"][k].get<bool>()) << tt.dump();
    t_h.push_back(tt["milling_time_h"][k]);
    v.push_back(tt["value"][k]);
    s.push_back(tt["sigma"][k]);
    const double since_s = query(db_, "SELECT b.t0_s - (SELECT min(t0_s) FROM bursts) FROM bursts b WHERE b.id = " +
                                          std::to_string(tt["burst_id"][k].get<long long>()));
    const auto stage = std::min<std::size_t>(static_cast<std::size_t>(std::max(0L, std::lround(since_s / kStage_s))),
                                             kTruth.size() - 1);
    truth.push_back(kTruth[stage]);
    std::printf("  burst %lld at %.5f h (stage %zu): true %.4f, fitted %.4f ± %.4f (chi2 %.3g)\n",
                tt["burst_id"][k].get<long long>(), t_h[k], stage, truth[k], v[k], s[k], tt["chi2"][k].get<double>());
    // The fit's sigma (its Jacobian over the evaluations) is a local one. The same stage
    // fitted again, from a burst cut a few ms later or from another start, came out 0.13,
    // 0.17 and 0.215 (sigmas 0.02-0.05; measured on this test's data): the small twin's
    // chaotic jams make the fit's answer scatter by about kRefit more than its sigma says.
    // The check allows for that, stated here rather than hidden in a wider factor.
    EXPECT_LE(std::abs(v[k] - truth[k]), 3 * std::hypot(s[k], kRefit)) << tt.dump();
    if (s[k] < 0.5 * (0.35 - 0.02)) ++informative;
  }
  // Which burst of a stage the worker takes depends on its timing (a busy machine, another
  // test beside it), and a few of the stage's bursts leave the small twin's chi2 flat: that
  // fit honestly says sigma ~0.3 (seen once in a full -j2 suite: bursts 1, 2, 4 with sigmas
  // 0.023, 0.020, 0.311). Every fit must hold the truth (above); all but one must say
  // something (sigma under half the bounds' width).
  EXPECT_GE(informative + 1, t_h.size()) << tt.dump();
  EXPECT_NEAR(t_h[0], 0.5, 1e-3);
  // the trend through the identifiable values: the truth's, within its standard error
  double sw = 0, st = 0, sv = 0, stt = 0, stv = 0;  // the truth's own weighted line at the same times and sigmas
  for (std::size_t k = 0; k < t_h.size(); ++k) {
    const double w = 1 / (s[k] * s[k]);
    sw += w, st += w * t_h[k], sv += w * truth[k];
  }
  for (std::size_t k = 0; k < t_h.size(); ++k) {
    const double w = 1 / (s[k] * s[k]);
    stt += w * (t_h[k] - st / sw) * (t_h[k] - st / sw);
    stv += w * (t_h[k] - st / sw) * (truth[k] - sv / sw);
  }
  const double true_slope = stv / stt;
  std::printf("  trend: %.4g ± %.2g per h (the truth's line through the same bursts: %.4g)\n", tt["slope_per_h"].get<double>(),
              tt["slope_stderr"].get<double>(), true_slope);
  EXPECT_TRUE(tt["trend_valid"].get<bool>());
  EXPECT_LE(std::abs(tt["slope_per_h"].get<double>() - true_slope), 3 * tt["slope_stderr"].get<double>()) << tt.dump();
  // the rows as stored, beside the HTTP view
  EXPECT_EQ(query(db_, "SELECT count(DISTINCT burst_id) FROM twin_tracks WHERE key = 'contact.ball_ball.rolling_friction'"),
            rows_now());
  EXPECT_DOUBLE_EQ(query(db_, "SELECT value FROM twin_tracks ORDER BY milling_time_h LIMIT 1"), v[0]);
  EXPECT_DOUBLE_EQ(query(db_, "SELECT lo FROM twin_tracks LIMIT 1"), 0.02);
  // the first fit started at twin.track.start, each next one where the last ended
  EXPECT_DOUBLE_EQ(query(db_, "SELECT start FROM twin_tracks ORDER BY milling_time_h LIMIT 1"), 0.05);
  EXPECT_DOUBLE_EQ(query(db_, "SELECT start FROM twin_tracks ORDER BY milling_time_h LIMIT 1 OFFSET 1"), v[0]);
  // the comparison after the first fit ran at the fitted value (its config names it)
  EXPECT_EQ(query(db_, "SELECT count(*) FROM twin_comparisons WHERE config LIKE '%contact.ball_ball.rolling_friction=%'") >= 1,
            true)
      << log;
  EXPECT_EQ(query(db_, "SELECT count(*) FROM twin_comparisons c JOIN twin_tracks t ON t.burst_id = c.burst_id "
                       "WHERE t.milling_time_h = (SELECT min(milling_time_h) FROM twin_tracks) AND c.config LIKE '%rolling_friction=%'"),
            0);  // the first burst's comparison ran at the mill file's value
  EXPECT_NE(log.find("twin.track: burst 1: contact.ball_ball.rolling_friction = "), std::string::npos) << log;
}

TEST_F(TwinTrack, ConfigErrorsNameFileLineAndKey) {
  const std::string twin = "[twin]\nconfig = \"" + kMill + "\"\n";
  std::string err;
  EXPECT_EQ(check_config(twin + "[twin.track]\nkey = \"" + kKey + "\"\nbounds = [0.2, 0.1]\n", &err), 1);
  EXPECT_NE(err.find("check.toml:5: twin.track.bounds must be [LO, HI], two finite numbers with LO < HI"), std::string::npos)
      << err;
  EXPECT_EQ(check_config(twin + "[twin.track]\nkey = \"" + kKey + "\"\n", &err), 1);
  EXPECT_NE(err.find("check.toml:4: twin.track.key needs twin.track.bounds"), std::string::npos) << err;
  EXPECT_EQ(check_config(twin + "[twin.track]\nkey = \"contact.ball_ball.no_such\"\nbounds = [0.1, 0.2]\n", &err), 1);
  EXPECT_NE(err.find("twin.track: contact.ball_ball.no_such"), std::string::npos) << err;
  EXPECT_EQ(check_config(twin + "[twin.track]\nkey = \"" + kKey + "\"\nbounds = [0.1, 0.2]\nstart = 0.5\n", &err), 1);
  EXPECT_NE(err.find("check.toml:6: twin.track.start must lie within twin.track.bounds"), std::string::npos) << err;
  EXPECT_EQ(check_config(twin + "[twin.track]\nkey = \"" + kKey + "\"\nbounds = [0.1, 0.2]\nmax_evaluation = 3\n", &err), 1);
  EXPECT_NE(err.find("check.toml:6: twin.track.max_evaluation is an unknown key"), std::string::npos) << err;
  EXPECT_EQ(check_config(std::string("[twin.track]\nkey = \"") + kKey + "\"\nbounds = [0.1, 0.2]\n", &err), 1);
  EXPECT_NE(err.find("twin.track.key is given but twin.config is not"), std::string::npos) << err;
  EXPECT_EQ(check_config(twin + "[twin.track]\nkey = \"" + kKey + "\"\nbounds = [0.01, 0.3]\nseeds = 2\n", &err), 0) << err;
}

}  // namespace
