// The hopper twin: its file's errors, the size bins, the steady rate, a reduced hopper's
// discharge and energy books, `milltwin hopper run --json`, and the reduced-hopper
// calibration recovering the coefficients its synthetic rates were made with.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "milltwin/calibrate/hopper.hpp"
#include "milltwin/hopper/hopper.hpp"
#include "../common/sanitizers.hpp"

using namespace milltwin;

namespace {

const std::string kReduced = std::string(MILLTWIN_SOURCE_DIR) + "/configs/hopper/zirconia-reduced.toml";
// a few hundred beads in a narrower bore: a second per run. Cohesionless: these tests check
// the hopper's mechanics (counting, books to the Hertz engine's 2e-3, the fill cache, the
// fit's arithmetic), which cohesion does not change, at half the cost; the shipped scene's
// cohesion is checked in HopperRegime.
const std::vector<std::string> kCohesionless = {"contact.particle_particle.cohesion=none", "contact.particle_wall.cohesion=none"};
const std::vector<std::string> kTiny = [] {
  std::vector<std::string> s = {"beads.count=400", "hopper.cylinder_diameter_mm=0.7", "run.settle_s=0.01",
                                "run.duration_s=0.02", "run.jam_time_s=0.01"};
  s.insert(s.end(), kCohesionless.begin(), kCohesionless.end());
  return s;
}();

std::string temp_file(const std::string& name, const std::string& text) {
  const auto p = std::filesystem::temp_directory_path() / ("milltwin-hopper-" + name);
  std::ofstream(p) << text;
  return p.string();
}

}  // namespace

TEST(HopperRate, SteadyRateOfEvenTimes) {
  std::vector<double> t;
  for (int k = 0; k < 1000; ++k) t.push_back(0.01 + k * 1e-4);  // 10,000 beads/s
  double a = 0, b = 0;
  const hopper::MeanStd m = hopper::steady_rate(t, 0.005, 0.1, 0.9, &a, &b);
  EXPECT_NEAR(m.mean, 1e4, 1e-6);
  EXPECT_NEAR(m.std, 0.0, 1e-6);
  EXPECT_NEAR(a, 0.01 + 100 * 1e-4, 1e-12);
}

TEST(HopperConfig, ErrorsNameFileLineKey) {
  const std::string bad = temp_file("bad.toml",
                                    "name = \"x\"\n[contact.particle_particle]\nrestitution = 1.5\n[hopper]\nbore_mm = 2\n");
  auto c = hopper::load_config(bad);
  ASSERT_FALSE(c);
  EXPECT_NE(c.error().find(bad + ":3: contact.particle_particle.restitution must be in (0, 1]"), std::string::npos) << c.error();
  EXPECT_NE(c.error().find(bad + ":5: hopper.bore_mm is an unknown key"), std::string::npos) << c.error();
  auto s = hopper::load_config(kReduced, {"vibration.frequency_Hz=-3"});
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().find("--set vibration.frequency_Hz must be in [0,"), std::string::npos) << s.error();
  const std::string bins = temp_file("bins.toml", "[[beads.size_bins]]\ndiameter_um = 40\nnumber_fraction = 0.5\n"
                                                  "[[beads.size_bins]]\ndiameter_um = 60\nnumber_fraction = 0.4\n");
  auto b = hopper::load_config(bins);
  ASSERT_FALSE(b);
  EXPECT_NE(b.error().find("number fractions must sum to 1"), std::string::npos) << b.error();
  // the shipped files load
  for (const char* f : {"zirconia-120Hz", "zirconia-240Hz", "zirconia-500Hz", "zirconia-reduced"}) {
    auto ok = hopper::load_config(std::string(MILLTWIN_SOURCE_DIR) + "/configs/hopper/" + f + ".toml");
    ASSERT_TRUE(ok) << ok.error();
    EXPECT_GT(ok.value().time_step(), 1e-7);
  }
}

