// milltwin::dem — a discharge plane (an outlet's counter): balls whose centre passes to the
// far side of it are taken out of the simulation and counted, with the energy they carry
// booked, so that the energy balance of an emptying scene stays closed:
//   mechanical energy now + sink energy + dissipated - work of the walls = mechanical energy at the start.
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include "milltwin/dem/result.hpp"
#include "milltwin/dem/vec3.hpp"

namespace milltwin::dem {

struct SinkSettings {
  SinkSettings() = default;
  SinkSettings(const Vec3& point, const Vec3& normal_) : point_m(point), normal(normal_) {}
  Vec3 point_m;          // a point of the plane
  Vec3 normal{0, 0, 1};  // the side the balls stay on; a ball with (x - point) . normal < 0 leaves
  // > 0: only a ball that passes the plane within this distance of the line through point_m
  // along normal (an outlet's footprint) is discharged; one that passes it farther out is
  // removed as spilled. 0: the whole plane discharges.
  double footprint_radius_m = 0;
  // Optional: a ball whose centre x at time t makes this true is removed as spilled, wherever
  // it is (a hopper: a bead outside its walls). Called every step for every ball on the
  // plane's staying side, by each thread of a team for its own range of balls, concurrently:
  // it must be safe to call from several threads at once (a cache only per thread).
  std::function<bool(const Vec3& x_m, double t_s)> spilled_if;
};
Status validate_sink(const SinkSettings& s);

// What left through the sink, cumulative. Energies are the balls' own at the last step they
// were in the simulation (their full-step velocity and position), their contacts' stored
// spring energy (normal and tangential) with them.
// Every removed ball is in the energies, the mass and the dissipation; `discharged` counts
// those through the footprint, `spilled` the others (their energy also in spilled_energy_J).
struct SinkAccount {
  std::int64_t discharged = 0;
  std::int64_t spilled = 0;           // removed, not through the footprint
  std::int64_t spilled_at_plane = 0;  // of them, past the plane outside the footprint (the rest: spilled_if)
  double spilled_energy_J = 0;        // kinetic + potential + elastic of the spilled (part of energy_J())
  std::vector<double> spilled_times_s;
  double mass_kg = 0;
  double kinetic_J = 0;     // translational and rotational
  double potential_J = 0;   // -m g . x, as EnergyState::potential_J
  double elastic_J = 0;     // springs of the contacts that went with them
  double dissipated_by_balls_J = 0;  // the removed balls' shares of the dissipation (dissipated_by_ball_J)
  std::vector<double> times_s;       // the time of each discharge (through the footprint), in order
  double energy_J() const { return kinetic_J + potential_J + elastic_J; }
};

}  // namespace milltwin::dem
