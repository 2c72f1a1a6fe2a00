// ParaView snapshots: the binary .vtp files hold exactly the arrays they declare, the walls
// follow their bodies, the .pvd lists every snapshot; the legacy format stays available.
#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <unistd.h>

#include "milltwin/dem/dem.hpp"

using namespace milltwin::dem;

namespace {

std::string slurp(const std::filesystem::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::ostringstream o;
  o << f.rdbuf();
  return o.str();
}

std::size_t count(const std::string& s, const std::string& what) {
  std::size_t n = 0;
  for (auto at = s.find(what); at != std::string::npos; at = s.find(what, at + 1)) ++n;
  return n;
}

// The appended section's bytes, after the '_' marker.
std::string appended(const std::string& file) {
  const auto at = file.find('_', file.find("<AppendedData encoding=\"raw\">")) + 1;
  const auto end = file.rfind("\n</AppendedData>");
  return file.substr(at, end - at);
}

struct Scratch {
  std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("milltwin_test_snapshot_" + std::to_string(::getpid()));
  Scratch() { std::filesystem::create_directories(dir); }
  ~Scratch() { std::filesystem::remove_all(dir); }
};

}  // namespace

TEST(Snapshot, BinaryPolyDataOfBallsAndWallsInATimeCollection) {
  StirredBedSettings s;
  s.balls = 12;
  auto bed = make_stirred_bed(s);
  ASSERT_TRUE(bed.ok()) << bed.error();
  Simulation& sim = bed->sim;
  Scratch scratch;
  SnapshotWriter w((scratch.dir / "snap").string());
  auto first = w.write(sim);  // before the first step: the walls where they were given
  ASSERT_TRUE(first.ok()) << first.error();
  EXPECT_EQ(w.last_written().size(), 3u);  // balls, walls, the .pvd
  sim.run_steps(2000);
  auto second = w.write(sim);
  ASSERT_TRUE(second.ok()) << second.error();
  EXPECT_EQ(w.last_written().size(), 2u);

  const std::string balls = slurp(scratch.dir / "snap_1.vtp");
  EXPECT_NE(balls.find("NumberOfPoints=\"12\" NumberOfVerts=\"12\""), std::string::npos);
  EXPECT_NE(balls.find("Name=\"ball_id\""), std::string::npos);
  // ids (Int32), radius, speed, power (Float64), velocity, points (3 x Float64),
  // connectivity and offsets (Int64); each array behind an 8-byte count
  const std::size_t n = 12;
  EXPECT_EQ(appended(balls).size(), n * (4 + 8 + 8 + 8 + 24 + 24 + 8 + 8) + 8 * 8);
  std::uint64_t ids_bytes = 0;
  std::memcpy(&ids_bytes, appended(balls).data(), 8);
  EXPECT_EQ(ids_bytes, 4 * n);
  std::int32_t third_id = -1;
  std::memcpy(&third_id, appended(balls).data() + 8 + 2 * 4, 4);
  EXPECT_EQ(third_id, 2);

  const std::string walls0 = slurp(scratch.dir / "snap_walls_0.vtp"), walls1 = slurp(scratch.dir / "snap_walls_1.vtp");
  EXPECT_NE(walls1.find("body_id: 0 vial, 1 impeller"), std::string::npos);
  EXPECT_NE(walls1.find("Name=\"body_id\""), std::string::npos);
  EXPECT_EQ(appended(walls0).size(), appended(walls1).size());  // the same surfaces ...
  EXPECT_NE(appended(walls0), appended(walls1));  // ... the impeller turned between them

  const std::string pvd = slurp(scratch.dir / "snap.pvd");
  EXPECT_NE(pvd.find("type=\"Collection\""), std::string::npos);
  EXPECT_EQ(count(pvd, "<DataSet "), 4u);
  EXPECT_NE(pvd.find("part=\"1\" name=\"walls\" file=\"snap_walls_1.vtp\""), std::string::npos);
}

TEST(Snapshot, LegacyFormatStillWritesTheBalls) {
  StirredBedSettings s;
  s.balls = 5;
  auto bed = make_stirred_bed(s);
  ASSERT_TRUE(bed.ok()) << bed.error();
  Scratch scratch;
  SnapshotWriter w((scratch.dir / "old").string(), SnapshotFormat::legacy_vtk);
  auto f = w.write(bed->sim);
  ASSERT_TRUE(f.ok()) << f.error();
  EXPECT_EQ(*f, (scratch.dir / "old_0.vtk").string());
  const std::string text = slurp(*f);
  EXPECT_EQ(text.rfind("# vtk DataFile Version 3.0\n", 0), 0u);
  EXPECT_NE(text.find("POINTS 5 double"), std::string::npos);
  EXPECT_NE(text.find("SCALARS ball_id int 1"), std::string::npos);
  EXPECT_FALSE(std::filesystem::exists(scratch.dir / "old.pvd"));
}

TEST(Snapshot, UnwritableFolderIsAnError) {
  StirredBedSettings s;
  s.balls = 3;
  auto bed = make_stirred_bed(s);
  ASSERT_TRUE(bed.ok()) << bed.error();
  SnapshotWriter w("/proc/no/such/snap");
  auto f = w.write(bed->sim);
  ASSERT_FALSE(f.ok());
  EXPECT_NE(f.error().find("/proc/no/such/snap_0.vtp"), std::string::npos) << f.error();
}
