// Rolling-ball calibration: tracks made by the model at known friction with camera-like
// noise are recovered within their stated uncertainty; bad files and tracks no friction
// fits are refused by name; the command as a user runs it.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <random>
#include <cmath>
#include <cstdlib>
#include <optional>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "milltwin/calibrate/calibrate.hpp"
#include "milltwin/twin/twin.hpp"
#include "../common/sanitizers.hpp"

namespace fs = std::filesystem;
using namespace milltwin;

namespace {

const std::string kMilltwin = std::string(MILLTWIN_BINARY_DIR) + "/bin/milltwin";
const fs::path kSource(MILLTWIN_SOURCE_DIR);

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

class Calibrate : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() / ("milltwin-calibrate-" + std::to_string(::getpid()) + "-" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path write(const std::string& name, const std::string& text) {
    std::ofstream(dir_ / name, std::ios::binary) << text;
    return dir_ / name;
  }
  // A small experiment file: a 9.5 mm ball in a 51.4 mm vial, released level with the axis.
  fs::path experiment(const std::string& track_file, const std::string& extra = "") {
    return write("exp.toml", "[vial]\ndiameter_mm = 51.4\nlength_mm = 100\n[ball]\ndiameter_mm = 9.5\n"
                             "[release]\nangle_deg = 90\n[track]\nfile = \"" + track_file +
                                 "\"\nframe_rate_fps = 30\nheight_noise_mm = 0.5\n[model]\ntime_step_s = 2e-5\n" + extra);
  }
  struct Outcome {
    int status = -1;
    std::string out, err;
  };
  Outcome run(const std::string& args) {
    const std::string cmd = "cd " + dir_.string() + " && " + kMilltwin + " " + args + " >stdout 2>stderr </dev/null";
    const int rc = std::system(cmd.c_str());
    return {WIFEXITED(rc) ? WEXITSTATUS(rc) : -1, slurp(dir_ / "stdout"), slurp(dir_ / "stderr")};
  }
  fs::path dir_;
};

// The model at reduced cost (a 20 µs step: heights within 0.06 mm of a 2 µs step's, far
// below the 0.5 mm noise; data and fit use the same model).
calibrate::RollingBallExperiment small_experiment() {
  calibrate::RollingBallExperiment e;
  e.vial_radius_m = 0.0257;
  e.ball_radius_m = 4.75e-3;
  e.time_step_s = 2e-5;
  e.max_evaluations = 90;
  e.starts = 2;
  e.ball_wall = {0.5, 0.3, 0.03};  // starting point
  return e;
}

// Whole fits are minutes under ASan: they run in the Release build (tests/common/sanitizers.hpp);
// the sanitizers still see every fitting path through the shorter cases.
TEST_F(Calibrate, ThreeKnownFrictionPairsAreRecoveredWithinTheirUncertainty) {
  MILLTWIN_SKIP_UNDER_SANITIZERS("three whole fits, 3 min under ASan");
  struct Pair {
    double mu_s, mu_r;
    std::uint64_t seed;
  };
  for (const Pair p : {Pair{0.30, 0.05, 1}, Pair{0.20, 0.02, 2}, Pair{0.45, 0.035, 3}}) {
    calibrate::RollingBallExperiment e = small_experiment();
    auto truth = calibrate::predict_rocking(e, {0.5, p.mu_s, p.mu_r}, 1000);
    ASSERT_TRUE(truth);
    std::size_t peaks = 0;  // the peaks a camera tells from rest (above the noise)
    while (peaks < truth->peak_height_mm.size() && truth->peak_height_mm[peaks] >= 0.5) ++peaks;
    auto track = calibrate::synthesize_track(e, {0.5, p.mu_s, p.mu_r}, peaks, 0.5, p.seed);
    ASSERT_TRUE(track);
    e.track = *track;
    auto fit = calibrate::fit_rolling_ball(e);
    ASSERT_TRUE(fit) << fit.error();
    SCOPED_TRACE("mu_s " + std::to_string(p.mu_s) + " mu_r " + std::to_string(p.mu_r) + ": " + std::to_string(peaks) +
                 " peaks, fitted " + std::to_string(fit->static_friction.value) + " +- " +
                 std::to_string(fit->static_friction.sigma) + ", " + std::to_string(fit->rolling_friction.value) +
                 " +- " + std::to_string(fit->rolling_friction.sigma));
    std::printf("mu_s %.3f mu_r %.3f (%zu peaks): fitted %.4f +- %.4f, %.4f +- %.4f, correlation %.2f, RMS %.3f mm, %d "
                "evaluations, %.1f s\n",
                p.mu_s, p.mu_r, peaks, fit->static_friction.value, fit->static_friction.sigma, fit->rolling_friction.value,
                fit->rolling_friction.sigma, fit->correlation, fit->residual_rms_mm, fit->evaluations, fit->wall_s);
    EXPECT_TRUE(fit->fits) << fit->verdict;
    // within two standard uncertainties (a 95 % interval: one would miss a third of the time)
    EXPECT_LE(std::abs(fit->static_friction.value - p.mu_s), 2 * fit->static_friction.sigma);
    EXPECT_LE(std::abs(fit->rolling_friction.value - p.mu_r), 2 * fit->rolling_friction.sigma);
    // and the uncertainty is useful at this noise
    EXPECT_LT(fit->static_friction.sigma, 0.2 * p.mu_s);
    EXPECT_LT(fit->rolling_friction.sigma, 0.2 * p.mu_r);
    EXPECT_GT(fit->static_friction.sigma, 0.0);
    EXPECT_LE(fit->residual_rms_mm, 1.0);
    EXPECT_GT(fit->evaluations, 10);
  }
}

TEST_F(Calibrate, ModelPeaksFallAndStayBelowTheRelease) {
  calibrate::RollingBallExperiment e = small_experiment();
  auto p = calibrate::predict_rocking(e, {0.5, 0.3, 0.05}, 100);
  ASSERT_TRUE(p);
  ASSERT_GE(p->peak_height_mm.size(), 5u);
  EXPECT_LT(p->peak_height_mm[0], (e.vial_radius_m - e.ball_radius_m) * 1e3);
  for (std::size_t i = 1; i < p->peak_height_mm.size(); ++i) EXPECT_LT(p->peak_height_mm[i], p->peak_height_mm[i - 1]);
  // more rolling friction: every peak lower
  auto q = calibrate::predict_rocking(e, {0.5, 0.3, 0.07}, 100);
  ASSERT_TRUE(q);
  for (std::size_t i = 0; i < q->peak_height_mm.size(); ++i) EXPECT_LT(q->peak_height_mm[i], p->peak_height_mm[i]);
}

TEST_F(Calibrate, OnePointTrackIsRefused) {
  write("one.csv", "t_s,height_mm\n0.18,12.9\n");
  auto e = calibrate::load_rolling_ball(experiment("one.csv").string());
  ASSERT_TRUE(e) << e.error();
  auto fit = calibrate::fit_rolling_ball(*e);
  ASSERT_FALSE(fit);
  EXPECT_NE(fit.error().find("one.csv:2:"), std::string::npos) << fit.error();
  EXPECT_NE(fit.error().find("at least 3"), std::string::npos) << fit.error();
  const auto r = run("calibrate rolling-ball exp.toml --svg fit.svg");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("1 peak"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "fit.svg"));
}

