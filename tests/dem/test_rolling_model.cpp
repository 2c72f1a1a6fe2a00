// The two rolling-friction forms (SimulationSettings::rolling_model) against closed forms:
// a ball rolling on a plane stops where a constant rolling torque says it must (the wall
// form, the same in both models), and two balls turning together feel no rolling torque
// in the relative form while the own form slows each at mu_r F_n R / I.
#include <gtest/gtest.h>

#include <cmath>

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

}  // namespace

// Rolling without slip at v0 on a plane, a constant torque mu_r m g R against the roll:
// (I/R + m R) a = -mu_r m g R, so a = -(5/7) mu_r g and the ball stops after v0^2 / (2|a|).
TEST(RollingModel, BallRollingOnAPlaneStopsWherePredicted) {
  for (const RollingModel model : {RollingModel::own, RollingModel::relative}) {
    const double mu_r = 0.05, v0 = 0.1;
    Simulation sim = scene(model, {0.5, 0.5, mu_r}, {0.5, 0.5, mu_r});
    BallSettings b;
    b.position_m = {0, 0, kR};
    b.velocity_m_per_s = {v0, 0, 0};
    b.angular_velocity_rad_s = {0, v0 / kR, 0};
    b.radius_m = kR;
    ASSERT_TRUE(sim.add_ball(b).ok());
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
    BallSettings b;
    b.radius_m = kR;
    b.angular_velocity_rad_s = {0, 0, w0};
    b.position_m = {0, 0, kR};
    ASSERT_TRUE(sim.add_ball(b).ok());
    b.position_m = {0, 0, 3 * kR};
    ASSERT_TRUE(sim.add_ball(b).ok());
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
