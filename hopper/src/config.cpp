// Hopper files, read by milltwin::config as the mill files are: a fixed list of keys, each
// checked for type and range, every problem named FILE:LINE: key (or --set key).
#include <toml++/toml.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <filesystem>
#include <limits>

#include "milltwin/config/config.hpp"
#include "milltwin/contact/contact_keys.hpp"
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
double HopperConfig::ramp_s() const { return ramp_periods > 0 && frequency_Hz > 0 ? ramp_periods / frequency_Hz : 0.0; }
// 0: the cylinder's radius, the hopper's shadow: a bead that leaves over the top is removed
// as spilled on its way down the outside (run.cpp), so every bead that reaches the plane in
// the shadow came out of the bore; the bore's own radius would miss those that drift
// sideways on their way down (measured: docs/hopper.md)
double HopperConfig::footprint_radius_m() const { return count_radius_m > 0 ? count_radius_m : 0.5 * cylinder_diameter_m; }

dem::Result<HopperConfig> load_config(const std::string& path, const std::vector<std::string>& sets) {
  auto root = config::parse_file(path);
  if (!root) return dem::Error{root.error()};
  auto overridden = config::apply_overrides(*root, sets);
  if (!overridden) return dem::Error{overridden.error()};
  config::Reader r(path, *root, *overridden);
  const auto num = [&r](const std::string& key, double def, double lo, double hi, bool lo_open = false) {
    return r.num(key, def, lo, hi, lo_open, false);
  };
  HopperConfig c;
  c.path = path;
  c.name = r.str("name", std::filesystem::path(path).stem().string(), {});
  const double mm = 1e-3, um = 1e-6;
  c.cylinder_diameter_m = num("hopper.cylinder_diameter_mm", 1.6, 0, 1e3, true) * mm;
  c.cylinder_height_m = num("hopper.cylinder_height_mm", 4.0, 0, 1e4, true) * mm;
  c.cone_half_angle_deg = num("hopper.cone_half_angle_deg", 30, 0, 89, true);
  c.outlet_diameter_m = num("hopper.outlet_diameter_mm", 0.3, 0, 1e3, true) * mm;
  c.outlet_length_m = num("hopper.outlet_length_mm", 0.5, 0, 1e3, true) * mm;
  c.sink_below_outlet_m = num("hopper.sink_below_outlet_mm", 0.6, 0, 1e3, true) * mm;
  c.count_radius_m = num("hopper.count_radius_mm", 0, 0, 1e3) * mm;
  if (auto lid = r.opt_bool("hopper.lid")) c.lid = *lid;
  c.particles = static_cast<int>(num("beads.count", 20000, 1, 5e6));
  const double d = num("beads.diameter_um", 50, 0, 1e5, true) * um;
  auto material = [&](const std::string& t, dem::MaterialSettings m, const std::string& name) {
    m.name = name;
    m.density_kg_per_m3 = num(t + ".density_kg_m3", m.density_kg_per_m3, 0, 1e5, true);
    m.youngs_modulus_Pa = num(t + ".youngs_modulus_GPa", m.youngs_modulus_Pa * 1e-9, 0, 1e4, true) * 1e9;
    m.poisson_ratio = num(t + ".poisson_ratio", m.poisson_ratio, -0.99, 0.49);
    m.shear_modulus_Pa = m.youngs_modulus_Pa / (2.0 * (1.0 + m.poisson_ratio));
    return m;
  };
  // zirconia (3Y-TZP) and brass, handbook values (docs/hopper.md)
  c.bead = material("beads", {"zirconia", 5680, 200e9, 0, 0.31}, "zirconia");
  c.wall = material("wall", {"brass", 8500, 100e9, 0, 0.34}, "brass");
  c.youngs_modulus_scale = num("contact.youngs_modulus_scale", c.youngs_modulus_scale, 0, 1, true);
  auto interaction = [&](const std::string& t, dem::InteractionSettings i) {
    i.restitution = num(t + ".restitution", i.restitution, 0, 1, true);
    i.static_friction = num(t + ".static_friction", i.static_friction, 0, 10);
    i.rolling_friction = num(t + ".rolling_friction", i.rolling_friction, 0, 10);
    contact::read_sub_models(r, t, i);  // rolling_model, normal_model, cohesion (docs/config.md)
    return i;
  };
  c.particle_particle = interaction("contact.particle_particle", c.particle_particle);
  c.particle_wall = interaction("contact.particle_wall", c.particle_wall);
  c.frequency_Hz = num("vibration.frequency_Hz", c.frequency_Hz, 0, 1e5);
  c.amplitude_m = num("vibration.amplitude_mm", c.amplitude_m / mm, 0, 100) * mm;
  c.frequency2_Hz = num("vibration.frequency2_Hz", 0, 0, 1e5);
  c.amplitude2_m = num("vibration.amplitude2_mm", 0, 0, 100) * mm;
  c.ramp_periods = num("vibration.ramp_periods", c.ramp_periods, 0, 1e4);
  c.time_step_s = num("run.time_step_s", 0, 0, 1);
  c.time_step_fraction = num("run.time_step_fraction", c.time_step_fraction, 0, 1, true);
  c.skin_fraction = num("run.skin_fraction", c.skin_fraction, 0, 2, true);
  c.settle_s = num("run.settle_s", c.settle_s, 0, 100);
  c.duration_s = num("run.duration_s", c.duration_s, 0, 1e4, true);
  c.rate_bin_s = num("run.rate_bin_s", c.rate_bin_s, 0, 100, true);
  c.steady_from_fraction = num("run.steady_from_fraction", c.steady_from_fraction, 0, 1);
  c.steady_to_fraction = num("run.steady_to_fraction", c.steady_to_fraction, 0, 1, true);
  c.jam_time_s = num("run.jam_time_s", c.jam_time_s, 0, 1e4, true);
  c.snapshot_interval_s = num("run.snapshot_interval_s", c.snapshot_interval_s, 0, 1e4);
  c.seed = static_cast<int>(num("run.seed", 1, 0, 2e9));
  if (!(c.steady_from_fraction < c.steady_to_fraction))
    r.errors.push_back(path + ": run.steady_from_fraction must be below run.steady_to_fraction");
  // size distribution
  if (const toml::node* n = r.get("beads.size_bins")) {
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
        r.errors.push_back(r.where("beads.size_bins", n) + " number fractions must sum to 1, got " + config::format_number(sum));
    }
  } else {
    c.size_bins = {{d, 1.0}};
  }
  r.check_unknown();
  if (r.errors.empty()) {
    const double dmax = c.largest_diameter_m();
    if (!(c.outlet_diameter_m > 2.0 * dmax)) r.errors.push_back(path + ": hopper.outlet_diameter_mm must exceed two bead diameters");
    if (!(c.cylinder_diameter_m > c.outlet_diameter_m))
      r.errors.push_back(path + ": hopper.cylinder_diameter_mm must exceed hopper.outlet_diameter_mm");
    if (!(c.sink_below_outlet_m > c.amplitude_m + c.amplitude2_m))
      r.errors.push_back(path + ": hopper.sink_below_outlet_mm must exceed the vibration's amplitudes (the outlet must not cross it)");
  }
  if (!r.ok()) return dem::Error{r.joined()};
  return c;
}

}  // namespace milltwin::hopper
