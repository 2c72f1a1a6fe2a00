// The dashboard: the 1 s rollup and /api/series against the raw stream, the page in
// a real headless Chromium (numbers equal /api/latest, charts have the rollup's
// points, no console error, also behind a path-prefix reverse proxy, a screenshot
// kept), and the Grafana dashboard's SQL run against a store milltwind wrote.
// Real processes on loopback: `milltwin simulate`, `milltwind`, `chromium`.
#include <gtest/gtest.h>

#include "harness.hpp"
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
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "cdp.hpp"

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using nlohmann::json;

namespace {

const std::string kBin = std::string(MILLTWIN_BINARY_DIR) + "/bin/";
const std::string kSrc = MILLTWIN_SOURCE_DIR;
const std::string kCsv = kSrc + "/data/bursts/almgo-400rpm/almgo_400rpm_t1.00h.csv";
const fs::path kArtifacts = fs::path(MILLTWIN_BINARY_DIR) / "test-artifacts";

// Chromium's screenshots come base64-encoded (CDP Page.captureScreenshot): the bytes.
std::string base64_decode(const std::string& b64) {
  static const char* tbl = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  int val = 0, bits = -8;
  for (unsigned char c : b64) {
    const char* p = c ? std::strchr(tbl, c) : nullptr;
    if (!p) continue;
    val = (val << 6) + static_cast<int>(p - tbl);
    bits += 6;
    if (bits >= 0) {
      out.push_back(static_cast<char>((val >> bits) & 0xFF));
      bits -= 8;
    }
  }
  return out;
}

// The process, curl and metric helpers are the daemon tests' (harness.hpp).
using harness::free_port;
using harness::metric;
using harness::Proc;
using harness::read_file;
using harness::run;

// Browser work is slower than the daemon tests' polls: a longer default.
bool eventually(const std::function<bool()>& pred, std::chrono::seconds timeout = 30s) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < end) {
    if (pred()) return true;
    std::this_thread::sleep_for(100ms);
  }
  return pred();
}

// Rows of a query on a read-only connection of the test's own, as JSON arrays
// (NULL as null). Throws with SQLite's message when the query fails.
std::vector<json> rows(const fs::path& db, const std::string& sql) {
  sqlite3* h = nullptr;
  if (sqlite3_open_v2(db.c_str(), &h, SQLITE_OPEN_READONLY, nullptr) != SQLITE_OK)
    throw std::runtime_error("open " + db.string());
  sqlite3_busy_timeout(h, 5000);
  sqlite3_stmt* st = nullptr;
  if (sqlite3_prepare_v2(h, sql.c_str(), -1, &st, nullptr) != SQLITE_OK) {
    const std::string msg = sqlite3_errmsg(h);
    sqlite3_close(h);
    throw std::runtime_error(msg + " in: " + sql);
  }
  std::vector<json> out;
  int rc;
  while ((rc = sqlite3_step(st)) == SQLITE_ROW) {
    json r = json::array();
    for (int c = 0; c < sqlite3_column_count(st); ++c) {
      switch (sqlite3_column_type(st, c)) {
        case SQLITE_NULL: r.push_back(nullptr); break;
        case SQLITE_INTEGER: r.push_back(sqlite3_column_int64(st, c)); break;
        case SQLITE_FLOAT: r.push_back(sqlite3_column_double(st, c)); break;
        default: r.push_back(std::string(reinterpret_cast<const char*>(sqlite3_column_text(st, c))));
      }
    }
    out.push_back(r);
  }
  const std::string msg = sqlite3_errmsg(h);
  sqlite3_finalize(st);
  sqlite3_close(h);
  if (rc != SQLITE_DONE) throw std::runtime_error(msg + " in: " + sql);
  return out;
}

// One number; NaN when there is none or the store is not there yet (polled while
// the daemon creates it).
double scalar(const fs::path& db, const std::string& sql) {
  try {
    if (!fs::exists(db)) return NAN;
    const auto r = rows(db, sql);
    return r.empty() || r[0][0].is_null() ? NAN : r[0][0].get<double>();
  } catch (const std::exception&) {
    return NAN;
  }
}

const std::string kMill = kSrc + "/configs/mills/attritor-responsive-400rpm.toml";
// The small twin of the daemon tests: about a second of CPU per comparison.
const std::string kTwin = "[twin]\nconfig = \"" + kMill +
                          "\"\nset = [\"balls.count=30\", \"run.spinup_s=0.01\", \"run.window_s=0.01\", "
                          "\"fill.height_mm=100\", \"fill.settle_min_s=0.05\"]\ntolerance = 0.25\n";

class DashboardTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("milltwin-dash-" + std::to_string(getpid()) + "-" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    modbus_port_ = free_port();
    http_port_ = free_port();
    db_ = dir_ / "live.db";
  }
  void TearDown() override {
    if (!HasFailure()) fs::remove_all(dir_);
    else std::fprintf(stderr, "logs kept in %s\n", dir_.c_str());
  }
  // The simulator, listening when this returns (up to 30 s): a daemon started before the
  // port is open waits out its reconnect back-off, which some tests set to 30 s.
  std::unique_ptr<Proc> simulator() {
    auto p = std::make_unique<Proc>(std::vector<std::string>{kBin + "milltwin", "simulate", "--modbus-tcp",
                                                             "127.0.0.1:" + std::to_string(modbus_port_), "--from", kCsv},
                                    dir_ / "simulate.log");
    EXPECT_TRUE(eventually([&] { return harness::accepts_on_loopback(modbus_port_); }, 30s))
        << read_file(dir_ / "simulate.log");
    return p;
  }
  std::unique_ptr<Proc> daemon(const std::string& extra_toml = "") {
    std::ofstream(dir_ / "milltwind.toml") << "[batch]\nname = \"live\"\npowder_mass_g = 50\n"
                                           << "[dose]\nreference_Wh_per_g = 0.5\n"
                                           << "[stream]\nflush_every_s = 0.05\n"
                                           << extra_toml;
    return std::make_unique<Proc>(
        std::vector<std::string>{kBin + "milltwind", "--config", (dir_ / "milltwind.toml").string(), "--source",
                                 "modbus-tcp://127.0.0.1:" + std::to_string(modbus_port_), "--db", db_.string(),
                                 "--http", "127.0.0.1:" + std::to_string(http_port_)},
        dir_ / "milltwind.log");
  }
  // GET or another method; the body, with the status in *code.
  std::string http(const std::string& path, const std::string& method = "GET", int* code = nullptr,
                   std::string* type = nullptr) {
    std::string out = run("curl -s -m 10 -X " + method + " -w '\\n%{http_code} %{content_type}' 'http://127.0.0.1:" +
                          std::to_string(http_port_) + path + "'");
    const auto nl = out.rfind('\n');
    if (nl == std::string::npos) return out;
    const std::string tail = out.substr(nl + 1);
    if (code) *code = std::atoi(tail.c_str());
    if (type) *type = tail.substr(tail.find(' ') + 1);
    return out.substr(0, nl);
  }
  json get_json(const std::string& path) { return json::parse(http(path)); }
  double metric_now(const std::string& name) { return metric(http("/metrics"), name); }
  std::string log() { return read_file(dir_ / "milltwind.log"); }

  // A daemon with three bursts at three milling times (at start, then two asked
  // for), each compared with the small twin or skipped while it ran; the twin idle.
  // A long reconnect wait: once the simulator is killed, nothing the daemon shows
  // changes for 30 s.
  std::unique_ptr<Proc> three_bursts_and_a_twin() {
    auto d = daemon("[source]\nreconnect_min_s = 30\nreconnect_max_s = 60\n[bursts]\nduration_s = 2\n"
                    "milling_time_at_start_h = 1\n" + kTwin);
    EXPECT_TRUE(eventually([&] { return metric_now("milltwin_bursts_stored_total") >= 1; }, 60s)) << log();
    for (int k = 2; k <= 3; ++k) {
      std::this_thread::sleep_for(1500ms);
      int code = 0;
      http("/api/bursts", "POST", &code);
      EXPECT_EQ(code, 202);
      EXPECT_TRUE(eventually([&] { return metric_now("milltwin_bursts_stored_total") >= k; }, 60s)) << log();
    }
#if defined(__SANITIZE_ADDRESS__)
    const auto limit = 300s;
#else
    const auto limit = 120s;
#endif
    const bool settled = eventually(
        [&] {
          const auto m = http("/metrics");
          return metric(m, "milltwin_twin_runs_total") >= 1 && metric(m, "milltwin_twin_running") == 0 &&
                 metric(m, "milltwin_twin_runs_total") + metric(m, "milltwin_twin_skipped_total") +
                         metric(m, "milltwin_twin_failed_total") >= 3;
        },
        limit);
#if defined(__SANITIZE_ADDRESS__)
    if (!settled) too_slow_ = true;  // the twin under ASan, as in test_daemon's twin case
    if (!settled) return d;
#endif
    [&] { ASSERT_TRUE(settled) << log(); }();
    return d;
  }
  // Kills the simulator and waits until the daemon has noticed and written its last rows.
  void freeze(std::unique_ptr<Proc>& sim) {
    sim.reset();
    ASSERT_TRUE(eventually([&] { return get_json("/api/latest")["connected"] == false; }, 20s));
    std::this_thread::sleep_for(1500ms);
  }

  fs::path dir_, db_;
  int modbus_port_ = 0, http_port_ = 0;
  bool too_slow_ = false;
};

