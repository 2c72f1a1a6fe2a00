// A Modbus TCP client of our own for the read requests of a poll. Debian's libmodbus
// 3.1.6 accepts answers with a wrong unit id, a protocol id other than 0 or an MBAP
// length that disagrees with the PDU, and stores them as this drive's samples; here
// every field of the answer's MBAP header and PDU is checked against the request, a
// bad answer is reported as such (never as registers), and a bad answer on an intact
// connection does not cost a reconnect: the client resynchronises by discarding what
// is left of the frame.
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <string>

namespace milltwin::acquire {

// What an answer to a read request (function 0x03 or 0x04) is, checked field by field.
struct AnswerCheck {
  enum Kind { ok, exception, bad } kind = ok;
  std::string why;       // for exception and bad: what was wrong, with the values seen
  int exception_code = 0;
};

// A whole frame as read from the wire: the 7-byte MBAP header (transaction id,
// protocol id, length, unit id) then the PDU (function, byte count, registers).
// ok: the frame answers this request and carries `count` registers.
AnswerCheck check_read_answer(std::span<const std::uint8_t> frame, std::uint16_t transaction_id, std::uint8_t unit,
                              std::uint8_t function, std::uint16_t count);

// The bytes of one read request (12 bytes).
void build_read_request(std::uint8_t out[12], std::uint16_t transaction_id, std::uint8_t unit, std::uint8_t function,
                        std::uint16_t address, std::uint16_t count);

class ModbusTcpClient {
 public:
  ModbusTcpClient(std::string host, int port, int unit, double timeout_s);
  ~ModbusTcpClient();
  ModbusTcpClient(const ModbusTcpClient&) = delete;
  ModbusTcpClient& operator=(const ModbusTcpClient&) = delete;

  bool connect(std::string& error);  // within timeout_s
  void close();

  struct Result {
    enum Kind {
      ok,
      exception,  // a Modbus exception response (the connection is fine)
      bad,        // an answer that is not a valid answer to this request; the rest of it was discarded
      broken      // timeout, closed or socket error: reconnect
    } kind = ok;
    std::string message;
  };
  // One read of `count` registers into out[0..count), from unit_id (unset: the client's unit).
  Result read(std::uint8_t function, std::uint16_t address, std::uint16_t count, std::uint16_t* out,
              std::optional<int> unit_id = std::nullopt);

  // Bytes discarded to resynchronise (leftovers of bad frames, answers to nothing asked).
  std::uint64_t discarded_bytes() const { return discarded_bytes_; }

 private:
  std::size_t drain();  // discards whatever is readable now, without waiting
  std::string host_;
  int port_, unit_;
  double timeout_s_;
  int fd_ = -1;
  std::uint16_t tid_ = 0;
  std::uint64_t discarded_bytes_ = 0;
};

}  // namespace milltwin::acquire
