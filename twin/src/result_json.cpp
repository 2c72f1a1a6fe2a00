#include "milltwin/twin/result_json.hpp"

#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <exception>
#include <stdexcept>
#include <vector>

#include "milltwin/contact/contact_keys.hpp"

namespace milltwin::twin {

namespace {

using json = nlohmann::ordered_json;

json number(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }
double num(const nlohmann::json& j) { return j.is_null() ? std::nan("") : j.get<double>(); }
MeanStd mean_std_of(const nlohmann::json& j) { return {num(j.at("mean")), num(j.at("std"))}; }

json mean_std_json(const MeanStd& m) { return {{"mean", number(m.mean)}, {"std", number(m.std)}}; }

// The events by their own dissipated energy: the bins' edges, counts, the energy of all
// events and of the kept (the screening's) per bin.
json energy_spectrum_json(const Histograms& h) {
  return {{"edges_J", h.energy_edges_J},
          {"counts", h.energy_counts},
          {"dissipated_J", h.energy_dissipated_J},
          {"kept_J", h.energy_kept_J}};
}

// The spectrum back.
void energy_spectrum_of(const nlohmann::json& j, Histograms& h) {
  h.energy_edges_J = j.at("edges_J").get<std::vector<double>>();
  h.energy_counts = j.at("counts").get<std::vector<std::int64_t>>();
  h.energy_dissipated_J = j.at("dissipated_J").get<std::vector<double>>();
  h.energy_kept_J = j.at("kept_J").get<std::vector<double>>();
  const std::size_t n = h.energy_counts.size();
  if (h.energy_dissipated_J.size() != n || h.energy_kept_J.size() != n || (n > 0 && h.energy_edges_J.size() != n + 1))
    throw std::invalid_argument("events.energy_spectrum: its arrays differ in length");
}

}  // namespace

double balance_relative(const RunResult& r) {
  const double d = r.dissipated_J + r.damper_dissipated_J + r.drag_dissipated_J;
  return d > 0 ? r.balance_residual_J / d : 0.0;
}

json contact_json(const ContactRecord& c) {
  return {{"coating", c.coating},
          {"ball_ball", contact::pair_json(c.ball_ball, c.rolling_model)},
          {"ball_wall", contact::pair_json(c.ball_wall, c.rolling_model)}};
}

json result_json(const RunResult& r) {
  json w = json::array();
  for (const auto& x : r.windows)
    w.push_back({{"t0_s", x.t0_s},
                 {"t1_s", x.t1_s},
                 {"dissipated_W", number(x.dissipated_W)},
                 {"plastic_W", number(x.plastic_W)},
                 {"screened_W", number(x.screened_W)},
                 {"drive_power_W", number(x.drive_power_W)},
                 {"motor_power_W", number(x.motor_power_W)},
                 {"damper_W", number(x.damper_W)}});
  const double g = r.powder_mass_g > 0 ? r.powder_mass_g : 0.0;
  json out = {{"config", r.config},
          {"source", r.source},
          {"contact", contact_json(r.contact)},
          {"kind", mill_kind_name(r.kind)},
          {"balls", r.balls},
          {"ball_load_kg", r.ball_load_kg},
          {"length_scale", r.length_scale},
          {"powder_mass_g", r.powder_mass_g},
          {"settled_reused", r.settled_reused},
          {"settle_time_s", r.settle_time_s},
          {"sim_time_s", r.sim_time_s},
          {"wall_s", r.wall_s},
          {"steps", r.steps},
          {"windows", w},
          {"dissipated_W", mean_std_json(r.dissipated_W)},
          {"screened_W", mean_std_json(r.screened_W)},
          {"plastic_W", mean_std_json(r.plastic_W)},
          {"drive_power_W", mean_std_json(r.drive_power_W)},
          {"motor_power_W", mean_std_json(r.motor_power_W)},
          {"damper_W", mean_std_json(r.damper_W)},
          {"screening_sensitivity",
           {{"half_threshold_W", number(r.screening_half_threshold_W)},
            {"double_threshold_W", number(r.screening_double_threshold_W)}}},
          {"dissipated_W_per_g", g > 0 ? number(r.dissipated_W.mean / g) : json(nullptr)},
          {"screened_W_per_g", g > 0 ? number(r.screened_W.mean / g) : json(nullptr)},
          {"dissipated_1ms_std_W", number(r.dissipated_1ms_std_W)},
          {"impeller",
           {{"rpm_mean", number(r.rpm_mean)},
            {"rpm_std", number(r.rpm_std)},
            {"rpm_min", number(r.rpm_min)},
            {"rpm_max", number(r.rpm_max)},
            {"torque_mean_Nm", number(r.torque_mean_Nm)},
            {"torque_std_Nm", number(r.torque_std_Nm)},
            {"torque_min_Nm", number(r.torque_min_Nm)},
            {"torque_max_Nm", number(r.torque_max_Nm)}}},
          {"energy",
           {{"work_in_J", number(r.work_in_J)},
            {"kinetic_change_J", number(r.kinetic_change_J)},
            {"potential_change_J", number(r.potential_change_J)},
            {"elastic_change_J", number(r.elastic_change_J)},
            {"dissipated_J", number(r.dissipated_J)},
            {"plastic_J", number(r.plastic_J)},
            {"motor_work_J", number(r.motor_work_J)},
            {"work_on_balls_J", number(r.work_on_balls_J)},
            {"body_kinetic_change_J", number(r.body_kinetic_change_J)},
            {"lateral_elastic_change_J", number(r.lateral_elastic_change_J)},
            {"damper_dissipated_J", number(r.damper_dissipated_J)},
            {"drag_dissipated_J", number(r.drag_dissipated_J)},
            {"balance_residual_J", number(r.balance_residual_J)},
            {"balance_relative", number(balance_relative(r))}}},
          {"events",
           {{"count", r.events},
            {"above_threshold", r.events_above_threshold},
            {"dissipated_above_threshold_fraction", number(r.dissipated_above_threshold_fraction)},
            {"energy_spectrum", energy_spectrum_json(r.histograms)}}},
          {"state_hash", [&] {
             char b[32];
             std::snprintf(b, sizeof b, "%016" PRIx64, r.state_hash);
             return std::string(b);
           }()},
          {"files", r.files}};
  if (r.kind != MillKind::attritor) out.erase("impeller");  // the closed vials have no impeller
  if (r.kind == MillKind::planetary)  // one jar's figures above; the mill's beside them (planetary.jars)
    out["planetary"] = {{"jars", r.jars},
                        {"mill_dissipated_W", number(r.jars * r.dissipated_W.mean)},
                        {"mill_powder_mass_g", r.jars * r.powder_mass_g}};
  return out;
}


Result<RunResult> run_result_from_json(const std::string& text) {
  try {
    const nlohmann::json j = nlohmann::json::parse(text);
    RunResult r;
    r.config = j.at("config").get<std::string>();
    r.source = j.at("source").get<std::string>();
    const auto kind = parse_mill_kind(j.at("kind").get<std::string>());
    if (!kind) throw std::invalid_argument("kind \"" + j.at("kind").get<std::string>() + "\" is not a mill kind");
    r.kind = *kind;
    r.balls = j.at("balls").get<int>();
    r.ball_load_kg = num(j.at("ball_load_kg"));
    r.length_scale = num(j.at("length_scale"));
    r.powder_mass_g = num(j.at("powder_mass_g"));
    r.settled_reused = j.at("settled_reused").get<bool>();
    r.settle_time_s = num(j.at("settle_time_s"));
    r.sim_time_s = num(j.at("sim_time_s"));
    r.wall_s = num(j.at("wall_s"));
    r.steps = j.at("steps").get<std::int64_t>();
    for (const auto& w : j.at("windows")) {
      Window x;
      x.t0_s = num(w.at("t0_s"));
      x.t1_s = num(w.at("t1_s"));
      x.dissipated_W = num(w.at("dissipated_W"));
      x.screened_W = num(w.at("screened_W"));
      x.drive_power_W = num(w.at("drive_power_W"));
      x.motor_power_W = num(w.at("motor_power_W"));
      x.damper_W = w.contains("damper_W") ? num(w.at("damper_W")) : 0.0;
      x.plastic_W = w.contains("plastic_W") ? num(w.at("plastic_W")) : 0.0;
      r.windows.push_back(x);
    }
    if (j.contains("contact")) {
      const auto& c = j.at("contact");
      r.contact.coating = c.at("coating").get<std::string>();
      r.contact.ball_ball = contact::pair_from_json(c.at("ball_ball"));
      r.contact.ball_wall = contact::pair_from_json(c.at("ball_wall"));
      // the file's default rolling model: what a pair without its own ran (both pairs record theirs)
      r.contact.rolling_model = r.contact.ball_ball.rolling_model.value_or(dem::RollingModel::own);
    }
    if (j.contains("plastic_W")) r.plastic_W = mean_std_of(j.at("plastic_W"));
    r.dissipated_W = mean_std_of(j.at("dissipated_W"));
    r.screened_W = mean_std_of(j.at("screened_W"));
    r.drive_power_W = mean_std_of(j.at("drive_power_W"));
    r.motor_power_W = mean_std_of(j.at("motor_power_W"));
    if (j.contains("damper_W")) r.damper_W = mean_std_of(j.at("damper_W"));
    r.screening_half_threshold_W = num(j.at("screening_sensitivity").at("half_threshold_W"));
    r.screening_double_threshold_W = num(j.at("screening_sensitivity").at("double_threshold_W"));
    r.dissipated_1ms_std_W = num(j.at("dissipated_1ms_std_W"));
    if (j.contains("impeller")) {
      const auto& i = j.at("impeller");
      r.rpm_mean = num(i.at("rpm_mean"));
      r.rpm_std = num(i.at("rpm_std"));
      r.rpm_min = num(i.at("rpm_min"));
      r.rpm_max = num(i.at("rpm_max"));
      r.torque_mean_Nm = num(i.at("torque_mean_Nm"));
      r.torque_std_Nm = num(i.at("torque_std_Nm"));
      r.torque_min_Nm = num(i.at("torque_min_Nm"));
      r.torque_max_Nm = num(i.at("torque_max_Nm"));
    }
    const auto& e = j.at("energy");
    r.work_in_J = num(e.at("work_in_J"));
    r.kinetic_change_J = num(e.at("kinetic_change_J"));
    r.potential_change_J = num(e.at("potential_change_J"));
    r.elastic_change_J = num(e.at("elastic_change_J"));
    r.dissipated_J = num(e.at("dissipated_J"));
    if (e.contains("plastic_J")) r.plastic_J = num(e.at("plastic_J"));
    r.motor_work_J = num(e.at("motor_work_J"));
    r.work_on_balls_J = num(e.at("work_on_balls_J"));
    r.body_kinetic_change_J = num(e.at("body_kinetic_change_J"));
    r.lateral_elastic_change_J = num(e.at("lateral_elastic_change_J"));
    r.damper_dissipated_J = num(e.at("damper_dissipated_J"));
    r.drag_dissipated_J = num(e.at("drag_dissipated_J"));
    r.balance_residual_J = num(e.at("balance_residual_J"));
    r.events = j.at("events").at("count").get<std::int64_t>();
    r.events_above_threshold = j.at("events").at("above_threshold").get<std::int64_t>();
    r.dissipated_above_threshold_fraction = num(j.at("events").at("dissipated_above_threshold_fraction"));
    if (j.at("events").contains("energy_spectrum")) energy_spectrum_of(j.at("events").at("energy_spectrum"), r.histograms);
    r.state_hash = std::stoull(j.at("state_hash").get<std::string>(), nullptr, 16);
    r.files = j.at("files").get<std::vector<std::string>>();
    if (j.contains("planetary")) r.jars = j.at("planetary").at("jars").get<int>();
    return r;
  } catch (const std::exception& ex) {
    return dem::Error{std::string("not a dem run result: ") + ex.what()};
  }
}


}  // namespace milltwin::twin