// Bins (diameter, number fraction) give exactly those numbers of beads, inserted and settled.
TEST(HopperFill, SizeBinsAreCounted) {
  const std::string bins = temp_file("bins2.toml", "[[beads.size_bins]]\ndiameter_um = 40\nnumber_fraction = 0.25\n"
                                                   "[[beads.size_bins]]\ndiameter_um = 60\nnumber_fraction = 0.75\n");
  auto c = hopper::load_config(bins, {"beads.count=200", "hopper.cylinder_diameter_mm=0.7", "run.settle_s=0.005"});
  ASSERT_TRUE(c) << c.error();
  auto s = hopper::settle(c.value(), 1);
  ASSERT_TRUE(s) << s.error();
  std::map<double, int> count;
  for (const auto& b : s.value()) ++count[std::round(b.radius_m * 1e7) / 1e7];
  EXPECT_EQ(count[20e-6], 50);
  EXPECT_EQ(count[30e-6], 150);
  for (const auto& b : s.value()) EXPECT_GT(b.x_m.z, 0.0);  // above the shut outlet
}

// A reduced hopper at 120 Hz discharges; the beads out are counted once each and the
// energy books of the vibrating discharge close (walls' work = change of mechanical
// energy + dissipated + what left through the outlet) to the engine's residual.
TEST(HopperRun, ReducedHopperDischargesBooksClose) {
  auto c = hopper::load_config(kReduced, kTiny);
  ASSERT_TRUE(c) << c.error();
  hopper::HopperConfig cfg = c.value();
  hopper::RunOptions o;
  o.threads = 1;
  auto r = hopper::run(cfg, o);
  ASSERT_TRUE(r) << r.error();
  const auto& x = r.value();
  EXPECT_EQ(x.particles, 400);
  EXPECT_GT(x.discharged_fraction, 0.0);
  EXPECT_EQ(static_cast<double>(x.discharge_times_s.size()), std::round(x.discharged_fraction * 400));
  double from_bins = 0;
  for (double v : x.rate_per_s) from_bins += v * cfg.rate_bin_s;
  EXPECT_NEAR(from_bins, static_cast<double>(x.discharge_times_s.size()), 1e-6);
  EXPECT_GT(x.work_in_J, 0.0);
  EXPECT_LT(std::abs(x.balance_residual_J), 2e-3 * x.work_in_J) << x.balance_residual_J << " of " << x.work_in_J;
  // with the ramped start (the default, 5 periods) the bed stays in the hopper
  EXPECT_EQ(x.ramp_s, 5.0 / cfg.frequency_Hz);
  EXPECT_EQ(x.spilled, 0);
  EXPECT_EQ(x.spilled_times_s.size(), 0u);
}

// The team of two on a settled bed of 2,000 beads (thousands of touching pairs: the team
// shares the sums and cuts the books' runs and the sums' balls by each thread's measured
// time) gives one thread's bits: the same discharge times, walls' work, dissipation and
// residual to the last bit.
TEST(HopperRun, TeamOfTwoGivesOneThreadsBitsOnASettledBed) {
  MILLTWIN_SKIP_UNDER_SANITIZERS("a 2,000-bead settle and two 4 ms discharges, ~30 s");
  auto c = hopper::load_config(kReduced, kCohesionless);
  ASSERT_TRUE(c) << c.error();
  auto fill = hopper::settle(c.value(), 2);
  ASSERT_TRUE(fill) << fill.error();
  auto discharge = [&](int threads) {
    hopper::RunOptions o;
    o.threads = threads;
    o.duration_s = 0.004;
    o.settled = &fill.value();
    o.profile = true;  // reads clocks only: the same bits
    auto r = hopper::run(c.value(), o);
    EXPECT_TRUE(r) << r.error();
    return r.value();
  };
  const auto one = discharge(1), two = discharge(2);
  EXPECT_EQ(two.threads, 2);
  EXPECT_GT(two.step_profile.steps_on_team, 0);
  std::printf("  %lld steps, %lld on the team of two; %zu beads out\n", static_cast<long long>(two.steps),
              static_cast<long long>(two.step_profile.steps_on_team), two.discharge_times_s.size());
  EXPECT_EQ(one.discharge_times_s, two.discharge_times_s);
  EXPECT_EQ(one.work_in_J, two.work_in_J);
  EXPECT_EQ(one.dissipated_J, two.dissipated_J);
  EXPECT_EQ(one.sink_energy_J, two.sink_energy_J);
  EXPECT_EQ(one.balance_residual_J, two.balance_residual_J);
}

