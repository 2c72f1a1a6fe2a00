// The engine's step. Velocity Verlet (kick–drift–force–kick); forces that depend on
// velocity (damping, tangential increments) see the half-step velocities, as in LIGGGHTS.
// Energy accounting uses the identity of velocity Verlet: over a run, the change of
// kinetic energy equals the sum over steps of F_k . v_k dt, with F_k the force of step k and
// v_k the full-step velocity after its second kick. Each contact's force is split into its
// components and each component's work F_c . u_k dt (u_k the relative velocity at the
// contact) is booked to its mechanism, so the books close to rounding, apart from the
// Hertz spring's own discretisation error and one half step at each end of a run.
#include "milltwin/dem/simulation.hpp"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <numeric>
#include <string>
#include <thread>
#include <tuple>
#include <type_traits>

#ifdef _OPENMP
#include <omp.h>
#endif

#include "milltwin/dem/contact_model.hpp"
#include "surface_contact_inline.hpp"

namespace milltwin::dem {

namespace {

constexpr double kPi = 3.14159265358979323846;

// Candidate pairs of a ball and a partner (ball or wall primitive), structure of arrays:
// what the force pass reads and writes every step is in compact arrays of its own; the
// books' inputs (written only for touching pairs) and the event records (touched once a
// step for touching pairs) are apart, so a non-touching candidate costs a few bytes.
enum : std::uint8_t {
  kTouch = 1,    // touching at this step's force pass
  kActive = 2,   // an event is open (touching at the last step)
  kSliding = 4,  // at the Coulomb limit at this step
  kClosed = 8,   // was active, separated at this step
};

// Written by the force pass of a touching pair, read by the books.
struct ContactOut {
  Vec3 n;                   // unit normal from a towards b
  Vec3 damp_n, damp_t;      // damping parts of the force on a (damp_t = 0 while sliding)
  Vec3 spring_t;            // the rest of the tangential force (all of it while sliding)
  Vec3 roll_a, roll_b;      // rolling-friction torques on a and b; wall pairs: roll_b is the contact point
  double f_hertz_N = 0;
  double u_n_J = 0, u_t_new_J = 0;
  double body_torque_Nm = 0;  // wall pairs: torque of the ball on the body about its axis
};

// Persistent per pair: spring energy at the last step and the running event.
struct ContactCold {
  double u_t_J = 0;
  double ev_start_s = 0;
  std::int64_t ev_steps = 0;
  double ev_force_sum_N = 0, ev_force_max_N = 0, ev_dissipated_J = 0;
  // exact screening: the event's dissipation since the current window (ev_win) began,
  // and its parts in earlier windows (a chain in Impl::parts; -1: none)
  double ev_win_J = 0;
  int ev_win = 0;
  int ev_parts = -1;
};

// This step's work of each force component (J), written in parallel, summed serially.
struct ContactWork {
  double nd = 0, td = 0, sl = 0, roll = 0, total = 0, work = 0;
};

// A candidate's constants that depend on its balls, computed at the rebuild: R* and the
// damping coefficients' factors c = c0 (R* d_n)^(1/4) (c0 = -2 sqrt(5/6) beta sqrt(k Y m*),
// k Y = 2 Y* normal, 8 G* tangential), so the contact law takes one square root for both
// coefficients and no division for R* and m*.
struct PairK {
  double r_eff = 0, cn0 = 0, ct0 = 0;
};

struct ContactList {
  std::vector<int> a, b, pc;          // ball (internal index); ball (a < b) or primitive; pair constants
  std::vector<PairK> pk;              // per candidate, set at the rebuild
  std::vector<double> rs2;            // ball pairs: (r_a + r_b)^2, the force pass's first test; walls: 0
  std::vector<std::uint8_t> flags;
  std::vector<Vec3> disp;             // tangential displacement (m), persistent
  std::vector<Vec3> fa, ta, tb;       // force on a, torques on a and b (b: ball pairs only)
  std::vector<ContactOut> out;
  std::vector<ContactCold> cold;
  std::vector<ContactWork> e;
  std::vector<int> off, ent;          // CSR: per ball, entries (pair index * 2 + side)
  // Live candidates. A candidate whose gap at the rebuild exceeds how far the pair can have
  // closed since (twice the largest ball displacement; ball–wall: that plus the walls'
  // displacement bound) is apart and was apart at the last step: the force pass would
  // only find so. Candidates are binned by that gap at the rebuild, the bins' bits are
  // set as the bound grows, and the force pass visits the set bits only (in index order).
  static constexpr int kGapBins = 8;  // bins of positive gaps; bin 0: touching or active at the rebuild
  std::vector<double> gap0;           // at the rebuild (ball pairs: or at the re-base, rebase_bb): gap (m); <= 0 for touching or active pairs
  std::vector<int> bin_items;         // candidates by bin
  std::array<int, kGapBins + 2> bin_start{};
  double bin_width = 0;
  int live_bins = 0;                  // bins [0, live_bins) are live
  std::vector<std::uint64_t> live;    // bit k: candidate k is visited by the force pass

  std::size_t size() const { return a.size(); }
  // The per-step slots (fa, ta, tb, out, e) are read only for pairs touching at this
  // step, which the force pass has just written: a rebuild only sizes them (size_slots)
  // instead of zeroing ~250 bytes per candidate.
  void clear() {
    a.clear(); b.clear(); pc.clear(); pk.clear(); rs2.clear(); flags.clear(); disp.clear(); cold.clear(); gap0.clear();
  }
  void push_candidate(int ia, int ib, int ipc, const PairK& k, double r2, double gap) {
    a.push_back(ia); b.push_back(ib); pc.push_back(ipc); pk.push_back(k); rs2.push_back(r2);
    flags.push_back(0);
    disp.emplace_back();
    cold.emplace_back();
    gap0.push_back(gap);
  }
  // After the merge (flags known): bin the candidates by gap0; none live yet.
  void bin_by_gap(double skin) {
    const std::size_t m = a.size();
    bin_width = skin / kGapBins;
    const double inv_w = 1.0 / bin_width;
    auto bin_of = [&](std::size_t k) {
      if (gap0[k] <= 0.0 || (flags[k] & kActive)) return 0;
      return 1 + std::min(kGapBins - 1, static_cast<int>(gap0[k] * inv_w));
    };
    bin_start.fill(0);
    for (std::size_t k = 0; k < m; ++k) ++bin_start[static_cast<std::size_t>(bin_of(k)) + 1];
    for (int q = 0; q <= kGapBins; ++q) bin_start[static_cast<std::size_t>(q) + 1] += bin_start[static_cast<std::size_t>(q)];
    std::array<int, kGapBins + 2> fill = bin_start;
    bin_items.resize(m);
    for (std::size_t k = 0; k < m; ++k)
      bin_items[static_cast<std::size_t>(fill[static_cast<std::size_t>(bin_of(k))]++)] = static_cast<int>(k);
    live.assign((m + 63) / 64, 0);
    live_bins = 0;
  }
  // Makes live every bin whose smallest gap may be within `closing` (m); `margin` covers
  // the rounding of the gaps and displacements.
  void grow_live(double closing, double margin) {
    while (live_bins <= kGapBins &&
           (live_bins == 0 || static_cast<double>(live_bins - 1) * bin_width <= closing + margin)) {
      const auto q = static_cast<std::size_t>(live_bins);
      for (int e = bin_start[q]; e < bin_start[q + 1]; ++e) {
        const auto k = static_cast<std::size_t>(bin_items[static_cast<std::size_t>(e)]);
        live[k >> 6] |= std::uint64_t{1} << (k & 63);
      }
      ++live_bins;
    }
  }
  void size_slots() {
    const std::size_t m = a.size();
    fa.resize(m); ta.resize(m); tb.resize(m); out.resize(m); e.resize(m);
  }
  void swap(ContactList& o) {
    a.swap(o.a); b.swap(o.b); pc.swap(o.pc); pk.swap(o.pk); rs2.swap(o.rs2); flags.swap(o.flags); disp.swap(o.disp);
    fa.swap(o.fa); ta.swap(o.ta); tb.swap(o.tb); out.swap(o.out); cold.swap(o.cold); e.swap(o.e);
    off.swap(o.off); ent.swap(o.ent); gap0.swap(o.gap0);
  }
};

struct BodyState {
  BodySettings s;
  Vec3 axis;           // unit
  double angle_rad = 0;
  double speed_rad_s = 0;       // full-step speed (after the second kick)
  double speed_half_rad_s = 0;  // speed used by the force pass
  double cos_a = 1, sin_a = 0;
  double angle_at_rebuild = 0;
  double reach_m = 0;           // farthest distance of its walls from the axis
  double disp_bound_m = 0;      // bound on its walls' displacement since the rebuild
  double ball_torque_Nm = 0;    // this step
  double motor_torque_Nm = 0;   // this step
  BodyAccount account;
  // lateral play (responsive): offset u of the axis, its velocity (full and half step),
  // the balls' force on the body perpendicular to the axis and the spring–damper's force
  bool lateral = false;
  Vec3 u, vu, vu_half, f_balls, f_sd, u_rb;
  Vec3 axis_at() const { return lateral ? s.axis_point_m + u : s.axis_point_m; }
  // The lateral spring–damper and stop on the offset u moving at vel: elastic part into
  // f_el, damping part into f_damp (their sum acts on the moving mass).
  void lateral_forces(const Vec3& uu, const Vec3& vel, Vec3& f_el, Vec3& f_damp) const {
    f_el = uu * (-s.lateral_stiffness_N_per_m);
    f_damp = vel * (-s.lateral_damping_N_s_per_m);
    const double r = norm(uu);
    if (s.lateral_stop_stiffness_N_per_m > 0.0 && r > s.lateral_clearance_m) {
      const Vec3 n = uu * (1.0 / r);
      f_el -= n * (s.lateral_stop_stiffness_N_per_m * (r - s.lateral_clearance_m));
      f_damp -= n * (s.lateral_stop_damping_N_s_per_m * dot(vel, n));
    }
  }
  double lateral_elastic_J() const {
    double e = 0.5 * s.lateral_stiffness_N_per_m * norm2(u);
    const double r = norm(u);
    if (s.lateral_stop_stiffness_N_per_m > 0.0 && r > s.lateral_clearance_m)
      e += 0.5 * s.lateral_stop_stiffness_N_per_m * (r - s.lateral_clearance_m) * (r - s.lateral_clearance_m);
    return e;
  }
  Vec3 perp(const Vec3& f) const { return f - axis * dot(f, axis); }
  // prescribed motion: pose world = T + R q (R by columns), the velocity field
  // v(P) = p_dot + wc x (P - o1) + ws x (P - o2) at the half step and at the full step,
  // the pose at the last rebuild and the walls' bounding spheres (for the skin test)
  struct Kin {
    Vec3 p_dot, wc, ws, o1, o2;
  };
  Vec3 R[3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  Vec3 T;
  Kin kin_half, kin_full;
  Vec3 R_rb[3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  Vec3 T_rb;
  std::vector<std::pair<Vec3, double>> bounds;
  // series accumulators
  double win_work_J = 0, win_motor_J = 0, win_speed_sum = 0, win_torque_sum = 0;
};

// ThreadSanitizer annotations of libgomp's fork and join (see Impl::run_team); nothing in
// other builds.
#if defined(__SANITIZE_THREAD__)
extern "C" void __tsan_acquire(void* addr);
extern "C" void __tsan_release(void* addr);
inline void tsan_acquire(void* p) { __tsan_acquire(p); }
inline void tsan_release(void* p) { __tsan_release(p); }
#else
inline void tsan_acquire(void*) {}
inline void tsan_release(void*) {}
#endif

void add_bits(std::uint64_t& h, double v) {
  std::uint64_t u;
  std::memcpy(&u, &v, sizeof u);
  for (int i = 0; i < 8; ++i) {
    h ^= (u >> (8 * i)) & 0xffu;
    h *= 1099511628211ull;
  }
}

double primitive_reach(const Primitive& p, const Vec3& axis_point, const Vec3& axis) {
  auto dist_axis = [&](const Vec3& q) {
    const Vec3 d = q - axis_point;
    return norm(d - axis * dot(d, axis));
  };
  switch (p.kind) {
    case PrimitiveKind::plane: return 0.0;  // along the axis: invariant under the rotation
    case PrimitiveKind::disk:
    case PrimitiveKind::annulus: return dist_axis(p.point_m) + p.radius_m;
    case PrimitiveKind::cylinder_inside:
      return std::max(dist_axis(p.point_m), dist_axis(p.point_m + p.direction * p.length_m)) + p.radius_m;
    case PrimitiveKind::capsule: return std::max(dist_axis(p.point_m), dist_axis(p.point_b_m)) + p.radius_m;
    case PrimitiveKind::sphere: return dist_axis(p.point_m) + p.radius_m;
    case PrimitiveKind::frustum:
      return std::max(dist_axis(p.point_m), dist_axis(p.point_m + p.direction * p.length_m)) + std::max(p.radius_m, p.radius_b_m);
  }
  return 0.0;
}

// The pose and velocity field of a prescribed body at time t (geometry.hpp's formula).
void prescribed_pose(const BodyState& b, double t, Vec3 R[3], Vec3& T, BodyState::Kin& k) {
  const PrescribedMotion& m = b.s.prescribed;
  const Vec3 su = normalized(m.spin_axis), cu = normalized(m.carrier_axis);
  const double as = m.spin_speed_rad_s * t, ac = m.carrier_speed_rad_s * t;
  const double cs = std::cos(as), ss = std::sin(as), cc = std::cos(ac), sc = std::sin(ac);
  Vec3 P, Pd;
  const std::size_t nh = std::max(m.path_cos_m.size(), m.path_sin_m.size());
  for (std::size_t h = 0; h < nh; ++h) {
    const double kw = static_cast<double>(h + 1) * m.path_frequency_rad_s;
    const double a = kw * t, ca = std::cos(a), sa = std::sin(a);
    const Vec3 vc = h < m.path_cos_m.size() ? m.path_cos_m[h] : Vec3{};
    const Vec3 vs = h < m.path_sin_m.size() ? m.path_sin_m[h] : Vec3{};
    P += vc * (ca - 1.0) + vs * sa;
    Pd += (vc * (-sa) + vs * ca) * kw;
  }
  for (const PrescribedMotion::Sine& sn : m.sines) {  // a loudspeaker's sines (hopper)
    const double om = 2.0 * kPi * sn.frequency_Hz, a = om * t + sn.phase_rad;
    P += sn.amplitude_m * (std::sin(a) - std::sin(sn.phase_rad));
    Pd += sn.amplitude_m * (om * std::cos(a));
  }
  auto CS = [&](const Vec3& q) { return rotate_about(rotate_about(q, su, cs, ss), cu, cc, sc); };
  R[0] = CS({1, 0, 0});
  R[1] = CS({0, 1, 0});
  R[2] = CS({0, 0, 1});
  const Vec3 sp = m.spin_point_m, cp = m.carrier_point_m;
  const Vec3 c_sp_cp = rotate_about(sp - cp, cu, cc, sc);  // C (sp - cp)
  T = P + cp + c_sp_cp - CS(sp);
  k.p_dot = Pd;
  k.wc = cu * m.carrier_speed_rad_s;
  k.ws = rotate_about(su, cu, cc, sc) * m.spin_speed_rad_s;
  k.o1 = P + cp;
  k.o2 = P + cp + c_sp_cp;
}

// A sphere (local centre, radius) bounding a (bounded) primitive.
std::pair<Vec3, double> bounding_sphere(const Primitive& p) {
  switch (p.kind) {
    case PrimitiveKind::plane: return {p.point_m, 0.0};  // not allowed on prescribed bodies
    case PrimitiveKind::disk:
    case PrimitiveKind::annulus: return {p.point_m, p.radius_m};
    case PrimitiveKind::cylinder_inside:
      return {p.point_m + p.direction * (0.5 * p.length_m), std::hypot(0.5 * p.length_m, p.radius_m)};
    case PrimitiveKind::capsule:
      return {(p.point_m + p.point_b_m) * 0.5, 0.5 * norm(p.point_b_m - p.point_m) + p.radius_m};
    case PrimitiveKind::sphere: return {p.point_m, p.radius_m};
    case PrimitiveKind::frustum:
      return {p.point_m + p.direction * (0.5 * p.length_m), std::hypot(0.5 * p.length_m, std::max(p.radius_m, p.radius_b_m))};
  }
  return {p.point_m, 0.0};
}

}  // namespace

Status validate(const SimulationSettings& s) {
  auto bad = [](const std::string& f, const std::string& w) -> Status { return Error{"simulation." + f + " " + w}; };
  if (!(s.time_step_s > 0.0) || !std::isfinite(s.time_step_s)) return bad("time_step_s", "must be > 0");
  if (!std::isfinite(norm(s.gravity_m_per_s2))) return bad("gravity_m_per_s2", "must be finite");
  if (!(s.skin_m > 0.0) || !std::isfinite(s.skin_m)) return bad("skin_m", "must be > 0");
  if (s.threads < 0) return bad("threads", "must be >= 0 (0: OpenMP's default)");
  if (s.min_parallel_items < 0) return bad("min_parallel_items", "must be >= 0");
  if (!(s.series_interval_s >= s.time_step_s)) return bad("series_interval_s", "must be >= time_step_s");
  const auto& e = s.events;
  if (!(e.force_min_N > 0.0 && e.force_max_N > e.force_min_N))
    return bad("events.force_min_N", "must be > 0 and below events.force_max_N");
  if (!(e.duration_min_s > 0.0 && e.duration_max_s > e.duration_min_s))
    return bad("events.duration_min_s", "must be > 0 and below events.duration_max_s");
  if (!(e.bins_per_decade >= 1 && e.bins_per_decade <= 1000)) return bad("events.bins_per_decade", "must be in [1, 1000]");
  if (!(e.screening_force_N > 0.0)) return bad("events.screening_force_N", "must be > 0");
  return Ok{};
}

struct Simulation::Impl {
  SimulationSettings set;
  MaterialTable table;
  int threads = 1;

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

