// milltwin::acquire — the Modbus register map of the drive's three channels and of any
// named channels beside them (vial_temperature_C, motor_current_A), and the pure
// functions that turn registers into engineering values and back.
// Word orders name the four bytes of a 32-bit value, most significant first (A), as
// they appear on the wire register by register: ABCD = big-endian words and bytes
// (Modbus' own order), CDAB = word-swapped, BADC = byte-swapped, DCBA = both.
// A 16-bit value uses the first register only; BADC and DCBA swap its two bytes.
// A 64-bit value (four registers) follows the same rule over its four words: ABCD =
// words most significant first, CDAB = words in reverse (least significant first),
// BADC and DCBA the same with the two bytes of each word swapped.
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

namespace milltwin::acquire {

enum class Function { holding, input };  // read holding (0x03) or input (0x04) registers
enum class ValueType { int16, uint16, int32, uint32, float32, int64, uint64, float64 };
enum class WordOrder { ABCD, CDAB, BADC, DCBA };

// One channel: value = raw × scale + offset (raw as the type's integer, or the float).
struct ChannelMap {
  std::uint16_t address = 0;  // PDU address (0-based)
  Function function = Function::holding;
  ValueType type = ValueType::float32;
  WordOrder order = WordOrder::ABCD;
  double scale = 1.0;
  double offset = 0.0;
  // Plausible range of the decoded value (engineering units); a poll with a value
  // outside it gives no sample and a gap with reason "out_of_range".
  std::optional<double> valid_min, valid_max;
  // Modbus unit id (slave id) of the device holding this channel; unset: the source's
  // (?unit=N of its URL). Channels of other units are read in requests of their own.
  std::optional<int> unit_id;
};

// A channel beyond the three, named in domain words with its unit as the name's last
// part (vial_temperature_C, motor_current_A): [registers.<name>] in milltwind.toml.
struct NamedChannel {
  std::string name;  // [a-z][A-Za-z0-9_]*, at most 64 characters, not rpm, torque_Nm or power_W
  std::string unit;  // engineering unit as shown ("C", "A"); default: the name's part after its last '_'
  ChannelMap map;
};

// Named channels a map may carry (a sample holds them in a fixed array: no allocation
// on the 1 ms path).
inline constexpr std::size_t kMaxNamedChannels = 8;

// The three channels the pipeline needs, in the order rpm, torque_Nm, power_W, then
// the named channels in the order given. channel(i) counts all of them: 0..2 the three,
// 3.. the named ones.
struct RegisterMap {
  ChannelMap rpm, torque_Nm, power_W;
  std::vector<NamedChannel> named;
  int channels() const { return 3 + static_cast<int>(named.size()); }
  const ChannelMap& channel(int i) const {
    return i == 0 ? rpm : i == 1 ? torque_Nm : i == 2 ? power_W : named[static_cast<std::size_t>(i - 3)].map;
  }
  ChannelMap& channel(int i) {
    return i == 0 ? rpm : i == 1 ? torque_Nm : i == 2 ? power_W : named[static_cast<std::size_t>(i - 3)].map;
  }
  std::string channel_name(int i) const;
};
inline constexpr const char* kChannelNames[3] = {"rpm", "torque_Nm", "power_W"};

// Checks a named channel's name ("" when fine, else why not).
std::string check_channel_name(const std::string& name);
// The unit a name ends in: "vial_temperature_C" -> "C" ("" when the name has no '_').
std::string unit_of_name(const std::string& name);

// The daemon's and the simulator's default: float32 ABCD holding registers 0–1 (rpm),
// 2–3 (torque_Nm), 4–5 (power_W) — one request of 6 registers per poll.
RegisterMap default_register_map();

class RegisterMapError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Registers a value of this type occupies (1, 2 or 4).
int register_count(ValueType type);

// Decodes the channel's value from its registers (regs.size() >= register_count).
double decode(std::span<const std::uint16_t> regs, const ChannelMap& ch);
// Encodes value into the channel's registers: raw = (value − offset) / scale, rounded
// to nearest and clamped to the type's range for integer types.
void encode(double value, const ChannelMap& ch, std::span<std::uint16_t> regs);

// The requests of one poll: channels of one function whose registers lie in one run
// (gaps between them under 8 registers, at most 125 registers) share a request.
// Channels of different unit ids never share a request.
struct ReadRequest {
  Function function = Function::holding;
  std::uint16_t address = 0;
  std::uint16_t count = 0;
  std::optional<int> unit_id;  // unset: the source's unit
};
struct ReadPlan {
  std::vector<ReadRequest> requests;
  std::vector<int> request_of;  // per channel (RegisterMap::channel order): index into requests
  std::vector<int> offset_of;   // per channel: first register within that request
};
// Throws RegisterMapError when two channels of one unit overlap, a channel passes
// 65535, a named channel's name is bad or repeated, or there are more than
// kMaxNamedChannels named channels.
ReadPlan plan_reads(const RegisterMap& map);

// Parsers for config strings ("holding", "float64", "CDAB"); RegisterMapError otherwise.
Function parse_function(const std::string& s);
ValueType parse_value_type(const std::string& s);
WordOrder parse_word_order(const std::string& s);
const char* to_string(Function f);
const char* to_string(ValueType t);
const char* to_string(WordOrder o);

}  // namespace milltwin::acquire
