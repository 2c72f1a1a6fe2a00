// milltwin::dem — the contact model: Hertz–Mindlin (no slip) with restitution damping,
// tangential history with a Coulomb limit, and constant-directional-torque rolling
// friction as docs/science.md §3 writes it (which angular velocity and lever arm it is given is the pair's rolling model:
// dem::RollingModel), or the elastic-plastic rolling spring (rolling_epsd). Each part is a pure function of the contact geometry and the pair
// constants: no state, no allocation, no virtual call. hertz_mindlin() composes them on
// one contact: it is the law the engine runs, in the form it runs it (the common
// sqrt(R* d_n) taken once, one division at the Coulomb limit), so what is tested here is
// what steps.
//
// Conventions: overlap d_n > 0 in contact; n is the unit normal from the ball towards its
// partner; v_n = (relative velocity of the ball w.r.t. the partner at the contact) . n,
// positive while approaching, so d(d_n)/dt = v_n.
#pragma once

#include <algorithm>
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

// The Hertz parts from the root sqrt(R* d_n) (root_m), which a contact takes once.
inline double hertz_force_from_root_N(double youngs_eff_Pa, double root_m, double overlap_m) {
  return (4.0 / 3.0) * youngs_eff_Pa * root_m * overlap_m;
}
inline double hertz_energy_from_root_J(double youngs_eff_Pa, double root_m, double overlap_m) {
  return (8.0 / 15.0) * youngs_eff_Pa * root_m * overlap_m * overlap_m;
}
inline double tangential_stiffness_from_root_N_per_m(double shear_eff_Pa, double root_m) {
  return 8.0 * shear_eff_Pa * root_m;
}

