// Mill files: TOML read (milltwin::config) against a fixed list of keys, each checked for
// type and range, with the place of the offending value (file:line, or "--set" for an
// override) in the message.

#include <cmath>
#include <cstring>
#include <fstream>
#include <numbers>
#include <set>
#include <sstream>
#include <tuple>

#include "milltwin/config/config.hpp"
#include "milltwin/contact/contact_keys.hpp"
#include "milltwin/dem/contact_model.hpp"
#include "milltwin/twin/twin.hpp"
#include "milltwin/base/fnv1a.hpp"

namespace milltwin::twin {

const std::vector<FrictionRow>& friction_table() {
  // docs/science.md §3, friction of powder-coated balls from rolling-ball experiments
  static const std::vector<FrictionRow> rows{
      {"steel", 0.25, 0.01}, {"AlMgO", 0.30, 0.05}, {"AlB4C", 0.34, 0.07}, {"sand", 0.60, 0.09}};
  return rows;
}

namespace {

using config::Reader;

constexpr double kMm = 1e-3;
double rpm_to_rad_s(double rpm) { return rpm * 2.0 * std::numbers::pi / 60.0; }

Result<MillConfig> read(Reader& r) {
  MillConfig c;
  c.source = r.file;
  c.name = r.str("mill.name", "", {}, true);
  std::vector<std::string> kinds;
  for (MillKind k : kMillKinds) kinds.emplace_back(mill_kind_name(k));
  c.kind = *parse_mill_kind(r.str("mill.kind", "attritor", kinds));
  // The sections that belong to one kind of mill only: named when found in another's file.
  for (const auto& [table, kind] : {std::pair<const char*, MillKind>{"impeller", MillKind::attritor},
                                    {"planetary", MillKind::planetary},
                                    {"shaker", MillKind::shaker},
                                    {"reduced", MillKind::attritor}})
    if (c.kind != kind)
      if (const toml::node* n = r.root->get(table)) {
        r.fail(table, n, "is only for mill.kind = \"" + std::string(mill_kind_name(kind)) + "\" (this file is \"" +
                             std::string(mill_kind_name(c.kind)) + "\")");
        r.skipped.insert(table);  // reported once, not again key by key
      }

  c.vial_radius_m = r.num("vial.diameter_mm", 101.6, 10, 1000, true, false) * kMm / 2;
  c.vial_height_m = r.num("vial.height_mm", 92.5, 10, 1000, true, false) * kMm;
  if (c.kind == MillKind::planetary) {
    c.planetary.sun_speed_rpm = r.num("planetary.sun_speed_rpm", 300, 0, 2000, true, false);
    c.planetary.sun_radius_m = r.num("planetary.sun_radius_mm", 150, 0, 2000, true, false) * kMm;
    c.planetary.vial_speed_ratio = r.num("planetary.vial_speed_ratio", -2, -10, 10, false, false);
    c.planetary.jars = static_cast<int>(r.integer("planetary.jars", 1, 1, 4));
  } else if (c.kind == MillKind::shaker) {
    c.shaker.frequency_rpm = r.num("shaker.frequency_rpm", 1054, 0, 5000, true, false);
    c.shaker.axial_amplitude_m = r.num("shaker.axial_amplitude_mm", 25, 0, 200, false, false) * kMm;
    c.shaker.lateral_amplitude_m = r.num("shaker.lateral_amplitude_mm", 6, 0, 200, false, false) * kMm;
    c.shaker.vertical_amplitude_m = r.num("shaker.vertical_amplitude_mm", 6, 0, 200, false, false) * kMm;
  }
  if (c.is_attritor()) {

  c.drive = r.str("impeller.drive", "constant", {"constant", "responsive"}) == "responsive" ? Drive::responsive
                                                                                            : Drive::constant;
  c.speed_rpm = r.num("impeller.speed_rpm", 400, 0, 5000, true, false);
  c.shaft_radius_m = r.num("impeller.shaft_diameter_mm", 25.2, 0, 500, true, false) * kMm / 2;
  c.shaft_bottom_m = r.num("impeller.shaft_bottom_mm", 6.3, 0, 500, false, false) * kMm;
  c.bar_half_length_m = r.num("impeller.bar_length_mm", 51.9, 0, 1000, true, false) * kMm / 2;
  c.bar_radius_m = r.num("impeller.bar_diameter_mm", 10.4, 0, 200, true, false) * kMm / 2;
  {
    auto h = r.num_array("impeller.bar_heights_mm", {12, 24, 36, 48}, 0, 1000);
    c.bar_heights_m.clear();
    for (double v : h) c.bar_heights_m.push_back(v * kMm);
    // one shift of every bar, for calibration (milltwin calibrate drive --fit): the heights are assumptions
    const double offset_m = r.num("impeller.bar_heights_offset_mm", 0, -1000, 1000, false, false) * kMm;
    for (double& b : c.bar_heights_m) b += offset_m;
  }
  c.bar_angle_step_deg = r.num("impeller.bar_angle_step_deg", 90, -360, 360, false, false);
  c.impeller_density_kg_per_m3 = r.num("impeller.density_kg_per_m3", 7800, 0, 50000, true, false);
  c.inertia_label = r.str("impeller.inertia", "B", {"A", "B", "C"});
  c.inertia_kg_m2_override = r.num("impeller.inertia_kg_m2", 0, 0, 10, false, false);
  c.drag_Nm_s_per_rad = r.num("impeller.drag_Nm_s_per_rad", 0, 0, 100, false, false);
  c.lateral_play_m = r.num("impeller.lateral_play_mm", 0, 0, 10, false, false) * kMm;
  c.lateral_play_force_N = r.num("impeller.lateral_play_force_N", 1000, 0, 1e6, true, false);
  c.lateral_damping_ratio = r.num("impeller.lateral_damping_ratio", 1.0, 0, 10, false, false);
  c.lateral_model = r.str("impeller.lateral_model", "free_clearance", {"free_clearance", "spring"});
  c.lateral_stop_stiffness_N_per_m = r.num("impeller.lateral_stop_stiffness_N_per_m", 1e8, 0, 1e12, true, false);
  c.lateral_stop_restitution = r.num("impeller.lateral_stop_restitution", 0.6, 0, 1, true, false);
  c.shaft_length_m = r.num("impeller.shaft_length_mm", 0, 0, 5000, false, false) * kMm;
  {
    dem::TorqueLaw& L = c.torque_law;
    L.saturation_torque_Nm = r.num("impeller.torque_law.saturation_torque_Nm", 100, 0, 1e4, false, false);
    L.speed_bound_rad_s = rpm_to_rad_s(r.num("impeller.torque_law.speed_bound_rpm", 403, 0, 1e4, false, false));
    L.intercept_Nm = r.num("impeller.torque_law.intercept_Nm", 86.3, -1e4, 1e4, false, false);
    L.slope_Nm_s_per_rad =
        r.num("impeller.torque_law.slope_Nm_per_rpm", -0.2, -1e3, 1e3, false, false) * 60.0 / (2.0 * std::numbers::pi);
    // The same slope in SI units, taken as given: a value passed on exactly (calibrate drive's
    // queued jobs, docs/calibration.md) must not go through the rpm conversion's rounding.
    if (const auto si = r.opt_num("impeller.torque_law.slope_Nm_s_per_rad", -1e4, 1e4, false, false)) {
      // given on the command line it replaces the file's slope; two slopes in one place are refused
      const bool si_set = r.overridden.count("impeller.torque_law.slope_Nm_s_per_rad") > 0;
      const bool rpm_set = r.overridden.count("impeller.torque_law.slope_Nm_per_rpm") > 0;
      if (r.root->at_path("impeller.torque_law.slope_Nm_per_rpm") && si_set == rpm_set)
        r.fail("impeller.torque_law.slope_Nm_s_per_rad", r.get("impeller.torque_law.slope_Nm_s_per_rad"),
               "and impeller.torque_law.slope_Nm_per_rpm are the same slope: give one");
      L.slope_Nm_s_per_rad = *si;
    }
  }
  }  // attritor

  c.ball_load_kg = r.num("balls.load_kg", 1.8, 0, 100, true, false);
  c.ball_count_override = static_cast<int>(r.integer("balls.count", 0, 0, 100000));
  c.ball_radius_m = r.num("balls.diameter_mm", 9.5, 0.1, 100, false, false) * kMm / 2;

  dem::MaterialSettings steel;
  steel.name = "steel";
  steel.density_kg_per_m3 = r.num("steel.density_kg_per_m3", 7800, 0, 50000, true, false);
  steel.youngs_modulus_Pa = r.num("steel.youngs_modulus_GPa", 200, 0, 2000, true, false) * 1e9;
  steel.shear_modulus_Pa = r.num("steel.shear_modulus_GPa", 80, 0, 2000, true, false) * 1e9;
  steel.poisson_ratio = r.num("steel.poisson_ratio", 0.28, -1, 0.5, true, true);
  c.ball_material = steel;
  c.wall_material = steel;

  std::vector<std::string> coatings;
  for (const auto& f : friction_table()) coatings.push_back(f.name);
  c.coating = r.str("contact.coating", "steel", coatings);
  c.rolling_model = r.str("contact.rolling_model", "relative", {"own", "relative", "epsd"});
  FrictionRow row = friction_table()[0];
  for (const auto& f : friction_table())
    if (c.coating == f.name) row = f;
  for (const char* pair : {"ball_ball", "ball_wall"}) {
    const std::string p = std::string("contact.") + pair;
    dem::InteractionSettings i;
    // no default restitution: the source does not give it (docs/science.md §3), every file states it
    i.restitution = r.num(p + ".restitution", 0.6, 0, 1, true, false, true);
    i.static_friction = r.opt_num(p + ".static_friction", 0, 10, false, false).value_or(row.static_friction);
    i.rolling_friction = r.opt_num(p + ".rolling_friction", 0, 10, false, false).value_or(row.rolling_friction);
    contact::read_sub_models(r, p, i);  // rolling_model (else contact.rolling_model), normal_model, cohesion
    (std::strcmp(pair, "ball_ball") == 0 ? c.ball_ball : c.ball_wall) = i;
  }

  c.powder_mass_g = r.num("powder.mass_g", 50, 0, 1e5, false, false);

  c.seed = static_cast<std::uint64_t>(r.integer("fill.seed", 1, 0, INT64_MAX));
  // The attritor fills a taller region under a temporary lid; the closed vials fill themselves.
  if (c.is_attritor()) c.fill_height_m = r.num("fill.height_mm", 200, 10, 5000, true, false) * kMm;
  else c.fill_height_m = c.vial_height_m;
  c.settle_min_s = r.num("fill.settle_min_s", 0.15, 0, 100, false, false);
  c.settle_max_s = r.num("fill.settle_max_s", 1.0, 0, 100, true, false);
  c.settle_speed_m_per_s = r.num("fill.settle_speed_m_per_s", 0.02, 0, 10, true, false);

  c.time_step_s = r.num("run.time_step_s", 1e-6, 0, 1e-4, true, false);
  c.spinup_s = r.num("run.spinup_s", 0.2, 0, 100, false, false);
  c.windows = static_cast<int>(r.integer("run.windows", 5, 1, 10000));
  c.window_s = r.num("run.window_s", 0.1, 0, 100, true, false);
  c.screening_force_N = r.num("run.screening_force_N", 1000, 0, 1e7, true, false);

  if (c.is_attritor()) c.length_scale = r.num("reduced.length_scale", 1.0, 0, 1, true, false);

  r.skipped.insert("runqueue");  // the run queue's own table (runqueue::load_settings reads it)
  r.check_unknown();

  // cross-key checks (the place named is the file: they involve several keys)
  auto cross = [&](bool bad, const std::string& msg) {
    if (bad) r.errors.push_back(r.file + ": " + msg);
  };
  if (r.errors.empty() && c.is_attritor()) {
    cross(c.bar_half_length_m <= c.shaft_radius_m, "impeller.bar_length_mm must exceed impeller.shaft_diameter_mm");
    cross(c.bar_half_length_m + 2 * c.ball_radius_m >= c.vial_radius_m,
          "impeller.bar_length_mm leaves less than a ball diameter to the vial wall");
    for (double h : c.bar_heights_m)
      cross(h - c.bar_radius_m < c.shaft_bottom_m - 1e-12 || h + c.bar_radius_m > c.vial_height_m,
            "impeller.bar_heights_mm: every bar must lie on the shaft (above impeller.shaft_bottom_mm) and below "
            "vial.height_mm");
    cross(c.fill_height_m < c.vial_height_m, "fill.height_mm must be >= vial.height_mm");
    cross(c.lateral_play_m > 0 && c.drive != Drive::responsive,
          "impeller.lateral_play_mm needs impeller.drive = \"responsive\" (a prescribed rotor has no play)");
    cross(c.shaft_length_m > 0 && c.shaft_length_m < c.vial_height_m - c.shaft_bottom_m,
          "impeller.shaft_length_mm must reach the lid (>= vial.height_mm - impeller.shaft_bottom_mm), or be 0");
  }
  if (r.errors.empty()) {
    cross(c.settle_min_s > c.settle_max_s, "fill.settle_min_s must be <= fill.settle_max_s");
    cross(c.ball_count() < 1, "balls: the load gives no ball at this reduced.length_scale");
    cross(2 * c.ball_radius_m >= c.vial_radius_m || 2 * c.ball_radius_m >= c.vial_height_m,
          "balls.diameter_mm must be below vial.diameter_mm / 2 and vial.height_mm");
    // coated media (contact.<pair>.coating_*): the layer must hold the yield (ball on ball: R* = R/2; on a wall: R)
    const double y_bb = dem::contact::effective_youngs_Pa(c.ball_material, c.ball_material);
    const double y_bw = dem::contact::effective_youngs_Pa(c.ball_material, c.wall_material);
    for (const auto& [pair, i, y_eff, r_eff] :
         {std::tuple{"contact.ball_ball", &c.ball_ball, y_bb, c.ball_radius_m / 2},
          std::tuple{"contact.ball_wall", &c.ball_wall, y_bw, c.ball_radius_m}}) {
      const std::string bad = contact::coating_check(*i, pair, y_eff, r_eff);
      cross(!bad.empty(), bad);
    }
    if (c.kind == MillKind::planetary)
      cross(c.planetary.sun_radius_m <= c.vial_radius_m,
            "planetary.sun_radius_mm must exceed the vial's radius (vial.diameter_mm / 2)");
  }
  if (!r.ok()) return Error{r.joined()};
  return c;
}

Result<MillConfig> from_table(const std::string& name, toml::table& t, const std::vector<std::string>& overrides) {
  auto keys = config::apply_overrides(t, overrides);
  if (!keys) return Error{keys.error()};
  Reader r(name, t, std::move(*keys));
  return read(r);
}

}  // namespace

Result<MillConfig> parse_config(const std::string& name, const std::string& text,
                                const std::vector<std::string>& overrides) {
  auto t = config::parse_text(name, text);
  if (!t) return Error{t.error()};
  return from_table(name, *t, overrides);
}

Result<MillConfig> load_config(const std::string& path, const std::vector<std::string>& overrides) {
  auto t = config::parse_file(path);
  if (!t) return Error{t.error()};
  return from_table(path, *t, overrides);
}

double coated_vial_area_m2(const MillConfig& c) {
  const double R = c.vial_radius_m * c.length_scale, H = c.vial_height_m * c.length_scale;
  const double wall = 2.0 * std::numbers::pi * R * H, end = std::numbers::pi * R * R;
  if (c.kind == MillKind::planetary) return wall;
  if (c.kind == MillKind::shaker) return wall + 2.0 * end;
  return wall + end;
}

double MillConfig::ball_mass_kg() const {
  return ball_material.density_kg_per_m3 * 4.0 / 3.0 * std::numbers::pi * ball_radius_m * ball_radius_m * ball_radius_m;
}

int MillConfig::ball_count() const {
  const double full = ball_count_override > 0 ? ball_count_override : std::round(ball_load_kg / ball_mass_kg());
  return static_cast<int>(std::lround(full * length_scale * length_scale * length_scale));
}

namespace {
// The shaft's length for its mass: the whole shaft where the file gives it, else the part
// from its bottom to the lid.
double shaft_length_inside_or_whole(const MillConfig& c) {
  return c.shaft_length_m > 0 ? c.shaft_length_m : c.vial_height_m - c.shaft_bottom_m;
}
}  // namespace

double MillConfig::own_inertia_kg_m2() const {
  // Solid steel shaft from its bottom to the lid and solid bars crossing it (their overlap
  // with the shaft counted twice: < 10 % of the bars' part). docs/science.md §5: inertia A is
  // "its own mass".
  const double s = length_scale, rho = impeller_density_kg_per_m3;
  const double rs = shaft_radius_m * s, ls = shaft_length_inside_or_whole(*this) * s;
  const double ms = rho * std::numbers::pi * rs * rs * ls;
  double I = 0.5 * ms * rs * rs;
  const double rb = bar_radius_m * s, lb = 2 * bar_half_length_m * s;
  const double mb = rho * std::numbers::pi * rb * rb * lb;
  I += static_cast<double>(bar_heights_m.size()) * mb * (lb * lb / 12.0 + rb * rb / 4.0);
  return I;
}

double MillConfig::own_mass_kg() const {
  const double s = length_scale, rho = impeller_density_kg_per_m3;
  const double rs = shaft_radius_m * s, ls = shaft_length_inside_or_whole(*this) * s;
  const double rb = bar_radius_m * s, lb = 2 * bar_half_length_m * s;
  return rho * std::numbers::pi * (rs * rs * ls + static_cast<double>(bar_heights_m.size()) * rb * rb * lb);
}

double MillConfig::inertia_kg_m2() const {
  if (inertia_kg_m2_override > 0) return inertia_kg_m2_override;
  const double k = inertia_label == "C" ? 3.0 : inertia_label == "B" ? 2.0 : 1.0;
  return k * own_inertia_kg_m2();
}

double MillConfig::lateral_mass_kg() const {
  const double own = own_inertia_kg_m2();
  return own > 0 ? own_mass_kg() * inertia_kg_m2() / own : own_mass_kg();
}

std::uint64_t MillConfig::settle_fingerprint() const {
  Fnv1a h;
  auto mix = [&h](double v) { h.bits(v); };
  for (double v : {vial_radius_m, vial_height_m, shaft_radius_m, shaft_bottom_m, bar_half_length_m, bar_radius_m,
                   bar_angle_step_deg, ball_radius_m, static_cast<double>(ball_count()), ball_material.density_kg_per_m3,
                   ball_material.youngs_modulus_Pa, ball_material.shear_modulus_Pa, ball_material.poisson_ratio,
                   ball_ball.restitution, ball_ball.static_friction, ball_ball.rolling_friction, ball_wall.restitution,
                   ball_wall.static_friction, ball_wall.rolling_friction, static_cast<double>(seed), fill_height_m,
                   settle_min_s, settle_max_s, settle_speed_m_per_s, time_step_s, length_scale})
    mix(v);
  for (double v : bar_heights_m) mix(v);
  // the kind and where its vial stands at rest (the planetary's sits on the sun wheel)
  mix(is_attritor() ? 0.0 : kind == MillKind::planetary ? 1.0 : 2.0);
  if (kind == MillKind::planetary) mix(planetary.sun_radius_m);
  if (rolling_model == "relative") mix(11.0);  // (today's states keep their fingerprint)
  if (rolling_model == "epsd") mix(12.0);
  for (const dem::InteractionSettings* i : {&ball_ball, &ball_wall})
    for (double v : contact::fingerprint_terms(*i, rolling_model == "epsd")) mix(v);
  // Restart format and engine revision: bumped whenever the engine's results change, so a
  // cached settled state is never reused by a build that would settle differently.
  mix(3.0);
  return h.value;
}

}  // namespace milltwin::twin
