// A small Chrome DevTools Protocol client for the dashboard's browser test: a real
// headless Chromium (Debian's `chromium`), driven over its remote-debugging
// WebSocket with Boost.Beast. Nothing is downloaded at test time.
#pragma once

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <boost/asio/connect.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/websocket.hpp>
#include <chrono>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace milltwin::test {

// One CDP connection (a page target). Events are kept in arrival order; call()
// waits for the answer to its own id while collecting the events that come first.
class Cdp {
 public:
  Cdp(const std::string& host, const std::string& port, const std::string& path) : ws_(io_) {
    namespace asio = boost::asio;
    asio::ip::tcp::resolver resolver(io_);
    auto& tcp = boost::beast::get_lowest_layer(ws_);
    tcp.expires_after(std::chrono::seconds(10));
    tcp.connect(resolver.resolve(host, port));
    tcp.expires_never();
    ws_.read_message_max(64 * 1024 * 1024);  // screenshots
    ws_.handshake(host + ":" + port, path);
    read_next();
  }
  ~Cdp() {
    boost::beast::error_code ec;
    boost::beast::get_lowest_layer(ws_).socket().close(ec);
  }

  // Sends METHOD with PARAMS; returns its "result" (throws on an "error" or a timeout).
  nlohmann::json call(const std::string& method, const nlohmann::json& params = nlohmann::json::object(),
                      std::chrono::milliseconds timeout = std::chrono::seconds(30)) {
    const int id = next_id_++;
    const std::string text = nlohmann::json{{"id", id}, {"method", method}, {"params", params}}.dump();
    bool written = false;
    boost::beast::error_code wec;
    ws_.async_write(boost::asio::buffer(text), [&](boost::beast::error_code ec, std::size_t) {
      written = true;
      wec = ec;
    });
    nlohmann::json answer;
    const bool ok = pump_until(
        [&] {
          for (auto it = pending_.begin(); it != pending_.end(); ++it)
            if (it->contains("id") && (*it)["id"] == id) {
              answer = std::move(*it);
              pending_.erase(it);
              return written;
            }
          return false;
        },
        timeout);
    if (wec) throw std::runtime_error("cdp: " + method + ": write: " + wec.message());
    if (!ok) throw std::runtime_error("cdp: " + method + ": no answer within the timeout");
    if (answer.contains("error")) throw std::runtime_error("cdp: " + method + ": " + answer["error"].dump());
    return answer.value("result", nlohmann::json::object());
  }

  // Runs the event loop until pred() holds or the time is up; events go to events().
  bool pump_until(const std::function<bool()>& pred, std::chrono::milliseconds timeout) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    for (;;) {
      move_events();
      if (pred()) return true;
      if (!read_error_.empty()) throw std::runtime_error("cdp: read: " + read_error_);
      if (std::chrono::steady_clock::now() >= end) return false;
      io_.restart();
      io_.run_for(std::chrono::milliseconds(20));
    }
  }
  void pump_for(std::chrono::milliseconds t) {
    pump_until([] { return false; }, t);
  }

  // Evaluates a JavaScript expression in the page; returns its value (JSON-able).
  nlohmann::json eval(const std::string& expression) {
    const auto r = call("Runtime.evaluate", {{"expression", expression}, {"returnByValue", true}, {"awaitPromise", true}});
    if (r.contains("exceptionDetails")) throw std::runtime_error("eval: " + expression + ": " + r["exceptionDetails"].dump());
    return r["result"].value("value", nlohmann::json());
  }

  const std::vector<nlohmann::json>& events() const { return events_; }

 private:
  void read_next() {
    buffer_.clear();
    ws_.async_read(buffer_, [this](boost::beast::error_code ec, std::size_t) {
      if (ec) {
        read_error_ = ec.message();
        return;
      }
      pending_.push_back(nlohmann::json::parse(boost::beast::buffers_to_string(buffer_.data())));
      read_next();
    });
  }
  void move_events() {
    for (auto it = pending_.begin(); it != pending_.end();) {
      if (it->contains("method")) {
        events_.push_back(std::move(*it));
        it = pending_.erase(it);
      } else {
        ++it;
      }
    }
  }

  boost::asio::io_context io_;
  boost::beast::websocket::stream<boost::beast::tcp_stream> ws_;
  boost::beast::flat_buffer buffer_;
  std::deque<nlohmann::json> pending_;
  std::vector<nlohmann::json> events_;
  std::string read_error_;
  int next_id_ = 1;
};

// Debian's headless Chromium with a fresh profile and its DevTools port; killed
// (with its process group) at destruction.
class Chromium {
 public:
  static constexpr const char* kBinary = "/usr/bin/chromium";

  Chromium(const std::filesystem::path& profile, const std::filesystem::path& log) {
    std::filesystem::create_directories(profile);
    pid_ = fork();
    if (pid_ == 0) {
      setpgid(0, 0);
      FILE* f = std::fopen(log.c_str(), "a");
      dup2(fileno(f), 1);
      dup2(fileno(f), 2);
      const std::string dir = "--user-data-dir=" + profile.string();
      std::vector<std::string> argv = {kBinary, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                                       "--no-first-run", "--disable-background-networking",
                                       "--disable-component-update", "--disable-sync",
                                       "--disable-dev-shm-usage", "--hide-scrollbars", "--mute-audio",
                                       "--remote-debugging-address=127.0.0.1", "--remote-debugging-port=0", dir,
                                       "--window-size=1400,1000", "about:blank"};
      std::vector<char*> args;
      for (auto& a : argv) args.push_back(a.data());
      args.push_back(nullptr);
      execv(args[0], args.data());
      _exit(127);
    }
    // The browser writes its port (and the browser target's path) once it listens.
    const auto file = profile / "DevToolsActivePort";
    const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (std::chrono::steady_clock::now() < end) {
      std::ifstream in(file);
      std::string line;
      if (in && std::getline(in, line) && !line.empty()) {
        port_ = line;
        break;
      }
      int st = 0;
      if (waitpid(pid_, &st, WNOHANG) == pid_) {
        pid_ = -1;
        throw std::runtime_error("chromium exited at start (log: " + log.string() + ")");
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    if (port_.empty()) throw std::runtime_error("chromium wrote no DevToolsActivePort within 60 s");
  }
  ~Chromium() {
    if (pid_ > 0) {
      kill(-pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
  }
  const std::string& port() const { return port_; }

 private:
  pid_t pid_ = -1;
  std::string port_;
};

}  // namespace milltwin::test
