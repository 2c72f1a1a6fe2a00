#include "simulate_cmd.hpp"

#include <modbus.h>
#include <sys/select.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <variant>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <string>
#include <vector>

#include "commands.hpp"
#include "milltwin/acquire/registers.hpp"
#include "milltwin/acquire/source.hpp"
#include "milltwin/replay/csv_burst.hpp"

namespace milltwin::cli {

namespace {

struct SimulateArgs {
  CLI::App* cmd = nullptr;
  std::string listen = "127.0.0.1:1502";
  std::string rtu;  // DEVICE[?baud=..&parity=..&unit=..]: serve as an RTU slave instead
  std::string from;
  double duration_s = 0;  // 0: until SIGTERM/SIGINT
  bool quiet = false;
};
SimulateArgs& args() {
  static SimulateArgs a;
  return a;
}

volatile std::sig_atomic_t g_stop = 0;
extern "C" void on_stop_signal(int) { g_stop = 1; }

using Clock = std::chrono::steady_clock;

// The registers show the sample due now: row floor(elapsed / period) mod n.
void show_due_row(const replay::Burst& burst, const acquire::RegisterMap& map, modbus_mapping_t* mapping,
                  Clock::time_point start) {
  const double elapsed = std::chrono::duration<double>(Clock::now() - start).count();
  const auto row = static_cast<std::size_t>(elapsed / burst.sample_period_s) % burst.samples();
  const double v[3] = {burst.rpm[row], burst.torque_Nm[row], burst.power_W[row]};
  for (int c = 0; c < 3; ++c) {
    const auto& ch = map.channel(c);
    const auto cnt = static_cast<std::size_t>(acquire::register_count(ch.type));
    acquire::encode(v[c], ch, std::span<std::uint16_t>(mapping->tab_registers + ch.address, cnt));
    acquire::encode(v[c], ch, std::span<std::uint16_t>(mapping->tab_input_registers + ch.address, cnt));
  }
}

// An RTU slave on a serial line (or a pty): one request at a time, as the bus works.
int serve_rtu(const SimulateArgs& a, const replay::Burst& burst, const acquire::RegisterMap& map, int registers) {
  acquire::RtuSource rtu;
  try {
    rtu = std::get<acquire::RtuSource>(acquire::parse_source("modbus-rtu://" + a.rtu));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "milltwin simulate: --modbus-rtu '%s': %s\n", a.rtu.c_str(), e.what());
    return kExitUsage;
  }
  modbus_t* ctx = modbus_new_rtu(rtu.device.c_str(), rtu.baud, rtu.parity, rtu.data_bits, rtu.stop_bits);
  modbus_mapping_t* mapping = modbus_mapping_new(0, 0, registers, registers);
  if (!ctx || !mapping || modbus_set_slave(ctx, rtu.unit) == -1 || modbus_connect(ctx) == -1) {
    std::fprintf(stderr, "milltwin simulate: cannot open %s: %s\n", rtu.device.c_str(), modbus_strerror(errno));
    if (ctx) modbus_free(ctx);
    if (mapping) modbus_mapping_free(mapping);
    return kExitUsage;
  }
  if (!a.quiet)
    std::fprintf(stderr, "milltwin simulate: serving %s (%zu samples, looping) as RTU unit %d on %s at %d baud\n",
                 a.from.c_str(), burst.samples(), rtu.unit, rtu.device.c_str(), rtu.baud);
  const auto start = Clock::now();
  std::vector<std::uint8_t> query(MODBUS_RTU_MAX_ADU_LENGTH);
  const int fd = modbus_get_socket(ctx);
  while (!g_stop) {
    if (a.duration_s > 0 && std::chrono::duration<double>(Clock::now() - start).count() > a.duration_s) break;
    fd_set rd;
    FD_ZERO(&rd);
    FD_SET(fd, &rd);
    timeval tv{0, 200000};
    const int ready = select(fd + 1, &rd, nullptr, nullptr, &tv);
    if (ready <= 0) continue;
    const int rc = modbus_receive(ctx, query.data());
    if (rc > 0) {
      show_due_row(burst, map, mapping, start);
      modbus_reply(ctx, query.data(), rc, mapping);
    } else if (rc == -1) {
      modbus_flush(ctx);  // a garbled frame: drop it and wait for the next
    }
  }
  modbus_mapping_free(mapping);
  modbus_close(ctx);
  modbus_free(ctx);
  return kExitOk;
}

int run_simulate(const SimulateArgs& a) {
  replay::Burst burst;
  try {
    burst = replay::read_csv_burst(a.from);
  } catch (const replay::CsvError& e) {
    std::fprintf(stderr, "milltwin simulate: %s\n", e.what());
    return kExitUsage;
  }
  if (burst.samples() == 0 || !(burst.sample_period_s > 0)) {
    std::fprintf(stderr, "milltwin simulate: %s: no samples to serve\n", a.from.c_str());
    return kExitUsage;
  }
  const auto colon = a.listen.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == a.listen.size()) {
    std::fprintf(stderr, "milltwin simulate: --modbus-tcp '%s' must be HOST:PORT\n", a.listen.c_str());
    return kExitUsage;
  }
  const std::string host = a.listen.substr(0, colon), port = a.listen.substr(colon + 1);

