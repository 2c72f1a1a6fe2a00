// The LIGGGHTS deck of a constant-speed attritor twin (liggghts.hpp). The contact model is
// LIGGGHTS's `gran model hertz tangential history rolling_friction F`: the same Hertz
// normal force and restitution damping as milltwin (docs/dem.md), the same tangential
// spring with history and Coulomb limit, and each pair's rolling form F: cdt for the twin's
// "relative" (a constant directional torque on the relative rotation with R*), epsd for the
// twin's "epsd" (the same rolling spring, limit and dashpot); the twin's "own" (each ball's
// own spin and radius) has no LIGGGHTS form and exports as cdt.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <sstream>

#include "milltwin/liggghts/liggghts.hpp"

namespace milltwin::liggghts {

namespace {

using dem::Vec3;

struct Tri {
  Vec3 a, b, c;
};

// The capsule's surface as triangles: rings of `sides` vertices on the true surface (the
// facets lie inside it by at most r (1 - cos(pi/sides) cos(pi/(4 rings)))), hemispherical
// ends closed at their poles.
void capsule_triangles(const Vec3& a, const Vec3& b, double r, int sides, int rings, std::vector<Tri>& out) {
  const Vec3 ax = dem::normalized(b - a);
  const Vec3 ref = std::abs(ax.x) < 0.9 ? Vec3{1, 0, 0} : Vec3{0, 1, 0};
  const Vec3 u = dem::normalized(dem::cross(ax, ref));
  const Vec3 v = dem::cross(ax, u);
  struct Ring {
    Vec3 centre;
    double radius;
  };
  std::vector<Ring> rs;
  const double half_pi = std::numbers::pi / 2;
  for (int k = rings; k >= 1; --k) {
    const double th = half_pi * k / rings;
    rs.push_back({a - ax * (r * std::sin(th)), r * std::cos(th)});
  }
  rs.push_back({a, r});
  rs.push_back({b, r});
  for (int k = 1; k <= rings; ++k) {
    const double th = half_pi * k / rings;
    rs.push_back({b + ax * (r * std::sin(th)), r * std::cos(th)});
  }
  auto point = [&](const Ring& g, int i) {
    const double phi = 2 * std::numbers::pi * i / sides;
    return g.centre + (u * std::cos(phi) + v * std::sin(phi)) * g.radius;
  };
  for (std::size_t k = 0; k + 1 < rs.size(); ++k) {
    const Ring &g0 = rs[k], &g1 = rs[k + 1];
    for (int i = 0; i < sides; ++i) {
      const Vec3 p00 = point(g0, i), p01 = point(g0, i + 1), p10 = point(g1, i), p11 = point(g1, i + 1);
      // outward normals: rings run from a's pole to b's, phi counter-clockwise about ax
      if (g0.radius > 1e-12 * r) out.push_back({p00, p11, p01});
      if (g1.radius > 1e-12 * r) out.push_back({p00, p10, p11});
    }
  }
}

bool write_stl(const std::string& path, const std::vector<Tri>& tris) {
  std::ofstream f(path);
  if (!f) return false;
  f << "solid impeller\n";
  char line[160];
  for (const Tri& t : tris) {
    const Vec3 n = dem::normalized(dem::cross(t.b - t.a, t.c - t.a));
    std::snprintf(line, sizeof line, "facet normal %.9g %.9g %.9g\n outer loop\n", n.x, n.y, n.z);
    f << line;
    for (const Vec3& p : {t.a, t.b, t.c}) {
      std::snprintf(line, sizeof line, "  vertex %.17g %.17g %.17g\n", p.x, p.y, p.z);
      f << line;
    }
    f << " endloop\nendfacet\n";
  }
  f << "endsolid impeller\n";
  return static_cast<bool>(f.flush());
}

std::string g17(double x) {
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", x);
  return b;
}

}  // namespace

std::string twin_rolling_model(const dem::InteractionSettings& pair, const std::string& file_default) {
  return pair.rolling_model ? dem::rolling_model_name(*pair.rolling_model) : file_default;
}

std::string liggghts_rolling_form(const dem::InteractionSettings& pair, const std::string& file_default,
                                  const std::string& forced) {
  if (!forced.empty()) return forced;
  return twin_rolling_model(pair, file_default) == "epsd" ? "epsd" : "cdt";
}

std::string export_refusal(const twin::MillConfig& c) {
  const std::string where = c.source.empty() ? c.name : c.source;
  if (!c.is_attritor())
    return where + ": mill.kind = \"" + std::string(twin::mill_kind_name(c.kind)) +
           "\": only the attritor exports to LIGGGHTS (its vial stands still; the planetary's and the "
           "shaker's vials move on paths LIGGGHTS's primitive walls cannot follow)";
  if (c.drive != twin::Drive::constant)
    return where +
           ": impeller.drive = \"responsive\" cannot be exported to LIGGGHTS: a responsive impeller's speed "
           "follows the motor's torque law and the balls' torque (and its shaft may move sideways), while "
           "LIGGGHTS's fix move/mesh only prescribes a mesh's motion; export the constant-speed twin "
           "(impeller.drive = \"constant\")";
  for (const auto& [name, p] : {std::pair{"ball_ball", &c.ball_ball}, std::pair{"ball_wall", &c.ball_wall}}) {
    if (p->normal_model != dem::NormalModel::hertz || p->cohesion != dem::Cohesion::none)
      return where + ": contact." + name + " runs normal_model = \"" + dem::normal_model_name(p->normal_model) +
             "\", cohesion = \"" + dem::cohesion_name(p->cohesion) +
             "\": only hertz without cohesion exports to LIGGGHTS (its thornton_ning and sjkr are other "
             "laws than the twin's thornton and jkr)";
  }
  return {};
}

Result<ExportSummary> export_deck(const twin::MillConfig& c, const twin::SettledState& state, const std::string& dir,
                                  const ExportOptions& o) {
  const std::string where = c.source.empty() ? c.name : c.source;
  if (const std::string why = export_refusal(c); !why.empty()) return dem::Error{why};
  if (state.fingerprint != c.settle_fingerprint())
    return dem::Error{where + ": the settled state was made for another configuration (fingerprint differs)"};
  if (o.stl_sides < 6 || o.stl_cap_rings < 1) return dem::Error{"stl resolution: sides >= 6, cap rings >= 1"};
  if (!o.rolling_form.empty() && o.rolling_form != "cdt" && o.rolling_form != "epsd" && o.rolling_form != "epsd2")
    return dem::Error{"LIGGGHTS rolling form \"" + o.rolling_form + "\": expected cdt, epsd or epsd2"};
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return dem::Error{dir + ": " + ec.message()};
  const auto bodies = twin::mill_bodies(c);
  const double s = c.length_scale;
  const double R = c.vial_radius_m * s, lid = c.vial_height_m * s;
  const double omega = c.speed_rpm * 2 * std::numbers::pi / 60.0 / s;  // as mill_bodies: tip speed kept
  ExportSummary sum;
  sum.balls = static_cast<int>(state.balls.size());

  // the impeller: its capsules, the shaft ending at the lid (nothing of it above is reachable)
  std::vector<Tri> tris;
  double rmax = 0, top = lid;
  for (const auto& p : bodies.at(1).primitives) {
    if (p.kind != dem::PrimitiveKind::capsule) return dem::Error{where + ": impeller primitive is not a capsule"};
    Vec3 a = p.point_m, b = p.point_b_m;
    if (b.z > lid) b.z = lid;
    if (a.z > lid) a.z = lid;
    top = std::max(top, std::max(a.z, b.z) + p.radius_m);
    capsule_triangles(a, b, p.radius_m, o.stl_sides, o.stl_cap_rings, tris);
    rmax = std::max(rmax, p.radius_m);
  }
  sum.stl_triangles = static_cast<int>(tris.size());
  sum.stl_max_radius_error_m =
      rmax * (1 - std::cos(std::numbers::pi / o.stl_sides) * std::cos(std::numbers::pi / (4.0 * o.stl_cap_rings)));
  const std::string stl = dir + "/impeller.stl";
  if (!write_stl(stl, tris)) return dem::Error{stl + ": cannot write"};
  sum.files.push_back(stl);

  // the settled state: positions, velocities, spins (LAMMPS data file, atom_style granular)
  const std::string data = dir + "/bed.data";
  {
    std::ofstream f(data);
    if (!f) return dem::Error{data + ": cannot write"};
    const double m = 1e-3;
    f << "milltwin settled state of " << c.name << " (fingerprint " << std::hex << state.fingerprint << std::dec
      << ")\n\n"
      << state.balls.size() << " atoms\n2 atom types\n\n"
      << g17(-R - m) << " " << g17(R + m) << " xlo xhi\n"
      << g17(-R - m) << " " << g17(R + m) << " ylo yhi\n"
      << g17(-m) << " " << g17(top + m) << " zlo zhi\n\nAtoms\n\n";
    for (std::size_t i = 0; i < state.balls.size(); ++i) {
      const auto& b = state.balls[i];
      f << i + 1 << " 1 " << g17(2 * b.radius_m) << " " << g17(c.ball_material.density_kg_per_m3) << " " << g17(b.x_m.x)
        << " " << g17(b.x_m.y) << " " << g17(b.x_m.z) << "\n";
    }
    f << "\nVelocities\n\n";
    for (std::size_t i = 0; i < state.balls.size(); ++i) {
      const auto& b = state.balls[i];
      f << i + 1 << " " << g17(b.v_m_per_s.x) << " " << g17(b.v_m_per_s.y) << " " << g17(b.v_m_per_s.z) << " " << g17(b.w_rad_s.x) << " "
        << g17(b.w_rad_s.y) << " " << g17(b.w_rad_s.z) << "\n";
    }
    if (!f.flush()) return dem::Error{data + ": cannot write"};
  }
  sum.files.push_back(data);

  // spans in steps; the 1 ms series is the only output, so windows are whole samples
  const double dt = c.time_step_s;
  sum.steps_per_sample = std::max<std::int64_t>(1, std::llround(1e-3 / dt));
  const double sample_s = static_cast<double>(sum.steps_per_sample) * dt;
  const std::int64_t spin_samples = std::llround(c.spinup_s / sample_s);
  const std::int64_t window_samples = std::max<std::int64_t>(1, std::llround(c.window_s / sample_s));
  sum.spinup_steps = spin_samples * sum.steps_per_sample;
  sum.measuring_steps = window_samples * c.windows * sum.steps_per_sample;

  const auto& bb = c.ball_ball;
  const auto& bw = c.ball_wall;
  const std::string roll_bb = liggghts_rolling_form(bb, c.rolling_model, o.rolling_form);
  const std::string roll_bw = liggghts_rolling_form(bw, c.rolling_model, o.rolling_form);
  const std::string model_bb = "model hertz tangential history rolling_friction " + roll_bb;
  const std::string model_bw = "model hertz tangential history rolling_friction " + roll_bw;
  std::ostringstream in;
  in << "# in.milltwin: written by `milltwin dem export --liggghts` from " << where << " (" << c.name << ")\n"
     << "# Run from this folder: mpirun -np N liggghts -in in.milltwin; then milltwin dem import --liggghts .\n"
     << "# Contact model: Hertz + restitution damping, tangential history; rolling friction: ball-ball " << roll_bb
     << " (the twin's \"" << twin_rolling_model(bb, c.rolling_model) << "\"), ball-wall " << roll_bw
     << " (the twin's \"" << twin_rolling_model(bw, c.rolling_model)
     << "\").\n# cdt = the twin's \"relative\" (relative rotation, R*); epsd = the twin's \"epsd\" (the rolling "
     << "spring k_r = 2.25 k_n mu_r^2 R*^2\n# with its dashpot eta_r); epsd2: k_r = k_t R*^2, no dashpot; the twin's "
     << "\"own\" (each ball's own spin and radius) has no LIGGGHTS form"     << ".\n# LIGGGHTS derives the shear modulus from E and nu: G = E / (2 (1 + nu)) = "
     << g17(c.ball_material.youngs_modulus_Pa / (2 * (1 + c.ball_material.poisson_ratio))) << " Pa (the twin: "
     << g17(c.ball_material.shear_modulus_Pa) << " Pa).\n"
     << "# Impeller: impeller.stl, " << tris.size() << " triangles (" << o.stl_sides << " sides, " << o.stl_cap_rings
     << " rings per end; facets at most " << g17(sum.stl_max_radius_error_m * 1e3)
     << " mm inside the capsules).\n"
     << "# Type 1: balls; type 2: the walls (vial and impeller).\n"
     << "atom_style granular\natom_modify map array\nboundary f f f\nnewton off\ncommunicate single vel yes\n"
     << "units si\nhard_particles yes\nprocessors * * 1\nread_data bed.data\n"
     << "neighbor " << g17(o.skin_m) << " bin\nneigh_modify delay 0\n"
     << "fix m1 all property/global youngsModulus peratomtype " << g17(c.ball_material.youngs_modulus_Pa) << " "
     << g17(c.wall_material.youngs_modulus_Pa) << "\n"
     << "fix m2 all property/global poissonsRatio peratomtype " << g17(c.ball_material.poisson_ratio) << " "
     << g17(c.wall_material.poisson_ratio) << "\n"
     << "fix m3 all property/global coefficientRestitution peratomtypepair 2 " << g17(bb.restitution) << " "
     << g17(bw.restitution) << " " << g17(bw.restitution) << " " << g17(bw.restitution) << "\n"
     << "fix m4 all property/global coefficientFriction peratomtypepair 2 " << g17(bb.static_friction) << " "
     << g17(bw.static_friction) << " " << g17(bw.static_friction) << " " << g17(bw.static_friction) << "\n"
     << "fix m5 all property/global coefficientRollingFriction peratomtypepair 2 " << g17(bb.rolling_friction) << " "
     << g17(bw.rolling_friction) << " " << g17(bw.rolling_friction) << " " << g17(bw.rolling_friction) << "\n"
     << (roll_bb == "epsd" || roll_bw == "epsd"
             ? "fix m6 all property/global coefficientRollingViscousDamping peratomtypepair 2 " +
                   g17(bb.rolling_damping_ratio) + " " + g17(bw.rolling_damping_ratio) + " " +
                   g17(bw.rolling_damping_ratio) + " " + g17(bw.rolling_damping_ratio) + "\n"
             : std::string())
     << "pair_style gran " << model_bb << "\npair_coeff * *\n"
     << "timestep " << g17(dt) << "\n"
     << "fix gravi all gravity 9.81 vector 0.0 0.0 -1.0\n"
     << "fix vial all wall/gran " << model_bw << " primitive type 2 zcylinder "
     << g17(R) << " 0.0 0.0\n"
     << "fix floor all wall/gran " << model_bw << " primitive type 2 zplane 0.0\n"
     << "fix lid all wall/gran " << model_bw << " primitive type 2 zplane " << g17(lid)
     << "\n"
     << "fix imp all mesh/surface/stress file impeller.stl type 2 reference_point 0.0 0.0 0.0\n"
     << "fix impwall all wall/gran " << model_bw << " mesh n_meshes 1 meshes imp\n"
     << "fix turn all move/mesh mesh imp rotate origin 0.0 0.0 0.0 axis 0.0 0.0 1.0 period "
     << g17(2 * std::numbers::pi / omega) << "\n"
     << "fix integr all nve/sphere\n"
     << "compute ke all ke\ncompute erot all erotate/sphere\n"
     << "# the impeller's power into the balls: minus the balls' torque on it times its speed\n"
     << "variable power equal -f_imp[6]*" << g17(omega) << "\n"
     << "thermo_style custom step atoms f_imp[6] c_ke c_erot\nthermo " << 10 * sum.steps_per_sample
     << "\nthermo_modify norm no lost ignore\n"
     << "# every step averaged into 1 ms samples from the start: step, power W, torque N m, kinetic J, rotational J\n"
     << "fix series all ave/time 1 " << sum.steps_per_sample << " " << sum.steps_per_sample
     << " v_power f_imp[6] c_ke c_erot file series_1ms.txt\n"
     << "# spin-up (" << sum.spinup_steps << " steps), then the measuring time (" << c.windows << " windows of "
     << window_samples * sum.steps_per_sample << " steps)\n"
     << "run " << sum.spinup_steps << "\nrun " << sum.measuring_steps << "\n";
  const std::string deck = dir + "/in.milltwin";
  {
    std::ofstream f(deck);
    if (!(f << in.str()) || !f.flush()) return dem::Error{deck + ": cannot write"};
  }
  sum.files.push_back(deck);

  char fp[24];
  std::snprintf(fp, sizeof fp, "%016llx", static_cast<unsigned long long>(state.fingerprint));
  const nlohmann::ordered_json meta = {
      {"config", c.name},
      {"source", c.source},
      {"kind", twin::mill_kind_name(c.kind)},
      {"balls", sum.balls},
      {"length_scale", c.length_scale},
      {"speed_rpm", c.speed_rpm / s},
      {"omega_rad_s", omega},
      {"time_step_s", dt},
      {"steps_per_sample", sum.steps_per_sample},
      {"spinup_steps", sum.spinup_steps},
      {"measuring_steps", sum.measuring_steps},
      {"windows", c.windows},
      {"window_samples", window_samples},
      {"rolling_model", c.rolling_model},
      {"liggghts_rolling", {{"ball_ball", roll_bb}, {"ball_wall", roll_bw}}},
      {"stl", {{"triangles", sum.stl_triangles}, {"sides", o.stl_sides}, {"cap_rings", o.stl_cap_rings},
               {"max_radius_error_m", sum.stl_max_radius_error_m}}},
      {"settle_fingerprint", fp},
      {"config_text", o.config_text}};
  const std::string mpath = dir + "/milltwin-export.json";
  {
    std::ofstream f(mpath);
    if (!(f << meta.dump(2) << "\n") || !f.flush()) return dem::Error{mpath + ": cannot write"};
  }
  sum.files.push_back(mpath);
  return sum;
}

}  // namespace milltwin::liggghts
