#include <gtest/gtest.h>

#include <array>
#include <bit>
#include <cmath>

#include "milltwin/acquire/registers.hpp"

using namespace milltwin::acquire;

namespace {
ChannelMap ch(ValueType t, WordOrder o, double scale = 1, double offset = 0) {
  ChannelMap c;
  c.type = t;
  c.order = o;
  c.scale = scale;
  c.offset = offset;
  return c;
}
}  // namespace

// Golden wire images: 0x11223344 (A=11 B=22 C=33 D=44) in each order.
TEST(Registers, WordOrdersOf32BitValues) {
  struct Case {
    WordOrder o;
    std::uint16_t r0, r1;
  } cases[] = {{WordOrder::ABCD, 0x1122, 0x3344},
               {WordOrder::CDAB, 0x3344, 0x1122},
               {WordOrder::BADC, 0x2211, 0x4433},
               {WordOrder::DCBA, 0x4433, 0x2211}};
  for (const auto& c : cases) {
    SCOPED_TRACE(to_string(c.o));
    const std::array<std::uint16_t, 2> regs{c.r0, c.r1};
    EXPECT_EQ(decode(regs, ch(ValueType::uint32, c.o)), 0x11223344);
    std::array<std::uint16_t, 2> out{};
    encode(0x11223344, ch(ValueType::uint32, c.o), out);
    EXPECT_EQ(out, regs);
  }
}

TEST(Registers, Float32GoldenAndRoundTrip) {
  // 401.1315f = 0x43C890D6 (big-endian registers 0x43C8, 0x90D6).
  const std::uint32_t bits = std::bit_cast<std::uint32_t>(401.1315f);
  const std::array<std::uint16_t, 2> abcd{static_cast<std::uint16_t>(bits >> 16), static_cast<std::uint16_t>(bits)};
  EXPECT_FLOAT_EQ(static_cast<float>(decode(abcd, ch(ValueType::float32, WordOrder::ABCD))), 401.1315f);
  for (auto o : {WordOrder::ABCD, WordOrder::CDAB, WordOrder::BADC, WordOrder::DCBA})
    for (double v : {0.0, -1.5, 149.404, 3.5567e-3, -86.3e6}) {
      SCOPED_TRACE(std::string(to_string(o)) + " " + std::to_string(v));
      std::array<std::uint16_t, 2> r{};
      encode(v, ch(ValueType::float32, o), r);
      EXPECT_EQ(decode(r, ch(ValueType::float32, o)), static_cast<double>(static_cast<float>(v)));
    }
}

TEST(Registers, SixteenBitTypesAndByteSwap) {
  std::array<std::uint16_t, 1> r{0xFF38};  // -200 as int16
  EXPECT_EQ(decode(r, ch(ValueType::int16, WordOrder::ABCD)), -200);
  EXPECT_EQ(decode(r, ch(ValueType::int16, WordOrder::CDAB)), -200);  // word order moot for one register
  EXPECT_EQ(decode(r, ch(ValueType::uint16, WordOrder::ABCD)), 0xFF38);
  EXPECT_EQ(decode(r, ch(ValueType::uint16, WordOrder::BADC)), 0x38FF);
  EXPECT_EQ(decode(r, ch(ValueType::uint16, WordOrder::DCBA)), 0x38FF);
  for (auto t : {ValueType::int16, ValueType::uint16})
    for (auto o : {WordOrder::ABCD, WordOrder::CDAB, WordOrder::BADC, WordOrder::DCBA})
      for (double v : {0.0, 1.0, 123.0, 32767.0}) {
        std::array<std::uint16_t, 1> x{};
        encode(v, ch(t, o), x);
        EXPECT_EQ(decode(x, ch(t, o)), v) << to_string(t) << " " << to_string(o);
      }
}

TEST(Registers, SignedAndUnsigned32) {
  for (auto o : {WordOrder::ABCD, WordOrder::CDAB, WordOrder::BADC, WordOrder::DCBA}) {
    std::array<std::uint16_t, 2> r{};
    encode(-123456, ch(ValueType::int32, o), r);
    EXPECT_EQ(decode(r, ch(ValueType::int32, o)), -123456);
    EXPECT_EQ(decode(r, ch(ValueType::uint32, o)), 4294967296.0 - 123456);
    encode(4000000000.0, ch(ValueType::uint32, o), r);
    EXPECT_EQ(decode(r, ch(ValueType::uint32, o)), 4000000000.0);
  }
}

