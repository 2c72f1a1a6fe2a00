// milltwind's HTTP interface (Boost.Beast): /healthz, /metrics (Prometheus text),
// /api/latest, GET and POST /api/bursts. Formats: docs/daemon.md.
#pragma once

#include <boost/asio/io_context.hpp>
#include <memory>
#include <string>

#include "milltwin/daemon/daemon.hpp"

namespace milltwin::daemon {

struct HttpResponse {
  int status = 200;
  std::string content_type = "application/json";
  std::string body;
};

// The pure part: one request's answer (method "GET"/"POST", target "/api/latest"),
// through the one route table of src/routes.cpp.
HttpResponse handle_request(Daemon& daemon, const std::string& method, const std::string& target);
std::string metrics_text(const Snapshot& s);
std::string latest_json(const Snapshot& s);

// Listens on HOST:PORT and serves on `io` (run by the caller). Throws
// std::runtime_error naming the address when it cannot bind.
class HttpServer {
 public:
  HttpServer(boost::asio::io_context& io, const std::string& listen, Daemon& daemon);
  ~HttpServer();
  unsigned short port() const;  // the bound port (listen with port 0 picks one)
  void close();

  struct Impl;

 private:
  std::shared_ptr<Impl> impl_;
};

}  // namespace milltwin::daemon
