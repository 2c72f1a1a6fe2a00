// The hopper's settled-fill cache: settling is most of a short run's cost and depends only on
// the scene, the beads, the contact and the settle keys, not on the vibration, so the three
// frequencies (and repeated runs) can share one settled fill. The file is keyed by a
// fingerprint of those keys; a file that does not match is settled afresh and replaced.
#include <filesystem>

#include "milltwin/contact/contact_keys.hpp"
#include "milltwin/dem/ball_state_file.hpp"
#include "milltwin/hopper/hopper.hpp"
#include "milltwin/base/fnv1a.hpp"

namespace milltwin::hopper {

namespace {
// The hopper's settled-fill file (docs/hopper.md).
const dem::BallStateFileKind kFillFile{"milltwin-hopper-fill 1", {}, "beads", "milltwin hopper fill file"};
}  // namespace

std::uint64_t settle_fingerprint(const HopperConfig& c) {
  Fnv1a h;  // over the bits of each value
  auto mix = [&h](double v) { h.bits(v); };
  for (double v : {c.cylinder_diameter_m, c.cylinder_height_m, c.cone_half_angle_deg, c.outlet_diameter_m,
                   c.outlet_length_m, static_cast<double>(c.particles), c.bead.density_kg_per_m3, c.bead.youngs_modulus_Pa,
                   c.bead.shear_modulus_Pa, c.bead.poisson_ratio, c.wall.density_kg_per_m3, c.wall.youngs_modulus_Pa,
                   c.wall.shear_modulus_Pa, c.wall.poisson_ratio, c.youngs_modulus_scale, c.particle_particle.restitution,
                   c.particle_particle.static_friction, c.particle_particle.rolling_friction, c.particle_wall.restitution,
                   c.particle_wall.static_friction, c.particle_wall.rolling_friction, c.time_step(), c.skin_fraction,
                   c.settle_s, static_cast<double>(c.seed)})
    mix(v);
  for (const SizeBin& b : c.size_bins) {
    mix(b.diameter_m);
    mix(b.number_fraction);
  }
  for (const dem::InteractionSettings* i : {&c.particle_particle, &c.particle_wall})
    for (double v : contact::fingerprint_terms(*i, false)) mix(v);
  // the file format and the engine's revision: bump when the engine settles differently
  mix(1.0);
  return h.value;
}

dem::Status save_settled(const std::vector<SettledBead>& beads, std::uint64_t fingerprint, const std::string& path) {
  return dem::write_ball_state_file(path, kFillFile, {fingerprint, {}, beads});
}

dem::Result<std::vector<SettledBead>> load_settled(const std::string& path, std::uint64_t* fingerprint) {
  auto f = dem::read_ball_state_file(path, kFillFile);
  if (!f) return dem::Error{f.error()};
  if (fingerprint) *fingerprint = f->fingerprint;
  return std::move(f->balls);
}

dem::Result<std::vector<SettledBead>> settled_fill(const HopperConfig& c, const std::string& path, int threads,
                                                  bool* reused, double* settle_wall_s,
                                                  const std::function<void(double fraction)>& progress) {
  if (reused) *reused = false;
  if (settle_wall_s) *settle_wall_s = 0;
  const std::uint64_t want = settle_fingerprint(c);
  if (!path.empty() && std::filesystem::exists(path)) {
    std::uint64_t fp = 0;
    auto loaded = load_settled(path, &fp);
    if (loaded && fp == want && static_cast<int>(loaded->size()) == c.particles) {
      if (reused) *reused = true;
      return loaded;
    }
  }
  auto s = settle(c, threads, settle_wall_s, progress);
  if (!s || path.empty()) return s;
  std::error_code ec;
  const auto parent = std::filesystem::path(path).parent_path();
  if (!parent.empty()) std::filesystem::create_directories(parent, ec);
  if (auto st = save_settled(*s, want, path); !st) return dem::Error{st.error()};
  return s;
}

}  // namespace milltwin::hopper
