// Where a step's time goes: per stage of the step and per thread of the team, wall time
// in each stage and at each of the team's barriers, and each thread's CPU time. Off by
// default (Simulation::set_step_profile): ~15 clock reads per step, a few per cent
// of a 514-ball step. For benchmarks (bench_dem --profile), never for results: it changes
// no bit of the simulation.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace milltwin::dem {

enum class StepStage : int {
  ball_pass,       // kicks and drift of the balls (team: shared)
  wait_ball_pass,  // barrier after it
  books,           // serial: the contacts' books (one thread: with each contact's work)
  bodies_half,     // serial: event flush, sink, bodies' half step, the rebuild test
  rebuild,         // the neighbour rebuild (team: its serial part on the master)
  rebuild_team,    // the neighbour rebuild's parts shared by the team
  live_bins,       // serial: live bins grown between rebuilds
  wait_serial,     // barrier after the serial part
  force_bb,        // force pass, ball pairs (team: shared)
  force_bw,        // force pass, ball-wall pairs (team: shared)
  wait_force,      // barrier after the force pass
  sums,            // sums per ball (team: each thread its balls, or the master alone; one thread: all)
  bodies_full,     // serial: body torques, bodies' full step
  wait_sums,       // barrier after the sums
  contact_work,    // team: each contact's work (shared)
  wait_work,       // barrier after it
  count
};
inline constexpr int kStepStages = static_cast<int>(StepStage::count);
const char* step_stage_name(StepStage s);
inline bool is_wait(StepStage s) {
  return s == StepStage::wait_ball_pass || s == StepStage::wait_serial || s == StepStage::wait_force ||
         s == StepStage::wait_sums || s == StepStage::wait_work;
}

struct StepProfile {
  struct Thread {
    std::array<double, kStepStages> stage_s{};  // wall time in each stage
    double cpu_s = 0;                          // the thread's CPU time in the profiled runs
    double wall_s = 0;                         // wall time of the profiled runs (region entry to exit)
    std::int64_t waits = 0, waits_yielded = 0, waits_slept = 0;  // barrier waits, those that yielded or slept
  };
  std::int64_t steps = 0;          // steps profiled
  std::int64_t steps_on_team = 0;  // of them, on a team of more than one thread
  std::int64_t rebuilds = 0;       // neighbour rebuilds in them
  std::int64_t regions = 0;        // parallel regions entered (one per team chunk)
  std::vector<Thread> threads;     // thread 0 is the master (the serial parts)
};

// The profile as text, one line per stage with µs of wall time per step for each thread of
// the team, then each thread's work, waits, wall and CPU time per step; every line starts
// with "profile " (bench_dem --profile, milltwin hopper run --profile). Empty with no steps.
std::string format_step_profile(const StepProfile& p, const std::string& label, int balls, int threads);

}  // namespace milltwin::dem