  // --- bodies and their primitives (flattened)
  std::vector<BodyState> bodies;
  std::vector<Primitive> prims;       // as given (the body's frame at its start)
  std::vector<Primitive> prims_world; // where they are now (updated with the bodies' poses)
  std::vector<int> prim_body;

  // --- contacts: two lists (ball–ball, ball–wall) of candidate pairs, sorted by (a, b)
  ContactList bb, bw;
  ContactList scratch;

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
  // Per thread: the pairs its share of the force pass found touching or just separated,
  // in increasing index. Static schedules give thread t the t-th chunk, so reading the
  // lists in thread order visits the pairs in index order, whatever the thread count.
  struct alignas(64) Touched {
    std::vector<int> bb, bw;
  };
  std::vector<Touched> touched;
  int team_size = 1;  // threads of the last force pass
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
  std::vector<ContactEvent> event_log;
  struct FileCloser {
    void operator()(std::FILE* f) const { std::fclose(f); }
  };
  std::unique_ptr<std::FILE, FileCloser> event_file;  // streamed event log, if open
  std::string event_file_path;
  // --- the discharge plane (sink.hpp): balls marked leaving at a step's start (their
  // energy booked), taken out of the arrays before that step's neighbour lists
  bool sink_on = false;
  SinkSettings sink;
  SinkAccount sink_acc;
  std::vector<std::uint8_t> leaving;
  bool leaving_any = false;

  explicit Impl(const SimulationSettings& s, MaterialTable tab)
      : set(s), table(std::move(tab)), event_stats(s.events) {
#ifdef _OPENMP
    threads = s.threads > 0 ? s.threads : omp_get_max_threads();
#else
    threads = 1;
#endif
    thread_max.assign(static_cast<std::size_t>(threads) * 8, 0.0);
    touched.resize(static_cast<std::size_t>(threads));
    steps_per_sample = std::max<std::int64_t>(1, std::llround(s.series_interval_s / s.time_step_s));
  }

  int n() const { return static_cast<int>(x.size()); }

  // ---------------------------------------------------------------- preparation
  void prepare() {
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
        list->flags[k] = touching ? static_cast<std::uint8_t>(kTouch | kActive) : std::uint8_t{0};
        list->cold[k].ev_start_s = t;
        list->cold[k].ev_win = screen_window;
      }
    for (auto& b : bodies) b.account.ball_torque_Nm = b.ball_torque_Nm;
    prepared = true;
  }

  // ---------------------------------------------------------------- neighbour lists
  void rebuild() {
    ++rebuilds;
    const int N = n();
    const double skin = set.skin_m;
    // ball–ball candidates via a cell list over the balls' bounding box
    scratch.clear();
    if (N > 1) {
      double rmax = 0;
      Vec3 lo = x[0], hi = x[0];
      for (int i = 0; i < N; ++i) {
        const auto& p = x[static_cast<std::size_t>(i)];
        rmax = std::max(rmax, radius[static_cast<std::size_t>(i)]);
        lo = {std::min(lo.x, p.x), std::min(lo.y, p.y), std::min(lo.z, p.z)};
        hi = {std::max(hi.x, p.x), std::max(hi.y, p.y), std::max(hi.z, p.z)};
      }
      double cell = 2.0 * rmax + skin;
      auto dims = [&](double c) {
        return std::array<long, 3>{static_cast<long>((hi.x - lo.x) / c) + 1, static_cast<long>((hi.y - lo.y) / c) + 1,
                                   static_cast<long>((hi.z - lo.z) / c) + 1};
      };
      auto d = dims(cell);
      // Keep the grid linear in the ball count even when a ball strays far away.
      while (static_cast<double>(d[0]) * static_cast<double>(d[1]) * static_cast<double>(d[2]) > 8.0 * N + 64.0) {
        cell *= 1.5;
        d = dims(cell);
      }
      const long ncell = d[0] * d[1] * d[2];
      spatial_sort(lo, cell, d);
      // The balls are now in cell order, so each cell's balls are one index range
      // (cell_head: the ranges' starts), and the candidates j > i of ball i are in its own
      // cell after it and in the 13 neighbour cells of larger index, visited in increasing
      // index: the same candidates as a full 27-cell search, already sorted.
      cell_head.assign(static_cast<std::size_t>(ncell) + 1, 0);
      for (int i = 0; i < N; ++i) ++cell_head[static_cast<std::size_t>(std::get<0>(sort_keys[static_cast<std::size_t>(i)])) + 1];
      for (long c = 0; c < ncell; ++c) cell_head[static_cast<std::size_t>(c) + 1] += cell_head[static_cast<std::size_t>(c)];
      for (int i = 0; i < N; ++i) {
        const auto si = static_cast<std::size_t>(i);
        const long c = std::get<0>(sort_keys[si]);
        const long cx = c % d[0], cy = (c / d[0]) % d[1], cz = c / (d[0] * d[1]);
        const Vec3 xi = x[si];
        const double ri = radius[si];
        for (long dz = 0; dz <= 1; ++dz) {
          if (cz + dz >= d[2]) continue;
          for (long dy = dz == 0 ? 0 : -1; dy <= 1; ++dy) {
            if (cy + dy < 0 || cy + dy >= d[1]) continue;
            for (long dx = (dz == 0 && dy == 0) ? 0 : -1; dx <= 1; ++dx) {
              if (cx + dx < 0 || cx + dx >= d[0]) continue;
              const long cn = c + (dz * d[1] + dy) * d[0] + dx;
              const int end = cell_head[static_cast<std::size_t>(cn) + 1];
              for (int j = cn == c ? i + 1 : cell_head[static_cast<std::size_t>(cn)]; j < end; ++j) {
                const auto sj = static_cast<std::size_t>(j);
                const double reach = ri + radius[sj] + skin;
                const double d2 = norm2(x[sj] - xi);
                if (d2 < reach * reach) {
                  const int ipc = pair_index_bb(i, j);
                  const double rs = ri + radius[sj];
                  scratch.push_candidate(i, j, ipc, pair_k_bb(ipc, i, j), rs * rs, std::sqrt(d2) - rs);
                }
              }
            }
          }
        }
      }
    }
    merge(bb, scratch, false);
    // ball–wall candidates; bounded walls first by a box around them grown by the largest
    // ball and the skin (with a margin, so it only drops balls the exact test drops)
    scratch.clear();
    double rmax = 0;
    for (int i = 0; i < N; ++i) rmax = std::max(rmax, radius[static_cast<std::size_t>(i)]);
    const double grow = (rmax + skin) * (1.0 + 1e-9) + 1e-12;
    const int np = static_cast<int>(prims.size());
    prim_box.resize(prims.size());
    for (std::size_t p = 0; p < prims.size(); ++p) {
      const Primitive& pr = prims_world[p];
      PrimBox& bx = prim_box[p];
      bx.bounded = pr.kind == PrimitiveKind::capsule || pr.kind == PrimitiveKind::sphere ||
                   pr.kind == PrimitiveKind::disk || pr.kind == PrimitiveKind::annulus || pr.kind == PrimitiveKind::frustum;
      const Vec3 e = pr.kind == PrimitiveKind::capsule   ? pr.point_b_m
                     : pr.kind == PrimitiveKind::frustum ? pr.point_m + pr.direction * pr.length_m
                                                         : pr.point_m;
      const double r = (pr.kind == PrimitiveKind::frustum ? std::max(pr.radius_m, pr.radius_b_m) : pr.radius_m) + grow;
      bx.lo = {std::min(pr.point_m.x, e.x) - r, std::min(pr.point_m.y, e.y) - r, std::min(pr.point_m.z, e.z) - r};
      bx.hi = {std::max(pr.point_m.x, e.x) + r, std::max(pr.point_m.y, e.y) + r, std::max(pr.point_m.z, e.z) + r};
    }
    for (int i = 0; i < N; ++i) {
      const auto si = static_cast<std::size_t>(i);
      const Vec3 c = x[si];
      for (int p = 0; p < np; ++p) {
        const auto sp = static_cast<std::size_t>(p);
        const PrimBox& bx = prim_box[sp];
        if (bx.bounded && (c.x < bx.lo.x || c.x > bx.hi.x || c.y < bx.lo.y || c.y > bx.hi.y || c.z < bx.lo.z ||
                           c.z > bx.hi.z))
          continue;
        SurfaceContact sc;
        if (prims_world[sp].kind == PrimitiveKind::cylinder_inside) {  // let balls near an open end be candidates
          Primitive pr = prims_world[sp];
          pr.point_m -= pr.direction * (radius[si] + skin);
          pr.length_m += 2.0 * (radius[si] + skin);
          sc = detail::surface_contact_inline(pr, c, radius[si]);
        } else if (prims_world[sp].kind == PrimitiveKind::frustum) {  // as if both rims were edges: the nearer distance
          Primitive pr = prims_world[sp];
          pr.edge_a = pr.edge_b = true;
          sc = detail::surface_contact_inline(pr, c, radius[si]);
        } else {
          sc = detail::surface_contact_inline(prims_world[sp], c, radius[si]);
        }
        if (sc.valid && sc.overlap_m > -skin) {
          // A wall is flat and immovable for the contact model (as in EDEM and LIGGGHTS):
          // R* = R, m* = m of the ball.
          const int ipc = pair_index_bw(i, p);
          scratch.push_candidate(i, p, ipc, pair_k(pc_bw_base()[ipc], radius[si], mass[si]), 0.0, -sc.overlap_m);
        }
      }
    }
    merge(bw, scratch, true);
    build_csr(bb, true);
    build_csr(bw, false);
    bb.bin_by_gap(skin);
    bw.bin_by_gap(skin);
    // rounding of the gaps and displacements: far below this, at any scene's scale
    double scale = 0;
    for (int i = 0; i < N; ++i) {
      const Vec3& p = x[static_cast<std::size_t>(i)];
      scale = std::max({scale, std::abs(p.x), std::abs(p.y), std::abs(p.z)});
    }
    for (const Primitive& pr : prims_world)
      scale = std::max({scale, norm(pr.point_m), norm(pr.point_b_m)});
    live_margin = 1e-6 * skin + 1e-12 * scale;
    bb.grow_live(0.0, live_margin);
    bw.grow_live(0.0, live_margin);
    x_at_rebuild = x;
    bb_travel = 0.0;
    bb_rebased = false;
    disp2.assign(static_cast<std::size_t>(N), 0.0);
    prim_disp.assign(prims.size(), 0.0);
    for (auto& b : bodies) {
      b.angle_at_rebuild = b.angle_rad;
      b.u_rb = b.u;
      for (int c = 0; c < 3; ++c) b.R_rb[c] = b.R[c];
      b.T_rb = b.T;
    }
  }

