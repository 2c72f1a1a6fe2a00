// The `milltwin` command as a user runs it: the real executable, real files, a
// real SQLite database read back with the sqlite3 shell.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "milltwin/synth/drive_burst.hpp"

namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

const std::string kMilltwin = std::string(MILLTWIN_BINARY_DIR) + "/bin/milltwin";
const fs::path kData = fs::path(MILLTWIN_SOURCE_DIR) / "data";

struct Outcome {
  int status = -1;
  std::string out, err;
};

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

class CliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() / ("milltwin-cli-" + std::to_string(::getpid()) + "-" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    db_ = (dir_ / "t.db").string();
  }
  void TearDown() override { fs::remove_all(dir_); }

  Outcome run(const std::string& args) {
    const fs::path out = dir_ / "stdout", err = dir_ / "stderr";
    const std::string cmd = kMilltwin + " " + args + " >" + out.string() + " 2>" + err.string() + " </dev/null";
    const int rc = std::system(cmd.c_str());
    Outcome r;
    r.status = WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
    r.out = slurp(out);
    r.err = slurp(err);
    return r;
  }

  std::string sql(const std::string& query) {
    const fs::path out = dir_ / "sql.out";
    const std::string cmd = "sqlite3 -readonly " + db_ + " \"" + query + "\" >" + out.string() + " 2>&1";
    EXPECT_EQ(std::system(cmd.c_str()), 0) << query << ": " << slurp(out);
    std::string s = slurp(out);
    while (!s.empty() && s.back() == '\n') s.pop_back();
    return s;
  }

  std::string write(const std::string& name, const std::string& text) {
    const fs::path p = dir_ / name;
    std::ofstream(p, std::ios::binary) << text;
    return p.string();
  }

  static std::vector<json> json_lines(const std::string& out) {
    std::vector<json> v;
    std::istringstream in(out);
    for (std::string line; std::getline(in, line);)
      if (!line.empty()) v.push_back(json::parse(line));
    return v;
  }

  fs::path dir_;
  std::string db_;
};

}  // namespace

TEST_F(CliTest, ReplayJsonHasTheContractFieldsForEveryFormat) {
  std::string files;
  for (const char* f : {"comma.csv", "semicolon_bom_crlf.csv", "tab_ms.tsv", "no_power_extra_column.csv"})
    files.append(" ").append((kData / "formats" / f).string());
  const Outcome r = run("replay --json --db " + db_ + files);
  ASSERT_EQ(r.status, 0) << r.err;
  const auto lines = json_lines(r.out);
  ASSERT_EQ(lines.size(), 4u) << r.out;
  for (const auto& j : lines) {
    for (const char* key : {"file", "samples", "duration_s", "gaps", "channels", "torque_rpm_law", "torque_rpm_corr"})
      EXPECT_TRUE(j.contains(key)) << key;
    for (const char* ch : {"rpm", "torque_Nm", "power_W"})
      for (const char* stat : {"mean", "std", "min", "max", "period_s"})
        EXPECT_TRUE(j["channels"][ch].contains(stat)) << ch << "." << stat;
    for (const char* key : {"slope_Nm_per_rpm", "intercept_Nm", "r2"}) EXPECT_TRUE(j["torque_rpm_law"].contains(key));
    EXPECT_EQ(j["samples"], 1000);
    EXPECT_NEAR(j["duration_s"].get<double>(), 0.999, 1e-9);
    EXPECT_EQ(j["gaps"], 0);
    // The same burst in every layout: the same indicators.
    EXPECT_NEAR(j["channels"]["rpm"]["mean"].get<double>(), lines[0]["channels"]["rpm"]["mean"].get<double>(), 1e-9);
    EXPECT_NEAR(j["channels"]["power_W"]["mean"].get<double>(), lines[0]["channels"]["power_W"]["mean"].get<double>(), 1e-2);
    // The synthetic drive: torque and speed in opposite phase, along a -0.2 N·m/rpm law.
    EXPECT_LT(j["torque_rpm_corr"].get<double>(), -0.9);
    EXPECT_NEAR(j["torque_rpm_law"]["slope_Nm_per_rpm"].get<double>(), -0.2, 0.03);
    EXPECT_NEAR(j["channels"]["torque_Nm"]["period_s"].get<double>(), 0.15, 0.15 * 0.05);
  }
  EXPECT_NE(r.err.find("ignoring unknown columns: temperature_C"), std::string::npos) << r.err;
  EXPECT_EQ(sql("SELECT count(*) FROM bursts"), "4");
  EXPECT_EQ(sql("SELECT count(*) FROM samples"), "4000");
  EXPECT_EQ(sql("SELECT count(*) FROM indicators"), "12");
}

