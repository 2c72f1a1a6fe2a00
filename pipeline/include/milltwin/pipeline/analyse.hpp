// One burst's analysis: the same for a replayed file and (later) a live window.
#pragma once

#include <vector>

#include "milltwin/pipeline/settings.hpp"
#include "milltwin/replay/csv_burst.hpp"
#include "milltwin/signal/signal.hpp"
#include "milltwin/store/store.hpp"

namespace milltwin::pipeline {

struct AnalysedBurst {
  signal::BurstIndicators indicators;
  std::size_t rolling_window_samples = 0;
  std::vector<store::RollingRecord> rolling;  // decimated trailing-window indicators
  // Per named channel of the burst (replay::Burst::channels, same order): its
  // indicators, and its rolling mean/std rows at the same times as `rolling`.
  std::vector<signal::ChannelStats> channels;
  std::vector<store::ChannelRollingRecord> channel_rolling;
};

// Rows in `seconds` at the sample period (at least 1): a rolling window of N samples
// means the last N rows. A period that is not > 0 gives 1.
std::size_t samples_in(double seconds, double period_s);

AnalysedBurst analyse_burst(const replay::Burst& burst, const SignalSettings& settings, signal::PeriodFinder& finder);

// The store's record of a burst; raw samples referenced (not copied) when wanted.
store::BurstRecord to_record(const replay::Burst& burst, const AnalysedBurst& analysed,
                             std::optional<double> milling_time_h, bool with_raw_samples);

}  // namespace milltwin::pipeline