// Every second the daemon rolled up, as the raw stream gives it by SQL.
std::map<std::int64_t, json> rollup_from_raw(const fs::path& db) {
  std::map<std::int64_t, json> out;
  for (auto& r : rows(db,
                      "SELECT CAST(t_s AS INTEGER) AS sec, count(*), avg(power_W), min(power_W), max(power_W), "
                      "sum(power_W * power_W), avg(rpm), sum(rpm * rpm) FROM stream_samples GROUP BY sec"))
    out[r[0].get<std::int64_t>()] = r;
  return out;
}

}  // namespace

// ---------------------------------------------------------------------------
// The rollup and /api/series
// ---------------------------------------------------------------------------

TEST_F(DashboardTest, RollupMatchesTheRawStreamAndSeriesServesIt) {
  auto sim = simulator();
  auto d = daemon();
  ASSERT_TRUE(eventually([&] { return scalar(db_, "SELECT count(*) FROM stream_rollup_1s") >= 4; }, 60s)) << log();

  // /api/series: the rollup rows of the last minute, each exactly as stored.
  int code = 0;
  std::string type;
  const auto s = json::parse(http("/api/series?channel=power_W&since=-60", "GET", &code, &type));
  ASSERT_EQ(code, 200);
  EXPECT_EQ(type, "application/json");
  EXPECT_EQ(s["channel"], "power_W");
  EXPECT_EQ(s["unit"], "W");
  EXPECT_EQ(s["step_s"], 1);
  ASSERT_GE(s["t_s"].size(), 3u);
  for (std::size_t i = 0; i < s["t_s"].size(); ++i) {
    const auto t = s["t_s"][i].get<std::int64_t>();
    const auto r = rows(db_, "SELECT n, power_mean_W, power_min_W, power_max_W, power_std_W FROM stream_rollup_1s "
                             "WHERE t_s = " + std::to_string(t));
    ASSERT_EQ(r.size(), 1u) << t;
    EXPECT_EQ(s["n"][i], r[0][0]);
    EXPECT_EQ(s["mean"][i].get<double>(), r[0][1].get<double>());
    EXPECT_EQ(s["min"][i].get<double>(), r[0][2].get<double>());
    EXPECT_EQ(s["max"][i].get<double>(), r[0][3].get<double>());
    EXPECT_EQ(s["std"][i].get<double>(), r[0][4].get<double>());
    if (i) {
      EXPECT_GT(t, s["t_s"][i - 1].get<std::int64_t>());  // in time order, one row per second
    }
  }
  EXPECT_EQ(s["until_s"].get<double>(), s["t_s"].back().get<double>() + 1);

  // step_s = 2: n-weighted means, the min and max, the mean of the 1 s stds.
  const auto s2 = get_json("/api/series?channel=rpm&since=-60&step_s=2");
  ASSERT_GE(s2["t_s"].size(), 2u);
  for (std::size_t i = 0; i < s2["t_s"].size(); ++i) {
    const auto t = s2["t_s"][i].get<std::int64_t>();
    EXPECT_EQ(t % 2, 0);
    const auto r = rows(db_, "SELECT sum(n), sum(n * rpm_mean) / sum(n), min(rpm_min), max(rpm_max), "
                             "sum(n * rpm_std) / sum(n) FROM stream_rollup_1s WHERE t_s >= " + std::to_string(t) +
                             " AND t_s < " + std::to_string(t + 2));
    EXPECT_EQ(s2["n"][i], r[0][0]);
    EXPECT_NEAR(s2["mean"][i].get<double>(), r[0][1].get<double>(), 1e-9);
    EXPECT_EQ(s2["min"][i].get<double>(), r[0][2].get<double>());
    EXPECT_EQ(s2["max"][i].get<double>(), r[0][3].get<double>());
    EXPECT_NEAR(s2["std"][i].get<double>(), r[0][4].get<double>(), 1e-9);
  }

  // Bad parameters: 400 with a message naming the parameter.
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"/api/series", "channel is missing"},
      {"/api/series?channel=speed", "channel 'speed' is not one of rpm, torque_Nm, power_W"},
      {"/api/series?channel=rpm&since=yesterday", "since 'yesterday' is not a number"},
      {"/api/series?channel=rpm&step_s=0", "step_s '0' must be a whole number"},
      {"/api/series?channel=rpm&step_s=1.5", "step_s '1.5' must be a whole number"},
      {"/api/series?channel=rpm&colour=red", "unknown parameter 'colour'"},
      {"/api/series?channel=rpm&channel=rpm", "parameter 'channel' is given twice"},
      {"/api/series?channel=rpm&since=1&step_s=1", "points, more than 20000: raise step_s"},
  };
  for (const auto& [path, want] : bad) {
    const std::string body = http(path, "GET", &code);
    EXPECT_EQ(code, 400) << path;
    EXPECT_NE(body.find(want), std::string::npos) << path << ": " << body;
  }
  http("/api/series?channel=rpm", "POST", &code);
  EXPECT_EQ(code, 405);
  // An absolute since: the rows from there on.
  const auto first = s["t_s"][1].get<std::int64_t>();
  const auto abs = get_json("/api/series?channel=torque_Nm&since=" + std::to_string(first));
  EXPECT_EQ(abs["t_s"][0].get<std::int64_t>(), first);

  // SIGTERM: the open second is written too; then every raw sample is in exactly one
  // rollup row, and each row equals the SQL aggregate of its second's raw rows.
  d->signal(SIGTERM);
  ASSERT_EQ(d->wait(20s), 0) << log();
  const auto raw = rollup_from_raw(db_);
  const auto rolled = rows(db_, "SELECT t_s, n, power_mean_W, power_min_W, power_max_W, power_std_W, rpm_mean, rpm_std "
                                "FROM stream_rollup_1s ORDER BY t_s");
  ASSERT_EQ(rolled.size(), raw.size());
  EXPECT_EQ(scalar(db_, "SELECT sum(n) FROM stream_rollup_1s"), scalar(db_, "SELECT count(*) FROM stream_samples"));
  for (const auto& r : rolled) {
    const auto sec = r[0].get<std::int64_t>();
    ASSERT_TRUE(raw.count(sec)) << sec;
    const auto& q = raw.at(sec);
    const double n = q[1].get<double>();
    EXPECT_EQ(r[1].get<double>(), n) << sec;
    EXPECT_NEAR(r[2].get<double>(), q[2].get<double>(), 1e-9 * q[2].get<double>()) << sec;
    EXPECT_EQ(r[3].get<double>(), q[3].get<double>()) << sec;
    EXPECT_EQ(r[4].get<double>(), q[4].get<double>()) << sec;
    if (n > 1) {
      const double pm = q[2].get<double>(), rm = q[6].get<double>();
      const double power_std = std::sqrt((q[5].get<double>() - n * pm * pm) / (n - 1));
      const double rpm_std = std::sqrt((q[7].get<double>() - n * rm * rm) / (n - 1));
      EXPECT_NEAR(r[5].get<double>(), power_std, 1e-6 * power_std + 1e-9) << sec;
      EXPECT_NEAR(r[7].get<double>(), rpm_std, 1e-5 * rpm_std + 1e-9) << sec;
      EXPECT_NEAR(r[6].get<double>(), rm, 1e-9 * rm) << sec;
    }
  }
}