  // Balls are re-sorted at each rebuild by the cell they are in (then by canonical rank),
  // so that neighbours sit close in memory. The order depends only on the state, not on
  // the creation order or the thread count. Contacts follow their balls: pairs are
  // renamed, turned so that a < b (the stored displacement, relative motion of a with
  // respect to b, changes sign when a and b swap) and sorted again for the merge.
  void spatial_sort(const Vec3& lo, double cell, const std::array<long, 3>& d) {
    const int N = n();
    const double inv_cell = 1.0 / cell;
    sort_keys.resize(static_cast<std::size_t>(N));
    for (int i = 0; i < N; ++i) {
      const auto si = static_cast<std::size_t>(i);
      const Vec3& p = x[si];
      const long cx = std::min(d[0] - 1, static_cast<long>((p.x - lo.x) * inv_cell));
      const long cy = std::min(d[1] - 1, static_cast<long>((p.y - lo.y) * inv_cell));
      const long cz = std::min(d[2] - 1, static_cast<long>((p.z - lo.z) * inv_cell));
      sort_keys[si] = {(cz * d[1] + cy) * d[0] + cx, rank[si], i};
    }
    nearly_sorted(sort_keys, std::less<>{});
    bool same = true;
    for (int k = 0; k < N && same; ++k) same = std::get<2>(sort_keys[static_cast<std::size_t>(k)]) == k;
    if (same) return;
    perm.resize(static_cast<std::size_t>(N));
    inv_perm.resize(static_cast<std::size_t>(N));
    for (int k = 0; k < N; ++k) {
      const int old = std::get<2>(sort_keys[static_cast<std::size_t>(k)]);
      perm[static_cast<std::size_t>(k)] = old;
      inv_perm[static_cast<std::size_t>(old)] = k;
    }
    auto apply = [&](auto& arr) {
      auto& copy = scratch_of(arr);
      copy.resize(arr.size());
      for (std::size_t k = 0; k < arr.size(); ++k) copy[k] = arr[static_cast<std::size_t>(perm[k])];
      arr.swap(copy);
    };
    apply(x); apply(v); apply(w); apply(f); apply(tq); apply(radius); apply(mass); apply(inv_mass);
    apply(inertia); apply(inv_inertia); apply(material); apply(id); apply(rank); apply(dissipated_J);
    for (int k = 0; k < N; ++k) index_of_id[static_cast<std::size_t>(id[static_cast<std::size_t>(k)])] = k;
    for (int wl = 0; wl < 2; ++wl) {
      ContactList& L = wl ? bw : bb;
      const std::size_t m = L.size();
      for (std::size_t k = 0; k < m; ++k) {
        L.a[k] = inv_perm[static_cast<std::size_t>(L.a[k])];
        if (wl == 0) {
          L.b[k] = inv_perm[static_cast<std::size_t>(L.b[k])];
          if (L.a[k] > L.b[k]) {
            std::swap(L.a[k], L.b[k]);
            L.disp[k] = -L.disp[k];
          }
        }
      }
      // sort the persistent parts by the new keys (the merge reads only these)
      contact_order.resize(m);
      std::iota(contact_order.begin(), contact_order.end(), 0);
      nearly_sorted(contact_order, [&](int p, int q) {
        const auto sp = static_cast<std::size_t>(p), sq = static_cast<std::size_t>(q);
        return L.a[sp] != L.a[sq] ? L.a[sp] < L.a[sq] : L.b[sp] < L.b[sq];
      });
      auto apply_c = [&](auto& arr) {
        auto& copy = scratch_of(arr);
        copy.resize(arr.size());
        for (std::size_t k = 0; k < m; ++k) copy[k] = arr[static_cast<std::size_t>(contact_order[k])];
        arr.swap(copy);
      };
      apply_c(L.a); apply_c(L.b); apply_c(L.pc); apply_c(L.flags); apply_c(L.disp); apply_c(L.cold);
    }
  }

  // Sorts keys that are unique (so any sort gives the same order) and, from one rebuild
  // to the next, nearly in order: insertion sort while it stays cheap, std::sort if not.
  template <class T, class Less>
  static void nearly_sorted(std::vector<T>& v, Less less) {
    std::size_t moves = 0;
    const std::size_t budget = 8 * v.size() + 64;
    for (std::size_t k = 1; k < v.size(); ++k) {
      if (!less(v[k], v[k - 1])) continue;
      T key = v[k];
      std::size_t j = k;
      while (j > 0 && less(key, v[j - 1])) {
        v[j] = v[j - 1];
        --j;
        if (++moves > budget) {
          v[j] = key;
          std::sort(v.begin(), v.end(), less);
          return;
        }
      }
      v[j] = key;
    }
  }
  // Reused buffers of the permutations (one per element type).
  std::vector<Vec3> buf_vec3;
  std::vector<double> buf_double;
  std::vector<int> buf_int;
  std::vector<std::uint8_t> buf_u8;
  std::vector<ContactCold> buf_cold;
  std::vector<Vec3>& scratch_of(const std::vector<Vec3>&) { return buf_vec3; }
  std::vector<double>& scratch_of(const std::vector<double>&) { return buf_double; }
  std::vector<int>& scratch_of(const std::vector<int>&) { return buf_int; }
  std::vector<std::uint8_t>& scratch_of(const std::vector<std::uint8_t>&) { return buf_u8; }
  std::vector<ContactCold>& scratch_of(const std::vector<ContactCold>&) { return buf_cold; }

  // Pair constants are looked up once per candidate at the rebuild (an index into the
  // table's dense arrays), not per contact and step.
  const PairConstants* pc_bb_base() const { return &table.ball_ball(0, 0); }
  const PairConstants* pc_bw_base() const { return &table.ball_wall(0, 0); }
  int pair_index_bb(int i, int j) const {
    return static_cast<int>(&table.ball_ball(material[static_cast<std::size_t>(i)], material[static_cast<std::size_t>(j)]) -
                            pc_bb_base());
  }
  int pair_index_bw(int i, int p) const {
    const int wm = bodies[static_cast<std::size_t>(prim_body[static_cast<std::size_t>(p)])].s.material;
    return static_cast<int>(&table.ball_wall(material[static_cast<std::size_t>(i)], wm) - pc_bw_base());
  }

  // The PairK of a pair of constants, R* and m*. Consecutive candidates mostly have the
  // same balls' sizes and materials: the last one is reused (the same inputs, the same bits).
  static PairK pair_k(const PairConstants& pc, double r_eff, double m_eff) {
    const double c = -2.0 * std::sqrt(5.0 / 6.0) * pc.beta;
    return {r_eff, c * std::sqrt(2.0 * pc.youngs_eff_Pa * m_eff), c * std::sqrt(8.0 * pc.shear_eff_Pa * m_eff)};
  }
  struct PairKCache {
    int ipc = -1;
    double ri = 0, rj = 0, mi = 0, mj = 0;
    PairK k;
  } pk_cache;
  PairK pair_k_bb(int ipc, int i, int j) {
    const auto si = static_cast<std::size_t>(i), sj = static_cast<std::size_t>(j);
    PairKCache& c = pk_cache;
    if (c.ipc != ipc || c.ri != radius[si] || c.rj != radius[sj] || c.mi != mass[si] || c.mj != mass[sj]) {
      c = {ipc, radius[si], radius[sj], mass[si], mass[sj],
           pair_k(pc_bb_base()[ipc], contact::effective_radius_m(radius[si], radius[sj]),
                  contact::effective_mass_kg(mass[si], mass[sj]))};
    }
    return c.k;
  }

  // New candidates (sorted) take over the persistent state of the old contacts with the
  // same key. An old contact still touching is always among the candidates (its gap is
  // below the skin); should one be missing, its event is closed here.
  void merge(ContactList& old, ContactList& fresh, bool wall) {
    std::size_t k = 0;
    auto less = [](int a1, int b1, int a2, int b2) { return a1 != a2 ? a1 < a2 : b1 < b2; };
    for (std::size_t c = 0; c < fresh.size(); ++c) {
      while (k < old.size() && less(old.a[k], old.b[k], fresh.a[c], fresh.b[c])) {
        if (old.flags[k] & kActive) lost_contact(old, k, wall);
        ++k;
      }
      if (k < old.size() && old.a[k] == fresh.a[c] && old.b[k] == fresh.b[c]) {
        fresh.disp[c] = old.disp[k];
        fresh.cold[c] = old.cold[k];
        fresh.flags[c] = static_cast<std::uint8_t>(old.flags[k] & kActive);
        ++k;
      }
    }
    for (; k < old.size(); ++k)
      if (old.flags[k] & kActive) lost_contact(old, k, wall);
    fresh.size_slots();
    old.swap(fresh);
  }

  void lost_contact(ContactList& L, std::size_t k, bool wall) {
    ContactCold& c = L.cold[k];
    diss.sliding_J += c.u_t_J;  // its spring energy goes with it
    win_diss_J += c.u_t_J;
    c.ev_dissipated_J += c.u_t_J;
    c.ev_win_J += c.u_t_J;
    c.u_t_J = 0.0;
    close_event(L, k, wall);
  }

  void build_csr(ContactList& L, bool two_sided) {
    const int N = n();
    auto& off = L.off;
    auto& ent = L.ent;
    off.assign(static_cast<std::size_t>(N) + 1, 0);
    for (std::size_t k = 0; k < L.size(); ++k) {
      ++off[static_cast<std::size_t>(L.a[k]) + 1];
      if (two_sided) ++off[static_cast<std::size_t>(L.b[k]) + 1];
    }
    for (int i = 0; i < N; ++i) off[static_cast<std::size_t>(i) + 1] += off[static_cast<std::size_t>(i)];
    ent.assign(static_cast<std::size_t>(off[static_cast<std::size_t>(N)]), 0);
    std::vector<int>& fill = buf_int;
    fill.assign(off.begin(), off.end() - 1);
    // entries in contact order: fixed for a given list, whatever the thread count
    for (int k = 0; k < static_cast<int>(L.size()); ++k) {
      ent[static_cast<std::size_t>(fill[static_cast<std::size_t>(L.a[static_cast<std::size_t>(k)])]++)] = 2 * k;
      if (two_sided) ent[static_cast<std::size_t>(fill[static_cast<std::size_t>(L.b[static_cast<std::size_t>(k)])]++)] = 2 * k + 1;
    }
  }

  // World point -> body frame (the body's walls are stored at angle 0).
  static Vec3 to_body(const BodyState& b, const Vec3& p) {
    if (b.s.motion == BodyMotion::fixed) return p;
    if (b.s.motion == BodyMotion::prescribed) {
      const Vec3 d = p - b.T;
      return {dot(b.R[0], d), dot(b.R[1], d), dot(b.R[2], d)};
    }
    const Vec3 ap = b.axis_at();
    return b.s.axis_point_m + rotate_about(p - ap, b.axis, b.cos_a, -b.sin_a);
  }
  static Vec3 to_world_dir(const BodyState& b, const Vec3& d) {
    if (b.s.motion == BodyMotion::fixed) return d;
    if (b.s.motion == BodyMotion::prescribed) return b.R[0] * d.x + b.R[1] * d.y + b.R[2] * d.z;
    return rotate_about(d, b.axis, b.cos_a, b.sin_a);
  }
  // Velocity of the body's material at world point p; `full`: after the step (the
  // books), else at the half step (the force pass).
  static Vec3 wall_velocity(const BodyState& b, const Vec3& p, bool full) {
    if (b.s.motion == BodyMotion::fixed) return {};
    if (b.s.motion == BodyMotion::prescribed) {
      const BodyState::Kin& k = full ? b.kin_full : b.kin_half;
      return k.p_dot + cross(k.wc, p - k.o1) + cross(k.ws, p - k.o2);
    }
    if (b.lateral)
      return cross(b.axis * (full ? b.speed_rad_s : b.speed_half_rad_s), p - b.axis_at()) + (full ? b.vu : b.vu_half);
    return cross(b.axis * (full ? b.speed_rad_s : b.speed_half_rad_s), p - b.s.axis_point_m);
  }
  // The body's angular velocity (world).
  static Vec3 body_omega(const BodyState& b, bool full) {
    if (b.s.motion == BodyMotion::prescribed) {
      const BodyState::Kin& k = full ? b.kin_full : b.kin_half;
      return k.wc + k.ws;
    }
    return b.axis * (b.s.motion == BodyMotion::fixed ? 0.0 : (full ? b.speed_rad_s : b.speed_half_rad_s));
  }

