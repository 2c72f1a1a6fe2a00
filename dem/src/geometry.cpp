#include "milltwin/dem/geometry.hpp"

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

namespace {
// Contact with the closest point q of a surface of zero thickness.
SurfaceContact towards_point(const Vec3& c, const Vec3& q, double r) {
  SurfaceContact s;
  const Vec3 w = q - c;
  const double dist = norm(w);
  if (dist <= 0.0) return s;  // centre on the surface: no defined normal
  s.overlap_m = r - dist;
  s.normal = w * (1.0 / dist);
  s.valid = true;
  return s;
}
// Contact with a solid of radius rs around the point q (capsule, sphere).
SurfaceContact outside_of(const Vec3& c, const Vec3& q, double rs, double r) {
  SurfaceContact s;
  const Vec3 w = q - c;
  const double dist = norm(w);
  if (dist <= 0.0) return s;
  s.overlap_m = r + rs - dist;
  s.normal = w * (1.0 / dist);
  s.valid = true;
  return s;
}
}  // namespace

SurfaceContact surface_contact(const Primitive& p, const Vec3& c, double r) {
  switch (p.kind) {
    case PrimitiveKind::plane: {
      SurfaceContact s;
      s.overlap_m = r - dot(c - p.point_m, p.direction);
      s.normal = -p.direction;
      s.valid = true;
      return s;
    }
    case PrimitiveKind::disk:
    case PrimitiveKind::annulus: {
      const Vec3 q = c - p.point_m;
      const double h = dot(q, p.direction);
      const Vec3 inplane = q - p.direction * h;
      const double rho = norm(inplane);
      const double lo = p.kind == PrimitiveKind::annulus ? p.inner_radius_m : 0.0;
      const double clamped = std::clamp(rho, lo, p.radius_m);
      Vec3 cp;
      if (rho > 0.0) cp = p.point_m + inplane * (clamped / rho);
      else if (lo == 0.0) cp = p.point_m;
      else return {};  // on the axis of an opening: every rim point is as close
      return towards_point(c, cp, r);
    }
    case PrimitiveKind::cylinder_inside: {
      const Vec3 q = c - p.point_m;
      const double s_ax = dot(q, p.direction);
      if (s_ax < 0.0 || s_ax > p.length_m) return {};
      const Vec3 radial = q - p.direction * s_ax;
      const double rho = norm(radial);
      if (rho <= 0.0) return {};
      SurfaceContact s;
      s.overlap_m = r - (p.radius_m - rho);
      s.normal = radial * (1.0 / rho);
      s.valid = true;
      return s;
    }
    case PrimitiveKind::capsule: {
      const Vec3 ab = p.point_b_m - p.point_m;
      const double len2 = norm2(ab);
      double t = len2 > 0.0 ? dot(c - p.point_m, ab) / len2 : 0.0;
      t = std::clamp(t, 0.0, 1.0);
      return outside_of(c, p.point_m + ab * t, p.radius_m, r);
    }
    case PrimitiveKind::sphere:
      return outside_of(c, p.point_m, p.radius_m, r);
  }
  return {};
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
    const auto& L = b.torque_law;
    if (!std::isfinite(L.saturation_torque_Nm) || !std::isfinite(L.speed_bound_rad_s) ||
        !std::isfinite(L.intercept_Nm) || !std::isfinite(L.slope_Nm_s_per_rad))
      return bad("torque_law", "must have finite coefficients");
  }
  const Vec3 axis = normalized(b.axis);
  for (std::size_t i = 0; i < b.primitives.size(); ++i) {
    const auto& p = b.primitives[i];
    const std::string pf = "primitives[" + std::to_string(i) + "].";
    switch (p.kind) {
      case PrimitiveKind::plane:
        if (!(norm(p.direction) > 0.5)) return bad(pf + "direction", "must be a non-zero normal");
        if (b.motion != BodyMotion::fixed && std::abs(std::abs(dot(p.direction, axis)) - 1.0) > 1e-12)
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
    }
  }
  return Ok{};
}

}  // namespace milltwin::dem
