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
  double bar_height_m = 0.008;        // above the vial's bottom (the lowest bar)
  int bars = 1;                       // bars crossing the shaft, each turned 90° from the one below
  double bar_spacing_m = 0.012;       // between successive bars (bars > 1)
  double shaft_radius_m = -1;         // < 0: the bar radius
  double fill_start_m = -1;           // height of the lowest lattice layer; < 0: just above the lowest bar
  double lattice_pitch = 2.2;         // lattice spacing in ball radii
  double jitter = 0.05;               // lateral jitter of the sites in ball radii
  double initial_speed_scale = 1.0;   // scales the random initial velocities (~0.1 m/s at 1)
  bool responsive = false;            // responsive impeller (torque law) instead of a prescribed speed
  double impeller_speed_rad_s = 400.0 * 2.0 * 3.14159265358979323846 / 60.0;
  double impeller_inertia_kg_m2 = 2e-4;  // responsive only
  TorqueLaw torque_law;                  // responsive only
  // responsive only: lateral play of the axis (BodySettings' lateral_* fields); mass 0: none
  double lateral_mass_kg = 0, lateral_stiffness_N_per_m = 0, lateral_damping_N_s_per_m = 0;
  double lateral_clearance_m = 0, lateral_stop_stiffness_N_per_m = 0, lateral_stop_damping_N_s_per_m = 0;
  InteractionSettings ball_ball{0.6, 0.3, 0.05};
  InteractionSettings ball_wall{0.6, 0.3, 0.05};
  std::uint64_t seed = 1;                // jitter of the initial lattice and velocities
  std::uint64_t creation_order_seed = 0; // 0: balls created site by site; else in a shuffled order
  // A given start instead of the lattice (e.g. a settled bed cached by the benchmark): these
  // balls (radius and material as given), the impeller turned to impeller_angle_rad.
  std::vector<BallSettings> given_balls;
  double impeller_angle_rad = 0;
  SimulationSettings simulation;
};

// The attritor of docs/science.md §4 (Union Process 01HD): 101.6 mm vial, a 25.2 mm shaft
// with four 51.9 mm bars of 10.4 mm (90° apart, spread over the bed), 400 rpm, steel.
// `balls` = 514 is the 1.8 kg load; other counts scale every length by (balls/514)^(1/3)
// so the bed keeps its shape, and the speed by its inverse so the bars' tip speed stays
// 1.1 m/s (the benchmark's scaled-up scenes). The vial is made taller
// than the real 92.5 mm so the lattice the balls start on fits above the bed; the bed
// itself stays ~50 mm deep. The lattice is dense (pitch 2.02 radii), so the bed is
// packed within a few milliseconds.
StirredBedSettings attritor_bed(int balls = 514);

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
