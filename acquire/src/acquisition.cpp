#include "milltwin/acquire/acquisition.hpp"

#include <modbus.h>
#include <sys/ioctl.h>

#include <algorithm>
#include <boost/asio/io_context.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/steady_timer.hpp>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <vector>

#include "milltwin/acquire/modbus_tcp.hpp"
#include "milltwin/replay/csv_burst.hpp"

namespace milltwin::acquire {

namespace {

using Clock = std::chrono::steady_clock;
constexpr int kMaxChannels = 3 + static_cast<int>(kMaxNamedChannels);

struct ReadOutcome {
  // fault: the link is broken (reconnect); bad: a bad answer on an intact link
  enum Kind { ok, exception, fault, bad, end } kind = ok;
  std::string message;
};

// What the poller talks to. Everything here runs in the acquisition thread.
class Transport {
 public:
  virtual ~Transport() = default;
  virtual bool connect(std::string& error) = 0;
  // out: one value per channel of the map (RegisterMap::channel order), kMaxChannels at most.
  virtual ReadOutcome read(double* out) = 0;
  virtual void close() = 0;
  virtual double period_s(double configured) const { return configured; }
  virtual std::uint64_t discarded_bytes() const { return 0; }
  virtual void set_map(const RegisterMap&) {}
};

class ModbusTransport final : public Transport {
 public:
  ModbusTransport(const Source& src, const RegisterMap& map, double timeout_s)
      : src_(src), map_(map), plan_(plan_reads(map)), timeout_s_(timeout_s) {
    for (const ReadRequest& r : plan_.requests) buffers_.emplace_back(r.count);
  }
  ~ModbusTransport() override { close(); }

  bool connect(std::string& error) override {
    close();
    if (const auto* t = std::get_if<TcpSource>(&src_)) {  // our own client: every answer field is checked
      if (!tcp_) tcp_ = std::make_unique<ModbusTcpClient>(t->host, t->port, t->unit, timeout_s_);
      if (tcp_->connect(error)) return true;
      error += " (" + to_string(src_) + ")";
      return false;
    }
    {
      const auto& r = std::get<RtuSource>(src_);
      ctx_ = modbus_new_rtu(r.device.c_str(), r.baud, r.parity, r.data_bits, r.stop_bits);
      if (ctx_) modbus_set_slave(ctx_, r.unit);
    }
    if (!ctx_) {
      error = std::string("cannot create the Modbus context: ") + modbus_strerror(errno);
      return false;
    }
    const auto sec = static_cast<std::uint32_t>(timeout_s_);
    const auto usec = static_cast<std::uint32_t>(std::lround((timeout_s_ - sec) * 1e6));
    modbus_set_response_timeout(ctx_, sec, usec);
    modbus_set_byte_timeout(ctx_, sec, usec);
    if (modbus_connect(ctx_) == -1) {
      error = std::string("connect to ") + to_string(src_) + ": " + modbus_strerror(errno);
      close();
      return false;
    }
    return true;
  }

