// milltwin::dem — the engine: balls (spheres) and bodies, stepped by velocity Verlet, with
// energy and contact-event accounting. Build a Simulation from validated settings, add
// balls and bodies, then step. Balls and bodies are referred to by the id add_* returned
// (their creation order); internally the balls are kept in a canonical order (sorted by
// their initial state) so that results do not depend on the order of creation.
//
// Determinism: for a given scene and thread count the state is bit-identical from run to
// run; per-contact forces are computed in parallel into per-contact slots and summed per
// ball in a fixed order, so the thread count does not change the result either.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "milltwin/dem/accounting.hpp"
#include "milltwin/dem/geometry.hpp"
#include "milltwin/dem/material.hpp"
#include "milltwin/dem/result.hpp"
#include "milltwin/dem/sink.hpp"
#include "milltwin/dem/step_profile.hpp"
#include "milltwin/dem/vec3.hpp"

namespace milltwin::dem {


struct SimulationSettings {
  double time_step_s = 1e-6;                 // docs/science.md §3: 1 µs for 9.5 mm steel balls
  Vec3 gravity_m_per_s2{0.0, 0.0, -9.81};
  double skin_m = 0.5e-3;                    // Verlet skin of the neighbour lists
  int threads = 0;                           // 0: OpenMP's default
  double series_interval_s = 1e-3;           // time-series resolution (the drive's 1 ms)
  EventStatisticsSettings events;
  bool keep_events = false;                  // keep every closed event (an event log)
  bool energy_accounting = true;             // dissipation and work per step (off: faster)
  // The rolling sub-model of every interaction that does not name its own
  // (InteractionSettings::rolling_model; RollingModel in material.hpp).
  RollingModel rolling_model = RollingModel::own;
  // Runs (run_steps) of scenes with fewer balls + candidate pairs than this, at its start,
  // step on one thread: a team's step has four barriers, and on a shared machine a barrier
  // can wait for a descheduled thread, more than a small scene's work saves (figures:
  // docs/dem.md, Benchmark). The result is the same bits either way.
  int min_parallel_items = 512;
  // A team run times its steps against one thread's, in chunks of team_chunk_steps: on a
  // machine whose other core is busy the team's barriers wait for a descheduled thread and
  // cost more than the second core saves, so the run goes on with whichever stepped faster
  // (trying the other again after 64 chunks times how much slower it was). The result is
  // the same bits either way; off: the team steps every step.
  bool adaptive_team = true;
  int team_chunk_steps = 1000;
};

struct SceneSettings {
  SimulationSettings simulation;
  MaterialTableSettings materials;
};

struct BallSettings {
  Vec3 position_m;
  Vec3 velocity_m_per_s;
  Vec3 angular_velocity_rad_s;
  double radius_m = 4.75e-3;  // a 9.5 mm ball
  int material = 0;
};

// Checks settings; errors name the field ("simulation.time_step_s must be > 0").
Status validate(const SimulationSettings& s);

class Simulation {
 public:
  static Result<Simulation> create(const SceneSettings& settings);
  Simulation(Simulation&&) noexcept;
  Simulation& operator=(Simulation&&) noexcept;
  ~Simulation();

  // Before the first step only. Returns the ball's id (0, 1, ... in creation order).
  Result<int> add_ball(const BallSettings& b);
  // Before the first step only. Returns the body's id.
  Result<int> add_body(const BodySettings& b);
  // A discharge plane (sink.hpp), at any time: from the next step on, a ball whose centre
  // is past it is removed. The remaining balls keep their order of creation and are
  // renumbered 0 .. ball_count() - 1 (ids of the balls after a removed one move down).
  Status set_sink(const SinkSettings& s);
  const SinkAccount& sink_account() const;
  // A responsive body's torque law, replaceable at any time.
  Status set_torque_law(int body, const TorqueLaw& law);

  void step();
  void run_steps(std::int64_t steps);
  void run_for(double duration_s);  // whole steps, rounded to nearest

  double time_s() const;
  std::int64_t step_count() const;
  double time_step_s() const;
  int ball_count() const;
  int body_count() const;
  int contact_count() const;  // touching pairs (ball–ball and ball–wall) at this step

  Vec3 position_m(int ball) const;
  Vec3 velocity_m_per_s(int ball) const;
  Vec3 angular_velocity_rad_s(int ball) const;
  double radius_m(int ball) const;
  double mass_kg(int ball) const;
  double dissipated_by_ball_J(int ball) const;  // cumulative, contacts' dissipation shared by their balls
  // Where the material point of a body that was at `point_at_start_m` (world, t = 0) is now,
  // and the velocity of the body's material at a world point now (any motion).
  Vec3 body_point_m(int body, const Vec3& point_at_start_m) const;
  Vec3 body_velocity_at_m_per_s(int body, const Vec3& world_point_m) const;
  double body_angle_rad(int body) const;
  double body_speed_rad_s(int body) const;
  const std::string& body_name(int body) const;
  // The body's walls where they are now, in world coordinates (for pictures: ParaView snapshots).
  std::vector<Primitive> body_primitives_now(int body) const;

  const Dissipation& dissipation() const;
  EnergyState energy() const;
  const BodyAccount& body_account(int body) const;
  double work_on_balls_J() const;  // all driven bodies together
  const std::vector<SeriesSample>& series() const;
  const EventStatistics& event_statistics() const;
  const std::vector<ContactEvent>& events() const;  // only with keep_events
  // Streams every event closed from now on to a CSV file as it closes (the columns of
  // write_events_csv), for runs too long to keep them all. close_event_log() flushes and
  // closes it and reports a write error; the destructor closes it too.
  Status open_event_log(const std::string& path);
  Status close_event_log();
  std::int64_t neighbour_rebuilds() const;
  // The step profile (step_profile.hpp): set_step_profile(true) resets it and times every
  // following step by stage and thread; the same bits either way.
  void set_step_profile(bool on);
  // The threads a team of this simulation has (SimulationSettings::threads, 0 resolved).
  int thread_count() const;
  StepProfile step_profile() const;

  // Exact screening. Every event's dissipation is booked, step by step, to the window it
  // was dissipated in; when the event closes, its parts count against the windows it lived
  // in if its mean normal force exceeds 0.5x, 1x and 2x events.screening_force_N.
  // begin_window() starts a new window at the current step (windows are numbered from 0,
  // the time before the first call) and returns its number; screening(w) is what closed
  // events above each threshold dissipated in window w. close_open_events() closes every
  // event still open now (cut at this step: into the statistics, the log, the screening;
  // a contact that goes on touching starts a new event at the next step).
  int begin_window();
  int window() const;
  void close_open_events();
  ScreeningWindow screening(int window) const;

  // FNV-1a over the bits of positions, velocities and angular velocities (in id order)
  // and the bodies' angles and speeds.
  std::uint64_t state_hash() const;

  struct Impl;

 private:
  explicit Simulation(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace milltwin::dem
