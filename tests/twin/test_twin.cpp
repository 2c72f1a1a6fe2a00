// The mill twins at CI size: the full-size 01HD attritor with small loads (balls.count
// 30-120 instead of 514) and short windows (5 x 20 ms after 60 ms of spin-up; settling
// from a 100 mm fill region for at least 80 ms). Runs are shared within a process.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <unistd.h>

#include "milltwin/twin/twin.hpp"

using namespace milltwin;

namespace {

const std::string kMills = std::string(MILLTWIN_SOURCE_DIR) + "/configs/mills/";

std::filesystem::path scratch() {
  auto p = std::filesystem::temp_directory_path() / ("milltwin_test_twin_" + std::to_string(::getpid()));
  std::filesystem::create_directories(p);
  return p;
}

std::vector<std::string> small(std::vector<std::string> extra) {
  std::vector<std::string> s{"fill.height_mm=100", "fill.settle_min_s=0.08", "run.spinup_s=0.06", "run.window_s=0.02"};
  s.insert(s.end(), extra.begin(), extra.end());
  return s;
}

// Steady state needs more balls and spin-up than the other checks: 129 balls (0.45 kg), 0.2 s, then 5 x 60 ms.
std::vector<std::string> steady() { return small({"balls.count=129", "run.spinup_s=0.2", "run.window_s=0.06"}); }

twin::MillConfig config(const std::string& file, const std::vector<std::string>& sets) {
  auto c = twin::load_config(kMills + file, sets);
  EXPECT_TRUE(c.ok()) << (c.ok() ? "" : c.error());
  return *c;
}

// Cached runs by a key of file + overrides.
const twin::RunResult& cached(const std::string& file, const std::vector<std::string>& sets) {
  static std::map<std::string, twin::RunResult> runs;
  std::string key = file;
  for (const auto& s : sets) key += " " + s;
  auto it = runs.find(key);
  if (it != runs.end()) return it->second;
  twin::RunOptions o;
  o.threads = 2;
  auto r = twin::run(config(file, sets), o);
  EXPECT_TRUE(r.ok()) << (r.ok() ? "" : r.error());
  return runs.emplace(key, r.ok() ? std::move(r).value() : twin::RunResult{}).first->second;
}

}  // namespace

TEST(TwinConfig, ShippedFilesLoad) {
  for (const auto& e : std::filesystem::directory_iterator(kMills)) {
    auto c = twin::load_config(e.path().string());
    ASSERT_TRUE(c.ok()) << e.path() << ": " << (c.ok() ? "" : c.error());
    EXPECT_FALSE(c->name.empty());
  }
  const auto c = config("attritor-400rpm.toml", {});
  EXPECT_EQ(c.ball_count(), 514);  // 1.8 kg of 9.5 mm steel balls (brief section 4)
  EXPECT_EQ(config("attritor-400rpm-0.9kg.toml", {}).ball_count(), 257);
  EXPECT_DOUBLE_EQ(c.ball_ball.static_friction, 0.30);  // AlMgO row of brief section 3
  EXPECT_DOUBLE_EQ(c.ball_ball.rolling_friction, 0.05);
}

