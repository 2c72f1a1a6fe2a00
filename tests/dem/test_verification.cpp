// The verification cases of milltwin::dem::run_verification(), one test per group, so a
// failure names the case, the quantity, the expected and obtained values and the tolerance.
#include <gtest/gtest.h>

#include "milltwin/dem/scenes.hpp"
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
TEST(Verification, EpsdRollingStopsAndHolds) { expect_all_pass(verify_rolling_models()); }
TEST(Verification, ThorntonElasticPlasticImpacts) { expect_all_pass(verify_elastic_plastic()); }
TEST(Verification, JkrPullOffAndSticking) { expect_all_pass(verify_cohesion()); }
TEST(Verification, ElasticBoxConservesEnergy) { expect_all_pass(verify_energy_conservation()); }
TEST(Verification, RockingBallInACylinder) { expect_all_pass(verify_rocking_cylinder()); }
TEST(Verification, ResponsiveRotor) { expect_all_pass(verify_responsive_rotor()); }
TEST(Verification, EnergyBalanceOfADrivenBed) { expect_all_pass(verify_energy_balance()); }
TEST(Verification, Determinism) { expect_all_pass(verify_determinism()); }

// The benchmark's attritor bed (514 balls, spatial re-sorting at every rebuild): the same
// bits on 1 and 2 threads (forced parallel) and for a shuffled creation order.
TEST(Determinism, AttritorBedThreadsAndCreationOrder) {
  auto run = [](int threads, std::uint64_t order_seed) {
    StirredBedSettings s = attritor_bed(514);
    s.simulation.threads = threads;
    s.simulation.min_parallel_items = 0;
    s.simulation.adaptive_team = false;
    s.creation_order_seed = order_seed;
    auto made = make_stirred_bed(s);
    EXPECT_TRUE(static_cast<bool>(made));
    StirredBed bed = std::move(made).value();
    bed.sim.run_steps(3000);
    EXPECT_GT(bed.sim.neighbour_rebuilds(), 1);
    return site_state_hash(bed);
  };
  const std::uint64_t one = run(1, 0);
  EXPECT_EQ(one, run(2, 0));
  EXPECT_EQ(one, run(1, 4242));
}
