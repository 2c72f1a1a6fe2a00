// The team's time-balanced cuts (dem/src/timed_cut.hpp): the solve that equalises the
// threads' ends, the ranges it gives, and the feedback's convergence on a model team.
#include <gtest/gtest.h>

#include <cmath>
#include <numeric>

#include "timed_cut.hpp"

using milltwin::dem::detail::TimedCut;

namespace {

double end_s(const std::vector<double>& whole, const std::vector<double>& lead, const std::vector<double>& f, std::size_t t) {
  return lead[t] + f[t] * whole[t];
}

}  // namespace

TEST(TimedCut, BalanceEqualisesTheThreadsEnds) {
  for (const auto& [whole, lead] : std::vector<std::pair<std::vector<double>, std::vector<double>>>{
           {{2.0, 1.0}, {0.1, 0.3}}, {{1.0, 1.0}, {0.0, 0.0}}, {{1.0, 3.0, 2.0}, {0.2, 0.0, 0.1}}}) {
    const std::vector<double> f = TimedCut::balance(whole, lead);
    ASSERT_EQ(f.size(), whole.size());
    EXPECT_NEAR(std::accumulate(f.begin(), f.end(), 0.0), 1.0, 1e-12);
    for (std::size_t t = 1; t < f.size(); ++t)
      EXPECT_NEAR(end_s(whole, lead, f, t), end_s(whole, lead, f, 0), 1e-12) << "thread " << t;
  }
  // one thread's fixed work alone outlasts the whole run: it keeps a floor share (5 % of an
  // equal one) so that it goes on measuring, the other takes the rest
  const std::vector<double> f = TimedCut::balance({1.0, 1.0}, {5.0, 0.0});
  EXPECT_NEAR(f[0], 0.025 / (1.0 + 0.025), 1e-12);
  EXPECT_NEAR(f[0] + f[1], 1.0, 1e-12);
}

TEST(TimedCut, RangesAreConsecutiveAndCoverTheItems) {
  TimedCut cut;
  cut.clock.resize(3);
  for (std::size_t items : {0u, 1u, 7u, 1000u}) {  // equal ranges before any plan
    std::size_t next = 0;
    for (int t = 0; t < 3; ++t) {
      const auto [a, b] = cut.range(items, t, 3);
      EXPECT_EQ(a, next);
      EXPECT_LE(a, b);
      next = b;
    }
    EXPECT_EQ(next, items);
  }
  cut.share = {0.0, 0.3, 0.3, 1.0};  // an empty middle range
  EXPECT_EQ(cut.range(10, 0, 3), (std::pair<std::size_t, std::size_t>{0, 3}));
  EXPECT_EQ(cut.range(10, 1, 3), (std::pair<std::size_t, std::size_t>{3, 3}));
  EXPECT_EQ(cut.range(10, 2, 3), (std::pair<std::size_t, std::size_t>{3, 10}));
  EXPECT_EQ(cut.range(10, 1, 2), (std::pair<std::size_t, std::size_t>{5, 10}));  // another team size: equal
}

// A model team: thread t takes lead_t + fraction * whole_t seconds. The plan, fed the
// times the model gives for its own cut step after step, brings the threads' ends
// together; `on` false gives equal ranges again.
TEST(TimedCut, FeedbackBringsTheThreadsEndsTogether) {
  const std::vector<double> whole = {1.6e-3, 0.9e-3}, lead = {0.14e-3, 0.08e-3};
  TimedCut cut;
  cut.clock.resize(2);
  for (int step = 0; step < 400; ++step) {
    cut.plan(2, true, 1.0 / 16.0, 4.0);
    for (std::size_t t = 0; t < 2; ++t) {
      const double frac = cut.share[t + 1] - cut.share[t];
      cut.clock[t].run_s = frac * whole[t];
      cut.clock[t].lead_s = lead[t];
    }
  }
  const double e0 = lead[0] + (cut.share[1] - cut.share[0]) * whole[0];
  const double e1 = lead[1] + (cut.share[2] - cut.share[1]) * whole[1];
  EXPECT_NEAR(e0 / e1, 1.0, 1e-3);
  EXPECT_LT(cut.share[1], 0.5);  // the slower thread takes less
  cut.plan(2, false, 1.0 / 16.0, 4.0);
  EXPECT_EQ(cut.range(10, 0, 2), (std::pair<std::size_t, std::size_t>{0, 5}));
}
