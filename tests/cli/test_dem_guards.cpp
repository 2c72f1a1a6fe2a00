// The guards of `milltwin dem run/compare` against an unstable integration
// (cli/src/dem_stability.cpp): the time step against the Hertz contact time before a
// run, the state and energy books after it.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>

#include "dem_stability.hpp"

namespace {

const std::string kMilltwin = std::string(MILLTWIN_BINARY_DIR) + "/bin/milltwin";
const std::string kMills = std::string(MILLTWIN_SOURCE_DIR) + "/configs/mills/";

std::string run(const std::string& cmd, int* status) {
  std::string out;
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  char buf[4096];
  std::size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  const int st = pclose(p);
  *status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return out;
}

}  // namespace

using namespace milltwin;

// Closed form: two 9.5 mm steel balls (E 200 GPa, ν 0.28, ρ 7800) at 1 m/s touch for
// t_c = 2.868 (m*² / (R* E*² v))^(1/5) ≈ 2.9e-5 s; t_c ∝ v^(-1/5).
TEST(DemGuards, HertzContactTimeFollowsTheClosedForm) {
  auto c = twin::load_config(kMills + "shaker-1054rpm.toml", {});
  ASSERT_TRUE(c) << c.error();
  const double R = c->ball_radius_m, m = 7800 * 4.0 / 3.0 * M_PI * R * R * R;
  const double E = 200e9 / (2 * (1 - 0.28 * 0.28));
  const double expect = 2.868 * std::pow((m / 2) * (m / 2) / ((R / 2) * E * E * 1.0), 0.2);
  EXPECT_NEAR(cli::hertz_contact_time_s(*c, 1.0), expect, 1e-12);
  EXPECT_NEAR(cli::hertz_contact_time_s(*c, 1.0), 2.9e-5, 0.2e-5);
  EXPECT_NEAR(cli::hertz_contact_time_s(*c, 32.0) / cli::hertz_contact_time_s(*c, 1.0), 0.5, 1e-12);
}

TEST(DemGuards, EveryShippedMillPassesTheTimeStepCheck) {
  for (const auto& f : std::filesystem::directory_iterator(kMills)) {
    auto c = twin::load_config(f.path().string(), {});
    ASSERT_TRUE(c) << c.error();
    EXPECT_FALSE(cli::time_step_problem(*c)) << f.path();
  }
}

TEST(DemGuards, ATimeStepTooLongForTheContactIsRefusedNamingTheKey) {
  int st = 0;
  const std::string cfg = kMills + "shaker-1054rpm.toml";
  const std::string out = run(kMilltwin + " dem run " + cfg + " --set run.time_step_s=1e-5", &st);
  EXPECT_EQ(st, 1) << out;
  EXPECT_NE(out.find(cfg + ": run.time_step_s = 1e-05 s is too long for a stable integration"), std::string::npos) << out;
  EXPECT_NE(out.find("run.time_step_s <= 2.12e-06 s"), std::string::npos) << out;
}

TEST(DemGuards, NonFiniteOrUnbalancedBooksAreAnError) {
  twin::RunResult r;  // the books of a stable shaker run (dem run shaker-1054rpm --json)
  r.work_in_J = 8.1538;
  r.kinetic_change_J = -0.1006;
  r.potential_change_J = 0.0006;
  r.elastic_change_J = 0.0009;
  r.dissipated_J = 8.2424;
  r.dissipated_W = {41.2, 1.0};
  EXPECT_FALSE(cli::result_problem(r));
  auto nan = r;
  nan.dissipated_W.mean = NAN;
  ASSERT_TRUE(cli::result_problem(nan));
  EXPECT_NE(cli::result_problem(nan)->find("non-finite"), std::string::npos);
  auto blown = r;
  blown.dissipated_J = -2.6e13;  // what an unstable run reports
  ASSERT_TRUE(cli::result_problem(blown));
  EXPECT_NE(cli::result_problem(blown)->find("energy books do not balance"), std::string::npos);
}