// Without the ramp the walls start at full velocity under the resting bed and throw it out of
// the open top: beads leave over the rim and are booked as spilled (not discharged), with
// the books still closed. With a lid nothing leaves that way.
TEST(HopperRun, FullVelocityStartSpillsOverTheRimLidHolds) {
  auto c = hopper::load_config(kReduced, [] {
    auto s = kTiny;
    for (const char* k : {"vibration.ramp_periods=0", "run.duration_s=0.03", "run.jam_time_s=0.05",
                          "hopper.cylinder_height_mm=0.6"})
      s.push_back(k);
    return s;
  }());
  ASSERT_TRUE(c) << c.error();
  hopper::RunOptions o;
  o.threads = 1;
  auto open = hopper::run(c.value(), o);
  ASSERT_TRUE(open) << open.error();
  EXPECT_GT(open->spilled, 0);
  EXPECT_EQ(static_cast<int>(open->spilled_times_s.size()), open->spilled);
  EXPECT_GT(open->spilled_energy_J, 0.0);
  EXPECT_LT(std::abs(open->balance_residual_J), 2e-3 * open->work_in_J) << open->balance_residual_J;
  hopper::HopperConfig lid = c.value();
  lid.lid = true;
  auto closed = hopper::run(lid, o);
  ASSERT_TRUE(closed) << closed.error();
  EXPECT_EQ(closed->spilled - closed->spilled_at_plane, 0);  // none over the rim
  // the bed hammered between lid and floor: harder impacts, the engine's residual (the Hertz
  // springs' discretisation) a few thousandths of the walls' work
  EXPECT_LT(std::abs(closed->balance_residual_J), 5e-3 * closed->work_in_J) << closed->balance_residual_J;
}

// The settled-fill cache: a second run reuses the fill and discharges bit-identically; the
// vibration is not a settle key, the seed is; a damaged file is settled afresh.
TEST(HopperSettled, CacheReusedBitIdenticalKeyedBySettleKeys) {
  const std::string path = (std::filesystem::temp_directory_path() / "milltwin-hopper-settled.fill").string();
  std::filesystem::remove(path);
  auto c = hopper::load_config(kReduced, kTiny);
  ASSERT_TRUE(c) << c.error();
  hopper::RunOptions o;
  o.threads = 1;
  o.settled_path = path;
  auto a = hopper::run(c.value(), o);
  ASSERT_TRUE(a) << a.error();
  EXPECT_FALSE(a->settled_reused);
  EXPECT_GT(a->settle_wall_s, 0.0);
  ASSERT_TRUE(std::filesystem::exists(path));
  auto b = hopper::run(c.value(), o);
  ASSERT_TRUE(b) << b.error();
  EXPECT_TRUE(b->settled_reused);
  EXPECT_EQ(b->settle_wall_s, 0.0);
  EXPECT_EQ(a->discharge_times_s, b->discharge_times_s);  // bit-identical
  EXPECT_EQ(a->balance_residual_J, b->balance_residual_J);

  auto other_f = hopper::load_config(kReduced, [] {
    auto s = kTiny;
    s.push_back("vibration.frequency_Hz=500");
    return s;
  }());
  auto other_seed = hopper::load_config(kReduced, [] {
    auto s = kTiny;
    s.push_back("run.seed=2");
    return s;
  }());
  // the discharge phase's keys (the ramp, the footprint, the lid) are not settle keys
  auto other_discharge = hopper::load_config(kReduced, [] {
    auto s = kTiny;
    for (const char* k : {"vibration.ramp_periods=0", "hopper.count_radius_mm=0.4", "hopper.lid=true"}) s.push_back(k);
    return s;
  }());
  ASSERT_TRUE(other_f && other_seed && other_discharge);
  EXPECT_EQ(hopper::settle_fingerprint(other_discharge.value()), hopper::settle_fingerprint(c.value()));
  EXPECT_EQ(hopper::settle_fingerprint(other_f.value()), hopper::settle_fingerprint(c.value()));
  EXPECT_NE(hopper::settle_fingerprint(other_seed.value()), hopper::settle_fingerprint(c.value()));
  bool reused = false;
  auto f = hopper::settled_fill(other_f.value(), path, 1, &reused);
  ASSERT_TRUE(f) << f.error();
  EXPECT_TRUE(reused);

  std::ofstream(path, std::ios::trunc) << "milltwin-hopper-fill 1\nfingerprint 00\nbeads 400\n1 2 3\n";
  auto g = hopper::settled_fill(c.value(), path, 1, &reused);
  ASSERT_TRUE(g) << g.error();
  EXPECT_FALSE(reused);
  std::uint64_t fp = 0;
  auto h = hopper::load_settled(path, &fp);
  ASSERT_TRUE(h) << h.error();
  EXPECT_EQ(fp, hopper::settle_fingerprint(c.value()));
  EXPECT_EQ(h->size(), 400u);
  std::filesystem::remove(path);
}

