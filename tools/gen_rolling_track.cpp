// Synthetic rolling-ball tracks: the one-ball DEM of an experiment file at given friction,
// seen by a camera at track.frame_rate_fps with Gaussian reading noise (milltwin::calibrate::
// synthesize_track). Made the shipped example track and documents how.
//   milltwin-gen-rolling-track EXPERIMENT.toml OUT.csv STATIC ROLLING [NOISE_MM [SEED [MIN_HEIGHT_MM]]]
#include <cstdio>
#include <cstdlib>
#include <string>

#include "milltwin/calibrate/calibrate.hpp"

int main(int argc, char** argv) {
  using namespace milltwin;
  if (argc < 5) {
    std::fprintf(stderr, "usage: %s EXPERIMENT.toml OUT.csv STATIC ROLLING [NOISE_MM [SEED [MIN_HEIGHT_MM]]]\n", argv[0]);
    return 1;
  }
  auto e = calibrate::load_rolling_ball(argv[1], false);
  if (!e) {
    std::fprintf(stderr, "%s\n", e.error().c_str());
    return 1;
  }
  dem::InteractionSettings c = e->ball_wall;
  c.static_friction = std::atof(argv[3]);
  c.rolling_friction = std::atof(argv[4]);
  const double noise = argc > 5 ? std::atof(argv[5]) : 0.5;
  const auto seed = argc > 6 ? std::strtoull(argv[6], nullptr, 10) : 1ull;
  const double min_h = argc > 7 ? std::atof(argv[7]) : noise;  // peaks a camera still tells from rest
  auto t = calibrate::synthesize_track(*e, c, 1000, noise, seed);
  if (!t) {
    std::fprintf(stderr, "%s\n", t.error().c_str());
    return 1;
  }
  auto pred = calibrate::predict_rocking(*e, c, 1000);
  calibrate::Track kept;
  for (std::size_t i = 0; i < t->t_s.size(); ++i)
    if (pred->peak_height_mm[i] >= min_h) {
      kept.t_s.push_back(t->t_s[i]);
      kept.height_mm.push_back(t->height_mm[i]);
    } else {
      break;
    }
  if (auto st = calibrate::write_track_csv(kept, argv[2]); !st) {
    std::fprintf(stderr, "%s\n", st.error().c_str());
    return 1;
  }
  std::fprintf(stderr, "%s: %zu peaks (static %g, rolling %g, restitution %g, noise %g mm, %g fps, seed %llu)\n", argv[2],
               kept.t_s.size(), c.static_friction, c.rolling_friction, c.restitution, noise, e->frame_rate_fps,
               static_cast<unsigned long long>(seed));
  return 0;
}
