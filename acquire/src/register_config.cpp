#include "milltwin/acquire/register_config.hpp"

#include <limits>

namespace milltwin::acquire {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// One register channel, [registers.<name>].
void read_channel(config::Reader& r, const std::string& name, ChannelMap& ch) {
  const std::string p = "registers." + name + ".";
  if (const auto v = r.opt_integer(p + "address", 0, 65535)) ch.address = static_cast<std::uint16_t>(*v);
  // the names acquire knows, with its words for what it accepts
  auto parsed = [&](const std::string& key, auto parse, auto& field) {
    const auto text = r.opt_str(key);
    if (!text) return;
    try {
      field = parse(*text);
    } catch (const RegisterMapError& e) {
      r.fail(key, r.get(key), std::string(e.what()) + ", got \"" + *text + "\"");
    }
  };
  parsed(p + "function", parse_function, ch.function);
  parsed(p + "type", parse_value_type, ch.type);
  parsed(p + "word_order", parse_word_order, ch.order);
  if (const auto v = r.opt_num(p + "scale", -kInf, kInf, false, false)) {
    if (*v == 0) r.fail(p + "scale", r.get(p + "scale"), "must not be 0");
    else ch.scale = *v;
  }
  if (const auto v = r.opt_num(p + "offset", -kInf, kInf, false, false)) ch.offset = *v;
  if (const auto v = r.opt_num(p + "valid_min", -kInf, kInf, false, false)) ch.valid_min = *v;
  if (const auto v = r.opt_num(p + "valid_max", -kInf, kInf, false, false)) ch.valid_max = *v;
  if (const auto v = r.opt_integer(p + "unit_id", 0, 255)) ch.unit_id = static_cast<int>(*v);
}

}  // namespace

void read_register_map(config::Reader& r, RegisterMap& map) {
  for (int c = 0; c < 3; ++c) read_channel(r, kChannelNames[c], map.channel(c));
  const toml::node* node = r.get("registers");
  const toml::table* table = node ? node->as_table() : nullptr;
  if (!table) return;  // absent; a plain value is reported by check_unknown
  std::vector<NamedChannel> named;
  for (const auto& [key, value] : *table) {
    const std::string name(key.str());
    if (name == "rpm" || name == "torque_Nm" || name == "power_W") continue;
    const std::string path = "registers." + name;
    if (!value.is_table()) {
      r.fail(path, &value, "must be a table (a named channel: [registers." + name + "] with address, type, ...)");
      r.skipped.insert(path);
      continue;
    }
    if (const auto why = check_channel_name(name); !why.empty()) {
      r.fail(path, &value, why);
      r.skipped.insert(path);
      continue;
    }
    if (named.size() == kMaxNamedChannels) {
      r.fail(path, &value, "more than " + std::to_string(kMaxNamedChannels) + " named channels");
      r.skipped.insert(path);
      continue;
    }
    NamedChannel ch;
    ch.name = name;
    ch.unit = r.opt_str(path + ".unit").value_or(unit_of_name(name));
    read_channel(r, name, ch.map);
    if (!r.get(path + ".address")) {
      r.fail(path, &value, "needs an address (a named channel has no default register)");
      continue;  // not planned: its default register would only add an overlap to the report
    }
    named.push_back(std::move(ch));
  }
  map.named = std::move(named);
}

void check_valid_ranges(const RegisterMap& map, std::vector<std::string>& errors) {
  for (int c = 0; c < map.channels(); ++c) {
    const auto& ch = map.channel(c);
    const std::string p = "registers." + map.channel_name(c);
    if (ch.valid_min && ch.valid_max && !(*ch.valid_min < *ch.valid_max))
      errors.push_back(p + ".valid_min must be below " + p + ".valid_max");
  }
}

}  // namespace milltwin::acquire
