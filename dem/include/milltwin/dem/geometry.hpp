// milltwin::dem — the mill's walls as analytic primitives grouped into bodies.
// A body is fixed, rotates about an axis at a prescribed speed, moves by prescribed
// kinematics (a periodic path, a spin carried by a carrier rotation), or is responsive: a
// rigid rotor with inertia about its axis, turned by a torque law T(w) (docs/science.md §5).
#pragma once

#include <string>
#include <vector>

#include "milltwin/dem/result.hpp"
#include "milltwin/dem/vec3.hpp"

namespace milltwin::dem {

enum class PrimitiveKind { plane, disk, annulus, cylinder_inside, capsule, sphere, frustum };

// One analytic surface, in world coordinates at the body's angle 0. Make them with the
// factory functions; fields not used by a kind are ignored.
struct Primitive {
  PrimitiveKind kind = PrimitiveKind::plane;
  Vec3 point_m;          // plane: a point; disk/annulus: centre; cylinder: base centre; capsule: end a; sphere: centre
  Vec3 direction;        // plane: unit normal into the balls' side; disk/annulus: unit normal; cylinder: unit axis
  Vec3 point_b_m;        // capsule: end b
  double radius_m = 0;   // disk/annulus outer, cylinder, capsule, sphere radius
  double inner_radius_m = 0;  // annulus: radius of the central opening
  double length_m = 0;   // cylinder, frustum: length along direction from point_m
  double radius_b_m = 0; // frustum: radius at the far end (point_m + direction * length_m); radius_m at point_m
  bool edge_a = true, edge_b = true;  // frustum: its rim at point_m / at the far end is an edge (a free end or a lip);
                                      // false: an end joined to another wall, no contact beyond it

  // Half-space boundary: balls live on the side `normal` points to.
  static Primitive plane(Vec3 point_m, Vec3 normal);
  // Thin two-sided disk.
  static Primitive disk(Vec3 centre_m, Vec3 normal, double radius_m);
  // Thin two-sided ring (a lid with a central opening).
  static Primitive annulus(Vec3 centre_m, Vec3 normal, double inner_radius_m, double outer_radius_m);
  // The inside wall of a finite cylinder (no end caps: add disks or planes).
  static Primitive cylinder_inside(Vec3 base_centre_m, Vec3 axis, double radius_m, double length_m);
  // Solid segment-swept sphere (an impeller bar or shaft); balls stay outside.
  static Primitive capsule(Vec3 a_m, Vec3 b_m, double radius_m);
  // Solid sphere; balls stay outside.
  static Primitive sphere(Vec3 centre_m, double radius_m);
  // Thin two-sided conical shell (a hopper's cone; equal radii: a tube): radius radius_m at
  // base_centre_m, radius_b_m at base_centre_m + axis * length_m. A rim marked an edge is
  // one a ball can touch (an outlet's lip, a tube's free end); at an end joined to another
  // wall (edge false) the shell ends with no contact beyond it, as cylinder_inside does, so
  // that a ball in the joint is not pushed twice. Contact: dem/src/frustum_contact.hpp.
  static Primitive frustum(Vec3 base_centre_m, Vec3 axis, double radius_m, double radius_b_m, double length_m,
                           bool edge_a = true, bool edge_b = true);
};

// Closest-surface query of a ball against a primitive (in the primitive's frame).
struct SurfaceContact {
  double overlap_m = 0;  // > 0 when the ball penetrates; the gap is -overlap_m
  Vec3 normal;           // unit, from the ball's centre towards the surface
  bool valid = false;    // false where the primitive cannot be in contact (beyond a cylinder's end)
};
SurfaceContact surface_contact(const Primitive& p, const Vec3& centre_m, double ball_radius_m);

// Torque law of a responsive body, T(w) in N m for w in rad/s: the saturation torque below
// the speed bound, intercept + slope * w at and above it (docs/science.md §5). A value: the
// caller may replace it between runs (Simulation::set_torque_law).
struct TorqueLaw {
  double saturation_torque_Nm = 100.0;
  double speed_bound_rad_s = 403.0 * 2.0 * 3.14159265358979323846 / 60.0;
  double intercept_Nm = 86.3;
  double slope_Nm_s_per_rad = -0.2 * 60.0 / (2.0 * 3.14159265358979323846);  // -0.2 N m per rpm

