// Private: the engine's shared state (Simulation::Impl) — data and declarations only. Each
// stage of the step is defined in its own file:
//   team.hpp/.cpp        the parallel team's barrier
//   contact_list.*       the candidate pairs and the merge of a rebuild
//   bodies.cpp           the bodies (body_state.hpp): every branch on a body's motion
//   neighbours.cpp       the neighbour lists: candidate searches, spatial sort, live bins
//   rebuild.cpp          the rebuild's order: serial head, the team's shared part, serial tail
//   partition.cpp        the team's balanced shares of the force pass and the sums
//   profile.cpp          the step profile (step_profile.hpp)
//   forces.cpp           the force pass and the sums of forces
//   books.cpp            energy books, events (to the event sink), screening, series
//   integrator.cpp       velocity Verlet's kicks and drift
//   sink.cpp             the discharge plane: balls leaving, their books, their removal
//   stepper.cpp          preparation and the step: the only caller of every stage
//   simulation.cpp       the public face
// Stages depend on this header and the data headers only, never on each other.
#pragma once

#include <array>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <tuple>
#include <vector>

#include "body_state.hpp"
#include "contact_list.hpp"
#include "timed_cut.hpp"
#include "way_choice.hpp"
#include "milltwin/dem/simulation.hpp"
#include "milltwin/dem/step_profile.hpp"
#include "team.hpp"

namespace milltwin::dem {

struct Simulation::Impl {
  using ContactList = detail::ContactList;
  using BodyState = detail::BodyState;
  using LostContact = detail::LostContact;

  SimulationSettings set;
  MaterialTable table;
  int threads = 1;
  // Some pair of the table runs a sub-model with per-contact state (the epsd rolling
  // spring, the thornton normal spring, JKR cohesion): the books and the force pass keep
  // ContactCold's second line; else it stays zero and is never touched.
  bool sub_models = false;

  // --- balls, hot state (SoA, internal order: canonical, see prepare())
  std::vector<Vec3> x, v, w, f, tq;
  std::vector<double> radius, mass, inv_mass, inertia, inv_inertia;
  // --- balls, cold
  std::vector<int> material, id;   // id: creation order
  std::vector<int> rank;           // canonical rank (the order after prepare()): breaks ties of the spatial sort
  std::vector<int> index_of_id;    // id -> internal index
  std::vector<double> dissipated_J;  // per ball (internal index)
  std::vector<Vec3> x_at_rebuild;
  std::vector<double> disp2;         // squared displacement since the rebuild (this step's drift)
  // A team's full-step velocities (v + the deferred half kick) of the balls with touching
  // contacts, written by the sums: the contacts' work reads them while the next ball pass
  // changes v and w.
  std::vector<Vec3> v_full, w_full;

  // --- bodies and their primitives (flattened)
  std::vector<BodyState> bodies;
  std::vector<Primitive> prims;       // as given (the body's frame at its start)
  std::vector<Primitive> prims_world; // where they are now (updated with the bodies' poses)
  std::vector<int> prim_body;

  // --- contacts: two lists (ball–ball, ball–wall) of candidate pairs, sorted by (a, b)
  ContactList bb, bw;
  ContactList scratch, scratch_bw;    // the rebuild's targets (the lists before the last rebuild, reused)
  std::vector<LostContact> lost;      // the last rebuild's lost contacts, for the books