TEST(HopperCli, RunJson) {
  const std::string out = (std::filesystem::temp_directory_path() / "milltwin-hopper-cli").string();
  std::string cmd = std::string(MILLTWIN_BINARY_DIR) + "/bin/milltwin hopper run " + kReduced + " --json --threads 1 --out " + out;
  for (const auto& s : kTiny) cmd += " --set " + s;
  cmd += " --set run.snapshot_interval_s=0.01 2>/dev/null";
  FILE* p = popen(cmd.c_str(), "r");
  ASSERT_NE(p, nullptr);
  std::string text;
  char buf[4096];
  while (std::size_t n = fread(buf, 1, sizeof buf, p)) text.append(buf, n);
  ASSERT_EQ(pclose(p), 0) << text;
  const auto j = nlohmann::json::parse(text);
  EXPECT_EQ(j["particles"], 400);
  EXPECT_TRUE(j["discharge_rate_per_s"].contains("mean"));
  EXPECT_TRUE(j["discharge_rate_per_s"].contains("std"));
  EXPECT_TRUE(j["discharged_fraction"].is_number());
  EXPECT_TRUE(j["jammed"].is_boolean());
  EXPECT_TRUE(j["spilled"].is_number_integer());
  EXPECT_TRUE(j["spilled_fraction"].is_number());
  EXPECT_TRUE(j["energy"].contains("spilled_J"));
  EXPECT_GT(j["wall_s"].get<double>(), 0.0);
  EXPECT_TRUE(std::filesystem::exists(out + "/discharge_rate.svg"));
  EXPECT_TRUE(std::filesystem::exists(out + "/snapshot.pvd"));
  // a bad key: exit 1, the place named
  const std::string bad = std::string(MILLTWIN_BINARY_DIR) + "/bin/milltwin hopper run " + kReduced +
                          " --set contact.particle_wall.static_friction=-1 2>&1";
  FILE* q = popen(bad.c_str(), "r");
  std::string err;
  while (std::size_t n = fread(buf, 1, sizeof buf, q)) err.append(buf, n);
  EXPECT_EQ(WEXITSTATUS(pclose(q)), 1);
  EXPECT_NE(err.find("--set contact.particle_wall.static_friction must be in [0, 10]"), std::string::npos) << err;
}