  ReadOutcome read(double* out) override {
    for (std::size_t i = 0; i < plan_.requests.size(); ++i) {
      const ReadRequest& r = plan_.requests[i];
      if (tcp_) {
        const auto res =
            tcp_->read(r.function == Function::holding ? 0x03 : 0x04, r.address, r.count, buffers_[i].data(), r.unit_id);
        if (res.kind == ModbusTcpClient::Result::ok) continue;
        ReadOutcome o;
        o.kind = res.kind == ModbusTcpClient::Result::exception ? ReadOutcome::exception
                 : res.kind == ModbusTcpClient::Result::bad     ? ReadOutcome::bad
                                                                : ReadOutcome::fault;
        o.message = std::string("read ") + to_string(r.function) + " " + std::to_string(r.address) + "+" +
                    std::to_string(r.count) + ": " + (o.kind == ReadOutcome::bad ? "bad answer: " : "") + res.message;
        return o;
      }
      // Whatever waits in the input before a request is not its answer (junk after the
      // last frame, line noise, an RS-485 echo): dropped, or the next answer starts with it.
      flush_input();
      modbus_set_slave(ctx_, r.unit_id.value_or(std::get<RtuSource>(src_).unit));
      const int rc = r.function == Function::holding
                         ? modbus_read_registers(ctx_, r.address, r.count, buffers_[i].data())
                         : modbus_read_input_registers(ctx_, r.address, r.count, buffers_[i].data());
      if (rc != r.count) {
        const int e = errno;
        ReadOutcome o;
        // A frame that arrived but is wrong (CRC, slave id, function, length) is a bad
        // answer on an intact line: the port stays open, the poll is lost. Only an I/O
        // error or a timeout (nothing or too little came) is a fault that reopens it.
        const bool bad_frame = rc >= 0 || e == EMBBADCRC || e == EMBBADDATA || e == EMBBADEXC || e == EMBUNKEXC ||
                               e == EMBMDATA || e == EMBBADSLAVE;
        o.kind = (rc == -1 && e >= EMBXILFUN && e <= EMBXGTAR) ? ReadOutcome::exception
                 : bad_frame                                   ? ReadOutcome::bad
                                                               : ReadOutcome::fault;
        if (bad_frame) flush_input();
        o.message = std::string("read ") + to_string(r.function) + " " + std::to_string(r.address) + "+" +
                    std::to_string(r.count) + ": " + (bad_frame ? "bad answer: " : "") +
                    (rc == -1 ? modbus_strerror(e) : "short response");
        return o;
      }
    }
    for (int c = 0; c < map_.channels(); ++c) {
      const auto k = static_cast<std::size_t>(c);
      const auto& buf = buffers_[static_cast<std::size_t>(plan_.request_of[k])];
      out[c] = decode(std::span<const std::uint16_t>(buf).subspan(static_cast<std::size_t>(plan_.offset_of[k])),
                      map_.channel(c));
    }
    return {};
  }

  std::uint64_t discarded_bytes() const override { return tcp_ ? tcp_->discarded_bytes() : discarded_; }

  void set_map(const RegisterMap& map) override {
    ReadPlan plan = plan_reads(map);
    map_ = map;
    plan_ = std::move(plan);
    buffers_.clear();
    for (const ReadRequest& r : plan_.requests) buffers_.emplace_back(r.count);
  }

  // RTU: drops the bytes waiting in the port's input (modbus_flush), counting them.
  void flush_input() {
    int waiting = 0;
    const int fd = modbus_get_socket(ctx_);
    if (fd >= 0 && ::ioctl(fd, FIONREAD, &waiting) == 0 && waiting > 0) {
      discarded_ += static_cast<std::uint64_t>(waiting);
      modbus_flush(ctx_);
    }
  }

  void close() override {
    if (tcp_) tcp_->close();
    if (ctx_) {
      modbus_close(ctx_);
      modbus_free(ctx_);
      ctx_ = nullptr;
    }
  }

 private:
  Source src_;
  RegisterMap map_;
  ReadPlan plan_;
  double timeout_s_;
  modbus_t* ctx_ = nullptr;                // RTU (libmodbus checks the CRC and the unit)
  std::uint64_t discarded_ = 0;            // RTU: bytes flushed from the input
  std::unique_ptr<ModbusTcpClient> tcp_;   // TCP
  std::vector<std::vector<std::uint16_t>> buffers_;
};

// Recorded bursts, one row per slot, file after file (time gaps inside the files
// are not re-enacted: rows are served back to back).
// The map's named channels are the files' columns of those names (each file must have them).
class CsvTransport final : public Transport {
 public:
  CsvTransport(const CsvSource& src, const RegisterMap& map) {
    replay::CsvOptions options;
    for (const auto& ch : map.named) options.channel_columns.push_back(ch.name);
    for (const auto& f : src.files) {
      try {
        bursts_.push_back(replay::read_csv_burst(f, options));
      } catch (const replay::CsvError& e) {
        throw SourceError(e.what());
      }
    }
  }
  bool connect(std::string&) override { return true; }
  ReadOutcome read(double* out) override {
    while (file_ < bursts_.size() && row_ >= bursts_[file_].samples()) {
      ++file_;
      row_ = 0;
    }
    if (file_ >= bursts_.size()) return {ReadOutcome::end, "end of the CSV source"};
    const auto& b = bursts_[file_];
    out[0] = b.rpm[row_];
    out[1] = b.torque_Nm[row_];
    out[2] = b.power_W[row_];
    for (std::size_t i = 0; i < b.channels.size(); ++i) out[3 + i] = b.channels[i].values[row_];
    ++row_;
    return {};
  }
  void close() override {}
  double period_s(double configured) const override {
    return !bursts_.empty() && bursts_[0].sample_period_s > 0 ? bursts_[0].sample_period_s : configured;
  }

