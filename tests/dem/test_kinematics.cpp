// Prescribed kinematics (BodyMotion::prescribed) against closed forms: a planetary vial
// (a spin carried by a sun wheel), a shaker-like periodic 3-D path, and a ball riding an
// oscillating floor.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numbers>

#include "milltwin/dem/dem.hpp"

using namespace milltwin::dem;

namespace {

Simulation make_sim(const BodySettings& body, bool with_ball_far_away = true, double dt = 1e-6) {
  SceneSettings scene;
  scene.simulation.gravity_m_per_s2 = {0, 0, -9.81};
  scene.simulation.time_step_s = dt;
  scene.materials.ball_ball = {InteractionRow{0, 0, {0.6, 0.3, 0.05}}};
  scene.materials.ball_wall = {InteractionRow{0, 0, {0.6, 0.3, 0.05}}};
  Simulation sim = Simulation::create(scene).value();
  EXPECT_TRUE(static_cast<bool>(sim.add_body(body)));
  if (with_ball_far_away) {
    BallSettings b;
    b.position_m = {5, 5, 5};
    EXPECT_TRUE(static_cast<bool>(sim.add_ball(b)));
  }
  return sim;
}

BodySettings vial_at(const Vec3& centre) {
  BodySettings v;
  v.name = "vial";
  v.motion = BodyMotion::prescribed;
  v.primitives = {Primitive::cylinder_inside(centre, {0, 0, 1}, 0.0257, 0.04),
                  Primitive::disk(centre, {0, 0, 1}, 0.0257)};
  return v;
}

}  // namespace

// A planetary vial: centre at R_c from the sun axis, turned by the wheel at W_c and about its
// own axis at W_s relative to the wheel. A point at r0 from the vial's axis is at
// c(t) + r0 (cos (W_c + W_s) t, sin (W_c + W_s) t) with c(t) = R_c (cos W_c t, sin W_c t).
TEST(Kinematics, PlanetaryVialIsASpinCarriedByTheSunWheel) {
  const double Rc = 0.125, Wc = 300.0 * 2 * std::numbers::pi / 60, Ws = -2.0 * Wc, r0 = 0.02, z0 = 0.01;
  BodySettings v = vial_at({Rc, 0, 0});
  v.prescribed.spin_point_m = {Rc, 0, 0};
  v.prescribed.spin_speed_rad_s = Ws;
  v.prescribed.carrier_speed_rad_s = Wc;
  Simulation sim = make_sim(v);
  sim.run_steps(12345);
  const double t = sim.time_s(), a = (Wc + Ws) * t;
  const Vec3 expect{Rc * std::cos(Wc * t) + r0 * std::cos(a), Rc * std::sin(Wc * t) + r0 * std::sin(a), z0};
  const Vec3 got = sim.body_point_m(0, {Rc + r0, 0, z0});
  EXPECT_LT(norm(got - expect), 1e-12);
  const Vec3 vexp{-Rc * Wc * std::sin(Wc * t) - r0 * (Wc + Ws) * std::sin(a),
                  Rc * Wc * std::cos(Wc * t) + r0 * (Wc + Ws) * std::cos(a), 0};
  EXPECT_LT(norm(sim.body_velocity_at_m_per_s(0, expect) - vexp), 1e-9 * norm(vexp));
}

