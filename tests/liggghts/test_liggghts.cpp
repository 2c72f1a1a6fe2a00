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

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

const std::string kSrc = MILLTWIN_SOURCE_DIR;
const std::string kMilltwin = std::string(MILLTWIN_BINARY_DIR) + "/bin/milltwin";
const std::string kAttritor = kSrc + "/configs/mills/attritor-400rpm.toml";
// 129 balls, 5 ms spin-up, three windows of 5 ms: 20 ms in all
const std::string kSmall =
    " --set balls.count=129 --set run.spinup_s=0.005 --set run.windows=3 --set run.window_s=0.005";

std::string sh(const std::string& cmd, int* status = nullptr) {
  std::string out;
  FILE* p = popen(cmd.c_str(), "r");
  char buf[4096];
  std::size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  const int st = pclose(p);
  if (status) *status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return out;
}

fs::path fresh_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("milltwin-lig-" + std::to_string(::getpid()) + "-" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

bool have(const std::string& prog) { return sh("command -v " + prog + " >/dev/null 2>&1 && echo yes") == "yes\n"; }

}  // namespace

TEST(LiggghtsExport, RefusesResponsiveImpellerAndMovingVials) {
  const fs::path d = fresh_dir("refuse");
  int st = -1;
  std::string out = sh(kMilltwin + " dem export --liggghts " + (d / "r").string() + " " + kSrc +
                           "/configs/mills/attritor-responsive-400rpm.toml 2>&1",
                       &st);
  EXPECT_EQ(st, 1);
  EXPECT_NE(out.find("attritor-responsive-400rpm.toml: impeller.drive = \"responsive\" cannot be exported"),
            std::string::npos) << out;
  EXPECT_NE(out.find("move/mesh only prescribes"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(d / "r" / "in.milltwin"));
  out = sh(kMilltwin + " dem export --liggghts " + (d / "p").string() + " " + kSrc +
               "/configs/mills/planetary-300rpm.toml 2>&1",
           &st);
  EXPECT_EQ(st, 1);
  EXPECT_NE(out.find("only the attritor exports"), std::string::npos) << out;
  out = sh(kMilltwin + " dem import --liggghts " + (d / "nothing").string() + " 2>&1", &st);
  EXPECT_EQ(st, 1);
  EXPECT_NE(out.find("milltwin-export.json: not found"), std::string::npos) << out;
  fs::remove_all(d);
}

TEST(LiggghtsExport, RoundTripUnderMpiOnTwoRanks) {
  if (!have("liggghts") || !have("mpirun")) {
    std::fprintf(stderr,
                 "\n*** SKIPPED: the LIGGGHTS round trip needs Debian's liggghts and openmpi-bin "
                 "(scripts/deps.sh installs them) ***\n\n");
    GTEST_SKIP() << "liggghts or mpirun not installed";
  }
  const fs::path d = fresh_dir("trip");
  const std::string env = "XDG_CACHE_HOME=" + (d / "cache").string() + " ";
  int st = -1;
  std::string out = sh(env + kMilltwin + " dem export --liggghts " + (d / "deck").string() + " " + kAttritor + kSmall +
                           " --stl-sides 8 --stl-rings 1 2>&1",
                       &st);
  ASSERT_EQ(st, 0) << out;
  for (const char* f : {"in.milltwin", "bed.data", "impeller.stl", "milltwin-export.json"})
    EXPECT_TRUE(fs::exists(d / "deck" / f)) << f;
  // as root, OpenMPI wants both of these; yielding keeps two ranks usable on a busy machine
  const std::string mpi_env = "OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_mpi_yield_when_idle=1 ";
  out = sh("cd " + (d / "deck").string() + " && " + mpi_env +
               "mpirun -np 2 --oversubscribe liggghts -in in.milltwin > liggghts.out 2>&1; echo rc=$?; tail -5 liggghts.out");
  ASSERT_NE(out.find("rc=0"), std::string::npos) << out;
  out = sh(kMilltwin + " dem import --liggghts " + (d / "deck").string() + " --json", &st);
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
  const json ours = json::parse(sh(env + kMilltwin + " dem run " + kAttritor + kSmall +
                                   " --set contact.rolling_model=relative --json 2>/dev/null"));
  const double p_lig = j["drive_power_W"]["mean"].get<double>(), p_ours = ours["drive_power_W"]["mean"].get<double>();
  EXPECT_GT(p_lig, 0);
  EXPECT_GT(p_ours, 0);
  EXPECT_LT(p_lig / p_ours, 10.0) << "LIGGGHTS " << p_lig << " W, milltwin " << p_ours << " W";
  EXPECT_GT(p_lig / p_ours, 0.1) << "LIGGGHTS " << p_lig << " W, milltwin " << p_ours << " W";
  fs::remove_all(d);
}
