// bench_dem: throughput of milltwin::dem on a dense, driven bed (docs/science.md §4
// attritor: 9.5 mm steel balls, 101.6 mm vial, four-bar impeller at 400 rpm, 1 µs steps)
// and on the same scene scaled up in ball count. A program, not a test: it prints figures.
//
//   bench_dem                      the attritor (514 balls) and the scaled series, 1 and 2 threads
//   bench_dem --attritor-only      only the 514-ball figures
//   bench_dem --scaling-only       only the scaled series
//   bench_dem --export DIR         settle the 514-ball bed, write DIR/bed.data (LAMMPS data
//                                  file) and DIR/impeller_angle.txt, then run our engine on
//                                  the same span as bench/dem_liggghts.sh runs LIGGGHTS
//   --run-ms T  --settle-ms T  --sizes a,b,c  --threads a,b  --skin-mm S
//   --rolling-model own|relative   the ball–ball rolling torque (SimulationSettings::rolling_model)
//   --mu-r X                       rolling friction of both ball–ball and ball–wall (default 0.05)
//   --seed N                       the lattice's jitter and initial velocities (another start state)
//   --blocks N                     export run: also the impeller power of N equal blocks, their
//                                  mean and standard error (std / sqrt(N))
//   --force-parallel               use the team even below SimulationSettings::min_parallel_items
//                                  (by default scenes under 16384 balls + pairs step on one thread)
//   --profile                      after each measured run, where a step's time went: wall time
//                                  per stage and thread (us per step), barrier waits, CPU time
//                                  (Simulation::set_step_profile; the same bits)
//   --ball-steps X                 the scaled series' measured span in ball-steps (default 5e7;
//                                  at least 500 steps)
//   --team-always                  no adaptive team: a team of more than one thread steps every
//                                  step (SimulationSettings::adaptive_team = false)
//   --cache DIR                    where the scaled series keeps its settled beds (default
//                                  bench-cache): each size is settled once (--settle-scaled-ms,
//                                  default 100 ms from the lattice) and later runs start from it
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "milltwin/dem/dem.hpp"

using namespace milltwin::dem;