  double torque_Nm(double speed_rad_s) const {
    return speed_rad_s < speed_bound_rad_s ? saturation_torque_Nm : intercept_Nm + slope_Nm_s_per_rad * speed_rad_s;
  }
  // The attritor's measured law (docs/science.md §5), T = -0.2 w + 86.3 (w in rpm) at and above 403 rpm, 100 N m below.
  static TorqueLaw attritor() { return {}; }
};

enum class BodyMotion { fixed, rotating, responsive, prescribed };

// Prescribed rigid motion (BodyMotion::prescribed), with the body's walls given at t = 0:
//   world(q, t) = P(t) + C(t) [ S(t) (q - spin_point) + spin_point - carrier_point ] + carrier_point
// S(t): rotation by spin_speed * t about spin_axis through spin_point (a vial about its own
// axis); C(t): rotation by carrier_speed * t about carrier_axis through carrier_point (the
// sun wheel carrying it); P(t) = sum_k path_cos[k] (cos((k+1) w t) - 1) + path_sin[k] sin((k+1) w t),
// w = path_frequency_rad_s: a periodic translation (a shaker clamp's three-dimensional
// figure-eight is a few harmonics). Each part is optional (zero speed, no harmonics).
// Walls must be bounded (no planes: use disks).
struct PrescribedMotion {
  double path_frequency_rad_s = 0;
  std::vector<Vec3> path_cos_m, path_sin_m;  // harmonics 1, 2, ... (same length or shorter: zero)
  Vec3 spin_point_m;
  Vec3 spin_axis{0, 0, 1};
  double spin_speed_rad_s = 0;
  Vec3 carrier_point_m;
  Vec3 carrier_axis{0, 0, 1};
  double carrier_speed_rad_s = 0;
  // Added translations A_k (sin(2 pi f_k t + phase_k) - sin(phase_k)) at any frequencies
  // (a loudspeaker's sine and its modulating second sine), beside the harmonics above.
  struct Sine {
    Vec3 amplitude_m;
    double frequency_Hz = 0;
    double phase_rad = 0;
  };
  std::vector<Sine> sines;
  // > 0: the sines' amplitude rises from zero over this time, by the envelope
  // e(s) = 10 s^3 - 15 s^4 + 6 s^5, s = t / sines_ramp_s (1 after it), so the walls start at
  // rest (position, velocity and acceleration zero at t = 0) and join the steady sines with
  // continuous velocity and acceleration; 0: full amplitude (and velocity) at t = 0.
  double sines_ramp_s = 0;
};

// The sines' part of a prescribed translation at time t (the ramp included), and its exact
// time derivative in *velocity_m_per_s: the walls move by it and their work is booked with it.
Vec3 sines_displacement_m(const PrescribedMotion& m, double t_s, Vec3* velocity_m_per_s = nullptr);

struct BodySettings {
  std::string name = "wall";     // e.g. "vial", "impeller": names the events' partner kind
  int material = 0;              // index into the material table
  BodyMotion motion = BodyMotion::fixed;
  Vec3 axis_point_m;             // rotating/responsive: a point on the axis
  Vec3 axis{0, 0, 1};            // unit after normalisation; must be non-zero
  double speed_rad_s = 0;        // rotating: the prescribed speed; responsive: initial speed
  double angle_rad = 0;          // initial angle
  // responsive only
  double inertia_kg_m2 = 0;      // about the axis, > 0
  TorqueLaw torque_law;
  double drag_Nm_s_per_rad = 0;  // bearing drag, torque -drag * w
  // responsive only: lateral play of the axis (docs/science.md §5: the shaft has room in the
  // lid's opening), held by a spring–damper: force -k u - c du/dt on the moving mass, u the
  // axis's offset perpendicular to itself. Stiffness 0: no play.
  double lateral_stiffness_N_per_m = 0;
  double lateral_damping_N_s_per_m = 0;
  // A free clearance with a hard stop (the shaft meeting the edge of the opening that
  // holds it): beyond |u| = clearance a stiff radial spring with its own damping along the
  // offset. Either this or the spring above (or both) gives the axis play.
  double lateral_clearance_m = 0;
  double lateral_stop_stiffness_N_per_m = 0;   // 0: no stop
  double lateral_stop_damping_N_s_per_m = 0;
  double lateral_mass_kg = 0;    // > 0 with play
  Vec3 lateral_offset_m;         // initial offset (its part along the axis is dropped)
  // prescribed only
  PrescribedMotion prescribed;
  std::vector<Primitive> primitives;
};

// Checks a body (field names as "bodies[2].primitives[0].radius_m").
Status validate_body(const BodySettings& b, const std::string& field);

}  // namespace milltwin::dem
