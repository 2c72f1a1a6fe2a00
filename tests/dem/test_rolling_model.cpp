// The two rolling-friction forms (SimulationSettings::rolling_model) against closed forms:
// a ball rolling on a plane stops where a constant rolling torque says it must (the wall
// form, the same in both models), and two balls turning together feel no rolling torque
// in the relative form while the own form slows each at mu_r F_n R / I.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>

#include "driven_bed.hpp"
#include "milltwin/dem/scenes.hpp"
#include "milltwin/dem/simulation.hpp"

using namespace milltwin::dem;

namespace {

constexpr double kG = 9.81, kR = 4.75e-3;

Simulation scene(RollingModel model, InteractionSettings bb, InteractionSettings bw) {
  SceneSettings s;
  s.simulation.rolling_model = model;
  s.simulation.threads = 1;
  s.materials.ball_ball = {InteractionRow{0, 0, bb}};
  s.materials.ball_wall = {InteractionRow{0, 0, bw}};
  auto sim = std::move(Simulation::create(s)).value();
  BodySettings floor;
  floor.name = "floor";
  floor.primitives = {Primitive::plane({0, 0, 0}, {0, 0, 1})};
  EXPECT_TRUE(sim.add_body(floor).ok());
  return sim;
}

// A ball on the floor rolling without slip at v0 along +x.
void add_rolling_ball(Simulation& sim, double v0) {
  BallSettings b;
  b.position_m = {0, 0, kR};
  b.velocity_m_per_s = {v0, 0, 0};
  b.angular_velocity_rad_s = {0, v0 / kR, 0};
  b.radius_m = kR;
  ASSERT_TRUE(sim.add_ball(b).ok());
}

// Two balls stacked on the floor (one resting on the other), both spinning at w0 about the
// vertical line of their centres.
void add_spinning_stack(Simulation& sim, double w0) {
  BallSettings b;
  b.radius_m = kR;
  b.angular_velocity_rad_s = {0, 0, w0};
  b.position_m = {0, 0, kR};
  ASSERT_TRUE(sim.add_ball(b).ok());
  b.position_m = {0, 0, 3 * kR};
  ASSERT_TRUE(sim.add_ball(b).ok());
}

}  // namespace

// Rolling without slip at v0 on a plane, a constant torque mu_r m g R against the roll:
// (I/R + m R) a = -mu_r m g R, so a = -(5/7) mu_r g and the ball stops after v0^2 / (2|a|).
TEST(RollingModel, BallRollingOnAPlaneStopsWherePredicted) {
  for (const RollingModel model : {RollingModel::own, RollingModel::relative}) {
    const double mu_r = 0.05, v0 = 0.1;
    Simulation sim = scene(model, {0.5, 0.5, mu_r}, {0.5, 0.5, mu_r});
    add_rolling_ball(sim, v0);
    const double a = 5.0 / 7.0 * mu_r * kG;
    const double stop_s = v0 / a, distance_m = v0 * v0 / (2 * a);
    sim.run_for(0.5 * stop_s);
    // halfway in time: v = v0/2, x = 3/4 of the distance
    EXPECT_NEAR(sim.velocity_m_per_s(0).x, 0.5 * v0, 0.01 * v0);
    EXPECT_NEAR(sim.position_m(0).x, 0.75 * distance_m, 0.01 * distance_m);
    sim.run_for(0.7 * stop_s);
    EXPECT_NEAR(sim.position_m(0).x, distance_m, 0.01 * distance_m);
    EXPECT_LT(std::abs(sim.velocity_m_per_s(0).x), 1e-3 * v0);
  }
}

// A ball resting on another that rests on a plane, both spinning about the vertical line
// of their centres at the same rate: no slip anywhere, no rolling friction on the floor
// (mu_r = 0 there), so only the balls' mutual rolling torque can act. Relative form: none,
// the spins stay exactly. Own form: each ball is slowed by mu_r F_n R_i, F_n = m g (the top
// ball's weight): dw/dt = -mu_r m g R / (2/5 m R^2) = -2.5 mu_r g / R.
TEST(RollingModel, TwoBallsTurningTogetherFeelNoRelativeRollingTorque) {
  const double mu_r = 0.05, w0 = 40.0;
  for (const RollingModel model : {RollingModel::relative, RollingModel::own}) {
    Simulation sim = scene(model, {0.3, 0.3, mu_r}, {0.3, 0.3, 0.0});
    add_spinning_stack(sim, w0);
    sim.run_for(0.02);  // the normal oscillation dies out (e = 0.3)
    const double w1_top = sim.angular_velocity_rad_s(1).z, w1_bottom = sim.angular_velocity_rad_s(0).z;
    sim.run_for(0.04);
    const double w2_top = sim.angular_velocity_rad_s(1).z, w2_bottom = sim.angular_velocity_rad_s(0).z;
    if (model == RollingModel::relative) {
      EXPECT_EQ(w2_top, w0);
      EXPECT_EQ(w2_bottom, w0);
    } else {
      const double expected = 2.5 * mu_r * kG / kR * 0.04;  // rad/s lost over the 40 ms
      EXPECT_NEAR(w1_top - w2_top, expected, 0.02 * expected);
      EXPECT_NEAR(w1_bottom - w2_bottom, expected, 0.02 * expected);
    }
    EXPECT_NEAR(sim.position_m(1).x, 0.0, 1e-12);  // still stacked
  }
}

