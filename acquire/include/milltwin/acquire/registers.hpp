// milltwin::acquire — the Modbus register map of the drive's three channels, and the
// pure functions that turn registers into engineering values and back.
// Word orders name the four bytes of a 32-bit value, most significant first (A), as
// they appear on the wire register by register: ABCD = big-endian words and bytes
// (Modbus' own order), CDAB = word-swapped, BADC = byte-swapped, DCBA = both.
// A 16-bit value uses the first register only; BADC and DCBA swap its two bytes.
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

namespace milltwin::acquire {

enum class Function { holding, input };  // read holding (0x03) or input (0x04) registers
enum class ValueType { int16, uint16, int32, uint32, float32 };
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
};

// The three channels the pipeline needs, in the order rpm, torque_Nm, power_W.
struct RegisterMap {
  ChannelMap rpm, torque_Nm, power_W;
  const ChannelMap& channel(int i) const { return i == 0 ? rpm : i == 1 ? torque_Nm : power_W; }
  ChannelMap& channel(int i) { return i == 0 ? rpm : i == 1 ? torque_Nm : power_W; }
};
inline constexpr const char* kChannelNames[3] = {"rpm", "torque_Nm", "power_W"};

// The daemon's and the simulator's default: float32 ABCD holding registers 0–1 (rpm),
// 2–3 (torque_Nm), 4–5 (power_W) — one request of 6 registers per poll.
RegisterMap default_register_map();

class RegisterMapError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Registers a value of this type occupies (1 or 2).
int register_count(ValueType type);

// Decodes the channel's value from its registers (regs.size() >= register_count).
double decode(std::span<const std::uint16_t> regs, const ChannelMap& ch);
// Encodes value into the channel's registers: raw = (value − offset) / scale, rounded
// to nearest and clamped to the type's range for integer types.
void encode(double value, const ChannelMap& ch, std::span<std::uint16_t> regs);

// The requests of one poll: channels of one function whose registers lie in one run
// (gaps between them under 8 registers, at most 125 registers) share a request.
struct ReadRequest {
  Function function = Function::holding;
  std::uint16_t address = 0;
  std::uint16_t count = 0;
};
struct ReadPlan {
  std::vector<ReadRequest> requests;
  int request_of[3] = {0, 0, 0};  // per channel: index into requests
  int offset_of[3] = {0, 0, 0};   // per channel: first register within that request
};
// Throws RegisterMapError when two channels overlap or a channel passes 65535.
ReadPlan plan_reads(const RegisterMap& map);

// Parsers for config strings ("holding", "float32", "CDAB"); RegisterMapError otherwise.
Function parse_function(const std::string& s);
ValueType parse_value_type(const std::string& s);
WordOrder parse_word_order(const std::string& s);
const char* to_string(Function f);
const char* to_string(ValueType t);
const char* to_string(WordOrder o);

}  // namespace milltwin::acquire