// Synthetic rates made by the twin at known coefficients (particle–particle static
// friction 0.5, not the start's 0.7) on the tiny hopper at two amplitudes: the fit finds
// which coefficients the rates identify and recovers them within two of its stated
// standard uncertainties.
TEST(HopperCalibration, RecoversIdentifiableCoefficients) {
  MILLTWIN_SKIP_UNDER_SANITIZERS("a whole hopper fit, 4 min under ASan");
  auto base = hopper::load_config(kReduced, kTiny);
  ASSERT_TRUE(base) << base.error();
  const auto settled = hopper::settle(base.value(), 1);  // the start's coefficients, as the fit settles
  ASSERT_TRUE(settled);
  struct Vib {
    double f, a, f2, a2;
  };
  // two amplitudes at 120 Hz (the frequency at which the reduced hopper flows, docs/hopper.md)
  const Vib vib[] = {{120, 0.31e-3, 130, 0.093e-3}, {120, 0.25e-3, 130, 0.075e-3}};
  std::string exp = "name = \"tiny synthetic\"\nhopper = \"" + kReduced + "\"\nnote = \"synthetic: made by the twin\"\n[fit]\n"
                    "threads = 1\nmax_evaluations = 10\nset = [";
  for (const auto& s : kTiny) exp += "\"" + s + "\",";
  exp += "]\n";
  for (const Vib& v : vib) {
    hopper::HopperConfig c = base.value();
    c.particle_particle.static_friction = 0.5;
    c.frequency_Hz = v.f;
    c.amplitude_m = v.a;
    c.frequency2_Hz = v.f2;
    c.amplitude2_m = v.a2;
    hopper::RunOptions o;
    o.settled = &settled.value();
    o.threads = 1;
    auto r = hopper::run(c, o);
    ASSERT_TRUE(r) << r.error();
    const double rate = r.value().discharge_rate_per_s.mean;
    ASSERT_GT(rate, 0.0);
    char m[256];
    std::snprintf(m, sizeof m,
                  "[[measurement]]\nfrequency_Hz = %g\namplitude_mm = %g\nfrequency2_Hz = %g\namplitude2_mm = %g\n"
                  "rate_per_s = %.6g\nrate_std_per_s = %.6g\n",
                  v.f, v.a * 1e3, v.f2, v.a2 * 1e3, rate, 0.05 * rate);
    exp += m;
  }
  // the particle–wall coefficients held (a reduced check; the shipped example fits all six)
  exp += "[coefficients.particle_wall.restitution]\nvary = false\n[coefficients.particle_wall.rolling_friction]\nvary = false\n"
         "[coefficients.particle_particle.rolling_friction]\nvary = false\n";
  const std::string path = temp_file("experiment.toml", exp);
  auto e = calibrate::load_hopper_experiment(path);
  ASSERT_TRUE(e) << e.error();
  auto f = calibrate::fit_hopper(e.value());
  ASSERT_TRUE(f) << f.error();
  const std::map<std::string, double> truth = {{"particle_particle.restitution", 0.9},
                                               {"particle_particle.static_friction", 0.5},
                                               {"particle_wall.static_friction", 0.01}};
  int identified = 0;
  for (const auto& c : f.value().coefficients) {
    if (!c.identifiable) continue;
    ++identified;
    ASSERT_TRUE(std::isfinite(c.std)) << c.key;
    EXPECT_LE(std::abs(c.value - truth.at(c.key)), 2.0 * c.std) << c.key << " fitted " << c.value << " +- " << c.std;
  }
  EXPECT_GE(identified, 1);
  EXPECT_LT(f.value().chi2, f.value().chi2_start + 1e-9);
}

