// The parallel team: barrier, thread id, ThreadSanitizer annotations.
#include "team.hpp"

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
  const std::uint32_t gen = generation.load(std::memory_order_acquire);
  if (arrived.fetch_add(1, std::memory_order_acq_rel) == team - 1) {
    arrived.store(0, std::memory_order_relaxed);
    generation.store(gen + 1, std::memory_order_release);
    generation.notify_all();
    return 0;
  }
  for (int k = 0; k < kSpins; ++k) {
    if (generation.load(std::memory_order_acquire) != gen) return 0;
    cpu_relax();
  }
  for (int k = 0; k < kYields; ++k) {
    if (generation.load(std::memory_order_acquire) != gen) return 1;
    std::this_thread::yield();
  }
  while (generation.load(std::memory_order_acquire) == gen) generation.wait(gen, std::memory_order_acquire);
  return 2;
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
