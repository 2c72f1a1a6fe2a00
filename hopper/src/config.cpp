// Hopper files: TOML against a fixed list of keys, each checked for type and range, with
// the place of the offending value (FILE:LINE: key, or --set key) in the message.
#include <toml++/toml.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <filesystem>
#include <limits>
#include <set>
#include <sstream>

#include "milltwin/hopper/hopper.hpp"

namespace milltwin::hopper {

dem::MaterialSettings HopperConfig::bead_softened() const {
  dem::MaterialSettings m = bead;
  m.youngs_modulus_Pa *= youngs_modulus_scale;
  m.shear_modulus_Pa *= youngs_modulus_scale;
  return m;
}
dem::MaterialSettings HopperConfig::wall_softened() const {
  dem::MaterialSettings m = wall;
  m.youngs_modulus_Pa *= youngs_modulus_scale;
  m.shear_modulus_Pa *= youngs_modulus_scale;
  return m;
}
double HopperConfig::smallest_diameter_m() const {
  double d = 1e300;
  for (const auto& b : size_bins) d = std::min(d, b.diameter_m);
  return d;
}
double HopperConfig::largest_diameter_m() const {
  double d = 0;
  for (const auto& b : size_bins) d = std::max(d, b.diameter_m);
  return d;
}
// Rayleigh time pi R sqrt(rho / G) / (0.1631 nu + 0.8766), the usual DEM bound on the step.
double HopperConfig::rayleigh_time_s() const {
  const dem::MaterialSettings m = bead_softened();
  const double r = 0.5 * smallest_diameter_m();
  return std::numbers::pi * r * std::sqrt(m.density_kg_per_m3 / m.shear_modulus_Pa) / (0.1631 * m.poisson_ratio + 0.8766);
}
double HopperConfig::time_step() const { return time_step_s > 0 ? time_step_s : time_step_fraction * rayleigh_time_s(); }

namespace {

std::string fmt(double v) {
  std::ostringstream o;
  o << v;
  return o.str();
}

struct Reader {
  std::string file;
  toml::table root;
  std::set<std::string> overridden, known;
  std::vector<std::string> errors;