  // Body frame -> world: a point, a direction.
  static Vec3 to_world_point(const BodyState& b, const Vec3& q) {
    if (b.s.motion == BodyMotion::fixed) return q;
    if (b.s.motion == BodyMotion::prescribed) return b.T + b.R[0] * q.x + b.R[1] * q.y + b.R[2] * q.z;
    return b.axis_at() + rotate_about(q - b.s.axis_point_m, b.axis, b.cos_a, b.sin_a);
  }
  // The walls where their bodies are now: the force pass then queries them in world
  // coordinates (no per-pair change of frame).
  void update_world_primitives() {
    prims_world.resize(prims.size());
    for (std::size_t p = 0; p < prims.size(); ++p) {
      const BodyState& b = bodies[static_cast<std::size_t>(prim_body[p])];
      Primitive w = prims[p];
      if (b.s.motion != BodyMotion::fixed) {
        w.point_m = to_world_point(b, prims[p].point_m);
        w.point_b_m = to_world_point(b, prims[p].point_b_m);
        w.direction = to_world_dir(b, prims[p].direction);
      }
      prims_world[p] = w;
    }
  }

  // ---------------------------------------------------------------- forces
  // The contact law of docs/science.md §3 on one contact; `u` is the relative velocity of the
  // ball with respect to its partner at the contact point (half-step velocities). Writes
  // the stored displacement, the flags and the parts of the force the books need; returns
  // the tangential force.
  static Vec3 contact_law(ContactList& L, std::size_t k, const Vec3& nrm, const PairConstants& pc, double overlap,
                          const Vec3& u, double dt_hist, double& fh_out) {
    using namespace contact;
    ContactOut& o = L.out[k];
    const double vn = dot(u, nrm);
    const Vec3 vt = u - nrm * vn;
    // contact_model.hpp's hertz_force_N, hertz_energy_J and stiffnesses with their common
    // sqrt(R* d_n) taken once (overlap > 0 here); the damping coefficients
    // -2 sqrt(5/6) beta sqrt(S m*) as the pair's factor times (R* d_n)^(1/4) (PairK).
    const PairK& q = L.pk[k];
    const double sqrt_rd = std::sqrt(q.r_eff * overlap);
    const double fourth_rd = std::sqrt(sqrt_rd);
    const double fh = (4.0 / 3.0) * pc.youngs_eff_Pa * sqrt_rd * overlap;
    const double s_t = 8.0 * pc.shear_eff_Pa * sqrt_rd;
    const double c_n = q.cn0 * fourth_rd;
    const double c_t = q.ct0 * fourth_rd;
    Vec3 disp = project_history(L.disp[k], nrm) + vt * dt_hist;
    const TangentialOutcome tang = tangential(disp, vt, s_t, c_t, pc.static_friction, fh);
    L.disp[k] = tang.displacement_m;
    const Vec3 damp_n = nrm * (-c_n * vn);
    std::uint8_t fl = static_cast<std::uint8_t>((L.flags[k] & kActive) | kTouch);
    if (tang.sliding) {
      // At the Coulomb limit the whole tangential force is friction: its work (less the
      // change of the spring's energy) is booked as sliding, none as damping.
      fl |= kSliding;
      o.damp_t = Vec3{};
      o.spring_t = tang.force_N;
    } else {
      o.damp_t = tang.damping_N;
      o.spring_t = tang.force_N - tang.damping_N;
    }
    L.flags[k] = fl;
    o.n = nrm;
    o.damp_n = damp_n;
    L.fa[k] = nrm * (-fh) + damp_n + tang.force_N;
    o.f_hertz_N = fh;
    o.u_n_J = (8.0 / 15.0) * pc.youngs_eff_Pa * sqrt_rd * overlap * overlap;
    o.u_t_new_J = 0.5 * s_t * norm2(tang.displacement_m);
    fh_out = fh;
    return o.damp_t + o.spring_t;
  }

  // contact_model.hpp's tangential_force with one division where it takes two: at the
  // Coulomb limit, limit/|F| and 1/S_t both from 1/(|F| S_t) (S_t > 0: overlap > 0 here).
  static contact::TangentialOutcome tangential(const Vec3& displacement_m, const Vec3& v_t, double s_t, double c_t,
                                               double static_friction, double hertz_force_N) {
    contact::TangentialOutcome out;
    const Vec3 damp = v_t * (-c_t);
    const Vec3 trial = displacement_m * (-s_t) + damp;
    const double limit = static_friction * hertz_force_N;
    const double mag2 = norm2(trial);
    out.damping_N = damp;
    if (mag2 > limit * limit) {
      const double mag = std::sqrt(mag2);
      out.sliding = true;
      if (s_t > 0.0) {
        const double inv = 1.0 / (mag * s_t);
        out.force_N = trial * (limit * s_t * inv);
        out.displacement_m = (out.force_N - damp) * (-mag * inv);
      } else {
        out.force_N = trial * (limit / mag);
      }
    } else {
      out.force_N = trial;
      out.displacement_m = displacement_m;
    }
    return out;
  }

  static void separated(ContactList& L, std::size_t k) {
    const std::uint8_t fl = L.flags[k];
    if (!(fl & (kTouch | kActive))) return;  // a candidate that was not touching: nothing to reset
    L.flags[k] = static_cast<std::uint8_t>((fl & kActive) ? (kActive | kClosed) : 0);
    L.disp[k] = Vec3{};
    L.fa[k] = L.ta[k] = L.tb[k] = Vec3{};  // non-touching pairs add zero (sum_forces adds all)
    ContactOut& o = L.out[k];
    o.u_t_new_J = 0.0;
    o.u_n_J = 0.0;
    o.f_hertz_N = 0.0;
  }

  void ball_ball(std::size_t k, double dt_hist) {
    ContactList& L = bb;
    const auto i = static_cast<std::size_t>(L.a[k]), j = static_cast<std::size_t>(L.b[k]);
    const Vec3 dxv = x[j] - x[i];
    const double rs = radius[i] + radius[j];
    const double d2 = norm2(dxv);
    if (d2 >= rs * rs || d2 == 0.0) { separated(L, k); return; }
    const double dist = std::sqrt(d2);
    const Vec3 nrm = dxv * (1.0 / dist);
    const double overlap = rs - dist;
    const PairConstants& pc = pc_bb_base()[L.pc[k]];
    const Vec3 u = v[i] - v[j] + cross(w[i] * radius[i] + w[j] * radius[j], nrm);
    double fh;
    const Vec3 ft = contact_law(L, k, nrm, pc, overlap, u, dt_hist, fh);
    ContactOut& o = L.out[k];
    // contact_model.hpp's rolling_torque_Nm for both balls, one division for the two:
    // -mu_r F_n R_i w_i/|w_i| with 1/|w_i| = |w_j| / (|w_i| |w_j|)
    const double wa = norm(w[i]), wb = norm(w[j]), wab = wa * wb;
    if (set.rolling_model == RollingModel::relative) {
      o.roll_a = contact::rolling_torque_Nm(pc.rolling_friction, fh, L.pk[k].r_eff, w[i] - w[j]);
      o.roll_b = -o.roll_a;
    } else if (wab > 1e-150 && wab < 1e150) {
      const double s = -pc.rolling_friction * fh / wab;
      o.roll_a = w[i] * (s * radius[i] * wb);
      o.roll_b = w[j] * (s * radius[j] * wa);
    } else {
      o.roll_a = contact::rolling_torque_Nm(pc.rolling_friction, fh, radius[i], w[i]);
      o.roll_b = contact::rolling_torque_Nm(pc.rolling_friction, fh, radius[j], w[j]);
    }
    L.ta[k] = cross(nrm * radius[i], ft) + o.roll_a;
    L.tb[k] = cross(nrm * radius[j], ft) + o.roll_b;
  }

  void ball_wall(std::size_t k, double dt_hist) {
    ContactList& L = bw;
    const auto i = static_cast<std::size_t>(L.a[k]);
    const auto p = static_cast<std::size_t>(L.b[k]);
    const BodyState& body = bodies[static_cast<std::size_t>(prim_body[p])];
    const SurfaceContact sc = detail::surface_contact_inline(prims_world[p], x[i], radius[i]);
    if (!sc.valid || sc.overlap_m <= 0.0) { separated(L, k); return; }
    const Vec3 nrm = sc.normal;
    const Vec3 cp = x[i] + nrm * radius[i];
    const PairConstants& pc = pc_bw_base()[L.pc[k]];
    const Vec3 vw = wall_velocity(body, cp, false);
    const Vec3 u = v[i] + cross(w[i] * radius[i], nrm) - vw;
    double fh;
    const Vec3 ft = contact_law(L, k, nrm, pc, sc.overlap_m, u, dt_hist, fh);
    ContactOut& o = L.out[k];
    // Rolling friction against a moving wall uses the ball's spin relative to the wall.
    o.roll_a = contact::rolling_torque_Nm(pc.rolling_friction, fh, radius[i], w[i] - body_omega(body, false));
    o.roll_b = cp;  // wall contacts keep the contact point in roll_b's slot
    L.ta[k] = cross(nrm * radius[i], ft) + o.roll_a;
    // reaction on the body: force -f_a at the contact point, torque -roll_a
    const Vec3 ap = body.s.motion == BodyMotion::prescribed ? body.kin_half.o1 : body.axis_at();
    o.body_torque_Nm = dot(cross(cp - ap, -L.fa[k]) - o.roll_a, body.axis);
  }

  // True only where surface_contact_inline finds no overlap (overlap <= 0 or no valid
  // contact), decided without its square root and division: the common case of a
  // candidate near a wall but not on it. The margins dwarf the rounding of either test.
  static bool surely_apart(const Primitive& p, const Vec3& c, double r) {
    switch (p.kind) {
      case PrimitiveKind::plane: return r - dot(c - p.point_m, p.direction) <= 0.0;  // the exact test itself
      case PrimitiveKind::cylinder_inside: {
        const Vec3 q = c - p.point_m;
        const double s_ax = dot(q, p.direction);
        if (s_ax < 0.0 || s_ax > p.length_m) return true;  // as the exact test: no contact
        const double inner = p.radius_m - r;
        return inner > 0.0 && norm2(q - p.direction * s_ax) < inner * inner * (1.0 - 1e-9);
      }
      case PrimitiveKind::capsule: {
        const Vec3 ab = p.point_b_m - p.point_m, ac = c - p.point_m;
        const double len2 = norm2(ab), num = dot(ac, ab), reach = r + p.radius_m;
        const double lim = reach * reach * (1.0 + 1e-9);
        if (!(len2 > 0.0) || num <= 0.0) return norm2(ac) > lim;
        if (num >= len2) return norm2(c - p.point_b_m) > lim;
        return norm2(ac) * len2 - num * num > lim * len2;  // distance to the axis, times len2
      }
      default: return false;
    }
  }

  // The force pass over the live candidates. An orphaned work-sharing loop over the words
  // of the live bits: inside run_team's parallel region thread t takes the t-th range of
  // words (static schedule), so its touched list continues the previous thread's in index
  // order; outside one it runs on the calling thread.
  void contacts_pass(ContactList& L, bool wall, double dt_hist) {
    std::vector<int>& mine = wall ? touched[static_cast<std::size_t>(thread_id())].bw
                                  : touched[static_cast<std::size_t>(thread_id())].bb;
    mine.clear();
    const long words = static_cast<long>(L.live.size());
    const std::uint64_t* live = L.live.data();
    if (wall) {
      const double* gap0 = L.gap0.data();
      const double* d2 = disp2.data();
      const std::uint8_t* fl = L.flags.data();
#pragma omp for schedule(static) nowait
      for (long wd = 0; wd < words; ++wd)
        for (std::uint64_t bits = live[wd]; bits != 0; bits &= bits - 1) {
          const auto sk = static_cast<std::size_t>(wd) * 64 + static_cast<std::size_t>(__builtin_ctzll(bits));
          // apart now (the gap at the rebuild exceeds this ball's and the wall's
          // displacement since) and at the last step: nothing to compute or reset
          if (!(fl[sk] & (kTouch | kActive))) {
            const auto p = static_cast<std::size_t>(L.b[sk]);
            const auto i = static_cast<std::size_t>(L.a[sk]);
            const double g = gap0[sk] - prim_disp[p] - live_margin;
            if (g > 0.0 && d2[i] < g * g) continue;
            if (surely_apart(prims_world[p], x[i], radius[i])) continue;
          }
          ball_wall(sk, dt_hist);
          if (L.flags[sk] & (kTouch | kClosed)) mine.push_back(static_cast<int>(sk));
        }
    } else {
      const int* pa = L.a.data();
      const int* pb = L.b.data();
      const std::uint8_t* fl = L.flags.data();
      const Vec3* px = x.data();
      const double* prs2 = L.rs2.data();
#pragma omp for schedule(static) nowait
      for (long wd = 0; wd < words; ++wd)
        for (std::uint64_t bits = live[wd]; bits != 0; bits &= bits - 1) {
          const auto sk = static_cast<std::size_t>(wd) * 64 + static_cast<std::size_t>(__builtin_ctzll(bits));
          const auto i = static_cast<std::size_t>(pa[sk]), j = static_cast<std::size_t>(pb[sk]);
          // apart now and at the last step: nothing to compute or reset
          if (norm2(px[j] - px[i]) >= prs2[sk] && !(fl[sk] & (kTouch | kActive))) continue;
          ball_ball(sk, dt_hist);
          if (fl[sk] & (kTouch | kClosed)) mine.push_back(static_cast<int>(sk));
        }
    }
  }

