// Source URLs of the daemon and what a serial line can carry.
//   modbus-tcp://HOST:PORT[?unit=N]
//   modbus-rtu:///dev/ttyUSB0?baud=115200&parity=N&unit=1[&data_bits=8&stop_bits=1]
//   csv://FILE[,FILE...]        (replay of recorded bursts through the same pipeline)
#pragma once

#include <stdexcept>
#include <string>
#include <variant>
#include <vector>

#include "milltwin/acquire/registers.hpp"

namespace milltwin::acquire {

class SourceError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct TcpSource {
  std::string host;
  int port = 502;
  int unit = 1;  // Modbus unit identifier (slave id)
};

struct RtuSource {
  std::string device;  // e.g. /dev/ttyUSB0
  int baud = 19200;
  char parity = 'N';  // N, E or O
  int data_bits = 8;
  int stop_bits = 1;
  int unit = 1;  // 1..247
};

struct CsvSource {
  std::vector<std::string> files;
};

using Source = std::variant<TcpSource, RtuSource, CsvSource>;

// Parses and validates a URL; SourceError names what is wrong.
Source parse_source(const std::string& url);
std::string to_string(const Source& s);

// Bits on the line per byte: start + data + parity + stop.
int bits_per_byte(const RtuSource& s);
// Bytes on the wire of one RTU poll (requests and responses of the plan):
// request = unit + function + address(2) + count(2) + CRC(2) = 8 bytes,
// response = unit + function + byte count + 2·registers + CRC(2) = 5 + 2N bytes.
int rtu_poll_bytes(const ReadPlan& plan);
// The shortest period the line allows: poll bytes × bits per byte / baud (the
// daemon warns below it). Real links also keep a silence after each frame
// (rtu_frame_silence_s, two frames per request) and the device's turnaround.
double rtu_min_period_s(const RtuSource& s, const ReadPlan& plan);
double rtu_frame_silence_s(const RtuSource& s);

}  // namespace milltwin::acquire
