// The hopper's engine parts: the frustum primitive (closest point, a ball resting on it,
// an elastic bounce), the loudspeaker's sines of a prescribed motion, and the discharge
// plane's energy books.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "milltwin/dem/contact_model.hpp"
#include "milltwin/dem/geometry.hpp"
#include "milltwin/dem/simulation.hpp"

using namespace milltwin::dem;

namespace {

// A 45-degree funnel: radius 10 mm at z = 0, 20 mm at z = 10 mm.
Primitive funnel() { return Primitive::frustum({0, 0, 0}, {0, 0, 1}, 0.01, 0.02, 0.01); }

SceneSettings soft_scene(double restitution, double mu_s, double mu_r, double dt) {
  SceneSettings s;
  s.simulation.time_step_s = dt;
  s.simulation.skin_m = 2e-4;
  MaterialSettings m;
  m.name = "soft steel";
  m.youngs_modulus_Pa = 2e8;
  m.shear_modulus_Pa = 8e7;
  s.materials.materials = {m};
  s.materials.ball_ball = {InteractionRow{0, 0, {restitution, mu_s, mu_r}}};
  s.materials.ball_wall = {InteractionRow{0, 0, {restitution, mu_s, mu_r}}};
  return s;
}

}  // namespace

TEST(Frustum, ClosestPointOnSlopeAndRims) {
  const Primitive f = funnel();
  const double s2 = std::sqrt(0.5);
  // a ball inside touching the slope at its middle (z = 5 mm, radius 15 mm): the normal is
  // the wall's outward normal (1, 0, -1)/sqrt 2
  const double r = 0.001, overlap = 1e-4;
  const Vec3 surf{0.015, 0, 0.005};
  const Vec3 n{s2, 0, -s2};
  const SurfaceContact c = surface_contact(f, surf - n * (r - overlap), r);
  ASSERT_TRUE(c.valid);
  EXPECT_NEAR(c.overlap_m, overlap, 1e-15);
  EXPECT_NEAR(norm(c.normal - n), 0.0, 1e-12);
  // from outside the shell (two-sided): the normal points back inwards
  const SurfaceContact o = surface_contact(f, surf + n * (r - overlap), r);
  EXPECT_NEAR(o.overlap_m, overlap, 1e-15);
  EXPECT_NEAR(norm(o.normal + n), 0.0, 1e-12);
  // below the narrow rim (an outlet's lip): the closest point is the rim
  const SurfaceContact lip = surface_contact(f, {0.0095, 0, -0.0008}, r);
  EXPECT_NEAR(lip.overlap_m, r - std::hypot(0.0005, 0.0008), 1e-15);
  EXPECT_NEAR(norm(lip.normal - Vec3{0.0005, 0, 0.0008} * (1.0 / std::hypot(0.0005, 0.0008))), 0.0, 1e-12);
  // on the axis: no point contact
  EXPECT_FALSE(surface_contact(f, {0, 0, 0.002}, r).valid);
  // the same rim joined to another wall (not an edge): no contact beyond it
  const Primitive joined = Primitive::frustum({0, 0, 0}, {0, 0, 1}, 0.01, 0.02, 0.01, false, true);
  EXPECT_FALSE(surface_contact(joined, {0.0095, 0, -0.0008}, r).valid);
  EXPECT_NEAR(surface_contact(joined, surf - n * (r - overlap), r).overlap_m, overlap, 1e-15);
  // the check of the settings
  BodySettings b;
  b.primitives = {Primitive::frustum({0, 0, 0}, {0, 0, 1}, 0.01, 0.02, 0.0)};
  const Status st = validate_body(b, "bodies[0]");
  ASSERT_FALSE(st);
  EXPECT_NE(st.error().find("bodies[0].primitives[0].length_m"), std::string::npos);
}