TEST_F(CliTest, EmbeddedDefaultReplaysTheBundledBatchesAndTrendsReadThem) {
  const Outcome r = run("replay --db " + db_);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("torque-speed law"), std::string::npos);
  EXPECT_EQ(sql("SELECT group_concat(name) FROM (SELECT name FROM batches ORDER BY name)"), "alb4c-400rpm,almgo-400rpm");
  EXPECT_EQ(sql("SELECT count(*) FROM bursts WHERE milling_time_h IS NOT NULL"), "10");

  // Al·MgO is softer than the media: power rises with milling time and means refinement.
  Outcome t = run("trend --json --db " + db_ + " --batch almgo-400rpm");
  ASSERT_EQ(t.status, 0) << t.err;
  json j = json::parse(t.out);
  EXPECT_EQ(j["bursts"].size(), 5u);
  EXPECT_TRUE(j["trends"]["power_W.mean"]["detectable"].get<bool>());
  EXPECT_GT(j["trends"]["power_W.mean"]["slope_per_h"].get<double>(), 0);
  EXPECT_EQ(j["trends"]["power_W.mean"]["verdict"], "rising: consistent with refinement (powder softer than the media work-hardens)");
  // Al·B4C has a harder component: falling is the refinement signature.
  t = run("trend --json --db " + db_ + " --batch alb4c-400rpm");
  ASSERT_EQ(t.status, 0) << t.err;
  j = json::parse(t.out);
  EXPECT_LT(j["trends"]["torque_Nm.mean"]["slope_per_h"].get<double>(), 0);
  EXPECT_EQ(j["trends"]["torque_Nm.mean"]["verdict"], "falling: consistent with refinement (hard particles embedding in the matrix)");
  // The readable table names the same verdicts.
  t = run("trend --db " + db_ + " --batch almgo-400rpm");
  EXPECT_NE(t.out.find("power_W.mean"), std::string::npos);
  EXPECT_NE(t.out.find("consistent with refinement"), std::string::npos);
}

// Files of two folders, no --batch: one batch per folder, named and described by the
// folder as with no FILE, so Al·MgO and Al·B4C get a trend each (not one line across both).
TEST_F(CliTest, FilesOfSeveralFoldersMakeOneBatchPerFolder) {
  const fs::path bursts = fs::path(MILLTWIN_SOURCE_DIR) / "data" / "bursts";
  std::string files;
  for (const char* f : {"almgo-400rpm/almgo_400rpm_t0.25h.csv", "almgo-400rpm/almgo_400rpm_t1.00h.csv",
                        "alb4c-400rpm/alb4c_400rpm_t0.25h.csv", "alb4c-400rpm/alb4c_400rpm_t2.00h.csv"})
    files.append(" ").append((bursts / f).string());
  const Outcome r = run("replay -q --db " + db_ + files);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(sql("SELECT group_concat(name || ':' || n) FROM (SELECT b.name, count(u.id) AS n FROM batches b "
                "JOIN bursts u ON u.batch_id = b.id GROUP BY b.id ORDER BY b.name)"),
            "alb4c-400rpm:2,almgo-400rpm:2");
  EXPECT_EQ(sql("SELECT count(*) FROM batches WHERE name = 'default'"), "0");
  // Named with --batch: one batch, as asked.
  const std::string db2 = db_ + ".one";
  ASSERT_EQ(run("replay -q --db " + db2 + " --batch mixed" + files).status, 0);
  const std::string saved = db_;
  db_ = db2;
  EXPECT_EQ(sql("SELECT group_concat(name) FROM batches"), "mixed");
  db_ = saved;
}

