// The verification cases of milltwin::dem::run_verification(), one test per group, so a
// failure names the case, the quantity, the expected and obtained values and the tolerance.
#include <gtest/gtest.h>

#include "milltwin/dem/verification.hpp"

using namespace milltwin::dem;

namespace {
void expect_all_pass(const std::vector<VerificationCase>& cases) {
  ASSERT_FALSE(cases.empty());
  for (const auto& c : cases) {
    EXPECT_TRUE(c.pass) << c.name << ": " << c.quantity << " expected " << c.expected << " obtained " << c.obtained
                        << " error " << c.error << " tolerance " << c.tolerance;
    std::printf("  %-48s %-60s expected %-12.6g obtained %-12.6g error %.2e (tol %.1e)\n", c.name.c_str(),
                c.quantity.c_str(), c.expected, c.obtained, c.error, c.tolerance);
  }
}
}  // namespace

TEST(Verification, ChungOoiElasticNormalImpacts) { expect_all_pass(verify_normal_impacts()); }
TEST(Verification, ChungOoiRestitution) { expect_all_pass(verify_restitution()); }
TEST(Verification, ChungOoiObliqueImpacts) { expect_all_pass(verify_oblique_impacts()); }
TEST(Verification, RollingFrictionStopsTheSphere) { expect_all_pass(verify_rolling_friction()); }
TEST(Verification, ElasticBoxConservesEnergy) { expect_all_pass(verify_energy_conservation()); }
TEST(Verification, RockingBallInACylinder) { expect_all_pass(verify_rocking_cylinder()); }
TEST(Verification, ResponsiveRotor) { expect_all_pass(verify_responsive_rotor()); }
TEST(Verification, EnergyBalanceOfADrivenBed) { expect_all_pass(verify_energy_balance()); }
TEST(Verification, Determinism) { expect_all_pass(verify_determinism()); }
