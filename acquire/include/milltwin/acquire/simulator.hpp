// A Modbus server that serves a recorded burst as registers in real time, looping: the
// mill's drive without a mill (`milltwin simulate`, the daemon's tests). The registers
// show row floor(elapsed / period) mod n of the burst in the given register map, as
// holding and as input registers.
#pragma once

#include <atomic>
#include <functional>
#include <optional>
#include <string>

#include "milltwin/acquire/registers.hpp"
#include "milltwin/replay/csv_burst.hpp"

namespace milltwin::acquire {

struct SimulatorOptions {
  std::string listen = "127.0.0.1:1502";  // HOST:PORT of the TCP server
  std::string rtu;                        // DEVICE[?baud=..&parity=..&unit=..]: an RTU slave instead
  double duration_s = 0;                  // 0: until *stop
  const std::atomic<bool>* stop = nullptr;  // polled every 200 ms; set it (e.g. from a signal handler) to end
  std::function<void(const std::string&)> log;  // the start-up line; none when empty
};

// Serves `burst` (named `name` in the start-up line) in `map` until the duration or *stop.
// nullopt after a clean stop; the reason when it cannot start (bad address, port taken,
// device missing, empty burst).
std::optional<std::string> serve_burst(const replay::Burst& burst, const std::string& name, const RegisterMap& map,
                                       const SimulatorOptions& options);

}  // namespace milltwin::acquire