TEST_F(DashboardTest, PageAndItsFilesAreServedWithRelativeUrlsOnly) {
  auto sim = simulator();
  auto d = daemon();
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_samples_total") > 0; })) << log();
  int code = 0;
  std::string type;
  const std::string html = http("/", "GET", &code, &type);
  EXPECT_EQ(code, 200);
  EXPECT_EQ(type, "text/html; charset=utf-8");
  EXPECT_EQ(html, read_file(kSrc + "/daemon/web/index.html"));
  EXPECT_EQ(http("/index.html"), html);
  const std::vector<std::pair<std::string, std::string>> files = {
      {"static/dashboard.js", "text/javascript; charset=utf-8"},
      {"static/dashboard.css", "text/css; charset=utf-8"},
      {"static/vendor/uplot/uPlot.iife.min.js", "text/javascript; charset=utf-8"},
      {"static/vendor/uplot/uPlot.min.css", "text/css; charset=utf-8"},
      {"static/vendor/uplot/LICENSE", "text/plain; charset=utf-8"}};
  for (const auto& [f, want] : files) {
    const std::string body = http("/" + f, "GET", &code, &type);
    EXPECT_EQ(code, 200) << f;
    EXPECT_EQ(type, want) << f;
    EXPECT_EQ(body, read_file(kSrc + "/daemon/web/" + f)) << f;  // byte for byte
    EXPECT_NE(html.find(f == "static/vendor/uplot/LICENSE" ? "static/vendor/uplot/" : f), std::string::npos) << f;
  }
  // No absolute path in the page or its script: behind a proxy at /mill/ they would miss.
  const std::regex absolute(R"((src|href)\s*=\s*"/|fetch\(\s*["'`]/|url\(\s*["']?/)");
  EXPECT_FALSE(std::regex_search(html, absolute));
  EXPECT_FALSE(std::regex_search(read_file(kSrc + "/daemon/web/static/dashboard.js"), absolute));
  http("/static/nothing.js", "GET", &code);
  EXPECT_EQ(code, 404);
  http("/", "POST", &code);
  EXPECT_EQ(code, 405);
  const auto trend = get_json("/api/trend");
  for (const char* k : {"power_W.mean", "power_W.std", "torque_Nm.std", "rpm.std"})
    EXPECT_TRUE(trend["indicators"].contains(k)) << k;
  d->signal(SIGTERM);
  EXPECT_EQ(d->wait(20s), 0);
}

TEST_F(DashboardTest, RollupRetentionMustOutliveTheRawRows) {
  std::ofstream(dir_ / "bad.toml") << "[stream]\nretention_h = 24\nrollup_retention_h = 12\n";
  const std::string out = run(kBin + "milltwind --check-config --config " + (dir_ / "bad.toml").string() + " 2>&1; echo rc=$?");
  EXPECT_NE(out.find("stream.rollup_retention_h must be 0 (keep all) or at least stream.retention_h"), std::string::npos)
      << out;
  EXPECT_NE(out.find("rc=1"), std::string::npos) << out;
  std::ofstream(dir_ / "good.toml") << "[stream]\nretention_h = 24\nrollup_retention_h = 2160\n";
  const std::string ok = run(kBin + "milltwind --check-config --config " + (dir_ / "good.toml").string() + " 2>&1; echo rc=$?");
  EXPECT_NE(ok.find("rc=0"), std::string::npos) << ok;
}

// ---------------------------------------------------------------------------
// The page in a real browser
// ---------------------------------------------------------------------------

namespace {

// Console errors, uncaught exceptions and failed loads the page produced.
std::vector<std::string> page_errors(const milltwin::test::Cdp& cdp) {
  std::vector<std::string> out;
  for (const auto& e : cdp.events()) {
    const std::string m = e["method"];
    if (m == "Runtime.exceptionThrown") out.push_back("exception: " + e["params"]["exceptionDetails"].dump());
    if (m == "Runtime.consoleAPICalled" && (e["params"]["type"] == "error" || e["params"]["type"] == "assert"))
      out.push_back("console." + e["params"]["type"].get<std::string>() + ": " + e["params"]["args"].dump());
    if (m == "Log.entryAdded" && e["params"]["entry"]["level"] == "error")
      out.push_back("log: " + e["params"]["entry"].dump());
  }
  return out;
}

// What the page's number elements show: field → {value as the page holds it, text}.
constexpr const char* kReadFields = R"js(
  (() => {
    const out = {};
    for (const el of document.querySelectorAll('[data-field]'))
      out[el.dataset.field + '#' + Object.keys(out).length] = {
        field: el.dataset.field, value: el.dataset.value, text: el.textContent,
        format: el.dataset.format || 'number', scale: Number(el.dataset.scale || 1),
        digits: Number(el.dataset.digits || 4), yes: el.dataset.yes || '', no: el.dataset.no || '' };
    return out;
  })()
)js";

json at(const json& j, const std::string& path) {
  const json* v = &j;
  std::size_t pos = 0;
  while (pos <= path.size()) {
    const auto dot = std::min(path.find('.', pos), path.size());
    const std::string k = path.substr(pos, dot - pos);
    if (!v->is_object() || !v->contains(k)) return nullptr;
    v = &(*v)[k];
    pos = dot + 1;
  }
  return *v;
}

double parse_duration(const std::string& s) {  // "h:mm:ss"
  int h = 0, m = 0, sec = 0;
  if (std::sscanf(s.c_str(), "%d:%d:%d", &h, &m, &sec) != 3) return NAN;
  return h * 3600.0 + m * 60.0 + sec;
}

}  // namespace

TEST_F(DashboardTest, PageInChromiumShowsTheApiWithoutConsoleErrors) {
  ASSERT_TRUE(fs::exists(milltwin::test::Chromium::kBinary))
      << "Debian's chromium is needed for this test: scripts/deps.sh installs it";
  auto sim = simulator();
  auto d = three_bursts_and_a_twin();
  if (HasFatalFailure()) return;
  if (too_slow_) GTEST_SKIP() << "the twin runs are too slow under ASan";

  // A reverse proxy that serves the daemon under /mill/ (as nginx's
  // `location /mill/ { proxy_pass http://127.0.0.1:8080/; }` does).
  const int proxy_port = free_port();
  Proc proxy({"/usr/bin/python3", kSrc + "/tests/daemon/prefix_proxy.py", std::to_string(proxy_port), "/mill/",
              "http://127.0.0.1:" + std::to_string(http_port_)},
             dir_ / "proxy.log");

  milltwin::test::Chromium browser(dir_ / "chromium-profile", dir_ / "chromium.log");
  const json targets = json::parse(run("curl -s -m 10 http://127.0.0.1:" + browser.port() + "/json/list"));
  std::string ws;
  for (const auto& t : targets)
    if (t["type"] == "page") ws = t["webSocketDebuggerUrl"];
  ASSERT_FALSE(ws.empty()) << targets.dump();
  const std::string path = ws.substr(ws.find('/', std::string("ws://").size()));
  milltwin::test::Cdp cdp("127.0.0.1", browser.port(), path);
  cdp.call("Runtime.enable");
  cdp.call("Log.enable");
  cdp.call("Page.enable");
  cdp.call("Emulation.setDeviceMetricsOverride",
           {{"width", 1400}, {"height", 1000}, {"deviceScaleFactor", 1}, {"mobile", false}});

  auto page_ready = [&](int updates) {
    return cdp.pump_until(
        [&] {
          const auto v = cdp.eval(
              "window.milltwin ? [milltwin.updates, milltwin.seriesUpdates, milltwin.burstUpdates, "
              "milltwin.charts.power_W.data[0].length] : [0, 0, 0, 0]");
          return v[0].get<int>() >= updates && v[1].get<int>() >= 2 && v[2].get<int>() >= 1 && v[3].get<int>() > 0;
        },
        60s);
  };

  // Behind the proxy first: everything it fetches goes through /mill/.
  cdp.call("Page.navigate", {{"url", "http://127.0.0.1:" + std::to_string(proxy_port) + "/mill/"}});
  ASSERT_TRUE(page_ready(3)) << read_file(dir_ / "proxy.log");
  EXPECT_EQ(cdp.eval("milltwin.errors").get<int>(), 0);
  EXPECT_EQ(cdp.eval("document.querySelector('[data-field=\"batch\"]').textContent"), "live");
  const std::string proxied = read_file(dir_ / "proxy.log");
  for (const char* p : {"GET /mill/ ", "GET /mill/static/dashboard.js", "GET /mill/api/latest", "GET /mill/api/series",
                        "GET /mill/api/bursts", "GET /mill/api/trend"})
    EXPECT_NE(proxied.find(p), std::string::npos) << p << "\n" << proxied;

  // Then straight from the daemon.
  cdp.call("Page.navigate", {{"url", "http://127.0.0.1:" + std::to_string(http_port_) + "/"}});
  ASSERT_TRUE(page_ready(3));

  // Freeze: the source goes away, the daemon waits 30 s before trying again.
  freeze(sim);
  const json latest = get_json("/api/latest");
  const int seen = cdp.eval("milltwin.updates").get<int>();
  const int seen_series = cdp.eval("milltwin.seriesUpdates").get<int>();
  ASSERT_TRUE(cdp.pump_until(
      [&] {
        return cdp.eval("milltwin.updates").get<int>() >= seen + 2 &&
               cdp.eval("milltwin.seriesUpdates").get<int>() >= seen_series + 2;
      },
      30s));
  const json fields = cdp.eval(kReadFields);
  const json series = get_json("/api/series?channel=power_W&since=-300&step_s=1");
  const json bursts = get_json("/api/bursts");
  const json again = get_json("/api/latest");
  // With the source gone the daemon's clock (`now_s`, for the page's stale marks) is the
  // one figure that moves, and the rate has dropped to 0. The rest of the state must not.
  const auto without_rate = [](json j) {
    j["acquisition"].erase("rate_Hz");
    j.erase("now_s");
    return j.dump();
  };
  ASSERT_EQ(without_rate(latest), without_rate(again)) << "the daemon's state changed while the page was read";
  const double rate_hi = latest["acquisition"]["rate_Hz"].get<double>(), rate_lo = again["acquisition"]["rate_Hz"].get<double>();
  ASSERT_TRUE(latest["twin"].is_object() && latest["twin"]["burst_id"].is_number()) << latest.dump();

  // Every number on the page is /api/latest's: the value it holds exactly, the text
  // as rounded to its digits.
  std::set<std::string> checked;
  for (const auto& [key, f] : fields.items()) {
    const std::string field = f["field"];
    const json want = at(latest, field);
    SCOPED_TRACE(field + " = " + want.dump() + ", page " + f.dump());
    const std::string format = f["format"];
    if (field == "acquisition.rate_Hz") {  // read by the page between the two reads above
      const double v = std::stod(f["value"].get<std::string>());
      EXPECT_GE(v, rate_lo);
      EXPECT_LE(v, rate_hi);
      checked.insert(field);
      continue;
    }
    if (want.is_null()) {
      EXPECT_EQ(f["value"], "null");
      continue;
    }
    if (format == "text") {
      EXPECT_EQ(f["value"], want.get<std::string>());
      EXPECT_EQ(f["text"], want.get<std::string>());
    } else if (format == "yesno") {
      EXPECT_EQ(f["value"], want.get<bool>() ? "true" : "false");
      EXPECT_EQ(f["text"], want.get<bool>() ? f["yes"] : f["no"]);
    } else {
      const double v = std::stod(f["value"].get<std::string>());
      EXPECT_EQ(v, want.get<double>());
      const std::string text = f["text"];
      if (format == "int") {
        EXPECT_EQ(text, std::to_string(want.get<std::int64_t>()));
      } else if (format == "duration") {
        if (field == "dose.time_left_s" && !latest["acquiring"].get<bool>()) {
          EXPECT_EQ(text, "paused");  // no current power while not acquiring
        } else {
          EXPECT_NEAR(parse_duration(text), want.get<double>(), 0.5 + 1e-9);
        }
      } else {
        const double shown = std::stod(text), exact = want.get<double>() * f["scale"].get<double>();
        const int digits = f["digits"].get<int>();
        EXPECT_NEAR(shown, exact, std::abs(exact) * std::pow(10.0, 1 - digits) + 1e-12);
      }
    }
    checked.insert(field);
  }
  for (const char* must : {"last_sample.rpm", "last_sample.torque_Nm", "last_sample.power_W", "rolling.rpm_std",
                           "rolling.torque_std_Nm", "dose.progress", "dose.time_left_s", "twin.ratio",
                           "twin.diverged", "twin.measured_power_mean_W", "twin.twin_dissipated_mean_W",
                           "twin.twin_motor_power_mean_W", "twin.measured_power_sem_W",
                           "acquisition.rate_Hz", "acquisition.missed_polls", "acquisition.faults"})
    EXPECT_TRUE(checked.count(must)) << must << " is not on the page (or is null)";
  EXPECT_NEAR(cdp.eval("parseFloat(document.getElementById('dose-bar').style.width)").get<double>(),
              std::min(1.0, latest["dose"]["progress"].get<double>()) * 100, 1e-3);  // CSS keeps ~6 digits

  // The charts hold the rollup: the power chart's points are /api/series's (the nulls
  // between them mark gaps, here the time since the source went).
  const json chart = cdp.eval(
      "(() => { const d = milltwin.charts.power_W.data, keep = d[0].map((_, i) => i).filter(i => d[1][i] !== null);"
      " return d.map(col => keep.map(i => col[i])); })()");
  ASSERT_GE(chart[0].size(), 3u);
  EXPECT_EQ(chart[0], series["t_s"]);
  EXPECT_EQ(chart[1], series["mean"]);
  EXPECT_EQ(chart[2], series["min"]);
  EXPECT_EQ(chart[3], series["max"]);
  EXPECT_GE(cdp.eval("milltwin.charts.std.data[1].filter(v => v !== null).length").get<int>(), 3);
  EXPECT_GE(cdp.eval("milltwin.charts.rpm.data[1].length").get<int>(), 3);
  // The bursts: one table row each, and the trend plots' points.
  ASSERT_GE(bursts.size(), 3u);
  const json ids = cdp.eval("[...document.querySelectorAll('#bursts-body tr')].map(r => Number(r.dataset.burstId))");
  ASSERT_EQ(ids.size(), bursts.size());
  for (std::size_t i = 0; i < ids.size(); ++i) EXPECT_EQ(ids[i], bursts[i]["burst_id"]);
  EXPECT_EQ(cdp.eval("milltwin.charts.trend['power_W.std'].data[1].length").get<std::size_t>(), bursts.size());
  EXPECT_EQ(cdp.eval("milltwin.charts.trend['power_W.std'].data[2].filter(v => v !== null).length").get<std::size_t>(),
            bursts.size());  // the trend line over the bursts' milling times

  // The screenshot: the whole page, kept as a test artefact.
  const int height = cdp.eval("document.documentElement.scrollHeight").get<int>();
  cdp.call("Emulation.setDeviceMetricsOverride",
           {{"width", 1400}, {"height", height}, {"deviceScaleFactor", 1}, {"mobile", false}});
  cdp.pump_for(1500ms);  // charts resize on the viewport change
  const auto shot = cdp.call("Page.captureScreenshot", {{"format", "png"}, {"captureBeyondViewport", true}});
  const std::string png = base64_decode(shot["data"]);
  fs::create_directories(kArtifacts);
  const fs::path out = kArtifacts / "dashboard.png";
  std::ofstream(out, std::ios::binary) << png;
  ASSERT_GT(png.size(), 20000u);
  EXPECT_EQ(png.substr(1, 3), "PNG");
  std::fprintf(stderr, "screenshot: %s (%zu bytes, 1400 x %d)\n", out.c_str(), png.size(), height);

  const auto errors = page_errors(cdp);
  for (const auto& e : errors) ADD_FAILURE() << e;
  EXPECT_EQ(cdp.eval("milltwin.errors").get<int>(), 0);

  d->signal(SIGTERM);
  EXPECT_EQ(d->wait(30s), 0) << log();
}

// ---------------------------------------------------------------------------
// The page on a bad day: the state banner, stale values, gaps, a phone's width
// ---------------------------------------------------------------------------

namespace {

// A headless Chromium with one page on the daemon's dashboard, at WIDTH x HEIGHT.
struct BrowserPage {
  milltwin::test::Chromium browser;
  std::unique_ptr<milltwin::test::Cdp> cdp;

  BrowserPage(const fs::path& dir, int http_port, int width, int height, bool mobile)
      : browser(dir / "chromium-profile", dir / "chromium.log") {
    const json targets = json::parse(run("curl -s -m 10 http://127.0.0.1:" + browser.port() + "/json/list"));
    std::string ws;
    for (const auto& t : targets)
      if (t["type"] == "page") ws = t["webSocketDebuggerUrl"];
    if (ws.empty()) throw std::runtime_error("no page target: " + targets.dump());
    cdp = std::make_unique<milltwin::test::Cdp>("127.0.0.1", browser.port(),
                                                ws.substr(ws.find('/', std::string("ws://").size())));
    cdp->call("Runtime.enable");
    cdp->call("Log.enable");
    cdp->call("Page.enable");
    resize(width, height, mobile);
    cdp->call("Page.navigate", {{"url", "http://127.0.0.1:" + std::to_string(http_port) + "/"}});
  }
  void resize(int width, int height, bool mobile) {
    cdp->call("Emulation.setDeviceMetricsOverride",
              {{"width", width}, {"height", height}, {"deviceScaleFactor", 1}, {"mobile", mobile}});
  }
  json eval(const std::string& js) { return cdp->eval(js); }
  // Waits until the JavaScript expression is true.
  bool until(const std::string& js, std::chrono::seconds timeout = 30s) {
    return cdp->pump_until([&] { return eval("!!(" + js + ")").get<bool>(); }, timeout);
  }
  // Waits for N more api/latest and api/series renders than now.
  bool renders(int n) {
    const int u = eval("milltwin.updates").get<int>(), s = eval("milltwin.seriesUpdates").get<int>();
    return until("milltwin.updates >= " + std::to_string(u + n) + " && milltwin.seriesUpdates >= " +
                 std::to_string(s + n));
  }
};

// The viewport as a PNG under build/test-artifacts/ (for a person to look at).
void save_screenshot(milltwin::test::Cdp& cdp, const std::string& name) {
  const std::string png = base64_decode(cdp.call("Page.captureScreenshot", {{"format", "png"}})["data"]);
  fs::create_directories(kArtifacts);
  std::ofstream(kArtifacts / name, std::ios::binary) << png;
  std::fprintf(stderr, "screenshot: %s (%zu bytes)\n", (kArtifacts / name).c_str(), png.size());
}

constexpr const char* kReady =
    "window.milltwin && milltwin.view && milltwin.seriesUpdates >= 2 && milltwin.charts.power_W.data[0].length > 2";

}  // namespace

TEST_F(DashboardTest, SourceStopsTheBannerSaysFaultAndTheLiveValuesGreyWithTheirAge) {
  ASSERT_TRUE(fs::exists(milltwin::test::Chromium::kBinary)) << "scripts/deps.sh installs chromium";
  auto sim = simulator();
  auto d = daemon("[source]\nreconnect_min_s = 30\nreconnect_max_s = 60\n");
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_samples_total") > 100; })) << log();
  BrowserPage page(dir_, http_port_, 1400, 1000, false);
  ASSERT_TRUE(page.until(kReady, 60s));
  ASSERT_TRUE(page.until("milltwin.view.state === 'RUNNING'")) << page.eval("milltwin.view").dump();
  EXPECT_FALSE(page.eval("milltwin.view.stale").get<bool>());
  EXPECT_EQ(page.eval("document.querySelectorAll('.card.stale').length").get<int>(), 0);
  EXPECT_EQ(page.eval("getComputedStyle(document.getElementById('banner')).backgroundColor"), "rgb(26, 127, 55)");
  // Acquiring: the live gauges are there, with a rate.
  std::string m = http("/metrics");
  EXPECT_TRUE(std::isfinite(metric(m, "milltwin_speed_rpm"))) << m;
  EXPECT_EQ(metric(m, "milltwin_acquiring"), 1);
  EXPECT_GT(metric(m, "milltwin_poll_rate_hertz"), 100);

  sim.reset();  // the drive's stream stops; the daemon waits 30 s before reconnecting
  ASSERT_TRUE(page.until("milltwin.view.state === 'FAULT'", 20s)) << page.eval("milltwin.view").dump();
  EXPECT_NE(page.eval("document.getElementById('banner').textContent").get<std::string>().find("source not connected"),
            std::string::npos);
  // Red, and in type large enough to read across a room.
  EXPECT_EQ(page.eval("getComputedStyle(document.getElementById('banner')).backgroundColor"), "rgb(198, 40, 40)");
  EXPECT_GE(page.eval("parseFloat(getComputedStyle(document.getElementById('banner-state')).fontSize)").get<double>(), 30);
  // Every live card greyed, with the last sample's age, which keeps growing.
  EXPECT_EQ(page.eval("document.querySelectorAll('.card.live.stale').length").get<int>(),
            page.eval("document.querySelectorAll('.card.live').length").get<int>());
  EXPECT_GE(page.eval("document.querySelectorAll('.card.live').length").get<int>(), 4);
  EXPECT_EQ(page.eval("getComputedStyle(document.querySelector('[data-field=\"last_sample.rpm\"]')).color"),
            "rgb(163, 171, 179)");
  const double age1 = page.eval("milltwin.view.age_s").get<double>();
  ASSERT_TRUE(page.renders(2));
  const double age2 = page.eval("milltwin.view.age_s").get<double>();
  EXPECT_GT(age2, age1 + 1.5);
  const std::string age_text = page.eval("document.querySelector('.card.live .age').textContent");
  EXPECT_TRUE(std::regex_match(age_text, std::regex(R"(last sample \d+ s ago)"))) << age_text;
  // The numbers are still the last sample's (greyed, not blanked), the ETA paused.
  const json latest = get_json("/api/latest");
  EXPECT_FALSE(latest["acquiring"].get<bool>());
  EXPECT_EQ(std::stod(page.eval("document.querySelector('[data-field=\"last_sample.rpm\"]').dataset.value")
                          .get<std::string>()),
            latest["last_sample"]["rpm"].get<double>());
  EXPECT_EQ(page.eval("document.querySelector('[data-field=\"dose.time_left_s\"]').textContent"), "paused");
  // /metrics: the live gauges absent, the rate 0, the last sample's time kept.
  m = http("/metrics");
  EXPECT_EQ(m.find("\nmilltwin_speed_rpm "), std::string::npos) << m;
  EXPECT_EQ(m.find("\nmilltwin_torque_newton_metres "), std::string::npos);
  EXPECT_EQ(m.find("\nmilltwin_power_watts "), std::string::npos);
  EXPECT_EQ(m.find("\nmilltwin_dose_time_left_seconds "), std::string::npos);
  EXPECT_EQ(metric(m, "milltwin_poll_rate_hertz"), 0);
  EXPECT_EQ(metric(m, "milltwin_acquiring"), 0);
  EXPECT_EQ(metric(m, "milltwin_last_sample_timestamp_seconds"), latest["last_sample"]["t_s"].get<double>());
  EXPECT_EQ(latest["acquisition"]["rate_Hz"].get<double>(), 0);

  for (const auto& e : page_errors(*page.cdp)) ADD_FAILURE() << e;
  d->signal(SIGTERM);
  EXPECT_EQ(d->wait(20s), 0) << log();
  // The daemon gone too: still FAULT, now because nothing answers; the age keeps growing.
  ASSERT_TRUE(page.until("milltwin.view.why === 'the daemon does not answer'", 15s)) << page.eval("milltwin.view").dump();
  EXPECT_EQ(page.eval("milltwin.view.state"), "FAULT");
  EXPECT_GT(page.eval("milltwin.view.age_s").get<double>(), age2);
}

TEST_F(DashboardTest, AnOutageIsAGapInEveryChart) {
  ASSERT_TRUE(fs::exists(milltwin::test::Chromium::kBinary)) << "scripts/deps.sh installs chromium";
  auto sim = simulator();
  auto d = daemon("[source]\nreconnect_min_s = 0.2\nreconnect_max_s = 0.5\n");
  ASSERT_TRUE(eventually([&] { return scalar(db_, "SELECT count(*) FROM stream_rollup_1s") >= 3; }, 60s)) << log();
  sim.reset();
  ASSERT_TRUE(eventually([&] { return get_json("/api/latest")["connected"] == false; }, 20s));
  std::this_thread::sleep_for(5s);  // an outage of at least 5 s
  const double before = scalar(db_, "SELECT max(t_s) FROM stream_rollup_1s");
  sim = simulator();
  ASSERT_TRUE(eventually([&] { return scalar(db_, "SELECT count(*) FROM stream_rollup_1s WHERE t_s > " +
                                                  std::to_string(before)) >= 4; }, 60s)) << log();

  // The stored rollup has the hole: seconds missing between two rows.
  const json s = get_json("/api/series?channel=power_W&since=-300&step_s=1");
  double widest = 0;
  for (std::size_t i = 1; i < s["t_s"].size(); ++i)
    widest = std::max(widest, s["t_s"][i].get<double>() - s["t_s"][i - 1].get<double>());
  ASSERT_GE(widest, 4) << s.dump();

  BrowserPage page(dir_, http_port_, 1400, 1000, false);
  ASSERT_TRUE(page.until(kReady, 60s));
  ASSERT_TRUE(page.renders(1));
  // Each chart: a null between two points at least 4 s apart, where the straight line was.
  for (const char* chart : {"rpm", "torque_Nm", "power_W", "std"}) {
    SCOPED_TRACE(chart);
    const json data = page.eval(std::string("milltwin.charts['") + chart + "'].data");
    int gaps = 0;
    for (std::size_t i = 1; i + 1 < data[0].size(); ++i)
      if (data[1][i].is_null() && !data[1][i - 1].is_null() && !data[1][i + 1].is_null() &&
          data[0][i + 1].get<double>() - data[0][i - 1].get<double>() >= 4)
        ++gaps;
    EXPECT_GE(gaps, 1) << data[0].dump();
  }
  // Apart from the nulls the power chart holds exactly the rollup's points.
  const json pts = page.eval(
      "(() => { const d = milltwin.charts.power_W.data, s = milltwin.series.power_W;"
      " const keep = d[0].map((_, i) => i).filter(i => d[1][i] !== null);"
      " return [keep.map(i => d[0][i]), keep.map(i => d[1][i]), s.t_s, s.mean]; })()");
  EXPECT_EQ(pts[0], pts[2]);
  EXPECT_EQ(pts[1], pts[3]);
  EXPECT_EQ(page.eval("milltwin.charts.power_W.series[1].spanGaps || false"), false);
  // Time axes in ISO 8601: the date on the first tick, then the time, as uPlot gets them.
  const json ticks = page.eval(
      "(u => u.axes[0].values(u, [u.data[0][0], u.data[0][0] + 10, u.data[0][0] + 20], 0, 80, 10))(milltwin.charts.power_W)");
  ASSERT_EQ(ticks.size(), 3u) << ticks.dump();
  EXPECT_TRUE(std::regex_match(ticks[0].get<std::string>(), std::regex(R"(\d{4}-\d{2}-\d{2}\n\d{2}:\d{2}:\d{2})"))) << ticks.dump();
  EXPECT_TRUE(std::regex_match(ticks[1].get<std::string>(), std::regex(R"(\d{2}:\d{2}:\d{2})"))) << ticks.dump();
  for (const auto& e : page_errors(*page.cdp)) ADD_FAILURE() << e;
  d->signal(SIGTERM);
  EXPECT_EQ(d->wait(20s), 0) << log();
}

TEST_F(DashboardTest, PageFitsAPhoneAndAWallDisplayWithoutSidewaysScroll) {
  ASSERT_TRUE(fs::exists(milltwin::test::Chromium::kBinary)) << "scripts/deps.sh installs chromium";
  auto sim = simulator();
  auto d = daemon("[bursts]\nduration_s = 1\nmilling_time_at_start_h = 0\n");  // one burst, at 0 h
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_bursts_stored_total") >= 1; }, 60s)) << log();
  BrowserPage page(dir_, http_port_, 390, 844, true);
  ASSERT_TRUE(page.until(kReady, 60s));
  // One burst at 0 h: the trend plots span a fraction of an hour around it, not 0-100 h.
  ASSERT_TRUE(page.until("milltwin.charts.trend['power_W.mean'].data[0].length === 1", 30s));
  for (const char* t : {"power_W.mean", "power_W.std", "torque_Nm.std", "rpm.std"}) {
    const json x = page.eval(std::string("(u => [u.scales.x.min, u.scales.x.max, u.data[0][0]])(milltwin.charts.trend['") +
                             t + "'])");
    SCOPED_TRACE(std::string(t) + ": " + x.dump());
    EXPECT_LT(x[0].get<double>(), x[2].get<double>());
    EXPECT_GT(x[1].get<double>(), x[2].get<double>());
    EXPECT_LE(x[1].get<double>() - x[0].get<double>(), 0.5);
  }
  // Nothing sticks out on the right: the page, every chart (axes, legends) and card.
  constexpr const char* kOverflow = R"js(
    (() => {
      const w = document.documentElement.clientWidth, out = [];
      if (document.documentElement.scrollWidth > w) out.push('page ' + document.documentElement.scrollWidth);
      for (const el of document.querySelectorAll('.uplot, .card, .chart, #banner, header'))
        if (el.getBoundingClientRect().right > w + 0.5)
          out.push((el.id || el.className) + ' ' + el.getBoundingClientRect().right);
      return [w, out];
    })()
  )js";
  for (const int width : {390, 360, 1920, 3840}) {
    SCOPED_TRACE("width " + std::to_string(width));
    page.resize(width, width < 1000 ? 844 : 1080, width < 1000);
    page.cdp->pump_for(1500ms);  // the charts follow the resize
    ASSERT_TRUE(page.renders(1));
    const json r = page.eval(kOverflow);
    if (width == 390) save_screenshot(*page.cdp, "dashboard-390px.png");
    EXPECT_EQ(r[0].get<int>(), width);
    EXPECT_TRUE(r[1].empty()) << r.dump();
    // The charts use the width they are given (not a fixed desktop minimum).
    const double chart_w = page.eval("milltwin.charts.power_W.width").get<double>();
    EXPECT_LE(chart_w, width);
    if (width < 1000) {
      EXPECT_GE(chart_w, width - 60);
    }
  }
  EXPECT_GE(page.eval("parseFloat(getComputedStyle(document.getElementById('banner-state')).fontSize)").get<double>(), 50)
      << "a wall display gets the larger type";
  // No reference dose: the hint says how to give one (this daemon has one: hidden).
  EXPECT_TRUE(page.eval("document.getElementById('dose-hint').hidden").get<bool>());
  for (const auto& e : page_errors(*page.cdp)) ADD_FAILURE() << e;
  d->signal(SIGTERM);
  EXPECT_EQ(d->wait(20s), 0) << log();
}

TEST_F(DashboardTest, ASlowSourceIsDegradedNotRunningAndWithoutAReferenceDoseTheHintShows) {
  ASSERT_TRUE(fs::exists(milltwin::test::Chromium::kBinary)) << "scripts/deps.sh installs chromium";
  if (std::system("/usr/bin/python3 -c 'import pymodbus.server' >/dev/null 2>&1") != 0)
    GTEST_SKIP() << "python3-pymodbus is not installed (scripts/deps.sh installs it)";
  // Debian's pymodbus answering 50 ms late: ~20 samples/s against a 1 kHz schedule.
  Proc peer({"/usr/bin/python3", kSrc + "/tests/daemon/pymodbus_peer.py", std::to_string(modbus_port_), "slow"},
            dir_ / "peer.log");
  std::this_thread::sleep_for(1500ms);
  std::ofstream(dir_ / "milltwind.toml") << "[batch]\nname = \"slow\"\npowder_mass_g = 50\n";
  Proc d({kBin + "milltwind", "--config", (dir_ / "milltwind.toml").string(), "--source",
          "modbus-tcp://127.0.0.1:" + std::to_string(modbus_port_), "--db", db_.string(), "--http",
          "127.0.0.1:" + std::to_string(http_port_)},
         dir_ / "milltwind.log");
  int code = 0;
  ASSERT_TRUE(eventually([&] {
    http("/healthz", "GET", &code);
    return code == 503;
  })) << log();
  BrowserPage page(dir_, http_port_, 1400, 1000, false);
  ASSERT_TRUE(page.until("window.milltwin && milltwin.view && milltwin.updates >= 2", 60s));
  ASSERT_TRUE(page.until("milltwin.view.state === 'DEGRADED'")) << page.eval("milltwin.view").dump();
  const std::string why = page.eval("document.getElementById('banner-why').textContent");
  EXPECT_EQ(why.rfind("sample rate ", 0), 0u) << why;
  EXPECT_NE(why.find("below 50 % of the poll rate 1000 Hz"), std::string::npos) << why;
  EXPECT_EQ(page.eval("getComputedStyle(document.getElementById('banner')).backgroundColor"), "rgb(179, 89, 0)");
  // Samples still arrive: the values are live, not greyed.
  EXPECT_FALSE(page.eval("milltwin.view.stale").get<bool>()) << page.eval("milltwin.view").dump();
  EXPECT_TRUE(std::isfinite(metric_now("milltwin_speed_rpm")));
  // No reference dose in this config: the hint shows, the progress is a dash.
  EXPECT_FALSE(page.eval("document.getElementById('dose-hint').hidden").get<bool>());
  EXPECT_GT(page.eval("document.getElementById('dose-hint').getBoundingClientRect().height").get<double>(), 0);
  EXPECT_EQ(page.eval("document.querySelector('[data-field=\"dose.progress\"]').textContent"), "–");
  for (const auto& e : page_errors(*page.cdp)) ADD_FAILURE() << e;
  d.signal(SIGTERM);
  EXPECT_EQ(d.wait(20s), 0) << log();
}

// ---------------------------------------------------------------------------
// The Grafana dashboard's queries against a store milltwind wrote
// ---------------------------------------------------------------------------

namespace {

std::vector<std::string> column_names(const fs::path& db, const std::string& sql) {
  sqlite3* h = nullptr;
  sqlite3_open_v2(db.c_str(), &h, SQLITE_OPEN_READONLY, nullptr);
  sqlite3_stmt* st = nullptr;
  std::vector<std::string> out;
  if (sqlite3_prepare_v2(h, sql.c_str(), -1, &st, nullptr) == SQLITE_OK)
    for (int c = 0; c < sqlite3_column_count(st); ++c) out.emplace_back(sqlite3_column_name(st, c));
  sqlite3_finalize(st);
  sqlite3_close(h);
  return out;
}

// What Grafana and the SQLite plugin make of a query before it reaches SQLite:
// dashboard variables replaced, then the plugin's one macro,
// $__unixEpochGroupSeconds(col, N) → cast((col / N) as int) * N, and the global
// $__from / $__to (milliseconds since the epoch).
std::string expand(std::string sql, const std::map<std::string, std::string>& vars, double from_ms, double to_ms) {
  for (const auto& [k, v] : vars) sql = std::regex_replace(sql, std::regex("\\$" + k + "\\b"), v);
  sql = std::regex_replace(sql, std::regex(R"(\$__unixEpochGroupSeconds\(\s*([^,()]+?)\s*,\s*(\d+)\s*\))"),
                           "cast(($1 / $2) as int) * $2");
  char f[32], t[32];
  std::snprintf(f, sizeof f, "%.0f", from_ms);
  std::snprintf(t, sizeof t, "%.0f", to_ms);
  sql = std::regex_replace(sql, std::regex(R"(\$__from\b)"), f);
  sql = std::regex_replace(sql, std::regex(R"(\$__to\b)"), t);
  return sql;
}

void each_target(const json& panels, const std::function<void(const json& panel, const json& target)>& f) {
  for (const auto& p : panels) {
    if (p.contains("panels")) each_target(p["panels"], f);
    if (p.contains("targets"))
      for (const auto& t : p["targets"]) f(p, t);
  }
}

}  // namespace

TEST_F(DashboardTest, GrafanaDashboardQueriesRunAgainstADaemonStore) {
  const json dash = json::parse(read_file(kSrc + "/deploy/grafana/dashboards/milltwin.json"));
  auto sim = simulator();
  auto d = three_bursts_and_a_twin();
  if (HasFatalFailure()) return;
  if (too_slow_) GTEST_SKIP() << "the twin runs are too slow under ASan";

  // The Prometheus panels use metrics the daemon exports.
  const std::string metrics = http("/metrics");
  int prom = 0;
  each_target(dash["panels"], [&](const json& p, const json& t) {
    if (!t.contains("expr")) return;
    ++prom;
    const std::string expr = t["expr"];
    const std::regex name(R"(milltwin_[a-z0-9_]+)");
    for (auto it = std::sregex_iterator(expr.begin(), expr.end(), name); it != std::sregex_iterator(); ++it)
      EXPECT_NE(metrics.find("\n" + it->str() + " "), std::string::npos)
          << p["title"] << ": " << it->str() << " is not in /metrics";
  });
  EXPECT_GE(prom, 4);

  freeze(sim);
  const json latest = get_json("/api/latest");
  const json trend = get_json("/api/trend");
  d->signal(SIGTERM);
  ASSERT_EQ(d->wait(30s), 0) << log();

  // The dashboard's variables as Grafana fills them: batch from its own query on the
  // chosen store; mill (Prometheus) and store (a data source) are not SQL.
  std::map<std::string, std::string> vars;
  for (const auto& v : dash["templating"]["list"]) {
    if (v["type"] == "query" && v["datasource"]["type"] == "frser-sqlite-datasource") {
      EXPECT_EQ(v["datasource"]["uid"], "${store}") << v["name"];
      const auto r = rows(db_, v["query"]["rawQueryText"]);
      ASSERT_FALSE(r.empty()) << v["name"];
      vars[v["name"]] = r[0][0].get<std::string>();
    } else if (v["type"] == "custom") {
      vars[v["name"]] = v["current"]["value"];
    }
  }
  EXPECT_EQ(vars["batch"], "live");
  // One mill at a time: every SQLite panel reads the store chosen for it.
  each_target(dash["panels"], [&](const json& p, const json& t) {
    if (t.contains("rawQueryText")) {
      EXPECT_EQ(p["datasource"]["uid"], "${store}") << p["title"];
      EXPECT_EQ(t["datasource"]["uid"], "${store}") << p["title"];
    }
  });
  const double first = scalar(db_, "SELECT min(t_s) FROM stream_rollup_1s");
  const double last = scalar(db_, "SELECT max(t_s) FROM stream_rollup_1s");
  const double from_ms = (first - 60) * 1000, to_ms = (last + 60) * 1000;

  int queries = 0;
  for (const std::string step : {"1", "60"}) {
    vars["step_s"] = step;
    auto check = [&](const std::string& title, const json& t) {
      if (!t.contains("rawQueryText")) return;
      ++queries;
      const std::string sql = expand(t["rawQueryText"], vars, from_ms, to_ms);
      SCOPED_TRACE(title + " (step_s " + step + "):\n" + sql);
      EXPECT_EQ(sql.find('$'), std::string::npos);  // every macro and variable replaced
      EXPECT_EQ(t["rawQueryText"], t["queryText"]);
      std::vector<json> r;
      try {
        r = rows(db_, sql);
      } catch (const std::exception& e) {
        ADD_FAILURE() << e.what();
        return;
      }
      // Every panel has rows on this store but the gaps one (a run may miss no poll).
      // (and the named channels': this daemon has none; NamedChannelsFlow... runs those)
      if (sql.find("FROM stream_gaps") == std::string::npos && sql.find("channel_indicators") == std::string::npos &&
          sql.find("stream_channel_") == std::string::npos) {
        EXPECT_FALSE(r.empty());
      }
      const auto cols = column_names(db_, sql);
      for (const auto& tc : t.value("timeColumns", json::array()))
        EXPECT_NE(std::find(cols.begin(), cols.end(), tc.get<std::string>()), cols.end()) << tc;
      if (title == "Energy and dose in the time range") {
        // Every stored sample for one period: the raw stream's sum. The daemon's own
        // integral (trapezoids, none across a gap) is at most the gaps' time less.
        ASSERT_EQ(r.size(), 1u);
        const double panel_Wh = r[0][0].get<double>();
        const double raw_Wh = scalar(db_, "SELECT sum(power_W) * 0.001 / 3600 FROM stream_samples");
        EXPECT_NEAR(panel_Wh, raw_Wh, 1e-9 * raw_Wh);
        const double daemon_Wh = latest["dose"]["energy_Wh"].get<double>();
        const double p_max = scalar(db_, "SELECT max(power_max_W) FROM stream_rollup_1s");
        EXPECT_GE(panel_Wh, 0.99 * daemon_Wh);
        EXPECT_LE(panel_Wh, 1.01 * daemon_Wh + p_max * latest["dose"]["uncovered_s"].get<double>() / 3600);
        EXPECT_NEAR(r[0][1].get<double>(), panel_Wh / 50.0, 1e-12);
      }
      if (title == "Power std") {
        // The SQL trend line is /api/trend's least-squares fit.
        const auto& tr = trend["indicators"]["power_W.std"];
        ASSERT_EQ(r.size(), tr["value"].size());
        for (const auto& row : r) {
          const double x = row[0].get<double>();
          const double want = tr["intercept"].get<double>() + tr["slope_per_h"].get<double>() * x;
          EXPECT_NEAR(row[2].get<double>(), want, 1e-9 * std::abs(want));
        }
      }
    };
    each_target(dash["panels"], [&](const json& p, const json& t) { check(p["title"], t); });
    for (const auto& a : dash["annotations"]["list"])
      if (a.contains("target")) check(a["name"], a["target"]);
  }
  EXPECT_GE(queries, 2 * 15);  // 15 panel queries and the annotation, at two steps

  // The example queries of docs/schema.md run on the same store; the ones on the
  // daemon's stream and rollup return rows (a daemon burst's raw power among them).
  const std::string schema = read_file(kSrc + "/docs/schema.md");
  const std::regex block(R"(```sql\n([\s\S]*?)```)");
  const auto burst = rows(db_, "SELECT min(id) FROM bursts")[0][0].get<std::int64_t>();
  int doc_queries = 0;
  vars = {{"batch", "live"}, {"burst", std::to_string(burst)}};
  for (auto it = std::sregex_iterator(schema.begin(), schema.end(), block); it != std::sregex_iterator(); ++it) {
    const std::string sql = expand((*it)[1].str(), vars, from_ms, to_ms);
    SCOPED_TRACE("docs/schema.md:\n" + sql);
    ++doc_queries;
    try {
      const auto r = rows(db_, sql);
      if (sql.find("stream_rollup_1s") != std::string::npos || sql.find("JOIN stream_samples") != std::string::npos) {
        EXPECT_FALSE(r.empty());
      }
    } catch (const std::exception& e) {
      ADD_FAILURE() << e.what();
    }
  }
  EXPECT_GE(doc_queries, 15);
  // Units on the signal panels.
  std::map<std::string, std::string> units;
  each_target(dash["panels"], [&](const json& p, const json&) {
    units[p["title"]] = p["fieldConfig"]["defaults"].value("unit", "");
  });
  EXPECT_EQ(units["Speed"], "rotrpm");
  EXPECT_EQ(units["Torque"], "forceNm");
  EXPECT_EQ(units["Power"], "watt");
}

// ---------------------------------------------------------------------------
// Named channels: a vial temperature from `milltwin simulate` to the page and a trend
// ---------------------------------------------------------------------------

// A minute of a running mill (1 ms rows) whose vial warms 0.5 °C/s, with a motor current
// beside it; torque rises with the row too, so that every stored sample shows whether
// its named channels came from the same row as its torque (one poll, one row).
void write_warming_burst(const fs::path& csv) {
  std::ofstream f(csv);
  f << "time_s,rpm,torque_Nm,power_W,vial_temperature_C,motor_current_A\n";
  char line[200];
  for (int row = 0; row < 60000; ++row) {
    const double t = row * 1e-3;
    const double rpm = 400 + 2 * std::sin(2 * M_PI * (400.0 / 60) * t);
    const double torque = 5 + row * 1e-5;
    std::snprintf(line, sizeof line, "%.3f,%.6f,%.6f,%.6f,%.2f,%.6f\n", t, rpm, torque, torque * rpm * 2 * M_PI / 60,
                  25 + 0.5 * t, 12 + row * 1e-6);
    f << line;
  }
}

// The register map both sides read: the temperature an int16 in hundredths of a degree on
// unit 2, the current a float64 in word-swapped input registers.
constexpr const char* kNamedRegisters =
    "[registers.vial_temperature_C]\naddress = 10\ntype = \"int16\"\nscale = 0.01\nunit_id = 2\n"
    "[registers.motor_current_A]\naddress = 20\ntype = \"float64\"\nword_order = \"CDAB\"\nfunction = \"input\"\n";

TEST_F(DashboardTest, NamedChannelsFlowFromTheSimulatorToThePageAndATrend) {
  ASSERT_TRUE(fs::exists(milltwin::test::Chromium::kBinary))
      << "Debian's chromium is needed for this test: scripts/deps.sh installs it";
  write_warming_burst(dir_ / "warming.csv");
  std::ofstream(dir_ / "registers.toml") << kNamedRegisters;
  auto sim = std::make_unique<Proc>(
      std::vector<std::string>{kBin + "milltwin", "simulate", "--modbus-tcp", "127.0.0.1:" + std::to_string(modbus_port_),
                               "--from", (dir_ / "warming.csv").string(), "--registers",
                               (dir_ / "registers.toml").string()},
      dir_ / "simulate.log");
  ASSERT_TRUE(eventually([&] { return harness::accepts_on_loopback(modbus_port_); }, 30s)) << read_file(dir_ / "simulate.log");
  auto d = daemon(std::string(kNamedRegisters) +
                  "[bursts]\nduration_s = 1\nevery_min = 0.04\nat_start = true\n[signal]\nrolling_window_s = 0.2\n");
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_bursts_stored_total") >= 4; }, 60s)) << log();
  // While acquiring: the live gauges of the named channels.
  const std::string metrics = http("/metrics");
  EXPECT_NE(metrics.find("milltwin_channel_value{channel=\"vial_temperature_C\",unit=\"C\"} "), std::string::npos);
  EXPECT_NE(metrics.find("milltwin_rolling_channel_mean{channel=\"motor_current_A\",unit=\"A\"} "), std::string::npos);
  // Then the source goes (well within the minute the simulator serves before it loops):
  // what follows reads a state that no longer changes.
  freeze(sim);

  // The live values and their series.
  const json latest = get_json("/api/latest");
  ASSERT_EQ(latest["channels"].size(), 2u) << latest.dump();
  const json& current = latest["channels"][0];
  const json& temp = latest["channels"][1];
  EXPECT_EQ(current["name"], "motor_current_A");
  EXPECT_EQ(current["unit"], "A");
  EXPECT_EQ(temp["name"], "vial_temperature_C");
  EXPECT_EQ(temp["unit"], "C");
  EXPECT_GT(temp["value"].get<double>(), 25);
  EXPECT_LT(temp["value"].get<double>(), 55);
  EXPECT_NEAR(current["value"].get<double>(), 12.03, 0.031);
  const json series = get_json("/api/series?channel=vial_temperature_C&since=-300&step_s=1");
  EXPECT_EQ(series["unit"], "C");
  ASSERT_GE(series["mean"].size(), 3u);
  for (const auto& m : series["mean"]) {
    EXPECT_GE(m.get<double>(), 25);
    EXPECT_LE(m.get<double>(), 55);
  }
  int code = 0;
  const std::string refused = http("/api/series?channel=vial_temp", "GET", &code);
  EXPECT_EQ(code, 400);
  EXPECT_NE(refused.find("motor_current_A, vial_temperature_C"), std::string::npos) << refused;

  // The page: a card, a chart and a trend plot per named channel, the card's number /api/latest's.
  BrowserPage page(dir_, http_port_, 1400, 1000, false);
  auto& cdp = *page.cdp;
  ASSERT_TRUE(page.until(
      "window.milltwin && milltwin.charts.vial_temperature_C && milltwin.charts.trend['vial_temperature_C.mean'] && "
      "milltwin.charts.vial_temperature_C.data[0].length > 0 && "
      "milltwin.charts.trend['vial_temperature_C.mean'].data[0].length >= 4",
      60s));
  const json value_on_page = cdp.eval(
      "document.querySelector('[data-channel=\"vial_temperature_C\"] [data-field=\"channels.1.value\"]').dataset.value");
  EXPECT_EQ(std::stod(value_on_page.get<std::string>()), temp["value"].get<double>());
  EXPECT_EQ(cdp.eval("document.querySelector('[data-channel=\"vial_temperature_C\"] h2').firstChild.textContent.trim()"),
            "vial_temperature_C");
  EXPECT_EQ(cdp.eval("document.getElementById('named-cards').hidden"), false);
  EXPECT_EQ(cdp.eval("milltwin.errors").get<int>(), 0);

  // The trend: the vial warms 0.5 °C per second served, 1800 °C/h of wall time; milling
  // time leaves out the polls missed (gaps), so per hour of milling it is that times the
  // wall time per milling time of the bursts (checked below, from the stored bursts).
  const json trend = get_json("/api/trend");
  const json& t = trend["indicators"]["vial_temperature_C.mean"];
  ASSERT_TRUE(t.is_object()) << trend.dump();
  EXPECT_EQ(t["unit"], "C");
  EXPECT_GE(t["n"].get<int>(), 4);
  EXPECT_TRUE(t["detectable"].get<bool>()) << t.dump();
  EXPECT_TRUE(trend["indicators"]["motor_current_A.std"].is_object());

  d->signal(SIGTERM);
  ASSERT_EQ(d->wait(30s), 0) << log();
  const auto span = rows(db_, "SELECT max(t0_s) - min(t0_s), max(milling_time_h) - min(milling_time_h) FROM bursts")[0];
  const double wall_per_milling = span[0].get<double>() / 3600 / span[1].get<double>();
  EXPECT_GE(wall_per_milling, 1.0);
  EXPECT_NEAR(t["slope_per_h"].get<double>(), 1800 * wall_per_milling, 0.05 * 1800 * wall_per_milling) << t.dump();
  // Every stored sample's named values are its poll's: temperature and current follow the
  // torque (int16 hundredths, float32 torque, float64 current). The three are three
  // requests (another unit id, input registers), so the simulator may have moved on a
  // few rows between them: 20 rows (20 ms) at most, 0.01 °C and 2e-5 A; a wrong scale,
  // word order or unit would be off by far more.
  const double stream = scalar(db_, "SELECT count(*) FROM stream_samples");
  EXPECT_GT(stream, 1000);
  EXPECT_EQ(scalar(db_, "SELECT count(*) FROM stream_channel_samples WHERE channel = 'vial_temperature_C'"), stream);
  EXPECT_LT(scalar(db_, "SELECT max(abs(c.value - (25 + 50 * (s.torque_Nm - 5)))) FROM stream_samples s "
                        "JOIN stream_channel_samples c ON c.batch_id = s.batch_id AND c.t_s = s.t_s "
                        "WHERE c.channel = 'vial_temperature_C'"),
            0.005 + 20 * 0.0005);
  EXPECT_LT(scalar(db_, "SELECT max(abs((c.value - 12) * 10 - (s.torque_Nm - 5))) FROM stream_samples s "
                        "JOIN stream_channel_samples c ON c.batch_id = s.batch_id AND c.t_s = s.t_s "
                        "WHERE c.channel = 'motor_current_A'"),
            20 * 1e-5);
  EXPECT_GE(scalar(db_, "SELECT count(*) FROM channel_indicators WHERE channel = 'vial_temperature_C' AND unit = 'C'"), 4);
  EXPECT_GT(scalar(db_, "SELECT count(*) FROM channel_rolling WHERE channel = 'vial_temperature_C'"), 0);
  EXPECT_EQ(rows(db_, "SELECT unit FROM stream_channels WHERE channel = 'motor_current_A'")[0][0], "A");

  // `milltwin trend` reads the same bursts: the temperature trend is an indicator like any.
  const json cli = json::parse(run(kBin + "milltwin trend --db " + db_.string() + " --batch live --min-span-h 0 --json"));
  ASSERT_TRUE(cli["trends"].contains("vial_temperature_C.mean")) << cli.dump();
  EXPECT_TRUE(cli["trends"]["vial_temperature_C.mean"]["detectable"].get<bool>());
  EXPECT_NEAR(cli["trends"]["vial_temperature_C.mean"]["slope_per_h"].get<double>(),
              t["slope_per_h"].get<double>(), 1e-9 * 1800);

  // Grafana's named-channel panels have rows on this store.
  const json dash = json::parse(read_file(kSrc + "/deploy/grafana/dashboards/milltwin.json"));
  const double first = scalar(db_, "SELECT min(t_s) FROM stream_rollup_1s");
  const double last = scalar(db_, "SELECT max(t_s) FROM stream_rollup_1s");
  int named_panels = 0;
  each_target(dash["panels"], [&](const json& p, const json& tg) {
    if (!tg.contains("rawQueryText")) return;
    const std::string raw = tg["rawQueryText"];
    if (raw.find("channel_indicators") == std::string::npos && raw.find("stream_channel_") == std::string::npos) return;
    ++named_panels;
    const std::string sql = expand(raw, {{"batch", "live"}, {"step_s", "1"}}, (first - 60) * 1000, (last + 60) * 1000);
    SCOPED_TRACE(p["title"].get<std::string>() + ":\n" + sql);
    EXPECT_FALSE(rows(db_, sql).empty());
  });
  EXPECT_EQ(named_panels, 2);
}