TEST(Registers, ScaleOffsetRoundingAndClamping) {
  // torque in 0.01 N·m steps with a −50 N·m offset: raw = (v + 50) / 0.01.
  const ChannelMap c = ch(ValueType::uint16, WordOrder::ABCD, 0.01, -50);
  std::array<std::uint16_t, 1> r{};
  encode(3.5567, c, r);
  EXPECT_EQ(r[0], 5356);  // 5355.67 rounds to 5356
  EXPECT_NEAR(decode(r, c), 3.56, 1e-9);
  encode(-1000, c, r);
  EXPECT_EQ(r[0], 0);  // clamped
  encode(1e9, c, r);
  EXPECT_EQ(r[0], 65535);
  const ChannelMap s = ch(ValueType::int16, WordOrder::ABCD);
  encode(-40000, s, r);
  EXPECT_EQ(decode(r, s), -32768);
  encode(NAN, s, r);
  EXPECT_EQ(decode(r, s), 0);
}

TEST(Registers, DefaultMapIsOneRequest) {
  const ReadPlan p = plan_reads(default_register_map());
  ASSERT_EQ(p.requests.size(), 1u);
  EXPECT_EQ(p.requests[0].address, 0);
  EXPECT_EQ(p.requests[0].count, 6);
  EXPECT_EQ(p.offset_of[0], 0);
  EXPECT_EQ(p.offset_of[1], 2);
  EXPECT_EQ(p.offset_of[2], 4);
}

TEST(Registers, PlanSplitsByFunctionAndDistance) {
  RegisterMap m = default_register_map();
  m.power_W.function = Function::input;
  m.power_W.address = 100;
  m.torque_Nm.address = 200;
  m.torque_Nm.type = ValueType::int16;
  const ReadPlan p = plan_reads(m);
  ASSERT_EQ(p.requests.size(), 3u);  // rpm@0 holding, torque@200 holding (far), power@100 input
  EXPECT_EQ(p.requests[p.request_of[1]].address, 200);
  EXPECT_EQ(p.requests[p.request_of[1]].count, 1);
  EXPECT_EQ(p.requests[p.request_of[2]].function, Function::input);
  // A small hole is read through.
  m = default_register_map();
  m.power_W.address = 10;
  const ReadPlan q = plan_reads(m);
  ASSERT_EQ(q.requests.size(), 1u);
  EXPECT_EQ(q.requests[0].count, 12);
  EXPECT_EQ(q.offset_of[2], 10);
}

TEST(Registers, OverlapAndBadValuesAreRefused) {
  RegisterMap m = default_register_map();
  m.torque_Nm.address = 1;
  EXPECT_THROW(plan_reads(m), RegisterMapError);
  m = default_register_map();
  m.power_W.address = 65535;
  EXPECT_THROW(plan_reads(m), RegisterMapError);
  m = default_register_map();
  m.rpm.scale = 0;
  EXPECT_THROW(plan_reads(m), RegisterMapError);
  EXPECT_THROW(parse_word_order("ABDC"), RegisterMapError);
  EXPECT_THROW(parse_value_type("float16"), RegisterMapError);
  EXPECT_EQ(parse_function("input"), Function::input);
}

// Golden wire images of a 64-bit value 0x1122334455667788 (A=11 ... H=88) in each order:
// ABCD words most significant first, CDAB words reversed, BADC/DCBA bytes of each word swapped.
TEST(Registers, WordOrdersOf64BitValues) {
  struct Case {
    WordOrder o;
    std::array<std::uint16_t, 4> regs;
  } cases[] = {{WordOrder::ABCD, {0x1122, 0x3344, 0x5566, 0x7788}},
               {WordOrder::CDAB, {0x7788, 0x5566, 0x3344, 0x1122}},
               {WordOrder::BADC, {0x2211, 0x4433, 0x6655, 0x8877}},
               {WordOrder::DCBA, {0x8877, 0x6655, 0x4433, 0x2211}}};
  const double v = static_cast<double>(0x1122334455667788ULL);  // the nearest double, as decode gives it
  for (const auto& c : cases) {
    SCOPED_TRACE(to_string(c.o));
    EXPECT_EQ(decode(c.regs, ch(ValueType::uint64, c.o)), v);
    // float64: the same words carry the IEEE bits of a double.
    const double f = std::bit_cast<double>(0x1122334455667788ULL);
    EXPECT_EQ(decode(c.regs, ch(ValueType::float64, c.o)), f);
    std::array<std::uint16_t, 4> out{};
    encode(f, ch(ValueType::float64, c.o), out);
    EXPECT_EQ(out, c.regs);
  }
  // Integers exact up to 2^53, signed and clamped like the 32-bit types.
  for (auto o : {WordOrder::ABCD, WordOrder::CDAB, WordOrder::BADC, WordOrder::DCBA}) {
    std::array<std::uint16_t, 4> r{};
    encode(-9007199254740991.0, ch(ValueType::int64, o), r);  // -(2^53 - 1)
    EXPECT_EQ(decode(r, ch(ValueType::int64, o)), -9007199254740991.0);
    encode(-1, ch(ValueType::uint64, o), r);
    EXPECT_EQ(decode(r, ch(ValueType::uint64, o)), 0);
    encode(1234.5678, ch(ValueType::float64, o, 0.001, 10), r);  // raw = (v - 10) / 0.001
    EXPECT_NEAR(decode(r, ch(ValueType::float64, o, 0.001, 10)), 1234.5678, 1e-12);
  }
  EXPECT_EQ(register_count(ValueType::float64), 4);
  EXPECT_EQ(parse_value_type("int64"), ValueType::int64);
  EXPECT_EQ(parse_value_type("uint64"), ValueType::uint64);
  EXPECT_EQ(parse_value_type("float64"), ValueType::float64);
  EXPECT_STREQ(to_string(ValueType::float64), "float64");
}

