// The streamed event log: the same rows, in the same order, as the kept events written at
// the end (write_events_csv).
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <unistd.h>

#include "milltwin/dem/dem.hpp"

using namespace milltwin::dem;

namespace {
std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
}  // namespace

TEST(EventLog, StreamedRowsEqualTheKeptEvents) {
  StirredBedSettings s;
  s.balls = 20;
  s.simulation.keep_events = true;
  StirredBed bed = make_stirred_bed(s).value();
  const auto dir = std::filesystem::temp_directory_path() / ("milltwin_dem_eventlog_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  ASSERT_TRUE(static_cast<bool>(bed.sim.open_event_log((dir / "stream.csv").string())));
  bed.sim.run_for(0.05);
  ASSERT_TRUE(static_cast<bool>(bed.sim.close_event_log()));
  ASSERT_GT(bed.sim.events().size(), 5u);
  ASSERT_TRUE(static_cast<bool>(write_events_csv(bed.sim, (dir / "kept.csv").string())));
  EXPECT_EQ(slurp(dir / "stream.csv"), slurp(dir / "kept.csv"));
  EXPECT_FALSE(static_cast<bool>(bed.sim.open_event_log((dir / "no_such_dir" / "x.csv").string())));
  std::filesystem::remove_all(dir);
}
