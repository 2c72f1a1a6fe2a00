// The run queue against real executors: `milltwin` processes on this machine and a real
// one-node Slurm cluster (slurmctld + slurmd + munged on localhost, slurm_cluster.sh),
// started and stopped here. Each claim is a comparison of results: the same job gives the
// same numbers whichever executor ran it, and a task killed by scancel comes back.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>
#include <string>
#include <thread>

#include "milltwin/runqueue/runqueue.hpp"

#include "../common/shell.hpp"
#include "../common/sanitizers.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

const std::string kSrc = MILLTWIN_SOURCE_DIR;
const std::string kMilltwin = std::string(MILLTWIN_BINARY_DIR) + "/bin/milltwin";


fs::path fresh_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("milltwin-rq-" + std::to_string(::getpid()) + "-" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

// A short shaker ensemble (a second of wall per seed): the job the comparisons run.
const std::string kShaker = kSrc + "/configs/mills/shaker-1054rpm.toml";
const std::string kShort = " --set run.windows=2 --set run.window_s=0.02 --set run.spinup_s=0.02";

// The physics of an ensemble's JSON: everything but wall times and whether a settled state
// was reused (which depends on the cache, not on the run).
json physics(json j) {
  j.erase("wall_s");
  j.erase("settled_reused");
  if (j.contains("ensemble")) j["ensemble"].erase("wall_s");
  return j;
}

json run_json(const std::string& cmd) {
  int st = -1;
  const std::string out = testshell::run(cmd, &st);
  EXPECT_EQ(st, 0) << cmd << "\n" << out;
  try {
    return json::parse(out);
  } catch (const std::exception& e) {
    ADD_FAILURE() << cmd << ": not JSON: " << e.what() << "\n" << out;
    return json();
  }
}

}  // namespace

TEST(RunQueue, FingerprintCoversKeyTextAndEveryArgument) {
  milltwin::runqueue::Job a{{"dem", "run", "x.toml"}, "text", "a"};
  milltwin::runqueue::Job b = a;
  EXPECT_EQ(a.fingerprint(), b.fingerprint());
  b.args.back() = "y.toml";
  EXPECT_NE(a.fingerprint(), b.fingerprint());
  b = a;
  b.key_text = "other text";
  EXPECT_NE(a.fingerprint(), b.fingerprint());
  b = a;
  b.args = {"dem", "runx.toml"};  // argument boundaries count
  EXPECT_NE(a.fingerprint(), b.fingerprint());
  EXPECT_EQ(a.fingerprint().size(), 16u);
}

TEST(RunQueue, SettingsFileErrorsNameFileLineAndKey) {
  const fs::path d = fresh_dir("settings");
  {
    std::ofstream(d / "q.toml") << "[runqueue]\nexecutor = \"slurm\"\nmax_retries = -3\n";
  }
  milltwin::runqueue::Settings s;
  const auto e = milltwin::runqueue::load_settings((d / "q.toml").string(), s);
  ASSERT_TRUE(e.has_value());
  EXPECT_NE(e->find("q.toml:3: runqueue.max_retries"), std::string::npos) << *e;
  {
    std::ofstream(d / "q.toml") << "[runqueue]\nexecuter = \"slurm\"\n";
  }
  const auto e2 = milltwin::runqueue::load_settings((d / "q.toml").string(), s);
  ASSERT_TRUE(e2.has_value());
  EXPECT_NE(e2->find("q.toml:2: runqueue.executer is an unknown key"), std::string::npos) << *e2;
  s = {};
  s.executor = "slurm";
  const auto e3 = milltwin::runqueue::validate(s);
  ASSERT_TRUE(e3.has_value());
  EXPECT_NE(e3->find("work_dir"), std::string::npos) << *e3;
  // the CLI refuses an unknown executor, exit 1
  int st = -1;
  testshell::run(kMilltwin + " dem run " + kShaker + " --seeds 2 --executor pbs 2>&1", &st);
  EXPECT_EQ(st, 1);
  fs::remove_all(d);
}