namespace {

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

struct Figures {
  double wall_s = 0, sim_s = 0, ball_steps_per_s = 0, contacts_per_s = 0, mean_contacts = 0, impeller_power_W = 0;
};

double g_skin_m = 0;  // 0: the engine's default
bool g_force_parallel = false;
bool g_profile = false;
bool g_team_always = false;
RollingModel g_rolling = RollingModel::own;
double g_mu_r = -1;  // < 0: the bed's default
std::uint64_t g_seed = 0;  // 0: the bed's default

StirredBed make(int balls, int threads, const StirredBedSettings* from = nullptr) {
  StirredBedSettings s = from ? *from : attritor_bed(balls);
  s.simulation.threads = threads;
  if (g_skin_m > 0) s.simulation.skin_m = g_skin_m;
  if (g_force_parallel) s.simulation.min_parallel_items = 0;
  if (g_team_always) s.simulation.adaptive_team = false;
  s.simulation.rolling_model = g_rolling;
  if (g_mu_r >= 0) s.ball_ball.rolling_friction = s.ball_wall.rolling_friction = g_mu_r;
  if (g_seed > 0) s.seed = g_seed;
  auto bed = make_stirred_bed(s);
  if (!bed) {
    std::fprintf(stderr, "bench_dem: %s\n", bed.error().c_str());
    std::exit(1);
  }
  return std::move(bed).value();
}

// Runs `steps` steps, counting touching contacts every `sample` steps; the impeller's
// power is its work on the balls over the span.
Figures measure(StirredBed& bed, std::int64_t steps) {
  Simulation& sim = bed.sim;
  const std::int64_t sample = 50;
  double contact_sum = 0;
  std::int64_t samples = 0;
  const double w0 = sim.body_account(bed.impeller).work_on_balls_J;
  if (g_profile) sim.set_step_profile(true);
  const double t0 = now_s();
  for (std::int64_t done = 0; done < steps;) {
    const std::int64_t k = std::min(sample, steps - done);
    sim.run_steps(k);
    done += k;
    contact_sum += sim.contact_count();
    ++samples;
  }
  Figures f;
  f.wall_s = now_s() - t0;
  f.sim_s = static_cast<double>(steps) * sim.time_step_s();
  f.mean_contacts = contact_sum / static_cast<double>(samples);
  f.ball_steps_per_s = static_cast<double>(sim.ball_count()) * static_cast<double>(steps) / f.wall_s;
  f.contacts_per_s = f.mean_contacts * static_cast<double>(steps) / f.wall_s;
  f.impeller_power_W = (sim.body_account(bed.impeller).work_on_balls_J - w0) / f.sim_s;
  return f;
}

std::vector<int> parse_list(const char* s) {
  std::vector<int> out;
  std::string cur;
  for (const char* p = s;; ++p) {
    if (*p == ',' || *p == 0) {
      if (!cur.empty()) out.push_back(std::atoi(cur.c_str()));
      cur.clear();
      if (*p == 0) break;
    } else {
      cur += *p;
    }
  }
  return out;
}

// LAMMPS/LIGGGHTS data file, atom_style granular: id type diameter density x y z, then
// velocities: id vx vy vz wx wy wz.
bool write_data(const Simulation& sim, const StirredBedSettings& s, const std::string& path) {
  FILE* f = std::fopen(path.c_str(), "w");
  if (!f) return false;
  const double R = s.vial_radius_m, H = s.vial_height_m;
  std::fprintf(f, "milltwin attritor bed at t = %.6f s\n\n%d atoms\n1 atom types\n\n", sim.time_s(), sim.ball_count());
  std::fprintf(f, "%.6f %.6f xlo xhi\n%.6f %.6f ylo yhi\n%.6f %.6f zlo zhi\n\nAtoms\n\n", -R - 1e-3, R + 1e-3, -R - 1e-3,
               R + 1e-3, -1e-3, H + 1e-3);
  for (int b = 0; b < sim.ball_count(); ++b) {
    const Vec3 x = sim.position_m(b);
    std::fprintf(f, "%d 1 %.17g 7800 %.17g %.17g %.17g\n", b + 1, 2.0 * sim.radius_m(b), x.x, x.y, x.z);
  }
  std::fprintf(f, "\nVelocities\n\n");
  for (int b = 0; b < sim.ball_count(); ++b) {
    const Vec3 v = sim.velocity_m_per_s(b), w = sim.angular_velocity_rad_s(b);
    std::fprintf(f, "%d %.17g %.17g %.17g %.17g %.17g %.17g\n", b + 1, v.x, v.y, v.z, w.x, w.y, w.z);
  }
  return std::fclose(f) == 0;
}

// A settled scaled bed: read from the cache, or settled now (on every core: the same
// bits whatever the thread count) and written there. The start holds the balls' state
// and the impeller's angle; the tangential history starts afresh.
StirredBedSettings settled_bed(int n, double settle_ms, const std::string& cache_dir) {
  StirredBedSettings s = attritor_bed(n);
  const std::string path = cache_dir + "/attritor_" + std::to_string(n) + "_settled_" +
                           std::to_string(static_cast<int>(settle_ms)) + "ms.txt";
  std::ifstream in(path);
  double angle = 0;
  if (in >> angle) {
    BallSettings b;
    while (in >> b.radius_m >> b.position_m.x >> b.position_m.y >> b.position_m.z >> b.velocity_m_per_s.x >>
           b.velocity_m_per_s.y >> b.velocity_m_per_s.z >> b.angular_velocity_rad_s.x >> b.angular_velocity_rad_s.y >>
           b.angular_velocity_rad_s.z)
      s.given_balls.push_back(b);
  }
  if (static_cast<int>(s.given_balls.size()) == n) {
    s.impeller_angle_rad = angle;
    std::printf("# %d balls: settled bed from %s\n", n, path.c_str());
    return s;
  }
  s.given_balls.clear();
  const double t0 = now_s();
  StirredBed bed = make(n, 0);
  bed.sim.run_steps(std::llround(settle_ms * 1e3));
  std::filesystem::create_directories(cache_dir);
  FILE* f = std::fopen(path.c_str(), "w");
  if (!f) {
    std::fprintf(stderr, "bench_dem: cannot write %s\n", path.c_str());
    std::exit(1);
  }
  const double a = std::fmod(bed.sim.body_angle_rad(bed.impeller), 2.0 * 3.14159265358979323846);
  std::fprintf(f, "%.17g\n", a);
  for (int id : bed.ball_of_site) {
    BallSettings b;
    b.radius_m = bed.sim.radius_m(id);
    b.position_m = bed.sim.position_m(id);
    b.velocity_m_per_s = bed.sim.velocity_m_per_s(id);
    b.angular_velocity_rad_s = bed.sim.angular_velocity_rad_s(id);
    std::fprintf(f, "%.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g\n", b.radius_m, b.position_m.x,
                 b.position_m.y, b.position_m.z, b.velocity_m_per_s.x, b.velocity_m_per_s.y, b.velocity_m_per_s.z,
                 b.angular_velocity_rad_s.x, b.angular_velocity_rad_s.y, b.angular_velocity_rad_s.z);
    s.given_balls.push_back(b);
  }
  if (std::fclose(f) != 0) std::exit(1);
  s.impeller_angle_rad = a;
  std::printf("# %d balls: settled %.0f ms from the lattice in %.1f s wall, %d touching pairs; cached in %s\n", n,
              settle_ms, now_s() - t0, bed.sim.contact_count(), path.c_str());
  return s;
}

// The step profile of the last measured run: us of wall time per step in each stage, per
// thread, and what the waits and CPU time were.
void print_profile(const char* label, const Simulation& sim, int threads) {
  std::fputs(format_step_profile(sim.step_profile(), label, sim.ball_count(), threads).c_str(), stdout);
  std::fflush(stdout);
}

// The 1-minute load average now (/proc/loadavg; -1 where unreadable): a figure taken at a
// load above the cores' count measures the machine's other jobs as much as the engine.
double load_average() {
  double l = -1;
  if (std::FILE* f = std::fopen("/proc/loadavg", "r")) {
    if (std::fscanf(f, "%lf", &l) != 1) l = -1;
    std::fclose(f);
  }
  return l;
}

// Two threads bouncing one cache line, 200,000 round trips: ns per round trip. On this
// project's 2-vCPU machine it moves between ~110 ns and ~600 ns with the host's load, and a
// team step pays it at each barrier: a two-thread figure means little when it is high.
double core_round_trip_ns() {
  alignas(64) static std::atomic<int> ping{0};
  alignas(64) static std::atomic<int> pong{0};
  ping = 0;
  pong = 0;
  constexpr int kTrips = 200000;
  std::thread other([] {
    for (int i = 1; i <= kTrips; ++i) {
      while (ping.load(std::memory_order_acquire) != i) {}
      pong.store(i, std::memory_order_release);
    }
  });
  const double t0 = now_s();
  for (int i = 1; i <= kTrips; ++i) {
    ping.store(i, std::memory_order_release);
    while (pong.load(std::memory_order_acquire) != i) {}
  }
  const double t1 = now_s();
  other.join();
  return (t1 - t0) / kTrips * 1e9;
}

void print(const char* label, int balls, int threads, const Figures& f) {
  std::printf("%-10s balls=%-6d threads=%d  sim=%7.4f s wall=%7.3f s  s_wall_per_s_sim=%7.3f  ball_steps_per_s=%.4g  "
              "contacts=%.0f contacts_per_s=%.4g  impeller_power_W=%.2f  load_after=%.2f\n",
              label, balls, threads, f.sim_s, f.wall_s, f.wall_s / f.sim_s, f.ball_steps_per_s, f.mean_contacts,
              f.contacts_per_s, f.impeller_power_W, load_average());
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
  bool attritor = true, scaling = true;
  std::string export_dir;
  double run_ms = 100, settle_ms = 100, settle_scaled_ms = 100;
  std::string cache_dir = "bench-cache";
  std::vector<int> sizes{500, 2000, 5000, 20000, 50000};
  std::vector<int> threads{1, 2};
  int blocks = 0;
  double ball_steps = 5e7;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> const char* {
      if (i + 1 >= argc) { std::fprintf(stderr, "bench_dem: %s needs a value\n", a.c_str()); std::exit(2); }
      return argv[++i];
    };
    if (a == "--attritor-only") scaling = false;
    else if (a == "--scaling-only") attritor = false;
    else if (a == "--export") export_dir = next();
    else if (a == "--run-ms") run_ms = std::atof(next());
    else if (a == "--settle-ms") settle_ms = std::atof(next());
    else if (a == "--sizes") sizes = parse_list(next());
    else if (a == "--threads") threads = parse_list(next());
    else if (a == "--skin-mm") g_skin_m = std::atof(next()) * 1e-3;
    else if (a == "--force-parallel") g_force_parallel = true;
    else if (a == "--profile") g_profile = true;
    else if (a == "--ball-steps") ball_steps = std::atof(next());
    else if (a == "--team-always") g_team_always = true;
    else if (a == "--rolling-model") {
      const std::string m = next();
      if (m != "own" && m != "relative") { std::fprintf(stderr, "bench_dem: --rolling-model own|relative\n"); return 2; }
      g_rolling = m == "own" ? RollingModel::own : RollingModel::relative;
    }
    else if (a == "--mu-r") g_mu_r = std::atof(next());
    else if (a == "--seed") g_seed = std::strtoull(next(), nullptr, 10);
    else if (a == "--blocks") blocks = std::atoi(next());
    else if (a == "--cache") cache_dir = next();
    else if (a == "--settle-scaled-ms") settle_scaled_ms = std::atof(next());
    else { std::fprintf(stderr, "bench_dem: unknown argument %s\n", a.c_str()); return 2; }
  }
  const std::int64_t settle_steps = std::llround(settle_ms * 1e3), run_steps = std::llround(run_ms * 1e3);

