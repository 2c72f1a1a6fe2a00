// milltwin::scaleup — milling dose and predicted milling times across mills
// (docs/science.md §2). Values carry a standard uncertainty; errors are propagated
// to first order assuming independent inputs (docs/scaleup.md):
//   D = E t / m          (D/D)^2 = (sE/E)^2 + (st/t)^2 + (sm/m)^2
//   t = D m / E          (st/t)^2 = (sD/D)^2 + (sm/m)^2 + (sE/E)^2
#pragma once

#include <optional>
#include <string>
#include <vector>

namespace milltwin::scaleup {

struct Uncertain {
  double value = 0;
  double sigma = 0;  // standard uncertainty, same unit; >= 0
  double relative() const { return value != 0 ? sigma / value : 0; }
};

// Powder coated on the milling tools (docs/science.md §2): the coating mass per ball
// times the number of balls, plus the coated vial surface at the same coating
// thickness (coating per ball spread over one ball's surface, pi d^2).
struct Coating {
  Uncertain per_ball_g;          // e.g. attritor 0.007 ± 0.005 g
  int balls = 0;
  double ball_diameter_m = 0;
  double coated_vial_area_m2 = 0;  // attritor: wall + bottom; planetary: wall; shaker: wall, top, bottom
};
Uncertain coated_mass_g(const Coating& c);

// One mill configuration as the scale-up sees it.
struct Mill {
  std::string name;
  Uncertain dissipation_W;      // E_d: mean ± std over the twin's windows
  double powder_mass_g = 0;
  std::optional<Coating> coating;  // for the coating variant D_m*
};

// D_m = E_d t / m_p, in W·h/g (t in hours).
Uncertain milling_dose_Wh_per_g(const Uncertain& dissipation_W, const Uncertain& time_h, const Uncertain& mass_g);
// t = D m / E_d, in hours.
Uncertain milling_time_h(const Uncertain& dose_Wh_per_g, const Uncertain& mass_g, const Uncertain& dissipation_W);

struct Prediction {
  std::string target;
  Uncertain time_h;                     // by D_m
  std::optional<Uncertain> time_coating_h;  // by D_m*, when both mills have a coating
};

struct ScaleUp {
  Uncertain dose_Wh_per_g;                     // D_m of the reference
  std::optional<Uncertain> dose_coating_Wh_per_g;  // D_m* of the reference
  std::vector<Prediction> predictions;
};

// Reference mill with its measured time to the product (h ± error), targets to predict.
ScaleUp scale_up(const Mill& reference, const Uncertain& reference_time_h, const std::vector<Mill>& targets);

}  // namespace milltwin::scaleup
