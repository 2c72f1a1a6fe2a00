// The twin's scene, settling and restart files, the measuring run and the comparison with
// a measured burst.
#include "milltwin/twin/twin.hpp"

#include <algorithm>
#include <chrono>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <sstream>

#include "milltwin/replay/csv_burst.hpp"
#include "milltwin/signal/signal.hpp"

namespace milltwin::twin {

namespace {

using dem::Primitive;
using dem::Vec3;

constexpr double kTwoPi = 2.0 * std::numbers::pi;

// Reproducible on every platform: no std:: distribution (their algorithms are unspecified).
struct Rng {
  std::uint64_t s;
  std::uint64_t next() {  // splitmix64
    std::uint64_t z = (s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
};

std::vector<Primitive> impeller_primitives(const MillConfig& c) {
  const double s = c.length_scale;
  const double rs = c.shaft_radius_m * s, rb = c.bar_radius_m * s, half = c.bar_half_length_m * s;
  const double top = std::max(c.fill_height_m, c.vial_height_m) * s + rs;  // the shaft passes the lid
  std::vector<Primitive> p;
  p.push_back(Primitive::capsule({0, 0, c.shaft_bottom_m * s + rs}, {0, 0, top}, rs));
  for (std::size_t i = 0; i < c.bar_heights_m.size(); ++i) {
    const double a = static_cast<double>(i) * c.bar_angle_step_deg * std::numbers::pi / 180.0;
    const Vec3 d{std::cos(a), std::sin(a), 0.0};
    const Vec3 m{0, 0, c.bar_heights_m[i] * s};
    const double reach = half - rb;  // capsule ends: the rounded tips reach `half` from the axis
    p.push_back(Primitive::capsule(m - d * reach, m + d * reach, rb));
  }
  return p;
}

// Where the vial stands at rest (t = 0): its base centre, axis and two unit vectors across it.
struct VialFrame {
  Vec3 base, axis, across1, across2;
};
VialFrame vial_frame(const MillConfig& c) {
  if (c.kind == MillKind::planetary) return {{c.planetary.sun_radius_m, 0, 0}, {0, 0, 1}, {1, 0, 0}, {0, 1, 0}};
  if (c.kind == MillKind::shaker) return {{-0.5 * c.vial_height_m, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  return {{0, 0, 0}, {0, 0, 1}, {1, 0, 0}, {0, 1, 0}};
}

// The vial as walls; `lid_m` is the attritor's lid height (the settling lid is higher).
// The planetary's and the shaker's vials move, so they are closed by disks, not planes
// (a moving body's walls must be bounded).
dem::BodySettings vial_body(const MillConfig& c, double lid_m, bool driven) {
  const double R = c.vial_radius_m * c.length_scale;
  dem::BodySettings b;
  b.name = "vial";
  b.material = 1;
  b.motion = dem::BodyMotion::fixed;
  if (c.is_attritor()) {
    b.primitives = {Primitive::cylinder_inside({0, 0, 0}, {0, 0, 1}, R, lid_m), Primitive::plane({0, 0, 0}, {0, 0, 1}),
                    Primitive::plane({0, 0, lid_m}, {0, 0, -1})};
    return b;
  }
  const VialFrame f = vial_frame(c);
  const double L = c.vial_height_m;
  b.primitives = {Primitive::cylinder_inside(f.base, f.axis, R, L), Primitive::disk(f.base, f.axis, R),
                  Primitive::disk(f.base + f.axis * L, f.axis * -1.0, R)};
  if (!driven) return b;
  b.motion = dem::BodyMotion::prescribed;
  dem::PrescribedMotion& m = b.prescribed;
  if (c.kind == MillKind::planetary) {
    const double sun = c.planetary.sun_speed_rpm * kTwoPi / 60.0;
    m.carrier_point_m = {0, 0, 0};
    m.carrier_axis = {0, 0, 1};
    m.carrier_speed_rad_s = sun;
    m.spin_point_m = f.base;
    m.spin_axis = {0, 0, 1};
    m.spin_speed_rad_s = c.planetary.vial_speed_ratio * sun;  // relative to the sun wheel
  } else {
    m.path_frequency_rad_s = c.shaker.frequency_rpm * kTwoPi / 60.0;
    m.path_sin_m = {{c.shaker.axial_amplitude_m, 0, 0}, {0, 0, c.shaker.vertical_amplitude_m}};
    m.path_cos_m = {{0, c.shaker.lateral_amplitude_m, 0}};
  }
  return b;
}

dem::SceneSettings scene_settings(const MillConfig& c, int threads) {
  dem::SceneSettings s;
  s.simulation.time_step_s = c.time_step_s;
  s.simulation.threads = threads;
  s.simulation.events.screening_force_N = c.screening_force_N;
  s.simulation.rolling_model = dem::parse_rolling_model(c.rolling_model).value_or(dem::RollingModel::own);
  dem::MaterialSettings ball = c.ball_material, wall = c.wall_material;
  ball.name = "ball";
  wall.name = "wall";
  s.materials.materials = {ball, wall};
  s.materials.ball_ball = {dem::InteractionRow{0, 0, c.ball_ball}};
  s.materials.ball_wall = {dem::InteractionRow{0, 1, c.ball_wall}};
  return s;
}

Result<dem::Simulation> make_sim(const MillConfig& c, int threads) {
  auto made = dem::Simulation::create(scene_settings(c, threads));
  if (!made) return dem::Error{made.error()};
  return std::move(made).value();
}

// Damping ratio of a linear spring–dashpot whose contact rebounds with restitution e:
// e = exp(-z pi / sqrt(1 - z^2)), so z = -ln e / sqrt(pi^2 + ln^2 e) (e = 0: critical).
double stop_damping_ratio(double e) {
  if (e <= 0.0) return 1.0;
  const double l = std::log(e);
  return -l / std::sqrt(std::numbers::pi * std::numbers::pi + l * l);
}

double rms_speed(const dem::Simulation& sim) {
  double m = 0, v2 = 0;
  for (int i = 0; i < sim.ball_count(); ++i) {
    m += sim.mass_kg(i);
    v2 += sim.mass_kg(i) * dem::norm2(sim.velocity_m_per_s(i));
  }
  return m > 0 ? std::sqrt(v2 / m) : 0.0;
}

Status add_balls(dem::Simulation& sim, const SettledState& state) {
  for (const BallState& b : state.balls) {
    dem::BallSettings bs;
    bs.position_m = b.x_m;
    bs.velocity_m_per_s = b.v_m_per_s;
    bs.angular_velocity_rad_s = b.w_rad_s;
    bs.radius_m = b.radius_m;
    if (auto st = sim.add_ball(bs); !st) return dem::Error{st.error()};
  }
  return dem::Ok{};
}

}  // namespace

ContactRecord contact_record(const MillConfig& c) {
  return {c.coating, dem::parse_rolling_model(c.rolling_model).value_or(dem::RollingModel::own), c.ball_ball,
          c.ball_wall};
}

MeanStd mean_std(const std::vector<double>& v) {
  MeanStd r;
  if (v.empty()) return r;
  for (double x : v) r.mean += x;
  r.mean /= static_cast<double>(v.size());
  if (v.size() > 1) {
    double s = 0;
    for (double x : v) s += (x - r.mean) * (x - r.mean);
    r.std = std::sqrt(s / static_cast<double>(v.size() - 1));  // sample std
  }
  return r;
}

dem::TorqueLaw reduced_law(const dem::TorqueLaw& law, double s) {
  // T'(w') = s^4 T(s w'): the reduced bed turns s times slower at the same tip speed, and
  // its torque scales with the balls' mass (s^3) times the lever (s).
  dem::TorqueLaw r = law;
  const double s4 = s * s * s * s;
  r.saturation_torque_Nm *= s4;
  r.intercept_Nm *= s4;
  r.slope_Nm_s_per_rad *= s4 * s;
  r.speed_bound_rad_s /= s;
  return r;
}

Result<SettledState> settle(const MillConfig& c, int threads) {
  auto made = make_sim(c, threads);
  if (!made) return dem::Error{made.error()};
  dem::Simulation sim = std::move(made).value();
  const double s = c.length_scale;
  const double lid = c.fill_height_m * s;
  const dem::BodySettings vial = vial_body(c, lid, false);
  dem::BodySettings imp;
  imp.name = "impeller";
  imp.material = 1;
  imp.motion = dem::BodyMotion::fixed;  // at rest while the balls settle
  if (c.is_attritor()) imp.primitives = impeller_primitives(c);
  if (auto st = sim.add_body(vial); !st) return dem::Error{st.error()};
  if (c.is_attritor())
    if (auto st = sim.add_body(imp); !st) return dem::Error{st.error()};

  // Seeded random sequential insertion in the cylinder below the settling lid.
  const int n = c.ball_count();
  const double r = c.ball_radius_m, gap = 0.02 * r;
  const double R = c.vial_radius_m * s - r - gap;
  const VialFrame frame = vial_frame(c);
  std::vector<Vec3> placed;
  placed.reserve(static_cast<std::size_t>(n));
  Rng rng{c.seed};
  const std::int64_t max_tries = 2000LL * n + 10000;
  std::int64_t tries = 0;
  while (static_cast<int>(placed.size()) < n) {
    if (++tries > max_tries)
      return dem::Error{"fill: could not insert ball " + std::to_string(placed.size() + 1) + " of " +
                        std::to_string(n) + " below fill.height_mm; raise fill.height_mm"};
    const double rr = R * std::sqrt(rng.uniform()), a = kTwoPi * rng.uniform();
    const double z = r + gap + (lid - 2 * (r + gap)) * rng.uniform();
    const Vec3 p = c.is_attritor() ? Vec3{rr * std::cos(a), rr * std::sin(a), z}
                                   : frame.base + frame.across1 * (rr * std::cos(a)) +
                                         frame.across2 * (rr * std::sin(a)) + frame.axis * z;
    bool ok = true;
    for (const Primitive& q : imp.primitives) {
      const dem::SurfaceContact sc = dem::surface_contact(q, p, r + gap);
      if (sc.valid && sc.overlap_m > 0) ok = false;
    }
    for (std::size_t i = 0; ok && i < placed.size(); ++i)
      if (dem::norm2(placed[i] - p) < (2 * r + gap) * (2 * r + gap)) ok = false;
    if (ok) placed.push_back(p);
  }
  for (const Vec3& p : placed) {
    dem::BallSettings b;
    b.position_m = p;
    b.radius_m = r;
    b.material = 0;
    if (auto st = sim.add_ball(b); !st) return dem::Error{st.error()};
  }
  // Settle: at least settle_min_s, then until the RMS speed drops below the threshold.
  const double chunk = 5e-3;
  while (sim.time_s() < c.settle_max_s - 1e-12) {
    sim.run_for(chunk);
    if (sim.time_s() >= c.settle_min_s - 1e-12 && rms_speed(sim) < c.settle_speed_m_per_s) break;
  }
  SettledState out;
  out.fingerprint = c.settle_fingerprint();
  out.settle_time_s = sim.time_s();
  const double lid_driven = c.vial_height_m * s;
  for (int i = 0; i < sim.ball_count(); ++i) {
    BallState b{sim.position_m(i), sim.velocity_m_per_s(i), sim.angular_velocity_rad_s(i), sim.radius_m(i)};
    if (c.is_attritor() && b.x_m.z + b.radius_m > lid_driven)
      return dem::Error{"fill: after settling, ball " + std::to_string(i) +
                        " is above the lid (vial.height_mm): the load does not fit"};
    out.balls.push_back(b);
  }
  return out;
}

namespace {
// The mill's restart file (docs/twins.md, Settling and restart files).
const dem::BallStateFileKind kSettledFile{"milltwin-settled 1", {"settle_time_s"}, "balls", "milltwin settled-state file"};
}  // namespace

Status save_settled(const SettledState& s, const std::string& path) {
  return dem::write_ball_state_file(path, kSettledFile, {s.fingerprint, {s.settle_time_s}, s.balls});
}

Result<SettledState> load_settled(const std::string& path) {
  auto f = dem::read_ball_state_file(path, kSettledFile);
  if (!f) return dem::Error{f.error()};
  return SettledState{f->fingerprint, f->values.at(0), std::move(f->balls)};
}

Result<SettledState> settled_state(const MillConfig& c, const std::string& path, int threads, bool* reused) {
  if (reused) *reused = false;
  if (!path.empty() && std::filesystem::exists(path)) {
    auto loaded = load_settled(path);
    if (loaded && loaded->fingerprint == c.settle_fingerprint() &&
        static_cast<int>(loaded->balls.size()) == c.ball_count()) {
      if (reused) *reused = true;
      return loaded;
    }
  }
  auto s = settle(c, threads);
  if (!s) return s;
  if (!path.empty()) {
    std::error_code ec;
    const auto parent = std::filesystem::path(path).parent_path();
    if (!parent.empty()) std::filesystem::create_directories(parent, ec);
    if (auto st = save_settled(*s, path); !st) return dem::Error{st.error()};
  }
  return s;
}

std::vector<dem::BodySettings> mill_bodies(const MillConfig& c) {
  if (!c.is_attritor()) return {vial_body(c, c.vial_height_m, true)};
  const double s = c.length_scale;
  dem::BodySettings imp;
  imp.name = "impeller";
  imp.material = 1;
  imp.primitives = impeller_primitives(c);
  imp.axis_point_m = {0, 0, 0};
  imp.axis = {0, 0, 1};
  imp.speed_rad_s = c.speed_rpm * kTwoPi / 60.0 / s;  // reduced twins keep the bars' tip speed
  if (c.drive == Drive::constant) {
    imp.motion = dem::BodyMotion::rotating;
  } else {
    imp.motion = dem::BodyMotion::responsive;  // starts at the set speed, then follows T(w)
    imp.inertia_kg_m2 = c.inertia_kg_m2();
    imp.torque_law = reduced_law(c.torque_law, s);
    imp.drag_Nm_s_per_rad = c.drag_Nm_s_per_rad;
    if (c.lateral_play_m > 0) {
      const double m = c.lateral_mass_kg();  // scales with the inertia label, as the inertia does
      imp.lateral_mass_kg = m;
      if (c.lateral_model == "spring") {
        const double k = c.lateral_play_force_N / (c.lateral_play_m * s);
        imp.lateral_stiffness_N_per_m = k;
        imp.lateral_damping_N_s_per_m = 2.0 * c.lateral_damping_ratio * std::sqrt(k * m);
      } else {  // free_clearance: no force within the play, a spring–dashpot stop at its edge
        const double k = c.lateral_stop_stiffness_N_per_m;
        imp.lateral_clearance_m = c.lateral_play_m * s;
        imp.lateral_stop_stiffness_N_per_m = k;
        imp.lateral_stop_damping_N_s_per_m = 2.0 * stop_damping_ratio(c.lateral_stop_restitution) * std::sqrt(k * m);
      }
    }
  }
  return {vial_body(c, c.vial_height_m * s, false), imp};
}

Result<Scene> build_scene(const MillConfig& c, const SettledState& state, int threads) {
  if (state.fingerprint != c.settle_fingerprint())
    return dem::Error{"settled state was made for another configuration (fingerprint differs)"};
  auto made = make_sim(c, threads);
  if (!made) return dem::Error{made.error()};
  Scene sc{std::move(made).value(), 0, c.is_attritor() ? 1 : -1};
  for (const dem::BodySettings& b : mill_bodies(c))
    if (auto st = sc.sim.add_body(b); !st) return dem::Error{st.error()};
  if (auto st = add_balls(sc.sim, state); !st) return dem::Error{st.error()};
  return sc;
}

namespace {
// Fraction of the total in bins 0..b, for every b.
std::vector<double> cumulative_fraction(const std::vector<double>& energy_J) {
  std::vector<double> out(energy_J.size());
  double tot = 0, acc = 0;
  for (double e : energy_J) tot += e;
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = tot > 0 ? (acc += energy_J[i]) / tot : 0.0;
  return out;
}
}  // namespace

std::vector<double> Histograms::cumulative_fraction_by_force() const { return cumulative_fraction(force_energy_J); }
std::vector<double> Histograms::cumulative_fraction_by_duration() const {
  return cumulative_fraction(duration_energy_J);
}

namespace {
// The run's steps. Each reads or books one thing; run() calls them in order.

// The bodies' books, summed over the bodies.
struct BodyBooks {
  double motor = 0, kinetic = 0, elastic = 0, damper = 0, drag = 0;
};
BodyBooks body_books(const dem::Simulation& sim) {
  BodyBooks b;
  for (int k = 0; k < sim.body_count(); ++k) {
    const dem::BodyAccount& a = sim.body_account(k);
    b.motor += a.motor_work_J;
    b.kinetic += a.kinetic_J;
    b.elastic += a.lateral_elastic_J;
    b.damper += a.damper_dissipated_J;
    b.drag += a.drag_dissipated_J;
  }
  return b;
}

// Everything booked at the start of the measuring time, to difference against at its end.
struct MeasuringStart {
  double t_s = 0, dissipated_J = 0, work_on_balls_J = 0;
  dem::EnergyState energy;
  BodyBooks bodies;
  dem::EventStatistics events;
  std::size_t series_index = 0;
  double plastic_J = 0;
};
MeasuringStart measuring_start(const dem::Simulation& sim) {
  return {sim.time_s(),           sim.dissipation().total_J(), sim.work_on_balls_J(), sim.energy(),
          body_books(sim),        sim.event_statistics(),      sim.series().size(), sim.dissipation().plastic_J};
}

// The configuration's figures every result carries.
void describe(const MillConfig& c, RunResult& res) {
  res.config = c.name;
  res.contact = contact_record(c);
  res.source = c.source;
  res.ball_load_kg = c.ball_load_kg;
  res.powder_mass_g = c.powder_mass_g;
  res.jars = c.kind == MillKind::planetary ? c.planetary.jars : 1;
  res.length_scale = c.length_scale;
  res.kind = c.kind;
  res.screening_force_N = c.screening_force_N;
}

// Steps the simulation on to simulated time t (from the drive's start), 1 ms at a time
// for the progress; false when o.stop was requested (checked every simulated millisecond).
bool advance_to(dem::Simulation& sim, double t, double total, const RunOptions& o) {
  const std::int64_t target = std::llround(t / sim.time_step_s());
  const std::int64_t per_ms = std::max<std::int64_t>(1, std::llround(1e-3 / sim.time_step_s()));
  while (sim.step_count() < target) {
    if (o.stop.stop_requested()) return false;
    sim.run_steps(std::min(per_ms, target - sim.step_count()));
    if (o.progress) o.progress(sim.time_s(), total);
  }
  return true;
}

// VTK snapshots of the run, when an output folder was asked for.
class Snapshots {
 public:
  static Result<Snapshots> open(const std::string& out_dir) {
    Snapshots s;
    if (out_dir.empty()) return s;
    std::error_code ec;
    std::filesystem::create_directories(out_dir, ec);
    if (ec) return dem::Error{out_dir + ": " + ec.message()};
    s.writer_ = std::make_unique<dem::SnapshotWriter>(out_dir + "/snapshot");
    return s;
  }
  Status write(const dem::Simulation& sim, std::vector<std::string>& files) {
    if (!writer_) return dem::Ok{};
    auto f = writer_->write(sim);
    if (!f) return dem::Error{f.error()};
    files.insert(files.end(), writer_->last_written().begin(), writer_->last_written().end());
    return dem::Ok{};
  }

 private:
  std::unique_ptr<dem::SnapshotWriter> writer_;
};

// The measuring time, window by window: each window's dissipation, work on the balls, motor
// and damper power from the books' differences.
Status measure_windows(dem::Simulation& sim, const MillConfig& c, const RunOptions& o, double window, double total,
                       const MeasuringStart& start, Snapshots& snaps, RunResult& res) {
  double dprev = start.dissipated_J, wprev = start.work_on_balls_J, tprev = start.t_s;
  double pprev = start.plastic_J;
  double mprev = start.bodies.motor, dampprev = start.bodies.damper;
  for (int k = 0; k < c.windows; ++k) {
    if (!advance_to(sim, c.spinup_s + (k + 1) * window, total, o)) return Error{kStoppedMessage};
    const double t = sim.time_s();
    const double d = sim.dissipation().total_J(), w = sim.work_on_balls_J();
    const BodyBooks bk = body_books(sim);
    Window win;
    win.t0_s = tprev;
    win.t1_s = t;
    win.dissipated_W = (d - dprev) / (t - tprev);
    win.plastic_W = (sim.dissipation().plastic_J - pprev) / (t - tprev);
    pprev = sim.dissipation().plastic_J;
    win.drive_power_W = (w - wprev) / (t - tprev);
    win.motor_power_W = (bk.motor - mprev) / (t - tprev);
    win.damper_W = (bk.damper - dampprev) / (t - tprev);
    res.windows.push_back(win);
    mprev = bk.motor;
    dampprev = bk.damper;
    dprev = d;
    wprev = w;
    tprev = t;
    if (auto s = snaps.write(sim, res.files); !s) return s;
    if (k + 1 < c.windows) sim.begin_window();
  }
  return dem::Ok{};
}

// Exact screening: every event's dissipation was booked per step to the window it was
// dissipated in; the events still open are cut at the end of the measuring time, so that
// each is classified (by its mean force so far) and booked.
void screen_windows(dem::Simulation& sim, int first_window, RunResult& res) {
  sim.close_open_events();
  std::vector<double> half, dbl;
  for (std::size_t k = 0; k < res.windows.size(); ++k) {
    Window& win = res.windows[k];
    const dem::ScreeningWindow sw = sim.screening(first_window + static_cast<int>(k));
    const double len = win.t1_s - win.t0_s;
    win.screened_W = win.dissipated_W - sw.threshold_J / len;
    half.push_back(win.dissipated_W - sw.half_threshold_J / len);
    dbl.push_back(win.dissipated_W - sw.double_threshold_J / len);
  }
  res.screening_half_threshold_W = mean_std(half).mean;
  res.screening_double_threshold_W = mean_std(dbl).mean;
}

// The windows' means and stds.
void summarise_windows(RunResult& res) {
  std::vector<double> dw, sw, pw, mw, lw, plw;
  for (const Window& w : res.windows) {
    dw.push_back(w.dissipated_W);
    plw.push_back(w.plastic_W);
    sw.push_back(w.screened_W);
    pw.push_back(w.drive_power_W);
    mw.push_back(w.motor_power_W);
    lw.push_back(w.damper_W);
  }
  res.damper_W = mean_std(lw);
  res.dissipated_W = mean_std(dw);
  res.plastic_W = mean_std(plw);
  res.screened_W = mean_std(sw);
  res.drive_power_W = mean_std(pw);
  res.motor_power_W = mean_std(mw);
}

// The 1 ms series of the measuring time, and the impeller's speed and torque figures over it.
void summarise_series(const dem::Simulation& sim, std::size_t series0, int imp, RunResult& res) {
  const auto& series = sim.series();
  res.series.assign(series.begin() + static_cast<std::ptrdiff_t>(series0), series.end());
  std::vector<double> rpm, tq, p1;
  for (const auto& smp : res.series) {
    if (imp >= 0) {
      rpm.push_back(smp.speed_rad_s[static_cast<std::size_t>(imp)] * 60.0 / kTwoPi);
      tq.push_back(smp.torque_Nm[static_cast<std::size_t>(imp)]);
    }
    p1.push_back(smp.dissipated_power_W);
  }
  const MeanStd mr = mean_std(rpm), mt = mean_std(tq);
  res.rpm_mean = mr.mean;
  res.rpm_std = mr.std;
  res.torque_mean_Nm = mt.mean;
  res.torque_std_Nm = mt.std;
  if (!rpm.empty()) {
    res.rpm_min = *std::min_element(rpm.begin(), rpm.end());
    res.rpm_max = *std::max_element(rpm.begin(), rpm.end());
    res.torque_min_Nm = *std::min_element(tq.begin(), tq.end());
    res.torque_max_Nm = *std::max_element(tq.begin(), tq.end());
  }
  res.dissipated_1ms_std_W = mean_std(p1).std;
}

// The energy balance over the measuring time, closed on the motors' work.
void close_books(const dem::Simulation& sim, const MeasuringStart& start, RunResult& res) {
  const dem::EnergyState& e0 = start.energy;
  const dem::EnergyState e1 = sim.energy();
  res.work_in_J = sim.work_on_balls_J() - start.work_on_balls_J;
  res.kinetic_change_J = (e1.kinetic_translational_J + e1.kinetic_rotational_J) -
                         (e0.kinetic_translational_J + e0.kinetic_rotational_J);
  res.potential_change_J = e1.potential_J - e0.potential_J;
  res.elastic_change_J =
      (e1.elastic_normal_J + e1.elastic_tangential_J + e1.elastic_rolling_J) -
      (e0.elastic_normal_J + e0.elastic_tangential_J + e0.elastic_rolling_J);
  res.dissipated_J = sim.dissipation().total_J() - start.dissipated_J;
  res.plastic_J = sim.dissipation().plastic_J - start.plastic_J;
  const BodyBooks b1 = body_books(sim);
  const BodyBooks& b0 = start.bodies;
  res.work_on_balls_J = res.work_in_J;
  res.motor_work_J = b1.motor - b0.motor;
  res.body_kinetic_change_J = b1.kinetic - b0.kinetic;
  res.lateral_elastic_change_J = b1.elastic - b0.elastic;
  res.damper_dissipated_J = b1.damper - b0.damper;
  res.drag_dissipated_J = b1.drag - b0.drag;
  res.balance_residual_J = res.motor_work_J - (res.kinetic_change_J + res.potential_change_J + res.elastic_change_J +
                                               res.dissipated_J + res.body_kinetic_change_J +
                                               res.lateral_elastic_change_J + res.damper_dissipated_J +
                                               res.drag_dissipated_J);
}

// The events closed in the measuring time: histograms by force and duration, differenced.
void collect_events(const dem::Simulation& sim, const dem::EventStatistics& ev0, double screening_force_N,
                    RunResult& res) {
  const dem::EventStatistics& ev = sim.event_statistics();
  Histograms& h = res.histograms;
  for (int b = 0; b <= ev.force_bins(); ++b) h.force_edges_N.push_back(ev.force_edge_N(b));
  for (int b = 0; b <= ev.duration_bins(); ++b) h.duration_edges_s.push_back(ev.duration_edge_s(b));
  for (int b = 0; b < ev.force_bins(); ++b) {
    const auto i = static_cast<std::size_t>(b);
    h.force_counts.push_back(ev.force_counts()[i] - ev0.force_counts()[i]);
    h.force_energy_J.push_back(ev.force_energy_J()[i] - ev0.force_energy_J()[i]);
    h.force_plastic_J.push_back(ev.force_plastic_J()[i] - ev0.force_plastic_J()[i]);
    if (ev.force_edge_N(b) >= screening_force_N * (1 - 1e-9)) res.events_above_threshold += h.force_counts.back();
  }
  for (int b = 0; b < ev.duration_bins(); ++b) {
    const auto i = static_cast<std::size_t>(b);
    h.duration_counts.push_back(ev.duration_counts()[i] - ev0.duration_counts()[i]);
    h.duration_energy_J.push_back(ev.duration_energy_J()[i] - ev0.duration_energy_J()[i]);
  }
  for (int b = 0; b <= ev.energy_bins(); ++b) h.energy_edges_J.push_back(ev.energy_edge_J(b));
  for (int b = 0; b < ev.energy_bins(); ++b) {
    const auto i = static_cast<std::size_t>(b);
    h.energy_counts.push_back(ev.energy_counts()[i] - ev0.energy_counts()[i]);
    h.energy_dissipated_J.push_back(ev.energy_dissipated_J()[i] - ev0.energy_dissipated_J()[i]);
    h.energy_kept_J.push_back(ev.energy_kept_J()[i] - ev0.energy_kept_J()[i]);
  }
  res.events = ev.event_count() - ev0.event_count();
  const double closed = ev.dissipated_J() - ev0.dissipated_J();
  res.dissipated_above_threshold_fraction = closed > 0 ? (ev.screened_out_J() - ev0.screened_out_J()) / closed : 0.0;
}
}  // namespace

// Settle (or reuse the settled state), spin up, measure window by window, then close the
// screening, the books and the event statistics of the measuring time.
Result<RunResult> run(const MillConfig& c, const RunOptions& o) {
  RunResult res;
  describe(c, res);
  auto st = settled_state(c, o.restart_path, o.threads, &res.settled_reused);
  if (!st) return dem::Error{st.error()};
  res.settle_time_s = st->settle_time_s;
  res.settled_balls = st->balls;
  res.bodies = mill_bodies(c);
  auto built = build_scene(c, *st, o.threads);
  if (!built) return dem::Error{built.error()};
  dem::Simulation& sim = built->sim;
  res.driven_body = built->driven();
  res.driven_name = sim.body_name(res.driven_body);
  res.balls = sim.ball_count();

  const double measuring = o.measuring_s.value_or(c.windows * c.window_s);
  const double total = c.spinup_s + measuring;
  auto snaps = Snapshots::open(o.out_dir);
  if (!snaps) return dem::Error{snaps.error()};
  const auto wall0 = std::chrono::steady_clock::now();
  if (auto s = snaps->write(sim, res.files); !s) return dem::Error{s.error()};
  if (!advance_to(sim, c.spinup_s, total, o)) return Error{kStoppedMessage};

  const MeasuringStart start = measuring_start(sim);
  if (auto s = snaps->write(sim, res.files); !s) return dem::Error{s.error()};
  if (!o.event_log_path.empty())
    if (auto s = sim.open_event_log(o.event_log_path); !s) return dem::Error{s.error()};
  const int first_window = sim.begin_window();  // exact screening: window k is first_window + k
  if (auto s = measure_windows(sim, c, o, measuring / c.windows, total, start, *snaps, res); !s)
    return dem::Error{s.error()};
  screen_windows(sim, first_window, res);
  res.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  if (!o.event_log_path.empty()) {
    if (auto s = sim.close_event_log(); !s) return dem::Error{s.error()};
    res.files.push_back(o.event_log_path);
  }
  res.sim_time_s = sim.time_s();
  res.steps = sim.step_count();
  summarise_windows(res);
  summarise_series(sim, start.series_index, built->impeller, res);
  close_books(sim, start, res);
  collect_events(sim, start.events, c.screening_force_N, res);
  res.state_hash = sim.state_hash();
  return res;
}

double ratio_sem(double a, double sem_a, double b, double sem_b) {
  if (a == 0.0 || b == 0.0) return 0.0;
  return std::abs(a / b) * std::hypot(sem_a / a, sem_b / b);
}

Result<CompareResult> compare(const std::string& burst_csv, const MillConfig& c, const CompareOptions& o) {
  if (c.drive != Drive::responsive)
    return dem::Error{c.source + ": impeller.drive must be \"responsive\" for a comparison with a measured burst"};
  replay::Burst burst;
  try {
    burst = replay::read_csv_burst(burst_csv);
  } catch (const std::exception& e) {
    return dem::Error{e.what()};
  }
  return compare(burst_csv, burst.t_s, burst.rpm, burst.torque_Nm, burst.power_W, c, o);
}

Result<CompareResult> compare(const std::string& burst_csv, const std::vector<double>& t_s,
                              const std::vector<double>& rpm_in, const std::vector<double>& torque_Nm,
                              const std::vector<double>& power_W, const MillConfig& c, const CompareOptions& o) {
  if (c.drive != Drive::responsive)
    return dem::Error{c.source + ": impeller.drive must be \"responsive\" for a comparison with a measured burst"};
  if (rpm_in.size() != t_s.size() || torque_Nm.size() != t_s.size() || power_W.size() != t_s.size())
    return dem::Error{burst_csv + ": the channels have different lengths"};
  CompareResult out;
  out.burst = burst_csv;
  struct {
    const std::vector<double>&t_s, &rpm, &torque_Nm, &power_W;
    std::size_t samples() const { return t_s.size(); }
  } burst{t_s, rpm_in, torque_Nm, power_W};
  if (burst.samples() < 3) return dem::Error{burst_csv + ": too few samples to fit a torque-speed law"};
  // The drive's law from the whole burst (more samples than the window; the law is the drive's).
  const signal::TorqueSpeedLaw law = signal::fit_torque_speed_law(burst.rpm, burst.torque_Nm);
  out.fitted_slope_Nm_per_rpm = law.slope_Nm_per_rpm;
  out.fitted_intercept_Nm = law.intercept_Nm;
  out.fitted_r2 = law.r2;
  MillConfig tc = c;
  // The fit replaces the linear branch T = intercept + slope * w (docs/science.md §5); the
  // saturation torque and the speed bound below which it applies stay the config's.
  tc.torque_law.intercept_Nm = law.intercept_Nm;
  tc.torque_law.slope_Nm_s_per_rad = law.slope_Nm_per_rpm * 60.0 / kTwoPi;
  out.law = tc.torque_law;

  const double measuring = o.run.measuring_s.value_or(c.windows * c.window_s);
  out.window_s = measuring;
  const double tb0 = burst.t_s.front() + o.burst_start_s, tb1 = tb0 + measuring;
  std::vector<double> p, rpm, tq;
  for (std::size_t i = 0; i < burst.samples(); ++i)
    if (burst.t_s[i] >= tb0 - 1e-9 && burst.t_s[i] < tb1 - 1e-9) {
      p.push_back(burst.power_W[i]);
      rpm.push_back(burst.rpm[i]);
      tq.push_back(burst.torque_Nm[i]);
    }
  if (p.empty()) return dem::Error{burst_csv + ": no samples in the measured window (check --burst-start)"};
  out.measured_samples = static_cast<int>(p.size());
  out.measured_power_W = mean_std(p);
  {
    // the measured window in c.windows equal blocks of samples, as the twin's windows
    std::vector<double> blocks;
    const std::size_t n = p.size(), nb = static_cast<std::size_t>(std::max(1, c.windows));
    for (std::size_t b = 0; b < nb; ++b) {
      const std::size_t i0 = b * n / nb, i1 = (b + 1) * n / nb;
      if (i1 > i0) blocks.push_back(mean_std(std::vector<double>(p.begin() + static_cast<std::ptrdiff_t>(i0),
                                                                 p.begin() + static_cast<std::ptrdiff_t>(i1))).mean);
    }
    out.measured_power_sem_W = blocks.size() > 1 ? mean_std(blocks).std / std::sqrt(double(blocks.size())) : 0.0;
  }
  out.measured_rpm = {*std::min_element(rpm.begin(), rpm.end()), *std::max_element(rpm.begin(), rpm.end())};
  out.measured_torque_Nm = {*std::min_element(tq.begin(), tq.end()), *std::max_element(tq.begin(), tq.end())};

  std::vector<RunResult> runs;
  std::optional<EnsembleResult> ens;
  if (o.seeds > 1 || o.target_sem > 0) {
    EnsembleOptions eo;
    eo.seeds = o.seeds;
    eo.target_sem = o.target_sem;
    eo.max_seeds = o.max_seeds;
    eo.max_wall_s = o.max_wall_s;
    eo.run = o.run;
    eo.restart_path_for = o.restart_path_for;
    auto e = run_ensemble(tc, eo);
    if (!e) return dem::Error{e.error()};
    ens = std::move(e).value();
    out.twin_seeds = ens->seeds;
    out.twin_converged = ens->converged;
    out.twin_ended_by = ens->ended_by;
    runs = std::move(ens->runs);
  } else {
    auto r = run(tc, o.run);
    if (!r) return dem::Error{r.error()};
    runs.push_back(std::move(r).value());
  }
  // the 1 ms samples of all seeds
  std::vector<double> tp, tm;
  for (const RunResult& rr : runs) {
    const auto drv = static_cast<std::size_t>(rr.driven_body);
    for (const auto& smp : rr.series) {
      tp.push_back(smp.dissipated_power_W);
      tm.push_back(drv < smp.motor_power_W.size() ? smp.motor_power_W[drv] : 0.0);
    }
  }
  out.twin = std::move(runs.front());
  out.twin_power_W = mean_std(tp);
  out.twin_motor_power_W = mean_std(tm);
  if (ens) {
    out.twin_motor_power_sem_W = ens->motor_power_W.quoted_sem();
    out.twin_dissipated_sem_W = ens->dissipated_W.quoted_sem();
  } else {
    const double nw = static_cast<double>(out.twin.windows.size());
    out.twin_motor_power_sem_W = nw > 1 ? out.twin.motor_power_W.std / std::sqrt(nw) : 0.0;
    out.twin_dissipated_sem_W = nw > 1 ? out.twin.dissipated_W.std / std::sqrt(nw) : 0.0;
  }
  out.ratio = out.measured_power_W.mean != 0 ? out.twin_motor_power_W.mean / out.measured_power_W.mean : 0.0;
  out.ratio_dissipated = out.measured_power_W.mean != 0 ? out.twin_power_W.mean / out.measured_power_W.mean : 0.0;
  out.ratio_sem = ratio_sem(out.twin_motor_power_W.mean, out.twin_motor_power_sem_W, out.measured_power_W.mean,
                            out.measured_power_sem_W);
  out.twin_rpm = {out.twin.rpm_min, out.twin.rpm_max};
  out.twin_torque_Nm = {out.twin.torque_min_Nm, out.twin.torque_max_Nm};
  return out;
}

}  // namespace milltwin::twin
