// Replay throughput on the bundled bursts (data/bursts, 10 files of 10 000 rows):
// parse alone, parse + indicators, parse + indicators + store with raw samples,
// and the per-sample cost of the rolling indicators. items_per_second = samples/s.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <filesystem>
#include <random>

#include "milltwin/pipeline/analyse.hpp"

namespace fs = std::filesystem;
using namespace milltwin;

namespace {

std::vector<std::string> bundled_files() {
  std::vector<std::string> files;
  for (const auto& e : fs::recursive_directory_iterator(fs::path(MILLTWIN_DATA_DIR) / "bursts"))
    if (e.path().extension() == ".csv") files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  return files;
}

void BM_Parse(benchmark::State& state) {
  const auto files = bundled_files();
  std::int64_t samples = 0;
  for (auto _ : state)
    for (const auto& f : files) {
      const auto b = replay::read_csv_burst(f);
      samples += static_cast<std::int64_t>(b.samples());
      benchmark::DoNotOptimize(b.t_s.data());
    }
  state.SetItemsProcessed(samples);
}
BENCHMARK(BM_Parse)->Unit(benchmark::kMillisecond);

void BM_ParseIndicators(benchmark::State& state) {
  const auto files = bundled_files();
  signal::PeriodFinder finder;
  pipeline::SignalSettings settings;
  std::int64_t samples = 0;
  for (auto _ : state)
    for (const auto& f : files) {
      const auto b = replay::read_csv_burst(f);
      const auto a = pipeline::analyse_burst(b, settings, finder);
      samples += static_cast<std::int64_t>(b.samples());
      benchmark::DoNotOptimize(a.indicators.power_W.mean);
    }
  state.SetItemsProcessed(samples);
}
BENCHMARK(BM_ParseIndicators)->Unit(benchmark::kMillisecond);

void BM_Indicators(benchmark::State& state) {
  std::vector<replay::Burst> bursts;
  for (const auto& f : bundled_files()) bursts.push_back(replay::read_csv_burst(f));
  signal::PeriodFinder finder;
  pipeline::SignalSettings settings;
  std::int64_t samples = 0;
  for (auto _ : state)
    for (const auto& b : bursts) {
      const auto a = pipeline::analyse_burst(b, settings, finder);
      samples += static_cast<std::int64_t>(b.samples());
      benchmark::DoNotOptimize(a.indicators.power_W.mean);
    }
  state.SetItemsProcessed(samples);
}
BENCHMARK(BM_Indicators)->Unit(benchmark::kMillisecond);

void BM_ParseIndicatorsStore(benchmark::State& state) {
  const auto files = bundled_files();
  const fs::path db_path = fs::temp_directory_path() / "milltwin-bench.db";
  for (const char* suffix : {"", "-wal", "-shm"}) fs::remove(db_path.string() + suffix);
  store::Store db(db_path.string());
  signal::PeriodFinder finder;
  pipeline::SignalSettings settings;
  std::int64_t samples = 0;
  int round = 0;
  for (auto _ : state) {
    // A new batch each round, so no burst is skipped as already stored.
    const auto batch = db.ensure_batch({"bench-" + std::to_string(round++), {}, {}, {}, {}});
    for (const auto& f : files) {
      const auto b = replay::read_csv_burst(f);
      const auto a = pipeline::analyse_burst(b, settings, finder);
      db.insert_burst(batch, pipeline::to_record(b, a, 1.0, true));
      samples += static_cast<std::int64_t>(b.samples());
    }
  }
  state.SetItemsProcessed(samples);
  for (const char* suffix : {"", "-wal", "-shm"}) fs::remove(db_path.string() + suffix);
}
BENCHMARK(BM_ParseIndicatorsStore)->Unit(benchmark::kMillisecond)->UseRealTime();  // the disk is part of it

// One sample = one row of speed, torque and power into the 1 s trailing windows.
void BM_RollingIndicators(benchmark::State& state) {
  std::mt19937_64 rng(1);
  std::normal_distribution<double> n(0, 1);
  std::vector<double> rpm(1 << 16), torque(1 << 16), power(1 << 16);
  for (std::size_t i = 0; i < rpm.size(); ++i) {
    rpm[i] = 400 + n(rng);
    torque[i] = 4 + 0.1 * n(rng);
    power[i] = rpm[i] * torque[i] * 0.10471975511965977;
  }
  signal::RollingIndicators rolling(static_cast<std::size_t>(state.range(0)));
  std::size_t i = 0;
  for (auto _ : state) {
    rolling.push(rpm[i], torque[i], power[i]);
    benchmark::DoNotOptimize(rolling.value());
    i = (i + 1) & (rpm.size() - 1);
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_RollingIndicators)->Arg(1000)->Arg(10000);

}  // namespace

BENCHMARK_MAIN();
