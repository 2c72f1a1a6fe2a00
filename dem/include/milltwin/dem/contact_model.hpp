// milltwin::dem — the contact model: Hertz–Mindlin (no slip) with restitution damping,
// tangential history with a Coulomb limit, and constant-directional-torque rolling
// friction as docs/science.md §3 writes it (which angular velocity and lever arm it is given is the engine's rolling model:
// dem::RollingModel). Each part is a pure function of the contact geometry and the pair
// constants: no state, no allocation, no virtual call; the engine composes them.
//
// Conventions: overlap d_n > 0 in contact; n is the unit normal from the ball towards its
// partner; v_n = (relative velocity of the ball w.r.t. the partner at the contact) . n,
// positive while approaching, so d(d_n)/dt = v_n.
#pragma once

#include <cmath>
#include <numbers>

#include "milltwin/dem/material.hpp"
#include "milltwin/dem/vec3.hpp"

namespace milltwin::dem::contact {

// Effective values of a pair ("usual" definitions). For a wall, pass radius/mass of the
// ball only via the one-argument forms (the wall is flat and immovable for the model).
inline double effective_radius_m(double r1, double r2) { return r1 * r2 / (r1 + r2); }
inline double effective_mass_kg(double m1, double m2) { return m1 * m2 / (m1 + m2); }
double effective_youngs_Pa(const MaterialSettings& a, const MaterialSettings& b);
double effective_shear_Pa(const MaterialSettings& a, const MaterialSettings& b);

// beta = ln e / sqrt(ln^2 e + pi^2); e in (0, 1]; 0 for e = 1 (no damping).
inline double damping_beta(double restitution) {
  const double le = std::log(restitution);
  return le / std::sqrt(le * le + std::numbers::pi * std::numbers::pi);
}

// Hertz normal force F_n = 4/3 Y* sqrt(R*) d_n^1.5 (N); 0 for d_n <= 0.
inline double hertz_force_N(double youngs_eff_Pa, double radius_eff_m, double overlap_m) {
  if (overlap_m <= 0.0) return 0.0;
  return (4.0 / 3.0) * youngs_eff_Pa * std::sqrt(radius_eff_m * overlap_m) * overlap_m;
}
// Energy stored in the Hertz spring, the integral of F_n: 8/15 Y* sqrt(R*) d_n^2.5 (J).
inline double hertz_energy_J(double youngs_eff_Pa, double radius_eff_m, double overlap_m) {
  if (overlap_m <= 0.0) return 0.0;
  return (8.0 / 15.0) * youngs_eff_Pa * std::sqrt(radius_eff_m * overlap_m) * overlap_m * overlap_m;
}
// S_n = 2 Y* sqrt(R* d_n) (N/m).
inline double normal_stiffness_N_per_m(double youngs_eff_Pa, double radius_eff_m, double overlap_m) {
  return 2.0 * youngs_eff_Pa * std::sqrt(radius_eff_m * overlap_m);
}
// S_t = 8 G* sqrt(R* d_n) (N/m).
inline double tangential_stiffness_N_per_m(double shear_eff_Pa, double radius_eff_m, double overlap_m) {
  return 8.0 * shear_eff_Pa * std::sqrt(radius_eff_m * overlap_m);
}
// Damping coefficient c = -2 sqrt(5/6) beta sqrt(S m*) >= 0 (N s/m); the damping force is
// -c v, opposing the relative velocity (normal with S_n, tangential with S_t).
inline double damping_coefficient_N_s_per_m(double beta, double stiffness_N_per_m, double mass_eff_kg) {
  return -2.0 * std::sqrt(5.0 / 6.0) * beta * std::sqrt(stiffness_N_per_m * mass_eff_kg);
}

// Tangential force from the stored displacement after this step's increment.
struct TangentialOutcome {
  Vec3 force_N;         // total tangential force on the ball, |force| <= mu F_n
  Vec3 damping_N;       // the damping part of force_N (-c_t v_t, or what is left of it when sliding)
  Vec3 displacement_m;  // stored displacement to keep (rescaled when sliding)
  bool sliding = false;
};
// F_t = -S_t d_t - c_t v_t; when |F_t| > mu_s F_n the force is scaled back to the limit and
// the stored displacement rescaled so the spring and damper give exactly that force:
// d_t = -(F_t + c_t v_t) / S_t.
inline TangentialOutcome tangential_force(const Vec3& displacement_m, const Vec3& v_t_m_per_s,
                                          double s_t_N_per_m, double c_t_N_s_per_m,
                                          double static_friction, double hertz_force_N) {
  TangentialOutcome out;
  const Vec3 damp = v_t_m_per_s * (-c_t_N_s_per_m);
  const Vec3 trial = displacement_m * (-s_t_N_per_m) + damp;
  const double limit = static_friction * hertz_force_N;
  const double mag2 = norm2(trial);
  if (mag2 > limit * limit) {
    const double mag = std::sqrt(mag2);
    out.force_N = trial * (limit / mag);
    out.sliding = true;
    out.damping_N = damp;
    out.displacement_m = (s_t_N_per_m > 0.0) ? (out.force_N - damp) * (-1.0 / s_t_N_per_m) : Vec3{};
  } else {
    out.force_N = trial;
    out.damping_N = damp;
    out.displacement_m = displacement_m;
  }
  return out;
}

// Rolling friction, constant directional torque: tau = -mu_r F_n R w/|w| (N m), with w the
// angular velocity at the contact and R the lever arm (the ball's radius); 0 when w = 0.
inline Vec3 rolling_torque_Nm(double rolling_friction, double hertz_force_N, double lever_m, const Vec3& omega) {
  const double w = norm(omega);
  if (w <= 0.0) return {};
  return omega * (-rolling_friction * hertz_force_N * lever_m / w);
}

// Keeps the stored tangential displacement in the tangent plane of the (turned) contact
// normal, preserving its length so the spring's energy is not changed by the turn.
inline Vec3 project_history(const Vec3& displacement_m, const Vec3& n) {
  const double before2 = norm2(displacement_m);
  if (before2 == 0.0) return displacement_m;
  Vec3 p = displacement_m - n * dot(displacement_m, n);
  const double after2 = norm2(p);
  if (after2 == 0.0) return Vec3{};
  return p * std::sqrt(before2 / after2);
}

}  // namespace milltwin::dem::contact
