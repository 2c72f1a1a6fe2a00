// `milltwin simulate`: a recorded burst served as Modbus registers in real time, looping
// (milltwin::acquire's simulator, the daemon's default register map). Thin: read, serve.
#include <atomic>
#include <csignal>
#include <cstdio>
#include <string>

#include "command.hpp"
#include "commands.hpp"
#include "milltwin/acquire/registers.hpp"
#include "milltwin/acquire/simulator.hpp"
#include "milltwin/replay/csv_burst.hpp"

namespace milltwin::cli {

namespace {

// Set by SIGTERM/SIGINT; a lock-free atomic is safe to store from a handler.
std::atomic<bool> g_stop{false};
static_assert(std::atomic<bool>::is_always_lock_free);
extern "C" void on_stop_signal(int) { g_stop.store(true); }

struct SimulateCommand final : Command {
  acquire::SimulatorOptions options;
  std::string from;
  bool quiet = false;

  void declare(CLI::App& c) override {
    c.add_option("--modbus-tcp", options.listen, "HOST:PORT to listen on (default 127.0.0.1:1502)");
    c.add_option("--modbus-rtu", options.rtu,
                 "serve as an RTU slave on DEVICE[?baud=115200&parity=N&unit=1] instead (a serial line or a pty)");
    c.add_option("--from", from, "CSV burst to serve")->required()->check(CLI::ExistingFile);
    c.add_option("--duration", options.duration_s, "stop after this many seconds (default: until SIGTERM)")
        ->check(CLI::NonNegativeNumber);
    c.add_flag("--quiet,-q", quiet, "no start-up line on stderr");
  }

  int run() override {
    replay::Burst burst;
    try {
      burst = replay::read_csv_burst(from);
    } catch (const replay::CsvError& e) {
      std::fprintf(stderr, "milltwin simulate: %s\n", e.what());
      return kExitUsage;
    }
    std::signal(SIGTERM, on_stop_signal);
    std::signal(SIGINT, on_stop_signal);
    options.stop = &g_stop;
    if (!quiet) options.log = [](const std::string& line) { std::fprintf(stderr, "milltwin simulate: %s\n", line.c_str()); };
    if (const auto error = acquire::serve_burst(burst, from, acquire::default_register_map(), options)) {
      std::fprintf(stderr, "milltwin simulate: %s\n", error->c_str());
      return kExitUsage;
    }
    return kExitOk;
  }
};

}  // namespace

void add_simulate_command(Commands& commands) {
  commands.add<SimulateCommand>(commands.app(), "simulate",
                                "Serve a recorded burst as Modbus TCP registers in real time, looping "
                                "(the daemon's default register map; daemon.md).");
}

}  // namespace milltwin::cli
