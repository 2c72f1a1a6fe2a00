#include "milltwin/acquire/modbus_tcp.hpp"

#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>

namespace milltwin::acquire {

namespace {

std::uint16_t be16(const std::uint8_t* p) { return static_cast<std::uint16_t>((p[0] << 8) | p[1]); }
void put16(std::uint8_t* p, std::uint16_t v) {
  p[0] = static_cast<std::uint8_t>(v >> 8);
  p[1] = static_cast<std::uint8_t>(v & 0xFF);
}

using Clock = std::chrono::steady_clock;

int ms_left(Clock::time_point deadline) {
  const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
  return left < 0 ? 0 : static_cast<int>(left);
}

}  // namespace

void build_read_request(std::uint8_t out[12], std::uint16_t tid, std::uint8_t unit, std::uint8_t function,
                        std::uint16_t address, std::uint16_t count) {
  put16(out, tid);
  put16(out + 2, 0);  // protocol id: Modbus
  put16(out + 4, 6);  // unit + function + address + count
  out[6] = unit;
  out[7] = function;
  put16(out + 8, address);
  put16(out + 10, count);
}

AnswerCheck check_read_answer(std::span<const std::uint8_t> f, std::uint16_t tid, std::uint8_t unit,
                              std::uint8_t function, std::uint16_t count) {
  auto bad = [](std::string why) { return AnswerCheck{AnswerCheck::bad, std::move(why), 0}; };
  if (f.size() < 9) return bad("frame of " + std::to_string(f.size()) + " bytes (an answer has at least 9)");
  const std::uint16_t rtid = be16(&f[0]), proto = be16(&f[2]), len = be16(&f[4]);
  if (rtid != tid) return bad("transaction id " + std::to_string(rtid) + ", expected " + std::to_string(tid));
  if (proto != 0) return bad("protocol id " + std::to_string(proto) + ", expected 0");
  if (len != f.size() - 6)
    return bad("MBAP length " + std::to_string(len) + " but " + std::to_string(f.size() - 6) + " bytes follow it");
  if (f[6] != unit) return bad("unit id " + std::to_string(f[6]) + ", expected " + std::to_string(unit));
  if (f[7] == (function | 0x80)) {
    if (len != 3) return bad("exception response with MBAP length " + std::to_string(len) + ", expected 3");
    return {AnswerCheck::exception, "Modbus exception " + std::to_string(f[8]), f[8]};
  }
  if (f[7] != function) return bad("function " + std::to_string(f[7]) + ", expected " + std::to_string(function));
  if (f[8] != 2 * count || len != 3 + 2 * count)
    return bad("byte count " + std::to_string(f[8]) + " with MBAP length " + std::to_string(len) + ", expected " +
               std::to_string(2 * count) + " and " + std::to_string(3 + 2 * count));
  return {};
}

ModbusTcpClient::ModbusTcpClient(std::string host, int port, int unit, double timeout_s)
    : host_(std::move(host)), port_(port), unit_(unit), timeout_s_(timeout_s) {}

ModbusTcpClient::~ModbusTcpClient() { close(); }

void ModbusTcpClient::close() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

bool ModbusTcpClient::connect(std::string& error) {
  close();
  const std::string where = host_ + ":" + std::to_string(port_);
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* res = nullptr;
  if (const int rc = getaddrinfo(host_.c_str(), std::to_string(port_).c_str(), &hints, &res); rc != 0) {
    error = "connect to " + where + ": " + gai_strerror(rc);
    return false;
  }
  const auto deadline = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(timeout_s_));
  error = "connect to " + where + ": no address";
  for (addrinfo* a = res; a; a = a->ai_next) {
    const int fd = ::socket(a->ai_family, a->ai_socktype | SOCK_NONBLOCK | SOCK_CLOEXEC, a->ai_protocol);
    if (fd < 0) {
      error = "connect to " + where + ": socket: " + std::strerror(errno);
      continue;
    }
    int rc = ::connect(fd, a->ai_addr, a->ai_addrlen);
    if (rc != 0 && errno == EINPROGRESS) {
      pollfd p{fd, POLLOUT, 0};
      rc = ::poll(&p, 1, ms_left(deadline));
      int err = 0;
      socklen_t el = sizeof err;
      if (rc == 1 && getsockopt(fd, SOL_SOCKET, SO_ERROR, &err, &el) == 0 && err == 0) rc = 0;
      else {
        errno = rc == 0 ? ETIMEDOUT : (err ? err : errno);
        rc = -1;
      }
    }
    if (rc == 0) {
      const int one = 1;
      setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
      fd_ = fd;
      break;
    }
    error = "connect to " + where + ": " + std::strerror(errno);
    ::close(fd);
  }
  freeaddrinfo(res);
  return fd_ >= 0;
}

