// The team's shares of the force pass and of the sums per ball. Any split into consecutive
// ranges in thread order gives the same bits (each pair and each ball is computed alone,
// and the touched lists concatenate in index order), so the split decides only how long
// each thread works.
//
// The force pass: the words of both lists' live bits, ball pairs then ball–wall pairs, are
// one sequence cut into one range per thread (a thread may take the end of the ball pairs
// and the start of the walls), by an estimate of each word's cost (its live candidates, and
// kTouchCost per pair touching at the last step). The estimate is corrected by what the
// team measured: each thread's force pass is timed, its seconds per unit of estimated cost
// kept as a running mean, and the cut gives each thread a share of the cost proportional to
// its speed. So a part of the lists that costs more than its estimate (ball–wall pairs near
// a wall with many candidates, a jammed cluster) moves to the faster side until both
// threads end together. A static split by count gave thread 0 the low part of the spatial
// order, where a settled bed's contacts are (twice thread 1's force pass at 20,000 balls);
// the estimate alone left 0.4–0.7 of thread 0's ball–wall time on thread 1 at 514 balls.
#include <algorithm>
#include <chrono>

#include "engine.hpp"

namespace milltwin::dem {

using namespace detail;

namespace {

// The running mean's weight of one step's measurement, and the most one measurement may
// move it (a thread preempted in its force pass measures a time slice, not its speed).
constexpr double kSpeedWeight = 1.0 / 16.0;
constexpr double kSpeedClamp = 4.0;

}  // namespace

// This thread's force pass time (seconds), for the next plan_shares.
void Simulation::Impl::force_clock(bool start) {
  ForceTime& ft = force_time[static_cast<std::size_t>(thread_id())];
  const double now = std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
  if (start) ft.start_s = now;
  else ft.took_s = now - ft.start_s;
}

// Master, before the force pass (after a rebuild or a re-base, else every kReplanSteps
// steps): the word ranges of both lists (their live candidates,
// and the pairs touching at the last step: from the touched lists, or after a rebuild
// from the contacts still open) and the ball ranges of the sums.
void Simulation::Impl::plan_shares(int team, bool after_rebuild) {
  // what the last force pass measured: each thread's seconds per unit of cost
  for (int t = 0; t < team; ++t) {
    ForceTime& ft = force_time[static_cast<std::size_t>(t)];
    if (ft.cost > 0 && ft.took_s > 0.0) {
      const double rate = ft.took_s / static_cast<double>(ft.cost);
      if (ft.s_per_cost <= 0.0) {
        ft.s_per_cost = rate;
      } else {
        const double r = std::clamp(rate, ft.s_per_cost / kSpeedClamp, ft.s_per_cost * kSpeedClamp);
        ft.s_per_cost += kSpeedWeight * (r - ft.s_per_cost);
      }
    }
    ft.cost = 0;
    ft.took_s = 0.0;
  }
  const std::size_t nbb = bb.live.size(), nbw = bw.live.size();
  std::vector<int>& cost = share_cost;
  cost.resize(nbb + nbw);
  for (int wl = 0; wl < 2; ++wl) {
    const ContactList& L = wl ? bw : bb;
    int* c = cost.data() + (wl ? nbb : 0);
    for (std::size_t w = 0; w < L.live.size(); ++w) c[w] = __builtin_popcountll(L.live[w]);
    if (after_rebuild) {
      for (std::size_t k = 0; k < L.size(); ++k)
        if (L.flags[k] & kActive) c[k >> 6] += kTouchCost;
    } else {
      for (int tid = 0; tid < touched_lists; ++tid)
        for (int k : wl ? touched[static_cast<std::size_t>(tid)].bw : touched[static_cast<std::size_t>(tid)].bb)
          c[static_cast<std::size_t>(k) >> 6] += kTouchCost;
    }
  }
  // each thread's share of the total cost: proportional to its measured speed (equal
  // until every thread has measured one)
  double speed_sum = 0.0;
  bool measured = true;
  for (int t = 0; t < team; ++t) {
    const ForceTime& ft = force_time[static_cast<std::size_t>(t)];
    measured = measured && ft.s_per_cost > 0.0;
    speed_sum += ft.s_per_cost > 0.0 ? 1.0 / ft.s_per_cost : 0.0;
  }
  long total = 0;
  for (int c : cost) total += c;
  // thread t starts at the first word whose cost before it reaches its threads' shares
  std::vector<long>& cut = share_cut;
  cut.assign(static_cast<std::size_t>(team) + 1, static_cast<long>(cost.size()));
  cut[0] = 0;
  double target = 0.0;
  long before = 0;
  std::size_t w = 0;
  for (int t = 1; t < team; ++t) {
    const ForceTime& prev = force_time[static_cast<std::size_t>(t - 1)];
    target += static_cast<double>(total) * (measured ? 1.0 / prev.s_per_cost / speed_sum : 1.0 / team);
    while (w < cost.size() && static_cast<double>(before) < target) before += cost[w++];
    cut[static_cast<std::size_t>(t)] = static_cast<long>(w);
  }
  share_bb.resize(static_cast<std::size_t>(team) + 1);
  share_bw.resize(static_cast<std::size_t>(team) + 1);
  for (int t = 0; t <= team; ++t) {
    const long c = cut[static_cast<std::size_t>(t)];
    share_bb[static_cast<std::size_t>(t)] = std::min(c, static_cast<long>(nbb));
    share_bw[static_cast<std::size_t>(t)] = std::max(0L, c - static_cast<long>(nbb));
  }
  for (int t = 0; t < team; ++t) {
    long c = 0;
    for (long k = cut[static_cast<std::size_t>(t)]; k < cut[static_cast<std::size_t>(t) + 1]; ++k)
      c += cost[static_cast<std::size_t>(k)];
    force_time[static_cast<std::size_t>(t)].cost = c;
  }
  const long N = n();
  planned_team = team;
  planned_bb_words = nbb;
  planned_bw_words = nbw;
  planned_balls = N;
  steps_since_plan = 0;
}

// Master, after the ball pass's barrier: the team's cuts of the books' runs and of the
// sums' balls for the next step, from the clocks of this step's books and ball pass and
// of the last step's sums.
void Simulation::Impl::plan_timed_cuts(int team) {
  books_cut.plan(team, timed_cuts(), kSpeedWeight, kSpeedClamp);
  sums_cut.plan(team, timed_cuts(), kSpeedWeight, kSpeedClamp);
}

}  // namespace milltwin::dem

