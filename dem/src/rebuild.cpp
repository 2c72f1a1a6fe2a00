// The neighbour rebuild's order: the master's serial head (spatial sort, cell grid, the
// walls' boxes), the part every thread of a team makes for its range of balls (candidate
// search, merge into the reused lists), the master's serial tail (per-ball entries, live
// bins, references). The searches themselves are in neighbours.cpp.
#include <algorithm>
#include <cmath>

#include "engine.hpp"

namespace milltwin::dem {

using namespace detail;

// A rebuild on the calling thread alone.
void Simulation::Impl::rebuild() {
  rebuild_begin();
  rebuild_shared(1);
  rebuild_end();
}

// The rebuild's serial head (the master): the balls' spatial sort and the cell grid, the
// boxes of the bounded walls.
void Simulation::Impl::rebuild_begin() {
  ++rebuilds;
  lost.clear();
  if (n() > 1) ball_pair_grid();
  wall_boxes();
}

// Every thread of a team of `team` (1: the calling thread alone): the candidates of its
// range of balls (ball pairs by their first ball), then its part of the merge into the
// reused target lists at its offset. The parts in thread order are the serial search's
// lists, so the lists are the same whatever the team.
void Simulation::Impl::rebuild_shared(int team) {
  const int tid = team > 1 ? thread_id() : 0;
  const int N = n();
  const int i0 = static_cast<int>(static_cast<long>(N) * tid / team);
  const int i1 = static_cast<int>(static_cast<long>(N) * (tid + 1) / team);
  RebuildPart& part = rebuild_parts[static_cast<std::size_t>(tid)];
  part.bb.clear();
  part.bw.clear();
  if (N > 1) ball_pair_candidates(i0, i1, part.bb, part.pk);
  wall_candidates(i0, i1, part.bw);
  if (team <= 1) lap(StepStage::rebuild_team);
  sync(team, StepStage::rebuild_team, StepStage::wait_serial);
  if (tid == 0) {
    std::size_t mb = 0, mw = 0;
    for (int t = 0; t < team; ++t) {
      mb += rebuild_parts[static_cast<std::size_t>(t)].bb.size();
      mw += rebuild_parts[static_cast<std::size_t>(t)].bw.size();
    }
    scratch.resize_for_merge(mb);
    scratch_bw.resize_for_merge(mw);
    lap(StepStage::rebuild);
  }
  sync(team, StepStage::rebuild_team, StepStage::wait_serial);
  std::size_t at_b = 0, at_w = 0;
  for (int t = 0; t < tid; ++t) {
    at_b += rebuild_parts[static_cast<std::size_t>(t)].bb.size();
    at_w += rebuild_parts[static_cast<std::size_t>(t)].bw.size();
  }
  // the old contacts of this range of balls (the lists are sorted by a)
  auto range = [&](const ContactList& L, int lo) {
    return static_cast<std::size_t>(std::lower_bound(L.a.begin(), L.a.begin() + static_cast<long>(L.size()), lo) -
                                    L.a.begin());
  };
  part.lost_bb.clear();
  part.lost_bw.clear();
  merge_part(bb, range(bb, i0), range(bb, i1), part.bb, scratch, at_b, false, part.lost_bb);
  merge_part(bw, range(bw, i0), range(bw, i1), part.bw, scratch_bw, at_w, true, part.lost_bw);
  sync(team, StepStage::rebuild_team, StepStage::wait_serial);
  lap(StepStage::rebuild_team);
}

// The rebuild's serial tail: the merged lists replace the old ones (kept as the next
// targets), the lost contacts in list order, the per-ball entries, the live bins and the
// displacement references.
void Simulation::Impl::rebuild_end() {
  const int N = n();
  const double skin = set.skin_m;
  const int team = static_cast<int>(rebuild_parts.size());
  bb.swap(scratch);
  bw.swap(scratch_bw);
  for (int t = 0; t < team; ++t) {
    const auto& l = rebuild_parts[static_cast<std::size_t>(t)].lost_bb;
    lost.insert(lost.end(), l.begin(), l.end());
  }
  for (int t = 0; t < team; ++t) {
    const auto& l = rebuild_parts[static_cast<std::size_t>(t)].lost_bw;
    lost.insert(lost.end(), l.begin(), l.end());
  }
  for (auto& p : rebuild_parts) {
    p.lost_bb.clear();
    p.lost_bw.clear();
    p.bb.clear();
    p.bw.clear();
  }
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
  v_full.resize(static_cast<std::size_t>(N));
  w_full.resize(static_cast<std::size_t>(N));
  bb_travel = 0.0;
  bb_rebased = false;
  disp2.assign(static_cast<std::size_t>(N), 0.0);
  prim_disp.assign(prims.size(), 0.0);
  for (auto& b : bodies) body_mark_rebuild(b);
}

}  // namespace milltwin::dem
