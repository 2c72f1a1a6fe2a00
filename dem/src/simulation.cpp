// The engine's public face (simulation.hpp): settings, adding balls and bodies, queries.
// The engine itself is in the stage files that engine.hpp lists.
#include "milltwin/dem/simulation.hpp"

#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>

#include "engine.hpp"
#include "milltwin/dem/output.hpp"
#include "milltwin/base/fnv1a.hpp"

namespace milltwin::dem {

using namespace detail;

namespace {

constexpr double kPi = 3.14159265358979323846;


}  // namespace

Status validate(const SimulationSettings& s) {
  auto bad = [](const std::string& f, const std::string& w) -> Status { return Error{"simulation." + f + " " + w}; };
  if (!(s.time_step_s > 0.0) || !std::isfinite(s.time_step_s)) return bad("time_step_s", "must be > 0");
  if (!std::isfinite(norm(s.gravity_m_per_s2))) return bad("gravity_m_per_s2", "must be finite");
  if (!(s.skin_m > 0.0) || !std::isfinite(s.skin_m)) return bad("skin_m", "must be > 0");
  if (s.threads < 0) return bad("threads", "must be >= 0 (0: OpenMP's default)");
  if (s.min_parallel_items < 0) return bad("min_parallel_items", "must be >= 0");
  if (s.team_chunk_steps < 1) return bad("team_chunk_steps", "must be >= 1");
  if (!(s.series_interval_s >= s.time_step_s)) return bad("series_interval_s", "must be >= time_step_s");
  const auto& e = s.events;
  if (!(e.force_min_N > 0.0 && e.force_max_N > e.force_min_N))
    return bad("events.force_min_N", "must be > 0 and below events.force_max_N");
  if (!(e.duration_min_s > 0.0 && e.duration_max_s > e.duration_min_s))
    return bad("events.duration_min_s", "must be > 0 and below events.duration_max_s");
  if (!(e.bins_per_decade >= 1 && e.bins_per_decade <= 1000)) return bad("events.bins_per_decade", "must be in [1, 1000]");
  if (!(e.screening_force_N > 0.0)) return bad("events.screening_force_N", "must be > 0");
  return Ok{};
}

// -------------------------------------------------------------------- public face

Simulation::Simulation(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Simulation::Simulation(Simulation&&) noexcept = default;
Simulation& Simulation::operator=(Simulation&&) noexcept = default;
Simulation::~Simulation() = default;

Result<Simulation> Simulation::create(const SceneSettings& s) {
  if (auto st = validate(s.simulation); !st) return Error{st.error()};
  auto table = MaterialTable::create(s.materials);
  if (!table) return Error{table.error()};
  return Simulation(std::make_unique<Impl>(s.simulation, std::move(table).value()));
}

Result<int> Simulation::add_ball(const BallSettings& b) {
  Impl& m = *impl_;
  const std::string f = "balls[" + std::to_string(m.n()) + "]";
  if (m.prepared) return Error{f + " cannot be added after the first step"};
  if (!(b.radius_m > 0.0) || !std::isfinite(b.radius_m)) return Error{f + ".radius_m must be > 0"};
  if (b.material < 0 || b.material >= m.table.material_count())
    return Error{f + ".material must name a material (0.." + std::to_string(m.table.material_count() - 1) + ")"};
  if (!std::isfinite(norm(b.position_m)) || !std::isfinite(norm(b.velocity_m_per_s)) ||
      !std::isfinite(norm(b.angular_velocity_rad_s)))
    return Error{f + " must have a finite position, velocity and angular velocity"};
  // every pair this ball can meet needs a row of the interaction table
  for (int other : m.material)
    if (!m.table.has_ball_ball(b.material, other))
      return Error{f + ".material: interactions.ball_ball has no row for materials " + std::to_string(b.material) +
                   " and " + std::to_string(other)};
  if (!m.table.has_ball_ball(b.material, b.material))
    return Error{f + ".material: interactions.ball_ball has no row for materials " + std::to_string(b.material) +
                 " and " + std::to_string(b.material)};
  for (const auto& body : m.bodies)
    if (!m.table.has_ball_wall(b.material, body.s.material))
      return Error{f + ".material: interactions.ball_wall has no row for ball material " + std::to_string(b.material) +
                   " and wall material " + std::to_string(body.s.material)};
  const double rho = m.table.material(b.material).density_kg_per_m3;
  const double mass = rho * 4.0 / 3.0 * kPi * b.radius_m * b.radius_m * b.radius_m;
  const double inertia = 0.4 * mass * b.radius_m * b.radius_m;
  m.x.push_back(b.position_m);
  m.v.push_back(b.velocity_m_per_s);
  m.w.push_back(b.angular_velocity_rad_s);
  m.radius.push_back(b.radius_m);
  m.mass.push_back(mass);
  m.inv_mass.push_back(1.0 / mass);
  m.inertia.push_back(inertia);
  m.inv_inertia.push_back(1.0 / inertia);
  m.material.push_back(b.material);
  const int id = static_cast<int>(m.id.size());
  m.id.push_back(id);
  m.index_of_id.push_back(id);
  m.dissipated_J.push_back(0.0);
  return id;
}

Result<int> Simulation::add_body(const BodySettings& b) {
  Impl& m = *impl_;
  const int bid = static_cast<int>(m.bodies.size());
  const std::string f = "bodies[" + std::to_string(bid) + "]";
  if (m.prepared) return Error{f + " cannot be added after the first step"};
  if (auto st = validate_body(b, f); !st) return Error{st.error()};
  if (b.material >= m.table.material_count())
    return Error{f + ".material must name a material (0.." + std::to_string(m.table.material_count() - 1) + ")"};
  for (int mat : m.material)
    if (!m.table.has_ball_wall(mat, b.material))
      return Error{f + ".material: interactions.ball_wall has no row for ball material " + std::to_string(mat) +
                   " and wall material " + std::to_string(b.material)};
  BodyState s = make_body_state(b);
  for (const auto& p : b.primitives) {
    m.prims.push_back(p);
    m.prim_body.push_back(bid);
  }
  m.bodies.push_back(std::move(s));
  return bid;
}

Status Simulation::set_sink(const SinkSettings& s) {
  if (auto st = validate_sink(s); !st) return st;
  impl_->sink = s;
  impl_->sink_on = true;
  impl_->leaving.assign(static_cast<std::size_t>(impl_->n()), 0);  // the team's scan writes its ranges
  return Ok{};
}
const SinkAccount& Simulation::sink_account() const { return impl_->sink_acc; }

Status Simulation::set_torque_law(int body, const TorqueLaw& law) {
  if (body < 0 || body >= body_count()) return Error{"set_torque_law: body " + std::to_string(body) + " does not exist"};
  auto& b = impl_->bodies[static_cast<std::size_t>(body)];
  if (b.s.motion != BodyMotion::responsive) return Error{"bodies[" + std::to_string(body) + "] is not responsive"};
  b.s.torque_law = law;
  return Ok{};
}

void Simulation::step() { impl_->run(1); }
void Simulation::run_steps(std::int64_t n) { impl_->run(n); }
void Simulation::run_for(double duration_s) { run_steps(std::llround(duration_s / impl_->set.time_step_s)); }

double Simulation::time_s() const { return impl_->t; }
std::int64_t Simulation::step_count() const { return impl_->steps; }
double Simulation::time_step_s() const { return impl_->set.time_step_s; }
int Simulation::ball_count() const { return impl_->n(); }
int Simulation::body_count() const { return static_cast<int>(impl_->bodies.size()); }
int Simulation::contact_count() const {
  int k = 0;
  for (const auto* list : {&impl_->bb, &impl_->bw})
    for (std::uint8_t fl : list->flags) k += (fl & kTouch) ? 1 : 0;
  return k;
}

namespace {
std::size_t at(const std::vector<int>& index_of_id, int ball) {
  return static_cast<std::size_t>(index_of_id[static_cast<std::size_t>(ball)]);
}
}  // namespace
Vec3 Simulation::position_m(int b) const { return impl_->x[at(impl_->index_of_id, b)]; }
Vec3 Simulation::velocity_m_per_s(int b) const { return impl_->v[at(impl_->index_of_id, b)]; }
Vec3 Simulation::angular_velocity_rad_s(int b) const { return impl_->w[at(impl_->index_of_id, b)]; }
double Simulation::radius_m(int b) const { return impl_->radius[at(impl_->index_of_id, b)]; }
double Simulation::mass_kg(int b) const { return impl_->mass[at(impl_->index_of_id, b)]; }
double Simulation::dissipated_by_ball_J(int b) const { return impl_->dissipated_J[at(impl_->index_of_id, b)]; }
Vec3 Simulation::body_point_m(int body, const Vec3& q) const {
  return body_point_now(impl_->bodies[static_cast<std::size_t>(body)], q);
}
Vec3 Simulation::body_velocity_at_m_per_s(int body, const Vec3& p) const {
  return wall_velocity(impl_->bodies[static_cast<std::size_t>(body)], p, true);
}
double Simulation::body_angle_rad(int b) const { return impl_->bodies[static_cast<std::size_t>(b)].angle_rad; }
double Simulation::body_speed_rad_s(int b) const { return impl_->bodies[static_cast<std::size_t>(b)].speed_rad_s; }
const std::string& Simulation::body_name(int b) const { return impl_->bodies[static_cast<std::size_t>(b)].s.name; }
std::vector<Primitive> Simulation::body_primitives_now(int b) const {
  // before the first step the walls are where they were given (the world at t = 0)
  const auto& prims = impl_->prims_world.size() == impl_->prims.size() ? impl_->prims_world : impl_->prims;
  std::vector<Primitive> out;
  for (std::size_t p = 0; p < prims.size(); ++p)
    if (impl_->prim_body[p] == b) out.push_back(prims[p]);
  return out;
}
const Dissipation& Simulation::dissipation() const { return impl_->diss; }
EnergyState Simulation::energy() const { return impl_->energy(); }
const BodyAccount& Simulation::body_account(int b) const { return impl_->bodies[static_cast<std::size_t>(b)].account; }
double Simulation::work_on_balls_J() const { return impl_->work_total_J; }
const std::vector<SeriesSample>& Simulation::series() const { return impl_->series; }
const EventStatistics& Simulation::event_statistics() const { return impl_->event_stats; }
const std::vector<ContactEvent>& Simulation::events() const { return impl_->event_log; }
Status Simulation::open_event_log(const std::string& path) {
  if (auto st = close_event_log(); !st) return st;
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (!f) return Error{"event log: cannot open " + path + " for writing"};
  impl_->event_file.reset(f);
  impl_->event_file_path = path;
  std::fputs(kEventsCsvHeader, f);
  return Ok{};
}
Status Simulation::close_event_log() {
  if (!impl_->event_file) return Ok{};
  impl_->flush_events();
  std::FILE* f = impl_->event_file.release();
  const bool bad = std::ferror(f) != 0;
  const bool closed = std::fclose(f) == 0;
  if (bad || !closed) return Error{"event log: writing " + impl_->event_file_path + " failed"};
  return Ok{};
}
std::int64_t Simulation::neighbour_rebuilds() const { return impl_->rebuilds; }
int Simulation::begin_window() {
  impl_->begin_window();
  return impl_->screen_window;
}
int Simulation::window() const { return impl_->screen_window; }
void Simulation::close_open_events() { impl_->close_open_events(); }
ScreeningWindow Simulation::screening(int window) const {
  const auto& v = impl_->screened_by_window;
  return window >= 0 && static_cast<std::size_t>(window) < v.size() ? v[static_cast<std::size_t>(window)] : ScreeningWindow{};
}

std::uint64_t Simulation::state_hash() const {
  Fnv1a h;
  const Impl& m = *impl_;
  for (int b = 0; b < m.n(); ++b) {
    const auto i = at(m.index_of_id, b);
    for (const Vec3* p : {&m.x[i], &m.v[i], &m.w[i]}) { h.bits(p->x); h.bits(p->y); h.bits(p->z); }
  }
  for (const auto& b : m.bodies) { h.bits(b.angle_rad); h.bits(b.speed_rad_s); }
  return h.value;
}

}  // namespace milltwin::dem