TEST_F(Calibrate, RisingPeaksAreNoFit) {
  write("rising.csv", "t_s,height_mm,frame\n0.17,4.0,5\n0.37,6.5,11\n0.54,9.0,16\n0.74,11.5,22\n0.90,14.0,27\n");
  experiment("rising.csv", "[fit]\nmax_evaluations = 40\nstarts = 1\n");
  const auto r = run("calibrate rolling-ball exp.toml --svg fit.svg --json");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("no friction"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("rise at "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("rising.csv:3"), std::string::npos) << r.err;
  EXPECT_TRUE(r.out.empty());
  EXPECT_FALSE(fs::exists(dir_ / "fit.svg"));
}

TEST_F(Calibrate, BadExperimentFilesNameFileLineAndKey) {
  write("t.csv", "t_s,height_mm\n0.18,12.9\n0.37,8.1\n0.55,5.7\n");
  auto bad = write("bad.toml", "[vial]\ndiameter_mm = -3\nlength_mm = 100\ncolour = \"red\"\n[ball]\ndiameter_mm = 9.5\n"
                               "material = \"wood\"\n[release]\nangle_deg = 90\n[track]\nfile = \"t.csv\"\n");
  auto e = calibrate::load_rolling_ball(bad.string());
  ASSERT_FALSE(e);
  EXPECT_NE(e.error().find("bad.toml:2: vial.diameter_mm must be in"), std::string::npos) << e.error();
  EXPECT_NE(e.error().find("bad.toml:4: vial.colour is an unknown key"), std::string::npos) << e.error();
  EXPECT_NE(e.error().find("bad.toml:7: ball.material must be one of"), std::string::npos) << e.error();
  // the release given twice, the track missing
  write("twice.toml", "[vial]\ndiameter_mm = 51.4\n[ball]\ndiameter_mm = 9.5\n[release]\nangle_deg = 90\nheight_mm = 10\n"
                      "[track]\nfile = \"t.csv\"\n");
  auto twice = calibrate::load_rolling_ball((dir_ / "twice.toml").string());
  ASSERT_FALSE(twice);
  EXPECT_NE(twice.error().find("twice.toml:7: release.height_mm conflicts"), std::string::npos) << twice.error();
  auto missing = calibrate::load_rolling_ball(experiment("nope.csv").string());
  ASSERT_FALSE(missing);
  EXPECT_NE(missing.error().find("nope.csv:0: cannot open"), std::string::npos) << missing.error();
  // a broken track row
  write("broken.csv", "time_ms;height_mm\n180;12.9\n370;8,1\n");
  auto broken = calibrate::load_rolling_ball(experiment("broken.csv").string());
  ASSERT_FALSE(broken);
  EXPECT_NE(broken.error().find("broken.csv:3: not a number in the height column"), std::string::npos) << broken.error();
  write("back.csv", "t_s,height_mm\n0.4,12.9\n0.3,8.1\n");
  auto back = calibrate::load_rolling_ball(experiment("back.csv").string());
  ASSERT_FALSE(back);
  EXPECT_NE(back.error().find("back.csv:3: time must increase"), std::string::npos) << back.error();
  // the command: exit 1, nothing written
  const auto r = run("calibrate rolling-ball bad.toml --svg fit.svg --toml frag.toml");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("bad.toml:2: vial.diameter_mm"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "fit.svg"));
  EXPECT_FALSE(fs::exists(dir_ / "frag.toml"));
}

