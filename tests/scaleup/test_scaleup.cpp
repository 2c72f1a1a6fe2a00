// Scale-up by the milling dose against hand-computed doses, times and errors,
// and `milltwin scaleup` on experiment files.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <sstream>

#include "milltwin/scaleup/dose_models.hpp"
#include "milltwin/scaleup/scaleup.hpp"

using namespace milltwin::scaleup;
namespace fs = std::filesystem;

TEST(ScaleUp, DoseAndTimeByHand) {
  // Reference: 10 ± 1 W for 2 ± 0.2 h on 50 g: D = 0.4 W·h/g, relative error sqrt(0.1² + 0.1²).
  Mill ref{"ref", {10, 1}, 50, std::nullopt};
  Mill target{"tgt", {20, 2}, 30, std::nullopt};
  const auto r = scale_up(ref, {2, 0.2}, {target});
  EXPECT_DOUBLE_EQ(r.dose_Wh_per_g.value, 0.4);
  EXPECT_NEAR(r.dose_Wh_per_g.sigma, 0.4 * std::sqrt(0.02), 1e-15);
  ASSERT_EQ(r.predictions.size(), 1u);
  // t = 0.4 · 30 / 20 = 0.6 h; relative error sqrt(0.02 + 0.01).
  EXPECT_DOUBLE_EQ(r.predictions[0].time_h.value, 0.6);
  EXPECT_NEAR(r.predictions[0].time_h.sigma, 0.6 * std::sqrt(0.03), 1e-15);
  EXPECT_FALSE(r.predictions[0].time_coating_h.has_value());
}

TEST(ScaleUp, SameMillPredictsItsOwnTime) {
  Mill m{"attritor", {123.4, 5}, 50, std::nullopt};
  const auto r = scale_up(m, {1.8, 0.1}, {m});
  EXPECT_NEAR(r.predictions[0].time_h.value, 1.8, 1e-12);
}

TEST(ScaleUp, CoatedMassAndCoatingDose) {
  // A vial area of 86 ball surfaces: the factor is 514 + 86 = 600 "balls' worth" of coating.
  const double d = 9.5e-3;
  Coating c{{0.007, 0.005}, 514, d, 86 * std::numbers::pi * d * d};
  const auto mc = coated_mass_g(c);
  EXPECT_NEAR(mc.value, 4.2, 1e-12);
  EXPECT_NEAR(mc.sigma, 3.0, 1e-12);
  Mill ref{"ref", {10, 0}, 50, c};
  Coating c2{{0.010, 0.009}, 20, d, 0};  // no coated vial area: 20 balls' coating only
  Mill tgt{"tgt", {5, 0}, 5, c2};
  const auto r = scale_up(ref, {2, 0}, {tgt});
  ASSERT_TRUE(r.dose_coating_Wh_per_g);
  EXPECT_NEAR(r.dose_coating_Wh_per_g->value, 20.0 / 4.2, 1e-12);
  EXPECT_NEAR(r.dose_coating_Wh_per_g->sigma, 20.0 / 4.2 * (3.0 / 4.2), 1e-12);
  ASSERT_TRUE(r.predictions[0].time_coating_h);
  // t* = D* · m_c,target / E = (20/4.2) · 0.2 / 5
  EXPECT_NEAR(r.predictions[0].time_coating_h->value, 20.0 / 4.2 * 0.2 / 5, 1e-12);
  const double rel = std::hypot(3.0 / 4.2, 0.009 / 0.010);
  EXPECT_NEAR(r.predictions[0].time_coating_h->sigma, 20.0 / 4.2 * 0.2 / 5 * rel, 1e-12);
}

TEST(ScaleUp, RejectsNonPositiveInputs) {
  EXPECT_THROW(milling_dose_Wh_per_g({0, 0}, {1, 0}, {1, 0}), std::invalid_argument);
  EXPECT_THROW(milling_time_h({1, 0}, {-1, 0}, {1, 0}), std::invalid_argument);
  EXPECT_THROW(coated_mass_g(Coating{{0.01, 0}, 0, 0.01, 0}), std::invalid_argument);
}

namespace {
std::string slurp(const fs::path& p) {
  std::ifstream f(p);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}
}  // namespace

