// Event statistics and the per-impact books against closed forms.
#include <gtest/gtest.h>

#include <cmath>

#include "milltwin/dem/contact_model.hpp"
#include "milltwin/dem/simulation.hpp"

using namespace milltwin::dem;

TEST(EventStatistics, LogBinsScreeningAndCumulativeFractions) {
  EventStatisticsSettings s;
  s.force_min_N = 1.0;
  s.force_max_N = 1e4;
  s.bins_per_decade = 1;
  s.screening_force_N = 1000.0;
  EventStatistics st(s);
  ASSERT_EQ(st.force_bins(), 4);
  ContactEvent e;
  e.mean_normal_force_N = 5.0; e.duration_s = 1e-5; e.dissipated_J = 1.0;
  st.add(e);
  e.mean_normal_force_N = 2000.0; e.duration_s = 2e-3; e.dissipated_J = 3.0;
  st.add(e);
  e.mean_normal_force_N = 0.1; e.dissipated_J = 0.0;  // below the range: first bin
  st.add(e);
  EXPECT_EQ(st.event_count(), 3);
  EXPECT_EQ(st.force_counts()[0], 2);
  EXPECT_EQ(st.force_counts()[3], 1);
  EXPECT_DOUBLE_EQ(st.dissipated_J(), 4.0);
  EXPECT_DOUBLE_EQ(st.screened_out_J(), 3.0);
  EXPECT_DOUBLE_EQ(st.screened_dissipated_J(), 1.0);
  const auto cf = st.cumulative_energy_fraction_by_force();
  EXPECT_DOUBLE_EQ(cf[0], 0.25);
  EXPECT_DOUBLE_EQ(cf.back(), 1.0);
  EXPECT_DOUBLE_EQ(st.force_edge_N(2), 100.0);
}

// By the event's own energy: each event in the bin of its dissipated energy, the kept
// (not screened out) ones counted apart; the bins' energies add up to the books' totals.
TEST(EventStatistics, EnergySpectrumBinsEventsByTheirOwnEnergy) {
  EventStatisticsSettings s;
  s.energy_min_J = 1e-6;
  s.energy_max_J = 1.0;
  s.bins_per_decade = 1;
  s.screening_force_N = 1000.0;
  EventStatistics st(s);
  ASSERT_EQ(st.energy_bins(), 6);
  EXPECT_DOUBLE_EQ(st.energy_edge_J(3), 1e-3);
  ContactEvent e;
  e.mean_normal_force_N = 5.0;
  e.dissipated_J = 2e-3;  // bin 3: [1e-3, 1e-2)
  st.add(e);
  e.dissipated_J = 5e-3;
  st.add(e);
  e.mean_normal_force_N = 2000.0;  // screened out
  e.dissipated_J = 0.5;            // bin 5
  st.add(e);
  e.mean_normal_force_N = 1.0;
  e.dissipated_J = 1e-9;  // below the range: bin 0
  st.add(e);
  EXPECT_EQ(st.energy_counts()[3], 2);
  EXPECT_EQ(st.energy_counts()[5], 1);
  EXPECT_EQ(st.energy_counts()[0], 1);
  EXPECT_DOUBLE_EQ(st.energy_dissipated_J()[3], 7e-3);
  EXPECT_DOUBLE_EQ(st.energy_kept_J()[3], 7e-3);
  EXPECT_DOUBLE_EQ(st.energy_dissipated_J()[5], 0.5);
  EXPECT_DOUBLE_EQ(st.energy_kept_J()[5], 0.0);
  double all = 0, kept = 0;
  for (int b = 0; b < st.energy_bins(); ++b) {
    all += st.energy_dissipated_J()[static_cast<std::size_t>(b)];
    kept += st.energy_kept_J()[static_cast<std::size_t>(b)];
  }
  EXPECT_NEAR(all, st.dissipated_J(), 1e-15);
  EXPECT_NEAR(kept, st.screened_dissipated_J(), 1e-15);
}