// The ball on the vial is read with the mill files' ball-wall keys and sub-models
// (milltwin::contact); the earlier contact.* names still read, not both at once.
TEST_F(Calibrate, RollingBallFilesTakeTheMillFilesContactKeys) {
  write("t.csv", "t_s,height_mm\n0.18,12.9\n0.37,8.1\n0.55,5.7\n");
  auto e = calibrate::load_rolling_ball(
      experiment("t.csv", "[contact.ball_wall]\nrestitution = 0.6\nstatic_friction = 0.2\nrolling_friction = 0.01\n"
                          "normal_model = \"thornton\"\nyield_pressure_GPa = 1.07\n")
          .string());
  ASSERT_TRUE(e) << e.error();
  EXPECT_DOUBLE_EQ(e->ball_wall.restitution, 0.6);
  EXPECT_DOUBLE_EQ(e->ball_wall.static_friction, 0.2);
  EXPECT_DOUBLE_EQ(e->ball_wall.rolling_friction, 0.01);
  EXPECT_EQ(e->ball_wall.normal_model, milltwin::dem::NormalModel::thornton);
  EXPECT_DOUBLE_EQ(e->ball_wall.yield_pressure_Pa, 1.07e9);
  auto legacy = calibrate::load_rolling_ball(experiment("t.csv", "[contact]\nstatic_friction = 0.2\n").string());
  ASSERT_TRUE(legacy) << legacy.error();
  EXPECT_DOUBLE_EQ(legacy->ball_wall.static_friction, 0.2);
  auto both = calibrate::load_rolling_ball(
      experiment("t.csv", "[contact]\nstatic_friction = 0.2\n[contact.ball_wall]\nstatic_friction = 0.3\n").string());
  ASSERT_FALSE(both);
  EXPECT_NE(both.error().find("contact.static_friction and contact.ball_wall.static_friction are the same coefficient"),
            std::string::npos)
      << both.error();
  auto stray = calibrate::load_rolling_ball(
      experiment("t.csv", "[contact.ball_wall]\nyield_pressure_GPa = 1.07\n").string());  // hertz takes no p_y
  ASSERT_FALSE(stray);
  EXPECT_NE(stray.error().find("contact.ball_wall.yield_pressure_GPa"), std::string::npos) << stray.error();
}

TEST_F(Calibrate, TrackReaderAutodetectsLikeTheBurstReader) {
  write("ms.csv", "\xEF\xBB\xBF\"frame\";\"t_ms\";\"height_mm\"\r\n5;180;12.9\r\n11;370;8.1\r\n\r\n16;550;5.7");
  auto t = calibrate::read_track((dir_ / "ms.csv").string());
  ASSERT_TRUE(t) << t.error();
  ASSERT_EQ(t->t_s.size(), 3u);
  EXPECT_DOUBLE_EQ(t->t_s[1], 0.37);
  EXPECT_DOUBLE_EQ(t->height_mm[2], 5.7);
  EXPECT_EQ(t->line[2], 5u);
  write("nohead.csv", "t_s,x\n0.1,2\n");
  auto n = calibrate::read_track((dir_ / "nohead.csv").string());
  ASSERT_FALSE(n);
  EXPECT_NE(n.error().find("nohead.csv:1: missing required height column"), std::string::npos) << n.error();
}

// The shipped example (a track generated at 0.30 / 0.05): recovered within its reported
// uncertainty, the SVG and the fragment written.
TEST_F(Calibrate, ShippedAlMgOExampleIsRecovered) {
  MILLTWIN_SKIP_UNDER_SANITIZERS("a whole fit");
  const auto exp = (kSource / "configs/calibration/rolling-ball-almgo.toml").string();
  const auto r = run("calibrate rolling-ball " + exp + " --json --svg fit.svg --toml frag.toml");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  for (const char* k : {"fitted", "correlation", "residual_rms_mm", "evaluations", "wall_s"}) EXPECT_TRUE(j.contains(k)) << k;
  const double ms = j["fitted"]["static_friction"]["value"], ss = j["fitted"]["static_friction"]["sigma"];
  const double mr = j["fitted"]["rolling_friction"]["value"], sr = j["fitted"]["rolling_friction"]["sigma"];
  EXPECT_LE(std::abs(ms - 0.30), ss);
  EXPECT_LE(std::abs(mr - 0.05), sr);
  // the pair as fitted: the file's sub-models with the fitted coefficients
  EXPECT_DOUBLE_EQ(j["contact"]["ball_wall"]["static_friction"].get<double>(), ms);
  EXPECT_DOUBLE_EQ(j["contact"]["ball_wall"]["rolling_friction"].get<double>(), mr);
  EXPECT_EQ(j["contact"]["ball_wall"]["normal_model"], "hertz");
  EXPECT_LT(ss, 0.2 * 0.30);
  EXPECT_LT(sr, 0.2 * 0.05);
  EXPECT_FALSE(j.contains("restitution"));
  EXPECT_NE(slurp(dir_ / "fit.svg").find("<svg"), std::string::npos);
  EXPECT_NE(slurp(dir_ / "frag.toml").find("contact.ball_wall.static_friction = "), std::string::npos);
}

