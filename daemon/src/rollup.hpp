// The stream's 1 s rollup, accumulated by the writer thread from the samples it
// drains: one store::RollupRow per second that has samples (stream_rollup_1s).
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "milltwin/store/store.hpp"

namespace milltwin::daemon {

class RollupAccumulator {
 public:
  // Adds samples in time order; appends to `done` every second that a later
  // sample has closed.
  void add(std::span<const store::StreamSample> samples, std::vector<store::RollupRow>& done);
  // Appends the second still open, if any (at shutdown): the store merges it
  // with the rest of that second should the daemon restart within it.
  void finish(std::vector<store::RollupRow>& done);

 private:
  struct Channel {  // Welford's running mean and sum of squared deviations
    double mean = 0, m2 = 0, min = 0, max = 0;
    void add(double x, std::int64_t n);
    store::RollupStats stats(std::int64_t n) const;
  };
  std::optional<std::int64_t> second_;
  std::int64_t n_ = 0;
  Channel rpm_, torque_, power_;
  std::array<Channel, store::kMaxNamedChannels> named_;  // every slot (unused ones hold zeros)
  void close(std::vector<store::RollupRow>& done);
};

}  // namespace milltwin::daemon
