#include "milltwin/dem/scenes.hpp"
#include "milltwin/base/fnv1a.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numeric>
#include <utility>
#include <random>

namespace milltwin::dem {

namespace {
// A double in [0, 1) from the engine's bits (fixed across standard libraries, unlike
// std::uniform_real_distribution).
double unit(std::mt19937_64& g) { return static_cast<double>(g() >> 11) * 0x1.0p-53; }
}  // namespace

namespace {
// The impeller of a stirred bed: a shaft and its bars, turning about the vial's axis.
BodySettings impeller_of(const StirredBedSettings& s) {
  const Vec3 axis{0, 0, 1};
  BodySettings imp;
  imp.name = "impeller";
  imp.motion = s.responsive ? BodyMotion::responsive : BodyMotion::rotating;
  imp.axis = axis;
  imp.speed_rad_s = s.impeller_speed_rad_s;
  imp.angle_rad = s.impeller_angle_rad;
  imp.inertia_kg_m2 = s.impeller_inertia_kg_m2;
  imp.lateral_mass_kg = s.lateral_mass_kg;
  imp.lateral_stiffness_N_per_m = s.lateral_stiffness_N_per_m;
  imp.lateral_damping_N_s_per_m = s.lateral_damping_N_s_per_m;
  imp.lateral_clearance_m = s.lateral_clearance_m;
  imp.lateral_stop_stiffness_N_per_m = s.lateral_stop_stiffness_N_per_m;
  imp.lateral_stop_damping_N_s_per_m = s.lateral_stop_damping_N_s_per_m;
  imp.torque_law = s.torque_law;
  const double h = s.bar_height_m;
  const double shaft_r = s.shaft_radius_m < 0 ? s.bar_radius_m : s.shaft_radius_m;
  imp.primitives = {Primitive::capsule({0, 0, h}, {0, 0, s.vial_height_m}, shaft_r)};
  for (int k = 0; k < s.bars; ++k) {
    const double z = h + k * s.bar_spacing_m, L = s.bar_half_length_m;
    if (k % 2 == 0) imp.primitives.push_back(Primitive::capsule({-L, 0, z}, {L, 0, z}, s.bar_radius_m));
    else imp.primitives.push_back(Primitive::capsule({0, -L, z}, {0, L, z}, s.bar_radius_m));
  }
  return imp;
}
}  // namespace

Result<StirredBed> make_stirred_bed(const StirredBedSettings& s) {
  SceneSettings sc;
  sc.simulation = s.simulation;
  sc.materials.ball_ball = {InteractionRow{0, 0, s.ball_ball}};
  sc.materials.ball_wall = {InteractionRow{0, 0, s.ball_wall}};
  auto made = Simulation::create(sc);
  if (!made) return Error{made.error()};
  Simulation sim = std::move(made).value();

  const Vec3 axis{0, 0, 1};
  BodySettings vial;
  vial.name = "vial";
  vial.primitives = {Primitive::cylinder_inside({0, 0, 0}, axis, s.vial_radius_m, s.vial_height_m),
                     Primitive::plane({0, 0, 0}, {0, 0, 1}), Primitive::plane({0, 0, s.vial_height_m}, {0, 0, -1})};
  if (auto r = sim.add_body(vial); !r) return Error{r.error()};
  const BodySettings imp = impeller_of(s);
  const double h = s.bar_height_m;
  const double shaft_r = s.shaft_radius_m < 0 ? s.bar_radius_m : s.shaft_radius_m;
  if (auto r = sim.add_body(imp); !r) return Error{r.error()};

  if (!s.given_balls.empty()) {
    StirredBed bed{std::move(sim), 0, 1, {}};
    for (const BallSettings& b : s.given_balls) {
      auto id = bed.sim.add_ball(b);
      if (!id) return Error{id.error()};
      bed.ball_of_site.push_back(id.value());
    }
    return bed;
  }
  // lattice sites above the bar, inside the vial, outside the shaft
  std::mt19937_64 g(s.seed);
  const double r = s.ball_radius_m, pitch = s.lattice_pitch * r;
  std::vector<Vec3> sites;
  const double reach = s.vial_radius_m - 1.2 * r;
  // a site too close to a bar (only the bars above the lowest can be: the fill starts above it)
  auto near_bar = [&](double x, double y, double z) {
    for (std::size_t p = 1; p < imp.primitives.size(); ++p) {
      const Primitive& c = imp.primitives[p];
      const Vec3 ab = c.point_b_m - c.point_m, q{x, y, z};
      const double t = std::clamp(dot(q - c.point_m, ab) / norm2(ab), 0.0, 1.0);
      if (norm(q - (c.point_m + ab * t)) < c.radius_m + 1.05 * r) return true;
    }
    return false;
  };
  const double z0 = s.fill_start_m < 0 ? h + s.bar_radius_m + 1.5 * r : s.fill_start_m;
  for (double z = z0; static_cast<int>(sites.size()) < s.balls; z += pitch) {
    if (z > s.vial_height_m - 1.2 * r) return Error{"stirred bed: the vial cannot hold " + std::to_string(s.balls) + " balls"};
    for (double y = -reach; y <= reach && static_cast<int>(sites.size()) < s.balls; y += pitch)
      for (double x = -reach; x <= reach && static_cast<int>(sites.size()) < s.balls; x += pitch) {
        const double rho = std::hypot(x, y);
        if (rho > reach || rho < shaft_r + 1.2 * r || near_bar(x, y, z)) continue;
        sites.push_back({x + s.jitter * r * (unit(g) - 0.5), y + s.jitter * r * (unit(g) - 0.5), z});
      }
  }
  std::vector<Vec3> vel(sites.size());
  for (auto& v : vel)
    v = Vec3{0.2 * (unit(g) - 0.5), 0.2 * (unit(g) - 0.5), -0.1 * unit(g)} * s.initial_speed_scale;
  std::vector<int> order(sites.size());
  std::iota(order.begin(), order.end(), 0);
  if (s.creation_order_seed != 0) {  // Fisher–Yates with our own draws (std::shuffle's are unspecified)
    std::mt19937_64 og(s.creation_order_seed);
    for (std::size_t i = order.size(); i > 1; --i) std::swap(order[i - 1], order[og() % i]);
  }
  StirredBed bed{std::move(sim), 0, 1, std::vector<int>(sites.size(), -1)};
  for (int site : order) {
    BallSettings b;
    b.position_m = sites[static_cast<std::size_t>(site)];
    b.velocity_m_per_s = vel[static_cast<std::size_t>(site)];
    b.radius_m = r;
    auto id = bed.sim.add_ball(b);
    if (!id) return Error{id.error()};
    bed.ball_of_site[static_cast<std::size_t>(site)] = id.value();
  }
  return bed;
}

StirredBedSettings attritor_bed(int balls) {
  StirredBedSettings s;
  const double k = std::cbrt(static_cast<double>(balls) / 514.0);
  s.balls = balls;
  s.ball_radius_m = 4.75e-3;
  s.vial_radius_m = 0.0508 * k;
  s.vial_height_m = 0.125 * k;
  s.shaft_radius_m = 0.0126 * k;
  s.bar_radius_m = 0.0052 * k;
  s.bar_half_length_m = 0.02595 * k;
  s.bar_height_m = 0.008 * k;
  s.bars = 4;
  s.bar_spacing_m = 0.012 * k;
  s.impeller_speed_rad_s /= k;  // 400 rpm at 514 balls; scaled beds keep the bars' tip speed
  s.fill_start_m = 1.02 * s.ball_radius_m;
  s.lattice_pitch = 2.02;
  s.jitter = 0.01;
  s.initial_speed_scale = 0.1;
  s.ball_ball = {0.6, 0.3, 0.05};
  s.ball_wall = {0.6, 0.3, 0.05};
  return s;
}

std::uint64_t site_state_hash(const StirredBed& bed) {
  Fnv1a h;
  for (int id : bed.ball_of_site) {
    for (const Vec3& p : {bed.sim.position_m(id), bed.sim.velocity_m_per_s(id), bed.sim.angular_velocity_rad_s(id)}) {
      h.bits(p.x); h.bits(p.y); h.bits(p.z);
    }
  }
  for (int b = 0; b < bed.sim.body_count(); ++b) { h.bits(bed.sim.body_angle_rad(b)); h.bits(bed.sim.body_speed_rad_s(b)); }
  return h.value;
}

}  // namespace milltwin::dem