// Without --svg (or --toml) nothing is written: the working directory stays as it was.
TEST_F(Calibrate, NoFileIsWrittenUnaskedIntoTheWorkingDirectory) {
  MILLTWIN_SKIP_UNDER_SANITIZERS("a whole fit");
  const auto exp = (kSource / "configs/calibration/rolling-ball-almgo.toml").string();
  const auto r = run("calibrate rolling-ball " + exp);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("contact.ball_wall.static_friction = "), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("wrote"), std::string::npos) << r.out;
  std::vector<std::string> files;  // the test's own stdout and stderr only
  for (const auto& e : fs::directory_iterator(dir_)) files.push_back(e.path().filename().string());
  std::sort(files.begin(), files.end());
  EXPECT_EQ(files, (std::vector<std::string>{"stderr", "stdout"}));
}

}  // namespace

namespace {

const std::string kResponsive = (kSource / "configs/mills/attritor-responsive-400rpm.toml").string();
const std::string kLightBurst = (kSource / "data/bursts/calibration/twin-load-0.45kg/twin_load0.45kg.csv").string();
const std::string kFullBurst = (kSource / "data/bursts/calibration/twin-load-1.80kg/twin_load1.80kg.csv").string();

// The bundled synthetic 1.80 kg burst was made by the twin at impeller.inertia_kg_m2 =
// 1.2e-4 (another fill seed) under the rolling form then shipped, `own`
// (data/bursts/calibration/README.md): the quick fit of that one key, under the same form,
// recovers it within two sigma.
// (The full load: the 0.45 kg bed lies below the lowest arm, so a short fit of it says
// little about the inertia.)
TEST_F(Calibrate, DriveQuickRecoversTheKnownInertia) {
  MILLTWIN_SKIP_UNDER_SANITIZERS("a whole fit");
  const auto r = run("calibrate drive " + kFullBurst + " --config " + kResponsive +
                     " --fit impeller.inertia_kg_m2=4e-5:2.4e-4 --set contact.rolling_model=own --quick --json --out cal.toml"
                     " --svg d.svg --toml frag.toml --threads 2");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  const double v = j["fitted"]["impeller.inertia_kg_m2"]["value"];
  ASSERT_TRUE(j["fitted"]["impeller.inertia_kg_m2"]["sigma"].is_number()) << r.out;
  const double s = j["fitted"]["impeller.inertia_kg_m2"]["sigma"];
  std::printf("quick drive fit: inertia %.4g +- %.3g kg m2 (true 1.2e-4), chi2 %.3g, %d evaluations, %.1f s\n", v, s,
              j["chi2"].get<double>(), j["evaluations"].get<int>(), j["wall_s"].get<double>());
  EXPECT_GT(s, 0.0);
  EXPECT_LE(std::abs(v - 1.2e-4), 2 * s);
  EXPECT_LT(s, 1.2e-4);  // it says something
  EXPECT_EQ(j["bursts"].size(), 1u);
  EXPECT_DOUBLE_EQ(j["bursts"][0]["load_kg"].get<double>(), 1.8);  // from the batch.toml beside the burst
  EXPECT_EQ(j["seeds"].get<int>(), 2);                               // --quick's ensemble per evaluation
  EXPECT_EQ(j["contact"]["ball_ball"]["rolling_model"], "own");       // the fitted twin's contacts, its --set included
  EXPECT_EQ(j["contact"]["ball_wall"]["restitution"], 0.6);
  // the burst's law, trimmed of the saturated intervals, is near the generator's -0.2 N m/rpm,
  // 86.3 N m (the plain fit gives -0.45; the trimmed -0.225: a full bed jams often enough that
  // some saturated intervals survive the trimming)
  EXPECT_NEAR(j["bursts"][0]["law"]["slope_Nm_per_rpm"].get<double>(), -0.2, 0.04);
  const double zero_torque_rpm = -j["bursts"][0]["law"]["intercept_Nm"].get<double>() /
                                j["bursts"][0]["law"]["slope_Nm_per_rpm"].get<double>();
  EXPECT_NEAR(zero_torque_rpm, 431.5, 1.0);  // 86.3 / 0.2
  EXPECT_FALSE(j["no_load_subtracted"].get<bool>());
  const std::string cal = slurp(dir_ / "cal.toml");
  EXPECT_NE(cal.find("inertia_kg_m2 = "), std::string::npos);
  EXPECT_NE(slurp(dir_ / "d.svg").find("<svg"), std::string::npos);
  EXPECT_EQ(slurp(dir_ / "frag.toml").rfind("impeller.inertia_kg_m2 = ", 0), 0u) << slurp(dir_ / "frag.toml");
}

TEST_F(Calibrate, DriveRefusesBadKeysAndLoadsByName) {
  auto r = run("calibrate drive " + kLightBurst + " --config " + kResponsive + " --fit impeller.no_such_key=1:2 --quick");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("--set impeller.no_such_key"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("unknown key"), std::string::npos) << r.err;
  r = run("calibrate drive " + kLightBurst + " --config " + kResponsive + " --fit impeller.inertia=1:2 --quick");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("must be a string"), std::string::npos) << r.err;
  r = run("calibrate drive " + kLightBurst + " --config " + kResponsive + " --fit impeller.inertia_kg_m2=2e-4:1e-4");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("LO < HI"), std::string::npos) << r.err;
  write("b.csv", slurp(kLightBurst));  // no batch.toml beside it, no --load-kg
  r = run("calibrate drive b.csv --config " + kResponsive + " --fit impeller.inertia_kg_m2=1e-4:2e-4");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("b.csv: no ball load"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "drive-fit.svg"));
}

}  // namespace