// Hertz normal force F_n = 4/3 Y* sqrt(R*) d_n^1.5 (N); 0 for d_n <= 0.
inline double hertz_force_N(double youngs_eff_Pa, double radius_eff_m, double overlap_m) {
  if (overlap_m <= 0.0) return 0.0;
  return hertz_force_from_root_N(youngs_eff_Pa, std::sqrt(radius_eff_m * overlap_m), overlap_m);
}
// Energy stored in the Hertz spring, the integral of F_n: 8/15 Y* sqrt(R*) d_n^2.5 (J).
inline double hertz_energy_J(double youngs_eff_Pa, double radius_eff_m, double overlap_m) {
  if (overlap_m <= 0.0) return 0.0;
  return hertz_energy_from_root_J(youngs_eff_Pa, std::sqrt(radius_eff_m * overlap_m), overlap_m);
}
// S_n = 2 Y* sqrt(R* d_n) (N/m).
inline double normal_stiffness_N_per_m(double youngs_eff_Pa, double radius_eff_m, double overlap_m) {
  return 2.0 * youngs_eff_Pa * std::sqrt(radius_eff_m * overlap_m);
}
// S_t = 8 G* sqrt(R* d_n) (N/m).
inline double tangential_stiffness_N_per_m(double shear_eff_Pa, double radius_eff_m, double overlap_m) {
  return tangential_stiffness_from_root_N_per_m(shear_eff_Pa, std::sqrt(radius_eff_m * overlap_m));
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
// d_t = -(F_t + c_t v_t) / S_t. At the limit, limit/|F_t| and 1/S_t both come from one
// division, 1/(|F_t| S_t).
[[gnu::always_inline]] inline TangentialOutcome tangential_force(const Vec3& displacement_m,
                                                                 const Vec3& v_t_m_per_s, double s_t_N_per_m,
                                                                 double c_t_N_s_per_m, double static_friction,
                                                                 double hertz_force_N) {
  TangentialOutcome out;
  const Vec3 damp = v_t_m_per_s * (-c_t_N_s_per_m);
  const Vec3 trial = displacement_m * (-s_t_N_per_m) + damp;
  const double limit = static_friction * hertz_force_N;
  const double mag2 = norm2(trial);
  out.damping_N = damp;
  if (mag2 > limit * limit) {
    const double mag = std::sqrt(mag2);
    out.sliding = true;
    if (s_t_N_per_m > 0.0) {
      const double inv = 1.0 / (mag * s_t_N_per_m);
      out.force_N = trial * (limit * s_t_N_per_m * inv);
      out.displacement_m = (out.force_N - damp) * (-mag * inv);
    } else {
      out.force_N = trial * (limit / mag);  // no spring: no history to keep
    }
  } else {
    out.force_N = trial;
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

// Both balls' torques of the own rolling model (dem::RollingModel::own) in one division:
// -mu_r F_n R_i w_i/|w_i| with 1/|w_a| = |w_b| / (|w_a| |w_b|).
struct RollingPair {
  Vec3 on_a_Nm, on_b_Nm;
};
inline RollingPair rolling_torques_own_Nm(double rolling_friction, double hertz_force_N, double r_a_m,
                                          const Vec3& w_a, double r_b_m, const Vec3& w_b) {
  const double wa = norm(w_a), wb = norm(w_b), wab = wa * wb;
  if (wab > 1e-150 && wab < 1e150) {
    const double s = -rolling_friction * hertz_force_N / wab;
    return {w_a * (s * r_a_m * wb), w_b * (s * r_b_m * wa)};
  }
  return {rolling_torque_Nm(rolling_friction, hertz_force_N, r_a_m, w_a),
          rolling_torque_Nm(rolling_friction, hertz_force_N, r_b_m, w_b)};
}

// The elastic-plastic spring-dashpot rolling model (RollingModel::epsd; Ai, Chen, Rotter &
// Ooi, Powder Technol. 206 (2011) 269-282, "type C"). Its constants at this step:
//   k_r = 2.25 k_n mu_r^2 R*^2, k_n = F_n / d_n (the Hertz secant stiffness, as LIGGGHTS's
//   epsd2 takes the normal model's stiffness), limit M_max = mu_r R* F_n,
//   C_r = eta_r 2 sqrt(I_r k_r), I_r = (1/(I_a + m_a R_a^2) + 1/(I_b + m_b R_b^2))^-1
//   (a wall: I_a + m_a R_a^2).
struct RollingSpringConstants {
  double stiffness_Nm_per_rad = 0, damping_Nm_s_per_rad = 0, limit_Nm = 0;
};
inline RollingSpringConstants rolling_spring_constants(double rolling_friction, double damping_ratio,
                                                       double hertz_force_N, double overlap_m, double r_eff_m,
                                                       double rolling_inertia_kg_m2) {
  RollingSpringConstants c;
  if (!(overlap_m > 0.0) || !(hertz_force_N > 0.0)) return c;
  const double kn = hertz_force_N / overlap_m;
  c.stiffness_Nm_per_rad = 2.25 * kn * rolling_friction * rolling_friction * r_eff_m * r_eff_m;
  c.damping_Nm_s_per_rad = damping_ratio * 2.0 * std::sqrt(rolling_inertia_kg_m2 * c.stiffness_Nm_per_rad);
  c.limit_Nm = rolling_friction * r_eff_m * hertz_force_N;
  return c;
}
// The rolling inertia of a pair: 1/I_r = 1/(I_a + m_a R_a^2) + 1/(I_b + m_b R_b^2).
inline double rolling_inertia_kg_m2(double inertia_a, double mass_a, double r_a, double inertia_b, double mass_b,
                                    double r_b) {
  const double ja = inertia_a + mass_a * r_a * r_a, jb = inertia_b + mass_b * r_b * r_b;
  return ja * jb / (ja + jb);
}

struct RollingSpringOutcome {
  Vec3 torque_Nm;        // on the ball (its partner takes -torque): spring + dashpot
  Vec3 spring_Nm;        // the spring's torque to keep (in the tangent plane)
  double energy_J = 0;   // |spring|^2 / (2 k_r) after this step
  bool at_limit = false; // fully mobilised: the spring at the cap, no dashpot (type C)
};
// One step of the rolling spring: the stored torque `spring_Nm` is kept in the tangent plane
// of the (turned) normal n with its magnitude, grows by -k_r w_roll dt_s, w_roll the relative
// angular velocity of the ball w.r.t. its partner less its twist about n; above the cap it is
// scaled back to it and the dashpot is off; below it the dashpot adds -C_r w_roll, the sum
// capped at M_max as well.
[[gnu::always_inline]] inline RollingSpringOutcome rolling_epsd(const RollingSpringConstants& c,
                                                                const Vec3& spring_Nm, const Vec3& n,
                                                                const Vec3& w_rel_rad_s, double dt_s);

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

inline RollingSpringOutcome rolling_epsd(const RollingSpringConstants& c, const Vec3& spring_Nm, const Vec3& n,
                                         const Vec3& w_rel_rad_s, double dt_s) {
  RollingSpringOutcome out;
  if (!(c.stiffness_Nm_per_rad > 0.0)) return out;  // no rolling friction: no spring
  const Vec3 w_roll = w_rel_rad_s - n * dot(w_rel_rad_s, n);
  Vec3 m = project_history(spring_Nm, n) - w_roll * (c.stiffness_Nm_per_rad * dt_s);
  const double mag2 = norm2(m);
  if (mag2 > c.limit_Nm * c.limit_Nm) {
    m = m * (c.limit_Nm / std::sqrt(mag2));
    out.at_limit = true;
    out.torque_Nm = m;
  } else {
    // below the cap the dashpot adds to the spring, the sum capped too: no rolling
    // resistance exceeds the fully mobilised torque (a contact that starts rolling fast
    // would otherwise take a dashpot torque of many times the cap for its first step)
    out.torque_Nm = m - w_roll * c.damping_Nm_s_per_rad;
    const double t2 = norm2(out.torque_Nm);
    if (t2 > c.limit_Nm * c.limit_Nm) out.torque_Nm = out.torque_Nm * (c.limit_Nm / std::sqrt(t2));
  }
  out.spring_Nm = m;
  out.energy_J = 0.5 * norm2(m) / c.stiffness_Nm_per_rad;
  return out;
}

// A pair's factors of the law that depend on its balls only, computed once per pair (at
// a neighbour-list rebuild): R* and the damping coefficients at unit sqrt(R* d_n), so that
// c_n = cn0 (R* d_n)^(1/4) (S_n = 2 Y* sqrt(R* d_n)) and c_t = ct0 (R* d_n)^(1/4)
// (S_t = 8 G* sqrt(R* d_n)); a wall pair passes the ball's radius and mass.
struct PairFactors {
  double r_eff_m = 0, cn0 = 0, ct0 = 0;
};
inline PairFactors pair_factors(const PairConstants& pc, double r_eff_m, double m_eff_kg) {
  return {r_eff_m, damping_coefficient_N_s_per_m(pc.beta, 2.0 * pc.youngs_eff_Pa, m_eff_kg),
          damping_coefficient_N_s_per_m(pc.beta, 8.0 * pc.shear_eff_Pa, m_eff_kg)};
}

// One contact's geometry and motion: the unit normal from the ball towards its partner,
// the overlap (> 0) and the velocity of the ball relative to the partner at the contact.
struct ContactGeometry {
  Vec3 normal;
  double overlap_m = 0;
  Vec3 velocity_m_per_s;
};

// The law's values on one contact, the force and its parts as the books split them.
struct ContactForces {
  Vec3 force_N;                 // total force on the ball: -F_n n + normal damping + tangential
  Vec3 normal_damping_N;        // -c_n v_n n
  double normal_damping_along_n_N = 0;  // -c_n v_n: normal_damping_N = n * this (the same bits)
  Vec3 tangential_damping_N;    // -c_t v_t; 0 at the Coulomb limit (all of it is friction then)
  Vec3 tangential_spring_N;     // the rest of the tangential force (all of it at the limit)
  Vec3 tangential_N;            // tangential_damping_N + tangential_spring_N
  Vec3 displacement_m;          // stored tangential displacement to keep
  double hertz_force_N = 0;     // F_n (the normal spring's: Hertz, elastic-plastic or JKR; JKR's may be < 0)
  double friction_load_N = 0;   // the Coulomb limit's and rolling friction's load (NormalSpring)
  double normal_energy_J = 0;   // the normal spring's elastic energy
  double tangential_energy_J = 0;  // S_t |d_t|^2 / 2 after this step
  bool sliding = false;
};

// The normal spring's state on one contact: its force F_n, the contact radius a it gives
// (the Mindlin stiffness S_t = 8 G* a and the damping's S_n = 2 Y* a use it) and its
// elastic energy. Hertz: a = sqrt(R* d_n).
// friction_load_N: the normal load of the Coulomb limit and of rolling friction (F_n; JKR:
// F_n + 2 F_c, which the adhesion adds to the load the surfaces carry).
struct NormalSpring {
  double force_N = 0, contact_radius_m = 0, energy_J = 0, friction_load_N = 0;
};
[[gnu::always_inline]] inline NormalSpring hertz_normal(double youngs_eff_Pa, double r_eff_m, double overlap_m) {
  const double root = std::sqrt(r_eff_m * overlap_m);
  const double f = hertz_force_from_root_N(youngs_eff_Pa, root, overlap_m);
  return {f, root, hertz_energy_from_root_J(youngs_eff_Pa, root, overlap_m), f};
}

// JKR adhesion (Johnson, Kendall & Roberts 1971) with the work of adhesion gamma, in the
// displacement-controlled form: the contact radius a and the overlap d are tied by
// d = a^2/R* - sqrt(2 pi gamma a / Y*), the force is F = 4 Y* a^3 / (3 R*) - sqrt(8 pi gamma Y* a^3)
// (positive: repulsive). The contact forms at d = 0 (a_0 = (R* sqrt(2 pi gamma / Y*))^(2/3),
// an attractive 8/9 F_c at once), holds while d > d_c = -3/4 (pi^2 gamma^2 R* / Y*^2)^(1/3),
// and snaps off there; its least force is -F_c = -3/2 pi gamma R* (the pull-off force).
// The energy is the force's integral from d = 0 along the attached branch (0 at d = 0; the
// snap-off releases what is left: the books' cohesion).
struct JkrConstants {
  double a0_m = 0, snap_overlap_m = 0, pull_off_N = 0;
  // the attached branch's factors, so that a step takes no cube root and one division per
  // Newton step: with x = sqrt(a), d = x^4 / R* - c x, F = force_a3 a^3 - force_a15 a x, and
  // the energy's factors (jkr_energy_integral_J) and value at a_0
  double r_eff_m = 0, inv_r_eff_per_m = 0, c = 0, root_min = 0, force_a3 = 0, force_a15 = 0;
  double energy_a5 = 0, energy_a35 = 0, energy_a2 = 0, energy_at_a0_J = 0, friction_load_extra_N = 0;
};
// G(a) = integral of F dd/da da: (2A/(5R)) a^5 - (A c/2 + 2B/R) a^3.5 / 3.5 + (B c / 4) a^2
// (A = force_a3, B = force_a15), with x = sqrt(a)
inline double jkr_energy_integral_J(const JkrConstants& k, double a, double x) {
  const double a2 = a * a;
  return k.energy_a5 * a2 * a2 * a - k.energy_a35 * a2 * a * x + k.energy_a2 * a2;
}
inline JkrConstants jkr_constants(double youngs_eff_Pa, double r_eff_m, double gamma_J_m2) {
  const double c = std::sqrt(2.0 * std::numbers::pi * gamma_J_m2 / youngs_eff_Pa);
  JkrConstants k;
  k.a0_m = std::cbrt(c * r_eff_m * c * r_eff_m);
  k.root_min = std::cbrt(c * r_eff_m / 4.0);  // sqrt(a_c): d(x)'s minimum, where the branch snaps off
  const double ac = k.root_min * k.root_min;
  k.snap_overlap_m = ac * ac / r_eff_m - c * k.root_min;
  k.pull_off_N = 1.5 * std::numbers::pi * gamma_J_m2 * r_eff_m;
  k.r_eff_m = r_eff_m;
  k.inv_r_eff_per_m = 1.0 / r_eff_m;
  k.c = c;
  k.force_a3 = 4.0 * youngs_eff_Pa / (3.0 * r_eff_m);
  k.force_a15 = std::sqrt(8.0 * std::numbers::pi * gamma_J_m2 * youngs_eff_Pa);
  k.energy_a5 = 2.0 * k.force_a3 / (5.0 * r_eff_m);
  k.energy_a35 = (0.5 * k.force_a3 * c + 2.0 * k.force_a15 / r_eff_m) / 3.5;
  k.energy_a2 = 0.25 * k.force_a15 * c;
  k.energy_at_a0_J = jkr_energy_integral_J(k, k.a0_m, std::sqrt(k.a0_m));
  k.friction_load_extra_N = 2.0 * k.pull_off_N;
  return k;
}
// The attached branch at overlap d >= d_c: Newton's method on x = sqrt(a), where
// d(x) = x^4/R* - c x is convex and increasing for x >= sqrt(a_c). `root` is where it
// starts and what it ends at: a contact keeps it from one step to the next (the overlap
// moves little in a step, so two or three steps do), <= 0 starts from above the root
// (from there the convergence is monotone; from below the first step lands above it).
// It stops at a step of at most 1e-10 x: the error left is of the order of that step's
// square.
inline NormalSpring jkr_normal(const JkrConstants& k, double overlap_m, double& root) {
  const double r = k.r_eff_m, ir = k.inv_r_eff_per_m, c = k.c;
  double x = root > 0.0 ? root : std::sqrt(std::sqrt(2.0 * r * std::max(overlap_m, 0.0))) + std::cbrt(2.0 * r * c);
  for (int it = 0; it < 60; ++it) {
    const double x3ir = x * x * x * ir;
    const double f = x3ir * x - c * x - overlap_m, fp = 4.0 * x3ir - c;
    if (!(fp > 0.0)) break;
    const double nx = std::max(x - f / fp, k.root_min);
    if (std::abs(nx - x) <= 1e-10 * x) { x = nx; break; }
    x = nx;
  }
  root = x;
  const double a = x * x;
  NormalSpring s;
  s.force_N = k.force_a3 * a * a * a - k.force_a15 * a * x;
  s.contact_radius_m = a;
  s.energy_J = jkr_energy_integral_J(k, a, x) - k.energy_at_a0_J;
  s.friction_load_N = std::max(0.0, s.force_N + k.friction_load_extra_N);
  return s;
}
// The same from a cold start (tests, the verification cases).
inline NormalSpring jkr_normal(double youngs_eff_Pa, double r_eff_m, double gamma_J_m2, double overlap_m) {
  double root = 0.0;
  return jkr_normal(jkr_constants(youngs_eff_Pa, r_eff_m, gamma_J_m2), overlap_m, root);
}

// Elastic-perfectly-plastic normal contact (Thornton, J. Appl. Mech. 64 (1997) 383; Thornton
// & Ning, Powder Technol. 99 (1998) 154), on a contact whose largest overlap so far is
// `max_overlap_m` (0: a new contact). Hertz until the centre's pressure reaches the limit
// p_y, at d_y = R* (pi p_y / (2 Y*))^2; beyond it the pressure is capped at p_y and the
// force grows linearly, F = F_y + pi p_y R* (d - d_y), with a = sqrt(R* d). Unloading (and
// reloading up to the largest overlap) is Hertzian with the plastically enlarged radius
// R_p = 4 Y* a_p^3 / (3 F_max) about the residual overlap d_p = d_max - a_p^2 / R_p; no
// force below d_p. The plastic work is a function of the largest overlap alone:
// W_p(d_max) = integral of the loading force to d_max less the elastic energy the
// unloading returns, 2/5 F_max (d_max - d_p).
struct PlasticSpring {
  NormalSpring spring;
  double max_overlap_m = 0;   // to keep
  double plastic_work_J = 0;  // W_p(max_overlap_m), since the contact began
  double yield_overlap_m = 0; // d_y
};
inline double yield_overlap_m(double youngs_eff_Pa, double r_eff_m, double yield_pressure_Pa) {
  const double q = std::numbers::pi * yield_pressure_Pa / (2.0 * youngs_eff_Pa);
  return r_eff_m * q * q;
}
// A powder coating on the media as the pair's limiting pressure (contact.<pair>.coating_*,
// docs/twins.md "Coated media"). The model assumes: the layer is soft against its substrate
// (hardened steel), so a contact yields in the layer first; the layer is thick enough to hold
// that yield in itself; its elasticity is the substrate's (a layer of 5-30 um on a 9.5 mm
// ball changes the Hertz stiffness little), so only the limit changes. Its limiting pressure
// is the steel rule's: p_y = 1.6 sigma_y with sigma_y = H/3 (Tabor), H the coating's
// indentation hardness.
inline double coating_yield_pressure_Pa(double coating_hardness_Pa) { return 1.6 * coating_hardness_Pa / 3.0; }
// The thinnest layer that holds the yield in itself: the depth of Hertz's largest shear
// stress below the surface, 0.48 a (nu = 0.3; Johnson, Contact Mechanics §4.2), at the
// contact radius where the centre's pressure first reaches p_y, a_y = pi p_y R* / (2 Y*).
inline double coating_min_thickness_m(double youngs_eff_Pa, double r_eff_m, double yield_pressure_Pa) {
  return 0.48 * std::numbers::pi * yield_pressure_Pa * r_eff_m / (2.0 * youngs_eff_Pa);
}
inline PlasticSpring thornton_normal(double youngs_eff_Pa, double r_eff_m, double yield_pressure_Pa,
                                     double overlap_m, double max_overlap_m) {
  PlasticSpring out;
  const double d = overlap_m, dm = std::max(max_overlap_m, overlap_m);
  const double dy = yield_overlap_m(youngs_eff_Pa, r_eff_m, yield_pressure_Pa);
  out.max_overlap_m = dm;
  out.yield_overlap_m = dy;
  if (dm <= dy) {  // elastic so far
    out.spring = hertz_normal(youngs_eff_Pa, r_eff_m, d);
    return out;
  }
  const double fy = hertz_force_N(youngs_eff_Pa, r_eff_m, dy);
  const double slope = std::numbers::pi * yield_pressure_Pa * r_eff_m;
  const double f_max = fy + slope * (dm - dy);
  const double ap2 = r_eff_m * dm, ap = std::sqrt(ap2);
  const double r_p = 4.0 * youngs_eff_Pa * ap2 * ap / (3.0 * f_max);
  const double elastic_part = ap2 / r_p;  // d_max - d_p
  const double d_p = dm - elastic_part;
  const double loading_work = hertz_energy_J(youngs_eff_Pa, r_eff_m, dy) + fy * (dm - dy) + 0.5 * slope * (dm - dy) * (dm - dy);
  out.plastic_work_J = loading_work - 0.4 * f_max * elastic_part;
  if (d >= dm) {
    out.spring = {f_max, ap, 0.4 * f_max * elastic_part, f_max};
  } else if (d > d_p) {
    out.spring = hertz_normal(youngs_eff_Pa, r_p, d - d_p);
  }
  return out;
}
// Thornton's closed form of the restitution of an elastic-perfectly-plastic impact without
// damping, against the impact speed v over the yield speed v_y (Thornton 1997, eq. 40):
// e = sqrt(6 sqrt3 / 5) sqrt(1 - (v_y/v)^2 / 6) ((v_y/v) / ((v_y/v) + 2 sqrt(6/5 - (v_y/v)^2 / 5)))^(1/4),
// 1 at v <= v_y; for v >> v_y it falls as v^(-1/4).
inline double thornton_restitution(double speed_over_yield_speed) {
  if (speed_over_yield_speed <= 1.0) return 1.0;
  const double q = 1.0 / speed_over_yield_speed, q2 = q * q;
  return std::sqrt(6.0 * std::sqrt(3.0) / 5.0) * std::sqrt(1.0 - q2 / 6.0) *
         std::pow(q / (q + 2.0 * std::sqrt(6.0 / 5.0 - q2 / 5.0)), 0.25);
}

// Mindlin's tangential spring with its Coulomb limit, and the dampers, on one contact
// whose normal spring is `normal` (always inlined: the force pass calls it per touching
// pair). The stored displacement `displacement_m` is turned into the tangent plane and
// grows by v_t dt_hist (dt_hist = 0: the first evaluation of a step-less start), then the
// tangential force with its Coulomb limit.
[[gnu::always_inline]] inline ContactForces mindlin(const PairConstants& pc, const PairFactors& k,
                                                    const ContactGeometry& g, const Vec3& displacement_m,
                                                    double dt_hist_s, const NormalSpring& normal) {
  ContactForces out;
  const Vec3& n = g.normal;
  const double vn = dot(g.velocity_m_per_s, n);
  const Vec3 vt = g.velocity_m_per_s - n * vn;
  const double root = normal.contact_radius_m;
  const double fourth = std::sqrt(root);
  const double fh = normal.force_N;
  const double s_t = tangential_stiffness_from_root_N_per_m(pc.shear_eff_Pa, root);
  const double c_n = k.cn0 * fourth;
  const double c_t = k.ct0 * fourth;
  const Vec3 disp = project_history(displacement_m, n) + vt * dt_hist_s;
  const TangentialOutcome tang = tangential_force(disp, vt, s_t, c_t, pc.static_friction, normal.friction_load_N);
  out.displacement_m = tang.displacement_m;
  out.normal_damping_along_n_N = -c_n * vn;
  out.normal_damping_N = n * out.normal_damping_along_n_N;
  out.sliding = tang.sliding;
  if (tang.sliding) {
    out.tangential_spring_N = tang.force_N;
  } else {
    out.tangential_damping_N = tang.damping_N;
    out.tangential_spring_N = tang.force_N - tang.damping_N;
  }
  out.tangential_N = out.tangential_damping_N + out.tangential_spring_N;
  out.force_N = n * (-fh) + out.normal_damping_N + tang.force_N;
  out.hertz_force_N = fh;
  out.friction_load_N = normal.friction_load_N;
  out.normal_energy_J = normal.energy_J;
  out.tangential_energy_J = 0.5 * s_t * norm2(tang.displacement_m);
  return out;
}

// Hertz–Mindlin on one contact: mindlin() on the Hertz spring.
[[gnu::always_inline]] inline ContactForces hertz_mindlin(const PairConstants& pc, const PairFactors& k,
                                                          const ContactGeometry& g, const Vec3& displacement_m,
                                                          double dt_hist_s) {
  return mindlin(pc, k, g, displacement_m, dt_hist_s, hertz_normal(pc.youngs_eff_Pa, k.r_eff_m, g.overlap_m));
}

}  // namespace milltwin::dem::contact