 private:
  std::vector<replay::Burst> bursts_;
  std::size_t file_ = 0, row_ = 0;
};

constexpr std::size_t kJitterBins = 50000;  // 1 µs bins up to 50 ms, then one overflow bin
// Histogram bounds exported to /metrics, whole microseconds so the 1 µs bins give them exactly.
constexpr std::int64_t kJitterBucketBounds_us[] = {10, 25, 50, 100, 250, 500, 1000, 2500, 5000, 10000, 25000};

}  // namespace

struct Acquisition::Impl {
  Impl(AcquireSettings s, SampleSink& k, Logger l) : settings(std::move(s)), sink(k), log(std::move(l)), timer(io) {
    jitter.assign(kJitterBins + 1, 0);
    for (const auto& ch : settings.registers.named) named_at_start.push_back(ch.name);
  }
  std::vector<std::string> named_at_start;  // fixed: set_registers may not change them

  AcquireSettings settings;
  SampleSink& sink;
  Logger log;
  boost::asio::io_context io;
  boost::asio::steady_timer timer;
  std::thread thread;
  std::unique_ptr<Transport> transport;
  bool is_csv = false;

  // Schedule: slot k is due at start + k·period.
  Clock::time_point start;
  Clock::duration period{};
  double period_s = 0;
  double wall_at_start_s = 0;  // wall time of `start`
  std::int64_t k = 0;
  std::int64_t last_good_k = -1;
  double last_good_t = 0;
  bool connected = false, ever_connected = false, in_fault = false, stopping = false;
  // What the slots since the last sample gave instead of a sample (names the next
  // gap); the most serious one wins: fault > bad_answer > invalid > out_of_range > missed.
  int gap_rank = 0;
  Clock::time_point last_fault_log{};
  std::uint64_t episodes_not_logged = 0;
  bool episode_logged = false;
  static constexpr auto kFaultLogEvery = std::chrono::seconds(10);
  double backoff_s = 0;
  Clock::time_point fault_since;
  std::uint64_t faults_in_episode = 0;
  Clock::time_point rate_since;
  std::uint64_t rate_samples = 0;

  mutable std::mutex mu;  // guards stats and jitter
  AcquireStats stats;
  std::vector<std::uint64_t> jitter;

  double wall_of(std::int64_t slot) const { return wall_at_start_s + static_cast<double>(slot) * period_s; }
  Clock::time_point due(std::int64_t slot) const { return start + slot * period; }

  void fault(const std::string& message, bool exception, int rank = 4) {
    std::lock_guard lk(mu);
    ++stats.faults;
    if (exception) ++stats.modbus_exceptions;
    stats.last_fault = message;
    ++faults_in_episode;
    note_gap(rank);
    if (!in_fault) {
      in_fault = true;
      fault_since = Clock::now();
      ++stats.fault_episodes;
      // At most one episode's start per kFaultLogEvery: a peer that fails every few
      // polls must not write a line pair each time (the counters say how many).
      episode_logged = last_fault_log == Clock::time_point{} || fault_since - last_fault_log >= kFaultLogEvery;
      if (episode_logged) {
        last_fault_log = fault_since;
        std::string more;
        if (episodes_not_logged)
          more = "; " + std::to_string(episodes_not_logged) + " fault episode(s) since the last such line were not logged";
        log(4, "acquire: fault: " + message + " (further faults of this episode are counted, not logged" + more + ")");
        episodes_not_logged = 0;
      } else {
        ++episodes_not_logged;
      }
    }
  }

