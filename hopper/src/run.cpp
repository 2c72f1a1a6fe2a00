// The hopper's run: the scene from primitives, a seeded fill settled with the outlet shut,
// then the vibrating discharge with the beads counted at a plane below the outlet.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <random>

#include "milltwin/dem/output.hpp"
#include "milltwin/dem/simulation.hpp"
#include "milltwin/hopper/hopper.hpp"
#include "milltwin/plot/plot.hpp"

namespace milltwin::hopper {

namespace {

using dem::Vec3;

double cone_height_m(const HopperConfig& c) {
  return 0.5 * (c.cylinder_diameter_m - c.outlet_diameter_m) / std::tan(c.cone_half_angle_deg * std::numbers::pi / 180.0);
}

// The hopper's walls, z = 0 at the outlet's top: outlet tube below, cone, cylinder above:
std::vector<dem::Primitive> walls(const HopperConfig& c) {
  const double ro = 0.5 * c.outlet_diameter_m, rc = 0.5 * c.cylinder_diameter_m, hc = cone_height_m(c);
  // thin tubes (a ball that falls out beside the outlet meets the tube's outside and its
  // end, not an inside wall); the cone's lower rim is the lip, the joints are not edges
  return {dem::Primitive::frustum({0, 0, -c.outlet_length_m}, {0, 0, 1}, ro, ro, c.outlet_length_m, true, false),
          dem::Primitive::frustum({0, 0, 0}, {0, 0, 1}, ro, rc, hc, true, false),
          dem::Primitive::frustum({0, 0, hc}, {0, 0, 1}, rc, rc, c.cylinder_height_m, false, true)};
}

dem::SceneSettings scene(const HopperConfig& c, int threads) {
  dem::SceneSettings s;
  s.simulation.time_step_s = c.time_step();
  s.simulation.skin_m = c.skin_fraction * c.smallest_diameter_m();
  s.simulation.threads = threads;
  s.simulation.series_interval_s = std::max(c.time_step(), 1e-4);
  s.simulation.events.force_min_N = 1e-12;
  s.simulation.events.force_max_N = 1.0;
  s.simulation.events.duration_min_s = 1e-9;
  s.simulation.events.screening_force_N = 1.0;
  s.materials.materials = {c.bead_softened(), c.wall_softened()};
  s.materials.ball_ball = {dem::InteractionRow{0, 0, c.particle_particle}};
  s.materials.ball_wall = {dem::InteractionRow{0, 1, c.particle_wall}};
  return s;
}

// Bead diameters from the bins (counts by largest remainder), shuffled by the seed.
std::vector<double> diameters(const HopperConfig& c, std::mt19937_64& rng) {
  const int n = c.particles;
  std::vector<int> count(c.size_bins.size());
  std::vector<std::pair<double, int>> rest;
  int total = 0;
  for (std::size_t k = 0; k < c.size_bins.size(); ++k) {
    const double want = c.size_bins[k].number_fraction * n;
    count[k] = static_cast<int>(std::floor(want));
    total += count[k];
    rest.push_back({want - count[k], static_cast<int>(k)});
  }
  std::stable_sort(rest.begin(), rest.end(), [](auto& a, auto& b) { return a.first > b.first; });
  for (std::size_t k = 0; total < n; ++k, ++total) ++count[static_cast<std::size_t>(rest[k % rest.size()].second)];
  std::vector<double> d;
  for (std::size_t k = 0; k < count.size(); ++k) d.insert(d.end(), static_cast<std::size_t>(count[k]), c.size_bins[k].diameter_m);
  std::shuffle(d.begin(), d.end(), rng);
  return d;
}


// Seeded insertion on a jittered square lattice (spacing 1.05 of the largest bead) from the
// shut outlet up, inside the cone and the cylinder, then settling under gravity.
}  // namespace

dem::Result<std::vector<SettledBead>> settle(const HopperConfig& c, int threads, double* settle_wall_s,
                                            const std::function<void(double)>& progress) {
  std::mt19937_64 rng(static_cast<std::uint64_t>(c.seed) * 0x9E3779B97F4A7C15ull + 1);
  const std::vector<double> d = diameters(c, rng);
  const double dmax = c.largest_diameter_m(), rmax = 0.5 * dmax, sp = 1.05 * dmax;
  const double ro = 0.5 * c.outlet_diameter_m, rc = 0.5 * c.cylinder_diameter_m, hc = cone_height_m(c);
  const double tan_a = std::tan(c.cone_half_angle_deg * std::numbers::pi / 180.0);
  const double cos_a = std::cos(c.cone_half_angle_deg * std::numbers::pi / 180.0);
  const double top = hc + c.cylinder_height_m - rmax;
  std::uniform_real_distribution<double> jitter(-0.02 * dmax, 0.02 * dmax);
  std::vector<Vec3> at;
  for (double z = rmax * 1.05; at.size() < d.size(); z += sp) {
    if (z > top)
      return dem::Error{c.path + ": fill: only " + std::to_string(at.size()) + " of " + std::to_string(d.size()) +
                        " beads fit below the cylinder's top; raise hopper.cylinder_height_mm"};
    const double rz = z < hc ? ro + z * tan_a - rmax / cos_a : rc - rmax;
    const double lim = rz - 0.03 * dmax;
    if (lim <= 0) continue;
    const int k = static_cast<int>(lim / sp);
    for (int i = -k; i <= k && at.size() < d.size(); ++i)
      for (int j = -k; j <= k && at.size() < d.size(); ++j) {
        const double x = i * sp, y = j * sp;
        if (x * x + y * y > lim * lim) continue;
        at.push_back({x + jitter(rng), y + jitter(rng), z + jitter(rng)});
      }
  }
  const auto t0 = std::chrono::steady_clock::now();
  auto sim = dem::Simulation::create(scene(c, threads));
  if (!sim) return dem::Error{sim.error()};
  dem::BodySettings hopper;
  hopper.name = "hopper";
  hopper.material = 1;
  hopper.primitives = walls(c);
  dem::BodySettings shutter;
  shutter.name = "shutter";
  shutter.material = 1;
  shutter.primitives = {dem::Primitive::disk({0, 0, 0}, {0, 0, 1}, ro * 1.01)};
  if (auto b = sim->add_body(hopper); !b) return dem::Error{b.error()};
  if (auto b = sim->add_body(shutter); !b) return dem::Error{b.error()};
  for (std::size_t k = 0; k < d.size(); ++k) {
    dem::BallSettings b;
    b.position_m = at[k];
    b.radius_m = 0.5 * d[k];
    if (auto id = sim->add_ball(b); !id) return dem::Error{id.error()};
  }
  const std::int64_t total = std::llround(c.settle_s / sim->time_step_s());
  const std::int64_t chunk = std::max<std::int64_t>(1, total / 50);
  for (std::int64_t s = 0; s < total; s += chunk) {
    sim->run_steps(std::min(chunk, total - s));
    if (progress) progress(static_cast<double>(s + chunk) / static_cast<double>(std::max<std::int64_t>(total, 1)));
  }
  std::vector<SettledBead> out;
  for (int b = 0; b < sim->ball_count(); ++b)
    out.push_back({sim->position_m(b), sim->velocity_m_per_s(b), sim->angular_velocity_rad_s(b), sim->radius_m(b)});
  if (settle_wall_s) *settle_wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

namespace {

std::string write_rate_files(const HopperConfig& c, const RunResult& r, const std::string& dir, std::vector<std::string>& files) {
  const std::string csv = dir + "/discharge_rate.csv";
  {
    std::ofstream f(csv);
    f << "t_s,discharge_rate_per_s\n";
    for (std::size_t k = 0; k < r.rate_t_s.size(); ++k) f << r.rate_t_s[k] << ',' << r.rate_per_s[k] << '\n';
    if (!f) return csv + ": cannot write";
  }
  files.push_back(csv);
  plot::Figure fig;
  fig.title = c.name + ": discharge rate (" + std::to_string(r.particles) + " beads, " +
              std::to_string(static_cast<int>(std::lround(c.frequency_Hz))) + " Hz)";
  plot::Panel p;
  p.x.label = "time since the outlet opened, s";
  p.y.label = "discharge rate, beads/s";
  p.y.include_zero = true;
  plot::Series s;
  s.label = "rate per " + std::to_string(c.rate_bin_s * 1e3).substr(0, 4) + " ms bin";
  s.x = r.rate_t_s;
  s.y = r.rate_per_s;
  p.series.push_back(s);
  if (r.steady_t1_s > r.steady_t0_s) {
    plot::Series m;
    m.label = "quasi-steady mean";
    m.x = {r.steady_t0_s, r.steady_t1_s};
    m.y = {r.discharge_rate_per_s.mean, r.discharge_rate_per_s.mean};
    m.dashed = true;
    p.series.push_back(m);
  }
  if (r.jammed) p.markers.push_back({true, r.jammed_at_s, "jammed"});
  p.notes.push_back("discharged " + std::to_string(static_cast<int>(std::lround(100 * r.discharged_fraction))) + " %; dt " +
                    std::to_string(r.time_step_s * 1e9).substr(0, 5) + " ns; seed " + std::to_string(c.seed));
  fig.panels.push_back(p);
  const std::string svg = dir + "/discharge_rate.svg";
  if (auto e = plot::write_svg(fig, svg); !e.empty()) return e;
  files.push_back(svg);
  return {};
}

}  // namespace

MeanStd steady_rate(const std::vector<double>& t, double bin_s, double from, double to, double* t0, double* t1) {
  MeanStd m{0.0, std::nan("")};
  if (t.size() < 2) return m;
  const auto n = static_cast<double>(t.size());
  const auto ia = static_cast<std::size_t>(std::min(n - 1, std::floor(from * n)));
  const auto ib = static_cast<std::size_t>(std::max<double>(static_cast<double>(ia) + 1, std::min(n - 1, std::ceil(to * n) - 1)));
  const double a = t[ia], b = t[ib];
  if (t0) *t0 = a;
  if (t1) *t1 = b;
  if (!(b > a)) return m;
  m.mean = static_cast<double>(ib - ia) / (b - a);
  // bins of bin_s inside [a, b]
  const int bins = static_cast<int>(std::floor((b - a) / bin_s));
  if (bins >= 2) {
    std::vector<double> cnt(static_cast<std::size_t>(bins), 0.0);
    for (std::size_t k = ia; k <= ib; ++k) {
      // a time on a bin's edge (to rounding) counts in the later bin, so evenly spaced
      // discharges give equal counts
      const int q = static_cast<int>(std::floor((t[k] - a) / bin_s + 1e-9));
      if (q >= 0 && q < bins) cnt[static_cast<std::size_t>(q)] += 1.0;
    }
    double s = 0, s2 = 0;
    for (double v : cnt) { s += v / bin_s; s2 += (v / bin_s) * (v / bin_s); }
    const double mu = s / bins;
    m.std = std::sqrt(std::max(0.0, (s2 - bins * mu * mu) / (bins - 1)));
  }
  return m;
}

dem::Result<RunResult> run(const HopperConfig& c, const RunOptions& o) {
  const auto wall0 = std::chrono::steady_clock::now();
  RunResult r;
  r.config = c.path;
  r.particle_particle = c.particle_particle;
  r.particle_wall = c.particle_wall;
  r.name = c.name;
  r.frequency_Hz = c.frequency_Hz;
  r.amplitude_m = c.amplitude_m;
  r.frequency2_Hz = c.frequency2_Hz;
  r.amplitude2_m = c.amplitude2_m;
  r.time_step_s = c.time_step();
  r.rayleigh_time_s = c.rayleigh_time_s();
  r.settle_s = c.settle_s;
  const double duration = o.duration_s > 0 ? o.duration_s : c.duration_s;
  // the progress: settling by simulated time, then the discharge
  const double share = c.settle_s / (c.settle_s + duration);
  dem::Result<std::vector<SettledBead>> beads = std::vector<SettledBead>{};
  if (o.settled) {
    beads = *o.settled;
  } else {
    beads = settled_fill(c, o.settled_path, o.threads, &r.settled_reused, &r.settle_wall_s, [&](double f) {
      if (o.progress) o.progress(share * std::min(1.0, f), "settling");
    });
    if (!beads) return dem::Error{beads.error()};
  }
  if (!o.export_fill.empty()) {
    std::ofstream f(o.export_fill);
    f.precision(17);
    for (const SettledBead& b : beads.value()) f << b.x_m.x << ' ' << b.x_m.y << ' ' << b.x_m.z << ' ' << b.radius_m << '\n';
    if (!f) return dem::Error{o.export_fill + ": cannot write"};
  }
  auto sim = dem::Simulation::create(scene(c, o.threads));
  if (!sim) return dem::Error{sim.error()};
  dem::BodySettings hopper;
  hopper.name = "hopper";
  hopper.material = 1;
  hopper.motion = dem::BodyMotion::prescribed;
  hopper.prescribed.sines = {{{0, 0, c.amplitude_m}, c.frequency_Hz, 0.0}};
  if (c.amplitude2_m > 0) hopper.prescribed.sines.push_back({{0, 0, c.amplitude2_m}, c.frequency2_Hz, 0.0});
  // a loudspeaker's drive rises over a few periods: the walls start at rest under the
  // resting bed (a full-velocity start throws the bed out of the open top)
  hopper.prescribed.sines_ramp_s = c.ramp_s();
  r.ramp_s = c.ramp_s();
  hopper.primitives = walls(c);
  if (c.lid) {
    const double top = cone_height_m(c) + c.cylinder_height_m;
    hopper.primitives.push_back(dem::Primitive::disk({0, 0, top}, {0, 0, -1}, 0.5 * c.cylinder_diameter_m * 1.01));
  }
  const dem::PrescribedMotion motion = hopper.prescribed;
  if (auto b = sim->add_body(hopper); !b) return dem::Error{b.error()};
  for (const SettledBead& b : beads.value()) {
    dem::BallSettings s;
    s.position_m = b.x_m;
    s.velocity_m_per_s = b.v_m_per_s;
    s.angular_velocity_rad_s = b.w_rad_s;
    s.radius_m = b.radius_m;
    if (auto id = sim->add_ball(s); !id) return dem::Error{id.error()};
  }
  r.particles = sim->ball_count();
  const double sink_z = -c.outlet_length_m - c.sink_below_outlet_m;
  // Counted: beads past the plane within the outlet's footprint (the walls move only
  // vertically, so the bore's axis stays the z axis). Spilled: beads past it farther out,
  // and beads whose centre is outside the cone or the cylinder (in the hopper's frame, at
  // or above the outlet's top: over the rim, or down its outside, which every bead that
  // leaves over the top passes; not beside the outlet tube, which the tube's rim, moving
  // down, can sweep past a bead that came out of the bore): a bead inside keeps its centre
  // at least its radius within the wall, one outside at least its radius beyond it, so a
  // quarter of the smallest diameter beyond the wall separates the two.
  dem::SinkSettings sink{{0, 0, sink_z}, {0, 0, 1}};
  sink.footprint_radius_m = c.footprint_radius_m();
  {
    const double ro = 0.5 * c.outlet_diameter_m, rc = 0.5 * c.cylinder_diameter_m, hc = cone_height_m(c);
    const double tan_a = std::tan(c.cone_half_angle_deg * std::numbers::pi / 180.0), margin = 0.25 * c.smallest_diameter_m();
    // the walls' displacement at t, once per step and thread (the engine's team calls the
    // test from both threads; the cache is each thread's own, and keyed by this hopper)
    static std::atomic<std::uint64_t> hoppers{0};
    const std::uint64_t me = ++hoppers;
    sink.spilled_if = [=](const dem::Vec3& x, double t) {
      struct Cache {
        std::uint64_t hopper = 0;
        double t = -1.0, dz = 0.0;
      };
      thread_local Cache cache;
      if (cache.hopper != me || cache.t != t) cache = {me, t, dem::sines_displacement_m(motion, t).z};
      const double z = x.z - cache.dz;
      if (z < 0) return false;
      const double wall = z < hc ? ro + z * tan_a : rc;
      const double lim = wall + margin;
      return x.x * x.x + x.y * x.y > lim * lim;
    };
  }
  if (auto st = sim->set_sink(sink); !st) return dem::Error{st.error()};
  std::unique_ptr<dem::SnapshotWriter> snaps;
  if (!o.out_dir.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(o.out_dir, ec);
    if (ec) return dem::Error{o.out_dir + ": cannot create: " + ec.message()};
    if (c.snapshot_interval_s > 0) snaps = std::make_unique<dem::SnapshotWriter>(o.out_dir + "/snapshot");
  }
  auto snapshot = [&]() -> dem::Status {
    if (!snaps) return dem::Ok{};
    auto w = snaps->write(*sim);
    if (!w) return dem::Error{w.error()};
    for (const auto& f : snaps->last_written()) r.files.push_back(f);
    return dem::Ok{};
  };
  if (auto st = snapshot(); !st) return dem::Error{st.error()};
  r.threads = sim->thread_count();
  if (o.profile) sim->set_step_profile(true);
  const double e0 = sim->energy().mechanical_J();
  const double dt = sim->time_step_s();
  const std::int64_t chunk = std::max<std::int64_t>(1, std::llround(5e-4 / dt));
  const std::int64_t total = std::llround(duration / dt);
  double next_snap = c.snapshot_interval_s;
  double last_discharge = 0.0;
  double particle_steps = 0.0, discharge_wall = 0.0;
  for (std::int64_t s = 0; s < total && sim->ball_count() > 0;) {
    const std::int64_t k = std::min(chunk, total - s);
    const auto t_a = std::chrono::steady_clock::now();
    const double n_before = sim->ball_count();
    sim->run_steps(k);
    discharge_wall += std::chrono::duration<double>(std::chrono::steady_clock::now() - t_a).count();
    particle_steps += 0.5 * (n_before + sim->ball_count()) * static_cast<double>(k);
    s += k;
    const double t = sim->time_s();
    const auto& times = sim->sink_account().times_s;
    if (!times.empty()) last_discharge = times.back();
    if (snaps && t + 0.5 * dt >= next_snap) {
      if (auto st = snapshot(); !st) return dem::Error{st.error()};
      next_snap += c.snapshot_interval_s;
    }
    if (o.progress)
      o.progress(share + (1 - share) * static_cast<double>(s) / static_cast<double>(total),
                 std::to_string(sim->sink_account().discharged) + " out, " + std::to_string(sim->sink_account().spilled) +
                     " spilled");
    // the jam clock starts when the ramp has brought the vibration to full amplitude
    if (t - std::max(last_discharge, r.ramp_s) > c.jam_time_s && sim->ball_count() > 0) {
      r.jammed = true;
      r.jammed_at_s = last_discharge;
      break;
    }
  }
  r.sim_time_s = sim->time_s();
  r.steps = sim->step_count();
  r.particle_steps_per_s = discharge_wall > 0 ? particle_steps / discharge_wall : 0.0;
  if (o.profile) r.step_profile = sim->step_profile();
  const dem::SinkAccount& out = sim->sink_account();
  r.discharge_times_s = out.times_s;
  r.discharged_fraction = r.particles > 0 ? static_cast<double>(out.discharged) / r.particles : 0.0;
  r.spilled = static_cast<int>(out.spilled);
  r.spilled_at_plane = static_cast<int>(out.spilled_at_plane);
  r.spilled_fraction = r.particles > 0 ? static_cast<double>(out.spilled) / r.particles : 0.0;
  r.spilled_energy_J = out.spilled_energy_J;
  r.spilled_times_s = out.spilled_times_s;
  const int bins = std::max(1, static_cast<int>(std::ceil(r.sim_time_s / c.rate_bin_s - 1e-9)));
  r.rate_t_s.assign(static_cast<std::size_t>(bins), 0.0);
  r.rate_per_s.assign(static_cast<std::size_t>(bins), 0.0);
  for (int b = 0; b < bins; ++b) r.rate_t_s[static_cast<std::size_t>(b)] = (b + 0.5) * c.rate_bin_s;
  for (double t : out.times_s) {
    const int b = std::min(bins - 1, static_cast<int>(t / c.rate_bin_s));
    r.rate_per_s[static_cast<std::size_t>(b)] += 1.0 / c.rate_bin_s;
  }
  r.discharge_rate_per_s = steady_rate(out.times_s, c.rate_bin_s, c.steady_from_fraction, c.steady_to_fraction,
                                       &r.steady_t0_s, &r.steady_t1_s);
  r.work_in_J = sim->work_on_balls_J();
  r.dissipated_J = sim->dissipation().total_J();
  r.sink_energy_J = out.energy_J();
  r.mechanical_change_J = sim->energy().mechanical_J() - e0;
  r.balance_residual_J = r.mechanical_change_J + r.sink_energy_J + r.dissipated_J - r.work_in_J;
  if (!o.out_dir.empty()) {
    if (snaps) {
      if (auto st = snapshot(); !st) return dem::Error{st.error()};
    }
    if (auto e = write_rate_files(c, r, o.out_dir, r.files); !e.empty()) return dem::Error{e};
  }
  r.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  return r;
}

}  // namespace milltwin::hopper
