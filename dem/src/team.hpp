// Private: the parallel team's barrier, the thread id, and the ThreadSanitizer annotations
// of libgomp's fork and join.
#pragma once

#include <atomic>
#include <cstdint>

namespace milltwin::dem::detail {

// A barrier of the run's team: each thread's arrival count on its own cache line, so
// arriving is one store to a line no other thread writes, and waiting reads the others'
// lines until each has arrived (one line moved per thread and barrier; a shared counter
// and generation word moved two). A waiter spins briefly, then yields, then sleeps on the
// awaited thread's count (futex), so that a team on an oversubscribed machine neither
// burns its time slice nor livelocks; an arriving thread wakes sleepers only when one
// says it sleeps. A step is ~10 µs of work in a few phases: libgomp's barrier (and a fork
// per step) cost more than the second thread saves. Its atomics are what ThreadSanitizer
// sees. reset() between parallel regions (no thread waiting): every count to 0.
struct TeamBarrier {
  static constexpr int kMaxTeam = 64;
  struct alignas(64) Count {
    std::atomic<std::uint32_t> arrivals{0};
  };
  Count count[kMaxTeam];
  alignas(64) std::atomic<int> sleepers{0};
  // Returns how this thread waited: 0 released while spinning (or last to arrive), 1 after
  // yielding, 2 after sleeping (the step profile counts them).
  int wait(int team);
  void reset(int team);
  static constexpr int kSpins = 4000, kYields = 50;
};

int thread_id();

// ThreadSanitizer annotations of libgomp's fork and join (see run_team); nothing in other
// builds.
void tsan_acquire(void* p);
void tsan_release(void* p);

}  // namespace milltwin::dem::detail
