// Settings are validated once, at construction; errors name the field.
#include <gtest/gtest.h>

#include "milltwin/dem/simulation.hpp"

using namespace milltwin::dem;

TEST(Settings, DefaultsAreValid) {
  auto sim = Simulation::create(SceneSettings{});
  ASSERT_TRUE(sim.ok()) << sim.error();
}

TEST(Settings, ErrorsNameTheField) {
  SceneSettings s;
  s.simulation.time_step_s = 0;
  auto a = Simulation::create(s);
  ASSERT_FALSE(a.ok());
  EXPECT_EQ(a.error(), "simulation.time_step_s must be > 0");

  s = SceneSettings{};
  s.materials.ball_wall[0].interaction.restitution = 1.5;
  auto b = Simulation::create(s);
  ASSERT_FALSE(b.ok());
  EXPECT_EQ(b.error(), "interactions.ball_wall[0].restitution must be in (0, 1]");

  s = SceneSettings{};
  s.materials.materials[0].poisson_ratio = 0.7;
  auto c = Simulation::create(s);
  ASSERT_FALSE(c.ok());
  EXPECT_EQ(c.error(), "materials[0].poisson_ratio must be in (-1, 0.5)");

  s = SceneSettings{};
  s.materials.ball_ball.push_back(InteractionRow{});
  auto d = Simulation::create(s);
  ASSERT_FALSE(d.ok());
  EXPECT_NE(d.error().find("interactions.ball_ball[1]"), std::string::npos);
}

TEST(Settings, BallsAndBodiesAreChecked) {
  auto sim = std::move(Simulation::create(SceneSettings{})).value();
  BallSettings b;
  b.radius_m = -1;
  auto r = sim.add_ball(b);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error(), "balls[0].radius_m must be > 0");
  b.radius_m = 1e-3;
  b.material = 3;
  EXPECT_FALSE(sim.add_ball(b).ok());

  BodySettings body;
  body.motion = BodyMotion::responsive;
  auto e = sim.add_body(body);
  ASSERT_FALSE(e.ok());
  EXPECT_EQ(e.error(), "bodies[0].inertia_kg_m2 must be > 0");
  body.inertia_kg_m2 = 1e-3;
  body.primitives = {Primitive::plane({0, 0, 0}, {1, 0, 0})};
  auto f = sim.add_body(body);
  ASSERT_FALSE(f.ok());
  EXPECT_EQ(f.error(), "bodies[0].primitives[0].direction of a plane on a moving body must be along the body's axis");
}

TEST(Settings, MissingInteractionRowIsReported) {
  SceneSettings s;
  s.materials.materials.push_back(MaterialSettings{"glass", 2500, 63e9, 26e9, 0.2});
  auto sim = std::move(Simulation::create(s)).value();
  BallSettings b;
  b.material = 1;
  auto r = sim.add_ball(b);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find("interactions.ball_ball has no row"), std::string::npos);
}

TEST(Settings, NoBallsAfterTheFirstStep) {
  auto sim = std::move(Simulation::create(SceneSettings{})).value();
  ASSERT_TRUE(sim.add_ball(BallSettings{}).ok());
  sim.step();
  EXPECT_FALSE(sim.add_ball(BallSettings{}).ok());
}
