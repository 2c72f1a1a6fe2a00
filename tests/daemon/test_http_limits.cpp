// milltwind's HTTP under clumsy or hostile clients: listening beyond loopback, the
// bearer token, the session cap with acquisition unaffected, accept errors when out of
// file descriptors, and numbers checked against sane ranges.
#include <fcntl.h>

#include "harness.hpp"

using namespace harness;
using namespace std::chrono_literals;

namespace {

class HttpLimitsTest : public DaemonHarness {
 protected:
  // milltwind with its own config file (no [source] of the harness).
  std::unique_ptr<Proc> daemon_with(const std::string& toml, const std::string& listen, const std::string& prefix = "") {
    std::ofstream(dir_ / "own.toml") << "[stream]\nflush_every_s = 0.05\n" << toml;
    std::vector<std::string> argv;
    const std::string cmd = kBin + "milltwind --config " + (dir_ / "own.toml").string() + " --source modbus-tcp://127.0.0.1:" +
                            std::to_string(modbus_port_) + " --db " + db_.string() + " --http " + listen;
    if (prefix.empty()) {
      std::istringstream in(cmd);
      for (std::string w; in >> w;) argv.push_back(w);
    } else {
      argv = {"/bin/sh", "-c", prefix + " exec " + cmd};
    }
    return std::make_unique<Proc>(argv, dir_ / "milltwind.log");
  }
  int post(const std::string& path, const std::string& header = "") {
    const std::string out = run("curl -s -m 5 -o /dev/null -w '%{http_code}' -X POST " +
                                (header.empty() ? std::string() : "-H '" + header + "' ") + "'http://127.0.0.1:" +
                                std::to_string(http_port_) + path + "'");
    return std::atoi(out.c_str());
  }
  double samples_in_db() { return query(db_, "SELECT count(*) FROM stream_samples"); }
};

// CPU seconds (user + system) of a process, from /proc/PID/stat.
double cpu_s(pid_t pid) {
  std::ifstream f("/proc/" + std::to_string(pid) + "/stat");
  std::string s((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  std::istringstream in(s.substr(s.rfind(')') + 2));
  std::string field;
  double ut = 0, st = 0;
  for (int i = 3; in >> field; ++i) {
    if (i == 14) ut = std::stod(field);
    if (i == 15) {
      st = std::stod(field);
      break;
    }
  }
  return (ut + st) / static_cast<double>(sysconf(_SC_CLK_TCK));
}

}  // namespace

TEST_F(HttpLimitsTest, ListeningBeyondLoopbackNeedsAnExplicitSettingAndPostNeedsTheToken) {
  int st = 0;
  std::string out = run(kBin + "milltwind --check-config --http 0.0.0.0:" + std::to_string(http_port_) + " 2>&1", &st);
  EXPECT_EQ(st, 1) << out;
  EXPECT_NE(out.find("listens beyond this machine: set http.allow_remote = true"), std::string::npos) << out;

  auto sim = simulator();
  const std::string any = "0.0.0.0:" + std::to_string(http_port_);
  {  // allowed, no token: read-only
    auto d = daemon_with("[http]\nallow_remote = true\n", any);
    ASSERT_TRUE(eventually([&] { return metric_now("milltwin_samples_total") > 50; })) << read_file(dir_ / "milltwind.log");
    EXPECT_EQ(post("/api/bursts"), 403);
    EXPECT_EQ(post("/api/dose?powder_mass_g=10"), 403);
    int code = 0;
    http("/api/latest", "GET", &code);
    EXPECT_EQ(code, 200);
    EXPECT_NE(read_file(dir_ / "milltwind.log").find("beyond this machine (http.allow_remote); POST endpoints are refused"),
              std::string::npos);
    d->signal(SIGTERM);
    EXPECT_EQ(d->wait(20s), 0);
  }
  {  // with a token
    auto d = daemon_with("[http]\nallow_remote = true\ntoken = \"s3cret-token-0123456789\"\n", any);
    ASSERT_TRUE(eventually([&] { return metric_now("milltwin_samples_total") > 50; })) << read_file(dir_ / "milltwind.log");
    EXPECT_EQ(post("/api/bursts"), 401);
    EXPECT_EQ(post("/api/bursts", "Authorization: Bearer wrong-token-0123456789"), 401);
    EXPECT_EQ(post("/api/bursts", "Authorization: Bearer s3cret-token-0123456789"), 202);
    EXPECT_GE(metric_now("milltwin_http_unauthorised_total"), 2);
  }
  std::ofstream(dir_ / "short.toml") << "[http]\ntoken = \"short\"\n";
  out = run(kBin + "milltwind --check-config --config " + (dir_ / "short.toml").string() + " 2>&1", &st);
  EXPECT_EQ(st, 1);
  EXPECT_NE(out.find(":2: http.token must be at least 16 characters"), std::string::npos) << out;
}

TEST_F(HttpLimitsTest, TheSessionCapClosesExtraConnectionsAndAcquisitionGoesOn) {
  auto sim = simulator();
  auto d = daemon_with("[http]\nmax_sessions = 4\n", "127.0.0.1:" + std::to_string(http_port_));
  ASSERT_TRUE(eventually([&] { return samples_in_db() > 200; })) << read_file(dir_ / "milltwind.log");
  std::vector<int> idle;
  for (int i = 0; i < 40; ++i) idle.push_back(connect_loopback(http_port_));  // and say nothing
  std::this_thread::sleep_for(500ms);
  int closed = 0;
  for (int fd : idle) {
    char c;
    if (fd >= 0 && recv(fd, &c, 1, MSG_DONTWAIT) == 0) ++closed;  // EOF: closed by the daemon
  }
  EXPECT_GE(closed, 36);
  // While the cap is hit, samples keep reaching the database at the poll rate.
  const double n0 = samples_in_db();
  const auto t0 = std::chrono::steady_clock::now();
  std::this_thread::sleep_for(2s);
  const double rate = (samples_in_db() - n0) / std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_GT(rate, 300) << "samples per second while the HTTP cap was hit";
  for (int fd : idle)
    if (fd >= 0) close(fd);
  // Each connection beyond the cap closed the oldest waiting one (none was busy answering).
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_http_sessions_evicted_total") >= 36; }));
  EXPECT_EQ(metric_now("milltwin_http_sessions_refused_total"), 0);
}

// 64 idle connections (the default cap) from one client, then more: /healthz and
// /metrics answer at once, each from a new connection, and the idle ones are closed
// oldest first, beyond http.max_sessions_per_client of that client.
TEST_F(HttpLimitsTest, IdleConnectionsNeverLockOutHealthzAndMetrics) {
  auto sim = simulator();
  auto d = daemon_with("", "127.0.0.1:" + std::to_string(http_port_));
  ASSERT_TRUE(eventually([&] { return samples_in_db() > 100; })) << read_file(dir_ / "milltwind.log");
  std::vector<int> idle;
  for (int i = 0; i < 80; ++i) idle.push_back(connect_loopback(http_port_));
  std::this_thread::sleep_for(300ms);
  for (const char* path : {"/healthz", "/metrics"}) {
    const auto t0 = std::chrono::steady_clock::now();
    int st = 0;
    const std::string out = run("curl -s -m 2 -o /dev/null -w '%{http_code}' 'http://127.0.0.1:" +
                                    std::to_string(http_port_) + path + "'",
                                &st);
    EXPECT_EQ(out, "200") << path;
    EXPECT_LT(std::chrono::steady_clock::now() - t0, 1s) << path;
  }
  int closed = 0;
  for (int fd : idle) {
    char c;
    if (fd >= 0 && recv(fd, &c, 1, MSG_DONTWAIT) == 0) ++closed;
  }
  EXPECT_GE(closed, 80 - 16);  // http.max_sessions_per_client = 16 by default
  EXPECT_LE(metric_now("milltwin_http_sessions"), 16 + 1);
  for (int fd : idle)
    if (fd >= 0) close(fd);
}

// A port out of range is an error, not a silent other port (70000 would bind 4464).
TEST_F(HttpLimitsTest, AnOutOfRangeListenPortIsAnError) {
  for (const std::string listen : {"127.0.0.1:70000", "127.0.0.1:-1", "127.0.0.1:80x"}) {
    int st = 0;
    const std::string out = run(kBin + "milltwind --check-config --source modbus-tcp://127.0.0.1:1 --db " +
                                    db_.string() + " --http " + listen + " 2>&1",
                                &st);
    EXPECT_EQ(st, 1) << out;
    EXPECT_NE(out.find("http.listen (--http) '" + listen + "': the port must be a number from 0 to 65535"),
              std::string::npos)
        << out;
  }
}

TEST_F(HttpLimitsTest, OutOfFileDescriptorsTheAcceptLoopPausesInsteadOfSpinning) {
#if defined(__SANITIZE_ADDRESS__)
  // With no descriptor left, UBSan's own check of a vptr (it probes memory through a
  // pipe) fails and reports a false "invalid vptr" in Boost.System: this case runs in
  // the Release build only.
  GTEST_SKIP() << "out of file descriptors the sanitizers cannot check memory; run in the Release build";
#endif
  auto sim = simulator();
  // Few descriptors, a cap above them: accepts fail with EMFILE.
  auto d = daemon_with("[http]\nmax_sessions = 1000\nmax_sessions_per_client = 1000\n", "127.0.0.1:" + std::to_string(http_port_), "ulimit -n 48;");
  ASSERT_TRUE(eventually([&] { return samples_in_db() > 200; })) << read_file(dir_ / "milltwind.log");
  std::vector<int> idle;
  for (int i = 0; i < 80; ++i) idle.push_back(connect_loopback(http_port_));
  std::this_thread::sleep_for(500ms);
  const double cpu0 = cpu_s(d->pid()), n0 = samples_in_db();
  std::this_thread::sleep_for(3s);
  const double cpu = cpu_s(d->pid()) - cpu0, samples = samples_in_db() - n0;
  EXPECT_LT(cpu, 1.5) << "CPU seconds in 3 s with accepts failing (a spinning loop takes ~3)";
  EXPECT_GT(samples, 900) << "acquisition went on";
  for (int fd : idle)
    if (fd >= 0) close(fd);
  // Once descriptors are free again, HTTP answers, and the failures were counted.
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_http_accept_errors_total") >= 1; }, 30s))
      << read_file(dir_ / "milltwind.log");
}

// Checks across two keys name the file and the line of the key set last in the file.
TEST_F(HttpLimitsTest, ChecksAcrossKeysNameFileAndLine) {
  std::ofstream(dir_ / "cross.toml") << "[source]\nreconnect_min_s = 5\nreconnect_max_s = 1\n"
                                     << "[bursts]\nevery_min = 0.05\nduration_s = 10\n"
                                     << "[stream]\nretention_h = 10\nrollup_retention_h = 1\n"
                                     << "[http]\nlisten = \"0.0.0.0:1\"\n";
  int st = 0;
  const std::string f = (dir_ / "cross.toml").string();
  const std::string out = run(kBin + "milltwind --check-config --config " + f + " 2>&1", &st);
  EXPECT_EQ(st, 1);
  for (const std::string& want : {f + ":3: source.reconnect_max_s must be >= source.reconnect_min_s",
                                  f + ":6: bursts.duration_s must not exceed bursts.every_min",
                                  f + ":9: stream.rollup_retention_h must be 0",
                                  f + ":11: http.listen (--http) '0.0.0.0:1' listens beyond this machine"})
    EXPECT_NE(out.find(want), std::string::npos) << want << "\n" << out;
}

TEST_F(HttpLimitsTest, NumbersOutsideSaneRangesAreRefusedNamingWhere) {
  std::ofstream(dir_ / "bad.toml") << "[dose]\nreference_Wh_per_g = inf\n"
                                   << "[stream]\nflush_every_s = 1e9\nretention_h = 5e-324\n"
                                   << "[source]\nperiod_s = 1e-300\n";
  int st = 0;
  const std::string f = (dir_ / "bad.toml").string();
  const std::string out = run(kBin + "milltwind --check-config --config " + f + " 2>&1", &st);
  EXPECT_EQ(st, 1);
  for (const std::string& want :
       {f + ":2: dose.reference_Wh_per_g must be in [1e-06, 1e+06], got inf",
        f + ":4: stream.flush_every_s must be in [0.001, 60], got 1e+09",
        f + ":5: stream.retention_h must be 0 or in [0.01, 876000], got 4.94066e-324",
        f + ":7: source.period_s must be in [1e-05, 60], got 1e-300"})
    EXPECT_NE(out.find(want), std::string::npos) << want << "\n" << out;

  auto sim = simulator();
  auto d = daemon();
  ASSERT_TRUE(eventually([&] { return metric_now("milltwin_samples_total") > 50; })) << read_file(dir_ / "milltwind.log");
  for (const char* v : {"1e-300", "5e-324", "0x10", "inf", "nan", "1e400", "", "12abc"}) {
    int code = 0;
    const std::string body = http(std::string("/api/dose?reference_Wh_per_g=") + v, "POST", &code);
    EXPECT_EQ(code, 400) << v << ": " << body;
    EXPECT_NE(body.find("parameter 'reference_Wh_per_g'"), std::string::npos) << v << ": " << body;
  }
  int code = 0;
  http("/api/dose?reference_Wh_per_g=0.8", "POST", &code);
  EXPECT_EQ(code, 200);
}
