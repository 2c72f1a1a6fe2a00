// The one gap rule of milltwin, used by replay (CSV bursts) and the daemon (live bursts,
// restarts): a time step longer than gap_factor × period is a gap, and the samples it lacks
// are the sample times that fit strictly inside it, at least one:
//   missing = max(1, round(step / period) − 1).
// So a burst recorded live and the same burst replayed from its CSV count the same gaps and
// the same missing samples, at any gap_factor > 1.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "milltwin/replay/csv_burst.hpp"

namespace milltwin::replay {

// A step this many periods or more is not a gap but a corrupt time or a wrong unit; its
// missing count is clamped here (round() of more than 2^63 is undefined).
inline constexpr double kMaxGapPeriods = 1e15;

// Samples missing in a step of step_s at period_s (the rule above).
std::int64_t missing_samples_in(double step_s, double period_s);

// The gaps of times t_s (seconds, increasing); each Gap's `line` is the row index of the
// first sample after it (callers map it to a file line).
std::vector<Gap> find_gaps(std::span<const double> t_s, double period_s, double gap_factor);

}  // namespace milltwin::replay