std::size_t ModbusTcpClient::drain() {
  std::size_t n = 0;
  std::uint8_t buf[512];
  for (;;) {
    const ssize_t r = ::recv(fd_, buf, sizeof buf, MSG_DONTWAIT);
    if (r <= 0) break;
    n += static_cast<std::size_t>(r);
  }
  discarded_bytes_ += n;
  return n;
}

ModbusTcpClient::Result ModbusTcpClient::read(std::uint8_t function, std::uint16_t address, std::uint16_t count,
                                              std::uint16_t* out, std::optional<int> unit_id) {
  if (fd_ < 0) return {Result::broken, "not connected"};
  const auto unit = static_cast<std::uint8_t>(unit_id.value_or(unit_));
  // Leftovers of an earlier bad frame (the peer only talks when asked, so anything
  // readable now belongs to no request of ours).
  drain();
  const std::uint16_t tid = ++tid_;
  std::uint8_t req[12];
  build_read_request(req, tid, unit, function, address, count);
  for (std::size_t sent = 0; sent < sizeof req;) {
    const ssize_t w = ::send(fd_, req + sent, sizeof req - sent, MSG_NOSIGNAL);
    if (w < 0 && (errno == EAGAIN || errno == EINTR)) {
      pollfd p{fd_, POLLOUT, 0};
      ::poll(&p, 1, static_cast<int>(timeout_s_ * 1000));
      continue;
    }
    if (w <= 0) return {Result::broken, std::string("send: ") + std::strerror(errno)};
    sent += static_cast<std::size_t>(w);
  }
  const auto deadline = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(timeout_s_));
  // Reads exactly n bytes before the deadline.
  auto read_exactly = [&](std::uint8_t* p, std::size_t n, std::string& err) {
    std::size_t got = 0;
    while (got < n) {
      const ssize_t r = ::recv(fd_, p + got, n - got, MSG_DONTWAIT);
      if (r > 0) {
        got += static_cast<std::size_t>(r);
        continue;
      }
      if (r == 0) {
        err = "connection closed by the peer";
        return false;
      }
      if (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) {
        err = std::string("recv: ") + std::strerror(errno);
        return false;
      }
      pollfd pf{fd_, POLLIN, 0};
      const int left = ms_left(deadline);
      if (left == 0 || ::poll(&pf, 1, left) == 0) {
        err = "response timeout (" + std::to_string(got) + " of " + std::to_string(n) + " bytes)";
        return false;
      }
    }
    return true;
  };
  std::uint8_t frame[7 + 255];
  std::string err;
  if (!read_exactly(frame, 7, err)) return {Result::broken, err};
  const std::uint16_t len = be16(frame + 4);
  if (len < 2 || len > 254) {  // no frame of this protocol: whatever came is discarded
    drain();
    return {Result::bad, "MBAP length " + std::to_string(len) + " outside 2..254"};
  }
  if (!read_exactly(frame + 7, len - 1u, err)) return {Result::broken, err};
  const auto check = check_read_answer(std::span<const std::uint8_t>(frame, 6u + len), tid,
                                       unit, function, count);
  if (check.kind == AnswerCheck::bad) {
    drain();  // a frame longer than its MBAP length said
    return {Result::bad, check.why};
  }
  if (check.kind == AnswerCheck::exception) return {Result::exception, check.why};
  for (std::uint16_t i = 0; i < count; ++i) out[i] = be16(frame + 9 + 2 * i);
  return {};
}

}  // namespace milltwin::acquire
