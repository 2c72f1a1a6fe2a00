// milltwin replay: CSV bursts -> indicators -> SQLite, and a report per burst.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>
#include <new>
#include <stdexcept>
#include <nlohmann/json.hpp>
#include <regex>
#include <set>

#include "commands.hpp"
#include "milling_time.hpp"
#include "share.hpp"
#include "milltwin/pipeline/analyse.hpp"
#include "milltwin/pipeline/figures.hpp"
#include "term.hpp"

namespace milltwin::cli {

namespace fs = std::filesystem;
using json = nlohmann::ordered_json;

namespace {

struct Input {
  std::string file;
  store::BatchInfo batch;
};

// The batch of a folder's bursts: named after the folder, described by its batch.toml
// (mill, material, powder_vs_media) when it has one; a bad one is an error naming its
// file, line and key.
Result<store::BatchInfo> folder_batch(const fs::path& d, const pipeline::Settings& settings) {
  store::BatchInfo batch = settings.batch;
  if (fs::exists(d / "batch.toml")) {
    auto described = pipeline::load_settings((d / "batch.toml").string(), settings);
    if (!described) return Error{described.error()};
    batch = described->batch;
  }
  batch.name = d.filename().string();
  return batch;
}

// The bundled sample bursts: one batch per folder of data/bursts (found by
// find_data_dir: installed share folder or beside the build), described by the
// folder's batch.toml (mill, material, powder_vs_media) when it has one.
// A bad batch.toml is an error naming its file, line and key.
Result<std::vector<Input>> bundled_inputs(const pipeline::Settings& settings) {
  std::vector<Input> out;
  const fs::path data = find_data_dir();
  if (data.empty()) return out;
  const fs::path root = data / "bursts";
  std::vector<fs::path> dirs;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(root, ec))
    if (e.is_directory()) dirs.push_back(e.path());
  std::sort(dirs.begin(), dirs.end());
  for (const auto& d : dirs) {
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(d))
      if (e.is_regular_file() && e.path().extension() == ".csv") files.push_back(e.path());
    std::sort(files.begin(), files.end());
    auto batch = folder_batch(d, settings);
    if (!batch) return Error{batch.error()};
    for (const auto& f : files) out.push_back({f.string(), *batch});
  }
  return out;
}

}  // namespace

// "..._t1.5h.csv" -> 1.5: the bundled bursts and many logging setups name files so.
std::optional<double> milling_time_from_name(const std::string& path) {
  static const std::regex pattern(R"((?:^|[_\-. ])t?(\d+(?:\.\d+)?)h(?:[_\-. ]|$))", std::regex::icase);
  const std::string name = fs::path(path).filename().string();
  std::smatch m;
  if (std::regex_search(name, m, pattern)) return std::stod(m[1].str());
  return std::nullopt;
}

