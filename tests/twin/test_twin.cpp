// The mill twins at CI size: the full-size 01HD attritor with small loads (balls.count
// 30-120 instead of 514) and short windows (5 x 20 ms after 60 ms of spin-up; settling
// from a 100 mm fill region for at least 80 ms). Runs are shared within a process.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <unistd.h>

#include "milltwin/twin/twin.hpp"
#include "../common/sanitizers.hpp"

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
  if (!r.ok()) return runs[key];  // a default result (the failure is reported above)
  return runs.emplace(key, std::move(r).value()).first->second;
}

}  // namespace

TEST(TwinConfig, ShippedFilesLoad) {
  for (const auto& e : std::filesystem::directory_iterator(kMills)) {
    auto c = twin::load_config(e.path().string());
    ASSERT_TRUE(c.ok()) << e.path() << ": " << (c.ok() ? "" : c.error());
    EXPECT_FALSE(c->name.empty());
  }
  const auto c = config("attritor-400rpm.toml", {});
  EXPECT_EQ(c.ball_count(), 514);  // 1.8 kg of 9.5 mm steel balls (docs/science.md §4)
  EXPECT_EQ(config("attritor-400rpm-0.9kg.toml", {}).ball_count(), 257);
  EXPECT_DOUBLE_EQ(c.ball_ball.static_friction, 0.30);  // AlMgO row of docs/science.md §3
  EXPECT_DOUBLE_EQ(c.ball_ball.rolling_friction, 0.05);
  // docs/science.md §4: 90 g of balls in the PM 400's vial, 50 g in the SPEX 8000's
  const auto p = config("planetary-300rpm.toml", {});
  EXPECT_EQ(p.kind, twin::MillKind::planetary);
  EXPECT_EQ(p.ball_count(), 26);
  EXPECT_DOUBLE_EQ(p.vial_radius_m, 0.0257);
  EXPECT_DOUBLE_EQ(config("planetary-350rpm.toml", {}).planetary.sun_speed_rpm, 350);
  const auto k = config("shaker-1054rpm.toml", {});
  EXPECT_EQ(k.kind, twin::MillKind::shaker);
  EXPECT_EQ(k.ball_count(), 14);
  EXPECT_DOUBLE_EQ(k.shaker.frequency_rpm, 1054);
  // coated vial surfaces (docs/science.md §2): attritor wall + bottom, planetary wall, shaker wall + both ends
  const double pi = 3.14159265358979323846;
  EXPECT_NEAR(twin::coated_vial_area_m2(c), 2 * pi * 0.0508 * 0.0925 + pi * 0.0508 * 0.0508, 1e-15);
  EXPECT_NEAR(twin::coated_vial_area_m2(p), 2 * pi * 0.0257 * 0.0514, 1e-15);
  EXPECT_NEAR(twin::coated_vial_area_m2(k), 2 * pi * 0.0132 * 0.057 + 2 * pi * 0.0132 * 0.0132, 1e-15);
}

