// The contact model's parts against hand-computed values (docs/science.md §3).
#include <gtest/gtest.h>

#include <cmath>

#include "milltwin/dem/contact_model.hpp"

using namespace milltwin::dem;

TEST(ContactModel, EffectiveModuliOfSteel) {
  const MaterialSettings s = MaterialSettings::steel();
  // 1/Y* = 2 (1 - 0.28^2) / 200 GPa; 1/G* = 2 (2 - 0.28) / 80 GPa
  EXPECT_NEAR(contact::effective_youngs_Pa(s, s), 200e9 / (2.0 * (1.0 - 0.0784)), 1.0);
  EXPECT_NEAR(contact::effective_shear_Pa(s, s), 80e9 / (2.0 * 1.72), 1.0);
}

TEST(ContactModel, BetaFromRestitution) {
  EXPECT_EQ(contact::damping_beta(1.0), 0.0);
  const double le = std::log(0.5);
  EXPECT_DOUBLE_EQ(contact::damping_beta(0.5), le / std::sqrt(le * le + M_PI * M_PI));
  EXPECT_LT(contact::damping_beta(0.2), contact::damping_beta(0.8));
}

TEST(ContactModel, HertzForceEnergyAndStiffness) {
  const double Y = 1e11, R = 2e-3, d = 1e-5;
  const double F = contact::hertz_force_N(Y, R, d);
  EXPECT_DOUBLE_EQ(F, 4.0 / 3.0 * Y * std::sqrt(R) * std::pow(d, 1.5));
  EXPECT_EQ(contact::hertz_force_N(Y, R, -1e-6), 0.0);
  // S_n = dF/dd, energy = integral of F
  const double h = 1e-10;
  const double dF = (contact::hertz_force_N(Y, R, d + h) - contact::hertz_force_N(Y, R, d - h)) / (2 * h);
  EXPECT_NEAR(contact::normal_stiffness_N_per_m(Y, R, d) / dF, 1.0, 1e-6);
  const double dU = (contact::hertz_energy_J(Y, R, d + h) - contact::hertz_energy_J(Y, R, d - h)) / (2 * h);
  EXPECT_NEAR(dU / F, 1.0, 1e-6);
  EXPECT_DOUBLE_EQ(contact::tangential_stiffness_N_per_m(3e10, R, d), 8.0 * 3e10 * std::sqrt(R * d));
}

TEST(ContactModel, DampingCoefficient) {
  const double beta = contact::damping_beta(0.5), S = 1e7, m = 3e-3;
  EXPECT_DOUBLE_EQ(contact::damping_coefficient_N_s_per_m(beta, S, m), -2.0 * std::sqrt(5.0 / 6.0) * beta * std::sqrt(S * m));
  EXPECT_GT(contact::damping_coefficient_N_s_per_m(beta, S, m), 0.0);
}

TEST(ContactModel, TangentialSticksBelowTheCoulombLimit) {
  const Vec3 d{1e-7, 0, 0}, vt{0.01, 0, 0};
  const auto t = contact::tangential_force(d, vt, 1e7, 2.0, 0.3, 100.0);
  EXPECT_FALSE(t.sliding);
  EXPECT_DOUBLE_EQ(t.force_N.x, -1e7 * 1e-7 - 2.0 * 0.01);
  EXPECT_EQ(t.displacement_m, d);
}

TEST(ContactModel, TangentialSlidesAtTheLimitAndRescalesTheHistory) {
  const Vec3 d{1e-5, 2e-5, 0}, vt{0.1, 0.0, 0};
  const double S = 1e7, c = 2.0, mu = 0.3, Fn = 10.0;
  const auto t = contact::tangential_force(d, vt, S, c, mu, Fn);
  EXPECT_TRUE(t.sliding);
  EXPECT_NEAR(norm(t.force_N), mu * Fn, 1e-12);
  // the spring and damper together give exactly the limited force
  const Vec3 again = t.displacement_m * (-S) + vt * (-c);
  EXPECT_NEAR(norm(again - t.force_N), 0.0, 1e-12);
}