  void note_gap(int rank) { gap_rank = std::max(gap_rank, rank); }
  static const char* gap_reason(int rank) {
    switch (rank) {
      case 4: return "fault";
      case 3: return "bad_answer";
      case 2: return "invalid";
      case 1: return "out_of_range";
      default: return "missed";
    }
  }

  // A read gave values: is it a sample? Non-finite values and values outside the
  // channel's valid range are counted and leave a gap, never a sample.
  bool plausible(const double* v) {
    const int n = settings.registers.channels();
    for (int c = 0; c < n; ++c)
      if (!std::isfinite(v[c])) {
        std::lock_guard lk(mu);
        ++stats.invalid_polls;
        note_gap(2);
        return false;
      }
    bool ok = true;
    for (int c = 0; c < n; ++c) {
      const ChannelMap& ch = settings.registers.channel(c);
      if ((ch.valid_min && v[c] < *ch.valid_min) || (ch.valid_max && v[c] > *ch.valid_max)) {
        std::lock_guard lk(mu);
        ++(c < 3 ? stats.out_of_range_polls[c] : stats.named_out_of_range_polls[static_cast<std::size_t>(c - 3)]);
        ok = false;
      }
    }
    if (!ok) note_gap(1);
    return ok;
  }

  void recovered() {
    if (!in_fault) return;
    const double s = std::chrono::duration<double>(Clock::now() - fault_since).count();
    if (episode_logged)
      log(5, "acquire: recovered after " + std::to_string(s) + " s, " + std::to_string(faults_in_episode) +
                 " failed operation(s)");
    in_fault = false;
    faults_in_episode = 0;
  }

  // The first slot due after now; the skipped ones are missed polls.
  void skip_to_future() {
    const auto now = Clock::now();
    if (due(k) >= now) return;
    const std::int64_t next = (now - start) / period + 1;
    std::lock_guard lk(mu);
    stats.missed_polls += static_cast<std::uint64_t>(next - k);
    k = next;
  }

  void try_connect() {
    if (stopping) return;
    std::string err;
    if (transport->connect(err)) {
      connected = true;  // the backoff is reset by the first good read, not by a connect
      {
        std::lock_guard lk(mu);
        stats.connected = true;
        if (ever_connected) ++stats.reconnects;
      }
      if (!ever_connected) log(6, "acquire: connected to " + settings.source);
      ever_connected = true;
      if (settings.as_fast_as_possible && is_csv) {
        boost::asio::post(io, [this] { fast_step(); });
        return;
      }
      skip_to_future();
      schedule();
      return;
    }
    fault(err, false);
    retry_later();
  }

  void retry_later() {
    timer.expires_after(std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(backoff_s)));
    backoff_s = std::min(backoff_s * 2, settings.reconnect_max_s);
    timer.async_wait([this](const boost::system::error_code& ec) {
      if (!ec) try_connect();
    });
  }

  void schedule() {
    timer.expires_at(due(k));
    timer.async_wait([this](const boost::system::error_code& ec) {
      if (!ec) tick();
    });
  }

  void deliver(std::int64_t slot, const double* v) {
    const double t = wall_of(slot);
    if (last_good_k >= 0 && slot - last_good_k > 1)
      sink.on_gap(last_good_t, t, slot - last_good_k - 1, gap_reason(gap_rank));
    gap_rank = 0;
    Sample x{t, v[0], v[1], v[2]};
    for (int c = 3; c < settings.registers.channels(); ++c) x.named[static_cast<std::size_t>(c - 3)] = v[c];
    sink.on_sample(x);
    last_good_k = slot;
    last_good_t = t;
  }