TEST(TwinConfig, ErrorsNameFileLineAndKey) {
  const std::string base = "[mill]\nname = \"x\"\n[contact.ball_ball]\nrestitution = 0.5\n[contact.ball_wall]\nrestitution = 0.5\n";
  auto bad_range = twin::parse_config("m.toml", base + "[impeller]\nspeed_rpm = -5\n");
  ASSERT_FALSE(bad_range.ok());
  EXPECT_NE(bad_range.error().find("m.toml:8: impeller.speed_rpm must be in"), std::string::npos) << bad_range.error();
  auto unknown = twin::parse_config("m.toml", base + "[impeller]\nspeed_rmp = 400\n");
  ASSERT_FALSE(unknown.ok());
  EXPECT_NE(unknown.error().find("m.toml:8: impeller.speed_rmp is an unknown key"), std::string::npos) << unknown.error();
  auto table = twin::parse_config("m.toml", base + "[vail]\nheight_mm = 1\n");
  ASSERT_FALSE(table.ok());
  EXPECT_NE(table.error().find("vail is an unknown table"), std::string::npos) << table.error();
  auto type = twin::parse_config("m.toml", base + "[balls]\nload_kg = \"heavy\"\n");
  ASSERT_FALSE(type.ok());
  EXPECT_NE(type.error().find("m.toml:8: balls.load_kg must be a number"), std::string::npos) << type.error();
  auto missing = twin::parse_config("m.toml", "[mill]\nname = \"x\"\n");
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.error().find("contact.ball_ball.restitution is required"), std::string::npos) << missing.error();
  auto coat = twin::parse_config("m.toml", base + "[contact]\ncoating = \"gold\"\n");
  ASSERT_FALSE(coat.ok());
  EXPECT_NE(coat.error().find("contact.coating must be one of steel, AlMgO, AlB4C, sand"), std::string::npos);
  auto syntax = twin::parse_config("m.toml", base + "[balls\n");
  ASSERT_FALSE(syntax.ok());
  EXPECT_NE(syntax.error().find("m.toml:7"), std::string::npos) << syntax.error();
  auto play = twin::parse_config("m.toml", base + "[impeller]\nlateral_play_mm = 1\n");
  ASSERT_FALSE(play.ok());
  EXPECT_NE(play.error().find("impeller.lateral_play_mm must be 0"), std::string::npos);
}

TEST(TwinConfig, SetOverrides) {
  const auto c = config("attritor-responsive-400rpm.toml",
                        {"contact.ball_ball.restitution=0.5", "impeller.inertia=C", "balls.load_kg=0.9",
                         "contact.coating=sand", "impeller.bar_heights_mm=[15, 30, 45, 60]"});
  EXPECT_DOUBLE_EQ(c.ball_ball.restitution, 0.5);
  EXPECT_DOUBLE_EQ(c.ball_wall.restitution, 0.6);
  EXPECT_EQ(c.inertia_label, "C");
  EXPECT_DOUBLE_EQ(c.inertia_kg_m2(), 3 * c.own_inertia_kg_m2());
  EXPECT_EQ(c.ball_count(), 257);
  EXPECT_DOUBLE_EQ(c.ball_ball.static_friction, 0.60);
  EXPECT_DOUBLE_EQ(c.ball_wall.rolling_friction, 0.09);
  EXPECT_DOUBLE_EQ(c.bar_heights_m[3], 0.060);
  // explicit friction beats the coating row
  EXPECT_DOUBLE_EQ(config("attritor-400rpm.toml", {"contact.ball_wall.static_friction=0.4"}).ball_wall.static_friction, 0.4);

  auto bad = twin::load_config(kMills + "attritor-400rpm.toml", {"contact.ball_ball.restitution=1.5"});
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().rfind("--set contact.ball_ball.restitution must be in (0, 1]", 0), 0u) << bad.error();
  auto unknown = twin::load_config(kMills + "attritor-400rpm.toml", {"impeller.speed=3"});
  ASSERT_FALSE(unknown.ok());
  EXPECT_NE(unknown.error().find("--set impeller.speed is an unknown key"), std::string::npos) << unknown.error();
  auto label = twin::load_config(kMills + "attritor-400rpm.toml", {"impeller.inertia=D"});
  ASSERT_FALSE(label.ok());
  EXPECT_NE(label.error().find("--set impeller.inertia must be one of A, B, C"), std::string::npos);
  EXPECT_FALSE(twin::load_config(kMills + "attritor-400rpm.toml", {"novalue"}).ok());
}

