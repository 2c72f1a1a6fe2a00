// The LIGGGHTS round trip on a small bed: `milltwin dem export --liggghts` writes the deck of
// a 129-ball attritor, Debian's LIGGGHTS runs it under `mpirun -np 2`, `milltwin dem import`
// reads it back. Checked: the deck runs on two ranks to its end, import's windows are the
// 1 ms series' own averages (recomputed here from the file), the drive power is positive
// and of the twin's size, and what cannot be exported is refused with its reason.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include <algorithm>

#include "milltwin/liggghts/liggghts.hpp"

#include "../common/shell.hpp"
#include "../common/sanitizers.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

const std::string kSrc = MILLTWIN_SOURCE_DIR;
const std::string kMilltwin = std::string(MILLTWIN_BINARY_DIR) + "/bin/milltwin";
const std::string kAttritor = kSrc + "/configs/mills/attritor-400rpm.toml";
// 129 balls, 5 ms spin-up, three windows of 5 ms: 20 ms in all
const std::string kSmall =
    " --set balls.count=129 --set run.spinup_s=0.005 --set run.windows=3 --set run.window_s=0.005";


fs::path fresh_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("milltwin-lig-" + std::to_string(::getpid()) + "-" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

bool have(const std::string& prog) { return testshell::run("command -v " + prog + " >/dev/null 2>&1 && echo yes") == "yes\n"; }

}  // namespace