  void count_rate() {
    const auto now = Clock::now();
    const double dt = std::chrono::duration<double>(now - rate_since).count();
    std::lock_guard lk(mu);
    if (dt >= 1.0) {
      stats.rate_Hz = static_cast<double>(stats.samples - rate_samples) / dt;
      rate_samples = stats.samples;
      rate_since = now;
    }
  }

  void tick() {
    const auto late = Clock::now() - due(k);
    {
      std::lock_guard lk(mu);
      ++stats.polls;
      const auto us = std::chrono::duration_cast<std::chrono::microseconds>(late).count();
      jitter[static_cast<std::size_t>(std::clamp<std::int64_t>(us, 0, kJitterBins))]++;
      stats.jitter_max_s = std::max(stats.jitter_max_s, std::chrono::duration<double>(late).count());
      stats.jitter_sum_s += std::max(0.0, std::chrono::duration<double>(late).count());
    }
    double v[kMaxChannels];
    const ReadOutcome o = transport->read(v);
    switch (o.kind) {
      case ReadOutcome::ok:
        recovered();
        backoff_s = settings.reconnect_min_s;
        if (!plausible(v)) break;
        {
          std::lock_guard lk(mu);
          ++stats.samples;
          stats.discarded_bytes = transport->discarded_bytes();  // junk flushed before the request
        }
        deliver(k, v);
        break;
      case ReadOutcome::end: end(); return;
      case ReadOutcome::exception: fault(o.message, true); break;
      case ReadOutcome::bad:  // counted as a fault; the link stays up (the client resynchronised)
        fault(o.message, false, 3);
        {
          std::lock_guard lk(mu);
          ++stats.bad_answers;
          stats.discarded_bytes = transport->discarded_bytes();
        }
        break;
      case ReadOutcome::fault:
        fault(o.message, false);
        transport->close();
        connected = false;
        {
          std::lock_guard lk(mu);
          stats.connected = false;
        }
        ++k;
        retry_later();
        return;
    }
    count_rate();
    ++k;
    skip_to_future();
    schedule();
  }

  // CSV as fast as possible: slot times still advance by the file's period.
  void fast_step() {
    if (stopping) return;
    for (int i = 0; i < 256; ++i) {  // a run of rows between checks for stop()
      double v[kMaxChannels];
      const ReadOutcome o = transport->read(v);
      if (o.kind == ReadOutcome::end) {
        end();
        return;
      }
      {
        std::lock_guard lk(mu);
        ++stats.polls;
      }
      if (!plausible(v)) {
        ++k;
        continue;
      }
      {
        std::lock_guard lk(mu);
        ++stats.samples;
      }
      deliver(k++, v);
    }
    count_rate();
    boost::asio::post(io, [this] { fast_step(); });
  }

  void end() {
    {
      std::lock_guard lk(mu);
      stats.ended = true;
    }
    log(6, "acquire: " + settings.source + ": end of source");
    sink.on_end();
  }
};

Acquisition::Acquisition(AcquireSettings settings, SampleSink& sink, Logger log)
    : impl_(std::make_unique<Impl>(std::move(settings), sink, std::move(log))) {}

Acquisition::~Acquisition() { stop(); }