// The responsive file carries the responsive model's impeller (12.72 mm shaft 140 long,
// four 64 mm arms) in the lid's 16.7 mm opening: a free clearance of 1.99 mm with a stop
// whose damping gives the stated restitution; the inertia label scales the rotational
// inertia and the sideways mass alike. impeller.lateral_model = "spring" keeps the
// centring spring.
TEST(TwinConfig, ResponsiveImpellerGeometryAndLateralModels) {
  const double pi = 3.14159265358979323846, rho = 7800, r = 0.00636;
  const auto c = config("attritor-responsive-400rpm.toml", {});
  EXPECT_DOUBLE_EQ(c.shaft_radius_m, r);
  EXPECT_DOUBLE_EQ(c.bar_half_length_m, 0.032);
  EXPECT_DOUBLE_EQ(c.lateral_play_m, (16.7 - 12.72) / 2 * 1e-3);
  EXPECT_EQ(c.lateral_model, "free_clearance");
  // own mass: the whole 140 mm shaft and four 64 mm arms, solid steel
  const double own = rho * pi * r * r * (0.140 + 4 * 0.064);
  EXPECT_NEAR(c.own_mass_kg(), own, 1e-12);
  EXPECT_NEAR(c.own_inertia_kg_m2(), 0.5 * rho * pi * r * r * 0.140 * r * r +
                                         4 * rho * pi * r * r * 0.064 * (0.064 * 0.064 / 12 + r * r / 4),
              1e-15);
  const auto bodies = twin::mill_bodies(c);
  ASSERT_EQ(bodies.size(), 2u);
  const auto& imp = bodies[1];
  EXPECT_EQ(imp.lateral_stiffness_N_per_m, 0);  // free within the play
  EXPECT_DOUBLE_EQ(imp.lateral_clearance_m, c.lateral_play_m);
  EXPECT_DOUBLE_EQ(imp.lateral_stop_stiffness_N_per_m, 1e8);
  EXPECT_NEAR(imp.lateral_mass_kg, 2 * own, 1e-12);  // inertia B: twice the mass ...
  EXPECT_NEAR(imp.inertia_kg_m2, 2 * c.own_inertia_kg_m2(), 1e-15);  // ... and twice the inertia
  // the stop's damping: a linear spring–dashpot rebounding with e = 0.6
  const double z = imp.lateral_stop_damping_N_s_per_m / (2 * std::sqrt(1e8 * imp.lateral_mass_kg));
  EXPECT_NEAR(std::exp(-z * pi / std::sqrt(1 - z * z)), 0.6, 1e-12);
  const auto ci = config("attritor-responsive-400rpm.toml", {"impeller.inertia=C"});
  EXPECT_NEAR(twin::mill_bodies(ci)[1].lateral_mass_kg, 3 * own, 1e-12);
  const auto ca = config("attritor-responsive-400rpm.toml", {"impeller.inertia=A"});
  EXPECT_NEAR(twin::mill_bodies(ca)[1].lateral_mass_kg, own, 1e-12);
  const auto spring = twin::mill_bodies(config("attritor-responsive-400rpm.toml", {"impeller.lateral_model=spring"}))[1];
  EXPECT_EQ(spring.lateral_clearance_m, 0);
  EXPECT_EQ(spring.lateral_stop_stiffness_N_per_m, 0);
  EXPECT_NEAR(spring.lateral_stiffness_N_per_m, 1000 / c.lateral_play_m, 1e-6);
  EXPECT_NEAR(spring.lateral_damping_N_s_per_m, 2 * std::sqrt(spring.lateral_stiffness_N_per_m * 2 * own), 1e-9);
  auto bad = twin::load_config(kMills + "attritor-responsive-400rpm.toml", {"impeller.lateral_model=loose"});
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().find("impeller.lateral_model must be one of free_clearance, spring"), std::string::npos)
      << bad.error();
  auto short_shaft = twin::load_config(kMills + "attritor-responsive-400rpm.toml", {"impeller.shaft_length_mm=50"});
  ASSERT_FALSE(short_shaft.ok());
  EXPECT_NE(short_shaft.error().find("impeller.shaft_length_mm must reach the lid"), std::string::npos)
      << short_shaft.error();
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
  auto play = twin::parse_config("m.toml", base + "[impeller]\nlateral_play_mm = 1\n");  // constant speed
  ASSERT_FALSE(play.ok());
  EXPECT_NE(play.error().find("impeller.lateral_play_mm needs impeller.drive = \"responsive\""), std::string::npos)
      << play.error();
  EXPECT_TRUE(twin::parse_config("m.toml", base + "[impeller]\ndrive = \"responsive\"\nlateral_play_mm = 1\n").ok());
  // a section of another kind of mill is named, once
  auto kind = twin::parse_config("m.toml", "[mill]\nname = \"x\"\nkind = \"planetary\"\n" + base.substr(18) +
                                               "[impeller]\nspeed_rpm = 400\nbar_length_mm = 50\n");
  ASSERT_FALSE(kind.ok());
  EXPECT_NE(kind.error().find("m.toml:8: impeller is only for mill.kind = \"attritor\" (this file is \"planetary\")"),
            std::string::npos)
      << kind.error();
  EXPECT_EQ(kind.error().find("bar_length_mm"), std::string::npos) << kind.error();
  auto shaker = twin::parse_config("m.toml", "[mill]\nname = \"x\"\nkind = \"shaker\"\n" + base.substr(18) +
                                                 "[shaker]\nfrequency_rpm = 0\n");
  ASSERT_FALSE(shaker.ok());
  EXPECT_NE(shaker.error().find("m.toml:9: shaker.frequency_rpm must be in (0, 5000]"), std::string::npos)
      << shaker.error();
  auto sun = twin::parse_config("m.toml", "[mill]\nname = \"x\"\nkind = \"planetary\"\n" + base.substr(18) +
                                              "[planetary]\nsun_radius_mm = 20\n");
  ASSERT_FALSE(sun.ok());
  EXPECT_NE(sun.error().find("planetary.sun_radius_mm must exceed the vial's radius"), std::string::npos) << sun.error();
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

// contact.rolling_model: "relative" (what the shipped files state, and the default),
// "own" or "epsd"; it changes what settling gives, so the settled state's fingerprint, and
// a bad value names the key.
TEST(TwinConfig, RollingModelKey) {
  const auto rel = config("attritor-400rpm.toml", {});
  EXPECT_EQ(rel.rolling_model, "relative");
  const auto own = config("attritor-400rpm.toml", {"contact.rolling_model=own"});
  EXPECT_EQ(own.rolling_model, "own");
  EXPECT_NE(own.settle_fingerprint(), rel.settle_fingerprint());
  auto bad = twin::load_config(kMills + "attritor-400rpm.toml", {"contact.rolling_model=cdt"});
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().find("contact.rolling_model"), std::string::npos) << bad.error();
}