  // The force on each ball: its weight, then its ball–ball pairs by index, then its
  // ball–wall pairs by index. One thread scatters the touching pairs of the lists in index
  // order onto f = weight (reset_touched_forces); a team gathers per ball in the fixed
  // order of its CSR entries. Both add the same terms to each ball in the same order (the
  // same bits). No kick here: the second kick is deferred to the next drift pass (see run).
  void scatter_forces() {
    for (const Touched& t : touched_of_team(team_size))
      for (int kk : t.bb) {
        const auto k = static_cast<std::size_t>(kk);
        if (!(bb.flags[k] & kTouch)) continue;
        const auto i = static_cast<std::size_t>(bb.a[k]), j = static_cast<std::size_t>(bb.b[k]);
        f[i] += bb.fa[k]; tq[i] += bb.ta[k];
        f[j] -= bb.fa[k]; tq[j] += bb.tb[k];
      }
    for (const Touched& t : touched_of_team(team_size))
      for (int kk : t.bw) {
        const auto k = static_cast<std::size_t>(kk);
        if (!(bw.flags[k] & kTouch)) continue;
        const auto i = static_cast<std::size_t>(bw.a[k]);
        f[i] += bw.fa[k]; tq[i] += bw.ta[k];
      }
  }
  void gather_forces() {
    const long N = n();
    const Vec3 g = set.gravity_m_per_s2;
#pragma omp for schedule(static) nowait
    for (long i = 0; i < N; ++i) {
      const auto si = static_cast<std::size_t>(i);
      Vec3 fi = g * mass[si];
      Vec3 ti;
      for (int e = bb.off[si]; e < bb.off[si + 1]; ++e) {
        const int code = bb.ent[static_cast<std::size_t>(e)];
        const auto k = static_cast<std::size_t>(code >> 1);
        if (!(bb.flags[k] & kTouch)) continue;
        if ((code & 1) == 0) { fi += bb.fa[k]; ti += bb.ta[k]; }
        else { fi -= bb.fa[k]; ti += bb.tb[k]; }
      }
      for (int e = bw.off[si]; e < bw.off[si + 1]; ++e) {
        const auto k = static_cast<std::size_t>(bw.ent[static_cast<std::size_t>(e)] >> 1);
        if (!(bw.flags[k] & kTouch)) continue;
        fi += bw.fa[k];
        ti += bw.ta[k];
      }
      f[si] = fi;
      tq[si] = ti;
    }
  }
  // The half kick of ball i by this step's force (the same expression in every pass that
  // makes it, so the deferred kick and the books' full-step velocities have the same bits).
  Vec3 kick_v(std::size_t i, double h) const { return f[i] * (h * inv_mass[i]); }
  Vec3 kick_w(std::size_t i, double h) const { return tq[i] * (h * inv_inertia[i]); }

  // The touched lists of the threads of a team, in thread order.
  struct TouchedRange {
    const Touched* b;
    const Touched* e;
    const Touched* begin() const { return b; }
    const Touched* end() const { return e; }
  };
  TouchedRange touched_of_team(int team) const { return {touched.data(), touched.data() + team}; }

  void body_torques() {
    for (auto& b : bodies) {
      b.ball_torque_Nm = 0.0;
      b.f_balls = Vec3{};
    }
    // the touching wall pairs are in the touched lists, in index order (the sums' order)
    for (const Touched& tl : touched_of_team(team_size))
      for (int kk : tl.bw) {
        const auto k = static_cast<std::size_t>(kk);
        if (!(bw.flags[k] & kTouch)) continue;
        BodyState& b = bodies[static_cast<std::size_t>(prim_body[static_cast<std::size_t>(bw.b[k])])];
        b.ball_torque_Nm += bw.out[k].body_torque_Nm;
        if (b.lateral) b.f_balls -= bw.fa[k];
      }
    for (auto& b : bodies)
      if (b.lateral) b.f_balls = b.perp(b.f_balls);
  }

  // ---------------------------------------------------------------- events and books
  void close_event(ContactList& L, std::size_t k, bool wall) {
    ContactCold& c = L.cold[k];
    ContactEvent e;
    e.ball = id[static_cast<std::size_t>(L.a[k])];
    e.partner_kind = wall ? PartnerKind::body : PartnerKind::ball;
    e.partner = wall ? prim_body[static_cast<std::size_t>(L.b[k])] : id[static_cast<std::size_t>(L.b[k])];
    if (!wall && e.partner < e.ball) std::swap(e.ball, e.partner);
    e.start_s = c.ev_start_s;
    e.duration_s = static_cast<double>(c.ev_steps) * set.time_step_s;
    e.mean_normal_force_N = c.ev_steps > 0 ? c.ev_force_sum_N / static_cast<double>(c.ev_steps) : 0.0;
    e.max_normal_force_N = c.ev_force_max_N;
    e.dissipated_J = c.ev_dissipated_J;
    event_stats.add(e);
    screen_event(c, e.mean_normal_force_N);
    if (set.keep_events) event_log.push_back(e);
    if (event_file) {
      const char* kind = wall ? bodies[static_cast<std::size_t>(e.partner)].s.name.c_str() : "ball";
      std::fprintf(event_file.get(), "%d,%s,%d,%.9g,%.9g,%.9g,%.9g,%.9g\n", e.ball, kind, e.partner, e.start_s,
                   e.duration_s, e.mean_normal_force_N, e.max_normal_force_N, e.dissipated_J);
    }
    L.flags[k] = static_cast<std::uint8_t>(L.flags[k] & ~kActive);
    c.ev_steps = 0;
    c.ev_force_sum_N = c.ev_force_max_N = c.ev_dissipated_J = c.ev_win_J = 0.0;
    c.ev_parts = -1;
  }

  // Exact screening: an event's dissipation in each window it lived in (per step), booked
  // when it closes against the thresholds 0.5x, 1x and 2x run.screening_force_N.
  void screen_event(const ContactCold& c, double mean_force_N) {
    const double th = set.events.screening_force_N;
    const double factor[3] = {0.5, 1.0, 2.0};
    auto book = [&](int w, double J) {
      if (static_cast<std::size_t>(w) >= screened_by_window.size()) screened_by_window.resize(static_cast<std::size_t>(w) + 1);
      ScreeningWindow& sw = screened_by_window[static_cast<std::size_t>(w)];
      double* out[3] = {&sw.half_threshold_J, &sw.threshold_J, &sw.double_threshold_J};
      for (int j = 0; j < 3; ++j)
        if (mean_force_N > factor[j] * th) *out[j] += J;
    };
    book(c.ev_win, c.ev_win_J);
    for (int p = c.ev_parts; p >= 0; p = parts[static_cast<std::size_t>(p)].next)
      book(parts[static_cast<std::size_t>(p)].window, parts[static_cast<std::size_t>(p)].J);
  }

  void begin_window() {
    ++screen_window;
    for (auto* list : {&bb, &bw})
      for (std::size_t k = 0; k < list->size(); ++k) {
        if (!(list->flags[k] & kActive)) continue;
        ContactCold& c = list->cold[k];
        if (c.ev_win_J != 0.0) {
          parts.push_back({c.ev_win, c.ev_win_J, c.ev_parts});
          c.ev_parts = static_cast<int>(parts.size()) - 1;
        }
        c.ev_win_J = 0.0;
        c.ev_win = screen_window;
      }
  }

  void close_open_events() {
    for (auto* list : {&bb, &bw})
      for (std::size_t k = 0; k < list->size(); ++k)
        if (list->flags[k] & kActive) close_event(*list, k, list == &bw);
  }

  // Every touching contact's force components' work with the full-step velocities
  // (velocity Verlet's identity), into the contact's slots. The balls' full-step velocities
  // are v + the deferred half kick (kick_v), the same bits the kick itself gives.
  void contact_work(ContactList& L, std::size_t k, bool wall, double dt, double h) {
    const ContactOut& c = L.out[k];
    ContactWork& ew = L.e[k];
    const auto i = static_cast<std::size_t>(L.a[k]);
    const Vec3 vi = v[i] + kick_v(i, h), wi = w[i] + kick_w(i, h);
    Vec3 u;
    double e_roll;
    ew.work = 0.0;
    if (wall) {
      const BodyState& body = bodies[static_cast<std::size_t>(prim_body[static_cast<std::size_t>(L.b[k])])];
      const Vec3& cp = c.roll_b;
      const Vec3 vw = wall_velocity(body, cp, true);
      const Vec3 wb = body_omega(body, true);
      u = vi + cross(wi * radius[i], c.n) - vw;
      e_roll = -dot(c.roll_a, wi - wb) * dt;
      ew.work = (dot(L.fa[k], vw) + dot(c.roll_a, wb)) * dt;
    } else {
      const auto j = static_cast<std::size_t>(L.b[k]);
      const Vec3 vj = v[j] + kick_v(j, h), wj = w[j] + kick_w(j, h);
      u = vi - vj + cross(wi * radius[i] + wj * radius[j], c.n);
      e_roll = -(dot(c.roll_a, wi) + dot(c.roll_b, wj)) * dt;
    }
    ew.nd = -dot(c.damp_n, u) * dt;
    ew.td = -dot(c.damp_t, u) * dt;
    ew.sl = -dot(c.spring_t, u) * dt - (c.u_t_new_J - L.cold[k].u_t_J);
    ew.roll = e_roll;
    ew.total = ew.nd + ew.td + ew.sl + ew.roll;
  }

  // A team's share of contact_work: the pairs this thread found touching.
  void account_pass(ContactList& L, bool wall) {
    if (!set.energy_accounting) return;
    const double dt = set.time_step_s, h = 0.5 * dt;
    const Touched& mine = touched[static_cast<std::size_t>(thread_id())];
    for (int kk : wall ? mine.bw : mine.bb) {
      const auto k = static_cast<std::size_t>(kk);
      if (L.flags[k] & kTouch) contact_work(L, k, wall, dt, h);
    }
  }

  // Serially, in contact order (the sums' order fixes their rounding): books, events.
  // `with_work`: also each contact's contact_work, just before it is booked (one thread:
  // one visit of the touched pairs instead of two; the same values).
  void account_serial(double& step_diss, bool with_work) {
    const bool books = set.energy_accounting;
    const double dt = set.time_step_s, h = 0.5 * dt;
    for (int wl = 0; wl < 2; ++wl) {
      ContactList& L = wl ? bw : bb;
      const bool wall = wl == 1;
      for (int tid = 0; tid < team_size; ++tid)
      for (int kk : wall ? touched[static_cast<std::size_t>(tid)].bw : touched[static_cast<std::size_t>(tid)].bb) {
        const auto k = static_cast<std::size_t>(kk);
        const std::uint8_t fl = L.flags[k];
        if (!(fl & (kTouch | kClosed))) continue;
        ContactCold& c = L.cold[k];
        if (!(fl & kTouch)) {
          // The spring energy left at separation is released into no work: dissipated.
          diss.sliding_J += c.u_t_J;
          step_diss += c.u_t_J;
          c.ev_dissipated_J += c.u_t_J;
          c.ev_win_J += c.u_t_J;
          dissipated_J[static_cast<std::size_t>(L.a[k])] += wall ? c.u_t_J : 0.5 * c.u_t_J;
          if (!wall) dissipated_J[static_cast<std::size_t>(L.b[k])] += 0.5 * c.u_t_J;
          c.u_t_J = 0.0;
          close_event(L, k, wall);
          L.flags[k] = static_cast<std::uint8_t>(L.flags[k] & ~kClosed);
          continue;
        }
        if (with_work && books) contact_work(L, k, wall, dt, h);  // reads u_t_J before it is updated below
        if (!(fl & kActive)) {  // a new event
          L.flags[k] = static_cast<std::uint8_t>(fl | kActive);
          c.ev_start_s = t;
          c.ev_steps = 0;
          c.ev_force_sum_N = c.ev_force_max_N = c.ev_dissipated_J = c.ev_win_J = 0.0;
          c.ev_win = screen_window;
          c.ev_parts = -1;
        }
        const double fh = L.out[k].f_hertz_N;
        ++c.ev_steps;
        c.ev_force_sum_N += fh;
        c.ev_force_max_N = std::max(c.ev_force_max_N, fh);
        c.u_t_J = L.out[k].u_t_new_J;
        if (!books) continue;
        const ContactWork& ew = L.e[k];
        if (wall) {
          BodyState& body = bodies[static_cast<std::size_t>(prim_body[static_cast<std::size_t>(L.b[k])])];
          body.account.work_on_balls_J += ew.work;
          body.win_work_J += ew.work;
          if (body.s.motion == BodyMotion::rotating || body.s.motion == BodyMotion::prescribed) {  // its motor does just this work
            body.account.motor_work_J += ew.work;
            body.win_motor_J += ew.work;
          }
          work_total_J += ew.work;
        }
        diss.normal_damping_J += ew.nd;
        diss.tangential_damping_J += ew.td;
        diss.sliding_J += ew.sl;
        if (!(fl & kSliding)) diss.sticking_spring_residual_J += ew.sl;
        diss.rolling_J += ew.roll;
        step_diss += ew.total;
        c.ev_dissipated_J += ew.total;
        c.ev_win_J += ew.total;
        if (wall) {
          dissipated_J[static_cast<std::size_t>(L.a[k])] += ew.total;
        } else {
          dissipated_J[static_cast<std::size_t>(L.a[k])] += 0.5 * ew.total;
          dissipated_J[static_cast<std::size_t>(L.b[k])] += 0.5 * ew.total;
        }
      }
    }
  }

