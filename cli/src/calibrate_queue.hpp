// calibrate drive on the run queue: each evaluation's twins (bursts x seeds) as
// `milltwin dem run MILL --set ... --json --series` jobs, their series read back exactly.
#pragma once

#include <functional>
#include <string>

#include "milltwin/calibrate/calibrate.hpp"
#include "milltwin/runqueue/runqueue.hpp"

namespace milltwin::cli {

// What the queue did over a whole calibration (for the report: a re-run is answered from the
// result cache).
struct QueueTally {
  int submissions = 0;  // evaluations handed to the queue
  int jobs = 0, cached = 0, retries = 0;
};

// A DriveTwinRunner over the run queue with settings `s` (cache_dir filled here: beside the
// settled states, ~/.cache/milltwin/runs). `progress` sees the queue's state of the running
// evaluation; `tally` adds up every evaluation's.
calibrate::DriveTwinRunner drive_twin_runner(runqueue::Settings s,
                                             std::function<void(const runqueue::Progress&)> progress,
                                             QueueTally& tally);

}  // namespace milltwin::cli
