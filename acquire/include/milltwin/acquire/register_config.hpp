// The register map as milltwind.toml (and `milltwin simulate --registers`) writes it:
// [registers.rpm], [registers.torque_Nm], [registers.power_W] and any other
// [registers.<name>] table, a named channel (docs/daemon.md "Register map").
#pragma once

#include "milltwin/acquire/registers.hpp"
#include "milltwin/config/config.hpp"

namespace milltwin::acquire {

// Reads every [registers.*] table of r's file into map (named channels in the order
// of their names); errors go to r (FILE:LINE and the key). Keys per table: address, function,
// type, word_order, scale, offset, valid_min, valid_max, unit_id; a named channel also
// takes unit (default: the name's part after its last '_').
void read_register_map(config::Reader& r, RegisterMap& map);

// Each channel's valid_min below its valid_max: appends "registers.<ch>.valid_min must be
// below registers.<ch>.valid_max" for those that are not.
void check_valid_ranges(const RegisterMap& map, std::vector<std::string>& errors);

}  // namespace milltwin::acquire
