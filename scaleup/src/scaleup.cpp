#include "milltwin/scaleup/scaleup.hpp"

#include <cmath>
#include <cstdio>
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

namespace {

std::size_t largest(const std::vector<double>& v) {
  std::size_t k = 0;
  for (std::size_t i = 1; i < v.size(); ++i)
    if (v[i] > v[k]) k = i;
  return k;
}

std::string step_name(const std::vector<Step>& steps, std::size_t i) {
  return "step " + std::to_string(i + 1) + (steps[i].name.empty() ? "" : " (" + steps[i].name + ")");
}

}  // namespace

RecipeDose recipe_dose(const std::vector<Step>& steps, const Uncertain& mass_g) {
  if (steps.empty()) throw std::invalid_argument("a recipe needs at least one step");
  require_positive(mass_g, "mass_g");
  RecipeDose out;
  double energy_Wh = 0, var = 0;
  std::vector<double> e;
  for (std::size_t i = 0; i < steps.size(); ++i) {
    const std::string what = step_name(steps, i);
    require_positive(steps[i].dissipation_W, (what + " dissipation_W").c_str());
    if (!steps[i].time_h) throw std::invalid_argument(what + " has no time_h (a reference's steps all need one)");
    require_positive(*steps[i].time_h, (what + " time_h").c_str());
    const Uncertain ei = product(steps[i].dissipation_W.value * steps[i].time_h->value,
                                 {steps[i].dissipation_W, *steps[i].time_h});
    e.push_back(ei.value);
    energy_Wh += ei.value;
    var += ei.sigma * ei.sigma;
  }
  const Uncertain energy{energy_Wh, std::sqrt(var)};
  out.dose_Wh_per_g = product(energy_Wh / mass_g.value, {energy, mass_g});
  for (double x : e) out.share.push_back(x / energy_Wh);
  out.dominant = largest(out.share);
  return out;
}

RecipeTime recipe_last_step_time(const Uncertain& dose, const Uncertain& mass_g, const std::vector<Step>& steps) {
  if (steps.empty()) throw std::invalid_argument("a recipe needs at least one step");
  require_positive(dose, "dose_Wh_per_g");
  require_positive(mass_g, "mass_g");
  const std::size_t n = steps.size() - 1;
  const Step& last = steps[n];
  require_positive(last.dissipation_W, (step_name(steps, n) + " dissipation_W").c_str());
  const double En = last.dissipation_W.value;
  const double target_Wh = dose.value * mass_g.value;
  double earlier_Wh = 0, earlier_h = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const std::string what = step_name(steps, i);
    require_positive(steps[i].dissipation_W, (what + " dissipation_W").c_str());
    if (!steps[i].time_h) throw std::invalid_argument(what + " has no time_h (only the last step's is predicted)");
    require_positive(*steps[i].time_h, (what + " time_h").c_str());
    earlier_Wh += steps[i].dissipation_W.value * steps[i].time_h->value;
    earlier_h += steps[i].time_h->value;
  }
  const double left_Wh = target_Wh - earlier_Wh;
  if (!(left_Wh > 0)) {
    char msg[200];
    std::snprintf(msg, sizeof msg, "the steps before the last deliver %.4g W·h/g, the dose %.4g W·h/g already: no time "
                  "is left for the last step's mill", earlier_Wh / mass_g.value, dose.value);
    throw std::invalid_argument(msg);
  }
  // First order in every input: d t_n / d t_i = -E_i / E_n, d t_n / d E_i = -t_i / E_n,
  // d t_n / d D = m / E_n, d t_n / d m = D / E_n, d t_n / d E_n = -t_n / E_n; the total
  // adds 1 to d / d t_i.
  const double tn = left_Wh / En;
  double var_n = 0, var_total = 0;
  auto add = [&](double d_last, double d_total, double sigma) {
    var_n += d_last * d_last * sigma * sigma;
    var_total += d_total * d_total * sigma * sigma;
  };
  for (std::size_t i = 0; i < n; ++i) {
    const double Ei = steps[i].dissipation_W.value, ti = steps[i].time_h->value;
    add(-Ei / En, 1 - Ei / En, steps[i].time_h->sigma);
    add(-ti / En, -ti / En, steps[i].dissipation_W.sigma);
  }
  add(mass_g.value / En, mass_g.value / En, dose.sigma);
  add(dose.value / En, dose.value / En, mass_g.sigma);
  add(-tn / En, -tn / En, last.dissipation_W.sigma);
  RecipeTime out;
  out.last_step_time_h = {tn, std::sqrt(var_n)};
  out.total_time_h = {earlier_h + tn, std::sqrt(var_total)};
  for (std::size_t i = 0; i < n; ++i)
    out.share.push_back(steps[i].dissipation_W.value * steps[i].time_h->value / target_Wh);
  out.share.push_back(left_Wh / target_Wh);
  out.dominant = largest(out.share);
  return out;
}

ScaleUp scale_up(const Mill& reference, const Uncertain& reference_time_h, const std::vector<Mill>& targets) {
  ScaleUp out;
  if (!reference.steps.empty()) {
    out.reference_recipe = recipe_dose(reference.steps, {reference.powder_mass_g, 0});
    out.dose_Wh_per_g = out.reference_recipe->dose_Wh_per_g;
  } else {
    out.dose_Wh_per_g = milling_dose_Wh_per_g(reference.dissipation_W, reference_time_h, {reference.powder_mass_g, 0});
  }
  if (reference.coating && reference.steps.empty())
    out.dose_coating_Wh_per_g =
        milling_dose_Wh_per_g(reference.dissipation_W, reference_time_h, coated_mass_g(*reference.coating));
  for (const auto& t : targets) {
    Prediction p;
    p.target = t.name;
    if (!t.steps.empty()) {
      try {
        p.recipe = recipe_last_step_time(out.dose_Wh_per_g, {t.powder_mass_g, 0}, t.steps);
      } catch (const std::invalid_argument& e) {
        throw std::invalid_argument(t.name + ": " + e.what());
      }
      p.time_h = p.recipe->last_step_time_h;
      out.predictions.push_back(p);
      continue;
    }
    p.time_h = milling_time_h(out.dose_Wh_per_g, {t.powder_mass_g, 0}, t.dissipation_W);
    if (out.dose_coating_Wh_per_g && t.coating)
      p.time_coating_h = milling_time_h(*out.dose_coating_Wh_per_g, coated_mass_g(*t.coating), t.dissipation_W);
    out.predictions.push_back(p);
  }
  return out;
}

}  // namespace milltwin::scaleup
