// milltwin::scaleup — milling dose and predicted milling times across mills
// (docs/science.md §2). Values carry a standard uncertainty; errors are propagated
// to first order assuming independent inputs (docs/scaleup.md):
//   D = E t / m          (D/D)^2 = (sE/E)^2 + (st/t)^2 + (sm/m)^2
//   t = D m / E          (st/t)^2 = (sD/D)^2 + (sm/m)^2 + (sE/E)^2
#pragma once

#include <cstddef>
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

// One step of a recipe (docs/scaleup.md "Recipes in steps"): the powder milled in one
// mill, under its conditions, for a time. A recipe's dose is the sum of its steps'.
struct Step {
  std::string name;
  Uncertain dissipation_W;          // E_d of that mill under those conditions
  std::optional<Uncertain> time_h;  // unset only in a target's last step: the time predicted
};

// One mill configuration as the scale-up sees it.
struct Mill {
  std::string name;
  Uncertain dissipation_W;      // E_d: mean ± std over the twin's windows (a recipe: its last step's)
  double powder_mass_g = 0;
  std::optional<Coating> coating;  // for the coating variant D_m*
  // A recipe in steps (empty: the whole time in this one mill). In a reference every step
  // has its time; in a target the last step's time is predicted.
  std::vector<Step> steps{};
};

// D_m = E_d t / m_p, in W·h/g (t in hours).
Uncertain milling_dose_Wh_per_g(const Uncertain& dissipation_W, const Uncertain& time_h, const Uncertain& mass_g);
// t = D m / E_d, in hours.
Uncertain milling_time_h(const Uncertain& dose_Wh_per_g, const Uncertain& mass_g, const Uncertain& dissipation_W);

// The dose a recipe with every step timed delivers: D = sum_i E_i t_i / m, and each
// step's share E_i t_i / sum_j E_j t_j of it. The steps' inputs are independent:
// sigma(E_i t_i) by the product rule, the sum's in quadrature, then the mass's.
struct RecipeDose {
  Uncertain dose_Wh_per_g;
  std::vector<double> share;  // per step, summing to 1
  std::size_t dominant = 0;   // the step with the largest share
};
RecipeDose recipe_dose(const std::vector<Step>& steps, const Uncertain& mass_g);

// The time of a recipe's last step that brings the powder to dose D:
//   t_n = (D m - sum_{i<n} E_i t_i) / E_n,   total = sum_{i<n} t_i + t_n,
// each with its first-order uncertainty (partial derivatives, independent inputs; the
// total's counts that a longer earlier step shortens the last). Throws
// std::invalid_argument when the earlier steps alone reach the dose (t_n <= 0).
struct RecipeTime {
  Uncertain last_step_time_h, total_time_h;
  std::vector<double> share;  // per step, of D m (the last step's included)
  std::size_t dominant = 0;
};
RecipeTime recipe_last_step_time(const Uncertain& dose_Wh_per_g, const Uncertain& mass_g,
                                 const std::vector<Step>& steps);

struct Prediction {
  std::string target;
  Uncertain time_h;                     // by D_m (a recipe: its last step's time, in its mill)
  std::optional<Uncertain> time_coating_h;  // by D_m*, when both mills have a coating
  std::optional<RecipeTime> recipe{};   // a target in steps: its total time and the steps' shares
};

struct ScaleUp {
  Uncertain dose_Wh_per_g;                     // D_m of the reference
  std::optional<Uncertain> dose_coating_Wh_per_g;  // D_m* of the reference
  std::vector<Prediction> predictions;
  std::optional<RecipeDose> reference_recipe{};  // a reference in steps: the steps' shares of its dose
};

// Reference mill with its measured time to the product (h ± error), targets to predict.
// A reference in steps takes its dose from the steps (reference_time_h is their total);
// the coating variant is for one-mill experiments only (a recipe has none).
ScaleUp scale_up(const Mill& reference, const Uncertain& reference_time_h, const std::vector<Mill>& targets);

}  // namespace milltwin::scaleup
