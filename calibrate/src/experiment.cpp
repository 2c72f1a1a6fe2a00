// Rolling-ball experiment files (TOML; keys in docs/calibration.md): every key checked for
// type and range, unknown keys refused, each error "file:line: key ...".
#include <toml++/toml.h>

#include <cmath>
#include <filesystem>
#include <numbers>
#include <set>
#include <sstream>

#include "milltwin/calibrate/calibrate.hpp"

namespace milltwin::calibrate {

namespace {

std::string fmt(double v) {
  std::ostringstream o;
  o << v;
  return o.str();
}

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

struct Reader {
  std::string file;
  const toml::table* root = nullptr;
  std::set<std::string> known;
  std::vector<std::string> errors;

  std::string where(const std::string& path, const toml::node* n) const {
    if (n && n->source().begin.line > 0) return file + ":" + std::to_string(n->source().begin.line) + ": " + path;
    return file + ": " + path;
  }
  const toml::node* get(const std::string& path) {
    known.insert(path);
    return root->at_path(path).node();
  }
  void fail(const std::string& path, const toml::node* n, const std::string& what) {
    errors.push_back(where(path, n) + " " + what);
  }
  std::optional<double> num(const std::string& path, double lo, double hi, bool lo_open, bool required = false) {
    const toml::node* n = get(path);
    if (!n) {
      if (required) errors.push_back(file + ": " + path + " is required (no default)");
      return std::nullopt;
    }
    std::optional<double> v;
    if (n->is_integer() || n->is_floating_point()) v = n->value<double>();
    if (!v) {
      fail(path, n, "must be a number");
      return std::nullopt;
    }
    if (!std::isfinite(*v) || (lo_open ? !(*v > lo) : !(*v >= lo)) || !(*v <= hi)) {
      fail(path, n, "must be in " + std::string(lo_open ? "(" : "[") + fmt(lo) + ", " + fmt(hi) + "], got " + fmt(*v));
      return std::nullopt;
    }
    return v;
  }
  std::optional<std::string> str(const std::string& path, bool required = false) {
    const toml::node* n = get(path);
    if (!n) {
      if (required) errors.push_back(file + ": " + path + " is required (no default)");
      return std::nullopt;
    }
    if (!n->is_string()) {
      fail(path, n, "must be a string");
      return std::nullopt;
    }
    return *n->value<std::string>();
  }
  std::optional<bool> boolean(const std::string& path) {
    const toml::node* n = get(path);
    if (!n) return std::nullopt;
    if (!n->is_boolean()) {
      fail(path, n, "must be true or false");
      return std::nullopt;
    }
    return *n->value<bool>();
  }
  std::optional<std::int64_t> integer(const std::string& path, std::int64_t lo, std::int64_t hi) {
    const toml::node* n = get(path);
    if (!n) return std::nullopt;
    if (!n->is_integer() || *n->value<std::int64_t>() < lo || *n->value<std::int64_t>() > hi) {
      fail(path, n, "must be an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
      return std::nullopt;
    }
    return *n->value<std::int64_t>();
  }
  // [lo, hi] bounds within [min, max]
  void range(const std::string& path, double min, double max, double& lo, double& hi) {
    const toml::node* n = get(path);
    if (!n) return;
    const toml::array* a = n->as_array();
    std::optional<double> l, h;
    if (a && a->size() == 2) {
      l = (*a)[0].value<double>();
      h = (*a)[1].value<double>();
    }
    if (!l || !h || !(*l >= min) || !(*h <= max) || !(*l < *h)) {
      fail(path, n, "must be [low, high] with " + fmt(min) + " <= low < high <= " + fmt(max));
      return;
    }
    lo = *l;
    hi = *h;
  }
  dem::MaterialSettings material(const std::string& path) {
    dem::MaterialSettings m = dem::MaterialSettings::steel();
    const auto name = str(path);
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
    fail(path, get(path), "must be one of " + list + ", got \"" + *name + "\"");
    return m;
  }
  void unknown(const toml::table& t, const std::string& prefix) {
    for (const auto& [k, v] : t) {
      const std::string path = prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
      if (const toml::table* sub = v.as_table()) {
        bool any = false;
        for (const auto& kn : known) any = any || kn.rfind(path + ".", 0) == 0;
        if (!any) fail(path, &v, "is an unknown table");
        else unknown(*sub, path);
      } else if (!known.count(path)) {
        fail(path, &v, "is an unknown key");
      }
    }
  }
};

}  // namespace

Result<RollingBallExperiment> load_rolling_ball(const std::string& path, bool with_track) {
  toml::table root;
  try {
    root = toml::parse_file(path);
  } catch (const toml::parse_error& e) {
    return dem::Error{path + ":" + std::to_string(e.source().begin.line) + ": " + std::string(e.description())};
  }
  Reader r;
  r.file = path;
  r.root = &root;
  RollingBallExperiment e;
  e.source = path;
  e.name = r.str("experiment.name").value_or(std::filesystem::path(path).stem().string());
  const auto vd = r.num("vial.diameter_mm", 1, 1000, true, true);
  e.vial_length_m = r.num("vial.length_mm", 1, 5000, true).value_or(100) * 1e-3;
  e.vial_material = r.material("vial.material");
  const auto coating = r.str("vial.coating");
  e.coating = coating.value_or("steel");
  const auto bd = r.num("ball.diameter_mm", 0.1, 500, true, true);
  e.ball_material = r.material("ball.material");
  if (vd) e.vial_radius_m = *vd * 0.5e-3;
  if (bd) e.ball_radius_m = *bd * 0.5e-3;
  const auto angle = r.num("release.angle_deg", 0, 180, true);
  const auto height = r.num("release.height_mm", 0, 1000, true);
  if (angle && height) r.fail("release.height_mm", r.get("release.height_mm"), "conflicts with release.angle_deg: give one");
  else if (!angle && !height && r.errors.empty())
    r.errors.push_back(path + ": release: give release.angle_deg (from the bottom; 90 = level with the axis) or release.height_mm");
  if (angle) e.release_angle_rad = *angle * std::numbers::pi / 180.0;
  if (bd && vd && *bd >= *vd) r.fail("ball.diameter_mm", r.get("ball.diameter_mm"), "must be below vial.diameter_mm");
  if (height && bd && vd && *bd < *vd) {
    const double L = (*vd - *bd) * 0.5;  // mm, ball centre to the axis
    if (*height > 2 * L) r.fail("release.height_mm", r.get("release.height_mm"),
                                "must be at most the vial's diameter less the ball's (" + fmt(2 * L) + " mm)");
    else e.release_angle_rad = std::acos(1.0 - *height / L);
  }
  e.gravity_m_per_s2 = r.num("model.gravity_m_per_s2", 0, 100, true).value_or(9.81);
  e.time_step_s = r.num("model.time_step_s", 0, 1e-4, true).value_or(1e-5);
  e.max_time_s = r.num("model.max_time_s", 0, 600, true).value_or(10.0);

  e.ball_wall.restitution = r.num("contact.restitution", 0, 1, true).value_or(0.5);
  e.ball_wall.static_friction = r.num("contact.static_friction", 0, 10, false).value_or(0.3);
  e.ball_wall.rolling_friction = r.num("contact.rolling_friction", 0, 10, false).value_or(0.05);

  e.fit_restitution = r.boolean("fit.restitution").value_or(false);
  r.range("fit.static_friction_range", 0, 10, e.static_friction_min, e.static_friction_max);
  r.range("fit.rolling_friction_range", 0, 10, e.rolling_friction_min, e.rolling_friction_max);
  r.range("fit.restitution_range", 0.01, 1, e.restitution_min, e.restitution_max);
  e.starts = static_cast<int>(r.integer("fit.starts", 1, 50).value_or(3));
  e.max_evaluations = static_cast<int>(r.integer("fit.max_evaluations", 10, 100000).value_or(200));
  e.xtol_rel = r.num("fit.xtol_rel", 0, 0.5, true).value_or(1e-3);
  e.max_misfit = r.num("fit.max_misfit", 1, 1000, false).value_or(3.0);

  const auto track = r.str("track.file", true);
  e.frame_rate_fps = r.num("track.frame_rate_fps", 0, 1e6, false).value_or(30);
  e.height_noise_mm = r.num("track.height_noise_mm", 0, 100, true).value_or(0.5);
  r.unknown(root, "");
  if (!r.errors.empty()) {
    std::string all;
    for (const auto& m : r.errors) all += (all.empty() ? "" : "\n") + m;
    return dem::Error{all};
  }
  if (!with_track) return e;
  std::filesystem::path tp(*track);
  if (tp.is_relative()) tp = std::filesystem::path(path).parent_path() / tp;
  auto t = read_track(tp.lexically_normal().string());
  if (!t) return dem::Error{t.error() + " (track.file of " + path + ")"};
  e.track = std::move(t).value();
  return e;
}

}  // namespace milltwin::calibrate
