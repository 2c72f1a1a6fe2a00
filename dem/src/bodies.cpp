// The bodies: every branch on a body's motion (fixed, rotating, responsive, prescribed).
#include <algorithm>
#include <cmath>
#include <numbers>

#include "body_state.hpp"
#include "engine.hpp"

namespace milltwin::dem::detail {

namespace {

double primitive_reach(const Primitive& p, const Vec3& axis_point, const Vec3& axis) {
  auto dist_axis = [&](const Vec3& q) {
    const Vec3 d = q - axis_point;
    return norm(d - axis * dot(d, axis));
  };
  switch (p.kind) {
    case PrimitiveKind::plane: return 0.0;  // along the axis: invariant under the rotation
    case PrimitiveKind::disk:
    case PrimitiveKind::annulus: return dist_axis(p.point_m) + p.radius_m;
    case PrimitiveKind::cylinder_inside:
      return std::max(dist_axis(p.point_m), dist_axis(p.point_m + p.direction * p.length_m)) + p.radius_m;
    case PrimitiveKind::capsule: return std::max(dist_axis(p.point_m), dist_axis(p.point_b_m)) + p.radius_m;
    case PrimitiveKind::sphere: return dist_axis(p.point_m) + p.radius_m;
    case PrimitiveKind::frustum:
      return std::max(dist_axis(p.point_m), dist_axis(p.point_m + p.direction * p.length_m)) + std::max(p.radius_m, p.radius_b_m);
  }
  return 0.0;
}

// A sphere (local centre, radius) bounding a (bounded) primitive.
std::pair<Vec3, double> bounding_sphere(const Primitive& p) {
  switch (p.kind) {
    case PrimitiveKind::plane: return {p.point_m, 0.0};  // not allowed on prescribed bodies
    case PrimitiveKind::disk:
    case PrimitiveKind::annulus: return {p.point_m, p.radius_m};
    case PrimitiveKind::cylinder_inside:
      return {p.point_m + p.direction * (0.5 * p.length_m), std::hypot(0.5 * p.length_m, p.radius_m)};
    case PrimitiveKind::capsule:
      return {(p.point_m + p.point_b_m) * 0.5, 0.5 * norm(p.point_b_m - p.point_m) + p.radius_m};
    case PrimitiveKind::sphere: return {p.point_m, p.radius_m};
    case PrimitiveKind::frustum:
      return {p.point_m + p.direction * (0.5 * p.length_m), std::hypot(0.5 * p.length_m, std::max(p.radius_m, p.radius_b_m))};
  }
  return {p.point_m, 0.0};
}

}  // namespace

void lateral_forces(const BodyState& b, const Vec3& uu, const Vec3& vel, Vec3& f_el, Vec3& f_damp) {
  const BodySettings& s = b.s;
  f_el = uu * (-s.lateral_stiffness_N_per_m);
  f_damp = vel * (-s.lateral_damping_N_s_per_m);
  const double r = norm(uu);
  if (s.lateral_stop_stiffness_N_per_m > 0.0 && r > s.lateral_clearance_m) {
    const Vec3 n = uu * (1.0 / r);
    f_el -= n * (s.lateral_stop_stiffness_N_per_m * (r - s.lateral_clearance_m));
    f_damp -= n * (s.lateral_stop_damping_N_s_per_m * dot(vel, n));
  }
}

double lateral_elastic_J(const BodyState& b) {
  const BodySettings& s = b.s;
  double e = 0.5 * s.lateral_stiffness_N_per_m * norm2(b.u);
  const double r = norm(b.u);
  if (s.lateral_stop_stiffness_N_per_m > 0.0 && r > s.lateral_clearance_m)
    e += 0.5 * s.lateral_stop_stiffness_N_per_m * (r - s.lateral_clearance_m) * (r - s.lateral_clearance_m);
  return e;
}

BodyState make_body_state(const BodySettings& b) {
  BodyState s;
  s.s = b;
  s.axis = normalized(b.axis);
  s.s.axis = s.axis;
  s.angle_rad = b.angle_rad;
  s.cos_a = std::cos(b.angle_rad);
  s.sin_a = std::sin(b.angle_rad);
  s.speed_rad_s = b.motion == BodyMotion::fixed ? 0.0 : b.speed_rad_s;
  s.speed_half_rad_s = s.speed_rad_s;
  for (const auto& p : b.primitives) s.reach_m = std::max(s.reach_m, primitive_reach(p, b.axis_point_m, s.axis));
  if (b.motion == BodyMotion::responsive && (b.lateral_stiffness_N_per_m > 0.0 || b.lateral_stop_stiffness_N_per_m > 0.0)) {
    s.lateral = true;
    s.u = s.perp(b.lateral_offset_m);
    Vec3 f_el, f_damp;
    lateral_forces(s, s.u, Vec3{}, f_el, f_damp);
    s.f_sd = f_el;
    s.account.lateral_elastic_J = lateral_elastic_J(s);
  }
  if (b.motion == BodyMotion::responsive) s.account.kinetic_J = 0.5 * b.inertia_kg_m2 * s.speed_rad_s * s.speed_rad_s;
  if (b.motion == BodyMotion::prescribed) {
    // the body's axis for its torque and speed: the carrier's
    s.axis = normalized(b.prescribed.carrier_axis);
    s.s.axis = s.axis;
    s.s.axis_point_m = b.prescribed.carrier_point_m;
    s.angle_rad = 0.0;
    s.cos_a = 1.0;
    s.sin_a = 0.0;
    s.speed_rad_s = s.speed_half_rad_s = b.prescribed.carrier_speed_rad_s;
    for (const auto& p : b.primitives) s.bounds.push_back(bounding_sphere(p));
    prescribed_pose(s, 0.0, s.R, s.T, s.kin_full);
    s.kin_half = s.kin_full;
  }
  if (b.motion == BodyMotion::responsive) s.motor_torque_Nm = b.torque_law.torque_Nm(s.speed_rad_s) - b.drag_Nm_s_per_rad * s.speed_rad_s;
  return s;
}

void prescribed_pose(const BodyState& b, double t, Vec3 R[3], Vec3& T, BodyState::Kin& k) {
  const PrescribedMotion& m = b.s.prescribed;
  const Vec3 su = normalized(m.spin_axis), cu = normalized(m.carrier_axis);
  const double as = m.spin_speed_rad_s * t, ac = m.carrier_speed_rad_s * t;
  const double cs = std::cos(as), ss = std::sin(as), cc = std::cos(ac), sc = std::sin(ac);
  Vec3 P, Pd;
  const std::size_t nh = std::max(m.path_cos_m.size(), m.path_sin_m.size());
  for (std::size_t h = 0; h < nh; ++h) {
    const double kw = static_cast<double>(h + 1) * m.path_frequency_rad_s;
    const double a = kw * t, ca = std::cos(a), sa = std::sin(a);
    const Vec3 vc = h < m.path_cos_m.size() ? m.path_cos_m[h] : Vec3{};
    const Vec3 vs = h < m.path_sin_m.size() ? m.path_sin_m[h] : Vec3{};
    P += vc * (ca - 1.0) + vs * sa;
    Pd += (vc * (-sa) + vs * ca) * kw;
  }
  if (!m.sines.empty()) {  // a loudspeaker's sines (the hopper)
    Vec3 sd;
    P += dem::sines_displacement_m(m, t, &sd);
    Pd += sd;
  }
  auto CS = [&](const Vec3& q) { return rotate_about(rotate_about(q, su, cs, ss), cu, cc, sc); };
  R[0] = CS({1, 0, 0});
  R[1] = CS({0, 1, 0});
  R[2] = CS({0, 0, 1});
  const Vec3 sp = m.spin_point_m, cp = m.carrier_point_m;
  const Vec3 c_sp_cp = rotate_about(sp - cp, cu, cc, sc);  // C (sp - cp)
  T = P + cp + c_sp_cp - CS(sp);
  k.p_dot = Pd;
  k.wc = cu * m.carrier_speed_rad_s;
  k.ws = rotate_about(su, cu, cc, sc) * m.spin_speed_rad_s;
  k.o1 = P + cp;
  k.o2 = P + cp + c_sp_cp;
}

Vec3 to_body(const BodyState& b, const Vec3& p) {
  if (b.s.motion == BodyMotion::fixed) return p;
  if (b.s.motion == BodyMotion::prescribed) {
    const Vec3 d = p - b.T;
    return {dot(b.R[0], d), dot(b.R[1], d), dot(b.R[2], d)};
  }
  const Vec3 ap = b.axis_at();
  return b.s.axis_point_m + rotate_about(p - ap, b.axis, b.cos_a, -b.sin_a);
}

Vec3 to_world_dir(const BodyState& b, const Vec3& d) {
  if (b.s.motion == BodyMotion::fixed) return d;
  if (b.s.motion == BodyMotion::prescribed) return b.R[0] * d.x + b.R[1] * d.y + b.R[2] * d.z;
  return rotate_about(d, b.axis, b.cos_a, b.sin_a);
}

Vec3 to_world_point(const BodyState& b, const Vec3& q) {
  if (b.s.motion == BodyMotion::fixed) return q;
  if (b.s.motion == BodyMotion::prescribed) return b.T + b.R[0] * q.x + b.R[1] * q.y + b.R[2] * q.z;
  return b.axis_at() + rotate_about(q - b.s.axis_point_m, b.axis, b.cos_a, b.sin_a);
}

Vec3 body_point_now(const BodyState& b, const Vec3& q) {
  switch (b.s.motion) {
    case BodyMotion::fixed: return q;
    case BodyMotion::prescribed: return b.T + b.R[0] * q.x + b.R[1] * q.y + b.R[2] * q.z;
    default: {
      const double a = b.angle_rad - b.s.angle_rad;
      return b.axis_at() + rotate_about(q - b.s.axis_point_m, b.axis, std::cos(a), std::sin(a));
    }
  }
}

bool turns_by_angle(const BodyState& b) {
  return b.s.motion == BodyMotion::rotating || b.s.motion == BodyMotion::responsive;
}

double body_half_step(BodyState& b, double t, double dt, double& rebuild_disp) {
  const double h = 0.5 * dt;
  double bd = 0.0;  // this body's bound (the rebuild test keeps its own, older form: rebuild_disp)
  switch (b.s.motion) {
    case BodyMotion::fixed: break;
    case BodyMotion::rotating:
      b.speed_half_rad_s = b.speed_rad_s;
      b.angle_rad = b.s.angle_rad + b.s.speed_rad_s * (t + dt);
      break;
    case BodyMotion::responsive:
      b.speed_half_rad_s = b.speed_rad_s + (b.motor_torque_Nm + b.ball_torque_Nm) * (h / b.s.inertia_kg_m2);
      b.angle_rad += b.speed_half_rad_s * dt;
      if (b.lateral) {
        b.vu_half = b.vu + (b.f_balls + b.f_sd) * (h / b.s.lateral_mass_kg);
        b.u += b.vu_half * dt;
        rebuild_disp = std::max(rebuild_disp, norm(b.u - b.u_rb));
        bd += norm(b.u - b.u_rb);
      }
      break;
    case BodyMotion::prescribed: {
      Vec3 Rh[3], Th;
      prescribed_pose(b, t + h, Rh, Th, b.kin_half);
      prescribed_pose(b, t + dt, b.R, b.T, b.kin_full);
      b.angle_rad = b.s.prescribed.carrier_speed_rad_s * (t + dt);
      b.speed_rad_s = b.speed_half_rad_s = b.s.prescribed.carrier_speed_rad_s;
      // largest displacement of a wall point since the rebuild (Frobenius bound on R - R_rb)
      double fro2 = 0.0;
      for (int c = 0; c < 3; ++c) fro2 += norm2(b.R[c] - b.R_rb[c]);
      const double fro = std::sqrt(fro2);
      for (const auto& [cq, rho] : b.bounds) {
        const Vec3 now = b.T + b.R[0] * cq.x + b.R[1] * cq.y + b.R[2] * cq.z;
        const Vec3 then = b.T_rb + b.R_rb[0] * cq.x + b.R_rb[1] * cq.y + b.R_rb[2] * cq.z;
        rebuild_disp = std::max(rebuild_disp, norm(now - then) + fro * rho);
        bd = std::max(bd, norm(now - then) + fro * rho);
      }
      break;
    }
  }
  if (turns_by_angle(b)) {
    b.cos_a = std::cos(b.angle_rad);
    b.sin_a = std::sin(b.angle_rad);
    rebuild_disp = std::max(rebuild_disp, b.reach_m * std::abs(b.angle_rad - b.angle_at_rebuild));
    bd += b.reach_m * std::abs(b.angle_rad - b.angle_at_rebuild);
  }
  b.disp_bound_m = bd;
  return bd;
}

void body_full_step(BodyState& b, double dt) {
  const double h = 0.5 * dt;
  if (b.s.motion == BodyMotion::responsive) {
    const double wh = b.speed_half_rad_s;
    const double t_law = b.s.torque_law.torque_Nm(wh), t_drag = b.s.drag_Nm_s_per_rad * wh;
    b.motor_torque_Nm = t_law - t_drag;
    b.speed_rad_s = wh + (b.motor_torque_Nm + b.ball_torque_Nm) * (h / b.s.inertia_kg_m2);
    // the books use the full-step speed, as the contacts' works do
    b.account.motor_work_J += t_law * b.speed_rad_s * dt;
    b.win_motor_J += t_law * b.speed_rad_s * dt;
    b.account.drag_dissipated_J += t_drag * b.speed_rad_s * dt;
    b.account.kinetic_J = 0.5 * b.s.inertia_kg_m2 * b.speed_rad_s * b.speed_rad_s;
    if (b.lateral) {
      Vec3 f_el, f_damp;
      lateral_forces(b, b.u, b.vu_half, f_el, f_damp);
      b.f_sd = f_el + f_damp;
      b.vu = b.vu_half + (b.f_balls + b.f_sd) * (h / b.s.lateral_mass_kg);
      b.account.damper_dissipated_J -= dot(f_damp, b.vu_half) * dt;
      b.account.kinetic_J += 0.5 * b.s.lateral_mass_kg * norm2(b.vu);
      b.account.lateral_elastic_J = lateral_elastic_J(b);
    }
  } else if (motor_does_wall_work(b)) {
    b.motor_torque_Nm = -b.ball_torque_Nm;
  }
  b.account.speed_rad_s = b.speed_rad_s;
  b.account.motor_torque_Nm = b.motor_torque_Nm;
  b.account.ball_torque_Nm = b.ball_torque_Nm;
}

void body_mark_rebuild(BodyState& b) {
  b.angle_at_rebuild = b.angle_rad;
  b.u_rb = b.u;
  for (int c = 0; c < 3; ++c) b.R_rb[c] = b.R[c];
  b.T_rb = b.T;
}

}  // namespace milltwin::dem::detail