// Coated media: thornton with the coating's hardness and thickness instead of a yield
// pressure; the limit is 1.6 H / 3 (recorded with both inputs: TwinResultJson); a layer thinner than the
// model needs, a coating key without thornton, or both limits are refused, naming the key.
TEST(TwinConfig, CoatedMediaKeys) {
  const std::vector<std::string> coated = {"contact.ball_ball.normal_model=thornton",
                                           "contact.ball_ball.coating_hardness_GPa=1.2",
                                           "contact.ball_ball.coating_thickness_um=22"};
  const auto c = config("planetary-350rpm.toml", coated);
  EXPECT_NEAR(c.ball_ball.yield_pressure_Pa, 0.64e9, 1e-3);
  EXPECT_NEAR(c.ball_ball.coating_thickness_m, 22e-6, 1e-18);
  EXPECT_EQ(c.ball_wall.coating_hardness_Pa, 0.0);
  EXPECT_NE(c.settle_fingerprint(), config("planetary-350rpm.toml", {}).settle_fingerprint());
  // on a wall R* is the ball's radius: the same layer is too thin there (it needs 0.48 a_y = 21.1 um)
  auto thin = twin::load_config(kMills + "planetary-350rpm.toml",
                                {"contact.ball_wall.normal_model=thornton", "contact.ball_wall.coating_hardness_GPa=1.2",
                                 "contact.ball_wall.coating_thickness_um=8"});
  ASSERT_FALSE(thin.ok());
  EXPECT_NE(thin.error().find("contact.ball_wall.coating_thickness_um = 8 is thinner than the 21.1 um"), std::string::npos)
      << thin.error();
  auto no_thornton = twin::load_config(kMills + "planetary-350rpm.toml", {"contact.ball_ball.coating_hardness_GPa=1.2"});
  ASSERT_FALSE(no_thornton.ok());
  EXPECT_NE(no_thornton.error().find("coating_hardness_GPa applies only with contact.ball_ball.normal_model"),
            std::string::npos)
      << no_thornton.error();
  auto both = coated;
  both.push_back("contact.ball_ball.yield_pressure_GPa=1.07");
  auto two = twin::load_config(kMills + "planetary-350rpm.toml", both);
  ASSERT_FALSE(two.ok());
  EXPECT_NE(two.error().find("both set the limiting pressure"), std::string::npos) << two.error();
}

TEST(TwinConfig, PlanetaryJarsKey) {
  EXPECT_EQ(config("planetary-350rpm.toml", {}).planetary.jars, 4);  // the shipped PM 400: four stations
  EXPECT_EQ(config("planetary-350rpm.toml", {"planetary.jars=1"}).planetary.jars, 1);
  for (const char* bad : {"planetary.jars=0", "planetary.jars=5", "planetary.jars=2.5"}) {
    auto c = twin::load_config(kMills + "planetary-350rpm.toml", {bad});
    ASSERT_FALSE(c.ok()) << bad;
    EXPECT_NE(c.error().find("planetary.jars"), std::string::npos) << c.error();
  }
}

