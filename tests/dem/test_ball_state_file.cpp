// Restart files of ball states: a reload is bit-exact, a file of another kind or a cut-off
// file is refused by name, and files written before the shared writer still read.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>

#include "milltwin/dem/ball_state_file.hpp"

namespace fs = std::filesystem;
using milltwin::dem::BallState;
using milltwin::dem::BallStateFile;
using milltwin::dem::BallStateFileKind;

namespace {

const BallStateFileKind kMill{"milltwin-settled 1", {"settle_time_s"}, "balls", "milltwin settled-state file"};
const BallStateFileKind kHopper{"milltwin-hopper-fill 1", {}, "beads", "milltwin hopper fill file"};

fs::path scratch(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("milltwin-bsf-" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d / name;
}

}  // namespace

TEST(BallStateFile, ReloadIsBitExact) {
  BallStateFile f;
  f.fingerprint = 0x0123456789abcdefULL;
  f.values = {0.1 + 0.2};
  // values no decimal printing round-trips at default precision, and extremes
  f.balls.push_back({{1.0 / 3, -2.0 / 7, std::nextafter(1.0, 2.0)},
                     {std::numeric_limits<double>::denorm_min(), -0.0, 1e300},
                     {std::numeric_limits<double>::max(), std::numeric_limits<double>::min(), -1e-300},
                     0.0025});
  f.balls.push_back({{0, 0, 0}, {0, 0, 0}, {0, 0, 0}, 1e-5});
  const std::string p = scratch("mill.txt").string();
  ASSERT_TRUE(milltwin::dem::write_ball_state_file(p, kMill, f));
  EXPECT_FALSE(fs::exists(p + ".tmp"));
  auto g = milltwin::dem::read_ball_state_file(p, kMill);
  ASSERT_TRUE(g) << g.error();
  EXPECT_EQ(g->fingerprint, f.fingerprint);
  ASSERT_EQ(g->values.size(), 1u);
  EXPECT_EQ(g->values[0], f.values[0]);
  ASSERT_EQ(g->balls.size(), f.balls.size());
  for (std::size_t i = 0; i < f.balls.size(); ++i) {
    EXPECT_EQ(g->balls[i].x_m, f.balls[i].x_m);
    EXPECT_EQ(g->balls[i].v_m_per_s, f.balls[i].v_m_per_s);
    EXPECT_EQ(g->balls[i].w_rad_s, f.balls[i].w_rad_s);
    EXPECT_EQ(g->balls[i].radius_m, f.balls[i].radius_m);
    EXPECT_EQ(std::signbit(g->balls[i].v_m_per_s.y), std::signbit(f.balls[i].v_m_per_s.y));
  }
}

TEST(BallStateFile, AnotherKindOrACutFileIsRefusedByName) {
  BallStateFile f{7, {}, {{{1, 2, 3}, {0, 0, 0}, {0, 0, 0}, 0.5}, {{4, 5, 6}, {0, 0, 0}, {0, 0, 0}, 0.5}}};
  const std::string p = scratch("hopper.txt").string();
  ASSERT_TRUE(milltwin::dem::write_ball_state_file(p, kHopper, f));
  auto as_mill = milltwin::dem::read_ball_state_file(p, kMill);
  ASSERT_FALSE(as_mill);
  EXPECT_EQ(as_mill.error(), p + ": not a milltwin settled-state file (or truncated)");
  // the last row cut off
  std::string text;
  {
    std::ifstream in(p);
    text.assign(std::istreambuf_iterator<char>(in), {});
  }
  std::ofstream(p, std::ios::trunc) << text.substr(0, text.size() - 20);
  auto cut = milltwin::dem::read_ball_state_file(p, kHopper);
  ASSERT_FALSE(cut);
  EXPECT_EQ(cut.error(), p + ": not a milltwin hopper fill file (or truncated)");
  auto none = milltwin::dem::read_ball_state_file(p + ".absent", kHopper);
  ASSERT_FALSE(none);
  EXPECT_EQ(none.error(), p + ".absent: cannot open");
  // a header value count that does not match the kind is refused before anything is written
  BallStateFile wrong{1, {1.0}, {}};
  EXPECT_FALSE(milltwin::dem::write_ball_state_file(scratch("wrong.txt").string(), kHopper, wrong));
  EXPECT_FALSE(fs::exists(scratch("wrong.txt")));
}

// The exact text the twin and the hopper wrote before they shared this writer.
TEST(BallStateFile, EarlierFilesReadAndRewriteByteForByte) {
  const std::string mill_text =
      "milltwin-settled 1\nfingerprint 00000000deadbeef\nsettle_time_s 0x1.999999999999ap-4\nballs 1\n"
      "0x1p-3 -0x1.8p-2 0x0p+0 0x0p+0 0x0p+0 0x1p-10 0x0p+0 0x0p+0 0x0p+0 0x1.47ae147ae147bp-7\n";
  const std::string p = scratch("old-mill.txt").string();
  std::ofstream(p, std::ios::trunc) << mill_text;
  auto g = milltwin::dem::read_ball_state_file(p, kMill);
  ASSERT_TRUE(g) << g.error();
  EXPECT_EQ(g->fingerprint, 0xdeadbeefULL);
  EXPECT_EQ(g->values.at(0), 0.1);
  ASSERT_EQ(g->balls.size(), 1u);
  EXPECT_EQ(g->balls[0].x_m.y, -0.375);
  EXPECT_EQ(g->balls[0].v_m_per_s.z, 1.0 / 1024);
  EXPECT_EQ(g->balls[0].radius_m, 0.01);
  ASSERT_TRUE(milltwin::dem::write_ball_state_file(p, kMill, *g));
  std::ifstream in(p);
  EXPECT_EQ(std::string(std::istreambuf_iterator<char>(in), {}), mill_text);
}