// epsd (Ai et al. 2011 type C): two balls turning together do not roll on each other, so
// their rolling spring never winds up: no torque, the spins stay exactly (as relative).
TEST(RollingModel, EpsdTwoBallsTurningTogetherFeelNoTorque) {
  const double mu_r = 0.05, w0 = 40.0;
  Simulation sim = scene(RollingModel::epsd, {0.3, 0.3, mu_r}, {0.3, 0.3, 0.0});
  add_spinning_stack(sim, w0);
  sim.run_for(0.06);
  EXPECT_EQ(sim.angular_velocity_rad_s(1).z, w0);
  EXPECT_EQ(sim.angular_velocity_rad_s(0).z, w0);
  EXPECT_EQ(sim.energy().elastic_rolling_J, 0.0);
}

// epsd on a plane: the spring reaches its cap mu_r R F_n at once and holds it while the
// ball rolls, so the ball stops where the constant torque's closed form says (0.5 %), and
// then stays: its spring holds it at rest instead of flipping sign about w = 0.
TEST(RollingModel, EpsdBallRollingOnAPlaneStopsAndStays) {
  const double mu_r = 0.05, v0 = 0.1;
  Simulation sim = scene(RollingModel::epsd, {0.5, 0.5, mu_r}, {0.5, 0.5, mu_r});
  add_rolling_ball(sim, v0);
  const double a = 5.0 / 7.0 * mu_r * kG;
  const double stop_s = v0 / a, distance_m = v0 * v0 / (2 * a);
  sim.run_for(0.5 * stop_s);
  EXPECT_NEAR(sim.velocity_m_per_s(0).x, 0.5 * v0, 0.005 * v0);
  sim.run_for(0.7 * stop_s);
  EXPECT_NEAR(sim.position_m(0).x, distance_m, 0.005 * distance_m);
  double w_max = 0;
  for (int k = 0; k < 20000; ++k) {
    sim.step();
    w_max = std::max(w_max, norm(sim.angular_velocity_rad_s(0)));
  }
  EXPECT_LT(w_max, 1e-4 * v0 / kR);
  EXPECT_GT(sim.energy().elastic_rolling_J, 0.0);  // the spring holds a little energy at rest
}

// A pair's own rolling model overrides the simulation's: the simulation says own, the ball
// pair says relative, so two balls turning together keep their spins exactly.
TEST(RollingModel, PairModelOverridesTheSimulations) {
  const double mu_r = 0.05, w0 = 40.0;
  InteractionSettings bb{0.3, 0.3, mu_r};
  bb.rolling_model = RollingModel::relative;
  Simulation sim = scene(RollingModel::own, bb, {0.3, 0.3, 0.0});
  add_spinning_stack(sim, w0);
  sim.run_for(0.03);
  EXPECT_EQ(sim.angular_velocity_rad_s(1).z, w0);
  EXPECT_EQ(sim.angular_velocity_rad_s(0).z, w0);
}

// The books with epsd in a driven bed: the work in equals the change of the mechanical
// energy (now with the rolling springs' energy) plus what was dissipated, as closely as
// with the constant-torque forms (the residual is velocity Verlet's on the Hertz springs,
// the same for every rolling model: within 2x of relative's, below 1e-3 of the
// dissipation), the rolling book positive, and the bed bit-identical on one and two threads.
TEST(RollingModel, EpsdBooksCloseInADrivenBedOnAnyThreadCount) {
  StirredBedSettings epsd, relative;
  for (StirredBedSettings* s : {&epsd, &relative})
    for (InteractionSettings* i : {&s->ball_ball, &s->ball_wall})
      i->rolling_model = s == &epsd ? RollingModel::epsd : RollingModel::relative;
  const test_beds::DrivenBedBooks one = test_beds::run_driven_bed(epsd, 1);
  const test_beds::DrivenBedBooks cdt = test_beds::run_driven_bed(relative, 1);
  std::printf("  relative residual / dissipated: epsd %.3g, relative %.3g\n", one.residual_relative,
              cdt.residual_relative);
  EXPECT_LT(one.residual_relative, 1e-3);
  EXPECT_LT(one.residual_relative, 2.0 * cdt.residual_relative + 1e-6);
  EXPECT_GT(one.dissipation.rolling_J, 0.0);
  EXPECT_GT(one.elastic_rolling_J, 0.0);
  EXPECT_EQ(test_beds::run_driven_bed(epsd, 2).hash, one.hash);
}
