// Verification cases. Closed forms:
// - Hertz impact (Johnson, Contact Mechanics, ch. 11; the benchmark of Chung & Ooi,
//   Granular Matter 13 (2011), tests 1 and 2): maximum overlap
//   d_max = (15 m* v^2 / (16 Y* sqrt(R*)))^(2/5), duration t_c = 2 C d_max / v with
//   C = integral_0^1 dx / sqrt(1 - x^(5/2)) = (2/5) B(2/5, 1/2).
// - Oblique impact with gross sliding throughout (rigid-body impulse theory, as used by
//   Chung & Ooi test 6): v_t' = v_t - mu (1 + e) v_n, w' R = 5/2 mu (1 + e) v_n.
// - Rolling with a constant resisting torque mu_r F_n R: deceleration a = 5/7 mu_r g.
#include "milltwin/dem/verification.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "milltwin/dem/contact_model.hpp"
#include "milltwin/dem/scenes.hpp"
#include "milltwin/dem/simulation.hpp"

namespace milltwin::dem {

namespace {

constexpr double kPi = 3.14159265358979323846;

VerificationCase make_case(std::string name, std::string quantity, double expected, double obtained,
                           double tolerance, bool relative = true) {
  VerificationCase c{std::move(name), std::move(quantity), expected, obtained, tolerance, relative, 0.0, false};
  const double diff = std::abs(obtained - expected);
  c.error = relative ? (expected != 0.0 ? diff / std::abs(expected) : diff) : diff;
  c.pass = std::isfinite(obtained) && c.error <= tolerance;
  return c;
}

VerificationCase failed_case(std::string name, const std::string& why) {
  VerificationCase c{std::move(name), "scene could not be built: " + why, 0, NAN, 0, false, NAN, false};
  return c;
}

double hertz_constant_C() {
  return 0.4 * std::tgamma(0.4) * std::tgamma(0.5) / std::tgamma(0.9);
}

SceneSettings impact_scene(double restitution, double friction, double rolling, double dt) {
  SceneSettings s;
  s.simulation.time_step_s = dt;
  s.simulation.gravity_m_per_s2 = {0, 0, 0};
  s.simulation.series_interval_s = std::max(dt, 1e-3);
  InteractionSettings in{restitution, friction, rolling};
  s.materials.ball_ball = {InteractionRow{0, 0, in}};
  s.materials.ball_wall = {InteractionRow{0, 0, in}};
  return s;
}

// Crossing time of a linear interpolation of f between (t0, f0) and (t1, f1).
double crossing(double t0, double f0, double t1, double f1) { return t0 + (t1 - t0) * (-f0) / (f1 - f0); }

struct ImpactTrace {
  double start_s = NAN, end_s = NAN, max_overlap_m = 0;
  Vec3 v_after, w_after;
  bool ok = false;
};

// Follows overlap(t) through one contact; overlap is a function of the simulation.
template <class Overlap>
ImpactTrace trace_impact(Simulation& sim, Overlap overlap, int ball, std::int64_t max_steps) {
  ImpactTrace tr;
  double t_prev = sim.time_s(), d_prev = overlap(sim);
  double d_m2 = -1e300, d_m1 = -1e300;  // for a parabola through the maximum
  double best = -1e300;
  bool in_contact = false;
  for (std::int64_t k = 0; k < max_steps; ++k) {
    sim.step();
    const double t = sim.time_s(), d = overlap(sim);
    if (!in_contact && d > 0.0 && d_prev <= 0.0) { tr.start_s = crossing(t_prev, d_prev, t, d); in_contact = true; }
    if (in_contact) {
      if (d_m1 > d_m2 && d_m1 >= d && d_m1 > best) {
        // parabola through (d_m2, d_m1, d) at equal spacing: peak = d_m1 + (d_m2 - d)^2 / (8 (2 d_m1 - d_m2 - d))
        const double den = 2.0 * d_m1 - d_m2 - d;
        best = den > 0.0 ? d_m1 + (d_m2 - d) * (d_m2 - d) / (8.0 * den) : d_m1;
      }
      d_m2 = d_m1;
      d_m1 = d;
      if (d <= 0.0) {
        tr.end_s = crossing(t_prev, d_prev, t, d);
        // a few more steps so the velocities are free-flight values
        for (int j = 0; j < 3; ++j) sim.step();
        tr.v_after = sim.velocity_m_per_s(ball);
        tr.w_after = sim.angular_velocity_rad_s(ball);
        tr.max_overlap_m = best;
        tr.ok = true;
        return tr;
      }
    }
    t_prev = t;
    d_prev = d;
  }
  return tr;
}

struct WallImpact {
  ImpactTrace trace;
  double mass_kg = 0, radius_m = 0, youngs_eff_Pa = 0;
  double max_force_N = 0, plastic_J = 0, plastic_book_J = 0;  // with a yield pressure: from the event, the books
};

WallImpact wall_impact(double v_normal, double v_tangential, double restitution, double friction, double dt,
                       double yield_pressure_Pa = 0.0) {
  WallImpact out;
  SceneSettings sc = impact_scene(restitution, friction, 0.0, dt);
  if (yield_pressure_Pa > 0.0) {
    sc.materials.ball_wall[0].interaction.normal_model = NormalModel::thornton;
    sc.materials.ball_wall[0].interaction.yield_pressure_Pa = yield_pressure_Pa;
    sc.simulation.keep_events = true;
  }
  auto made = Simulation::create(sc);
  if (!made) return out;
  Simulation sim = std::move(made).value();
  BodySettings floor;
  floor.name = "wall";
  floor.primitives = {Primitive::plane({0, 0, 0}, {0, 0, 1})};
  (void)sim.add_body(floor);
  const double r = 4.75e-3, gap = 2.0 * v_normal * dt;
  BallSettings b;
  b.radius_m = r;
  b.position_m = {0, 0, r + gap};
  b.velocity_m_per_s = {v_tangential, 0, -v_normal};
  const int id = sim.add_ball(b).value();
  const MaterialSettings steel = MaterialSettings::steel();
  out.mass_kg = sim.mass_kg(id);
  out.radius_m = r;
  out.youngs_eff_Pa = contact::effective_youngs_Pa(steel, steel);
  out.trace = trace_impact(sim, [&](const Simulation& s) { return r - s.position_m(id).z; }, id, 10000000);
  if (yield_pressure_Pa > 0.0) {
    sim.close_open_events();
    for (const ContactEvent& e : sim.events()) {
      out.max_force_N = std::max(out.max_force_N, e.max_normal_force_N);
      out.plastic_J += e.plastic_J;
    }
    out.plastic_book_J = sim.dissipation().plastic_J;
  }
  return out;
}

}  // namespace

std::vector<VerificationCase> verify_normal_impacts() {
  std::vector<VerificationCase> out;
  const double C = hertz_constant_C();
  const MaterialSettings steel = MaterialSettings::steel();
  const double Y = contact::effective_youngs_Pa(steel, steel);
  for (double v0 : {0.5, 3.0}) {
    const std::string tag = "v=" + std::to_string(v0).substr(0, 3) + "m/s";
    // sphere–wall, elastic, frictionless
    {
      const WallImpact wi = wall_impact(v0, 0.0, 1.0, 0.0, 1e-7);
      const double dmax = std::pow(15.0 * wi.mass_kg * v0 * v0 / (16.0 * Y * std::sqrt(wi.radius_m)), 0.4);
      const double tc = 2.0 * C * dmax / v0;
      out.push_back(make_case("chung_ooi.elastic_sphere_wall." + tag, "contact duration (s)", tc,
                              wi.trace.end_s - wi.trace.start_s, 0.01));
      out.push_back(make_case("chung_ooi.elastic_sphere_wall." + tag, "maximum overlap (m)", dmax,
                              wi.trace.max_overlap_m, 0.01));
      out.push_back(make_case("chung_ooi.elastic_sphere_wall." + tag, "rebound speed / impact speed", 1.0,
                              wi.trace.v_after.z / v0, 1e-4));
    }
    // sphere–sphere, head on, each at v0/2
    {
      auto made = Simulation::create(impact_scene(1.0, 0.0, 0.0, 1e-7));
      Simulation sim = std::move(made).value();
      const double r = 4.75e-3, gap = 2.0 * v0 * 1e-7;
      BallSettings a, b;
      a.radius_m = b.radius_m = r;
      a.position_m = {-(r + gap / 2), 0, 0};
      b.position_m = {r + gap / 2, 0, 0};
      a.velocity_m_per_s = {v0 / 2, 0, 0};
      b.velocity_m_per_s = {-v0 / 2, 0, 0};
      const int ia = sim.add_ball(a).value(), ib = sim.add_ball(b).value();
      const double m = sim.mass_kg(ia);
      const ImpactTrace tr = trace_impact(
          sim, [&](const Simulation& s) { return 2.0 * r - norm(s.position_m(ib) - s.position_m(ia)); }, ia, 10000000);
      const double m_eff = m / 2, r_eff = r / 2;
      const double dmax = std::pow(15.0 * m_eff * v0 * v0 / (16.0 * Y * std::sqrt(r_eff)), 0.4);
      const double tc = 2.0 * C * dmax / v0;
      out.push_back(make_case("chung_ooi.elastic_sphere_sphere." + tag, "contact duration (s)", tc, tr.end_s - tr.start_s, 0.01));
      out.push_back(make_case("chung_ooi.elastic_sphere_sphere." + tag, "maximum overlap (m)", dmax, tr.max_overlap_m, 0.01));
    }
  }
  return out;
}

// The elastic-perfectly-plastic normal contact (Thornton 1997) in its own closed form: an
// undamped sphere-wall impact at speed v. Up to the yield speed v_y (the impact whose
// largest Hertz pressure is p_y: 1/2 m v_y^2 = the Hertz energy at d_y) it rebounds
// elastically; above, its largest overlap solves 1/2 m v^2 = U_y + F_y x + 1/2 pi p_y R* x^2
// (x = d_max - d_y) and e^2 = (elastic energy returned) / (1/2 m v^2) = 2/5 F_max
// (d_max - d_p) / (1/2 m v^2).
namespace {
struct PlasticImpactClosedForm {
  double yield_speed = 0, max_overlap_m = 0, restitution = 1, plastic_J = 0, yield_overlap_m = 0;
};
PlasticImpactClosedForm plastic_impact(double m, double r, double Y, double p_y, double v) {
  PlasticImpactClosedForm c;
  const double dy = contact::yield_overlap_m(Y, r, p_y);
  const double uy = contact::hertz_energy_J(Y, r, dy), fy = contact::hertz_force_N(Y, r, dy);
  const double ke = 0.5 * m * v * v, slope = kPi * p_y * r;
  c.yield_overlap_m = dy;
  c.yield_speed = std::sqrt(2.0 * uy / m);
  if (ke <= uy) {
    c.max_overlap_m = std::pow(ke / (8.0 / 15.0 * Y * std::sqrt(r)), 0.4);
    return c;
  }
  const double x = (-fy + std::sqrt(fy * fy + 2.0 * slope * (ke - uy))) / slope;
  c.max_overlap_m = dy + x;
  const contact::PlasticSpring at_max = contact::thornton_normal(Y, r, p_y, c.max_overlap_m, c.max_overlap_m);
  c.restitution = std::sqrt(at_max.spring.energy_J / ke);
  c.plastic_J = at_max.plastic_work_J;
  return c;
}

}  // namespace

// Thornton's elastic-plastic contact: restitution against impact speed (constant 1 below
// the yield speed without damping, falling as v^(-1/4) far above it: the published curve),
// the plastic work booked, and the largest mean contact pressure capped at p_y.
std::vector<VerificationCase> verify_elastic_plastic() {
  std::vector<VerificationCase> out;
  const double p_y = 1.0e9, dt = 1e-8;
  const MaterialSettings steel = MaterialSettings::steel();
  const double Y = contact::effective_youngs_Pa(steel, steel), r = 4.75e-3;
  const double m = 7800.0 * 4.0 / 3.0 * kPi * r * r * r;
  const double vy = plastic_impact(m, r, Y, p_y, 0.0).yield_speed;
  double e10 = NAN, e40 = NAN;
  for (double ratio : {0.5, 2.0, 5.0, 10.0, 40.0}) {
    const double v = ratio * vy;
    const PlasticImpactClosedForm cf = plastic_impact(m, r, Y, p_y, v);
    const WallImpact wi = wall_impact(v, 0.0, 1.0, 0.0, dt, p_y);
    const double e = wi.trace.v_after.z / v;
    if (ratio == 10.0) e10 = e;
    if (ratio == 40.0) e40 = e;
    char tag[64];
    std::snprintf(tag, sizeof tag, "thornton.sphere_wall.v=%gv_y", ratio);
    out.push_back(make_case(tag, "restitution against the model's closed form", cf.restitution, e, 2e-3));
    if (ratio > 1.0) {
      out.push_back(make_case(tag, "restitution against Thornton 1997 eq. 40", contact::thornton_restitution(ratio), e,
                              2e-3));
      out.push_back(make_case(tag, "plastic work booked (J) against the closed form", cf.plastic_J, wi.plastic_book_J, 0.01));
      out.push_back(make_case(tag, "the event's plastic work = the books' (J)", wi.plastic_book_J, wi.plastic_J, 1e-9));
    }
    if (ratio == 40.0) {
      // largest mean pressure F_max / (pi a^2), a^2 = R* d_max: p_y (1 - d_y / (3 d_max)) in closed form
      const double pm = wi.max_force_N / (kPi * r * wi.trace.max_overlap_m);
      const double hertz_peak = 2.0 * Y / kPi * std::sqrt(std::pow(15.0 * m * v * v / (16.0 * Y * std::sqrt(r)), 0.4) / r);
      char q[160];
      std::snprintf(q, sizeof q, "largest mean contact pressure / p_y (Hertz alone: peak %.2f GPa)", hertz_peak * 1e-9);
      out.push_back(make_case(tag, q, 1.0 - cf.yield_overlap_m / (3.0 * cf.max_overlap_m), pm / p_y, 0.01));
    }
  }
  // far above yield e ~ v^(-1/4): the log slope between 10 and 40 v_y
  out.push_back(make_case("thornton.sphere_wall.slope", "d ln e / d ln v between 10 and 40 v_y", -0.25,
                          std::log(e40 / e10) / std::log(4.0), 0.03, false));
  return out;
}

// JKR adhesion (Johnson, Kendall & Roberts 1971) against its closed forms:
// - the spring alone: -8/9 F_c at zero overlap, its least force -F_c = -3/2 pi gamma R*, the
//   snap-off overlap d_c = -3/4 (pi^2 gamma^2 R* / Y*^2)^(1/3);
// - pull-off: a ball held to a plane by adhesion against a pull m g (gravity away from the
//   plane) stays at 0.8 F_c and comes off at 1.2 F_c;
// - sticking: an undamped impact at speed v keeps its energy on the attached branch and
//   snaps off only with 1/2 m v^2 > U(d_c) (the branch's energy from zero overlap to
//   d_c): below v_crit = sqrt(2 U(d_c) / m) it sticks, above it leaves at sqrt(v^2 - v_crit^2).
std::vector<VerificationCase> verify_cohesion() {
  std::vector<VerificationCase> out;
  const MaterialSettings steel = MaterialSettings::steel();
  const double Y = contact::effective_youngs_Pa(steel, steel);
  {
    const double r = 2.375e-3, gamma = 0.5;
    const contact::JkrConstants k = contact::jkr_constants(Y, r, gamma);
    const double fc = 1.5 * kPi * gamma * r;
    out.push_back(make_case("jkr.spring", "force at zero overlap / F_c", -8.0 / 9.0,
                            contact::jkr_normal(Y, r, gamma, 0.0).force_N / fc, 1e-9));
    double f_min = 0;
    for (int i = 0; i <= 4000; ++i) {
      const double d = k.snap_overlap_m * (1.0 - i / 2000.0);
      f_min = std::min(f_min, contact::jkr_normal(Y, r, gamma, d).force_N);
    }
    out.push_back(make_case("jkr.spring", "least force on the attached branch (pull-off, N)", -fc, f_min, 1e-5));
    out.push_back(make_case("jkr.spring", "snap-off overlap (m)", -0.75 * std::cbrt(kPi * kPi * gamma * gamma * r / (Y * Y)),
                            k.snap_overlap_m, 1e-9));
    out.push_back(make_case("jkr.spring", "energy at zero overlap (J)", 0.0, contact::jkr_normal(Y, r, gamma, 0.0).energy_J,
                            1e-25, false));
  }
  // pull-off from a plane (R* = R): gamma chosen so that 1.2 F_c is the ball's weight
  {
    const double r = 4.75e-3, g = 9.81, dt = 1e-7;
    const double m = 7800.0 * 4.0 / 3.0 * kPi * r * r * r;
    for (double load : {0.8, 1.2}) {
      const double gamma = m * g / (1.2 * 1.5 * kPi * r);
      const double pull = load * 1.5 * kPi * gamma * r;  // the weight away from the plane at this load
      SceneSettings s = impact_scene(0.3, 0.3, 0.0, dt);
      s.simulation.gravity_m_per_s2 = {0, 0, pull / m};
      s.materials.ball_wall[0].interaction.cohesion = Cohesion::jkr;
      s.materials.ball_wall[0].interaction.surface_energy_J_m2 = gamma;
      auto made = Simulation::create(s);
      if (!made) { out.push_back(failed_case("jkr.pull_off", made.error())); continue; }
      Simulation sim = std::move(made).value();
      BodySettings floor;
      floor.primitives = {Primitive::plane({0, 0, 0}, {0, 0, 1})};
      (void)sim.add_body(floor);
      // start at the stable equilibrium when there is one (F_jkr = -pull), else just touching
      double d0 = 1e-12;
      {
        const double kA = 4.0 * Y / (3.0 * r), kB = std::sqrt(8.0 * kPi * gamma * Y);
        const double disc = kB * kB - 4.0 * kA * pull;
        if (disc >= 0) {
          const double s15 = (kB + std::sqrt(disc)) / (2.0 * kA), a = std::cbrt(s15 * s15);
          d0 = a * a / r - std::sqrt(2.0 * kPi * gamma * a / Y);
        }
      }
      BallSettings b;
      b.radius_m = r;
      b.position_m = {0, 0, r - d0};
      const int id = sim.add_ball(b).value();
      sim.run_for(0.02);
      const double gap = sim.position_m(id).z - r;  // > 0: off the plane
      char tag[64];
      std::snprintf(tag, sizeof tag, "jkr.pull_off.weight=%.1fF_c", load);
      if (load < 1.0)
        out.push_back(make_case(tag, "held: distance from the equilibrium overlap after 20 ms (m)", 0.0, gap + d0,
                                1e-9, false));
      else
        out.push_back(make_case(tag, "pulled off: off the plane after 20 ms (1 = yes, gap > 1 um)", 1.0,
                                gap > 1e-6 ? 1.0 : 0.0, 0.0, false));
    }
  }
  // sticking and rebound of a 50 um steel bead on a plane, undamped (e = 1)
  {
    const double r = 25e-6, gamma = 0.1, dt = 1e-10;
    const double m = 7800.0 * 4.0 / 3.0 * kPi * r * r * r;
    const contact::JkrConstants k = contact::jkr_constants(Y, r, gamma);
    const double u_c = contact::jkr_normal(Y, r, gamma, k.snap_overlap_m).energy_J;
    const double v_crit = std::sqrt(2.0 * u_c / m);
    for (double ratio : {0.7, 2.0}) {
      const double v = ratio * v_crit;
      SceneSettings s = impact_scene(1.0, 0.0, 0.0, dt);
      s.materials.ball_wall[0].interaction.cohesion = Cohesion::jkr;
      s.materials.ball_wall[0].interaction.surface_energy_J_m2 = gamma;
      auto made = Simulation::create(s);
      if (!made) { out.push_back(failed_case("jkr.impact", made.error())); continue; }
      Simulation sim = std::move(made).value();
      BodySettings floor;
      floor.primitives = {Primitive::plane({0, 0, 0}, {0, 0, 1})};
      (void)sim.add_body(floor);
      BallSettings b;
      b.radius_m = r;
      b.position_m = {0, 0, r + 2.0 * v * dt};
      b.velocity_m_per_s = {0, 0, -v};
      const int id = sim.add_ball(b).value();
      sim.run_steps(60000);  // ~ten contact durations
      char tag[64];
      std::snprintf(tag, sizeof tag, "jkr.impact.v=%.1fv_crit", ratio);
      const double gap = sim.position_m(id).z - r;
      if (ratio < 1.0) {
        out.push_back(make_case(tag, "sticks: still in contact after 6 us (1 = yes)", 1.0,
                                sim.contact_count() == 1 && gap < -k.snap_overlap_m ? 1.0 : 0.0, 0.0, false));
      } else {
        char q[120];
        std::snprintf(q, sizeof q, "rebound speed sqrt(v^2 - v_crit^2), v_crit = %.3g mm/s (m/s)", v_crit * 1e3);
        out.push_back(make_case(tag, q, std::sqrt(v * v - v_crit * v_crit), sim.velocity_m_per_s(id).z, 2e-3));
      }
    }
  }
  return out;
}

std::vector<VerificationCase> verify_restitution() {
  std::vector<VerificationCase> out;
  for (double e : {0.2, 0.5, 0.8, 0.95}) {
    for (double v0 : {0.5, 3.0}) {
      const WallImpact wi = wall_impact(v0, 0.0, e, 0.0, 1e-7);
      out.push_back(make_case("chung_ooi.restitution.e=" + std::to_string(e).substr(0, 4) + ".v=" +
                                  std::to_string(v0).substr(0, 3) + "m/s",
                              "rebound ratio v_out/v_in", e, wi.trace.v_after.z / v0, 0.01));
    }
  }
  return out;
}

std::vector<VerificationCase> verify_oblique_impacts() {
  std::vector<VerificationCase> out;
  const double mu = 0.3, v = 1.0;
  // Gross sliding throughout needs tan(angle) > 7/2 mu (1 + e) (rigid-body limit): 64.5 deg here.
  for (double angle_deg : {70.0, 75.0, 80.0, 85.0}) {
    const double a = angle_deg * kPi / 180.0;
    const double vn = v * std::cos(a), vt = v * std::sin(a);
    const WallImpact wi = wall_impact(vn, vt, 1.0, mu, 2e-7);
    const std::string name = "chung_ooi.oblique_sliding.angle=" + std::to_string(static_cast<int>(angle_deg)) + "deg";
    const double vt_exp = vt - mu * 2.0 * vn;
    const double spin_exp = 2.5 * mu * 2.0 * vn / wi.radius_m;  // about -y for motion along +x on a floor below
    out.push_back(make_case(name, "tangential rebound velocity (m/s)", vt_exp, wi.trace.v_after.x, 0.01));
    out.push_back(make_case(name, "rebound spin (rad/s)", spin_exp, wi.trace.w_after.y, 0.01));
    out.push_back(make_case(name, "normal rebound velocity (m/s)", vn, wi.trace.v_after.z, 1e-3));
  }
  // At every angle: the tangential impulse turns into spin as m R dv_t = I dw (torque at the contact).
  for (double angle_deg : {10.0, 30.0, 50.0}) {
    const double a = angle_deg * kPi / 180.0;
    const double vn = v * std::cos(a), vt = v * std::sin(a);
    const WallImpact wi = wall_impact(vn, vt, 1.0, mu, 2e-7);
    const double dvt = wi.trace.v_after.x - vt;
    const double spin_exp = -2.5 * dvt / wi.radius_m;
    out.push_back(make_case("chung_ooi.oblique_spin_impulse.angle=" + std::to_string(static_cast<int>(angle_deg)) + "deg",
                            "rebound spin = -5/2 dv_t / R (rad/s)", spin_exp, wi.trace.w_after.y, 1e-6));
  }
  return out;
}

namespace {
// A steel ball at rest on its Hertz spring on a plane under gravity g (m/s^2, any
// direction: a tilted g stands for a tilted plane); the plane's normal is +z.
struct BallOnPlane {
  Simulation sim;
  int ball = 0;
  double mass_kg = 0;
};
Result<BallOnPlane> ball_on_plane(RollingModel model, double mu_r, const Vec3& g, const Vec3& v0, double dt) {
  SceneSettings s = impact_scene(0.5, 0.3, mu_r, dt);
  s.simulation.gravity_m_per_s2 = g;
  s.simulation.rolling_model = model;
  s.simulation.threads = 1;
  auto made = Simulation::create(s);
  if (!made) return Error{made.error()};
  BallOnPlane out{std::move(made).value(), 0, 0};
  BodySettings floor;
  floor.primitives = {Primitive::plane({0, 0, 0}, {0, 0, 1})};
  if (auto b = out.sim.add_body(floor); !b) return Error{b.error()};
  const double r = 4.75e-3;
  const MaterialSettings steel = MaterialSettings::steel();
  const double Y = contact::effective_youngs_Pa(steel, steel);
  out.mass_kg = 7800.0 * 4.0 / 3.0 * kPi * r * r * r;
  const double d_eq = std::pow(out.mass_kg * -g.z / (4.0 / 3.0 * Y * std::sqrt(r)), 2.0 / 3.0);  // rests on its Hertz spring
  BallSettings b;
  b.radius_m = r;
  b.position_m = {0, 0, r - d_eq};
  b.velocity_m_per_s = v0;
  b.angular_velocity_rad_s = {-v0.y / r, v0.x / r, 0};  // rolling without slip
  auto id = out.sim.add_ball(b);
  if (!id) return Error{id.error()};
  out.ball = id.value();
  return out;
}
}  // namespace

// The elastic-plastic rolling spring (epsd) against closed forms and against the constant
// directional torque (relative, LIGGGHTS's cdt):
// - a ball rolling on a plane stops within the distance the limiting torque mu_r R F_n
//   gives (v0^2 / (2 a), a = 5/7 mu_r g: the cap is reached at once and holds while it
//   rolls), and then stays at rest: the spring holds it, where the constant torque flips
//   sign at every step about w = 0;
// - a ball at rest on a slope below the rolling angle (tan alpha = mu_r / 2) stays at rest:
//   it moves no more than the spring's elastic angle (M / k_r times R: ~1e-7 m), and its
//   spin settles (the dashpot), while the constant torque's spin oscillates about 0.
std::vector<VerificationCase> verify_rolling_models() {
  std::vector<VerificationCase> out;
  const double mu_r = 0.1, v0 = 0.05, g = 9.81, dt = 2e-6;
  {
    auto made = ball_on_plane(RollingModel::epsd, mu_r, {0, 0, -g}, {v0, 0, 0}, dt);
    if (!made) { out.push_back(failed_case("rolling_epsd.sphere_on_plane", made.error())); return out; }
    BallOnPlane bp = std::move(made).value();
    Simulation& sim = bp.sim;
    const double a = 5.0 / 7.0 * mu_r * g, s_exp = v0 * v0 / (2.0 * a), t_exp = v0 / a;
    sim.run_for(1.2 * t_exp);
    const double s_stop = sim.position_m(bp.ball).x;
    // then at rest: its largest speed over the next 50 ms
    double v_max = 0;
    for (int k = 0; k < static_cast<int>(0.05 / dt); ++k) {
      sim.step();
      v_max = std::max(v_max, norm(sim.velocity_m_per_s(bp.ball)));
    }
    out.push_back(make_case("rolling_epsd.sphere_on_plane", "rolling distance (m)", s_exp, s_stop, 0.002));
    out.push_back(make_case("rolling_epsd.sphere_on_plane", "largest speed over 50 ms after the stop (m/s)", 0.0,
                            v_max, 1e-4 * v0, false));
  }
  {
    const double alpha = std::atan(0.5 * mu_r);
    const Vec3 gt{g * std::sin(alpha), 0, -g * std::cos(alpha)};
    double rms[2] = {NAN, NAN}, moved[2] = {NAN, NAN};
    const RollingModel models[2] = {RollingModel::epsd, RollingModel::relative};
    for (int m = 0; m < 2; ++m) {
      auto made = ball_on_plane(models[m], mu_r, gt, {0, 0, 0}, dt);
      if (!made) { out.push_back(failed_case("rolling_epsd.sphere_on_slope", made.error())); return out; }
      BallOnPlane bp = std::move(made).value();
      Simulation& sim = bp.sim;
      const double x0 = sim.position_m(bp.ball).x;
      sim.run_for(0.05);
      double sum2 = 0;
      const int n = static_cast<int>(0.05 / dt);
      for (int k = 0; k < n; ++k) {
        sim.step();
        sum2 += norm2(sim.angular_velocity_rad_s(bp.ball));
      }
      rms[m] = std::sqrt(sum2 / n);
      moved[m] = sim.position_m(bp.ball).x - x0;
    }
    out.push_back(make_case("rolling_epsd.sphere_on_slope", "epsd: distance moved in 0.1 s at tan(slope) = mu_r/2 (m)",
                            0.0, moved[0], 1e-6, false));
    out.push_back(make_case("rolling_epsd.sphere_on_slope",
                            "epsd RMS spin over the last 50 ms / the constant torque's (relative: " +
                                std::to_string(rms[1]) + " rad/s)",
                            0.0, rms[1] > 0 ? rms[0] / rms[1] : NAN, 0.01, false));
  }
  return out;
}

std::vector<VerificationCase> verify_rolling_friction() {
  std::vector<VerificationCase> out;
  const double mu_r = 0.1, v0 = 0.05, g = 9.81, dt = 2e-6;
  auto made = ball_on_plane(RollingModel::own, mu_r, {0, 0, -g}, {v0, 0, 0}, dt);
  if (!made) { out.push_back(failed_case("rolling_friction.sphere_on_plane", made.error())); return out; }
  BallOnPlane bp = std::move(made).value();
  Simulation& sim = bp.sim;
  const int id = bp.ball;
  const double a = 5.0 / 7.0 * mu_r * g;
  const double t_exp = v0 / a, s_exp = v0 * v0 / (2.0 * a);
  double t_prev = 0, vx_prev = v0, x_prev = 0;
  double t_stop = NAN, s_stop = NAN;
  for (std::int64_t k = 0; k < static_cast<std::int64_t>(3.0 * t_exp / dt); ++k) {
    sim.step();
    const double vx = sim.velocity_m_per_s(id).x, x = sim.position_m(id).x;
    if (vx <= 0.0) {
      t_stop = crossing(t_prev, vx_prev, sim.time_s(), vx);
      s_stop = x_prev + (x - x_prev) * (t_stop - t_prev) / (sim.time_s() - t_prev);
      break;
    }
    t_prev = sim.time_s(); vx_prev = vx; x_prev = x;
  }
  out.push_back(make_case("rolling_friction.sphere_on_plane", "time to stop (s)", t_exp, t_stop, 0.01));
  out.push_back(make_case("rolling_friction.sphere_on_plane", "rolling distance (m)", s_exp, s_stop, 0.01));
  return out;
}

namespace {
// Closed box of elastic frictionless balls under gravity; relative change of the mechanical
// energy between two contact-free instants `steps` apart.
struct BoxRun { double drift = NAN; std::int64_t contacts = 0, steps = 0; };
BoxRun elastic_box(double dt, std::int64_t steps) {
  SceneSettings s = impact_scene(1.0, 0.0, 0.0, dt);
  s.simulation.gravity_m_per_s2 = {0, 0, -9.81};
  auto made = Simulation::create(s);
  Simulation sim = std::move(made).value();
  const double L = 0.03, r = 4.75e-3;
  BodySettings box;
  box.name = "box";
  box.primitives = {Primitive::plane({0, 0, 0}, {1, 0, 0}), Primitive::plane({L, 0, 0}, {-1, 0, 0}),
                    Primitive::plane({0, 0, 0}, {0, 1, 0}), Primitive::plane({0, L, 0}, {0, -1, 0}),
                    Primitive::plane({0, 0, 0}, {0, 0, 1}), Primitive::plane({0, 0, L}, {0, 0, -1})};
  (void)sim.add_body(box);
  // 8 balls on a 2x2x2 lattice, speeds ~2 m/s in fixed directions
  int k = 0;
  for (int ix = 0; ix < 2; ++ix)
    for (int iy = 0; iy < 2; ++iy)
      for (int iz = 0; iz < 2; ++iz, ++k) {
        BallSettings b;
        b.radius_m = r;
        b.position_m = {L * (0.25 + 0.5 * ix), L * (0.25 + 0.5 * iy), L * (0.25 + 0.5 * iz)};
        const double ph = 0.7 * k + 0.3;
        b.velocity_m_per_s = {2.0 * std::cos(ph), 2.0 * std::sin(ph), 1.5 * std::cos(2.1 * ph)};
        (void)sim.add_ball(b);
      }
  sim.step();
  // Verlet's energy error is bounded during a contact and mostly returns after it:
  // compare at contact-free steps.
  auto settle = [&](std::int64_t limit) {
    for (std::int64_t j = 0; j < limit && sim.contact_count() > 0; ++j) sim.step();
  };
  settle(20000);
  const double e0 = sim.energy().mechanical_J();
  const std::int64_t start = sim.step_count();
  sim.run_steps(steps);
  settle(20000);
  BoxRun out;
  out.drift = (sim.energy().mechanical_J() - e0) / e0;
  out.contacts = sim.event_statistics().event_count();
  out.steps = sim.step_count() - start;
  return out;
}
}  // namespace

std::vector<VerificationCase> verify_energy_conservation() {
  std::vector<VerificationCase> out;
  // At 0.25 µs (~1/100 of a contact). At the production step of 1 µs each collision
  // changes its ball's energy by up to ~1e-4 of either sign (the Hertz force's onset falls
  // between two steps), which over 1e5 steps and ~400 collisions random-walks to ~1e-3.
  struct Case { double dt; double tol; };
  for (const Case c : {Case{0.25e-6, 1e-4}}) {
    const BoxRun r = elastic_box(c.dt, 100000);
    VerificationCase v = make_case("energy_conservation.elastic_box.dt=" + std::to_string(c.dt * 1e6).substr(0, 4) + "us",
                                   "relative change of the mechanical energy over 1e5 steps (" +
                                       std::to_string(r.contacts) + " contacts)",
                                   0.0, r.drift, c.tol, false);
    if (r.contacts < 20) v.pass = false;  // the box must actually exercise contacts
    out.push_back(v);
  }
  return out;
}

std::vector<VerificationCase> verify_rocking_cylinder() {
  std::vector<VerificationCase> out;
  const double dt = 2e-6, g = 9.81;
  SceneSettings s = impact_scene(0.5, 0.3, 0.05, dt);
  s.simulation.gravity_m_per_s2 = {0, 0, -g};
  auto made = Simulation::create(s);
  Simulation sim = std::move(made).value();
  const double rc = 0.0257, r = 4.75e-3;  // a planetary vial (docs/science.md §4), a 9.5 mm ball
  BodySettings vial;
  vial.name = "vial";
  vial.primitives = {Primitive::cylinder_inside({0, -0.05, 0}, {0, 1, 0}, rc, 0.1)};
  (void)sim.add_body(vial);
  BallSettings b;
  b.radius_m = r;
  b.position_m = {-(rc - r), 0, 0};  // released from the left-centre, at rest
  const int id = sim.add_ball(b).value();
  std::vector<double> peaks;
  std::vector<double> sides;
  double prev_vt = 0;
  bool have_prev = false;
  for (std::int64_t k = 0; k < static_cast<std::int64_t>(1.5 / dt); ++k) {
    sim.step();
    const Vec3 p = sim.position_m(id), v = sim.velocity_m_per_s(id);
    // tangential velocity along the circle (counter-clockwise in x–z seen along +y)
    const Vec3 radial = normalized(Vec3{p.x, 0, p.z});
    const Vec3 tangent{-radial.z, 0, radial.x};
    const double vt = dot(v, tangent);
    if (have_prev && (prev_vt > 0) != (vt > 0) && k > 100) {
      const double height = p.z + (rc - r);  // above the lowest position
      if (height < 1e-4) break;  // at rest (rolling friction's torque then only chatters)
      if (peaks.empty() || (p.x > 0) != (sides.back() > 0)) {  // one peak per swing
        peaks.push_back(height);
        sides.push_back(p.x);
      }
    }
    prev_vt = vt;
    have_prev = true;
  }
  int violations = 0;
  for (std::size_t i = 1; i < peaks.size(); ++i)
    if (!(peaks[i] < peaks[i - 1])) ++violations;
  VerificationCase c = make_case("rocking_ball.horizontal_cylinder", "rises of the successive peak heights (" +
                                     std::to_string(peaks.size()) + " peaks)", 0.0, violations, 0.0, false);
  if (peaks.size() < 4) c.pass = false;
  out.push_back(c);
  // first swing from 90 deg cannot rise above its start, and must lose energy (sliding at first)
  if (!peaks.empty())
    out.push_back(make_case("rocking_ball.horizontal_cylinder", "first peak below the release height (m)", rc - r,
                            peaks[0] < rc - r ? rc - r : peaks[0] + 1.0, 0.0, false));
  return out;
}

std::vector<VerificationCase> verify_responsive_rotor() {
  std::vector<VerificationCase> out;
  const TorqueLaw law = TorqueLaw::attritor();
  struct Case { const char* name; double drag; double expected; };
  const double w0 = -law.intercept_Nm / law.slope_Nm_s_per_rad;                 // T(w0) = 0
  const double w1 = law.intercept_Nm / (0.05 - law.slope_Nm_s_per_rad);          // T(w) = 0.05 w, above the bound
  const double w2 = law.saturation_torque_Nm / 3.0;                             // 100 = 3 w, below the bound
  for (const Case& c : {Case{"no_drag", 0.0, w0}, Case{"linear_drag_0.05", 0.05, w1}, Case{"saturated_drag_3", 3.0, w2}}) {
    SceneSettings s = impact_scene(0.9, 0.25, 0.01, 1e-6);
    auto made = Simulation::create(s);
    Simulation sim = std::move(made).value();
    BodySettings rotor;
    rotor.name = "impeller";
    rotor.motion = BodyMotion::responsive;
    rotor.inertia_kg_m2 = 0.01;
    rotor.torque_law = law;
    rotor.drag_Nm_s_per_rad = c.drag;
    rotor.primitives = {Primitive::capsule({-0.02, 0, 0.01}, {0.02, 0, 0.01}, 0.005)};
    const int id = sim.add_body(rotor).value();
    sim.run_for(0.08);  // time constant I / |dT/dw| <= 5 ms
    out.push_back(make_case(std::string("responsive_rotor.") + c.name, "settled speed (rad/s)", c.expected,
                            sim.body_speed_rad_s(id), 1e-4));
    if (c.drag == 0.0) {
      // energy: the torque law's work is the rotor's kinetic energy
      const double ke = 0.5 * 0.01 * sim.body_speed_rad_s(id) * sim.body_speed_rad_s(id);
      out.push_back(make_case(std::string("responsive_rotor.") + c.name, "motor work = rotor kinetic energy (J)", ke,
                              sim.body_account(id).motor_work_J, 1e-3));
    }
  }
  return out;
}

std::vector<VerificationCase> verify_energy_balance() {
  std::vector<VerificationCase> out;
  StirredBedSettings s;
  s.balls = 20;
  auto made = make_stirred_bed(s);
  if (!made) { out.push_back(failed_case("energy_balance.stirred_bed", made.error())); return out; }
  StirredBed bed = std::move(made).value();
  Simulation& sim = bed.sim;
  const EnergyState e0 = sim.energy();
  sim.run_for(0.5);
  const EnergyState e1 = sim.energy();
  const double work = sim.work_on_balls_J();
  const double diss = sim.dissipation().total_J();
  const double d_ke = (e1.kinetic_translational_J + e1.kinetic_rotational_J) - (e0.kinetic_translational_J + e0.kinetic_rotational_J);
  const double d_pe = e1.potential_J - e0.potential_J;
  const double d_el = (e1.elastic_normal_J + e1.elastic_tangential_J + e1.elastic_rolling_J) -
      (e0.elastic_normal_J + e0.elastic_tangential_J + e0.elastic_rolling_J);
  const double residual = work - d_ke - d_pe - d_el - diss;
  VerificationCase c = make_case("energy_balance.stirred_bed_0.5s",
                                 "|work in - dKE - dPE - dElastic - dissipated| / dissipated", 0.0,
                                 diss > 0 ? std::abs(residual) / diss : NAN, 0.01, false);
  if (!(diss > 0.0) || !(work > 0.0)) c.pass = false;
  out.push_back(c);
  // the time series carries the same books: its dissipated and drive power integrate to the totals
  double series_diss = 0, series_work = 0;
  for (const auto& smp : sim.series()) {
    series_diss += smp.dissipated_power_W * s.simulation.series_interval_s;
    series_work += smp.drive_power_W[static_cast<std::size_t>(bed.impeller)] * s.simulation.series_interval_s;
  }
  out.push_back(make_case("energy_balance.stirred_bed_0.5s", "time series: integral of dissipated power (J)", diss,
                          series_diss, 1e-8));
  out.push_back(make_case("energy_balance.stirred_bed_0.5s", "time series: integral of impeller drive power (J)", work,
                          series_work, 1e-8));
  return out;
}

std::vector<VerificationCase> verify_determinism() {
  std::vector<VerificationCase> out;
  auto run = [](std::uint64_t order_seed, int threads) -> std::uint64_t {
    StirredBedSettings s;
    s.balls = 30;
    s.creation_order_seed = order_seed;
    s.simulation.threads = threads;
    s.simulation.min_parallel_items = 0;  // really run the loops in parallel
    s.simulation.adaptive_team = false;   // on every step
    auto made = make_stirred_bed(s);
    if (!made) return 0;
    StirredBed bed = std::move(made).value();
    bed.sim.run_for(0.03);
    return site_state_hash(bed);
  };
  const std::uint64_t a = run(0, 1), b = run(0, 1);
  const std::uint64_t shuffled = run(12345, 1);
  const std::uint64_t reversed = run(777, 1);
  const std::uint64_t two = run(0, 2);
  auto same = [](std::uint64_t x, std::uint64_t y) { return x == y && x != 0 ? 1.0 : 0.0; };
  out.push_back(make_case("determinism.repeat", "bit-identical state after two runs (1 = yes)", 1.0, same(a, b), 0.0, false));
  out.push_back(make_case("determinism.creation_order", "bit-identical state for two shuffled creation orders (1 = yes)",
                          1.0, same(a, shuffled) * same(a, reversed), 0.0, false));
  out.push_back(make_case("determinism.threads", "bit-identical state on 1 and 2 threads (1 = yes)", 1.0, same(a, two), 0.0, false));
  return out;
}

std::vector<VerificationCase> run_verification() {
  std::vector<VerificationCase> all;
  for (auto group : {verify_normal_impacts, verify_restitution, verify_oblique_impacts, verify_rolling_friction,
                     verify_rolling_models, verify_elastic_plastic, verify_cohesion, verify_energy_conservation, verify_rocking_cylinder, verify_responsive_rotor,
                     verify_energy_balance, verify_determinism}) {
    auto cases = group();
    all.insert(all.end(), cases.begin(), cases.end());
  }
  return all;
}

}  // namespace milltwin::dem
