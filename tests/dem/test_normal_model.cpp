// The elastic-perfectly-plastic normal spring (NormalModel::thornton, Thornton 1997) as a
// pure kernel against its closed form, and in the engine: its plastic work booked so that
// a driven bed's books close as with Hertz, on any thread count.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <numbers>

#include "driven_bed.hpp"
#include "milltwin/dem/contact_model.hpp"
#include "milltwin/dem/scenes.hpp"
#include "milltwin/dem/simulation.hpp"

using namespace milltwin::dem;

namespace {
constexpr double kY = 108.5e9, kR = 2.375e-3, kPy = 1.5e9;  // two 9.5 mm steel balls: R* = R/2
}

// Up to the yield overlap the spring is Hertz's; at it the centre's pressure is p_y.
TEST(ThorntonNormal, HertzBelowYieldWithItsPressureAtTheLimit) {
  const double dy = contact::yield_overlap_m(kY, kR, kPy);
  const double p0 = 2.0 * kY / std::numbers::pi * std::sqrt(dy / kR);  // Hertz peak pressure at d_y
  EXPECT_NEAR(p0, kPy, 1e-9 * kPy);
  for (double d : {0.1 * dy, 0.9 * dy, dy}) {
    const contact::PlasticSpring s = contact::thornton_normal(kY, kR, kPy, d, 0.0);
    EXPECT_DOUBLE_EQ(s.spring.force_N, contact::hertz_force_N(kY, kR, d));
    EXPECT_DOUBLE_EQ(s.spring.energy_J, contact::hertz_energy_J(kY, kR, d));
    EXPECT_EQ(s.plastic_work_J, 0.0);
  }
}

// Loading beyond yield: F = F_y + pi p_y R* (d - d_y), mean pressure F / (pi R* d) below
// p_y; unloading: Hertzian about the residual overlap, F_max at d_max and 0 at d_p; the
// plastic work plus the elastic energy at d_max is the loading curve's integral.
TEST(ThorntonNormal, PlasticLoadingAndEnlargedUnloading) {
  const double dy = contact::yield_overlap_m(kY, kR, kPy);
  const double fy = contact::hertz_force_N(kY, kR, dy);
  const double dm = 8.0 * dy;
  const contact::PlasticSpring at = contact::thornton_normal(kY, kR, kPy, dm, 0.0);
  const double f_max = fy + std::numbers::pi * kPy * kR * (dm - dy);
  EXPECT_NEAR(at.spring.force_N, f_max, 1e-12 * f_max);
  EXPECT_LT(at.spring.force_N / (std::numbers::pi * kR * dm), kPy);
  EXPECT_NEAR(at.spring.force_N / (std::numbers::pi * kR * dm), kPy * (1.0 - dy / (3.0 * dm)), 1e-9 * kPy);
  // the loading integral, numerically (midpoint rule over the two branches)
  double integral = 0;
  const int n = 200000;
  for (int k = 0; k < n; ++k) {
    const double d = (k + 0.5) * dm / n;
    integral += contact::thornton_normal(kY, kR, kPy, d, 0.0).spring.force_N * dm / n;
  }
  EXPECT_NEAR(at.plastic_work_J + at.spring.energy_J, integral, 1e-6 * integral);
  EXPECT_GT(at.plastic_work_J, 0.0);
  // unloading from dm: continuous at dm, zero at and below the residual overlap
  const contact::PlasticSpring just_below = contact::thornton_normal(kY, kR, kPy, dm * (1 - 1e-9), dm);
  EXPECT_NEAR(just_below.spring.force_N, f_max, 1e-6 * f_max);
  EXPECT_NEAR(just_below.spring.energy_J, at.spring.energy_J, 1e-6 * at.spring.energy_J);
  double d_p = 0;  // bisection for where the unloading force vanishes
  {
    double lo = 0, hi = dm;
    for (int k = 0; k < 200; ++k) {
      const double mid = 0.5 * (lo + hi);
      (contact::thornton_normal(kY, kR, kPy, mid, dm).spring.force_N > 0 ? hi : lo) = mid;
    }
    d_p = hi;
  }
  EXPECT_GT(d_p, 0.0);
  EXPECT_EQ(contact::thornton_normal(kY, kR, kPy, 0.999 * d_p, dm).spring.force_N, 0.0);
  // the elastic energy returned from dm to d_p is the unloading curve's integral
  double back = 0;
  for (int k = 0; k < n; ++k) {
    const double d = d_p + (k + 0.5) * (dm - d_p) / n;
    back += contact::thornton_normal(kY, kR, kPy, d, dm).spring.force_N * (dm - d_p) / n;
  }
  EXPECT_NEAR(back, at.spring.energy_J, 1e-6 * back);
  // the plastic work depends on the largest overlap alone: unloading books none
  EXPECT_EQ(contact::thornton_normal(kY, kR, kPy, 0.5 * dm, dm).plastic_work_J, at.plastic_work_J);
}

