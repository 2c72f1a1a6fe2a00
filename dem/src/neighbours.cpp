// The neighbour lists: candidate pairs within the skin by a cell list (balls) and boxes
// (walls), the spatial sort of the balls at each rebuild, and the live bins between
// rebuilds. The merge hands the contacts it loses to the books (Impl::lost).
#include <algorithm>
#include <cmath>
#include <numeric>

#include "engine.hpp"
#include "milltwin/dem/contact_model.hpp"
#include "surface_contact_inline.hpp"

namespace milltwin::dem {

using namespace detail;

namespace {

// Sorts keys that are unique (so any sort gives the same order) and, from one rebuild
// to the next, nearly in order: insertion sort while it stays cheap, std::sort if not.
template <class T, class Less>
void nearly_sorted(std::vector<T>& v, Less less) {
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

// The reused buffer of a permutation, by element type.
struct Buffers {
  Simulation::Impl& m;
  std::vector<Vec3>& of(const std::vector<Vec3>&) { return m.buf_vec3; }
  std::vector<double>& of(const std::vector<double>&) { return m.buf_double; }
  std::vector<int>& of(const std::vector<int>&) { return m.buf_int; }
  std::vector<std::uint8_t>& of(const std::vector<std::uint8_t>&) { return m.buf_u8; }
  std::vector<ContactCold>& of(const std::vector<ContactCold>&) { return m.buf_cold; }
};

}  // namespace

// Pair constants are looked up once per candidate at the rebuild (an index into the
// table's dense arrays), not per contact and step.
int Simulation::Impl::pair_index_bb(int i, int j) const {
  return static_cast<int>(&table.ball_ball(material[static_cast<std::size_t>(i)], material[static_cast<std::size_t>(j)]) -
                          pc_bb_base());
}
int Simulation::Impl::pair_index_bw(int i, int p) const {
  const int wm = bodies[static_cast<std::size_t>(prim_body[static_cast<std::size_t>(p)])].s.material;
  return static_cast<int>(&table.ball_wall(material[static_cast<std::size_t>(i)], wm) - pc_bw_base());
}

// Consecutive candidates mostly have the same balls' sizes and materials: the last
// PairK is reused (the same inputs, the same bits). One cache per thread of a rebuild.
PairK Simulation::Impl::pair_k_bb(int ipc, int i, int j, PairKCache& c) const {
  const auto si = static_cast<std::size_t>(i), sj = static_cast<std::size_t>(j);
  if (c.ipc != ipc || c.ri != radius[si] || c.rj != radius[sj] || c.mi != mass[si] || c.mj != mass[sj]) {
    c = {ipc, radius[si], radius[sj], mass[si], mass[sj],
         contact::pair_factors(pc_bb_base()[ipc], contact::effective_radius_m(radius[si], radius[sj]),
                contact::effective_mass_kg(mass[si], mass[sj]))};
  }
  return c.k;
}

// The cell grid over the balls' bounding box: the balls sorted by cell (spatial_sort) and
// each cell's first ball (cell_head).
void Simulation::Impl::ball_pair_grid() {
  const int N = n();
  const double skin = set.skin_m;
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
  grid_d = d;
  cell_head.assign(static_cast<std::size_t>(ncell) + 1, 0);
  for (int i = 0; i < N; ++i) ++cell_head[static_cast<std::size_t>(std::get<0>(sort_keys[static_cast<std::size_t>(i)])) + 1];
  for (long c = 0; c < ncell; ++c) cell_head[static_cast<std::size_t>(c) + 1] += cell_head[static_cast<std::size_t>(c)];
}

// Ball–ball candidates of balls [i0, i1) via the cell grid, into `out`. The balls are in
// cell order, so each cell's balls are one index range (cell_head: the ranges' starts),
// and the candidates j > i of ball i are in its own cell after it and in the 13 neighbour
// cells of larger index, visited in increasing index: the same candidates as a full
// 27-cell search, already sorted.
void Simulation::Impl::ball_pair_candidates(int i0, int i1, Candidates& out, PairKCache& cache) {
  const double skin = set.skin_m;
  const auto& d = grid_d;
  for (int i = i0; i < i1; ++i) {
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
              out.push(i, j, ipc, pair_k_bb(ipc, i, j, cache), rs * rs, std::sqrt(d2) - rs);
            }
          }
        }
      }
    }
  }
}

// The boxes of the bounded walls, grown by the largest ball and the skin (with a margin,
// so they only drop balls the exact test drops).
void Simulation::Impl::wall_boxes() {
  const int N = n();
  const double skin = set.skin_m;
  double rmax = 0;
  for (int i = 0; i < N; ++i) rmax = std::max(rmax, radius[static_cast<std::size_t>(i)]);
  const double grow = (rmax + skin) * (1.0 + 1e-9) + 1e-12;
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
}