// A shaker clamp's figure-eight: x = A sin wt, y = B sin 2wt, z = C (cos wt - 1).
TEST(Kinematics, PeriodicThreeDimensionalPath) {
  const double A = 0.02, B = 0.01, C = 0.005, w = 1054.0 * 2 * std::numbers::pi / 60;
  BodySettings v = vial_at({0, 0, 0});
  v.prescribed.path_frequency_rad_s = w;
  v.prescribed.path_sin_m = {{A, 0, 0}, {0, B, 0}};
  v.prescribed.path_cos_m = {{0, 0, C}};
  Simulation sim = make_sim(v);
  sim.run_steps(4321);
  const double t = sim.time_s();
  const Vec3 q{0.01, -0.02, 0.03};
  const Vec3 expect = q + Vec3{A * std::sin(w * t), B * std::sin(2 * w * t), C * (std::cos(w * t) - 1)};
  EXPECT_LT(norm(sim.body_point_m(0, q) - expect), 1e-12);
  const Vec3 vexp{A * w * std::cos(w * t), 2 * B * w * std::cos(2 * w * t), -C * w * std::sin(w * t)};
  EXPECT_LT(norm(sim.body_velocity_at_m_per_s(0, expect) - vexp), 1e-9 * norm(vexp));
}

// A ball resting on a floor that moves as z = A (cos wt - 1), its acceleration below g:
// the ball rides it (height r above the floor to within the micrometre of Hertz
// deformation and contact ringing), and the books close.
TEST(Kinematics, BallRidesAnOscillatingFloor) {
  const double A = 1e-3, w = 2 * std::numbers::pi * 10.0, r = 4.75e-3;  // A w^2 = 3.9 m/s^2 < g
  BodySettings floor;
  floor.name = "floor";
  floor.motion = BodyMotion::prescribed;
  floor.primitives = {Primitive::disk({0, 0, 0}, {0, 0, 1}, 0.05)};
  floor.prescribed.path_frequency_rad_s = w;
  floor.prescribed.path_cos_m = {{0, 0, A}};
  Simulation sim = make_sim(floor, false);
  BallSettings b;
  b.position_m = {0, 0, r};
  ASSERT_TRUE(static_cast<bool>(sim.add_ball(b)));
  const EnergyState e0 = sim.energy();
  double worst = 0;
  for (int k = 0; k < 100; ++k) {  // one period, 1 ms apart
    sim.run_steps(1000);
    const double zf = A * (std::cos(w * sim.time_s()) - 1);
    worst = std::max(worst, std::abs(sim.position_m(0).z - (zf + r)));
  }
  EXPECT_LT(worst, 1e-6);
  const EnergyState e1 = sim.energy();
  const double work = sim.body_account(0).work_on_balls_J;
  const double residual = work - (e1.mechanical_J() - e0.mechanical_J()) - sim.dissipation().total_J();
  // the floor's work swings by m g A ~ 3e-5 J over the period
  EXPECT_LT(std::abs(residual), 1e-9);
}

TEST(Kinematics, PrescribedBodiesNeedBoundedWalls) {
  BodySettings v;
  v.motion = BodyMotion::prescribed;
  v.primitives = {Primitive::plane({0, 0, 0}, {0, 0, 1})};
  SceneSettings scene;
  Simulation sim = Simulation::create(scene).value();
  auto r = sim.add_body(v);
  ASSERT_FALSE(static_cast<bool>(r));
  EXPECT_NE(r.error().find("bounded"), std::string::npos);
}

