#include "milltwin/daemon/http.hpp"
#include "milltwin/daemon/health.hpp"
#include "api_extra.hpp"

#include "milltwin/daemon/dashboard.hpp"

#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <list>
#include <nlohmann/json.hpp>
#include <sstream>

namespace milltwin::daemon {

namespace beast = boost::beast;
namespace http = beast::http;
namespace asio = boost::asio;
using tcp = asio::ip::tcp;
using nlohmann::json;

namespace {

json opt(const std::optional<double>& v) { return v && std::isfinite(*v) ? json(*v) : json(nullptr); }
json num(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

json rolling_json(const store::RollingRecord& r) {
  return {{"t_s", r.t_s},
          {"rpm_mean", num(r.rpm_mean)},
          {"rpm_std", num(r.rpm_std)},
          {"torque_mean_Nm", num(r.torque_mean_Nm)},
          {"torque_std_Nm", num(r.torque_std_Nm)},
          {"power_mean_W", num(r.power_mean_W)},
          {"power_std_W", num(r.power_std_W)}};
}

json channels_json(const std::vector<store::ChannelRecord>& cs) {
  json out = json::object();
  for (const auto& c : cs) {
    out[c.channel] = {{"n", c.n}, {"mean", num(c.mean)}, {"std", num(c.std)}, {"min", num(c.min)},
                      {"max", num(c.max)}, {"period_s", opt(c.period_s)}};
    if (!c.unit.empty()) out[c.channel]["unit"] = c.unit;  // a named channel's
  }
  return out;
}

json law_json(const store::LawRecord& l) {
  return {{"slope_Nm_per_rpm", num(l.slope_Nm_per_rpm)},
          {"intercept_Nm", num(l.intercept_Nm)},
          {"r2", num(l.r2)},
          {"torque_rpm_corr", num(l.torque_rpm_corr)},
          {"revolution_period_s", num(l.revolution_period_s)},
          {"main_period_s", opt(l.main_period_s)},
          {"period_matches_revolution", l.period_matches_revolution}};
}

}  // namespace

std::string latest_json(const Snapshot& s) {
  json j;
  j["batch"] = s.batch;
  j["source"] = s.source;
  j["connected"] = s.acquire.connected;
  // The page's state banner and stale marks (health.hpp): the daemon's clock, so a browser
  // with another clock still ages the values right.
  const double now_s = wall_now_s();
  const Health h = health_of(s);
  j["now_s"] = now_s;
  j["acquiring"] = acquiring(s, now_s);
  j["stale_after_s"] = stale_after_s(s);
  j["source_ended"] = s.acquire.ended;
  j["health"] = {{"state", h.state}, {"reasons", h.reasons}};
  j["milling_rpm_min"] = s.milling_rpm_min;
  j["last_sample"] = s.last_sample ? json{{"t_s", s.last_sample->t_s},
                                          {"rpm", s.last_sample->rpm},
                                          {"torque_Nm", s.last_sample->torque_Nm},
                                          {"power_W", s.last_sample->power_W}}
                                   : json(nullptr);
  j["rolling"] = s.rolling ? rolling_json(*s.rolling) : json(nullptr);
  j["channels"] = json::array();  // the named channels: last value and trailing window
  for (const auto& c : s.channels)
    j["channels"].push_back({{"name", c.name},
                             {"unit", c.unit},
                             {"value", opt(c.value)},
                             {"rolling_mean", opt(c.rolling_mean)},
                             {"rolling_std", opt(c.rolling_std)}});
  j["batch_state"] = batch_state_json(s);
  if (s.last_burst) {
    const auto& b = *s.last_burst;
    j["last_burst"] = {{"burst_id", *s.last_burst_id},
                       {"source_file", b.source_file},
                       {"milling_time_h", opt(b.milling_time_h)},
                       {"t0_s", b.t0_s},
                       {"duration_s", b.duration_s},
                       {"samples", b.samples},
                       {"gaps", b.gaps.size()},
                       {"missing_samples", b.missing_samples},
                       {"indicators", channels_json(b.channels)},
                       {"law", law_json(b.law)}};
  } else {
    j["last_burst"] = nullptr;
  }
  if (s.twin) {
    const auto& t = *s.twin;
    const auto& r = t.record;
    j["twin"] = {{"burst_id", r.burst_id},
                 {"measured_power_mean_W", num(r.measured_power_mean_W)},
                 {"measured_power_std_W", num(r.measured_power_std_W)},
                 {"twin_dissipated_mean_W", num(r.twin_dissipated_mean_W)},
                 {"twin_dissipated_std_W", num(r.twin_dissipated_std_W)},
                 {"twin_motor_power_mean_W", num(r.twin_motor_power_mean_W)},
                 {"twin_motor_power_std_W", num(r.twin_motor_power_std_W)},
                 {"twin_motor_power_sem_W", num(r.twin_motor_power_sem_W)},
                 {"measured_power_sem_W", num(r.measured_power_sem_W)},
                 {"ratio", num(r.ratio)},
                 {"ratio_sem", num(t.ratio_sem)},
                 {"seeds", t.seeds},
                 {"diverged", r.diverged},
                 {"config", r.config},
                 {"contact", r.contact ? json::parse(*r.contact) : json(nullptr)},  // the twin_comparisons row's
                 {"balls", t.balls},
                 {"window_s", num(t.window_s)},
                 {"fitted_slope_Nm_per_rpm", num(t.fitted_slope_Nm_per_rpm)},
                 {"fitted_intercept_Nm", num(t.fitted_intercept_Nm)},
                 {"wall_s", num(r.wall_s)},
                 {"created_utc", r.created_utc},
                 {"running", s.twin_running},
                 {"runs", s.twin_runs},
                 {"skipped", s.twin_skipped},
                 {"failed", s.twin_failed}};
  } else if (s.twin_enabled) {
    j["twin"] = {{"burst_id", nullptr}, {"running", s.twin_running}, {"runs", s.twin_runs},
                 {"skipped", s.twin_skipped}, {"failed", s.twin_failed}};
  } else {
    j["twin"] = nullptr;
  }
  j["dose"] = {{"energy_Wh", s.energy_Wh},
               {"powder_mass_g", opt(s.powder_mass_g)},
               {"dose_Wh_per_g", opt(s.dose_Wh_per_g)},
               {"reference_Wh_per_g", opt(s.reference_Wh_per_g)},
               {"progress", opt(s.progress)},
               {"time_left_s", opt(s.time_left_s)},
               {"uncovered_s", s.uncovered_s}};
  j["acquisition"] = {{"rate_Hz", s.acquire.rate_Hz},
                      {"period_s", s.acquire.period_s},
                      {"jitter_p50_s", s.acquire.jitter_p50_s},
                      {"jitter_p99_s", s.acquire.jitter_p99_s},
                      {"missed_polls", s.acquire.missed_polls},
                      {"faults", s.acquire.faults},
                      {"fault_episodes", s.acquire.fault_episodes},
                      {"reconnects", s.acquire.reconnects}};
  return j.dump() + "\n";
}

// metrics_text: metrics.cpp; handle_request: routes.cpp

HttpResponse get_bursts(Daemon& d, const std::string&) {
  json arr = json::array();
  for (const auto& b : d.bursts())
    arr.push_back({{"burst_id", b.burst_id},
                   {"source_file", b.source_file},
                   {"milling_time_h", opt(b.milling_time_h)},
                   {"samples", b.samples},
                   {"gaps", b.gaps},
                   {"indicators", channels_json(b.channels)},
                   {"law", law_json(b.law)}});
  return {200, "application/json", arr.dump() + "\n"};
}

// ---------------------------------------------------------------------------

namespace {

class Session : public std::enable_shared_from_this<Session> {
 public:
  Session(tcp::socket socket, Daemon& d, std::string client)
      : stream_(std::move(socket)), daemon_(d), client_(std::move(client)) {
    ++http_counters().sessions;
  }
  ~Session() { --http_counters().sessions; }
  void start() { read(); }
  // Waiting for a request (idle keep-alive, or a request still arriving): such a session
  // may be closed to make room for a new connection.
  bool waiting() const { return waiting_ && !evicted_; }
  bool evicted() const { return evicted_; }
  const std::string& client() const { return client_; }
  void evict() {
    evicted_ = true;
    beast::error_code ec;
    stream_.socket().shutdown(tcp::socket::shutdown_both, ec);
    stream_.socket().close(ec);  // the pending read ends with operation_aborted
  }

