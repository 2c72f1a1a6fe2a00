// Private: the engine's bodies — their state (data) and the kinematics every stage asks
// of them. Every branch on a body's motion (fixed, rotating, responsive, prescribed) is
// behind these functions: in bodies.cpp, or inline below for the four the force pass and
// the books ask per contact (a call from another file each time cost ~0.7 % of the
// attritor's step on one thread).
#pragma once

#include <utility>
#include <vector>

#include "milltwin/dem/accounting.hpp"
#include "milltwin/dem/geometry.hpp"
#include "milltwin/dem/vec3.hpp"

namespace milltwin::dem::detail {

struct BodyState {
  BodySettings s;
  Vec3 axis;           // unit
  double angle_rad = 0;
  double speed_rad_s = 0;       // full-step speed (after the second kick)
  double speed_half_rad_s = 0;  // speed used by the force pass
  double cos_a = 1, sin_a = 0;
  double angle_at_rebuild = 0;
  double reach_m = 0;           // farthest distance of its walls from the axis
  double disp_bound_m = 0;      // bound on its walls' displacement since the rebuild
  double ball_torque_Nm = 0;    // this step
  double motor_torque_Nm = 0;   // this step
  BodyAccount account;
  // lateral play (responsive): offset u of the axis, its velocity (full and half step),
  // the balls' force on the body perpendicular to the axis and the spring–damper's force
  bool lateral = false;
  Vec3 u, vu, vu_half, f_balls, f_sd, u_rb;
  Vec3 axis_at() const { return lateral ? s.axis_point_m + u : s.axis_point_m; }
  Vec3 perp(const Vec3& f) const { return f - axis * dot(f, axis); }
  // prescribed motion: pose world = T + R q (R by columns), the velocity field
  // v(P) = p_dot + wc x (P - o1) + ws x (P - o2) at the half step and at the full step,
  // the pose at the last rebuild and the walls' bounding spheres (for the skin test)
  struct Kin {
    Vec3 p_dot, wc, ws, o1, o2;
  };
  Vec3 R[3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  Vec3 T;
  Kin kin_half, kin_full;
  Vec3 R_rb[3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  Vec3 T_rb;
  std::vector<std::pair<Vec3, double>> bounds;
  // series accumulators
  double win_work_J = 0, win_motor_J = 0, win_speed_sum = 0, win_torque_sum = 0;
};

// A body as add_body makes it from its settings (validated).
BodyState make_body_state(const BodySettings& b);
// The lateral spring–damper and stop on the offset u moving at vel: elastic part into
// f_el, damping part into f_damp (their sum acts on the moving mass).
void lateral_forces(const BodyState& b, const Vec3& uu, const Vec3& vel, Vec3& f_el, Vec3& f_damp);
double lateral_elastic_J(const BodyState& b);

// The pose and velocity field of a prescribed body at time t (geometry.hpp's formula).
void prescribed_pose(const BodyState& b, double t, Vec3 R[3], Vec3& T, BodyState::Kin& k);

// World point -> body frame (the body's walls are stored at angle 0).
Vec3 to_body(const BodyState& b, const Vec3& p);
// Body frame -> world: a point, a direction.
Vec3 to_world_point(const BodyState& b, const Vec3& q);
Vec3 to_world_dir(const BodyState& b, const Vec3& d);
// Where the material point that was at q (world, t = 0) is now.
Vec3 body_point_now(const BodyState& b, const Vec3& q);
// Velocity of the body's material at world point p; `full`: after the step (the books),
// else at the half step (the force pass).
inline Vec3 wall_velocity(const BodyState& b, const Vec3& p, bool full) {
  if (b.s.motion == BodyMotion::fixed) return {};
  if (b.s.motion == BodyMotion::prescribed) {
    const BodyState::Kin& k = full ? b.kin_full : b.kin_half;
    return k.p_dot + cross(k.wc, p - k.o1) + cross(k.ws, p - k.o2);
  }
  if (b.lateral)
    return cross(b.axis * (full ? b.speed_rad_s : b.speed_half_rad_s), p - b.axis_at()) + (full ? b.vu : b.vu_half);
  return cross(b.axis * (full ? b.speed_rad_s : b.speed_half_rad_s), p - b.s.axis_point_m);
}
// The body's angular velocity (world).
inline Vec3 body_omega(const BodyState& b, bool full) {
  if (b.s.motion == BodyMotion::prescribed) {
    const BodyState::Kin& k = full ? b.kin_full : b.kin_half;
    return k.wc + k.ws;
  }
  return b.axis * (b.s.motion == BodyMotion::fixed ? 0.0 : (full ? b.speed_rad_s : b.speed_half_rad_s));
}
// The point of the axis the balls' torque on the body is taken about (force pass).
inline Vec3 torque_axis_point(const BodyState& b) {
  return b.s.motion == BodyMotion::prescribed ? b.kin_half.o1 : b.axis_at();
}
// Whether the body's motor does exactly the work of its walls on the balls (a body whose
// motion is imposed: rotating, prescribed).
inline bool motor_does_wall_work(const BodyState& b) {
  return b.s.motion == BodyMotion::rotating || b.s.motion == BodyMotion::prescribed;
}
// Whether the body turns about its axis by an angle (rotating, responsive).
bool turns_by_angle(const BodyState& b);

// The half step of a body's motion (the first kick and drift; prescribed: its pose at
// t + dt/2 and t + dt); returns the bound on its walls' displacement since the rebuild
// and raises `rebuild_disp` to the older bound the rebuild test uses.
double body_half_step(BodyState& b, double t, double dt, double& rebuild_disp);
// The second half of a body's step from this step's ball torque and force.
void body_full_step(BodyState& b, double dt);
// The body's pose now becomes the rebuild's reference.
void body_mark_rebuild(BodyState& b);

}  // namespace milltwin::dem::detail