  void series_books(double step_diss) {
    const double dt = set.time_step_s;
    win_diss_J += step_diss;
    for (auto& b : bodies) {
      b.win_speed_sum += b.speed_rad_s;
      b.win_torque_sum += b.motor_torque_Nm;
    }
    if (++win_steps >= steps_per_sample) {
      const double span = static_cast<double>(win_steps) * dt;
      SeriesSample s;
      s.t_end_s = t;
      s.dissipated_power_W = win_diss_J / span;
      for (auto& b : bodies) {
        s.drive_power_W.push_back(b.win_work_J / span);
        s.motor_power_W.push_back(b.win_motor_J / span);
        s.speed_rad_s.push_back(b.win_speed_sum / static_cast<double>(win_steps));
        s.torque_Nm.push_back(b.win_torque_sum / static_cast<double>(win_steps));
        b.win_work_J = b.win_motor_J = b.win_speed_sum = b.win_torque_sum = 0.0;
      }
      series.push_back(std::move(s));
      win_steps = 0;
      win_diss_J = 0.0;
    }
  }

  // ---------------------------------------------------------------- the sink
  // After the drift of step n + 1 (x holds x_{n+1}, v the half step v_{n+1/2}, f and tq
  // step n's force): balls past the plane leave. What they take is booked at step n, the
  // last step the books saw them at: x_n = x - v dt, v_n = v - the half kick (to
  // rounding), and the springs of their contacts at step n, whose events close now.
  void sink_mark(double dt, double h) {
    if (!sink_on) return;
    const int N = n();
    const Vec3 nrm = normalized(sink.normal);
    leaving.assign(static_cast<std::size_t>(N), 0);
    leaving_any = false;
    for (int i = 0; i < N; ++i) {
      const auto si = static_cast<std::size_t>(i);
      if (!(dot(x[si] - sink.point_m, nrm) < 0.0)) continue;
      leaving[si] = 1;
      leaving_any = true;
      const Vec3 vn = v[si] - kick_v(si, h), wn = w[si] - kick_w(si, h), xn = x[si] - v[si] * dt;
      sink_acc.kinetic_J += 0.5 * mass[si] * norm2(vn) + 0.5 * inertia[si] * norm2(wn);
      sink_acc.potential_J -= mass[si] * dot(set.gravity_m_per_s2, xn);
      sink_acc.mass_kg += mass[si];
      sink_acc.dissipated_by_balls_J += dissipated_J[si];
      ++sink_acc.discharged;
      sink_acc.times_s.push_back(t);
    }
    if (!leaving_any) return;
    for (int wl = 0; wl < 2; ++wl) {
      ContactList& L = wl ? bw : bb;
      for (std::size_t k = 0; k < L.size(); ++k) {
        const bool gone = leaving[static_cast<std::size_t>(L.a[k])] || (wl == 0 && leaving[static_cast<std::size_t>(L.b[k])]);
        if (!gone) continue;
        if (L.flags[k] & kTouch) sink_acc.elastic_J += L.out[k].u_n_J + L.cold[k].u_t_J;
        L.cold[k].u_t_J = 0.0;
        if (L.flags[k] & kActive) close_event(L, k, wl == 1);
        L.flags[k] = 0;
      }
    }
  }
  // Takes the leaving balls out of the arrays and their pairs out of the contact lists
  // (the others renamed, still sorted), before a rebuild. Ids: the survivors in creation
  // order, 0 .. n - 1. Returns whether any left.
  bool sink_remove() {
    if (!leaving_any) return false;
    leaving_any = false;
    const int N = n();
    std::vector<int> new_index(static_cast<std::size_t>(N), -1);
    int m = 0;
    for (int i = 0; i < N; ++i)
      if (!leaving[static_cast<std::size_t>(i)]) new_index[static_cast<std::size_t>(i)] = m++;
    auto keep = [&](auto& arr) {
      std::size_t o = 0;
      for (std::size_t i = 0; i < arr.size(); ++i)
        if (!leaving[i]) arr[o++] = arr[i];
      arr.resize(o);
    };
    keep(x); keep(v); keep(w); keep(f); keep(tq); keep(radius); keep(mass); keep(inv_mass); keep(inertia);
    keep(inv_inertia); keep(material); keep(id); keep(rank); keep(dissipated_J); keep(x_at_rebuild); keep(disp2);
    // ids: ranks of the survivors' old ids
    std::vector<int> by_id(id.size());
    std::iota(by_id.begin(), by_id.end(), 0);
    std::sort(by_id.begin(), by_id.end(), [&](int p, int q) { return id[static_cast<std::size_t>(p)] < id[static_cast<std::size_t>(q)]; });
    index_of_id.assign(static_cast<std::size_t>(m), 0);
    for (int r = 0; r < m; ++r) {
      id[static_cast<std::size_t>(by_id[static_cast<std::size_t>(r)])] = r;
      index_of_id[static_cast<std::size_t>(r)] = by_id[static_cast<std::size_t>(r)];
    }
    for (int wl = 0; wl < 2; ++wl) {
      ContactList& L = wl ? bw : bb;
      std::size_t o = 0;
      for (std::size_t k = 0; k < L.size(); ++k) {
        const int na = new_index[static_cast<std::size_t>(L.a[k])];
        const int nb = wl ? L.b[k] : new_index[static_cast<std::size_t>(L.b[k])];
        if (na < 0 || nb < 0) continue;
        L.a[o] = na; L.b[o] = nb; L.pc[o] = L.pc[k]; L.flags[o] = L.flags[k]; L.disp[o] = L.disp[k]; L.cold[o] = L.cold[k];
        ++o;
      }
      L.a.resize(o); L.b.resize(o); L.pc.resize(o); L.flags.resize(o); L.disp.resize(o); L.cold.resize(o);
    }
    return true;
  }

  // ---------------------------------------------------------------- the step
  static int thread_id() {
#ifdef _OPENMP
    return omp_get_thread_num();
#else
    return 0;
#endif
  }

  // The ball pass of a step: the previous step's second kick when it was deferred
  // (`pending`; both half kicks use the previous step's force), this step's first kick and
  // the drift; each thread's largest displacement since the rebuild and largest speed
  // (rebase_bb). One pass over the balls' arrays instead of three (sums' reset, second
  // kick, first kick and drift).
  //
  // Two balls at a time: their six components are three pairs of doubles (x0 y0 | z0 x1 |
  // y1 z1), each pair one two-lane operation (GCC's vector extension: SSE2 on any x86-64)
  // with the scales (a a | a b | b b); the same operations per component as the scalar
  // form (kick_v, kick_w), so the same bits.
  using V2 = double __attribute__((vector_size(16)));
  static_assert(sizeof(Vec3) == 3 * sizeof(double) && std::is_trivially_copyable_v<Vec3>);
  // the k-th pair of doubles of a run of balls' vectors, and back
  static V2 ld(const Vec3* q, int k) {
    V2 r;
    std::memcpy(&r, reinterpret_cast<const char*>(q) + 16 * k, sizeof r);
    return r;
  }
  static void st(Vec3* q, int k, V2 r) { std::memcpy(reinterpret_cast<char*>(q) + 16 * k, &r, sizeof r); }
  template <bool Pending>
  double kick_drift_pairs(long pairs, double dt, double h, double& vm2) {
    double m2 = 0.0, s2 = 0.0;
    const V2 vdt = {dt, dt};
    Vec3* px = x.data();
    Vec3* pv = v.data();
    Vec3* pw = w.data();
    const Vec3* pf = f.data();
    const Vec3* pt = tq.data();
    const Vec3* pr = x_at_rebuild.data();
    const double* im = inv_mass.data();
    const double* ii = inv_inertia.data();
    double* d2 = disp2.data();
#pragma omp for schedule(static) nowait
    for (long pi = 0; pi < pairs; ++pi) {
      const long i = 2 * pi;
      const double am = h * im[i], bm = h * im[i + 1], ai = h * ii[i], bi = h * ii[i + 1];
      const V2 sm0 = {am, am}, sm1 = {am, bm}, sm2 = {bm, bm};
      const V2 si0 = {ai, ai}, si1 = {ai, bi}, si2 = {bi, bi};
      const V2 dv0 = ld(pf + i, 0) * sm0, dv1 = ld(pf + i, 1) * sm1, dv2 = ld(pf + i, 2) * sm2;
      const V2 dw0 = ld(pt + i, 0) * si0, dw1 = ld(pt + i, 1) * si1, dw2 = ld(pt + i, 2) * si2;
      V2 v0 = ld(pv + i, 0), v1 = ld(pv + i, 1), v2 = ld(pv + i, 2);
      V2 w0 = ld(pw + i, 0), w1 = ld(pw + i, 1), w2 = ld(pw + i, 2);
      if (Pending) {
        v0 += dv0; v1 += dv1; v2 += dv2;
        w0 += dw0; w1 += dw1; w2 += dw2;
      }
      v0 += dv0; v1 += dv1; v2 += dv2;
      w0 += dw0; w1 += dw1; w2 += dw2;
      st(pv + i, 0, v0); st(pv + i, 1, v1); st(pv + i, 2, v2);
      st(pw + i, 0, w0); st(pw + i, 1, w1); st(pw + i, 2, w2);
      const V2 x0 = ld(px + i, 0) + v0 * vdt, x1 = ld(px + i, 1) + v1 * vdt, x2 = ld(px + i, 2) + v2 * vdt;
      st(px + i, 0, x0); st(px + i, 1, x1); st(px + i, 2, x2);
      const V2 e0 = x0 - ld(pr + i, 0), e1 = x1 - ld(pr + i, 1), e2 = x2 - ld(pr + i, 2);
      const V2 q0 = e0 * e0, q1 = e1 * e1, q2 = e2 * e2;
      const double da = (q0[0] + q0[1]) + q1[0], db = (q1[1] + q2[0]) + q2[1];
      d2[i] = da;
      d2[i + 1] = db;
      m2 = std::max(m2, std::max(da, db));
      const V2 u0 = v0 * v0, u1 = v1 * v1, u2 = v2 * v2;
      s2 = std::max(s2, std::max((u0[0] + u0[1]) + u1[0], (u1[1] + u2[0]) + u2[1]));
    }
    vm2 = s2;
    return m2;
  }
  void kick_drift(double dt, double h, bool pending) {
    const long N = n();
    double vm2 = 0.0;
    double m2 = pending ? kick_drift_pairs<true>(N / 2, dt, h, vm2) : kick_drift_pairs<false>(N / 2, dt, h, vm2);
    if (N % 2 != 0 && thread_id() == 0) {  // the odd last ball: the master's (its max is read after the barrier)
      const auto si = static_cast<std::size_t>(N - 1);
      const Vec3 dv = kick_v(si, h), dw = kick_w(si, h);
      Vec3 vi = v[si], wi = w[si];
      if (pending) { vi += dv; wi += dw; }
      vi += dv;
      wi += dw;
      v[si] = vi;
      w[si] = wi;
      x[si] += vi * dt;
      const double d2 = norm2(x[si] - x_at_rebuild[si]);
      disp2[si] = d2;
      m2 = std::max(m2, d2);
      vm2 = std::max(vm2, norm2(vi));
    }
    thread_max[static_cast<std::size_t>(thread_id()) * 8] = m2;
    thread_max[static_cast<std::size_t>(thread_id()) * 8 + 1] = vm2;
  }
  // One thread's sums start from the weight (scatter_forces). Only balls of the last
  // step's touched pairs hold more than their weight (gather_forces and scatter_forces
  // leave the others at exactly g m), so only they are reset, after the ball pass has
  // read the force and before a rebuild renames the pairs.
  void reset_touched_forces() {
    const Vec3 g = set.gravity_m_per_s2;
    auto reset = [&](int i) {
      const auto si = static_cast<std::size_t>(i);
      f[si] = g * mass[si];
      tq[si] = Vec3{};
    };
    for (const Touched& t : touched_of_team(team_size)) {
      for (int k : t.bb) {
        reset(bb.a[static_cast<std::size_t>(k)]);
        reset(bb.b[static_cast<std::size_t>(k)]);
      }
      for (int k : t.bw) reset(bw.a[static_cast<std::size_t>(k)]);
    }
  }
  // The deferred second kick at the end of a run, so that between runs the state holds
  // the full-step velocities (and f, tq this step's force) as without the deferral.
  void finish_kick(double h) {
    const long N = n();
    for (long i = 0; i < N; ++i) {
      const auto si = static_cast<std::size_t>(i);
      v[si] += kick_v(si, h);
      w[si] += kick_w(si, h);
    }
  }