void Acquisition::start() {
  Impl& m = *impl_;
  if (m.thread.joinable()) return;
  const Source src = parse_source(m.settings.source);
  if (!(m.settings.period_s > 0)) throw SourceError("period_s must be > 0");
  if (const auto* csv = std::get_if<CsvSource>(&src)) {
    m.transport = std::make_unique<CsvTransport>(*csv, m.settings.registers);
    m.is_csv = true;
  } else {
    m.transport = std::make_unique<ModbusTransport>(src, m.settings.registers, m.settings.timeout_s);
    if (const auto* rtu = std::get_if<RtuSource>(&src)) {
      const double min_s = rtu_min_period_s(*rtu, plan_reads(m.settings.registers));
      if (m.settings.period_s < min_s)
        m.log(4, "acquire: period " + std::to_string(m.settings.period_s * 1e3) + " ms is below what the line allows (" +
                     std::to_string(rtu_poll_bytes(plan_reads(m.settings.registers))) + " bytes per poll at " +
                     std::to_string(rtu->baud) + " baud = " + std::to_string(min_s * 1e3) +
                     " ms); polls will be missed (docs/daemon.md)");
    }
  }
  m.period_s = m.transport->period_s(m.settings.period_s);
  m.stats.period_s = m.period_s;
  m.period = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(m.period_s));
  if (m.period.count() <= 0) m.period = Clock::duration(1);
  m.start = Clock::now();
  m.wall_at_start_s = std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  m.rate_since = m.start;
  m.backoff_s = m.settings.reconnect_min_s;
  boost::asio::post(m.io, [&m] { m.try_connect(); });
  m.thread = std::thread([&m] {
    try {
      m.io.run();
    } catch (const std::exception& e) {
      m.log(3, std::string("acquire: stopped by an error: ") + e.what());
    }
    m.transport->close();
  });
}

void Acquisition::stop() {
  Impl& m = *impl_;
  if (!m.thread.joinable()) return;
  boost::asio::post(m.io, [&m] {
    m.stopping = true;
    m.timer.cancel();
    m.io.stop();
  });
  m.thread.join();
}

void Acquisition::set_registers(const RegisterMap& map) {
  (void)plan_reads(map);  // checked here, in the caller's thread
  Impl& m = *impl_;
  // Samples carry the named channels by position: their names are fixed at construction.
  bool same = map.named.size() == m.named_at_start.size();
  for (std::size_t i = 0; same && i < map.named.size(); ++i) same = map.named[i].name == m.named_at_start[i];
  if (!same) throw RegisterMapError("registers: the named channels cannot change while running (restart milltwind)");
  boost::asio::post(m.io, [&m, map] {
    m.settings.registers = map;
    if (m.transport) m.transport->set_map(map);
  });
}

AcquireStats Acquisition::stats() const {
  const Impl& m = *impl_;
  std::lock_guard lk(m.mu);
  AcquireStats s = m.stats;
  // The rate is refreshed by the polls themselves; when they stall (a peer dribbling
  // bytes, a long timeout) the window since the last refresh says what is arriving now.
  const double since = std::chrono::duration<double>(Clock::now() - m.rate_since).count();
  if (since > 1.5) s.rate_Hz = std::min(s.rate_Hz, static_cast<double>(m.stats.samples - m.rate_samples) / since);
  // With the source gone nothing arrives: 0, not the last window's samples over a growing time.
  if (!s.connected || s.ended) s.rate_Hz = 0;
  std::uint64_t total = 0;
  for (auto c : m.jitter) total += c;
  if (total) {
    auto pct = [&](double q) {
      const auto want = static_cast<std::uint64_t>(std::ceil(q * static_cast<double>(total)));
      std::uint64_t acc = 0;
      for (std::size_t i = 0; i < m.jitter.size(); ++i) {
        acc += m.jitter[i];
        if (acc >= want) return static_cast<double>(i) * 1e-6;
      }
      return static_cast<double>(kJitterBins) * 1e-6;
    };
    s.jitter_p50_s = pct(0.5);
    s.jitter_p99_s = pct(0.99);
  }
  s.jitter_count = total;
  s.jitter_buckets.clear();
  std::uint64_t acc = 0;
  std::size_t bin = 0;
  for (const auto bound_us : kJitterBucketBounds_us) {
    // bin i holds lateness in [i, i+1) µs: bins below the bound are the polls <= bound
    for (; bin < static_cast<std::size_t>(bound_us); ++bin) acc += m.jitter[bin];
    s.jitter_buckets.push_back({static_cast<double>(bound_us) / 1e6, acc});
  }
  return s;
}

}  // namespace milltwin::acquire