// A ball resting on the funnel's slope with gravity along the wall's normal (no
// tangential load): the Hertz overlap of the weight, (3 m g / (4 Y* sqrt(R)))^(2/3), and
// the normal of the slope, both to 1e-9.
TEST(Frustum, SphereRestingOnCone) {
  const double s2 = std::sqrt(0.5), r = 0.001, g = 9.81;
  const Vec3 n{s2, 0, -s2};
  SceneSettings s = soft_scene(0.3, 0.5, 0.0, 2e-6);
  s.simulation.gravity_m_per_s2 = n * g;
  auto sim = Simulation::create(s).value();
  BodySettings wall;
  wall.name = "hopper";
  wall.primitives = {funnel()};
  ASSERT_TRUE(sim.add_body(wall));
  const Vec3 surf{0.015, 0, 0.005};
  BallSettings b;
  b.radius_m = r;
  b.position_m = surf - n * r;
  ASSERT_TRUE(sim.add_ball(b));
  sim.run_for(0.2);  // ~2000 contact times: the damped oscillation is gone
  const MaterialSettings& m = s.materials.materials[0];
  const double Y = contact::effective_youngs_Pa(m, m);
  const double expected = std::pow(3.0 * sim.mass_kg(0) * g / (4.0 * Y * std::sqrt(r)), 2.0 / 3.0);
  const SurfaceContact c = surface_contact(funnel(), sim.position_m(0), r);
  ASSERT_TRUE(c.valid);
  EXPECT_NEAR(c.overlap_m / expected, 1.0, 1e-9);
  EXPECT_NEAR(norm(c.normal - n), 0.0, 1e-9);
  EXPECT_LT(norm(sim.velocity_m_per_s(0)), 1e-9);
}

// An oblique elastic bounce off the slope (restitution 1, no friction, no gravity): the
// kinetic energy after it is the energy before, the normal velocity reversed.
TEST(Frustum, ElasticBounceConservesEnergy) {
  const double s2 = std::sqrt(0.5), r = 0.001;
  const Vec3 n{s2, 0, -s2};
  SceneSettings s = soft_scene(1.0, 0.0, 0.0, 1e-7);
  s.simulation.gravity_m_per_s2 = {0, 0, 0};
  auto sim = Simulation::create(s).value();
  BodySettings wall;
  wall.primitives = {funnel()};
  ASSERT_TRUE(sim.add_body(wall));
  const Vec3 surf{0.015, 0.0, 0.005};
  const Vec3 tangent{0, 1, 0};
  const Vec3 v0 = n * 0.5 + tangent * 0.2;
  BallSettings b;
  b.radius_m = r;
  b.position_m = surf - n * (r + 1e-5) - v0 * 1e-5;
  b.velocity_m_per_s = v0;
  ASSERT_TRUE(sim.add_ball(b));
  const double ke0 = sim.energy().kinetic_translational_J;
  sim.run_for(2e-4);
  ASSERT_GT(sim.event_statistics().event_count() + sim.contact_count(), 0);
  EXPECT_EQ(sim.contact_count(), 0);  // it has left the wall
  const EnergyState e = sim.energy();
  EXPECT_NEAR((e.kinetic_translational_J + e.kinetic_rotational_J) / ke0, 1.0, 1e-6);
  // the contact normal turns a little as the ball slides round the cone: the reflection
  // holds to the turn's order, 1e-2
  const Vec3 v1 = sim.velocity_m_per_s(0);
  EXPECT_NEAR(dot(v1, n) / -0.5, 1.0, 1e-2);
  EXPECT_NEAR(sim.dissipation().total_J(), 0.0, 1e-12 * ke0);
}

