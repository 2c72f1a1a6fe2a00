// milltwin::dem — verification cases against closed forms and conservation laws. The same
// cases back the test suite (tests/dem) and `milltwin dem verify`.
#pragma once

#include <string>
#include <vector>

namespace milltwin::dem {

struct VerificationCase {
  std::string name;      // e.g. "chung_ooi.elastic_sphere_wall"
  std::string quantity;  // what is compared, with its unit
  double expected = 0;
  double obtained = 0;
  double tolerance = 0;  // on `error`
  bool relative = true;  // error = |obtained - expected| / |expected|, else |obtained - expected|
  double error = 0;
  bool pass = false;
};

// Each group runs its own small scenes (a few seconds at most in Release).
std::vector<VerificationCase> verify_normal_impacts();     // Chung & Ooi tests 1 and 2, sphere–wall and sphere–sphere
std::vector<VerificationCase> verify_restitution();        // rebound ratio = e at several e
std::vector<VerificationCase> verify_oblique_impacts();    // gross sliding theory over a range of angles
std::vector<VerificationCase> verify_rolling_friction();   // a rolling sphere stops as the constant torque predicts
std::vector<VerificationCase> verify_elastic_plastic();    // Thornton: restitution vs impact speed, plastic work, pressure cap
std::vector<VerificationCase> verify_cohesion();           // JKR: the spring's closed forms, pull-off, sticking below v_crit
std::vector<VerificationCase> verify_rolling_models();     // epsd: stops where its cap predicts, holds on a slope (cdt oscillates)
std::vector<VerificationCase> verify_energy_conservation();// closed box of elastic frictionless balls
std::vector<VerificationCase> verify_rocking_cylinder();   // docs/science.md §7: falling peak heights
std::vector<VerificationCase> verify_responsive_rotor();   // spins up to T(w) = 0; settles where torque balances
std::vector<VerificationCase> verify_energy_balance();     // driven dissipative bed, 0.5 s
std::vector<VerificationCase> verify_determinism();        // runs, creation orders, thread counts

// All of the above.
std::vector<VerificationCase> run_verification();

}  // namespace milltwin::dem
