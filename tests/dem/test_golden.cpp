// Pins the engine's behaviour across refactorings: a golden state hash of the 514-ball
// attritor bed (the benchmark's constant-speed attritor) after a fixed number of steps on
// one and two threads, and the two-ball force file tests/data/two_ball_forces.csv, checked
// against the engine as it steps (not the pure kernels).
#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "milltwin/dem/contact_model.hpp"
#include "milltwin/dem/scenes.hpp"

using namespace milltwin::dem;

namespace {

void mix(std::uint64_t& h, double v) {
  std::uint64_t u;
  std::memcpy(&u, &v, sizeof u);
  for (int i = 0; i < 8; ++i) {
    h ^= (u >> (8 * i)) & 0xffu;
    h *= 1099511628211ull;
  }
}
void mix(std::uint64_t& h, std::int64_t v) { mix(h, static_cast<double>(v)); }

// The state (site order) and the books: dissipation by mechanism, the bodies' accounts,
// the event statistics and the time series.
std::uint64_t state_and_books_hash(const StirredBed& bed) {
  std::uint64_t h = site_state_hash(bed);
  const Simulation& s = bed.sim;
  const Dissipation& d = s.dissipation();
  for (double v : {d.normal_damping_J, d.tangential_damping_J, d.sliding_J, d.rolling_J, d.sticking_spring_residual_J,
                   s.work_on_balls_J()})
    mix(h, v);
  for (int b = 0; b < s.body_count(); ++b) {
    const BodyAccount& a = s.body_account(b);
    for (double v : {a.work_on_balls_J, a.motor_work_J, a.ball_torque_Nm, a.motor_torque_Nm}) mix(h, v);
  }
  const EventStatistics& e = s.event_statistics();
  mix(h, e.event_count());
  mix(h, e.dissipated_J());
  for (double v : e.force_energy_J()) mix(h, v);
  for (const SeriesSample& q : s.series()) {
    mix(h, q.dissipated_power_W);
    for (double v : q.drive_power_W) mix(h, v);
  }
  mix(h, static_cast<std::int64_t>(s.contact_count()));
  mix(h, s.neighbour_rebuilds());
  return h;
}

// 10 ms of the attritor: the lattice falls onto the turning bars (~1,550 contact events).
constexpr std::int64_t kSteps = 10000;
// The golden value: the hash of this build's engine before the stage split (f01b50a).
// A change must say why in its commit (floating-point reassociation) and by how much the
// figures move.
constexpr std::uint64_t kGoldenAttritorHash = 0x47262f5f0d2782c7ull;

// adaptive_chunk 0: the team on every step; else the adaptive team switching between the
// team and one thread every adaptive_chunk steps at most.
std::uint64_t attritor_hash(int threads, int adaptive_chunk = 0) {
  StirredBedSettings s = attritor_bed(514);
  s.simulation.threads = threads;
  s.simulation.min_parallel_items = 0;  // a team even for this small bed
  s.simulation.adaptive_team = adaptive_chunk > 0;
  if (adaptive_chunk > 0) s.simulation.team_chunk_steps = adaptive_chunk;
  auto made = make_stirred_bed(s);
  EXPECT_TRUE(static_cast<bool>(made));
  StirredBed bed = std::move(made).value();
  bed.sim.run_steps(kSteps / 2);
  bed.sim.begin_window();
  bed.sim.run_steps(kSteps / 2);
  std::printf("  attritor, %d thread(s), %lld steps: %d contacts, %lld events, hash 0x%016llx\n", threads,
              static_cast<long long>(kSteps), bed.sim.contact_count(),
              static_cast<long long>(bed.sim.event_statistics().event_count()),
              static_cast<unsigned long long>(state_and_books_hash(bed)));
  return state_and_books_hash(bed);
}

}  // namespace

TEST(Golden, AttritorStateHashOneThread) { EXPECT_EQ(attritor_hash(1), kGoldenAttritorHash); }
TEST(Golden, AttritorStateHashTwoThreads) { EXPECT_EQ(attritor_hash(2), kGoldenAttritorHash); }
// The adaptive team tries both ways in 100-step chunks (team first, then one thread, then
// the faster with the other again every 16 chunks): switching keeps the bits.
TEST(Golden, AttritorStateHashAdaptiveTeam) { EXPECT_EQ(attritor_hash(2, 100), kGoldenAttritorHash); }