// The loudspeaker: z(t) = A1 sin(2 pi f t) + A2 sin(2 pi f2 t), exactly.
TEST(PrescribedSines, VerticalVibration) {
  SceneSettings s = soft_scene(0.9, 0.3, 0.0, 1e-6);
  auto sim = Simulation::create(s).value();
  BodySettings body;
  body.motion = BodyMotion::prescribed;
  body.prescribed.sines = {{{0, 0, 0.31e-3}, 120.0, 0.0}, {{0, 0, 0.05e-3}, 7.0, 0.0}};
  body.primitives = {funnel()};
  ASSERT_TRUE(sim.add_body(body));
  BallSettings b;
  b.radius_m = 0.001;
  b.position_m = {0, 0, 0.05};
  ASSERT_TRUE(sim.add_ball(b));
  sim.run_steps(1234);
  const double t = sim.time_s(), w1 = 2 * std::numbers::pi * 120, w2 = 2 * std::numbers::pi * 7;
  const Vec3 p = sim.body_point_m(0, {0.01, 0, 0});
  EXPECT_NEAR(p.z, 0.31e-3 * std::sin(w1 * t) + 0.05e-3 * std::sin(w2 * t), 1e-15);
  const Vec3 v = sim.body_velocity_at_m_per_s(0, p);
  EXPECT_NEAR(v.z, 0.31e-3 * w1 * std::cos(w1 * t) + 0.05e-3 * w2 * std::cos(w2 * t), 1e-12);
  body.prescribed.sines[0].frequency_Hz = -1;
  EXPECT_FALSE(validate_body(body, "bodies[0]"));
}

// The ramped start: z(t) = e(t/T) (A1 sin(2 pi f t) + A2 sin(2 pi f2 t)) with
// e(s) = 10 s^3 - 15 s^4 + 6 s^5 up to T, the plain sines after; the velocity is its exact
// derivative: zero at t = 0, continuous at T.
TEST(PrescribedSines, RampedStartClosedForm) {
  PrescribedMotion m;
  m.sines = {{{0, 0, 0.31e-3}, 120.0, 0.0}, {{0, 0, 0.093e-3}, 130.0, 0.0}};
  m.sines_ramp_s = 5.0 / 120.0;
  const double T = m.sines_ramp_s, w1 = 2 * std::numbers::pi * 120, w2 = 2 * std::numbers::pi * 130;
  auto plain = [&](double t) { return 0.31e-3 * std::sin(w1 * t) + 0.093e-3 * std::sin(w2 * t); };
  auto plain_v = [&](double t) { return 0.31e-3 * w1 * std::cos(w1 * t) + 0.093e-3 * w2 * std::cos(w2 * t); };
  Vec3 v;
  EXPECT_EQ(sines_displacement_m(m, 0.0, &v).z, 0.0);
  EXPECT_EQ(v.z, 0.0);  // at rest at the start (without the ramp: 0.31 m/s)
  for (double t : {1e-4, 0.3 * T, 0.5 * T, 0.77 * T, 0.999 * T, T, 1.3 * T, 2.1 * T}) {
    const double s = std::min(1.0, t / T), e = s * s * s * (10 - 15 * s + 6 * s * s);
    const double de = t < T ? 30 * s * s * (1 - s) * (1 - s) / T : 0.0;
    EXPECT_NEAR(sines_displacement_m(m, t, &v).z, e * plain(t), 1e-18) << t;
    EXPECT_NEAR(v.z, e * plain_v(t) + de * plain(t), 1e-14) << t;
    // the velocity is the position's derivative (central difference, h = 1e-8 s)
    const double h = 1e-8;
    const double fd = (sines_displacement_m(m, t + h).z - sines_displacement_m(m, t - h).z) / (2 * h);
    EXPECT_NEAR(v.z, fd, 1e-7) << t;
  }
  // continuous at the ramp's end: both sides meet the plain sines
  Vec3 va, vb;
  const double za = sines_displacement_m(m, T - 1e-12, &va).z, zb = sines_displacement_m(m, T + 1e-12, &vb).z;
  // (the walls move < 0.5 m/s, so 1e-12 s either side is < 5e-13 m)
  EXPECT_NEAR(za, plain(T), 5e-13);
  EXPECT_NEAR(zb, plain(T), 5e-13);
  EXPECT_NEAR(va.z, plain_v(T), 1e-9);
  EXPECT_NEAR(vb.z, plain_v(T), 1e-9);
  // small at the start: the velocity grows as t^3
  sines_displacement_m(m, 1e-3, &v);
  EXPECT_LT(std::abs(v.z), 1e-3 * plain_v(0.0));

  // the body moves by it in a simulation
  SceneSettings sc = soft_scene(0.9, 0.3, 0.0, 1e-6);
  auto sim = Simulation::create(sc).value();
  BodySettings body;
  body.motion = BodyMotion::prescribed;
  body.prescribed = m;
  body.primitives = {funnel()};
  ASSERT_TRUE(sim.add_body(body));
  sim.run_steps(12345);
  const double t = sim.time_s();
  const Vec3 p = sim.body_point_m(0, {0.01, 0, 0});
  EXPECT_NEAR(p.z, sines_displacement_m(m, t, &v).z, 1e-18);
  EXPECT_NEAR(sim.body_velocity_at_m_per_s(0, p).z, v.z, 1e-15);
  body.prescribed.sines_ramp_s = -1;
  EXPECT_FALSE(validate_body(body, "bodies[0]"));
}

