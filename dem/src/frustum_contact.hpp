// Private: the closest-point query of a ball against a frustum (a thin two-sided conical
// shell), inline for the force pass. In the meridional half-plane through the ball's
// centre the shell is the segment from (0, r_a) to (L, r_b) (axial position, radius); the
// closest point of the segment, clamped to its ends, is the closest point of the surface,
// so a rim is an edge (an outlet's lip) and the contact normal turns smoothly round it;
// beyond an end that is not an edge (joined to another wall) there is no contact.
#pragma once

#include <algorithm>
#include <cmath>

#include "milltwin/dem/geometry.hpp"

namespace milltwin::dem::detail {

inline SurfaceContact frustum_contact(const Primitive& p, const Vec3& c, double r) {
  SurfaceContact s;
  const Vec3 q = c - p.point_m;
  const double s_ax = dot(q, p.direction);
  const Vec3 radial = q - p.direction * s_ax;
  const double rho = norm(radial);
  if (!(rho > 0.0)) return s;  // on the axis: a whole circle is as close (no point contact)
  const double dr = p.radius_b_m - p.radius_m;
  const double len2 = p.length_m * p.length_m + dr * dr;
  const double t_line = (s_ax * p.length_m + (rho - p.radius_m) * dr) / len2;
  if ((t_line < 0.0 && !p.edge_a) || (t_line > 1.0 && !p.edge_b)) return s;  // beyond a joined end
  const double t = std::clamp(t_line, 0.0, 1.0);
  const Vec3 e_r = radial * (1.0 / rho);
  const Vec3 cp = p.point_m + p.direction * (t * p.length_m) + e_r * (p.radius_m + t * dr);
  const Vec3 w = cp - c;
  const double dist = norm(w);
  if (!(dist > 0.0)) return s;
  s.overlap_m = r - dist;
  s.normal = w * (1.0 / dist);
  s.valid = true;
  return s;
}

}  // namespace milltwin::dem::detail
