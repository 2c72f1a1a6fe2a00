// A burst's milling time from its file name, as `milltwin replay` reads it.
#pragma once

#include <optional>
#include <string>

namespace milltwin::cli {

// "..._t1.5h.csv" -> 1.5 (the bundled bursts and many logging setups name files so); none
// when the name carries no "<H>h" part.
std::optional<double> milling_time_from_name(const std::string& path);

}  // namespace milltwin::cli
