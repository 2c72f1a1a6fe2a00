// The acquisition thread: polls a source on a drift-free schedule and hands each
// sample to a sink. Modbus (libmodbus, blocking) runs in this thread only; the
// schedule is a Boost.Asio steady_timer whose k-th deadline is start + k·period.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "milltwin/acquire/registers.hpp"
#include "milltwin/acquire/source.hpp"

namespace milltwin::acquire {

// One sample. t_s is the poll's slot time (start + k·period on the monotonic clock),
// anchored to wall time: seconds since the Unix epoch.
// named[i]: the value of registers.named[i] (a CSV source: the column of that name);
// entries past the map's named channels stay 0.
struct Sample {
  double t_s = 0;
  double rpm = 0, torque_Nm = 0, power_W = 0;
  std::array<double, kMaxNamedChannels> named{};
};

struct AcquireSettings {
  std::string source = "modbus-tcp://127.0.0.1:1502";
  double period_s = 0.001;          // poll period (Modbus); CSV replays at the file's own period
  double timeout_s = 0.2;           // response and connect timeout
  double reconnect_min_s = 0.1;     // first retry after a fault; doubles per failed try
  double reconnect_max_s = 5.0;     // cap of the backoff
  bool as_fast_as_possible = false; // CSV only: no pacing
  RegisterMap registers = default_register_map();
};

// Receives samples and gaps in the acquisition thread: must not block on I/O.
class SampleSink {
 public:
  virtual ~SampleSink() = default;
  virtual void on_sample(const Sample& s) = 0;
  // Slots between the last sample (t_last_s) and the next one (t_next_s) gave no sample.
  virtual void on_gap(double t_last_s, double t_next_s, std::int64_t missing, std::string_view reason) = 0;
  // A CSV source has been read to its end; no more samples come.
  virtual void on_end() {}
};

struct AcquireStats {
  std::uint64_t polls = 0;          // slots polled
  std::uint64_t samples = 0;        // samples delivered
  std::uint64_t missed_polls = 0;   // slots skipped (late, or disconnected)
  std::uint64_t faults = 0;         // failed operations (connect, read, exception, bad frame)
  std::uint64_t fault_episodes = 0; // runs of consecutive faults
  std::uint64_t reconnects = 0;     // successful connects after the first
  std::uint64_t modbus_exceptions = 0;
  std::uint64_t bad_answers = 0;    // answers that were not a valid answer to the request (also faults)
  std::uint64_t invalid_polls = 0;  // answers with a non-finite decoded value (NaN, ±inf): no sample
  std::uint64_t out_of_range_polls[3] = {0, 0, 0};  // per channel: value outside valid_min/valid_max
  std::array<std::uint64_t, kMaxNamedChannels> named_out_of_range_polls{};  // the same per named channel
  std::uint64_t discarded_bytes = 0;  // bytes thrown away to resynchronise after bad frames
  double period_s = 0;              // the schedule's period (a CSV source: the file's)
  double rate_Hz = 0;               // samples per second over the last whole second (or since, when polls stall)
  double jitter_p50_s = 0, jitter_p99_s = 0, jitter_max_s = 0;  // wake-up lateness vs the slot
  // The same lateness as a cumulative histogram over the whole run (Prometheus
  // `le` buckets): polls with lateness <= upper_s, bounds from 10 µs to 25 ms.
  struct JitterBucket {
    double upper_s;
    std::uint64_t count;
  };
  std::vector<JitterBucket> jitter_buckets;  // ascending; the +Inf bucket is jitter_count
  double jitter_sum_s = 0;                   // sum of the lateness of every poll
  std::uint64_t jitter_count = 0;            // polls measured (= polls)
  bool connected = false;
  bool ended = false;               // CSV exhausted
  std::string last_fault;
};

using Logger = std::function<void(int priority, const std::string& message)>;  // syslog priorities (3 err … 7 debug)

class Acquisition {
 public:
  Acquisition(AcquireSettings settings, SampleSink& sink, Logger log);
  ~Acquisition();  // stops
  Acquisition(const Acquisition&) = delete;
  Acquisition& operator=(const Acquisition&) = delete;

  void start();  // spawns the thread; throws SourceError for a bad source
  void stop();   // asks the thread to end and joins it
  AcquireStats stats() const;
  // A new register map (addresses, types, scales, valid ranges), taken by the
  // acquisition thread between two polls; the map must pass plan_reads (RegisterMapError
  // otherwise, nothing changed). A CSV source ignores it.
  void set_registers(const RegisterMap& map);

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace milltwin::acquire
