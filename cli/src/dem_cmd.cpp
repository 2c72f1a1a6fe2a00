// `milltwin dem verify`: the engine's verification cases (milltwin::dem::run_verification),
// the same ones the test suite runs, as a self-check after installing.
#include "dem_cmd.hpp"

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "milltwin/dem/verification.hpp"

namespace milltwin::cli {

namespace {

using json = nlohmann::ordered_json;

struct DemArgs {
  CLI::App* dem = nullptr;
  CLI::App* verify = nullptr;
  bool json_out = false;
};
DemArgs& args() {
  static DemArgs a;
  return a;
}

json number(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

int run_verify(bool as_json) {
  const std::vector<dem::VerificationCase> cases = dem::run_verification();
  int failed = 0;
  for (const auto& c : cases) failed += c.pass ? 0 : 1;
  if (as_json) {
    json out = json::array();
    for (const auto& c : cases)
      out.push_back({{"name", c.name},
                     {"quantity", c.quantity},
                     {"expected", number(c.expected)},
                     {"obtained", number(c.obtained)},
                     {"tolerance", c.tolerance},
                     {"error", number(c.error)},
                     {"relative", c.relative},
                     {"pass", c.pass}});
    std::printf("%s\n", out.dump(2).c_str());
  } else {
    std::size_t wn = 4, wq = 8;
    for (const auto& c : cases) {
      wn = std::max(wn, c.name.size());
      wq = std::max(wq, c.quantity.size());
    }
    const int iwn = static_cast<int>(wn), iwq = static_cast<int>(wq);
    std::printf("%-*s  %-*s  %14s  %14s  %10s  %10s  %s\n", iwn, "case", iwq, "quantity", "expected", "obtained",
                "error", "tolerance", "pass");
    for (const auto& c : cases)
      std::printf("%-*s  %-*s  %14.7g  %14.7g  %10.3g  %10.3g%s  %s\n", iwn, c.name.c_str(), iwq, c.quantity.c_str(),
                  c.expected, c.obtained, c.error, c.tolerance, c.relative ? "r" : "a", c.pass ? "yes" : "NO");
    std::printf("%zu cases, %d failed (tolerance r: relative, a: absolute)\n", cases.size(), failed);
  }
  return failed == 0 ? 0 : 1;
}

}  // namespace

void add_dem_commands(CLI::App& app) {
  DemArgs& a = args();
  a.dem = app.add_subcommand("dem", "The discrete element engine of the twin.");
  a.dem->require_subcommand(1);
  a.verify = a.dem->add_subcommand(
      "verify", "Run the engine's verification cases (closed forms, conservation, determinism); exit 1 if any fails.");
  a.verify->add_flag("--json", a.json_out, "a JSON array of the cases on stdout");
}

std::optional<int> run_dem_commands_if_parsed() {
  const DemArgs& a = args();
  if (a.dem == nullptr || !a.dem->parsed()) return std::nullopt;
  if (a.verify->parsed()) return run_verify(a.json_out);
  return 1;
}

}  // namespace milltwin::cli
