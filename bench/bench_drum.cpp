// bench_drum: a rotating drum in milltwin::dem, the scene bench/drum_liggghts.sh runs in
// both engines. Every wall is a primitive LIGGGHTS has too, so both represent the scene
// exactly (no faceted mesh) and nothing can jam a ball against a moving bar: a horizontal
// cylinder (axis x, the `xcylinder` primitive of LIGGGHTS, turning about its own axis: its
// `shear y W` keyword, W in rad/s) closed by two fixed end plates (`xplane`s), steel balls
// of 9.5 mm, 1 µs steps. A program, not a test: it prints figures.
//
//   bench_drum [--export DIR] [--balls N] [--seed K] [--rpm W] [--radius-mm R] [--length-mm L]
//              [--settle-ms T] [--spinup-ms T] [--run-ms T] [--blocks N] [--mu-r X] [--rolling-model own|relative]
//              [--restitution E] [--friction MU] [--shear-modulus-GPa G] [--threads N]
//   Balls start on a lattice jittered by the seed, fall into the drum that turns from the
//   start, and flow for --settle-ms; that state is written as a LAMMPS data file
//   (DIR/bed.data: atom_style granular, velocities and spins); then --spinup-ms is run
//   unmeasured and --run-ms in
//   --blocks equal blocks and each block's power of the drum on the balls (its work over the
//   block / the block's length) and the balls' dissipated power (all contacts) is printed.
//   The drum turns with angular velocity +w about +x (at the bottom its wall moves to +y).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "milltwin/dem/dem.hpp"

using namespace milltwin::dem;

namespace {

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

struct Options {
  std::string export_dir;
  int balls = 200, blocks = 10, threads = 1;
  std::uint64_t seed = 1;
  double rpm = 60, radius_m = 0.05, length_m = 0.05, settle_ms = 500, spinup_ms = 0, run_ms = 500;
  double mu_r = 0, restitution = 0.6, friction = 0.3, shear_modulus_Pa = 80e9;
  RollingModel rolling = RollingModel::relative;
};

bool write_data(const Simulation& sim, const Options& o, const std::string& path) {
  FILE* f = std::fopen(path.c_str(), "w");
  if (!f) return false;
  const double R = o.radius_m, m = 1e-3;
  std::fprintf(f, "milltwin drum at t = %.6f s (seed %llu)\n\n%d atoms\n1 atom types\n\n", sim.time_s(),
               static_cast<unsigned long long>(o.seed), sim.ball_count());
  std::fprintf(f, "%.9g %.9g xlo xhi\n%.9g %.9g ylo yhi\n%.9g %.9g zlo zhi\n\nAtoms\n\n", -m, o.length_m + m,
               -R - m, R + m, -R - m, R + m);
  for (int b = 0; b < sim.ball_count(); ++b) {
    const Vec3 x = sim.position_m(b);
    std::fprintf(f, "%d 1 %.17g %.17g %.17g %.17g %.17g\n", b + 1, 2 * sim.radius_m(b),
                 sim.mass_kg(b) / (4.0 / 3.0 * std::numbers::pi * std::pow(sim.radius_m(b), 3)), x.x, x.y, x.z);
  }
  std::fprintf(f, "\nVelocities\n\n");
  for (int b = 0; b < sim.ball_count(); ++b) {
    const Vec3 v = sim.velocity_m_per_s(b), w = sim.angular_velocity_rad_s(b);
    std::fprintf(f, "%d %.17g %.17g %.17g %.17g %.17g %.17g\n", b + 1, v.x, v.y, v.z, w.x, w.y, w.z);
  }
  return std::fclose(f) == 0;
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> const char* {
      if (i + 1 >= argc) { std::fprintf(stderr, "bench_drum: %s needs a value\n", a.c_str()); std::exit(2); }
      return argv[++i];
    };
    if (a == "--help" || a == "-h") {
      std::printf(
          "usage: bench_drum [--export DIR] [--balls N] [--seed K] [--rpm W] [--radius-mm R] [--length-mm L]\n"
          "                  [--settle-ms T] [--spinup-ms T] [--run-ms T] [--blocks N] [--mu-r X]\n"
          "                  [--rolling-model own|relative] [--restitution E] [--friction MU]\n"
          "                  [--shear-modulus-GPa G] [--threads N]\n"
          "A rotating drum of primitive walls (the scene bench/drum_liggghts.sh runs in milltwin and LIGGGHTS):\n"
          "prints each block's drum power on the balls and the balls' dissipated power. See docs/dem.md.\n");
      return 0;
    }
    if (a == "--export") o.export_dir = next();
    else if (a == "--balls") o.balls = std::atoi(next());
    else if (a == "--seed") o.seed = std::strtoull(next(), nullptr, 10);
    else if (a == "--rpm") o.rpm = std::atof(next());
    else if (a == "--radius-mm") o.radius_m = std::atof(next()) * 1e-3;
    else if (a == "--length-mm") o.length_m = std::atof(next()) * 1e-3;
    else if (a == "--settle-ms") o.settle_ms = std::atof(next());
    else if (a == "--spinup-ms") o.spinup_ms = std::atof(next());
    else if (a == "--run-ms") o.run_ms = std::atof(next());
    else if (a == "--blocks") o.blocks = std::atoi(next());
    else if (a == "--threads") o.threads = std::atoi(next());
    else if (a == "--mu-r") o.mu_r = std::atof(next());
    else if (a == "--restitution") o.restitution = std::atof(next());
    else if (a == "--friction") o.friction = std::atof(next());
    else if (a == "--shear-modulus-GPa") o.shear_modulus_Pa = std::atof(next()) * 1e9;
    else if (a == "--rolling-model") {
      const std::string m = next();
      if (m != "own" && m != "relative") { std::fprintf(stderr, "bench_drum: --rolling-model own|relative\n"); return 2; }
      o.rolling = m == "own" ? RollingModel::own : RollingModel::relative;
    } else { std::fprintf(stderr, "bench_drum: unknown argument %s\n", a.c_str()); return 2; }
  }
  if (o.balls < 1 || o.blocks < 1 || o.run_ms <= 0 || o.settle_ms < 0) {
    std::fprintf(stderr, "bench_drum: --balls, --blocks, --run-ms must be positive\n");
    return 2;
  }

