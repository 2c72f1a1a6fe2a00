// Test helper: a stirred bed run for a while, and the figures its books give (the work in
// against the change of the mechanical energy plus the dissipation, each mechanism's book,
// the events' plastic work) with the state hash, for the sub-model tests.
#pragma once

#include <cmath>
#include <cstdint>

#include "milltwin/dem/scenes.hpp"
#include "milltwin/dem/simulation.hpp"

namespace milltwin::dem::test_beds {

struct DrivenBedBooks {
  double residual_relative = NAN;  // |work - dE_mech - dissipated| / dissipated
  Dissipation dissipation;
  double elastic_rolling_J = 0;    // at the end
  double events_plastic_J = 0;     // summed over the closed events (keep_events)
  std::uint64_t hash = 0;          // site_state_hash at the end (before the open events are cut)
};

// 30 balls, forced onto `threads` threads on every step, for `duration_s`.
inline DrivenBedBooks run_driven_bed(StirredBedSettings s, int threads, double duration_s = 0.1) {
  s.balls = 30;
  s.simulation.threads = threads;
  s.simulation.min_parallel_items = 0;
  s.simulation.adaptive_team = false;
  s.simulation.keep_events = true;
  StirredBed bed = std::move(make_stirred_bed(s)).value();
  Simulation& sim = bed.sim;
  const EnergyState e0 = sim.energy();
  sim.run_for(duration_s);
  const EnergyState e1 = sim.energy();
  DrivenBedBooks out;
  out.dissipation = sim.dissipation();
  const double d = out.dissipation.total_J();
  out.residual_relative = std::abs(sim.work_on_balls_J() - (e1.mechanical_J() - e0.mechanical_J()) - d) / d;
  out.elastic_rolling_J = e1.elastic_rolling_J;
  out.hash = site_state_hash(bed);
  sim.close_open_events();
  for (const ContactEvent& e : sim.events()) out.events_plastic_J += e.plastic_J;
  return out;
}

}  // namespace milltwin::dem::test_beds
