// milltwin trend: a batch's indicators against milling time, with their trends.
#include <cmath>
#include <filesystem>
#include <cstdio>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "milltwin/pipeline/figures.hpp"
#include "milltwin/signal/signal.hpp"
#include "milltwin/store/store.hpp"

namespace milltwin::cli {

using json = nlohmann::ordered_json;

namespace {

struct Indicator {
  std::string name;     // e.g. "power_W.mean"
  std::string channel;  // channel row in the store
  bool std_dev;         // the standard deviation instead of the mean
  bool sign_reads_refinement;   // its trend's sign means refinement or not (docs/science.md §6)
  std::string unit = "";        // a named channel's
};
// Power, torque and the variation of speed are the indicators whose trend reads as
// refinement (docs/science.md §6); mean speed is shown but its drift is not read as refinement.
const Indicator kIndicators[] = {
    {"power_W.mean", "power_W", false, true},     {"power_W.std", "power_W", true, true},
    {"torque_Nm.mean", "torque_Nm", false, true}, {"torque_Nm.std", "torque_Nm", true, true},
    {"rpm.mean", "rpm", false, false},            {"rpm.std", "rpm", true, true},
};

std::optional<double> value_of(const store::StoredBurst& b, const Indicator& ind) {
  for (const auto& c : b.channels)
    if (c.channel == ind.channel) return ind.std_dev ? c.std : c.mean;
  return std::nullopt;
}

std::string verdict(const signal::Trend& t, const Indicator& ind, const std::optional<std::string>& powder_vs_media) {
  if (!t.detectable) return "no trend detectable";
  if (!ind.sign_reads_refinement) return t.slope_per_h > 0 ? "rising" : "falling";
  if (!powder_vs_media) return std::string(t.slope_per_h > 0 ? "rising" : "falling") + " (set batch.powder_vs_media to interpret)";
  return signal::interpret_trend(t, *powder_vs_media == "harder" ? signal::PowderVsMedia::harder : signal::PowderVsMedia::softer);
}

// The axis label of an indicator, with its unit.
std::string label_of(const Indicator& ind) {
  const std::string ch = ind.channel;
  const std::string what = !ind.unit.empty() ? ch + ", " + ind.unit
                           : ch == "power_W"   ? "power, W"
                           : ch == "torque_Nm" ? "torque, N·m"
                                               : "speed, rpm";
  return (ind.std_dev ? "std of " : "mean ") + what;
}

// The three channels' indicators, then <name>.mean and <name>.std of every named channel
// (vial_temperature_C, ...) stored with the batch's bursts: trends like any indicator,
// whose sign is not read as refinement (docs/science.md §6 speaks of the drive's).
std::vector<Indicator> indicators_of(const std::vector<store::StoredBurst>& bursts) {
  std::vector<Indicator> out(std::begin(kIndicators), std::end(kIndicators));
  std::map<std::string, std::string> named;
  for (const auto& b : bursts)
    for (const auto& c : b.channels)
      if (!store::is_drive_channel(c.channel)) named.emplace(c.channel, c.unit);
  for (const auto& [channel, unit] : named) {
    out.push_back({channel + ".mean", channel, false, false, unit});
    out.push_back({channel + ".std", channel, true, false, unit});
  }
  return out;
}

}  // namespace

int run_trend(const TrendArgs& args) {
  const std::string& name = args.settings.batch.name;
  try {
    if (!std::filesystem::exists(args.settings.store.db)) {
      std::fprintf(stderr, "milltwin trend: %s: no such database (run milltwin replay first)\n", args.settings.store.db.c_str());
      return kExitUsage;
    }
    store::Store db(args.settings.store.db);
    const auto info = db.batch(name);
    if (!info) {
      std::fprintf(stderr, "milltwin trend: %s: no batch named '%s'\n", args.settings.store.db.c_str(), name.c_str());
      return kExitUsage;
    }
    const auto bursts = db.batch_bursts(name);
    const std::vector<Indicator> indicators = indicators_of(bursts);
    std::vector<const store::StoredBurst*> timed;
    // Bursts closer in milling time than the earlier one lasts share samples (or, for
    // recorded files, measure the same moment twice): the later one is left out of
    // the fits, and said so.
    json overlapping = json::array();
    for (const auto& b : bursts) {
      if (!b.milling_time_h) continue;
      if (!timed.empty()) {
        const auto* prev = timed.back();
        if ((*b.milling_time_h - *prev->milling_time_h) * 3600.0 < prev->duration_s) {
          overlapping.push_back({{"burst_id", b.burst_id}, {"overlaps_burst_id", prev->burst_id},
                                 {"milling_time_h", *b.milling_time_h}});
          continue;
        }
      }
      timed.push_back(&b);
    }
    const double span_h = timed.size() >= 2 ? *timed.back()->milling_time_h - *timed.front()->milling_time_h : 0.0;
    const bool too_close = timed.size() >= 2 && span_h < args.min_span_h;

    json out;
    out["batch"] = name;
    out["mill"] = info->mill ? json(*info->mill) : json(nullptr);
    out["material"] = info->material ? json(*info->material) : json(nullptr);
    out["powder_vs_media"] = info->powder_vs_media ? json(*info->powder_vs_media) : json(nullptr);
    out["bursts_total"] = bursts.size();
    out["bursts_with_milling_time"] = timed.size() + overlapping.size();
    out["bursts_overlapping"] = overlapping;  // left out of the trends
    out["milling_time_span_h"] = span_h;
    out["too_close_for_a_trend"] = too_close;
    json rows = json::array();
    for (const auto* b : timed) {
      json r{{"burst_id", b->burst_id}, {"file", b->source_file}, {"milling_time_h", *b->milling_time_h}};
      for (const auto& ind : indicators) {
        const auto v = value_of(*b, ind);
        r[ind.name] = v ? json(*v) : json(nullptr);
      }
      rows.push_back(r);
    }
    out["bursts"] = rows;
    json trends;
    std::vector<pipeline::TrendSeries> pictured;
    for (const auto& ind : indicators) {
      std::vector<double> t, v;
      for (const auto* b : timed)
        if (const auto x = value_of(*b, ind)) {
          t.push_back(*b->milling_time_h);
          v.push_back(*x);
        }
      auto tr = signal::fit_trend(t, v, args.settings.signal.trend_alpha);
      if (too_close) tr.detectable = false;
      const std::string verdict_text = too_close ? std::string("no trend: the bursts span too little milling time")
                                                 : verdict(tr, ind, info->powder_vs_media);
      trends[ind.name] = {{"n", tr.n},
                          {"slope_per_h", tr.slope_per_h},
                          {"slope_stderr", tr.slope_stderr},
                          {"p_value", tr.p_value},
                          {"detectable", tr.detectable},
                          {"verdict", verdict_text}};
      pictured.push_back({ind.name, label_of(ind), t, v, tr, verdict_text});
    }
    if (!args.plot_file.empty()) {
      const auto fig = pipeline::trend_figure(name, pictured, args.settings.signal.trend_alpha);
      if (auto e = plot::write_svg(fig, args.plot_file); !e.empty()) {
        std::fprintf(stderr, "milltwin trend: --plot %s\n", e.c_str());
        return kExitUsage;
      }
      std::fprintf(stderr, "milltwin trend: wrote %s\n", args.plot_file.c_str());
    }
    out["trends"] = trends;

    if (args.json) {
      std::cout << out.dump(2) << '\n';
      return kExitOk;
    }
    std::printf("batch '%s'", name.c_str());
    if (info->material) std::printf(", %s", info->material->c_str());
    if (info->mill) std::printf(", %s", info->mill->c_str());
    if (info->powder_vs_media) std::printf(", powder %s than the media", info->powder_vs_media->c_str());
    std::printf(": %zu bursts, %zu with a milling time\n\n", bursts.size(), timed.size());
    std::printf("%8s", "time_h");
    for (const auto& ind : indicators) std::printf(" %15s", ind.name.c_str());
    std::printf("  file\n");
    for (const auto& r : rows) {
      std::printf("%8.3f", r["milling_time_h"].get<double>());
      for (const auto& ind : indicators) {
        if (r[ind.name].is_null()) std::printf(" %15s", "-");
        else std::printf(" %15.4f", r[ind.name].get<double>());
      }
      std::printf("  %s\n", r["file"].get<std::string>().c_str());
    }
    std::printf("\n%-16s %12s %12s %9s  %s\n", "indicator", "slope/h", "stderr", "p", "verdict");
    for (const auto& ind : indicators) {
      const auto& tr = trends[ind.name];
      std::printf("%-16s %+12.4g %12.4g %9.3g  %s\n", ind.name.c_str(), tr["slope_per_h"].get<double>(),
                  tr["slope_stderr"].get<double>(), tr["p_value"].get<double>(), tr["verdict"].get<std::string>().c_str());
    }
    if (timed.size() < 3) std::printf("\n(fewer than 3 bursts with a milling time: no trend can be detected)\n");
    for (const auto& o : overlapping)
      std::printf("\nburst %lld overlaps burst %lld (closer in milling time than the burst lasts): left out of the trends",
                  static_cast<long long>(o["burst_id"].get<std::int64_t>()),
                  static_cast<long long>(o["overlaps_burst_id"].get<std::int64_t>()));
    if (!overlapping.empty()) std::printf("\n");
    if (too_close)
      std::printf("\nthe bursts span %.4g h of milling, less than --min-span-h %.4g h: too close to carry a trend\n",
                  span_h, args.min_span_h);
    return kExitOk;
  } catch (const store::StoreError& e) {
    std::fprintf(stderr, "milltwin trend: %s\n", e.what());
    return kExitUsage;
  }
}

}  // namespace milltwin::cli
