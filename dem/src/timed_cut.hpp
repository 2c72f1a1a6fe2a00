// Private: a cut of a run of items into one consecutive range per thread of the team,
// moved by what each thread measured, so that the threads end a phase together. Any cut
// gives the same bits (each item is computed by one thread and the ranges concatenate in
// thread order); the cut decides only how long each thread works.
#pragma once

#include <cstddef>
#include <utility>
#include <vector>

namespace milltwin::dem::detail {

struct TimedCut {
  // Per thread: this phase's clocks, and their running means.
  struct alignas(64) Clock {
    double start_s = 0, run_s = 0, lead_s = 0;  // this phase: its range's time, and the fixed work before or after it
    double whole_s = 0, lead_mean_s = 0;        // running: all the items at this thread's speed; its fixed work
  };
  std::vector<double> share;  // cumulative fractions, 0 and 1 at the ends; empty: equal ranges
  std::vector<Clock> clock;

  // Thread t's range of `items` among `team` threads: [first, second).
  std::pair<std::size_t, std::size_t> range(std::size_t items, int t, int team) const;
  // Thread t's clock: `mark` 0 starts its range, 1 ends it (and starts its fixed work),
  // 2 ends its fixed work.
  void mark(int t, int mark);
  // After every thread has marked a phase: each thread's time for all the items (its
  // range's time over its fraction) and its fixed work, as running means (each
  // measurement weighs `weight` and moves a mean by at most `clamp` times); then the
  // fractions that make every thread's fixed work plus its range take the same time:
  // share_t = (T - lead_t) / whole_t, summing to 1, each at least 5 % of an equal share
  // (so that every thread goes on measuring). `on` false: equal ranges, untimed.
  void plan(int team, bool on, double weight, double clamp);
  // The fractions that equalise fixed + fraction * whole over the threads (plan's solve).
  static std::vector<double> balance(const std::vector<double>& whole_s, const std::vector<double>& lead_s);
};

}  // namespace milltwin::dem::detail