  SceneSettings sc;
  sc.simulation.threads = o.threads;
  sc.simulation.rolling_model = o.rolling;
  sc.materials.materials[0].shear_modulus_Pa = o.shear_modulus_Pa;
  const InteractionSettings contact{o.restitution, o.friction, o.mu_r};
  sc.materials.ball_ball = {InteractionRow{0, 0, contact}};
  sc.materials.ball_wall = {InteractionRow{0, 0, contact}};
  auto made = Simulation::create(sc);
  if (!made) { std::fprintf(stderr, "bench_drum: %s\n", made.error().c_str()); return 1; }
  Simulation sim = std::move(made).value();

  const double omega = o.rpm * 2 * std::numbers::pi / 60;
  BodySettings drum;
  drum.name = "drum";
  drum.motion = BodyMotion::rotating;
  drum.axis_point_m = {0, 0, 0};
  drum.axis = {1, 0, 0};
  drum.speed_rad_s = omega;
  drum.primitives = {Primitive::cylinder_inside({0, 0, 0}, {1, 0, 0}, o.radius_m, o.length_m)};
  BodySettings ends;
  ends.name = "ends";
  ends.primitives = {Primitive::plane({0, 0, 0}, {1, 0, 0}), Primitive::plane({o.length_m, 0, 0}, {-1, 0, 0})};
  if (auto r = sim.add_body(drum); !r) { std::fprintf(stderr, "bench_drum: %s\n", r.error().c_str()); return 1; }
  if (auto r = sim.add_body(ends); !r) { std::fprintf(stderr, "bench_drum: %s\n", r.error().c_str()); return 1; }