TEST(ScaleUpCli, ExperimentFilesGiveTheHandComputedTable) {
  const fs::path dir = fs::temp_directory_path() / ("milltwin-scaleup-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  std::ofstream(dir / "ref.toml") << "[experiment]\nname = \"ref\"\npowder_mass_g = 50\ntime_h = 2\ntime_error_h = 0.2\n"
                                     "[twin]\ndissipated_W = 10\ndissipated_std_W = 1\n";
  std::ofstream(dir / "tgt.toml") << "[experiment]\nname = \"tgt\"\npowder_mass_g = 30\ntime_h = 0.7\n"
                                     "[twin]\ndissipated_W = 20\ndissipated_std_W = 2\n";
  std::ofstream(dir / "bad.toml") << "[experiment]\npowder_mass_g = 30\n[twin]\ndisipated_W = 20\n";
  const std::string bin = std::string(MILLTWIN_BINARY_DIR) + "/bin/milltwin";
  const fs::path out = dir / "out.json", err = dir / "err.txt";
  int rc = std::system((bin + " scaleup --json --reference " + (dir / "ref.toml").string() + " " +
                        (dir / "tgt.toml").string() + " >" + out.string() + " 2>" + err.string()).c_str());
  ASSERT_EQ(WEXITSTATUS(rc), 0) << slurp(err);
  const auto j = nlohmann::json::parse(slurp(out));
  EXPECT_DOUBLE_EQ(j["dose_Wh_per_g"]["value"].get<double>(), 0.4);
  EXPECT_DOUBLE_EQ(j["targets"][0]["predicted_time_h"]["value"].get<double>(), 0.6);
  EXPECT_NEAR(j["targets"][0]["predicted_time_h"]["sigma"].get<double>(), 0.6 * std::sqrt(0.03), 1e-12);
  EXPECT_DOUBLE_EQ(j["targets"][0]["measured_time_h"]["value"].get<double>(), 0.7);
  rc = std::system((bin + " scaleup --reference " + (dir / "ref.toml").string() + " " + (dir / "bad.toml").string() +
                    " >" + out.string() + " 2>" + err.string()).c_str());
  EXPECT_EQ(WEXITSTATUS(rc), 1);
  // milltwin::config's one style, FILE:LINE: key what; every problem of the file at once
  EXPECT_NE(slurp(err).find("bad.toml:4: twin.disipated_W is an unknown key"), std::string::npos) << slurp(err);
  EXPECT_NE(slurp(err).find("bad.toml: [twin] needs exactly one of"), std::string::npos) << slurp(err);
  fs::remove_all(dir);
}

// E_d from the twins themselves: one experiment runs its mill file (twin.config, with
// overrides), one reads a `milltwin dem run --json` result (twin.result); a folder of
// experiments gives the cross-mill table (--cross). Short twin runs (45 ms simulated).
TEST(ScaleUpCli, ExperimentsTakeTheirDissipationFromTheTwins) {
  const fs::path dir = fs::temp_directory_path() / ("milltwin-scaleup-twin-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir / "exp");
  const std::string src = MILLTWIN_SOURCE_DIR, bin = std::string(MILLTWIN_BINARY_DIR) + "/bin/milltwin";
  const std::string sets = "--set run.spinup_s=0.02 --set run.window_s=0.005";
  const fs::path shaker_json = dir / "shaker.json", err = dir / "err.txt";
  setenv("XDG_CACHE_HOME", (dir / "cache").c_str(), 1);  // settled states go here
  int rc = std::system((bin + " dem run " + src + "/configs/mills/shaker-1054rpm.toml " + sets + " --json >" +
                        shaker_json.string() + " 2>" + err.string()).c_str());
  ASSERT_EQ(WEXITSTATUS(rc), 0) << slurp(err);
  const auto shaker = nlohmann::json::parse(slurp(shaker_json));
  const fs::path planetary_json = dir / "planetary.json";
  rc = std::system((bin + " dem run " + src + "/configs/mills/planetary-300rpm.toml " + sets + " --json >" +
                    planetary_json.string() + " 2>" + err.string()).c_str());
  ASSERT_EQ(WEXITSTATUS(rc), 0) << slurp(err);
  const auto planetary = nlohmann::json::parse(slurp(planetary_json));

  // the reference runs its twin (mill file relative to the experiment file)
  std::ofstream(dir / "exp" / "a-planetary.toml")
      << "[experiment]\nname = \"planetary\"\ntime_h = 1.7\ntime_error_h = 0.8\n"  // powder mass: the mill file's 30 g
      << "[twin]\nconfig = \"" << fs::relative(src + "/configs/mills/planetary-300rpm.toml", dir / "exp").string()
      << "\"\nset = [\"run.spinup_s=0.02\", \"run.window_s=0.005\"]\ntarget_sem = 0\n"  // one seed, as dem run
      << "[coating]\nper_ball_g = 0.019\nper_ball_error_g = 0.011\nball_diameter_mm = 9.5\n";
  std::ofstream(dir / "exp" / "b-shaker.toml")
      << "[experiment]\nname = \"shaker\"\npowder_mass_g = 5\ntime_h = 0.4\ntime_error_h = 0.1\n"
      << "[twin]\nresult = \"../shaker.json\"\n"
      << "[coating]\nper_ball_g = 0.010\nper_ball_error_g = 0.009\nball_diameter_mm = 9.5\ncoated_vial_area_mm2 = 5822\n";
  const fs::path out = dir / "out.json";
  rc = std::system((bin + " scaleup --json --reference " + (dir / "exp" / "a-planetary.toml").string() + " " +
                    (dir / "exp").string() + " >" + out.string() + " 2>" + err.string()).c_str());
  ASSERT_EQ(WEXITSTATUS(rc), 0) << slurp(err);
  const auto j = nlohmann::json::parse(slurp(out));
  // the twin run by scaleup gives what `dem run` gave for the same file and overrides (deterministic)
  const double e_ref = planetary["dissipated_W"]["mean"].get<double>();
  EXPECT_DOUBLE_EQ(j["reference"]["dissipated_W"]["value"].get<double>(), e_ref);
  EXPECT_DOUBLE_EQ(j["reference"]["powder_mass_g"].get<double>(), 30.0);
  EXPECT_DOUBLE_EQ(j["dose_Wh_per_g"]["value"].get<double>(), e_ref * 1.7 / 30);
  ASSERT_EQ(j["targets"].size(), 1u);  // the folder, less the reference itself
  const double e_shaker = shaker["dissipated_W"]["mean"].get<double>();
  EXPECT_DOUBLE_EQ(j["targets"][0]["dissipated_W"]["value"].get<double>(), e_shaker);
  EXPECT_NEAR(j["targets"][0]["predicted_time_h"]["value"].get<double>(), e_ref * 1.7 / 30 * 5 / e_shaker, 1e-12);
  EXPECT_TRUE(j["dose_coating_Wh_per_g"].is_object());  // balls and coated area from the twin

  // the cross table: every experiment as the reference in turn; its own column is its measured time
  rc = std::system((bin + " scaleup --cross --json " + (dir / "exp").string() + " >" + out.string() + " 2>" +
                    err.string()).c_str());
  ASSERT_EQ(WEXITSTATUS(rc), 0) << slurp(err);
  const auto x = nlohmann::json::parse(slurp(out));
  ASSERT_EQ(x["references"].size(), 2u);
  EXPECT_NEAR(x["references"][0]["predictions"][0]["predicted_time_h"]["value"].get<double>(), 1.7, 1e-12);
  EXPECT_NEAR(x["references"][1]["predictions"][1]["predicted_time_h"]["value"].get<double>(), 0.4, 1e-12);
  EXPECT_NEAR(x["references"][1]["predictions"][0]["predicted_time_h"]["value"].get<double>(),
              e_shaker * 0.4 / 5 * 30 / e_ref, 1e-12);
  rc = std::system((bin + " scaleup --cross " + (dir / "exp").string() + " >" + out.string() + " 2>" + err.string()).c_str());
  ASSERT_EQ(WEXITSTATUS(rc), 0) << slurp(err);
  EXPECT_NE(slurp(out).find("predicted time, h, by the milling dose D_m"), std::string::npos) << slurp(out);

  // errors name the file and the key
  std::ofstream(dir / "bad.toml") << "[experiment]\ntime_h = 1\n[twin]\nconfig = \"nowhere.toml\"\n";
  rc = std::system((bin + " scaleup --reference " + (dir / "bad.toml").string() + " >" + out.string() + " 2>" +
                    err.string()).c_str());
  EXPECT_EQ(WEXITSTATUS(rc), 1);
  EXPECT_NE(slurp(err).find("bad.toml: twin.config: "), std::string::npos) << slurp(err);
  std::ofstream(dir / "two.toml") << "[experiment]\ntime_h = 1\npowder_mass_g = 1\n[twin]\ndissipated_W = 1\nresult = \"x.json\"\n";
  rc = std::system((bin + " scaleup --reference " + (dir / "two.toml").string() + " >" + out.string() + " 2>" +
                    err.string()).c_str());
  EXPECT_EQ(WEXITSTATUS(rc), 1);
  EXPECT_NE(slurp(err).find("[twin] needs exactly one of"), std::string::npos) << slurp(err);
  fs::remove_all(dir);
}

// An ensemble's result (twin.result with an `ensemble` object) gives its mean and its
// quoted standard error: the between-seed one where it is the larger (quoted_sem_is
// "seeds"), and says so (dissipated_sigma_is "seed_sem"); the pooled one otherwise.
TEST(ScaleUpCli, EnsembleResultsGiveTheirQuotedStandardError) {
  const fs::path dir = fs::temp_directory_path() / ("milltwin-scaleup-sem-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string bin = std::string(MILLTWIN_BINARY_DIR) + "/bin/milltwin";
  auto result = [&](const std::string& name, const char* is, double quoted) {
    std::ofstream(dir / name) << R"({"balls": 14, "powder_mass_g": 5, "dissipated_W": {"mean": 20, "std": 3},
      "screened_W": {"mean": 20, "std": 3}, "ensemble": {"seeds": 4, "converged": false,
      "dissipated_W": {"mean": 20, "sem": 0.5, "quoted_sem": )" << quoted << R"(, "quoted_sem_is": ")" << is
                              << R"("}, "screened_W": {"mean": 20, "sem": 0.5, "quoted_sem": 0.5, "quoted_sem_is": "windows"}}})";
  };
  result("seeds.json", "seeds", 2.0);
  result("windows.json", "windows", 0.5);
  for (const char* n : {"seeds", "windows"})
    std::ofstream(dir / (std::string(n) + ".toml"))
        << "[experiment]\nname = \"" << n << "\"\ntime_h = 1\n[twin]\nresult = \"" << n << ".json\"\n";
  const fs::path out = dir / "out.json", err = dir / "err.txt";
  const int rc = std::system(
      (bin + " scaleup --cross --json " + dir.string() + " >" + out.string() + " 2>" + err.string()).c_str());
  ASSERT_EQ(WEXITSTATUS(rc), 0) << slurp(err);
  const auto j = nlohmann::json::parse(slurp(out));
  ASSERT_EQ(j["experiments"].size(), 2u);
  EXPECT_EQ(j["experiments"][0]["dissipated_sigma_is"], "seed_sem");  // seeds.toml, sorted first
  EXPECT_DOUBLE_EQ(j["experiments"][0]["dissipated_W"]["sigma"].get<double>(), 2.0);
  EXPECT_NE(j["experiments"][0]["dissipated_from"].get<std::string>().find("seed_sem, NOT converged"),
            std::string::npos)
      << j["experiments"][0]["dissipated_from"];
  EXPECT_EQ(j["experiments"][1]["dissipated_sigma_is"], "sem");
  EXPECT_DOUBLE_EQ(j["experiments"][1]["dissipated_W"]["sigma"].get<double>(), 0.5);
  // the one experiment predicts the other's time with both errors: 1 h × sqrt(0.1² + 0.025²)
  EXPECT_NEAR(j["references"][0]["predictions"][1]["predicted_time_h"]["sigma"].get<double>(),
              std::hypot(0.1, 0.025), 1e-12);
  fs::remove_all(dir);
}

// ---------------------------------------------------------------------------
// Recipes in steps (docs/scaleup.md "Recipes in steps")
// ---------------------------------------------------------------------------

namespace {
// Reference: 10 ± 1 W for 1 ± 0.1 h, then 30 ± 3 W for 2 ± 0.2 h, on 50 g.
Mill two_step_reference() {
  Mill m{"ref", {30, 3}, 50, std::nullopt};
  m.steps = {{"slow", {10, 1}, Uncertain{1, 0.1}}, {"fast", {30, 3}, Uncertain{2, 0.2}}};
  return m;
}
}  // namespace

TEST(ScaleUpRecipe, TheDoseIsTheSumOverTheStepsAndTheLargerShareDominates) {
  const auto d = recipe_dose(two_step_reference().steps, {50, 0});
  // sum E t = 10·1 + 30·2 = 70 W·h; D = 70 / 50
  EXPECT_DOUBLE_EQ(d.dose_Wh_per_g.value, (10.0 * 1 + 30.0 * 2) / 50);
  // each E t with relative error sqrt(0.1² + 0.1²); the two in quadrature
  const double s1 = 10 * std::sqrt(0.02), s2 = 60 * std::sqrt(0.02);
  EXPECT_NEAR(d.dose_Wh_per_g.sigma, std::hypot(s1, s2) / 50, 1e-15);
  ASSERT_EQ(d.share.size(), 2u);
  EXPECT_DOUBLE_EQ(d.share[0], 10.0 / 70);
  EXPECT_DOUBLE_EQ(d.share[1], 60.0 / 70);
  EXPECT_EQ(d.dominant, 1u);
  // As the reference of a one-mill target: t = D m / E, as for a one-mill reference.
  Mill target{"tgt", {20, 2}, 30, std::nullopt};
  const auto r = scale_up(two_step_reference(), {3, 0}, {target});
  ASSERT_TRUE(r.reference_recipe);
  EXPECT_EQ(r.reference_recipe->dominant, 1u);
  EXPECT_DOUBLE_EQ(r.dose_Wh_per_g.value, 1.4);
  EXPECT_NEAR(r.predictions[0].time_h.value, 1.4 * 30 / 20, 1e-15);
  const double rel = std::hypot(d.dose_Wh_per_g.sigma / 1.4, 0.1);
  EXPECT_NEAR(r.predictions[0].time_h.sigma, 2.1 * rel, 1e-15);
  EXPECT_FALSE(r.predictions[0].recipe);
}

TEST(ScaleUpRecipe, ATwoStepTargetGetsTheSecondMillsTimeItsTotalAndTheDominantStep) {
  // Target: 30 g, 1 ± 0.1 h at 20 ± 2 W, then at 50 ± 5 W for the time predicted.
  Mill target{"tgt", {50, 5}, 30, std::nullopt};
  target.steps = {{"pre-milling", {20, 2}, Uncertain{1, 0.1}}, {"finish", {50, 5}, std::nullopt}};
  const auto r = scale_up(two_step_reference(), {3, 0}, {target});
  const Uncertain D = r.dose_Wh_per_g;  // 1.4 W·h/g: 42 W·h for 30 g
  ASSERT_TRUE(r.predictions[0].recipe);
  const auto& rec = *r.predictions[0].recipe;
  // the first step delivers 20 W·h of the 42; the second mill the other 22 at 50 W
  const double t2 = (D.value * 30 - 20.0 * 1) / 50;
  EXPECT_DOUBLE_EQ(t2, 0.44);
  EXPECT_DOUBLE_EQ(r.predictions[0].time_h.value, t2);
  EXPECT_DOUBLE_EQ(rec.last_step_time_h.value, t2);
  EXPECT_DOUBLE_EQ(rec.total_time_h.value, 1 + t2);
  // first order: dt2/dt1 = -E1/E2, dt2/dE1 = -t1/E2, dt2/dD = m/E2, dt2/dE2 = -t2/E2
  const double by_t1 = 20.0 / 50 * 0.1, by_e1 = 1.0 / 50 * 2, by_d = 30.0 / 50 * D.sigma, by_e2 = t2 / 50 * 5;
  EXPECT_NEAR(rec.last_step_time_h.sigma, std::sqrt(by_t1 * by_t1 + by_e1 * by_e1 + by_d * by_d + by_e2 * by_e2), 1e-15);
  // the total: d(t1 + t2)/dt1 = 1 - E1/E2
  const double total_by_t1 = (1 - 20.0 / 50) * 0.1;
  EXPECT_NEAR(rec.total_time_h.sigma,
              std::sqrt(total_by_t1 * total_by_t1 + by_e1 * by_e1 + by_d * by_d + by_e2 * by_e2), 1e-15);
  ASSERT_EQ(rec.share.size(), 2u);
  EXPECT_DOUBLE_EQ(rec.share[0], 20.0 / 42);
  EXPECT_DOUBLE_EQ(rec.share[1], 22.0 / 42);
  EXPECT_EQ(rec.dominant, 1u);
  // A longer first step makes it the dominant one, and shortens the second.
  target.steps[0].time_h = Uncertain{1.5, 0.1};
  const auto longer = scale_up(two_step_reference(), {3, 0}, {target}).predictions[0].recipe;
  EXPECT_DOUBLE_EQ(longer->last_step_time_h.value, (42 - 30.0) / 50);
  EXPECT_EQ(longer->dominant, 0u);
  // The reference's own recipe predicts its own second step.
  const auto self = scale_up(two_step_reference(), {3, 0}, {two_step_reference()});
  EXPECT_NEAR(self.predictions[0].time_h.value, 2.0, 1e-12);
}

TEST(ScaleUpRecipe, ImpossibleRecipesAreRefusedSayingWhy) {
  Mill target{"tgt", {50, 5}, 30, std::nullopt};
  target.steps = {{"pre-milling", {20, 2}, Uncertain{3, 0.1}}, {"finish", {50, 5}, std::nullopt}};  // 60 > 42 W·h
  try {
    scale_up(two_step_reference(), {3, 0}, {target});
    FAIL() << "a first step beyond the dose was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("tgt: the steps before the last deliver 2 W·h/g, the dose 1.4 W·h/g already"),
              std::string::npos)
        << e.what();
  }
  Mill untimed = two_step_reference();
  untimed.steps[1].time_h.reset();
  EXPECT_THROW(recipe_dose(untimed.steps, {50, 0}), std::invalid_argument);
  target.steps[0].time_h.reset();  // only the last step's time may be left out
  EXPECT_THROW(recipe_last_step_time({1.4, 0}, {30, 0}, target.steps), std::invalid_argument);
  EXPECT_THROW(recipe_dose({}, {50, 0}), std::invalid_argument);
}

