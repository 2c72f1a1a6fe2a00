// The step. Velocity Verlet (kick–drift–force–kick); forces that depend on velocity
// (damping, tangential increments) see the half-step velocities, as in LIGGGHTS.
// Energy accounting uses the identity of velocity Verlet: over a run, the change of
// kinetic energy equals the sum over steps of F_k . v_k dt, with F_k the force of step k and
// v_k the full-step velocity after its second kick. Each contact's force is split into its
// components and each component's work F_c . u_k dt (u_k the relative velocity at the
// contact) is booked to its mechanism, so the books close to rounding, apart from the
// Hertz spring's own discretisation error and one half step at each end of a run.
//
// This file is the only one that calls every stage; one_step writes their order once.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>

#ifdef _OPENMP
#include <omp.h>
#endif

#include "engine.hpp"
#include "milltwin/base/fp_trap.hpp"

namespace milltwin::dem {

using namespace detail;

namespace {
// Closed events are handed from the sink to the log and file at least this often (and at
// the end of every run), so a long run's events never pile up.
constexpr std::size_t kFlushEvents = 4096;
}  // namespace

Simulation::Impl::Impl(const SimulationSettings& s, MaterialTable tab)
    : set(s), table(std::move(tab)), event_stats(s.events) {
#ifdef _OPENMP
  threads = std::min(s.threads > 0 ? s.threads : omp_get_max_threads(), detail::TeamBarrier::kMaxTeam);
#else
  threads = 1;
#endif
  thread_max.assign(static_cast<std::size_t>(threads) * 8, 0.0);
  touched.resize(static_cast<std::size_t>(threads));
  rebuild_parts.resize(static_cast<std::size_t>(threads));
  force_time.resize(static_cast<std::size_t>(threads));
  books_cut.clock.resize(static_cast<std::size_t>(threads));
  sums_cut.clock.resize(static_cast<std::size_t>(threads));
  steps_per_sample = std::max<std::int64_t>(1, std::llround(s.series_interval_s / s.time_step_s));
  const int nm = table.material_count();
  for (int a = 0; a < nm; ++a)
    for (int b = 0; b < nm; ++b)
      for (const bool wall : {false, true}) {
        if (!(wall ? table.has_ball_wall(a, b) : table.has_ball_ball(a, b))) continue;
        const PairConstants& pc = wall ? table.ball_wall(a, b) : table.ball_ball(a, b);
        const RollingModel rm = pc.has_rolling_model ? pc.rolling_model : s.rolling_model;
        sub_models = sub_models || rm == RollingModel::epsd || pc.normal_model == NormalModel::thornton ||
                     pc.cohesion == Cohesion::jkr;
      }
}

void Simulation::Impl::prepare() {
  // Canonical order: by initial position (then the rest of the initial state), so the
  // same scene gives the same internal order however it was built.
  const int N = n();
  std::vector<int> order(static_cast<std::size_t>(N));
  std::iota(order.begin(), order.end(), 0);
  auto key = [&](int i) {
    const auto k = static_cast<std::size_t>(i);
    return std::make_tuple(x[k].x, x[k].y, x[k].z, radius[k], material[k], v[k].x, v[k].y, v[k].z, w[k].x,
                           w[k].y, w[k].z, id[k]);
  };
  std::sort(order.begin(), order.end(), [&](int a, int b) { return key(a) < key(b); });
  auto permute = [&](auto& arr) {
    auto copy = arr;
    for (std::size_t k = 0; k < order.size(); ++k) arr[k] = copy[static_cast<std::size_t>(order[k])];
  };
  permute(x); permute(v); permute(w); permute(radius); permute(mass); permute(inv_mass);
  permute(inertia); permute(inv_inertia); permute(material); permute(id);
  index_of_id.assign(static_cast<std::size_t>(N), 0);
  for (int k = 0; k < N; ++k) index_of_id[static_cast<std::size_t>(id[static_cast<std::size_t>(k)])] = k;
  rank.resize(static_cast<std::size_t>(N));
  std::iota(rank.begin(), rank.end(), 0);
  f.assign(static_cast<std::size_t>(N), Vec3{});
  tq.assign(static_cast<std::size_t>(N), Vec3{});
  dissipated_J.assign(static_cast<std::size_t>(N), 0.0);
  leaving.assign(static_cast<std::size_t>(N), 0);
  for (auto& b : bodies) {
    b.cos_a = std::cos(b.angle_rad);
    b.sin_a = std::sin(b.angle_rad);
    b.speed_half_rad_s = b.speed_rad_s;
    if (b.s.motion == BodyMotion::prescribed) {
      prescribed_pose(b, t, b.R, b.T, b.kin_full);
      b.kin_half = b.kin_full;
    }
  }
  update_world_primitives();
  rebuild();
  book_lost_contacts();
  contacts_pass(bb, false, 0.0);
  contacts_pass(bw, true, 0.0);
  for (int i = 0; i < N; ++i) f[static_cast<std::size_t>(i)] = set.gravity_m_per_s2 * mass[static_cast<std::size_t>(i)];
  team_size = 1;
  scatter_forces();
  body_torques();
  // The first force pass has no preceding step: its contacts start now, their books too.
  for (auto* list : {&bb, &bw})
    for (std::size_t k = 0; k < list->size(); ++k) {
      const bool touching = (list->flags[k] & kTouch) != 0;
      list->cold[k].u_t_J = touching ? list->out[k].u_t_new_J : 0.0;
      list->cold[k].u_r_J = touching ? list->out[k].u_r_new_J : 0.0;
      list->cold[k].w_p_J = touching ? list->out[k].w_p_new_J : 0.0;
      list->flags[k] = touching ? static_cast<std::uint8_t>(kTouch | kActive) : std::uint8_t{0};
      list->cold[k].ev_start_s = t;
      list->cold[k].ev_win = screen_window;
    }
  for (auto& b : bodies) b.account.ball_torque_Nm = b.ball_torque_Nm;
  prepared = true;
}

// The serial part between the drift and the force pass: the bodies' half step, then a
// rebuild of the neighbour lists (its lost contacts to the books) or the live bins grown.
void Simulation::Impl::half_step_and_neighbours(double dt, int team) {
  touched_lists = team_size;
  team_size = team;
  double max_disp2 = 0.0;
  double max_speed2 = 0.0;
  for (int k = 0; k < team; ++k) {
    max_disp2 = std::max(max_disp2, thread_max[static_cast<std::size_t>(k) * 8]);
    max_speed2 = std::max(max_speed2, thread_max[static_cast<std::size_t>(k) * 8 + 1]);
  }
  double rebuild_disp = 0.0, walls_disp = 0.0;
  bodies_half_step(dt, rebuild_disp, walls_disp);
  t = static_cast<double>(steps + 1) * dt;
  update_world_primitives();
  const double max_disp = std::sqrt(max_disp2);
  const bool removed = sink_remove();
  lap(StepStage::bodies_half);
  if (removed || 2.0 * max_disp > set.skin_m || max_disp + rebuild_disp > set.skin_m) {
    // its candidates' live bins and displacement bounds are those of no displacement
    if (team > 1) {  // the team shares the rebuild after the barrier (one_step)
      rebuild_begin();
      rebuild_now = true;
    } else {
      rebuild();
      book_lost_contacts();
    }
    lap(StepStage::rebuild);
  } else {
    grow_live_after_step(max_disp, max_speed2, walls_disp);
    lap(StepStage::live_bins);
  }
}

// One step on a team of `team` threads (1: the calling thread alone, no barriers), every
// thread of the team calling it. The second kick is left to the next step's ball pass
// (`pending` on entry: the previous step's is still to be made); the books read the
// full-step velocities as v + kick. A team books a step's contacts serially at the start
// of the next step's serial part (`books_pending`), one serial part per step; one thread
// books them at the end of the step, computing each contact's work as it books it.
void Simulation::Impl::one_step(int team, bool pending, bool books_pending, double& step_diss) {
  const double dt = set.time_step_s;
  const double h = 0.5 * dt;
  const bool par = team > 1;
  const bool master = thread_id() == 0;
  if (par && books_pending) {  // 1. team: the last step's contacts' work (from v_full, w_full)
    if (timed_cuts()) books_cut.mark(thread_id(), 0);
    account_pass(bb, false);
    account_pass(bw, true);
    if (timed_cuts()) books_cut.mark(thread_id(), 1);
    lap(StepStage::contact_work);
  }
  kick_drift(dt, h, pending);  // 1. the balls' kicks and drift; the balls past the sink
  sink_scan(team);
  if (par && books_pending && timed_cuts()) books_cut.mark(thread_id(), 2);
  sync(team, StepStage::ball_pass, StepStage::wait_ball_pass);
  if (master) {  // 2. serial: the last step's books (team), bodies' half step, neighbours
    lap(par ? StepStage::wait_ball_pass : StepStage::ball_pass);
    if (par && books_pending) {
      plan_timed_cuts(team);  // the next step's cuts, from this step's clocks
      account_serial(step_diss, false);
      series_books(step_diss);
      lap(StepStage::books);
    }
    if (closed_events.size() >= kFlushEvents) flush_events();
    sink_mark(dt, h, team);            // balls past the discharge plane (reads step n's force)
    std::size_t touching = 0;
    for (int k = 0; k < team_size; ++k)
      touching += touched[static_cast<std::size_t>(k)].bb.size() + touched[static_cast<std::size_t>(k)].bw.size();
    if (par) serial_sums = touching < kSerialSumsPairs;
    if (++chunk_step == chunk_timed_from) {  // the adaptive team's measure starts
      chunk_t0 = std::chrono::steady_clock::now();
      chunk_work = 0.0;
    }
    chunk_work += static_cast<double>(n()) + kTouchCost * static_cast<double>(touching);
    if (!par || serial_sums) reset_touched_forces();  // scatter_forces' sums start from the weight
    half_step_and_neighbours(dt, team);
    if (par && !rebuild_now && !rebase_now && shares_due(team)) plan_shares(team, false);
    lap(StepStage::live_bins);
  }
  sync(team, StepStage::wait_serial, StepStage::wait_serial);
  if (par && rebase_now) {  // 2b. the ball pairs' bins re-based: the new gaps shared
    const long m = static_cast<long>(bb.size());
    const int tid = thread_id();
    rebase_gaps(m * tid / team, m * (tid + 1) / team);
    sync(team, StepStage::live_bins, StepStage::wait_serial);
    if (master) {
      rebase_bins();
      rebase_now = false;
      plan_shares(team, false);
      lap(StepStage::live_bins);
    }
    sync(team, StepStage::wait_serial, StepStage::wait_serial);
  }
  if (par && rebuild_now) {  // 2b. a rebuild: its candidate search and merge shared
    rebuild_shared(team);
    if (master) {
      rebuild_end();
      book_lost_contacts();
      rebuild_now = false;
      plan_shares(team, true);
      lap(StepStage::rebuild);
    }
    sync(team, StepStage::wait_serial, StepStage::wait_serial);
  }
  if (par) force_clock(true);  // 3. the force pass (timed on a team: plan_shares balances by it)
  contacts_pass(bb, false, dt, team);
  lap(StepStage::force_bb);
  contacts_pass(bw, true, dt, team);
  if (par) force_clock(false);
  sync(team, StepStage::force_bw, StepStage::wait_force);
  if (par && !serial_sums) {  // 4. the sums per ball; the bodies' second half
    gather_forces();
  } else if (master) {
    scatter_forces();
    if (par) full_step_velocities(0, n());
  }
  lap(StepStage::sums);
  if (master) {
    body_torques();
    bodies_full_step(dt);
    ++steps;
    lap(StepStage::bodies_full);
  }
  step_diss = 0.0;
  if (par) {  // team: the contacts' work in the next step's first phase, their books in its serial part
    sync(team, StepStage::sums, StepStage::wait_sums);
  } else {  // 5. one thread: work and books together
    account_serial(step_diss, true);
    series_books(step_diss);
    lap(StepStage::books);
  }
}

// A run of `count` steps on a team of `nt` threads, in one parallel region (no fork per
// step), four barriers per step (and four more at a rebuild).
void Simulation::Impl::run_team(std::int64_t count, int nt, bool pending) {
  team_count = count;
  team_pending = pending;
  threads_now = nt;
  barrier.reset(nt);
  tsan_release(&tsan_sync);  // fork: libgomp's hand-over is invisible to ThreadSanitizer
#pragma omp parallel num_threads(threads_now)
  {
    tsan_acquire(&tsan_sync);
    prof_region_begin();
    const FpTrapScope trap;  // Debug: each team thread stops at a NaN's birth
    const std::int64_t n_steps = team_count;
    const bool first_pending = team_pending;
#ifdef _OPENMP
    const int team = omp_get_num_threads();
#else
    const int team = 1;
#endif
    double step_diss = 0.0;
    for (std::int64_t s = 0; s < n_steps; ++s) one_step(team, first_pending || s > 0, s > 0, step_diss);
    if (team > 1) {  // the last step's work and books
      account_pass(bb, false);
      account_pass(bw, true);
      sync(team, StepStage::contact_work, StepStage::wait_work);
      if (thread_id() == 0) {
        account_serial(step_diss, false);
        series_books(step_diss);
        lap(StepStage::books);
      }
    }
    prof_region_end();
    tsan_release(&tsan_sync);  // join
  }
  tsan_acquire(&tsan_sync);
}

// `count` steps on the team or on the calling thread; `pending`: the previous step's second
// kick is still to be made (a chunk continuing a run).
void Simulation::Impl::run_chunk(std::int64_t count, bool team, bool pending) {
  if (prof_on) {
    prof_total.steps += count;
    if (team && threads > 1) prof_total.steps_on_team += count;
    ++prof_total.regions;
  }
  if (team) {
    run_team(count, threads, pending);
  } else {
    prof_region_begin();
    double step_diss = 0.0;
    for (std::int64_t s = 0; s < count; ++s) one_step(1, pending || s > 0, false, step_diss);
    prof_region_end();
  }
}

// `count` steps. Between runs the state is as after a full step (full-step velocities);
// within a run each step's second kick is fused into the next step's ball pass, across
// chunks too. Team and one thread give the same bits, so the adaptive team may switch
// between them at any step (wall time decides how fast, never what).
void Simulation::Impl::run(std::int64_t count) {
  if (count <= 0) return;
  const FpTrapScope trap;  // Debug builds: SIGFPE at the first NaN, division by zero or overflow
  if (!prepared) prepare();
  const bool par = threads > 1 && n() + static_cast<int>(bb.size() + bw.size()) > set.min_parallel_items;
  if (!par || !set.adaptive_team) {
    run_chunk(count, par, false);
  } else {
    for (std::int64_t done = 0; done < count;) {
      const std::int64_t k = std::min<std::int64_t>(set.team_chunk_steps, count - done);
      const bool team = way.next_on_team();
      chunk_work = 0.0;
      chunk_step = 0;
      chunk_timed_from = 1 + k / 4;
      chunk_t0 = std::chrono::steady_clock::now();
      run_chunk(k, team, done > 0);
      const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - chunk_t0).count();
      way.measured(team, chunk_work > 0.0 ? wall / chunk_work : wall / static_cast<double>(k));
      done += k;
    }
  }
  finish_kick(0.5 * set.time_step_s);
  flush_events();
}

}  // namespace milltwin::dem