namespace {

// --max-wall: the search stops after the first evaluation and reports it, without sigmas.
TEST_F(Calibrate, DriveMaxWallReportsTheBestPointSoFar) {
  const auto r = run("calibrate drive " + kLightBurst + " --config " + kResponsive +
                     " --fit impeller.inertia_kg_m2=4e-5:2.4e-4 --quick --max-wall 0.5 --json --threads 2");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_TRUE(j["stopped_by_max_wall"].get<bool>());
  EXPECT_EQ(j["evaluations"].get<int>(), 1);
  EXPECT_TRUE(j["fitted"]["impeller.inertia_kg_m2"]["sigma"].is_null());
  EXPECT_DOUBLE_EQ(j["fitted"]["impeller.inertia_kg_m2"]["value"].get<double>(), 1.4e-4);  // the start: mid-range
}

}  // namespace

namespace {

// Any numeric key of the mill file can be fitted: here the bars' common height offset (a key
// that changes the settled bed, so each evaluation settles its own). One evaluation
// (--max-wall), its value the range's middle, written into the calibrated file. (Both bounds are
// checked first: -3 mm would put the lowest bar below the shaft, a refusal naming the key.)
TEST_F(Calibrate, DriveFitsAnyNumericKeyOfTheMillFile) {
  const auto bad = run("calibrate drive " + kLightBurst + " --config " + kResponsive +
                       " --fit impeller.bar_heights_offset_mm=-3:3 --quick --json --out off.toml");
  EXPECT_EQ(bad.status, 1);
  EXPECT_NE(bad.err.find("impeller.bar_heights_mm: every bar must lie on the shaft"), std::string::npos) << bad.err;
  EXPECT_FALSE(fs::exists(dir_ / "off.toml"));
  MILLTWIN_SKIP_UNDER_SANITIZERS("the evaluation after the refusal, 3 min under ASan");
  const auto r = run("calibrate drive " + kLightBurst + " --config " + kResponsive +
                     " --fit impeller.bar_heights_offset_mm=0:2 --quick --seeds 1 --max-wall 0.5 --json --out off.toml --threads 2");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["evaluations"].get<int>(), 1);
  EXPECT_DOUBLE_EQ(j["fitted"]["impeller.bar_heights_offset_mm"]["value"].get<double>(), 1.0);
  // the one evaluation's twin figures are reported (finite; --max-wall 0.5 cuts that evaluation short)
  EXPECT_TRUE(std::isfinite(j["bursts"][0]["power_mean_W"]["twin"].get<double>()));
  EXPECT_NE(slurp(dir_ / "off.toml").find("bar_heights_offset_mm = 1"), std::string::npos) << slurp(dir_ / "off.toml");
}

}  // namespace