TEST(LiggghtsExport, RefusesResponsiveImpellerAndMovingVials) {
  const fs::path d = fresh_dir("refuse");
  int st = -1;
  std::string out = testshell::run(kMilltwin + " dem export --liggghts " + (d / "r").string() + " " + kSrc +
                           "/configs/mills/attritor-responsive-400rpm.toml 2>&1",
                       &st);
  EXPECT_EQ(st, 1);
  EXPECT_NE(out.find("attritor-responsive-400rpm.toml: impeller.drive = \"responsive\" cannot be exported"),
            std::string::npos) << out;
  EXPECT_NE(out.find("move/mesh only prescribes"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(d / "r" / "in.milltwin"));
  out = testshell::run(kMilltwin + " dem export --liggghts " + (d / "p").string() + " " + kSrc +
               "/configs/mills/planetary-300rpm.toml 2>&1",
           &st);
  EXPECT_EQ(st, 1);
  EXPECT_NE(out.find("only the attritor exports"), std::string::npos) << out;
  out = testshell::run(kMilltwin + " dem import --liggghts " + (d / "nothing").string() + " 2>&1", &st);
  EXPECT_EQ(st, 1);
  EXPECT_NE(out.find("milltwin-export.json: not found"), std::string::npos) << out;
  fs::remove_all(d);
}

TEST(LiggghtsExport, RoundTripUnderMpiOnTwoRanks) {
  MILLTWIN_SKIP_UNDER_SANITIZERS("the twin beside a LIGGGHTS run, 4 min under ASan");
  if (!have("liggghts") || !have("mpirun")) {
    std::fprintf(stderr,
                 "\n*** SKIPPED: the LIGGGHTS round trip needs Debian's liggghts and openmpi-bin "
                 "(scripts/deps.sh installs them) ***\n\n");
    GTEST_SKIP() << "liggghts or mpirun not installed";
  }
  const fs::path d = fresh_dir("trip");
  const std::string env = "XDG_CACHE_HOME=" + (d / "cache").string() + " ";
  int st = -1;
  std::string out = testshell::run(env + kMilltwin + " dem export --liggghts " + (d / "deck").string() + " " + kAttritor + kSmall +
                           " --stl-sides 8 --stl-rings 1 2>&1",
                       &st);
  ASSERT_EQ(st, 0) << out;
  for (const char* f : {"in.milltwin", "bed.data", "impeller.stl", "milltwin-export.json"})
    EXPECT_TRUE(fs::exists(d / "deck" / f)) << f;
  // as root, OpenMPI wants both of these; yielding keeps two ranks usable on a busy machine
  const std::string mpi_env = "OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_mpi_yield_when_idle=1 ";
  out = testshell::run("cd " + (d / "deck").string() + " && " + mpi_env +
               "mpirun -np 2 --oversubscribe liggghts -in in.milltwin > liggghts.out 2>&1; echo rc=$?; tail -5 liggghts.out");
  ASSERT_NE(out.find("rc=0"), std::string::npos) << out;
  out = testshell::run(kMilltwin + " dem import --liggghts " + (d / "deck").string() + " --json", &st);
  ASSERT_EQ(st, 0) << out;
  const json j = json::parse(out);
  EXPECT_EQ(j["engine"], "liggghts");
  EXPECT_EQ(j["ranks"], 2);
  EXPECT_EQ(j["balls"], 129);
  EXPECT_NEAR(j["sim_time_s"].get<double>(), 0.020, 1e-12);
  ASSERT_EQ(j["windows"].size(), 3u);
  EXPECT_TRUE(j["dissipated_W"]["mean"].is_null());
  EXPECT_TRUE(j["not_available"].contains("events"));

  // import's windows against the series file read here: mean of the 1 ms samples
  std::ifstream sf(d / "deck" / "series_1ms.txt");
  std::vector<std::pair<long, double>> rows;
  for (std::string line; std::getline(sf, line);) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ls(line);
    long step = 0;
    double p = 0;
    ls >> step >> p;
    rows.emplace_back(step, p);
  }
  ASSERT_EQ(rows.size(), 20u);  // one per ms, spin-up included
  double overall = 0;
  for (int w = 0; w < 3; ++w) {
    double m = 0;
    for (int k = 0; k < 5; ++k) m += rows[static_cast<std::size_t>(5 + 5 * w + k)].second;
    m /= 5;
    overall += m / 3;
    EXPECT_NEAR(j["windows"][static_cast<std::size_t>(w)]["drive_power_W"].get<double>(), m, 1e-9 * std::abs(m) + 1e-12);
  }
  EXPECT_NEAR(j["drive_power_W"]["mean"].get<double>(), overall, 1e-9 * std::abs(overall));

  // the impeller does work on the balls, of the size the twin finds on the same state (a
  // 15 ms measurement of a small, chaotic bed: same order, not within a tight error)
  const json ours = json::parse(testshell::run(env + kMilltwin + " dem run " + kAttritor + kSmall +
                                   " --set contact.rolling_model=relative --json 2>/dev/null"));
  const double p_lig = j["drive_power_W"]["mean"].get<double>(), p_ours = ours["drive_power_W"]["mean"].get<double>();
  EXPECT_GT(p_lig, 0);
  EXPECT_GT(p_ours, 0);
  EXPECT_LT(p_lig / p_ours, 10.0) << "LIGGGHTS " << p_lig << " W, milltwin " << p_ours << " W";
  EXPECT_GT(p_lig / p_ours, 0.1) << "LIGGGHTS " << p_lig << " W, milltwin " << p_ours << " W";
  fs::remove_all(d);
}