 private:
  void read() {
    req_ = {};
    waiting_ = true;
    stream_.expires_after(std::chrono::seconds(10));
    http::async_read(stream_, buffer_, req_, [self = shared_from_this()](beast::error_code ec, std::size_t) {
      self->waiting_ = false;
      if (ec || self->evicted_) return self->close();
      self->answer();
    });
  }
  void answer() {
    const std::string method(req_.method_string());
    auto denied = check_mutation(daemon_.settings(), method, std::string(req_[http::field::authorization]));
    if (denied) ++http_counters().unauthorised;
    const HttpResponse r = denied ? *denied : handle_request(daemon_, method, std::string(req_.target()));
    res_ = {};
    res_.version(req_.version());
    res_.result(static_cast<http::status>(r.status));
    res_.set(http::field::server, "milltwind");
    res_.set(http::field::content_type, r.content_type);
    res_.keep_alive(req_.keep_alive());
    res_.body() = r.body;
    res_.prepare_payload();
    stream_.expires_after(std::chrono::seconds(10));
    http::async_write(stream_, res_, [self = shared_from_this()](beast::error_code ec, std::size_t) {
      if (ec) return self->close();
      if (!self->res_.keep_alive()) return self->close();
      self->read();
    });
  }
  void close() {
    beast::error_code ec;
    stream_.socket().shutdown(tcp::socket::shutdown_send, ec);
  }