TEST(ContactModel, RollingTorqueIsConstantAndOpposesTheSpin) {
  const Vec3 w{0, 3.0, 0};
  const Vec3 tau = contact::rolling_torque_Nm(0.05, 20.0, 4.75e-3, w);
  EXPECT_NEAR(tau.y, -0.05 * 20.0 * 4.75e-3, 1e-15);
  EXPECT_EQ(tau.x, 0.0);
  const Vec3 tau2 = contact::rolling_torque_Nm(0.05, 20.0, 4.75e-3, w * 100.0);
  EXPECT_NEAR(tau2.y, tau.y, 1e-15);  // independent of the speed
  EXPECT_EQ(contact::rolling_torque_Nm(0.05, 20.0, 4.75e-3, Vec3{}), Vec3{});
}

TEST(ContactModel, HistoryProjectionKeepsLength) {
  const Vec3 d{1e-6, 0, 1e-6};
  const Vec3 n{0, 0, 1};
  const Vec3 p = contact::project_history(d, n);
  EXPECT_NEAR(p.z, 0.0, 1e-20);
  EXPECT_NEAR(norm(p), norm(d), 1e-18);
}

// hertz_mindlin (the law the engine runs) against the closed-form parts above.
TEST(ContactModel, HertzMindlinComposesTheParts) {
  PairConstants pc;
  const MaterialSettings s = MaterialSettings::steel();
  pc.youngs_eff_Pa = contact::effective_youngs_Pa(s, s);
  pc.shear_eff_Pa = contact::effective_shear_Pa(s, s);
  pc.beta = contact::damping_beta(0.6);
  pc.static_friction = 0.3;
  const double R = 2.375e-3, m = 1.75e-3, d = 1e-5;
  const contact::PairFactors k = contact::pair_factors(pc, R, m);
  const Vec3 n{0, 0, 1}, u{0.05, 0, 0.3};
  const auto r = contact::hertz_mindlin(pc, k, {n, d, u}, Vec3{}, 0.0);
  const double fh = contact::hertz_force_N(pc.youngs_eff_Pa, R, d);
  const double cn = contact::damping_coefficient_N_s_per_m(pc.beta, contact::normal_stiffness_N_per_m(pc.youngs_eff_Pa, R, d), m);
  const double ct = contact::damping_coefficient_N_s_per_m(pc.beta, contact::tangential_stiffness_N_per_m(pc.shear_eff_Pa, R, d), m);
  EXPECT_NEAR(r.hertz_force_N, fh, 1e-12 * fh);
  EXPECT_NEAR(r.force_N.z, -fh - cn * 0.3, 1e-12 * fh);
  EXPECT_NEAR(r.force_N.x, -ct * 0.05, 1e-12 * fh);
  EXPECT_FALSE(r.sliding);
  EXPECT_NEAR(r.normal_energy_J, contact::hertz_energy_J(pc.youngs_eff_Pa, R, d), 1e-20);
  // fast enough sideways and it slides: |F_t| = mu F_n, the damping part booked as friction
  const auto s2 = contact::hertz_mindlin(pc, k, {n, d, Vec3{5.0, 0, 0}}, Vec3{}, 1e-6);
  EXPECT_TRUE(s2.sliding);
  EXPECT_NEAR(norm(s2.tangential_N), 0.3 * s2.hertz_force_N, 1e-12 * fh);
  EXPECT_EQ(s2.tangential_damping_N, Vec3{});
}

TEST(ContactModel, OwnRollingPairIsEachBallsTorque) {
  const Vec3 wa{0, 3.0, 1.0}, wb{-2.0, 0, 0};
  const auto p = contact::rolling_torques_own_Nm(0.05, 20.0, 4.75e-3, wa, 3e-3, wb);
  const Vec3 ta = contact::rolling_torque_Nm(0.05, 20.0, 4.75e-3, wa), tb = contact::rolling_torque_Nm(0.05, 20.0, 3e-3, wb);
  EXPECT_NEAR(norm(p.on_a_Nm - ta), 0.0, 1e-16);
  EXPECT_NEAR(norm(p.on_b_Nm - tb), 0.0, 1e-16);
  const auto q = contact::rolling_torques_own_Nm(0.05, 20.0, 4.75e-3, wa, 3e-3, Vec3{});
  EXPECT_EQ(q.on_b_Nm, Vec3{});
  EXPECT_NEAR(norm(q.on_a_Nm - ta), 0.0, 1e-16);
}
