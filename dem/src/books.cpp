// The books: energy by mechanism (velocity Verlet's identity, see stepper.cpp), the
// contact events (closed into the event sink, Impl::closed_events), exact screening by
// window, the time series, and the energy state.
#include <algorithm>
#include <numeric>
#include <utility>
#include <vector>
#include <cstdio>

#include "engine.hpp"
#include "milltwin/dem/contact_model.hpp"
#include "milltwin/dem/output.hpp"

namespace milltwin::dem {

using namespace detail;

// The energy a contact's springs hold when it ends goes into no work: dissipated, each by
// its mechanism (the tangential spring's as sliding, an epsd rolling spring's as rolling, a
// JKR spring's at snap-off as cohesion), and into the event's record. Returns it all.
double Simulation::Impl::release_springs(ContactCold& c) {
  diss.sliding_J += c.u_t_J;
  double released = c.u_t_J;
  if (sub_models) {  // else the sub-models' springs hold nothing
    diss.rolling_J += c.u_r_J;
    diss.cohesion_J += c.u_coh_J;
    released = c.u_t_J + c.u_r_J + c.u_coh_J;
    c.u_r_J = c.u_coh_J = 0.0;
  }
  c.ev_dissipated_J += released;
  c.ev_win_J += released;
  c.u_t_J = 0.0;
  return released;
}

// A contact the rebuild lost while its event was open: its spring energy goes with it.
void Simulation::Impl::book_lost_contacts() {
  for (LostContact& l : lost) {
    win_diss_J += release_springs(l.cold);
    close_event(l.cold, l.a, l.b, l.wall);
  }
  lost.clear();
}

// Closes the event of contact (a, b) into the statistics, the screening and the sink, and
// resets its record (the caller clears its kActive flag).
void Simulation::Impl::close_event(ContactCold& c, int a, int b, bool wall) {
  ContactEvent e;
  e.ball = id[static_cast<std::size_t>(a)];
  e.partner_kind = wall ? PartnerKind::body : PartnerKind::ball;
  e.partner = wall ? prim_body[static_cast<std::size_t>(b)] : id[static_cast<std::size_t>(b)];
  if (!wall && e.partner < e.ball) std::swap(e.ball, e.partner);
  e.start_s = c.ev_start_s;
  e.duration_s = static_cast<double>(c.ev_steps) * set.time_step_s;
  e.mean_normal_force_N = c.ev_steps > 0 ? c.ev_force_sum_N / static_cast<double>(c.ev_steps) : 0.0;
  e.max_normal_force_N = c.ev_force_max_N;
  e.dissipated_J = c.ev_dissipated_J;
  e.plastic_J = c.ev_plastic_J;
  event_stats.add(e);
  screen_event(c, e.mean_normal_force_N);
  if (set.keep_events || event_file) closed_events.push_back(e);
  c.ev_steps = 0;
  c.ev_force_sum_N = c.ev_force_max_N = c.ev_dissipated_J = c.ev_win_J = c.ev_plastic_J = 0.0;
  c.ev_parts = -1;
}

// The sink's events to the kept log and the streamed file, between steps.
void Simulation::Impl::flush_events() {
  for (const ContactEvent& e : closed_events) {
    if (set.keep_events) event_log.push_back(e);
    if (event_file) {
      const std::string& kind =
          e.partner_kind == PartnerKind::ball ? kBallPartnerKind : bodies[static_cast<std::size_t>(e.partner)].s.name;
      std::fputs(event_csv_row(e, kind).c_str(), event_file.get());
    }
  }
  closed_events.clear();
}

// Exact screening: an event's dissipation in each window it lived in (per step), booked
// when it closes against the thresholds 0.5x, 1x and 2x run.screening_force_N.
void Simulation::Impl::screen_event(const ContactCold& c, double mean_force_N) {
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

void Simulation::Impl::begin_window() {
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

void Simulation::Impl::close_open_events() {
  for (auto* list : {&bb, &bw})
    for (std::size_t k = 0; k < list->size(); ++k)
      if (list->flags[k] & kActive) {
        close_event(list->cold[k], list->a[k], list->b[k], list == &bw);
        list->flags[k] = static_cast<std::uint8_t>(list->flags[k] & ~kActive);
      }
  flush_events();
}

// Every touching contact's force components' work with the full-step velocities
// (velocity Verlet's identity), into the contact's slots. The balls' full-step velocities
// are v + the deferred half kick (kick_v), the same bits the kick itself gives; a team
// reads them from v_full, w_full (`FromFull`), which its sums wrote with the same
// expression.
template <bool FromFull>
ContactWork Simulation::Impl::contact_work(const ContactList& L, std::size_t k, bool wall, double dt, double h) const {
  const ContactOut& c = L.out[k];
  ContactWork ew;
  const auto i = static_cast<std::size_t>(L.a[k]);
  const Vec3 vi = FromFull ? v_full[i] : v[i] + kick_v(i, h), wi = FromFull ? w_full[i] : w[i] + kick_w(i, h);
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
    const Vec3 vj = FromFull ? v_full[j] : v[j] + kick_v(j, h), wj = FromFull ? w_full[j] : w[j] + kick_w(j, h);
    u = vi - vj + cross(wi * radius[i] + wj * radius[j], c.n);
    e_roll = -(dot(c.roll_a, wi) + dot(c.roll_b, wj)) * dt;
  }
  ew.nd = -dot(c.n * c.damp_n_N, u) * dt;  // the damping vector as the law made it
  ew.td = -dot(c.damp_t, u) * dt;
  ew.sl = -dot(c.spring_t, u) * dt - (c.u_t_new_J - L.cold[k].u_t_J);
  if (sub_models) {
    ew.roll = e_roll - (c.u_r_new_J - L.cold[k].u_r_J);  // epsd: less what its spring stored (0 otherwise)
    ew.pl = c.w_p_new_J - L.cold[k].w_p_J;  // thornton: the plastic work of this step (0 otherwise)
  } else {  // the same values: both terms are 0 - 0
    ew.roll = e_roll;
    ew.pl = 0.0;
  }
  ew.total = ew.nd + ew.td + ew.sl + ew.roll + ew.pl;
  return ew;
}

// A team's share of the books, in the next step's ball pass: each thread takes a run
// (books_cut) of the pairs the last force pass found touching or just separated (every
// thread's touched list, in thread order: the pairs in index order), each contact's work
// (from v_full and w_full) and its event record; the terms of the sums over contacts, and
// the separations, packed in that order for the master's serial loop (account_serial),
// which keeps the sums' order. Each contact is visited by one thread; the runs
// concatenate in thread order, so the packed lists read in thread order are the list's
// order. A run cut by time rather than the thread's own touched list: the force pass's
// shares balance its own cost, not the books'.
void Simulation::Impl::account_pass(ContactList& L, bool wall) {
  const bool books = set.energy_accounting;
  const double dt = set.time_step_s, h = 0.5 * dt;
  const int me = thread_id();
  std::vector<PackedWork>& packed =
      wall ? touched[static_cast<std::size_t>(me)].wbw : touched[static_cast<std::size_t>(me)].wbb;
  packed.clear();
  const auto list_of = [&](int t) -> const std::vector<int>& {
    return wall ? touched[static_cast<std::size_t>(t)].bw : touched[static_cast<std::size_t>(t)].bb;
  };
  std::size_t total = 0;
  for (int t = 0; t < team_size; ++t) total += list_of(t).size();
  const auto [q0, q1] = books_cut.range(total, me, team_size);
  std::size_t base = 0;
  for (int t = 0; t < team_size && base < q1; base += list_of(t).size(), ++t) {
    const std::vector<int>& list = list_of(t);
    const std::size_t s0 = std::max(q0, base) - base, s1 = std::min(q1, base + list.size()) - base;
    for (std::size_t s = s0; s < s1; ++s) {
      const int kk = list[s];
      const auto k = static_cast<std::size_t>(kk);
      const std::uint8_t fl = L.flags[k];
      if (fl & kTouch) {
        const ContactWork ew = books ? contact_work<true>(L, k, wall, dt, h) : ContactWork{};
        touch_record(L, k, ew);
        if (books) packed.push_back({ew, L.a[k], wall ? prim_body[static_cast<std::size_t>(L.b[k])] : L.b[k], kk, fl});
      } else if (fl & kClosed) {
        packed.push_back({ContactWork{}, 0, 0, kk, fl});
      }
    }
  }
}

// Serially, in contact order (the sums' order fixes their rounding): books, events.
// `one_thread`: each touching contact's work and event record too, just before it is
// booked (one visit of the touched pairs instead of two; the same values); a team reads
// what its account_pass packed.
void Simulation::Impl::account_serial(double& step_diss, bool one_thread) {
  const bool books = set.energy_accounting;
  for (int wl = 0; wl < 2; ++wl) {
    ContactList& L = wl ? bw : bb;
    const bool wall = wl == 1;
    for (int tid = 0; tid < team_size; ++tid) {
      const Touched& tl = touched[static_cast<std::size_t>(tid)];
      if (!one_thread) {
        for (const PackedWork& p : wall ? tl.wbw : tl.wbb) {
          if (p.fl & kTouch) touch_sums(p.e, p.a, p.b, wall, p.fl, step_diss);
          else book_separation(L, static_cast<std::size_t>(p.k), wall, step_diss);
        }
        continue;
      }
      for (int kk : wall ? tl.bw : tl.bb) {
        const auto k = static_cast<std::size_t>(kk);
        const std::uint8_t fl = L.flags[k];
        if (!(fl & (kTouch | kClosed))) continue;
        if (fl & kTouch) {
          const ContactWork ew =
              books ? contact_work<false>(L, k, wall, set.time_step_s, 0.5 * set.time_step_s) : ContactWork{};
          touch_record(L, k, ew);
          if (books)
            touch_sums(ew, L.a[k], wall ? prim_body[static_cast<std::size_t>(L.b[k])] : L.b[k], wall, fl,
                       step_diss);
        } else {
          book_separation(L, k, wall, step_diss);
        }
      }
    }
  }
}

// At separation the springs' energy is released (release_springs), shared by the balls.
void Simulation::Impl::book_separation(ContactList& L, std::size_t k, bool wall, double& step_diss) {
  ContactCold& c = L.cold[k];
  const double released = release_springs(c);
  step_diss += released;
  dissipated_J[static_cast<std::size_t>(L.a[k])] += wall ? released : 0.5 * released;
  if (!wall) dissipated_J[static_cast<std::size_t>(L.b[k])] += 0.5 * released;
  close_event(c, L.a[k], L.b[k], wall);
  L.flags[k] = static_cast<std::uint8_t>(L.flags[k] & ~(kActive | kClosed));
}

// A touching contact's own record: its event (opened at its first step), and with the
// books its dissipation. Reads the spring energy of the last step (contact_work has).
void Simulation::Impl::touch_record(ContactList& L, std::size_t k, const ContactWork& ew) {
  const std::uint8_t fl = L.flags[k];
  ContactCold& c = L.cold[k];
  if (!(fl & kActive)) {  // a new event
    L.flags[k] = static_cast<std::uint8_t>(fl | kActive);
    c.ev_start_s = t;
    c.ev_steps = 0;
    c.ev_force_sum_N = c.ev_force_max_N = c.ev_dissipated_J = c.ev_win_J = c.ev_plastic_J = 0.0;
    c.ev_win = screen_window;
    c.ev_parts = -1;
  }
  const double fh = L.out[k].f_hertz_N;
  ++c.ev_steps;
  c.ev_force_sum_N += fh;
  c.ev_force_max_N = std::max(c.ev_force_max_N, fh);
  c.u_t_J = L.out[k].u_t_new_J;
  if (sub_models) {
    c.u_r_J = L.out[k].u_r_new_J;
    c.w_p_J = L.out[k].w_p_new_J;
    if (set.energy_accounting) c.ev_plastic_J += ew.pl;
  }
  if (!set.energy_accounting) return;
  const double total = ew.total;
  c.ev_dissipated_J += total;
  c.ev_win_J += total;
}

// A touching contact's terms of the sums over contacts (the books by mechanism, the
// bodies' work, each ball's share): `a`, `b` its balls, or its ball and the wall's body;
// `fl` its flags at this step.
void Simulation::Impl::touch_sums(const ContactWork& ew, int a, int b, bool wall, std::uint8_t fl,
                                  double& step_diss) {
  if (wall) {
    BodyState& body = bodies[static_cast<std::size_t>(b)];
    body.account.work_on_balls_J += ew.work;
    body.win_work_J += ew.work;
    if (motor_does_wall_work(body)) {  // its motor does just this work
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
  diss.plastic_J += ew.pl;
  step_diss += ew.total;
  if (wall) {
    dissipated_J[static_cast<std::size_t>(a)] += ew.total;
  } else {
    dissipated_J[static_cast<std::size_t>(a)] += 0.5 * ew.total;
    dissipated_J[static_cast<std::size_t>(b)] += 0.5 * ew.total;
  }
}

void Simulation::Impl::series_books(double step_diss) {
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

EnergyState Simulation::Impl::energy() const {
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
        e.elastic_rolling_J += list->out[k].u_r_new_J;
      }
  return e;
}

// Before the first step there are no contact lists yet: the Hertz energy of balls placed
// in contact is summed over all pairs directly (no tangential history exists yet).
EnergyState Simulation::Impl::energy_before_start() const {
  EnergyState e;
  const std::size_t N = x.size();
  // The overlapping pairs (i < j), found by a sweep along x (a pair farther apart in x
  // than the two largest radii cannot overlap), then visited in the order of the plain
  // double loop over i < j, so the sum has the same bits as that loop at ~1/50 of its
  // cost for a 20,000-bead fill.
  std::vector<std::pair<std::size_t, std::size_t>> pairs;
  {
    std::vector<std::size_t> by_x(N);
    std::iota(by_x.begin(), by_x.end(), std::size_t{0});
    std::sort(by_x.begin(), by_x.end(), [&](std::size_t p, std::size_t q) { return x[p].x < x[q].x; });
    const double r_max = N > 0 ? *std::max_element(radius.begin(), radius.end()) : 0.0;
    for (std::size_t a = 0; a < N; ++a) {
      const std::size_t i = by_x[a];
      for (std::size_t b = a + 1; b < N && x[by_x[b]].x - x[i].x <= radius[i] + r_max; ++b) {
        const std::size_t j = by_x[b];
        if (radius[i] + radius[j] - norm(x[j] - x[i]) > 0.0) pairs.emplace_back(std::min(i, j), std::max(i, j));
      }
    }
    std::sort(pairs.begin(), pairs.end());
  }
  std::size_t next_pair = 0;
  for (std::size_t i = 0; i < N; ++i) {
    e.kinetic_translational_J += 0.5 * mass[i] * norm2(v[i]);
    e.kinetic_rotational_J += 0.5 * inertia[i] * norm2(w[i]);
    e.potential_J -= mass[i] * dot(set.gravity_m_per_s2, x[i]);
    for (; next_pair < pairs.size() && pairs[next_pair].first == i; ++next_pair) {
      const std::size_t j = pairs[next_pair].second;
      const double overlap = radius[i] + radius[j] - norm(x[j] - x[i]);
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

}  // namespace milltwin::dem
