// The parallel team: barrier, thread id, ThreadSanitizer annotations.
#include "team.hpp"

#include <algorithm>
#include <thread>

#ifdef _OPENMP
#include <omp.h>
#endif

#if defined(__SANITIZE_THREAD__)
extern "C" void __tsan_acquire(void* addr);
extern "C" void __tsan_release(void* addr);
#endif

namespace milltwin::dem::detail {

namespace {
void cpu_relax() {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_ia32_pause();
#endif
}
}  // namespace

int TeamBarrier::wait(int team) {
  const int me = thread_id();
  const std::uint32_t mine = count[me].arrivals.load(std::memory_order_relaxed) + 1;
  // seq_cst store, then seq_cst load of the sleepers (a sleeper: seq_cst increment, then
  // seq_cst load of the count it waits for): one of the two sees the other's write, so no
  // wake-up is lost
  count[me].arrivals.store(mine, std::memory_order_seq_cst);
  if (sleepers.load(std::memory_order_seq_cst) != 0) count[me].arrivals.notify_all();
  // another thread has arrived when its count is mine or one more (it may have passed
  // this barrier and arrived at the next); mine - 1 while it has not
  const auto arrived = [mine](std::uint32_t c) { return static_cast<std::int32_t>(c - mine) >= 0; };
  int how = 0;
  for (int t = 0; t < team; ++t) {
    if (t == me) continue;
    std::atomic<std::uint32_t>& other = count[t].arrivals;
    if (arrived(other.load(std::memory_order_acquire))) continue;
    bool done = false;
    for (int k = 0; k < kSpins && !done; ++k) {
      cpu_relax();
      done = arrived(other.load(std::memory_order_acquire));
    }
    for (int k = 0; k < kYields && !done; ++k) {
      how = std::max(how, 1);
      std::this_thread::yield();
      done = arrived(other.load(std::memory_order_acquire));
    }
    while (!done) {
      how = 2;
      sleepers.fetch_add(1, std::memory_order_seq_cst);
      const std::uint32_t seen = other.load(std::memory_order_seq_cst);
      if (!arrived(seen)) other.wait(seen, std::memory_order_seq_cst);
      sleepers.fetch_sub(1, std::memory_order_seq_cst);
      done = arrived(other.load(std::memory_order_acquire));
    }
  }
  return how;
}

void TeamBarrier::reset(int team) {
  for (int t = 0; t < team && t < kMaxTeam; ++t) count[t].arrivals.store(0, std::memory_order_relaxed);
}

int thread_id() {
#ifdef _OPENMP
  return omp_get_thread_num();
#else
  return 0;
#endif
}

#if defined(__SANITIZE_THREAD__)
void tsan_acquire(void* p) { __tsan_acquire(p); }
void tsan_release(void* p) { __tsan_release(p); }
#else
void tsan_acquire(void*) {}
void tsan_release(void*) {}
#endif

}  // namespace milltwin::dem::detail
