// The rolling-ball experiment's model: one ball inside a horizontal cylinder (the vial's
// axis along y, gravity along -z), released at rest, stepped by the DEM engine as it is.
// A topmost position is a turning point of the ball's motion along the circle; one is
// kept per swing (the sides alternate), as the engine's own rocking-ball verification does.
#include <algorithm>
#include <cmath>
#include <random>

#include "milltwin/calibrate/calibrate.hpp"

namespace milltwin::calibrate {

namespace {

// Heights are recorded every this many seconds for the camera model.
constexpr double kRecord_s = 1e-4;
// A turning point this low is rest: rolling friction's torque then only chatters.
constexpr double kRest_mm = 0.02;

struct Run {
  RockingPrediction p;
  std::vector<double> record_mm;  // height every kRecord_s from t = 0
};

double height_at(const std::vector<double>& rec, double t_s) {
  const double x = t_s / kRecord_s;
  if (x <= 0) return rec.empty() ? 0.0 : rec.front();
  const auto i = static_cast<std::size_t>(x);
  if (i + 1 >= rec.size()) return rec.empty() ? 0.0 : rec.back();
  const double f = x - static_cast<double>(i);
  return rec[i] * (1 - f) + rec[i + 1] * f;
}

Result<Run> simulate(const RollingBallExperiment& e, const dem::InteractionSettings& bw, std::size_t peaks) {
  dem::SceneSettings s;
  s.simulation.time_step_s = e.time_step_s;
  s.simulation.gravity_m_per_s2 = {0, 0, -e.gravity_m_per_s2};
  s.simulation.energy_accounting = false;
  s.simulation.threads = 1;
  s.simulation.series_interval_s = 1.0;
  s.materials.materials = {e.ball_material, e.vial_material};
  s.materials.ball_ball = {dem::InteractionRow{0, 0, bw}};
  s.materials.ball_wall = {dem::InteractionRow{0, 1, bw}};
  auto made = dem::Simulation::create(s);
  if (!made) return dem::Error{"rolling-ball model: " + made.error()};
  dem::Simulation sim = std::move(made).value();
  const double rc = e.vial_radius_m, r = e.ball_radius_m, L = rc - r;
  dem::BodySettings vial;
  vial.name = "vial";
  vial.material = 1;
  vial.primitives = {dem::Primitive::cylinder_inside({0, -e.vial_length_m / 2, 0}, {0, 1, 0}, rc, e.vial_length_m)};
  if (auto st = sim.add_body(vial); !st) return dem::Error{"rolling-ball model: " + st.error()};
  dem::BallSettings b;
  b.radius_m = r;
  b.material = 0;
  // released from angle a (from the bottom) on the left, touching the wall, at rest
  b.position_m = {-L * std::sin(e.release_angle_rad), 0, -L * std::cos(e.release_angle_rad)};
  auto id = sim.add_ball(b);
  if (!id) return dem::Error{"rolling-ball model: " + id.error()};

  Run run;
  const double dt = sim.time_step_s();
  const auto record_every = std::max<std::int64_t>(1, std::llround(kRecord_s / dt));
  const auto max_steps = static_cast<std::int64_t>(e.max_time_s / dt);
  double prev_vt = 0, last_side = 0;
  bool have_prev = false;
  std::int64_t stop_at = -1;  // keep running a little past the last peak (the camera's frames)
  const auto tail_steps = static_cast<std::int64_t>(0.1 / dt);
  // No new peak for three half-periods of the small-amplitude rocking (a ball rolling in a
  // cylinder: length 7/5 L): it is at rest, held by rolling friction, only chattering.
  const double half_period_s = 3.14159265358979323846 * std::sqrt(1.4 * L / e.gravity_m_per_s2);
  double last_peak_s = 0;
  run.record_mm.push_back((b.position_m.z + L) * 1e3);
  for (std::int64_t k = 1; k <= max_steps; ++k) {
    sim.step();
    const dem::Vec3 p = sim.position_m(*id), v = sim.velocity_m_per_s(*id);
    const double h_mm = (p.z + L) * 1e3;
    if (k % record_every == 0) run.record_mm.push_back(h_mm);
    if (stop_at >= 0) {
      if (k >= stop_at) break;
      continue;
    }
    // velocity along the circle (counter-clockwise in x–z)
    const double rho = std::hypot(p.x, p.z);
    const double vt = rho > 0 ? (-p.z * v.x + p.x * v.z) / rho : 0.0;
    if (sim.time_s() - last_peak_s > 3 * half_period_s) {
      stop_at = k;
      continue;
    }
    if (have_prev && (prev_vt > 0) != (vt > 0) && k > 100) {
      if (h_mm < kRest_mm) {
        stop_at = k + tail_steps;
      } else if (run.p.peak_t_s.empty() || (p.x > 0) != (last_side > 0)) {
        run.p.peak_t_s.push_back(sim.time_s());
        run.p.peak_height_mm.push_back(h_mm);
        last_side = p.x;
        last_peak_s = sim.time_s();
        if (run.p.peak_t_s.size() >= peaks) stop_at = k + tail_steps;
      }
    }
    prev_vt = vt;
    have_prev = true;
  }
  run.p.simulated_s = sim.time_s();
  run.p.steps = sim.step_count();
  // The camera: a frame at a random phase; the highest frame of a swing is the one nearest
  // its peak, on average over the phase the height h(t_peak + u), u uniform in ±T/2.
  for (std::size_t i = 0; i < run.p.peak_t_s.size(); ++i) {
    if (e.frame_rate_fps <= 0) {
      run.p.seen_height_mm.push_back(run.p.peak_height_mm[i]);
      continue;
    }
    const double T = 1.0 / e.frame_rate_fps;
    constexpr int kPhases = 32;
    double sum = 0;
    for (int j = 0; j < kPhases; ++j)
      sum += height_at(run.record_mm, run.p.peak_t_s[i] + ((j + 0.5) / kPhases - 0.5) * T);
    run.p.seen_height_mm.push_back(sum / kPhases);
  }
  return run;
}

}  // namespace

Result<RockingPrediction> predict_rocking(const RollingBallExperiment& e, const dem::InteractionSettings& ball_wall,
                                          std::size_t peaks) {
  auto r = simulate(e, ball_wall, peaks);
  if (!r) return dem::Error{r.error()};
  return std::move(r->p);
}

Result<Track> synthesize_track(const RollingBallExperiment& e, const dem::InteractionSettings& ball_wall,
                               std::size_t peaks, double noise_mm, std::uint64_t seed) {
  auto r = simulate(e, ball_wall, peaks);
  if (!r) return dem::Error{r.error()};
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, 1.0);
  std::uniform_real_distribution<double> phase(0.0, 1.0);
  const double T = e.frame_rate_fps > 0 ? 1.0 / e.frame_rate_fps : 0.0;
  const double phi = phase(rng) * T;
  Track t;
  t.file = "(synthetic)";
  for (std::size_t i = 0; i < r->p.peak_t_s.size(); ++i) {
    double tf = r->p.peak_t_s[i], hf = r->p.peak_height_mm[i];
    if (T > 0) {
      // the frames around the peak; the highest one is the row
      const double k0 = std::floor((tf - phi) / T);
      double best = -1e300, best_t = 0;
      for (double k = k0 - 1; k <= k0 + 2; k += 1) {
        const double tk = phi + k * T;
        const double h = height_at(r->record_mm, tk);
        if (h > best) best = h, best_t = tk;
      }
      tf = best_t;
      hf = best;
    }
    t.t_s.push_back(tf);
    t.height_mm.push_back(hf + noise_mm * noise(rng));
    t.line.push_back(i + 2);
  }
  return t;
}

}  // namespace milltwin::calibrate