// fit.seeds: every model rate is the mean over that many fills (run.seed, run.seed + 1),
// the start's spread over them is the model's standard error, and only a coefficient whose
// step moves a rate by identify_sigma of its noise can be identified. Checked against the
// same discharges run here directly from the two fills.
TEST(HopperCalibration, SeedsMeasureTheModelsScatter) {
  MILLTWIN_SKIP_UNDER_SANITIZERS("a hopper fit over two fills");
  auto base = hopper::load_config(kReduced, kTiny);
  ASSERT_TRUE(base) << base.error();
  const double f = 120, a = 0.31e-3, f2 = 130, a2 = 0.093e-3;
  double rate[2];
  for (int k = 0; k < 2; ++k) {
    hopper::HopperConfig c = base.value();
    c.seed = base.value().seed + k;
    const auto fill = hopper::settle(c, 1);
    ASSERT_TRUE(fill) << fill.error();
    c.frequency_Hz = f;
    c.amplitude_m = a;
    c.frequency2_Hz = f2;
    c.amplitude2_m = a2;
    hopper::RunOptions o;
    o.settled = &fill.value();
    o.threads = 1;
    auto r = hopper::run(c, o);
    ASSERT_TRUE(r) << r.error();
    rate[k] = r.value().discharge_rate_per_s.mean;
  }
  ASSERT_NE(rate[0], rate[1]) << "two fills gave the same rate: no scatter to measure";
  const double mean = 0.5 * (rate[0] + rate[1]), standard_error = std::abs(rate[0] - rate[1]) / 2;  // sd / sqrt 2
  std::string exp = "hopper = \"" + kReduced + "\"\n[fit]\nthreads = 1\nseeds = 2\nmax_evaluations = 4\nset = [";
  for (const auto& s : kTiny) exp += "\"" + s + "\",";
  char m[256];
  std::snprintf(m, sizeof m,
                "]\n[[measurement]]\nfrequency_Hz = %g\namplitude_mm = %g\nfrequency2_Hz = %g\namplitude2_mm = %g\n"
                "rate_per_s = %.6g\nrate_std_per_s = %.6g\n",
                f, a * 1e3, f2, a2 * 1e3, 0.9 * mean, 0.05 * mean);
  exp += m;
  exp += "[coefficients.particle_wall.restitution]\nvary = false\n[coefficients.particle_wall.rolling_friction]\nvary = false\n"
         "[coefficients.particle_particle.rolling_friction]\nvary = false\n[coefficients.particle_wall.static_friction]\n"
         "vary = false\n";
  auto e = calibrate::load_hopper_experiment(temp_file("seeds.toml", exp));
  ASSERT_TRUE(e) << e.error();
  EXPECT_EQ(e.value().seeds, 2);
  auto fit = calibrate::fit_hopper(e.value());
  ASSERT_TRUE(fit) << fit.error();
  const auto& r = fit.value();
  EXPECT_EQ(r.seeds, 2);
  ASSERT_EQ(r.rate_at_start_per_s.size(), 1u);
  EXPECT_NEAR(r.rate_at_start_per_s[0], mean, 1e-9 * mean);
  EXPECT_NEAR(r.model_std_per_s[0], standard_error, 1e-9 * mean);
  for (const auto& c : r.coefficients) {
    const bool varied = c.key == "particle_particle.restitution" || c.key == "particle_particle.static_friction";
    EXPECT_EQ(std::isfinite(c.step_change_sigma), varied) << c.key;
    if (c.identifiable) {
      EXPECT_GE(c.step_change_sigma, e.value().identify_sigma) << c.key;
    }
  }
  EXPECT_EQ(r.runs % 2, 0) << "every evaluation runs both fills";
  // each step's change per measurement, signed, against its noise: the largest is step_change_sigma
  for (const auto& c : r.coefficients) {
    if (!std::isfinite(c.step_change_sigma)) {
      EXPECT_TRUE(c.step_rate_change_per_s.empty()) << c.key;
      continue;
    }
    ASSERT_EQ(c.step_rate_change_per_s.size(), 1u) << c.key;
    ASSERT_EQ(c.step_rate_change_sigma.size(), 1u) << c.key;
    EXPECT_NEAR(std::abs(c.step_rate_change_sigma[0]), c.step_change_sigma, 1e-9 * c.step_change_sigma) << c.key;
    EXPECT_NEAR(c.step_rate_change_sigma[0] * std::sqrt(2.0) * standard_error, c.step_rate_change_per_s[0],
                1e-6 * mean) << c.key;
    EXPECT_NEAR(std::abs(c.step), 0.1 * (c.max - c.min), 1e-12) << c.key;
  }

  // fit.identify_only: the start and its two steps, the same sensitivities, nothing fitted
  calibrate::HopperExperiment only = e.value();
  only.identify_only = true;
  auto ident = calibrate::fit_hopper(only);
  ASSERT_TRUE(ident) << ident.error();
  EXPECT_EQ(ident.value().ended_by, "identify_only");
  EXPECT_EQ(ident.value().evaluations, 3);
  EXPECT_EQ(ident.value().runs, 6);
  EXPECT_EQ(ident.value().rate_at_start_per_s, r.rate_at_start_per_s);
  for (std::size_t j = 0; j < r.coefficients.size(); ++j) {
    const auto& c = ident.value().coefficients[j];
    EXPECT_EQ(c.value, c.start) << c.key;
    EXPECT_EQ(c.identifiable, r.coefficients[j].identifiable) << c.key;
    EXPECT_EQ(c.step_rate_change_per_s, r.coefficients[j].step_rate_change_per_s) << c.key;
  }
}