// On a machine without Slurm the README's `--executor slurm --work-dir DIR` stops before it
// writes anything: DIR (the README's was /shared/mt, at the filesystem root) stays absent.
TEST(RunQueue, SlurmWithoutSbatchWritesNothing) {
  const fs::path d = fresh_dir("no-sbatch");
  fs::create_directories(d / "empty-path");
  int st = -1;
  const std::string out = testshell::run("env PATH=" + (d / "empty-path").string() + " " + kMilltwin + " dem run " +
                                             kShaker + " --seeds 2 --executor slurm --work-dir " +
                                             (d / "shared" / "mt").string() + " 2>&1",
                                         &st);
  EXPECT_NE(st, 0) << out;
  EXPECT_NE(out.find("needs a Slurm cluster: sbatch is not on PATH"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(d / "shared")) << out;
  fs::remove_all(d);
}

// The local executor (milltwin processes) against the in-process ensemble: same numbers,
// and a second ask is answered from the result cache.
TEST(RunQueue, LocalExecutorEqualsInProcessEnsembleAndCaches) {
  const fs::path d = fresh_dir("local");
  const std::string env = "XDG_CACHE_HOME=" + (d / "cache").string() + " ";
  const json in_process = run_json(env + kMilltwin + " dem run " + kShaker + " --seeds 3 --json" + kShort);
  const json local = run_json(env + kMilltwin + " dem run " + kShaker + " --seeds 3 --json --executor local" + kShort);
  ASSERT_TRUE(in_process.contains("ensemble"));
  EXPECT_EQ(physics(in_process), physics(local));
  EXPECT_EQ(in_process["ensemble"]["seed_values"], json({1, 2, 3}));
  std::size_t cached = 0;
  for (const auto& f : fs::directory_iterator(d / "cache" / "milltwin" / "runs"))
    cached += f.path().extension() == ".json";
  EXPECT_EQ(cached, 3u);
  const json again = run_json(env + kMilltwin + " dem run " + kShaker + " --seeds 3 --json --executor local" + kShort);
  EXPECT_EQ(physics(again), physics(local));
  fs::remove_all(d);
}

// ---- a real Slurm ----

class Slurm : public ::testing::Test {
 protected:
  static fs::path cluster_;
  static std::string skip_;
  static void SetUpTestSuite() {
    cluster_ = fresh_dir("slurm");
    int st = -1;
    const std::string out =
        testshell::run(kSrc + "/tests/runqueue/slurm_cluster.sh start " + cluster_.string() + " 2>&1", &st);
    if (st == 77) {
      skip_ = out;
      std::fprintf(stderr,
                   "\n**************************************************************\n"
                   "*** SKIPPED: the Slurm tests need Debian's slurm-wlm and munge\n"
                   "*** (scripts/deps.sh installs them): %s"
                   "**************************************************************\n\n",
                   out.c_str());
      return;
    }
    ASSERT_EQ(st, 0) << out;
    ::setenv("SLURM_CONF", (cluster_ / "slurm.conf").c_str(), 1);
  }
  static void TearDownTestSuite() {
    testshell::run(kSrc + "/tests/runqueue/slurm_cluster.sh stop " + cluster_.string() + " 2>&1");
    fs::remove_all(cluster_);
  }
  void SetUp() override {
    if (!skip_.empty()) GTEST_SKIP() << "slurm-wlm/munge not installed: " << skip_;
  }
};
fs::path Slurm::cluster_;
std::string Slurm::skip_;

TEST_F(Slurm, JobArrayResultsEqualLocalOnes) {
  const fs::path d = fresh_dir("slurm-eq");
  const std::string local_env = "XDG_CACHE_HOME=" + (d / "cache-local").string() + " ";
  const std::string slurm_env = "XDG_CACHE_HOME=" + (d / "cache-slurm").string() + " ";
  const json local = run_json(local_env + kMilltwin + " dem run " + kShaker + " --seeds 3 --json --executor local" + kShort);
  int st = -1;
  const std::string cmd = slurm_env + kMilltwin + " dem run " + kShaker + " --seeds 3 --json --executor slurm --work-dir " +
                          (d / "work").string() + " --slurm-partition test --slurm-time 00:05:00" + kShort;
  const std::string out = testshell::run(cmd + " 2>" + (d / "stderr.txt").string(), &st);
  ASSERT_EQ(st, 0) << out;
  EXPECT_EQ(physics(local), physics(json::parse(out)));
  // one array of three tasks, run by the batch script the queue wrote
  std::ifstream in(d / "stderr.txt");
  const std::string err((std::istreambuf_iterator<char>(in)), {});
  EXPECT_NE(err.find("submitted 3 task(s) as Slurm job array"), std::string::npos) << err;
  EXPECT_TRUE(fs::exists(d / "work" / "milltwin-array.sh"));
  fs::remove_all(d);
}

// The shipped experiments, each twin shortened to one short seed (the same twin.set in both), through
// Slurm and in this process: the same cross-mill table.
TEST_F(Slurm, ScaleupOverShippedExperimentsEqualsLocal) {
  MILLTWIN_SKIP_UNDER_SANITIZERS("a scale-up of every shipped experiment via Slurm, 10 min under ASan");
  const fs::path d = fresh_dir("slurm-scaleup");
  fs::create_directories(d / "experiments");
  for (const auto& f : fs::directory_iterator(kSrc + "/configs/experiments")) {
    if (!f.is_regular_file()) continue;  // recipes/: the two-step example, not a one-mill experiment
    std::ifstream in(f.path());
    std::string text((std::istreambuf_iterator<char>(in)), {});
    // the mill file by absolute path; a short measuring time
    text = std::regex_replace(text, std::regex("config = \"\\.\\./mills/"), "config = \"" + kSrc + "/configs/mills/");
    ASSERT_NE(text.find("[twin]"), std::string::npos) << f.path();
    ASSERT_EQ(text.find("set ="), std::string::npos) << f.path() << " has a twin.set already";
    text = std::regex_replace(text, std::regex("\\[twin\\][^\n]*\n"),
                              "[twin]\nset = [\"run.windows=2\", \"run.window_s=0.01\", \"run.spinup_s=0.01\"]\n"
                              "target_sem = 0\n");  // one seed each (the files converge ensembles by default)
    std::ofstream(d / "experiments" / f.path().filename()) << text;
  }
  const std::string local_env = "XDG_CACHE_HOME=" + (d / "cache-local").string() + " ";
  int st = -1;
  const std::string local = testshell::run(local_env + kMilltwin + " scaleup --cross " + (d / "experiments").string() + " 2>&1 >" +
                               (d / "local.txt").string() + " && cat " + (d / "local.txt").string(), &st);
  ASSERT_EQ(st, 0) << local;
  // the settled states travel (they are inputs, not results); the results do not
  fs::create_directories(d / "cache-slurm" / "milltwin");
  for (const auto& f : fs::directory_iterator(d / "cache-local" / "milltwin"))
    if (f.path().filename().string().rfind("settled-", 0) == 0)
      fs::copy_file(f.path(), d / "cache-slurm" / "milltwin" / f.path().filename());
  const std::string slurm_env = "XDG_CACHE_HOME=" + (d / "cache-slurm").string() + " ";
  const std::string slurm = testshell::run(slurm_env + kMilltwin + " scaleup --cross " + (d / "experiments").string() +
                                   " --executor slurm --work-dir " + (d / "work").string() + " 2>" +
                                   (d / "stderr.txt").string(), &st);
  ASSERT_EQ(st, 0) << slurm;
  std::ifstream in(d / "local.txt");
  const std::string local_table((std::istreambuf_iterator<char>(in)), {});
  EXPECT_FALSE(local_table.empty());
  EXPECT_EQ(local_table, slurm);
  std::ifstream e(d / "stderr.txt");
  const std::string err((std::istreambuf_iterator<char>(e)), {});
  EXPECT_NE(err.find("as Slurm job array"), std::string::npos) << err;
  fs::remove_all(d);
}

// A task killed by scancel while it runs is resubmitted, and the ensemble still equals the
// local one.
TEST_F(Slurm, TaskKilledByScancelIsResubmitted) {
  MILLTWIN_SKIP_UNDER_SANITIZERS("seconds-long tasks on Slurm, 6 min under ASan");
  const fs::path d = fresh_dir("slurm-scancel");
  // long enough (seconds of wall) that the task is still running when scancel reaches it
  const std::string longer = " --set run.windows=2 --set run.window_s=1.0 --set run.spinup_s=0.05";
  const std::string local_env = "XDG_CACHE_HOME=" + (d / "cache-local").string() + " ";
  const json local = run_json(local_env + kMilltwin + " dem run " + kShaker + " --seeds 2 --json --executor local" + longer);
  const std::string slurm_env = "XDG_CACHE_HOME=" + (d / "cache-slurm").string() + " ";
  const std::string cmd = slurm_env + kMilltwin + " dem run " + kShaker + " --seeds 2 --json --executor slurm --work-dir " +
                          (d / "work").string() + " --max-retries 2" + longer + " >" + (d / "out.json").string() +
                          " 2>" + (d / "stderr.txt").string();
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    ::execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  // The first task whose milltwin has started is cancelled. Not merely "R" in squeue: a
  // task cancelled in the first ~0.1 s after its launch can escape the signal (slurmstepd
  // has not yet tracked the script's processes under proctrack/linuxproc) and run to the
  // end unseen, which is no test of resubmission. The batch script opens its result file
  // (results/.FP.ARRAYJOB.TASK.tmp) just before it starts milltwin.
  std::string victim;
  const auto started = [&](const std::string& task) {
    const auto us = task.find('_');
    if (us == std::string::npos || !fs::is_directory(d / "work" / "results")) return false;
    const std::string suffix = "." + task.substr(0, us) + "." + task.substr(us + 1) + ".tmp";
    for (const auto& f : fs::directory_iterator(d / "work" / "results")) {
      const std::string n = f.path().filename().string();
      if (n.size() > suffix.size() && n.compare(n.size() - suffix.size(), suffix.size(), suffix) == 0) return true;
    }
    return false;
  };
  const auto t0 = std::chrono::steady_clock::now();
  while (victim.empty() && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(60)) {
    std::istringstream q(testshell::run("squeue -h -r -n milltwin -t R -o '%i' 2>/dev/null"));
    for (std::string task; victim.empty() && q >> task;)
      if (started(task)) victim = task;
    if (victim.empty()) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ASSERT_FALSE(victim.empty()) << "no task of the array was seen running milltwin";
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // milltwin is past its exec
  int st = -1;
  testshell::run("scancel " + victim, &st);
  EXPECT_EQ(st, 0);
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  std::ifstream e(d / "stderr.txt");
  const std::string err((std::istreambuf_iterator<char>(e)), {});
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << err;
  EXPECT_NE(err.find("resubmitting"), std::string::npos) << "cancelled " << victim << "\n" << err;
  EXPECT_NE(err.find("(resubmission)"), std::string::npos) << err;
  std::ifstream o(d / "out.json");
  EXPECT_EQ(physics(local), physics(json::parse(o)));
  fs::remove_all(d);
}

// ---- calibrate drive through Slurm ----

// One evaluation of the quick drive fit (--max-wall 0.5 stops after the first), its two seeds
// in this process and as a Slurm job array: the same figures, bit for bit. (The settled fills
// travel, as inputs; the results do not. tests/calibrate compares a freshly settled fill's
// run with a reused one's.)
TEST_F(Slurm, CalibrateDriveEvaluationEqualsInProcess) {
  MILLTWIN_SKIP_UNDER_SANITIZERS("two drive fits, one through Slurm, over 4 min under ASan");
  const fs::path d = fresh_dir("slurm-calibrate");
  const std::string fit = " calibrate drive " + kSrc + "/data/bursts/calibration/twin-load-0.45kg/twin_load0.45kg.csv" +
                          " --config " + kSrc + "/configs/mills/attritor-responsive-400rpm.toml" +
                          " --fit impeller.inertia_kg_m2=4e-5:2.4e-4 --quick --max-wall 0.5 --json -q --svg " +
                          (d / "fit.svg").string();
  json here = run_json("XDG_CACHE_HOME=" + (d / "cache-here").string() + " " + kMilltwin + fit + " --threads 2");
  fs::create_directories(d / "cache-slurm" / "milltwin");
  for (const auto& f : fs::directory_iterator(d / "cache-here" / "milltwin"))
    if (f.path().filename().string().rfind("settled-", 0) == 0)
      fs::copy_file(f.path(), d / "cache-slurm" / "milltwin" / f.path().filename());
  int st = -1;
  const std::string out = testshell::run("XDG_CACHE_HOME=" + (d / "cache-slurm").string() + " " + kMilltwin + fit +
                                             " --executor slurm --work-dir " + (d / "work").string() + " 2>" +
                                             (d / "stderr.txt").string(), &st);
  std::ifstream e(d / "stderr.txt");
  const std::string err((std::istreambuf_iterator<char>(e)), {});
  ASSERT_EQ(st, 0) << out << err;
  json slurm = json::parse(out);
  EXPECT_EQ(slurm["queue"]["executor"], "slurm");
  EXPECT_EQ(slurm["queue"]["jobs"].get<int>(), 2);
  for (json* j : {&here, &slurm}) {
    j->erase("wall_s");
    j->erase("queue");
  }
  EXPECT_EQ(here, slurm);
  EXPECT_NE(err.find("submitted 2 task(s) as Slurm job array"), std::string::npos) << err;
  fs::remove_all(d);
}

// ---- [runqueue] tables in the files the commands read ----

// A mill file's [runqueue] table sends dem run's seeds to the queue by itself (the same
// physics as in this process); an experiment file's is checked (FILE:LINE: key) by scaleup
// whether or not its twin runs.
TEST(RunQueue, TablesInMillAndExperimentFiles) {
  const fs::path d = fresh_dir("tables");
  const std::string env = "XDG_CACHE_HOME=" + (d / "cache").string() + " ";
  {
    std::ifstream in(kShaker);
    std::ofstream(d / "shaker.toml") << in.rdbuf() << "\n[runqueue]\nexecutor = \"local\"\n";
  }
  json here = run_json(env + kMilltwin + " dem run " + kShaker + " --seeds 2 --json" + kShort);
  json queued = run_json(env + kMilltwin + " dem run " + (d / "shaker.toml").string() + " --seeds 2 --json" + kShort);
  for (json* j : {&here, &queued}) j->erase("source");  // the two files' paths
  EXPECT_EQ(physics(here), physics(queued));
  std::size_t results = 0;
  for (const auto& f : fs::directory_iterator(d / "cache" / "milltwin" / "runs")) results += f.path().extension() == ".json";
  EXPECT_EQ(results, 2u);  // the two seeds ran as jobs
  std::ofstream(d / "ref.toml") << "[experiment]\nname = \"ref\"\npowder_mass_g = 50\ntime_h = 2\n"
                                   "[twin]\ndissipated_W = 10\n[runqueue]\nexecutor = \"local\"\nexecuter = \"slurm\"\n";
  std::ofstream(d / "tgt.toml") << "[experiment]\nname = \"tgt\"\npowder_mass_g = 30\n[twin]\ndissipated_W = 20\n";
  int st = -1;
  const std::string bad = testshell::run(kMilltwin + " scaleup --reference " + (d / "ref.toml").string() + " " +
                                             (d / "tgt.toml").string() + " 2>&1", &st);
  EXPECT_EQ(st, 1);
  EXPECT_NE(bad.find("ref.toml:9: runqueue.executer is an unknown key"), std::string::npos) << bad;
  std::ofstream(d / "ref.toml") << "[experiment]\nname = \"ref\"\npowder_mass_g = 50\ntime_h = 2\n"
                                   "[twin]\ndissipated_W = 10\n[runqueue]\nexecutor = \"local\"\n";
  const std::string good = testshell::run(kMilltwin + " scaleup --reference " + (d / "ref.toml").string() + " " +
                                              (d / "tgt.toml").string() + " 2>&1", &st);
  EXPECT_EQ(st, 0) << good;
  fs::remove_all(d);
}