// One damped normal impact on a wall: one event, its energy = the lost kinetic energy,
// all of it normal damping; maximum force close to Hertz's at the elastic maximum overlap.
TEST(Accounting, SingleImpactEvent) {
  SceneSettings s;
  s.simulation.time_step_s = 1e-7;
  s.simulation.gravity_m_per_s2 = {0, 0, 0};
  s.simulation.keep_events = true;
  s.simulation.events.screening_force_N = 10.0;
  s.materials.ball_wall = {InteractionRow{0, 0, {0.7, 0.3, 0.05}}};
  auto sim = std::move(Simulation::create(s)).value();
  BodySettings wall;
  wall.name = "vial";
  wall.primitives = {Primitive::plane({0, 0, 0}, {0, 0, 1})};
  ASSERT_TRUE(sim.add_body(wall).ok());
  BallSettings b;
  b.position_m = {0, 0, b.radius_m + 1e-7};
  b.velocity_m_per_s = {0, 0, -1.0};
  const int id = sim.add_ball(b).value();
  const double ke0 = sim.energy().kinetic_translational_J;
  sim.run_for(2e-4);
  ASSERT_EQ(sim.events().size(), 1u);
  const ContactEvent& e = sim.events()[0];
  EXPECT_EQ(e.ball, id);
  EXPECT_EQ(e.partner_kind, PartnerKind::body);
  EXPECT_EQ(e.partner, 0);
  const double ke1 = sim.energy().kinetic_translational_J;
  // to the Hertz spring's discretisation error, ~(dt / contact time)^2
  EXPECT_NEAR(e.dissipated_J / (ke0 - ke1), 1.0, 1e-4);
  EXPECT_NEAR(sim.dissipation().normal_damping_J / (ke0 - ke1), 1.0, 1e-4);
  EXPECT_EQ(sim.dissipation().tangential_damping_J, 0.0);
  EXPECT_EQ(sim.dissipation().rolling_J, 0.0);
  EXPECT_NEAR(sim.dissipated_by_ball_J(id), e.dissipated_J, 1e-15);
  EXPECT_GT(e.duration_s, 2e-5);
  EXPECT_LT(e.duration_s, 5e-5);
  EXPECT_GT(e.max_normal_force_N, e.mean_normal_force_N);
  // elastic bound: damping lowers the peak
  const MaterialSettings st = MaterialSettings::steel();
  const double Y = contact::effective_youngs_Pa(st, st), m = sim.mass_kg(id), R = b.radius_m;
  const double dmax = std::pow(15.0 * m / (16.0 * Y * std::sqrt(R)), 0.4);
  EXPECT_LT(e.max_normal_force_N, contact::hertz_force_N(Y, R, dmax));
  EXPECT_GT(e.max_normal_force_N, 0.5 * contact::hertz_force_N(Y, R, dmax));
  // screening at 10 N leaves it out
  EXPECT_NEAR(sim.event_statistics().screened_dissipated_J(), 0.0, 1e-15);
  EXPECT_EQ(sim.contact_count(), 0);
}

TEST(Accounting, TimeSeriesAtTheConfiguredResolution) {
  SceneSettings s;
  s.simulation.time_step_s = 1e-5;
  s.simulation.series_interval_s = 1e-3;
  auto sim = std::move(Simulation::create(s)).value();
  BodySettings rotor;
  rotor.motion = BodyMotion::rotating;
  rotor.speed_rad_s = 10.0;
  rotor.primitives = {Primitive::capsule({-0.01, 0, 0}, {0.01, 0, 0}, 0.002)};
  ASSERT_TRUE(sim.add_body(rotor).ok());
  sim.run_for(0.0105);
  ASSERT_EQ(sim.series().size(), 10u);
  EXPECT_NEAR(sim.series()[3].t_end_s, 4e-3, 1e-12);
  EXPECT_DOUBLE_EQ(sim.series()[3].speed_rad_s[0], 10.0);
  EXPECT_NEAR(sim.body_angle_rad(0), 10.0 * sim.time_s(), 1e-12);
}

#include "milltwin/dem/scenes.hpp"

