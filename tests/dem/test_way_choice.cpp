// The adaptive team's choice between the team and one thread (dem/src/way_choice.hpp).
#include <gtest/gtest.h>

#include <cmath>

#include "way_choice.hpp"

using milltwin::dem::detail::WayChoice;

namespace {

// Runs `chunks` chunks, each way costing what `cost(team, chunk)` says; returns how many
// ran on the team.
template <class Cost>
int run_chunks(WayChoice& w, int chunks, Cost cost) {
  int on_team = 0;
  for (int c = 0; c < chunks; ++c) {
    const bool team = w.next_on_team();
    on_team += team ? 1 : 0;
    w.measured(team, cost(team, c));
  }
  return on_team;
}

}  // namespace

TEST(WayChoice, EachWayOnceThenTheFasterWithProbesAtAFixedShareOfTheCost) {
  WayChoice w;
  EXPECT_TRUE(w.next_on_team());
  w.measured(true, 0.75);
  EXPECT_FALSE(w.next_on_team());
  w.measured(false, 1.0);
  // the team is 1/0.75 = 1.33x faster: the one-thread way is tried once in every
  // ceil(kProbeChunks * 1.33) chunks (86 at 64)
  const int chunks = 8600;
  const int on_team = run_chunks(w, chunks, [](bool team, int) { return team ? 0.75 : 1.0; });
  const double every = std::ceil(WayChoice::kProbeChunks / 0.75);
  EXPECT_NEAR(chunks - on_team, chunks / every, 1.01);
}

TEST(WayChoice, OneSlowChunkOfTheFavouredWayDoesNotLeaveIt) {
  WayChoice w;
  run_chunks(w, 4, [](bool team, int) { return team ? 0.75 : 1.0; });
  ASSERT_TRUE(w.favoured_team);
  // one team chunk meets a hiccup (twice its cost): the next chunk is on the team again,
  // and the choice stays there
  w.measured(true, 1.5);
  EXPECT_TRUE(w.next_on_team());
  w.measured(true, 0.75);
  const int on_team = run_chunks(w, 20, [](bool team, int) { return team ? 0.75 : 1.0; });
  EXPECT_GE(on_team, 19);
  EXPECT_TRUE(w.favoured_team);
}

TEST(WayChoice, ASlowerWayConfirmedTwiceIsLeft) {
  WayChoice w;
  run_chunks(w, 4, [](bool team, int) { return team ? 0.75 : 1.0; });
  // the host slows the team for good (another job on the second core): after two chunks
  // that say so, one thread runs, and the team is tried once in every 2 * kProbeChunks
  // chunks
  const int chunks = 40 * static_cast<int>(WayChoice::kProbeChunks);
  const int on_team = run_chunks(w, chunks, [](bool team, int) { return team ? 2.0 : 1.0; });
  EXPECT_FALSE(w.favoured_team);
  const double every = 2.0 * WayChoice::kProbeChunks;
  EXPECT_NEAR(on_team, 2 + chunks / every, 1.01);
}

TEST(WayChoice, AFastProbeIsConfirmedBeforeTheChoiceMoves) {
  WayChoice w;
  run_chunks(w, 4, [](bool team, int) { return team ? 0.75 : 1.0; });
  w.chunks_since_probe = 1000;  // the next chunk probes one thread
  EXPECT_FALSE(w.next_on_team());
  w.measured(false, 0.5);        // the probe ran fast once
  EXPECT_TRUE(w.next_on_team());  // the team is measured again first
  w.measured(true, 0.75);
  EXPECT_FALSE(w.next_on_team());  // still slower than the probe: confirmed, one thread runs
  EXPECT_FALSE(w.favoured_team);
}