// Balls in a vial shaken along a figure-eight and turned as a planetary vial at once: the
// books close (work of the vial = change of mechanical energy + dissipation) within the
// issue's 1 %, and what is left is the Hertz spring's discretisation error: it falls as
// dt^2 (1.4e-3 of the dissipation at 1 us, 9e-5 at 0.25 us), not a missing term.
TEST(Kinematics, ShakenPlanetaryVialBooksClose) {
  auto residual_over_dissipation = [](double dt) {
    const double w = 1054.0 * 2 * std::numbers::pi / 60;
    BodySettings v;
    v.name = "vial";
    v.motion = BodyMotion::prescribed;
    v.primitives = {Primitive::cylinder_inside({0.05, 0, 0}, {0, 0, 1}, 0.0257, 0.04),
                    Primitive::disk({0.05, 0, 0}, {0, 0, 1}, 0.0257), Primitive::disk({0.05, 0, 0.04}, {0, 0, -1}, 0.0257)};
    v.prescribed.path_frequency_rad_s = w;
    v.prescribed.path_sin_m = {{0.01, 0, 0}, {0, 0.005, 0}};
    v.prescribed.spin_point_m = {0.05, 0, 0};
    v.prescribed.spin_speed_rad_s = -60.0;
    v.prescribed.carrier_speed_rad_s = 30.0;
    Simulation sim = make_sim(v, false, dt);
    for (int k = 0; k < 8; ++k) {
      BallSettings b;
      const double a = 2 * std::numbers::pi * k / 8;
      b.position_m = {0.05 + 0.012 * std::cos(a), 0.012 * std::sin(a), 0.006 + 0.011 * (k % 2)};
      EXPECT_TRUE(static_cast<bool>(sim.add_ball(b)));
    }
    const EnergyState e0 = sim.energy();
    sim.run_for(0.05);
    const EnergyState e1 = sim.energy();
    const double diss = sim.dissipation().total_J();
    EXPECT_GT(diss, 0.0);
    EXPECT_GT(sim.event_statistics().event_count(), 10);
    return std::abs(sim.body_account(0).work_on_balls_J - (e1.mechanical_J() - e0.mechanical_J()) - diss) / diss;
  };
  const double at_1us = residual_over_dissipation(1e-6);
  EXPECT_LT(at_1us, 0.01);
  EXPECT_LT(residual_over_dissipation(0.25e-6), at_1us / 10.0);
}

// A responsive rotor whose axis has lateral play, released off-centre with no balls: the
// axis rings down as the damped oscillator m u'' + c u' + k u = 0,
// u(t) = u0 e^{-z w0 t} (cos wd t + z / sqrt(1 - z^2) sin wd t), while the rotor spins up.
TEST(Kinematics, LateralPlayRingsDownAsADampedOscillator) {
  const double k = 1e5, m = 1.0, c = 20.0, u0 = 1e-4;
  BodySettings rotor;
  rotor.name = "impeller";
  rotor.motion = BodyMotion::responsive;
  rotor.axis = {0, 0, 1};
  rotor.inertia_kg_m2 = 2e-3;
  rotor.primitives = {Primitive::capsule({-0.02, 0, 0.01}, {0.02, 0, 0.01}, 0.004)};
  rotor.lateral_stiffness_N_per_m = k;
  rotor.lateral_damping_N_s_per_m = c;
  rotor.lateral_mass_kg = m;
  rotor.lateral_offset_m = {u0, 0, 0.5};  // the part along the axis is dropped
  Simulation sim = make_sim(rotor);
  const double w0 = std::sqrt(k / m), z = c / (2 * std::sqrt(k * m)), wd = w0 * std::sqrt(1 - z * z);
  double worst = 0;
  for (int s = 0; s < 40; ++s) {  // 20 ms, about a period (2 pi / w0 = 20 ms), every 0.5 ms
    sim.run_steps(500);
    const double t = sim.time_s();
    const double u = u0 * std::exp(-z * w0 * t) * (std::cos(wd * t) + z / std::sqrt(1 - z * z) * std::sin(wd * t));
    const Vec3 axis_now = sim.body_point_m(0, {0, 0, 0});
    worst = std::max(worst, std::abs(axis_now.x - u) + std::abs(axis_now.y) + std::abs(axis_now.z));
  }
  EXPECT_LT(worst, 1e-4 * u0);
  EXPECT_GT(sim.body_speed_rad_s(0), 10.0);  // the torque law keeps turning it meanwhile
}