// A driven bed with elastic-plastic contacts (p_y = 1.5 GPa, so most of its impacts yield):
// the plastic work has its own book, the books close as with Hertz (velocity Verlet's
// residual, within 2x of Hertz's and below 1e-3 of the dissipation), the events' plastic
// work adds up to the book, and the bed is bit-identical on one and two threads.
TEST(ThorntonNormal, DrivenBedBooksCloseOnAnyThreadCount) {
  StirredBedSettings plastic, elastic;
  for (InteractionSettings* i : {&plastic.ball_ball, &plastic.ball_wall}) {
    i->normal_model = NormalModel::thornton;
    i->yield_pressure_Pa = kPy;
  }
  const test_beds::DrivenBedBooks one = test_beds::run_driven_bed(plastic, 1);
  const test_beds::DrivenBedBooks hertz = test_beds::run_driven_bed(elastic, 1);
  std::printf("  residual / dissipated: thornton %.3g, hertz %.3g; plastic %.4g J\n", one.residual_relative,
              hertz.residual_relative, one.dissipation.plastic_J);
  EXPECT_LT(one.residual_relative, 1e-3);
  EXPECT_LT(one.residual_relative, 2.0 * hertz.residual_relative + 1e-6);
  EXPECT_GT(one.dissipation.plastic_J, 0.0);
  EXPECT_EQ(hertz.dissipation.plastic_J, 0.0);
  EXPECT_NEAR(one.events_plastic_J, one.dissipation.plastic_J, 1e-9 * one.dissipation.plastic_J);
  EXPECT_EQ(test_beds::run_driven_bed(plastic, 2).hash, one.hash);
}

// Coated media (contact_model.hpp coating_*): the limit is Tabor's from the coating's
// hardness, and the thinnest layer is the depth of the largest shear stress under a Hertz
// contact, found here from the closed-form stresses on the axis (Johnson, Contact Mechanics
// eq. 3.45, nu = 0.3): sigma_z / p0 = -1 / (1 + z^2/a^2), sigma_r / p0 = -(1 + nu) (1 -
// (z/a) atan(a/z)) + 1 / (2 (1 + z^2/a^2)); tau = |sigma_z - sigma_r| / 2, largest at
// z = 0.48 a where it is 0.31 p0.
TEST(CoatedMedia, TaborLimitAndTheLayerThatHoldsTheLargestShear) {
  EXPECT_NEAR(contact::coating_yield_pressure_Pa(1.2e9), 0.64e9, 1e-6);
  const double nu = 0.3;
  double best_z = 0, best_tau = 0;
  for (int k = 1; k <= 200000; ++k) {
    const double z = 2.0 * k / 200000.0;  // z / a
    const double sz = -1.0 / (1.0 + z * z);
    const double sr = -(1.0 + nu) * (1.0 - z * std::atan(1.0 / z)) + 0.5 / (1.0 + z * z);
    const double tau = 0.5 * std::abs(sz - sr);
    if (tau > best_tau) best_tau = tau, best_z = z;
  }
  EXPECT_NEAR(best_z, 0.48, 0.005);
  EXPECT_NEAR(best_tau, 0.31, 0.005);
  // the layer: 0.48 a_y, with a_y where Hertz's centre pressure 2 Y* a / (pi R*) reaches p_y
  const double py = contact::coating_yield_pressure_Pa(1.2e9);
  const double a_y = std::numbers::pi * py * kR / (2.0 * kY);
  EXPECT_NEAR(2.0 * kY * a_y / (std::numbers::pi * kR), py, 1e-9 * py);
  EXPECT_NEAR(contact::coating_min_thickness_m(kY, kR, py), best_z * a_y, 0.01 * a_y);
  // a_y is sqrt(R* d_y), d_y the spring's own yield overlap
  EXPECT_NEAR(a_y, std::sqrt(kR * contact::yield_overlap_m(kY, kR, py)), 1e-12 * a_y);
}