// A funnel discharging through a sink plane: every ball counted once, and
// mechanical energy now + what left + dissipated = mechanical energy at the start, to the
// engine's own residual (the Hertz springs' discretisation on the first impacts): the
// same scene with the plane out of reach closes its books to the same residual.
namespace {
struct Funnel {
  Simulation sim;
  int balls = 0;
  double e0 = 0;
};
Funnel funnel_scene(int threads, double sink_z, double v0_m_per_s = 0.0, const SinkSettings* sink = nullptr,
                    double ramp_s = -1) {
  SceneSettings s = soft_scene(0.6, 0.2, 0.01, 4e-6);
  s.simulation.threads = threads;
  s.simulation.min_parallel_items = threads > 1 ? 0 : 16384;
  Funnel f{Simulation::create(s).value()};
  BodySettings wall;
  wall.name = "hopper";
  if (ramp_s >= 0) {  // shaken: 60 Hz, 0.3 mm, ramped
    wall.motion = BodyMotion::prescribed;
    wall.prescribed.sines = {{{0, 0, 0.3e-3}, 60.0, 0.0}};
    wall.prescribed.sines_ramp_s = ramp_s;
  }
  wall.primitives = {Primitive::frustum({0, 0, 0}, {0, 0, 1}, 0.004, 0.01, 0.008),
                     Primitive::cylinder_inside({0, 0, 0.008}, {0, 0, 1}, 0.01, 0.03),
                     Primitive::cylinder_inside({0, 0, -0.004}, {0, 0, 1}, 0.004, 0.004)};
  EXPECT_TRUE(f.sim.add_body(wall));
  for (int k = 0; k < 6; ++k)
    for (int i = -3; i <= 3; ++i)
      for (int j = -3; j <= 3; ++j) {
        if (i * i + j * j > 10) continue;
        BallSettings b;
        b.radius_m = 0.001;
        b.position_m = {i * 0.0023 + 0.0001 * k, j * 0.0023, 0.012 + k * 0.0023};
        b.velocity_m_per_s = {0, 0, v0_m_per_s};
        EXPECT_TRUE(f.sim.add_ball(b));
        ++f.balls;
      }
  SinkSettings plane{{0, 0, sink_z}, {0, 0, 1}};
  EXPECT_TRUE(f.sim.set_sink(sink ? *sink : plane));
  f.e0 = f.sim.energy().mechanical_J();
  return f;
}
double residual(const Funnel& f) {
  const Simulation& sim = f.sim;
  return sim.energy().mechanical_J() + sim.sink_account().energy_J() + sim.dissipation().total_J() - sim.work_on_balls_J() - f.e0;
}
}  // namespace

TEST(Sink, DischargeBooksClose) {
  Funnel f = funnel_scene(1, -0.01), far = funnel_scene(1, -1.0);
  f.sim.run_for(0.25);
  far.sim.run_for(0.25);
  const SinkAccount& out = f.sim.sink_account();
  EXPECT_GT(out.discharged, f.balls / 2);
  EXPECT_EQ(out.discharged + f.sim.ball_count(), f.balls);
  EXPECT_EQ(static_cast<std::int64_t>(out.times_s.size()), out.discharged);
  EXPECT_EQ(far.sim.sink_account().discharged, 0);
  for (int b = 0; b < f.sim.ball_count(); ++b) EXPECT_GT(f.sim.position_m(b).z, -0.01);
  const double d = f.sim.dissipation().total_J();
  // the engine's residual: well below a thousandth of what was dissipated, with or without the sink
  EXPECT_LT(std::abs(residual(far)), 1e-3 * far.sim.dissipation().total_J());
  EXPECT_LT(std::abs(residual(f)), 1e-3 * d);
  // what the sink books adds to it: below 1e-4 of the energy that left
  EXPECT_LT(std::abs(residual(f) - residual(far)), 1e-4 * out.kinetic_J) << residual(f) << " " << residual(far);
}