  // --- scratch of the neighbour search (kept to avoid allocation at each rebuild)
  std::vector<int> cell_head;  // at a rebuild: the first ball of each cell (balls are in cell order)
  struct PrimBox {
    Vec3 lo, hi;
    bool bounded = false;
  };
  std::vector<PrimBox> prim_box;  // at a rebuild: boxes of the bounded walls, grown by ball and skin
  double live_margin = 0;         // see ContactList::grow_live
  std::vector<double> prim_disp;  // per wall: bound on its displacement since the rebuild (its body's)
  std::vector<std::tuple<long, int, int>> sort_keys;  // spatial sort: (cell, rank, index)
  std::vector<int> perm, inv_perm, contact_order;
  std::vector<double> thread_max;  // per thread: largest squared displacement since the rebuild, [+1] speed
  // Re-based bins of the ball pairs (see rebase_bb): the bound on any ball's travel since
  // (the sum of the steps' largest speed times dt) and whether the bins are re-based.
  double bb_travel = 0;
  bool bb_rebased = false;
  static constexpr int kRebaseBins = 2;
  // Reused buffers of the permutations (one per element type).
  std::vector<Vec3> buf_vec3;
  std::vector<double> buf_double;
  std::vector<int> buf_int;
  std::vector<std::uint8_t> buf_u8;
  std::vector<detail::ContactCold> buf_cold;
  struct PairKCache {
    int ipc = -1;
    double ri = 0, rj = 0, mi = 0, mj = 0;
    detail::PairK k;
  };
  // The rebuild's shared part: each thread's candidates for its range of balls, what its
  // part of the merge lost, its PairK cache; the cell grid (rebuild_begin) they search.
  struct alignas(64) RebuildPart {
    detail::Candidates bb, bw;
    std::vector<LostContact> lost_bb, lost_bw;
    PairKCache pk;
  };
  std::vector<RebuildPart> rebuild_parts;
  std::array<long, 3> grid_d{};
  bool rebuild_now = false;  // team: the master's rebuild test, read by every thread after the barrier

  // Per thread: the pairs its share of the force pass found touching or just separated,
  // in increasing index. Static schedules give thread t the t-th chunk, so reading the
  // lists in thread order visits the pairs in index order, whatever the thread count.
  // A touching contact's terms of the serial sums (touch_sums), packed by the team's
  // account_pass in its touched list's order so that the master's loop reads them in
  // sequence; `k` and kClosed alone: a separation, booked from the list.
  struct PackedWork {
    detail::ContactWork e;
    int a = 0, b = 0;  // the balls, or the ball and the wall's body
    int k = 0;
    std::uint8_t fl = 0;
  };
  struct alignas(64) Touched {
    std::vector<int> bb, bw;
    std::vector<int> sink;  // balls of this thread's range past the sink this step (sink_scan)
    std::vector<PackedWork> wbb, wbw;
  };
  std::vector<Touched> touched;
  int team_size = 1;  // threads of the last force pass
  int touched_lists = 1;  // threads whose touched lists hold the step before (plan_shares)
  char tsan_sync = 0;  // the address ThreadSanitizer's annotations of the region's fork and join use

  // --- time and books
  double t = 0;
  std::int64_t steps = 0;
  bool prepared = false;
  std::int64_t rebuilds = 0;
  Dissipation diss;
  double work_total_J = 0;
  std::int64_t steps_per_sample = 1;
  std::int64_t win_steps = 0;
  double win_diss_J = 0;
  std::vector<SeriesSample> series;
  EventStatistics event_stats;
  // exact screening (begin_window, screen_event)
  struct Part {
    int window;
    double J;
    int next;
  };
  int screen_window = 0;
  std::vector<Part> parts;
  std::vector<ScreeningWindow> screened_by_window;
  // The event sink: events closed by the books, handed on between steps (flush_events)
  // to the kept log and the streamed file.
  std::vector<ContactEvent> closed_events;
  std::vector<ContactEvent> event_log;
  struct FileCloser {
    void operator()(std::FILE* f) const { std::fclose(f); }
  };
  std::unique_ptr<std::FILE, FileCloser> event_file;  // streamed event log, if open
  std::string event_file_path;

  // --- the discharge plane (sink.hpp): balls marked leaving in a step's serial part
  // (their energy booked), taken out of the arrays before that step's neighbour lists
  bool sink_on = false;
  SinkSettings sink;
  SinkAccount sink_acc;
  std::vector<std::uint8_t> leaving;
  bool leaving_any = false;

  // --- the team of a run (run_team reads its arguments from members: libgomp hands the
  // region only `this`, its one hand-over ThreadSanitizer cannot see, see docs/dem.md)
  detail::TeamBarrier barrier;
  std::int64_t team_count = 0;
  bool team_pending = false;
  int threads_now = 1;
  // adaptive team (SimulationSettings::adaptive_team): each way's seconds per unit of
  // work, the work of a step being its balls + kTouchCost per touching pair (so that a
  // chunk that met a jam does not read as a slow way), and the choice (way_choice.hpp)
  detail::WayChoice way;
  double chunk_work = 0;  // the running chunk's work (the master's serial part adds each step's)
  // A chunk is timed from its step chunk_timed_from on: its first quarter warms the caches
  // of the way it runs (a team after one thread finds the data in the other core's cache
  // and its second thread asleep, ~2x slower for the first few hundred steps).
  std::int64_t chunk_step = 0, chunk_timed_from = 0;
  std::chrono::steady_clock::time_point chunk_t0;