// A thornton pair needs its limiting pressure.
TEST(ThorntonNormal, YieldPressureIsRequired) {
  SceneSettings s;
  s.materials.ball_ball[0].interaction.normal_model = NormalModel::thornton;
  auto made = Simulation::create(s);
  ASSERT_FALSE(static_cast<bool>(made));
  EXPECT_NE(made.error().find("yield_pressure_Pa must be > 0"), std::string::npos) << made.error();
}

// JKR cohesion in a driven bed (gamma large enough that the 9.5 mm balls stick at the
// bed's slow contacts): contacts snap off with the energy their branch holds, booked as
// cohesion; the books close as with Hertz alone and the bits are the same on two threads.
TEST(JkrCohesion, DrivenBedBooksCloseOnAnyThreadCount) {
  StirredBedSettings sticky, elastic;
  for (InteractionSettings* i : {&sticky.ball_ball, &sticky.ball_wall}) {
    i->cohesion = Cohesion::jkr;
    i->surface_energy_J_m2 = 2.0;
  }
  const test_beds::DrivenBedBooks one = test_beds::run_driven_bed(sticky, 1);
  const test_beds::DrivenBedBooks hertz = test_beds::run_driven_bed(elastic, 1);
  std::printf("  residual / dissipated: jkr %.3g, hertz %.3g; cohesion %.4g J\n", one.residual_relative,
              hertz.residual_relative, one.dissipation.cohesion_J);
  EXPECT_LT(one.residual_relative, 1e-3);
  EXPECT_LT(one.residual_relative, 2.0 * hertz.residual_relative + 1e-6);
  EXPECT_GT(one.dissipation.cohesion_J, 0.0);
  EXPECT_EQ(hertz.dissipation.cohesion_J, 0.0);
  EXPECT_EQ(test_beds::run_driven_bed(sticky, 2).hash, one.hash);
}

// The JKR branch solved from a contact's last root (the engine's warm start), from below
// or above, agrees with the cold start and satisfies its defining equations: the overlap
// d = a^2/R* - sqrt(2 pi gamma a / Y*) and the force 4 Y* a^3 / (3 R*) - sqrt(8 pi gamma Y* a^3),
// to 1e-12 of the pull-off force, on the whole branch from the snap-off point up. Within
// 1e-3 |d_c| of the snap-off point the root is nearly double (d'(a) = 0 there: a rounding
// of d by 1e-16 moves a by ~1e-8), and the warm and cold starts agree to 1e-6 F_c.
TEST(JkrCohesion, WarmStartSolvesTheBranchAsTheColdStart) {
  const double Y = 1.1e11, R = 12.5e-6, gamma = 1e-2;  // two 50 um zirconia beads
  const contact::JkrConstants k = contact::jkr_constants(Y, R, gamma);
  const double dc = k.snap_overlap_m;
  int checked = 0;
  for (double t = 0.0; t <= 1.0; t += 1.0 / 256.0) {
    const double d = dc + (40.0 * -dc - dc) * t * t;  // dense near the snap point
    const contact::NormalSpring cold = contact::jkr_normal(Y, R, gamma, d);
    const double a = cold.contact_radius_m;
    EXPECT_NEAR(a * a / R - std::sqrt(2.0 * std::numbers::pi * gamma * a / Y), d, 1e-9 * std::abs(dc)) << d;
    EXPECT_NEAR(4.0 * Y * a * a * a / (3.0 * R) - std::sqrt(8.0 * std::numbers::pi * gamma * Y * a * a * a), cold.force_N,
                1e-12 * k.pull_off_N)
        << d;
    const bool near_snap = d - dc < 1e-3 * -dc;
    for (double start : {0.97, 0.999, 1.001, 1.05}) {
      double root = std::sqrt(a) * start;
      if (root < k.root_min) continue;
      const contact::NormalSpring warm = contact::jkr_normal(k, d, root);
      EXPECT_NEAR(warm.force_N, cold.force_N, (near_snap ? 1e-6 : 1e-12) * k.pull_off_N) << d << " from " << start;
      EXPECT_NEAR(warm.energy_J, cold.energy_J, 1e-12 * std::max(std::abs(cold.energy_J), k.pull_off_N * -dc))
          << d << " from " << start;
      EXPECT_NEAR(root, std::sqrt(a), (near_snap ? 1e-6 : 1e-12) * std::sqrt(a));
      ++checked;
    }
  }
  EXPECT_GT(checked, 900);
}