// A free clearance with a hard stop (the shaft in the lid's opening): released pressed
// into the stop, the axis leaves it, crosses the clearance at constant speed (no force
// within the play), and rebounds from the far edge as a linear spring–dashpot does: the
// contact lasts pi / wd and the speed comes back times e = exp(-z pi / sqrt(1 - z^2)).
TEST(Kinematics, FreeClearanceCrossesFreelyAndReboundsFromTheStop) {
  const double m = 0.5, k = 1e6, cl = 1e-3, d0 = 1e-4, z = 0.16;
  BodySettings rotor;
  rotor.name = "impeller";
  rotor.motion = BodyMotion::responsive;
  rotor.axis = {0, 0, 1};
  rotor.inertia_kg_m2 = 2e-3;
  rotor.primitives = {Primitive::capsule({-0.02, 0, 0.01}, {0.02, 0, 0.01}, 0.004)};
  rotor.lateral_mass_kg = m;
  rotor.lateral_clearance_m = cl;
  rotor.lateral_stop_stiffness_N_per_m = k;
  rotor.lateral_stop_damping_N_s_per_m = 2 * z * std::sqrt(k * m);
  rotor.lateral_offset_m = {cl + d0, 0, 0};
  Simulation sim = make_sim(rotor);
  const double h = 1e-6;
  auto offset = [&] { return sim.body_point_m(0, {0, 0, 0}); };
  // Steps until the axis crosses |u| = cl in the given sense; returns the crossing time
  // (interpolated within the step).
  auto until = [&](bool inside) {
    double r0 = norm(offset()), t0 = sim.time_s();
    for (int i = 0; i < 2000000; ++i) {
      sim.run_steps(1);
      const double r1 = norm(offset()), t1 = sim.time_s();
      if ((r1 < cl) == inside) return t0 + (t1 - t0) * (cl - r0) / (r1 - r0);
      r0 = r1, t0 = t1;
    }
    ADD_FAILURE() << "the axis never crossed the clearance";
    return 0.0;
  };
  // Velocity in free flight from two positions 1000 steps apart, with the straightness of
  // the path between them (the midpoint on the chord).
  auto free_velocity = [&] {
    sim.run_steps(100);
    const Vec3 a = offset();
    sim.run_steps(500);
    const Vec3 mid = offset();
    sim.run_steps(500);
    const Vec3 b = offset();
    EXPECT_LT(norm(mid - (a + b) * 0.5), 1e-12) << "the axis is pushed within the play";
    EXPECT_LT(norm(b), cl);
    return (b - a) * (1.0 / (1000 * h));
  };
  until(true);  // leaves the stop it was pressed into
  const Vec3 v1 = free_velocity();
  ASSERT_LT(v1.x, 0);
  const double t_in = until(false), t_out = until(true);
  const Vec3 v2 = free_velocity();
  const double w0 = std::sqrt(k / m), wd = w0 * std::sqrt(1 - z * z);
  const double e = std::exp(-z * std::numbers::pi / std::sqrt(1 - z * z));
  EXPECT_NEAR(-v2.x / v1.x, e, 1e-4 * e);
  EXPECT_NEAR(t_out - t_in, std::numbers::pi / wd, 2 * h);
  EXPECT_LT(std::abs(v2.y) + std::abs(v2.z), 1e-9 * std::abs(v2.x));
  std::printf("free flight %.6g m/s, rebound %.6g m/s: ratio %.8f (e %.8f); stop contact %.6g s (pi/wd %.6g s)\n",
              -v1.x, v2.x, -v2.x / v1.x, e, t_out - t_in, std::numbers::pi / wd);
}

// The rotor's lateral play is validated: stiffness without a moving mass is refused.
TEST(Kinematics, LateralPlayNeedsAMass) {
  BodySettings rotor;
  rotor.motion = BodyMotion::responsive;
  rotor.inertia_kg_m2 = 1e-3;
  rotor.lateral_stiffness_N_per_m = 1e5;
  rotor.primitives = {Primitive::sphere({0, 0, 0}, 0.01)};
  Simulation sim = Simulation::create(SceneSettings{}).value();
  auto r = sim.add_body(rotor);
  ASSERT_FALSE(static_cast<bool>(r));
  EXPECT_NE(r.error().find("lateral_mass_kg"), std::string::npos);
}
