// The subcommands of `milltwin`. Each returns the process exit status.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "milltwin/pipeline/settings.hpp"

namespace milltwin::cli {

// Exit statuses (a contract for scripts): 0 all good, 1 usage/config error or
// nothing could run, 2 some inputs were rejected (the good ones are stored).
inline constexpr int kExitOk = 0;
inline constexpr int kExitUsage = 1;
inline constexpr int kExitRejected = 2;

struct ReplayArgs {
  pipeline::Settings settings;
  std::vector<std::string> files;            // empty: the bundled sample bursts
  bool batch_given = false;                  // --batch or batch.name in config
  std::vector<double> milling_time_h;        // none, one for all, or one per file
  bool json = false;
  bool quiet = false;
  std::string plot_dir;                      // non-empty: SVG pictures of each burst written here
  bool replace = false;                      // --replace: a stored burst of the same content is re-imported
};
int run_replay(const ReplayArgs& args);

struct TrendArgs {
  pipeline::Settings settings;
  bool json = false;
  std::string plot_file;  // non-empty: the indicators against milling time as SVG
  // Bursts whose milling times span less than this carry no trend (--min-span-h).
  double min_span_h = 0.1;
};
int run_trend(const TrendArgs& args);

}  // namespace milltwin::cli