  // The serial part between the drift and the force pass: bodies' half step, rebuild.
  void bodies_half_and_rebuild(double dt, double h, int team) {
    team_size = team;
    double max_disp2 = 0.0;
    double max_speed2 = 0.0;
    for (int k = 0; k < team; ++k) {
      max_disp2 = std::max(max_disp2, thread_max[static_cast<std::size_t>(k) * 8]);
      max_speed2 = std::max(max_speed2, thread_max[static_cast<std::size_t>(k) * 8 + 1]);
    }
    double max_body_disp = 0.0;
    double walls_disp = 0.0;  // bound on any wall point's displacement since the rebuild: the bodies' bounds summed
    for (auto& b : bodies) {
      double bd = 0.0;  // this body's bound (the rebuild test keeps its own, older form: max_body_disp)
      switch (b.s.motion) {
        case BodyMotion::fixed: break;
        case BodyMotion::rotating:
          b.speed_half_rad_s = b.speed_rad_s;
          b.angle_rad = b.s.angle_rad + b.s.speed_rad_s * (t + dt);
          break;
        case BodyMotion::responsive:
          b.speed_half_rad_s = b.speed_rad_s + (b.motor_torque_Nm + b.ball_torque_Nm) * (h / b.s.inertia_kg_m2);
          b.angle_rad += b.speed_half_rad_s * dt;
          if (b.lateral) {
            b.vu_half = b.vu + (b.f_balls + b.f_sd) * (h / b.s.lateral_mass_kg);
            b.u += b.vu_half * dt;
            max_body_disp = std::max(max_body_disp, norm(b.u - b.u_rb));
            bd += norm(b.u - b.u_rb);
          }
          break;
        case BodyMotion::prescribed: {
          Vec3 Rh[3], Th;
          prescribed_pose(b, t + h, Rh, Th, b.kin_half);
          prescribed_pose(b, t + dt, b.R, b.T, b.kin_full);
          b.angle_rad = b.s.prescribed.carrier_speed_rad_s * (t + dt);
          b.speed_rad_s = b.speed_half_rad_s = b.s.prescribed.carrier_speed_rad_s;
          // largest displacement of a wall point since the rebuild (Frobenius bound on R - R_rb)
          double fro2 = 0.0;
          for (int c = 0; c < 3; ++c) fro2 += norm2(b.R[c] - b.R_rb[c]);
          const double fro = std::sqrt(fro2);
          for (const auto& [cq, rho] : b.bounds) {
            const Vec3 now = b.T + b.R[0] * cq.x + b.R[1] * cq.y + b.R[2] * cq.z;
            const Vec3 then = b.T_rb + b.R_rb[0] * cq.x + b.R_rb[1] * cq.y + b.R_rb[2] * cq.z;
            max_body_disp = std::max(max_body_disp, norm(now - then) + fro * rho);
            bd = std::max(bd, norm(now - then) + fro * rho);
          }
          break;
        }
      }
      if (b.s.motion == BodyMotion::rotating || b.s.motion == BodyMotion::responsive) {
        b.cos_a = std::cos(b.angle_rad);
        b.sin_a = std::sin(b.angle_rad);
        max_body_disp = std::max(max_body_disp, b.reach_m * std::abs(b.angle_rad - b.angle_at_rebuild));
        bd += b.reach_m * std::abs(b.angle_rad - b.angle_at_rebuild);
      }
      b.disp_bound_m = bd;
      walls_disp += bd;
    }
    t = static_cast<double>(steps + 1) * dt;
    update_world_primitives();
    const double max_disp = std::sqrt(max_disp2);
    const bool removed = sink_remove();
    if (removed || 2.0 * max_disp > set.skin_m || max_disp + max_body_disp > set.skin_m) {
      rebuild();  // its candidates' live bins and displacement bounds are those of no displacement
    } else {
      bb_travel += std::sqrt(max_speed2) * dt;
      bb.grow_live(2.0 * (bb_rebased ? bb_travel : max_disp), live_margin);
      if (bb.live_bins > kRebaseBins) rebase_bb();
      bw.grow_live(max_disp + walls_disp, live_margin);
      for (std::size_t p = 0; p < prims.size(); ++p)
        prim_disp[p] = bodies[static_cast<std::size_t>(prim_body[p])].disp_bound_m;
    }
  }

  // Re-basing the ball pairs' bins. The live bins open as the largest displacement since
  // the rebuild grows, and most of the skin's pairs are visited long before the next
  // rebuild. So once bins beyond kRebaseBins are live, the pairs are binned again by
  // their gap now (those touching or active in bin 0), and their bins open with the
  // bound on any ball's travel since: the sum of each step's largest speed times dt (a
  // pair closes by at most twice that). As for the rebuild's bins, every skip is one the
  // distance test would have made: the same bits, whenever and however often it re-bases.
  static constexpr int kRebaseBins = 2;
  void rebase_bb() {
    ContactList& L = bb;
    for (std::size_t k = 0; k < L.size(); ++k) {
      if (L.flags[k] & (kTouch | kActive)) {
        L.gap0[k] = 0.0;
        continue;
      }
      const auto i = static_cast<std::size_t>(L.a[k]), j = static_cast<std::size_t>(L.b[k]);
      L.gap0[k] = std::sqrt(norm2(x[j] - x[i])) - (radius[i] + radius[j]);
    }
    L.bin_by_gap(set.skin_m);
    L.grow_live(0.0, live_margin);
    bb_travel = 0.0;
    bb_rebased = true;
  }

  void bodies_full(double dt, double h) {
    body_torques();
    for (auto& b : bodies) {
      if (b.s.motion == BodyMotion::responsive) {
        const double wh = b.speed_half_rad_s;
        const double t_law = b.s.torque_law.torque_Nm(wh), t_drag = b.s.drag_Nm_s_per_rad * wh;
        b.motor_torque_Nm = t_law - t_drag;
        b.speed_rad_s = wh + (b.motor_torque_Nm + b.ball_torque_Nm) * (h / b.s.inertia_kg_m2);
        // the books use the full-step speed, as the contacts' works do
        b.account.motor_work_J += t_law * b.speed_rad_s * dt;
        b.win_motor_J += t_law * b.speed_rad_s * dt;
        b.account.drag_dissipated_J += t_drag * b.speed_rad_s * dt;
        b.account.kinetic_J = 0.5 * b.s.inertia_kg_m2 * b.speed_rad_s * b.speed_rad_s;
        if (b.lateral) {
          Vec3 f_el, f_damp;
          b.lateral_forces(b.u, b.vu_half, f_el, f_damp);
          b.f_sd = f_el + f_damp;
          b.vu = b.vu_half + (b.f_balls + b.f_sd) * (h / b.s.lateral_mass_kg);
          b.account.damper_dissipated_J -= dot(f_damp, b.vu_half) * dt;
          b.account.kinetic_J += 0.5 * b.s.lateral_mass_kg * norm2(b.vu);
          b.account.lateral_elastic_J = b.lateral_elastic_J();
        }
      } else if (b.s.motion == BodyMotion::rotating || b.s.motion == BodyMotion::prescribed) {
        b.motor_torque_Nm = -b.ball_torque_Nm;
      }
      b.account.speed_rad_s = b.speed_rad_s;
      b.account.motor_torque_Nm = b.motor_torque_Nm;
      b.account.ball_torque_Nm = b.ball_torque_Nm;
    }
    ++steps;
  }

  // One step on one thread. The second kick is left to the next step's ball pass
  // (`pending` on entry: the previous step's is still to be made); the books read the
  // full-step velocities as v + kick.
  void step_serial(bool pending) {
    const double dt = set.time_step_s;
    const double h = 0.5 * dt;
    kick_drift(dt, h, pending);
    sink_mark(dt, h);  // reads this step's force before the reset
    reset_touched_forces();
    bodies_half_and_rebuild(dt, h, 1);
    contacts_pass(bb, false, dt);
    contacts_pass(bw, true, dt);
    scatter_forces();
    bodies_full(dt, h);
    double step_diss = 0.0;
    account_serial(step_diss, true);
    series_books(step_diss);
  }

  // A barrier of the run's team: a counter and a generation word, spinning briefly, then
  // yielding, then sleeping on the generation (futex), so that a team on an
  // oversubscribed machine neither burns its time slice nor livelocks. A step is ~10 µs of
  // work in ~5 phases: libgomp's barrier (and a fork per step) cost more than the second
  // thread saves. Its atomics (acquire/release) are what ThreadSanitizer sees.
  struct TeamBarrier {
    alignas(64) std::atomic<int> arrived{0};
    alignas(64) std::atomic<std::uint32_t> generation{0};
    void wait(int team) {
      const std::uint32_t gen = generation.load(std::memory_order_acquire);
      if (arrived.fetch_add(1, std::memory_order_acq_rel) == team - 1) {
        arrived.store(0, std::memory_order_relaxed);
        generation.store(gen + 1, std::memory_order_release);
        generation.notify_all();
        return;
      }
      for (int k = 0; k < kSpins; ++k) {
        if (generation.load(std::memory_order_acquire) != gen) return;
        cpu_relax();
      }
      for (int k = 0; k < kYields; ++k) {
        if (generation.load(std::memory_order_acquire) != gen) return;
        std::this_thread::yield();
      }
      while (generation.load(std::memory_order_acquire) == gen) generation.wait(gen, std::memory_order_acquire);
    }
    static constexpr int kSpins = 4000, kYields = 50;
    static void cpu_relax() {
#if defined(__x86_64__) || defined(__i386__)
      __builtin_ia32_pause();
#endif
    }
  };
  TeamBarrier barrier;

  // A run of `count` steps on a team of `nt` threads, in one parallel region (no fork
  // per step). Per step: the ball pass | master: last step's books, bodies' half step,
  // rebuild | the force pass | the sums (master: bodies' second half) | the contacts'
  // work | — five barriers; the master's serial books overlap the next ball pass.
  // The region reads its arguments from members: libgomp hands the region only `this`
  // (its one hand-over ThreadSanitizer cannot see, see docs/dem.md).
  std::int64_t team_count = 0;
  bool team_pending = false;
  int threads_now = 1;
  void run_team(std::int64_t count, int nt, bool pending) {
    team_count = count;
    team_pending = pending;
    threads_now = nt;
    tsan_release(&tsan_sync);  // fork: libgomp's hand-over is invisible to ThreadSanitizer
#pragma omp parallel num_threads(threads_now)
    {
      tsan_acquire(&tsan_sync);
      const double dt = set.time_step_s;
      const double h = 0.5 * dt;
      const std::int64_t n_steps = team_count;
      const bool first_pending = team_pending;
#ifdef _OPENMP
      const int team = omp_get_num_threads();
#else
      const int team = 1;
#endif
      const bool master = thread_id() == 0;
      double step_diss = 0.0;
      for (std::int64_t s = 0; s < n_steps; ++s) {
        kick_drift(dt, h, first_pending || s > 0);
        barrier.wait(team);
        if (master) {
          if (s > 0) {
            account_serial(step_diss, false);
            series_books(step_diss);
          }
          sink_mark(dt, h);
          bodies_half_and_rebuild(dt, h, team);
        }
        barrier.wait(team);
        contacts_pass(bb, false, dt);
        contacts_pass(bw, true, dt);
        barrier.wait(team);
        gather_forces();
        if (master) bodies_full(dt, h);  // reads only the force pass's wall pairs
        barrier.wait(team);
        account_pass(bb, false);
        account_pass(bw, true);
        barrier.wait(team);
        step_diss = 0.0;
      }
      if (master) {
        account_serial(step_diss, false);
        series_books(step_diss);
      }
      tsan_release(&tsan_sync);  // join
    }
    tsan_acquire(&tsan_sync);
  }

  // `count` steps. Between runs the state is as after a full step (full-step velocities);
  // within a run each step's second kick is fused into the next step's ball pass.
  void run(std::int64_t count) {
    if (count <= 0) return;
    if (!prepared) prepare();
    const int nt = threads;
    const bool par = nt > 1 && n() + static_cast<int>(bb.size() + bw.size()) > set.min_parallel_items;
    if (par) {
      run_team(count, nt, false);
    } else {
      for (std::int64_t s = 0; s < count; ++s) step_serial(s > 0);
    }
    finish_kick(0.5 * set.time_step_s);
  }

