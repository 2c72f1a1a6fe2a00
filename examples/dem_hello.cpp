// dem_hello: the shortest true answer to "how do I use milltwin::dem".
// A steel vial with a bar impeller at 400 rpm stirs 34 balls of 9.5 mm for 0.2 s; the
// program prints the energy books and writes a ParaView snapshot and the 1 ms time series.
#include <cmath>
#include <cstdio>
#include <utility>

#include "milltwin/dem/dem.hpp"

using namespace milltwin::dem;

int main() {
  // 1. Settings: the simulation, materials and the interaction table (validated once).
  SceneSettings scene;
  scene.simulation.time_step_s = 1e-6;
  scene.materials.materials = {MaterialSettings::steel()};
  scene.materials.ball_ball = {InteractionRow{0, 0, {/*restitution*/ 0.6, /*static*/ 0.30, /*rolling*/ 0.05}}};
  scene.materials.ball_wall = {InteractionRow{0, 0, {0.6, 0.30, 0.05}}};
  auto made = Simulation::create(scene);
  if (!made) { std::fprintf(stderr, "dem_hello: %s\n", made.error().c_str()); return 1; }
  Simulation sim = std::move(made).value();

  // 2. Bodies: a fixed vial and an impeller turning about z.
  BodySettings vial;
  vial.name = "vial";
  vial.primitives = {Primitive::cylinder_inside({0, 0, 0}, {0, 0, 1}, 0.025, 0.08), Primitive::plane({0, 0, 0}, {0, 0, 1})};
  BodySettings impeller;
  impeller.name = "impeller";
  impeller.motion = BodyMotion::rotating;
  impeller.axis = {0, 0, 1};
  impeller.speed_rad_s = 400.0 * 2.0 * 3.14159265358979323846 / 60.0;
  impeller.primitives = {Primitive::capsule({-0.018, 0, 0.008}, {0.018, 0, 0.008}, 0.004),
                         Primitive::capsule({0, 0, 0.008}, {0, 0, 0.08}, 0.004)};
  for (const auto* b : {&vial, &impeller})
    if (auto r = sim.add_body(*b); !r) { std::fprintf(stderr, "dem_hello: %s\n", r.error().c_str()); return 1; }

  // 3. Balls, referred to by the id add_ball returns: two rings of 6 and 11, in two layers.
  for (int layer = 0; layer < 2; ++layer)
    for (const auto& [count, ring_m] : {std::pair{6, 0.010}, std::pair{11, 0.020}})
      for (int k = 0; k < count; ++k) {
        const double a = 2.0 * 3.14159265358979323846 * (k + 0.25 * layer) / count;
        BallSettings b;
        b.radius_m = 4.75e-3;
        b.position_m = {ring_m * std::cos(a), ring_m * std::sin(a), 0.02 + 0.011 * layer};
        if (auto r = sim.add_ball(b); !r) { std::fprintf(stderr, "dem_hello: %s\n", r.error().c_str()); return 1; }
      }

  // 4. Step, then read the accounting.
  const EnergyState e0 = sim.energy();
  sim.run_for(0.2);
  const EnergyState e1 = sim.energy();
  const Dissipation& d = sim.dissipation();
  std::printf("t = %.3f s, %d contacts now, %lld contact events closed\n", sim.time_s(), sim.contact_count(),
              static_cast<long long>(sim.event_statistics().event_count()));
  std::printf("work of the impeller on the balls  %.5f J\n", sim.body_account(1).work_on_balls_J);
  std::printf("dissipated: normal damping %.5f, tangential damping %.5f, sliding %.5f, rolling %.5f, total %.5f J\n",
              d.normal_damping_J, d.tangential_damping_J, d.sliding_J, d.rolling_J, d.total_J());
  const double residual = sim.work_on_balls_J() - (e1.mechanical_J() - e0.mechanical_J()) - d.total_J();
  std::printf("energy balance residual %.3g J (%.2g of the dissipation)\n", residual, residual / d.total_J());
  const auto& last = sim.series().back();
  std::printf("last 1 ms: dissipated power %.3f W, impeller drive power %.3f W\n", last.dissipated_power_W,
              last.drive_power_W[1]);

  // 5. Files for ParaView and a spreadsheet.
  SnapshotWriter snapshots("dem_hello");
  if (auto r = snapshots.write(sim); r) std::printf("wrote %s\n", r.value().c_str());
  if (auto st = write_series_csv(sim, "dem_hello_series.csv"); st) std::printf("wrote dem_hello_series.csv\n");
  return 0;
}