  // --- the step profile (step_profile.hpp; profile.cpp): per thread, the clock at the
  // last stage boundary and the time per stage; off unless set_step_profile(true)
  bool prof_on = false;
  struct alignas(64) ProfThread {
    std::int64_t last_ns = 0, region_wall0_ns = 0;
    double region_cpu0_s = 0;
    StepProfile::Thread acc;
  };
  std::vector<ProfThread> prof;
  StepProfile prof_total;
  // The time since this thread's last boundary goes to `stage`.
  void lap(StepStage stage) {
    if (prof_on) lap_now(stage);
  }
  void lap_now(StepStage stage);
  void prof_region_begin();
  void prof_region_end();

  explicit Impl(const SimulationSettings& s, MaterialTable tab);
  int n() const { return static_cast<int>(x.size()); }

  // --- stepper.cpp: preparation and the step
  void prepare();
  void run(std::int64_t count);
  void run_chunk(std::int64_t count, bool team, bool pending);
  void one_step(int team, bool pending, bool books_pending, double& step_diss);
  void run_team(std::int64_t count, int nt, bool pending);
  void half_step_and_neighbours(double dt, int team);
  // The team's barrier; with the profile on, the time before it goes to `before` and the
  // wait to `wait`.
  void sync(int team, StepStage before, StepStage wait) {
    if (!prof_on) {
      if (team > 1) barrier.wait(team);
      return;
    }
    lap_now(before);
    if (team <= 1) return;
    const int how = barrier.wait(team);
    prof_count_wait(how);
    lap_now(wait);
  }
  void prof_count_wait(int how);

  // --- partition.cpp: the team's shares of the force pass (words of the live bits) and
  // of the sums (balls), thread t's from share[t] to share[t + 1]
  std::vector<long> share_bb, share_bw;
  // A pair touching at the last step against a live candidate's distance test, in the
  // cost of a step's work (the shares' estimate, the adaptive team's measure).
  static constexpr int kTouchCost = 16;
  std::vector<int> share_cost;
  std::vector<long> share_cut;  // the cut of the two lists' words, one sequence
  // Per thread: its last force pass's estimated cost and measured time, and its running
  // seconds per unit of cost (0: none yet), which plan_shares balances the cut by.
  struct alignas(64) ForceTime {
    double start_s = 0, took_s = 0, s_per_cost = 0;
    long cost = 0;
  };
  std::vector<ForceTime> force_time;
  // The team's runs of the last step's books (account_pass: each touched list's entries)
  // and its ranges of balls in the sums (gather_forces), cut by time: the data a contact's
  // work reads, and a ball's terms, sit in one core's cache or the other's, so equal
  // counts are not equal times. From kSerialSumsPairs touched pairs on (timed_cuts()) each
  // thread clocks its run and its ball pass, and its sums, and the master moves both cuts
  // so that the threads end each phase together (plan_timed_cuts); below it, equal counts.
  detail::TimedCut books_cut, sums_cut;
  bool timed_cuts() const { return !serial_sums; }  // the team shares the sums: a large bed
  void plan_timed_cuts(int team);
  void plan_shares(int team, bool after_rebuild);
  void force_clock(bool start);
  // Between rebuilds the shares stay valid (the lists' words and the balls do not change)
  // and are planned again every kReplanSteps steps; at once when they no longer cover the
  // lists (a rebuild on one thread, another team size).
  static constexpr int kReplanSteps = 8;
  int planned_team = 0, steps_since_plan = 0;
  std::size_t planned_bb_words = 0, planned_bw_words = 0;
  long planned_balls = 0;
  bool shares_due(int team) {
    return ++steps_since_plan >= kReplanSteps || team != planned_team || bb.live.size() != planned_bb_words ||
           bw.live.size() != planned_bw_words || n() != planned_balls;
  }

