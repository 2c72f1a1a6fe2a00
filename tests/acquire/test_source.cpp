#include <gtest/gtest.h>

#include "milltwin/acquire/source.hpp"

using namespace milltwin::acquire;

TEST(Source, TcpUrl) {
  auto s = std::get<TcpSource>(parse_source("modbus-tcp://127.0.0.1:1502"));
  EXPECT_EQ(s.host, "127.0.0.1");
  EXPECT_EQ(s.port, 1502);
  EXPECT_EQ(s.unit, 1);
  s = std::get<TcpSource>(parse_source("modbus-tcp://drive.local?unit=7"));
  EXPECT_EQ(s.host, "drive.local");
  EXPECT_EQ(s.port, 502);
  EXPECT_EQ(s.unit, 7);
  s = std::get<TcpSource>(parse_source("modbus-tcp://[::1]:5020"));
  EXPECT_EQ(s.host, "::1");
  EXPECT_EQ(s.port, 5020);
}

TEST(Source, RtuUrl) {
  auto s = std::get<RtuSource>(parse_source("modbus-rtu:///dev/ttyUSB0?baud=115200&parity=E&unit=3"));
  EXPECT_EQ(s.device, "/dev/ttyUSB0");
  EXPECT_EQ(s.baud, 115200);
  EXPECT_EQ(s.parity, 'E');
  EXPECT_EQ(s.unit, 3);
  EXPECT_EQ(bits_per_byte(s), 11);
}

TEST(Source, CsvUrl) {
  auto s = std::get<CsvSource>(parse_source("csv://a.csv,b/c.csv"));
  ASSERT_EQ(s.files.size(), 2u);
  EXPECT_EQ(s.files[1], "b/c.csv");
}

TEST(Source, BadUrlsAreRefusedSayingWhy) {
  auto msg = [](const std::string& url) {
    try {
      parse_source(url);
    } catch (const SourceError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_NE(msg("http://x").find("unknown source"), std::string::npos);
  EXPECT_NE(msg("modbus-tcp://:502").find("no host"), std::string::npos);
  EXPECT_NE(msg("modbus-tcp://h:70000").find("port"), std::string::npos);
  EXPECT_NE(msg("modbus-tcp://h:5x").find("port"), std::string::npos);
  EXPECT_NE(msg("modbus-rtu://ttyUSB0?baud=9600").find("absolute path"), std::string::npos);
  EXPECT_NE(msg("modbus-rtu:///dev/ttyS0?baud=9600&parity=X").find("parity"), std::string::npos);
  EXPECT_NE(msg("modbus-rtu:///dev/ttyS0?speed=9600").find("unknown parameter 'speed'"), std::string::npos);
  EXPECT_NE(msg("modbus-rtu:///dev/ttyS0?unit=0").find("unit"), std::string::npos);
  EXPECT_NE(msg("csv://").find("no file"), std::string::npos);
}

// The arithmetic: the default map is one request of 6 registers:
// 8 request bytes + 5 + 12 response bytes = 25 bytes; at 10 bits per byte and
// 115200 baud, 2.17 ms > 1 ms.
TEST(Source, RtuLineRateOfTheDefaultMap) {
  const ReadPlan plan = plan_reads(default_register_map());
  EXPECT_EQ(rtu_poll_bytes(plan), 25);
  RtuSource s;
  s.baud = 115200;
  EXPECT_NEAR(rtu_min_period_s(s, plan), 25 * 10 / 115200.0, 1e-12);
  EXPECT_GT(rtu_min_period_s(s, plan), 1e-3);
  EXPECT_DOUBLE_EQ(rtu_frame_silence_s(s), 1.75e-3);
  s.baud = 9600;
  EXPECT_NEAR(rtu_frame_silence_s(s), 3.5 * 10 / 9600.0, 1e-12);
}