TEST_F(CliTest, FlatBatchSaysNoTrendDetectable) {
  // Cryogenic milling kept the indicators flat: bursts with the same drive at
  // different milling times must not produce an invented trend.
  std::string files;
  std::string times;
  int seed = 7;
  for (const double h : {1.0, 4.0, 8.0, 12.0, 24.0}) {
    milltwin::synth::DriveBurstParams p;
    p.duration_s = 2;
    p.seed = static_cast<std::uint64_t>(seed++);
    const std::string f = (dir_ / ("cryo_" + std::to_string(seed) + ".csv")).string();
    milltwin::synth::write_csv(f, milltwin::synth::synthesize_drive_burst(p));
    files += " " + f;
    times += " --milling-time " + std::to_string(h);
  }
  ASSERT_EQ(run("replay -q --db " + db_ + " --batch cryo" + times + files).status, 0);
  const Outcome t = run("trend --json --db " + db_ + " --batch cryo");
  ASSERT_EQ(t.status, 0) << t.err;
  const json j = json::parse(t.out);
  EXPECT_EQ(j["trends"]["power_W.mean"]["verdict"], "no trend detectable");
  EXPECT_EQ(j["trends"]["rpm.std"]["verdict"], "no trend detectable");
  EXPECT_EQ(sql("SELECT group_concat(milling_time_h) FROM (SELECT milling_time_h FROM bursts ORDER BY id)"), "1.0,4.0,8.0,12.0,24.0");
}

TEST_F(CliTest, ReplayingTheSameFileTwiceDoesNotDuplicateIt) {
  const std::string f = (kData / "formats" / "comma.csv").string();
  ASSERT_EQ(run("replay --json --db " + db_ + " " + f).status, 0);
  const Outcome again = run("replay --json --db " + db_ + " " + f);
  ASSERT_EQ(again.status, 0);
  EXPECT_TRUE(json_lines(again.out).at(0)["already_stored"].get<bool>());
  // A copy under another name has the same content: still one burst.
  fs::copy_file(f, dir_ / "copy.csv");
  ASSERT_EQ(run("replay --db " + db_ + " " + (dir_ / "copy.csv").string()).status, 0);
  EXPECT_EQ(sql("SELECT count(*) FROM bursts"), "1");
  EXPECT_EQ(sql("SELECT count(*) FROM samples"), "1000");
}

TEST_F(CliTest, BadFilesAreRejectedGoodOnesStoredExitTwo) {
  const std::string good = (kData / "formats" / "comma.csv").string();
  const std::string bad = write("bad.csv", "time_s,rpm,torque_Nm\n0,400,4\n0.001,4OO,4\n");
  const std::string empty = write("empty.csv", "");
  const std::string good2 = (kData / "formats" / "tab_ms.tsv").string();
  const Outcome r = run("replay --json --db " + db_ + " " + good + " " + bad + " " + empty + " " + good2);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find(bad + ":3: not a number: '4OO' in column 'rpm'"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(empty + ":1: empty file"), std::string::npos) << r.err;
  EXPECT_EQ(json_lines(r.out).size(), 2u);
  EXPECT_EQ(sql("SELECT count(*) FROM bursts"), "2");
  // The earlier store survives a later run that rejects everything.
  const Outcome r2 = run("replay --db " + db_ + " " + bad);
  EXPECT_EQ(r2.status, 2);
  EXPECT_EQ(sql("SELECT count(*) FROM bursts"), "2");
  EXPECT_EQ(sql("SELECT count(*) FROM samples"), "2000");
}

TEST_F(CliTest, NegativeSpeedWarnsButStores) {
  const std::string f = write("neg.csv", "time_s,rpm,torque_Nm\n0,400,4\n0.001,-2,4\n0.002,400,4\n0.003,400,4\n");
  const Outcome r = run("replay --db " + db_ + " " + f);
  EXPECT_EQ(r.status, 0);
  EXPECT_NE(r.err.find("warning: " + f + ":3: negative speed -2 rpm"), std::string::npos) << r.err;
  EXPECT_EQ(sql("SELECT count(*) FROM bursts"), "1");
}

TEST_F(CliTest, GapsAreStoredAsGaps) {
  std::string text = "t_ms,rpm,torque_Nm,power_W\n";
  for (int i = 0; i < 2000; ++i)
    if (i < 500 || i >= 520) text += std::to_string(i) + ",400,4,167\n";
  const Outcome r = run("replay --json --db " + db_ + " " + write("gap.csv", text));
  ASSERT_EQ(r.status, 0) << r.err;
  const json j = json_lines(r.out).at(0);
  EXPECT_EQ(j["gaps"], 1);
  EXPECT_EQ(j["missing_samples"], 20);
  EXPECT_EQ(j["samples"], 1980);
  EXPECT_EQ(sql("SELECT missing_samples, t_start_s, t_end_s FROM gaps"), "20|0.499|0.52");
  EXPECT_EQ(sql("SELECT gaps, missing_samples FROM bursts"), "1|20");
}