  if (!export_dir.empty()) {
    // Settle on the largest thread count, then each thread count continues from a copy of
    // the same state (re-settled: a Simulation is not copyable, the run is deterministic).
    for (int nt : threads) {
      StirredBed bed = make(514, nt);
      bed.sim.run_steps(settle_steps);
      if (nt == threads.front()) {
        if (!write_data(bed.sim, attritor_bed(514), export_dir + "/bed.data")) {
          std::fprintf(stderr, "bench_dem: cannot write %s/bed.data\n", export_dir.c_str());
          return 1;
        }
        FILE* f = std::fopen((export_dir + "/impeller_angle.txt").c_str(), "w");
        if (!f) return 1;
        std::fprintf(f, "%.17g\n", std::fmod(bed.sim.body_angle_rad(bed.impeller), 2.0 * 3.14159265358979323846));
        std::fclose(f);
      }
      if (blocks > 1 && nt == threads.front()) {
        // the same span in equal blocks: each block's impeller power, their mean and sem
        const std::int64_t per = run_steps / blocks;
        std::vector<double> p;
        const double t0 = now_s();
        for (int k = 0; k < blocks; ++k) {
          const double w0 = bed.sim.body_account(bed.impeller).work_on_balls_J;
          bed.sim.run_steps(per);
          p.push_back((bed.sim.body_account(bed.impeller).work_on_balls_J - w0) / (per * bed.sim.time_step_s()));
        }
        double m = 0, ss = 0;
        for (double v : p) m += v / blocks;
        for (double v : p) ss += (v - m) * (v - m);
        std::printf("milltwin   balls=514    threads=%d  sim=%.4f s wall=%.3f s  blocks_W=", nt,
                    blocks * per * bed.sim.time_step_s(), now_s() - t0);
        for (int k = 0; k < blocks; ++k) std::printf("%s%.4f", k ? "," : "", p[static_cast<std::size_t>(k)]);
        std::printf("  impeller_power_W=%.4f  impeller_power_sem_W=%.4f\n", m, std::sqrt(ss / (blocks - 1) / blocks));
        std::fflush(stdout);
        continue;
      }
      print("milltwin", 514, nt, measure(bed, run_steps));
    }
    return 0;
  }