  EnergyState energy_before_start() const;
  EnergyState energy() const {
    if (!prepared) return energy_before_start();
    EnergyState e;
    for (std::size_t i = 0; i < x.size(); ++i) {
      e.kinetic_translational_J += 0.5 * mass[i] * norm2(v[i]);
      e.kinetic_rotational_J += 0.5 * inertia[i] * norm2(w[i]);
      e.potential_J -= mass[i] * dot(set.gravity_m_per_s2, x[i]);
    }
    for (const auto* list : {&bb, &bw})
      for (std::size_t k = 0; k < list->size(); ++k)
        if (list->flags[k] & kTouch) {
          e.elastic_normal_J += list->out[k].u_n_J;
          e.elastic_tangential_J += list->out[k].u_t_new_J;
        }
    return e;
  }
};

// Before the first step there are no contact lists yet: the Hertz energy of balls placed
// in contact is summed over all pairs directly (no tangential history exists yet).
EnergyState Simulation::Impl::energy_before_start() const {
  EnergyState e;
  const std::size_t N = x.size();
  for (std::size_t i = 0; i < N; ++i) {
    e.kinetic_translational_J += 0.5 * mass[i] * norm2(v[i]);
    e.kinetic_rotational_J += 0.5 * inertia[i] * norm2(w[i]);
    e.potential_J -= mass[i] * dot(set.gravity_m_per_s2, x[i]);
    for (std::size_t j = i + 1; j < N; ++j) {
      const double overlap = radius[i] + radius[j] - norm(x[j] - x[i]);
      if (overlap > 0.0)
        e.elastic_normal_J += contact::hertz_energy_J(table.ball_ball(material[i], material[j]).youngs_eff_Pa,
                                                      contact::effective_radius_m(radius[i], radius[j]), overlap);
    }
    for (std::size_t p = 0; p < prims.size(); ++p) {
      const BodyState& body = bodies[static_cast<std::size_t>(prim_body[p])];
      const SurfaceContact sc = surface_contact(prims[p], to_body(body, x[i]), radius[i]);
      if (sc.valid && sc.overlap_m > 0.0)
        e.elastic_normal_J += contact::hertz_energy_J(table.ball_wall(material[i], body.s.material).youngs_eff_Pa,
                                                      radius[i], sc.overlap_m);
    }
  }
  return e;
}

// -------------------------------------------------------------------- public face

Simulation::Simulation(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Simulation::Simulation(Simulation&&) noexcept = default;
Simulation& Simulation::operator=(Simulation&&) noexcept = default;
Simulation::~Simulation() = default;

Result<Simulation> Simulation::create(const SceneSettings& s) {
  if (auto st = validate(s.simulation); !st) return Error{st.error()};
  auto table = MaterialTable::create(s.materials);
  if (!table) return Error{table.error()};
  return Simulation(std::make_unique<Impl>(s.simulation, std::move(table).value()));
}

Result<int> Simulation::add_ball(const BallSettings& b) {
  Impl& m = *impl_;
  const std::string f = "balls[" + std::to_string(m.n()) + "]";
  if (m.prepared) return Error{f + " cannot be added after the first step"};
  if (!(b.radius_m > 0.0) || !std::isfinite(b.radius_m)) return Error{f + ".radius_m must be > 0"};
  if (b.material < 0 || b.material >= m.table.material_count())
    return Error{f + ".material must name a material (0.." + std::to_string(m.table.material_count() - 1) + ")"};
  if (!std::isfinite(norm(b.position_m)) || !std::isfinite(norm(b.velocity_m_per_s)) ||
      !std::isfinite(norm(b.angular_velocity_rad_s)))
    return Error{f + " must have a finite position, velocity and angular velocity"};
  // every pair this ball can meet needs a row of the interaction table
  for (int other : m.material)
    if (!m.table.has_ball_ball(b.material, other))
      return Error{f + ".material: interactions.ball_ball has no row for materials " + std::to_string(b.material) +
                   " and " + std::to_string(other)};
  if (!m.table.has_ball_ball(b.material, b.material))
    return Error{f + ".material: interactions.ball_ball has no row for materials " + std::to_string(b.material) +
                 " and " + std::to_string(b.material)};
  for (const auto& body : m.bodies)
    if (!m.table.has_ball_wall(b.material, body.s.material))
      return Error{f + ".material: interactions.ball_wall has no row for ball material " + std::to_string(b.material) +
                   " and wall material " + std::to_string(body.s.material)};
  const double rho = m.table.material(b.material).density_kg_per_m3;
  const double mass = rho * 4.0 / 3.0 * kPi * b.radius_m * b.radius_m * b.radius_m;
  const double inertia = 0.4 * mass * b.radius_m * b.radius_m;
  m.x.push_back(b.position_m);
  m.v.push_back(b.velocity_m_per_s);
  m.w.push_back(b.angular_velocity_rad_s);
  m.radius.push_back(b.radius_m);
  m.mass.push_back(mass);
  m.inv_mass.push_back(1.0 / mass);
  m.inertia.push_back(inertia);
  m.inv_inertia.push_back(1.0 / inertia);
  m.material.push_back(b.material);
  const int id = static_cast<int>(m.id.size());
  m.id.push_back(id);
  m.index_of_id.push_back(id);
  m.dissipated_J.push_back(0.0);
  return id;
}

Result<int> Simulation::add_body(const BodySettings& b) {
  Impl& m = *impl_;
  const int bid = static_cast<int>(m.bodies.size());
  const std::string f = "bodies[" + std::to_string(bid) + "]";
  if (m.prepared) return Error{f + " cannot be added after the first step"};
  if (auto st = validate_body(b, f); !st) return Error{st.error()};
  if (b.material >= m.table.material_count())
    return Error{f + ".material must name a material (0.." + std::to_string(m.table.material_count() - 1) + ")"};
  for (int mat : m.material)
    if (!m.table.has_ball_wall(mat, b.material))
      return Error{f + ".material: interactions.ball_wall has no row for ball material " + std::to_string(mat) +
                   " and wall material " + std::to_string(b.material)};
  BodyState s;
  s.s = b;
  s.axis = normalized(b.axis);
  s.s.axis = s.axis;
  s.angle_rad = b.angle_rad;
  s.cos_a = std::cos(b.angle_rad);
  s.sin_a = std::sin(b.angle_rad);
  s.speed_rad_s = b.motion == BodyMotion::fixed ? 0.0 : b.speed_rad_s;
  s.speed_half_rad_s = s.speed_rad_s;
  for (const auto& p : b.primitives) s.reach_m = std::max(s.reach_m, primitive_reach(p, b.axis_point_m, s.axis));
  if (b.motion == BodyMotion::responsive && (b.lateral_stiffness_N_per_m > 0.0 || b.lateral_stop_stiffness_N_per_m > 0.0)) {
    s.lateral = true;
    s.u = s.perp(b.lateral_offset_m);
    Vec3 f_el, f_damp;
    s.lateral_forces(s.u, Vec3{}, f_el, f_damp);
    s.f_sd = f_el;
    s.account.lateral_elastic_J = s.lateral_elastic_J();
  }
  if (b.motion == BodyMotion::responsive) s.account.kinetic_J = 0.5 * b.inertia_kg_m2 * s.speed_rad_s * s.speed_rad_s;
  if (b.motion == BodyMotion::prescribed) {
    // the body's axis for its torque and speed: the carrier's
    s.axis = normalized(b.prescribed.carrier_axis);
    s.s.axis = s.axis;
    s.s.axis_point_m = b.prescribed.carrier_point_m;
    s.angle_rad = 0.0;
    s.cos_a = 1.0;
    s.sin_a = 0.0;
    s.speed_rad_s = s.speed_half_rad_s = b.prescribed.carrier_speed_rad_s;
    for (const auto& p : b.primitives) s.bounds.push_back(bounding_sphere(p));
    prescribed_pose(s, 0.0, s.R, s.T, s.kin_full);
    s.kin_half = s.kin_full;
  }
  if (b.motion == BodyMotion::responsive) s.motor_torque_Nm = b.torque_law.torque_Nm(s.speed_rad_s) - b.drag_Nm_s_per_rad * s.speed_rad_s;
  for (const auto& p : b.primitives) {
    m.prims.push_back(p);
    m.prim_body.push_back(bid);
  }
  m.bodies.push_back(std::move(s));
  return bid;
}

Status Simulation::set_sink(const SinkSettings& s) {
  if (auto st = validate_sink(s); !st) return st;
  impl_->sink = s;
  impl_->sink_on = true;
  return Ok{};
}
const SinkAccount& Simulation::sink_account() const { return impl_->sink_acc; }

Status Simulation::set_torque_law(int body, const TorqueLaw& law) {
  if (body < 0 || body >= body_count()) return Error{"set_torque_law: body " + std::to_string(body) + " does not exist"};
  auto& b = impl_->bodies[static_cast<std::size_t>(body)];
  if (b.s.motion != BodyMotion::responsive) return Error{"bodies[" + std::to_string(body) + "] is not responsive"};
  b.s.torque_law = law;
  return Ok{};
}

void Simulation::step() { impl_->run(1); }
void Simulation::run_steps(std::int64_t n) { impl_->run(n); }
void Simulation::run_for(double duration_s) { run_steps(std::llround(duration_s / impl_->set.time_step_s)); }

double Simulation::time_s() const { return impl_->t; }
std::int64_t Simulation::step_count() const { return impl_->steps; }
double Simulation::time_step_s() const { return impl_->set.time_step_s; }
int Simulation::ball_count() const { return impl_->n(); }
int Simulation::body_count() const { return static_cast<int>(impl_->bodies.size()); }
int Simulation::contact_count() const {
  int k = 0;
  for (const auto* list : {&impl_->bb, &impl_->bw})
    for (std::uint8_t fl : list->flags) k += (fl & kTouch) ? 1 : 0;
  return k;
}

namespace {
std::size_t at(const std::vector<int>& index_of_id, int ball) {
  return static_cast<std::size_t>(index_of_id[static_cast<std::size_t>(ball)]);
}
}  // namespace
Vec3 Simulation::position_m(int b) const { return impl_->x[at(impl_->index_of_id, b)]; }
Vec3 Simulation::velocity_m_per_s(int b) const { return impl_->v[at(impl_->index_of_id, b)]; }
Vec3 Simulation::angular_velocity_rad_s(int b) const { return impl_->w[at(impl_->index_of_id, b)]; }
double Simulation::radius_m(int b) const { return impl_->radius[at(impl_->index_of_id, b)]; }
double Simulation::mass_kg(int b) const { return impl_->mass[at(impl_->index_of_id, b)]; }
double Simulation::dissipated_by_ball_J(int b) const { return impl_->dissipated_J[at(impl_->index_of_id, b)]; }
Vec3 Simulation::body_point_m(int body, const Vec3& q) const {
  const auto& b = impl_->bodies[static_cast<std::size_t>(body)];
  switch (b.s.motion) {
    case BodyMotion::fixed: return q;
    case BodyMotion::prescribed: return b.T + b.R[0] * q.x + b.R[1] * q.y + b.R[2] * q.z;
    default: {
      const double a = b.angle_rad - b.s.angle_rad;
      return b.axis_at() + rotate_about(q - b.s.axis_point_m, b.axis, std::cos(a), std::sin(a));
    }
  }
}
Vec3 Simulation::body_velocity_at_m_per_s(int body, const Vec3& p) const {
  return Impl::wall_velocity(impl_->bodies[static_cast<std::size_t>(body)], p, true);
}
double Simulation::body_angle_rad(int b) const { return impl_->bodies[static_cast<std::size_t>(b)].angle_rad; }
double Simulation::body_speed_rad_s(int b) const { return impl_->bodies[static_cast<std::size_t>(b)].speed_rad_s; }
const std::string& Simulation::body_name(int b) const { return impl_->bodies[static_cast<std::size_t>(b)].s.name; }
std::vector<Primitive> Simulation::body_primitives_now(int b) const {
  // before the first step the walls are where they were given (the world at t = 0)
  const auto& prims = impl_->prims_world.size() == impl_->prims.size() ? impl_->prims_world : impl_->prims;
  std::vector<Primitive> out;
  for (std::size_t p = 0; p < prims.size(); ++p)
    if (impl_->prim_body[p] == b) out.push_back(prims[p]);
  return out;
}
const Dissipation& Simulation::dissipation() const { return impl_->diss; }
EnergyState Simulation::energy() const { return impl_->energy(); }
const BodyAccount& Simulation::body_account(int b) const { return impl_->bodies[static_cast<std::size_t>(b)].account; }
double Simulation::work_on_balls_J() const { return impl_->work_total_J; }
const std::vector<SeriesSample>& Simulation::series() const { return impl_->series; }
const EventStatistics& Simulation::event_statistics() const { return impl_->event_stats; }
const std::vector<ContactEvent>& Simulation::events() const { return impl_->event_log; }
Status Simulation::open_event_log(const std::string& path) {
  if (auto st = close_event_log(); !st) return st;
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (!f) return Error{"event log: cannot open " + path + " for writing"};
  impl_->event_file.reset(f);
  impl_->event_file_path = path;
  std::fprintf(f, "ball,partner_kind,partner,start_s,duration_s,mean_normal_force_N,max_normal_force_N,dissipated_J\n");
  return Ok{};
}
Status Simulation::close_event_log() {
  if (!impl_->event_file) return Ok{};
  std::FILE* f = impl_->event_file.release();
  const bool bad = std::ferror(f) != 0;
  const bool closed = std::fclose(f) == 0;
  if (bad || !closed) return Error{"event log: writing " + impl_->event_file_path + " failed"};
  return Ok{};
}
std::int64_t Simulation::neighbour_rebuilds() const { return impl_->rebuilds; }
int Simulation::begin_window() {
  impl_->begin_window();
  return impl_->screen_window;
}
int Simulation::window() const { return impl_->screen_window; }
void Simulation::close_open_events() { impl_->close_open_events(); }
ScreeningWindow Simulation::screening(int window) const {
  const auto& v = impl_->screened_by_window;
  return window >= 0 && static_cast<std::size_t>(window) < v.size() ? v[static_cast<std::size_t>(window)] : ScreeningWindow{};
}

std::uint64_t Simulation::state_hash() const {
  std::uint64_t h = 1469598103934665603ull;
  const Impl& m = *impl_;
  for (int b = 0; b < m.n(); ++b) {
    const auto i = at(m.index_of_id, b);
    for (const Vec3* p : {&m.x[i], &m.v[i], &m.w[i]}) { add_bits(h, p->x); add_bits(h, p->y); add_bits(h, p->z); }
  }
  for (const auto& b : m.bodies) { add_bits(h, b.angle_rad); add_bits(h, b.speed_rad_s); }
  return h;
}

}  // namespace milltwin::dem