  std::string where(const std::string& path, const toml::node* n) const {
    if (overridden.count(path)) return "--set " + path;
    if (n && n->source().begin.line > 0) return file + ":" + std::to_string(n->source().begin.line) + ": " + path;
    return file + ": " + path;
  }
  double num(const std::string& path, double def, double lo, double hi, bool lo_open = false) {
    known.insert(path);
    const toml::node* n = root.at_path(path).node();
    if (!n) return def;
    std::optional<double> v;
    if (n->is_integer() || n->is_floating_point()) v = n->value<double>();
    if (!v) {
      errors.push_back(where(path, n) + " must be a number");
      return def;
    }
    if (!std::isfinite(*v) || (lo_open ? !(*v > lo) : !(*v >= lo)) || !(*v <= hi)) {
      errors.push_back(where(path, n) + " must be in " + (lo_open ? "(" : "[") + fmt(lo) + ", " + fmt(hi) + "], got " +
                       fmt(*v));
      return def;
    }
    return *v;
  }
  std::string str(const std::string& path, const std::string& def) {
    known.insert(path);
    const toml::node* n = root.at_path(path).node();
    if (!n) return def;
    if (!n->is_string()) {
      errors.push_back(where(path, n) + " must be a string");
      return def;
    }
    return *n->value<std::string>();
  }
  void unknown(const toml::table& t, const std::string& prefix) {
    for (const auto& [k, v] : t) {
      const std::string path = prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
      if (path == "beads.size_bins") continue;
      if (const toml::table* sub = v.as_table()) {
        unknown(*sub, path);
      } else if (!known.count(path)) {
        errors.push_back(where(path, &v) + " is not a hopper key (docs/hopper.md lists them)");
      }
    }
  }
};

std::string apply_set(toml::table& root, const std::string& kv, std::string& key) {
  const auto eq = kv.find('=');
  if (eq == std::string::npos || eq == 0) return "--set " + kv + ": expected KEY=VALUE";
  key = kv.substr(0, eq);
  const std::string value = kv.substr(eq + 1);
  toml::table parsed;
  try {
    parsed = toml::parse("v = " + value);
  } catch (const toml::parse_error&) {
    try {
      parsed = toml::parse("v = \"" + value + "\"");
    } catch (const toml::parse_error&) {
      return "--set " + key + ": cannot read the value '" + value + "'";
    }
  }
  toml::table* t = &root;
  std::size_t start = 0;
  while (true) {
    const auto dot = key.find('.', start);
    const std::string part = key.substr(start, dot == std::string::npos ? std::string::npos : dot - start);
    if (dot == std::string::npos) {
      t->insert_or_assign(part, *parsed.get("v"));
      return {};
    }
    toml::node* n = t->get(part);
    if (!n) n = &t->insert(part, toml::table{}).first->second;
    t = n->as_table();
    if (!t) return "--set " + key + ": " + part + " is not a table";
    start = dot + 1;
  }
}

}  // namespace

dem::Result<HopperConfig> load_config(const std::string& path, const std::vector<std::string>& sets) {
  Reader r;
  r.file = path;
  try {
    r.root = toml::parse_file(path);
  } catch (const toml::parse_error& e) {
    return dem::Error{path + ":" + std::to_string(e.source().begin.line) + ": " + std::string(e.description())};
  }
  for (const auto& s : sets) {
    std::string key;
    if (auto err = apply_set(r.root, s, key); !err.empty()) return dem::Error{err};
    r.overridden.insert(key);
  }
  HopperConfig c;
  c.path = path;
  c.name = r.str("name", std::filesystem::path(path).stem().string());
  const double mm = 1e-3, um = 1e-6;
  c.cylinder_diameter_m = r.num("hopper.cylinder_diameter_mm", 1.6, 0, 1e3, true) * mm;
  c.cylinder_height_m = r.num("hopper.cylinder_height_mm", 4.0, 0, 1e4, true) * mm;
  c.cone_half_angle_deg = r.num("hopper.cone_half_angle_deg", 30, 0, 89, true);
  c.outlet_diameter_m = r.num("hopper.outlet_diameter_mm", 0.3, 0, 1e3, true) * mm;
  c.outlet_length_m = r.num("hopper.outlet_length_mm", 0.5, 0, 1e3, true) * mm;
  c.sink_below_outlet_m = r.num("hopper.sink_below_outlet_mm", 0.6, 0, 1e3, true) * mm;
  c.particles = static_cast<int>(r.num("beads.count", 20000, 1, 5e6));
  const double d = r.num("beads.diameter_um", 50, 0, 1e5, true) * um;
  auto material = [&](const std::string& t, dem::MaterialSettings m, const std::string& name) {
    m.name = name;
    m.density_kg_per_m3 = r.num(t + ".density_kg_m3", m.density_kg_per_m3, 0, 1e5, true);
    m.youngs_modulus_Pa = r.num(t + ".youngs_modulus_GPa", m.youngs_modulus_Pa * 1e-9, 0, 1e4, true) * 1e9;
    m.poisson_ratio = r.num(t + ".poisson_ratio", m.poisson_ratio, -0.99, 0.49);
    m.shear_modulus_Pa = m.youngs_modulus_Pa / (2.0 * (1.0 + m.poisson_ratio));
    return m;
  };
  // zirconia (3Y-TZP) and brass, handbook values (docs/hopper.md)
  c.bead = material("beads", {"zirconia", 5680, 200e9, 0, 0.31}, "zirconia");
  c.wall = material("wall", {"brass", 8500, 100e9, 0, 0.34}, "brass");
  c.youngs_modulus_scale = r.num("contact.youngs_modulus_scale", c.youngs_modulus_scale, 0, 1, true);
  auto interaction = [&](const std::string& t, dem::InteractionSettings i) {
    i.restitution = r.num(t + ".restitution", i.restitution, 0, 1, true);
    i.static_friction = r.num(t + ".static_friction", i.static_friction, 0, 10);
    i.rolling_friction = r.num(t + ".rolling_friction", i.rolling_friction, 0, 10);
    return i;
  };
  c.particle_particle = interaction("contact.particle_particle", c.particle_particle);
  c.particle_wall = interaction("contact.particle_wall", c.particle_wall);
  c.frequency_Hz = r.num("vibration.frequency_Hz", c.frequency_Hz, 0, 1e5);
  c.amplitude_m = r.num("vibration.amplitude_mm", c.amplitude_m / mm, 0, 100) * mm;
  c.frequency2_Hz = r.num("vibration.frequency2_Hz", 0, 0, 1e5);
  c.amplitude2_m = r.num("vibration.amplitude2_mm", 0, 0, 100) * mm;
  c.time_step_s = r.num("run.time_step_s", 0, 0, 1);
  c.time_step_fraction = r.num("run.time_step_fraction", c.time_step_fraction, 0, 1, true);
  c.skin_fraction = r.num("run.skin_fraction", c.skin_fraction, 0, 2, true);
  c.settle_s = r.num("run.settle_s", c.settle_s, 0, 100);
  c.duration_s = r.num("run.duration_s", c.duration_s, 0, 1e4, true);
  c.rate_bin_s = r.num("run.rate_bin_s", c.rate_bin_s, 0, 100, true);
  c.steady_from_fraction = r.num("run.steady_from_fraction", c.steady_from_fraction, 0, 1);
  c.steady_to_fraction = r.num("run.steady_to_fraction", c.steady_to_fraction, 0, 1, true);
  c.jam_time_s = r.num("run.jam_time_s", c.jam_time_s, 0, 1e4, true);
  c.snapshot_interval_s = r.num("run.snapshot_interval_s", c.snapshot_interval_s, 0, 1e4);
  c.seed = static_cast<int>(r.num("run.seed", 1, 0, 2e9));
  if (!(c.steady_from_fraction < c.steady_to_fraction))
    r.errors.push_back(path + ": run.steady_from_fraction must be below run.steady_to_fraction");
  // size distribution
  r.known.insert("beads.size_bins");
  if (const toml::node* n = r.root.at_path("beads.size_bins").node()) {
    const toml::array* a = n->as_array();
    if (!a || a->empty()) {
      r.errors.push_back(r.where("beads.size_bins", n) + " must be an array of tables {diameter_um, number_fraction}");
    } else {
      double sum = 0;
      for (std::size_t k = 0; k < a->size(); ++k) {
        const std::string p = "beads.size_bins[" + std::to_string(k) + "]";
        const toml::table* t = a->get(k)->as_table();
        const toml::node* dn = t ? t->get("diameter_um") : nullptr;
        const toml::node* fn = t ? t->get("number_fraction") : nullptr;
        const double nan = std::numeric_limits<double>::quiet_NaN();
        const double dv = dn ? dn->value_or(nan) : nan, fv = fn ? fn->value_or(nan) : nan;
        if (!t || t->size() != 2 || !(dv > 0) || !(fv >= 0) || !std::isfinite(dv) || !std::isfinite(fv)) {
          r.errors.push_back(r.where(p, a->get(k)) + " must be {diameter_um > 0, number_fraction >= 0}");
          continue;
        }
        c.size_bins.push_back({dv * um, fv});
        sum += fv;
      }
      if (r.errors.empty() && std::abs(sum - 1.0) > 1e-6)
        r.errors.push_back(r.where("beads.size_bins", n) + " number fractions must sum to 1, got " + fmt(sum));
    }
  } else {
    c.size_bins = {{d, 1.0}};
  }
  r.unknown(r.root, "");
  if (r.errors.empty()) {
    const double dmax = c.largest_diameter_m();
    if (!(c.outlet_diameter_m > 2.0 * dmax)) r.errors.push_back(path + ": hopper.outlet_diameter_mm must exceed two bead diameters");
    if (!(c.cylinder_diameter_m > c.outlet_diameter_m))
      r.errors.push_back(path + ": hopper.cylinder_diameter_mm must exceed hopper.outlet_diameter_mm");
    if (!(c.sink_below_outlet_m > c.amplitude_m + c.amplitude2_m))
      r.errors.push_back(path + ": hopper.sink_below_outlet_mm must exceed the vibration's amplitudes (the outlet must not cross it)");
  }
  if (!r.errors.empty()) {
    std::string all;
    for (const auto& e : r.errors) all += (all.empty() ? "" : "\n") + e;
    return dem::Error{all};
  }
  return c;
}

}  // namespace milltwin::hopper