// --- TimedCut (timed_cut.hpp)

namespace milltwin::dem::detail {

std::pair<std::size_t, std::size_t> TimedCut::range(std::size_t items, int t, int team) const {
  const auto nt = static_cast<std::size_t>(team);
  const auto k = static_cast<std::size_t>(t);
  if (share.size() != nt + 1) return {items * k / nt, items * (k + 1) / nt};
  const auto at = [&](std::size_t j) {
    if (j == 0) return std::size_t{0};
    if (j == nt) return items;
    return std::min(items, static_cast<std::size_t>(share[j] * static_cast<double>(items)));
  };
  return {at(k), std::max(at(k), at(k + 1))};
}

void TimedCut::mark(int t, int mark) {
  Clock& c = clock[static_cast<std::size_t>(t)];
  const double now = std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
  if (mark == 0) {
    c.start_s = now;
  } else if (mark == 1) {
    c.run_s = now - c.start_s;
    c.start_s = now;
  } else {
    c.lead_s = now - c.start_s;
  }
}

std::vector<double> TimedCut::balance(const std::vector<double>& whole_s, const std::vector<double>& lead_s) {
  const std::size_t nt = whole_s.size();
  double inv = 0.0, lead = 0.0;
  for (std::size_t t = 0; t < nt; ++t) {
    inv += 1.0 / whole_s[t];
    lead += lead_s[t] / whole_s[t];
  }
  const double T = (1.0 + lead) / inv;  // the common end: sum over t of (T - lead_t) / whole_t = 1
  std::vector<double> f(nt);
  double sum = 0.0;
  for (std::size_t t = 0; t < nt; ++t) {
    f[t] = std::clamp((T - lead_s[t]) / whole_s[t], 0.05 / static_cast<double>(nt), 1.0);
    sum += f[t];
  }
  for (double& x : f) x /= sum;
  return f;
}

void TimedCut::plan(int team, bool on, double weight, double clamp) {
  const auto nt = static_cast<std::size_t>(team);
  if (!on || clock.size() < nt) {
    share.clear();
    return;
  }
  const auto mean = [&](double& m, double x) {
    if (m <= 0.0) m = x;
    else m += weight * (std::clamp(x, m / clamp, m * clamp) - m);
  };
  bool measured = share.size() == nt + 1;  // the clocks measured this cut
  for (std::size_t t = 0; t < nt && measured; ++t) {
    Clock& c = clock[t];
    const double frac = share[t + 1] - share[t];
    if (frac > 0.0 && c.run_s > 0.0) mean(c.whole_s, c.run_s / frac);
    mean(c.lead_mean_s, c.lead_s);
  }
  std::vector<double> whole(nt), lead(nt);
  for (std::size_t t = 0; t < nt && measured; ++t) {
    whole[t] = clock[t].whole_s;
    lead[t] = clock[t].lead_mean_s;
    measured = whole[t] > 0.0;
  }
  const std::vector<double> f = measured ? balance(whole, lead) : std::vector<double>(nt, 1.0 / static_cast<double>(nt));
  share.assign(nt + 1, 0.0);
  for (std::size_t t = 0; t < nt; ++t) share[t + 1] = share[t] + f[t];
  share[nt] = 1.0;
}

}  // namespace milltwin::dem::detail
