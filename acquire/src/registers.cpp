#include "milltwin/acquire/registers.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>

namespace milltwin::acquire {

RegisterMap default_register_map() {
  RegisterMap m;
  m.rpm.address = 0;
  m.torque_Nm.address = 2;
  m.power_W.address = 4;
  return m;
}

int register_count(ValueType type) { return type == ValueType::int16 || type == ValueType::uint16 ? 1 : 2; }

namespace {

std::uint16_t swap_bytes(std::uint16_t v) { return static_cast<std::uint16_t>((v >> 8) | (v << 8)); }

// The 32 bits A B C D (A most significant) from two registers in the given order.
std::uint32_t join(std::uint16_t r0, std::uint16_t r1, WordOrder o) {
  switch (o) {
    case WordOrder::ABCD: return (std::uint32_t{r0} << 16) | r1;
    case WordOrder::CDAB: return (std::uint32_t{r1} << 16) | r0;
    case WordOrder::BADC: return (std::uint32_t{swap_bytes(r0)} << 16) | swap_bytes(r1);
    case WordOrder::DCBA: return (std::uint32_t{swap_bytes(r1)} << 16) | swap_bytes(r0);
  }
  return 0;
}

void split(std::uint32_t v, WordOrder o, std::uint16_t& r0, std::uint16_t& r1) {
  const auto hi = static_cast<std::uint16_t>(v >> 16), lo = static_cast<std::uint16_t>(v & 0xFFFF);
  switch (o) {
    case WordOrder::ABCD: r0 = hi; r1 = lo; return;
    case WordOrder::CDAB: r0 = lo; r1 = hi; return;
    case WordOrder::BADC: r0 = swap_bytes(hi); r1 = swap_bytes(lo); return;
    case WordOrder::DCBA: r0 = swap_bytes(lo); r1 = swap_bytes(hi); return;
  }
}

bool byte_swapped(WordOrder o) { return o == WordOrder::BADC || o == WordOrder::DCBA; }

template <class T>
T clamp_round(double v) {
  if (std::isnan(v)) return 0;
  const double r = std::nearbyint(v);
  if (r <= static_cast<double>(std::numeric_limits<T>::min())) return std::numeric_limits<T>::min();
  if (r >= static_cast<double>(std::numeric_limits<T>::max())) return std::numeric_limits<T>::max();
  return static_cast<T>(r);
}

}  // namespace

double decode(std::span<const std::uint16_t> regs, const ChannelMap& ch) {
  double raw = 0;
  if (register_count(ch.type) == 1) {
    const std::uint16_t r = byte_swapped(ch.order) ? swap_bytes(regs[0]) : regs[0];
    raw = ch.type == ValueType::int16 ? static_cast<double>(static_cast<std::int16_t>(r)) : static_cast<double>(r);
  } else {
    const std::uint32_t v = join(regs[0], regs[1], ch.order);
    switch (ch.type) {
      case ValueType::int32: raw = static_cast<double>(static_cast<std::int32_t>(v)); break;
      case ValueType::uint32: raw = static_cast<double>(v); break;
      default: raw = static_cast<double>(std::bit_cast<float>(v)); break;
    }
  }
  return raw * ch.scale + ch.offset;
}

void encode(double value, const ChannelMap& ch, std::span<std::uint16_t> regs) {
  const double raw = (value - ch.offset) / ch.scale;
  if (register_count(ch.type) == 1) {
    const std::uint16_t r = ch.type == ValueType::int16 ? static_cast<std::uint16_t>(clamp_round<std::int16_t>(raw))
                                                         : clamp_round<std::uint16_t>(raw);
    regs[0] = byte_swapped(ch.order) ? swap_bytes(r) : r;
    return;
  }
  std::uint32_t v = 0;
  switch (ch.type) {
    case ValueType::int32: v = static_cast<std::uint32_t>(clamp_round<std::int32_t>(raw)); break;
    case ValueType::uint32: v = clamp_round<std::uint32_t>(raw); break;
    default: v = std::bit_cast<std::uint32_t>(static_cast<float>(raw)); break;
  }
  split(v, ch.order, regs[0], regs[1]);
}

ReadPlan plan_reads(const RegisterMap& map) {
  constexpr int kMaxRegisters = 125;  // Modbus limit for one read (0x03/0x04)
  constexpr int kMaxHole = 8;         // reading a few unused registers beats another round trip
  struct Span {
    int channel, first, last;  // registers [first, last]
    Function f;
  };
  std::vector<Span> spans;
  for (int i = 0; i < 3; ++i) {
    const ChannelMap& c = map.channel(i);
    const int last = c.address + register_count(c.type) - 1;
    if (last > 65535)
      throw RegisterMapError(std::string("registers.") + kChannelNames[i] + ".address: the value passes register 65535");
    if (c.scale == 0 || !std::isfinite(c.scale))
      throw RegisterMapError(std::string("registers.") + kChannelNames[i] + ".scale must be finite and non-zero");
    spans.push_back({i, c.address, last, c.function});
  }
  for (std::size_t a = 0; a < spans.size(); ++a)
    for (std::size_t b = a + 1; b < spans.size(); ++b)
      if (spans[a].f == spans[b].f && spans[a].first <= spans[b].last && spans[b].first <= spans[a].last)
        throw RegisterMapError(std::string("registers.") + kChannelNames[spans[a].channel] + " and registers." +
                               kChannelNames[spans[b].channel] + " overlap");
  std::sort(spans.begin(), spans.end(), [](const Span& x, const Span& y) {
    return x.f != y.f ? x.f < y.f : x.first < y.first;
  });
  ReadPlan plan;
  for (const Span& s : spans) {
    bool joined = false;
    if (!plan.requests.empty()) {
      ReadRequest& r = plan.requests.back();
      const int r_last = r.address + r.count - 1;
      if (r.function == s.f && s.first - r_last - 1 <= kMaxHole && s.last - r.address + 1 <= kMaxRegisters) {
        r.count = static_cast<std::uint16_t>(std::max(r_last, s.last) - r.address + 1);
        joined = true;
      }
    }
    if (!joined)
      plan.requests.push_back({s.f, static_cast<std::uint16_t>(s.first), static_cast<std::uint16_t>(s.last - s.first + 1)});
    plan.request_of[s.channel] = static_cast<int>(plan.requests.size()) - 1;
    plan.offset_of[s.channel] = s.first - plan.requests.back().address;
  }
  return plan;
}

Function parse_function(const std::string& s) {
  if (s == "holding") return Function::holding;
  if (s == "input") return Function::input;
  throw RegisterMapError("must be \"holding\" or \"input\"");
}
ValueType parse_value_type(const std::string& s) {
  if (s == "int16") return ValueType::int16;
  if (s == "uint16") return ValueType::uint16;
  if (s == "int32") return ValueType::int32;
  if (s == "uint32") return ValueType::uint32;
  if (s == "float32") return ValueType::float32;
  throw RegisterMapError("must be one of int16, uint16, int32, uint32, float32");
}
WordOrder parse_word_order(const std::string& s) {
  if (s == "ABCD") return WordOrder::ABCD;
  if (s == "CDAB") return WordOrder::CDAB;
  if (s == "BADC") return WordOrder::BADC;
  if (s == "DCBA") return WordOrder::DCBA;
  throw RegisterMapError("must be one of ABCD, CDAB, BADC, DCBA");
}
const char* to_string(Function f) { return f == Function::holding ? "holding" : "input"; }
const char* to_string(ValueType t) {
  switch (t) {
    case ValueType::int16: return "int16";
    case ValueType::uint16: return "uint16";
    case ValueType::int32: return "int32";
    case ValueType::uint32: return "uint32";
    case ValueType::float32: return "float32";
  }
  return "?";
}
const char* to_string(WordOrder o) {
  switch (o) {
    case WordOrder::ABCD: return "ABCD";
    case WordOrder::CDAB: return "CDAB";
    case WordOrder::BADC: return "BADC";
    case WordOrder::DCBA: return "DCBA";
  }
  return "?";
}

}  // namespace milltwin::acquire
