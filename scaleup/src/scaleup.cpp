#include "milltwin/scaleup/scaleup.hpp"

#include <cmath>
#include <numbers>
#include <stdexcept>

namespace milltwin::scaleup {

namespace {

// Product/quotient of independent values: relative uncertainties add in quadrature.
Uncertain product(double value, std::initializer_list<Uncertain> factors) {
  double rel2 = 0;
  for (const auto& f : factors) rel2 += f.relative() * f.relative();
  return {value, std::abs(value) * std::sqrt(rel2)};
}

void require_positive(const Uncertain& u, const char* what) {
  if (!(u.value > 0) || !(u.sigma >= 0) || !std::isfinite(u.value) || !std::isfinite(u.sigma))
    throw std::invalid_argument(std::string(what) + " must be > 0 with an uncertainty >= 0");
}

}  // namespace

Uncertain coated_mass_g(const Coating& c) {
  if (c.balls <= 0) throw std::invalid_argument("coating.balls must be > 0");
  if (!(c.ball_diameter_m > 0)) throw std::invalid_argument("coating.ball_diameter must be > 0");
  if (!(c.coated_vial_area_m2 >= 0)) throw std::invalid_argument("coating.coated_vial_area must be >= 0");
  // The vial's coat has the balls' thickness: per-ball mass per ball surface, times the area.
  const double ball_area_m2 = std::numbers::pi * c.ball_diameter_m * c.ball_diameter_m;
  const double factor = c.balls + c.coated_vial_area_m2 / ball_area_m2;
  return {c.per_ball_g.value * factor, c.per_ball_g.sigma * factor};
}

Uncertain milling_dose_Wh_per_g(const Uncertain& dissipation_W, const Uncertain& time_h, const Uncertain& mass_g) {
  require_positive(dissipation_W, "dissipation_W");
  require_positive(time_h, "time_h");
  require_positive(mass_g, "mass_g");
  return product(dissipation_W.value * time_h.value / mass_g.value, {dissipation_W, time_h, mass_g});
}

Uncertain milling_time_h(const Uncertain& dose_Wh_per_g, const Uncertain& mass_g, const Uncertain& dissipation_W) {
  require_positive(dose_Wh_per_g, "dose_Wh_per_g");
  require_positive(mass_g, "mass_g");
  require_positive(dissipation_W, "dissipation_W");
  return product(dose_Wh_per_g.value * mass_g.value / dissipation_W.value, {dose_Wh_per_g, mass_g, dissipation_W});
}

ScaleUp scale_up(const Mill& reference, const Uncertain& reference_time_h, const std::vector<Mill>& targets) {
  ScaleUp out;
  out.dose_Wh_per_g = milling_dose_Wh_per_g(reference.dissipation_W, reference_time_h, {reference.powder_mass_g, 0});
  if (reference.coating)
    out.dose_coating_Wh_per_g =
        milling_dose_Wh_per_g(reference.dissipation_W, reference_time_h, coated_mass_g(*reference.coating));
  for (const auto& t : targets) {
    Prediction p;
    p.target = t.name;
    p.time_h = milling_time_h(out.dose_Wh_per_g, {t.powder_mass_g, 0}, t.dissipation_W);
    if (out.dose_coating_Wh_per_g && t.coating)
      p.time_coating_h = milling_time_h(*out.dose_coating_Wh_per_g, coated_mass_g(*t.coating), t.dissipation_W);
    out.predictions.push_back(p);
  }
  return out;
}

}  // namespace milltwin::scaleup
