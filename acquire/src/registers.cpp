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

int register_count(ValueType type) {
  switch (type) {
    case ValueType::int16:
    case ValueType::uint16: return 1;
    case ValueType::int64:
    case ValueType::uint64:
    case ValueType::float64: return 4;
    default: return 2;
  }
}

std::string RegisterMap::channel_name(int i) const {
  return i < 3 ? kChannelNames[i] : named[static_cast<std::size_t>(i - 3)].name;
}

std::string check_channel_name(const std::string& name) {
  if (name.empty()) return "a channel name must not be empty";
  if (name.size() > 64) return "a channel name has at most 64 characters";
  if (!(name[0] >= 'a' && name[0] <= 'z')) return "a channel name starts with a lower-case letter";
  for (const char c : name)
    if (!((c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_'))
      return "a channel name has letters, digits and '_' only (e.g. vial_temperature_C)";
  for (const char* base : kChannelNames)
    if (name == base) return std::string("'") + base + "' is one of the three drive channels, not a named channel";
  return "";
}

std::string unit_of_name(const std::string& name) {
  const auto u = name.rfind('_');
  return u == std::string::npos ? "" : name.substr(u + 1);
}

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
bool word_swapped(WordOrder o) { return o == WordOrder::CDAB || o == WordOrder::DCBA; }

// The 64 bits from four registers: words most significant first (ABCD) or last (CDAB),
// each word's bytes swapped for BADC and DCBA.
std::uint64_t join64(std::span<const std::uint16_t> regs, WordOrder o) {
  std::uint64_t v = 0;
  for (int i = 0; i < 4; ++i) {
    std::uint16_t w = regs[static_cast<std::size_t>(word_swapped(o) ? 3 - i : i)];
    if (byte_swapped(o)) w = swap_bytes(w);
    v = (v << 16) | w;
  }
  return v;
}

void split64(std::uint64_t v, WordOrder o, std::span<std::uint16_t> regs) {
  for (int i = 0; i < 4; ++i) {
    auto w = static_cast<std::uint16_t>(v >> (16 * (3 - i)));
    if (byte_swapped(o)) w = swap_bytes(w);
    regs[static_cast<std::size_t>(word_swapped(o) ? 3 - i : i)] = w;
  }
}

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
  if (register_count(ch.type) == 4) {
    const std::uint64_t v = join64(regs, ch.order);
    raw = ch.type == ValueType::int64    ? static_cast<double>(static_cast<std::int64_t>(v))
          : ch.type == ValueType::uint64 ? static_cast<double>(v)
                                         : std::bit_cast<double>(v);
  } else if (register_count(ch.type) == 1) {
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
  if (register_count(ch.type) == 4) {
    const std::uint64_t v = ch.type == ValueType::int64    ? static_cast<std::uint64_t>(clamp_round<std::int64_t>(raw))
                            : ch.type == ValueType::uint64 ? clamp_round<std::uint64_t>(raw)
                                                           : std::bit_cast<std::uint64_t>(raw);
    split64(v, ch.order, regs);
    return;
  }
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
  if (map.named.size() > kMaxNamedChannels)
    throw RegisterMapError("registers: " + std::to_string(map.named.size()) + " named channels, at most " +
                           std::to_string(kMaxNamedChannels));
  for (std::size_t a = 0; a < map.named.size(); ++a) {
    if (const auto why = check_channel_name(map.named[a].name); !why.empty())
      throw RegisterMapError("registers." + map.named[a].name + ": " + why);
    for (std::size_t b = 0; b < a; ++b)
      if (map.named[a].name == map.named[b].name)
        throw RegisterMapError("registers." + map.named[a].name + " is given twice");
  }
  struct Span {
    int channel, first, last;  // registers [first, last]
    Function f;
    int unit;  // -1: the source's
  };
  const int n = map.channels();
  std::vector<Span> spans;
  for (int i = 0; i < n; ++i) {
    const ChannelMap& c = map.channel(i);
    const int last = c.address + register_count(c.type) - 1;
    const std::string name = "registers." + map.channel_name(i);
    if (last > 65535) throw RegisterMapError(name + ".address: the value passes register 65535");
    if (c.scale == 0 || !std::isfinite(c.scale)) throw RegisterMapError(name + ".scale must be finite and non-zero");
    if (c.unit_id && (*c.unit_id < 0 || *c.unit_id > 255)) throw RegisterMapError(name + ".unit_id must be 0..255");
    spans.push_back({i, c.address, last, c.function, c.unit_id.value_or(-1)});
  }
  for (std::size_t a = 0; a < spans.size(); ++a)
    for (std::size_t b = a + 1; b < spans.size(); ++b)
      if (spans[a].f == spans[b].f && spans[a].unit == spans[b].unit && spans[a].first <= spans[b].last &&
          spans[b].first <= spans[a].last)
        throw RegisterMapError("registers." + map.channel_name(spans[a].channel) + " and registers." +
                               map.channel_name(spans[b].channel) + " overlap");
  std::sort(spans.begin(), spans.end(), [](const Span& x, const Span& y) {
    return x.unit != y.unit ? x.unit < y.unit : x.f != y.f ? x.f < y.f : x.first < y.first;
  });
  ReadPlan plan;
  plan.request_of.assign(static_cast<std::size_t>(n), 0);
  plan.offset_of.assign(static_cast<std::size_t>(n), 0);
  for (const Span& s : spans) {
    const std::optional<int> unit = s.unit < 0 ? std::nullopt : std::optional<int>(s.unit);
    bool joined = false;
    if (!plan.requests.empty()) {
      ReadRequest& r = plan.requests.back();
      const int r_last = r.address + r.count - 1;
      if (r.function == s.f && r.unit_id == unit && s.first - r_last - 1 <= kMaxHole &&
          s.last - r.address + 1 <= kMaxRegisters) {
        r.count = static_cast<std::uint16_t>(std::max(r_last, s.last) - r.address + 1);
        joined = true;
      }
    }
    if (!joined)
      plan.requests.push_back(
          {s.f, static_cast<std::uint16_t>(s.first), static_cast<std::uint16_t>(s.last - s.first + 1), unit});
    plan.request_of[static_cast<std::size_t>(s.channel)] = static_cast<int>(plan.requests.size()) - 1;
    plan.offset_of[static_cast<std::size_t>(s.channel)] = s.first - plan.requests.back().address;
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
  if (s == "int64") return ValueType::int64;
  if (s == "uint64") return ValueType::uint64;
  if (s == "float64") return ValueType::float64;
  throw RegisterMapError("must be one of int16, uint16, int32, uint32, float32, int64, uint64, float64");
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
    case ValueType::int64: return "int64";
    case ValueType::uint64: return "uint64";
    case ValueType::float64: return "float64";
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
