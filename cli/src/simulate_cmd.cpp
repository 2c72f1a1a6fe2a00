// `milltwin simulate`: a recorded burst served as Modbus registers in real time, looping
// (milltwin::acquire's simulator; the daemon's default register map, or the [registers.*]
// of a milltwind.toml with its named channels). Thin: read, serve.
#include <atomic>
#include <csignal>
#include <cstdio>
#include <string>

#include "command.hpp"
#include "commands.hpp"
#include "milltwin/acquire/register_config.hpp"
#include "milltwin/acquire/registers.hpp"
#include "milltwin/config/config.hpp"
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
  std::string from, registers_file;
  bool quiet = false;

  void declare(CLI::App& c) override {
    c.add_option("--modbus-tcp", options.listen, "HOST:PORT to listen on (default 127.0.0.1:1502)");
    c.add_option("--modbus-rtu", options.rtu,
                 "serve as an RTU slave on DEVICE[?baud=115200&parity=N&unit=1] instead (a serial line or a pty)");
    c.add_option("--from", from, "CSV burst to serve")->required()->check(CLI::ExistingFile);
    c.add_option("--duration", options.duration_s, "stop after this many seconds (default: until SIGTERM)")
        ->check(CLI::NonNegativeNumber);
    c.add_option("--registers", registers_file,
                 "serve the register map of this TOML file's [registers.*] tables (a milltwind.toml: its named "
                 "channels come from the CSV columns of their names); default: the daemon's default map")
        ->check(CLI::ExistingFile);
    c.add_flag("--quiet,-q", quiet, "no start-up line on stderr");
  }

  int run() override {
    acquire::RegisterMap map = acquire::default_register_map();
    if (!registers_file.empty()) {
      auto parsed = config::parse_file(registers_file);
      if (!parsed) {
        std::fprintf(stderr, "milltwin simulate: %s\n", parsed.error().c_str());
        return kExitUsage;
      }
      config::Reader r(registers_file, *parsed);
      acquire::read_register_map(r, map);
      std::vector<std::string> errors;
      acquire::check_valid_ranges(map, errors);
      try {
        acquire::plan_reads(map);
      } catch (const acquire::RegisterMapError& e) {
        errors.push_back(registers_file + ": " + e.what());
      }
      for (const auto& e : errors) r.errors.push_back(e);
      if (!r.ok()) {
        std::fprintf(stderr, "milltwin simulate: %s\n", r.joined().c_str());
        return kExitUsage;
      }
    }
    replay::CsvOptions csv;
    for (const auto& ch : map.named) csv.channel_columns.push_back(ch.name);
    replay::Burst burst;
    try {
      burst = replay::read_csv_burst(from, csv);
    } catch (const replay::CsvError& e) {
      std::fprintf(stderr, "milltwin simulate: %s\n", e.what());
      return kExitUsage;
    }
    std::signal(SIGTERM, on_stop_signal);
    std::signal(SIGINT, on_stop_signal);
    options.stop = &g_stop;
    if (!quiet) options.log = [](const std::string& line) { std::fprintf(stderr, "milltwin simulate: %s\n", line.c_str()); };
    if (const auto error = acquire::serve_burst(burst, from, map, options)) {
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
                                "(the daemon's default register map, or --registers FILE's; daemon.md).");
}

}  // namespace milltwin::cli