TEST(TwinRestart, RestartedRunIsBitIdentical) {
  MILLTWIN_SKIP_UNDER_SANITIZERS("two full runs, 2 min under ASan");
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
    EXPECT_EQ(settled->balls[i].x_m, loaded->balls[i].x_m);
    EXPECT_EQ(settled->balls[i].v_m_per_s, loaded->balls[i].v_m_per_s);
    EXPECT_EQ(settled->balls[i].w_rad_s, loaded->balls[i].w_rad_s);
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

TEST(TwinRun, DrivePowerEqualsDissipationInSteadyState) {
  MILLTWIN_SKIP_UNDER_SANITIZERS("bulk physics check");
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
  MILLTWIN_SKIP_UNDER_SANITIZERS("bulk physics check");
  const auto& base = cached("attritor-400rpm-0.45kg.toml", small({"balls.count=60"}));
  const auto& heavy = cached("attritor-400rpm-0.45kg.toml", small({"balls.count=120"}));
  const auto& slow = cached("attritor-400rpm-0.45kg.toml", small({"balls.count=60", "impeller.speed_rpm=200"}));
  EXPECT_GT(heavy.dissipated_W.mean, base.dissipated_W.mean);
  EXPECT_GT(base.dissipated_W.mean, slow.dissipated_W.mean);
  std::printf("60 balls 400 rpm %.3g W, 120 balls 400 rpm %.3g W, 60 balls 200 rpm %.3g W\n", base.dissipated_W.mean,
              heavy.dissipated_W.mean, slow.dissipated_W.mean);
}

TEST(TwinRun, ResponsiveImpellerFollowsItsLaw) {
  MILLTWIN_SKIP_UNDER_SANITIZERS("bulk physics check");
  const auto& r = cached("attritor-responsive-400rpm.toml", steady());
  // near the law's zero-torque speed (431.5 rpm) while the bed is light
  EXPECT_GT(r.rpm_mean, 380);
  EXPECT_LT(r.rpm_max, 460);  // the balls can push it past the law's zero-torque speed for an instant
  EXPECT_GT(r.rpm_std, 0);
}

// docs/science.md §3 and §5: the constant-speed impeller jams balls (a share of the energy in
// events above 1000 N); the responsive impeller with its shaft's lateral play (the free
// clearance with its stop) removes most of that tail. Both with the constant-speed files'
// impeller (25.2 mm shaft, 51.9 mm bars): the responsive file's thinner impeller with
// longer arms keeps a tail of its own (docs/twins.md). Needs the full 1.8 kg bed (in the
// light CI beds jams are too rare to count): 514 balls, 0.1 s spin-up, 5 x 40 ms.
TEST(TwinRun, ResponsiveImpellerRemovesTheJamTail) {
  MILLTWIN_SKIP_UNDER_SANITIZERS("bulk physics check");
  const std::vector<std::string> full{"run.spinup_s=0.1", "run.window_s=0.04"};
  const auto& k = cached("attritor-400rpm.toml", full);
  std::vector<std::string> same_impeller = full;
  for (const char* s : {"impeller.shaft_diameter_mm=25.2", "impeller.shaft_length_mm=0", "impeller.bar_length_mm=51.9",
                        "impeller.bar_diameter_mm=10.4", "impeller.bar_heights_mm=[12, 24, 36, 48]"})
    same_impeller.push_back(s);
  const auto& r = cached("attritor-responsive-400rpm.toml", same_impeller);
  ASSERT_EQ(k.balls, 514);
  std::printf("share of dissipation in events > 1000 N: constant %.3f (%lld events), responsive %.3f (%lld events)\n",
              k.dissipated_above_threshold_fraction, static_cast<long long>(k.events_above_threshold),
              r.dissipated_above_threshold_fraction, static_cast<long long>(r.events_above_threshold));
  EXPECT_GT(k.dissipated_above_threshold_fraction, 0.10);  // measurable jam tail
  EXPECT_LT(r.dissipated_above_threshold_fraction, 0.5 * k.dissipated_above_threshold_fraction);
  EXPECT_LT(r.events_above_threshold, k.events_above_threshold);
}

// The closed vials at full size (26 and 14 balls), 0.1 s spin-up, 5 x 40 ms.
std::vector<std::string> vial_run() { return {"run.spinup_s=0.1", "run.window_s=0.04"}; }

// Energy-weighted median of the events' average force: half the dissipated energy is in
// events below it.
double median_force_N(const twin::RunResult& r) {
  const auto cf = r.histograms.cumulative_fraction_by_force();
  for (std::size_t b = 0; b < cf.size(); ++b)
    if (cf[b] >= 0.5) return r.histograms.force_edges_N[b + 1];
  return 0;
}

TEST(TwinRun, PlanetaryAndShakerCloseTheirBooks) {
  MILLTWIN_SKIP_UNDER_SANITIZERS("bulk physics check");
  for (const char* file : {"planetary-300rpm.toml", "shaker-1054rpm.toml"}) {
    const auto& r = cached(file, vial_run());
    ASSERT_EQ(r.windows.size(), 5u) << file;
    EXPECT_EQ(r.driven_name, "vial");
    EXPECT_GT(r.dissipated_W.mean, 1.0) << file;
    // the moving vial's work goes into dissipation (the balls' energy changes little over 0.2 s)
    const double balance = r.work_in_J - r.dissipated_J - r.kinetic_change_J - r.potential_change_J - r.elastic_change_J;
    EXPECT_LT(std::abs(balance), 1e-2 * r.dissipated_J) << file << " balance " << balance;
    EXPECT_NEAR(r.drive_power_W.mean / r.dissipated_W.mean, 1.0, 0.10) << file;
    EXPECT_EQ(r.events_above_threshold, 0) << file;  // no jam tail without an impeller
  }
}

TEST(TwinRun, PlanetaryIsSteadierThanAttritorAndShakerHitsHarder) {
  MILLTWIN_SKIP_UNDER_SANITIZERS("bulk physics check");
  const auto& planetary = cached("planetary-300rpm.toml", vial_run());
  const auto& shaker = cached("shaker-1054rpm.toml", vial_run());
  const auto& attritor = cached("attritor-400rpm-0.45kg.toml", steady());
  // docs/science.md §4: the planetary's dissipation is nearly steady, the attritor's spiky
  const double cv_p = planetary.dissipated_1ms_std_W / planetary.dissipated_W.mean;
  const double cv_a = attritor.dissipated_1ms_std_W / attritor.dissipated_W.mean;
  EXPECT_LT(cv_p, cv_a);
  // docs/science.md §3: planetary — weak rolling contacts; shaker — stronger head-on impacts
  const double f_p = median_force_N(planetary), f_s = median_force_N(shaker);
  EXPECT_GT(f_s, 10 * f_p);
  std::printf("1 ms coefficient of variation: planetary %.3f, attritor %.3f; energy-median event force: planetary "
              "%.3g N, shaker %.3g N\n",
              cv_p, cv_a, f_p, f_s);
}

TEST(TwinRun, LateralPlayMovesTheImpellerAndKeepsTheBooks) {
  MILLTWIN_SKIP_UNDER_SANITIZERS("bulk physics check");
  const auto& fixed = cached("attritor-responsive-400rpm.toml", small({"balls.count=60"}));
  const auto& play = cached("attritor-responsive-400rpm.toml", small({"balls.count=60", "impeller.lateral_play_mm=2"}));
  EXPECT_NE(fixed.state_hash, play.state_hash);  // the balls push the shaft aside
  const double balance =
      play.work_in_J - play.dissipated_J - play.kinetic_change_J - play.potential_change_J - play.elastic_change_J;
  EXPECT_LT(std::abs(balance), 2e-2 * play.dissipated_J) << balance;
}

// The full bed (1.8 kg, 514 balls) with the responsive impeller's lateral play: the
// books close on the motor's work (T w at the motor): work on the balls + the impeller's
// kinetic and lateral elastic energy + its damper + drag, to 1 % of the dissipation.
TEST(TwinRun, FullBedClosesTheBooksOnTheMotorsWork) {
  MILLTWIN_SKIP_UNDER_SANITIZERS("bulk physics check");
  const auto& r = cached("attritor-responsive-400rpm.toml",
                         small({"fill.height_mm=160", "fill.settle_min_s=0.15", "run.spinup_s=0.1", "run.window_s=0.02"}));
  ASSERT_EQ(r.balls, 514);
  const double dissipated = r.dissipated_J + r.damper_dissipated_J + r.drag_dissipated_J;
  ASSERT_GT(r.dissipated_J, 0);
  EXPECT_GT(r.damper_dissipated_J, 0);  // the lateral damper takes its share
  EXPECT_GT(r.motor_work_J, r.work_on_balls_J);
  EXPECT_LT(std::abs(r.balance_residual_J), 1e-2 * dissipated) << r.balance_residual_J;
  const double measuring = r.windows.back().t1_s - r.windows.front().t0_s;
  EXPECT_NEAR(r.motor_power_W.mean * measuring / r.motor_work_J, 1.0, 1e-6);
  double series_J = 0;
  for (const auto& smp : r.series) series_J += smp.motor_power_W[1] * 1e-3;
  EXPECT_NEAR(series_J / r.motor_work_J, 1.0, 1e-6);
  std::printf("full bed: motor %.4g J, balls %.4g J, damper %.4g J, residual %.3g %% of the dissipation\n",
              r.motor_work_J, r.work_on_balls_J, r.damper_dissipated_J, 100 * r.balance_residual_J / dissipated);
}

// Exact screening on a jam-heavy run (constant-speed impeller, full 1.8 kg bed, measured
// from the drive's start so that every event lies in the windows; those still open at the
// end are cut there and logged): the screened-out energy of the windows equals, to 1e-9
// relative, the sum over the --events rows with mean force above the threshold, and the
// windows' dissipation the sum over all rows.
TEST(TwinRun, ExactScreeningEqualsTheEventRows) {
  MILLTWIN_SKIP_UNDER_SANITIZERS("bulk physics check");
  const auto c = config("attritor-400rpm.toml",
                        small({"fill.height_mm=160", "fill.settle_min_s=0.15", "run.spinup_s=0", "run.window_s=0.01"}));
  ASSERT_EQ(c.ball_count(), 514);
  twin::RunOptions o;
  o.threads = 2;
  const auto log = scratch() / "screening_events.csv";
  o.event_log_path = log.string();
  auto r = twin::run(c, o);
  ASSERT_TRUE(r.ok()) << r.error();
  double windows_J = 0, screened_out_J = 0;
  for (const auto& w : r->windows) {
    windows_J += w.dissipated_W * (w.t1_s - w.t0_s);
    screened_out_J += (w.dissipated_W - w.screened_W) * (w.t1_s - w.t0_s);
  }
  std::ifstream in(log);
  std::string line;
  std::getline(in, line);
  ASSERT_EQ(line, "ball,partner_kind,partner,start_s,duration_s,mean_normal_force_N,max_normal_force_N,dissipated_J,plastic_J");
  double rows_J = 0, above_J = 0;
  long rows = 0, above = 0;
  while (std::getline(in, line)) {
    std::vector<std::string> f;
    std::size_t p0 = 0;
    for (std::size_t p; (p = line.find(',', p0)) != std::string::npos; p0 = p + 1) f.push_back(line.substr(p0, p - p0));
    f.push_back(line.substr(p0));
    ASSERT_EQ(f.size(), 9u) << line;
    const double start = std::stod(f[3]), dur = std::stod(f[4]), mean = std::stod(f[5]), e = std::stod(f[7]);
    EXPECT_EQ(std::stod(f[8]), 0.0) << line;  // plastic_J: an elastic (hertz) mill
    EXPECT_GE(start, r->windows.front().t0_s - 1e-12);
    EXPECT_LE(start + dur, r->windows.back().t1_s + 2 * c.time_step_s);  // start + duration may pass the end by a step (duration counts steps)
    ++rows;
    rows_J += e;
    if (mean > c.screening_force_N) {
      ++above;
      above_J += e;
    }
  }
  ASSERT_GT(rows, 1000);
  ASSERT_GT(above, 0);
  EXPECT_GT(above_J, 0.05 * rows_J);  // jam-heavy: a real share above 1000 N
  EXPECT_NEAR(rows_J / windows_J, 1.0, 1e-9);
  // the rows are printed to 9 digits and the windows' screened-out energy is a difference of
  // two window sums: both errors scale with the whole, so the tolerance is the whole's
  EXPECT_NEAR(above_J, screened_out_J, 1e-9 * windows_J);
  EXPECT_LE(r->screening_half_threshold_W, r->screened_W.mean * (1 + 1e-12));
  EXPECT_GE(r->screening_double_threshold_W, r->screened_W.mean * (1 - 1e-12));
  std::printf("exact screening: %ld events, %ld above %.0f N with %.4g of %.4g J; rows/windows - 1 = %.2g, above/screened-out - 1 = %.2g\n",
              rows, above, c.screening_force_N, above_J, rows_J, rows_J / windows_J - 1, above_J / screened_out_J - 1);
  std::filesystem::remove(log);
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

// Ensembles: seeds fill.seed, fill.seed + 1, ... run side by side on two threads, each
// bit-identical to a one-seed run of that seed on one thread; the pooled mean and its
// standard error over all windows; the target ends it when met, max_seeds when not.
// The convergence files of an ensemble: the CSV's running mean and standard error after
// the last window are the ensemble's E_d mean and sem, row by row the mean of the windows
// so far; the SVG is written.
TEST(TwinEnsemble, ConvergenceFilesFollowTheWindows) {
  MILLTWIN_SKIP_UNDER_SANITIZERS("bulk physics check");
  const auto c = config("attritor-400rpm-0.45kg.toml",
                        small({"balls.count=30", "run.spinup_s=0.01", "run.window_s=0.004"}));
  twin::EnsembleOptions eo;
  eo.seeds = 2;
  eo.run.threads = 2;
  auto e = twin::run_ensemble(c, eo);
  ASSERT_TRUE(e.ok()) << e.error();
  const auto dir = scratch() / "convergence";
  auto files = twin::write_convergence(*e, dir.string());
  ASSERT_TRUE(files.ok()) << files.error();
  EXPECT_EQ(files->size(), 2u);
  std::ifstream csv(dir / "convergence.csv");
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line, "seed,window,t0_s,t1_s,dissipated_W,running_mean_W,running_sem_W");
  double sum = 0, mean = 0, sem = 0;
  int n = 0;
  while (std::getline(csv, line)) {
    double v[7];
    ASSERT_EQ(std::sscanf(line.c_str(), "%lf,%lf,%lf,%lf,%lf,%lf,%lf", &v[0], &v[1], &v[2], &v[3], &v[4], &v[5], &v[6]),
              7)
        << line;
    sum += v[4];
    ++n;
    mean = v[5];
    sem = v[6];
    EXPECT_NEAR(mean, sum / n, 1e-8 * std::abs(sum / n)) << line;
  }
  EXPECT_EQ(n, e->dissipated_W.windows);
  EXPECT_NEAR(mean, e->dissipated_W.mean, 1e-8 * e->dissipated_W.mean);
  EXPECT_NEAR(sem, e->dissipated_W.sem, 1e-8 * e->dissipated_W.sem);
  std::ifstream svg(dir / "convergence.svg");
  const std::string text((std::istreambuf_iterator<char>(svg)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("convergence of E_d"), std::string::npos);
  EXPECT_NE(text.find("running mean over the seeds"), std::string::npos);
}

TEST(TwinEnsemble, SeedsRunInParallelAsOneSeedRunsDo) {
  MILLTWIN_SKIP_UNDER_SANITIZERS("the ensemble bit-identity, 5 min under ASan");
  const std::vector<std::string> sets = small({"balls.count=30", "run.spinup_s=0.01", "run.window_s=0.004"});
  const auto c = config("attritor-400rpm-0.45kg.toml", sets);
  twin::EnsembleOptions eo;
  eo.seeds = 3;
  eo.run.threads = 2;
  auto e = twin::run_ensemble(c, eo);
  ASSERT_TRUE(e.ok()) << e.error();
  ASSERT_EQ(e->seeds, 3);
  EXPECT_EQ(e->ended_by, "seeds");
  EXPECT_FALSE(e->converged);
  ASSERT_EQ(e->dissipated_W.per_seed.size(), 3u);
  double sum = 0;
  int n = 0;
  for (int k = 0; k < 3; ++k) {
    auto one_sets = sets;
    one_sets.push_back("fill.seed=" + std::to_string(c.seed + static_cast<std::uint64_t>(k)));
    twin::RunOptions o;
    o.threads = 1;
    auto r = twin::run(config("attritor-400rpm-0.45kg.toml", one_sets), o);
    ASSERT_TRUE(r.ok()) << r.error();
    const auto& er = e->runs[static_cast<std::size_t>(k)];
    EXPECT_EQ(er.state_hash, r->state_hash) << "seed " << k;
    EXPECT_EQ(er.dissipated_W.mean, r->dissipated_W.mean) << "seed " << k;
    EXPECT_EQ(e->seed_values[static_cast<std::size_t>(k)], c.seed + static_cast<std::uint64_t>(k));
    EXPECT_EQ(e->dissipated_W.per_seed[static_cast<std::size_t>(k)], r->dissipated_W.mean);
    for (const auto& w : r->windows) {
      sum += w.dissipated_W;
      ++n;
    }
  }
  EXPECT_EQ(e->dissipated_W.windows, n);
  EXPECT_NEAR(e->dissipated_W.mean, sum / n, 1e-12 * std::abs(sum / n));
  EXPECT_GT(e->dissipated_W.sem, 0);
  EXPECT_NE(e->runs[0].state_hash, e->runs[1].state_hash);  // other fills

  twin::EnsembleOptions loose = eo;
  loose.seeds = 1;
  loose.target_sem = 10;  // met at once
  auto l = twin::run_ensemble(c, loose);
  ASSERT_TRUE(l.ok()) << l.error();
  EXPECT_TRUE(l->converged);
  EXPECT_EQ(l->ended_by, "target_sem");
  EXPECT_EQ(l->seeds, 2);  // the first batch fills the two threads
  twin::EnsembleOptions tight = loose;
  tight.target_sem = 1e-9;
  tight.max_seeds = 1;
  auto t = twin::run_ensemble(c, tight);
  ASSERT_TRUE(t.ok()) << t.error();
  EXPECT_FALSE(t->converged);
  EXPECT_EQ(t->ended_by, "max_seeds");
  EXPECT_EQ(t->seeds, 1);
  EXPECT_EQ(t->runs[0].state_hash, e->runs[0].state_hash);
}

// The stopping rule asks the target of the larger of the pooled standard error (windows'
// std / sqrt(windows)) and the between-seed one (seed means' std / sqrt(seeds)): windows
// steady within each seed but seeds apart meet 5 % on the pooled error and not on the seeds'.
TEST(TwinEnsemble, StoppingRuleAsksTheBetweenSeedErrorToo) {
  auto seed_run = [](double w) {
    twin::RunResult r;
    for (int k = 0; k < 5; ++k) {
      twin::Window win;
      win.t0_s = 0.1 * k;
      win.t1_s = 0.1 * (k + 1);
      win.dissipated_W = w;
      r.windows.push_back(win);
    }
    r.dissipated_W.mean = w;
    return r;
  };
  twin::EnsembleOptions o;
  o.target_sem = 0.05;
  twin::EnsembleResult apart;
  apart.runs = {seed_run(10), seed_run(12)};
  apart.seeds = 2;
  int wanted = 2;
  EXPECT_FALSE(twin::close_ensemble_batch(apart, o, wanted, 16, 2, false));  // runs on
  EXPECT_EQ(wanted, 4);
  const auto& d = apart.dissipated_W;
  EXPECT_DOUBLE_EQ(d.mean, 11.0);
  // pooled: ten windows, five at 10 and five at 12: std sqrt(10/9), / sqrt(10)
  EXPECT_NEAR(d.sem, std::sqrt(10.0 / 9.0) / std::sqrt(10.0), 1e-12);
  EXPECT_LT(d.relative_sem(), 0.05);
  EXPECT_NEAR(d.seed_sem(), 1.0, 1e-12);  // |12 - 10| / 2 for two seeds
  EXPECT_TRUE(d.quoted_sem_is_seeds());
  EXPECT_DOUBLE_EQ(d.quoted_sem(), d.seed_sem());
  EXPECT_FALSE(apart.converged);

  twin::EnsembleResult close = apart;
  close.runs = {seed_run(10), seed_run(10.4)};
  wanted = 2;
  EXPECT_TRUE(twin::close_ensemble_batch(close, o, wanted, 16, 2, false));
  EXPECT_TRUE(close.converged);
  EXPECT_EQ(close.ended_by, "target_sem");
  EXPECT_NEAR(close.dissipated_W.seed_sem(), 0.2, 1e-12);

  // a batch of four whose first two already meet the target: the ensemble is those two,
  // as a one-thread run adding a seed at a time would have found (the figures do not
  // depend on the threads); one seed alone is never converged while two are possible
  twin::EnsembleResult four;
  four.runs = {seed_run(10), seed_run(10.4), seed_run(30), seed_run(2)};
  four.seed_values = {1, 2, 3, 4};
  four.seeds = 4;
  wanted = 4;
  EXPECT_TRUE(twin::close_ensemble_batch(four, o, wanted, 16, 4, false));
  EXPECT_TRUE(four.converged);
  EXPECT_EQ(four.seeds, 2);
  EXPECT_EQ(four.runs.size(), 2u);
  EXPECT_EQ(four.seed_values.size(), 2u);
  EXPECT_NEAR(four.dissipated_W.mean, 10.2, 1e-12);
  twin::EnsembleResult lone;
  lone.runs = {seed_run(10)};
  lone.seeds = 1;
  wanted = 1;
  EXPECT_FALSE(twin::close_ensemble_batch(lone, o, wanted, 16, 1, false));  // runs on to a second seed
  EXPECT_FALSE(lone.converged);
  EXPECT_EQ(wanted, 2);

  twin::EnsembleResult one;  // one seed has no between-seed spread: the pooled error alone
  one.runs = {seed_run(10)};
  one.seeds = 1;
  EXPECT_EQ(one.dissipated_W.seed_sem(), 0.0);
  wanted = 1;
  EXPECT_TRUE(twin::close_ensemble_batch(one, o, wanted, 1, 1, false));
  EXPECT_TRUE(one.converged);  // windows all equal: sem 0 (at most one seed allowed: max_seeds 1)
}

TEST(TwinCompare, FitsTheBurstAndRunsTheResponsiveTwin) {
  const std::string burst = std::string(MILLTWIN_SOURCE_DIR) + "/data/bursts/almgo-400rpm/almgo_400rpm_t1.00h.csv";
  const auto c = config("attritor-responsive-400rpm.toml",
                        small({"balls.count=30", "run.spinup_s=0.02", "run.window_s=0.01"}));
  twin::CompareOptions o;
  o.run.threads = 2;
  auto r = twin::compare(burst, c, o);
  ASSERT_TRUE(r.ok()) << r.error();
  EXPECT_LT(r->fitted_slope_Nm_per_rpm, 0);  // torque and speed in opposite phase (docs/science.md §5)
  EXPECT_NEAR(r->law.slope_Nm_s_per_rad, r->fitted_slope_Nm_per_rpm * 60 / (2 * 3.14159265358979323846), 1e-12);
  EXPECT_EQ(r->measured_samples, 50);  // the twin's 5 x 10 ms measuring time at 1 ms
  EXPECT_GT(r->measured_power_W.mean, 0);
  // like for like: the twin's T w at the motor against the measured T w; E_d beside it
  EXPECT_DOUBLE_EQ(r->ratio, r->twin_motor_power_W.mean / r->measured_power_W.mean);
  EXPECT_DOUBLE_EQ(r->ratio_dissipated, r->twin_power_W.mean / r->measured_power_W.mean);
  EXPECT_GT(r->twin_motor_power_W.mean, 0);
  EXPECT_GT(r->measured_power_sem_W, 0);
  EXPECT_GT(r->twin_motor_power_sem_W, 0);
  EXPECT_LT(r->measured_power_sem_W, r->measured_power_W.std);  // of the mean, not of a sample
  EXPECT_LE(r->measured_rpm.min, r->measured_rpm.max);
  EXPECT_FALSE(twin::compare(burst, config("attritor-400rpm.toml", {}), o).ok());  // constant drive: refused
}

// impeller.bar_heights_offset_mm shifts every bar (a key for calibration) and is checked.
TEST(TwinConfig, BarHeightsOffsetShiftsEveryBar) {
  const std::string base = "[mill]\nname = \"o\"\n[contact.ball_ball]\nrestitution = 0.6\n[contact.ball_wall]\nrestitution = 0.6\n";
  auto plain = milltwin::twin::parse_config("m.toml", base);
  auto shifted = milltwin::twin::parse_config("m.toml", base, {"impeller.bar_heights_offset_mm=3"});
  ASSERT_TRUE(plain && shifted);
  ASSERT_EQ(plain->bar_heights_m.size(), shifted->bar_heights_m.size());
  for (std::size_t i = 0; i < plain->bar_heights_m.size(); ++i)
    EXPECT_NEAR(shifted->bar_heights_m[i] - plain->bar_heights_m[i], 3e-3, 1e-12);
  EXPECT_NE(plain->settle_fingerprint(), shifted->settle_fingerprint());
  auto off = milltwin::twin::parse_config("m.toml", base, {"impeller.bar_heights_offset_mm=80"});
  ASSERT_FALSE(off);
  EXPECT_NE(off.error().find("impeller.bar_heights_mm"), std::string::npos) << off.error();
}

// The run's JSON has one writer and one reader (twin/result_json.hpp): a result with every
// contact sub-model and plastic work reads back to the same JSON, field for field.
#include "milltwin/twin/result_json.hpp"
TEST(TwinResultJson, WriterAndReaderRoundTrip) {
  using namespace milltwin::twin;
  namespace dem = milltwin::dem;
  RunResult r;
  r.config = "x";
  r.source = "configs/mills/x.toml";
  r.kind = MillKind::attritor;
  r.balls = 514;
  r.contact.coating = "AlMgO";
  r.contact.rolling_model = dem::RollingModel::epsd;
  r.contact.ball_ball.normal_model = dem::NormalModel::thornton;
  r.contact.ball_ball.yield_pressure_Pa = 0.64e9;
  r.contact.ball_ball.coating_hardness_Pa = 1.2e9;  // coated media: the limit from the coating
  r.contact.ball_ball.coating_thickness_m = 22e-6;
  r.contact.ball_wall.cohesion = dem::Cohesion::jkr;
  r.contact.ball_wall.surface_energy_J_m2 = 0.05;
  r.contact.ball_wall.rolling_model = dem::RollingModel::relative;
  Window w;
  w.t0_s = 0.2;
  w.t1_s = 0.3;
  w.dissipated_W = 120.5;
  w.plastic_W = 25.25;
  w.motor_power_W = 121.0;
  w.damper_W = 0.5;
  r.windows = {w, w};
  r.dissipated_W = {120.5, 0.0};
  r.plastic_W = {25.25, 0.0};
  r.plastic_J = 5.05;
  r.state_hash = 0x1234abcdull;
  const std::string text = result_json(r).dump();
  const auto back = run_result_from_json(text);
  ASSERT_TRUE(static_cast<bool>(back)) << back.error();
  EXPECT_EQ(result_json(*back).dump(), text);
  EXPECT_EQ(back->windows[1].plastic_W, 25.25);
  EXPECT_EQ(back->windows[1].motor_power_W, 121.0);
  EXPECT_EQ(back->contact.ball_ball.normal_model, dem::NormalModel::thornton);
  EXPECT_EQ(back->contact.ball_ball.coating_hardness_Pa, 1.2e9);
  EXPECT_NEAR(back->contact.ball_ball.coating_thickness_m, 22e-6, 1e-18);
  EXPECT_NE(text.find("\"coating_hardness_GPa\":1.2,\"coating_thickness_um\":22"), std::string::npos) << text;
  EXPECT_EQ(back->contact.ball_wall.rolling_model, dem::RollingModel::relative);
  // `contact` is contact_json's object (the daemon's twin rows store the same)
  EXPECT_EQ(result_json(r).at("contact"), contact_json(r.contact));
  EXPECT_EQ(contact_json(r.contact).at("ball_wall").at("rolling_model"), "relative");
  EXPECT_EQ(contact_json(r.contact).at("ball_ball").at("rolling_model"), "epsd");
  EXPECT_FALSE(static_cast<bool>(run_result_from_json("{\"config\": 1}")));
}