namespace {

// The figures of a drive fit's JSON: everything but the wall time and the queue's tally
// (what ran where, not what came out).
nlohmann::json drive_figures(nlohmann::json j) {
  j.erase("wall_s");
  j.erase("queue");
  return j;
}

// A short fit (one seed, one optimiser evaluation and the two uncertainty probes: three
// evaluations, stopped by count, not by wall time) with its twins run in this process and
// then as run-queue jobs (`milltwin dem run ... --json --series` processes, the local
// executor, named by the mill file's own [runqueue] table): the same figures, sigma
// included, bit for bit. The second queued fit runs nothing: every job's result comes from
// the cache, and the command says so.
TEST_F(Calibrate, DriveEvaluationOnTheLocalQueueEqualsInProcessAndIsCached) {
  MILLTWIN_SKIP_UNDER_SANITIZERS("three short fits, minutes under ASan");
  // settled states and job results: this test's own (the environment restored after)
  struct Restore {
    std::optional<std::string> old;
    ~Restore() { old ? ::setenv("XDG_CACHE_HOME", old->c_str(), 1) : ::unsetenv("XDG_CACHE_HOME"); }
  } restore{std::getenv("XDG_CACHE_HOME") ? std::optional<std::string>(std::getenv("XDG_CACHE_HOME")) : std::nullopt};
  ::setenv("XDG_CACHE_HOME", (dir_ / "cache").c_str(), 1);
  const std::string fit = " --fit impeller.inertia_kg_m2=4e-5:2.4e-4 --quick --seeds 1 --max-evaluations 1 --json --threads 2";
  const auto here = run("calibrate drive " + kLightBurst + " --config " + kResponsive + fit);
  ASSERT_EQ(here.status, 0) << here.err;
  const auto in_process = nlohmann::json::parse(here.out);
  EXPECT_FALSE(in_process.contains("queue"));
  EXPECT_EQ(in_process["evaluations"].get<int>(), 3);
  EXPECT_TRUE(in_process["fitted"]["impeller.inertia_kg_m2"]["sigma"].is_number());
  // the mill file with a [runqueue] table: that alone sends the twins to the queue
  write("mill.toml", slurp(kResponsive) + "\n[runqueue]\nexecutor = \"local\"\nlocal_jobs = 2\n");
  const auto queued = run("calibrate drive " + kLightBurst + " --config mill.toml" + fit);
  ASSERT_EQ(queued.status, 0) << queued.err;
  const auto local = nlohmann::json::parse(queued.out);
  EXPECT_EQ(drive_figures(in_process), drive_figures(local));
  EXPECT_EQ(local["queue"]["executor"], "local");
  EXPECT_EQ(local["queue"]["jobs"].get<int>(), 3);  // one burst x one seed x three evaluations
  EXPECT_EQ(local["queue"]["submissions"].get<int>(), 3);
  EXPECT_EQ(local["queue"]["from_cache"].get<int>(), 0);
  const auto again = run("calibrate drive " + kLightBurst + " --config mill.toml" + fit);
  ASSERT_EQ(again.status, 0) << again.err;
  const auto cached = nlohmann::json::parse(again.out);
  EXPECT_EQ(drive_figures(in_process), drive_figures(cached));
  EXPECT_EQ(cached["queue"]["from_cache"].get<int>(), 3);
  EXPECT_NE(again.err.find("3 from the result cache (a re-run: nothing ran)"), std::string::npos) << again.err;
}

// [runqueue] keys where the calibrations read their files: checked with the config reader's
// FILE:LINE: key messages; the calibrations that never run queued twins refuse the table.
TEST_F(Calibrate, RunqueueTablesAreCheckedOrRefusedByName) {
  write("mill.toml", slurp(kResponsive) + "\n[runqueue]\nexecutor = \"local\"\nmax_retries = -1\n");
  const std::string mill = slurp(dir_ / "mill.toml");
  const int line = static_cast<int>(std::count(mill.begin(), mill.end(), '\n'));  // the last line
  auto r = run("calibrate drive " + kLightBurst + " --config mill.toml --fit impeller.inertia_kg_m2=4e-5:2.4e-4 --quick");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("mill.toml:" + std::to_string(line) + ": runqueue.max_retries"), std::string::npos) << r.err;
  // --executor beside a file without a table: flags alone; a bad work_dir is named
  r = run("calibrate drive " + kLightBurst + " --config " + kResponsive +
          " --fit impeller.inertia_kg_m2=4e-5:2.4e-4 --quick --executor slurm");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("runqueue.work_dir (--work-dir) is required"), std::string::npos) << r.err;
  const fs::path hopper_exp = kSource / "configs/calibration/hopper-zirconia-synthetic.toml";
  std::string text = slurp(hopper_exp);
  // the hopper file relative to the copy's folder
  const std::string rel = "hopper = \"../hopper/zirconia-reduced.toml\"";
  ASSERT_NE(text.find(rel), std::string::npos);
  text.replace(text.find(rel), rel.size(), "hopper = \"" + (kSource / "configs/hopper/zirconia-reduced.toml").string() + "\"");
  write("hopper.toml", "[runqueue]\nexecutor = \"local\"\n" + text);
  r = run("calibrate hopper hopper.toml -q");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("hopper.toml:1: runqueue is not read by calibrate hopper"), std::string::npos) << r.err;
  const fs::path track = write("track.csv", "t_s,height_mm\n0.2,10\n0.5,8\n0.8,6\n");
  write("exp.toml", slurp(experiment(track.string())) + "[runqueue]\nexecutor = \"local\"\n");
  r = run("calibrate rolling-ball exp.toml -q");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("runqueue is not read by calibrate rolling-ball"), std::string::npos) << r.err;
}

}  // namespace