  if (attritor) {
    std::printf("# attritor: 514 balls, settled %.0f ms from a dense lattice, then %.0f ms measured; load before %.2f; "
                "core-to-core round trip %.0f ns\n",
                settle_ms, run_ms, load_average(), core_round_trip_ns());
    double one = 0;
    for (int nt : threads) {
      StirredBed bed = make(514, nt);
      bed.sim.run_steps(settle_steps);
      const Figures f = measure(bed, run_steps);
      print("attritor", 514, nt, f);
      if (g_profile) print_profile("attritor", bed.sim, nt);
      if (nt == threads.front()) one = f.wall_s;
      else std::printf("# attritor: %d threads / %d thread(s) wall: %.2f\n", nt, threads.front(), f.wall_s / one);
    }
  }
  if (scaling) {
    // Each size: a settled bed (cached), 1 ms to rebuild the tangential history, then a
    // span of about 5e7 ball-steps measured on each thread count from the same start.
    std::printf("# scaled attritor: lengths x (N/514)^(1/3); settled %.0f ms from the lattice (cached), 1 ms warm-up, "
                "~%.0g ball-steps measured; load before %.2f\n", settle_scaled_ms, ball_steps, load_average());
    for (int n : sizes) {
      const StirredBedSettings start = settled_bed(n, settle_scaled_ms, cache_dir);
      const std::int64_t steps = std::max<std::int64_t>(500, static_cast<std::int64_t>(ball_steps / n));
      double one = 0;
      for (int nt : threads) {
        StirredBed bed = make(n, nt, &start);
        bed.sim.run_steps(1000);
        const Figures f = measure(bed, steps);
        print("scaled", bed.sim.ball_count(), nt, f);
        if (g_profile) print_profile("scaled", bed.sim, nt);
        if (nt == threads.front()) one = f.wall_s;
        else std::printf("# %d balls: %d threads / %d thread(s) wall: %.2f\n", n, nt, threads.front(), f.wall_s / one);
      }
    }
  }
  return 0;
}