// Each pair's rolling form goes to LIGGGHTS's counterpart: the twin's epsd as LIGGGHTS's epsd
// with the rolling dashpot's ratio, which LIGGGHTS runs; --liggghts-rolling epsd2 forces
// the other spring (no dashpot); a thornton twin is refused, naming the pair.
static int count_of(const std::string& text, const std::string& what) {
  int n = 0;
  for (auto p = text.find(what); p != std::string::npos; p = text.find(what, p + 1)) ++n;
  return n;
}
static std::string read_text(const fs::path& p) {
  std::ifstream f(p);
  std::ostringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

TEST(LiggghtsExport, EachPairsRollingFormGoesToItsLiggghtsCounterpart) {
  const fs::path d = fresh_dir("forms");
  const std::string env = "XDG_CACHE_HOME=" + (d / "cache").string() + " ";
  const std::string epsd = kSmall + " --set contact.rolling_model=epsd --set contact.ball_wall.rolling_damping_ratio=0.45";
  int st = -1;
  std::string out = testshell::run(env + kMilltwin + " dem export --liggghts " + (d / "epsd").string() + " " + kAttritor +
                                       epsd + " --stl-sides 8 --stl-rings 1 2>&1",
                                   &st);
  ASSERT_EQ(st, 0) << out;
  EXPECT_EQ(out.find("note:"), std::string::npos) << out;  // the same law in both engines: nothing to note
  const std::string deck = read_text(d / "epsd" / "in.milltwin");
  EXPECT_EQ(count_of(deck, "rolling_friction epsd\n"), 1) << deck;       // pair_style, no trailing keyword
  EXPECT_EQ(count_of(deck, "rolling_friction epsd "), 4) << deck;         // the four walls
  EXPECT_EQ(count_of(deck, "rolling_friction cdt"), 0) << deck;
  // eta_r per type pair: ball-ball 0.3 (the default), ball-wall 0.45
  EXPECT_NE(deck.find("coefficientRollingViscousDamping peratomtypepair 2 0.29999999999999999 0.45000000000000001 "
                      "0.45000000000000001 0.45000000000000001\n"),
            std::string::npos)
      << deck;
  const json meta = json::parse(read_text(d / "epsd" / "milltwin-export.json"));
  EXPECT_EQ(meta["liggghts_rolling"]["ball_ball"], "epsd");
  EXPECT_EQ(meta["liggghts_rolling"]["ball_wall"], "epsd");

  out = testshell::run(env + kMilltwin + " dem export --liggghts " + (d / "epsd2").string() + " " + kAttritor + epsd +
                           " --liggghts-rolling epsd2 --stl-sides 8 --stl-rings 1 2>&1",
                       &st);
  ASSERT_EQ(st, 0) << out;
  EXPECT_NE(out.find("note: contact.ball_ball: LIGGGHTS runs rolling friction epsd2, which is not this twin's \"epsd\""),
            std::string::npos)
      << out;
  const std::string deck2 = read_text(d / "epsd2" / "in.milltwin");
  EXPECT_EQ(count_of(deck2, "rolling_friction epsd2"), 5) << deck2;
  EXPECT_EQ(deck2.find("coefficientRollingViscousDamping"), std::string::npos) << deck2;

  // the twin's default pair with an epsd wall pair: cdt between balls, epsd on the walls
  out = testshell::run(env + kMilltwin + " dem export --liggghts " + (d / "mixed").string() + " " + kAttritor + kSmall +
                           " --set contact.rolling_model=relative --set contact.ball_wall.rolling_model=epsd"
                           " --stl-sides 8 --stl-rings 1 2>&1",
                       &st);
  ASSERT_EQ(st, 0) << out;
  const std::string deck3 = read_text(d / "mixed" / "in.milltwin");
  EXPECT_NE(deck3.find("pair_style gran model hertz tangential history rolling_friction cdt\n"), std::string::npos) << deck3;
  EXPECT_EQ(count_of(deck3, "rolling_friction epsd "), 4) << deck3;

  out = testshell::run(env + kMilltwin + " dem export --liggghts " + (d / "th").string() + " " + kAttritor + kSmall +
                           " --set contact.ball_wall.normal_model=thornton --set contact.ball_wall.yield_pressure_GPa=1.07 2>&1",
                       &st);
  EXPECT_EQ(st, 1);
  EXPECT_NE(out.find("contact.ball_wall runs normal_model = \"thornton\""), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(d / "th" / "in.milltwin"));

  // LIGGGHTS itself takes the epsd deck (its properties complete) and runs it to the end
  if (have("liggghts") && have("mpirun")) {
    const std::string mpi_env = "OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_mpi_yield_when_idle=1 ";
    out = testshell::run("cd " + (d / "epsd").string() + " && " + mpi_env +
                         "mpirun -np 1 liggghts -in in.milltwin > liggghts.out 2>&1; echo rc=$?; tail -5 liggghts.out");
    ASSERT_NE(out.find("rc=0"), std::string::npos) << out;
    out = testshell::run(kMilltwin + " dem import --liggghts " + (d / "epsd").string() + " --json", &st);
    ASSERT_EQ(st, 0) << out;
    EXPECT_GT(json::parse(out)["drive_power_W"]["mean"].get<double>(), 0);
  }
  fs::remove_all(d);
}

// The impeller's STL against its capsules (closed form): every vertex lies on some capsule's
// surface (distance to its segment = its radius), the facet count is what the resolution
// gives, and the data file carries the state's balls exactly.
TEST(LiggghtsExport, StlVerticesLieOnTheCapsulesAndTheStateIsExact) {
  auto c = milltwin::twin::load_config(kAttritor);
  ASSERT_TRUE(c) << c.error();
  milltwin::twin::SettledState st;
  st.fingerprint = c->settle_fingerprint();
  st.balls = {{{0.01, 0.02, 0.03}, {0.1, 0, 0}, {0, 0, 5}, 0.00475},
              {{-0.0123456789012345, 0.0, 0.01}, {0, 0, 0}, {0, 0, 0}, 0.00475}};
  const fs::path d = fresh_dir("stl");
  milltwin::liggghts::ExportOptions o;
  o.stl_sides = 16;
  o.stl_cap_rings = 3;
  auto r = milltwin::liggghts::export_deck(*c, st, d.string(), o);
  ASSERT_TRUE(r) << r.error();
  // 5 capsules x (2 x rings + 1 bands) x sides x 2, less one triangle per side at each pole
  EXPECT_EQ(r->stl_triangles, 5 * ((2 * 3 + 1) * 16 * 2 - 2 * 16));
  const auto bodies = milltwin::twin::mill_bodies(*c);
  const auto& caps = bodies.at(1).primitives;
  const double lid = c->vial_height_m;
  auto dist_to_segment = [](milltwin::dem::Vec3 p, milltwin::dem::Vec3 a, milltwin::dem::Vec3 b) {
    const auto ab = b - a;
    double t = milltwin::dem::dot(p - a, ab) / milltwin::dem::dot(ab, ab);
    t = std::clamp(t, 0.0, 1.0);
    return milltwin::dem::norm(p - (a + ab * t));
  };
  std::ifstream stl(d / "impeller.stl");
  int vertices = 0;
  for (std::string w; stl >> w;) {
    if (w != "vertex") continue;
    milltwin::dem::Vec3 p;
    stl >> p.x >> p.y >> p.z;
    ++vertices;
    double best = 1e9;
    for (const auto& k : caps) {
      auto a = k.point_m, b = k.point_b_m;
      a.z = std::min(a.z, lid);  // the shaft ends at the lid in the deck
      b.z = std::min(b.z, lid);
      best = std::min(best, std::abs(dist_to_segment(p, a, b) - k.radius_m));
    }
    EXPECT_LT(best, 1e-12) << "vertex " << p.x << " " << p.y << " " << p.z;
  }
  EXPECT_EQ(vertices, 3 * r->stl_triangles);
  std::ifstream data(d / "bed.data");
  std::string text((std::istreambuf_iterator<char>(data)), {});
  EXPECT_NE(text.find("2 atoms"), std::string::npos);
  EXPECT_NE(text.find("2 1 0.0094999999999999998 7800 -0.012345678901234501 0 0.01"), std::string::npos) << text;
  EXPECT_NE(text.find("1 0.10000000000000001 0 0 0 0 5"), std::string::npos) << text;
  fs::remove_all(d);
}
