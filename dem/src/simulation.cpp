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
#include <cmath>
#include <cstring>
#include <numeric>
#include <string>
#include <tuple>

#ifdef _OPENMP
#include <omp.h>
#endif

#include "milltwin/dem/contact_model.hpp"

namespace milltwin::dem {

namespace {

constexpr double kPi = 3.14159265358979323846;

// A pair of a ball and a partner (ball or wall primitive). Persistent part: the
// tangential history, stored spring energy and the running event; the rest is scratch
// written by the force pass of the current step and read by the accounting pass.
struct Contact {
  int a = 0;  // ball index (internal order)
  int b = 0;  // ball index (a < b) or primitive index
  // persistent
  Vec3 disp;              // tangential displacement (m)
  double u_t_J = 0;       // tangential spring energy at the last step
  bool active = false;    // touching at the last force pass
  double ev_start_s = 0;
  std::int64_t ev_steps = 0;
  double ev_force_sum_N = 0, ev_force_max_N = 0, ev_dissipated_J = 0;
  // scratch of this step
  bool touching = false;
  bool sliding = false;     // at the Coulomb limit at this step
  bool closed = false;      // was active, separated at this step
  Vec3 n;                   // unit normal from a towards b
  Vec3 f_a;                 // total force on a
  Vec3 tau_a, tau_b;        // total torque on a and on b (b: ball only)
  Vec3 roll_a, roll_b;      // rolling-friction parts of those torques
  Vec3 damp_n, damp_t;      // damping parts of f_a (damp_t = 0 while sliding)
  Vec3 spring_t;            // the rest of the tangential force (all of it while sliding)
  Vec3 cp;                  // wall contacts: contact point (world)
  double f_hertz_N = 0;
  double u_n_J = 0, u_t_new_J = 0;
  double body_torque_Nm = 0;  // wall contacts: torque of the ball on the body about its axis
};

struct ContactKeyLess {
  bool operator()(const Contact& x, const Contact& y) const {
    return x.a != y.a ? x.a < y.a : x.b < y.b;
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
  double ball_torque_Nm = 0;    // this step
  double motor_torque_Nm = 0;   // this step
  BodyAccount account;
  // series accumulators
  double win_work_J = 0, win_speed_sum = 0, win_torque_sum = 0;
};

void add_bits(std::uint64_t& h, double v) {
  std::uint64_t u;
  std::memcpy(&u, &v, sizeof u);
  for (int i = 0; i < 8; ++i) {
    h ^= (u >> (8 * i)) & 0xffu;
    h *= 1099511628211ull;
  }
}

// Runs fn(0..n-1), split statically over nt threads when par (no fork at all otherwise:
// entering an OpenMP region costs microseconds even with one thread).
template <class F>
void parallel_for(int n, bool par, int nt, F&& fn) {
  if (par) {
#pragma omp parallel for schedule(static) num_threads(nt)
    for (int i = 0; i < n; ++i) fn(i);
  } else {
    for (int i = 0; i < n; ++i) fn(i);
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
  }
  return 0.0;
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

  // --- balls, hot state (SoA, internal canonical order once prepared)
  std::vector<Vec3> x, v, w, f, tq;
  std::vector<double> radius, mass, inv_mass, inertia, inv_inertia;
  // --- balls, cold
  std::vector<int> material, id;   // id: creation order
  std::vector<int> index_of_id;    // id -> internal index
  std::vector<double> dissipated_J;  // per ball (internal index)
  std::vector<Vec3> x_at_rebuild;

  // --- bodies and their primitives (flattened)
  std::vector<BodyState> bodies;
  std::vector<Primitive> prims;
  std::vector<int> prim_body;

  // --- contacts
  std::vector<Contact> bb, bw;
  std::vector<Contact> scratch;
  std::vector<int> bb_off, bb_ent;  // CSR: per ball, entries (contact index * 2 + side)
  std::vector<int> bw_off, bw_ent;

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
  std::vector<ContactEvent> event_log;

  explicit Impl(const SimulationSettings& s, MaterialTable tab)
      : set(s), table(std::move(tab)), event_stats(s.events) {
#ifdef _OPENMP
    threads = s.threads > 0 ? s.threads : omp_get_max_threads();
#else
    threads = 1;
#endif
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
    f.assign(static_cast<std::size_t>(N), Vec3{});
    tq.assign(static_cast<std::size_t>(N), Vec3{});
    dissipated_J.assign(static_cast<std::size_t>(N), 0.0);
    for (auto& b : bodies) {
      b.cos_a = std::cos(b.angle_rad);
      b.sin_a = std::sin(b.angle_rad);
      b.speed_half_rad_s = b.speed_rad_s;
    }
    rebuild();
    compute_forces(0.0);
    // The first force pass has no preceding step: its contacts start now, their books too.
    for (auto* list : {&bb, &bw})
      for (auto& c : *list) {
        c.u_t_J = c.touching ? c.u_t_new_J : 0.0;
        c.active = c.touching;
        c.ev_start_s = t;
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
      std::vector<int> head(static_cast<std::size_t>(ncell), -1), next(static_cast<std::size_t>(N), -1);
      std::vector<long> cell_of(static_cast<std::size_t>(N));
      auto cidx = [&](long cx, long cy, long cz) { return (cz * d[1] + cy) * d[0] + cx; };
      auto coords = [&](const Vec3& p) {
        return std::array<long, 3>{std::min(d[0] - 1, static_cast<long>((p.x - lo.x) / cell)),
                                   std::min(d[1] - 1, static_cast<long>((p.y - lo.y) / cell)),
                                   std::min(d[2] - 1, static_cast<long>((p.z - lo.z) / cell))};
      };
      // insert in reverse so each cell's list runs in increasing index
      for (int i = N - 1; i >= 0; --i) {
        const auto c = coords(x[static_cast<std::size_t>(i)]);
        const long ci = cidx(c[0], c[1], c[2]);
        cell_of[static_cast<std::size_t>(i)] = ci;
        next[static_cast<std::size_t>(i)] = head[static_cast<std::size_t>(ci)];
        head[static_cast<std::size_t>(ci)] = i;
      }
      std::vector<int> found;
      for (int i = 0; i < N; ++i) {
        const auto si = static_cast<std::size_t>(i);
        const auto c = coords(x[si]);
        found.clear();
        for (long dz = -1; dz <= 1; ++dz) {
          const long cz = c[2] + dz;
          if (cz < 0 || cz >= d[2]) continue;
          for (long dy = -1; dy <= 1; ++dy) {
            const long cy = c[1] + dy;
            if (cy < 0 || cy >= d[1]) continue;
            for (long dx = -1; dx <= 1; ++dx) {
              const long cx = c[0] + dx;
              if (cx < 0 || cx >= d[0]) continue;
              for (int j = head[static_cast<std::size_t>(cidx(cx, cy, cz))]; j >= 0; j = next[static_cast<std::size_t>(j)]) {
                if (j <= i) continue;
                const auto sj = static_cast<std::size_t>(j);
                const double reach = radius[si] + radius[sj] + skin;
                if (norm2(x[sj] - x[si]) < reach * reach) found.push_back(j);
              }
            }
          }
        }
        std::sort(found.begin(), found.end());
        for (int j : found) {
          Contact c2;
          c2.a = i;
          c2.b = j;
          scratch.push_back(c2);
        }
      }
    }
    merge(bb, scratch);
    // ball–wall candidates
    scratch.clear();
    for (int i = 0; i < N; ++i) {
      const auto si = static_cast<std::size_t>(i);
      for (int p = 0; p < static_cast<int>(prims.size()); ++p) {
        const BodyState& body = bodies[static_cast<std::size_t>(prim_body[static_cast<std::size_t>(p)])];
        Primitive pr = prims[static_cast<std::size_t>(p)];
        if (pr.kind == PrimitiveKind::cylinder_inside) {  // let balls near an open end be candidates
          pr.point_m -= pr.direction * (radius[si] + skin);
          pr.length_m += 2.0 * (radius[si] + skin);
        }
        const SurfaceContact sc = surface_contact(pr, to_body(body, x[si]), radius[si]);
        if (sc.valid && sc.overlap_m > -skin) {
          Contact c2;
          c2.a = i;
          c2.b = p;
          scratch.push_back(c2);
        }
      }
    }
    merge(bw, scratch);
    build_csr();
    x_at_rebuild = x;
    for (auto& b : bodies) b.angle_at_rebuild = b.angle_rad;
  }

  // New candidates (sorted) take over the persistent state of the old contacts with the
  // same key. An old contact still touching is always among the candidates (its gap is
  // below the skin); should one be missing, its event is closed here.
  void merge(std::vector<Contact>& old, std::vector<Contact>& fresh) {
    std::size_t k = 0;
    for (auto& c : fresh) {
      while (k < old.size() && ContactKeyLess{}(old[k], c)) {
        if (old[k].active) lost_contact(old[k], &old == &bw);
        ++k;
      }
      if (k < old.size() && old[k].a == c.a && old[k].b == c.b) {
        c.disp = old[k].disp;
        c.u_t_J = old[k].u_t_J;
        c.active = old[k].active;
        c.ev_start_s = old[k].ev_start_s;
        c.ev_steps = old[k].ev_steps;
        c.ev_force_sum_N = old[k].ev_force_sum_N;
        c.ev_force_max_N = old[k].ev_force_max_N;
        c.ev_dissipated_J = old[k].ev_dissipated_J;
        ++k;
      }
    }
    for (; k < old.size(); ++k)
      if (old[k].active) lost_contact(old[k], &old == &bw);
    old.swap(fresh);
  }

  void lost_contact(Contact& c, bool wall) {
    diss.sliding_J += c.u_t_J;  // its spring energy goes with it
    win_diss_J += c.u_t_J;
    c.ev_dissipated_J += c.u_t_J;
    c.u_t_J = 0.0;
    close_event(c, wall);
  }

  void build_csr() {
    const int N = n();
    auto build = [&](const std::vector<Contact>& list, bool two_sided, std::vector<int>& off, std::vector<int>& ent) {
      off.assign(static_cast<std::size_t>(N) + 1, 0);
      for (const auto& c : list) {
        ++off[static_cast<std::size_t>(c.a) + 1];
        if (two_sided) ++off[static_cast<std::size_t>(c.b) + 1];
      }
      for (int i = 0; i < N; ++i) off[static_cast<std::size_t>(i) + 1] += off[static_cast<std::size_t>(i)];
      ent.assign(static_cast<std::size_t>(off[static_cast<std::size_t>(N)]), 0);
      std::vector<int> fill(off.begin(), off.end() - 1);
      // entries in contact order: fixed for a given list, whatever the thread count
      for (int k = 0; k < static_cast<int>(list.size()); ++k) {
        const auto& c = list[static_cast<std::size_t>(k)];
        ent[static_cast<std::size_t>(fill[static_cast<std::size_t>(c.a)]++)] = 2 * k;
        if (two_sided) ent[static_cast<std::size_t>(fill[static_cast<std::size_t>(c.b)]++)] = 2 * k + 1;
      }
    };
    build(bb, true, bb_off, bb_ent);
    build(bw, false, bw_off, bw_ent);
  }

  // World point -> body frame (the body's walls are stored at angle 0).
  static Vec3 to_body(const BodyState& b, const Vec3& p) {
    if (b.s.motion == BodyMotion::fixed) return p;
    return b.s.axis_point_m + rotate_about(p - b.s.axis_point_m, b.axis, b.cos_a, -b.sin_a);
  }
  static Vec3 to_world_dir(const BodyState& b, const Vec3& d) {
    if (b.s.motion == BodyMotion::fixed) return d;
    return rotate_about(d, b.axis, b.cos_a, b.sin_a);
  }
  static Vec3 wall_velocity(const BodyState& b, const Vec3& p, double speed) {
    if (b.s.motion == BodyMotion::fixed) return {};
    return cross(b.axis * speed, p - b.s.axis_point_m);
  }

  // ---------------------------------------------------------------- forces
  // dt_hist: the time over which the tangential displacement grows at this pass (0 at setup).
  void compute_forces(double dt_hist) {
    const int nbb = static_cast<int>(bb.size());
    const int nbw = static_cast<int>(bw.size());
    const int N = n();
    const int nt = threads;
    const bool par = nt > 1 && nbb + nbw + N > set.min_parallel_items;
    parallel_for(nbb, par, nt, [&](int k) { ball_ball(bb[static_cast<std::size_t>(k)], dt_hist); });
    parallel_for(nbw, par, nt, [&](int k) { ball_wall(bw[static_cast<std::size_t>(k)], dt_hist); });
    // per ball, in the fixed order of its CSR entries
    parallel_for(N, par, nt, [&](int i) {
      const auto si = static_cast<std::size_t>(i);
      Vec3 fi = set.gravity_m_per_s2 * mass[si];
      Vec3 ti;
      for (int e = bb_off[si]; e < bb_off[si + 1]; ++e) {
        const int code = bb_ent[static_cast<std::size_t>(e)];
        const Contact& c = bb[static_cast<std::size_t>(code >> 1)];
        if (!c.touching) continue;
        if ((code & 1) == 0) { fi += c.f_a; ti += c.tau_a; }
        else { fi -= c.f_a; ti += c.tau_b; }
      }
      for (int e = bw_off[si]; e < bw_off[si + 1]; ++e) {
        const Contact& c = bw[static_cast<std::size_t>(bw_ent[static_cast<std::size_t>(e)] >> 1)];
        if (!c.touching) continue;
        fi += c.f_a;
        ti += c.tau_a;
      }
      f[si] = fi;
      tq[si] = ti;
    });
    for (auto& b : bodies) b.ball_torque_Nm = 0.0;
    for (const auto& c : bw)
      if (c.touching) bodies[static_cast<std::size_t>(prim_body[static_cast<std::size_t>(c.b)])].ball_torque_Nm += c.body_torque_Nm;
  }

  void separated(Contact& c) {
    if (!c.touching && !c.active) return;  // a candidate that was not touching: nothing to reset
    c.touching = false;
    c.closed = c.active;
    c.disp = Vec3{};
    c.u_t_new_J = 0.0;
    c.u_n_J = 0.0;
    c.f_hertz_N = 0.0;
  }

  // The contact law of brief section 3 on one contact; `u` is the relative velocity of the
  // ball with respect to its partner at the contact point (half-step velocities).
  void contact_law(Contact& c, const PairConstants& pc, double overlap, double r_eff, double m_eff, const Vec3& u,
                   double dt_hist) {
    using namespace contact;
    const Vec3& nrm = c.n;
    const double vn = dot(u, nrm);
    const Vec3 vt = u - nrm * vn;
    const double fh = hertz_force_N(pc.youngs_eff_Pa, r_eff, overlap);
    const double sqrt_rd = std::sqrt(r_eff * overlap);
    const double s_n = 2.0 * pc.youngs_eff_Pa * sqrt_rd;
    const double s_t = 8.0 * pc.shear_eff_Pa * sqrt_rd;
    const double c_n = damping_coefficient_N_s_per_m(pc.beta, s_n, m_eff);
    const double c_t = damping_coefficient_N_s_per_m(pc.beta, s_t, m_eff);
    Vec3 disp = project_history(c.disp, nrm) + vt * dt_hist;
    const TangentialOutcome tang = tangential_force(disp, vt, s_t, c_t, pc.static_friction, fh);
    c.disp = tang.displacement_m;
    c.damp_n = nrm * (-c_n * vn);
    c.sliding = tang.sliding;
    if (tang.sliding) {
      // At the Coulomb limit the whole tangential force is friction: its work (less the
      // change of the spring's energy) is booked as sliding, none as damping.
      c.damp_t = Vec3{};
      c.spring_t = tang.force_N;
    } else {
      c.damp_t = tang.damping_N;
      c.spring_t = tang.force_N - tang.damping_N;
    }
    c.f_a = nrm * (-fh) + c.damp_n + tang.force_N;
    c.f_hertz_N = fh;
    c.u_n_J = hertz_energy_J(pc.youngs_eff_Pa, r_eff, overlap);
    c.u_t_new_J = 0.5 * s_t * norm2(c.disp);
    c.touching = true;
    c.closed = false;
  }

  void ball_ball(Contact& c, double dt_hist) {
    const auto i = static_cast<std::size_t>(c.a), j = static_cast<std::size_t>(c.b);
    const Vec3 dxv = x[j] - x[i];
    const double rs = radius[i] + radius[j];
    const double d2 = norm2(dxv);
    if (d2 >= rs * rs || d2 == 0.0) { separated(c); return; }
    const double dist = std::sqrt(d2);
    c.n = dxv * (1.0 / dist);
    const double overlap = rs - dist;
    const PairConstants& pc = table.ball_ball(material[i], material[j]);
    const double r_eff = contact::effective_radius_m(radius[i], radius[j]);
    const double m_eff = contact::effective_mass_kg(mass[i], mass[j]);
    const Vec3 u = v[i] - v[j] + cross(w[i] * radius[i] + w[j] * radius[j], c.n);
    contact_law(c, pc, overlap, r_eff, m_eff, u, dt_hist);
    const Vec3 ft = c.damp_t + c.spring_t;
    c.roll_a = contact::rolling_torque_Nm(pc.rolling_friction, c.f_hertz_N, radius[i], w[i]);
    c.roll_b = contact::rolling_torque_Nm(pc.rolling_friction, c.f_hertz_N, radius[j], w[j]);
    c.tau_a = cross(c.n * radius[i], ft) + c.roll_a;
    c.tau_b = cross(c.n * radius[j], ft) + c.roll_b;
  }

  void ball_wall(Contact& c, double dt_hist) {
    const auto i = static_cast<std::size_t>(c.a);
    const BodyState& body = bodies[static_cast<std::size_t>(prim_body[static_cast<std::size_t>(c.b)])];
    const SurfaceContact sc = surface_contact(prims[static_cast<std::size_t>(c.b)], to_body(body, x[i]), radius[i]);
    if (!sc.valid || sc.overlap_m <= 0.0) { separated(c); return; }
    c.n = to_world_dir(body, sc.normal);
    c.cp = x[i] + c.n * radius[i];
    const PairConstants& pc = table.ball_wall(material[i], body.s.material);
    const Vec3 vw = wall_velocity(body, c.cp, body.speed_half_rad_s);
    const Vec3 u = v[i] + cross(w[i] * radius[i], c.n) - vw;
    // A wall is flat and immovable for the contact model (as in EDEM and LIGGGHTS):
    // R* = R, m* = m of the ball.
    contact_law(c, pc, sc.overlap_m, radius[i], mass[i], u, dt_hist);
    const Vec3 ft = c.damp_t + c.spring_t;
    // Rolling friction against a moving wall uses the ball's spin relative to the wall.
    c.roll_a = contact::rolling_torque_Nm(pc.rolling_friction, c.f_hertz_N, radius[i],
                                          w[i] - body.axis * (body.s.motion == BodyMotion::fixed ? 0.0 : body.speed_half_rad_s));
    c.tau_a = cross(c.n * radius[i], ft) + c.roll_a;
    c.roll_b = Vec3{};
    c.tau_b = Vec3{};
    // reaction on the body: force -f_a at the contact point, torque -roll_a
    c.body_torque_Nm = dot(cross(c.cp - body.s.axis_point_m, -c.f_a) - c.roll_a, body.axis);
  }

  // ---------------------------------------------------------------- events and books
  void close_event(Contact& c, bool wall) {
    ContactEvent e;
    e.ball = id[static_cast<std::size_t>(c.a)];
    e.partner_kind = wall ? PartnerKind::body : PartnerKind::ball;
    e.partner = wall ? prim_body[static_cast<std::size_t>(c.b)] : id[static_cast<std::size_t>(c.b)];
    if (!wall && e.partner < e.ball) std::swap(e.ball, e.partner);
    e.start_s = c.ev_start_s;
    e.duration_s = static_cast<double>(c.ev_steps) * set.time_step_s;
    e.mean_normal_force_N = c.ev_steps > 0 ? c.ev_force_sum_N / static_cast<double>(c.ev_steps) : 0.0;
    e.max_normal_force_N = c.ev_force_max_N;
    e.dissipated_J = c.ev_dissipated_J;
    event_stats.add(e);
    if (set.keep_events) event_log.push_back(e);
    c.active = false;
    c.ev_steps = 0;
    c.ev_force_sum_N = c.ev_force_max_N = c.ev_dissipated_J = 0.0;
  }

  // After the second kick: every force component's work with the full-step velocities.
  void account() {
    const double dt = set.time_step_s;
    const bool books = set.energy_accounting;
    double step_diss = 0.0;
    for (auto& b : bodies) b.account.ball_torque_Nm = b.ball_torque_Nm;
    auto one = [&](Contact& c, bool wall) {
      if (!c.touching) {
        if (c.closed) {
          // The spring energy left at separation is released into no work: dissipated.
          diss.sliding_J += c.u_t_J;
          step_diss += c.u_t_J;
          c.ev_dissipated_J += c.u_t_J;
          dissipated_J[static_cast<std::size_t>(c.a)] += wall ? c.u_t_J : 0.5 * c.u_t_J;
          if (!wall) dissipated_J[static_cast<std::size_t>(c.b)] += 0.5 * c.u_t_J;
          c.u_t_J = 0.0;
          close_event(c, wall);
          c.closed = false;
        }
        return;
      }
      if (!c.active) {  // a new event
        c.active = true;
        c.ev_start_s = t;
        c.ev_steps = 0;
        c.ev_force_sum_N = c.ev_force_max_N = c.ev_dissipated_J = 0.0;
      }
      ++c.ev_steps;
      c.ev_force_sum_N += c.f_hertz_N;
      c.ev_force_max_N = std::max(c.ev_force_max_N, c.f_hertz_N);
      if (!books) { c.u_t_J = c.u_t_new_J; return; }
      const auto i = static_cast<std::size_t>(c.a);
      Vec3 u;
      double e_roll;
      if (wall) {
        BodyState& body = bodies[static_cast<std::size_t>(prim_body[static_cast<std::size_t>(c.b)])];
        const double spd = body.s.motion == BodyMotion::fixed ? 0.0 : body.speed_rad_s;
        const Vec3 vw = wall_velocity(body, c.cp, spd);
        u = v[i] + cross(w[i] * radius[i], c.n) - vw;
        e_roll = -dot(c.roll_a, w[i] - body.axis * spd) * dt;
        const double work = (dot(c.f_a, vw) + dot(c.roll_a, body.axis * spd)) * dt;
        body.account.work_on_balls_J += work;
        body.win_work_J += work;
        work_total_J += work;
      } else {
        const auto j = static_cast<std::size_t>(c.b);
        u = v[i] - v[j] + cross(w[i] * radius[i] + w[j] * radius[j], c.n);
        e_roll = -(dot(c.roll_a, w[i]) + dot(c.roll_b, w[j])) * dt;
      }
      const double e_nd = -dot(c.damp_n, u) * dt;
      const double e_td = -dot(c.damp_t, u) * dt;
      const double e_sl = -dot(c.spring_t, u) * dt - (c.u_t_new_J - c.u_t_J);
      c.u_t_J = c.u_t_new_J;
      diss.normal_damping_J += e_nd;
      diss.tangential_damping_J += e_td;
      diss.sliding_J += e_sl;
      if (!c.sliding) diss.sticking_spring_residual_J += e_sl;
      diss.rolling_J += e_roll;
      const double e = e_nd + e_td + e_sl + e_roll;
      step_diss += e;
      c.ev_dissipated_J += e;
      if (wall) dissipated_J[i] += e;
      else { dissipated_J[i] += 0.5 * e; dissipated_J[static_cast<std::size_t>(c.b)] += 0.5 * e; }
    };
    for (auto& c : bb) one(c, false);
    for (auto& c : bw) one(c, true);

    // time series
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
        s.speed_rad_s.push_back(b.win_speed_sum / static_cast<double>(win_steps));
        s.torque_Nm.push_back(b.win_torque_sum / static_cast<double>(win_steps));
        b.win_work_J = b.win_speed_sum = b.win_torque_sum = 0.0;
      }
      series.push_back(std::move(s));
      win_steps = 0;
      win_diss_J = 0.0;
    }
  }

