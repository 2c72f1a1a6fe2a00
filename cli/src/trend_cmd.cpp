// milltwin trend: a batch's indicators against milling time, with their trends.
#include <cmath>
#include <filesystem>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "milltwin/pipeline/figures.hpp"
#include "milltwin/signal/signal.hpp"
#include "milltwin/store/store.hpp"

namespace milltwin::cli {

using json = nlohmann::ordered_json;

namespace {

struct Indicator {
  const char* name;     // e.g. "power_W.mean"
  const char* channel;  // channel row in the store
  bool std_dev;         // the standard deviation instead of the mean
  bool sign_reads_refinement;   // its trend's sign means refinement or not (docs/science.md §6)
};
// Power, torque and the variation of speed are the indicators whose trend reads as
// refinement (docs/science.md §6); mean speed is shown but its drift is not read as refinement.
constexpr Indicator kIndicators[] = {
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
  const std::string what = ch == "power_W" ? "power, W" : ch == "torque_Nm" ? "torque, N·m" : "speed, rpm";
  return (ind.std_dev ? "std of " : "mean ") + what;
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
    std::vector<const store::StoredBurst*> timed;
    for (const auto& b : bursts)
      if (b.milling_time_h) timed.push_back(&b);

    json out;
    out["batch"] = name;
    out["mill"] = info->mill ? json(*info->mill) : json(nullptr);
    out["material"] = info->material ? json(*info->material) : json(nullptr);
    out["powder_vs_media"] = info->powder_vs_media ? json(*info->powder_vs_media) : json(nullptr);
    out["bursts_total"] = bursts.size();
    out["bursts_with_milling_time"] = timed.size();
    json rows = json::array();
    for (const auto* b : timed) {
      json r{{"burst_id", b->burst_id}, {"file", b->source_file}, {"milling_time_h", *b->milling_time_h}};
      for (const auto& ind : kIndicators) {
        const auto v = value_of(*b, ind);
        r[ind.name] = v ? json(*v) : json(nullptr);
      }
      rows.push_back(r);
    }
    out["bursts"] = rows;
    json trends;
    std::vector<pipeline::TrendSeries> pictured;
    for (const auto& ind : kIndicators) {
      std::vector<double> t, v;
      for (const auto* b : timed)
        if (const auto x = value_of(*b, ind)) {
          t.push_back(*b->milling_time_h);
          v.push_back(*x);
        }
      const auto tr = signal::fit_trend(t, v, args.settings.signal.trend_alpha);
      trends[ind.name] = {{"n", tr.n},
                          {"slope_per_h", tr.slope_per_h},
                          {"slope_stderr", tr.slope_stderr},
                          {"p_value", tr.p_value},
                          {"detectable", tr.detectable},
                          {"verdict", verdict(tr, ind, info->powder_vs_media)}};
      pictured.push_back({ind.name, label_of(ind), t, v, tr, verdict(tr, ind, info->powder_vs_media)});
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
    for (const auto& ind : kIndicators) std::printf(" %15s", ind.name);
    std::printf("  file\n");
    for (const auto& r : rows) {
      std::printf("%8.3f", r["milling_time_h"].get<double>());
      for (const auto& ind : kIndicators) {
        if (r[ind.name].is_null()) std::printf(" %15s", "-");
        else std::printf(" %15.4f", r[ind.name].get<double>());
      }
      std::printf("  %s\n", r["file"].get<std::string>().c_str());
    }
    std::printf("\n%-16s %12s %12s %9s  %s\n", "indicator", "slope/h", "stderr", "p", "verdict");
    for (const auto& ind : kIndicators) {
      const auto& tr = trends[ind.name];
      std::printf("%-16s %+12.4g %12.4g %9.3g  %s\n", ind.name, tr["slope_per_h"].get<double>(),
                  tr["slope_stderr"].get<double>(), tr["p_value"].get<double>(), tr["verdict"].get<std::string>().c_str());
    }
    if (timed.size() < 3) std::printf("\n(fewer than 3 bursts with a milling time: no trend can be detected)\n");
    return kExitOk;
  } catch (const store::StoreError& e) {
    std::fprintf(stderr, "milltwin trend: %s\n", e.what());
    return kExitUsage;
  }
}

}  // namespace milltwin::cli