// Ball–wall candidates of balls [i0, i1), into `out`; bounded walls first by their boxes.
void Simulation::Impl::wall_candidates(int i0, int i1, Candidates& out) {
  const double skin = set.skin_m;
  const int np = static_cast<int>(prims.size());
  for (int i = i0; i < i1; ++i) {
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
        out.push(i, p, ipc, contact::pair_factors(pc_bw_base()[ipc], radius[si], mass[si]), 0.0, -sc.overlap_m);
      }
    }
  }
}

// Balls are re-sorted at each rebuild by the cell they are in (then by canonical rank),
// so that neighbours sit close in memory. The order depends only on the state, not on
// the creation order or the thread count. Contacts follow their balls (rename_contacts).
void Simulation::Impl::spatial_sort(const Vec3& lo, double cell, const std::array<long, 3>& d) {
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
  Buffers buf{*this};
  auto apply = [&](auto& arr) {
    auto& copy = buf.of(arr);
    copy.resize(arr.size());
    for (std::size_t k = 0; k < arr.size(); ++k) copy[k] = arr[static_cast<std::size_t>(perm[k])];
    arr.swap(copy);
  };
  apply(x); apply(v); apply(w); apply(f); apply(tq); apply(radius); apply(mass); apply(inv_mass);
  apply(inertia); apply(inv_inertia); apply(material); apply(id); apply(rank); apply(dissipated_J);
  for (int k = 0; k < N; ++k) index_of_id[static_cast<std::size_t>(id[static_cast<std::size_t>(k)])] = k;
  rename_contacts(bb, true);
  rename_contacts(bw, false);
}

// After the balls' permutation: pairs are renamed, turned so that a < b (the stored
// displacement, relative motion of a with respect to b, changes sign when a and b swap)
// and sorted again for the merge.
void Simulation::Impl::rename_contacts(ContactList& L, bool ball_pairs) {
  const std::size_t m = L.size();
  for (std::size_t k = 0; k < m; ++k) {
    L.a[k] = inv_perm[static_cast<std::size_t>(L.a[k])];
    if (ball_pairs) {
      L.b[k] = inv_perm[static_cast<std::size_t>(L.b[k])];
      if (L.a[k] > L.b[k]) {
        std::swap(L.a[k], L.b[k]);
        L.disp[k] = -L.disp[k];
        L.cold[k].roll_spring_Nm = -L.cold[k].roll_spring_Nm;  // the torque on a, now on b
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
  Buffers buf{*this};
  auto apply_c = [&](auto& arr) {
    auto& copy = buf.of(arr);
    copy.resize(arr.size());
    for (std::size_t k = 0; k < m; ++k) copy[k] = arr[static_cast<std::size_t>(contact_order[k])];
    arr.swap(copy);
  };
  apply_c(L.a); apply_c(L.b); apply_c(L.pc); apply_c(L.flags); apply_c(L.disp); apply_c(L.cold);
}

// Between rebuilds: open the live bins the step's displacements reach.
void Simulation::Impl::grow_live_after_step(double max_disp, double max_speed2, double walls_disp) {
  bb_travel += std::sqrt(max_speed2) * set.time_step_s;
  bb.grow_live(2.0 * (bb_rebased ? bb_travel : max_disp), live_margin);
  if (bb.live_bins > kRebaseBins) {
    if (team_size > 1) rebase_now = true;  // the team shares it after the barrier (one_step)
    else rebase_bb();
  }
  bw.grow_live(max_disp + walls_disp, live_margin);
  for (std::size_t p = 0; p < prims.size(); ++p)
    prim_disp[p] = bodies[static_cast<std::size_t>(prim_body[p])].disp_bound_m;
}

// Re-basing the ball pairs' bins. The live bins open as the largest displacement since
// the rebuild grows, and most of the skin's pairs are visited long before the next
// rebuild. So once bins beyond kRebaseBins are live, the pairs are binned again by
// their gap now (those touching or active in bin 0), and their bins open with the
// bound on any ball's travel since: the sum of each step's largest speed times dt (a
// pair closes by at most twice that). As for the rebuild's bins, every skip is one the
// distance test would have made: the same bits, whenever and however often it re-bases.
void Simulation::Impl::rebase_bb() {
  rebase_gaps(0, static_cast<long>(bb.size()));
  rebase_bins();
}

// The new gaps of candidates [k0, k1) (elementwise: a team shares them).
void Simulation::Impl::rebase_gaps(long k0, long k1) {
  ContactList& L = bb;
  for (long q = k0; q < k1; ++q) {
    const auto k = static_cast<std::size_t>(q);
    if (L.flags[k] & (kTouch | kActive)) {
      L.gap0[k] = 0.0;
      continue;
    }
    const auto i = static_cast<std::size_t>(L.a[k]), j = static_cast<std::size_t>(L.b[k]);
    L.gap0[k] = std::sqrt(norm2(x[j] - x[i])) - (radius[i] + radius[j]);
  }
}

void Simulation::Impl::rebase_bins() {
  bb.bin_by_gap(set.skin_m);
  bb.grow_live(0.0, live_margin);
  bb_travel = 0.0;
  bb_rebased = true;
}

}  // namespace milltwin::dem
