// Helpers shared by the daemon's tests (test_daemon.cpp, test_faults.cpp): child processes, HTTP
// through curl, metrics, one-scalar SQLite queries and the fixture that starts
// milltwind on loopback ports with its own temporary directory.
#pragma once

#include <gtest/gtest.h>
#include <netinet/in.h>
#include <signal.h>
#include <sqlite3.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "../common/shell.hpp"

namespace harness {

namespace fs = std::filesystem;
using namespace std::chrono_literals;


inline const std::string kBin = std::string(MILLTWIN_BINARY_DIR) + "/bin/";
inline const std::string kCsv = std::string(MILLTWIN_SOURCE_DIR) + "/data/bursts/almgo-400rpm/almgo_400rpm_t1.00h.csv";

inline int free_port() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
  socklen_t len = sizeof a;
  getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  close(fd);
  return ntohs(a.sin_port);
}

// A connected socket to 127.0.0.1:port (the caller closes it), or -1 when nothing accepts.
inline int connect_loopback(int port) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  if (connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    close(fd);
    return -1;
  }
  return fd;
}
// Whether something accepts connections on 127.0.0.1:port now.
inline bool accepts_on_loopback(int port) {
  const int fd = connect_loopback(port);
  if (fd >= 0) close(fd);
  return fd >= 0;
}

// The acquisition's counts from the daemon's stop line in its log (-1: no such line):
// "acquire: stopped: P polls, S samples, F faults, B bad answers, I invalid, R out of range, C reconnects"
struct StopCounts {
  long polls = -1, samples = -1, faults = -1, bad = -1, invalid = -1, out_of_range = -1, reconnects = -1;
};
inline StopCounts stop_counts(const std::string& log) {
  static const std::regex re(
      R"(acquire: stopped: (\d+) polls, (\d+) samples, (\d+) faults, (\d+) bad answers, (\d+) invalid, (\d+) out of range, (\d+) reconnects)");
  std::smatch m;
  StopCounts c;
  if (std::regex_search(log, m, re)) {
    c.polls = std::stol(m[1]);
    c.samples = std::stol(m[2]);
    c.faults = std::stol(m[3]);
    c.bad = std::stol(m[4]);
    c.invalid = std::stol(m[5]);
    c.out_of_range = std::stol(m[6]);
    c.reconnects = std::stol(m[7]);
  }
  return c;
}

// A child process; killed (SIGKILL) if still running at destruction.
class Proc {
 public:
  Proc(std::vector<std::string> argv, const fs::path& log) {
    pid_ = fork();
    if (pid_ == 0) {
      FILE* f = std::fopen(log.c_str(), "a");
      dup2(fileno(f), 1);
      dup2(fileno(f), 2);
      std::vector<char*> args;
      for (auto& a : argv) args.push_back(a.data());
      args.push_back(nullptr);
      execv(args[0], args.data());
      _exit(127);
    }
  }
  ~Proc() {
    if (pid_ > 0) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
  }
  void signal(int sig) { kill(pid_, sig); }
  pid_t pid() const { return pid_; }
  // Exit status (or 128+signal); -1 if still running after `timeout`.
  int wait(std::chrono::milliseconds timeout) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
      int st = 0;
      if (waitpid(pid_, &st, WNOHANG) == pid_) {
        pid_ = -1;
        return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
      }
      std::this_thread::sleep_for(20ms);
    }
    return -1;
  }

 private:
  pid_t pid_ = -1;
};

using testshell::run;

inline bool eventually(const std::function<bool()>& pred, std::chrono::seconds timeout = 20s) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < end) {
    if (pred()) return true;
    std::this_thread::sleep_for(50ms);
  }
  return pred();
}

inline double metric(const std::string& text, const std::string& name) {
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line))
    if (line.rfind(name + " ", 0) == 0) return std::stod(line.substr(name.size() + 1));
  return NAN;
}

inline std::string read_file(const fs::path& p) {
  std::ifstream f(p);
  return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}

// One scalar from a query (a read-only connection of our own).
inline double query(const fs::path& db, const std::string& sql) {
  sqlite3* h = nullptr;
  sqlite3_open_v2(db.c_str(), &h, SQLITE_OPEN_READONLY, nullptr);
  sqlite3_stmt* st = nullptr;
  double v = NAN;
  if (sqlite3_prepare_v2(h, sql.c_str(), -1, &st, nullptr) == SQLITE_OK && sqlite3_step(st) == SQLITE_ROW)
    v = sqlite3_column_type(st, 0) == SQLITE_TEXT
            ? (std::string(reinterpret_cast<const char*>(sqlite3_column_text(st, 0))) == "ok" ? 1.0 : 0.0)
            : sqlite3_column_double(st, 0);
  sqlite3_finalize(st);
  sqlite3_close(h);
  return v;
}

// One text value from a query; nullopt for NULL or no row.
inline std::optional<std::string> query_text(const fs::path& db, const std::string& sql) {
  sqlite3* h = nullptr;
  sqlite3_open_v2(db.c_str(), &h, SQLITE_OPEN_READONLY, nullptr);
  sqlite3_stmt* st = nullptr;
  std::optional<std::string> v;
  if (sqlite3_prepare_v2(h, sql.c_str(), -1, &st, nullptr) == SQLITE_OK && sqlite3_step(st) == SQLITE_ROW &&
      sqlite3_column_type(st, 0) != SQLITE_NULL)
    v = reinterpret_cast<const char*>(sqlite3_column_text(st, 0));
  sqlite3_finalize(st);
  sqlite3_close(h);
  return v;
}

class DaemonHarness : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("milltwind-" + std::to_string(getpid()) + "-" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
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
  std::unique_ptr<Proc> simulator() {
    return std::make_unique<Proc>(std::vector<std::string>{kBin + "milltwin", "simulate", "--modbus-tcp",
                                                           "127.0.0.1:" + std::to_string(modbus_port_), "--from", kCsv},
                                  dir_ / "simulate.log");
  }
  std::unique_ptr<Proc> daemon(const std::string& extra_toml = "") {
    return daemon_on(db_, extra_toml, "milltwind.log");
  }
  std::unique_ptr<Proc> daemon_on(const fs::path& db, const std::string& extra_toml, const std::string& log_name) {
    std::ofstream(dir_ / "milltwind.toml") << "[batch]\nname = \"live\"\npowder_mass_g = 50\n"
                                           << "[dose]\nreference_Wh_per_g = 0.5\n"
                                           << "[source]\nreconnect_max_s = 0.4\n"
                                           << "[stream]\nflush_every_s = 0.05\n"
                                           << extra_toml;
    return std::make_unique<Proc>(
        std::vector<std::string>{kBin + "milltwind", "--config", (dir_ / "milltwind.toml").string(), "--source",
                                 "modbus-tcp://127.0.0.1:" + std::to_string(modbus_port_), "--db", db.string(),
                                 "--http", "127.0.0.1:" + std::to_string(http_port_)},
        dir_ / log_name);
  }
  std::string http(const std::string& path, const std::string& method = "GET", int* code = nullptr) {
    std::string out = run("curl -s -m 5 -X " + method + " -w '\\n%{http_code}' 'http://127.0.0.1:" +
                          std::to_string(http_port_) + path + "'");
    const auto nl = out.rfind('\n');
    if (code) *code = nl == std::string::npos ? 0 : std::atoi(out.c_str() + nl + 1);
    return nl == std::string::npos ? out : out.substr(0, nl);
  }
  double metric_now(const std::string& name) { return metric(http("/metrics"), name); }

  fs::path dir_, db_;
  int modbus_port_ = 0, http_port_ = 0;
};

}  // namespace harness
