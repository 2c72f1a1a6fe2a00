// Private: the parallel team's barrier, the thread id, and the ThreadSanitizer annotations
// of libgomp's fork and join.
#pragma once

#include <atomic>
#include <cstdint>

namespace milltwin::dem::detail {

// A barrier of the run's team: a counter and a generation word, spinning briefly, then
// yielding, then sleeping on the generation (futex), so that a team on an
// oversubscribed machine neither burns its time slice nor livelocks. A step is ~10 µs of
// work in a few phases: libgomp's barrier (and a fork per step) cost more than the second
// thread saves. Its atomics (acquire/release) are what ThreadSanitizer sees.
struct TeamBarrier {
  alignas(64) std::atomic<int> arrived{0};
  alignas(64) std::atomic<std::uint32_t> generation{0};
  // Returns how this thread waited: 0 last to arrive or released while spinning, 1 after
  // yielding, 2 after sleeping (the step profile counts them).
  int wait(int team);
  static constexpr int kSpins = 4000, kYields = 50;
};

int thread_id();

// ThreadSanitizer annotations of libgomp's fork and join (see run_team); nothing in other
// builds.
void tsan_acquire(void* p);
void tsan_release(void* p);

}  // namespace milltwin::dem::detail