  const acquire::RegisterMap map = acquire::default_register_map();
  int registers = 0;
  for (int c = 0; c < 3; ++c)
    registers = std::max(registers, map.channel(c).address + acquire::register_count(map.channel(c).type));
  registers += 10;  // a few spare registers; reading past them answers an exception

  if (!a.rtu.empty()) {
    std::signal(SIGTERM, on_stop_signal);
    std::signal(SIGINT, on_stop_signal);
    return serve_rtu(a, burst, map, registers);
  }
  modbus_t* ctx = modbus_new_tcp_pi(host.c_str(), port.c_str());
  modbus_mapping_t* mapping = modbus_mapping_new(0, 0, registers, registers);
  if (!ctx || !mapping) {
    std::fprintf(stderr, "milltwin simulate: %s\n", modbus_strerror(errno));
    if (ctx) modbus_free(ctx);
    if (mapping) modbus_mapping_free(mapping);
    return kExitUsage;
  }
  const int server = modbus_tcp_pi_listen(ctx, 8);
  if (server == -1) {
    std::fprintf(stderr, "milltwin simulate: cannot listen on %s: %s\n", a.listen.c_str(), modbus_strerror(errno));
    modbus_mapping_free(mapping);
    modbus_free(ctx);
    return kExitUsage;
  }
  std::signal(SIGTERM, on_stop_signal);
  std::signal(SIGINT, on_stop_signal);
  std::signal(SIGPIPE, SIG_IGN);
  if (!a.quiet)
    std::fprintf(stderr, "milltwin simulate: serving %s (%zu samples at %.6g s, looping) on %s\n", a.from.c_str(),
                 burst.samples(), burst.sample_period_s, a.listen.c_str());

  const auto start = Clock::now();
  auto update = [&] { show_due_row(burst, map, mapping, start); };

  std::vector<int> clients;
  std::vector<std::uint8_t> query(MODBUS_TCP_MAX_ADU_LENGTH);
  while (!g_stop) {
    if (a.duration_s > 0 && std::chrono::duration<double>(Clock::now() - start).count() > a.duration_s) break;
    fd_set rd;
    FD_ZERO(&rd);
    FD_SET(server, &rd);
    int fdmax = server;
    for (int fd : clients) {
      FD_SET(fd, &rd);
      fdmax = std::max(fdmax, fd);
    }
    timeval tv{0, 200000};
    const int ready = select(fdmax + 1, &rd, nullptr, nullptr, &tv);
    if (ready < 0) {
      if (errno == EINTR) continue;
      std::perror("milltwin simulate: select");
      break;
    }
    if (ready == 0) continue;
    if (FD_ISSET(server, &rd)) {
      const int fd = accept(server, nullptr, nullptr);
      if (fd >= 0 && fd < FD_SETSIZE) clients.push_back(fd);
      else if (fd >= 0) close(fd);
    }
    for (auto it = clients.begin(); it != clients.end();) {
      if (!FD_ISSET(*it, &rd)) {
        ++it;
        continue;
      }
      modbus_set_socket(ctx, *it);
      const int rc = modbus_receive(ctx, query.data());
      if (rc > 0) {
        update();
        modbus_reply(ctx, query.data(), rc, mapping);
        ++it;
      } else if (rc == -1) {  // peer gone or a bad frame: drop the connection
        close(*it);
        it = clients.erase(it);
      } else {
        ++it;
      }
    }
  }
  for (int fd : clients) close(fd);
  close(server);
  modbus_mapping_free(mapping);
  modbus_free(ctx);
  return kExitOk;
}

}  // namespace

void add_simulate_command(CLI::App& app) {
  SimulateArgs& a = args();
  a.cmd = app.add_subcommand("simulate",
                             "Serve a recorded burst as Modbus TCP registers in real time, looping "
                             "(the daemon's default register map; docs/daemon.md).");
  a.cmd->add_option("--modbus-tcp", a.listen, "HOST:PORT to listen on (default 127.0.0.1:1502)");
  a.cmd->add_option("--modbus-rtu", a.rtu,
                    "serve as an RTU slave on DEVICE[?baud=115200&parity=N&unit=1] instead (a serial line or a pty)");
  a.cmd->add_option("--from", a.from, "CSV burst to serve")->required()->check(CLI::ExistingFile);
  a.cmd->add_option("--duration", a.duration_s, "stop after this many seconds (default: until SIGTERM)")
      ->check(CLI::NonNegativeNumber);
  a.cmd->add_flag("--quiet,-q", a.quiet, "no start-up line on stderr");
}

std::optional<int> run_simulate_if_parsed() {
  if (!args().cmd || !args().cmd->parsed()) return std::nullopt;
  return run_simulate(args());
}

}  // namespace milltwin::cli