// Named channels join the plan: read with the three where they are near, in requests of
// their own for another unit id, and may share addresses with channels of other units.
TEST(Registers, NamedChannelsArePlannedPerUnitAndFunction) {
  RegisterMap m = default_register_map();
  NamedChannel temp{"vial_temperature_C", "C", ch(ValueType::int16, WordOrder::ABCD, 0.01)};
  temp.map.address = 8;  // a hole of 2 after power_W: read through
  NamedChannel current{"motor_current_A", "A", ch(ValueType::float64, WordOrder::CDAB)};
  current.map.address = 0;  // rpm's registers, but on unit 7
  current.map.unit_id = 7;
  m.named = {temp, current};
  const ReadPlan p = plan_reads(m);
  ASSERT_EQ(p.requests.size(), 2u);
  ASSERT_EQ(p.request_of.size(), 5u);
  EXPECT_EQ(p.request_of[3], p.request_of[0]);
  EXPECT_EQ(p.requests[p.request_of[0]].count, 9);
  EXPECT_EQ(p.offset_of[3], 8);
  EXPECT_FALSE(p.requests[p.request_of[0]].unit_id.has_value());
  const ReadRequest& other = p.requests[p.request_of[4]];
  EXPECT_EQ(other.unit_id, 7);
  EXPECT_EQ(other.address, 0);
  EXPECT_EQ(other.count, 4);
  EXPECT_EQ(m.channel_name(3), "vial_temperature_C");
  EXPECT_EQ(m.channel(4).type, ValueType::float64);
  // On the same unit they overlap.
  m.named[1].map.unit_id.reset();
  try {
    plan_reads(m);
    FAIL() << "overlap not refused";
  } catch (const RegisterMapError& e) {
    EXPECT_STREQ(e.what(), "registers.rpm and registers.motor_current_A overlap");
  }
}

TEST(Registers, NamedChannelNamesAreCheckedAndCounted) {
  EXPECT_EQ(check_channel_name("vial_temperature_C"), "");
  EXPECT_NE(check_channel_name("rpm"), "");
  EXPECT_NE(check_channel_name("Temperature"), "");
  EXPECT_NE(check_channel_name("vial temperature"), "");
  EXPECT_NE(check_channel_name(""), "");
  EXPECT_EQ(unit_of_name("vial_temperature_C"), "C");
  EXPECT_EQ(unit_of_name("motor_current_A"), "A");
  EXPECT_EQ(unit_of_name("counter"), "");
  RegisterMap m = default_register_map();
  for (std::size_t i = 0; i <= kMaxNamedChannels; ++i) {
    NamedChannel c{"ch" + std::to_string(i) + "_V", "V", ch(ValueType::uint16, WordOrder::ABCD)};
    c.map.address = static_cast<std::uint16_t>(100 + i);
    m.named.push_back(c);
  }
  EXPECT_THROW(plan_reads(m), RegisterMapError);  // one too many
  m.named.pop_back();
  EXPECT_NO_THROW(plan_reads(m));
  m.named[1].name = m.named[0].name;
  try {
    plan_reads(m);
    FAIL() << "a repeated name not refused";
  } catch (const RegisterMapError& e) {
    EXPECT_STREQ(e.what(), "registers.ch0_V is given twice");
  }
}
