// milltwin::dem — small ready-made scenes: a stirred bed (a vial with a rotating bar
// impeller), used by the verification cases, the example and the benchmark.
#pragma once

#include <cstdint>
#include <vector>

#include "milltwin/dem/simulation.hpp"

namespace milltwin::dem {

struct StirredBedSettings {
  int balls = 20;
  double ball_radius_m = 4.75e-3;
  double vial_radius_m = 0.025;
  double vial_height_m = 0.08;
  double bar_radius_m = 4.0e-3;
  double bar_half_length_m = 0.018;   // tip to axis
  double bar_height_m = 0.008;        // above the vial's bottom
  bool responsive = false;            // responsive impeller (torque law) instead of a prescribed speed
  double impeller_speed_rad_s = 400.0 * 2.0 * 3.14159265358979323846 / 60.0;
  double impeller_inertia_kg_m2 = 2e-4;  // responsive only
  TorqueLaw torque_law;                  // responsive only
  InteractionSettings ball_ball{0.6, 0.3, 0.05};
  InteractionSettings ball_wall{0.6, 0.3, 0.05};
  std::uint64_t seed = 1;                // jitter of the initial lattice and velocities
  std::uint64_t creation_order_seed = 0; // 0: balls created site by site; else in a shuffled order
  SimulationSettings simulation;
};

struct StirredBed {
  Simulation sim;
  int vial = 0, impeller = 1;      // body ids
  std::vector<int> ball_of_site;   // lattice site -> ball id (differs when the order is shuffled)
};

// Balls on a jittered lattice above the bar, falling into the vial. Bodies: 0 the vial
// (inside of a cylinder, bottom and lid planes), 1 the impeller (shaft and one bar,
// capsules, turning about the vial's axis).
Result<StirredBed> make_stirred_bed(const StirredBedSettings& s);

// A hash of the bed's state that follows the lattice sites, so beds whose balls were
// created in different orders compare equal when their physics is the same.
std::uint64_t site_state_hash(const StirredBed& bed);

}  // namespace milltwin::dem
