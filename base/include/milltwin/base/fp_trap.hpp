// Debug builds stop at the first invalid operation, division by zero or overflow inside the
// engine (SIGFPE at the faulting instruction) instead of carrying a NaN to the results.
// MILLTWIN_TRAP_FP is defined by milltwin::base in Debug builds only (CMake option
// MILLTWIN_TRAP_FP, on by default); elsewhere this is a no-op.
#pragma once

#if defined(MILLTWIN_TRAP_FP) && defined(__GLIBC__)
#include <fenv.h>
#endif

namespace milltwin {

// Enables the traps on the calling thread for its lifetime; restores the thread's previous
// traps when it ends (code outside the engine may compute NaN on purpose).
class FpTrapScope {
 public:
#if defined(MILLTWIN_TRAP_FP) && defined(__GLIBC__)
  // Flags raised before the scope (outside the engine) are cleared first: only the engine's own count.
  FpTrapScope() : previous_((feclearexcept(FE_ALL_EXCEPT), feenableexcept(FE_INVALID | FE_DIVBYZERO | FE_OVERFLOW))) {}
  ~FpTrapScope() {
    fedisableexcept(FE_ALL_EXCEPT);
    if (previous_ > 0) feenableexcept(previous_);
  }

 private:
  int previous_;
#else
  FpTrapScope() {}  // user-provided: no unused-variable warning at the call site
#endif
  FpTrapScope(const FpTrapScope&) = delete;
  FpTrapScope& operator=(const FpTrapScope&) = delete;
};

}  // namespace milltwin