  beast::tcp_stream stream_;
  beast::flat_buffer buffer_;
  http::request<http::string_body> req_;
  http::response<http::string_body> res_;
  Daemon& daemon_;
  std::string client_;  // the peer's address
  bool waiting_ = false, evicted_ = false;
};

}  // namespace

struct HttpServer::Impl : std::enable_shared_from_this<HttpServer::Impl> {
  Impl(asio::io_context& io, Daemon& d) : acceptor(io), retry(io), daemon(d) {}
  tcp::acceptor acceptor;
  asio::steady_timer retry;  // the pause after a failed accept
  double pause_s = 0;
  Daemon& daemon;
  std::list<std::weak_ptr<Session>> sessions;  // oldest first

  // Room for a connection from `client`: at http.max_sessions_per_client the client's
  // own oldest waiting session is closed, at http.max_sessions the oldest waiting one of
  // anyone's. Idle connections cannot lock /healthz and /metrics out; false when every
  // session is busy answering (the new one is refused).
  bool make_room(const std::string& client) {
    int total = 0, mine = 0;
    for (auto it = sessions.begin(); it != sessions.end();) {
      auto p = it->lock();
      if (!p || p->evicted()) {
        it = sessions.erase(it);
        continue;
      }
      ++total;
      if (p->client() == client) ++mine;
      ++it;
    }
    const auto& st = daemon.settings();
    auto evict_oldest = [&](bool same_client) {
      for (auto& w : sessions)
        if (auto p = w.lock(); p && p->waiting() && (!same_client || p->client() == client)) {
          p->evict();
          ++http_counters().evicted;
          return true;
        }
      return false;
    };
    if (mine >= st.http_max_sessions_per_client) {
      if (!evict_oldest(true)) return false;
      --total;
    }
    if (total >= st.http_max_sessions && !evict_oldest(false)) return false;
    return true;
  }
  void accept() {
    acceptor.async_accept([self = shared_from_this()](beast::error_code ec, tcp::socket socket) {
      if (ec == asio::error::operation_aborted || !self->acceptor.is_open()) return;
      if (ec) {
        // Out of file descriptors (or the like): retrying at once spins; pause 10 ms,
        // doubling to 1 s, while the served sessions end and free theirs.
        ++http_counters().accept_errors;
        self->pause_s = std::min(1.0, self->pause_s > 0 ? self->pause_s * 2 : 0.01);
        self->retry.expires_after(std::chrono::milliseconds(static_cast<int>(self->pause_s * 1000)));
        self->retry.async_wait([self](beast::error_code e) {
          if (!e) self->accept();
        });
        return;
      }
      self->pause_s = 0;
      beast::error_code addr_ec;
      const std::string client = socket.remote_endpoint(addr_ec).address().to_string();
      if (!self->make_room(client)) {
        ++http_counters().refused;  // every session busy: closed at once
        beast::error_code ignored;
        socket.close(ignored);
      } else {
        auto session = std::make_shared<Session>(std::move(socket), self->daemon, client);
        self->sessions.push_back(session);
        session->start();
      }
      self->accept();
    });
  }
};

HttpServer::HttpServer(asio::io_context& io, const std::string& listen, Daemon& d)
    : impl_(std::make_shared<Impl>(io, d)) {
  const auto c = listen.rfind(':');
  std::string host = listen.substr(0, c), port = listen.substr(c + 1);
  if (host.size() > 2 && host.front() == '[') host = host.substr(1, host.size() - 2);
  beast::error_code ec;
  tcp::resolver resolver(io);
  const auto results = resolver.resolve(host, port, ec);
  if (ec || results.empty()) throw std::runtime_error("http: cannot resolve " + listen + ": " + ec.message());
  const tcp::endpoint ep = results.begin()->endpoint();
  auto& a = impl_->acceptor;
  a.open(ep.protocol(), ec);
  if (!ec) a.set_option(asio::socket_base::reuse_address(true), ec);
  if (!ec) a.bind(ep, ec);
  if (!ec) a.listen(asio::socket_base::max_listen_connections, ec);
  if (ec) throw std::runtime_error("http: cannot listen on " + listen + ": " + ec.message());
  impl_->accept();
}

HttpServer::~HttpServer() { close(); }

unsigned short HttpServer::port() const {
  beast::error_code ec;
  return impl_->acceptor.local_endpoint(ec).port();
}

void HttpServer::close() {
  beast::error_code ec;
  impl_->acceptor.close(ec);
  impl_->retry.cancel();
}

}  // namespace milltwin::daemon