  // ---------------------------------------------------------------- the step
  void step() {
    if (!prepared) prepare();
    const double dt = set.time_step_s;
    const double h = 0.5 * dt;
    const int N = n();
    const int nt = threads;
    const bool par = nt > 1 && N > set.min_parallel_items;
    parallel_for(N, par, nt, [&](int i) {
      const auto si = static_cast<std::size_t>(i);
      v[si] += f[si] * (h * inv_mass[si]);
      w[si] += tq[si] * (h * inv_inertia[si]);
      x[si] += v[si] * dt;
    });
    double max_disp2 = 0.0;
    for (int i = 0; i < N; ++i) {
      const auto si = static_cast<std::size_t>(i);
      max_disp2 = std::max(max_disp2, norm2(x[si] - x_at_rebuild[si]));
    }
    double max_body_disp = 0.0;
    for (auto& b : bodies) {
      switch (b.s.motion) {
        case BodyMotion::fixed: break;
        case BodyMotion::rotating:
          b.speed_half_rad_s = b.speed_rad_s;
          b.angle_rad = b.s.angle_rad + b.s.speed_rad_s * (t + dt);
          break;
        case BodyMotion::responsive:
          b.speed_half_rad_s = b.speed_rad_s + (b.motor_torque_Nm + b.ball_torque_Nm) * (h / b.s.inertia_kg_m2);
          b.angle_rad += b.speed_half_rad_s * dt;
          break;
      }
      b.cos_a = std::cos(b.angle_rad);
      b.sin_a = std::sin(b.angle_rad);
      max_body_disp = std::max(max_body_disp, b.reach_m * std::abs(b.angle_rad - b.angle_at_rebuild));
    }
    t = static_cast<double>(steps + 1) * dt;
    const double max_disp = std::sqrt(max_disp2);
    if (2.0 * max_disp > set.skin_m || max_disp + max_body_disp > set.skin_m) rebuild();
    compute_forces(dt);
    parallel_for(N, par, nt, [&](int i) {
      const auto si = static_cast<std::size_t>(i);
      v[si] += f[si] * (h * inv_mass[si]);
      w[si] += tq[si] * (h * inv_inertia[si]);
    });
    for (auto& b : bodies) {
      if (b.s.motion == BodyMotion::responsive) {
        const double wh = b.speed_half_rad_s;
        b.motor_torque_Nm = b.s.torque_law.torque_Nm(wh) - b.s.drag_Nm_s_per_rad * wh;
        b.speed_rad_s = wh + (b.motor_torque_Nm + b.ball_torque_Nm) * (h / b.s.inertia_kg_m2);
        b.account.motor_work_J += b.motor_torque_Nm * b.speed_rad_s * dt;
      } else if (b.s.motion == BodyMotion::rotating) {
        b.motor_torque_Nm = -b.ball_torque_Nm;
      }
      b.account.speed_rad_s = b.speed_rad_s;
      b.account.motor_torque_Nm = b.motor_torque_Nm;
    }
    ++steps;
    account();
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
      for (const auto& c : *list)
        if (c.touching) {
          e.elastic_normal_J += c.u_n_J;
          e.elastic_tangential_J += c.u_t_new_J;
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
  if (b.motion == BodyMotion::responsive) s.motor_torque_Nm = b.torque_law.torque_Nm(s.speed_rad_s) - b.drag_Nm_s_per_rad * s.speed_rad_s;
  for (const auto& p : b.primitives) {
    m.prims.push_back(p);
    m.prim_body.push_back(bid);
  }
  m.bodies.push_back(std::move(s));
  return bid;
}

Status Simulation::set_torque_law(int body, const TorqueLaw& law) {
  if (body < 0 || body >= body_count()) return Error{"set_torque_law: body " + std::to_string(body) + " does not exist"};
  auto& b = impl_->bodies[static_cast<std::size_t>(body)];
  if (b.s.motion != BodyMotion::responsive) return Error{"bodies[" + std::to_string(body) + "] is not responsive"};
  b.s.torque_law = law;
  return Ok{};
}

void Simulation::step() { impl_->step(); }
void Simulation::run_steps(std::int64_t n) { for (std::int64_t k = 0; k < n; ++k) impl_->step(); }
void Simulation::run_for(double duration_s) { run_steps(std::llround(duration_s / impl_->set.time_step_s)); }

double Simulation::time_s() const { return impl_->t; }
std::int64_t Simulation::step_count() const { return impl_->steps; }
double Simulation::time_step_s() const { return impl_->set.time_step_s; }
int Simulation::ball_count() const { return impl_->n(); }
int Simulation::body_count() const { return static_cast<int>(impl_->bodies.size()); }
int Simulation::contact_count() const {
  int k = 0;
  for (const auto* list : {&impl_->bb, &impl_->bw})
    for (const auto& c : *list) k += c.touching ? 1 : 0;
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
double Simulation::body_angle_rad(int b) const { return impl_->bodies[static_cast<std::size_t>(b)].angle_rad; }
double Simulation::body_speed_rad_s(int b) const { return impl_->bodies[static_cast<std::size_t>(b)].speed_rad_s; }
const std::string& Simulation::body_name(int b) const { return impl_->bodies[static_cast<std::size_t>(b)].s.name; }
const Dissipation& Simulation::dissipation() const { return impl_->diss; }
EnergyState Simulation::energy() const { return impl_->energy(); }
const BodyAccount& Simulation::body_account(int b) const { return impl_->bodies[static_cast<std::size_t>(b)].account; }
double Simulation::work_on_balls_J() const { return impl_->work_total_J; }
const std::vector<SeriesSample>& Simulation::series() const { return impl_->series; }
const EventStatistics& Simulation::event_statistics() const { return impl_->event_stats; }
const std::vector<ContactEvent>& Simulation::events() const { return impl_->event_log; }
std::int64_t Simulation::neighbour_rebuilds() const { return impl_->rebuilds; }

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