namespace {

// ---------------------------------------------------------------------------------------
// The dynamic twin offline: `calibrate drive --track KEY` over bursts the twin itself made
// with a known, slowly rising coefficient gives that trajectory back within its sigmas.

// A small twin: 129 balls (the 0.45 kg bed's count; 30 barely reach the lowest arm, and the
// power of 60 depends on the bed's seed more than on the friction), short settling and
// spin-up, a 2 us step (data and fit alike); about 0.7 s of CPU per twin of 0.1 s measured.
const std::vector<std::string> kSmallTwin = {"balls.count=129", "run.spinup_s=0.05", "fill.height_mm=100",
                                             "fill.settle_min_s=0.05", "run.time_step_s=2e-6",
                                             "contact.rolling_model=own"};  // the form described below
// EDEM's rolling torque on each ball's own spin brakes the balls the impeller drags along:
// the bed's drive power rises steeply with the ball-ball rolling friction (60 balls, fill.seed
// 1, 0.1 s: 24 W at 0.02, 188 W at 0.1, 339 W at 0.2, 525 W at 0.3; measured for this test).
// Between neighbouring values one trajectory's jams scatter its mean power by +-30-50 %, so
// the trajectory spans a range wide against that: a coating that grips more and more
// (synthetic: wider than the source's table, docs/science.md §3).
constexpr const char* kTrackKey = "contact.ball_ball.rolling_friction";
constexpr double kTrackLo = 0.02, kTrackHi = 0.35;
// the known trajectory: value = a + b * milling time (h)
constexpr double kTrackA = 0.0, kTrackB = 0.12;
const std::vector<double> kTrackTimes_h = {0.5, 1.25, 2.0};
constexpr double kTrackData_s = 0.1;       // each burst: 0.1 s of the twin on each of three other beds
constexpr double kTrackMeasuring_s = 0.1;  // each fit evaluation: 0.1 s per seed, seeds 1 and 2

// A burst made by the twin: the responsive attritor at `sets`, its 1 ms motor speed and
// torque with drive-like Gaussian noise (0.5 rpm, 0.05 N m) and power = T w, as
// tools/gen_twin_bursts.cpp writes them; one stretch of measuring_s per fill seed in `beds`,
// end to end. (A real 10 s burst spans many arrangements of the bed, which the fit's
// standard errors assume; one 0.2 s stretch of one bed is that bed's, biased by its jams.)
void write_twin_burst(const fs::path& path, std::vector<std::string> sets, double measuring_s, std::uint64_t noise_seed,
                      const std::vector<int>& beds = {5}) {
  std::mt19937_64 rng(noise_seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  std::ofstream out(path);
  out << "t_s,rpm,torque_Nm,power_W\n";
  std::size_t row = 0;
  for (const int bed : beds) {
    auto with_bed = sets;
    with_bed.push_back("fill.seed=" + std::to_string(bed));
    auto c = twin::load_config(kResponsive, with_bed);
    ASSERT_TRUE(c) << c.error();
    twin::RunOptions o;
    o.measuring_s = measuring_s;
    o.threads = 1;
    auto r = twin::run(*c, o);
    ASSERT_TRUE(r) << r.error();
    const auto body = static_cast<std::size_t>(r->driven_body);
    for (std::size_t k = 0; k < r->series.size(); ++k, ++row) {
      const auto& smp = r->series[k];
      const double rpm = smp.speed_rad_s[body] * 60.0 / (2 * M_PI) + 0.5 * n01(rng);
      const double torque = smp.torque_Nm[body] + 0.05 * n01(rng);
      char line[128];
      std::snprintf(line, sizeof line, "%.3f,%.4f,%.5f,%.4f\n", static_cast<double>(row) * 1e-3, rpm, torque,
                    torque * rpm * 2 * M_PI / 60.0);
      out << line;
    }
  }
}

std::string track_sets_flags() {
  std::string s;
  for (const auto& kv : kSmallTwin) s += " --set " + kv;
  return s;
}

TEST_F(Calibrate, DriveTrackRecoversARisingCoefficientFromBurstsTheTwinMade) {
  MILLTWIN_SKIP_UNDER_SANITIZERS("a fit per burst");
  const auto t0 = std::chrono::steady_clock::now();
  std::string files;
  for (std::size_t i = 0; i < kTrackTimes_h.size(); ++i) {
    const double truth = kTrackA + kTrackB * kTrackTimes_h[i];
    char name[64];
    std::snprintf(name, sizeof name, "twin_track_t%gh.csv", kTrackTimes_h[i]);
    auto sets = kSmallTwin;
    char kv[96];
    std::snprintf(kv, sizeof kv, "%s=%.17g", kTrackKey, truth);
    sets.push_back(kv);
    // three beds the fit's twin never fills (its seeds are 1 and 2): the fit sees their statistics only
    write_twin_burst(dir_ / name, sets, kTrackData_s, 100 + i, {5, 6, 7});
    files.push_back(' ');
    files.append(name);
  }
  const double gen_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  char range[64];
  std::snprintf(range, sizeof range, "=%g:%g", kTrackLo, kTrackHi);
  // the first fit starts at Al-MgO's table value (docs/science.md §3), each next where the last ended
  const auto r = run("calibrate drive --track " + std::string(kTrackKey) + range + " --start 0.05" + files + " --config " +
                     kResponsive + track_sets_flags() + " --load-kg 1.8 --measuring " + std::to_string(kTrackMeasuring_s) +
                     " --seeds 2 --max-evaluations 5 --threads 1 --json --svg track.svg -q");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j["bursts"].size(), kTrackTimes_h.size()) << r.out;
  EXPECT_EQ(j["key"], kTrackKey);
  std::printf("track recovery (%s; generation %.1f s, fits %.1f s wall):\n", kTrackKey, gen_s, j["wall_s"].get<double>());
  for (std::size_t i = 0; i < kTrackTimes_h.size(); ++i) {
    const auto& b = j["bursts"][i];
    const double truth = kTrackA + kTrackB * kTrackTimes_h[i];
    EXPECT_DOUBLE_EQ(b["milling_time_h"].get<double>(), kTrackTimes_h[i]);  // from the file name
    ASSERT_TRUE(b["identifiable"].get<bool>()) << b.dump();
    ASSERT_TRUE(b["on_bound"].is_boolean()) << b.dump();
    const double v = b["value"], s = b["sigma"];
    std::printf("  t = %.2f h: true %.4f, fitted %.4f ± %.4f (chi2 %.3g, start %.4f, %d evaluations)\n", kTrackTimes_h[i],
                truth, v, s, b["chi2"].get<double>(), b["start"].get<double>(), b["evaluations"].get<int>());
    EXPECT_LE(std::abs(v - truth), 3 * s) << b.dump();
    EXPECT_LT(s, 0.5 * (kTrackHi - kTrackLo));  // it says something
    if (i == 0) {  // --start
      EXPECT_DOUBLE_EQ(b["start"].get<double>(), 0.05);
    } else {  // warm-started from the burst before
      EXPECT_DOUBLE_EQ(b["start"].get<double>(), j["bursts"][i - 1]["value"].get<double>());
    }
  }
  const auto& tr = j["trend"];
  ASSERT_TRUE(tr["valid"].get<bool>()) << tr.dump();
  std::printf("  trend: %.4f ± %.4f per h (true %.4f)\n", tr["slope_per_h"].get<double>(), tr["slope_stderr"].get<double>(),
              kTrackB);
  EXPECT_LE(std::abs(tr["slope_per_h"].get<double>() - kTrackB), 3 * tr["slope_stderr"].get<double>()) << tr.dump();
  const std::string svg = slurp(dir_ / "track.svg");
  EXPECT_NE(svg.find("<svg"), std::string::npos);
  EXPECT_NE(svg.find(kTrackKey), std::string::npos);
  EXPECT_NE(svg.find("per h"), std::string::npos);
}

// A key the twin's drive figures do not depend on (the powder's mass enters only the
// per-gram figures, not the DEM): every evaluation gives the same chi2, and the command says
// "not identifiable" instead of a value; the table says it too.
TEST_F(Calibrate, DriveTrackSaysWhenTheBurstDoesNotIdentifyTheKey) {
  MILLTWIN_SKIP_UNDER_SANITIZERS("a fit");
  auto sets = kSmallTwin;
  write_twin_burst(dir_ / "flat_t1h.csv", sets, 0.03, 7);
  const std::string common = " flat_t1h.csv --config " + kResponsive + track_sets_flags() +
                             " --load-kg 1.8 --measuring 0.03 --seeds 1 --max-evaluations 2 --threads 1 -q";
  auto r = run("calibrate drive --track powder.mass_g=10:100" + common + " --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j["bursts"].size(), 1u);
  EXPECT_FALSE(j["bursts"][0]["identifiable"].get<bool>()) << r.out;
  EXPECT_TRUE(j["bursts"][0]["value"].is_null());
  EXPECT_NE(j["bursts"][0]["why"].get<std::string>().find("powder.mass_g"), std::string::npos) << r.out;
  EXPECT_FALSE(j["trend"]["valid"].get<bool>());
  r = run("calibrate drive --track powder.mass_g=10:100" + common);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("not identifiable"), std::string::npos) << r.out;
}

TEST_F(Calibrate, DriveTrackRefusesMixedOrMiscountedFlagsByName) {
  auto r = run("calibrate drive " + kLightBurst + " --config " + kResponsive);
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("give --fit KEY"), std::string::npos) << r.err;
  r = run("calibrate drive " + kLightBurst + " --config " + kResponsive +
          " --fit impeller.inertia_kg_m2=4e-5:2.4e-4 --track impeller.inertia_kg_m2=4e-5:2.4e-4");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("one of the two"), std::string::npos) << r.err;
  r = run("calibrate drive " + kLightBurst + " " + kFullBurst + " --config " + kResponsive +
          " --track impeller.inertia_kg_m2=4e-5:2.4e-4 --milling-time 1");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("--milling-time once per burst"), std::string::npos) << r.err;
  r = run("calibrate drive " + kLightBurst + " --config " + kResponsive + " --track impeller.no_such_key=1:2");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("impeller.no_such_key"), std::string::npos) << r.err;
  r = run("calibrate drive " + kLightBurst + " --config " + kResponsive + " --track impeller.inertia_kg_m2=4e-5:2.4e-4 --out x.toml");
  EXPECT_EQ(r.status, 1);
  EXPECT_FALSE(fs::exists(dir_ / "x.toml"));
}

}  // namespace