TEST(TwinRestart, RestartedRunIsBitIdentical) {
  const auto dir = scratch();
  const std::string path = (dir / "settled.txt").string();
  std::filesystem::remove(path);
  const auto c = config("attritor-400rpm-0.45kg.toml", small({"balls.count=30", "run.spinup_s=0.01", "run.window_s=0.002"}));
  twin::RunOptions o;
  o.threads = 2;
  o.restart_path = path;
  auto first = twin::run(c, o);
  ASSERT_TRUE(first.ok()) << first.error();
  EXPECT_FALSE(first->settled_reused);
  ASSERT_TRUE(std::filesystem::exists(path));
  auto again = twin::run(c, o);
  ASSERT_TRUE(again.ok()) << again.error();
  EXPECT_TRUE(again->settled_reused);
  EXPECT_EQ(first->state_hash, again->state_hash);
  EXPECT_EQ(first->dissipated_J, again->dissipated_J);
  // one thread gives the same bits (the engine's promise), from the file
  o.threads = 1;
  auto one = twin::run(c, o);
  ASSERT_TRUE(one.ok());
  EXPECT_EQ(first->state_hash, one->state_hash);
  // the file reloads exactly
  auto settled = twin::settle(c, 2);
  auto loaded = twin::load_settled(path);
  ASSERT_TRUE(settled.ok() && loaded.ok());
  ASSERT_EQ(settled->balls.size(), loaded->balls.size());
  for (std::size_t i = 0; i < loaded->balls.size(); ++i) {
    EXPECT_EQ(settled->balls[i].x, loaded->balls[i].x);
    EXPECT_EQ(settled->balls[i].v, loaded->balls[i].v);
    EXPECT_EQ(settled->balls[i].w, loaded->balls[i].w);
  }
  // another config does not reuse it
  const auto other = config("attritor-400rpm-0.45kg.toml",
                            small({"balls.count=20", "run.spinup_s=0.01", "run.window_s=0.002", "fill.seed=2"}));
  auto r = twin::run(other, o);
  ASSERT_TRUE(r.ok());
  EXPECT_FALSE(r->settled_reused);
  std::filesystem::remove_all(dir);
}

// The bulk physics properties need hundreds of thousands of steps; under ASan/UBSan
// (about 27x slower) they would take many minutes. The sanitizer build runs every other
// case here (config, restart, outputs, compare) on the same code; these three run in
// the Release build of the same test command.
#if defined(__SANITIZE_ADDRESS__)
#define MILLTWIN_SKIP_UNDER_SANITIZERS() GTEST_SKIP() << "bulk physics check: run in the Release build (too slow under ASan)"
#else
#define MILLTWIN_SKIP_UNDER_SANITIZERS() (void)0
#endif

TEST(TwinRun, DrivePowerEqualsDissipationInSteadyState) {
  MILLTWIN_SKIP_UNDER_SANITIZERS();
  for (const char* file : {"attritor-400rpm-0.45kg.toml", "attritor-responsive-400rpm.toml"}) {
    const auto& r = cached(file, steady());
    ASSERT_EQ(r.windows.size(), 5u);
    EXPECT_EQ(r.balls, 129);
    EXPECT_GT(r.dissipated_W.mean, 0);
    // over the five windows: the drive's work against the dissipated energy
    EXPECT_NEAR(r.drive_power_W.mean / r.dissipated_W.mean, 1.0, 0.05) << file;
    // and the books close: work = dissipated + change of mechanical energy
    const double balance = r.work_in_J - r.dissipated_J - r.kinetic_change_J - r.potential_change_J - r.elastic_change_J;
    EXPECT_LT(std::abs(balance), 1e-2 * r.work_in_J) << file << " balance " << balance;
    for (const auto& w : r.windows) EXPECT_LE(w.screened_W, w.dissipated_W * (1 + 1e-12));
    EXPECT_LE(r.screened_W.mean, r.dissipated_W.mean * (1 + 1e-12));
    EXPECT_GT(r.events, 0);
    EXPECT_EQ(r.series.size(), 300u);  // 1 ms samples over the measuring time
  }
}

