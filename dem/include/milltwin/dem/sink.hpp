// milltwin::dem — a discharge plane (an outlet's counter): balls whose centre passes to the
// far side of it are taken out of the simulation and counted, with the energy they carry
// booked, so that the energy balance of an emptying scene stays closed:
//   mechanical energy now + sink energy + dissipated - work of the walls = mechanical energy at the start.
#pragma once

#include <cstdint>
#include <vector>

#include "milltwin/dem/result.hpp"
#include "milltwin/dem/vec3.hpp"

namespace milltwin::dem {

struct SinkSettings {
  Vec3 point_m;          // a point of the plane
  Vec3 normal{0, 0, 1};  // the side the balls stay on; a ball with (x - point) . normal < 0 leaves
};
Status validate_sink(const SinkSettings& s);

// What left through the sink, cumulative. Energies are the balls' own at the last step they
// were in the simulation (their full-step velocity and position), their contacts' stored
// spring energy (normal and tangential) with them.
struct SinkAccount {
  std::int64_t discharged = 0;
  double mass_kg = 0;
  double kinetic_J = 0;     // translational and rotational
  double potential_J = 0;   // -m g . x, as EnergyState::potential_J
  double elastic_J = 0;     // springs of the contacts that went with them
  double dissipated_by_balls_J = 0;  // the removed balls' shares of the dissipation (dissipated_by_ball_J)
  std::vector<double> times_s;       // the time of each discharge, in order
  double energy_J() const { return kinetic_J + potential_J + elastic_J; }
};

}  // namespace milltwin::dem
