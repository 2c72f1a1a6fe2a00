// The force pass: the contact law on every live candidate (in parallel, into per-contact
// slots), then the sums of forces and torques per ball and the balls' torque on the bodies.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>

#include "engine.hpp"
#include "milltwin/dem/contact_model.hpp"
#include "surface_contact_inline.hpp"

namespace milltwin::dem {

using namespace detail;

namespace {

// A JKR pair's constants (contact::jkr_constants), a function of Y*, R* and gamma alone: a
// small memo per thread by R* (a bed of one bead size has one R* per pair kind, a few bins
// a few dozen), so that a step takes no cube root. A slot holds its whole key: a clash
// only recomputes.
const contact::JkrConstants& jkr_of(const PairConstants& pc, double r_eff_m) {
  struct Slot {
    double youngs_eff_Pa = -1, gamma_J_m2 = -1;
    contact::JkrConstants k;
  };
  thread_local std::array<Slot, 32> memo;
  std::uint64_t bits;
  std::memcpy(&bits, &r_eff_m, sizeof bits);
  Slot& s = memo[((bits * 0x9E3779B97F4A7C15ull) >> 59) & 31];
  if (s.k.r_eff_m != r_eff_m || s.youngs_eff_Pa != pc.youngs_eff_Pa || s.gamma_J_m2 != pc.surface_energy_J_m2) {
    s.k = contact::jkr_constants(pc.youngs_eff_Pa, r_eff_m, pc.surface_energy_J_m2);
    s.youngs_eff_Pa = pc.youngs_eff_Pa;
    s.gamma_J_m2 = pc.surface_energy_J_m2;
  }
  return s.k;
}

// The law (contact_model.hpp's hertz_mindlin) on one contact; `u` is the relative velocity
// of the ball with respect to its partner at the contact point (half-step velocities).
// Stores the displacement, the flags and the parts of the force the books need; returns
// the tangential force.
Vec3 contact_law(ContactList& L, std::size_t k, const Vec3& nrm, const PairConstants& pc, double overlap,
                 const Vec3& u, double dt_hist, double& fh_out) {
  ContactOut& o = L.out[k];
  const contact::ContactGeometry g{nrm, overlap, u};
  // the pair's normal spring (Hertz the common case), then Mindlin on it
  const contact::ContactForces r = [&] {
    if (pc.normal_model == NormalModel::thornton) {
      ContactCold& c = L.cold[k];
      const contact::PlasticSpring ps =
          contact::thornton_normal(pc.youngs_eff_Pa, L.pk[k].r_eff_m, pc.yield_pressure_Pa, overlap, c.normal_spring_state);
      c.normal_spring_state = ps.max_overlap_m;
      o.w_p_new_J = ps.plastic_work_J;
      return contact::mindlin(pc, L.pk[k], g, L.disp[k], dt_hist, ps.spring);
    }
    o.w_p_new_J = 0.0;
    if (pc.cohesion == Cohesion::jkr) {
      ContactCold& c = L.cold[k];
      const contact::NormalSpring js = contact::jkr_normal(jkr_of(pc, L.pk[k].r_eff_m), overlap, c.normal_spring_state);
      c.u_coh_J = js.energy_J;  // released into the cohesion book if it snaps off
      return contact::mindlin(pc, L.pk[k], g, L.disp[k], dt_hist, js);
    }
    return contact::hertz_mindlin(pc, L.pk[k], g, L.disp[k], dt_hist);
  }();
  L.disp[k] = r.displacement_m;
  // At the Coulomb limit the whole tangential force is friction: its work (less the
  // change of the spring's energy) is booked as sliding, none as damping.
  L.flags[k] = static_cast<std::uint8_t>((L.flags[k] & kActive) | kTouch | (r.sliding ? kSliding : 0));
  o.damp_t = r.tangential_damping_N;
  o.spring_t = r.tangential_spring_N;
  o.n = nrm;
  o.damp_n_N = r.normal_damping_along_n_N;
  L.fa[k] = r.force_N;
  o.f_hertz_N = r.hertz_force_N;
  o.u_n_J = r.normal_energy_J;
  o.u_t_new_J = r.tangential_energy_J;
  fh_out = r.friction_load_N;  // rolling friction's load (Hertz, thornton: F_n)
  return r.tangential_N;
}

// The rolling spring (RollingModel::epsd) of contact k: one step of contact::rolling_epsd
// with the pair's constants at this overlap; keeps the spring and its energy, returns the
// torque on the ball (its partner takes the opposite). `ir`: the pair's rolling inertia,
// `w_rel` the ball's angular velocity relative to its partner.
Vec3 rolling_spring(ContactList& L, std::size_t k, const PairConstants& pc, double fh, double overlap, double ir,
                    const Vec3& nrm, const Vec3& w_rel, double dt_hist) {
  const contact::RollingSpringConstants c = contact::rolling_spring_constants(
      pc.rolling_friction, pc.rolling_damping_ratio, fh, overlap, L.pk[k].r_eff_m, ir);
  const contact::RollingSpringOutcome r = contact::rolling_epsd(c, L.cold[k].roll_spring_Nm, nrm, w_rel, dt_hist);
  L.cold[k].roll_spring_Nm = r.spring_Nm;
  L.out[k].u_r_new_J = r.energy_J;
  return r.torque_Nm;
}

void separated(ContactList& L, std::size_t k, bool sub_models) {
  const std::uint8_t fl = L.flags[k];
  if (!(fl & (kTouch | kActive))) return;  // a candidate that was not touching: nothing to reset
  L.flags[k] = static_cast<std::uint8_t>((fl & kActive) ? (kActive | kClosed) : 0);
  L.disp[k] = Vec3{};
  if (sub_models) {
    L.cold[k].roll_spring_Nm = Vec3{};  // its energy (cold.u_r_J) is released by the books at the separation
    L.cold[k].normal_spring_state = 0.0; // a new contact starts undeformed (its plastic work is booked)
    L.cold[k].w_p_J = 0.0;
  }
  L.fa[k] = L.ta[k] = L.tb[k] = Vec3{};  // non-touching pairs add zero (sum_forces adds all)
  ContactOut& o = L.out[k];
  o.u_t_new_J = 0.0;
  o.u_n_J = 0.0;
  o.f_hertz_N = 0.0;
}

// True only where surface_contact_inline finds no overlap (overlap <= 0 or no valid
// contact), decided without its square root and division: the common case of a
// candidate near a wall but not on it. The margins dwarf the rounding of either test.
bool surely_apart(const Primitive& p, const Vec3& c, double r) {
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

}  // namespace

void Simulation::Impl::ball_ball(std::size_t k, double dt_hist) {
  ContactList& L = bb;
  const auto i = static_cast<std::size_t>(L.a[k]), j = static_cast<std::size_t>(L.b[k]);
  const Vec3 dxv = x[j] - x[i];
  const double rs = radius[i] + radius[j];
  const double d2 = norm2(dxv);
  const PairConstants& pc = pc_bb_base()[L.pc[k]];
  if (d2 >= rs * rs || d2 == 0.0) {
    // a JKR contact holds to its snap-off overlap (< 0)
    if (!(pc.cohesion == Cohesion::jkr && (L.flags[k] & kTouch) && d2 > 0.0 &&
          rs - std::sqrt(d2) > jkr_of(pc, L.pk[k].r_eff_m).snap_overlap_m)) {
      separated(L, k, sub_models);
      return;
    }
  }
  const double dist = std::sqrt(d2);
  const Vec3 nrm = dxv * (1.0 / dist);
  const double overlap = rs - dist;
  const Vec3 u = v[i] - v[j] + cross(w[i] * radius[i] + w[j] * radius[j], nrm);
  double fh;
  const Vec3 ft = contact_law(L, k, nrm, pc, overlap, u, dt_hist, fh);
  ContactOut& o = L.out[k];
  o.u_r_new_J = 0.0;
  switch (pc.has_rolling_model ? pc.rolling_model : set.rolling_model) {
    case RollingModel::relative:
      o.roll_a = contact::rolling_torque_Nm(pc.rolling_friction, fh, L.pk[k].r_eff_m, w[i] - w[j]);
      o.roll_b = -o.roll_a;
      break;
    case RollingModel::epsd: {
      const double ir = contact::rolling_inertia_kg_m2(inertia[i], mass[i], radius[i], inertia[j], mass[j], radius[j]);
      o.roll_a = rolling_spring(L, k, pc, fh, overlap, ir, nrm, w[i] - w[j], dt_hist);
      o.roll_b = -o.roll_a;
      break;
    }
    case RollingModel::own: {
      const contact::RollingPair rp = contact::rolling_torques_own_Nm(pc.rolling_friction, fh, radius[i], w[i], radius[j], w[j]);
      o.roll_a = rp.on_a_Nm;
      o.roll_b = rp.on_b_Nm;
      break;
    }
  }
  L.ta[k] = cross(nrm * radius[i], ft) + o.roll_a;
  L.tb[k] = cross(nrm * radius[j], ft) + o.roll_b;
}

void Simulation::Impl::ball_wall(std::size_t k, double dt_hist) {
  ContactList& L = bw;
  const auto i = static_cast<std::size_t>(L.a[k]);
  const auto p = static_cast<std::size_t>(L.b[k]);
  const BodyState& body = bodies[static_cast<std::size_t>(prim_body[p])];
  const SurfaceContact sc = detail::surface_contact_inline(prims_world[p], x[i], radius[i]);
  const PairConstants& pc = pc_bw_base()[L.pc[k]];
  if (!sc.valid || sc.overlap_m <= 0.0) {
    // a JKR contact holds to its snap-off overlap (< 0)
    if (!(sc.valid && pc.cohesion == Cohesion::jkr && (L.flags[k] & kTouch) &&
          sc.overlap_m > jkr_of(pc, L.pk[k].r_eff_m).snap_overlap_m)) {
      separated(L, k, sub_models);
      return;
    }
  }
  const Vec3 nrm = sc.normal;
  const Vec3 cp = x[i] + nrm * radius[i];
  const Vec3 vw = wall_velocity(body, cp, false);
  const Vec3 u = v[i] + cross(w[i] * radius[i], nrm) - vw;
  double fh;
  const Vec3 ft = contact_law(L, k, nrm, pc, sc.overlap_m, u, dt_hist, fh);
  ContactOut& o = L.out[k];
  o.u_r_new_J = 0.0;
  // Rolling friction against a moving wall uses the ball's spin relative to the wall (own
  // and relative coincide: R* of a flat wall is the ball's radius).
  if ((pc.has_rolling_model ? pc.rolling_model : set.rolling_model) == RollingModel::epsd) {
    const double ir = inertia[i] + mass[i] * radius[i] * radius[i];
    o.roll_a = rolling_spring(L, k, pc, fh, sc.overlap_m, ir, nrm, w[i] - body_omega(body, false), dt_hist);
  } else {
    o.roll_a = contact::rolling_torque_Nm(pc.rolling_friction, fh, radius[i], w[i] - body_omega(body, false));
  }
  o.roll_b = cp;  // wall contacts keep the contact point in roll_b's slot
  L.ta[k] = cross(nrm * radius[i], ft) + o.roll_a;
  // reaction on the body: force -f_a at the contact point, torque -roll_a
  const Vec3 ap = torque_axis_point(body);
  o.body_torque_Nm = dot(cross(cp - ap, -L.fa[k]) - o.roll_a, body.axis);
}

// The force pass over the live candidates. An orphaned work-sharing loop over the words
// of the live bits: inside run_team's parallel region thread t takes the t-th range of
// words (static schedule), so its touched list continues the previous thread's in index
// order; outside one it runs on the calling thread.
void Simulation::Impl::contacts_pass(ContactList& L, bool wall, double dt_hist, int team) {
  const int tid = team > 1 ? thread_id() : 0;
  std::vector<int>& mine = wall ? touched[static_cast<std::size_t>(tid)].bw : touched[static_cast<std::size_t>(tid)].bb;
  mine.clear();
  long w0 = 0, w1 = static_cast<long>(L.live.size());
  if (team > 1) {
    const std::vector<long>& share = wall ? share_bw : share_bb;
    w0 = share[static_cast<std::size_t>(tid)];
    w1 = share[static_cast<std::size_t>(tid) + 1];
  }
  const std::uint64_t* live = L.live.data();
  if (wall) {
    const double* gap0 = L.gap0.data();
    const double* d2 = disp2.data();
    const std::uint8_t* fl = L.flags.data();
    for (long wd = w0; wd < w1; ++wd)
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
    for (long wd = w0; wd < w1; ++wd)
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
// ball–wall pairs by index. The touching pairs of the lists, in index order, are added to
// the balls in [i0, i1) (add_touching_forces): one thread adds them to every ball, onto
// f = weight (reset_touched_forces; scatter_forces); a team's threads each to the balls of
// their own range (gather_forces). Both add the same terms to each ball in the same order
// (the same bits). No kick here: the second kick is deferred to the next drift pass.
void Simulation::Impl::add_touching_forces(int i0, int i1) {
  const auto mine = [&](int i) { return i >= i0 && i < i1; };
  for (int tid = 0; tid < team_size; ++tid)
    for (int kk : touched[static_cast<std::size_t>(tid)].bb) {
      const auto k = static_cast<std::size_t>(kk);
      if (!(bb.flags[k] & kTouch)) continue;
      const int i = bb.a[k], j = bb.b[k];
      if (mine(i)) {
        f[static_cast<std::size_t>(i)] += bb.fa[k];
        tq[static_cast<std::size_t>(i)] += bb.ta[k];
      }
      if (mine(j)) {
        f[static_cast<std::size_t>(j)] -= bb.fa[k];
        tq[static_cast<std::size_t>(j)] += bb.tb[k];
      }
    }
  for (int tid = 0; tid < team_size; ++tid)
    for (int kk : touched[static_cast<std::size_t>(tid)].bw) {
      const auto k = static_cast<std::size_t>(kk);
      if (!(bw.flags[k] & kTouch)) continue;
      const int i = bw.a[k];
      if (!mine(i)) continue;
      f[static_cast<std::size_t>(i)] += bw.fa[k];
      tq[static_cast<std::size_t>(i)] += bw.ta[k];
    }
}

void Simulation::Impl::scatter_forces() { add_touching_forces(0, n()); }

// A team's sums: each thread owns a range of balls (sums_cut), starts them from their
// weight and adds the touching pairs whose ball is in its range. A thread reads only the
// touching pairs, not every candidate entry of its balls (a gather over per-ball entries
// visited ~10 candidates per contact). Then, for its balls with a touching contact, the
// full-step velocities the contacts' work reads (full_step_velocities).
void Simulation::Impl::gather_forces() {
  const Vec3 g = set.gravity_m_per_s2;
  const int tid = thread_id();
  if (timed_cuts()) sums_cut.mark(tid, 0);
  const auto range = sums_cut.range(static_cast<std::size_t>(n()), tid, team_size);
  const int i0 = static_cast<int>(range.first), i1 = static_cast<int>(range.second);
  for (int i = i0; i < i1; ++i) {
    const auto si = static_cast<std::size_t>(i);
    f[si] = g * mass[si];
    tq[si] = Vec3{};
  }
  add_touching_forces(i0, i1);
  full_step_velocities(i0, i1);
  if (timed_cuts()) sums_cut.mark(tid, 1);
}

// The full-step velocities (v_full, w_full: v + the deferred half kick, as kick_v gives it)
// of the balls in [i0, i1) with a touching contact, which the team's contacts' work reads
// while the next ball pass changes v and w (a ball of several contacts is written again
// with the same bits).
void Simulation::Impl::full_step_velocities(int i0, int i1) {
  const double h = 0.5 * set.time_step_s;
  const auto full = [&](int i) {
    if (i < i0 || i >= i1) return;
    const auto si = static_cast<std::size_t>(i);
    v_full[si] = v[si] + kick_v(si, h);
    w_full[si] = w[si] + kick_w(si, h);
  };
  for (int tid = 0; tid < team_size; ++tid) {
    for (int kk : touched[static_cast<std::size_t>(tid)].bb)
      if (bb.flags[static_cast<std::size_t>(kk)] & kTouch) {
        full(bb.a[static_cast<std::size_t>(kk)]);
        full(bb.b[static_cast<std::size_t>(kk)]);
      }
    for (int kk : touched[static_cast<std::size_t>(tid)].bw)
      if (bw.flags[static_cast<std::size_t>(kk)] & kTouch) full(bw.a[static_cast<std::size_t>(kk)]);
  }
}

// One thread's sums start from the weight (scatter_forces). Only balls of the last
// step's touched pairs hold more than their weight (gather_forces and scatter_forces
// leave the others at exactly g m), so only they are reset, after the ball pass has
// read the force and before a rebuild renames the pairs.
void Simulation::Impl::reset_touched_forces() {
  const Vec3 g = set.gravity_m_per_s2;
  auto reset = [&](int i) {
    const auto si = static_cast<std::size_t>(i);
    f[si] = g * mass[si];
    tq[si] = Vec3{};
  };
  for (int tid = 0; tid < team_size; ++tid) {
    const Touched& t = touched[static_cast<std::size_t>(tid)];
    for (int k : t.bb) {
      reset(bb.a[static_cast<std::size_t>(k)]);
      reset(bb.b[static_cast<std::size_t>(k)]);
    }
    for (int k : t.bw) reset(bw.a[static_cast<std::size_t>(k)]);
  }
}

void Simulation::Impl::body_torques() {
  for (auto& b : bodies) {
    b.ball_torque_Nm = 0.0;
    b.f_balls = Vec3{};
  }
  // the touching wall pairs are in the touched lists, in index order (the sums' order)
  for (int tid = 0; tid < team_size; ++tid)
    for (int kk : touched[static_cast<std::size_t>(tid)].bw) {
      const auto k = static_cast<std::size_t>(kk);
      if (!(bw.flags[k] & kTouch)) continue;
      BodyState& b = bodies[static_cast<std::size_t>(prim_body[static_cast<std::size_t>(bw.b[k])])];
      b.ball_torque_Nm += bw.out[k].body_torque_Nm;
      if (b.lateral) b.f_balls -= bw.fa[k];
    }
  for (auto& b : bodies)
    if (b.lateral) b.f_balls = b.perp(b.f_balls);
}

}  // namespace milltwin::dem