TEST_F(CliTest, UsageErrorsExitOne) {
  EXPECT_EQ(run("replay --no-such-flag").status, 1);
  // A path that cannot be read is a per-file rejection (exit 2), not a usage error.
  const Outcome missing = run("replay --db " + db_ + ".other /no/such/file.csv");
  EXPECT_EQ(missing.status, 2);
  EXPECT_NE(missing.err.find("rejected: /no/such/file.csv: cannot open: No such file or directory"), std::string::npos)
      << missing.err;
  EXPECT_EQ(run("").status, 1);
  EXPECT_EQ(run("trend --db " + db_).status, 1);  // --batch is required
  const std::string f = (kData / "formats" / "comma.csv").string();
  const Outcome r = run("replay --db " + db_ + " --milling-time 1 --milling-time 2 --milling-time 3 " + f + " " + f);
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("3 --milling-time values for 2 files"), std::string::npos) << r.err;
  const Outcome help = run("replay --help");
  EXPECT_EQ(help.status, 0);
  EXPECT_NE(help.out.find("--milling-time"), std::string::npos);
  EXPECT_FALSE(fs::exists(db_));  // no run created a database
}

TEST_F(CliTest, ConfigKeysApplyAndBadKeysAreNamed) {
  const std::string f = (kData / "formats" / "comma.csv").string();
  const std::string cfg = write("c.toml", "[store]\nraw_samples = false\n[batch]\nname = \"lab\"\nmaterial = \"Al-MgO\"\n"
                                          "powder_mass_g = 50\npowder_vs_media = \"softer\"\n[signal]\nrolling_window_s = 0.5\n");
  const Outcome r = run("replay --json --config " + cfg + " --db " + db_ + " " + f);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(json_lines(r.out).at(0)["rolling_window_samples"], 500);
  EXPECT_EQ(sql("SELECT count(*) FROM samples"), "0");
  EXPECT_EQ(sql("SELECT name, material, powder_mass_g, powder_vs_media FROM batches"), "lab|Al-MgO|50.0|softer");
  // Flags beat the config.
  const Outcome r2 = run("replay --json --config " + cfg + " --window 0.25 --db " + db_ + " --batch other " +
                     (kData / "formats" / "tab_ms.tsv").string());
  ASSERT_EQ(r2.status, 0) << r2.err;
  EXPECT_EQ(json_lines(r2.out).at(0)["rolling_window_samples"], 250);
  EXPECT_EQ(json_lines(r2.out).at(0)["batch"], "other");

  const std::string typo = write("typo.toml", "[csv]\ngap_factor = 2\ndelimter = \";\"\n");
  const Outcome bad = run("replay --config " + typo + " --db " + db_ + " " + f);
  EXPECT_EQ(bad.status, 1);
  EXPECT_NE(bad.err.find(typo + ":3: csv.delimter is an unknown key"), std::string::npos) << bad.err;
  const std::string range = write("range.toml", "[csv]\ngap_factor = 0.5\n");
  const Outcome bad2 = run("replay --config " + range + " --db " + db_ + " " + f);
  EXPECT_EQ(bad2.status, 1);
  EXPECT_NE(bad2.err.find(range + ":2: csv.gap_factor must be > 1, got 0.5"), std::string::npos) << bad2.err;
  const std::string syntax = write("syntax.toml", "[csv\n");
  EXPECT_EQ(run("replay --config " + syntax + " " + f).status, 1);
  // The shipped example config is valid.
  EXPECT_EQ(run("replay -q --config " + (fs::path(MILLTWIN_SOURCE_DIR) / "configs" / "milltwin.toml").string() +
                " --db " + db_ + " " + f).status, 0);
}

TEST_F(CliTest, ColumnFlagsOverrideDetection) {
  const std::string f = write("de.csv", "zeit;drehzahl;moment\n0;400;4\n1;401;4\n2;402;4\n");
  const Outcome r = run("replay --json --db " + db_ + " --delimiter ';' --time-column zeit --time-unit ms "
                    "--rpm-column drehzahl --torque-column moment " + f);
  ASSERT_EQ(r.status, 0) << r.err;
  const json j = json_lines(r.out).at(0);
  EXPECT_NEAR(j["duration_s"].get<double>(), 0.002, 1e-12);
  EXPECT_TRUE(j["power_computed"].get<bool>());
}