// A responsive impeller: the torque law's work goes into the rotor's kinetic energy and
// into the balls; the balls' books close as with a prescribed speed.
TEST(Accounting, ResponsiveImpellerBooksClose) {
  StirredBedSettings s;
  s.balls = 20;
  s.responsive = true;
  s.impeller_inertia_kg_m2 = 2e-4;
  s.impeller_speed_rad_s = 0.0;  // starts at rest and spins up
  auto bed = std::move(make_stirred_bed(s)).value();
  Simulation& sim = bed.sim;
  const EnergyState e0 = sim.energy();
  sim.run_for(0.1);
  const EnergyState e1 = sim.energy();
  const BodyAccount& acc = sim.body_account(bed.impeller);
  const double w = sim.body_speed_rad_s(bed.impeller);
  EXPECT_GT(w, 10.0);
  const double rotor_ke = 0.5 * s.impeller_inertia_kg_m2 * w * w;
  // motor work = rotor kinetic energy + work done on the balls
  EXPECT_NEAR((acc.motor_work_J - rotor_ke) / acc.work_on_balls_J, 1.0, 1e-3);
  const double d = sim.dissipation().total_J();
  const double residual = sim.work_on_balls_J() - (e1.mechanical_J() - e0.mechanical_J()) - d;
  EXPECT_LT(std::abs(residual), 0.01 * d);
  ASSERT_FALSE(sim.series().empty());
  EXPECT_GT(sim.series().back().speed_rad_s[static_cast<std::size_t>(bed.impeller)], 10.0);
}

// The motor's side of the books with lateral play (a spring–damper, or a free clearance
// with a damped hard stop): the torque law's work = the work on the balls + the rotor's
// kinetic energy (turning and sideways) + the spring/stop's energy + the damper's
// dissipation + the drag's. Each is booked separately; their sum closes to 1e-3.
TEST(Accounting, LateralPlayHasItsOwnBooks) {
  for (const bool stop : {false, true}) {
    StirredBedSettings s;
    s.balls = 20;
    s.responsive = true;
    s.impeller_speed_rad_s = 0.0;
    s.lateral_mass_kg = 0.05;
    if (stop) {
      s.lateral_clearance_m = 0.5e-3;
      s.lateral_stop_stiffness_N_per_m = 1e6;
      s.lateral_stop_damping_N_s_per_m = 50;
    } else {
      s.lateral_stiffness_N_per_m = 2e4;
      s.lateral_damping_N_s_per_m = 30;
    }
    auto bed = std::move(make_stirred_bed(s)).value();
    Simulation& sim = bed.sim;
    sim.run_for(0.1);
    const BodyAccount& acc = sim.body_account(bed.impeller);
    EXPECT_GT(acc.damper_dissipated_J, 0.0) << stop;
    EXPECT_GT(acc.kinetic_J, 0.0);
    const double books = acc.work_on_balls_J + acc.kinetic_J + acc.lateral_elastic_J + acc.damper_dissipated_J +
                         acc.drag_dissipated_J;  // all started at 0 (at rest, centred)
    EXPECT_NEAR(books / acc.motor_work_J, 1.0, 1e-3) << "stop " << stop;
    // the motor's power in the series integrates to its work
    double w = 0;
    for (const auto& smp : sim.series()) w += smp.motor_power_W[static_cast<std::size_t>(bed.impeller)] * 1e-3;
    EXPECT_NEAR(w / acc.motor_work_J, 1.0, 1e-9);
  }
}

// Balls placed in contact: their Hertz energy counts before the first step too.
TEST(Accounting, InitialOverlapCountsAsElasticEnergy) {
  SceneSettings s;
  s.simulation.gravity_m_per_s2 = {0, 0, 0};
  s.simulation.time_step_s = 1e-7;
  s.materials.ball_ball = {InteractionRow{0, 0, {1.0, 0.0, 0.0}}};
  auto sim = std::move(Simulation::create(s)).value();
  BallSettings a, b;
  a.position_m = {0, 0, 0};
  b.position_m = {2 * b.radius_m - 1e-5, 0, 0};
  ASSERT_TRUE(sim.add_ball(a).ok());
  ASSERT_TRUE(sim.add_ball(b).ok());
  const EnergyState e0 = sim.energy();
  EXPECT_GT(e0.elastic_normal_J, 0.0);
  sim.run_steps(2000);  // they fly apart: elastic energy turns into kinetic
  const EnergyState e1 = sim.energy();
  EXPECT_EQ(e1.elastic_normal_J, 0.0);
  EXPECT_NEAR(e1.kinetic_translational_J / e0.elastic_normal_J, 1.0, 1e-3);
}
