// Rolling-ball experiment files (TOML; keys in docs/calibration.md), read by milltwin::config:
// every key checked for type and range, unknown keys refused, each error "file:line: key ...".

#include <cmath>
#include <filesystem>
#include <numbers>
#include <sstream>

#include "milltwin/calibrate/calibrate.hpp"
#include "milltwin/config/config.hpp"
#include "milltwin/contact/contact_keys.hpp"

namespace milltwin::calibrate {

namespace {

// Round textbook values of the solids a vial or a ball is made of.
struct NamedMaterial {
  const char* name;
  double density, E_GPa, G_GPa, nu;
};
const NamedMaterial kMaterials[] = {
    {"steel", 7800, 200, 80, 0.28},
    {"stainless", 7900, 193, 77, 0.29},
    {"zirconia", 6000, 200, 77, 0.30},
    {"alumina", 3950, 370, 150, 0.22},
    {"brass", 8500, 100, 37, 0.34},
};

using config::Reader;

// A number in (lo, hi] or [lo, hi].
std::optional<double> num(Reader& r, const std::string& path, double lo, double hi, bool lo_open,
                          bool required = false) {
  return r.opt_num(path, lo, hi, lo_open, false, required);
}

// A named solid of kMaterials (steel when absent).
dem::MaterialSettings material(Reader& r, const std::string& path) {
  dem::MaterialSettings m = dem::MaterialSettings::steel();
  const auto name = r.opt_str(path);
  if (!name) return m;
  std::string list;
  for (const auto& k : kMaterials) {
    list += (list.empty() ? "" : ", ") + std::string(k.name);
    if (*name == k.name) {
      m.name = k.name;
      m.density_kg_per_m3 = k.density;
      m.youngs_modulus_Pa = k.E_GPa * 1e9;
      m.shear_modulus_Pa = k.G_GPa * 1e9;
      m.poisson_ratio = k.nu;
      return m;
    }
  }
  r.fail(path, r.get(path), "must be one of " + list + ", got \"" + *name + "\"");
  return m;
}

}  // namespace

Result<RollingBallExperiment> load_rolling_ball(const std::string& path, bool with_track) {
  auto root = config::parse_file(path);
  if (!root) return Error{root.error()};
  Reader r(path, *root);
  RollingBallExperiment e;
  e.source = path;
  e.name = r.opt_str("experiment.name").value_or(std::filesystem::path(path).stem().string());
  const auto vd = num(r, "vial.diameter_mm", 1, 1000, true, true);
  e.vial_length_m = num(r, "vial.length_mm", 1, 5000, true).value_or(100) * 1e-3;
  e.vial_material = material(r, "vial.material");
  const auto coating = r.opt_str("vial.coating");
  e.coating = coating.value_or("steel");
  const auto bd = num(r, "ball.diameter_mm", 0.1, 500, true, true);
  e.ball_material = material(r, "ball.material");
  if (vd) e.vial_radius_m = *vd * 0.5e-3;
  if (bd) e.ball_radius_m = *bd * 0.5e-3;
  const auto angle = num(r, "release.angle_deg", 0, 180, true);
  const auto height = num(r, "release.height_mm", 0, 1000, true);
  if (angle && height) r.fail("release.height_mm", r.get("release.height_mm"), "conflicts with release.angle_deg: give one");
  else if (!angle && !height && r.errors.empty())
    r.errors.push_back(path + ": release: give release.angle_deg (from the bottom; 90 = level with the axis) or release.height_mm");
  if (angle) e.release_angle_rad = *angle * std::numbers::pi / 180.0;
  if (bd && vd && *bd >= *vd) r.fail("ball.diameter_mm", r.get("ball.diameter_mm"), "must be below vial.diameter_mm");
  if (height && bd && vd && *bd < *vd) {
    const double L = (*vd - *bd) * 0.5;  // mm, ball centre to the axis
    if (*height > 2 * L) r.fail("release.height_mm", r.get("release.height_mm"),
                                "must be at most the vial's diameter less the ball's (" + config::format_number(2 * L) + " mm)");
    else e.release_angle_rad = std::acos(1.0 - *height / L);
  }
  e.gravity_m_per_s2 = num(r, "model.gravity_m_per_s2", 0, 100, true).value_or(9.81);
  e.time_step_s = num(r, "model.time_step_s", 0, 1e-4, true).value_or(1e-5);
  e.max_time_s = num(r, "model.max_time_s", 0, 600, true).value_or(10.0);

  // The ball on the vial is the ball_wall pair: the keys every mill file uses
  // (contact.ball_wall.restitution, .static_friction, .rolling_friction and the pair's
  // sub-models, milltwin::contact); the earlier contact.restitution etc. are still read, not both.
  const auto coefficient = [&](const char* key, double lo, double hi, bool lo_open, double dflt) {
    const std::string pair_key = std::string("contact.ball_wall.") + key, old_key = std::string("contact.") + key;
    const auto v = num(r, pair_key, lo, hi, lo_open), legacy = num(r, old_key, lo, hi, lo_open);
    if (v && legacy) r.fail(old_key, r.get(old_key), "and " + pair_key + " are the same coefficient: give one");
    return v.value_or(legacy.value_or(dflt));
  };
  e.ball_wall.restitution = coefficient("restitution", 0, 1, true, 0.5);
  e.ball_wall.static_friction = coefficient("static_friction", 0, 10, false, 0.3);
  e.ball_wall.rolling_friction = coefficient("rolling_friction", 0, 10, false, 0.05);
  contact::read_sub_models(r, "contact.ball_wall", e.ball_wall);

  e.fit_restitution = r.opt_bool("fit.restitution").value_or(false);
  r.range("fit.static_friction_range", 0, 10, e.static_friction_min, e.static_friction_max);
  r.range("fit.rolling_friction_range", 0, 10, e.rolling_friction_min, e.rolling_friction_max);
  r.range("fit.restitution_range", 0.01, 1, e.restitution_min, e.restitution_max);
  e.starts = static_cast<int>(r.opt_integer("fit.starts", 1, 50).value_or(3));
  e.max_evaluations = static_cast<int>(r.opt_integer("fit.max_evaluations", 10, 100000).value_or(200));
  e.xtol_rel = num(r, "fit.xtol_rel", 0, 0.5, true).value_or(1e-3);
  e.max_misfit = num(r, "fit.max_misfit", 1, 1000, false).value_or(3.0);

  const auto track = r.opt_str("track.file", true);
  e.frame_rate_fps = num(r, "track.frame_rate_fps", 0, 1e6, false).value_or(30);
  e.height_noise_mm = num(r, "track.height_noise_mm", 0, 100, true).value_or(0.5);
  // one ball, simulated in this process: nothing here goes to the run queue
  if (const toml::node* q = r.root->get("runqueue")) {
    r.fail("runqueue", q, "is not read by calibrate rolling-ball: its one-ball model runs in this process, not as "
                          "queued twin runs (docs/calibration.md)");
    r.skipped.insert("runqueue");
  }
  r.check_unknown();
  if (!r.ok()) return Error{r.joined()};
  if (!with_track) return e;
  std::filesystem::path tp(*track);
  if (tp.is_relative()) tp = std::filesystem::path(path).parent_path() / tp;
  auto t = read_track(tp.lexically_normal().string());
  if (!t) return Error{t.error() + " (track.file of " + path + ")"};
  e.track = std::move(t).value();
  return e;
}

}  // namespace milltwin::calibrate