// The sink in a team's step (two threads) removes the same balls at the same steps: the
// same state bits as one thread.
TEST(Sink, SameBitsOnTwoThreads) {
  // thrown down at 1.5 m/s so that balls leave within a few thousand steps (a team's
  // barriers are slow on a loaded machine)
  Funnel one = funnel_scene(1, -0.006, -1.5), two = funnel_scene(2, -0.006, -1.5);
  one.sim.run_for(0.018);
  two.sim.run_for(0.018);
  EXPECT_GT(one.sim.sink_account().discharged, 0);
  EXPECT_EQ(one.sim.sink_account().discharged, two.sim.sink_account().discharged);
  EXPECT_EQ(one.sim.state_hash(), two.sim.state_hash());
  EXPECT_EQ(one.sim.sink_account().kinetic_J, two.sim.sink_account().kinetic_J);
}

// The outlet's footprint and the spill rule: balls past the plane farther than the
// footprint's radius from its axis, and balls the rule names, are removed as spilled, not
// discharged; every ball is accounted for once, and the books close as with the plain plane.
TEST(Sink, FootprintAndSpilledAreBookedApart) {
  SinkSettings s{{0, 0, -0.01}, {0, 0, 1}};
  s.footprint_radius_m = 0.0015;                                                 // inside the 4 mm outlet
  s.spilled_if = [](const Vec3& x, double) { return x.z > 0.012 && x.x > 0.004; };  // a part of the upper bed
  Funnel f = funnel_scene(1, 0, 0.0, &s), plain = funnel_scene(1, -0.01), far = funnel_scene(1, -1.0);
  f.sim.run_for(0.25);
  plain.sim.run_for(0.25);
  far.sim.run_for(0.25);
  const SinkAccount& out = f.sim.sink_account();
  EXPECT_GT(out.discharged, 0);
  EXPECT_GT(out.spilled_at_plane, 0);
  EXPECT_GT(out.spilled, out.spilled_at_plane);  // the rule removed some too
  EXPECT_EQ(out.discharged + out.spilled + f.sim.ball_count(), f.balls);
  EXPECT_EQ(static_cast<std::int64_t>(out.times_s.size()), out.discharged);
  EXPECT_EQ(static_cast<std::int64_t>(out.spilled_times_s.size()), out.spilled);
  EXPECT_LT(out.spilled_energy_J, out.energy_J());
  EXPECT_GT(out.spilled_energy_J, 0.0);
  // every ball left through the plane or the rule, as the plain plane's
  EXPECT_LT(std::abs(residual(f) - residual(far)), 1e-4 * out.kinetic_J) << residual(f) << " " << residual(far);
  SinkSettings bad = s;
  bad.footprint_radius_m = -1;
  EXPECT_FALSE(f.sim.set_sink(bad));
}

// A shaken funnel started with a ramp: the walls' work (booked with the ramped motion's exact
// velocity) = mechanical energy gained + dissipated + what left, to the engine's residual.
TEST(Sink, RampedShakingBooksClose) {
  Funnel f = funnel_scene(1, -0.01, 0.0, nullptr, 3.0 / 60.0);
  f.sim.run_for(0.15);
  EXPECT_GT(f.sim.work_on_balls_J(), 0.0);
  EXPECT_GT(f.sim.sink_account().discharged, 0);
  EXPECT_LT(std::abs(residual(f)), 1e-3 * f.sim.dissipation().total_J()) << residual(f);
}
