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
  EXPECT_NE(slurp(err).find("bad.toml:4: unknown key 'twin.disipated_W'"), std::string::npos) << slurp(err);
  fs::remove_all(dir);
}
