#include "milltwin/dem/geometry.hpp"

#include "surface_contact_inline.hpp"

#include <algorithm>
#include <cmath>

namespace milltwin::dem {

Primitive Primitive::plane(Vec3 point_m, Vec3 normal) {
  Primitive p; p.kind = PrimitiveKind::plane; p.point_m = point_m; p.direction = normalized(normal); return p;
}
Primitive Primitive::disk(Vec3 centre_m, Vec3 normal, double radius_m) {
  Primitive p; p.kind = PrimitiveKind::disk; p.point_m = centre_m; p.direction = normalized(normal);
  p.radius_m = radius_m; return p;
}
Primitive Primitive::annulus(Vec3 centre_m, Vec3 normal, double inner_radius_m, double outer_radius_m) {
  Primitive p; p.kind = PrimitiveKind::annulus; p.point_m = centre_m; p.direction = normalized(normal);
  p.inner_radius_m = inner_radius_m; p.radius_m = outer_radius_m; return p;
}
Primitive Primitive::cylinder_inside(Vec3 base_centre_m, Vec3 axis, double radius_m, double length_m) {
  Primitive p; p.kind = PrimitiveKind::cylinder_inside; p.point_m = base_centre_m; p.direction = normalized(axis);
  p.radius_m = radius_m; p.length_m = length_m; return p;
}
Primitive Primitive::capsule(Vec3 a_m, Vec3 b_m, double radius_m) {
  Primitive p; p.kind = PrimitiveKind::capsule; p.point_m = a_m; p.point_b_m = b_m; p.radius_m = radius_m; return p;
}
Primitive Primitive::sphere(Vec3 centre_m, double radius_m) {
  Primitive p; p.kind = PrimitiveKind::sphere; p.point_m = centre_m; p.radius_m = radius_m; return p;
}

Primitive Primitive::frustum(Vec3 base_centre_m, Vec3 axis, double radius_m, double radius_b_m, double length_m,
                             bool edge_a, bool edge_b) {
  Primitive p; p.kind = PrimitiveKind::frustum; p.point_m = base_centre_m; p.direction = normalized(axis);
  p.radius_m = radius_m; p.radius_b_m = radius_b_m; p.length_m = length_m; p.edge_a = edge_a; p.edge_b = edge_b; return p;
}

SurfaceContact surface_contact(const Primitive& p, const Vec3& c, double r) {
  return detail::surface_contact_inline(p, c, r);
}

Status validate_body(const BodySettings& b, const std::string& f) {
  auto bad = [&](const std::string& field, const std::string& what) -> Status {
    return Error{f + "." + field + " " + what};
  };
  if (!(norm(b.axis) > 0.0) || !std::isfinite(norm(b.axis))) return bad("axis", "must be a non-zero vector");
  if (!std::isfinite(b.speed_rad_s)) return bad("speed_rad_s", "must be finite");
  if (b.material < 0) return bad("material", "must name a material");
  if (b.motion == BodyMotion::responsive) {
    if (!(b.inertia_kg_m2 > 0.0) || !std::isfinite(b.inertia_kg_m2)) return bad("inertia_kg_m2", "must be > 0");
    if (!(b.drag_Nm_s_per_rad >= 0.0)) return bad("drag_Nm_s_per_rad", "must be >= 0");
    if (!(b.lateral_stiffness_N_per_m >= 0.0) || !std::isfinite(b.lateral_stiffness_N_per_m))
      return bad("lateral_stiffness_N_per_m", "must be >= 0");
    if (!(b.lateral_damping_N_s_per_m >= 0.0) || !std::isfinite(b.lateral_damping_N_s_per_m))
      return bad("lateral_damping_N_s_per_m", "must be >= 0");
    if (!(b.lateral_clearance_m >= 0.0) || !std::isfinite(b.lateral_clearance_m))
      return bad("lateral_clearance_m", "must be >= 0");
    if (!(b.lateral_stop_stiffness_N_per_m >= 0.0) || !std::isfinite(b.lateral_stop_stiffness_N_per_m))
      return bad("lateral_stop_stiffness_N_per_m", "must be >= 0");
    if (!(b.lateral_stop_damping_N_s_per_m >= 0.0) || !std::isfinite(b.lateral_stop_damping_N_s_per_m))
      return bad("lateral_stop_damping_N_s_per_m", "must be >= 0");
    if ((b.lateral_stiffness_N_per_m > 0.0 || b.lateral_stop_stiffness_N_per_m > 0.0) &&
        !(b.lateral_mass_kg > 0.0 && std::isfinite(b.lateral_mass_kg)))
      return bad("lateral_mass_kg", "must be > 0 when the axis has lateral play");
    const auto& L = b.torque_law;
    if (!std::isfinite(L.saturation_torque_Nm) || !std::isfinite(L.speed_bound_rad_s) ||
        !std::isfinite(L.intercept_Nm) || !std::isfinite(L.slope_Nm_s_per_rad))
      return bad("torque_law", "must have finite coefficients");
  }
  if (b.motion == BodyMotion::prescribed) {
    const auto& m = b.prescribed;
    if (!(norm(m.spin_axis) > 0.0) || !std::isfinite(norm(m.spin_axis))) return bad("prescribed.spin_axis", "must be a non-zero vector");
    if (!(norm(m.carrier_axis) > 0.0) || !std::isfinite(norm(m.carrier_axis)))
      return bad("prescribed.carrier_axis", "must be a non-zero vector");
    if (!std::isfinite(m.spin_speed_rad_s) || !std::isfinite(m.carrier_speed_rad_s) || !std::isfinite(m.path_frequency_rad_s))
      return bad("prescribed", "speeds and path frequency must be finite");
    if (m.path_cos_m.size() + m.path_sin_m.size() > 0 && !(m.path_frequency_rad_s != 0.0))
      return bad("prescribed.path_frequency_rad_s", "must be non-zero when the path has harmonics");
    for (const auto& p : b.primitives)
      if (p.kind == PrimitiveKind::plane) return bad("primitives", "of a prescribed body must be bounded (a disk, not a plane)");
    for (std::size_t k = 0; k < m.sines.size(); ++k) {
      const auto& sn = m.sines[k];
      const std::string sf = "prescribed.sines[" + std::to_string(k) + "].";
      if (!std::isfinite(norm(sn.amplitude_m))) return bad(sf + "amplitude_m", "must be finite");
      if (!(sn.frequency_Hz >= 0.0) || !std::isfinite(sn.frequency_Hz)) return bad(sf + "frequency_Hz", "must be >= 0");
      if (!std::isfinite(sn.phase_rad)) return bad(sf + "phase_rad", "must be finite");
    }
    if (!(m.sines_ramp_s >= 0.0) || !std::isfinite(m.sines_ramp_s)) return bad("prescribed.sines_ramp_s", "must be >= 0");
  }
  const Vec3 axis = normalized(b.axis);
  for (std::size_t i = 0; i < b.primitives.size(); ++i) {
    const auto& p = b.primitives[i];
    const std::string pf = "primitives[" + std::to_string(i) + "].";
    switch (p.kind) {
      case PrimitiveKind::plane:
        if (!(norm(p.direction) > 0.5)) return bad(pf + "direction", "must be a non-zero normal");
        if ((b.motion == BodyMotion::rotating || b.motion == BodyMotion::responsive) &&
            std::abs(std::abs(dot(p.direction, axis)) - 1.0) > 1e-12)
          return bad(pf + "direction", "of a plane on a moving body must be along the body's axis");
        break;
      case PrimitiveKind::disk:
      case PrimitiveKind::annulus:
        if (!(norm(p.direction) > 0.5)) return bad(pf + "direction", "must be a non-zero normal");
        if (!(p.radius_m > 0.0)) return bad(pf + "radius_m", "must be > 0");
        if (p.kind == PrimitiveKind::annulus && !(p.inner_radius_m >= 0.0 && p.inner_radius_m < p.radius_m))
          return bad(pf + "inner_radius_m", "must be in [0, radius_m)");
        break;
      case PrimitiveKind::cylinder_inside:
        if (!(norm(p.direction) > 0.5)) return bad(pf + "direction", "must be a non-zero axis");
        if (!(p.radius_m > 0.0)) return bad(pf + "radius_m", "must be > 0");
        if (!(p.length_m > 0.0)) return bad(pf + "length_m", "must be > 0");
        break;
      case PrimitiveKind::capsule:
      case PrimitiveKind::sphere:
        if (!(p.radius_m > 0.0)) return bad(pf + "radius_m", "must be > 0");
        break;
      case PrimitiveKind::frustum:
        if (!(norm(p.direction) > 0.5)) return bad(pf + "direction", "must be a non-zero axis");
        if (!(p.radius_m >= 0.0) || !std::isfinite(p.radius_m)) return bad(pf + "radius_m", "must be >= 0");
        if (!(p.radius_b_m >= 0.0) || !std::isfinite(p.radius_b_m)) return bad(pf + "radius_b_m", "must be >= 0");
        if (!(p.radius_m + p.radius_b_m > 0.0)) return bad(pf + "radius_b_m", "and radius_m must not both be 0");
        if (!(p.length_m > 0.0) || !std::isfinite(p.length_m)) return bad(pf + "length_m", "must be > 0");
        break;
    }
  }
  return Ok{};
}

}  // namespace milltwin::dem