TEST(TwinRun, DissipationGrowsWithLoadAndSpeed) {
  MILLTWIN_SKIP_UNDER_SANITIZERS();
  const auto& base = cached("attritor-400rpm-0.45kg.toml", small({"balls.count=60"}));
  const auto& heavy = cached("attritor-400rpm-0.45kg.toml", small({"balls.count=120"}));
  const auto& slow = cached("attritor-400rpm-0.45kg.toml", small({"balls.count=60", "impeller.speed_rpm=200"}));
  EXPECT_GT(heavy.dissipated_W.mean, base.dissipated_W.mean);
  EXPECT_GT(base.dissipated_W.mean, slow.dissipated_W.mean);
  std::printf("60 balls 400 rpm %.3g W, 120 balls 400 rpm %.3g W, 60 balls 200 rpm %.3g W\n", base.dissipated_W.mean,
              heavy.dissipated_W.mean, slow.dissipated_W.mean);
}

TEST(TwinRun, ResponsiveImpellerFollowsItsLaw) {
  MILLTWIN_SKIP_UNDER_SANITIZERS();
  const auto& r = cached("attritor-responsive-400rpm.toml", steady());
  // near the law's zero-torque speed (431.5 rpm) while the bed is light
  EXPECT_GT(r.rpm_mean, 380);
  EXPECT_LT(r.rpm_max, 460);  // the balls can push it past the law's zero-torque speed for an instant
  EXPECT_GT(r.rpm_std, 0);
  const auto& k = cached("attritor-400rpm-0.45kg.toml", steady());
  std::printf("share of dissipation in events > 1000 N: constant %.3f, responsive %.3f\n",
              k.dissipated_above_threshold_fraction, r.dissipated_above_threshold_fraction);
}

TEST(TwinRun, WritesFilesAndPlots) {
  const auto& r = cached("attritor-400rpm-0.45kg.toml", small({"balls.count=30", "run.spinup_s=0.01", "run.window_s=0.002"}));
  const auto dir = scratch() / "out";
  auto files = twin::write_outputs(r, dir.string());
  ASSERT_TRUE(files.ok()) << files.error();
  for (const char* f : {"series.csv", "events_by_force.csv", "events_by_duration.csv", "dissipated_power.svg",
                        "events_by_force.svg", "events_by_duration.svg", "cumulative_energy_by_force.svg",
                        "cumulative_energy_by_duration.svg"}) {
    ASSERT_TRUE(std::filesystem::exists(dir / f)) << f;
    EXPECT_GT(std::filesystem::file_size(dir / f), 100u) << f;
  }
  std::ifstream svg(dir / "dissipated_power.svg");
  std::string text((std::istreambuf_iterator<char>(svg)), {});
  EXPECT_NE(text.find("<polyline"), std::string::npos);
  const auto cf = r.histograms.cumulative_fraction_by_force();
  ASSERT_FALSE(cf.empty());
  EXPECT_NEAR(cf.back(), 1.0, 1e-12);
  std::filesystem::remove_all(dir.parent_path());
}

TEST(TwinCompare, FitsTheBurstAndRunsTheResponsiveTwin) {
  const std::string burst = std::string(MILLTWIN_SOURCE_DIR) + "/data/bursts/almgo-400rpm/almgo_400rpm_t1.00h.csv";
  const auto c = config("attritor-responsive-400rpm.toml",
                        small({"balls.count=30", "run.spinup_s=0.02", "run.window_s=0.01"}));
  twin::CompareOptions o;
  o.run.threads = 2;
  auto r = twin::compare(burst, c, o);
  ASSERT_TRUE(r.ok()) << r.error();
  EXPECT_LT(r->fitted_slope_Nm_per_rpm, 0);  // torque and speed in opposite phase (brief section 5)
  EXPECT_NEAR(r->law.slope_Nm_s_per_rad, r->fitted_slope_Nm_per_rpm * 60 / (2 * 3.14159265358979323846), 1e-12);
  EXPECT_EQ(r->measured_samples, 50);  // the twin's 5 x 10 ms measuring time at 1 ms
  EXPECT_GT(r->measured_power_W.mean, 0);
  EXPECT_DOUBLE_EQ(r->ratio, r->twin_power_W.mean / r->measured_power_W.mean);
  EXPECT_LE(r->measured_rpm.min, r->measured_rpm.max);
  EXPECT_FALSE(twin::compare(burst, config("attritor-400rpm.toml", {}), o).ok());  // constant drive: refused
}
