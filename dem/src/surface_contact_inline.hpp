// Private: the closest-surface query, inline so the engine's force pass can inline it
// (geometry.hpp's surface_contact is the same function).
#pragma once

#include <algorithm>
#include <cmath>

#include "milltwin/dem/geometry.hpp"
#include "frustum_contact.hpp"

namespace milltwin::dem::detail {

// Contact with the closest point q of a surface of zero thickness.
inline SurfaceContact towards_point(const Vec3& c, const Vec3& q, double r) {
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
inline SurfaceContact outside_of(const Vec3& c, const Vec3& q, double rs, double r) {
  SurfaceContact s;
  const Vec3 w = q - c;
  const double dist = norm(w);
  if (dist <= 0.0) return s;
  s.overlap_m = r + rs - dist;
  s.normal = w * (1.0 / dist);
  s.valid = true;
  return s;
}
inline SurfaceContact surface_contact_inline(const Primitive& p, const Vec3& c, double r) {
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
    case PrimitiveKind::frustum:
      return frustum_contact(p, c, r);
  }
  return {};
}


}  // namespace milltwin::dem::detail
