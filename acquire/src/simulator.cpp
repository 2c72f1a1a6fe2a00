// The burst simulator (simulator.hpp): libmodbus servers polled with select() so that the
// stop flag is seen every 200 ms.
#include "milltwin/acquire/simulator.hpp"

#include <modbus.h>
#include <sys/select.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <span>
#include <variant>
#include <vector>

#include "milltwin/acquire/source.hpp"

namespace milltwin::acquire {

namespace {

using Clock = std::chrono::steady_clock;

bool stopped(const SimulatorOptions& o, Clock::time_point start) {
  if (o.stop && o.stop->load()) return true;
  return o.duration_s > 0 && std::chrono::duration<double>(Clock::now() - start).count() > o.duration_s;
}

// The registers show the sample due now: row floor(elapsed / period) mod n.
void show_due_row(const replay::Burst& burst, const RegisterMap& map, modbus_mapping_t* mapping,
                  Clock::time_point start) {
  const double elapsed = std::chrono::duration<double>(Clock::now() - start).count();
  const auto row = static_cast<std::size_t>(elapsed / burst.sample_period_s) % burst.samples();
  for (int c = 0; c < map.channels(); ++c) {
    const double v = c == 0 ? burst.rpm[row] : c == 1 ? burst.torque_Nm[row] : c == 2 ? burst.power_W[row]
                   : burst.channels[static_cast<std::size_t>(c - 3)].values[row];
    const auto& ch = map.channel(c);
    const auto cnt = static_cast<std::size_t>(register_count(ch.type));
    encode(v, ch, std::span<std::uint16_t>(mapping->tab_registers + ch.address, cnt));
    encode(v, ch, std::span<std::uint16_t>(mapping->tab_input_registers + ch.address, cnt));
  }
}

void say(const SimulatorOptions& o, const char* fmt, auto... args) {
  if (!o.log) return;
  char b[512];
  std::snprintf(b, sizeof b, fmt, args...);
  o.log(b);
}

// An RTU slave on a serial line (or a pty): one request at a time, as the bus works.
std::optional<std::string> serve_rtu(const replay::Burst& burst, const std::string& name, const RegisterMap& map,
                                     int registers, const SimulatorOptions& o) {
  RtuSource rtu;
  try {
    rtu = std::get<RtuSource>(parse_source("modbus-rtu://" + o.rtu));
  } catch (const std::exception& e) {
    return "--modbus-rtu '" + o.rtu + "': " + e.what();
  }
  modbus_t* ctx = modbus_new_rtu(rtu.device.c_str(), rtu.baud, rtu.parity, rtu.data_bits, rtu.stop_bits);
  modbus_mapping_t* mapping = modbus_mapping_new(0, 0, registers, registers);
  if (!ctx || !mapping || modbus_set_slave(ctx, rtu.unit) == -1 || modbus_connect(ctx) == -1) {
    std::string why = "cannot open " + rtu.device + ": " + modbus_strerror(errno);
    if (ctx) modbus_free(ctx);
    if (mapping) modbus_mapping_free(mapping);
    return why;
  }
  say(o, "serving %s (%zu samples, looping) as RTU unit %d on %s at %d baud", name.c_str(), burst.samples(), rtu.unit,
      rtu.device.c_str(), rtu.baud);
  const auto start = Clock::now();
  std::vector<std::uint8_t> query(MODBUS_RTU_MAX_ADU_LENGTH);
  const int fd = modbus_get_socket(ctx);
  while (!stopped(o, start)) {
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
  return std::nullopt;
}

std::optional<std::string> serve_tcp(const replay::Burst& burst, const std::string& name, const RegisterMap& map,
                                     int registers, const SimulatorOptions& o) {
  const auto colon = o.listen.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == o.listen.size())
    return "--modbus-tcp '" + o.listen + "' must be HOST:PORT";
  const std::string host = o.listen.substr(0, colon), port = o.listen.substr(colon + 1);
  modbus_t* ctx = modbus_new_tcp_pi(host.c_str(), port.c_str());
  modbus_mapping_t* mapping = modbus_mapping_new(0, 0, registers, registers);
  if (!ctx || !mapping) {
    std::string why = modbus_strerror(errno);
    if (ctx) modbus_free(ctx);
    if (mapping) modbus_mapping_free(mapping);
    return why;
  }
  const int server = modbus_tcp_pi_listen(ctx, 8);
  if (server == -1) {
    std::string why = "cannot listen on " + o.listen + ": " + modbus_strerror(errno);
    modbus_mapping_free(mapping);
    modbus_free(ctx);
    return why;
  }
  say(o, "serving %s (%zu samples at %.6g s, looping) on %s", name.c_str(), burst.samples(), burst.sample_period_s,
      o.listen.c_str());

  const auto start = Clock::now();
  std::vector<int> clients;
  std::vector<std::uint8_t> query(MODBUS_TCP_MAX_ADU_LENGTH);
  while (!stopped(o, start)) {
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
        show_due_row(burst, map, mapping, start);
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
  return std::nullopt;
}

}  // namespace

std::optional<std::string> serve_burst(const replay::Burst& in, const std::string& name, const RegisterMap& map,
                                       const SimulatorOptions& options) {
  if (in.samples() == 0 || !(in.sample_period_s > 0)) return name + ": no samples to serve";
  // The named channels' values, in the map's order, from the burst's columns of their names.
  replay::Burst burst = in;
  burst.channels.clear();
  for (const auto& ch : map.named) {
    const auto it = std::find_if(in.channels.begin(), in.channels.end(), [&](const auto& s) { return s.name == ch.name; });
    if (it == in.channels.end()) return name + ": no column '" + ch.name + "' for the named channel registers." + ch.name;
    burst.channels.push_back(*it);
  }
  // One register block answers every unit id: channels of different units may not share registers.
  RegisterMap one_unit = map;
  for (int c = 0; c < one_unit.channels(); ++c) one_unit.channel(c).unit_id.reset();
  try {
    plan_reads(one_unit);
  } catch (const RegisterMapError& e) {
    return std::string("the simulator serves one register block for every unit id: ") + e.what();
  }
  int registers = 0;
  for (int c = 0; c < map.channels(); ++c)
    registers = std::max(registers, map.channel(c).address + register_count(map.channel(c).type));
  registers += 10;  // a few spare registers; reading past them answers an exception
  if (!options.rtu.empty()) return serve_rtu(burst, name, map, registers, options);
  std::signal(SIGPIPE, SIG_IGN);  // a client that leaves mid-reply must not end the server
  return serve_tcp(burst, name, map, registers, options);
}

}  // namespace milltwin::acquire