namespace {

// calibrate hopper --json records the contacts of the fitted hopper: its file, the
// experiment's overrides and the fitted coefficients (a tiny hopper, two evaluations).
TEST_F(Calibrate, HopperJsonRecordsTheFittedContacts) {
  MILLTWIN_SKIP_UNDER_SANITIZERS("a short hopper fit, ~12 s here");
  write("tiny.toml", "name = \"tiny\"\nhopper = \"" + (kSource / "configs/hopper/zirconia-reduced.toml").string() +
                         "\"\n[fit]\nthreads = 2\nmax_evaluations = 2\nset = [\"beads.count=400\", "
                         "\"hopper.cylinder_diameter_mm=0.7\", \"run.settle_s=0.01\", \"run.duration_s=0.02\", "
                         "\"run.jam_time_s=0.01\", \"contact.particle_wall.rolling_model=epsd\"]\n"
                         "[[measurement]]\nfrequency_Hz = 120\namplitude_mm = 0.31\nfrequency2_Hz = 130\n"
                         "amplitude2_mm = 0.093\nrate_per_s = 8000\nrate_std_per_s = 800\n");
  const auto r = run("calibrate hopper tiny.toml --json -q");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  ASSERT_TRUE(j["contact"].is_object()) << r.out;
  for (const auto& c : j["coefficients"]) {
    const std::string key = c["key"];  // pair.coefficient
    const auto dot = key.find('.');
    EXPECT_DOUBLE_EQ(j["contact"][key.substr(0, dot)][key.substr(dot + 1)].get<double>(), c["value"].get<double>()) << key;
  }
  EXPECT_EQ(j["contact"]["particle_wall"]["rolling_model"], "epsd");  // the experiment's override
  EXPECT_EQ(j["contact"]["particle_particle"]["rolling_model"], "own");
  EXPECT_EQ(j["contact"]["particle_particle"]["cohesion"], "jkr");  // the file's own (the shipped regime)
  EXPECT_EQ(j["contact"]["particle_wall"]["surface_energy_J_m2"], 1e-2);
}

}  // namespace