namespace {

struct ForceRow {
  std::string name;
  double r1, r2, x2, y2, z2;       // ball 1 at the origin; ball 2's centre (m)
  Vec3 v1, w1, v2, w2;             // velocities (m/s), angular velocities (rad/s)
  Vec3 f1, t1, t2;                 // expected force on ball 1, torques on balls 1 and 2
  double rel_tol;
};

std::vector<ForceRow> read_force_file(const std::string& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << path;
  std::vector<ForceRow> rows;
  std::string line;
  int lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    if (line.empty() || line[0] == '#' || line.rfind("name,", 0) == 0) continue;
    std::stringstream ss(line);
    ForceRow r;
    std::getline(ss, r.name, ',');
    std::vector<double> v;
    std::string cell;
    while (std::getline(ss, cell, ',')) v.push_back(std::stod(cell));
    EXPECT_EQ(v.size(), 27u) << path << ":" << lineno;
    if (v.size() != 27u) continue;
    std::size_t k = 0;
    auto vec = [&] { Vec3 q{v[k], v[k + 1], v[k + 2]}; k += 3; return q; };
    r.r1 = v[k++]; r.r2 = v[k++]; r.x2 = v[k++]; r.y2 = v[k++]; r.z2 = v[k++];
    r.v1 = vec(); r.w1 = vec(); r.v2 = vec(); r.w2 = vec();
    r.f1 = vec(); r.t1 = vec(); r.t2 = vec();
    r.rel_tol = v[k++];
    rows.push_back(r);
  }
  return rows;
}

void expect_near_vec(const Vec3& got, const Vec3& want, double scale, double tol, const std::string& what) {
  EXPECT_NEAR(got.x, want.x, tol * scale) << what << ".x";
  EXPECT_NEAR(got.y, want.y, tol * scale) << what << ".y";
  EXPECT_NEAR(got.z, want.z, tol * scale) << what << ".z";
}

}  // namespace

// Each row: two steel balls placed in contact, one engine step of 1 ps without gravity. The
// step's mean force and torque on each ball is its momentum's (angular momentum's) change
// over the step; in 1 ps the geometry moves by ~1e-13 m, so they are the contact law's
// values at the given geometry (with no tangential history yet) to ~1e-7.
TEST(Golden, TwoBallForceFile) {
  const auto rows = read_force_file(std::string(MILLTWIN_SOURCE_DIR) + "/tests/data/two_ball_forces.csv");
  ASSERT_GE(rows.size(), 13u);
  for (const ForceRow& r : rows) {
    SceneSettings sc;
    sc.simulation.time_step_s = 1e-12;
    sc.simulation.series_interval_s = 1e-12;
    sc.simulation.gravity_m_per_s2 = {0, 0, 0};
    sc.simulation.threads = 1;
    InteractionSettings in{0.6, 0.3, 0.05};
    // MODEL:case rows: the sub-model (tests/data/two_ball_forces.py: the same constants)
    const std::string model = r.name.find(':') != std::string::npos ? r.name.substr(0, r.name.find(':')) : "own";
    if (model == "relative") in.rolling_model = RollingModel::relative;
    if (model == "epsd") in.rolling_model = RollingModel::epsd;
    if (model == "thornton") {
      in.normal_model = NormalModel::thornton;
      in.yield_pressure_Pa = 1.07e9;
    }
    if (model == "jkr") {
      in.cohesion = Cohesion::jkr;
      in.surface_energy_J_m2 = 5.0;
    }
    sc.materials.ball_ball = {InteractionRow{0, 0, in}};
    auto made = Simulation::create(sc);
    ASSERT_TRUE(static_cast<bool>(made)) << made.error();
    Simulation sim = std::move(made).value();
    const int a = sim.add_ball({{0, 0, 0}, r.v1, r.w1, r.r1, 0}).value();
    const int b = sim.add_ball({{r.x2, r.y2, r.z2}, r.v2, r.w2, r.r2, 0}).value();
    sim.step();
    const double dt = sim.time_step_s();
    const double m1 = sim.mass_kg(a), m2 = sim.mass_kg(b);
    const double i1 = 0.4 * m1 * r.r1 * r.r1, i2 = 0.4 * m2 * r.r2 * r.r2;
    const Vec3 f1 = (sim.velocity_m_per_s(a) - r.v1) * (m1 / dt);
    const Vec3 f2 = (sim.velocity_m_per_s(b) - r.v2) * (m2 / dt);
    const Vec3 t1 = (sim.angular_velocity_rad_s(a) - r.w1) * (i1 / dt);
    const Vec3 t2 = (sim.angular_velocity_rad_s(b) - r.w2) * (i2 / dt);
    const double fs = norm(r.f1);
    const double ts = std::max({norm(r.t1), norm(r.t2), 1e-3 * fs * r.r1});
    std::printf("  %-10s F1 = (%.6g, %.6g, %.6g) N (expected (%.6g, %.6g, %.6g)), T1 = (%.6g, %.6g, %.6g) N m\n",
                r.name.c_str(), f1.x, f1.y, f1.z, r.f1.x, r.f1.y, r.f1.z, t1.x, t1.y, t1.z);
    expect_near_vec(f1, r.f1, fs, r.rel_tol, r.name + " F1");
    expect_near_vec(f2, -r.f1, fs, r.rel_tol, r.name + " F2 (action = reaction)");
    expect_near_vec(t1, r.t1, ts, r.rel_tol, r.name + " T1");
    expect_near_vec(t2, r.t2, ts, r.rel_tol, r.name + " T2");
  }
}
