// The team's shares of the force pass and of the sums per ball, balanced by an estimate of
// their cost. Any split into consecutive ranges in thread order gives the same bits (each
// pair and each ball is computed alone, and the touched lists concatenate in index order),
// so the split decides only how long each thread works. A static split by count gives
// thread 0 the low part of the spatial order, where a settled bed's contacts are (twice
// thread 1's force pass at 20,000 balls).
#include <algorithm>

#include "engine.hpp"

namespace milltwin::dem {

using namespace detail;

namespace {

// A touching pair's contact law against a live candidate's distance test.
constexpr int kTouchCost = 16;
// A ball's own cost in the sums against one of its candidate entries.
constexpr long kBallCost = 2;

// Thread t's words start at the first word whose cost before it reaches t/team of the total.
void split_by_cost(const std::vector<int>& cost, int team, std::vector<long>& share) {
  share.assign(static_cast<std::size_t>(team) + 1, static_cast<long>(cost.size()));
  share[0] = 0;
  long total = 0;
  for (int c : cost) total += c;
  long before = 0;
  int t = 1;
  for (std::size_t w = 0; w < cost.size() && t < team; ++w) {
    while (t < team && before * team >= total * t) share[static_cast<std::size_t>(t++)] = static_cast<long>(w);
    before += cost[w];
  }
}

}  // namespace

// Master, before the force pass: the word ranges of both lists (their live candidates,
// and the pairs touching at the last step: from the touched lists, or after a rebuild
// from the contacts still open) and the ball ranges of the sums (their candidate entries).
void Simulation::Impl::plan_shares(int team, bool after_rebuild) {
  for (int wl = 0; wl < 2; ++wl) {
    const ContactList& L = wl ? bw : bb;
    std::vector<int>& cost = share_cost;
    cost.resize(L.live.size());
    for (std::size_t w = 0; w < L.live.size(); ++w) cost[w] = __builtin_popcountll(L.live[w]);
    if (after_rebuild) {
      for (std::size_t k = 0; k < L.size(); ++k)
        if (L.flags[k] & kActive) cost[k >> 6] += kTouchCost;
    } else {
      for (int tid = 0; tid < touched_lists; ++tid)
        for (int k : wl ? touched[static_cast<std::size_t>(tid)].bw : touched[static_cast<std::size_t>(tid)].bb)
          cost[static_cast<std::size_t>(k) >> 6] += kTouchCost;
    }
    split_by_cost(cost, team, wl ? share_bw : share_bb);
  }
  const long N = n();
  share_balls.assign(static_cast<std::size_t>(team) + 1, N);
  share_balls[0] = 0;
  auto before = [&](long i) {
    const auto si = static_cast<std::size_t>(i);
    return static_cast<long>(bb.off[si]) + static_cast<long>(bw.off[si]) + kBallCost * i;
  };
  const long total = before(N);
  for (int t = 1; t < team; ++t) {
    long lo = 0, hi = N;  // the first ball whose cost before it reaches t/team of the total
    while (lo < hi) {
      const long mid = (lo + hi) / 2;
      if (before(mid) * team >= total * t) hi = mid;
      else lo = mid + 1;
    }
    share_balls[static_cast<std::size_t>(t)] = lo;
  }
}

}  // namespace milltwin::dem
