// milltwin::scaleup dose models — which power of the twin makes the milling dose, and how
// well each predicts across mills (docs/scaleup.md "Dose models, cross-validated").
//
// A dose model says which power P of a mill delivers the dose and over which mass m it is
// spread: D = P t / m. The hypothesis is that the same product needs the same D in every
// mill. Leave-one-out checks it: each experiment's time is predicted from the dose fitted
// on the others (their geometric mean), never from its own time.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "milltwin/scaleup/scaleup.hpp"

namespace milltwin::scaleup {

enum class DoseModel {
  dissipated,  // P = E_d, everything the contacts dissipate; m = the powder
  screened,    // P = E_d less the events above the screening force (the jams); m = the powder
  coating,     // P = the screened power; m = the powder coated on the tools (D_m*)
  plastic,     // P = the plastic work per second of the elastic–plastic (Thornton) twin; m = the powder
  spectrum,    // P = the screened power of the events whose own energy is at least E_min (fitted); m = the powder
};
const char* dose_model_name(DoseModel m);
std::optional<DoseModel> parse_dose_model(const std::string& name);
const std::vector<DoseModel>& all_dose_models();

// How a planetary mill's power is read (docs/scaleup.md "Normalisation"): per_jar = one
// jar's power over one jar's powder (the physical dose); mill_over_jar = the whole mill's
// power (jars x one jar's) over one jar's powder.
enum class Normalisation { per_jar, mill_over_jar };
const char* normalisation_name(Normalisation n);
std::optional<Normalisation> parse_normalisation(const std::string& name);

// One experiment under one dose model. power_W has one entry per candidate threshold of
// the model (DoseModelInput::thresholds_J); models without a threshold have one.
struct DoseCase {
  std::string name;
  // The measurement behind the time: two twins of one measured run (the 400 rpm attritor
  // at constant speed and with the responsive impeller) share it, and leave-one-out leaves
  // them out together. Empty: the case's own.
  std::string measurement;
  std::vector<Uncertain> power_W;
  Uncertain mass_g;          // the powder's, or the coated mass's (coating)
  Uncertain measured_time_h;
};

struct DoseModelInput {
  DoseModel model = DoseModel::dissipated;
  std::vector<double> thresholds_J{0.0};  // the spectrum's candidate E_min (bin edges); one 0 for the others
  std::vector<DoseCase> cases;
};

struct LooCase {
  std::string name;
  Uncertain predicted_h;   // from the dose fitted on the other experiments
  Uncertain measured_h;
  Uncertain ratio;         // predicted / measured
  double threshold_J = 0;  // spectrum: the E_min fitted without this experiment
};

struct LooResult {
  DoseModel model = DoseModel::dissipated;
  // worst |predicted/measured - 1| and the RMS of ln(predicted/measured) over the
  // experiments, each with its standard deviation over Monte Carlo draws of the inputs
  // (powers, measured times, coated masses: independent, log-normal with their relative errors)
  Uncertain worst_error, rms_log_error;
  std::vector<LooCase> per_experiment;
  double threshold_J = 0;     // spectrum: E_min fitted on all experiments
  Uncertain dose_Wh_per_g;    // the dose fitted on all experiments (geometric mean)
};

// The dose the experiments other than `left_out` (-1: none) and those sharing its
// measurement agree on, at threshold index j:
// the geometric mean of P t / m. With several thresholds, the one whose doses spread least
// (in log) is chosen; an index whose power is not > 0 in every experiment (the left-out one
// included) is not a candidate. Returns the chosen index and the dose; nullopt when no
// candidate remains or fewer than one experiment is left.
struct DoseFit {
  std::size_t threshold = 0;
  double dose_Wh_per_g = 0;
  double log_spread = 0;  // the doses' std of ln D (0 for one)
};
std::optional<DoseFit> fit_dose(const DoseModelInput& in, int left_out);

// Leave-one-out over the cases (at least 2). mc_draws Monte Carlo draws (deterministic in
// seed) give the uncertainties; 0 gives none. Throws std::invalid_argument when a model has
// no admissible threshold or a case no positive power.
LooResult leave_one_out(const DoseModelInput& in, int mc_draws = 2000, std::uint64_t seed = 1);

}  // namespace milltwin::scaleup