namespace {

json optional_number(const std::optional<double>& v) { return v && std::isfinite(*v) ? json(*v) : json(nullptr); }
json number_or_null(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

json burst_json(const replay::Burst& b, const pipeline::AnalysedBurst& a, const std::string& batch,
                std::optional<double> milling_time_h, const store::InsertResult& stored) {
  const auto& ind = a.indicators;
  auto channel = [](const signal::ChannelStats& c) {
    return json{{"mean", c.mean}, {"std", c.std}, {"min", c.min}, {"max", c.max}, {"period_s", optional_number(c.period_s)}};
  };
  json j;
  j["file"] = b.file;
  j["samples"] = b.samples();
  j["duration_s"] = b.duration_s();
  j["gaps"] = b.gaps.size();
  j["missing_samples"] = b.missing_samples();
  j["sample_period_s"] = b.sample_period_s;
  j["batch"] = batch;
  j["milling_time_h"] = optional_number(milling_time_h);
  j["burst_id"] = stored.burst_id;
  j["already_stored"] = stored.already_stored;
  j["replaced"] = stored.replaced;
  j["content_sha256"] = b.content_sha256;
  j["power_computed"] = b.power_computed;
  j["channels"] = {{"rpm", channel(ind.rpm)}, {"torque_Nm", channel(ind.torque_Nm)}, {"power_W", channel(ind.power_W)}};
  for (std::size_t c = 0; c < b.channels.size() && c < a.channels.size(); ++c) {  // named channels (--channel)
    j["channels"][b.channels[c].name] = channel(a.channels[c]);
    j["channels"][b.channels[c].name]["unit"] = b.channels[c].unit;
  }
  j["torque_rpm_law"] = {{"slope_Nm_per_rpm", ind.law.slope_Nm_per_rpm},
                         {"intercept_Nm", ind.law.intercept_Nm},
                         {"r2", ind.law.r2}};
  j["torque_rpm_corr"] = ind.law.torque_rpm_corr;
  j["revolution_period_s"] = number_or_null(ind.revolution_period_s);
  j["main_period_s"] = optional_number(ind.main_period_s);
  j["period_matches_revolution"] = ind.period_matches_revolution;
  j["rolling_window_samples"] = a.rolling_window_samples;
  j["warnings"] = b.warnings;
  return j;
}

std::string fmt_period(const std::optional<double>& p) {
  if (!p) return "-";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4f", *p);
  return buf;
}

void print_table(const replay::Burst& b, const pipeline::AnalysedBurst& a, const std::string& batch,
                 std::optional<double> milling_time_h, const store::InsertResult& stored) {
  const auto& ind = a.indicators;
  std::printf("%s\n", b.file.c_str());
  std::printf("  %zu samples, %.3f s at %.3g ms, %zu gaps (%lld missing), batch '%s'", b.samples(), b.duration_s(),
              b.sample_period_s * 1e3, b.gaps.size(), static_cast<long long>(b.missing_samples()), batch.c_str());
  if (milling_time_h) std::printf(", milling time %.3g h", *milling_time_h);
  std::printf(stored.already_stored ? ", already stored as burst %lld (--replace re-imports it)\n"
              : stored.replaced      ? ", replaced the earlier import: now burst %lld\n"
                                     : ", stored as burst %lld\n",
              static_cast<long long>(stored.burst_id));
  std::printf("  %-10s %12s %12s %12s %12s %10s\n", "channel", "mean", "std", "min", "max", "period_s");
  auto row = [](const char* name, const signal::ChannelStats& c) {
    std::printf("  %-10s %12.4f %12.4f %12.4f %12.4f %10s\n", name, c.mean, c.std, c.min, c.max, fmt_period(c.period_s).c_str());
  };
  row("rpm", ind.rpm);
  row("torque_Nm", ind.torque_Nm);
  row(b.power_computed ? "power_W*" : "power_W", ind.power_W);
  std::printf("  torque-speed law: torque = %.5f N·m/rpm x rpm %+.4f N·m  (R² %.3f, corr %.3f%s)\n",
              ind.law.slope_Nm_per_rpm, ind.law.intercept_Nm, ind.law.r2, ind.law.torque_rpm_corr,
              ind.law.torque_rpm_corr < 0 ? ": opposite phase" : "");
  std::printf("  main period %s s, one revolution %.4f s: %s\n", fmt_period(ind.main_period_s).c_str(),
              ind.revolution_period_s, ind.period_matches_revolution ? "matches" : "does not match");
  if (b.power_computed) std::printf("  * power computed as torque x angular speed (no power column)\n");
}

}  // namespace

int run_replay(const ReplayArgs& args) {
  std::vector<Input> inputs;
  if (args.files.empty()) {
    auto bundled = bundled_inputs(args.settings);
    if (!bundled) {
      std::string lines = bundled.error();  // one problem a line, each with the prefix
      for (auto nl = lines.find('\n'); nl != std::string::npos; nl = lines.find('\n', nl + 1))
        lines.insert(nl + 1, "milltwin: config error: ");
      std::fprintf(stderr, "milltwin: config error: %s\n", lines.c_str());
      return kExitUsage;
    }
    inputs = std::move(*bundled);
    if (inputs.empty()) {
      std::string looked;
      for (const auto& d : data_dir_candidates()) looked += "\n  " + (d / "bursts").string();
      std::fprintf(stderr, "milltwin replay: no FILE given and no bundled bursts found; looked in:%s\n"
                   "  (set MILLTWIN_DATA_DIR to the folder that holds bursts/)\n", looked.c_str());
      return kExitUsage;
    }
    if (args.batch_given)
      for (auto& in : inputs) in.batch = args.settings.batch;
  } else {
    for (const auto& f : args.files) inputs.push_back({f, args.settings.batch});
    // Files from several folders and no batch named: one batch per folder, as with no
    // FILE (two materials never share a batch, nor its trend).
    std::set<fs::path> folders;
    for (const auto& f : args.files) folders.insert(fs::absolute(f).parent_path());
    if (!args.batch_given && folders.size() > 1)
      for (auto& in : inputs) {
        auto batch = folder_batch(fs::absolute(in.file).parent_path(), args.settings);
        if (!batch) {
          std::fprintf(stderr, "milltwin: config error: %s\n", batch.error().c_str());
          return kExitUsage;
        }
        in.batch = *batch;
      }
  }
  if (args.milling_time_h.size() > 1 && args.milling_time_h.size() != inputs.size()) {
    std::fprintf(stderr, "milltwin replay: %zu --milling-time values for %zu files: give one, or one per file\n",
                 args.milling_time_h.size(), inputs.size());
    return kExitUsage;
  }

  if (!args.plot_dir.empty()) {
    std::error_code ec;
    fs::create_directories(args.plot_dir, ec);
    if (ec || !fs::is_directory(args.plot_dir)) {
      std::fprintf(stderr, "milltwin replay: --plot %s: cannot create the folder%s%s\n", args.plot_dir.c_str(),
                   ec ? ": " : "", ec ? ec.message().c_str() : "");
      return kExitUsage;
    }
  }
  std::optional<store::Store> db;
  try {
    db.emplace(args.settings.store.db);
  } catch (const store::StoreError& e) {
    std::fprintf(stderr, "milltwin replay: %s\n", e.what());
    return kExitUsage;
  }

  std::size_t plot_errors = 0;
  std::map<std::string, std::int64_t> batch_ids;
  signal::PeriodFinder finder;  // plans reused across bursts of the same length
  std::size_t rejected = 0, stored_count = 0, duplicates = 0;
  Progress progress("replay", inputs.size(), inputs.size() > 1 && !args.quiet);
  for (std::size_t i = 0; i < inputs.size(); ++i) {
    const auto& in = inputs[i];
    progress.update(i, fs::path(in.file).filename().string());
    try {
      const replay::Burst burst = replay::read_csv_burst(in.file, args.settings.csv);
      if (!args.quiet) {
        progress.finish();
        for (const auto& n : burst.notices) std::fprintf(stderr, "milltwin: notice: %s\n", n.c_str());
      }
      for (const auto& w : burst.warnings) std::fprintf(stderr, "milltwin: warning: %s\n", w.c_str());
      const auto analysed = pipeline::analyse_burst(burst, args.settings.signal, finder);
      std::optional<double> milling_time_h = args.milling_time_h.empty() ? milling_time_from_name(in.file)
                                             : args.milling_time_h.size() == 1 ? args.milling_time_h[0]
                                                                               : args.milling_time_h[i];
      auto id = batch_ids.find(in.batch.name);
      if (id == batch_ids.end()) id = batch_ids.emplace(in.batch.name, db->ensure_batch(in.batch)).first;
      const auto record = pipeline::to_record(burst, analysed, milling_time_h, args.settings.store.raw_samples);
      const auto result = db->insert_burst(id->second, record, args.replace);
      result.already_stored ? ++duplicates : ++stored_count;
      progress.finish();
      if (!args.plot_dir.empty()) {
        try {
          for (const auto& f : pipeline::write_burst_figures(burst, analysed, finder, args.plot_dir))
            if (!args.quiet) std::fprintf(stderr, "milltwin: wrote %s\n", f.c_str());
        } catch (const std::exception& e) {
          std::fprintf(stderr, "milltwin replay: --plot: %s (the burst is stored)\n", e.what());
          ++plot_errors;
        }
      }
      if (args.json) {
        std::cout << burst_json(burst, analysed, in.batch.name, milling_time_h, result).dump() << '\n' << std::flush;
      } else {
        print_table(burst, analysed, in.batch.name, milling_time_h, result);
        std::fflush(stdout);
      }
    } catch (const replay::CsvError& e) {
      progress.finish();
      std::fprintf(stderr, "milltwin: rejected: %s\n", e.what());
      ++rejected;
    } catch (const store::StoreError& e) {
      progress.finish();
      std::fprintf(stderr, "milltwin: rejected: %s: not stored: %s\n", in.file.c_str(), e.what());
      ++rejected;
    } catch (const std::exception& e) {
      progress.finish();
      const bool memory = dynamic_cast<const std::bad_alloc*>(&e) || dynamic_cast<const std::length_error*>(&e);
      std::fprintf(stderr, "milltwin: rejected: %s: %s\n", in.file.c_str(),
                   memory ? "too large to hold in memory" : e.what());
      ++rejected;
    }
  }
  progress.finish();
  if (!args.quiet)
    std::fprintf(stderr, "milltwin replay: %zu stored, %zu already stored, %zu rejected, in %s\n", stored_count,
                 duplicates, rejected, args.settings.store.db.c_str());
  if (plot_errors) return kExitUsage;
  return rejected ? kExitRejected : kExitOk;
}

}  // namespace milltwin::cli