  // a jittered cubic lattice filling the drum's cross-section from the top down
  const double r = 4.75e-3, pitch = 2.2 * r, reach = o.radius_m - 1.2 * r;
  std::mt19937_64 g(o.seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  int placed = 0;
  for (double z = reach; z >= -reach && placed < o.balls; z -= pitch)
    for (double y = -reach; y <= reach && placed < o.balls; y += pitch)
      for (double x = 1.2 * r; x <= o.length_m - 1.2 * r && placed < o.balls; x += pitch) {
        if (std::hypot(y, z) > reach) continue;
        BallSettings b;
        b.radius_m = r;
        b.position_m = {x, y + 0.1 * r * (unit(g) - 0.5), z + 0.1 * r * (unit(g) - 0.5)};
        b.velocity_m_per_s = {0.0, 0.2 * (unit(g) - 0.5), 0.2 * (unit(g) - 0.5)};
        if (auto id = sim.add_ball(b); !id) { std::fprintf(stderr, "bench_drum: %s\n", id.error().c_str()); return 1; }
        ++placed;
      }
  if (placed < o.balls) {
    std::fprintf(stderr, "bench_drum: the drum holds only %d of %d balls on the start lattice\n", placed, o.balls);
    return 1;
  }
  const double dt = sim.time_step_s();
  double t0 = now_s();
  sim.run_steps(std::llround(o.settle_ms * 1e-3 / dt));
  const double settle_wall = now_s() - t0;
  if (!o.export_dir.empty() && !write_data(sim, o, o.export_dir + "/bed.data")) {
    std::fprintf(stderr, "bench_drum: cannot write %s/bed.data\n", o.export_dir.c_str());
    return 1;
  }
  sim.run_steps(std::llround(o.spinup_ms * 1e-3 / dt));  // unmeasured (LIGGGHTS rebuilds its contact history)
  const std::int64_t per = std::max<std::int64_t>(1, std::llround(o.run_ms * 1e-3 / dt / o.blocks));
  std::vector<double> power, diss;
  t0 = now_s();
  for (int k = 0; k < o.blocks; ++k) {
    const double w0 = sim.body_account(0).work_on_balls_J, d0 = sim.dissipation().total_J();
    sim.run_steps(per);
    const double span = static_cast<double>(per) * dt;
    power.push_back((sim.body_account(0).work_on_balls_J - w0) / span);
    diss.push_back((sim.dissipation().total_J() - d0) / span);
  }
  const double wall = now_s() - t0;
  auto list = [](const std::vector<double>& v) {
    std::string s;
    char b[32];
    for (std::size_t i = 0; i < v.size(); ++i) {
      std::snprintf(b, sizeof b, "%s%.6g", i ? "," : "", v[i]);
      s += b;
    }
    return s;
  };
  auto mean_sem = [](const std::vector<double>& v, double& m, double& e) {
    m = 0;
    for (double x : v) m += x / static_cast<double>(v.size());
    double ss = 0;
    for (double x : v) ss += (x - m) * (x - m);
    e = v.size() > 1 ? std::sqrt(ss / static_cast<double>(v.size() - 1) / static_cast<double>(v.size())) : NAN;
  };
  double pm, pe, dm, de;
  mean_sem(power, pm, pe);
  mean_sem(diss, dm, de);
  std::printf("milltwin drum balls=%d seed=%llu rpm=%g settle=%.3f s (wall %.1f s) sim=%.4f s wall=%.3f s "
              "s_wall_per_s_sim=%.1f drum_power_W=%.5f drum_power_sem_W=%.5f dissipated_W=%.5f dissipated_sem_W=%.5f "
              "blocks_W=%s dissipated_blocks_W=%s\n",
              sim.ball_count(), static_cast<unsigned long long>(o.seed), o.rpm, o.settle_ms * 1e-3, settle_wall,
              static_cast<double>(per * o.blocks) * dt, wall, wall / (static_cast<double>(per * o.blocks) * dt), pm, pe,
              dm, de, list(power).c_str(), list(diss).c_str());
  return 0;
}
