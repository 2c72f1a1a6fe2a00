// The one gap rule (replay/gaps.hpp), shared by replay and the daemon: hand-counted cases at
// several gap factors, including the factors below 1.5 where a step of 1.2-1.4 periods is a
// gap with one missing sample (the daemon once counted zero there).
#include <gtest/gtest.h>

#include <vector>

#include "milltwin/replay/gaps.hpp"

using milltwin::replay::find_gaps;
using milltwin::replay::missing_samples_in;

TEST(Gaps, MissingSamplesAreTheSlotsInsideTheStepAtLeastOne) {
  EXPECT_EQ(missing_samples_in(1.3e-3, 1e-3), 1);  // round(1.3) - 1 = 0, but it is a gap: one
  EXPECT_EQ(missing_samples_in(2.0e-3, 1e-3), 1);
  EXPECT_EQ(missing_samples_in(2.6e-3, 1e-3), 2);
  EXPECT_EQ(missing_samples_in(11e-3, 1e-3), 10);
  EXPECT_EQ(missing_samples_in(1e30, 1e-3), static_cast<std::int64_t>(milltwin::replay::kMaxGapPeriods));
}

TEST(Gaps, EveryGapFactorCountsByHand) {
  // steps (periods): 1, 1.3, 1, 2, 1, 3.4, 1
  const std::vector<double> t = {0, 1, 2.3, 3.3, 5.3, 6.3, 9.7, 10.7};
  struct Case {
    double factor;
    std::size_t gaps;
    std::int64_t missing;
  };
  for (const Case c : {Case{1.1, 3, 1 + 1 + 2}, Case{1.25, 3, 4}, Case{1.4, 2, 1 + 2}, Case{1.5, 2, 3},
                       Case{2.5, 1, 2}, Case{4.0, 0, 0}}) {
    const auto g = find_gaps(t, 1.0, c.factor);
    std::int64_t missing = 0;
    for (const auto& x : g) missing += x.missing_samples;
    EXPECT_EQ(g.size(), c.gaps) << "gap_factor " << c.factor;
    EXPECT_EQ(missing, c.missing) << "gap_factor " << c.factor;
  }
  const auto g = find_gaps(t, 1.0, 1.1);
  ASSERT_EQ(g.size(), 3u);
  EXPECT_EQ(g[0].line, 2u);  // the row after the gap
  EXPECT_DOUBLE_EQ(g[2].t_start_s, 6.3);
  EXPECT_DOUBLE_EQ(g[2].t_end_s, 9.7);
}