// The regime of the experiment (docs/hopper.md, "The regime"): the shipped reduced hopper
// (JKR cohesion of gamma = 1e-2 J/m2 on both pairs) lets no bead out of its settled fill in
// 30 ms with the speaker off, and the same fill pours when shaken at 240 Hz (the reduced
// file's amplitudes at 240 Hz: 0.16 mm and 0.048 mm at 250 Hz); the books close (the
// snap-offs' work is in the dissipation). Without cohesion the same scene pours with the speaker off.
TEST(HopperRegime, CohesiveStillBedHoldsAndPoursWhenShaken) {
  MILLTWIN_SKIP_UNDER_SANITIZERS("three 30 ms runs of 2,000 beads and two settlings, ~1.5 min");
  const std::vector<std::string> cohesive = {};  // the shipped file as it is
  {
    auto shipped = hopper::load_config(kReduced);
    ASSERT_TRUE(shipped) << shipped.error();
    for (const auto* pair : {&shipped.value().particle_particle, &shipped.value().particle_wall}) {
      EXPECT_EQ(pair->cohesion, dem::Cohesion::jkr);
      EXPECT_EQ(pair->surface_energy_J_m2, 1e-2);
    }
  }
  const std::vector<std::string> still = {"vibration.amplitude_mm=0", "vibration.amplitude2_mm=0"};
  const std::vector<std::string> shaken = {"vibration.frequency_Hz=240", "vibration.amplitude_mm=0.16",
                                           "vibration.frequency2_Hz=250", "vibration.amplitude2_mm=0.048"};
  auto with = [](std::vector<std::string> a, const std::vector<std::string>& b) {
    a.insert(a.end(), b.begin(), b.end());
    return a;
  };
  auto discharge = [](const std::vector<std::string>& sets, const std::vector<hopper::SettledBead>& fill) {
    auto c = hopper::load_config(kReduced, sets);
    EXPECT_TRUE(c) << c.error();
    hopper::RunOptions o;
    o.threads = 2;
    o.duration_s = 0.03;
    o.settled = &fill;
    auto r = hopper::run(c.value(), o);
    EXPECT_TRUE(r) << r.error();
    return r.value();
  };
  auto cfg = hopper::load_config(kReduced, cohesive);
  ASSERT_TRUE(cfg) << cfg.error();
  auto fill = hopper::settle(cfg.value(), 2);
  ASSERT_TRUE(fill) << fill.error();
  const auto held = discharge(with(cohesive, still), fill.value());
  const auto poured = discharge(with(cohesive, shaken), fill.value());
  std::printf("  cohesive fill: %zu beads out in 30 ms still, %zu shaken at 240 Hz; residual %.3g J of %.3g J in\n",
              held.discharge_times_s.size(), poured.discharge_times_s.size(), poured.balance_residual_J,
              poured.work_in_J);
  EXPECT_EQ(held.discharge_times_s.size(), 0u);
  EXPECT_EQ(held.spilled, 0);
  EXPECT_GE(poured.discharge_times_s.size(), 20u);
  // The cohesive books close to ~1 % of the walls' work at the shipped step, first order in
  // it (0.83 % at run.time_step_fraction 0.2, 0.46 % at 0.1, measured on this run: the step's
  // error where JKR contacts form and snap off, not a missing book); cohesionless: 0.2 %.
  EXPECT_LT(std::abs(poured.balance_residual_J), 2e-2 * poured.work_in_J) << poured.balance_residual_J;

  auto plain_cfg = hopper::load_config(kReduced, kCohesionless);
  ASSERT_TRUE(plain_cfg) << plain_cfg.error();
  auto plain_fill = hopper::settle(plain_cfg.value(), 2);
  ASSERT_TRUE(plain_fill) << plain_fill.error();
  const auto pours_still = discharge(with(kCohesionless, still), plain_fill.value());
  std::printf("  cohesionless fill: %zu beads out in 30 ms still\n", pours_still.discharge_times_s.size());
  EXPECT_GE(pours_still.discharge_times_s.size(), 20u);
}
