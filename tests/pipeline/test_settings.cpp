// The pipeline's settings file (docs/config.md): the shipped example loads, keys apply,
// and every problem of a file is named at once as "FILE:LINE: key what".
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "milltwin/config/config.hpp"
#include "milltwin/pipeline/settings.hpp"

namespace fs = std::filesystem;
using milltwin::pipeline::load_settings;

namespace {

struct TempFile {
  fs::path path;
  explicit TempFile(const std::string& text)
      : path(fs::temp_directory_path() / ("milltwin-settings-" + std::to_string(::getpid()) + ".toml")) {
    std::ofstream(path) << text;
  }
  ~TempFile() { fs::remove(path); }
};

}  // namespace

TEST(PipelineSettings, TheShippedExampleLoadsWithItsDefaults) {
  const auto s = load_settings((fs::path(MILLTWIN_SOURCE_DIR) / "configs" / "milltwin.toml").string());
  ASSERT_TRUE(s.ok()) << s.error();
  const milltwin::pipeline::Settings d;
  EXPECT_EQ(s->csv.gap_factor, d.csv.gap_factor);
  EXPECT_EQ(s->csv.max_line_bytes, d.csv.max_line_bytes);
  EXPECT_EQ(s->csv.max_period_s, d.csv.max_period_s);
  EXPECT_EQ(s->signal.rolling_window_s, d.signal.rolling_window_s);
  EXPECT_EQ(s->signal.trend_alpha, d.signal.trend_alpha);
  EXPECT_EQ(s->store.db, d.store.db);
  EXPECT_EQ(s->batch.name, d.batch.name);
}

TEST(PipelineSettings, KeysApplyOverTheBase) {
  TempFile f("[csv]\ndelimiter = \"tab\"\ntime_unit = \"ms\"\nnominal_period_s = 0.002\nmax_line_bytes = 1e6\n"
             "[store]\nraw_samples = false\n[batch]\nname = \"lab\"\npowder_mass_g = 50\npowder_vs_media = \"harder\"\n");
  milltwin::pipeline::Settings base;
  base.store.db = "kept.db";
  const auto s = load_settings(f.path.string(), base);
  ASSERT_TRUE(s.ok()) << s.error();
  EXPECT_EQ(s->csv.delimiter, '\t');
  EXPECT_EQ(s->csv.time_unit, milltwin::replay::TimeUnit::milliseconds);
  EXPECT_EQ(s->csv.nominal_period_s, 0.002);
  EXPECT_EQ(s->csv.max_line_bytes, 1000000u);
  EXPECT_FALSE(s->store.raw_samples);
  EXPECT_EQ(s->store.db, "kept.db");
  EXPECT_EQ(s->batch.name, "lab");
  EXPECT_EQ(s->batch.powder_mass_g, 50.0);
  EXPECT_EQ(s->batch.powder_vs_media, "harder");
}

TEST(PipelineSettings, EveryProblemIsNamedAtOnce) {
  TempFile f("[csv]\ndelimiter = \"|\"\ngap_factor = 1\nmax_period_s = 4000\nmax_line_bytes = 8\n"
             "[signal]\nrevolution_tolerance = 1\nmin_frequency_Hz = -0.5\nrolling_window = 2\n"
             "[batch]\nname = \"\"\npowder_vs_media = \"soft\"\n[store]\nraw_samples = \"no\"\n[sorce]\nurl = \"x\"\n");
  const auto s = load_settings(f.path.string());
  ASSERT_FALSE(s.ok());
  const std::string p = f.path.string();
  for (const std::string& want :
       {p + ":2: csv.delimiter must be \",\", \";\" or \"tab\", got \"|\"", p + ":3: csv.gap_factor must be > 1, got 1",
        p + ":4: csv.max_period_s must be in (0, 3600], got 4000", p + ":5: csv.max_line_bytes must be in [16, 1e+09], got 8",
        p + ":7: signal.revolution_tolerance must be in (0, 1), got 1",
        p + ":8: signal.min_frequency_Hz must be >= 0, got -0.5", p + ":9: signal.rolling_window is an unknown key",
        p + ":11: batch.name must not be empty", p + ":12: batch.powder_vs_media must be one of softer, harder, got \"soft\"",
        p + ":14: store.raw_samples must be true or false", p + ":15: sorce is an unknown table"})
    EXPECT_NE(s.error().find(want), std::string::npos) << want << "\n" << s.error();
  EXPECT_EQ(std::count(s.error().begin(), s.error().end(), '\n'), 10) << s.error();
}

TEST(PipelineSettings, SyntaxErrorsAndMissingFilesNameTheFile) {
  TempFile f("[csv\n");
  const auto s = load_settings(f.path.string());
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().rfind(f.path.string() + ":1: ", 0), 0u) << s.error();
  const auto missing = load_settings("/nonexistent/milltwin.toml");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.error(), "/nonexistent/milltwin.toml: cannot open");
}

TEST(PipelineSettings, FlagValuesAreCheckedNamingTheFlag) {
  milltwin::pipeline::Settings s;
  s.signal.rolling_window_s = 0;
  s.csv.gap_factor = 1;
  s.batch.name.clear();
  std::vector<std::string> errors;
  milltwin::pipeline::validate(s, errors);
  const std::vector<std::string> want = {"signal.rolling_window_s (--window) must be > 0", "csv.gap_factor must be > 1",
                                         "batch.name (--batch) must not be empty"};
  EXPECT_EQ(errors, want);
}