  // --- bodies.cpp (Impl's part): the walls where their bodies are now, the bodies' half step
  void update_world_primitives();
  void bodies_half_step(double dt, double& rebuild_disp, double& walls_disp);
  void bodies_full_step(double dt);

  // --- neighbours.cpp
  void rebuild();  // fills `lost`; on the calling thread
  void rebuild_begin();                // serial: the spatial sort, the cell grid, the walls' boxes
  void rebuild_shared(int team);       // every thread of the team: candidates and merge of its balls
  void rebuild_end();                  // serial: the lists' bins, references
  void ball_pair_grid();
  void wall_boxes();
  void ball_pair_candidates(int i0, int i1, detail::Candidates& out, PairKCache& cache);
  void wall_candidates(int i0, int i1, detail::Candidates& out);
  void spatial_sort(const Vec3& lo, double cell, const std::array<long, 3>& d);
  void rename_contacts(ContactList& L, bool ball_pairs);
  void grow_live_after_step(double max_disp, double max_speed2, double walls_disp);
  void rebase_bb();
  void rebase_gaps(long k0, long k1);
  void rebase_bins();
  bool rebase_now = false;  // team: the master's grow_live asks the team for a re-base
  const PairConstants* pc_bb_base() const { return &table.ball_ball(0, 0); }
  const PairConstants* pc_bw_base() const { return &table.ball_wall(0, 0); }
  int pair_index_bb(int i, int j) const;
  int pair_index_bw(int i, int p) const;
  detail::PairK pair_k_bb(int ipc, int i, int j, PairKCache& c) const;

  // --- forces.cpp
  void contacts_pass(ContactList& L, bool wall, double dt_hist, int team = 1);
  void ball_ball(std::size_t k, double dt_hist);
  void ball_wall(std::size_t k, double dt_hist);
  void add_touching_forces(int i0, int i1);
  void scatter_forces();
  void gather_forces();
  void full_step_velocities(int i0, int i1);
  // A team's sums this step: by the master alone (scatter_forces; the team waits) when the
  // last step touched fewer than kSerialSumsPairs pairs, else shared (gather_forces): at
  // tens of contacts the shared sums cost more in cache lines moved between the cores than
  // the master's scatter takes. Either gives the same bits.
  static constexpr std::size_t kSerialSumsPairs = 1024;
  bool serial_sums = true;
  void reset_touched_forces();
  void body_torques();

  // --- books.cpp
  void book_lost_contacts();
  double release_springs(detail::ContactCold& c);
  void close_event(detail::ContactCold& c, int a, int b, bool wall);
  void screen_event(const detail::ContactCold& c, double mean_force_N);
  void begin_window();
  void close_open_events();
  template <bool FromFull>
  detail::ContactWork contact_work(const ContactList& L, std::size_t k, bool wall, double dt, double h) const;
  void account_pass(ContactList& L, bool wall);
  void account_serial(double& step_diss, bool one_thread);
  void book_separation(ContactList& L, std::size_t k, bool wall, double& step_diss);
  void touch_record(ContactList& L, std::size_t k, const detail::ContactWork& ew);
  void touch_sums(const detail::ContactWork& ew, int a, int b, bool wall, std::uint8_t fl, double& step_diss);
  void series_books(double step_diss);
  void flush_events();
  EnergyState energy() const;
  EnergyState energy_before_start() const;

  // --- sink.cpp
  void sink_scan(int team);                       // each thread after its drift: the balls leaving
  void sink_mark(double dt, double h, int team);  // serial, after the drift, before the force reset: step n's force still in f
  bool sink_remove();                   // before the neighbour lists; true when balls left (a rebuild follows)

  // --- integrator.cpp
  Vec3 kick_v(std::size_t i, double h) const { return f[i] * (h * inv_mass[i]); }
  Vec3 kick_w(std::size_t i, double h) const { return tq[i] * (h * inv_inertia[i]); }
  template <bool Pending>
  double kick_drift_pairs(long pairs, double dt, double h, double& vm2);
  void kick_drift(double dt, double h, bool pending);
  void finish_kick(double h);
};

}  // namespace milltwin::dem