// The same arithmetic from experiment files, through `milltwin scaleup`: the recipe's
// steps with their shares, the second mill's time, the dominant step; and bad recipes
// named with their line.
TEST(ScaleUpCli, TwoStepExperimentFilesPredictTheSecondMillsTime) {
  const fs::path dir = fs::temp_directory_path() / ("milltwin-scaleup-steps-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::ofstream(dir / "ref.toml") << "[experiment]\nname = \"ref\"\npowder_mass_g = 50\n"
                                     "[[step]]\nname = \"slow\"\ntime_h = 1\ntime_error_h = 0.1\n"
                                     "dissipated_W = 10\ndissipated_std_W = 1\n"
                                     "[[step]]\nname = \"fast\"\ntime_h = 2\ntime_error_h = 0.2\n"
                                     "dissipated_W = 30\ndissipated_std_W = 3\n";
  std::ofstream(dir / "tgt.toml") << "[experiment]\nname = \"tgt\"\npowder_mass_g = 30\n"
                                     "[[step]]\nname = \"pre-milling\"\ntime_h = 1\ntime_error_h = 0.1\n"
                                     "dissipated_W = 20\ndissipated_std_W = 2\n"
                                     "[[step]]\nname = \"finish\"\ndissipated_W = 50\ndissipated_std_W = 5\n";
  const std::string bin = std::string(MILLTWIN_BINARY_DIR) + "/bin/milltwin";
  const fs::path out = dir / "out.txt", err = dir / "err.txt";
  auto scaleup = [&](const std::string& args) {
    const int rc = std::system((bin + " scaleup " + args + " >" + out.string() + " 2>" + err.string()).c_str());
    return WEXITSTATUS(rc);
  };
  ASSERT_EQ(scaleup("--json --reference " + (dir / "ref.toml").string() + " " + (dir / "tgt.toml").string()), 0)
      << slurp(err);
  const auto j = nlohmann::json::parse(slurp(out));
  EXPECT_DOUBLE_EQ(j["dose_Wh_per_g"]["value"].get<double>(), 70.0 / 50);
  EXPECT_DOUBLE_EQ(j["reference"]["time_h"]["value"].get<double>(), 3.0);  // the steps' total
  EXPECT_EQ(j["reference"]["dominant_step"]["step"], 2);
  EXPECT_EQ(j["reference"]["dominant_step"]["name"], "fast");
  EXPECT_DOUBLE_EQ(j["reference"]["steps"][0]["dose_share"].get<double>(), 10.0 / 70);
  const auto& t = j["targets"][0];
  EXPECT_DOUBLE_EQ(t["predicted_time_h"]["value"].get<double>(), (1.4 * 30 - 20) / 50);
  EXPECT_DOUBLE_EQ(t["predicted_total_time_h"]["value"].get<double>(), 1 + (1.4 * 30 - 20) / 50);
  EXPECT_TRUE(t["steps"][1]["time_predicted"].get<bool>());
  EXPECT_DOUBLE_EQ(t["steps"][1]["time_h"]["value"].get<double>(), 0.44);
  EXPECT_DOUBLE_EQ(t["steps"][1]["dose_share"].get<double>(), 22.0 / 42);
  EXPECT_EQ(t["dominant_step"]["step"], 2);
  EXPECT_EQ(t["steps"][0]["dissipated_from"], "file (± as given)");
  ASSERT_EQ(scaleup("--reference " + (dir / "ref.toml").string() + " " + (dir / "tgt.toml").string()), 0) << slurp(err);
  const std::string text = slurp(out);
  EXPECT_NE(text.find("step 2 (fast) dominates: 85.7 % of the dose"), std::string::npos) << text;
  EXPECT_NE(text.find("total 1.44 ± 0.13 h; step 2 (finish) dominates: 52.4 % of the dose"), std::string::npos) << text;

  // Bad recipes: every problem at once, each with its line.
  std::ofstream(dir / "bad.toml") << "[experiment]\npowder_mass_g = 30\ntime_h = 2\n"  // 1-3
                                     "[twin]\ndissipated_W = 5\n"                        // 4-5
                                     "[[step]]\ndissipated_W = 20\n"                     // 6-7: no time, not last
                                     "[[step]]\ntime_h = 1\nspeed = 400\n";              // 8-10: no E_d, unknown key
  EXPECT_EQ(scaleup("--reference " + (dir / "ref.toml").string() + " " + (dir / "bad.toml").string()), 1);
  const std::string e = slurp(err);
  const std::string b = (dir / "bad.toml").string();
  for (const std::string& want :
       {b + ":6: step[0] needs time_h: only the last step's time can be left out",
        b + ":10: step[1].speed is an unknown key", b + ":8: step[1] needs exactly one of dissipated_W",
        b + ":4: twin and [[step]] exclude each other", b + ":3: experiment.time_h is not for a recipe in steps"})
    EXPECT_NE(e.find(want), std::string::npos) << want << "\n" << e;
  // A reference whose last step has no time: said so.
  EXPECT_EQ(scaleup("--reference " + (dir / "tgt.toml").string() + " " + (dir / "ref.toml").string()), 1);
  EXPECT_NE(slurp(err).find("the reference's steps all need their step.time_h"), std::string::npos) << slurp(err);
  fs::remove_all(dir);
}

// ---- dose models, leave-one-out (dose_models.hpp) ----

namespace {
DoseCase dose_case(const std::string& name, double power_W, double rel_power, double mass_g, double time_h,
                   double time_error_h, const std::string& measurement = "") {
  return DoseCase{name, measurement, {{power_W, rel_power * power_W}}, {mass_g, 0}, {time_h, time_error_h}};
}
}  // namespace

// The three E_d figures docs/scaleup.md quotes from the source (planetary 300 / 350 rpm:
// the mill's 39 and 58.5 W over one jar's 30 g; the responsive attritor 95 W over 50 g):
// doses 2.21, 1.95, 3.42 W·h/g; each time from the geometric mean of the other two.
TEST(DoseModels, LeaveOneOutByHand) {
  DoseModelInput in;
  in.cases = {dose_case("p300", 39, 0, 30, 1.7, 0.8), dose_case("p350", 58.5, 0, 30, 1.0, 0.3),
              dose_case("responsive", 95, 0, 50, 1.8, 0.1)};
  const auto r = leave_one_out(in, 0);
  const double d0 = 39 * 1.7 / 30, d1 = 58.5 * 1.0 / 30, d2 = 95 * 1.8 / 50;
  const double t0 = std::sqrt(d1 * d2) * 30 / 39, t1 = std::sqrt(d0 * d2) * 30 / 58.5, t2 = std::sqrt(d0 * d1) * 50 / 95;
  ASSERT_EQ(r.per_experiment.size(), 3u);
  EXPECT_NEAR(r.per_experiment[0].predicted_h.value, t0, 1e-12);
  EXPECT_NEAR(r.per_experiment[1].predicted_h.value, t1, 1e-12);
  EXPECT_NEAR(r.per_experiment[2].predicted_h.value, t2, 1e-12);
  EXPECT_NEAR(r.per_experiment[1].ratio.value, t1 / 1.0, 1e-12);
  const double worst = std::max({std::abs(t0 / 1.7 - 1), std::abs(t1 - 1), std::abs(t2 / 1.8 - 1)});
  EXPECT_NEAR(r.worst_error.value, worst, 1e-12);
  EXPECT_NEAR(worst, 0.41, 0.01);  // the responsive attritor and planetary 350 rpm miss by ~40 %, as the source says
  const double rms = std::sqrt((std::pow(std::log(t0 / 1.7), 2) + std::pow(std::log(t1), 2) +
                                std::pow(std::log(t2 / 1.8), 2)) / 3);
  EXPECT_NEAR(r.rms_log_error.value, rms, 1e-12);
  EXPECT_NEAR(r.dose_Wh_per_g.value, std::cbrt(d0 * d1 * d2), 1e-12);
}

// Two twins of one measured run are left out together: the other twin's dose (the same
// measured time) does not predict it.
TEST(DoseModels, TwinsOfOneMeasurementAreLeftOutTogether) {
  DoseModelInput in;
  in.cases = {dose_case("a constant", 10, 0, 10, 1, 0.1, "a"), dose_case("a responsive", 20, 0, 10, 1, 0.1, "a"),
              dose_case("b", 40, 0, 10, 1, 0.1, "b")};
  const auto r = leave_one_out(in, 0);
  EXPECT_NEAR(r.per_experiment[0].predicted_h.value, 4.0, 1e-12);  // from b's dose 4 alone
  EXPECT_NEAR(r.per_experiment[1].predicted_h.value, 2.0, 1e-12);
  EXPECT_NEAR(r.per_experiment[2].predicted_h.value, std::sqrt(1.0 * 2.0) * 10 / 40, 1e-12);  // from both a's
}

// First-order check of the Monte Carlo: predicting A from B alone, t_A = P_B t_B m_A / (m_B P_A),
// and the ratio to A's measured time carries four relative errors of 5 % each: ~10 %.
TEST(DoseModels, MonteCarloErrorsMatchFirstOrderPropagation) {
  DoseModelInput in;
  in.cases = {dose_case("A", 10, 0.05, 10, 2, 0.1), dose_case("B", 20, 0.05, 5, 1, 0.05)};
  const auto r = leave_one_out(in, 20000, 7);
  EXPECT_NEAR(r.per_experiment[0].predicted_h.value, 20.0 * 1 * 10 / (5 * 10), 1e-12);
  const double ratio = r.per_experiment[0].ratio.value;
  EXPECT_NEAR(r.per_experiment[0].ratio.sigma / ratio, 0.10, 0.004);
  EXPECT_NEAR(r.per_experiment[0].predicted_h.sigma / r.per_experiment[0].predicted_h.value, std::sqrt(3) * 0.05, 0.004);
  // the same seed, the same figures
  const auto again = leave_one_out(in, 20000, 7);
  EXPECT_EQ(again.worst_error.sigma, r.worst_error.sigma);
}

// The spectrum's threshold is fitted on the training experiments: where one threshold makes
// their doses equal, it is chosen, and a left-out experiment that follows the same law is
// predicted exactly.
TEST(DoseModels, SpectrumThresholdIsFittedWithoutTheLeftOutExperiment) {
  DoseModelInput in;
  in.model = DoseModel::spectrum;
  in.thresholds_J = {1e-6, 1e-4, 1e-2};
  // dose at threshold 1 (1e-4 J) is 1 W·h/g for all three; the others spread
  auto c = [](const std::string& n, double p0, double p1, double p2, double mass, double t) {
    return DoseCase{n, "", {{p0, 0}, {p1, 0}, {p2, 0}}, {mass, 0}, {t, 0.1 * t}};
  };
  in.cases = {c("x", 50, 10, 1, 10, 1.0), c("y", 90, 20, 9, 10, 0.5), c("z", 30, 5, 4, 20, 4.0)};
  const auto r = leave_one_out(in, 0);
  for (const auto& e : r.per_experiment) {
    EXPECT_NEAR(e.ratio.value, 1.0, 1e-12) << e.name;
    EXPECT_DOUBLE_EQ(e.threshold_J, 1e-4) << e.name;
  }
  EXPECT_DOUBLE_EQ(r.threshold_J, 1e-4);
  EXPECT_NEAR(r.worst_error.value, 0.0, 1e-12);
  // a threshold with no power in some experiment is no candidate
  in.cases[2].power_W[1].value = 0;
  const auto fit = fit_dose(in, -1);
  ASSERT_TRUE(fit.has_value());
  EXPECT_NE(fit->threshold, 1u);
}

TEST(DoseModels, NamesAndRefusals) {
  EXPECT_EQ(parse_dose_model("spectrum"), DoseModel::spectrum);
  EXPECT_FALSE(parse_dose_model("energy").has_value());
  EXPECT_EQ(parse_normalisation("mill-over-jar"), Normalisation::mill_over_jar);
  DoseModelInput one;
  one.cases = {dose_case("only", 1, 0, 1, 1, 0)};
  EXPECT_THROW(leave_one_out(one, 0), std::invalid_argument);
}

// `scaleup --cross` on the shipped source-figures folder (E_d given): the dose models'
// leave-one-out in the JSON, the normalisation named; a bad dose model is refused.
TEST(ScaleUpCli, CrossGivesTheDoseModelsLeaveOneOut) {
  const fs::path dir = fs::temp_directory_path() / ("milltwin-scaleup-loo-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string src = MILLTWIN_SOURCE_DIR, bin = std::string(MILLTWIN_BINARY_DIR) + "/bin/milltwin";
  const fs::path out = dir / "out.json", err = dir / "err.txt";
  int rc = std::system((bin + " scaleup --cross " + src + "/configs/experiments/source-figures --dose-model dissipated" +
                        " --dose-model plastic --json >" + out.string() + " 2>" + err.string()).c_str());
  ASSERT_EQ(WEXITSTATUS(rc), 0) << slurp(err);
  const auto j = nlohmann::json::parse(slurp(out));
  EXPECT_EQ(j["normalisation"], "per-jar");
  ASSERT_EQ(j["dose_models"].size(), 2u);
  const auto& d = j["dose_models"][0];
  EXPECT_EQ(d["name"], "dissipated");
  ASSERT_EQ(d["per_experiment"].size(), 3u);
  const double d0 = 39 * 1.7 / 30, d1 = 58.5 * 1.0 / 30;
  const double t2 = std::sqrt(d0 * d1) * 50 / 95;  // files sorted by name: the attritor first
  EXPECT_NEAR(d["per_experiment"][0]["predicted_h"].get<double>(), t2, 1e-9);
  EXPECT_NEAR(d["loo_worst_error"].get<double>(), 0.41, 0.01);
  EXPECT_GT(d["loo_worst_error_sigma"].get<double>(), 0.0);
  // no plastic work in given E_d: the model is not made, and says why
  EXPECT_TRUE(j["dose_models"][1].contains("error"));
  EXPECT_EQ(j["dose_models"][1]["left_out"].size(), 3u);
  rc = std::system((bin + " scaleup --cross " + src + "/configs/experiments/source-figures --dose-model energy >" +
                    out.string() + " 2>" + err.string()).c_str());
  EXPECT_NE(WEXITSTATUS(rc), 0);
  EXPECT_NE(slurp(err).find("\"energy\" is not a dose model"), std::string::npos) << slurp(err);
  fs::remove_all(dir);
}

// Experiment files run ensembles to twin.target_sem by default (here a loose 0.5 on short
// shaker runs), cached: a second invocation reuses the figures (and says so). --dose-model
// plastic runs the elastic–plastic twin as well (its plastic work > 0); every twin run
// gives the event spectrum the `spectrum` model fits; --normalisation is named in the JSON.
TEST(ScaleUpCli, EnsemblesByDefaultCachedWithPlasticAndSpectrum) {
  const fs::path dir = fs::temp_directory_path() / ("milltwin-scaleup-ens-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir / "exp");
  const std::string src = MILLTWIN_SOURCE_DIR, bin = std::string(MILLTWIN_BINARY_DIR) + "/bin/milltwin";
  setenv("XDG_CACHE_HOME", (dir / "cache").c_str(), 1);
  const std::string mill = fs::relative(src + "/configs/mills/shaker-1054rpm.toml", dir / "exp").string();
  for (const auto& [name, time] : {std::pair{"a", 0.4}, std::pair{"b", 0.8}})
    std::ofstream(dir / "exp" / (std::string(name) + ".toml"))
        << "[experiment]\nname = \"" << name << "\"\npowder_mass_g = 5\ntime_h = " << time << "\ntime_error_h = 0.1\n"
        << "[twin]\nconfig = \"" << mill << "\"\nset = [\"run.spinup_s=0.02\", \"run.window_s=0.004\"]\n"
        << "target_sem = 0.5\nmax_seeds = 3\n";
  const fs::path out = dir / "out.json", err = dir / "err.txt";
  const std::string cmd = bin + " scaleup --cross " + (dir / "exp").string() +
                          " --dose-model plastic,spectrum,dissipated --normalisation mill-over-jar --json >" +
                          out.string() + " 2>" + err.string();
  int rc = std::system(cmd.c_str());
  ASSERT_EQ(WEXITSTATUS(rc), 0) << slurp(err);
  const std::string first_err = slurp(err);
  EXPECT_EQ(first_err.find("cached result reused"), std::string::npos) << first_err;
  const auto j = nlohmann::json::parse(slurp(out));
  EXPECT_EQ(j["normalisation"], "mill-over-jar");
  const auto& e = j["experiments"][0];
  EXPECT_GE(e["seeds"].get<int>(), 1);
  EXPECT_TRUE(e["converged"].get<bool>()) << e;
  EXPECT_EQ(e["powers"]["jars"], 1);  // a shaker: nothing to scale
  ASSERT_TRUE(e["powers"]["plastic_W"].is_object()) << e;
  const double plastic = e["powers"]["plastic_W"]["value"].get<double>();
  EXPECT_GT(plastic, 0.0);
  EXPECT_LT(plastic, e["powers"]["dissipated_W"]["value"].get<double>() * 1.5);
  // the plastic work is part of what the elastic–plastic twin dissipates
  ASSERT_TRUE(e["powers"]["plastic_twin_dissipated_W"].is_object()) << e;
  EXPECT_LT(plastic, e["powers"]["plastic_twin_dissipated_W"]["value"].get<double>());
  // each twin's contact models as it ran: the mill file's (relative, hertz), and the
  // elastic–plastic twin's thornton pairs at the handbook limit
  EXPECT_EQ(e["contact"]["ball_ball"]["rolling_model"], "relative") << e;
  EXPECT_EQ(e["contact"]["ball_wall"]["normal_model"], "hertz") << e;
  EXPECT_EQ(e["plastic_contact"]["ball_ball"]["normal_model"], "thornton") << e;
  EXPECT_DOUBLE_EQ(e["plastic_contact"]["ball_wall"]["yield_pressure_GPa"].get<double>(), 1.07) << e;
  ASSERT_EQ(j["dose_models"].size(), 3u);
  for (const auto& m : j["dose_models"]) {
    EXPECT_FALSE(m.contains("error")) << m;
    EXPECT_EQ(m["per_experiment"].size(), 2u) << m;
  }
  // both experiments are the same twin: the doses differ only by the times, so each is
  // predicted at the other's time (ratio 2 and 1/2) whatever the model
  const auto& diss = j["dose_models"][2];
  EXPECT_EQ(diss["name"], "dissipated");
  EXPECT_NEAR(diss["per_experiment"][0]["ratio"].get<double>(), 2.0, 1e-9);
  EXPECT_NEAR(diss["per_experiment"][1]["ratio"].get<double>(), 0.5, 1e-9);
  EXPECT_NEAR(j["dose_models"][1]["per_experiment"][0]["ratio"].get<double>(), 2.0, 1e-9);
  // the second run reads the cache
  rc = std::system(cmd.c_str());
  ASSERT_EQ(WEXITSTATUS(rc), 0) << slurp(err);
  EXPECT_NE(slurp(err).find("cached result reused"), std::string::npos) << slurp(err);
  EXPECT_EQ(nlohmann::json::parse(slurp(out))["experiments"], j["experiments"]);
  fs::remove_all(dir);
}
