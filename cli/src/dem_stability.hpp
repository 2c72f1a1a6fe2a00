// Guards of `milltwin dem run/compare` against an unstable integration: the time step
// against the Hertz contact time of the mill's balls, checked before a run, and the
// result's state and energy books, checked after it.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "milltwin/twin/twin.hpp"

namespace milltwin::cli {

// Hertz contact duration (Johnson, Contact Mechanics §11.4) of two of the mill's balls
// meeting at impact_speed_m_per_s:
//   t_c = 2.868 (m*² / (R* E*² v))^(1/5), m* = m/2, R* = R/2, E* = E / (2 (1 − ν²)).
double hertz_contact_time_s(const twin::MillConfig& c, double impact_speed_m_per_s);

// The fastest impact the check allows for (m/s) and the steps a contact must span.
inline constexpr double kStabilityImpactSpeed_m_per_s = 5.0;
inline constexpr double kStepsPerContact = 10.0;

// An error naming run.time_step_s when it exceeds t_c(5 m/s) / 10; nullopt otherwise.
std::optional<std::string> time_step_problem(const twin::MillConfig& c);

// An error when the run's powers or energy books are not finite, or the books do not
// balance: work in = Δkinetic + Δpotential + Δelastic + dissipated within 25 % of the
// largest term (a stable run balances to well under 1 %).
std::optional<std::string> result_problem(const twin::RunResult& r);

// A mill file must be a regular file of at most kMaxConfigBytes (not /dev/zero, a FIFO
// or a directory): the reason, or nullopt.
inline constexpr long long kMaxConfigBytes = 1 << 20;
std::optional<std::string> config_file_problem(const std::string& path);

// The mill file as every twin subcommand reads it: the file checked, loaded with the --set
// overrides and (with check_time_step) its step checked; each problem printed to stderr
// naming the file. nullopt after a problem (the command exits 1).
enum class TimeStepCheck { check, skip };
std::optional<twin::MillConfig> load_mill_file(const std::string& path, const std::vector<std::string>& sets,
                                               TimeStepCheck step);

}  // namespace milltwin::cli