// ---------------------------------------------------------------- the engine's bodies

namespace milltwin::dem {

Vec3 sines_displacement_m(const PrescribedMotion& m, double t, Vec3* velocity_m_per_s) {
  Vec3 S, Sd;
  for (const PrescribedMotion::Sine& sn : m.sines) {
    const double om = 2.0 * std::numbers::pi * sn.frequency_Hz, a = om * t + sn.phase_rad;
    S += sn.amplitude_m * (std::sin(a) - std::sin(sn.phase_rad));
    Sd += sn.amplitude_m * (om * std::cos(a));
  }
  if (m.sines_ramp_s > 0.0 && t < m.sines_ramp_s) {
    // the envelope and its derivative: the product rule keeps the velocity exact
    const double s = std::max(0.0, t / m.sines_ramp_s);
    const double e = s * s * s * (10.0 + s * (-15.0 + 6.0 * s));
    const double de = 30.0 * s * s * (1.0 - s) * (1.0 - s) / m.sines_ramp_s;
    Sd = Sd * e + S * de;
    S = S * e;
  }
  if (velocity_m_per_s) *velocity_m_per_s = Sd;
  return S;
}


// The walls where their bodies are now: the force pass then queries them in world
// coordinates (no per-pair change of frame).
void Simulation::Impl::update_world_primitives() {
  prims_world.resize(prims.size());
  for (std::size_t p = 0; p < prims.size(); ++p) {
    const BodyState& b = bodies[static_cast<std::size_t>(prim_body[p])];
    Primitive w = prims[p];
    if (b.s.motion != BodyMotion::fixed) {
      w.point_m = detail::to_world_point(b, prims[p].point_m);
      w.point_b_m = detail::to_world_point(b, prims[p].point_b_m);
      w.direction = detail::to_world_dir(b, prims[p].direction);
    }
    prims_world[p] = w;
  }
}

// Every body's half step at time t: `rebuild_disp` the largest bound the rebuild test
// uses, `walls_disp` the bound on any wall point's displacement since the rebuild (the
// bodies' bounds summed).
void Simulation::Impl::bodies_half_step(double dt, double& rebuild_disp, double& walls_disp) {
  for (auto& b : bodies) walls_disp += detail::body_half_step(b, t, dt, rebuild_disp);
}

void Simulation::Impl::bodies_full_step(double dt) {
  for (auto& b : bodies) detail::body_full_step(b, dt);
}

}  // namespace milltwin::dem