TEST_F(CliTest, KillNineDuringReplayLosesNoAcknowledgedBurst) {
  // Bursts printed on stdout are committed. Kill the writer mid-run; the database
  // stays intact and holds every burst it printed.
  std::string files;
  for (int i = 0; i < 40; ++i) {
    milltwin::synth::DriveBurstParams p;
    p.seed = static_cast<std::uint64_t>(100 + i);
    p.duration_s = 5;
    const std::string f = (dir_ / std::to_string(i)).string() + ".csv";
    milltwin::synth::write_csv(f, milltwin::synth::synthesize_drive_burst(p));
    files += " " + f;
  }
  const fs::path out = dir_ / "kill.out";
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    const std::string cmd = "exec " + kMilltwin + " replay --json -q --db " + db_ + files + " >" + out.string();
    ::execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  // Wait until a few bursts are acknowledged, then kill -9.
  for (int i = 0; i < 600 && json_lines(slurp(out)).size() < 3; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  ::kill(pid, SIGKILL);
  int status = 0;
  ::waitpid(pid, &status, 0);
  const auto acknowledged = json_lines(slurp(out));
  ASSERT_GE(acknowledged.size(), 3u);
  EXPECT_EQ(sql("PRAGMA integrity_check"), "ok");
  for (const auto& j : acknowledged)
    EXPECT_EQ(sql("SELECT samples FROM bursts WHERE id = " + std::to_string(j["burst_id"].get<long long>())),
              std::to_string(j["samples"].get<long long>()));
  // Every stored burst is whole.
  EXPECT_EQ(sql("SELECT count(*) FROM bursts b WHERE samples != (SELECT count(*) FROM samples s WHERE s.burst_id = b.id)"), "0");
}

// A named channel read by `replay --channel`: its indicators in --json and the store, and
// its trend across the batch in `milltwin trend` like any indicator's (5 °C per hour here:
// the vial is 25, 30 and 35 °C after 1, 2 and 3 h of milling).
TEST_F(CliTest, ReplayedChannelsAreStoredAndTrendLikeAnyIndicator) {
  std::string files;
  for (int h = 1; h <= 3; ++h) {
    std::string text = "time_s,rpm,torque_Nm,vial_temperature_C\n";
    for (int i = 0; i < 500; ++i) {
      char row[96];
      std::snprintf(row, sizeof row, "%.3f,%.3f,4,%.2f\n", i * 0.001, 400 + (i % 2 ? 1.0 : -1.0),
                    20 + 5.0 * h + (i % 2 ? 0.5 : -0.5));
      text += row;
    }
    files.append(" ").append(write("burst_t" + std::to_string(h) + "h.csv", text));
  }
  const Outcome r = run("replay --json --batch warm --channel vial_temperature_C --db " + db_ + files);
  ASSERT_EQ(r.status, 0) << r.err;
  const auto lines = json_lines(r.out);
  ASSERT_EQ(lines.size(), 3u);
  EXPECT_EQ(lines[1]["channels"]["vial_temperature_C"]["unit"], "C");
  EXPECT_DOUBLE_EQ(lines[1]["channels"]["vial_temperature_C"]["mean"].get<double>(), 30.0);
  EXPECT_DOUBLE_EQ(lines[1]["channels"]["vial_temperature_C"]["max"].get<double>(), 30.5);
  EXPECT_EQ(sql("SELECT count(*) FROM channel_indicators WHERE channel = 'vial_temperature_C' AND unit = 'C'"), "3");
  EXPECT_EQ(sql("SELECT count(*) FROM channel_samples"), "1500");

  const Outcome t = run("trend --json --db " + db_ + " --batch warm");
  ASSERT_EQ(t.status, 0) << t.err;
  const json j = json::parse(t.out);
  const auto& tr = j["trends"]["vial_temperature_C.mean"];
  EXPECT_NEAR(tr["slope_per_h"].get<double>(), 5.0, 1e-9);
  EXPECT_TRUE(tr["detectable"].get<bool>());
  EXPECT_EQ(tr["verdict"], "rising");  // not read as refinement: not a drive channel
  EXPECT_NEAR(j["bursts"][2]["vial_temperature_C.mean"].get<double>(), 35.0, 1e-9);
  EXPECT_TRUE(j["trends"].contains("vial_temperature_C.std"));

  // A file without the column asked for is rejected naming it; the others are stored.
  const std::string plain = write("plain_t4h.csv", "time_s,rpm,torque_Nm\n0,400,4\n0.001,401,4\n");
  const Outcome bad = run("replay --batch warm --channel vial_temperature_C --db " + db_ + " " + plain);
  EXPECT_EQ(bad.status, 2) << bad.err;
  EXPECT_NE(bad.err.find(plain + ":1: missing channel column 'vial_temperature_C'"), std::string::npos) << bad.err;
}
