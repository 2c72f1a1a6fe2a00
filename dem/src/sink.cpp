// The discharge plane (sink.hpp): a stage of the step. In the step's serial part, after
// the drift of step n + 1 (x holds x_{n+1}, v the half step v_{n+1/2}, f and tq still step
// n's force), balls past the plane are marked; what they take is booked at step n, the
// last step the books saw them at: x_n = x - v dt, v_n = v - the half kick (to rounding),
// and the springs of their contacts at step n, whose events close then. Before the
// neighbour lists of the same step the marked balls leave the arrays (and their pairs the
// contact lists) and a rebuild follows.
#include "milltwin/dem/sink.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "engine.hpp"

namespace milltwin::dem {

using namespace detail;

Status validate_sink(const SinkSettings& s) {
  if (!std::isfinite(norm(s.point_m))) return Error{"sink.point_m must be finite"};
  const double n = norm(s.normal);
  if (!(n > 0.0) || !std::isfinite(n)) return Error{"sink.normal must be a non-zero vector"};
  if (!(s.footprint_radius_m >= 0.0) || !std::isfinite(s.footprint_radius_m)) return Error{"sink.footprint_radius_m must be >= 0"};
  return Ok{};
}

// Every thread of the team (one thread: the whole range), after its drift: the balls of
// its range past the plane or spilled, coded in `leaving` (1 discharged, 2 spilled past
// the plane, 3 spilled by spilled_if; 0 staying) and listed in increasing index in its
// touched record for sink_mark. The test reads x_{n+1} and t_n only.
void Simulation::Impl::sink_scan(int team) {
  if (!sink_on) return;
  const int tid = team > 1 ? thread_id() : 0;
  const long N = n();
  const long i0 = N * tid / team, i1 = N * (tid + 1) / team;
  std::vector<int>& found = touched[static_cast<std::size_t>(tid)].sink;
  found.clear();
  const Vec3 nrm = normalized(sink.normal);
  const double r2 = sink.footprint_radius_m * sink.footprint_radius_m;
  for (long i = i0; i < i1; ++i) {
    const auto si = static_cast<std::size_t>(i);
    const Vec3 rel = x[si] - sink.point_m;
    const double along = dot(rel, nrm);
    std::uint8_t code = 0;
    if (along < 0.0) code = sink.footprint_radius_m > 0.0 && norm2(rel - nrm * along) > r2 ? 2 : 1;
    else if (sink.spilled_if && sink.spilled_if(x[si], t)) code = 3;
    leaving[si] = code;
    if (code != 0) found.push_back(static_cast<int>(i));
  }
}

// Serially: the balls the scan found, in index order (the threads' lists in thread order),
// booked; their contacts' springs and events.
void Simulation::Impl::sink_mark(double dt, double h, int team) {
  if (!sink_on) return;
  leaving_any = false;
  for (int tid = 0; tid < team; ++tid) {
    for (int i : touched[static_cast<std::size_t>(tid)].sink) {
      const auto si = static_cast<std::size_t>(i);
      leaving_any = true;
      const Vec3 vn = v[si] - kick_v(si, h), wn = w[si] - kick_w(si, h), xn = x[si] - v[si] * dt;
      const double ek = 0.5 * mass[si] * norm2(vn) + 0.5 * inertia[si] * norm2(wn), ep = -mass[si] * dot(set.gravity_m_per_s2, xn);
      sink_acc.kinetic_J += ek;
      sink_acc.potential_J += ep;
      sink_acc.mass_kg += mass[si];
      sink_acc.dissipated_by_balls_J += dissipated_J[si];
      if (leaving[si] == 1) {
        ++sink_acc.discharged;
        sink_acc.times_s.push_back(t);
      } else {
        ++sink_acc.spilled;
        if (leaving[si] == 2) ++sink_acc.spilled_at_plane;
        sink_acc.spilled_energy_J += ek + ep;
        sink_acc.spilled_times_s.push_back(t);
      }
    }
  }
  if (!leaving_any) return;
  for (int wl = 0; wl < 2; ++wl) {
    ContactList& L = wl ? bw : bb;
    for (std::size_t k = 0; k < L.size(); ++k) {
      const std::uint8_t la = leaving[static_cast<std::size_t>(L.a[k])], lb = wl == 0 ? leaving[static_cast<std::size_t>(L.b[k])] : 0;
      const bool gone = la || lb;
      if (!gone) continue;
      if (L.flags[k] & kTouch) {
        const double spring_J = L.out[k].u_n_J + L.cold[k].u_t_J + L.cold[k].u_r_J;
        sink_acc.elastic_J += spring_J;
        // a spring between two leaving balls goes with the first one's kind
        if ((la ? la : lb) > 1) sink_acc.spilled_energy_J += spring_J;
      }
      L.cold[k].u_t_J = L.cold[k].u_r_J = L.cold[k].u_coh_J = 0.0;
      if (L.flags[k] & kActive) close_event(L.cold[k], L.a[k], L.b[k], wl == 1);
      L.flags[k] = 0;
    }
  }
}

// Ids: the survivors in creation order, 0 .. n - 1. Pairs keep their order (the renaming
// is monotone), so the lists stay sorted for the rebuild's merge.
bool Simulation::Impl::sink_remove() {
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
  std::vector<int> by_id(id.size());
  std::iota(by_id.begin(), by_id.end(), 0);
  std::sort(by_id.begin(), by_id.end(),
            [&](int p, int q) { return id[static_cast<std::size_t>(p)] < id[static_cast<std::size_t>(q)]; });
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

}  // namespace milltwin::dem
