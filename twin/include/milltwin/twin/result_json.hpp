// milltwin::twin — the one writer and the one reader of a twin run's JSON (`dem run --json`,
// docs/twins.md): the CLI prints it, the run queue's jobs hand it back, `dem compare` embeds it.
#pragma once

#include <nlohmann/json.hpp>

#include <string>

#include "milltwin/twin/twin.hpp"

namespace milltwin::twin {

// The motor-side balance's residual relative to everything dissipated (contacts, damper, drag).
double balance_relative(const RunResult& r);

// The contact models and coefficients a run ran with: the `contact` object of dem run's and
// dem compare's --json and of the daemon's twin rows (twin_comparisons.contact, /api/latest's
// twin): {coating, ball_ball, ball_wall}, each pair as contact::pair_json writes it.
nlohmann::ordered_json contact_json(const ContactRecord& c);

// The run as JSON (docs/twins.md lists the fields).
nlohmann::ordered_json result_json(const RunResult& r);

// The run back from result_json's text: every field result_json writes that RunResult
// holds (the histograms, series and bodies are not in the JSON); "not a dem run result:
// WHY" otherwise.
Result<RunResult> run_result_from_json(const std::string& text);

}  // namespace milltwin::twin
